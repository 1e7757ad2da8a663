#!/usr/bin/env bash
# Run every test: the C++ engine tests under ctest (warnings as errors), the same tests under
# AddressSanitizer and UndefinedBehaviorSanitizer, a bounded fuzzing run, the stubs and types
# (mypy), the documentation (Sphinx, warnings as errors, tutorials executed), then pytest.
# Expects tools/setup.sh --test to have run.
# With CI=true a test whose tool is missing (the rerun viewer, an optional module) fails.
set -euo pipefail
cd "$(dirname "$0")/.."
jobs=$(nproc)
# The venv's programs (rerun, neurospike) first: the viewer tests look them up on PATH.
export PATH="$PWD/.venv/bin:$PATH"

# Each stage's wall time, printed when the next one starts and in a table at the end: the CI
# log then says where the time goes.
stage_names=(); stage_secs=(); stage_t0=$SECONDS; stage_now=""
stage() {
  if [[ -n "$stage_now" ]]; then
    stage_names+=("$stage_now"); stage_secs+=($(( SECONDS - stage_t0 )))
    echo "== ($stage_now: $(( SECONDS - stage_t0 )) s)"
  fi
  stage_now="${1:-}"; stage_t0=$SECONDS
  if [[ -n "$stage_now" ]]; then echo "== $stage_now"; fi
}
stage_report() {
  stage
  echo "== time per stage (s)"
  for i in "${!stage_names[@]}"; do printf '%6d  %s\n' "${stage_secs[$i]}" "${stage_names[$i]}"; done
  printf '%6d  total\n' "$SECONDS"
}

stage "C++ tests (ctest): the engine, and the engine on its general flow kernels alone"
cmake -S . -B build/ctest -G Ninja -DCMAKE_BUILD_TYPE=Release -DNEUROSPIKE_WERROR=ON >/dev/null
cmake --build build/ctest -j "$jobs"
stage "C++ tests: run (ctest)"
ctest --test-dir build/ctest --output-on-failure -j "$jobs"

if [[ -x tools/sanitize.sh ]]; then
  stage "C++ tests under ASan + UBSan"
  bash tools/sanitize.sh
fi
# The fuzzer fuzzes on one core for a minute: the stubs, mypy and Sphinx (one core each) run
# beside it, its log is shown when it is done, and its exit status counts the same.
fuzz_pid=""
if [[ -x tools/fuzz.sh ]]; then
  stage "fuzzing the engine (bounded), beside it the stubs, types (mypy) and documentation (sphinx)"
  mkdir -p build
  # its own process group, so that a failure here ends the fuzzer too
  setsid bash tools/fuzz.sh >build/fuzz.log 2>&1 &
  fuzz_pid=$!
  trap 'kill -- "-$fuzz_pid" 2>/dev/null || true' EXIT
else
  stage "stubs of neurospike_cpp, types (mypy) and documentation (sphinx)"
fi

t=$SECONDS
echo "== stubs of neurospike_cpp and types (mypy)"
bash tools/stubs.sh --check
.venv/bin/python -m mypy
echo "== (stubs and mypy: $(( SECONDS - t )) s)"

t=$SECONDS
echo "== documentation (sphinx, warnings as errors)"
# -E: a fresh environment, so every page and docstring is read (and every tutorial run) again
.venv/bin/python -m sphinx -E -W --keep-going -q -b html docs build/docs
echo "documentation built: build/docs/index.html ($(( SECONDS - t )) s)"

if [[ -n "$fuzz_pid" ]]; then
  t=$SECONDS
  fuzz_status=0
  wait "$fuzz_pid" || fuzz_status=$?
  trap - EXIT
  echo "== fuzzing the engine (bounded): its log (waited $(( SECONDS - t )) s for it)"
  cat build/fuzz.log
  if (( fuzz_status != 0 )); then exit "$fuzz_status"; fi
fi

stage "Python tests (pytest, one worker per core)"
.venv/bin/python -m pytest -n auto --durations=25
stage_report
