#!/bin/sh
# s and c of full DEM cells (dem.phase) at several time steps and seeds (docs/sync.md, "Full DEM
# cells"): scenes/dem_active.cfg with N grains at (h, A, phi), 200 periods, default steel; one
# `vibro run --json` per point, step and seed, kept in WORK (runs already there are reused);
# then tools/sync_fullcell.py writes the per-run CSV and prints the seed means.
#
#   tools/sync_fullcell.sh                                   # the table of docs/sync.md
#   POINTS="1.88:0.105:0.1" SEEDS="1 2 3" DTPCS="30 480" tools/sync_fullcell.sh
#
# Environment: POINTS (h:A:phi, default "1.88:0.105:0.1 1.5:0.095:0.1"), SEEDS (default 1..10),
# DTPCS (dem.dt_per_tc values, default "30 60 120 480"), N (default 500), PERIODS (default 200),
# NICE (default 10), VIBRO, WORK (default build/sync_fullcell), CSV (default
# docs/data/sync_fullcell.csv). Cost: 3-5 s a run at t_c/30, about 30 s at t_c/480 (free-flight
# skipping; the cells absorb within about 50 periods).
set -eu
cd "$(dirname "$0")/.."
VIBRO=${VIBRO:-build/src/cli/vibro}
POINTS=${POINTS:-"1.88:0.105:0.1 1.5:0.095:0.1"}
SEEDS=${SEEDS:-"1 2 3 4 5 6 7 8 9 10"}
DTPCS=${DTPCS:-"30 60 120 480"}
N=${N:-500}
PERIODS=${PERIODS:-200}
NICE=${NICE:-10}
WORK=${WORK:-build/sync_fullcell}
CSV=${CSV:-docs/data/sync_fullcell.csv}
[ -x "$VIBRO" ] || { echo "sync_fullcell.sh: build first (./setup.sh build)" >&2; exit 2; }
mkdir -p "$WORK"
for s in $SEEDS; do
  for pt in $POINTS; do
    h=${pt%%:*}; rest=${pt#*:}; A=${rest%%:*}; phi=${rest#*:}
    for d in $DTPCS; do
      tag="h${h}_A${A}_phi${phi}_N${N}_P${PERIODS}_dt${d}_s${s}"
      [ -s "$WORK/$tag.json" ] && continue
      nice -n "$NICE" "$VIBRO" run scenes/dem_active.cfg --set run.label="$tag" --set dem.N=$N --set dem.h=$h \
        --set dem.A=$A --set dem.phi=$phi --set run.seed=$s --set run.duration=$PERIODS --set dem.phase=true \
        --set run.threads=1 --set dem.dt_per_tc=$d --set output.hdf5=\"$tag.h5\" -o "$WORK/runs" --force --quiet \
        --json > "$WORK/$tag.json.part"
      mv "$WORK/$tag.json.part" "$WORK/$tag.json"
    done
  done
done
/usr/bin/python3 tools/sync_fullcell.py "$WORK" "$CSV" "$POINTS" "$SEEDS" "$DTPCS" "$N" "$PERIODS"
