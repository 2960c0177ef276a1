#!/bin/sh
# Regenerate media/fig2c.png, the synchronization map of the paper's Fig. 2c: s(A, h) and c(A, h)
# of isolated grains between the vibrating plates (vibro syncmap, DEM grain-plate contact law,
# default steel material), on A = 0.02:0.2:0.01, h = 1.2:1.95:0.05, with the Fig. 2a/2b paths
# (h = 1.88 and 1.63) marked.
#
#   tools/fig2c.sh                    the map (512 grains per point) and the figure
#   tools/fig2c.sh --set dem.e_gw=0.7 extra options are passed to vibro syncmap
#
# Environment: VIBRO (default build/src/cli/vibro), WORK (default build/fig2c: the HDF5 table),
# OUT (default media/fig2c.png).
set -eu
cd "$(dirname "$0")/.."
VIBRO=${VIBRO:-build/src/cli/vibro}
WORK=${WORK:-build/fig2c}
OUT=${OUT:-media/fig2c.png}
PY=/usr/bin/python3   # Debian's python3 with python3-matplotlib and python3-h5py

[ -x "$VIBRO" ] || { echo "fig2c.sh: $VIBRO not found; build first (./setup.sh build)" >&2; exit 2; }
mkdir -p "$WORK" "$(dirname "$OUT")"
"$VIBRO" syncmap --A 0.02:0.2:0.01 --h 1.2:1.95:0.05 --grains 512 --periods 200 \
  -o "$WORK/syncmap.h5" --force "$@" > "$WORK/syncmap.txt"
"$PY" tools/fig2c.py "$WORK/syncmap.h5" -o "$OUT"
