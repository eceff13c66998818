# drivers: bytes from a sensor (socket or pcap) into core::RangeImage. Depends on core only.
add_library(ldn_drivers_common src/decoder.cpp)
target_include_directories(ldn_drivers_common PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(ldn_drivers_common PUBLIC ldn_core)

add_subdirectory(io)        # ldn_io: pcap reading, IP reassembly, live UDP socket
add_subdirectory(velodyne)  # ldn_velodyne
add_subdirectory(ouster)    # ldn_ouster

# The drivers module as one target: every vendor decoder, every packet source, and the router
# that binds datagrams to sensors.
add_library(ldn_drivers src/stream_router.cpp src/vendor_registry.cpp)
target_link_libraries(ldn_drivers PUBLIC ldn_drivers_common ldn_io ldn_velodyne ldn_ouster)
