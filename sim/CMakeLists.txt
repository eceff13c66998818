# sim: physics-based snowfall and procedural clean scenes (training data, CLI). Depends on core.
add_library(ldn_sim
  src/sensor_model.cpp
  src/snowfall.cpp
  src/scene.cpp
  src/raycast.cpp
  src/snow_clouds.cpp
)
target_include_directories(ldn_sim PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(ldn_sim PUBLIC ldn_core PRIVATE ldn_velodyne)

if(LDN_BUILD_BENCH)
  # The top level looks for Google Benchmark only after the modules are added.
  find_package(benchmark REQUIRED)
  add_executable(bench_snowfall bench/bench_snowfall.cpp)
  target_link_libraries(bench_snowfall PRIVATE ldn_sim benchmark::benchmark)
endif()
