# ldn_velodyne: Velodyne 1206-byte packets <-> core::RangeImage (decoder, calibration, encoder).
add_library(ldn_velodyne
  src/calibration.cpp
  src/decoder.cpp
  src/default_tables.cpp
  src/encoder.cpp
  src/layout.cpp
  src/model.cpp
  src/packet.cpp
  src/vendor.cpp)
target_include_directories(ldn_velodyne PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(ldn_velodyne PUBLIC ldn_drivers_common PRIVATE yaml-cpp Boost::boost)
