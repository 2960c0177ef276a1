#!/bin/sh
# Coarse-grained part of the accuracy study (driven by tools/accuracy/run.sh):
#   drift  elastic round-off drift of the energy against the number of collisions
#   tss    T_ss statistical error against run length and N (Fig. 3 parameters), and T_ss against theory
#   phic   finite-size effect on phi_c (tau_s = inf, several N and seeds near phi_c = 0.0949)
#
#   tools/accuracy/cg_study.sh reduced|full OUT
# Environment: BENCH (bench_accuracy_cg), JOBS (parallel runs, default 2), SKIP_DRIFT (non-empty:
# leave out the drift run, e.g. when its CSV exists from an earlier run).
set -eu
SIZE=$1
OUT=$2
BENCH=${BENCH:-build/tests/bench/bench_accuracy_cg}
JOBS=${JOBS:-2}
mkdir -p "$OUT"

if [ "$SIZE" = full ]; then
  DRIFT_MAX=1e9
  TSS="20000:0.3:inf:6000 2000:0.3:inf:30000 5000:0.3:inf:12000 20000:0.12:inf:8000 2000:0.12:inf:40000
       20000:0.3:10:6000 20000:0.22:10:8000 2000:0.22:10:40000"
  THEORY="0.15 0.2 0.3 0.4 0.5 0.6 0.7"
  PHIC_PHI="0.085 0.09 0.095 0.1 0.105 0.11 0.12"; PHIC_N="1000:4 5000:2 20000:2"; PHIC_D=5000
else
  DRIFT_MAX=1e8
  TSS="20000:0.3:inf:1500 2000:0.3:inf:8000 20000:0.12:inf:2000"
  THEORY="0.2 0.4 0.6"
  PHIC_PHI="0.09 0.1 0.11"; PHIC_N="1000:2 5000:1 20000:1"; PHIC_D=2000
fi

# every job is one line "outfile command..." for xargs
jobs="$OUT/cg_jobs.txt"
: > "$jobs"
[ -n "${SKIP_DRIFT:-}" ] || echo "$OUT/cg_drift_N2000_phi0.5.csv $BENCH drift 2000 0.5 $DRIFT_MAX 5" >> "$jobs"
for spec in $TSS; do
  IFS=: read -r n phi tau dur <<SPEC
$spec
SPEC
  echo "$OUT/cg_tss_N${n}_phi${phi}_tau${tau}.csv $BENCH tss $n $phi $tau $dur 11" >> "$jobs"
done
for tau in inf 100 10; do
  for phi in $THEORY; do
    # durations: the transient (relaxation ~1/gamma = 100 at low phi, faster at high phi, where
    # collisions are many) plus a few hundred tau-hat of averaging
    dur=$(awk -v p="$phi" 'BEGIN { print (p < 0.45 ? 800 : 300) }')
    echo "$OUT/cg_theory_phi${phi}_tau${tau}.csv $BENCH tss 20000 $phi $tau $dur 21" >> "$jobs"
  done
done
for spec in $PHIC_N; do
  n=${spec%:*}; seeds=${spec#*:}
  for phi in $PHIC_PHI; do
    s=1
    while [ "$s" -le "$seeds" ]; do
      echo "$OUT/cg_phic_N${n}_phi${phi}_s$s.csv $BENCH phic $n $phi $PHIC_D $((100 + s))" >> "$jobs"
      s=$((s + 1))
    done
  done
done
# each job writes its CSV (with its own wall times) under a temporary name, renamed when complete;
# the longest job (the drift) first so the pool stays busy
xargs -P "$JOBS" -L 1 sh -c 'out=$0; "$@" > "$out.tmp" 2> "$out.log" && mv "$out.tmp" "$out"' < "$jobs"
