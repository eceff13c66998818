# The CLI: build/lidar-denoise (one file per subcommand)
add_executable(lidar-denoise
  main.cpp capture.cpp
  cmd_info.cpp cmd_decode.cpp cmd_bench.cpp cmd_simulate.cpp cmd_eval.cpp
  cmd_run.cpp cmd_replay.cpp cmd_echo.cpp cmd_quantize.cpp cmd_snow_stats.cpp)
target_link_libraries(lidar-denoise PRIVATE
  ldn_drivers ldn_nn ldn_sim ldn_dataset ldn_rt
  CLI11::CLI11 nlohmann_json::nlohmann_json)
set_target_properties(lidar-denoise PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR})
