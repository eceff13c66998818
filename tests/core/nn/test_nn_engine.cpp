// NnEngine: configuration checks, the stream semantics (first frame runs with previous =
// current), the mask module and the point-list projection.

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <limits>
#include <numbers>
#include <stdexcept>
#include <string>

#include "ldn/core/nn/engine.hpp"
#include "ldn/core/nn/float_mode.hpp"
#include "ldn/core/nn/isa.hpp"
#include "ldn/core/nn/projection.hpp"
#include "ldn/core/nn/synthetic.hpp"
#include "ldn/core/nn/weights.hpp"
#include "test_nn_common.hpp"

namespace nn = ldn::core::nn;
using ldn::core::RangeImage;

namespace {
const nn::Weights& weights() {
  static const nn::Weights w = nn::Weights::random(9);
  return w;
}
nn::EngineConfig config(std::uint32_t rows, std::uint32_t cols) {
  nn::EngineConfig c;
  c.geometry = {rows, cols, 1};
  return c;
}
}  // namespace

TEST(NnEngine, RejectsBadConfigurations) {
  EXPECT_THROW(nn::Engine::create(weights(), config(15, 64)), std::invalid_argument);
  EXPECT_THROW(nn::Engine::create(weights(), config(16, 63)), std::invalid_argument);
  EXPECT_THROW(nn::Engine::create(weights(), config(0, 64)), std::invalid_argument);
  auto c = config(16, 64);
  c.threads = 0;
  EXPECT_THROW(nn::Engine::create(weights(), c), std::invalid_argument);
  c.threads = 1;
  c.snow_threshold = 1.5f;
  EXPECT_THROW(nn::Engine::create(weights(), c), std::invalid_argument);
  c.snow_threshold = 0.5f;
  c.intensity_scale = -1.0f;
  EXPECT_THROW(nn::Engine::create(weights(), c), std::invalid_argument);
  c.intensity_scale = std::numeric_limits<float>::infinity();
  EXPECT_THROW(nn::Engine::create(weights(), c), std::invalid_argument);
}

// A network that reads intensity (models/arch/4denoisenet-intensity.json) sees each pixel's
// intensity through EngineConfig::intensity_scale, and none of it at scale 0.
TEST(NnEngine, IntensityReachesTheNetworkThroughItsScaleAndNotAtAll) {
  const auto arch = nn::load_architecture(
      ldn::test::source_file("models/arch/4denoisenet-intensity.json").string());
  const auto w = nn::Weights::random(11, arch);
  RangeImage bright({16, 64, 1}), dim({16, 64, 1});
  nn::synthetic_scan(bright, 0.0f, 5);
  nn::synthetic_scan(dim, 0.0f, 5);
  for (auto& i : dim.intensity) i *= 0.5f;
  const auto probabilities = [&](float scale, const RangeImage& image, nn::Precision precision) {
    auto c = config(16, 64);
    c.intensity_scale = scale;
    c.precision = precision;
    c.keep_intermediates = precision == nn::Precision::kFp32;
    auto engine =
        nn::Engine::create(precision == nn::Precision::kInt8
                               ? ldn::test::quantized_random_weights(11, {16, 64, 1}, arch)
                               : w,
                           c);
    EXPECT_EQ(engine->run(image), nn::RunStatus::kOk);
    const auto p = engine->probabilities();
    return std::make_pair(std::vector<float>(p.begin(), p.end()),
                          c.keep_intermediates ? engine->intermediate("intensity")
                                               : std::vector<float>());
  };
  const auto [p_bright, f_bright] = probabilities(1.0f, bright, nn::Precision::kFp32);
  const auto [p_dim, f_dim] = probabilities(1.0f, dim, nn::Precision::kFp32);
  EXPECT_NE(p_bright, p_dim) << "the network does not see intensity";
  // Scale 2 on half the intensity is the same model input as scale 1 on all of it.
  EXPECT_EQ(probabilities(2.0f, dim, nn::Precision::kFp32).first, p_bright);
  // Scale 0: unknown intensity, whatever the sensor reports.
  const auto [p_off, f_off] = probabilities(0.0f, bright, nn::Precision::kFp32);
  EXPECT_EQ(probabilities(0.0f, dim, nn::Precision::kFp32).first, p_off);
  EXPECT_NE(p_off, p_bright);
  EXPECT_TRUE(std::all_of(f_off.begin(), f_off.end(), [](float v) { return v == 0.0f; }));
  // The features of each pixel (planar [4][H][W]): NETWORK.md §7.
  const std::size_t plane = 16 * 64;
  ASSERT_EQ(f_bright.size(), 4 * plane);
  std::size_t returns = 0, zeros = 0;
  for (std::size_t p = 0; p < plane; ++p) {
    const bool has_return = bright.valid(p);
    const float i = bright.intensity[p];
    returns += has_return;
    EXPECT_EQ(f_bright[3 * plane + p], has_return ? 1.0f : 0.0f) << p;
    if (!has_return) continue;
    zeros += i == 0.0f;
    EXPECT_NEAR(f_bright[p], std::log1p(i) / std::log1p(255.0f), 1e-6f) << p;
    EXPECT_EQ(f_bright[plane + p], i < 0.5f ? 1.0f : 0.0f) << p;
    EXPECT_EQ(f_bright[2 * plane + p], i < 8.0f ? 1.0f : 0.0f) << p;
  }
  EXPECT_GT(returns, plane / 2);
  EXPECT_GT(zeros, 0u) << "the synthetic scan's flakes return 0";
  // int8 quantizes the features and still follows the float network.
  const auto p_int8 = probabilities(1.0f, bright, nn::Precision::kInt8).first;
  float worst = 0.0f;
  for (std::size_t k = 0; k < p_int8.size(); ++k)
    worst = std::max(worst, std::fabs(p_int8[k] - p_bright[k]));
  EXPECT_LT(worst, 0.35f);
}

TEST(NnEngine, ABackendMissingFromTheBuildIsRefusedByName) {
  if (nn::backend_available(nn::Backend::kOnednn)) GTEST_SKIP() << "this build has oneDNN";
  auto c = config(16, 64);
  c.backend = nn::Backend::kOnednn;
  try {
    (void)nn::Engine::create(weights(), c);
    ADD_FAILURE() << "created an engine on a backend the build does not have";
  } catch (const std::runtime_error& e) {
    EXPECT_NE(std::string(e.what()).find("onednn"), std::string::npos) << e.what();
  }
}

TEST(NnEngine, RefusesAnImageOfAnotherGeometry) {
  auto engine = nn::Engine::create(weights(), config(16, 64));
  RangeImage wrong({16, 128, 1});
  EXPECT_EQ(engine->run(wrong), nn::RunStatus::kGeometryMismatch);
  RangeImage out({16, 64, 1});
  EXPECT_FALSE(engine->clean(wrong, out));
}

TEST(NnEngine, RunFlushesSubnormalsAndGivesTheCallerItsModeBack) {
  // Subnormal weights (dead channels of a trained model) are read as zero inside run(): the
  // same probabilities as with those weights zeroed, and the caller's mode unchanged after.
  const auto bytes = weights().to_safetensors();
  auto planted_file = nn::parse_safetensors(bytes);
  auto zeroed_file = nn::parse_safetensors(bytes);
  // The checksum covers the file's bytes (data_section), which stay; the tensors change.
  std::size_t planted = 0;
  for (auto& [name, tensor] : planted_file.tensors) {
    if (name.find(".weight") == std::string::npos) continue;
    auto& zeroed_tensor = zeroed_file.tensors.at(name);
    for (std::size_t i = 0; i < tensor.data.size(); i += 3) {
      tensor.data[i] = std::numeric_limits<float>::denorm_min() * static_cast<float>(1 + i % 97);
      zeroed_tensor.data[i] = 0.0f;
      ++planted;
    }
  }
  const auto with_subnormals = nn::Weights::from_file(std::move(planted_file), "planted");
  const auto zeroed = nn::Weights::from_file(std::move(zeroed_file), "zeroed");
  ASSERT_GT(planted, 1000u);
  RangeImage scan({16, 64, 1});
  nn::synthetic_scan(scan, 0.0f, 3);
  auto a = nn::Engine::create(with_subnormals, config(16, 64));
  auto b = nn::Engine::create(zeroed, config(16, 64));
  const std::uint64_t before = nn::float_mode();
  // The observer sees every float activation on the calling thread, inside run().
  std::size_t observed = 0, flushed = 0;
  a->set_activation_observer([&](std::string_view, const float*, int, int, int, int) {
    ++observed;
    flushed += nn::float_mode() == nn::with_subnormals_flushed(before);
  });
  ASSERT_EQ(a->run(scan), nn::RunStatus::kOk);
  EXPECT_GT(observed, 0u);
  EXPECT_EQ(flushed, observed);
  EXPECT_EQ(nn::float_mode(), before);
  ASSERT_EQ(b->run(scan), nn::RunStatus::kOk);
  const auto pa = a->probabilities(), pb = b->probabilities();
  ASSERT_EQ(pa.size(), pb.size());
  std::size_t differ = 0;
  for (std::size_t i = 0; i < pa.size(); ++i) differ += pa[i] != pb[i];
  EXPECT_EQ(differ, 0u);
}

TEST(NnEngine, FirstFrameUsesItselfAsPrevious) {
  auto engine = nn::Engine::create(weights(), config(16, 64));
  RangeImage a({16, 64, 1}), b({16, 64, 1});
  nn::synthetic_scan(a, 0.0f, 1);
  nn::synthetic_scan(b, 0.5f, 2);
  ASSERT_EQ(engine->run(b), nn::RunStatus::kOk);
  const std::vector<float> b_alone(engine->probabilities().begin(), engine->probabilities().end());
  // b after a differs (temporal branch sees a), b after reset equals b alone.
  ASSERT_EQ(engine->run(a), nn::RunStatus::kOk);
  ASSERT_EQ(engine->run(b), nn::RunStatus::kOk);
  const std::vector<float> b_after_a(engine->probabilities().begin(),
                                     engine->probabilities().end());
  engine->reset();
  ASSERT_EQ(engine->run(b), nn::RunStatus::kOk);
  const std::vector<float> b_reset(engine->probabilities().begin(), engine->probabilities().end());
  EXPECT_EQ(b_reset, b_alone);
  EXPECT_NE(b_after_a, b_alone);
}

TEST(NnEngine, ProbabilitiesSumToOneAndLabelsAreArgmax) {
  auto engine = nn::Engine::create(weights(), config(16, 64));
  RangeImage a({16, 64, 1});
  nn::synthetic_scan(a, 0.0f, 3);
  ASSERT_EQ(engine->run(a), nn::RunStatus::kOk);
  const auto p = engine->probabilities();
  const auto labels = engine->labels();
  const std::size_t n = labels.size();
  for (std::size_t i = 0; i < n; ++i) {
    EXPECT_NEAR(p[i] + p[n + i] + p[2 * n + i], 1.0f, 1e-5f);
    const int best = p[i] >= p[n + i] && p[i] >= p[2 * n + i] ? 0
                                                              : (p[n + i] >= p[2 * n + i] ? 1 : 2);
    EXPECT_EQ(labels[i], best) << i;
  }
  EXPECT_EQ(engine->snow_probability().data(), p.data() + 2 * n);
  EXPECT_GT(engine->arena_bytes(), 0u);
  EXPECT_LT(engine->arena_bytes(), engine->arena_bytes_without_reuse());
}

TEST(NnEngine, CleanRemovesPixelsAboveTheSnowThreshold) {
  for (float threshold : {0.0f, 0.3f, 1.0f}) {
    auto c = config(16, 64);
    c.snow_threshold = threshold;
    auto engine = nn::Engine::create(weights(), c);
    RangeImage a({16, 64, 1}), out({16, 64, 1});
    nn::synthetic_scan(a, 0.0f, 4);
    a.info.frame_id = 77;
    ASSERT_EQ(engine->run(a), nn::RunStatus::kOk);
    ASSERT_TRUE(engine->clean(a, out));
    EXPECT_EQ(out.info.frame_id, 77u);
    const auto snow = engine->snow_probability();
    std::size_t removed = 0;
    for (std::size_t p = 0; p < snow.size(); ++p) {
      if (a.range_m[p] > 0 && snow[p] > threshold) {
        EXPECT_EQ(out.range_m[p], 0.0f);
        EXPECT_EQ(out.return_type[p], ldn::core::ReturnType::kNone);
        ++removed;
      } else {
        EXPECT_EQ(out.range_m[p], a.range_m[p]);
        EXPECT_EQ(out.x_m[p], a.x_m[p]);
      }
    }
    if (threshold == 1.0f) {
      EXPECT_EQ(removed, 0u);
    }
    if (threshold == 0.0f) {
      EXPECT_EQ(removed, a.count_valid(0));
    }
  }
}

TEST(NnEngine, ProbabilityEqualToTheThresholdIsNotSnow) {
  static_assert(!nn::is_snow(0.5f, 0.5f));
  static_assert(nn::is_snow(0.50001f, 0.5f));
  static_assert(!nn::is_snow(1.0f, 1.0f), "threshold 1 removes nothing");
  static_assert(!nn::is_snow(0.0f, 0.0f), "threshold 0 keeps a pixel with no snow probability");
  auto c = config(16, 64);
  RangeImage a({16, 64, 1}), out({16, 64, 1});
  nn::synthetic_scan(a, 0.0f, 4);
  auto probe = nn::Engine::create(weights(), c);
  ASSERT_EQ(probe->run(a), nn::RunStatus::kOk);
  std::size_t at = a.range_m.size();
  for (std::size_t p = 0; p < a.range_m.size() && at == a.range_m.size(); ++p) {
    const float snow = probe->snow_probability()[p];
    if (a.range_m[p] > 0 && snow > 0.0f && snow < 1.0f) at = p;
  }
  ASSERT_LT(at, a.range_m.size());
  c.snow_threshold = probe->snow_probability()[at];
  auto engine = nn::Engine::create(weights(), c);
  ASSERT_EQ(engine->run(a), nn::RunStatus::kOk);
  ASSERT_TRUE(engine->clean(a, out));
  EXPECT_EQ(out.range_m[at], a.range_m[at]);
}

TEST(NnEngine, EveryBackendAgreesOnASyntheticScan) {
  RangeImage a({32, 128, 1}), b({32, 128, 1});
  nn::synthetic_scan(a, 0.0f, 5);
  nn::synthetic_scan(b, 0.4f, 6);
  const nn::Backend backends[] = {nn::Backend::kPortable, nn::Backend::kOnednn,
                                  nn::Backend::kNative};
  std::vector<float> out[3];
  for (int k = 0; k < 3; ++k) {
    auto c = config(32, 128);
    c.backend = nn::backend_available(backends[k]) ? backends[k] : nn::Backend::kPortable;
    c.threads = 2;
    auto engine = nn::Engine::create(weights(), c);
    ASSERT_EQ(engine->run(a), nn::RunStatus::kOk);
    ASSERT_EQ(engine->run(b), nn::RunStatus::kOk);
    out[k].assign(engine->probabilities().begin(), engine->probabilities().end());
  }
  float worst = 0;
  for (int k = 1; k < 3; ++k)
    for (std::size_t i = 0; i < out[0].size(); ++i)
      worst = std::max(worst, std::fabs(out[0][i] - out[k][i]));
  EXPECT_LT(worst, 1e-4f);
}

TEST(NnEngine, OnednnUsesJitConvolutions) {
  if (!nn::backend_available(nn::Backend::kOnednn)) GTEST_SKIP() << "this build has no oneDNN";
  auto c = config(16, 64);
  c.backend = nn::Backend::kOnednn;
  auto engine = nn::Engine::create(weights(), c);
  // oneDNN 2.6 has no AVX2 JIT 1x1 kernel for conv5's post-op chain (LeakyReLU, two binary
  // BatchNorm ops, then the residual sum): on CPUs without AVX-512 those layers run its
  // reference kernel. Every other layer must be JIT on every CPU.
  const bool avx512 = nn::cpu_supports(nn::Isa::kAvx512);
  for (const auto& impl : engine->conv_implementations()) {
    RecordProperty("conv", impl);
    std::printf("%s\n", impl.c_str());
    const bool residual_sum_layer = impl.find(".conv5:") != std::string::npos;
    if (!avx512 && residual_sum_layer) continue;
    EXPECT_EQ(impl.find("ref"), std::string::npos) << impl;
  }
}

TEST(NnProjection, RejectsFieldsOfViewThatAreNotFiniteInvertedOrBeyondTheVertical) {
  const auto rejected = [](float up, float down, std::uint32_t rows, std::uint32_t cols) {
    nn::ProjectionConfig pc;
    pc.fov_up_deg = up;
    pc.fov_down_deg = down;
    pc.rows = rows;
    pc.cols = cols;
    try {
      nn::SphericalProjector proj(pc, 4);
    } catch (const std::invalid_argument& e) {
      return std::string(e.what());
    }
    return std::string();
  };
  const float inf = std::numeric_limits<float>::infinity();
  EXPECT_NE(rejected(inf, -inf, 64, 2048).find("fov_up_deg"), std::string::npos);
  EXPECT_NE(rejected(3.0f, NAN, 64, 2048).find("fov_down_deg"), std::string::npos);
  EXPECT_NE(rejected(91.0f, -25.0f, 64, 2048).find("[-90, 90]"), std::string::npos);
  EXPECT_NE(rejected(-25.0f, 3.0f, 64, 2048).find("must be above"), std::string::npos);
  EXPECT_NE(rejected(3.0f, 3.0f, 64, 2048).find("must be above"), std::string::npos);
  EXPECT_NE(rejected(3.0f, -25.0f, 0, 2048).find("rows"), std::string::npos);
  EXPECT_NE(rejected(3.0f, -25.0f, 64, 70000).find("cols"), std::string::npos);
  EXPECT_NE(rejected(3.0f, -25.0f, 4096, 65536).find("pixels"), std::string::npos);
  EXPECT_EQ(rejected(3.0f, -25.0f, 64, 2048), "");
  EXPECT_EQ(rejected(90.0f, -90.0f, 1, 1), "");
}

TEST(NnProjection, FieldOfViewEntirelyBelowTheHorizonMapsItsEdgesToTheFirstAndLastRow) {
  nn::ProjectionConfig pc;
  pc.fov_up_deg = -2.0f;
  pc.fov_down_deg = -10.0f;
  pc.rows = 8;
  pc.cols = 360;
  nn::SphericalProjector proj(pc, 4);
  RangeImage img({8, 360, 1});
  const auto at_elevation = [](float deg) {
    const float e = deg * std::numbers::pi_v<float> / 180.0f;
    return nn::Point{10.0f * std::cos(e), 0.0f, 10.0f * std::sin(e), 1.0f};
  };
  const nn::Point pts[] = {at_elevation(-2.5f), at_elevation(-9.5f)};
  ASSERT_TRUE(proj.project(pts, img));
  EXPECT_GT(img.range_m[img.index(0, 0, 180)], 0.0f);
  EXPECT_GT(img.range_m[img.index(0, 7, 180)], 0.0f);
}

TEST(NnProjection, RingTablePutsEachPointInTheRowOfItsNearestRing) {
  nn::ProjectionConfig pc;
  pc.ring_elevations_deg = {10.0f, 0.0f, -0.2f, -20.0f};
  pc.ring_origin_height_m = 0.5f;
  pc.rows = 4;
  pc.cols = 360;
  nn::SphericalProjector proj(pc, 8);
  RangeImage img({4, 360, 1});
  // Elevations seen from 0.5 m above the origin: 6 (ring 0 is nearest), 0.05, -0.15, -11.
  const auto seen_from_apex = [](float deg, float horizontal) {
    return nn::Point{horizontal, 0.0f,
                     0.5f + horizontal * std::tan(deg * std::numbers::pi_v<float> / 180.0f), 1.0f};
  };
  const nn::Point pts[] = {seen_from_apex(6.0f, 20.0f), seen_from_apex(0.05f, 3.0f),
                           seen_from_apex(-0.15f, 40.0f), seen_from_apex(-11.0f, 2.0f)};
  std::vector<std::int32_t> pixel(4);
  ASSERT_TRUE(proj.project(pts, img, pixel));
  for (std::uint32_t i = 0; i < 4; ++i)
    EXPECT_EQ(static_cast<std::uint32_t>(pixel[i]) / pc.cols, i) << "point " << i;
}

TEST(NnProjection, RingTablesOutOfOrderOrNotOnePerRowAreRejected) {
  nn::ProjectionConfig pc;
  pc.rows = 3;
  pc.ring_elevations_deg = {1.0f, 2.0f, -3.0f};
  EXPECT_THROW(nn::SphericalProjector(pc, 1), std::invalid_argument);
  pc.ring_elevations_deg = {1.0f, 1.0f, -3.0f};
  EXPECT_THROW(nn::SphericalProjector(pc, 1), std::invalid_argument);
  pc.ring_elevations_deg = {3.0f, 2.0f, 1.0f, 0.0f};
  EXPECT_THROW(nn::SphericalProjector(pc, 1), std::invalid_argument) << "more rings than rows";
  pc.ring_elevations_deg = {2.0f, 1.0f, NAN};
  EXPECT_THROW(nn::SphericalProjector(pc, 1), std::invalid_argument);
  pc.ring_elevations_deg = {2.0f, 1.0f, -3.0f};
  pc.ring_origin_height_m = INFINITY;
  EXPECT_THROW(nn::SphericalProjector(pc, 1), std::invalid_argument);
  pc.ring_origin_height_m = 0.1f;
  EXPECT_NO_THROW(nn::SphericalProjector(pc, 1));
}

TEST(NnProjection, NearestPointWinsAndAnglesMapToPixels) {
  nn::ProjectionConfig pc;
  pc.rows = 64;
  pc.cols = 2048;
  nn::SphericalProjector proj(pc, 16);
  RangeImage img({64, 2048, 1});
  // Straight ahead (yaw 0) at elevation 0: column W/2, row (1 - 25/28) * 64 = 6.857 -> 6.
  const nn::Point pts[] = {
      {10, 0, 0, 1}, {5, 0, 0, 2}, {20, 0, 0, 3}, {0, 0, 0, 4}, {NAN, 0, 0, 5}};
  ASSERT_TRUE(proj.project(pts, img));
  const auto p = img.index(0, 6, 1024);
  EXPECT_FLOAT_EQ(img.range_m[p], 5.0f);
  EXPECT_FLOAT_EQ(img.intensity[p], 2.0f);
  EXPECT_EQ(img.count_valid(0), 1u);
  EXPECT_EQ(proj.dropped(), 2u);
  // Behind the sensor (yaw = pi) wraps to the last/first column; far below clamps to the last row.
  const nn::Point back[] = {{-10, 0.001f, 0, 0}, {1, 0, -10, 0}};
  ASSERT_TRUE(proj.project(back, img));
  EXPECT_GT(img.range_m[img.index(0, 6, 0)], 0.0f);
  EXPECT_GT(img.range_m[img.index(0, 63, 1024)], 0.0f);
  RangeImage small({16, 64, 1});
  EXPECT_FALSE(proj.project(back, small));
}
