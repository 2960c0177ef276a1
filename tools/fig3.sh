#!/bin/sh
# Regenerate media/fig3.png, the paper's Fig. 3: T_ss(phi) of the coarse-grained model
# (N = 20000, Delta = 0.025, gamma = 0.01, alpha = 0.95) for tau_s = inf, 100 and 10, against the
# kinetic theory (stable and unstable branches, mean-free-path phi_c), with a semi-log inset.
#
#   tools/fig3.sh                 theory + simulations (69 cg runs, about 11 minutes on 2 shared cores)
#   tools/fig3.sh --theory-only   the theory curves alone (a second)
#
# Environment: VIBRO (default build/src/cli/vibro), WORK (default build/fig3: intermediate HDF5
# files), OUT (default media/fig3.png), JOBS (parallel runs, default: all cores).
set -eu
cd "$(dirname "$0")/.."
VIBRO=${VIBRO:-build/src/cli/vibro}
WORK=${WORK:-build/fig3}
OUT=${OUT:-media/fig3.png}
JOBS=${JOBS:-$(nproc)}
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

sweeps=""
if [ "${1:-}" != "--theory-only" ]; then
  # Low phi: slow relaxation near the transitions (1/|dG/dT| up to a few hundred tau-hat), few
  # collisions: long runs. High phi: fast relaxation, many collisions: shorter runs.
  "$VIBRO" sweep scenes/fig3_cg.cfg --vary cg.phi=0.06:0.30:0.02 --vary cg.tau_s=inf,100,10 \
    --set run.duration=1500 -j "$JOBS" -o "$WORK/fig3_low.h5" --force
  "$VIBRO" sweep scenes/fig3_cg.cfg --vary cg.phi=0.35:0.80:0.05 --vary cg.tau_s=inf,100,10 \
    --set run.duration=300 -j "$JOBS" -o "$WORK/fig3_high.h5" --force
  sweeps="--sweep $WORK/fig3_low.h5 $WORK/fig3_high.h5"
fi

# shellcheck disable=SC2086
"$PY" tools/fig3.py --theory $theory $sweeps -o "$OUT"
