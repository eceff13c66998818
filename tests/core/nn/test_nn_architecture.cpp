// NnArchitecture: the network description (architecture.hpp). The built-in one is the shipped
// JSON, it travels in the weight file, and a description the engine cannot run faithfully is
// refused naming the problem. (The half-width description's parity and allocation tests are in
// test_nn_parity.cpp and test_nn_zero_alloc.cpp, with the default's.)

#include <gtest/gtest.h>

#include <algorithm>
#include <fstream>
#include <sstream>
#include <string>

#include "ldn/core/nn/architecture.hpp"
#include "ldn/core/nn/engine.hpp"
#include "ldn/core/nn/synthetic.hpp"
#include "ldn/core/nn/weights.hpp"
#include "test_nn_common.hpp"

namespace nn = ldn::core::nn;

namespace {

std::string read_text(const std::filesystem::path& path) {
  std::ifstream in(path);
  std::stringstream s;
  s << in.rdbuf();
  return s.str();
}

std::string shipped_json() {
  return read_text(ldn::test::source_file("models/arch/4denoisenet.json"));
}

// The parse error of `json`, or "" when it parses.
std::string error_of(const std::string& json) {
  try {
    (void)nn::parse_architecture(json, "test");
  } catch (const std::runtime_error& e) {
    return e.what();
  }
  return "";
}

// The shipped description with the first `from` replaced by `to`.
std::string edited(const std::string& from, const std::string& to) {
  std::string text = shipped_json();
  const auto at = text.find(from);
  EXPECT_NE(at, std::string::npos) << from;
  return text.replace(at, from.size(), to);
}

}  // namespace

TEST(NnArchitecture, BuiltInDescriptionIsTheShippedFile) {
  EXPECT_EQ(nn::default_architecture()->text, shipped_json());
  EXPECT_EQ(nn::default_architecture()->name, "4DenoiseNet");
  const auto from_file = nn::parse_architecture(shipped_json(), "4denoisenet.json");
  EXPECT_EQ(nn::network_parameters(*from_file).size(), nn::network_parameters().size());
  EXPECT_EQ(from_file->quantized_activations(), nn::quantized_activations());
}

TEST(NnArchitecture, HalfWidthHasAQuarterOfTheParameters) {
  const auto half = ldn::test::arch_file("4denoisenet-half.json");
  std::size_t values = 0;
  for (const auto& p : nn::network_parameters(*half)) {
    std::size_t n = 1;
    for (auto d : p.shape) n *= static_cast<std::size_t>(d);
    values += n;
  }
  EXPECT_EQ(values, 144036u);  // training/model.py builds the same module
  EXPECT_EQ(nn::network_parameters(*half).size(), nn::network_parameters().size());
}

TEST(NnArchitecture, WeightFileCarriesItsDescription) {
  const auto half = ldn::test::arch_file("4denoisenet-half.json");
  const auto bytes = nn::Weights::random(3, half).to_safetensors();
  const auto loaded = nn::Weights::from_file(nn::parse_safetensors(bytes), "half");
  EXPECT_EQ(loaded.architecture().name, "4DenoiseNet-half");
  EXPECT_EQ(loaded.tensor("resBlock7.conv5.weight").size(), 64u * 192u);
  // The golden weights were written by training/export.py with the description.
  const auto golden = ldn::test::nn_golden("4denoisenet-half/random_weights.safetensors");
  if (std::filesystem::exists(golden))
    EXPECT_EQ(nn::load_weights(golden).architecture().name, "4DenoiseNet-half");
  // Files without a description (every model shipped before) are the built-in network.
  EXPECT_EQ(nn::Weights::random(3).architecture().name, "4DenoiseNet");
}

TEST(NnArchitecture, WeightsOfAnotherDescriptionAreRefusedNamingTheTensor) {
  auto file = nn::parse_safetensors(nn::Weights::random(3).to_safetensors());
  file.metadata["network"] = ldn::test::arch_file("4denoisenet-half.json")->text;
  try {
    (void)nn::Weights::from_file(std::move(file), "mixed");
    FAIL() << "accepted 4DenoiseNet tensors as the half-width network";
  } catch (const std::runtime_error& e) {
    EXPECT_NE(std::string(e.what()).find("has shape"), std::string::npos) << e.what();
  }
}

TEST(NnArchitecture, DescriptionsTheEngineCannotRunAreRefusedByName) {
  EXPECT_EQ(error_of(shipped_json()), "");
  EXPECT_NE(error_of("{").find("not valid JSON"), std::string::npos);
  EXPECT_NE(error_of(edited("\"op\": \"avg_pool\"", "\"op\": \"max_pool\"")).find("unknown op"),
            std::string::npos);
  EXPECT_NE(error_of(edited("\"input\": \"resBlock1.conv2\"", "\"input\": \"resBlock1.conv9\""))
                .find("not written by an earlier op"),
            std::string::npos);
  EXPECT_NE(error_of(edited("\"classes\": 3", "\"classes\": 4")).find("'classes' must be 3"),
            std::string::npos);
  EXPECT_NE(error_of(edited("\"window\": 5", "\"window\": 3")).find("window is 5"),
            std::string::npos);
  EXPECT_NE(error_of(edited("\"out\": 32, \"weight\": \"KNNBlock.range_weight\"",
                            "\"out\": 48, \"weight\": \"KNNBlock.range_weight\""))
                .find("'out' must be in 1..32"),
            std::string::npos);
  // resBlock1.conv1 is overwritten by conv5's residual add: nothing else may read it.
  EXPECT_NE(error_of(edited("\"inputs\": [\"resBlock1.conv2\", \"resBlock1.conv3\"",
                            "\"inputs\": [\"resBlock1.conv1\", \"resBlock1.conv3\""))
                .find("is a residual"),
            std::string::npos);
  EXPECT_NE(error_of(edited("\"kernel\": 3, \"dilation\": 2, \"pad\": 2",
                            "\"kernel\": 3, \"dilation\": 2, \"pad\": 1"))
                .find("must keep the size"),
            std::string::npos);
  EXPECT_NE(
      error_of(edited("\"residual\": \"resBlock7.conv1\"", "\"residual\": \"resBlock1.conv1\""))
          .find("residual shape differs"),
      std::string::npos);
}

TEST(NnArchitecture, HalfWidthRunsInt8FromCalibratedRandomWeights) {
  const auto half = ldn::test::arch_file("4denoisenet-half.json");
  const ldn::core::RangeImageGeometry g{16, 64, 1};
  const auto weights = ldn::test::quantized_random_weights(4, g, half);
  EXPECT_EQ(weights.architecture().name, "4DenoiseNet-half");
  nn::EngineConfig cfg;
  cfg.geometry = g;
  auto fp32 = nn::Engine::create(weights, cfg);
  cfg.precision = nn::Precision::kInt8;
  auto int8 = nn::Engine::create(weights, cfg);
  ldn::core::RangeImage image(g);
  nn::synthetic_scan(image, 0.0f, 7);
  ASSERT_EQ(fp32->run(image), nn::RunStatus::kOk);
  ASSERT_EQ(int8->run(image), nn::RunStatus::kOk);
  std::size_t agree = 0;
  for (std::size_t p = 0; p < fp32->labels().size(); ++p)
    agree += fp32->labels()[p] == int8->labels()[p];
  EXPECT_GT(agree, fp32->labels().size() * 9 / 10) << "int8 labels far from the float ones";
  // Stage timings are named from the description.
  const nn::StageTimes times = int8->last_stage_times();
  const auto stages = times.named();
  ASSERT_EQ(stages.size(), 7u);
  EXPECT_STREQ(stages[0].name, "knn");
  EXPECT_STREQ(stages[6].name, "head");
}

// models/arch/4denoisenet-intensity.json: the intensity op and the input channel that goes
// with it.
TEST(NnArchitecture, IntensityDescriptionReadsTheIntensityChannelOnlyThroughItsOp) {
  const std::string text =
      read_text(ldn::test::source_file("models/arch/4denoisenet-intensity.json"));
  const auto arch = nn::parse_architecture(text, "4denoisenet-intensity.json");
  EXPECT_TRUE(arch->reads_intensity);
  EXPECT_FALSE(nn::default_architecture()->reads_intensity);
  const int op = arch->find("intensity");
  ASSERT_GE(op, 0);
  EXPECT_EQ(arch->ops[op].channels, 4);
  // upBlock6.conv1 reads 4 channels more than 4DenoiseNet's; nothing else changes.
  const auto params = nn::network_parameters(*arch);
  const auto plain = nn::network_parameters();
  ASSERT_EQ(params.size(), plain.size());
  for (std::size_t i = 0; i < params.size(); ++i) {
    auto want = plain[i].shape;
    if (params[i].name == "upBlock6.conv1.weight") want[1] += 4;
    EXPECT_EQ(params[i].shape, want) << params[i].name;
  }
  const auto activations = arch->quantized_activations();
  EXPECT_NE(std::find(activations.begin(), activations.end(), "intensity"), activations.end());

  const auto error = [&](const std::string& from, const std::string& to) {
    std::string t = text;
    const auto at = t.find(from);
    EXPECT_NE(at, std::string::npos) << from;
    return error_of(t.replace(at, from.size(), to));
  };
  const std::string channels = "\"channels\": [\"range\", \"x\", \"y\", \"z\", \"intensity\"]";
  EXPECT_NE(error(channels, "\"channels\": [\"range\", \"x\", \"y\", \"z\"]")
                .find("needs \"intensity\" in 'input.channels'"),
            std::string::npos);
  EXPECT_NE(error(channels, "\"channels\": [\"range\", \"x\", \"y\", \"z\", \"ambient\"]")
                .find("optionally followed by \"intensity\""),
            std::string::npos);
  const std::string op_text =
      "{\"name\": \"intensity\", \"op\": \"intensity\", \"inputs\": [\"input.current\"], "
      "\"out\": 4";
  EXPECT_NE(error(op_text,
                  "{\"name\": \"intensity\", \"op\": \"intensity\", \"inputs\": "
                  "[\"input.previous\"], \"out\": 4")
                .find("reads [\"input.current\"]"),
            std::string::npos);
  EXPECT_NE(error(op_text,
                  "{\"name\": \"intensity\", \"op\": \"intensity\", \"inputs\": "
                  "[\"input.current\"], \"out\": 8")
                .find("'out' must be 4"),
            std::string::npos);
  // Declared but never read.
  EXPECT_NE(error_of(edited("\"channels\": [\"range\", \"x\", \"y\", \"z\"]", channels))
                .find("lists \"intensity\" as an input but has no intensity op"),
            std::string::npos);
}
