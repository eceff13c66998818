# Benchmarks: separate programs, never timed assertions in tests.
add_executable(bench_decode bench_decode.cpp)
target_link_libraries(bench_decode PRIVATE ldn_drivers benchmark::benchmark)
target_compile_definitions(bench_decode PRIVATE LDN_SHARED_DATA_DIR="${LDN_SHARED_DATA_DIR}"
  LDN_SOURCE_DIR="${PROJECT_SOURCE_DIR}")

# The oneDNN int8 convolution floor of the network (every convolution, nothing else).
add_executable(bench_int8_conv_floor bench_int8_conv_floor.cpp)
target_link_libraries(bench_int8_conv_floor PRIVATE ldn_nn)
target_include_directories(bench_int8_conv_floor PRIVATE ${PROJECT_SOURCE_DIR}/core/nn/src)

# Multiply-add throughput of zmm against ymm register tiles: how far apart the AVX-512 and
# AVX2 kernels can be at best on the machine it runs on.
add_executable(bench_fma_throughput bench_fma_throughput.cpp)
target_link_libraries(bench_fma_throughput PRIVATE benchmark::benchmark)
