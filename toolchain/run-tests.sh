#!/usr/bin/env bash
# Runs all tests on this machine: installs what the build needs (setup.sh),
# configures and builds the release preset, then runs every test with ctest.
#
#   bash toolchain/run-tests.sh
set -euo pipefail
cd "$(dirname "${BASH_SOURCE[0]}")/.."

bash toolchain/setup.sh
cmake --preset release
cmake --build --preset release
ctest --preset release
