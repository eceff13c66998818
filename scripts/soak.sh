#!/usr/bin/env bash
# Soak test: N minutes of looped replay of pcaps/snowy_hdl64e.pcap at the sensor's 10 Hz
# through the int8 4DenoiseNet (config/hdl64e.yaml) to a DDS `echo` subscriber, on loopback.
# Samples the publisher's RSS every 10 s; a third of the way in, stops the subscriber (SIGSTOP)
# for 10 s; two thirds in, kills the publisher (SIGKILL) and starts it again while echo keeps
# running. Prints RSS at start and end, frames published, dropped and received, what echo
# counted as missed, and whether echo received frames again after the restart.
#
#   scripts/soak.sh [--minutes N] [--build DIR] [--json]
set -euo pipefail

minutes=10
build=build
json=0
while [[ $# -gt 0 ]]; do
  case "$1" in
    --minutes) minutes="$2"; shift 2 ;;
    --build) build="$2"; shift 2 ;;
    --json) json=1; shift ;;
    -h|--help) sed -n '2,10p' "$0"; exit 0 ;;
    *) echo "soak.sh: unknown argument $1 (see --help)" >&2; exit 2 ;;
  esac
done
[[ "$minutes" =~ ^[0-9]+$ && "$minutes" -ge 1 ]] || { echo "soak.sh: --minutes N, N >= 1" >&2; exit 2; }

root="$(cd "$(dirname "$0")/.." && pwd)"
cli="$root/$build/lidar-denoise"
[[ -x "$cli" ]] || { echo "soak.sh: $cli not found (build it first)" >&2; exit 2; }
work="$(mktemp -d /tmp/ldn-soak.XXXXXX)"
domain=$((100 + RANDOM % 100))
prefix="soak$$"
export CYCLONEDDS_URI="file://$root/config/cyclonedds-loopback.xml"

# config/hdl64e.yaml with absolute paths, its own DDS domain and a status line every second.
sed -e "s|calibration: calibration/|calibration: $root/config/calibration/|" \
    -e "s|model: \.\./models/|model: $root/models/|" \
    -e "s|^  prefix: lidar|  domain: $domain\n  prefix: $prefix|" \
    "$root/config/hdl64e.yaml" > "$work/soak.yaml"

total_s=$((minutes * 60))
pids=()
cleanup() { for p in "${pids[@]}"; do kill "$p" 2>/dev/null || true; done; }
trap cleanup EXIT

"$cli" echo --topic "$prefix/points" --domain "$domain" --timeout $((total_s + 120)) \
  > "$work/echo.txt" 2> "$work/echo.err" &
echo_pid=$!
pids+=("$echo_pid")

start_replay() {
  "$cli" replay --config "$work/soak.yaml" --pcap "$root/pcaps/snowy_hdl64e.pcap" --loop \
    --json > "$work/replay$1.json" 2> "$work/replay$1.err" &
  replay_pid=$!
  pids+=("$replay_pid")
}
rss_kb() { awk '/^VmRSS/ {print $2}' "/proc/$1/status" 2>/dev/null || echo 0; }
# From the last status line: "frames A assembled, ..., D dropped, P published, ...".
last_published() { grep -o '[0-9]* dropped, [0-9]* published' "$1" | tail -1 | cut -d' ' -f3; }
last_dropped() { grep -o '[0-9]* dropped, [0-9]* published' "$1" | tail -1 | cut -d' ' -f1; }

start_replay 1
rss_first=() rss_second=()
stopped=0 killed=0 received_at_kill=0
for ((t = 10; t <= total_s; t += 10)); do
  sleep 10
  if ((killed)); then rss_second+=("$(rss_kb "$replay_pid")"); else rss_first+=("$(rss_kb "$replay_pid")"); fi
  if ((!stopped && t >= total_s / 3)); then
    kill -STOP "$echo_pid"; sleep 10; kill -CONT "$echo_pid"; stopped=1
  fi
  if ((!killed && t >= 2 * total_s / 3)); then
    published_first="$(last_published "$work/replay1.err")"
    dropped_first="$(last_dropped "$work/replay1.err")"
    kill -KILL "$replay_pid"; wait "$replay_pid" 2>/dev/null || true
    received_at_kill="$(grep -c '^frame ' "$work/echo.txt" || true)"
    killed=1
    start_replay 2
  fi
done
kill -INT "$replay_pid"; wait "$replay_pid" || true
sleep 2
kill -INT "$echo_pid"; wait "$echo_pid" || true
trap - EXIT

published_second="$(python3 -c "import json;print(json.load(open('$work/replay2.json'))['frames_published'])")"
dropped_second="$(python3 -c "import json;print(json.load(open('$work/replay2.json'))['frames_dropped'])")"
received="$(grep -c '^frame ' "$work/echo.txt" || true)"
summary="$(tail -1 "$work/echo.txt")"
missed="$(sed -n 's/.*missed \([0-9]*\) frames in \([0-9]*\) gaps.*/\1/p' <<< "$summary")"
gaps="$(sed -n 's/.*missed \([0-9]*\) frames in \([0-9]*\) gaps.*/\2/p' <<< "$summary")"
lost="$(sed -n 's/.*DDS samples lost \([0-9]*\).*/\1/p' <<< "$summary")"
recovered=false
((received > received_at_kill)) && recovered=true
published=$(( ${published_first:-0} + published_second ))
dropped=$(( ${dropped_first:-0} + dropped_second ))

if ((json)); then
  printf '{"minutes":%d,"rss_kb_start":%s,"rss_kb_before_kill":%s,"rss_kb_restart_start":%s,"rss_kb_end":%s,' \
    "$minutes" "${rss_first[0]:-0}" "${rss_first[-1]:-0}" "${rss_second[0]:-0}" "${rss_second[-1]:-0}"
  printf '"frames_published":%d,"frames_dropped":%d,"frames_received":%d,"frames_missed":%s,"gaps":%s,' \
    "$published" "$dropped" "$received" "${missed:-0}" "${gaps:-0}"
  printf '"samples_lost":%s,"received_at_kill":%d,"echo_recovered":%s,"logs":"%s"}\n' \
    "${lost:-0}" "$received_at_kill" "$recovered" "$work"
else
  echo "soak: $minutes min, logs in $work"
  echo "  publisher RSS: ${rss_first[0]:-0} kB at 10 s, ${rss_first[-1]:-0} kB before SIGKILL;" \
       "restarted: ${rss_second[0]:-0} kB, ${rss_second[-1]:-0} kB at the end"
  echo "  frames: $published published (${published_first:-0} before the kill), $dropped dropped," \
       "$received received by echo (missed ${missed:-0} in ${gaps:-0} gaps, DDS samples lost ${lost:-0})"
  echo "  echo after the publisher's restart: $((received - received_at_kill)) frames" \
       "($([[ $recovered == true ]] && echo recovered || echo 'did NOT recover'))"
fi
[[ $recovered == true ]]
