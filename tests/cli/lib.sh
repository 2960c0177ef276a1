# Shared helpers of vibro's command-line tests (sourced by tests/cli/*_test.sh).
# usage: source lib.sh NAME after vibro=$1 case_name=$2: makes and enters a private work
# directory /tmp/vibro-NAME-XXXXXX (removed at exit) and sets fail=0; each check sets fail=1.
work=$(mktemp -d "/tmp/vibro-$1-XXXXXX")
trap 'rm -rf "$work"' EXIT
cd "$work" || exit 1
fail=0
expect_status() { # expect_status WANT CMD...: CMD's stdout in out.txt, stderr in err.txt
  local want=$1; shift
  "$@" >out.txt 2>err.txt
  local got=$?
  if [ "$got" -ne "$want" ]; then
    echo "FAIL: '$*' exited $got, expected $want"; tail -n 40 err.txt; fail=1
  fi
}
expect_err() { # expect_err TEXT: stderr contains TEXT
  if ! grep -qF -- "$1" err.txt; then echo "FAIL: stderr lacks: $1"; echo "--- stderr:"; tail -n 40 err.txt; fail=1; fi
}
expect_out() { # expect_out TEXT: stdout contains TEXT
  if ! grep -qF -- "$1" out.txt; then echo "FAIL: stdout lacks: $1"; echo "--- stdout:"; cat out.txt; fail=1; fi
}
wait_for() { # wait_for PID CONDITION: return once the shell test CONDITION holds or PID has
  # ended; CONDITION is polled (every 20 ms), so the wait follows the run's own progress
  local pid=$1 cond=$2
  while kill -0 "$pid" 2> /dev/null && ! eval "$cond"; do sleep 0.02; done
}
signal_when() { # signal_when SIG CONDITION CMD...: run CMD, send SIG once the shell test CONDITION
  # holds (polled while CMD runs: e.g. a file the run writes exists); its status in st. The signal
  # follows the run's own progress, never a wall-clock delay.
  local sig=$1 cond=$2; shift 2
  : > out.txt; : > err.txt # (emptied before the run starts: CONDITION must not see an earlier command's output)
  "$@" > out.txt 2> err.txt &
  local pid=$!
  wait_for $pid "$cond"
  kill -"$sig" $pid 2> /dev/null
  wait $pid 2> /dev/null
  st=$?
}
