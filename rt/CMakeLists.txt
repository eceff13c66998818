# rt: the real-time pipeline (threads, queues, config) and DDS publishing. Depends on drivers,
# on ldn_filters (the classical filters behind filter.type dror, dsor, ...) and on ldn_nn (the
# 4DenoiseNet engine behind filter.type 4dn).
# Only rt/ and apps/ include Cyclone DDS headers.
find_package(CycloneDDS 0.10 REQUIRED CONFIG)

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
  PUBLIC ldn_filters ldn_nn
  PRIVATE ldn_io yaml-cpp)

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
  PRIVATE ldn_rt_idl yaml-cpp nlohmann_json::nlohmann_json)

if(LDN_BUILD_BENCH)
  add_executable(bench_rt_latency bench/rt_latency.cpp)
  target_link_libraries(bench_rt_latency PRIVATE ldn_rt)
  target_compile_definitions(bench_rt_latency PRIVATE LDN_BENCH_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
endif()
