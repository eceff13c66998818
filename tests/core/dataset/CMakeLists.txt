# Dataset readers/writers, evaluation metrics and the eval subcommand (compiled in directly:
# apps/ builds one executable). Suites: Dataset*, Eval*, SnowStatistics*.
ldn_add_gtest(test_dataset
  SOURCES
    test_dataset.cpp
    test_eval.cpp
    test_label_sidecar.cpp
    test_snow_statistics.cpp
    ${PROJECT_SOURCE_DIR}/apps/cmd_eval.cpp
  LIBS ldn_dataset ldn_filters ldn_velodyne ldn_ouster CLI11::CLI11 nlohmann_json::nlohmann_json)
target_include_directories(test_dataset PRIVATE ${PROJECT_SOURCE_DIR}/apps)
