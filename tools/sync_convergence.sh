#!/bin/sh
# Time-step convergence of the isolated-grain synchronization measures (docs/sync.md):
# s, c, c_period and the largest group's jitter at the eight points of issue 12, at
# t_c/30, /60, /120, /480, with GRAINS grains (default 2048), as a markdown table on stdout.
# usage: nice tools/sync_convergence.sh [VIBRO] [GRAINS] [PERIODS]   (about 150 s of CPU)
set -eu
vibro=${1:-build/src/cli/vibro}
grains=${2:-2048}
periods=${3:-200}
echo "| (A, h) | quantity | t_c/30 | t_c/60 | t_c/120 | t_c/480 |"
echo "|---|---|---|---|---|---|"
for pt in "0.08 1.88" "0.14 1.63" "0.121 1.63" "0.105 1.63" "0.095 1.5" "0.105 1.88" "0.121 1.88" "0.14 1.95"; do
  set -- $pt
  rows=""
  for d in 30 60 120 480; do
    rows="$rows$("$vibro" syncmap --A "$1" --h "$2" --grains "$grains" --periods "$periods" --set dem.dt_per_tc=$d --json -q)
"
  done
  printf '%s' "$rows" | /usr/bin/python3 -c '
import json, sys
A, h = sys.argv[1], sys.argv[2]
r = [json.loads(l)["rows"][0] for l in sys.stdin if l.strip()]
def row(name, f):
    print("| (%s, %s) | %s | %s |" % (A, h, name, " | ".join(f(x) for x in r)))
row("c", lambda x: "%.3f" % x["c"])
row("s", lambda x: "%.3f" % x["s"])
row("c_period", lambda x: "%d" % x["c_period"])
row("jitter (sigma)", lambda x: "%.1e" % x["jitter"] if x["jitter"] is not None else "-")
' "$1" "$2"
done
