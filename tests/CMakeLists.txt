# ldn_add_gtest(<name> [ALLOC_COUNTER] SOURCES <files...> LIBS <targets...>): one GoogleTest
# executable, registered with ctest test by test. Test names are "<Suite>.<Test>"; each test is
# labelled with its module's folder below tests/ (ldn_module_label).
# ALLOC_COUNTER links tests/common/alloc_counter.cpp, which replaces the binary's global
# allocation functions (operator new and malloc & co.) to count heap allocations; under
# AddressSanitizer, which owns those, it counts through the sanitizer's allocation hook; and
# alloc_counter_test.cpp, which proves the counter sees this binary's allocations.
# The label of the tests defined in the current folder: its path below tests/ ("core/nn",
# "drivers/io", "rt"). ctest -L takes a regular expression, so `-L nn` selects one module and
# `-L drivers` a whole layer.
function(ldn_module_label out)
  file(RELATIVE_PATH module ${PROJECT_SOURCE_DIR}/tests ${CMAKE_CURRENT_SOURCE_DIR})
  set(${out} ${module} PARENT_SCOPE)
endfunction()

function(ldn_add_gtest name)
  cmake_parse_arguments(ARG "ALLOC_COUNTER" "" "SOURCES;LIBS" ${ARGN})
  if(ARG_ALLOC_COUNTER)
    list(APPEND ARG_SOURCES ${PROJECT_SOURCE_DIR}/tests/common/alloc_counter.cpp
                            ${PROJECT_SOURCE_DIR}/tests/common/alloc_counter_test.cpp)
  endif()
  add_executable(${name} ${ARG_SOURCES})
  target_include_directories(${name} PRIVATE ${PROJECT_SOURCE_DIR}/tests)
  target_compile_definitions(${name} PRIVATE
    LDN_SHARED_DATA_DIR="${LDN_SHARED_DATA_DIR}" LDN_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
  target_link_libraries(${name} PRIVATE ${ARG_LIBS} GTest::gtest GTest::gtest_main)
  ldn_module_label(module)
  gtest_discover_tests(${name} DISCOVERY_TIMEOUT 60 PROPERTIES TIMEOUT 300 LABELS ${module})
endfunction()

add_subdirectory(core)
if(LDN_CORE_ONLY)
  return()
endif()
add_subdirectory(drivers)
add_subdirectory(sim)
add_subdirectory(viz)
add_subdirectory(rt)
add_subdirectory(apps)
add_subdirectory(interop)

# The installed tree on its own (cmake/Install.cmake): binary, models, configs, service unit,
# CMake package. Needs the whole build, so it runs after everything else is built.
add_test(NAME Packaging.InstalledTreeRunsTheBundledCapture
  COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/packaging/install_and_run.sh ${CMAKE_BINARY_DIR} ${PROJECT_SOURCE_DIR})
set_tests_properties(Packaging.InstalledTreeRunsTheBundledCapture PROPERTIES TIMEOUT 600 RUN_SERIAL TRUE LABELS packaging)
