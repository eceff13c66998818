#!/usr/bin/env bash
# The README's before/after pictures: frame 2 of the bundled snowy VLP-32C capture
# (pcaps/snowy_vlp32c.pcap) through the VLP-32C 4DenoiseNet model (models/4denoisenet-vlp32c), drawn by
# `lidar-denoise render` into docs/images/ (range image before and after, bird's-eye view).
#
#   scripts/render-readme.sh [BUILD_DIR]     (default: build; the binary must be built)
#
# Each PNG must stay under 300 KB (they are committed); the script fails otherwise.
set -euo pipefail
cd "$(dirname "$0")/.."
cli="${1:-build}/lidar-denoise"
if [[ ! -x "$cli" ]]; then
  echo "render-readme: $cli not found; build first (cmake --build --preset default)" >&2
  exit 1
fi
work="$(mktemp -d)"
trap 'rm -rf "$work"' EXIT
"$cli" render pcaps/snowy_vlp32c.pcap --frame 2 --filter 4dn \
  --weights models/4denoisenet-vlp32c.safetensors --out "$work" --json > "$work/summary.json"
mkdir -p docs/images
for view in before after bev; do
  file="docs/images/snowy_vlp32c_${view}.png"
  cp "$work/snowy_vlp32c_000002_${view}.png" "$file"
  size=$(stat -c %s "$file")
  if (( size > 300 * 1024 )); then
    echo "render-readme: $file is $size bytes, over the 300 KB limit" >&2
    exit 1
  fi
  echo "wrote $file ($size bytes)"
done
python3 - "$work/summary.json" <<'PY'
import json, sys
summary = json.load(open(sys.argv[1]))
print(f"{summary['removed']} of {summary['points']} points removed")
PY
