ldn_add_gtest(test_sim ALLOC_COUNTER
  SOURCES test_snowfall.cpp test_scene.cpp test_raycast.cpp test_snow_clouds.cpp
  LIBS ldn_sim ldn_dataset)
