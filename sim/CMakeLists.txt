# sim: physics-based snowfall and procedural clean scenes (training data, CLI), and the models
# of real sensors measured from what the drivers decode. Depends on core and drivers.
add_library(ldn_sim
  src/sensor_model.cpp
  src/snowfall.cpp
  src/scene.cpp
  src/raycast.cpp
  src/snow_clouds.cpp
  src/decoded_sensor.cpp
  src/simulated_metadata.cpp
)
target_include_directories(ldn_sim PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(ldn_sim PUBLIC ldn_core ldn_drivers_common ldn_velodyne ldn_ouster)

if(LDN_BUILD_BENCH)
  # The top level looks for Google Benchmark only after the modules are added.
  find_package(benchmark REQUIRED)
  add_executable(bench_snowfall bench/bench_snowfall.cpp)
  target_link_libraries(bench_snowfall PRIVATE ldn_sim benchmark::benchmark)
endif()
