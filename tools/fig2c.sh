#!/bin/sh
# Regenerate the synchronization maps of the paper's Fig. 2c: s(A, h) and c(A, h) of isolated
# grains between the vibrating plates (vibro syncmap, the DEM grain-plate contact law), on
# A = 0.02:0.2:0.01, h = 1.2:1.95:0.05, with the Fig. 2a/2b paths (h = 1.88 and 1.63) marked:
#   media/fig2c.png       default steel (E = 200 GPa, e_gw = 0.9)
#   media/fig2c_E1e8.png  the softened modulus of the Fig. 2a/2b sweeps (E = 1e8 Pa) at
#                         e_gw = 0.9 (the sweeps' value), 0.7 and 0.5; star: the control point
#                         A = 0.115, h = 1.63 of tools/fig2ab.sh
# About 4 x 100-200 s of CPU.
#
#   tools/fig2c.sh                    the maps (GRAINS grains per point) and the figures
#   tools/fig2c.sh --plot             the figures from the tables already in $WORK
#
# Environment: VIBRO (default build/src/cli/vibro), WORK (default build/fig2c: the HDF5 tables),
# OUT (default media/fig2c.png), OUT_SOFT (default media/fig2c_E1e8.png), JOBS (threads, default 2),
# GRAINS (grains per point, default 512; both figures as committed: GRAINS=128, see docs/fig2.md).
set -eu
cd "$(dirname "$0")/.."
VIBRO=${VIBRO:-build/src/cli/vibro}
WORK=${WORK:-build/fig2c}
OUT=${OUT:-media/fig2c.png}
OUT_SOFT=${OUT_SOFT:-media/fig2c_E1e8.png}
JOBS=${JOBS:-2}
GRAINS=${GRAINS:-512}
PY=/usr/bin/python3   # Debian's python3 with python3-matplotlib and python3-h5py

[ -x "$VIBRO" ] || { echo "fig2c.sh: $VIBRO not found; build first (./setup.sh build)" >&2; exit 2; }
mkdir -p "$WORK" "$(dirname "$OUT")" "$(dirname "$OUT_SOFT")"
map() { # output stem, then --set options
  stem=$1; shift
  "$VIBRO" syncmap --A 0.02:0.2:0.01 --h 1.2:1.95:0.05 --grains "$GRAINS" --periods 200 -j "$JOBS" --quiet \
    -o "$WORK/$stem.h5" --force "$@" > "$WORK/$stem.txt"
}
if [ "${1:-}" != "--plot" ]; then
  map syncmap
  for e in 0.9 0.7 0.5; do map syncmap_E1e8_e$e --set dem.E=1e8 --set dem.e_gw=$e; done
fi
"$PY" tools/fig2c.py "$WORK/syncmap.h5" -o "$OUT"
"$PY" tools/fig2c.py "$WORK/syncmap_E1e8_e0.9.h5" "$WORK/syncmap_E1e8_e0.7.h5" "$WORK/syncmap_E1e8_e0.5.h5" \
  --extra "0.115,1.63" -o "$OUT_SOFT"
