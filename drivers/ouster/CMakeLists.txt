# ldn_ouster: Ouster metadata, packet tables, decoder (packets -> RangeImage) and encoder.
add_library(ldn_ouster
  src/metadata.cpp
  src/packet_format.cpp
  src/decoder.cpp
  src/encoder.cpp
  src/vendor.cpp
)
target_include_directories(ldn_ouster PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(ldn_ouster
  PUBLIC ldn_drivers_common
  PRIVATE nlohmann_json::nlohmann_json)
