# rt: the real-time pipeline (threads, queues, config) and DDS publishing. Depends on drivers,
# on ldn_filters (the classical filters behind filter.type dror, dsor, ...) and on ldn_nn (the
# 4DenoiseNet engine behind filter.type 4dn).
# Only rt/ and apps/ include Cyclone DDS headers.
find_package(CycloneDDS 0.10 REQUIRED CONFIG)
# MCAP recording: zstd chunk compression and zlib's CRC-32.
pkg_check_modules(ZSTD REQUIRED IMPORTED_TARGET libzstd)
find_package(ZLIB REQUIRED)

# The ROS 2 .msg definitions, compiled in as the recorder's MCAP schemas.
foreach(msg IN ITEMS TIME:builtin_interfaces/msg/Time HEADER:std_msgs/msg/Header
                     POINT_FIELD:sensor_msgs/msg/PointField POINT_CLOUD2:sensor_msgs/msg/PointCloud2
                     STAGE_LATENCY:ldn/msg/StageLatency PIPELINE_STATUS:ldn/msg/PipelineStatus)
  string(REPLACE ":" ";" parts ${msg})
  list(GET parts 0 var)
  list(GET parts 1 file)
  file(READ ${CMAKE_CURRENT_SOURCE_DIR}/msg/${file}.msg LDN_MSG_${var})
  set_property(DIRECTORY APPEND PROPERTY CMAKE_CONFIGURE_DEPENDS msg/${file}.msg)
endforeach()
configure_file(src/message_definitions.cpp.in ${CMAKE_CURRENT_BINARY_DIR}/message_definitions.cpp
               @ONLY)

# ROS 2 message types (and the project's status type) in the DDS form rmw_cyclonedds uses.
idlc_generate(TARGET ldn_rt_idl
  FILES
    idl/builtin_interfaces/msg/Time.idl
    idl/std_msgs/msg/Header.idl
    idl/sensor_msgs/msg/PointCloud2.idl
    idl/ldn/msg/PipelineStatus.idl
  INCLUDES ${CMAKE_CURRENT_SOURCE_DIR}/idl
  BASE_DIR ${CMAKE_CURRENT_SOURCE_DIR}/idl
  DEFAULT_EXTENSIBILITY final)

# The configuration parser alone (no threads, no DDS), also for its fuzz target (fuzz/).
add_library(ldn_rt_config src/config.cpp)
target_include_directories(ldn_rt_config PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(ldn_rt_config
  PUBLIC ldn_drivers ldn_filters ldn_nn
  PRIVATE yaml-cpp)

add_library(ldn_rt
  src/queues.cpp
  src/packet_ring.cpp
  src/stats.cpp
  src/filter.cpp
  src/sources.cpp
  src/assembler.cpp
  src/pipeline.cpp
  src/cloud.cpp
  src/dds_publisher.cpp
  src/mcap_writer.cpp
  src/recorder.cpp
  ${CMAKE_CURRENT_BINARY_DIR}/message_definitions.cpp
  src/factory.cpp
  src/engine_filter.cpp
  src/runner.cpp
)
target_include_directories(ldn_rt PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include
  # Generated message headers, for the echo command and the tests' subscribers.
  ${CMAKE_CURRENT_BINARY_DIR})
# The generated code is compiled into this one library only.
target_link_libraries(ldn_rt
  PUBLIC ldn_rt_config ldn_drivers ldn_filters ldn_nn CycloneDDS::ddsc Threads::Threads
  PRIVATE ldn_rt_idl yaml-cpp nlohmann_json::nlohmann_json PkgConfig::ZSTD ZLIB::ZLIB)

if(LDN_BUILD_BENCH)
  add_executable(bench_rt_latency bench/rt_latency.cpp)
  target_link_libraries(bench_rt_latency PRIVATE ldn_rt)
  target_compile_definitions(bench_rt_latency PRIVATE LDN_BENCH_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
endif()
