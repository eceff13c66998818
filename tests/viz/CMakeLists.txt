# Pictures: PNG files written and read back with libpng, the colour scheme, the views.
ldn_add_gtest(test_viz SOURCES test_viz.cpp LIBS ldn_viz)
