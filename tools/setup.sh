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
  # The engine is compiled once for the package and the C++ tests: the wheel is built in
  # build/ctest with the tests on and warnings as errors, the tree tools/test.sh then finds up to
  # date. Without build isolation, so that the tree's CMake cache points at this venv's pybind11
  # and stays buildable after pip is done. The build (the CPU) runs while pip installs the
  # dependencies (the disk, about a minute); the wheel goes in last, without its dependencies.
  # --prefer-binary: a release published as source first (heyoka 7.15.0 was, for a while) would
  # otherwise be built here, and heyoka needs LLVM and fmt to build; the newest wheel is taken.
  reqs() {  # the requirements of pyproject.toml's sections $@, one a line
    .venv/bin/python -c 'import sys, tomllib
t = tomllib.load(open("pyproject.toml", "rb"))
for k in sys.argv[1:]:
    print("\n".join(t["build-system"]["requires"] if k == "build" else
                    t["project"]["dependencies"] if k == "run" else t["project"]["optional-dependencies"][k]))' "$@"
  }
  mapfile -t build_reqs < <(reqs build)
  .venv/bin/python -m pip install -q --prefer-binary "${build_reqs[@]}"
  rm -rf build/wheelhouse && mkdir -p build/wheelhouse
  .venv/bin/python -m pip wheel -q --no-deps --no-build-isolation -w build/wheelhouse \
    -Cbuild-dir=build/ctest -Ccmake.define.NEUROSPIKE_BUILD_TESTS=ON -Ccmake.define.NEUROSPIKE_WERROR=ON \
    . >build/wheelhouse/build.log 2>&1 &
  wheel_pid=$!
  mapfile -t deps < <(reqs run test docs)
  .venv/bin/python -m pip install -q --prefer-binary "${deps[@]}"
  echo "== setup: dependencies installed after $SECONDS s"
  if ! wait "$wheel_pid"; then
    cat build/wheelhouse/build.log
    echo "setup.sh: building the neurospike wheel failed" >&2
    exit 1
  fi
  echo "== setup: wheel (and the C++ tests in build/ctest) built after $SECONDS s"
  .venv/bin/python -m pip install -q --no-deps --force-reinstall build/wheelhouse/neurospike-*.whl
  .venv/bin/python -m pip check
else
  .venv/bin/python -m pip install -q .
fi
echo "neurospike installed in $(pwd)/.venv (setup took $SECONDS s)"
