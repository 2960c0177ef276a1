#!/bin/sh
# Regenerate media/fig3.png, the paper's Fig. 3: T_ss(phi) of the coarse-grained model
# (Delta = 0.025, gamma = 0.01, alpha = 0.95) for tau_s = inf, 100 and 10, against the kinetic
# theory (stable and unstable branches, mean-free-path phi_c), with a semi-log inset.
#
#   tools/fig3.sh                 theory + simulations
#   tools/fig3.sh --theory-only   the theory curves alone (a second)
#
# Low phi: `vibro transition` per tau_s over phi = 0.05-0.30 (hot and cold starts, SEEDS seeds,
# phi_c to +- TOL, every run extended until converged or absorbed, the order classified). High
# phi: `vibro sweep` over phi = 0.35-0.80 with SEEDS independent seeds. Every step is resumable:
# run the script again after an interruption and the transition scans continue where they were.
#
# Environment: VIBRO (default build/src/cli/vibro), WORK (default build/fig3: intermediate HDF5
# files), OUT (default media/fig3.png), JOBS (parallel runs, default: all cores), N (disks,
# default 20000, the paper's), SEEDS (default 4), TOL (default 0.0025), DURATION (the first
# length of a low-phi run, default 1500 tau-hat; extended up to 8x where not converged).
set -eu
cd "$(dirname "$0")/.."
VIBRO=${VIBRO:-build/src/cli/vibro}
WORK=${WORK:-build/fig3}
OUT=${OUT:-media/fig3.png}
JOBS=${JOBS:-$(nproc)}
N=${N:-20000}
SEEDS=${SEEDS:-4}
TOL=${TOL:-0.0025}
DURATION=${DURATION:-1500}
PY=/usr/bin/python3   # Debian's python3 with python3-matplotlib and python3-h5py
TAUS="inf 100 10"

[ -x "$VIBRO" ] || { echo "fig3.sh: $VIBRO not found; build first (./setup.sh build)" >&2; exit 2; }
mkdir -p "$WORK" "$(dirname "$OUT")"

theory=""
for t in $TAUS; do
  "$VIBRO" theory --phi 0.005:0.85:0.0025 --tau-s "$t" --alpha 0.95 --delta 0.025 --gamma 0.01 \
    -o "$WORK/theory_tau$t.h5" --force --quiet > /dev/null
  theory="$theory $WORK/theory_tau$t.h5"
done

sims=""
if [ "${1:-}" != "--theory-only" ]; then
  trans=""
  for t in $TAUS; do
    # exit status 0 (done) or 1 (a run failed: the table says which); continue on 1
    "$VIBRO" transition scenes/fig3_cg.cfg --set cg.N="$N" --set cg.tau_s="$t" --set run.duration="$DURATION" \
      --vary cg.phi=0.05:0.30 --seeds "$SEEDS" --tol "$TOL" -j "$JOBS" -o "$WORK/transition_N${N}_tau$t.h5" \
      --json > "$WORK/transition_N${N}_tau$t.json" || [ $? -eq 1 ]
    trans="$trans $WORK/transition_N${N}_tau$t.h5"
  done
  # high phi: fast relaxation, many collisions: shorter runs, independent seeds
  "$VIBRO" sweep scenes/fig3_cg.cfg --set cg.N="$N" --vary cg.phi=0.35:0.80:0.05 --vary cg.tau_s=inf,100,10 \
    --seeds "$SEEDS" --set run.duration=400 -j "$JOBS" -o "$WORK/fig3_high_N$N.h5" --force
  sims="--sweep $WORK/fig3_high_N$N.h5 --transition $trans"
fi

# shellcheck disable=SC2086
"$PY" tools/fig3.py --theory $theory $sims -o "$OUT"
