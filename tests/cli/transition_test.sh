#!/usr/bin/env bash
# Command-line tests of vibro transition (label cli): bad input, the protocol on small cg cases
# with a known answer, and the continuation of an interrupted scan.
# usage: transition_test.sh VIBRO CASE
set -u
vibro=$1
case_name=$2
source "$(dirname "$0")/lib.sh" tr
PY=/usr/bin/python3
# json KEY: a value of the JSON object on the last line of out.txt
json() { "$PY" -c "import json,sys; d=json.loads(open('out.txt').read().strip().splitlines()[-1]); print(d['$1'])"; }
# in_range X LO HI
in_range() { "$PY" -c "import sys; x=float('$1'); sys.exit(0 if $2 <= x <= $3 else 1)"; }

# A small cg layer at the paper's Fig. 3 parameters (Delta = 0.025, gamma = 0.01, alpha = 0.95):
# N = 1000 has no finite-size effect on T(phi) (README, Accuracy); runs of 1000 tau-hat, extended
# up to 8000 where they have not converged (near phi_c the approach takes thousands).
cat > cg.cfg <<'CFG'
engine = "cg";
run = { label = "tr"; duration = 1000.0; sample_dt = 1.0; transient = -1.0; seed = 1; };
cg = { N = 1000; phi = 0.2; alpha = 0.95; delta = 0.025; gamma = 0.01; tau_s = "inf"; T0 = 0.01; };
CFG

case "$case_name" in
transition_bad)
  expect_status 2 "$vibro" transition cg.cfg -o t.h5
  expect_err "--vary KEY=A:B is required"
  expect_status 2 "$vibro" transition cg.cfg --vary cg.phi=0.3:0.1 -o t.h5
  expect_err "need two finite numbers A < B"
  expect_status 2 "$vibro" transition cg.cfg --vary cg.phii=0.1:0.3 -o t.h5
  expect_err "cg.phii"
  expect_status 2 "$vibro" transition cg.cfg --vary cg.phi=0.1:0.95 -o t.h5
  expect_err "cg.phi"
  expect_status 2 "$vibro" transition cg.cfg --vary cg.phi=0.1:0.3 --tol 0.2 -o t.h5
  expect_err "--tol 0.2: must be below half the range"
  expect_status 2 "$vibro" transition cg.cfg --vary cg.phi=0.1:0.3 --seeds 0 --coarse 2 -j 0 -o t.h5
  expect_err "--seeds 0: must be an integer in [1, 64]"
  expect_err "--coarse 2: must be an integer in [3, 1000]"
  expect_err "-j 0: must be an integer"
  expect_status 2 "$vibro" transition cg.cfg --vary cg.phi=0.1:0.3 --cold cg.T0=-1 -o t.h5
  expect_err "cold start"
  [ -z "$(ls | grep -v '^\(out.txt\|err.txt\|cg.cfg\)$')" ] || { echo "FAIL: files were written:"; ls; fail=1; }
  expect_status 0 "$vibro" transition --help
  grep -q "Fisher's exact test" out.txt || { echo "FAIL: --help lacks the protocol"; fail=1; }
  ;;
transition_continuous)
  # tau_s = inf: a continuous transition at the mean-free-path phi_c = 0.0949 (README Fig. 3);
  # the small, short runs put the hot bracket within 0.02 of it (finite N and run length
  # shift it: below phi_c a small system reaches the absorbing state by fluctuation)
  expect_status 0 "$vibro" transition cg.cfg --vary cg.phi=0.05:0.25 --tol 0.01 --coarse 5 --max-extend 3 -o t.h5 --json --quiet
  order=$(json order); pc=$(json phi_c); pe=$(json phi_c_err)
  [ "$order" = "continuous" ] || { echo "FAIL: order '$order', expected continuous"; cat out.txt; fail=1; }
  in_range "$pc" 0.075 0.115 || { echo "FAIL: phi_c = $pc, expected 0.0949 +- 0.02"; fail=1; }
  in_range "$pe" 0 0.01 || { echo "FAIL: phi_c_err = $pe above the tolerance 0.01"; fail=1; }
  in_range "$(json fisher_p)" 0.05 1 || { echo "FAIL: bistability found (p = $(json fisher_p)) in a continuous transition"; fail=1; }
  # the table: a row per run, the convergence of each, and the run's own /results says it too
  n=$(json n_runs)
  h5dump -H -d /tables/transition/converged t.h5 | grep -q "( $n )" || { echo "FAIL: /tables/transition/converged has not $n rows"; fail=1; }
  f=$(ls -d t.h5.runs/hot_0.25_s1)
  h5dump -a /results/T_ss_converged "$f/run.h5" > /dev/null || { echo "FAIL: no /results/T_ss_converged in a run's file"; fail=1; }
  cat out.txt
  # every key of the verdict is documented in vibro help json
  "$vibro" help json > json_help.txt
  "$PY" "$(dirname "$0")/json_documented.py" json_help.txt out.txt || fail=1
  "$PY" "$(dirname "$0")/../../tools/transition_plot.py" t.h5 -o t.png || { echo "FAIL: the plot"; fail=1; }
  [ -s t.png ] || { echo "FAIL: no t.png"; fail=1; }
  # the scan as the CSV that docs/data keeps (tools/transition_csv.py): every column of both
  # tables and every /results attribute read back equal to FILE.h5's, each run's t_absorbing
  # equal to its own run file's (found here by listing FILE.h5.runs, not by the exporter's name
  # rule), the plot drawn from the CSV alone, and the file small
  "$PY" "$(dirname "$0")/../../tools/transition_csv.py" t.h5 -o t.csv --made-by "transition_test.sh" \
    || { echo "FAIL: the CSV export"; fail=1; }
  mv t.h5.runs runs.moved
  "$PY" "$(dirname "$0")/../../tools/transition_plot.py" t.csv -o t_csv.png || { echo "FAIL: the plot from the CSV"; fail=1; }
  mv runs.moved t.h5.runs
  [ -s t_csv.png ] || { echo "FAIL: no t_csv.png"; fail=1; }
  "$PY" - "$(dirname "$0")/../../tools" <<'PYEOF' || fail=1
import glob, math, os, sys
import h5py, numpy as np
sys.path.insert(0, sys.argv[1])
from transition_csv import read_scan
from transition_plot import read
key, runs, vals, res = read("t.h5")
ckey, cruns, cvals, cres = read_scan("t.csv")
bad = []
if ckey != key: bad.append("key %s against %s" % (ckey, key))
for name, a, b in (("run", runs, cruns), ("value", vals, cvals)):
    order_a = np.lexsort((a.get("seed", a["start"]), a["start"], a[key]))
    order_b = np.lexsort((b.get("seed", b["start"]), b["start"], b[key]))
    for col in a:
        if col not in b:
            bad.append("%s column %s missing" % (name, col)); continue
        x, y = np.asarray(a[col], float)[order_a], np.asarray(b[col], float)[order_b]
        if x.shape != y.shape or not np.allclose(x, y, rtol=1e-6, atol=0, equal_nan=True):
            bad.append("%s column %s differs" % (name, col))
for k, v in res.items():
    c = cres.get(k)
    if isinstance(v, (float, int, np.floating, np.integer)):
        if not (math.isnan(float(v)) and math.isnan(float(c))) and not math.isclose(float(v), float(c), rel_tol=1e-9):
            bad.append("result %s = %r against %r" % (k, c, v))
    elif str(v) != str(c):
        bad.append("result %s = %r against %r" % (k, c, v))
n_abs = 0
for d in glob.glob("t.h5.runs/*_s*"):
    start, x, seed = os.path.basename(d).rsplit("_", 2)
    with h5py.File(os.path.join(d, "run.h5"), "r") as f:
        t = float(f["/results"].attrs.get("t_absorbing", math.nan))
    m = (cruns["start"] == (0 if start == "hot" else 1)) & np.isclose(cruns[key], float(x)) & (cruns["seed"] == int(seed[1:]))
    if m.sum() != 1:
        bad.append("%s: %d rows in the CSV" % (d, m.sum())); continue
    got = cruns["t_absorbing"][m][0]
    want = t if math.isfinite(t) and t >= 0 else math.nan
    n_abs += math.isfinite(want)
    if not (math.isnan(got) and math.isnan(want)) and not math.isclose(got, want, rel_tol=1e-6):
        bad.append("%s: t_absorbing %r against %r" % (d, got, want))
if n_abs == 0: bad.append("no run with a t_absorbing: the column is untested")
if os.path.getsize("t.csv") > 30000: bad.append("t.csv is %d bytes" % os.path.getsize("t.csv"))
for b in bad: print("FAIL: CSV:", b)
print("CSV: %d runs, %d values, %d t_absorbing, %d bytes" % (len(cruns[key]), len(cvals[key]), n_abs, os.path.getsize("t.csv")))
sys.exit(1 if bad else 0)
PYEOF
  ;;
transition_discontinuous)
  # tau_s = 10: the active branch ends at a finite T (saddle-node phi* = 0.1885) while T = 0
  # stays linearly stable: hot starts live where cold starts (T0 = 1e-6, last_coll = inf) die
  expect_status 0 "$vibro" transition cg.cfg --set cg.tau_s=10 --vary cg.phi=0.1:0.3 --tol 0.01 --coarse 5 --max-extend 3 -o t.h5 --json --quiet
  order=$(json order)
  [ "$order" = "discontinuous (hysteresis)" ] || { echo "FAIL: order '$order', expected discontinuous (hysteresis)"; cat out.txt; fail=1; }
  in_range "$(json fisher_p)" 0 0.05 || { echo "FAIL: Fisher p = $(json fisher_p)"; fail=1; }
  cat out.txt
  ;;
transition_resume)
  # interrupted once the first runs are done (from its progress lines), the same command
  # continues: it reuses the finished runs and ends with the answer of a scan never stopped
  args=(transition cg.cfg --set run.duration=300 --vary cg.phi=0.05:0.25 --tol 0.02 --coarse 3 --seeds 2 --max-extend 0 -j 2)
  expect_status 0 "$vibro" "${args[@]}" -o straight.h5 --json
  cp out.txt straight.json
  # err.txt emptied here, in this shell: the straight scan's progress lines are in it, and the
  # background run below truncates it only once its own fork gets to the redirection; a wait
  # that looked first saw the old "2/" line and sent SIGINT before the run had its handler (a
  # background job of a script starts with SIGINT ignored), and the scan ran to its end with
  # exit 0: this test's other intermittent failure under load
  : > err.txt
  "$vibro" "${args[@]}" -o t.h5 --json > out.txt 2> err.txt &
  pid=$!
  wait_for $pid 'grep -q "transition: 2/" err.txt'
  kill -INT $pid
  wait $pid
  st=$?
  [ $st -eq 130 ] || { echo "FAIL: exit status $st after SIGINT, expected 130"; tail err.txt; fail=1; }
  [ -s t.h5 ] || { echo "FAIL: no t.h5 after the interruption"; fail=1; }
  h5dump -a /results/status t.h5 | grep -q interrupted || { echo "FAIL: t.h5 does not say interrupted"; fail=1; }
  expect_status 0 "$vibro" "${args[@]}" -o t.h5 --json
  expect_err "continuing the scan"
  expect_err "from an earlier invocation"
  for k in order phi_c phi_c_err phi_c_cold n_runs T_above; do
    a=$(json "$k"); b=$("$PY" -c "import json; print(json.loads(open('straight.json').read().strip().splitlines()[-1])['$k'])")
    [ "$a" = "$b" ] || { echo "FAIL: $k = $a after the continuation, $b straight"; fail=1; }
  done
  now=$(json n_runs_now); all=$(json n_runs)
  [ "$now" -lt "$all" ] || { echo "FAIL: the continuation ran $now of $all runs again"; fail=1; }
  # a run stopped in its start-up (the SIGINT reaching a run the scan had just launched) commits
  # its results file with no /checkpoint (it had no state yet): the continuation runs it again
  # from its start. Before, it tried to resume it ("no /checkpoint in it"), and the scan stopped
  # with exit 1: this test's intermittent failure under load. The state made by hand: one run's
  # file as drive.c leaves it after a start-up interruption, and its JSON summary.
  d=$(ls -d t.h5.runs/hot_* | head -1)
  "$PY" - "$d/run.h5" <<'PYEOF'
import sys, h5py
with h5py.File(sys.argv[1], "r+") as f:
    del f["/checkpoint"]
    f["/results"].attrs["status"] = "interrupted"
    f["/results"].attrs["stopped_in"] = "start-up: the engine was never created (no state, no checkpoint)"
PYEOF
  echo '{"status":"interrupted","stopped_in":"start-up"}' > "$d/summary.json"
  expect_status 0 "$vibro" "${args[@]}" -o t.h5 --json
  for k in order phi_c phi_c_err phi_c_cold n_runs T_above; do
    a=$(json "$k"); b=$("$PY" -c "import json; print(json.loads(open('straight.json').read().strip().splitlines()[-1])['$k'])")
    [ "$a" = "$b" ] || { echo "FAIL: $k = $a after a start-up interruption, $b straight"; fail=1; }
  done
  [ "$(json n_runs_now)" = 1 ] || { echo "FAIL: $(json n_runs_now) runs made again after one start-up interruption, expected 1"; fail=1; }
  # a scan of another scene into the same file is refused without --force (more seeds, a
  # finer tolerance or another coarse pass of the same scene reuse the runs)
  expect_status 2 "$vibro" "${args[@]}" --set cg.alpha=0.9 -o t.h5
  expect_err "holds another scan"
  ;;
transition_mpi)
  # the same scan by one process and by two MPI ranks (runs dealt out, results gathered to
  # every rank, which all take the same decisions): the same runs, numbers and verdict
  args=(transition cg.cfg --set cg.N=500 --set run.duration=300 --vary cg.phi=0.05:0.25 --tol 0.02 --coarse 3 --seeds 2 --max-extend 1)
  expect_status 0 "$vibro" "${args[@]}" -j 2 -o plain.h5 --json --quiet
  cp out.txt plain.json
  export OMPI_ALLOW_RUN_AS_ROOT=1 OMPI_ALLOW_RUN_AS_ROOT_CONFIRM=1 OMPI_MCA_rmaps_base_oversubscribe=1
  expect_status 0 mpirun -np 2 "$vibro" "${args[@]}" -j 1 --mpi -o mpi.h5 --json
  for k in order phi_c phi_c_cold n_runs; do
    a=$(json "$k"); b=$("$PY" -c "import json; print(json.loads(open('plain.json').read().strip().splitlines()[-1])['$k'])")
    [ "$a" = "$b" ] || { echo "FAIL: $k = $a with MPI, $b without"; fail=1; }
  done
  for col in cg.phi start seed T_ss converged extensions; do
    a=$(h5dump -d "/tables/transition/$col" plain.h5 | grep -v '^HDF5\|FILE'); b=$(h5dump -d "/tables/transition/$col" mpi.h5 | grep -v '^HDF5\|FILE')
    [ "$a" = "$b" ] || { echo "FAIL: column $col differs between the MPI and the plain scan"; fail=1; }
  done
  ;;
*) echo "unknown case $case_name"; exit 2 ;;
esac
exit $fail
