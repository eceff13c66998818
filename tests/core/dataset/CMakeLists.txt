# Dataset readers/writers, evaluation metrics and the eval subcommand (run in-process from the
# CLI library). Suites: Dataset*, Eval*, SnowStatistics*.
ldn_add_gtest(test_dataset
  SOURCES
    test_dataset.cpp
    test_eval.cpp
    test_label_sidecar.cpp
    test_snow_statistics.cpp
  LIBS ldn_cli ldn_dataset ldn_filters ldn_velodyne ldn_ouster CLI11::CLI11 nlohmann_json::nlohmann_json)
