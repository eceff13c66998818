# viz: pictures of frames and of what a filter removed (range images, bird's-eye views, the
# TP/FP/FN of labelled scans) as PNG files, for `lidar-denoise render` and `eval --render`.
# Depends on core (and its dataset module) and libpng.
find_package(PNG REQUIRED)
add_library(ldn_viz src/image.cpp src/render.cpp src/pictures.cpp)
target_include_directories(ldn_viz PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(ldn_viz PUBLIC ldn_core ldn_dataset PRIVATE PNG::PNG)
