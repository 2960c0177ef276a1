#!/usr/bin/env bash
# Cache misses of one window of the cg engine, per source line, from callgrind's cache simulator
# (the host has no usable hardware counters under its hypervisor). Builds bench_cg_window without
# -march=native (valgrind does not decode AVX-512) in build-cg-misses/, runs the window under
# callgrind with a simulated first level of 48 KiB and a last level of LL_BYTES, and prints the
# window's collisions and events, its totals and the source lines with the most last-level read
# misses. The simulator ignores prefetch instructions and hardware prefetchers: it counts the
# lines an event reads that are not in cache, not the time they cost.
# usage: tests/bench/cg_misses.sh N WINDOW_TAU_HAT [LL_BYTES] [PHI]
#   e.g. tests/bench/cg_misses.sh 100000 0.3 4194304 (N = 1e5 with a 4 MiB last level: the
#   working set is 5 x the cache, as N = 1e6 is to this host's 32 MiB L3)
set -euo pipefail
N=$1 WIN=$2 LL=${3:-4194304} PHI=${4:-0.5}
here=$(cd "$(dirname "${BASH_SOURCE[0]}")/../.." && pwd)
b="$here/build-cg-misses"
cmake -S "$here" -B "$b" -DCMAKE_BUILD_TYPE=RelWithDebInfo -DVIBRO_NATIVE=OFF -DVIBRO_TESTS=OFF -DVIBRO_RENDER=OFF >/dev/null
cmake --build "$b" -j1 --target bench_cg_window >/dev/null
out=$(mktemp -d /tmp/vibro-cg-misses-XXXXXX)
valgrind --tool=callgrind --cache-sim=yes --D1=49152,12,64 --LL="$LL",16,64 \
  --callgrind-out-file="$out/cg.out" "$b/tests/bench/bench_cg_window" "$N" "$WIN" "$PHI" 2>"$out/log" | tee "$out/window.csv"
# the window is the second dump (cg.out.1); lines of the engine and of the SSE2 loads it inlines
src="$here/src/engine/cg"
sse=$(gcc -print-file-name=include)/emmintrin.h
callgrind_annotate --show=DLmr,DLmw,D1mr,Ir --auto=yes --context=0 "$out/cg.out.1" \
  "$src/cg.c" "$src/cg_internal.h" "$sse" >"$out/annotated.txt" 2>/dev/null
echo "# window totals: last-level read misses, last-level write misses, first-level read misses, instructions"
grep -m1 "PROGRAM TOTALS" "$out/annotated.txt"
echo "# source lines with the most last-level read misses"
grep -E "^ *[0-9,]+ \(" "$out/annotated.txt" | grep -v -E "=>|TOTALS|annotated|libc" |
  awk '{k=$1; gsub(",", "", k); print k "\t" $0}' | sort -k1,1 -rn -s | cut -f2- | head -40
echo "# callgrind output: $out"
