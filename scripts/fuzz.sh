#!/usr/bin/env bash
# The libFuzzer targets of fuzz/ (one per parser; clang, ASan, UBSan; the `fuzz` preset in
# build-fuzz/). Builds them when needed, then:
#   scripts/fuzz.sh --list                  the targets
#   scripts/fuzz.sh TARGET SECONDS [ARG..]  fuzzes TARGET for SECONDS (ARGs go to libFuzzer)
#   scripts/fuzz.sh --all SECONDS           every target in turn, SECONDS each
# Each run starts from build-fuzz/corpus/TARGET (the corpus it grows), fuzz/corpus/TARGET
# (committed inputs: each once crashed the target, and a test in tests/ covers it), the seeds
# fuzz_make_seeds writes (encoded packets, captures, a scan, a safetensors file) and real files
# read where they lie: config/, pcaps/ and ../shared/data/ when present. A crash, leak, timeout
# or sanitizer report stops the run, leaves the input in build-fuzz/crashes/TARGET/ and makes
# the script fail (LDN_FUZZ_TIMEOUT: seconds one input may take, 25). The last lines say
# executions, exec/s and coverage (edges, features). LDN_FUZZ_NICE runs the fuzzer niced.
set -euo pipefail
cd "$(dirname "$0")/.."

readonly TARGETS=(velodyne_packet ouster_packet pcap_reader ouster_metadata velodyne_calibration
                  rt_config safetensors kitti_scan)
readonly BUILD=build-fuzz
readonly SHARED=${LDN_SHARED_DATA_DIR:-../shared/data}

usage() {
  sed -n '2,13p' "$0" | sed 's/^# \{0,1\}//'
  exit 2
}

build() {
  mkdir -p "$BUILD/logs"
  if ! { [[ -f $BUILD/build.ninja ]] || cmake --preset fuzz; } >"$BUILD/logs/build.log" 2>&1 ||
     ! cmake --build --preset fuzz -j "$(nproc)" >>"$BUILD/logs/build.log" 2>&1; then
    tail -40 "$BUILD/logs/build.log" >&2
    echo "fuzz: building the targets failed (log $BUILD/logs/build.log)" >&2
    exit 1
  fi
}

# Real files of a target, linked (never copied) into one folder libFuzzer reads.
link_real_files() {
  local target=$1 dir=$2
  local files=()
  case $target in
    pcap_reader)
      # Small captures as they are; only the first 64 KiB of the bundled ones (a cut capture is
      # a capture too, and long inputs slow every execution).
      [[ -d $SHARED ]] && mapfile -t files < <(find "$SHARED" -name '*.pcap*' -size -256k)
      for p in pcaps/*.pcap; do head -c 65536 "$p" >"$dir/head-$(basename "$p")"; done ;;
    ouster_metadata)
      files=(pcaps/*.json)
      [[ -d $SHARED ]] && mapfile -t -O "${#files[@]}" files < <(find "$SHARED/ouster" -name '*.json') ;;
    velodyne_calibration)
      files=(config/calibration/*)
      [[ -d $SHARED ]] && mapfile -t -O "${#files[@]}" files < <(find "$SHARED/velodyne" \( -name '*.xml' -o -name '*.yaml' \)) ;;
    rt_config) files=(config/*.yaml) ;;
  esac
  local f
  for f in "${files[@]}"; do
    ln -sf "$(realpath "$f")" "$dir/$(echo "$f" | tr '/' '_')"
  done
}

run_target() {
  local target=$1 seconds=$2
  shift 2
  local corpus=$BUILD/corpus/$target crashes=$BUILD/crashes/$target
  local seeds=$BUILD/seeds/$target real=$BUILD/real/$target log=$BUILD/logs/$target.log
  mkdir -p "$corpus" "$crashes" "$seeds" "$real" "$BUILD/logs"
  rm -f "$real"/*
  link_real_files "$target" "$real"
  local dirs=("$corpus" "$seeds" "$real")
  [[ -d fuzz/corpus/$target ]] && dirs+=("fuzz/corpus/$target")
  echo "fuzz: $target for ${seconds} s (log $log)"
  local rc=0
  UBSAN_OPTIONS=print_stacktrace=1:halt_on_error=1 \
    nice -n "${LDN_FUZZ_NICE:-0}" "$BUILD/fuzz/fuzz_$target" -max_total_time="$seconds" \
    -print_final_stats=1 -timeout="${LDN_FUZZ_TIMEOUT:-25}" -rss_limit_mb=2560 \
    -artifact_prefix="$crashes/" "$@" "${dirs[@]}" >"$log" 2>&1 || rc=$?
  local last_line  # libFuzzer's last status line: DONE, or the last before a failure
  last_line=$(grep -E '^#[0-9]+[[:space:]].* cov: ' "$log" | tail -1 || true)
  printf 'fuzz: %-20s executions %s, exec/s %s, cov %s, ft %s\n' "$target" \
    "$(sed -n 's/^stat::number_of_executed_units: *//p' "$log")" \
    "$(sed -n 's/^stat::average_exec_per_sec: *//p' "$log")" \
    "$(sed -n 's/.* cov: \([0-9]*\).*/\1/p' <<<"$last_line")" \
    "$(sed -n 's/.* ft: \([0-9]*\).*/\1/p' <<<"$last_line")"
  if [[ $rc -ne 0 ]]; then
    echo "fuzz: $target FAILED (exit $rc); input in $crashes/, report:" >&2
    grep -E -A30 'ERROR: |runtime error|SUMMARY' "$log" | head -60 >&2 || tail -40 "$log" >&2
    return 1
  fi
}

[[ $# -ge 1 ]] || usage
case $1 in
  --list) printf '%s\n' "${TARGETS[@]}"; exit 0 ;;
  -h|--help) usage ;;
esac
[[ $# -ge 2 && $2 =~ ^[0-9]+$ ]] || usage
build
rm -rf "$BUILD/seeds"
"$BUILD/fuzz/fuzz_make_seeds" "$BUILD/seeds"
if [[ $1 == --all ]]; then
  failed=0
  for t in "${TARGETS[@]}"; do run_target "$t" "$2" || failed=1; done
  exit $failed
fi
[[ " ${TARGETS[*]} " == *" $1 "* ]] || { echo "fuzz: no target '$1' (--list)" >&2; exit 2; }
target=$1 seconds=$2
shift 2
run_target "$target" "$seconds" "$@"
