# lidar-denoise: Velodyne VLS-128 (Alpha Prime), 10 Hz. Keys not given take their defaults
# (see vlp16.yaml for the full list).
sensor:
  model: VLS-128
  calibration: ""            # empty = built-in VLS-128 table
  port: 2368
  return_mode: strongest
  rpm: 600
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
  degraded:
    enabled: true            # fall back to DROR if the network falls behind
dds:
  prefix: lidar
  frame_id: velodyne
  layout: organized
