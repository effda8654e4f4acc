#!/bin/bash
# Builds the libFuzzer harnesses (fuzz/fuzz_*.cpp) with clang-14 and ASan + UBSan in build-fuzz/
# and runs one of them:
#   tools/fuzz.sh TARGET [SECONDS] [libFuzzer options...]     TARGET: config sweep packing result
#   tools/fuzz.sh --build-only
# The run starts from the committed seeds (fuzz/corpus/TARGET) and grows its own corpus in
# BUILD/corpus/TARGET; a finding is written to BUILD/artifacts/TARGET/ and stops the run. Replay one
# input: BUILD/fuzz_TARGET FILE. Needs clang-14, libclang-rt-14-dev and libomp-14-dev (Debian 12).
# BUILD defaults to build-fuzz/ (env TAMP_FUZZ_BUILD). See docs/reliability.md, "Hostile input".
set -euo pipefail
cd "$(dirname "$0")/.."
BUILD=${TAMP_FUZZ_BUILD:-build-fuzz}
TARGETS="config sweep packing result"

usage() { echo "usage: tools/fuzz.sh TARGET [SECONDS] [libFuzzer options] | --build-only (TARGET: $TARGETS)" >&2; exit 2; }
[ $# -ge 1 ] || usage
TARGET=$1; shift
if [ "$TARGET" != --build-only ] && ! [[ " $TARGETS " == *" $TARGET "* ]]; then usage; fi
SECONDS_TO_RUN=600
if [ $# -ge 1 ] && [[ "$1" =~ ^[0-9]+$ ]]; then SECONDS_TO_RUN=$1; shift; fi

command -v clang++-14 >/dev/null || { echo "tools/fuzz.sh: clang++-14 not found (apt-get install clang-14 libclang-rt-14-dev libomp-14-dev)" >&2; exit 1; }
CC=clang-14 CXX=clang++-14 cmake -S . -B "$BUILD" -G Ninja -DCMAKE_BUILD_TYPE=RelWithDebInfo \
  -DTAMP_FUZZ=ON -DTAMP_TESTS=OFF -DTAMP_BENCH=OFF >/dev/null
# Two runs started at once share the build: one builds, the other waits for it.
if [ "$TARGET" = --build-only ]; then
  flock "$BUILD/.build.lock" ninja -C "$BUILD" fuzzers
  exit 0
fi
flock "$BUILD/.build.lock" ninja -C "$BUILD" "fuzz_$TARGET" >&2

mkdir -p "$BUILD/corpus/$TARGET" "$BUILD/artifacts/$TARGET"
DICT=()
[ -f "fuzz/$TARGET.dict" ] && DICT=(-dict="fuzz/$TARGET.dict")
# One OpenMP thread: the readers are serial, and the machine is shared. Leaks are reported
# (libFuzzer's -detect_leaks); UBSan findings abort like ASan's.
export OMP_NUM_THREADS=1
# libhdf5 mallocs sizes read from damaged metadata (16 GB, 8 EB) before it reads the bytes, and
# copes with NULL. Without ASan that is virtual memory freed at once (or NULL under ulimit -v);
# ASan would abort, or spend seconds poisoning the shadow: so NULL above 2 GB, as under a 2 GB
# ulimit. Allocations from 256 MB to 2 GB are libFuzzer findings (-malloc_limit_mb below).
export ASAN_OPTIONS=${ASAN_OPTIONS:-abort_on_error=1:detect_stack_use_after_return=1:allocator_may_return_null=1:max_allocation_size_mb=2048}
export UBSAN_OPTIONS=${UBSAN_OPTIONS:-print_stacktrace=1:halt_on_error=1}
# Known leaks inside libhdf5 on damaged files (each listed and explained in the file).
export LSAN_OPTIONS=${LSAN_OPTIONS:-suppressions=$PWD/tools/lsan.supp:print_suppressions=0}
# A reader must not allocate more than 256 MB at once for any input (all are < 1 MB), nor take 10 s.
exec nice -n 5 "$BUILD/fuzz_$TARGET" -max_total_time="$SECONDS_TO_RUN" -timeout=10 \
  -rss_limit_mb=2048 -malloc_limit_mb=256 -print_final_stats=1 \
  -artifact_prefix="$BUILD/artifacts/$TARGET/" "${DICT[@]}" "$@" \
  "$BUILD/corpus/$TARGET" "fuzz/corpus/$TARGET"
