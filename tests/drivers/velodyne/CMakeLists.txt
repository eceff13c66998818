# tests of the velodyne module
ldn_add_gtest(test_velodyne
  SOURCES
    test_velodyne_model.cpp
    test_velodyne_calibration.cpp
    test_velodyne_position.cpp
    test_velodyne_decoder.cpp
    test_velodyne_captures.cpp
    test_velodyne_encoder.cpp
    test_velodyne_faults.cpp
    test_velodyne_fault_table.cpp
  LIBS ldn_velodyne ldn_io)
