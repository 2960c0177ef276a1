#!/bin/sh
# Checks behind docs/fig2.md (printed as a table; HDF5 in $WORK):
#  1. the softened Young's modulus: T_ss / absorbing outcome of scenes/fig2_dem.cfg at two points
#     (h = 1.88, A = 0.105, phi = 0.40: active; h = 1.63, A = 0.121, phi = 0.30: absorbing) for
#     E = 1e8 (the sweeps), 1e9 and 1e10 Pa, N = 500, 300 drive periods;
#  2. the isolated-grain synchronization on the two paths for E = 1e8, 1e9, 1e10 and 2e11 Pa;
#  3. synchronization measured in the DEM itself in the absorbing state (phi = 0.1, dem.phase):
#     h = 1.63 at A = 0.115 (isolated grains synchronize at E = 1e8) and A = 0.121 (they do not);
#  4. the same measures in the active state just above phi_c (phi = 0.40) at A = 0.115, 0.121, 0.105;
#  5. the bistability on h = 1.88 (A = 0.09, phi = 0.325; A = 0.065, 0.07, phi = 0.30): six seeds per start;
#  6. s and c in the DEM on h = 1.88 at A = 0.09 and 0.065 (absorbing phi = 0.1, active phi = 0.35).
#
#   tools/fig2_checks.sh
#
# Environment: VIBRO (default build/src/cli/vibro), WORK (default build/fig2checks).
set -eu
cd "$(dirname "$0")/.."
VIBRO=${VIBRO:-build/src/cli/vibro}
WORK=${WORK:-build/fig2checks}
SCENE=scenes/fig2_dem.cfg
[ -x "$VIBRO" ] || { echo "fig2_checks.sh: $VIBRO not found; build first (./setup.sh build)" >&2; exit 2; }
mkdir -p "$WORK"

run() { # label, then --set options
  lab=$1; shift
  "$VIBRO" run "$SCENE" --set run.label="$lab" -o "$WORK" --force --quiet --json "$@" > "$WORK/$lab.json"
  /usr/bin/python3 -c "import json,sys; d=json.load(open(sys.argv[1])); print('%-28s T_ss = %.4g +- %.2g  T_final = %.3g  absorbing = %s  s = %s  c = %s  steps/period = %d  wall = %.0f s' % (sys.argv[2], d['T_ss'], d['T_ss_err'] or 0, d['T_final'], d['absorbing'], d['s'], d['c'], d['steps_per_period'], d['wall_s']))" "$WORK/$lab.json" "$lab"
}

echo "== 1. Young's modulus (N = 500, 300 periods)"
for E in 1e8 1e9 1e10; do
  run "E${E}_h188_A0105_phi040" --set dem.E=$E --set dem.N=500 --set dem.phi=0.40 --set dem.h=1.88 --set dem.A=0.105 --set run.duration=300
  run "E${E}_h163_A0121_phi030" --set dem.E=$E --set dem.N=500 --set dem.phi=0.30 --set dem.h=1.63 --set dem.A=0.121 --set run.duration=300
done

echo "== 2. isolated grains on the paths (512 grains)"
for E in 1e8 1e9 1e10 2e11; do
  for h in 1.88 1.63; do
    "$VIBRO" syncmap --A 0.09:0.14:0.005 --h $h --grains 512 -j 1 --quiet --set dem.E=$E \
      -o "$WORK/path_E${E}_h$h.h5" --force > "$WORK/path_E${E}_h$h.txt"
    echo "E = $E Pa, h = $h:"; tail -n +3 "$WORK/path_E${E}_h$h.txt" | awk '{printf "  A = %-6s s = %s c = %s period %s periodic %s\n", $1, $3, $6, $7, $8}'
  done
done

echo "== 3. DEM absorbing state, phi = 0.1, N = 1000, 150 periods, dem.phase"
for A in 0.115 0.121; do
  run "sync_h163_A${A}_phi010" --set dem.phi=0.10 --set dem.h=1.63 --set dem.A=$A --set dem.phase=true --set run.duration=150
done

echo "== 4. synchronization in the active state just above phi_c (h = 1.63, phi = 0.40, N = 1000, 100 periods, dem.phase)"
for A in 0.115 0.121 0.105; do
  run "sync_h163_A${A}_phi040" --set dem.phi=0.40 --set dem.h=1.63 --set dem.A=$A --set dem.phase=true --set run.duration=100
done

echo "== 5. bistability on h = 1.88 at A = 0.09, phi = 0.325 and A = 0.065, 0.07, phi = 0.30 (N = 1000, 400 periods): hot and cold starts, seeds 11-16"
for ap in 0.09:0.325 0.065:0.30 0.07:0.30; do
  A=${ap%:*}; phi=${ap#*:}
  for v0 in 1.0 0.02; do
    "$VIBRO" sweep "$SCENE" --vary dem.phi=$phi --set dem.h=1.88 --set dem.A=$A --set dem.v0=$v0 --set run.duration=400 \
      --seeds 6 -j 2 --keep-runs -o "$WORK/seeds_h188_A${A}_phi${phi}_v$v0.h5" --force --quiet || true
  done
done
/usr/bin/python3 - "$WORK" <<'PY'
import glob, sys, h5py, numpy as np
for f in sorted(glob.glob(sys.argv[1] + "/seeds_*.h5.runs/p*/*.h5")):
    with h5py.File(f, "r") as h:
        t, T = h["timeseries/t"][:], h["timeseries/T"][:]
        txt = h["scene/text"][()]
    txt = txt.decode() if isinstance(txt, bytes) else str(txt)
    act = np.where(T >= 1e-6)[0]
    t_last = t[act[-1]] if len(act) else 0.0
    m = (t > t_last - 60) & (t < t_last - 10)
    print("%-60s last active t = %5.0f  mean T over the 50 periods before = %.3g  T(100, 200, 300) = %s" % (
        f[len(sys.argv[1]) + 1:], t_last, T[m].mean() if m.any() else float("nan"),
        " ".join("%.3g" % np.interp(x, t, T) for x in (100, 200, 300))))
PY

echo "== 6. synchronization on h = 1.88 at A = 0.09 (isolated grains asynchronized) and A = 0.065 (synchronized): absorbing phi = 0.1, active phi = 0.35"
for A in 0.09 0.065; do
  for phi in 0.10 0.35; do
    run "sync_h188_A${A}_phi$phi" --set dem.phi=$phi --set dem.h=1.88 --set dem.A=$A --set dem.phase=true --set run.duration=150
  done
done
