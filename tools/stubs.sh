#!/usr/bin/env bash
# Regenerate the typed stubs of the compiled module, python/neurospike_cpp-stubs/__init__.pyi,
# from the installed neurospike_cpp (pybind11-stubgen). With --check, only compare them with
# the committed ones and fail if they differ (what tools/test.sh runs).
set -euo pipefail
cd "$(dirname "$0")/.."
out=$(mktemp -d)
trap 'rm -rf "$out"' EXIT
.venv/bin/pybind11-stubgen neurospike_cpp --enum-class-locations FlowMethod:neurospike_cpp --output-dir "$out" >/dev/null
if [[ "${1:-}" == "--check" ]]; then
  if ! diff -u python/neurospike_cpp-stubs/__init__.pyi "$out/neurospike_cpp.pyi"; then
    echo "the stubs of neurospike_cpp are out of date: run tools/stubs.sh" >&2
    exit 1
  fi
else
  cp "$out/neurospike_cpp.pyi" python/neurospike_cpp-stubs/__init__.pyi
fi
