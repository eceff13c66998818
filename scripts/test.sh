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
# Under ASan + UBSan, any report failing its test: in CI the suites of what reads outside input
# (core, the classical filters, pcap/UDP, Velodyne and Ouster decoding, the stream router),
# which keeps .ci/run within its time; LDN_SANITIZER_TESTS=all builds and runs the whole suite,
# less what the debug test preset excludes (README, "Tests and real data").
sanitizer_tests=${LDN_SANITIZER_TESTS:-inputs}
if [[ $sanitizer_tests != 0 ]]; then
  cmake --preset debug
  if [[ $sanitizer_tests == all ]]; then
    cmake --build --preset debug -j "$(nproc)"
    ctest --preset debug
  else
    cmake --build --preset debug -j "$(nproc)" --target test_core test_filters test_io \
      test_drivers test_velodyne test_ouster
    ctest --preset debug -L '^(core|core/filters|drivers|drivers/io|drivers/velodyne|drivers/ouster)$'
  fi
fi
