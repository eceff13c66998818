#!/usr/bin/env bash
# Installs the build dependencies, checks the formatting, builds the default preset and runs
# the whole test suite, then the ARM64 cross build's tests under emulation
# (scripts/test-arm64.sh), every fuzz target for LDN_FUZZ_SECONDS (default 60; 0 skips them)
# and the test suite again under ASan and UBSan (the debug preset; LDN_SANITIZER_TESTS=0 skips
# it).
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
# Every parser's libFuzzer target (fuzz/, clang with ASan and UBSan) from its corpus.
fuzz_seconds=${LDN_FUZZ_SECONDS:-60}
if [[ $fuzz_seconds -gt 0 ]]; then
  ./scripts/fuzz.sh --all "$fuzz_seconds"
fi
# The suite under ASan + UBSan, any report failing its test, less what the debug test preset
# excludes: the end-to-end runs of the shipped models and the installed tree (minutes each under
# ASan; their parts have their own tests) and the test that runs the build under qemu-user,
# where an ASan binary does not get through start-up (README, "Tests and real data").
if [[ ${LDN_SANITIZER_TESTS:-1} != 0 ]]; then
  cmake --preset debug
  cmake --build --preset debug -j "$(nproc)"
  ctest --preset debug
fi
