add_subdirectory(io)
add_subdirectory(velodyne)
add_subdirectory(ouster)

# The router that binds datagrams to sensors and their decoders, on real captures.
ldn_add_gtest(test_drivers SOURCES test_stream_router.cpp LIBS ldn_drivers)

# A vendor defined and registered by the test alone, through router, configuration and factory.
ldn_add_gtest(test_vendor_registry SOURCES test_vendor_registry.cpp LIBS ldn_drivers ldn_rt)
