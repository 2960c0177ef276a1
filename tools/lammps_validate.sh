#!/bin/sh
# vibro's DEM (default and LAMMPS contact modes) beside Debian's LAMMPS on the same cells: the
# same initial state (vibro's, written as a LAMMPS data file by dem_lammps_state), default
# steel, dt = t_c/30, N grains, SEEDS seeds, PERIODS drive periods, T sampled every quarter
# period; tools/lammps_validate.py prints T over periods 51-100 and 101-200, absorbing times and
# the absorbing decay per period (mean +- standard error over the seeds).
#
#   tools/lammps_validate.sh                      # the table of docs/dem_lammps.md
#   POINTS="1.88:0.105:0.3" SEEDS="1 2" PERIODS=100 N=1000 tools/lammps_validate.sh
#
# E (default 200e9 Pa): Young's modulus of all three codes. NOLMP=1: vibro only (no LAMMPS runs).
# DTPC (default 30): steps per contact time t_c (dem.dt_per_tc) of all three codes; raised by
# less than 1e-4 where needed so that a drive period is a multiple of 4 steps (below).
# Environment: NICE (default 10: niceness of the runs), VIBRO, STATE (dem_lammps_state), LMP
# (default /usr/bin/lmp), WORK (default build/lammps_validate); runs already in WORK are
# reused (delete them to redo).
# LAMMPS' plates move as lo + A (1 - cos 2 pi (n - n0) / spp) with lo = -A, n0 the step at which
# fix wall/gran is defined; in.vibro_T sets the step to n0 + spp / 4 right after, so its single
# run starts where vibro's A sin(2 pi t) stands at t = 0. (A frozen quarter period in a first
# run command, as this script once did, makes fix wall/gran convert its tsuji restitution a
# second time: 20 times the plate damping. ctest test_lammps.pipeline checks this start.)
# Order: seed by seed (all points at the first seed, then the next), so that a partial run
# already gives a table over every point; runs whose output exists are skipped, so the script
# resumes where it was stopped (a killed lmp run has no "Loop time" in its log and is redone).
# Cost (docs/dem_lammps.md): lmp ~3.8e7 grain-steps per CPU-second, about 240 CPU-s per
# 200-period run at N = 1000 and steel; the full table is 15 lmp runs (about 1 core-hour) plus
# 30 vibro runs, which skip free flight and cost a tenth of that.
set -eu
cd "$(dirname "$0")/.."
VIBRO=${VIBRO:-build/src/cli/vibro}
STATE=${STATE:-build/tests/bench/dem_lammps_state}
LMP=${LMP:-/usr/bin/lmp}
WORK=${WORK:-build/lammps_validate}
POINTS=${POINTS:-"1.88:0.105:0.2 1.88:0.105:0.3 1.88:0.105:0.4 1.63:0.121:0.3 1.63:0.121:0.5"}
SEEDS=${SEEDS:-"1 2 3"}
PERIODS=${PERIODS:-200}
N=${N:-1000}
DTPC=${DTPC:-30}
E=${E:-200e9}
NICE=${NICE:-10}
[ -x "$VIBRO" ] && [ -x "$STATE" ] || { echo "lammps_validate.sh: build first (./setup.sh build)" >&2; exit 2; }
NOLMP=${NOLMP:-0}
[ "$NOLMP" = 1 ] || [ -x "$LMP" ] || { echo "lammps_validate.sh: $LMP not found (Debian package lammps)" >&2; exit 2; }
mkdir -p "$WORK"
SIGMA=2.5e-3 F=53.0 V0=1.0
calc() { awk "BEGIN { printf \"%.17g\", $1 }"; }
for s in $SEEDS; do
  for pt in $POINTS; do
    h=${pt%%:*}; rest=${pt#*:}; A=${rest%%:*}; phi=${rest#*:}
    tag="h${h}_A${A}_phi${phi}_s${s}_N${N}_P${PERIODS}_dt$DTPC$( [ "$E" = 200e9 ] || echo "_E$E")"
    # steps per period a multiple of 4 (the quarter-period start of in.vibro_T): raise dt_per_tc
    # by about one step per period at a time
    dtpc=$DTPC
    for try in 1 2 3 4 5 6; do
      set -- $("$STATE" /dev/null $N $phi $h $A $s $V0 $dtpc $E)
      [ $(($2 % 4)) = 0 ] && break
      dtpc=$(calc "$dtpc * (1 + 1.0 / $2)")
    done
    [ $(($2 % 4)) = 0 ] || { echo "lammps_validate.sh: no dt_per_tc near $DTPC gives a multiple of 4 steps per period" >&2; exit 1; }
    for mode in vibro lammps; do
      out="$WORK/${mode}_$tag.h5"
      [ -s "$out" ] && continue
      nice -n "$NICE" "$VIBRO" run scenes/dem_active.cfg --set run.label="${mode}_$tag" --set dem.N=$N --set dem.h=$h \
        --set dem.A=$A --set dem.phi=$phi --set run.seed=$s --set run.duration=$PERIODS --set run.sample_dt=0.25 \
        --set dem.phase=false --set run.threads=1 --set dem.dt_per_tc=$dtpc --set dem.E=$E --set dem.contact=\"$mode\" \
        --set output.hdf5=\"${mode}_$tag.h5\" -o "$WORK" --force --quiet
    done
    log="$WORK/lmp_$tag.log"
    if [ "$NOLMP" != 1 ] && ! grep -q "Loop time" "$log" 2>/dev/null; then
      data="$WORK/lmp_$tag.data"
      set -- $("$STATE" "$data" $N $phi $h $A $s $V0 $dtpc $E)
      dt=$1 spp=$2
      nice -n "$NICE" env OMP_NUM_THREADS=1 "$LMP" -nocite -screen none -log "$log" -in tests/bench/lammps/in.vibro_T \
        -var model tests/bench/lammps/model.lmp -var data "$data" -var E $E -var nu 0.3 -var e 0.9 -var mu 0.3 \
        -var zlo "$(calc "-$A * $SIGMA")" -var zhi "$(calc "($h - $A) * $SIGMA")" \
        -var A "$(calc "$A * $SIGMA")" -var T "$(calc "1 / $F")" -var g 9.81 -var dt $dt \
        -var skin "$(calc "0.1 * $SIGMA")" -var every $((spp / 4)) -var steps $((spp * PERIODS)) \
        -var start $((spp / 4))
      rm -f "$data"
      echo "$spp $((spp / 4))" > "$WORK/lmp_$tag.spp"
    fi
  done
done
/usr/bin/python3 tools/lammps_validate.py "$WORK" "$POINTS" "$SEEDS" $SIGMA $F "_N${N}_P${PERIODS}_dt$DTPC$( [ "$E" = 200e9 ] || echo "_E$E")"
