#!/usr/bin/env bash
# The default build must run on a CPU without AVX-512: under qemu-user's Haswell model (AVX2 +
# FMA, no AVX-512) the CLI's bench and the engine's golden parity tests run without an illegal
# instruction, and bench reports kernels the emulated CPU has. Exit 77 (ctest: skipped) when
# qemu-x86_64 (Debian qemu-user) is not installed.
# Usage: run_on_avx2_only_cpu.sh LIDAR_DENOISE TEST_NN
set -euo pipefail
cli=$1
test_nn=$2
qemu=$(command -v qemu-x86_64 || true)
if [[ -z "$qemu" ]]; then
  echo "skipped: qemu-x86_64 not found (Debian package qemu-user)"
  exit 77
fi
emulate=("$qemu" -cpu Haswell)

report=$("${emulate[@]}" "$cli" bench --random-weights --size 16x64 --runs 1 --warmup 0 --json)
echo "bench under qemu -cpu Haswell: $report"
python3 - "$report" <<'PY'
import json, sys
r = json.loads(sys.argv[1])
assert r["cpu_isa"] == "avx2", f"the emulated Haswell should be detected as avx2, got {r['cpu_isa']}"
assert r["isa"] == "avx2", f"the AVX2 kernels should run on an AVX2 CPU, got {r['isa']}"
PY
# int8 too: the AVX2 kernel, not the VNNI one.
report=$("${emulate[@]}" "$cli" bench --random-weights --precision int8 --size 16x64 --runs 1 --warmup 0 --json)
echo "int8 bench under qemu -cpu Haswell: $report"
python3 - "$report" <<'PY'
import json, sys
r = json.loads(sys.argv[1])
assert r["isa"] == "avx2", f"the AVX2 int8 kernel should run on an AVX2 CPU, got {r['isa']}"
PY
# One small-grid golden parity case, the native backend (the 64 x 256 grid and the other
# backends take minutes under emulation; the native one is what the CPU check protects), and
# the AVX2 int8 kernels' bit-exactness and the AVX2 head, with the dispatch the emulated CPU
# gives.
parity=$("${emulate[@]}" "$test_nn" --gtest_filter='*NnParity.*/golden_16x64_native_t1:NnInt8Kernels.Avx2*' 2>/dev/null)
echo "$parity" | tail -3
# A filter that matched nothing would pass silently: the four cases must have run and passed.
grep -q '^\[  PASSED  \] 4 tests' <<< "$parity"
