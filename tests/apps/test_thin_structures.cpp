// ThinStructures: what a snow filter must never do is delete a real obstacle. Every shipped
// model runs, through the CLI as users run it, on a small simulated street in snowfall with
// poles, signs and pedestrians in the sensor's own sampling, and may remove at most 0.5 % of
// the points of each thin class (the filter's own decisions and every point), while it still
// removes the snow. Every shipped configuration whose filter is 4dn does the same with its own
// model and precision on its own sensor's street, in the snow clouds a moving car sees, under
// a looser bound (see that test).

#include <gtest/gtest.h>

#include <cstdio>
#include <filesystem>
#include <nlohmann/json.hpp>
#include <optional>
#include <string>
#include <vector>

#include "apps/cli_runner.hpp"
#include "common/test_data.hpp"
#include "ldn/core/nn/engine.hpp"
#include "ldn/rt/config.hpp"

namespace {

struct ShippedModel {
  const char* file;
  const char* precision;
};

constexpr ShippedModel kShippedModels[] = {
    {"models/4denoisenet-hdl64.safetensors", "fp32"},
    {"models/4denoisenet-hdl64-int8.safetensors", "int8"},
    {"models/4denoisenet-realsnow.safetensors", "fp32"},
    {"models/4denoisenet-realsnow-int8.safetensors", "int8"},
    {"models/4denoisenet-vlp32c.safetensors", "fp32"},
    {"models/4denoisenet-vlp32c-int8.safetensors", "int8"},
    {"models/4denoisenet-lidar.safetensors", "fp32"},
    {"models/4denoisenet-lidar-int8.safetensors", "int8"},
    {"models/4denoisenet-lidar-intensity.safetensors", "fp32"},
    {"models/4denoisenet-lidar-intensity-int8.safetensors", "int8"},
};

// SemanticKITTI labels of the structures a few points wide that a vehicle must see.
constexpr int kThinClasses[] = {30 /* person */, 80 /* pole */, 81 /* traffic-sign */};
constexpr double kThinRemovedLimitPct = 0.5;
// Isolated flakes are what every shipped model is trained to remove.
constexpr double kSnowRecallFloor = 0.95;

const nlohmann::json* find_class(const nlohmann::json& classes, int label) {
  for (const auto& c : classes)
    if (c.at("label").get<int>() == label) return &c;
  return nullptr;
}

/// Checks every thin class of an `eval --per-class --json` result against the limit, in both
/// views; `what` names the run in the failure messages; a class needs `min_points` points.
void expect_thin_classes_kept(const nlohmann::json& result, const std::string& what,
                              int min_points = 100, double limit_pct = kThinRemovedLimitPct) {
  for (const char* view : {"decided", "all"}) {
    const auto& classes = result.at("per_class").at(view);
    for (const int label : kThinClasses) {
      const nlohmann::json* c = find_class(classes, label);
      ASSERT_NE(c, nullptr) << what << ": the scene has no points of class " << label;
      EXPECT_GE(c->at("points").get<int>(), min_points)
          << what << ": " << c->at("name") << ": too few points to measure";
      EXPECT_LE(c->at("removed_pct").get<double>(), limit_pct)
          << what << " removed " << c->at("removed").get<int>() << " of "
          << c->at("points").get<int>() << " " << c->at("name").get<std::string>() << " points ("
          << view << ")";
    }
  }
}

/// simulate and eval options that put a configuration's sensor on a street and project its
/// scans with that sensor's rings; empty when the simulator has no model of the sensor.
struct SensorSetup {
  std::string simulate;  ///< --sensor ... [--calibration ...]
  std::string rings;     ///< eval --rings ...
};

std::optional<SensorSetup> sensor_setup(const ldn::rt::SensorConfig& sensor) {
  const std::string& model = sensor.model;
  for (const char* velodyne : {"VLP-16", "VLP-32C", "VLS-128"})
    if (model == velodyne) return SensorSetup{"--sensor " + model, model};
  for (const char* ouster : {"OS-1-64", "OS-1-128"})
    if (model == ouster) return SensorSetup{"--sensor " + model, "auto"};
  if (model.rfind("HDL-64E", 0) == 0 && !sensor.calibration.empty()) {
    const std::string calibration = quoted(sensor.calibration);
    return SensorSetup{"--sensor HDL-64E --calibration " + calibration, calibration};
  }
  return std::nullopt;
}

}  // namespace

TEST(ThinStructures, ShippedModelsKeepPolesSignsAndPeopleInSnowfall) {
  const auto scene = std::filesystem::temp_directory_path() / "ldn_thin_structures";
  std::filesystem::remove_all(scene);
  const Result simulated =
      run("simulate --scene procedural --sensor HDL-64E --snow physics --frames 3 --seed 7 "
          "--speed 8 --out " +
              scene.string() + " --json",
          false);
  ASSERT_EQ(simulated.exit_code, 0) << simulated.out;
  for (const auto& model : kShippedModels) {
    const std::string path = ldn::test::source_file(model.file).string();
    ASSERT_TRUE(std::filesystem::exists(path)) << path;
    const Result r =
        run("eval --dataset " + scene.string() + " --filter 4dn --model " + path + " --precision " +
                model.precision + " --threads 2 --snow-label 110 --per-class --json",
            false);
    ASSERT_EQ(r.exit_code, 0) << model.file << ": " << r.out;
    const auto result = nlohmann::json::parse(r.out);
    EXPECT_GE(result.at("recall").get<double>(), kSnowRecallFloor) << model.file;
    expect_thin_classes_kept(result, model.file);
  }
  std::filesystem::remove_all(scene);
}

TEST(ThinStructures, EveryFourDnConfigKeepsThemOnItsOwnSensorInSnowClouds) {
  // Clustered snow is the hard case: a person or a sign plate inside a wheel-spray cloud is a
  // few points among hundreds of flakes. The shipped sensor-agnostic model removes 98-99 % of
  // that snow, and of the thin classes at most 2.3 % (OS-1-64 people, 7 of 307) and 3.4 %
  // (OS-1-64 sign points, 3 of 88) of this scene (models/README.md): above the 0.5 % the
  // physics-snow test above holds every model to. Until a model meets that here too, this is a
  // regression bound on what ships, not the target.
  constexpr double kClusteredRecallFloor = 0.9;  // measured 0.948 (HDL-64E) to 0.990
  constexpr double kClusteredThinLimitPct = 5.0;
  const auto root = std::filesystem::temp_directory_path() / "ldn_thin_structures_configs";
  std::filesystem::remove_all(root);
  int checked = 0;
  for (const auto& entry : std::filesystem::directory_iterator(ldn::test::source_file("config"))) {
    if (entry.path().extension() != ".yaml") continue;
    const std::string name = entry.path().filename().string();
    const ldn::rt::Config config = ldn::rt::load_config(entry.path());
    if (config.filter.type != ldn::rt::FilterType::kDenoiseNet) continue;
    SCOPED_TRACE(name);
    const auto setup = sensor_setup(config.sensor);
    ASSERT_TRUE(setup.has_value()) << name << ": no simulated sensor for " << config.sensor.model;
    const auto scene = root / name;
    const Result simulated = run("simulate --scene procedural " + setup->simulate +
                                     " --snow both --frames 3 --seed 31000 --speed 8 "
                                     "--pedestrians 60 --out " +
                                     quoted(scene) + " --json",
                                 false);
    ASSERT_EQ(simulated.exit_code, 0) << simulated.out;
    const Result r = run("eval --dataset " + quoted(scene) + " --filter 4dn --model " +
                             quoted(config.filter.model) + " --precision " +
                             ldn::core::nn::to_string(config.filter.precision) + " --rings " +
                             setup->rings + " --threads 2 --snow-label 110 --per-class --json",
                         false);
    ASSERT_EQ(r.exit_code, 0) << r.out;
    const auto result = nlohmann::json::parse(r.out);
    std::printf("%s (%s): snow IoU %.3f, recall %.3f\n", name.c_str(),
                config.filter.model.filename().c_str(), result.at("snow_iou").get<double>(),
                result.at("recall").get<double>());
    EXPECT_GE(result.at("recall").get<double>(), kClusteredRecallFloor);
    // A 16-ring sensor sees a sign plate in a few dozen points.
    expect_thin_classes_kept(result, name, 30, kClusteredThinLimitPct);
    ++checked;
  }
  EXPECT_GE(checked, 1) << "no shipped configuration uses 4dn";
  std::filesystem::remove_all(root);
}
