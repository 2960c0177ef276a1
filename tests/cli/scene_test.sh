#!/usr/bin/env bash
# Command-line tests of scene loading and validation (issue 16: integers beyond 32 bits, files
# that are not scenes, conditions the engines found only after the output existed).
# usage: scene_test.sh VIBRO CASE
set -u
vibro=$1
case_name=$2
source "$(dirname "$0")/lib.sh" scene
expect_empty_dir() { # the output directory does not exist or is empty
  if [ -d "$1" ] && [ -n "$(ls -A "$1")" ]; then echo "FAIL: files were written in $1: $(ls -A "$1")"; fail=1; fi
}

case "$case_name" in
  int64)
    # 2^32 + 2000 ran N = 2000; 2^32 ran seed 0; 3000000000 was refused as -1294967296
    printf 'engine = "cg";\nrun = { duration = 1.0; };\ncg = { N = 4294969296; };\n' > n.cfg
    expect_status 2 "$vibro" run n.cfg -o o1 --quiet
    expect_err "n.cfg:3: cg.N = 4294969296: must be an integer in [2, 1000000] (unit: disks)"
    expect_empty_dir o1
    printf 'engine = "cg";\nrun = { duration = 1.0; seed = 4294967296; };\n' > s.cfg
    expect_status 2 "$vibro" run s.cfg -o o2 --quiet
    expect_err "s.cfg:2: run.seed = 4294967296: must be an integer in [0, 4294967295]"
    expect_empty_dir o2
    # a seed >= 2^31 runs, and its run resumes: /scene/text keeps it (written with libconfig's L)
    printf 'engine = "cg";\nrun = { duration = 20.0; seed = 3000000000; };\ncg = { N = 200; phi = 0.3; };\noutput = { hdf5 = "s.h5"; checkpoint = true; };\n' > big.cfg
    expect_status 0 "$vibro" run big.cfg -o a --quiet --json
    expect_out '"seed":3000000000,'
    expect_status 0 "$vibro" run --resume a/s.h5 -o a --quiet --json --set run.duration=40
    expect_out '"seed":3000000000,'
    expect_out '"t_end":40,'
    # and gives what a straight run of 40 gives
    sed 's/duration = 20.0/duration = 40.0/; s/ checkpoint = true;//' big.cfg > straight.cfg
    expect_status 0 "$vibro" run straight.cfg -o b --quiet
    for obj in /timeseries/T /timeseries/collisions; do
      h5diff a/s.h5 b/s.h5 $obj $obj > /dev/null || { echo "FAIL: $obj differs between the resumed and the straight run"; fail=1; }
    done
    ;;
  not_a_file)
    # a FIFO blocked forever; a directory gave libconfig's "input in flex scanner failed"
    mkfifo fifo.cfg
    expect_status 2 timeout 60 "$vibro" run fifo.cfg -o o1
    expect_err "fifo.cfg: not a regular file (a FIFO); a scene must be a libconfig text file"
    mkdir dir.cfg
    expect_status 2 "$vibro" run dir.cfg -o o2
    expect_err "dir.cfg: not a regular file (a directory)"
    expect_status 2 "$vibro" run /dev/null -o o3
    expect_err "/dev/null: not a regular file (a device)"
    # 80 000 unknown keys (1.4 MB) took 103 s to refuse
    { echo 'engine = "cg";'; echo 'cg = {'; seq -f '  unknown_key_%.0f = 1;' 1 80000; echo '};'; } > keys.cfg
    expect_status 2 timeout 60 "$vibro" run keys.cfg -o o4
    expect_err "bytes: a scene may be at most 262144 bytes"
    { echo 'engine = "cg";'; echo 'cg = {'; seq -f '  unknown_key_%.0f = 1;' 1 5000; echo '};'; } > keys5k.cfg
    expect_status 2 timeout 60 "$vibro" run keys5k.cfg -o o5
    expect_err "keys5k.cfg: 5003 settings and list elements: a scene may have at most 500"
    { echo 'engine = "cg";'; echo 'cg = {'; seq -f '  unknown_key_%.0f = 1;' 1 450; echo '};'; } > keys450.cfg
    expect_status 2 timeout 60 "$vibro" run keys450.cfg -o o6
    expect_err "keys450.cfg:3: cg.unknown_key_1: unknown key"
    expect_err "... and 386 more errors"
    for d in o1 o2 o3 o4 o5 o6; do expect_empty_dir $d; done
    ;;
  engine_limits)
    # refused before any file exists (they left a 'failed' results file, or hung)
    R='run = { duration = 0.1; sample_dt = 0.1; };'
    refuse() { # refuse NAME SECTION-TEXT EXPECTED-MESSAGE
      printf 'engine = "%s";\n%s\n%s\noutput = { hdf5 = "r.h5"; };\n' "$1" "$R" "$2" > "$3.cfg"
      expect_status 2 timeout 120 "$vibro" run "$3.cfg" -o "out_$3" --quiet
      expect_err "$4"
      expect_empty_dir "out_$3"
    }
    for n in 13 16 20; do refuse cg "cg = { N = $n; phi = 0.8; };" cg$n "cg.phi = 0.8 with cg.N = $n: must be at most 0.785398 for this N"; done
    refuse cg "cg = { N = 100; phi = 1e-11; };" cgdilute "cg.phi = 1e-11: must be a number in [0.001, 0.8]"
    refuse cg "cg = { N = 100; phi = 1e-320; };" cgsub "must be a number in [0.001, 0.8]"
    refuse dem "dem = { N = 100; f = 1e-300; };" demf "dem.f = 1e-300 Hz with dem.A = 0.105 sigma: the time step t_c / dem.dt_per_tc gives inf steps per drive period"
    refuse dem "dem = { N = 100; A = 1e-300; };" demA "steps per drive period"
    refuse dem "dem = { N = 100; phi = 1e-9; };" demphi "dem.phi = 1e-09: must be a number in [0.01, 0.8]"
    refuse dem "dem = { N = 100; sigma = 1e-300; };" demsigma "a grain-grain contact lasts t_c ="
    # what the old lattices could not build now runs: 64 and 100 disks at 0.8, 20 at 0.75
    for c in "N = 64; phi = 0.8;" "N = 100; phi = 0.8;" "N = 20; phi = 0.75;"; do
      printf 'engine = "cg";\n%s\ncg = { %s };\noutput = { hdf5 = "r.h5"; };\n' "$R" "$c" > ok.cfg
      expect_status 0 "$vibro" run ok.cfg -o ok --quiet --force
    done
    # memory: 1e8 grains need about 82 GB (with the free-flight scheduler of dem.skip)
    mem_kb=$(awk '/MemTotal/ {print $2}' /proc/meminfo)
    if [ "$mem_kb" -lt 60000000 ]; then
      refuse dem "dem = { N = 100000000; phase = false; };" dembig "the run needs about 83.6 GB of memory (estimated from the measured bytes per grain), more than this machine's"
    else
      echo "skipped: the 1e8-grain memory refusal (this machine has $mem_kb kB)"
    fi
    # with dem.phase (the default) the phase tracker's history and its copy in a checkpoint add
    # 16 kB per grain: 2e6 grains need about 33.6 GB (the estimate said 1.6 GB before)
    if [ "$mem_kb" -lt 30000000 ]; then
      refuse dem "dem = { N = 2000000; };" demphase "GB of memory (estimated from the measured bytes per grain), more than this machine's"
    else
      echo "skipped: the 2e6-grain memory refusal with dem.phase (this machine has $mem_kb kB)"
    fi
    # more threads than cores: said, and the run uses the cores (the stepped engine: dem.skip
    # runs on one thread)
    printf 'engine = "dem";\n%s\nrun = { threads = 1024; };\ndem = { N = 200; skip = false; };\noutput = { hdf5 = "none"; };\n' "$R" > thr.cfg
    sed -i 's/^run = { threads = 1024; };$//; s/^run = { duration = 0.1; sample_dt = 0.1; };$/run = { duration = 0.1; sample_dt = 0.1; threads = 1024; };/' thr.cfg
    expect_status 0 timeout 120 "$vibro" run thr.cfg --quiet --json
    expect_err "run.threads = 1024: more than the $(nproc) cores of this machine; the run uses $(nproc)"
    expect_out "\"threads\":$(nproc),"
    ;;
  *)
    echo "unknown case $case_name"; exit 2 ;;
esac
exit $fail
