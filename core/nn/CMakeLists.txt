# ldn_nn: the 4DenoiseNet inference engine (weights loader, arena planner, kernels, engine).
# The oneDNN backend is required on x86-64 and optional elsewhere: Debian ships no oneDNN for
# arm64, so there the backend is absent and asking for it fails at engine creation, naming it.
if(CMAKE_SYSTEM_PROCESSOR MATCHES "^(x86_64|AMD64|amd64)$")
  set(LDN_ONEDNN_DEFAULT ON)
else()
  set(LDN_ONEDNN_DEFAULT OFF)
endif()
option(LDN_WITH_ONEDNN "Build the oneDNN convolution backend" ${LDN_ONEDNN_DEFAULT})
if(LDN_WITH_ONEDNN)
  # Debian's oneDNN package is built with the OpenCL GPU runtime and its config module insists
  # on finding OpenCL (we use the CPU engine only). scripts/install-deps.sh installs
  # ocl-icd-opencl-dev for that; where the headers are missing, point the config at the runtime
  # library the package depends on so the CPU build still configures.
  find_path(LDN_OPENCL_HEADERS NAMES CL/cl.h)
  find_library(LDN_OPENCL_RUNTIME NAMES OpenCL libOpenCL.so.1)
  if(NOT LDN_OPENCL_HEADERS AND LDN_OPENCL_RUNTIME)
    set(OpenCL_LIBRARY "${LDN_OPENCL_RUNTIME}" CACHE FILEPATH "OpenCL runtime (for oneDNN's config)" FORCE)
    set(OpenCL_INCLUDE_DIR "${CMAKE_CURRENT_SOURCE_DIR}/include" CACHE PATH "unused: oneDNN CPU engine only" FORCE)
  endif()
  find_package(dnnl CONFIG REQUIRED)
  find_package(OpenMP REQUIRED)
endif()
find_package(OpenSSL REQUIRED COMPONENTS Crypto)

# The built-in network description, compiled in so that weight files without one (every model
# shipped before descriptions travelled in the metadata) still know their graph.
set(LDN_DEFAULT_ARCHITECTURE ${PROJECT_SOURCE_DIR}/models/arch/4denoisenet.json)
set_property(DIRECTORY APPEND PROPERTY CMAKE_CONFIGURE_DEPENDS ${LDN_DEFAULT_ARCHITECTURE})
file(READ ${LDN_DEFAULT_ARCHITECTURE} LDN_DEFAULT_ARCHITECTURE_JSON)
configure_file(src/default_architecture.hpp.in
  ${CMAKE_CURRENT_BINARY_DIR}/generated/default_architecture.hpp @ONLY)

add_library(ldn_nn
  src/architecture.cpp
  src/sha256.cpp
  src/safetensors.cpp
  src/weights.cpp
  src/arena.cpp
  src/thread_pool.cpp
  src/intensity.cpp
  src/projection.cpp
  src/synthetic.cpp
  src/engine.cpp
  src/kernels/ref/conv_ref.cpp
  src/kernels/ref/knn_ref.cpp
  src/kernels/avx512/knn_avx512.cpp
  src/kernels/avx512/head_avx512.cpp
  src/kernels/avx512/conv_avx512.cpp
  src/kernels/ref/ops_ref.cpp
  src/kernels/cpu_features.cpp
  src/kernels/direct_layout.cpp
  src/kernels/ref/qconv_ref.cpp
  src/kernels/avx512/qconv_vnni.cpp
  src/kernels/avx2/conv_avx2.cpp
  src/kernels/avx2/qconv_avx2.cpp
  src/kernels/avx2/qconv_avx2_vnni.cpp
  src/kernels/avx2/knn_avx2.cpp
  src/kernels/avx2/head_avx2.cpp
  src/kernels/avx2/quantize_avx2.cpp
  src/kernels/neon/conv_neon.cpp
  src/kernels/neon/knn_neon.cpp
  src/kernels/neon/qconv_neon_dot.cpp
  src/kernels/neon/quantize_neon.cpp
  src/quantization.cpp
  src/returns.cpp
)
target_include_directories(ldn_nn
  PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include
  PRIVATE ${CMAKE_CURRENT_SOURCE_DIR}/src ${CMAKE_CURRENT_BINARY_DIR}/generated)
target_link_libraries(ldn_nn
  PUBLIC ldn_core
  PRIVATE Eigen3::Eigen nlohmann_json::nlohmann_json Threads::Threads OpenSSL::Crypto)
if(LDN_WITH_ONEDNN)
  target_sources(ldn_nn PRIVATE src/kernels/onednn/conv_onednn.cpp src/kernels/onednn/conv_onednn_int8.cpp)
  target_link_libraries(ldn_nn PRIVATE DNNL::dnnl OpenMP::OpenMP_CXX)
  target_compile_definitions(ldn_nn PRIVATE LDN_HAVE_ONEDNN=1)
else()
  target_sources(ldn_nn PRIVATE src/kernels/onednn/onednn_absent.cpp)
  target_compile_definitions(ldn_nn PRIVATE LDN_HAVE_ONEDNN=0)
endif()
# Eigen must not start its own threads: work is split by rows in our pool.
target_compile_definitions(ldn_nn PRIVATE EIGEN_DONT_PARALLELIZE)
# GCC 12 reports false -Wmaybe-uninitialized inside its own AVX-512 intrinsics when Eigen's
# GEMM kernels are inlined (avx512fintrin.h '__Y'); nothing in our code is uninitialised.
set_source_files_properties(src/kernels/ref/conv_ref.cpp PROPERTIES COMPILE_OPTIONS -Wno-maybe-uninitialized)
# The same false positive in the conversion and broadcast intrinsics of the convolution and
# head kernels, and in the gather/div intrinsics of the kNN kernel, whose 64 -> 32-bit narrowing
# (_mm512_cvtepi64_epi32, an '__Y' undefined vector) GCC 12 even reports as -Wuninitialized.
set_source_files_properties(src/kernels/avx512/qconv_vnni.cpp src/kernels/avx512/conv_avx512.cpp
  src/kernels/avx512/head_avx512.cpp PROPERTIES COMPILE_OPTIONS -Wno-maybe-uninitialized)
set_source_files_properties(src/kernels/avx512/knn_avx512.cpp
  PROPERTIES COMPILE_OPTIONS "-Wno-maybe-uninitialized;-Wno-uninitialized")
# The int8 kernels must round exactly as the reference does: no multiply-add fused that the
# reference computes apart (the target regions enable FMA).
set_source_files_properties(src/kernels/ref/qconv_ref.cpp src/kernels/avx512/qconv_vnni.cpp src/kernels/avx2/qconv_avx2.cpp
  src/kernels/avx2/qconv_avx2_vnni.cpp src/kernels/avx2/quantize_avx2.cpp src/kernels/neon/quantize_neon.cpp
  PROPERTIES COMPILE_OPTIONS "-ffp-contract=off;-Wno-maybe-uninitialized")
