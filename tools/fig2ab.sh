#!/bin/sh
# Regenerate media/fig2ab.png, the paper's Fig. 2a/2b: T_ss(phi) of the DEM cell (N = 1000 steel
# beads, e = 0.9, mu = 0.3, Young's modulus softened to E = 1e8 Pa: scenes/fig2_dem.cfg) on the
# paths h = 1.88 sigma (a) and h = 1.63 sigma (b) at A = 0.065-0.14 sigma, started hot
# (dem.v0 = 1 sigma f) and, near the transition, cold (dem.v0 = 0.02 sigma f: grains nearly at
# rest, horizontal T0 = 4e-4), including the two path points where isolated grains of this
# material synchronize (A = 0.115 on h = 1.63, A = 0.065 on h = 1.88: media/fig2c_E1e8.png) and
# their asynchronized neighbours. Protocol and results: docs/fig2.md.
#
#   tools/fig2ab.sh            all sweeps (40 runs at N = 500, about 190 at N = 1000 and 8
#                              at N = 2000, 300-500 drive periods each; about 1.5 hours on 2
#                              shared cores) and the figure
#   tools/fig2ab.sh --plot     the figure from the sweep tables already in $WORK
#
# Environment: VIBRO (default build/src/cli/vibro), WORK (default build/fig2ab: the HDF5 sweep
# tables and, with KEEP=1, every run's T(t)), OUT (default media/fig2ab.png), JOBS (parallel runs,
# default 2), KEEP (1: --keep-runs, needed for the T(t) panels; default 1), RESUME (1: keep the
# sweep tables already in $WORK instead of rerunning them; default 0).
set -eu
cd "$(dirname "$0")/.."
VIBRO=${VIBRO:-build/src/cli/vibro}
WORK=${WORK:-build/fig2ab}
OUT=${OUT:-media/fig2ab.png}
JOBS=${JOBS:-2}
KEEP=${KEEP:-1}
RESUME=${RESUME:-0}
PY=/usr/bin/python3   # Debian's python3 with python3-matplotlib and python3-h5py
SCENE=scenes/fig2_dem.cfg

[ -x "$VIBRO" ] || { echo "fig2ab.sh: $VIBRO not found; build first (./setup.sh build)" >&2; exit 2; }
mkdir -p "$WORK" "$(dirname "$OUT")"
keep=""
[ "$KEEP" = 1 ] && keep="--keep-runs"

# sweep NAME A H PHI_RANGE V0 DURATION: one T_ss(phi) curve into $WORK/NAME.h5
sweep() {
  if [ "$RESUME" = 1 ] && [ -f "$WORK/$1.h5" ]; then echo "fig2ab.sh: $1 exists, kept"; return; fi
  rc=0
  "$VIBRO" sweep "$SCENE" --vary dem.phi="$4" --set dem.A="$2" --set dem.h="$3" --set dem.v0="$5" \
    --set run.duration="$6" -j "$JOBS" $keep -o "$WORK/$1.h5" --force --quiet ${7:-} || rc=$?
  # exit 1: some points failed (their rows have status 1 and are left out of the figure)
  [ "$rc" -le 1 ] || exit "$rc"
  echo "fig2ab.sh: $1 done (exit $rc)"
}

if [ "${1:-}" != "--plot" ]; then
  # locating pass, N = 500, steps of 0.05 in phi (also the finite-size comparison)
  if [ "$RESUME" != 1 ] || [ ! -f "$WORK/n500_pass.h5" ]; then
    "$VIBRO" sweep "$SCENE" --vary dem.phi=0.05:0.50:0.05 --vary dem.A=0.105,0.121 --vary dem.h=1.88,1.63 \
      --set dem.N=500 --set run.duration=400 -j "$JOBS" -o "$WORK/n500_pass.h5" --force --quiet
  fi
  # hot starts on the paper's key curves (h = 1.88, 1.63; A = 0.105, 0.121), fine in phi
  # across each transition (located by a first N = 500 pass at steps of 0.05)
  sweep hot_h188_A0105 0.105 1.88 0.15:0.45:0.025 1.0 500
  sweep hot_h188_A0121 0.121 1.88 0.175:0.375:0.025 1.0 400
  sweep hot_h163_A0105 0.105 1.63 0.20:0.40:0.025 1.0 400
  sweep hot_h163_A0121 0.121 1.63 0.30:0.475:0.025 1.0 400
  # cold starts across each transition (hysteresis test)
  sweep cold_h188_A0105 0.105 1.88 0.25:0.375:0.025 0.02 400
  sweep cold_h163_A0121 0.121 1.63 0.325:0.45:0.025 0.02 400
  sweep cold_h188_A0121 0.121 1.88 0.175:0.30:0.025 0.02 400
  sweep cold_h163_A0105 0.105 1.63 0.225:0.35:0.025 0.02 400
  # control: the synchronizing isolated-grain point of this material on the h = 1.63 path
  sweep hot_h163_A0115 0.115 1.63 0.20:0.45:0.025 1.0 400
  sweep cold_h163_A0115 0.115 1.63 0.275:0.45:0.025 0.02 400
  # finite size: N = 2000 across the two sharpest transitions
  sweep hot_h188_A0105_N2000 0.105 1.88 0.275:0.35:0.025 1.0 400 "--set dem.N=2000"
  sweep hot_h163_A0121_N2000 0.121 1.63 0.35:0.425:0.025 1.0 400 "--set dem.N=2000"
  # further amplitudes (coarser, shorter)
  sweep hot_h188_A009 0.09 1.88 0.15:0.40:0.05 1.0 300
  sweep hot_h163_A009 0.09 1.63 0.15:0.40:0.05 1.0 300
  sweep hot_h188_A014 0.14 1.88 0.15:0.40:0.05 1.0 300
  sweep hot_h163_A014 0.14 1.63 0.15:0.40:0.05 1.0 300
  # the jump at h = 1.88, A = 0.09: refined in phi, hot and cold
  sweep hot_h188_A009_f 0.09 1.88 0.3125:0.3375:0.0125 1.0 400
  sweep cold_h188_A009_f 0.09 1.88 0.30:0.375:0.0125 0.02 400
  # h = 1.63, A = 0.14: the transition lies above phi = 0.4; refined, hot and cold
  sweep hot_h163_A014_f 0.14 1.63 0.425:0.55:0.025 1.0 400
  sweep cold_h163_A014_f 0.14 1.63 0.425:0.55:0.025 0.02 400
  # control on the h = 1.88 path: isolated grains synchronize at A = 0.065, not at 0.07
  sweep hot_h188_A0065 0.065 1.88 0.30:0.50:0.05 1.0 400
  sweep hot_h188_A007 0.07 1.88 0.30:0.50:0.05 1.0 400
  sweep hot_h188_A0065_l 0.065 1.88 0.15:0.275:0.025 1.0 400
  sweep cold_h188_A0065 0.065 1.88 0.15:0.35:0.025 0.02 400
  sweep hot_h188_A007_l 0.07 1.88 0.15:0.275:0.025 1.0 400
  sweep cold_h188_A007 0.07 1.88 0.15:0.35:0.05 0.02 400
fi

"$PY" tools/fig2ab.py "$WORK" -o "$OUT"
