# 4DenoiseNet engine tests. Suites: NnWeights, NnArena, NnKernels, NnEngine, NnParity (golden
# files), NnZeroAlloc (counts heap allocations of the steady-state forward pass), NnInt8* (int8
# kernels, calibration and engine), NnIsa (run-time choice of the kernels' instruction set), NnReturns (dual-return decisions).
ldn_add_gtest(test_nn ALLOC_COUNTER
  SOURCES
    test_nn_weights.cpp
    test_nn_architecture.cpp
    test_nn_arena.cpp
    test_nn_kernels.cpp
    test_nn_engine.cpp
    test_nn_parity.cpp
    test_nn_zero_alloc.cpp
    test_nn_int8.cpp
    test_nn_isa.cpp
    test_nn_returns.cpp
  LIBS ldn_nn)
# oneDNN's int8 kernels against the oracle, where the build has oneDNN (not on ARM64).
if(LDN_WITH_ONEDNN)
  target_sources(test_nn PRIVATE test_nn_int8_onednn.cpp)
endif()
# Kernel tests call the internal kernel interface directly.
target_include_directories(test_nn PRIVATE ${PROJECT_SOURCE_DIR}/core/nn/src)

# The golden files are regenerated from the PyTorch reference and compared with the committed
# ones (training/test_model.py); skipped where Debian's python3-torch is not installed.
add_test(NAME NnParity.GoldenFilesRegenerateFromTorchReference
  COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/regenerate_golden.sh ${PROJECT_SOURCE_DIR})
ldn_module_label(module)
set_tests_properties(NnParity.GoldenFilesRegenerateFromTorchReference
  PROPERTIES SKIP_RETURN_CODE 77 TIMEOUT 600 LABELS ${module})

# The portable build on a CPU without AVX-512: bench and the small-grid parity under qemu-user's
# Haswell model (AVX2 only). A -march=native build cannot pass it, so it is not registered there.
if(NOT LDN_NATIVE AND NOT LDN_CORE_ONLY)
  add_test(NAME NnIsa.DefaultBuildRunsOnAnAvx2OnlyCpu
    COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/run_on_avx2_only_cpu.sh $<TARGET_FILE:lidar-denoise> $<TARGET_FILE:test_nn>)
  set_tests_properties(NnIsa.DefaultBuildRunsOnAnAvx2OnlyCpu PROPERTIES SKIP_RETURN_CODE 77 TIMEOUT 600 LABELS ${module})
endif()
