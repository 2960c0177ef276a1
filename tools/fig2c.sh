#!/bin/sh
# Regenerate the synchronization map of the paper's Fig. 2c at the real steel: s(A, h) and c(A, h)
# of isolated grains between the vibrating plates (vibro syncmap: the DEM grain-plate contact law
# and step, grains grouped on heights within 0.02 sigma, the measurement that converges with the
# time step, docs/sync.md), default steel (E = 200 GPa, e_gw = 0.9), on A = 0.02:0.2:0.01,
# h = 1.2:1.95:0.05, with the Fig. 2a/2b paths (h = 1.88 and 1.63) marked:
#   media/fig2c.png            the map at the default step t_c/30
#   $WORK/convergence.txt      the same map at t_c/60 against t_c/30 (tools/sync_map_compare.py)
#   $WORK/path_h*_dt*.txt      the two paths themselves at A = 0.06:0.16:0.005, at t_c/30 and t_c/60
#                              (the isolated-grain labels of docs/fig2.md's T_ss(phi) table)
# With SOFT=1 also the former softened-modulus maps (E = 1e8 Pa, the fixed-grid sweeps of
# tools/fig2ab.sh) at e_gw = 0.9, 0.7 and 0.5: media/fig2c_E1e8.png.
# About 2 + 4 + 1 minutes of CPU at 512 grains (three more maps with SOFT=1).
#
#   tools/fig2c.sh                    the maps (GRAINS grains per point) and the figures
#   tools/fig2c.sh --plot             the figures from the tables already in $WORK
#
# Environment: VIBRO (default build/src/cli/vibro), WORK (default build/fig2c: the HDF5 tables),
# OUT (default media/fig2c.png), OUT_SOFT (default media/fig2c_E1e8.png), JOBS (threads, default 2),
# GRAINS (grains per point, default 512: media/fig2c.png as committed), SOFT (default 0).
set -eu
cd "$(dirname "$0")/.."
VIBRO=${VIBRO:-build/src/cli/vibro}
WORK=${WORK:-build/fig2c}
OUT=${OUT:-media/fig2c.png}
OUT_SOFT=${OUT_SOFT:-media/fig2c_E1e8.png}
JOBS=${JOBS:-2}
GRAINS=${GRAINS:-512}
SOFT=${SOFT:-0}
PY=/usr/bin/python3   # Debian's python3 with python3-matplotlib and python3-h5py
# the amplitudes of the T_ss(phi) scans on each path (tools/fig2ab_transition.sh), marked
PATHS_A="1.88=0.08,0.09,0.105,0.121,0.14;1.63=0.095,0.105,0.121,0.13,0.14"

[ -x "$VIBRO" ] || { echo "fig2c.sh: $VIBRO not found; build first (./setup.sh build)" >&2; exit 2; }
mkdir -p "$WORK" "$(dirname "$OUT")" "$(dirname "$OUT_SOFT")"
map() { # output stem, then syncmap options
  stem=$1; shift
  "$VIBRO" syncmap --grains "$GRAINS" --periods 200 -j "$JOBS" --quiet -o "$WORK/$stem.h5" --force "$@" > "$WORK/$stem.txt"
}
if [ "${1:-}" != "--plot" ]; then
  map syncmap --A 0.02:0.2:0.01 --h 1.2:1.95:0.05
  map syncmap_dt60 --A 0.02:0.2:0.01 --h 1.2:1.95:0.05 --set dem.dt_per_tc=60
  for h in 1.88 1.63; do
    map path_h${h}_dt30 --A 0.06:0.16:0.005 --h $h
    map path_h${h}_dt60 --A 0.06:0.16:0.005 --h $h --set dem.dt_per_tc=60
  done
  if [ "$SOFT" = 1 ]; then
    for e in 0.9 0.7 0.5; do map syncmap_E1e8_e$e --A 0.02:0.2:0.01 --h 1.2:1.95:0.05 --set dem.E=1e8 --set dem.e_gw=$e; done
  fi
fi
"$PY" tools/sync_map_compare.py "$WORK/syncmap.h5" "$WORK/syncmap_dt60.h5" | tee "$WORK/convergence.txt"
for h in 1.88 1.63; do
  "$PY" tools/sync_map_compare.py "$WORK/path_h${h}_dt30.h5" "$WORK/path_h${h}_dt60.h5" | tee -a "$WORK/convergence.txt"
done
"$PY" tools/fig2c.py "$WORK/syncmap.h5" --paths-A "$PATHS_A" -o "$OUT"
if [ -f "$WORK/syncmap_E1e8_e0.5.h5" ]; then
  "$PY" tools/fig2c.py "$WORK/syncmap_E1e8_e0.9.h5" "$WORK/syncmap_E1e8_e0.7.h5" "$WORK/syncmap_E1e8_e0.5.h5" \
    --extra "0.115,1.63" -o "$OUT_SOFT"
fi
