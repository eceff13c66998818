#!/usr/bin/env bash
# Installs the build dependencies, checks the formatting, builds the default preset and runs
# the whole test suite, then the ARM64 cross build's tests under emulation
# (scripts/test-arm64.sh).
set -euo pipefail
cd "$(dirname "$0")/.."
./scripts/install-deps.sh
# Formatting first: a tracked C++ file that clang-format would change fails the run at once.
./scripts/check-format.sh
cmake --preset default
cmake --build --preset default -j "$(nproc)"
ctest --preset default
# core/ cross-compiled for ARM64 and its tests under qemu-user (with and without dot product).
./scripts/test-arm64.sh
