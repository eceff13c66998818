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
# core/ alone (range image, engine, classical filters, datasets) and its tests: the ARM64 cross
# build (cmake/toolchains/aarch64-linux-gnu.cmake, scripts/test-arm64.sh), where the sensor,
# ROS 2 and CLI dependencies are not installed for the target.
option(LDN_CORE_ONLY "Build only core/ and its tests" OFF)
# GoogleTest built from source (Debian's libgtest-dev ships it in /usr/src/googletest) instead
# of the installed binaries, which exist for the build machine's architecture only.
set(LDN_GTEST_SOURCE_DIR "" CACHE PATH "Build GoogleTest from this source tree (empty: find_package)")
# libFuzzer targets of every parser (fuzz/, scripts/fuzz.sh; the `fuzz` preset): clang only.
# Every library is instrumented for coverage and built with ASan and UBSan, so a finding in the
# code a target calls is caught where it happens, not only in the target itself.
option(LDN_FUZZ "Build the libFuzzer targets in fuzz/ (clang; instruments every library)" OFF)

add_compile_options(-Wall -Wextra)
# AArch64 has fused multiply-add in its baseline, and GCC contracts a * b + c into one by
# default in C++: then whether a multiply is rounded before the add would depend on how the
# compiler optimised each file, and the int8 kernels could not stay bit-exact with the portable
# oracle. Written fma() calls still fuse.
if(CMAKE_SYSTEM_PROCESSOR MATCHES "^(aarch64|arm64|ARM64)$")
  add_compile_options(-ffp-contract=off)
endif()
if(LDN_NATIVE)
  add_compile_options(-march=native)
endif()
if(LDN_FUZZ)
  if(NOT CMAKE_CXX_COMPILER_ID STREQUAL "Clang")
    message(FATAL_ERROR "LDN_FUZZ needs clang (libFuzzer): configure with the fuzz preset")
  endif()
  add_compile_options(-fsanitize=fuzzer-no-link,address,undefined -fno-sanitize-recover=undefined
                      -fno-omit-frame-pointer)
  add_link_options(-fsanitize=address,undefined)
endif()

# Real data shared between checkouts; tests skip when it is absent.
set(LDN_SHARED_DATA_DIR "${CMAKE_SOURCE_DIR}/../shared/data" CACHE PATH "Shared real captures and datasets")

find_package(Threads REQUIRED)
find_package(Eigen3 3.4 REQUIRED NO_MODULE)
find_package(nlohmann_json 3.10 REQUIRED)
if(NOT LDN_CORE_ONLY)
  find_package(yaml-cpp REQUIRED)
  find_package(CLI11 CONFIG REQUIRED)
  find_package(Boost 1.74 REQUIRED)
  find_package(PkgConfig REQUIRED)
  pkg_check_modules(PCAP REQUIRED IMPORTED_TARGET libpcap)
endif()

# Module graph (the architecture): core <- drivers <- rt <- apps.
add_subdirectory(core)
if(NOT LDN_CORE_ONLY)
  add_subdirectory(drivers)
  add_subdirectory(sim)
  add_subdirectory(viz)
  add_subdirectory(rt)
  add_subdirectory(apps)
endif()

if(LDN_BUILD_TESTS)
  enable_testing()
  if(LDN_GTEST_SOURCE_DIR)
    set(BUILD_GMOCK OFF CACHE BOOL "" FORCE)
    set(INSTALL_GTEST OFF CACHE BOOL "" FORCE)
    add_subdirectory(${LDN_GTEST_SOURCE_DIR} ${CMAKE_BINARY_DIR}/googletest EXCLUDE_FROM_ALL)
    # Its sources are not ours to fix (GCC 12 reports a false -Wrestrict in them).
    target_compile_options(gtest PRIVATE -w)
    if(NOT TARGET GTest::gtest)  # GoogleTest 1.11 and later define the namespaced names
      add_library(GTest::gtest ALIAS gtest)
      add_library(GTest::gtest_main ALIAS gtest_main)
    endif()
  else()
    find_package(GTest REQUIRED)
  endif()
  include(GoogleTest)
  add_subdirectory(tests)
endif()
if(LDN_FUZZ)
  add_subdirectory(fuzz)
endif()
if(LDN_BUILD_BENCH AND NOT LDN_CORE_ONLY)
  find_package(benchmark REQUIRED)
  add_subdirectory(bench)
endif()

if(NOT LDN_CORE_ONLY)
  include(cmake/Install.cmake)
endif()
