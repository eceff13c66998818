# lidar-denoise: Ouster OS-1-128, 1024x10, low-bandwidth profile (RNG15_RFL8_NIR8).
sensor:
  model: OS-1-128
  metadata: ../../shared/data/ouster/pcaps/OS-1-128_v2.3.0_1024x10.json
  port: 7502
  return_mode: auto
filter:
  type: 4dn
  model: ../models/4denoisenet-lidar-int8.safetensors   # the sensor-agnostic model, int8
  precision: int8            # fp32 with ../models/4denoisenet-lidar.safetensors
  threads: 2
  threshold: 0.5
  # The degraded-mode fallback: DROR with the sensor's own azimuth resolution, beta 10, k 1
  # (README, "Classical filters on clean scans").
  dror:
    radius_multiplier: 10.0
    min_neighbours: 1
pipeline:
  deadline_ms: 0
  overload: drop_oldest
  queue_depth: 1
  degraded:
    enabled: true            # fall back to DROR if the network falls behind
dds:
  prefix: ouster
  frame_id: os_sensor
  layout: dense
  topics:
    points_raw: true
    points_snow: true
