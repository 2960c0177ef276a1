#!/bin/sh
# The accuracy study in one command (docs/accuracy.md): theory tolerance against time, cg
# round-off drift, T_ss error against run length and N, T_ss against theory, finite-size phi_c,
# and the DEM run time against error over dt = t_c/n and Young's modulus E (single impacts,
# one grain's trajectory, the observables T_ss, s, c and the absorbing outcome near phi_c).
#
#   tools/accuracy/run.sh            reduced size, under 15 minutes on 2 shared cores (measured
#                                    7.6 min at load 9); tables and
#                                    figures in $WORK (default build/accuracy): results/, media/, tables.md
#   tools/accuracy/run.sh --full     the committed study (about 1.5 hours on 2 shared cores):
#                                    1e9-collision drift, longer and larger runs, reference t_c/120;
#                                    writes tests/bench/results/accuracy_*.csv and media/accuracy_*.png
#
# Environment: BUILD (build directory, default build), WORK (raw outputs, default build/accuracy
# or build/accuracy-full), JOBS (parallel runs, default 2).
set -eu
cd "$(dirname "$0")/../.."
SIZE=reduced
[ "${1:-}" = "--full" ] && SIZE=full
BUILD=${BUILD:-build}
JOBS=${JOBS:-2}
if [ "$SIZE" = full ]; then WORK=${WORK:-build/accuracy-full}; else WORK=${WORK:-build/accuracy}; fi
PY=/usr/bin/python3   # Debian's python3 with python3-numpy and python3-matplotlib
export JOBS
t0=$(date +%s)
stamp() { echo "accuracy ($SIZE): $1 [$(( $(date +%s) - t0 )) s]"; }

[ -f "$BUILD/CMakeCache.txt" ] || cmake -S . -B "$BUILD" > /dev/null
cmake --build "$BUILD" -j "$JOBS" --target vibro bench_accuracy_theory bench_accuracy_cg bench_accuracy_dem > /dev/null
mkdir -p "$WORK"
stamp "built"

# (root_rel_tol = 1e-16 cannot converge: the bench logs those failures to theory_tol.log)
"$BUILD/tests/bench/bench_accuracy_theory" > "$WORK/theory_tol.csv" 2> "$WORK/theory_tol.log"
stamp "theory tolerance table"

B="$BUILD/tests/bench/bench_accuracy_dem"
"$B" impact > "$WORK/dem_impact.csv"
if [ "$SIZE" = full ]; then
  "$B" traj 0.025 1.2 60 58 > "$WORK/dem_traj_sync.csv"
else
  "$B" traj 0.025 1.2 30 28 > "$WORK/dem_traj_sync.csv"
fi
"$B" traj 0.105 1.88 3 0 > "$WORK/dem_traj_async.csv"
# free-flight skipping against stepping, CPU time per (E, n) on the T_ss point (the run-time axis)
if [ "$SIZE" = full ]; then "$B" skip 5 > "$WORK/dem_skip.csv"; else "$B" skip 1 > "$WORK/dem_skip.csv"; fi
stamp "DEM single impact, single-grain trajectory, skipping cost"

BENCH="$BUILD/tests/bench/bench_accuracy_cg" tools/accuracy/cg_study.sh "$SIZE" "$WORK"
stamp "cg drift, T_ss error, theory table, phi_c"

VIBRO="$BUILD/src/cli/vibro" tools/accuracy/dem_obs.sh "$SIZE" "$WORK"
stamp "DEM observables"

if [ "$SIZE" = full ]; then
  "$PY" tools/accuracy/analyze.py "$WORK" --results tests/bench/results --media media > /dev/null
else
  "$PY" tools/accuracy/analyze.py "$WORK" --results "$WORK/results" --media "$WORK/media" > /dev/null
fi
stamp "tables in $WORK/tables.md"
