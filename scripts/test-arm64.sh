#!/usr/bin/env bash
# ARM64: cross-compiles core/ (range image, 4DenoiseNet engine, classical filters) and its
# tests with Debian's g++-aarch64-linux-gnu (cmake/toolchains/aarch64-linux-gnu.cmake, build in
# build-arm64/), then runs them under qemu-user twice: on `-cpu max` (Advanced SIMD and the
# dot-product extension: the neon and neon-dot kernels) and on `-cpu cortex-a57` (Advanced
# SIMD only: the neon float kernels, the portable int8 ones). Correctness under emulation, not
# timing. Emulation is slow (the portable float network alone takes seconds per 16 x 64
# frame), so the run is the kernel tests on small grids, the ISA dispatch, the zero-allocation
# checks of the kernels and one whole-network golden parity case on the 16 x 64 grid.
# Needs the packages of scripts/install-deps.sh. Usage: scripts/test-arm64.sh [BUILD_DIR]
set -euo pipefail
cd "$(dirname "$0")/.."
build=${1:-build-arm64}
start=$SECONDS

launcher=()
if command -v ccache > /dev/null; then
  launcher=(-DCMAKE_CXX_COMPILER_LAUNCHER=ccache -DCMAKE_C_COMPILER_LAUNCHER=ccache)
  # Paths relative to the checkout, so another clone of the repository hits the same cache.
  export CCACHE_BASEDIR=${CCACHE_BASEDIR:-$PWD}
fi
cmake -S . -B "$build" -G Ninja \
  -DCMAKE_TOOLCHAIN_FILE=cmake/toolchains/aarch64-linux-gnu.cmake \
  -DCMAKE_BUILD_TYPE=Release -DLDN_CORE_ONLY=ON -DLDN_BUILD_BENCH=OFF \
  -DLDN_GTEST_SOURCE_DIR=/usr/src/googletest "${launcher[@]}"
cmake --build "$build" -j "$(nproc)" --target test_core test_nn test_filters
built=$SECONDS

# The cross toolchain's C library first (the multiarch one from libssl-dev:arm64's
# dependencies is in ld.so.cache; mixing it with the cross dynamic loader hangs threads).
qemu=(qemu-aarch64 -L /usr/aarch64-linux-gnu -E LD_LIBRARY_PATH=/usr/aarch64-linux-gnu/lib)

nn_filter='NnKernels.*:NnInt8Kernels.*:NnArena.*:NnThreadPool.*:NnWeights.*:NnReturns.*'
nn_filter+=':NnIsa.NamesRoundTripAndUnknownNamesAreRefused:NnIsa.SelectedIsaNeverExceedsTheCpuOrTheLimit'
nn_filter+=':NnIsa.EngineReportsTheKernelsTheCpuAndLimitAllow:NnIsa.ALimitOfAnotherArchitectureLeavesThePortableKernels'
nn_filter+=':NnIsa.ArmEngineRunsNeonFloatAndDotProductInt8Kernels:NnIsa.DetectsTheCpuTheRunExpects'
nn_filter+=':NnEngine.ABackendMissingFromTheBuildIsRefusedByName:NnInt8Engine.NativeAndPortableGiveTheSameProbabilitiesOnASmallGrid'
nn_filter+=':NnZeroAllocKernels.*:NnZeroAllocCounter.*'
nn_filter+=':Golden/NnParity.*/golden_16x64_native_t1'

failed=0
run() {  # run CPU EXPECTED_ISA BINARY [ARGS...]: the binary must pass and have run tests
  local cpu=$1 isa=$2 binary=$3
  shift 3
  local log
  log=$(mktemp)
  echo "--- qemu-aarch64 -cpu $cpu: $(basename "$binary") $*"
  if ! LDN_EXPECT_CPU_ISA=$isa "${qemu[@]}" -cpu "$cpu" "$build/$binary" "$@" > "$log" 2>&1; then
    cat "$log"
    echo "FAILED under -cpu $cpu: $binary"
    failed=1
  fi
  grep -E '^\[ *(PASSED|FAILED|SKIPPED) *\]|tests? from .* ran' "$log" | grep -v ', listed below' || true
  # What the emulated run spends its time on, to keep it within a few minutes of CI.
  grep -E '^\[ +OK \] .* \([0-9]{4,} ms\)$' "$log" | sed 's/^\[ *OK \]/  slow:/' || true
  # A filter that matched nothing would pass silently.
  if ! grep -qE '^\[  PASSED  \] [1-9]' "$log"; then
    echo "no test passed under -cpu $cpu: $binary"
    failed=1
  fi
  rm -f "$log"
}

for target in "max neon-dot" "cortex-a57 neon"; do
  read -r cpu isa <<< "$target"
  run "$cpu" "$isa" tests/core/test_core
  run "$cpu" "$isa" tests/core/filters/test_filters
  run "$cpu" "$isa" tests/core/nn/test_nn --gtest_filter="$nn_filter"
done

echo "test-arm64: cross build $((built - start)) s, qemu runs $((SECONDS - built)) s"
if [[ $failed -ne 0 ]]; then
  echo "test-arm64: FAILED"
  exit 1
fi
echo "test-arm64: every ARM64 run passed"
