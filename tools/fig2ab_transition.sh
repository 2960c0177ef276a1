#!/bin/sh
# Regenerate media/fig2ab_transition.png, the paper's Fig. 2a/2b at the real steel stiffness
# (E = 200 GPa): one `vibro transition` scan of dem.phi per (h, A) path point of the DEM cell
# (scenes/fig2_dem.cfg: N = 1000 steel beads, e = 0.9, mu = 0.3, dt = t_c / 30, free-flight
# skipping on), hot starts (dem.v0 = 1 sigma f) and cold starts (dem.v0 = 0.02 sigma f), SEEDS
# seeds each, phi_c to +- TOL, runs of DURATION drive periods ended early once absorbed and
# doubled up to MAXEXT times while not converged; the order classified by the transition protocol
# (README "Locating the transition"). tools/fig2ab.sh is the former fixed-grid version at
# E = 1e8 Pa. Results: docs/fig2.md.
#
#   tools/fig2ab_transition.sh                 every path point in POINTS, then the figure
#   tools/fig2ab_transition.sh --plot          the figure from the scan tables in $DATA alone
#
# After each scan its table (every run, every value, the verdict; a few kB) is written to
# $DATA/NAME.csv (tools/transition_csv.py), which is what survives the build directory: the
# figure is drawn from these CSVs (tools/fig2ab_transition.py), so it holds every scan ever
# exported there for this CONTACT and N, not only the ones of this invocation.
# Each scan is resumable: run the script again after an interruption and it continues (finished
# runs are reused; the run files are in $WORK). Environment: VIBRO (default build/src/cli/vibro),
# WORK (default build/fig2ab_t), DATA (default docs/data/fig2ab_transition), OUT (default
# media/fig2ab_transition.png; media/fig2ab_transition_lammps.png with CONTACT=lammps,
# media/fig2ab_transition_N<N>.png for another N), JOBS (default: all cores), SEEDS (default 4),
# TOL (default 0.0125), COARSE (default 5), DURATION (default 400), MAXEXT (default 2), E (default
# 2e11 Pa), N (default 1000), CONTACT (vibro, the default, or lammps: dem.contact, the
# LAMMPS-equivalent contact mode of docs/dem_lammps.md; scans named NAME_lammps), POINTS (default:
# the ten path points of docs/fig2.md, five amplitudes per path, h:A:phi_min:phi_max, run in this
# order; about 2-3 hours on 2 shared cores; with CONTACT=lammps the paper's four points). The
# TOL=0.005 rows of docs/fig2.md rerun single points with POINTS and TOL set (tables
# NAME_tol0005.csv; the figure draws the finest TOL of each point); the finite-size rows
# N=2000 with POINTS narrowed around the N = 1000 phi_c (and COARSE to match).
set -eu
cd "$(dirname "$0")/.."
VIBRO=${VIBRO:-build/src/cli/vibro}
WORK=${WORK:-build/fig2ab_t}
DATA=${DATA:-docs/data/fig2ab_transition}
JOBS=${JOBS:-$(nproc)}
SEEDS=${SEEDS:-4}
TOL=${TOL:-0.0125}
COARSE=${COARSE:-5}
DURATION=${DURATION:-400}
MAXEXT=${MAXEXT:-2}
E=${E:-2e11}
N=${N:-1000}
CONTACT=${CONTACT:-vibro}
case "$CONTACT" in
vibro)
  POINTS=${POINTS:-"1.88:0.08:0.2:0.45 1.88:0.09:0.2:0.45 1.88:0.105:0.2:0.4 1.88:0.121:0.15:0.35 1.88:0.14:0.15:0.35
1.63:0.095:0.2:0.4 1.63:0.105:0.2:0.4 1.63:0.121:0.3:0.5 1.63:0.13:0.3:0.55 1.63:0.14:0.3:0.55"} ;;
lammps)
  POINTS=${POINTS:-"1.88:0.105:0.2:0.4 1.88:0.121:0.15:0.35 1.63:0.105:0.2:0.4 1.63:0.121:0.3:0.5"} ;;
*) echo "fig2ab_transition.sh: CONTACT=$CONTACT: must be vibro or lammps (dem.contact)" >&2; exit 2 ;;
esac
if [ -z "${OUT:-}" ]; then
  OUT=media/fig2ab_transition.png
  [ "$CONTACT" = vibro ] || OUT=media/fig2ab_transition_$CONTACT.png
  [ "$N" = 1000 ] || OUT=media/fig2ab_transition_N$N.png
fi
PY=/usr/bin/python3   # Debian's python3 with python3-matplotlib and python3-h5py
SCENE=scenes/fig2_dem.cfg

[ -x "$VIBRO" ] || { echo "fig2ab_transition.sh: $VIBRO not found; build first (./setup.sh build)" >&2; exit 2; }
mkdir -p "$WORK" "$DATA" "$(dirname "$OUT")"
COMMIT=$(git rev-parse --short HEAD 2>/dev/null || echo unknown)
git diff --quiet HEAD -- src 2>/dev/null || COMMIT="$COMMIT (src modified)"

# name H A: the scan's table stem in $DATA, h<digits>_A<digits>[_N<n>][_lammps][_tol<digits>]
# (what fig2ab_transition.py parses); the run files of every TOL are one scan in $WORK (a finer
# TOL continues it), so the coarser table stays beside the finer one
name() {
  s="h$(echo "$1" | tr -d .)_A$(echo "$2" | tr -d .)"
  [ "$N" = 1000 ] || s="${s}_N$N"
  [ "$CONTACT" = vibro ] || s="${s}_$CONTACT"
  echo "$s"
}
tolname() {
  if [ "$TOL" = 0.0125 ]; then echo "$1"; else echo "${1}_tol$(echo "$TOL" | tr -d .)"; fi
}

# scan H A PHI_MIN PHI_MAX: one transition scan into $WORK/NAME.h5 (and NAME.json, NAME.png)
scan() {
  n=$(name "$1" "$2")
  rc=0
  set -- transition "$SCENE" --vary dem.phi="$3:$4" --set dem.E="$E" --set dem.N="$N" \
    --set dem.h="$1" --set dem.A="$2" --set run.duration="$DURATION" --seeds "$SEEDS" --tol "$TOL" \
    --coarse "$COARSE" --cold dem.v0=0.02 --max-extend "$MAXEXT"
  # (a run's scene, hence the scan's fingerprint, is the same whatever the order of the --set)
  [ "$CONTACT" = vibro ] || set -- "$@" --set dem.contact="$CONTACT"
  "$VIBRO" "$@" -j "$JOBS" -o "$WORK/$n.h5" --json > "$WORK/$n.json" || rc=$?
  # exit 1: a run failed (the table says which); the scan's other results stand
  [ "$rc" -le 1 ] || exit "$rc"
  t=$(tolname "$n")
  "$PY" tools/transition_csv.py "$WORK/$n.h5" -o "$DATA/$t.csv" \
    --made-by "tools/fig2ab_transition.sh (commit $COMMIT, $(date -u +%Y-%m-%d)): vibro $*" \
    --made-by "N = $N, E = $E Pa, contact $CONTACT, seeds $SEEDS per value and start, runs of $DURATION periods doubled up to $MAXEXT times, tol $TOL"
  "$PY" tools/transition_plot.py "$DATA/$t.csv" -o "$WORK/$t.png"
  echo "fig2ab_transition.sh: $n done (exit $rc)"
}

if [ "${1:-}" != "--plot" ]; then
  for p in $POINTS; do
    # shellcheck disable=SC2046
    scan $(echo "$p" | tr : ' ')
  done
fi

"$PY" tools/fig2ab_transition.py "$DATA" --contact "$CONTACT" --N "$N" --reference -o "$OUT"
