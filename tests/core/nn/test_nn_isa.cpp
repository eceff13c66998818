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

constexpr nn::Isa kEveryIsa[] = {nn::Isa::kPortable, nn::Isa::kAvx2,       nn::Isa::kAvx2Vnni,
                                 nn::Isa::kAvx512,   nn::Isa::kAvx512Vnni, nn::Isa::kNeon,
                                 nn::Isa::kNeonDot};

bool is_arm(nn::Isa isa) { return isa == nn::Isa::kNeon || isa == nn::Isa::kNeonDot; }

// The order of isa.hpp: portable below everything, then one chain per architecture.
bool below_or_equal(nn::Isa a, nn::Isa b) {
  if (a == nn::Isa::kPortable) return true;
  return is_arm(a) == is_arm(b) && static_cast<int>(a) <= static_cast<int>(b);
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

TEST_F(NnIsa, SelectedIsaIsTheHighestTheCpuHasAtOrBelowTheLimit) {
  // A CPU may lack an entry below its highest (AVX-512 without AVX-VNNI): the selection then
  // steps down to what the CPU has, never onto an ISA it lacks.
  EXPECT_TRUE(nn::cpu_supports(nn::Isa::kPortable));
  EXPECT_TRUE(nn::cpu_supports(nn::cpu_isa()));
  for (const nn::Isa limit : kEveryIsa) {
    nn::set_isa_limit(limit);
    const nn::Isa selected = nn::selected_isa();
    EXPECT_TRUE(nn::cpu_supports(selected)) << nn::to_string(limit);
    for (const nn::Isa between : kEveryIsa) {
      const bool above_selected = between != selected && below_or_equal(selected, between);
      if (above_selected && below_or_equal(between, limit) && is_arm(between) == is_arm(limit)) {
        EXPECT_FALSE(nn::cpu_supports(between))
            << nn::to_string(between) << " skipped under limit " << nn::to_string(limit);
      }
    }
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
  nn::set_isa_limit(is_arm(nn::cpu_isa()) ? nn::Isa::kNeonDot : nn::Isa::kAvx512Vnni);
  nn::EngineConfig c;
  c.geometry = {16, 64, 1};
  auto engine = nn::Engine::create(nn::Weights::random(2), c);
  // fp32 has no VNNI (dot-product) kernel: the highest it can run is AVX-512, AVX2 or NEON.
  const nn::Isa expected = nn::cpu_isa() == nn::Isa::kAvx512Vnni ? nn::Isa::kAvx512
                           : nn::cpu_isa() == nn::Isa::kAvx2Vnni ? nn::Isa::kAvx2
                           : nn::cpu_isa() == nn::Isa::kNeonDot  ? nn::Isa::kNeon
                                                                 : nn::cpu_isa();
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

TEST_F(NnIsa, AnAvx2VnniLimitRunsAvxVnniInt8AndAvx2Fp32Kernels) {
  if (!nn::cpu_supports(nn::Isa::kAvx2Vnni)) GTEST_SKIP() << "this CPU has no AVX-VNNI";
  nn::set_isa_limit(nn::Isa::kAvx2Vnni);
  nn::EngineConfig c;
  c.geometry = {16, 64, 1};
  for (const nn::Precision precision : {nn::Precision::kFp32, nn::Precision::kInt8}) {
    c.precision = precision;
    const bool int8 = precision == nn::Precision::kInt8;
    const auto weights = int8 ? nn::calibrate_on_synthetic_scans(nn::Weights::random(2), c.geometry)
                              : nn::Weights::random(2);
    auto engine = nn::Engine::create(weights, c);
    EXPECT_EQ(engine->kernel_isa(), int8 ? nn::Isa::kAvx2Vnni : nn::Isa::kAvx2)
        << nn::to_string(precision);
    for (const auto& impl : engine->conv_implementations())
      EXPECT_NE(impl.find(int8 ? "avx2-vnni:" : "avx2:"), std::string::npos) << impl;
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
    for (std::size_t i = 0; i < fp32.size(); ++i)
      worst = std::max(worst, std::fabs(fp32[i] - fp32_reference[i]));
    EXPECT_LT(worst, 1e-4f) << "fp32 under limit " << nn::to_string(limit);
    // int8 kernels are bit-exact with the portable oracle; the float tail (kNN) may differ
    // by rounding only.
    worst = 0;
    for (std::size_t i = 0; i < int8.size(); ++i)
      worst = std::max(worst, std::fabs(int8[i] - int8_reference[i]));
    EXPECT_LT(worst, 1e-3f) << "int8 under limit " << nn::to_string(limit);
  }
}

TEST_F(NnIsa, ALimitOfAnotherArchitectureLeavesThePortableKernels) {
  nn::set_isa_limit(is_arm(nn::cpu_isa()) ? nn::Isa::kAvx512Vnni : nn::Isa::kNeonDot);
  EXPECT_EQ(nn::selected_isa(), nn::Isa::kPortable);
}

TEST_F(NnIsa, ArmEngineRunsNeonFloatAndDotProductInt8Kernels) {
  if (!is_arm(nn::cpu_isa())) GTEST_SKIP() << "not an ARM64 CPU";
  nn::EngineConfig c;
  c.geometry = {16, 64, 1};
  const auto fp32_weights = nn::Weights::random(2);
  // Only the kernel choice is checked: activation scales from one tiny scan will do (and keep
  // the test short under emulation).
  const auto int8_weights = nn::calibrate_on_synthetic_scans(fp32_weights, {4, 16, 1}, 1);
  auto kernels_of = [&](nn::Precision precision) {
    c.precision = precision;
    return nn::Engine::create(precision == nn::Precision::kInt8 ? int8_weights : fp32_weights, c);
  };
  nn::set_isa_limit(nn::Isa::kNeonDot);
  auto fp32 = kernels_of(nn::Precision::kFp32);
  EXPECT_EQ(fp32->kernel_isa(), nn::Isa::kNeon);
  for (const auto& impl : fp32->conv_implementations())
    EXPECT_NE(impl.find("neon:"), std::string::npos) << impl;
  auto int8 = kernels_of(nn::Precision::kInt8);
  const bool dot = nn::cpu_isa() == nn::Isa::kNeonDot;
  EXPECT_EQ(int8->kernel_isa(), dot ? nn::Isa::kNeonDot : nn::Isa::kPortable);
  for (const auto& impl : int8->conv_implementations())
    EXPECT_NE(impl.find(dot ? "neon:dot-int8" : "ref:int8"), std::string::npos) << impl;
  // Under the plain NEON limit int8 has no kernel of its own: the portable one runs.
  nn::set_isa_limit(nn::Isa::kNeon);
  for (const auto& impl : kernels_of(nn::Precision::kInt8)->conv_implementations())
    EXPECT_NE(impl.find("ref:int8"), std::string::npos) << impl;
}

// Emulated runs (scripts/test-arm64.sh) name the CPU they emulate, so a detection that missed
// an extension (and silently tested the other path) fails instead of passing.
TEST_F(NnIsa, DetectsTheCpuTheRunExpects) {
  const char* expected = std::getenv("LDN_EXPECT_CPU_ISA");
  if (expected == nullptr) GTEST_SKIP() << "LDN_EXPECT_CPU_ISA not set";
  EXPECT_STREQ(nn::to_string(nn::cpu_isa()), expected);
}
