#!/usr/bin/env bash
# Build the C++ tests with AddressSanitizer + UndefinedBehaviorSanitizer (Debug, warnings as
# errors) in their own build directory and run them with ctest. Any sanitizer report fails
# the run (-fno-sanitize-recover=all, halt_on_error).
#
#   tools/sanitize.sh                 # build dir: build/sanitize
#   BUILD_DIR=/tmp/san tools/sanitize.sh
#   CXX=clang++ tools/sanitize.sh     # another compiler (needs a fresh build dir)
#
# -O1 -g1, as the sanitizers' own docs advise: line tables are what a report needs (a fifth less
# compile time than -g), and -O1 runs the stiff plants' Taylor comparisons several times faster
# than -O0. The tests linked against the general-path kernels (general_path.*) are not built
# here but left to the Release build: every plant above four states takes those kernels here too.
# Takes about 5 min on 2 cores from scratch (the tests about 30 s), seconds when up to date.
set -euo pipefail

root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
build="${BUILD_DIR:-$root/build/sanitize}"
jobs="${JOBS:-$(nproc 2>/dev/null || echo 2)}"
generator=()
if command -v ninja >/dev/null 2>&1; then generator=(-G Ninja); fi

export ASAN_OPTIONS="${ASAN_OPTIONS:-halt_on_error=1:abort_on_error=0:detect_leaks=1:strict_string_checks=1:detect_stack_use_after_return=1:check_initialization_order=1}"
export UBSAN_OPTIONS="${UBSAN_OPTIONS:-halt_on_error=1:print_stacktrace=1}"

start=$(date +%s)
echo "== configure ($build)"
cmake -S "$root" -B "$build" "${generator[@]}" \
  -DCMAKE_BUILD_TYPE=Debug "-DCMAKE_CXX_FLAGS_DEBUG=-O1 -g1" -DNEUROSPIKE_SANITIZE=ON -DNEUROSPIKE_WERROR=ON -DNEUROSPIKE_BUILD_TESTS=ON
echo "== build"
cmake --build "$build" --parallel "$jobs" --target neurospike_tests
echo "== ctest"
ctest --test-dir "$build" --output-on-failure --timeout 300 -j "$jobs" -E '^general_path\.|^neurospike_tests_general_NOT_BUILT$'
echo "== sanitize.sh: passed in $(( $(date +%s) - start )) s"
