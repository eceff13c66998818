# lidar-denoise: Ouster OS-1-64, 1024x10. The sensor metadata (GET /api/v1/sensor/metadata)
# is required; the path is relative to this file.
sensor:
  model: OS-1-64
  metadata: ../../shared/data/ouster/pcaps/OS-1-64_sensor_config_reduced.json
  port: 7502                 # lidar port (IMU packets on 7503 are ignored)
  return_mode: auto
filter:
  type: 4dn
  model: ../models/4denoisenet-lidar-int8.safetensors   # the sensor-agnostic model, int8
  precision: int8            # fp32 with ../models/4denoisenet-lidar.safetensors
  threads: 2
  threshold: 0.5
  # The degraded-mode fallback: DROR with the sensor's own azimuth resolution (0.35 deg at
  # 1024 columns), beta 10, k 1 removes 0.42 % of a clean OS-1-64 scan; the paper's beta 3, k 3
  # removed 5.7 % (README, "Classical filters on clean scans").
  dror:
    radius_multiplier: 10.0
    min_neighbours: 1
pipeline:
  deadline_ms: 0
  overload: drop_oldest
  degraded:
    enabled: true            # fall back to DROR if the network falls behind
dds:
  prefix: ouster
  frame_id: os_sensor
  layout: organized
