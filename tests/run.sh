#!/usr/bin/env bash
# Runs every test of varcal: installs what is missing, builds (warnings are errors), then ctest
# runs the unit tests beside the code and the end-to-end tests of tests/ (with the real colmap
# binary). Tests that need ../shared/data or opencv-doc skip when those are absent.
set -euo pipefail
cd "$(dirname "${BASH_SOURCE[0]}")/.."

# slurm-wlm and munge: the one-node cluster of tests/slurm_test.sh.
VARCAL_EXTRA_PACKAGES="slurm-wlm munge" scripts/setup.sh
# Formatting (clang-format 14, installed by setup.sh) is checked like a test.
if command -v clang-format >/dev/null 2>&1; then
  mapfile -t sources < <(git ls-files '*.h' '*.cc' 2>/dev/null || true)
  if [ ${#sources[@]} -gt 0 ]; then
    clang-format --dry-run -Werror "${sources[@]}"
  fi
fi

export QT_QPA_PLATFORM=offscreen
cd build
ctest --output-on-failure -j"$(nproc)" --timeout 1200
