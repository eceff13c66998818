# ldn_dataset: SemanticKITTI / SnowyKITTI readers and writers, the label sidecar of simulated
# captures, ring tables derived from scans, the point-wise evaluation behind `lidar-denoise
# eval` (classical filters and the 4DenoiseNet engine), and the snow statistics that compare
# simulated snow with real snow. Offline code.
add_library(ldn_dataset
  src/kitti.cpp
  src/evaluation.cpp
  src/label_sidecar.cpp
  src/snow_statistics.cpp
  src/rings.cpp
)
target_include_directories(ldn_dataset PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(ldn_dataset
  PUBLIC ldn_core ldn_nn nlohmann_json::nlohmann_json
  PRIVATE ldn_filters)
