#!/usr/bin/env bash
# Build the libFuzzer target tests/fuzz/fuzz_engine.cpp (clang, with ASan + UBSan) and run it
# for a bounded time. A crash (sanitizer report or violated invariant) fails the script and
# leaves the input in $BUILD_DIR/artifacts/ (reproduce: $BUILD_DIR/fuzz_engine <file>, or
# NS_FUZZ_VERBOSE=1 to print the decoded case as neurospike Python).
#
#   tools/fuzz.sh                       # 60 s, build dir build/fuzz
#   FUZZ_SECONDS=600 tools/fuzz.sh      # longer
#
# Needs clang with libFuzzer (Debian: apt-get install -y clang libclang-rt-14-dev). Takes
# about 2 min to build (2 cores), then FUZZ_SECONDS. The corpus is kept in $BUILD_DIR/corpus
# between runs; the inputs in tests/fuzz/regressions are run first and must pass
# (tests/fuzz/README.md says how to keep the input of a reported, unfixed bug).
set -euo pipefail

root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
build="${BUILD_DIR:-$root/build/fuzz}"
seconds="${FUZZ_SECONDS:-60}"
jobs="${JOBS:-$(nproc 2>/dev/null || echo 2)}"
cxx="${FUZZ_CXX:-}"
if [[ -z "$cxx" ]]; then
  for c in clang++ clang++-19 clang++-18 clang++-17 clang++-16 clang++-15 clang++-14; do
    if command -v "$c" >/dev/null 2>&1; then cxx="$c"; break; fi
  done
fi
if [[ -z "$cxx" ]]; then
  echo "fuzz.sh: no clang++ found (apt-get install -y clang libclang-rt-14-dev)" >&2
  exit 2
fi
eigen_inc="$(pkg-config --cflags-only-I eigen3 2>/dev/null || echo -I/usr/include/eigen3)"
mkdir -p "$build/corpus" "$build/artifacts"

start=$(date +%s)
bin="$build/fuzz_engine"
srcs=("$root"/cpp/src/*.cpp "$root/tests/fuzz/fuzz_engine.cpp")
if [[ ! -x "$bin" ]] || [[ -n "$(find "${srcs[@]}" "$root"/cpp/include -newer "$bin" -print -quit)" ]]; then
  echo "== build $bin with $cxx ($jobs jobs)"
  # One object per source, compiled in parallel (clang on all of them in one command takes
  # minutes on one core), then one link with libFuzzer's main. Line tables are all the debug
  # information a sanitizer report needs, and compile in 40% less time than -g (modal.cpp's
  # Eigen eigensolver dominates the build).
  flags=(-std=c++17 -O1 -gline-tables-only -fno-omit-frame-pointer -fno-sanitize-recover=all -I"$root/cpp/include")
  # shellcheck disable=SC2206
  flags+=($eigen_inc)
  mkdir -p "$build/obj"
  rm -f "$build"/obj/*.o
  # xargs appends one source to the compiler's command line; it fails if any compile fails.
  printf '%s\0' "${srcs[@]}" | OBJ="$build/obj" xargs -0 -n 1 -P "$jobs" bash -c \
    'src="${*: -1}"; set -- "${@:1:$#-1}"; exec "$@" -c "$src" -o "$OBJ/$(basename "$src" .cpp).o"' _ \
    "$cxx" "${flags[@]}" -fsanitize=fuzzer-no-link,address,undefined
  "$cxx" "${flags[@]}" -fsanitize=fuzzer,address,undefined "$build"/obj/*.o -o "$bin" -llapack -lblas -lpthread
fi
export ASAN_OPTIONS="${ASAN_OPTIONS:-halt_on_error=1:detect_leaks=1}"
export UBSAN_OPTIONS="${UBSAN_OPTIONS:-halt_on_error=1:print_stacktrace=1}"
regressions=()
for f in "$root"/tests/fuzz/regressions/*; do
  [[ -f "$f" && "$(basename "$f")" != .* ]] && regressions+=("$f")
done
if (( ${#regressions[@]} )); then
  echo "== ${#regressions[@]} regression input(s) from tests/fuzz/regressions"
  "$bin" "${regressions[@]}" 2>&1 | tail -n 20
fi
echo "== fuzz for $seconds s ($(( $(date +%s) - start )) s spent building)"
# -timeout: one input may run 10 s at most (a hang is a crash); -max_len: the decoder reads
# fewer than 300 bytes.
set +e
"$bin" "$build/corpus" -max_total_time="$seconds" -timeout=10 -rss_limit_mb=2048 -max_len=512 \
  -artifact_prefix="$build/artifacts/" -print_final_stats=1 2>&1 | tail -n 40
status=${PIPESTATUS[0]}
set -e
if (( status != 0 )); then
  echo "== fuzz.sh: FAILED (exit $status); the input is in $build/artifacts/ (NS_FUZZ_VERBOSE=1 $bin <file> prints it)"
fi
echo "== fuzz.sh: exit $status after $(( $(date +%s) - start )) s"
exit "$status"
