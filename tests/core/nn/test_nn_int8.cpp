// NnInt8: the int8 kernels against the naive reference (bit-exact: same integers, same float
// epilogue), quantize_conv's folding of input scales, the calibrator's zero-point rule, and
// the int8 engine against the float one.

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <random>
#include <span>
#include <vector>

#include "int8_reference.hpp"
#include "kernels/kernels.hpp"
#include "ldn/core/nn/arena.hpp"
#include "ldn/core/nn/engine.hpp"
#include "ldn/core/nn/quantization.hpp"
#include "ldn/core/nn/synthetic.hpp"
#include "ldn/core/nn/thread_pool.hpp"
#include "ldn/core/nn/weights.hpp"
#include "test_nn_common.hpp"

namespace nn = ldn::core::nn;
namespace d = ldn::core::nn::detail;

namespace {

struct QShape {
  int h, w, in_c, out_c, k, dil, pad;
  bool bn, accumulate, leaky;
  int src_extra, dst_extra;  // channels around the views (ld > c), as concatenation slices
  int zero_point;            // input and output zero point (0: ReLU-like, 128: signed)
};

// Every layer shape of the network (training/NETWORK.md) on small odd images, plus odd tiles.
const QShape kQShapes[] = {
    {6, 20, 32, 64, 1, 1, 0, false, false, true, 0, 32, 0},      // resBlock.conv1 -> skip slice
    {9, 33, 32, 64, 3, 1, 1, true, false, true, 0, 128, 0},      // conv2 -> cat slice
    {7, 21, 64, 64, 3, 2, 2, true, false, true, 128, 128, 128},  // conv3, slice -> slice
    {5, 17, 64, 64, 2, 2, 1, true, false, true, 128, 128, 128},  // conv4
    {6, 19, 192, 64, 1, 1, 0, true, true, true, 0, 32, 128},     // conv5 + shortcut
    {4, 13, 64, 128, 3, 1, 1, true, false, true, 0, 256, 128},   // resBlock7
    {3, 11, 384, 128, 1, 1, 0, true, true, true, 0, 0, 128},
    {8, 25, 96, 32, 3, 1, 1, true, false, true, 0, 64, 128},  // upBlock6.conv1
    {8, 25, 32, 32, 3, 2, 2, true, false, true, 64, 64, 128},
    {8, 25, 32, 32, 2, 2, 1, true, false, false, 64, 64, 128},
    {1, 3, 96, 32, 1, 1, 0, false, false, true, 0, 0, 128},
};

// Shapes the network does not have: output channels that fill no vector (nor a multiple of
// 4), widths that fill no tile, input channels a multiple of 4 but not of 16 (the vector
// kernels' short input steps), a single-pixel-wide image.
const QShape kOddQShapes[] = {
    {5, 7, 4, 3, 3, 1, 1, true, false, true, 0, 0, 0},
    {3, 9, 12, 20, 3, 2, 2, false, true, true, 4, 1, 128},
    {2, 5, 8, 40, 2, 2, 1, true, false, false, 0, 3, 128},
    {4, 31, 36, 72, 1, 1, 0, true, true, true, 8, 8, 0},
    {5, 9, 4, 5, 3, 1, 1, true, false, true, 0, 3, 128},
    {4, 13, 20, 13, 3, 2, 2, true, true, true, 4, 1, 0},
    {6, 7, 36, 7, 2, 2, 1, false, false, false, 8, 0, 128},
    {3, 1, 52, 19, 3, 1, 1, true, true, true, 0, 5, 0},
    {2, 31, 8, 3, 1, 1, 0, false, true, true, 0, 0, 128},
};

struct QCase {
  d::QConvSpec spec;
  std::vector<std::uint8_t> src, dst;
  int src_ld, dst_ld, off;
};

QCase make_case(const QShape& s) {
  std::mt19937 rng(static_cast<unsigned>(s.h * 131 + s.w * 7 + s.k * 3 + s.in_c));
  std::uniform_real_distribution<float> u(-1, 1), pos(0.5f, 1.5f);
  std::vector<float> weight(static_cast<std::size_t>(s.out_c) * s.in_c * s.k * s.k), bias(s.out_c),
      scale(s.out_c), shift(s.out_c);
  for (auto& v : weight) v = u(rng) * 0.2f;
  for (auto& v : bias) v = u(rng) * 0.5f;
  for (auto& v : scale) v = pos(rng);
  for (auto& v : shift) v = u(rng) * 0.3f;
  d::ConvSpec f;
  f.in_c = s.in_c;
  f.out_c = s.out_c;
  f.kh = f.kw = s.k;
  f.dilation = s.dil;
  f.pad = s.pad;
  f.weight = weight;
  f.bias = bias;
  f.leaky = s.leaky;
  if (s.bn) {
    f.bn_scale = scale;
    f.bn_shift = shift;
  }
  f.accumulate = s.accumulate;
  // Two input slices with different scales, as in a concatenation.
  std::vector<nn::ActivationQuant> inputs(s.in_c);
  for (int i = 0; i < s.in_c; ++i) inputs[i] = {i < s.in_c / 2 ? 0.02f : 0.05f, s.zero_point};
  QCase c;
  c.spec = d::quantize_conv(f, inputs, {0.04f, s.zero_point}, {0.03f, 128});
  c.src_ld = s.in_c + s.src_extra;
  c.dst_ld = s.out_c + s.dst_extra;
  c.off = s.src_extra > 0 ? 1 : 0;
  std::uniform_int_distribution<int> byte(0, 255);
  c.src.resize(static_cast<std::size_t>(s.h) * s.w * c.src_ld + 64);
  c.dst.resize(static_cast<std::size_t>(s.h) * s.w * c.dst_ld + 64);
  for (auto& v : c.src) v = static_cast<std::uint8_t>(byte(rng));
  for (auto& v : c.dst) v = static_cast<std::uint8_t>(byte(rng));
  return c;
}

// `native` picks which of the project's own kernels the native backend means.
void check_qconv(const QShape& s, nn::Backend backend, int threads,
                 nn::Isa native = nn::Isa::kAvx512Vnni) {
  QCase c = make_case(s);
  auto want = c.dst, got = c.dst;
  const int doff = s.dst_extra > 0 ? 1 : 0;
  const d::QTensorView src{c.src.data() + c.off, s.h, s.w, s.in_c, c.src_ld};
  const d::QTensorView want_v{want.data() + doff, s.h, s.w, s.out_c, c.dst_ld};
  const d::QTensorView got_v{got.data() + doff, s.h, s.w, s.out_c, c.dst_ld};
  nn::ThreadPool pool(threads);
  // kNative: this machine's per-ISA kernel (SDOT on ARM64, AVX-512 VNNI or, with `native`,
  // AVX2 or AVX-VNNI on x86-64).
  auto kernel = backend == nn::Backend::kPortable ? d::make_ref_qconv(c.spec, s.h, s.w, pool)
                : native == nn::Isa::kAvx2        ? d::make_avx2_qconv(c.spec, s.h, s.w, pool)
                : native == nn::Isa::kAvx2Vnni    ? d::make_avx2_vnni_qconv(c.spec, s.h, s.w, pool)
                : d::neon_dot_available()         ? d::make_neon_dot_qconv(c.spec, s.h, s.w, pool)
                                                  : d::make_vnni_qconv(c.spec, s.h, s.w, pool);
  nn::Arena scratch(kernel->scratch_bytes() + 64);
  kernel->bind(src, got_v, scratch.data());
  kernel->run();
  ldn::test::naive_qconv(c.spec, src, want_v);
  std::size_t differ = 0;
  for (std::size_t i = 0; i < got.size(); ++i) differ += got[i] != want[i];
  EXPECT_EQ(differ, 0u) << kernel->implementation() << " h=" << s.h << " w=" << s.w << " k=" << s.k
                        << " dil=" << s.dil << " in=" << s.in_c << " out=" << s.out_c;
}

// check_qconv() on every layer shape of the network and every odd shape, 1 and 2 threads.
void check_every_qshape(nn::Backend backend, nn::Isa native = nn::Isa::kAvx512Vnni) {
  for (const auto& shapes :
       {std::span<const QShape>(kQShapes), std::span<const QShape>(kOddQShapes)})
    for (const auto& s : shapes)
      for (int threads : {1, 2}) check_qconv(s, backend, threads, native);
}

}  // namespace

TEST(NnInt8Kernels, PortableMatchesNaiveBitForBit) { check_every_qshape(nn::Backend::kPortable); }

TEST(NnInt8Kernels, NeonDotMatchesNaiveBitForBit) {
  if (!d::neon_dot_available()) GTEST_SKIP() << "this CPU has no ARM64 dot-product extension";
  check_every_qshape(nn::Backend::kNative);
}

TEST(NnInt8Kernels, VnniMatchesNaiveBitForBit) {
  if (!d::vnni_available()) GTEST_SKIP() << "this CPU has no AVX-512 VNNI";
  check_every_qshape(nn::Backend::kNative);
}

TEST(NnInt8Kernels, Avx2MatchesNaiveBitForBit) {
  if (!d::avx2_available()) GTEST_SKIP() << "this CPU has no AVX2/FMA";
  check_every_qshape(nn::Backend::kNative, nn::Isa::kAvx2);
}

TEST(NnInt8Kernels, AvxVnniMatchesNaiveBitForBit) {
  if (!d::avx2_vnni_available()) GTEST_SKIP() << "this CPU has no AVX-VNNI";
  check_every_qshape(nn::Backend::kNative, nn::Isa::kAvx2Vnni);
}

TEST(NnInt8Kernels, Avx2ProductsOfFullScaleBytesAreExact) {
  // Every input byte 255 and every weight +127: each pair sum (64 770) overflows the int16 of
  // AVX2's own byte dot product (vpmaddubsw saturates at 32 767, about half). The output scale
  // keeps the exact result inside 0..255, so a saturating kernel would land far below it.
  if (!d::avx2_available()) GTEST_SKIP() << "this CPU has no AVX2/FMA";
  const QShape s{3, 11, 64, 24, 3, 1, 1, false, false, false, 0, 0, 0};
  QCase c = make_case(s);
  std::fill(c.spec.weight.begin(), c.spec.weight.end(), std::int8_t{127});
  std::fill(c.src.begin(), c.src.end(), std::uint8_t{255});
  const float most_products = 64.0f * 9 * 255 * 127;
  float largest = 0;
  for (int o = 0; o < s.out_c; ++o)
    largest = std::max(largest, most_products * c.spec.weight_scale[o] + std::fabs(c.spec.bias[o]));
  c.spec.output = {largest / 250.0f, 0};
  auto want = c.dst;
  const d::QTensorView src{c.src.data(), s.h, s.w, s.in_c, c.src_ld};
  nn::ThreadPool pool(1);
  ldn::test::naive_qconv(c.spec, src, {want.data(), s.h, s.w, s.out_c, c.dst_ld});
  // AVX-VNNI's vpdpbusd sums the four products in int32: exact here too.
  std::vector<std::unique_ptr<d::QConvKernel>> kernels;
  kernels.push_back(d::make_avx2_qconv(c.spec, s.h, s.w, pool));
  if (d::avx2_vnni_available()) kernels.push_back(d::make_avx2_vnni_qconv(c.spec, s.h, s.w, pool));
  for (auto& kernel : kernels) {
    auto got = c.dst;
    kernel->bind(src, {got.data(), s.h, s.w, s.out_c, c.dst_ld}, nullptr);
    kernel->run();
    EXPECT_EQ(got, want) << kernel->implementation();
  }
  EXPECT_GT(*std::max_element(want.begin(), want.begin() + s.h * s.w * c.dst_ld),
            200);  // all 9 taps
}

TEST(NnInt8Kernels, WeightsAreQuantizedTo7BitsAndAvx2RunsItsByteDotProductOnThem) {
  // quantize_conv's weights span -63..63 per output channel, so AVX2 takes vpmaddubsw, whose
  // int16 pair sums then never saturate; any wider weight sends it to the int16 pair path
  // (Avx2ProductsOfFullScaleBytesAreExact). Both are bit-exact with the naive oracle
  // (Avx2MatchesNaiveBitForBit runs the byte path on every shape).
  const QShape s{3, 11, 64, 24, 3, 1, 1, false, false, false, 0, 0, 0};
  QCase c = make_case(s);
  const auto [lo, hi] = std::minmax_element(c.spec.weight.begin(), c.spec.weight.end());
  EXPECT_GE(*lo, -d::kQuantizedWeightMax);
  EXPECT_LE(*hi, d::kQuantizedWeightMax);
  EXPECT_TRUE(*lo == -d::kQuantizedWeightMax || *hi == d::kQuantizedWeightMax)
      << "each output channel uses its whole range";
  EXPECT_TRUE(d::weights_fit_7_bits(c.spec));
  if (!d::avx2_available()) GTEST_SKIP() << "this CPU has no AVX2/FMA";
  nn::ThreadPool pool(1);
  EXPECT_STREQ(d::make_avx2_qconv(c.spec, s.h, s.w, pool)->implementation(), "avx2:int8-7bit");
  c.spec.weight[5] = 64;
  EXPECT_FALSE(d::weights_fit_7_bits(c.spec));
  EXPECT_STREQ(d::make_avx2_qconv(c.spec, s.h, s.w, pool)->implementation(), "avx2:int8");
}

TEST(NnInt8Kernels, QuantizedConvApproximatesTheFloatConv) {
  // Dequantized int8 output vs the float convolution of the dequantized input: the error is a
  // few output steps (input rounding is exact here, weight rounding is <= half a step each).
  const QShape s{6, 20, 64, 64, 3, 1, 1, true, false, true, 0, 0, 128};
  QCase c = make_case(s);
  std::mt19937 rng(3);
  std::uniform_real_distribution<float> u(-1, 1);
  std::vector<float> weight(static_cast<std::size_t>(64) * 64 * 9), bias(64, 0.1f);
  for (auto& v : weight) v = u(rng) * 0.05f;
  d::ConvSpec f;
  f.in_c = f.out_c = 64;
  f.kh = f.kw = 3;
  f.pad = 1;
  f.weight = weight;
  f.bias = bias;
  std::vector<nn::ActivationQuant> inputs(64, {0.05f, 128});
  const auto q = d::quantize_conv(f, inputs, {0.02f, 128});
  nn::ThreadPool pool(1);
  std::vector<float> src_f(c.src.size()), dst_f(static_cast<std::size_t>(6) * 20 * 64);
  for (std::size_t i = 0; i < c.src.size(); ++i)
    src_f[i] = 0.05f * (static_cast<int>(c.src[i]) - 128);
  std::vector<std::uint8_t> dst_q(dst_f.size());
  auto fk = d::make_ref_conv(f, 6, 20, pool);
  nn::Arena scratch(fk->scratch_bytes() + 64);
  fk->bind({src_f.data(), 6, 20, 64, 64}, {dst_f.data(), 6, 20, 64, 64}, scratch.data());
  fk->run();
  auto qk = d::make_ref_qconv(q, 6, 20, pool);
  nn::Arena qscratch(qk->scratch_bytes() + 64);
  qk->bind({c.src.data(), 6, 20, 64, 64}, {dst_q.data(), 6, 20, 64, 64}, qscratch.data());
  qk->run();
  float worst = 0;
  int compared = 0;
  for (std::size_t i = 0; i < dst_f.size(); ++i) {
    if (std::fabs(dst_f[i]) > 0.02f * 126) continue;  // outside the output range: clamped
    worst = std::max(worst, std::fabs(0.02f * (static_cast<int>(dst_q[i]) - 128) - dst_f[i]));
    ++compared;
  }
  EXPECT_GT(compared, 1000);
  EXPECT_LT(worst, 0.02f * 4) << "worst error " << worst / 0.02f << " output steps";
}

namespace {

using HeadRows = void (*)(const d::QTensorView&, const d::HeadParams&, int, int) noexcept;

// A vector head kernel against the head in double precision.
void check_head(HeadRows head_rows) {
  // Widths that leave a partial group of 16, 32 channels (the network's) and 4, a channel
  // slice of a wider tensor (ld > c), and a row sub-range: rows outside it stay untouched.
  std::mt19937 rng(21);
  std::uniform_int_distribution<int> byte(0, 255);
  std::uniform_real_distribution<float> u(-0.05f, 0.05f);
  struct Case {
    int h, w, c, ld;
  };
  for (const Case cs : {Case{3, 37, 32, 32}, Case{2, 16, 4, 4}, Case{4, 21, 32, 40}}) {
    const std::size_t plane = static_cast<std::size_t>(cs.h) * cs.w;
    std::vector<std::uint8_t> up(plane * cs.ld);
    for (auto& v : up) v = static_cast<std::uint8_t>(byte(rng));
    std::vector<float> weight(3 * cs.c), bias(3);
    for (auto& v : weight) v = u(rng);
    for (auto& v : bias) v = 20.0f * u(rng);
    std::vector<float> logits(3 * plane, -9.0f), probs(3 * plane, -9.0f);
    std::vector<std::uint8_t> labels(plane, 9);
    const d::HeadParams head{weight.data(), bias.data(),   logits.data(),
                             probs.data(),  labels.data(), plane};
    head_rows({up.data(), cs.h, cs.w, cs.c, cs.ld}, head, 1, cs.h);
    for (std::size_t p = 0; p < plane; ++p) {
      if (p < static_cast<std::size_t>(cs.w)) {  // row 0: outside the range
        EXPECT_EQ(labels[p], 9);
        EXPECT_EQ(logits[p], -9.0f);
        continue;
      }
      double l[3];
      for (int k = 0; k < 3; ++k) {
        l[k] = bias[k];
        for (int ch = 0; ch < cs.c; ++ch)
          l[k] += double{weight[k * cs.c + ch]} * up[p * cs.ld + ch];
      }
      const double m = std::max(l[0], std::max(l[1], l[2]));
      const double sum = std::exp(l[0] - m) + std::exp(l[1] - m) + std::exp(l[2] - m);
      int best = 0;
      for (int k = 0; k < 3; ++k) {
        ASSERT_NEAR(logits[k * plane + p], l[k], 2e-5 * std::max(1.0, std::fabs(l[k]))) << p;
        ASSERT_NEAR(probs[k * plane + p], std::exp(l[k] - m) / sum, 2e-6) << p;
        if (l[k] > l[best]) best = k;
      }
      const double second = l[0] + l[1] + l[2] - m - std::min(l[0], std::min(l[1], l[2]));
      if (m - second > 1e-4) {
        ASSERT_EQ(labels[p], best) << p;
      }
    }
  }
}

}  // namespace

TEST(NnInt8Kernels, Avx512HeadMatchesTheHeadInDoublePrecision) {
  if (!d::avx512_available()) GTEST_SKIP() << "CPU or build without AVX-512";
  check_head(d::head_rows_avx512);
}

TEST(NnInt8Kernels, Avx2HeadMatchesTheHeadInDoublePrecision) {
  if (!d::avx2_available()) GTEST_SKIP() << "this CPU has no AVX2/FMA";
  check_head(d::head_rows_avx2);
}

TEST(NnInt8Kernels, AverageOfNineIsTheRoundedDivision) {
  for (int sum = 0; sum <= 9 * 255; ++sum)
    ASSERT_EQ(d::average_of_nine(static_cast<std::uint16_t>(sum)), (2 * sum + 9) / 18) << sum;
}

TEST(NnInt8Kernels, PoolingMatchesTheNaiveAverageAtBordersAndFullScale) {
  // Odd sizes (a last output column and row with a partial window), 64 channels as in the
  // network and 5 (a partial vector), zero points 0, 128 and 255, a row sub-range, and an
  // image of 255s whose sums reach the top of the 16-bit range.
  std::mt19937 rng(8);
  std::uniform_int_distribution<int> byte(0, 255);
  for (const int c : {64, 5})
    for (const int zp : {0, 128, 255})
      for (const bool full : {false, true}) {
        const int h = 7, w = 13, oh = 4, ow = 7;
        std::vector<std::uint8_t> src(static_cast<std::size_t>(h) * w * c);
        for (auto& v : src) v = full ? 255 : static_cast<std::uint8_t>(byte(rng));
        std::vector<std::uint8_t> dst(static_cast<std::size_t>(oh) * ow * c, 7);
        d::avg_pool_rows({src.data(), h, w, c, c}, {dst.data(), oh, ow, c, c}, zp, 1, oh);
        for (int oy = 0; oy < oh; ++oy)
          for (int ox = 0; ox < ow; ++ox)
            for (int ch = 0; ch < c; ++ch) {
              int sum = 0;
              for (int a = -1; a <= 1; ++a)
                for (int b = -1; b <= 1; ++b) {
                  const int iy = 2 * oy + a, ix = 2 * ox + b;
                  const bool inside = iy >= 0 && iy < h && ix >= 0 && ix < w;
                  sum += inside ? src[(static_cast<std::size_t>(iy) * w + ix) * c + ch] : zp;
                }
              const int want = oy < 1 ? 7 : static_cast<int>(std::lround(sum / 9.0 + 1e-9));
              ASSERT_EQ(dst[(static_cast<std::size_t>(oy) * ow + ox) * c + ch], want)
                  << "c " << c << " zp " << zp << " at " << oy << "," << ox << "," << ch;
            }
      }
}

TEST(NnInt8Kernels, PoolingAndShuffleKeepTheQuantization) {
  // 3 x 3 average with count_include_pad on u8: padded taps are real zeros (q = zero point).
  std::vector<std::uint8_t> src(4 * 4, 0), dst(2 * 2, 0);
  for (int i = 0; i < 16; ++i) src[i] = static_cast<std::uint8_t>(100 + i);
  d::avg_pool_rows(d::QTensorView{src.data(), 4, 4, 1, 1}, d::QTensorView{dst.data(), 2, 2, 1, 1},
                   128, 0, 2);
  // Output (0, 0): taps (0..1, 0..1) = 100, 101, 104, 105 plus 5 padded taps of 128 -> 1050 / 9.
  EXPECT_EQ(dst[0], static_cast<std::uint8_t>(std::lround(1050.0 / 9.0)));
  std::vector<float> back(4);
  d::dequantize_rows(d::QTensorView{dst.data(), 2, 2, 1, 1}, d::TensorView{back.data(), 2, 2, 1, 1},
                     {0.5f, 128}, 0, 2);
  EXPECT_FLOAT_EQ(back[0], 0.5f * (static_cast<int>(dst[0]) - 128));
  std::vector<std::uint8_t> q(4);
  d::quantize_rows(d::TensorView{back.data(), 2, 2, 1, 1}, d::QTensorView{q.data(), 2, 2, 1, 1},
                   {0.5f, 128}, 0, 2);
  EXPECT_EQ(q, dst);
}

// Every vector quantizer the CPU runs writes the reference's bytes: values far outside the
// range (clamped at both ends), exact halves (rounded to even), channel counts that leave a
// partial vector, and channel slices of a wider tensor whose other channels stay untouched.
TEST(NnInt8Kernels, VectorQuantizationIsBitExactWithTheReference) {
  using Kernel =
      void (*)(const d::TensorView&, const d::QTensorView&, nn::ActivationQuant, int, int) noexcept;
  std::vector<std::pair<const char*, Kernel>> kernels = {{"dispatched", &d::quantize_rows}};
  if (d::avx2_available()) kernels.emplace_back("avx2", &d::quantize_rows_avx2);
  if (d::neon_available()) kernels.emplace_back("neon", &d::quantize_rows_neon);
  std::mt19937 rng(7);
  std::uniform_real_distribution<float> value(-3.0f, 3.0f);
  for (const int c : {1, 3, 4, 8, 13, 32, 37, 64}) {
    for (const int extra : {0, 5}) {
      const int h = 3, w = 7, ld = c + extra;
      std::vector<float> src(static_cast<std::size_t>(h) * w * ld);
      for (std::size_t i = 0; i < src.size(); ++i) src[i] = value(rng);
      for (std::size_t i = 0; i < src.size(); i += 5) src[i] *= 400.0f;  // beyond +-512 / scale
      // Multiples of 0.25: exact halves at scale 0.5.
      for (std::size_t i = 2; i < src.size(); i += 7) src[i] = 0.25f * std::round(src[i] * 40.0f);
      for (const nn::ActivationQuant q :
           {nn::ActivationQuant{0.02f, 0}, {0.01f, 128}, {0.5f, 100}, {0.003f, 255}}) {
        const d::TensorView sv{src.data() + extra / 2, h, w, c, ld};
        std::vector<std::uint8_t> want(src.size(), 0xAB);
        d::quantize_rows_ref(sv, d::QTensorView{want.data() + extra / 2, h, w, c, ld}, q, 0, h);
        for (const auto& [name, kernel] : kernels) {
          std::vector<std::uint8_t> got(src.size(), 0xAB);
          kernel(sv, d::QTensorView{got.data() + extra / 2, h, w, c, ld}, q, 0, 2);
          kernel(sv, d::QTensorView{got.data() + extra / 2, h, w, c, ld}, q, 2, h);
          ASSERT_EQ(got, want) << name << ", " << c << " channels of " << ld << ", scale "
                               << q.scale << ", zero point " << q.zero_point;
        }
      }
    }
  }
}

TEST(NnInt8Calibration, ZeroPointZeroOnlyForNonNegativeTensorsAndSharedInConcatenations) {
  nn::Calibrator cal(nn::CalibrationMethod::kMinMax);
  const float nonneg[4] = {0.0f, 1.0f, 2.0f, 5.1f};
  const float signed_values[4] = {-0.5f, 1.0f, 2.0f, 1.27f};
  for (const auto& name : nn::quantized_activations()) cal.observe(name, nonneg, 1, 4, 1, 1);
  cal.observe("resBlock1.conv3", signed_values, 1, 4, 1, 1);  // one signed slice of resBlock1.cat
  const auto q = cal.result();
  EXPECT_EQ(q.at("knn.spatial").zero_point, 0);
  EXPECT_FLOAT_EQ(q.at("knn.spatial").scale, 5.1f / 255.0f);
  for (const char* slice : {"resBlock1.conv2", "resBlock1.conv3", "resBlock1.conv4"})
    EXPECT_EQ(q.at(slice).zero_point, 128) << slice;
  // The range is the union over every observation: [-0.5, 5.1].
  EXPECT_FLOAT_EQ(q.at("resBlock1.conv3").scale, std::max(0.5f / 128.0f, 5.1f / 127.0f));
  EXPECT_EQ(q.at("resBlock_pre.conv2").zero_point, 0);
  nn::Calibrator missing(nn::CalibrationMethod::kMinMax);
  missing.observe("knn.spatial", nonneg, 1, 4, 1, 1);
  EXPECT_THROW((void)missing.result(), std::runtime_error);
}

TEST(NnInt8Calibration, MseClipsTheTailOfHeavyTailedActivations) {
  // Laplace-distributed values, as after BatchNorm: the few largest ones would take most of
  // the levels under min/max; clipping them makes the steps of the bulk finer.
  std::vector<float> values(50000);
  std::mt19937 rng(1);
  std::exponential_distribution<float> tail(10.0f);
  for (std::size_t i = 0; i < values.size(); ++i) values[i] = (i % 2 ? 1.0f : -1.0f) * tail(rng);
  nn::Calibrator minmax(nn::CalibrationMethod::kMinMax), mse(nn::CalibrationMethod::kMse);
  for (const auto& name : nn::quantized_activations()) {
    minmax.observe(name, values.data(), 1, 50000, 1, 1);
    mse.observe(name, values.data(), 1, 50000, 1, 1);
  }
  const float full = minmax.result().at("resBlock7.conv2").scale;
  const float clipped = mse.result().at("resBlock7.conv2").scale;
  float peak = 0;
  for (float v : values) peak = std::max(peak, std::fabs(v));
  EXPECT_NEAR(full, peak / 127.0f, 0.02f * full);
  EXPECT_LT(clipped, 0.9f * full);
  EXPECT_GT(clipped, 0.2f * full);
}

TEST(NnInt8Calibration, ObserverSeesEveryQuantizedActivationOncePerFrame) {
  nn::EngineConfig cfg;
  cfg.geometry = {16, 64, 1};
  auto engine = nn::Engine::create(nn::Weights::random(2), cfg);
  std::map<std::string, int> seen;
  engine->set_activation_observer(
      [&](std::string_view name, const float*, int, int, int, int) { ++seen[std::string(name)]; });
  ldn::core::RangeImage image(cfg.geometry);
  nn::synthetic_scan(image, 0.0f, 1);
  ASSERT_EQ(engine->run(image), nn::RunStatus::kOk);
  ASSERT_EQ(engine->run(image), nn::RunStatus::kOk);
  EXPECT_EQ(seen.size(), nn::quantized_activations().size());
  for (const auto& name : nn::quantized_activations()) EXPECT_EQ(seen[name], 2) << name;
}

TEST(NnInt8Engine, FloatWeightsAreRejected) {
  nn::EngineConfig cfg;
  cfg.geometry = {16, 64, 1};
  cfg.precision = nn::Precision::kInt8;
  EXPECT_THROW((void)nn::Engine::create(nn::Weights::random(1), cfg), std::invalid_argument);
}

TEST(NnInt8Engine, NativeAndPortableGiveTheSameProbabilities) {
  const auto weights = ldn::test::quantized_random_weights(4);
  ldn::core::RangeImage a({32, 256, 1}), b({32, 256, 1});
  nn::synthetic_scan(a, 0.0f, 11);
  nn::synthetic_scan(b, 0.4f, 12);
  std::vector<std::vector<float>> probs;
  for (auto backend : {nn::Backend::kPortable, nn::Backend::kNative}) {
    nn::EngineConfig cfg;
    cfg.geometry = {32, 256, 1};
    cfg.precision = nn::Precision::kInt8;
    cfg.backend = backend;
    cfg.threads = backend == nn::Backend::kNative ? 2 : 1;
    auto engine = nn::Engine::create(weights, cfg);
    ASSERT_EQ(engine->run(a), nn::RunStatus::kOk);
    ASSERT_EQ(engine->run(b), nn::RunStatus::kOk);
    const auto p = engine->probabilities();
    probs.emplace_back(p.begin(), p.end());
  }
  EXPECT_EQ(probs[0], probs[1]);
}

// The same on a 16 x 64 grid with scales from one tiny scan: short enough to run under
// emulation (scripts/test-arm64.sh), where the larger case above takes minutes.
TEST(NnInt8Engine, NativeAndPortableGiveTheSameProbabilitiesOnASmallGrid) {
  const auto weights = nn::calibrate_on_synthetic_scans(nn::Weights::random(4), {4, 16, 1}, 1);
  ldn::core::RangeImage a({16, 64, 1}), b({16, 64, 1});
  nn::synthetic_scan(a, 0.0f, 11);
  nn::synthetic_scan(b, 0.4f, 12);
  std::vector<std::vector<float>> probs;
  for (auto backend : {nn::Backend::kPortable, nn::Backend::kNative}) {
    nn::EngineConfig cfg;
    cfg.geometry = {16, 64, 1};
    cfg.precision = nn::Precision::kInt8;
    cfg.backend = backend;
    cfg.threads = 2;
    auto engine = nn::Engine::create(weights, cfg);
    ASSERT_EQ(engine->run(a), nn::RunStatus::kOk);
    ASSERT_EQ(engine->run(b), nn::RunStatus::kOk);
    const auto p = engine->probabilities();
    probs.emplace_back(p.begin(), p.end());
    RecordProperty(std::string("isa_") + nn::to_string(backend),
                   nn::to_string(engine->kernel_isa()));
  }
  EXPECT_EQ(probs[0], probs[1]);
}

TEST(NnInt8Engine, TracksTheFloatEngine) {
  const auto weights = ldn::test::quantized_random_weights(6);
  ldn::core::RangeImage a({32, 256, 1}), b({32, 256, 1});
  nn::synthetic_scan(a, 0.0f, 21);
  nn::synthetic_scan(b, 0.5f, 22);
  std::vector<float> p[2];
  std::vector<std::uint8_t> labels[2];
  for (int i = 0; i < 2; ++i) {
    nn::EngineConfig cfg;
    cfg.geometry = {32, 256, 1};
    cfg.precision = i == 0 ? nn::Precision::kFp32 : nn::Precision::kInt8;
    auto engine = nn::Engine::create(weights, cfg);
    ASSERT_EQ(engine->run(a), nn::RunStatus::kOk);
    ASSERT_EQ(engine->run(b), nn::RunStatus::kOk);
    const auto s = engine->probabilities();
    p[i].assign(s.begin(), s.end());
    const auto l = engine->labels();
    labels[i].assign(l.begin(), l.end());
  }
  double err = 0;
  for (std::size_t k = 0; k < p[0].size(); ++k)
    err = std::max(err, static_cast<double>(std::fabs(p[0][k] - p[1][k])));
  std::size_t agree = 0;
  for (std::size_t k = 0; k < labels[0].size(); ++k) agree += labels[0][k] == labels[1][k];
  // Random weights are harsher than trained ones (no BN-calibrated ranges); still close.
  EXPECT_GT(static_cast<double>(agree) / labels[0].size(), 0.97);
  EXPECT_LT(err, 0.35);
  RecordProperty("max_probability_error", std::to_string(err));
}

TEST(NnInt8Kernels, SeveralSourcesActAsTheirConcatenation) {
  // conv5 of a residual block reads three dense tensors as one 192-channel input.
  const QShape s{5, 23, 192, 64, 1, 1, 0, true, true, true, 0, 0, 128};
  QCase c = make_case(s);
  const std::size_t pixels = static_cast<std::size_t>(s.h) * s.w;
  std::vector<std::uint8_t> parts[3];
  d::QTensorView views[3];
  for (int k = 0; k < 3; ++k) {
    parts[k].resize(pixels * 64);
    for (std::size_t p = 0; p < pixels; ++p)
      std::copy_n(&c.src[p * c.src_ld + 64 * k], 64, &parts[k][p * 64]);
    views[k] = {parts[k].data(), s.h, s.w, 64, 64};
  }
  auto want = c.dst;
  ldn::test::naive_qconv(c.spec, {c.src.data(), s.h, s.w, 192, c.src_ld},
                         {want.data(), s.h, s.w, 64, 64});
  nn::ThreadPool pool(2);
  std::vector<std::unique_ptr<d::QConvKernel>> kernels;
  kernels.push_back(d::make_ref_qconv(c.spec, s.h, s.w, pool));
  if (d::vnni_available()) kernels.push_back(d::make_vnni_qconv(c.spec, s.h, s.w, pool));
  if (d::avx2_available()) kernels.push_back(d::make_avx2_qconv(c.spec, s.h, s.w, pool));
  if (d::avx2_vnni_available()) kernels.push_back(d::make_avx2_vnni_qconv(c.spec, s.h, s.w, pool));
  if (d::neon_dot_available()) kernels.push_back(d::make_neon_dot_qconv(c.spec, s.h, s.w, pool));
  // oneDNN without VNNI saturates its AVX2 pair sums (see test_nn_int8_onednn.cpp).
  if (nn::cpu_isa() == nn::Isa::kAvx512Vnni)
    kernels.push_back(d::make_onednn_qconv(c.spec, s.h, s.w, 64, 2));
  for (auto& kernel : kernels) {
    auto got = c.dst;
    nn::Arena scratch(kernel->scratch_bytes() + 64);
    kernel->bind(views, {got.data(), s.h, s.w, 64, 64}, scratch.data());
    kernel->run();
    int worst = 0;
    for (std::size_t i = 0; i < got.size(); ++i)
      worst = std::max(worst, std::abs(got[i] - want[i]));
    // oneDNN rounds its epilogue differently: within one step; ours are bit-exact.
    EXPECT_LE(worst, std::string(kernel->implementation()).rfind("ref", 0) == 0 ||
                             std::string(kernel->implementation()).rfind("avx512", 0) == 0 ||
                             std::string(kernel->implementation()).rfind("avx2", 0) == 0 ||
                             std::string(kernel->implementation()).rfind("neon", 0) == 0
                         ? 0
                         : 1)
        << kernel->implementation();
  }
  auto kernel = d::make_ref_qconv(c.spec, s.h, s.w, pool);
  nn::Arena scratch(kernel->scratch_bytes() + 64);
  EXPECT_THROW(kernel->bind(std::span<const d::QTensorView>(views, 2),
                            {c.dst.data(), s.h, s.w, 64, 64}, scratch.data()),
               std::invalid_argument);  // 128 of 192 channels
}
