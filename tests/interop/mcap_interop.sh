#!/usr/bin/env bash
# Recordings of the bundled capture open in @mcap/core and decode with Foxglove's ROS 2
# deserializer (check_mcap.mjs), zstd and uncompressed; a recording killed with SIGKILL still
# gives the streaming reader its complete chunks (check_truncated_mcap.mjs).
# Usage: mcap_interop.sh CLI SOURCE_DIR WORK_DIR
set -euo pipefail
source "$(dirname "$0")/interop_common.sh"
write_config
pcap=$src/pcaps/snowy_hdl64e.pcap
topics=("/$prefix/points" "/$prefix/points_raw" "/$prefix/points_snow" "/$prefix/status")

for compression in zstd none; do
  "$cli" replay --config "$work/replay.yaml" --pcap "$pcap" --rate 1.0 \
    --record "$work/$compression.mcap" --record-compression "$compression" --json \
    >"$work/$compression.json"
  node "$interop/check_mcap.mjs" "$work/$compression.mcap" "$work/$compression.json" velodyne \
    "${topics[@]}"
done

# Killed mid-recording: replay loops until the file holds a few chunks.
"$cli" replay --config "$work/replay.yaml" --pcap "$pcap" --rate 1.0 --loop \
  --record "$work/killed.mcap" >/dev/null 2>&1 &
replay_pid=$!
pids+=("$replay_pid")
for _ in $(seq 300); do
  size=$(stat -c %s "$work/killed.mcap" 2>/dev/null || echo 0)
  ((size > 8000000)) && break
  kill -0 "$replay_pid" 2>/dev/null || { echo "replay --record ended early"; exit 1; }
  sleep 0.1
done
kill -KILL "$replay_pid"
wait "$replay_pid" || true
node "$interop/check_truncated_mcap.mjs" "$work/killed.mcap" velodyne
