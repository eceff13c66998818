#!/usr/bin/env bash
# The bytes a replay publishes, as `echo --raw` receives them off DDS, decode with Foxglove's
# ROS 2 deserializer to what echo itself decoded (check_wire.mjs): organized and dense clouds
# and the status topic. Usage: wire_interop.sh CLI SOURCE_DIR WORK_DIR
set -euo pipefail
source "$(dirname "$0")/interop_common.sh"

for layout in organized dense; do
  write_config "$layout"
  out=$work/$layout
  "$cli" echo --topic "$prefix/status" --type ldn/msg/PipelineStatus --raw "$out/status" \
    --domain "$domain" --timeout 60 --json >"$out.status.json" &
  status_pid=$!
  pids+=("$status_pid")
  "$cli" echo --topic "$prefix/points" --raw "$out/points" --out "$out/points" \
    --domain "$domain" --timeout 60 --json >"$out.points.json" &
  points_pid=$!
  pids+=("$points_pid")
  "$cli" replay --config "$work/replay.yaml" --pcap "$src/pcaps/snowy_hdl64e.pcap" --rate 1.0 \
    --wait-subscribers 1 --wait-timeout 20 --json >"$out.replay.json"
  sleep 1  # the last samples and the final status are in flight
  kill -INT "$points_pid" "$status_pid"
  wait "$points_pid"
  wait "$status_pid"
  node "$interop/check_wire.mjs" "$out/points" "$out/status" "$src/rt/msg"
done
