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
assert r["isa"] in ("portable", "avx2"), f"kernels of an ISA the CPU lacks were chosen: {r['isa']}"
PY
# int8 too: the VNNI kernel must not be chosen.
report=$("${emulate[@]}" "$cli" bench --random-weights --precision int8 --size 16x64 --runs 1 --warmup 0 --json)
echo "int8 bench under qemu -cpu Haswell: $report"
python3 - "$report" <<'PY'
import json, sys
r = json.loads(sys.argv[1])
assert r["isa"] in ("portable", "avx2"), f"kernels of an ISA the CPU lacks were chosen: {r['isa']}"
PY
# One small-grid golden parity case, the native backend (the 64 x 256 grid and the other
# backends take minutes under emulation; the native one is what the CPU check protects).
parity=$("${emulate[@]}" "$test_nn" --gtest_filter='*NnParity.*/golden_16x64_native_t1' 2>/dev/null)
echo "$parity" | tail -3
# A filter that matched nothing would pass silently: the one case must have run and passed.
grep -q '^\[  PASSED  \] 1 test' <<< "$parity"
