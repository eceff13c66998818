// NnIsa: the run-time choice of the kernels' instruction set (isa.hpp): names, the limit that
// tests and benchmarks put on it, and an engine that honours the limit and still computes the
// same network.

#include <gtest/gtest.h>

#include <cmath>
#include <cstdlib>

#include "ldn/core/nn/engine.hpp"
#include "ldn/core/nn/isa.hpp"
#include "ldn/core/nn/synthetic.hpp"
#include "ldn/core/nn/weights.hpp"

namespace nn = ldn::core::nn;
using ldn::core::RangeImage;

namespace {

// Restores the process-wide limit whatever the test does.
class NnIsa : public testing::Test {
 protected:
  void SetUp() override { saved_ = nn::isa_limit(); }
  void TearDown() override { nn::set_isa_limit(saved_); }
  nn::Isa saved_ = nn::Isa::kPortable;
};

constexpr nn::Isa kEveryIsa[] = {nn::Isa::kPortable, nn::Isa::kAvx2, nn::Isa::kAvx512,
                                 nn::Isa::kAvx512Vnni};

bool below_or_equal(nn::Isa a, nn::Isa b) {
  return static_cast<int>(a) <= static_cast<int>(b);
}

std::vector<float> probabilities_of(nn::Precision precision, const nn::Weights& weights) {
  RangeImage a({16, 64, 1}), b({16, 64, 1});
  nn::synthetic_scan(a, 0.0f, 3);
  nn::synthetic_scan(b, 0.3f, 4);
  nn::EngineConfig c;
  c.geometry = {16, 64, 1};
  c.precision = precision;
  auto engine = nn::Engine::create(weights, c);
  EXPECT_EQ(engine->run(a), nn::RunStatus::kOk);
  EXPECT_EQ(engine->run(b), nn::RunStatus::kOk);
  return {engine->probabilities().begin(), engine->probabilities().end()};
}

}  // namespace

TEST_F(NnIsa, NamesRoundTripAndUnknownNamesAreRefused) {
  for (const nn::Isa isa : kEveryIsa) {
    ASSERT_TRUE(nn::isa_from_name(nn::to_string(isa)).has_value()) << nn::to_string(isa);
    EXPECT_EQ(*nn::isa_from_name(nn::to_string(isa)), isa);
    EXPECT_NE(nn::isa_names().find(nn::to_string(isa)), std::string::npos);
  }
  EXPECT_FALSE(nn::isa_from_name("sse9").has_value());
  EXPECT_FALSE(nn::isa_from_name("").has_value());
  EXPECT_FALSE(nn::isa_from_name("AVX2").has_value());
}

TEST_F(NnIsa, SelectedIsaNeverExceedsTheCpuOrTheLimit) {
  for (const nn::Isa limit : kEveryIsa) {
    nn::set_isa_limit(limit);
    EXPECT_EQ(nn::isa_limit(), limit);
    EXPECT_TRUE(below_or_equal(nn::selected_isa(), limit)) << nn::to_string(limit);
    EXPECT_TRUE(below_or_equal(nn::selected_isa(), nn::cpu_isa())) << nn::to_string(limit);
  }
}

TEST_F(NnIsa, NativeEngineUnderAPortableLimitRunsOnlyPortableKernels) {
  nn::set_isa_limit(nn::Isa::kPortable);
  nn::EngineConfig c;
  c.geometry = {16, 64, 1};
  for (const nn::Precision precision : {nn::Precision::kFp32, nn::Precision::kInt8}) {
    c.precision = precision;
    const auto weights = precision == nn::Precision::kInt8
                             ? nn::calibrate_on_synthetic_scans(nn::Weights::random(2), c.geometry)
                             : nn::Weights::random(2);
    auto engine = nn::Engine::create(weights, c);
    EXPECT_EQ(engine->kernel_isa(), nn::Isa::kPortable);
    for (const auto& impl : engine->conv_implementations())
      EXPECT_NE(impl.find("ref:"), std::string::npos) << impl;
  }
}

TEST_F(NnIsa, EngineReportsTheKernelsTheCpuAndLimitAllow) {
  nn::set_isa_limit(nn::Isa::kAvx512Vnni);
  nn::EngineConfig c;
  c.geometry = {16, 64, 1};
  auto engine = nn::Engine::create(nn::Weights::random(2), c);
  // fp32 has no VNNI kernel: the highest it can run is AVX-512.
  const nn::Isa expected = nn::cpu_isa() == nn::Isa::kAvx512Vnni ? nn::Isa::kAvx512 : nn::cpu_isa();
  EXPECT_EQ(engine->kernel_isa(), expected);
}

TEST_F(NnIsa, AnAvx2LimitRunsTheAvx2KernelsInBothPrecisions) {
  if (!below_or_equal(nn::Isa::kAvx2, nn::cpu_isa())) GTEST_SKIP() << "this CPU has no AVX2/FMA";
  nn::set_isa_limit(nn::Isa::kAvx2);
  nn::EngineConfig c;
  c.geometry = {16, 64, 1};
  for (const nn::Precision precision : {nn::Precision::kFp32, nn::Precision::kInt8}) {
    c.precision = precision;
    const auto weights = precision == nn::Precision::kInt8
                             ? nn::calibrate_on_synthetic_scans(nn::Weights::random(2), c.geometry)
                             : nn::Weights::random(2);
    auto engine = nn::Engine::create(weights, c);
    EXPECT_EQ(engine->kernel_isa(), nn::Isa::kAvx2) << nn::to_string(precision);
    for (const auto& impl : engine->conv_implementations())
      EXPECT_NE(impl.find("avx2:"), std::string::npos) << impl;
  }
}

TEST_F(NnIsa, EveryLimitComputesTheSameNetwork) {
  const auto fp32_weights = nn::Weights::random(5);
  const auto int8_weights = nn::calibrate_on_synthetic_scans(fp32_weights, {16, 64, 1});
  nn::set_isa_limit(nn::Isa::kPortable);
  const auto fp32_reference = probabilities_of(nn::Precision::kFp32, fp32_weights);
  const auto int8_reference = probabilities_of(nn::Precision::kInt8, int8_weights);
  for (const nn::Isa limit : kEveryIsa) {
    nn::set_isa_limit(limit);
    const auto fp32 = probabilities_of(nn::Precision::kFp32, fp32_weights);
    const auto int8 = probabilities_of(nn::Precision::kInt8, int8_weights);
    ASSERT_EQ(fp32.size(), fp32_reference.size());
    float worst = 0;
    for (std::size_t i = 0; i < fp32.size(); ++i) worst = std::max(worst, std::fabs(fp32[i] - fp32_reference[i]));
    EXPECT_LT(worst, 1e-4f) << "fp32 under limit " << nn::to_string(limit);
    // int8 kernels are bit-exact with the portable oracle; the float tail (kNN) may differ
    // by rounding only.
    worst = 0;
    for (std::size_t i = 0; i < int8.size(); ++i) worst = std::max(worst, std::fabs(int8[i] - int8_reference[i]));
    EXPECT_LT(worst, 1e-3f) << "int8 under limit " << nn::to_string(limit);
  }
}
