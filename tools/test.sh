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
if [[ -x tools/fuzz.sh ]]; then
  stage "fuzzing the engine (bounded)"
  bash tools/fuzz.sh
fi

stage "stubs of neurospike_cpp and types (mypy)"
bash tools/stubs.sh --check
.venv/bin/python -m mypy

stage "documentation (sphinx, warnings as errors)"
# -E: a fresh environment, so every page and docstring is read (and every tutorial run) again
.venv/bin/python -m sphinx -E -W --keep-going -q -b html docs build/docs
echo "documentation built: build/docs/index.html"

stage "Python tests (pytest, one worker per core)"
.venv/bin/python -m pytest -n auto --durations=25
stage_report
