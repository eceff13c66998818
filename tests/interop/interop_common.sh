# Sourced by the interop tests: skips (exit 77, ctest SKIP_RETURN_CODE) without node or the
# pinned packages, and sets up loopback DDS in a domain and topic prefix of this run's own.
# Arguments of the sourcing script: CLI SOURCE_DIR WORK_DIR.
cli=$1
src=$2
work=$3
interop=$src/tests/interop
if ! command -v node >/dev/null 2>&1; then
  echo "SKIP: node is not installed (the interop checks run Foxglove's JavaScript readers)"
  exit 77
fi
if [[ ! -d $interop/node_modules/@mcap/core || ! -d $interop/node_modules/@foxglove/rosmsg2-serialization ]]; then
  echo "SKIP: tests/interop/node_modules missing: run 'npm ci' in tests/interop"
  exit 77
fi
rm -rf "$work"
mkdir -p "$work"
export CYCLONEDDS_URI="file://$src/config/cyclonedds-loopback.xml"
# Random like the C++ tests' test_domain(), so parallel runs do not see each other.
domain=$((1 + $(od -An -N2 -tu2 /dev/urandom) % 200))
prefix="ldn_interop_$$"
pids=()
cleanup() {
  for pid in "${pids[@]}"; do kill "$pid" 2>/dev/null || true; done
}
trap cleanup EXIT
# A replay configuration for the bundled HDL-64E capture with every topic on.
write_config() {
  cat >"$work/replay.yaml" <<YAML
sensor: {model: HDL-64E-S3, calibration: $src/config/calibration/hdl64e-ideal.yaml, port: 2368}
filter: {type: dror}
pipeline: {stats_period_s: 0}
dds:
  domain: $domain
  prefix: $prefix
  frame_id: velodyne
  layout: ${1:-organized}
  topics: {points_raw: true, points_snow: true, status: true}
YAML
}
