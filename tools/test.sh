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

echo "== C++ tests (ctest): the engine, and the engine on its general flow kernels alone"
cmake -S . -B build/ctest -G Ninja -DCMAKE_BUILD_TYPE=Release -DNEUROSPIKE_WERROR=ON >/dev/null
cmake --build build/ctest -j "$jobs"
ctest --test-dir build/ctest --output-on-failure -j "$jobs"

if [[ -x tools/sanitize.sh ]]; then
  echo "== C++ tests under ASan + UBSan"
  bash tools/sanitize.sh
fi
if [[ -x tools/fuzz.sh ]]; then
  echo "== fuzzing the engine (bounded)"
  bash tools/fuzz.sh
fi

echo "== stubs of neurospike_cpp and types (mypy)"
bash tools/stubs.sh --check
.venv/bin/python -m mypy

echo "== documentation (sphinx, warnings as errors)"
# -E: a fresh environment, so every page and docstring is read (and every tutorial run) again
.venv/bin/python -m sphinx -E -W --keep-going -q -b html docs build/docs
echo "documentation built: build/docs/index.html"

echo "== Python tests (pytest, one worker per core)"
.venv/bin/python -m pytest -n auto
