# lidar-denoise: Velodyne VLP-16 (Puck), 10 Hz, strongest return.
# Every key is shown with its default unless noted; unknown keys are errors.
sensor:
  model: VLP-16              # auto | VLP-16 | VLP-32C | HDL-32E | HDL-64E-S2 | HDL-64E-S3 | VLS-128 | OS-...
  calibration: ""            # db.xml or ros-drivers YAML; empty = built-in VLP-16 table
  address: 0.0.0.0           # local address to bind
  port: 2368                 # lidar data port (position packets on 8308 are ignored)
  source_address: ""         # accept only this sensor, e.g. 192.168.1.201; empty = any
  cut_angle_deg: 0.0         # azimuth where one frame ends and the next begins
  return_mode: strongest     # auto | strongest | last | dual
  rpm: 600                   # 300..1200; remove to estimate from the packets
  receive_buffer_bytes: 8388608  # SO_RCVBUF request (capped by net.core.rmem_max)
  gap_timeout_s: 0.2         # release a frame when the sensor goes quiet this long
  time_source: receive       # header stamps: receive (host time of the frame's first packet,
                             #   as ROS drivers without PTP/GPS) | sensor (the packet time:
                             #   wall time only with a GPS/PTP-synchronised sensor)

filter:
  type: 4dn                  # passthrough | dror | dsor | lior | freespace | freespace+dror | 4dn
  model: ../models/4denoisenet-lidar-int8.safetensors  # 4DenoiseNet weights, required for 4dn:
                             #   the sensor-agnostic model (models/README.md), int8
  precision: int8            # 4dn: fp32 (../models/4denoisenet-lidar.safetensors), or int8 with
                             #   a model made by `lidar-denoise quantize`
  backend: native            # native | onednn | portable (4dn convolutions). native: own AVX-512
                             #   kernels, no heap allocation per frame; onednn: the library (a few
                             #   allocations inside every convolution); portable: plain C++/Eigen
  threads: 2                 # engine threads (4dn)
  threshold: 0.5             # snow probability above which a point is removed (4dn)
  intensity_scale: 1.0       # 4dn models that read intensity (the opt-in
                             #   ../models/4denoisenet-lidar-intensity-int8.safetensors,
                             #   models/README.md): factor to their 0..255 (1 for every driver's
                             #   reflectivity byte); 0 = do not use the sensor's intensity.
                             #   Models without it ignore the key
  # Classical filters (core::filters). Every section has the neighbour search window:
  # (2 * half_window_rows + 1) x (2 * half_window_cols + 1) pixels of the range image, columns
  # wrapping around the rotation when wrap_columns is true.
  dror:                      # types dror and freespace+dror, and the degraded-mode fallback:
                             #   as set below it removes 0.49 % of a clean VLP-16 scan (README,
                             #   "Classical filters on clean scans"); the paper's beta 3, k 3
                             #   removed 2.46 %
    radius_multiplier: 10.0       # not a default (3): search radius = max(min_search_radius_m,
    azimuth_resolution_deg: auto  #   radius_multiplier * range * azimuth resolution);
                                  #   auto = the sensor's: 360 deg / columns of its frame
    min_search_radius_m: 0.04
    min_neighbours: 1             # not a default (3): fewer neighbours within the radius =
                                  #   snow. With the paper's beta 3, k 3 too many real points
                                  #   of a 16-ring scan have no 3 neighbours that near.
    half_window_rows: 2
    half_window_cols: 4
    wrap_columns: true
  dsor:                      # type dsor: snow when the mean distance to the k nearest
    neighbours: 5            #   neighbours exceeds (mu + std_multiplier * sigma) *
    std_multiplier: 0.01     #   range_multiplier * range; neighbours: 1..32
    range_multiplier: 0.05
    half_window_rows: 2
    half_window_cols: 4
    wrap_columns: true
  lior:                      # type lior: dim (< intensity_threshold) near points with fewer than
    intensity_threshold: 8.0 #   min_neighbours points within search_radius_m are snow
    detection_range_m: 71.235
    search_radius_m: 0.1
    min_neighbours: 3
    half_window_rows: 2
    half_window_cols: 4
    wrap_columns: true
  freespace:                 # types freespace and freespace+dror: a point well in front of what
    margin_m: 0.3            #   the previous frame saw on the same ray (by margin_m +
    relative_margin: 0.05    #   relative_margin * previous range) is snow
    empty_previous: ignore   # previous pixel without a return: ignore | veto | free
    surface: nearest         # compare with the nearest | farthest previous return of the window
    half_window_rows: 0
    half_window_cols: 0
    wrap_columns: true

pipeline:
  deadline_ms: 0             # frame complete -> published; 0 = one frame period
  overload: drop_oldest      # drop_oldest (live) | block (offline replay at --rate max)
  queue_depth: 1             # frames waiting before filter and before publish
  packet_ring_bytes: 16777216
  stats_period_s: 1.0        # console report; 0 = off
  degraded:
    enabled: true            # switch to the DROR fallback after repeated deadline misses
    after_misses: 3
    recover_after: 20
  stages:                    # cpu: -1 = no affinity; priority: 1..99 = SCHED_FIFO, 0 = normal
    receive:  {cpu: -1, priority: 0}
    assemble: {cpu: -1, priority: 0}
    filter:   {cpu: -1, priority: 0}
    publish:  {cpu: -1, priority: 0}

dds:
  domain: 0                  # ROS_DOMAIN_ID
  prefix: lidar              # topics <prefix>/points, <prefix>/points_raw, ...
  frame_id: velodyne
  topics:
    points: true
    points_raw: false
    points_snow: false
    status: true
  layout: organized          # organized (rows x columns, NaN holes) | dense
  max_blocking_ms: 100       # reliable write timeout; a timeout counts as a dropped publish
  cyclone_config: ""         # Cyclone XML; empty = $CYCLONEDDS_URI
