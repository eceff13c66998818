# Real-time pipeline, DDS publishing and configuration. Suites: Rt* (queues, filters,
# pipeline, overload), Config*, Dds*, Recorder* (MCAP recording), RtCli* (exit codes of run/replay/echo) and *EndToEnd*
# (real captures -> pipeline -> DDS -> subscriber, on loopback with
# config/cyclonedds-loopback.xml).

ldn_add_gtest(test_rt ALLOC_COUNTER
  SOURCES
    test_rt_queues.cpp
    test_rt_filter.cpp
    test_rt_pipeline.cpp
    test_rt_cloud.cpp
    test_config.cpp
    test_dds.cpp
    test_rt_end_to_end.cpp
    test_rt_cli.cpp
    test_recorder.cpp
    test_fallback_share.cpp
    test_rt_loop.cpp
  LIBS ldn_rt ldn_dataset nlohmann_json::nlohmann_json)
# The CLI tests run the real program.
target_compile_definitions(test_rt PRIVATE LDN_RT_CLI="$<TARGET_FILE:lidar-denoise>")
add_dependencies(test_rt lidar-denoise)
