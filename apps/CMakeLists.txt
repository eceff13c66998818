# The CLI: a library of one file per subcommand (ldn_cli, also linked by the tests that run
# commands in-process) and build/lidar-denoise, its entry point.
add_library(ldn_cli STATIC
  cli.cpp capture.cpp
  cmd_info.cpp cmd_decode.cpp cmd_bench.cpp cmd_simulate.cpp cmd_eval.cpp
  cmd_run.cpp cmd_replay.cpp cmd_echo.cpp cmd_quantize.cpp cmd_snow_stats.cpp cmd_render.cpp
  record_options.cpp)
target_include_directories(ldn_cli PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(ldn_cli
  PUBLIC CLI11::CLI11 ldn_dataset
  PRIVATE ldn_drivers ldn_nn ldn_sim ldn_rt ldn_viz nlohmann_json::nlohmann_json)

add_executable(lidar-denoise main.cpp)
target_link_libraries(lidar-denoise PRIVATE ldn_cli)
set_target_properties(lidar-denoise PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR})
