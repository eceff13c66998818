# The CLI as users run it (a real process), and the bundled capture it simulates.
ldn_add_gtest(test_cli SOURCES test_cli.cpp test_simulate.cpp test_thin_structures.cpp test_render.cpp
  test_frame_gaps.cpp
  LIBS ldn_drivers ldn_dataset ldn_viz ldn_rt nlohmann_json::nlohmann_json)
target_compile_definitions(test_cli PRIVATE LDN_CLI_PATH="$<TARGET_FILE:lidar-denoise>")
add_dependencies(test_cli lidar-denoise)
# echo's helpers are header-only in apps/.
target_include_directories(test_cli PRIVATE ${PROJECT_SOURCE_DIR}/apps)
