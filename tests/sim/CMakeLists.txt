ldn_add_gtest(test_sim ALLOC_COUNTER
  SOURCES test_snowfall.cpp test_scene.cpp test_raycast.cpp test_snow_clouds.cpp test_decoded_sensor.cpp
  LIBS ldn_sim ldn_dataset)
