#!/usr/bin/env bash
# Command-line tests of `vibro theory` and `vibro sweep` (label cli): output formats, the HDF5
# table, bad options (exit 2, nothing written), parallel sweeps, Ctrl-C saving finished points.
# usage: cli_theory_test.sh VIBRO CASE
set -u
vibro=$1
case_name=$2
work=$(mktemp -d /tmp/vibro-theory-cli-XXXXXX)
trap 'rm -rf "$work"' EXIT
cd "$work"
fail=0
run() { "$@" >out.txt 2>err.txt; echo $?; }
want() { # want WANT GOT WHAT
  if [ "$1" -ne "$2" ]; then echo "FAIL: $3 exited $2, expected $1"; cat err.txt; fail=1; fi
}
has() { # has FILE TEXT
  if ! grep -qF -- "$2" "$1"; then echo "FAIL: $1 lacks: $2"; echo "--- $1:"; head -20 "$1"; fail=1; fi
}
nothing_written() {
  local extra
  extra=$(ls -A | grep -vE '^(out.txt|err.txt|.*\.cfg)$' || true)
  if [ -n "$extra" ]; then echo "FAIL: files were written: $extra"; fail=1; fi
}

case $case_name in
theory_tsv)
  # 0.05:0.8:0.01 is 76 points; tau_s = 10 has T = 0 everywhere and two positive roots above
  # phi* = 0.1885 (62 points from 0.19), plus the saddle-node row: 76 + 2*62 + 2 rows.
  want 0 "$(run "$vibro" theory --phi 0.05:0.8:0.01 --tau-s 10 --tsv)" "theory --tsv"
  has out.txt $'phi\tT\tstability\tdGdT\tbranch\tomega\tdbar'
  has out.txt "# phi_star = 0.1885"
  has out.txt "# phi_c_mfp = 0.0949"
  rows=$(grep -cvE '^(#|phi)' out.txt)
  [ "$rows" -eq $((76 + 2 * 62 + 2)) ] || { echo "FAIL: $rows rows"; fail=1; }
  [ "$(grep -c marginal out.txt)" -eq 1 ] || { echo "FAIL: no single marginal row"; fail=1; }
  ;;
theory_json)
  want 0 "$(run "$vibro" theory --phi 0.3 --tau-s inf --json)" "theory --json"
  [ "$(wc -l < out.txt)" -eq 1 ] || { echo "FAIL: JSON is not one line"; fail=1; }
  has out.txt '"phi_c_mfp":0.0949'
  has out.txt '"phi_star":null'
  has out.txt '"stability":"stable"'
  has out.txt '"absorbing":false'
  ;;
theory_hdf5)
  want 0 "$(run "$vibro" theory --phi 0.1:0.5:0.1 --tau-s 100 -o th.h5 --quiet)" "theory -o"
  [ -s th.h5 ] || { echo "FAIL: th.h5 missing"; fail=1; }
  ls th.h5.tmp-* >/dev/null 2>&1 && { echo "FAIL: temporary file left"; fail=1; }
  want 2 "$(run "$vibro" theory -o th.h5)" "theory -o existing"
  has err.txt "use --force"
  want 0 "$(run "$vibro" theory -o th.h5 --force --quiet)" "theory -o --force"
  ;;
theory_bad_options)
  want 2 "$(run "$vibro" theory --alpha 1.3 --phi 0.5:0.4:0.01 --tau-s -2 --gamma abc --delta 0.1 --bogus -o t.h5)" "bad options"
  has err.txt "--alpha 1.3: must be in [0, 1] (coefficient of restitution, dimensionless)"
  has err.txt "--phi 0.5:0.4:0.01: last value 0.4 must be in [0.5, 0.9069)"
  has err.txt "--tau-s -2: must be in [0, inf] (synchronization time, tau-hat"
  has err.txt "--gamma abc: not a number"
  has err.txt "--bogus: unknown option"
  nothing_written
  want 2 "$(run "$vibro" theory --json --tsv)" "--json --tsv"
  want 2 "$(run "$vibro" theory --phi 0.93)" "phi above close packing"
  has err.txt "(0, 0.9069)"
  want 2 "$(run "$vibro" theory --alpha 1 --gamma 0 --delta 0)" "G = 0 for every T"
  has err.txt "G = 0 for every T"
  want 0 "$(run "$vibro" theory --help)" "theory --help"
  has out.txt "usage: vibro theory"
  nothing_written
  ;;
sweep_theory)
  printf 'engine = "theory";\ntheory = { phi_min = 0.3; phi_max = 0.3; tau_s = "inf"; };\n' > pt.cfg
  want 0 "$(run "$vibro" sweep pt.cfg --vary theory.phi_min=0.2:0.4:0.1 --vary theory.tau_s=inf,10 \
             --set theory.phi_max=0.85 -j 2 -o sw.h5 --json)" "sweep"
  [ -s sw.h5 ] || { echo "FAIL: sw.h5 missing"; fail=1; }
  [ -e sw.h5.runs ] && { echo "FAIL: runs directory left behind"; fail=1; }
  has out.txt '"n_points":6'
  has out.txt '"n_done":6'
  has err.txt "vibro sweep: 6/6"
  want 2 "$(run "$vibro" sweep pt.cfg --vary theory.phi_min=0.2:0.4:0.1 --set theory.phi_max=0.85 -o sw.h5)" "sweep existing output"
  has err.txt "use --force"
  ;;
sweep_bad)
  printf 'engine = "theory";\ntheory = { phi_min = 0.3; phi_max = 0.3; };\n' > pt.cfg
  want 2 "$(run "$vibro" sweep pt.cfg --vary theory.aplha=0.5,0.6 -o s.h5)" "sweep unknown key"
  has err.txt "did you mean 'theory.alpha'"
  want 2 "$(run "$vibro" sweep pt.cfg --vary theory.alpha=0.5,1.5 -o s.h5)" "sweep bad value"
  has err.txt "theory.alpha=1.5"
  want 2 "$(run "$vibro" sweep pt.cfg --vary theory.alpha=0.5:0.4:0.1 -j 0 --seeds x)" "sweep bad options"
  has err.txt "need finite A <= B"
  has err.txt "-j 0: must be an integer in [1, 4096]"
  has err.txt "--seeds x: must be an integer"
  nothing_written
  ;;
sweep_interrupt)
  # one quick point, then two that take seconds (a million-point grid each): Ctrl-C after the
  # first has finished saves a one-row table, removes the runs, exits 130
  printf 'engine = "theory";\ntheory = { phi_min = 0.01; phi_max = 0.85; tau_s = 10.0; };\n' > slow.cfg
  : > err.txt # (emptied here: the wait below must not see an earlier command's progress)
  "$vibro" sweep slow.cfg --vary theory.phi_step=0.01,0.000002,0.000003 -j 1 -o sw.h5 >out.txt 2>err.txt &
  pid=$!
  # the signal once the first point is reported done (the sweep's own progress, not a delay)
  while kill -0 $pid 2>/dev/null && ! grep -q "1/3" err.txt 2>/dev/null; do sleep 0.02; done
  kill -INT $pid
  wait $pid
  st=$?
  want 130 "$st" "interrupted sweep"
  [ -s sw.h5 ] || { echo "FAIL: sw.h5 not saved"; fail=1; }
  [ -e sw.h5.runs ] && { echo "FAIL: runs directory left behind"; fail=1; }
  has err.txt "1 ok, 0 failed, interrupted"
  if command -v pgrep >/dev/null; then pgrep -f "$work" >/dev/null && { echo "FAIL: children still running"; fail=1; }; fi
  ;;
*) echo "unknown case $case_name"; exit 2 ;;
esac
exit $fail
