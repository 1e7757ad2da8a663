#!/usr/bin/env bash
# Install neurospike on a fresh Debian 12 machine (run as root): system packages, a virtual
# environment in .venv, and the package itself. With --test, also what the tests need
# (GoogleTest, clang's fuzzer runtime, Mesa's software Vulkan for headless Rerun screenshots,
# Chromium for the web-viewer test, the Python test extras and the documentation extras).
set -euo pipefail
cd "$(dirname "$0")/.."

test_deps=0
[[ "${1:-}" == "--test" ]] && test_deps=1

apt_packages=(g++ cmake ninja-build libeigen3-dev libopenblas-dev liblapack-dev python3-venv python3-dev)
if (( test_deps )); then
  apt_packages+=(libgtest-dev mesa-vulkan-drivers clang libclang-rt-14-dev chromium)
fi
missing=()
for p in "${apt_packages[@]}"; do
  dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed" || missing+=("$p")
done
if (( ${#missing[@]} )); then
  export DEBIAN_FRONTEND=noninteractive
  apt-get update -qq
  apt-get install -y -qq --no-install-recommends "${missing[@]}" >/dev/null
fi

echo "== setup: system packages checked in $SECONDS s"

if [[ ! -x .venv/bin/python ]]; then
  python3 -m venv .venv
fi
.venv/bin/python -m pip install -q --upgrade pip
if (( test_deps )); then
  # --prefer-binary: a release published as source first (heyoka 7.15.0 was, for a while) would
  # otherwise be built here, and heyoka needs LLVM and fmt to build; the newest wheel is taken.
  .venv/bin/python -m pip install -q --prefer-binary ".[test,docs]"
else
  .venv/bin/python -m pip install -q .
fi
echo "neurospike installed in $(pwd)/.venv (setup took $SECONDS s)"
