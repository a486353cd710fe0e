#!/usr/bin/env bash
# Installs the Debian 12 packages varcal needs (only those missing), then configures and builds
# varcal in build/ (Release): `scripts/setup.sh varcal` the executable only (the examples),
# `scripts/setup.sh` everything (tests/run.sh). Run as root on a fresh machine, or as any user once
# the packages are there.
set -euo pipefail
cd "$(dirname "${BASH_SOURCE[0]}")/.."

packages=(build-essential cmake pkg-config colmap libceres-dev libeigen3-dev libopencv-dev
          libsqlite3-dev sqlite3 libgtest-dev libgmock-dev libbenchmark-dev libcli11-dev
          nlohmann-json3-dev libgoogle-glog-dev libboost-dev opencv-doc python3 clang-format)
# Callers may ask for more (tests/run.sh: the Slurm cluster of tests/slurm_test.sh, clang).
read -r -a extra_packages <<< "${VARCAL_EXTRA_PACKAGES:-}"
packages+=(${extra_packages[@]+"${extra_packages[@]}"})
missing=()
for package in "${packages[@]}"; do
  dpkg-query -W -f='${Status}' "$package" 2>/dev/null | grep -q "install ok installed" ||
    missing+=("$package")
done
if [ ${#missing[@]} -gt 0 ]; then
  echo "setup: installing ${missing[*]}" >&2
  if [ "$(id -u)" -ne 0 ]; then
    echo "setup: error: missing Debian packages (${missing[*]}); run as root or install them" >&2
    exit 2
  fi
  export DEBIAN_FRONTEND=noninteractive
  apt-get update -qq
  apt-get install -y -qq --no-install-recommends "${missing[@]}" >/dev/null
fi

# One configuration for every caller (tests on, warnings as errors, as CI builds it), so that
# tests/run.sh reuses the objects an example built and adds only the test targets. Arguments name
# the targets to build (the examples need only `varcal`); none builds everything.
jobs=$(nproc)
cmake -S . -B build -DCMAKE_BUILD_TYPE=Release -DVARCAL_TESTS_ENABLED=ON \
  -DVARCAL_WERROR_ENABLED=ON ${VARCAL_CMAKE_ARGS:-} >/dev/null
targets=()
for target in "$@"; do targets+=(--target "$target"); done
status=0
cmake --build build -j"$jobs" "${targets[@]}" 2>&1 | { grep -v -E '^\[ *[0-9]+%\]' || true; } ||
  status=$?
if [ "$status" -ne 0 ] || [ ! -x build/varcal ]; then
  echo "setup: error: the build failed (see the compiler's messages above)" >&2
  exit 1
fi
