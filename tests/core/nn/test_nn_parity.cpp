// NnParity: the C++ engine against the PyTorch reference's golden files (training/NETWORK.md
// section 5), for both backends. Every intermediate the golden file holds is compared so a
// mismatch names its layer; the output probabilities must match within 1e-4 absolute.

#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <string>

#include "ldn/core/nn/engine.hpp"
#include "ldn/core/nn/weights.hpp"
#include "test_nn_common.hpp"

namespace nn = ldn::core::nn;

namespace {

struct ParityCase {
  const char* golden;
  nn::Backend backend;
  int threads;
  const char* weights = "random_weights.safetensors";  // carries its network description
};

std::string case_name(const testing::TestParamInfo<ParityCase>& info) {
  std::string g = info.param.golden;
  g = g.substr(0, g.find('.'));
  for (auto& c : g)
    if (!std::isalnum(static_cast<unsigned char>(c))) c = '_';
  return g + "_" + nn::to_string(info.param.backend) + "_t" + std::to_string(info.param.threads);
}

class NnParity : public testing::TestWithParam<ParityCase> {};

// Intermediate activations grow through the blocks (random BN statistics), so their tolerance
// scales with the tensor's magnitude; the probabilities use the spec's absolute 1e-4.
void expect_close(const std::string& name, const std::vector<float>& got,
                  const std::vector<float>& want, float abs_tol) {
  ASSERT_EQ(got.size(), want.size()) << name;
  float scale = 1.0f;
  for (float v : want) scale = std::max(scale, std::fabs(v));
  const float tol = name == "probabilities" ? abs_tol : abs_tol * scale;
  float worst = 0;
  std::size_t worst_at = 0;
  for (std::size_t i = 0; i < got.size(); ++i) {
    const float e = std::fabs(got[i] - want[i]);
    if (!(e <= worst)) {
      worst = e;
      worst_at = i;
    }
  }
  std::printf("%s: max |error| %.3g (tolerance %.3g)\n", name.c_str(), worst, tol);
  EXPECT_LE(worst, tol) << "layer " << name << ": max |error| " << worst << " at flat index "
                        << worst_at << " (got " << got[worst_at] << ", want " << want[worst_at]
                        << ", tolerance " << tol << ")";
}

}  // namespace

TEST_P(NnParity, MatchesGoldenLayerByLayer) {
  const auto& param = GetParam();
  if (!nn::backend_available(param.backend)) GTEST_SKIP() << "backend not in this build";
  const auto weights_path = ldn::test::nn_golden(param.weights);
  const auto golden_path = ldn::test::nn_golden(param.golden);
  if (!std::filesystem::exists(weights_path) || !std::filesystem::exists(golden_path))
    GTEST_SKIP() << "golden files absent";
  auto weights = nn::load_weights(weights_path);
  const auto golden = nn::read_safetensors(golden_path);
  const auto& md = golden.metadata;
  if (md.at("temporal_knn_key") == "previous_x")
    weights.set_temporal_knn_key(nn::TemporalKnnKey::kPreviousX);
  const auto H = static_cast<std::uint32_t>(std::stoul(md.at("height")));
  const auto W = static_cast<std::uint32_t>(std::stoul(md.at("width")));

  nn::EngineConfig cfg;
  cfg.backend = param.backend;
  cfg.threads = param.threads;
  cfg.geometry = {H, W, 1};
  cfg.keep_intermediates = true;
  auto engine = nn::Engine::create(weights, cfg);

  ldn::core::RangeImage previous({H, W, 1}), current({H, W, 1});
  ldn::test::image_from_golden(golden, "previous", previous);
  ldn::test::image_from_golden(golden, "current", current);
  ASSERT_EQ(engine->run(previous), nn::RunStatus::kOk);
  ASSERT_EQ(engine->run(current), nn::RunStatus::kOk);

  // Exact: the kNN selection compares these values.
  EXPECT_EQ(engine->intermediate("input.current.normalised"),
            golden.tensors.at("input.current.normalised").data);

  std::vector<std::uint8_t> s_idx, t_idx;
  engine->knn_indices(s_idx, t_idx);
  const auto sensitive = [&](const char* key) {
    const auto it = md.find(key);
    return it == md.end() ? 0 : std::stoi(it->second);
  };
  auto count_index_mismatch = [](const std::vector<std::uint8_t>& a,
                                 const std::vector<std::uint8_t>& b) {
    std::size_t n = 0;
    for (std::size_t i = 0; i < a.size(); ++i) n += a[i] != b[i];
    return n;
  };
  // A rounding-sensitive pixel may differ in at most its 9 entries.
  EXPECT_LE(count_index_mismatch(s_idx, golden.tensors.at("knn.spatial.index").bytes),
            9u * static_cast<std::size_t>(sensitive("rounding_sensitive.spatial")))
      << "knn.spatial.index";
  EXPECT_LE(count_index_mismatch(t_idx, golden.tensors.at("knn.temporal.index").bytes),
            9u * static_cast<std::size_t>(sensitive("rounding_sensitive.temporal")))
      << "knn.temporal.index";

  int compared = 0;
  for (const char* name : {"knn.spatial", "knn.temporal", "resBlock1.skip", "resBlock1.out",
                           "resBlock_pre.skip", "resBlock_pre.out", "attentionBlock.spatial",
                           "attentionBlock.channel", "attentionBlock.out", "resBlock7.out",
                           "intensity", "upBlock6.out", "logits", "probabilities"}) {
    const auto it = golden.tensors.find(name);
    if (it == golden.tensors.end()) continue;
    expect_close(name, engine->intermediate(name), it->second.data, 1e-4f);
    ++compared;
  }
  EXPECT_GE(compared, 4);
  ASSERT_TRUE(golden.tensors.count("probabilities"));

  // The public outputs agree with the compared tensor.
  const auto& probs = golden.tensors.at("probabilities").data;
  const auto snow = engine->snow_probability();
  for (std::size_t p = 0; p < snow.size(); ++p)
    ASSERT_NEAR(snow[p], probs[2 * snow.size() + p], 1e-4f);
}

INSTANTIATE_TEST_SUITE_P(
    Golden, NnParity,
    testing::Values(
        ParityCase{"golden_16x64.safetensors", nn::Backend::kPortable, 1},
        ParityCase{"golden_16x64.safetensors", nn::Backend::kOnednn, 1},
        ParityCase{"golden_16x64_previous_x.safetensors", nn::Backend::kPortable, 1},
        ParityCase{"golden_16x64_previous_x.safetensors", nn::Backend::kOnednn, 1},
        ParityCase{"golden_64x256.safetensors", nn::Backend::kPortable, 1},
        ParityCase{"golden_64x256.safetensors", nn::Backend::kPortable, 2},
        ParityCase{"golden_64x256.safetensors", nn::Backend::kOnednn, 1},
        ParityCase{"golden_64x256.safetensors", nn::Backend::kOnednn, 2},
        ParityCase{"golden_16x64.safetensors", nn::Backend::kNative, 1},
        ParityCase{"golden_64x256.safetensors", nn::Backend::kNative, 1},
        ParityCase{"golden_64x256.safetensors", nn::Backend::kNative, 2},
        // models/arch/4denoisenet-half.json: no engine code of its own
        ParityCase{"4denoisenet-half/golden_16x64.safetensors", nn::Backend::kPortable, 1,
                   "4denoisenet-half/random_weights.safetensors"},
        ParityCase{"4denoisenet-half/golden_16x64.safetensors", nn::Backend::kOnednn, 1,
                   "4denoisenet-half/random_weights.safetensors"},
        ParityCase{"4denoisenet-half/golden_16x64.safetensors", nn::Backend::kNative, 1,
                   "4denoisenet-half/random_weights.safetensors"},
        ParityCase{"4denoisenet-half/golden_16x64.safetensors", nn::Backend::kNative, 2,
                   "4denoisenet-half/random_weights.safetensors"},
        // models/arch/4denoisenet-intensity.json: the intensity op of the engine
        ParityCase{"4denoisenet-intensity/golden_16x64.safetensors", nn::Backend::kPortable, 1,
                   "4denoisenet-intensity/random_weights.safetensors"},
        ParityCase{"4denoisenet-intensity/golden_16x64.safetensors", nn::Backend::kOnednn, 1,
                   "4denoisenet-intensity/random_weights.safetensors"},
        ParityCase{"4denoisenet-intensity/golden_16x64.safetensors", nn::Backend::kNative, 2,
                   "4denoisenet-intensity/random_weights.safetensors"}),
    case_name);
