// ThinStructures: what a snow filter must never do is delete a real obstacle. Every shipped
// model runs, through the CLI as users run it, on a small simulated street in snowfall with
// poles, signs and pedestrians in the sensor's own sampling, and may remove at most 0.5 % of
// the points of each thin class (the filter's own decisions and every point), while it still
// removes the snow.

#include <gtest/gtest.h>

#include <filesystem>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "apps/cli_runner.hpp"
#include "common/test_data.hpp"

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
    for (const char* view : {"decided", "all"}) {
      const auto& classes = result.at("per_class").at(view);
      for (const int label : kThinClasses) {
        const nlohmann::json* c = find_class(classes, label);
        ASSERT_NE(c, nullptr) << "the scene has no points of class " << label;
        EXPECT_GE(c->at("points").get<int>(), 100)
            << c->at("name") << ": too few points to measure";
        EXPECT_LE(c->at("removed_pct").get<double>(), kThinRemovedLimitPct)
            << model.file << " removed " << c->at("removed").get<int>() << " of "
            << c->at("points").get<int>() << " " << c->at("name").get<std::string>() << " points ("
            << view << ")";
      }
    }
  }
  std::filesystem::remove_all(scene);
}
