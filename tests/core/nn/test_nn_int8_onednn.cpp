// oneDNN int8 convolution against the naive reference of the documented arithmetic: every
// layer shape of the network, channel-slice views, all epilogue variants. oneDNN computes the
// epilogue in another float order, so a value on a rounding boundary may land one step away.

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <random>
#include <stdexcept>
#include <string>
#include <vector>

#include "int8_reference.hpp"
#include "kernels/kernels.hpp"
#include "ldn/core/nn/isa.hpp"

namespace ldn::test {
namespace {

using core::nn::detail::make_onednn_qconv;
using core::nn::detail::QConvSpec;

// oneDNN is within one step of the reference only where it has VNNI: its AVX2 int8 kernels
// multiply u8 x s8 pairs with vpmaddubsw, whose 16-bit pair sums saturate for full-range
// weights (results off by several steps). The project's own kernels stay bit-exact there.
constexpr const char* kNoVnni =
    "oneDNN's int8 convolution is exact only on CPUs with VNNI; this CPU has none (its AVX2 "
    "kernels saturate vpmaddubsw pair sums)";
bool onednn_int8_exact_here() { return core::nn::cpu_isa() == core::nn::Isa::kAvx512Vnni; }

struct Shape {
  int in_c, out_c, k, dilation, pad;
};

// Every convolution of the network (training/NETWORK.md): resBlock1 / resBlock_pre (32 -> 64),
// resBlock7 (64 -> 128), upBlock6 (96 -> 32).
const Shape kNetworkShapes[] = {
    {32, 64, 1, 1, 0},   {32, 64, 3, 1, 1},   {64, 64, 3, 2, 2},  {64, 64, 2, 2, 1},
    {192, 64, 1, 1, 0},  {64, 128, 1, 1, 0},  {64, 128, 3, 1, 1}, {128, 128, 3, 2, 2},
    {128, 128, 2, 2, 1}, {384, 128, 1, 1, 0}, {96, 32, 3, 1, 1},  {32, 32, 3, 2, 2},
    {32, 32, 2, 2, 1},   {96, 32, 1, 1, 0},
};

enum class Bn { kOff, kMixedSign, kPositive };

struct Variant {
  bool strided_src = false, strided_dst = false, accumulate = false, leaky = true;
  Bn bn = Bn::kOff;
  int in_zp = 128, out_zp = 128, res_zp = 128;
};

QConvSpec random_spec(const Shape& sh, const Variant& v, std::mt19937& rng) {
  QConvSpec s;
  s.in_c = sh.in_c;
  s.out_c = sh.out_c;
  s.kh = s.kw = sh.k;
  s.dilation = sh.dilation;
  s.pad = sh.pad;
  std::uniform_int_distribution<int> wdist(-127, 127);
  std::uniform_real_distribution<float> u(-1.0f, 1.0f);
  s.weight.resize(static_cast<std::size_t>(s.out_c) * s.in_c * s.kh * s.kw);
  for (auto& x : s.weight) x = static_cast<std::int8_t>(wdist(rng));
  // Scaled so that a conv output is of order 1 and the quantized outputs span the u8 range
  // (saturating at the tails).
  const float k = static_cast<float>(s.in_c * s.kh * s.kw);
  const float unit = 1.0f / (std::sqrt(k) * 73.0f * 73.0f);
  s.weight_scale.resize(s.out_c);
  for (auto& x : s.weight_scale) x = unit * (0.5f + 0.5f * (u(rng) + 1.0f));
  s.input_zero_point.assign(s.in_c, static_cast<std::uint8_t>(v.in_zp));
  s.bias.resize(s.out_c);
  for (auto& x : s.bias) x = u(rng);
  s.leaky = v.leaky;
  if (v.bn != Bn::kOff) {
    s.bn_scale.resize(s.out_c);
    s.bn_shift.resize(s.out_c);
    for (int o = 0; o < s.out_c; ++o) {
      s.bn_scale[o] = v.bn == Bn::kPositive ? 0.2f + 1.3f * (u(rng) + 1.0f) * 0.5f : 1.5f * u(rng);
      s.bn_shift[o] = 0.5f * u(rng);
    }
  }
  s.accumulate = v.accumulate;
  s.residual = {v.res_zp == 0 ? 2.5f / 255.0f : 2.5f / 128.0f, v.res_zp};
  s.output = {v.out_zp == 0 ? 3.0f / 255.0f : 3.0f / 128.0f, v.out_zp};
  return s;
}

struct Stats {
  long long elements = 0, mismatches = 0;
  int max_diff = 0;
};

/// Runs the oneDNN kernel and the naive reference on the same random tensors; channels of the
/// wider tensors outside the views must stay untouched.
void check(const Shape& sh, const Variant& v, int h, int w, int threads, std::uint32_t seed,
           Stats& stats, std::string* impl = nullptr) {
  std::mt19937 rng(seed);
  const QConvSpec spec = random_spec(sh, v, rng);
  const int src_first = v.strided_src ? 5 : 0, dst_first = v.strided_dst ? 7 : 0;
  const int src_ld = v.strided_src ? sh.in_c + 13 : sh.in_c;
  const int dst_ld = v.strided_dst ? sh.out_c + 9 : sh.out_c;
  const std::size_t pixels = static_cast<std::size_t>(h) * w;
  std::uniform_int_distribution<int> byte(0, 255);
  std::vector<std::uint8_t> src(pixels * src_ld), dst_init(pixels * dst_ld);
  for (auto& x : src) x = static_cast<std::uint8_t>(byte(rng));
  for (auto& x : dst_init) x = static_cast<std::uint8_t>(byte(rng));
  std::vector<std::uint8_t> got = dst_init, want = dst_init;
  const QTensorView src_view =
      QTensorView{src.data(), h, w, src_ld, src_ld}.channels(src_first, sh.in_c);
  const QTensorView got_view =
      QTensorView{got.data(), h, w, dst_ld, dst_ld}.channels(dst_first, sh.out_c);
  const QTensorView want_view =
      QTensorView{want.data(), h, w, dst_ld, dst_ld}.channels(dst_first, sh.out_c);

  auto kernel = make_onednn_qconv(spec, h, w, dst_ld, threads);
  std::vector<std::byte> scratch(kernel->scratch_bytes() + 64);
  kernel->bind(src_view, got_view, scratch.data());
  kernel->run();
  if (impl) *impl = kernel->implementation();
  naive_qconv(spec, src_view, want_view);

  const std::string where = "in " + std::to_string(sh.in_c) + " out " + std::to_string(sh.out_c) +
                            " k " + std::to_string(sh.k) + " dil " + std::to_string(sh.dilation) +
                            " size " + std::to_string(h) + "x" + std::to_string(w) + " seed " +
                            std::to_string(seed);
  for (std::size_t p = 0; p < pixels; ++p)
    for (int c = 0; c < dst_ld; ++c) {
      const std::size_t i = p * dst_ld + c;
      if (c < dst_first || c >= dst_first + sh.out_c) {
        ASSERT_EQ(got[i], dst_init[i]) << "channel outside the view written, " << where;
        continue;
      }
      const int d = std::abs(static_cast<int>(got[i]) - static_cast<int>(want[i]));
      ++stats.elements;
      if (d != 0) ++stats.mismatches;
      stats.max_diff = std::max(stats.max_diff, d);
      if (onednn_int8_exact_here()) {
        ASSERT_LE(d, 1) << where << " pixel " << p << " channel " << c - dst_first << ": onednn "
                        << int(got[i]) << " reference " << int(want[i]);
      }
    }
}

void report(const char* what, const Stats& s) {
  std::printf("[ %s ] %lld elements, %lld off by one (%.4f %%), max diff %d\n", what, s.elements,
              s.mismatches,
              100.0 * static_cast<double>(s.mismatches) / static_cast<double>(s.elements),
              s.max_diff);
}

TEST(NnInt8Onednn, EveryNetworkShapeMatchesNaiveReference) {
  if (!onednn_int8_exact_here()) GTEST_SKIP() << kNoVnni;
  Stats stats;
  std::mt19937 pick(2024);
  std::uint32_t seed = 1;
  for (const Shape& sh : kNetworkShapes)
    for (const auto& [h, w] : {std::pair{6, 20}, std::pair{9, 33}})
      for (int r = 0; r < 4; ++r) {
        Variant v;
        const unsigned bits = pick();
        v.strided_src = bits & 1u;
        v.strided_dst = bits & 2u;
        v.accumulate = bits & 4u;
        v.leaky = bits & 8u;
        v.bn = static_cast<Bn>((bits >> 4) % 3);
        v.in_zp = (bits & 64u) ? 128 : 0;
        v.out_zp = (bits & 128u) ? 128 : 0;
        v.res_zp = (bits & 256u) ? 128 : 0;
        const int threads = (bits & 512u) ? 2 : 1;
        check(sh, v, h, w, threads, seed++, stats);
        if (HasFatalFailure()) return;
      }
  report("network shapes", stats);
  EXPECT_LE(stats.mismatches * 100, stats.elements);  // under 1 %
}

TEST(NnInt8Onednn, EveryEpilogueVariant) {
  if (!onednn_int8_exact_here()) GTEST_SKIP() << kNoVnni;
  Stats stats;
  std::uint32_t seed = 1000;
  const Shape shapes[] = {{32, 64, 3, 1, 1}, {64, 64, 2, 2, 1}};
  for (const Shape& sh : shapes)
    for (int strided = 0; strided < 4; ++strided)
      for (int acc = 0; acc < 2; ++acc)
        for (int leaky = 0; leaky < 2; ++leaky)
          for (Bn bn : {Bn::kOff, Bn::kMixedSign, Bn::kPositive})
            for (int zp : {0, 128}) {
              Variant v;
              v.strided_src = strided & 1;
              v.strided_dst = strided & 2;
              v.accumulate = acc;
              v.leaky = leaky;
              v.bn = bn;
              v.in_zp = v.out_zp = zp;
              v.res_zp = 128 - zp;
              check(sh, v, 6, 20, 1 + (seed & 1), seed, stats);
              ++seed;
              if (HasFatalFailure()) return;
            }
  report("epilogue variants", stats);
  EXPECT_LE(stats.mismatches * 100, stats.elements);
}

// A source far from its zero point everywhere: the border outputs differ from the interior
// ones only if padding contributes q = zero point (real zero), not q = 0.
TEST(NnInt8Onednn, PaddingIsRealZero) {
  for (const Shape& sh : {Shape{32, 32, 3, 1, 1}, Shape{32, 32, 3, 2, 2}, Shape{32, 32, 2, 2, 1}}) {
    QConvSpec s;
    s.in_c = sh.in_c;
    s.out_c = sh.out_c;
    s.kh = s.kw = sh.k;
    s.dilation = sh.dilation;
    s.pad = sh.pad;
    s.weight.assign(static_cast<std::size_t>(s.out_c) * s.in_c * s.kh * s.kw, 1);
    s.weight_scale.assign(s.out_c, 1.0f / 256.0f);
    s.input_zero_point.assign(s.in_c, 128);
    s.bias.assign(s.out_c, 0.0f);
    s.leaky = false;
    s.output = {1.0f, 0};
    const int h = 7, w = 11;
    std::vector<std::uint8_t> src(static_cast<std::size_t>(h) * w * s.in_c, 136);  // q - zp = 8
    std::vector<std::uint8_t> got(static_cast<std::size_t>(h) * w * s.out_c);
    std::vector<std::uint8_t> want(got.size());
    auto kernel = make_onednn_qconv(s, h, w, s.out_c, 1);
    std::vector<std::byte> scratch(kernel->scratch_bytes() + 64);
    kernel->bind({src.data(), h, w, s.in_c, s.in_c}, {got.data(), h, w, s.out_c, s.out_c},
                 scratch.data());
    kernel->run();
    naive_qconv(s, {src.data(), h, w, s.in_c, s.in_c}, {want.data(), h, w, s.out_c, s.out_c});
    EXPECT_EQ(got, want) << "kernel " << sh.k << " dilation " << sh.dilation;
    // Interior: every tap in the image, 32 * taps * 8 / 256 = taps. Corner (0, 0): only the
    // taps inside count.
    const int taps = sh.k * sh.k;
    EXPECT_EQ(got[(static_cast<std::size_t>(3) * w + 5) * s.out_c], taps);
    int inside = 0;
    for (int ky = 0; ky < sh.k; ++ky)
      for (int kx = 0; kx < sh.k; ++kx)
        inside += (ky * sh.dilation - sh.pad >= 0 && kx * sh.dilation - sh.pad >= 0);
    EXPECT_EQ(got[0], inside) << "kernel " << sh.k << " dilation " << sh.dilation;
  }
}

TEST(NnInt8Onednn, ImplementationIsJitForDenseAndStridedViews) {
  Stats stats;
  std::string dense, strided;
  Variant v;
  check({64, 64, 3, 2, 2}, v, 9, 33, 1, 7, stats, &dense);
  v.strided_src = v.strided_dst = true;
  v.accumulate = true;
  check({64, 64, 3, 2, 2}, v, 9, 33, 1, 8, stats, &strided);
  std::printf("[ implementation ] dense: %s, strided: %s\n", dense.c_str(), strided.c_str());
  EXPECT_EQ(dense.find("ref"), std::string::npos) << dense;
  EXPECT_EQ(strided.find("ref"), std::string::npos) << strided;
}

TEST(NnInt8Onednn, NonUniformInputZeroPointThrows) {
  std::mt19937 rng(3);
  QConvSpec s = random_spec({96, 32, 1, 1, 0}, Variant{}, rng);
  for (int i = 32; i < 96; ++i) s.input_zero_point[i] = 0;  // a concatenation of mixed slices
  try {
    (void)make_onednn_qconv(s, 6, 20, 32, 1);
    FAIL() << "expected std::runtime_error";
  } catch (const std::runtime_error& e) {
    EXPECT_NE(std::string(e.what()).find("zero point"), std::string::npos) << e.what();
  }
}

TEST(NnInt8Onednn, MismatchedViewsAreRejectedAtBind) {
  std::mt19937 rng(4);
  const QConvSpec s = random_spec({32, 64, 3, 1, 1}, Variant{}, rng);
  auto kernel = make_onednn_qconv(s, 6, 20, 64, 1);
  std::vector<std::uint8_t> src(6 * 20 * 48), dst(6 * 20 * 64);
  std::vector<std::byte> scratch(kernel->scratch_bytes() + 64);
  EXPECT_THROW(kernel->bind({src.data(), 6, 20, 16, 48}, {dst.data(), 6, 20, 64, 64},
                            scratch.data()),
               std::invalid_argument);  // too few channels
  EXPECT_THROW(kernel->bind({src.data(), 6, 21, 32, 32}, {dst.data(), 6, 20, 64, 64},
                            scratch.data()),
               std::invalid_argument);
  EXPECT_THROW(kernel->bind({src.data(), 6, 20, 32, 32}, {dst.data(), 6, 20, 64, 80},
                            scratch.data()),
               std::invalid_argument);  // not the destination stride it was built for
  EXPECT_NO_THROW(
      kernel->bind({src.data(), 6, 20, 32, 32}, {dst.data(), 6, 20, 64, 64}, scratch.data()));
  // A channel slice, or two sources, are copied into the dense buffer first.
  EXPECT_NO_THROW(
      kernel->bind({src.data(), 6, 20, 32, 48}, {dst.data(), 6, 20, 64, 64}, scratch.data()));
  const QTensorView halves[2] = {{src.data(), 6, 20, 16, 16},
                                 {src.data() + 6 * 20 * 16, 6, 20, 16, 16}};
  EXPECT_NO_THROW(kernel->bind(halves, {dst.data(), 6, 20, 64, 64}, scratch.data()));
}

}  // namespace
}  // namespace ldn::test
