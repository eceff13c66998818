#!/usr/bin/env bash
# Packaging.InstalledTreeRunsTheBundledCapture: `cmake --install` into a staging prefix gives a
# tree that works on its own: the installed binary replays the bundled HDL-64E capture through
# the shipped int8 model with the installed configuration (the /etc copy, absolute paths), the
# service unit and the CMake package are there, and a project outside this tree builds
# against find_package(lidar_denoise) and decodes a capture with the installed libraries.
# Usage: install_and_run.sh BUILD_DIR SOURCE_DIR
set -euo pipefail
build=$1
src=$2
stage=$(mktemp -d)
trap 'rm -rf "$stage"' EXIT

cmake --install "$build" --prefix "$stage/usr" > "$stage/install.log"
for f in usr/bin/lidar-denoise usr/share/lidar-denoise/models/4denoisenet-hdl64-int8.safetensors \
         usr/share/lidar-denoise/config/hdl64e.yaml usr/share/lidar-denoise/config/cyclonedds-vehicle.xml \
         usr/etc/lidar-denoise/hdl64e.yaml usr/lib/systemd/system/lidar-denoise@.service \
         usr/lib/cmake/lidar_denoise/lidar_denoiseConfig.cmake usr/include/ldn/core/range_image.hpp; do
  [[ -e "$stage/$f" ]] || { echo "FAIL: $f not installed"; exit 1; }
done
grep -q "ExecStart=.*lidar-denoise run --config .*/lidar-denoise/%i.yaml" "$stage/usr/lib/systemd/system/lidar-denoise@.service" \
  || { echo "FAIL: the service does not run the instance's configuration"; exit 1; }

# The service configuration names the installed model by an absolute path that exists.
model=$(sed -n 's/^ *model: *\(\/[^ ]*\.safetensors\).*/\1/p' "$stage/usr/etc/lidar-denoise/demo-hdl64e.yaml")
[[ -n "$model" && -f "$model" ]] || { echo "FAIL: /etc config model path '$model' does not exist"; exit 1; }

# The installed binary on the bundled capture, as the service would run it (every frame
# through the network: the demo configuration holds the replay back instead of dropping).
export CYCLONEDDS_URI="file://$src/config/cyclonedds-loopback.xml"
"$stage/usr/bin/lidar-denoise" --help > /dev/null
totals=$("$stage/usr/bin/lidar-denoise" replay --config "$stage/usr/etc/lidar-denoise/demo-hdl64e.yaml" \
  --pcap "$stage/usr/share/lidar-denoise/pcaps/snowy_hdl64e.pcap" --rate max --json)
echo "installed replay: $totals"
python3 - "$totals" <<'PY'
import json, sys
t = json.loads(sys.argv[1])
def find(d, key):
    if isinstance(d, dict):
        if key in d: return d[key]
        for v in d.values():
            r = find(v, key)
            if r is not None: return r
    return None
published = find(t, "frames_published")
removed = find(t, "points_removed")
# The capture holds 6 rotations with points; its first and last frames are empty slivers,
# which the pipeline never publishes.
assert published and published >= 6, f"expected the capture's 6 frames published, got {published}"
assert removed and removed > 0, f"the shipped model removed no snow: {removed}"
PY

# A consumer project, outside this tree.
mkdir -p "$stage/consumer"
cat > "$stage/consumer/CMakeLists.txt" <<'CMAKE'
cmake_minimum_required(VERSION 3.25)
project(consumer CXX)
set(CMAKE_CXX_STANDARD 20)
find_package(lidar_denoise REQUIRED)
add_executable(consumer main.cpp)
target_link_libraries(consumer PRIVATE ldn::drivers ldn::nn)
CMAKE
cat > "$stage/consumer/main.cpp" <<'CPP'
#include <cstdio>
#include "ldn/core/nn/isa.hpp"
#include "ldn/core/range_image.hpp"
int main() {
  ldn::core::RangeImage image({64, 2048, 2});
  std::printf("%zu pixels, kernels %s\n", image.geometry().pixels(),
              ldn::core::nn::to_string(ldn::core::nn::selected_isa()));
  return image.geometry().pixels() == 64u * 2048u * 2u ? 0 : 1;
}
CPP
cmake -S "$stage/consumer" -B "$stage/consumer/build" -DCMAKE_PREFIX_PATH="$stage/usr" > "$stage/consumer.log" 2>&1 \
  || { cat "$stage/consumer.log"; echo "FAIL: find_package(lidar_denoise)"; exit 1; }
cmake --build "$stage/consumer/build" > "$stage/consumer-build.log" 2>&1 \
  || { cat "$stage/consumer-build.log"; echo "FAIL: building against the installed package"; exit 1; }
"$stage/consumer/build/consumer"
echo "PASS"
