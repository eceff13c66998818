# lidar-denoise: Velodyne HDL-64E S3, 10 Hz, with the shipped 4DenoiseNet model. Every HDL-64E
# has its own calibration table (db.xml or ros-drivers YAML): point `calibration` at your unit's
# file. The one below is the idealised unit of the bundled capture pcaps/snowy_hdl64e.pcap.
# Paths are relative to this file.
sensor:
  model: HDL-64E-S3
  calibration: calibration/hdl64e-ideal.yaml
  port: 2368
  return_mode: strongest
  rpm: 600
filter:
  type: 4dn
  model: ../models/4denoisenet-lidar-int8.safetensors   # int8: keeps up with 10 Hz on 2 cores (AVX-512)
  precision: int8            # fp32: ../models/4denoisenet-lidar.safetensors; SnowyKITTI-style
                             #   physics snow only: ../models/4denoisenet-hdl64-int8.safetensors
  threads: 2
  threshold: 0.5
  dror:                      # the degraded-mode fallback: with beta 5 (and the sensor's own
    radius_multiplier: 5.0   #   azimuth resolution) it removes 0.34 % of a clean HDL-64E scan,
                             #   with the paper's 3, 2.3 % (README, "Classical filters on clean
                             #   scans")
pipeline:
  deadline_ms: 250           # last packet -> published: one frame in the network, one queued
  overload: drop_oldest
  queue_depth: 2             # absorbs a frame that took longer than the sensor period
  degraded:
    enabled: true            # fall back to DROR if the network falls behind
    after_misses: 3
    recover_after: 50
  stages:
    receive:  {cpu: 0, priority: 60}
    assemble: {cpu: 0, priority: 55}
    filter:   {priority: 0}  # unpinned: the engine's two threads use both cores
    publish:  {cpu: 0, priority: 50}
dds:
  prefix: lidar
  frame_id: velodyne
  layout: organized
  topics:
    points_snow: true
