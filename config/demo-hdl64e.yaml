# lidar-denoise: the demo (scripts/demo.sh) - the bundled snowy HDL-64E capture through the
# shipped int8 4DenoiseNet model at the sensor's own 10 Hz. The replay is held back rather than
# a frame dropped (overload: block), so every frame goes through the network even when the
# shared machine is briefly slower than the sensor; such frames count as deadline misses. For
# the production settings of a live 10 Hz sensor (frames dropped and counted, DROR fallback)
# see hdl64e.yaml. Paths are relative to this file.
sensor:
  model: HDL-64E-S3
  calibration: calibration/hdl64e-ideal.yaml
  port: 2368
  return_mode: strongest
  rpm: 600
filter:
  type: 4dn
  model: ../models/4denoisenet-lidar-int8.safetensors
  precision: int8
  backend: native
  threads: 2
  threshold: 0.5
pipeline:
  deadline_ms: 250           # last packet -> published, as in hdl64e.yaml
  overload: block            # an offline replay: every frame, the partial last one included, is filtered
  stats_period_s: 0
dds:
  prefix: lidar
  frame_id: velodyne
  layout: organized
  topics:
    points_snow: true
