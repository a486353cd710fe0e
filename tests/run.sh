#!/usr/bin/env bash
# Runs every test of varcal: installs what is missing, builds (warnings are errors), then ctest
# runs the unit tests beside the code and the end-to-end tests of tests/ (with the real colmap
# binary). Tests that need ../shared/data or opencv-doc skip when those are absent. Then the same
# tests again, built by clang with AddressSanitizer and UndefinedBehaviorSanitizer in
# build-sanitize/, with the fuzz targets of tests/fuzz (VARCAL_SANITIZERS=0 leaves them out; see
# the README's "Bad input, sanitizers and fuzzers").
set -euo pipefail
cd "$(dirname "${BASH_SOURCE[0]}")/.."

# slurm-wlm and munge: the one-node cluster of tests/slurm_test.sh; gdal-bin: ogrinfo, which reads
# footprint's GeoJSON in tests/footprint_test.cc; clang and its runtime: the sanitizer build and
# the fuzz targets below.
VARCAL_EXTRA_PACKAGES="slurm-wlm munge gdal-bin clang libclang-rt-14-dev" scripts/setup.sh
# Formatting (clang-format 14, installed by setup.sh) is checked like a test.
if command -v clang-format >/dev/null 2>&1; then
  mapfile -t sources < <(git ls-files '*.h' '*.cc' 2>/dev/null || true)
  if [ ${#sources[@]} -gt 0 ]; then
    clang-format --dry-run -Werror "${sources[@]}"
  fi
fi

export QT_QPA_PLATFORM=offscreen
(cd build && ctest --output-on-failure -j"$(nproc)" --timeout 1200)

if [ "${VARCAL_SANITIZERS:-1}" != 0 ]; then
  cmake -S . -B build-sanitize -DCMAKE_BUILD_TYPE=Release -DCMAKE_CXX_COMPILER=clang++ \
    -DVARCAL_TESTS_ENABLED=ON -DVARCAL_BENCHMARKS_ENABLED=OFF -DVARCAL_WERROR_ENABLED=ON \
    -DVARCAL_SANITIZERS_ENABLED=ON -DVARCAL_FUZZERS_ENABLED=ON >/dev/null
  cmake --build build-sanitize -j"$(nproc)" 2>&1 | { grep -v -E '^\[ *[0-9]+%\]' || true; }
  # Leaks are findings too; a finding ends the program with a report and a failing status.
  export ASAN_OPTIONS=detect_leaks=1:abort_on_error=0:strict_string_checks=1
  export UBSAN_OPTIONS=print_stacktrace=1:halt_on_error=1
  # The unit tests, the fuzz targets, and the end-to-end tests that run varcal alone: those that
  # run colmap's own process (label colmap, e2e/match_sequence_test) and the cluster of
  # e2e/slurm_test (whose controllers e2e/split_test runs) only in the build above.
  (cd build-sanitize && ctest --output-on-failure -j"$(nproc)" --timeout 2400 -LE "colmap|slurm" \
    -E "e2e/match_sequence_test")
fi
