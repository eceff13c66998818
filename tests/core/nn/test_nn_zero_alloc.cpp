// NnZeroAlloc: after warm-up, 20 forward passes (+ clean()) make no heap allocation at all with
// the portable and native backends (any thread, operator new or malloc, including inside
// Eigen). With
// oneDNN the only allocations are the library's own, inside each primitive execution: their
// count is pinned (constant per frame, bounded per convolution).

#include <gtest/gtest.h>

#include <cstdlib>
#include <vector>

#include <cstdio>

#include "common/alloc_counter.hpp"
#include "kernels/kernels.hpp"
#include "ldn/core/nn/engine.hpp"
#include "ldn/core/nn/synthetic.hpp"
#include "ldn/core/nn/thread_pool.hpp"
#include "ldn/core/nn/weights.hpp"
#include "test_nn_common.hpp"

namespace nn = ldn::core::nn;

namespace {

struct AllocCase {
  nn::Backend backend;
  int threads;
  nn::Precision precision = nn::Precision::kFp32;
  const char* arch = "4denoisenet.json";  // models/arch/
};

class NnZeroAlloc : public testing::TestWithParam<AllocCase> {};

constexpr const char* kHalf = "4denoisenet-half.json";
constexpr const char* kIntensity = "4denoisenet-intensity.json";

}  // namespace

TEST_P(NnZeroAlloc, SteadyStateForwardPassAllocations) {
  const auto [backend, threads, precision, arch_name] = GetParam();
  if (!nn::backend_available(backend)) GTEST_SKIP() << "backend not in this build";
  const auto arch = ldn::test::arch_file(arch_name);
  const auto weights = precision == nn::Precision::kInt8
                           ? ldn::test::quantized_random_weights(5, {32, 256, 1}, arch)
                           : nn::Weights::random(5, arch);
  ASSERT_EQ(weights.architecture().name, arch->name);
  nn::EngineConfig cfg;
  cfg.backend = backend;
  cfg.threads = threads;
  cfg.precision = precision;
  cfg.geometry = {32, 256, 1};
  auto engine = nn::Engine::create(weights, cfg);
  ldn::core::RangeImage frames[2] = {ldn::core::RangeImage({32, 256, 1}),
                                     ldn::core::RangeImage({32, 256, 1})};
  nn::synthetic_scan(frames[0], 0.0f, 1);
  nn::synthetic_scan(frames[1], 0.3f, 2);
  ldn::core::RangeImage cleaned({32, 256, 1});
  for (int i = 0; i < 3; ++i) ASSERT_EQ(engine->run(frames[i % 2]), nn::RunStatus::kOk);

  std::vector<std::uint64_t> per_frame;
  per_frame.reserve(20);
  bool ok = true;
  const auto before = ldn::test::allocation_count();
  for (int i = 0; i < 20; ++i) {
    const auto frame_start = ldn::test::allocation_count();
    ok = ok && engine->run(frames[i % 2]) == nn::RunStatus::kOk;
    ok = ok && engine->clean(frames[i % 2], cleaned);
    (void)engine->last_stage_times();
    per_frame.push_back(ldn::test::allocation_count() - frame_start);
  }
  const auto after = ldn::test::allocation_count();
  EXPECT_TRUE(ok);
  if (backend != nn::Backend::kOnednn) {
    EXPECT_EQ(after - before, 0u) << "heap allocations during 20 steady-state frames";
  } else {
    // oneDNN 2.6 builds an std::unordered_map of the arguments (and an execution context) inside
    // every primitive execution, whatever API is used: small, transient, constant-count
    // allocations that our code cannot avoid. Everything we own allocates nothing (the portable
    // runs above share all non-convolution code); here we pin the count so it cannot grow.
    for (auto n : per_frame) EXPECT_EQ(n, per_frame.front()) << "allocation count varies per frame";
    EXPECT_LE(per_frame.front(), 19u * 24u) << "more than oneDNN's per-execute overhead";
    RecordProperty("onednn_allocations_per_frame", static_cast<int>(per_frame.front()));
  }
}

TEST(NnZeroAllocKernels, OnlyOnednnExecuteAllocates) {
  std::vector<float> w(8 * 4 * 9, 0.1f), b(8, 0.0f), src(6 * 10 * 4, 1.0f), dst(6 * 10 * 8);
  ldn::core::nn::detail::ConvSpec spec;
  spec.in_c = 4;
  spec.out_c = 8;
  spec.kh = spec.kw = 3;
  spec.pad = 1;
  spec.weight = w;
  spec.bias = b;
  nn::ThreadPool pool(1);
  for (auto backend : {nn::Backend::kPortable, nn::Backend::kOnednn}) {
    if (!nn::backend_available(backend)) continue;
    auto k = backend == nn::Backend::kPortable
                 ? ldn::core::nn::detail::make_ref_conv(spec, 6, 10, pool)
                 : ldn::core::nn::detail::make_onednn_conv(spec, 6, 10, 4, 8, 1);
    std::vector<std::byte> scratch(k->scratch_bytes() + 64);
    k->bind({src.data(), 6, 10, 4, 4}, {dst.data(), 6, 10, 8, 8}, scratch.data());
    k->run();
    const auto before = ldn::test::allocation_count();
    k->run();
    const auto n = ldn::test::allocation_count() - before;
    if (backend == nn::Backend::kPortable) {
      EXPECT_EQ(n, 0u);
    } else {
      RecordProperty("onednn_allocations_per_execute", static_cast<int>(n));
      std::printf("oneDNN allocations per primitive execution: %llu\n",
                  static_cast<unsigned long long>(n));
      EXPECT_LE(n, 24u);
    }
  }
}

// The per-ISA kernels of this CPU on their own (the engine tests above run them too, but with
// everything else around them).
TEST(NnZeroAllocKernels, PerIsaKernelsRunWithoutAllocating) {
  namespace d = ldn::core::nn::detail;
  const int h = 6, w = 10;
  std::vector<float> wt(32 * 16 * 9, 0.01f), b(32, 0.1f), src(h * w * 16, 1.0f), dst(h * w * 32);
  d::ConvSpec spec;
  spec.in_c = 16;
  spec.out_c = 32;
  spec.kh = spec.kw = 3;
  spec.pad = 1;
  spec.weight = wt;
  spec.bias = b;
  std::vector<nn::ActivationQuant> inputs(16, {0.05f, 128});
  const auto qspec = d::quantize_conv(spec, inputs, {0.04f, 128});
  std::vector<std::uint8_t> qsrc(h * w * 16, 130), qdst(h * w * 32);
  int checked = 0;
  for (int threads : {1, 2}) {
    nn::ThreadPool pool(threads);
    std::vector<std::unique_ptr<d::ConvKernel>> convs;
    if (d::avx512_available()) convs.push_back(d::make_avx512_conv(spec, h, w, pool));
    if (d::avx2_available()) convs.push_back(d::make_avx2_conv(spec, h, w, pool));
    if (d::neon_available()) convs.push_back(d::make_neon_conv(spec, h, w, pool));
    for (auto& k : convs) {
      k->bind({src.data(), h, w, 16, 16}, {dst.data(), h, w, 32, 32}, nullptr);
      k->run();
      const auto before = ldn::test::allocation_count();
      k->run();
      EXPECT_EQ(ldn::test::allocation_count() - before, 0u) << k->implementation();
      ++checked;
    }
    std::vector<std::unique_ptr<d::QConvKernel>> qconvs;
    if (d::vnni_available()) qconvs.push_back(d::make_vnni_qconv(qspec, h, w, pool));
    if (d::avx2_available()) qconvs.push_back(d::make_avx2_qconv(qspec, h, w, pool));
    if (d::avx2_vnni_available()) qconvs.push_back(d::make_avx2_vnni_qconv(qspec, h, w, pool));
    if (d::neon_dot_available()) qconvs.push_back(d::make_neon_dot_qconv(qspec, h, w, pool));
    for (auto& k : qconvs) {
      k->bind({qsrc.data(), h, w, 16, 16}, {qdst.data(), h, w, 32, 32}, nullptr);
      k->run();
      const auto before = ldn::test::allocation_count();
      k->run();
      EXPECT_EQ(ldn::test::allocation_count() - before, 0u) << k->implementation();
      ++checked;
    }
  }
  if (checked == 0) GTEST_SKIP() << "no per-ISA kernel on this CPU";
}

INSTANTIATE_TEST_SUITE_P(
    Backends, NnZeroAlloc,
    testing::Values(AllocCase{nn::Backend::kPortable, 1}, AllocCase{nn::Backend::kPortable, 2},
                    AllocCase{nn::Backend::kNative, 1}, AllocCase{nn::Backend::kNative, 2},
                    AllocCase{nn::Backend::kOnednn, 1}, AllocCase{nn::Backend::kOnednn, 2},
                    AllocCase{nn::Backend::kPortable, 2, nn::Precision::kInt8},
                    AllocCase{nn::Backend::kNative, 1, nn::Precision::kInt8},
                    AllocCase{nn::Backend::kNative, 2, nn::Precision::kInt8},
                    AllocCase{nn::Backend::kOnednn, 2, nn::Precision::kInt8},
                    // Another description, no engine code of its own: the same guarantee.
                    AllocCase{nn::Backend::kPortable, 1, nn::Precision::kFp32, kHalf},
                    AllocCase{nn::Backend::kNative, 2, nn::Precision::kFp32, kHalf},
                    AllocCase{nn::Backend::kPortable, 2, nn::Precision::kInt8, kHalf},
                    AllocCase{nn::Backend::kNative, 1, nn::Precision::kInt8, kHalf},
                    AllocCase{nn::Backend::kNative, 2, nn::Precision::kInt8, kHalf},
                    // The intensity op: computed from the scan in place, no allocation either.
                    AllocCase{nn::Backend::kNative, 2, nn::Precision::kFp32, kIntensity},
                    AllocCase{nn::Backend::kNative, 2, nn::Precision::kInt8, kIntensity},
                    AllocCase{nn::Backend::kOnednn, 1, nn::Precision::kFp32, kIntensity}),
    [](const testing::TestParamInfo<AllocCase>& i) {
      return std::string(nn::to_string(i.param.backend)) + "_t" + std::to_string(i.param.threads) +
             (i.param.precision == nn::Precision::kInt8 ? "_int8" : "") +
             (std::string(i.param.arch) == kHalf ? "_half" : "") +
             (std::string(i.param.arch) == kIntensity ? "_intensity" : "");
    });
