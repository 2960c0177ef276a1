#!/bin/sh
# vibro's LAMMPS contact mode against lmp from a state inside a run (docs/dem_lammps.md, "The law
# inside the collapse"): dem_lammps_state runs the cell (h, A, phi, N, seed; default steel,
# t_c/30) PERIODS whole drive periods in the LAMMPS mode, clears its contact histories and writes
# the state; vibro continues it, and lmp runs it twice with in.vibro_T: as written, and with every
# position, velocity and spin moved by one ulp up or down at random. tools/lammps_restart.py
# prints, every EVERY steps, how far vibro is from lmp and how far lmp is from itself.
#
#   tools/lammps_restart.sh 1.88:0.105:0.2 1 25        # POINT SEED PERIODS [STEPS]
#
# STEPS (default two periods) after the state, frames every spp / 16 steps (a divisor of
# in.vibro_T's start, spp / 4; dt_per_tc is raised from 30 by less than 1e-3 where needed). Environment: N (default 1000), NICE (default 10),
# STATE, LMP, WORK (default build/lammps_restart). Cost: two lmp runs of STEPS steps (about 6 s
# of CPU each for two periods at N = 1000).
set -eu
cd "$(dirname "$0")/.."
[ $# -ge 3 ] || { echo "usage: tools/lammps_restart.sh H:A:PHI SEED PERIODS [STEPS]" >&2; exit 2; }
STATE=${STATE:-build/tests/bench/dem_lammps_state}
LMP=${LMP:-/usr/bin/lmp}
WORK=${WORK:-build/lammps_restart}
N=${N:-1000}
NICE=${NICE:-10}
[ -x "$STATE" ] || { echo "lammps_restart.sh: build first (./setup.sh build)" >&2; exit 2; }
[ -x "$LMP" ] || { echo "lammps_restart.sh: $LMP not found (Debian package lammps)" >&2; exit 2; }
h=${1%%:*}; rest=${1#*:}; A=${rest%%:*}; phi=${rest#*:}; seed=$2; periods=$3
SIGMA=2.5e-3 F=53.0
calc() { awk "BEGIN { printf \"%.17g\", $1 }"; }
mkdir -p "$WORK"
tag="h${h}_A${A}_phi${phi}_s${seed}_N${N}_t${periods}"
nsteps=${4:-}
# steps per period a multiple of 16 (frames every spp / 16 steps): raise dt_per_tc from t_c/30 by
# about one step per period at a time, as tools/lammps_validate.sh does for a multiple of 4
dtpc=30
for try in $(seq 1 40); do
  set -- $("$STATE" /dev/null $N $phi $h $A $seed 1.0 $dtpc)
  [ $(($2 % 16)) = 0 ] && break
  dtpc=$(calc "$dtpc * (1 + 1.0 / $2)")
done
spp=$2
[ $((spp % 16)) = 0 ] || { echo "lammps_restart.sh: no dt_per_tc near 30 gives a multiple of 16 steps per period" >&2; exit 1; }
steps=${nsteps:-$((2 * spp))}
every=$((spp / 16))
set -- $(nice -n "$NICE" "$STATE" "$WORK/$tag.data" $N $phi $h $A $seed 1.0 $dtpc 200e9 lammps $periods \
  "$WORK/$tag.vibro" $every $((steps / every)))
dt=$1
/usr/bin/python3 tools/lammps_restart.py perturb "$WORK/$tag.data" "$WORK/${tag}_ulp.data"
for v in "" _ulp; do
  nice -n "$NICE" env OMP_NUM_THREADS=1 "$LMP" -nocite -screen none -log "$WORK/$tag$v.log" -in tests/bench/lammps/in.vibro_T \
    -var model tests/bench/lammps/model.lmp -var data "$WORK/$tag$v.data" -var E 200e9 -var nu 0.3 -var e 0.9 -var mu 0.3 \
    -var zlo "$(calc "-$A * $SIGMA")" -var zhi "$(calc "($h - $A) * $SIGMA")" \
    -var A "$(calc "$A * $SIGMA")" -var T "$(calc "1 / $F")" -var g 9.81 -var dt $dt \
    -var skin "$(calc "0.1 * $SIGMA")" -var every $((spp / 4)) -var steps $((every * (steps / every))) \
    -var start $((spp / 4)) -var dump "$WORK/$tag$v.dump" -var dumpevery $every
done
/usr/bin/python3 tools/lammps_restart.py compare "$WORK/$tag.data" "$WORK/$tag.vibro" "$WORK/$tag.dump" "$WORK/${tag}_ulp.dump" $SIGMA
