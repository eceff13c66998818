#!/usr/bin/env bash
# The product end to end on the bundled snowy HDL-64E capture: installs the build dependencies,
# builds, then replays pcaps/snowy_hdl64e.pcap through the shipped 4DenoiseNet model
# (config/demo-hdl64e.yaml), publishes the cleaned clouds on loopback Cyclone DDS as ROS 2
# PointCloud2, receives them with `lidar-denoise echo`, and prints what went through.
#
#   scripts/demo.sh [CAPTURE [CONFIG [RATE [INFO_ARGS...]]]]
#
# INFO_ARGS are what `lidar-denoise info` needs to read CAPTURE (the bundled HDL-64E capture
# needs its calibration; an Ouster capture finds CAPTURE.json by itself).
#
# RATE (default 1.0, the sensor's own 10 Hz) is the replay speed. The demo config holds the
# replay back rather than drop a frame; with config/hdl64e.yaml the live overload policy drops
# (and counts) any frame the network cannot filter in time.
set -euo pipefail
cd "$(dirname "$0")/.."
./scripts/install-deps.sh
cmake --preset default >/dev/null
cmake --build --preset default -j "$(nproc)"

capture="${1:-pcaps/snowy_hdl64e.pcap}"
config="${2:-config/demo-hdl64e.yaml}"
rate="${3:-1.0}"
if [[ $# -ge 4 ]]; then
  info_args=("${@:4}")
elif [[ $# -ge 1 ]]; then
  info_args=()
else
  info_args=(--calibration config/calibration/hdl64e-ideal.yaml)
fi
cli=./build/lidar-denoise
export CYCLONEDDS_URI="file://$PWD/config/cyclonedds-loopback.xml"
domain="${ROS_DOMAIN_ID:-0}"
info=$("$cli" info "$capture" "${info_args[@]}" --json)
complete=$(sed -n 's/.*"frames_complete": *\([0-9]*\).*/\1/p' <<<"$info" | head -n 1)
partial=$(sed -n 's/.*"frames_partial": *\([0-9]*\).*/\1/p' <<<"$info" | head -n 1)
frames=$(( ${complete:-0} + ${partial:-0} ))  # partial rotations at the ends are published too
if [[ "$frames" -lt 1 ]]; then
  echo "demo: no complete frame in $capture" >&2
  exit 1
fi

echo "== $capture: $frames frames -> $config -> DDS (domain $domain) -> echo"
received=$(mktemp)
trap 'rm -f "$received"' EXIT
"$cli" echo --topic lidar/points --count "$frames" --timeout 120 --domain "$domain" --json \
  >"$received" &
echo_pid=$!
"$cli" replay --config "$config" --pcap "$capture" --rate "$rate" --wait-subscribers 1 --wait-timeout 30
# Frames the overload policy dropped never arrive: give the subscriber a few seconds, then stop it.
for _ in $(seq 50); do kill -0 "$echo_pid" 2>/dev/null || break; sleep 0.2; done
kill -INT "$echo_pid" 2>/dev/null || true
wait "$echo_pid" || true
# echo's own latency compares with the sensor's clock, which a replayed capture does not share;
# the pipeline's end-to-end percentiles above are the latency to read here.
got_frames=$(sed -n 's/.*"frames": *\([0-9]*\).*/\1/p' "$received" | head -n 1)
got_points=$(sed -n 's/.*"points": *\([0-9]*\).*/\1/p' "$received" | head -n 1)
echo "== subscriber (lidar-denoise echo) received ${got_frames:-0} PointCloud2 frames, ${got_points:-0} points"
[[ "${got_frames:-0}" -gt 0 ]]
