#!/usr/bin/env bash
# vibro setup: install the Debian 12 packages vibro needs (only the missing ones), build, and
# run the main job or the tests.
#
#   ./setup.sh demo [vibro demo options]   install, build (build/), run `vibro demo`
#   ./setup.sh test                        install (with lammps, for the tests of label lammps),
#                                          build, run the whole ctest suite, then a
#                                          second build with AddressSanitizer + UBSan and its
#                                          unit tests (warnings are errors in both builds)
#   ./setup.sh build                       install and build only
#   ./setup.sh bench                       also install lammps and run the benchmark programs
set -euo pipefail
here=$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)
cd "$here"
mode=${1:-demo}
[ $# -gt 0 ] && shift

packages=(build-essential cmake pkg-config clang libclang-rt-14-dev libomp-14-dev
          libgsl-dev libconfig-dev libcjson-dev zlib1g-dev libhdf5-dev hdf5-tools
          libosmesa6-dev libpng-dev libavcodec-dev libavformat-dev libavutil-dev libswscale-dev
          libfreetype-dev fonts-dejavu-core ffmpeg python3 python3-matplotlib python3-h5py python3-numpy
          python3-pytest help2man man-db libopenmpi-dev openmpi-bin)
[ "$mode" = bench ] || [ "$mode" = test ] && packages+=(lammps)
[ "$mode" = test ] && packages+=(python3-mdanalysis)  # ctest label interop

missing=()
for p in "${packages[@]}"; do
  dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed" || missing+=("$p")
done
if [ ${#missing[@]} -gt 0 ]; then
  echo "setup: installing ${missing[*]}"
  sudo_cmd=()
  [ "$(id -u)" -ne 0 ] && sudo_cmd=(sudo)
  export DEBIAN_FRONTEND=noninteractive
  "${sudo_cmd[@]}" apt-get update -q
  "${sudo_cmd[@]}" apt-get install -y -q --no-install-recommends "${missing[@]}"
fi

jobs=$(nproc 2>/dev/null || echo 2)
build() { # build <dir> [cmake args]
  local dir=$1; shift
  cmake -S . -B "$dir" -DCMAKE_BUILD_TYPE=RelWithDebInfo -DVIBRO_WERROR=ON "$@"
  cmake --build "$dir" -j "$jobs"
}

case "$mode" in
  build) build build ;;
  demo)
    build build
    ./build/src/cli/vibro demo "$@" ;;
  test)
    build build
    (cd build && ctest --output-on-failure -j "$jobs" --timeout 1500)
    build build-asan -DVIBRO_SANITIZE=ON -DVIBRO_BENCH=OFF
    (cd build-asan && ASAN_OPTIONS=detect_leaks=1:abort_on_error=1 UBSAN_OPTIONS=print_stacktrace=1 \
       LSAN_OPTIONS=suppressions=$here/tests/lsan.supp:print_suppressions=0 \
       ctest --output-on-failure -j "$jobs" -L unit --timeout 1500)
    # short libFuzzer runs of the scene parser, the trajectory reader and the checkpoint reader
    # (the full campaigns: tests/fuzz/README.md)
    CC=clang cmake -S . -B build-fuzz -DVIBRO_FUZZ=ON -DVIBRO_RENDER=OFF -DVIBRO_TESTS=OFF -DVIBRO_BENCH=OFF -DVIBRO_WERROR=ON
    cmake --build build-fuzz -j "$jobs" --target fuzz_scene fuzz_traj fuzz_checkpoint
    rm -rf build-fuzz/corpus build-fuzz/corpus-traj build-fuzz/corpus-checkpoint
    cp -r tests/fuzz/corpus tests/fuzz/corpus-traj tests/fuzz/corpus-checkpoint build-fuzz/
    LSAN_OPTIONS=suppressions=$here/tests/lsan.supp \
      ./build-fuzz/tests/fuzz/fuzz_scene -max_total_time=60 -timeout=5 build-fuzz/corpus
    # the checkpoint seeds must restore in this build (a seed an engine change made stale only
    # exercises the first refusal): each is run once and must say "restored"
    for f in tests/fuzz/corpus-checkpoint/c[cd]-*; do
      out=$(FUZZ_VERBOSE=1 LSAN_OPTIONS=suppressions=$here/tests/lsan.supp ./build-fuzz/tests/fuzz/fuzz_checkpoint "$f" 2>&1)
      case "$out" in *"fuzz_checkpoint: restored"*) ;; *)
        echo "setup.sh: seed $f does not restore in this build; regenerate: tests/fuzz/make_corpus.sh build/src/cli/vibro" >&2; exit 1 ;;
      esac
    done
    for t in traj checkpoint; do
      LSAN_OPTIONS=suppressions=$here/tests/lsan.supp \
        ./build-fuzz/tests/fuzz/fuzz_$t -max_total_time=25 -timeout=10 -rss_limit_mb=1024 build-fuzz/corpus-$t
    done ;;
  bench)
    build build
    for b in build/tests/bench/bench_*; do [ -x "$b" ] && "$b"; done ;;
  *) echo "usage: ./setup.sh demo|test|build|bench" >&2; exit 2 ;;
esac
