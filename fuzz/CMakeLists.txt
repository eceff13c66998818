# libFuzzer targets, one per parser (LDN_FUZZ=ON, the `fuzz` preset; scripts/fuzz.sh runs
# them). Each links only the libraries its parser lives in; the `fuzz` target builds them all
# and the seed writer.
set(LDN_FUZZ_TARGETS
  velodyne_packet ouster_packet pcap_reader ouster_metadata velodyne_calibration rt_config
  safetensors kitti_scan)
set(fuzz_libs_velodyne_packet ldn_velodyne)
set(fuzz_libs_ouster_packet ldn_ouster)
set(fuzz_libs_pcap_reader ldn_io)
set(fuzz_libs_ouster_metadata ldn_ouster)
set(fuzz_libs_velodyne_calibration ldn_velodyne)
set(fuzz_libs_rt_config ldn_rt_config)
set(fuzz_libs_safetensors ldn_nn)
set(fuzz_libs_kitti_scan ldn_dataset)

target_compile_options(ldn_core PRIVATE
  -fsanitize-coverage-ignorelist=${CMAKE_CURRENT_SOURCE_DIR}/coverage_ignorelist.txt)

add_custom_target(fuzz)
foreach(target IN LISTS LDN_FUZZ_TARGETS)
  add_executable(fuzz_${target} ${target}.cpp)
  target_link_libraries(fuzz_${target} PRIVATE ${fuzz_libs_${target}})
  target_link_options(fuzz_${target} PRIVATE -fsanitize=fuzzer)
  target_compile_definitions(fuzz_${target} PRIVATE LDN_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
  add_dependencies(fuzz fuzz_${target})
endforeach()

add_executable(fuzz_make_seeds make_seeds.cpp)
target_link_libraries(fuzz_make_seeds PRIVATE ldn_velodyne ldn_ouster ldn_io ldn_nn ldn_dataset)
target_compile_definitions(fuzz_make_seeds PRIVATE LDN_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
add_dependencies(fuzz fuzz_make_seeds)
