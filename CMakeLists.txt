cmake_minimum_required(VERSION 3.25)
project(lidar_denoise VERSION 0.1.0 LANGUAGES C CXX)

set(CMAKE_CXX_STANDARD 20)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
set(CMAKE_POSITION_INDEPENDENT_CODE ON)
set(CMAKE_EXPORT_COMPILE_COMMANDS ON)
if(NOT CMAKE_BUILD_TYPE)
  set(CMAKE_BUILD_TYPE Release)
endif()

option(LDN_BUILD_TESTS "Build the GoogleTest suites" ON)
option(LDN_BUILD_BENCH "Build the Google Benchmark programs" ON)
# Everything is compiled for the baseline ISA of the target, so the binary runs on any CPU of
# its architecture; the per-ISA kernels (core/nn/src/kernels/<isa>/) carry their own target
# attributes and are picked at run time (core/nn/include/ldn/core/nn/isa.hpp). LDN_NATIVE
# tunes every file for the build machine instead: such a binary may die with SIGILL on
# another CPU, so it is for local experiments only.
option(LDN_NATIVE "Tune every file for the build machine (-march=native; not portable)" OFF)

add_compile_options(-Wall -Wextra)
if(LDN_NATIVE)
  add_compile_options(-march=native)
endif()

# Real data shared between checkouts; tests skip when it is absent.
set(LDN_SHARED_DATA_DIR "${CMAKE_SOURCE_DIR}/../shared/data" CACHE PATH "Shared real captures and datasets")

find_package(Threads REQUIRED)
find_package(Eigen3 3.4 REQUIRED NO_MODULE)
find_package(nlohmann_json 3.10 REQUIRED)
find_package(yaml-cpp REQUIRED)
find_package(CLI11 CONFIG REQUIRED)
find_package(Boost 1.74 REQUIRED)
find_package(PkgConfig REQUIRED)
pkg_check_modules(PCAP REQUIRED IMPORTED_TARGET libpcap)

# Module graph (the architecture): core <- drivers <- rt <- apps.
add_subdirectory(core)
add_subdirectory(drivers)
add_subdirectory(sim)
add_subdirectory(rt)
add_subdirectory(apps)

if(LDN_BUILD_TESTS)
  enable_testing()
  find_package(GTest REQUIRED)
  include(GoogleTest)
  add_subdirectory(tests)
endif()
if(LDN_BUILD_BENCH)
  find_package(benchmark REQUIRED)
  add_subdirectory(bench)
endif()

include(cmake/Install.cmake)
