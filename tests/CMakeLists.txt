# ldn_add_gtest(<name> [ALLOC_COUNTER] SOURCES <files...> LIBS <targets...>): one GoogleTest
# executable, registered with ctest test by test. Test names are "<Suite>.<Test>".
# ALLOC_COUNTER links tests/common/alloc_counter.cpp, which replaces the binary's global
# allocation functions (operator new and malloc & co.) to count heap allocations.
function(ldn_add_gtest name)
  cmake_parse_arguments(ARG "ALLOC_COUNTER" "" "SOURCES;LIBS" ${ARGN})
  if(ARG_ALLOC_COUNTER)
    list(APPEND ARG_SOURCES ${PROJECT_SOURCE_DIR}/tests/common/alloc_counter.cpp)
  endif()
  add_executable(${name} ${ARG_SOURCES})
  target_include_directories(${name} PRIVATE ${PROJECT_SOURCE_DIR}/tests)
  target_compile_definitions(${name} PRIVATE
    LDN_SHARED_DATA_DIR="${LDN_SHARED_DATA_DIR}" LDN_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
  target_link_libraries(${name} PRIVATE ${ARG_LIBS} GTest::gtest GTest::gtest_main)
  gtest_discover_tests(${name} DISCOVERY_TIMEOUT 60 PROPERTIES TIMEOUT 300)
endfunction()

add_subdirectory(core)
add_subdirectory(drivers)
add_subdirectory(sim)
add_subdirectory(rt)
add_subdirectory(apps)

# The installed tree on its own (cmake/Install.cmake): binary, models, configs, service unit,
# CMake package. Needs the whole build, so it runs after everything else is built.
add_test(NAME Packaging.InstalledTreeRunsTheBundledCapture
  COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/packaging/install_and_run.sh ${CMAKE_BINARY_DIR} ${PROJECT_SOURCE_DIR})
set_tests_properties(Packaging.InstalledTreeRunsTheBundledCapture PROPERTIES TIMEOUT 600 RUN_SERIAL TRUE)
