ldn_add_gtest(test_core SOURCES test_range_image.cpp LIBS ldn_core)
add_subdirectory(nn)
add_subdirectory(filters)
# The dataset tests compile in the eval subcommand and link the decoders (not in a core-only build).
if(NOT LDN_CORE_ONLY)
  add_subdirectory(dataset)
endif()
