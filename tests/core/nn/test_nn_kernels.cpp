// NnKernels: every optimised kernel against a naive implementation written straight from
// training/NETWORK.md, on odd shapes and on channel-slice views (in-place concatenation).

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <numeric>
#include <random>
#include <vector>

#include "kernels/kernels.hpp"
#include "kernels/knn.hpp"
#include "ldn/core/nn/arena.hpp"
#include "ldn/core/nn/engine.hpp"
#include "ldn/core/nn/thread_pool.hpp"

namespace nn = ldn::core::nn;
namespace d = ldn::core::nn::detail;

namespace {

struct Shape {
  int h, w, in_c, out_c, k, dil, pad;
  bool bn, accumulate, leaky;
  int src_extra, dst_extra;  // extra channels around the views (ld > c)
};

std::vector<float> random_vec(std::size_t n, std::mt19937& rng, float lo = -1, float hi = 1) {
  std::uniform_real_distribution<float> u(lo, hi);
  std::vector<float> v(n);
  for (auto& x : v) x = u(rng);
  return v;
}

// dst[y][x][o] (+)= bn(leaky(bias + sum w[o][i][ky][kx] * src[y - pad + ky*dil][x - pad + kx*dil][i]))
void naive_conv(const Shape& s, const std::vector<float>& w, const std::vector<float>& b,
                const std::vector<float>& sc, const std::vector<float>& sh,
                const d::TensorView& src, const d::TensorView& dst) {
  for (int y = 0; y < s.h; ++y)
    for (int x = 0; x < s.w; ++x)
      for (int o = 0; o < s.out_c; ++o) {
        double acc = b[o];
        for (int i = 0; i < s.in_c; ++i)
          for (int ky = 0; ky < s.k; ++ky)
            for (int kx = 0; kx < s.k; ++kx) {
              const int iy = y - s.pad + ky * s.dil, ix = x - s.pad + kx * s.dil;
              if (iy < 0 || iy >= s.h || ix < 0 || ix >= s.w) continue;
              acc += static_cast<double>(w[((o * s.in_c + i) * s.k + ky) * s.k + kx]) *
                     src.at(iy, ix)[i];
            }
        float v = static_cast<float>(acc);
        if (s.leaky) v = v > 0 ? v : 0.01f * v;
        if (s.bn) v = v * sc[o] + sh[o];
        float& out = dst.at(y, x)[o];
        out = s.accumulate ? out + v : v;
      }
}

// `native` picks which of the project's own kernels the native backend means.
void check_conv(const Shape& s, nn::Backend backend, int threads,
                nn::Isa native = nn::Isa::kAvx512) {
  std::mt19937 rng(static_cast<unsigned>(s.h * 131 + s.w * 7 + s.k));
  const auto weight = random_vec(static_cast<std::size_t>(s.out_c) * s.in_c * s.k * s.k, rng);
  const auto bias = random_vec(s.out_c, rng);
  const auto scale = random_vec(s.out_c, rng, 0.5f, 1.5f);
  const auto shift = random_vec(s.out_c, rng);
  const int src_ld = s.in_c + s.src_extra, dst_ld = s.out_c + s.dst_extra;
  auto src_buf = random_vec(static_cast<std::size_t>(s.h) * s.w * src_ld + 64, rng);
  auto init = random_vec(static_cast<std::size_t>(s.h) * s.w * dst_ld + 64, rng);
  auto expect_buf = init, got_buf = init;
  const int off = s.src_extra > 0 ? 1 : 0;  // the view starts one channel in
  const d::TensorView src{src_buf.data() + off, s.h, s.w, s.in_c, src_ld};
  const d::TensorView want{expect_buf.data() + (s.dst_extra > 0 ? 1 : 0), s.h, s.w, s.out_c,
                           dst_ld};
  const d::TensorView got{got_buf.data() + (s.dst_extra > 0 ? 1 : 0), s.h, s.w, s.out_c, dst_ld};

  d::ConvSpec spec;
  spec.in_c = s.in_c;
  spec.out_c = s.out_c;
  spec.kh = spec.kw = s.k;
  spec.dilation = s.dil;
  spec.pad = s.pad;
  spec.weight = weight;
  spec.bias = bias;
  spec.leaky = s.leaky;
  if (s.bn) {
    spec.bn_scale = scale;
    spec.bn_shift = shift;
  }
  spec.accumulate = s.accumulate;
  nn::ThreadPool pool(threads);
  // kNative: this machine's per-ISA kernel (NEON on ARM64, AVX-512 or, with `native`, AVX2 on x86-64).
  auto kernel = backend == nn::Backend::kPortable ? d::make_ref_conv(spec, s.h, s.w, pool)
                : backend == nn::Backend::kNative
                    ? (native == nn::Isa::kAvx2 ? d::make_avx2_conv(spec, s.h, s.w, pool)
                       : d::neon_available()    ? d::make_neon_conv(spec, s.h, s.w, pool)
                                                : d::make_avx512_conv(spec, s.h, s.w, pool))
                    : d::make_onednn_conv(spec, s.h, s.w, src_ld, dst_ld, threads);
  nn::Arena scratch(kernel->scratch_bytes() + 64);
  kernel->bind(src, got, scratch.data());
  kernel->run();
  naive_conv(s, weight, bias, scale, shift, src, want);
  float worst = 0;
  for (std::size_t i = 0; i < got_buf.size(); ++i)
    worst = std::max(worst, std::fabs(got_buf[i] - expect_buf[i]));
  EXPECT_LT(worst, 2e-4f) << nn::to_string(backend) << " " << kernel->implementation()
                          << " h=" << s.h << " w=" << s.w << " k=" << s.k << " dil=" << s.dil;
}

const Shape kShapes[] = {
    {5, 7, 3, 5, 3, 1, 1, true, false, true, 0, 0},
    {6, 9, 4, 6, 3, 2, 2, true, false, true, 2, 3},
    {4, 130, 5, 7, 2, 2, 1, true, false, true, 1, 0},
    {3, 11, 6, 4, 1, 1, 0, false, true, true, 0, 2},
    {7, 5, 9, 3, 1, 1, 0, true, true, true, 3, 1},
    {2, 260, 16, 32, 3, 1, 1, true, false, true, 0, 64},
    {1, 3, 2, 3, 3, 2, 2, false, false, false, 0, 0},
};

// Every layer shape of the network (out_c 3, 32, 64, 128; in_c up to 384; the 2x2 dilated
// convolution with padding 1), one tile short of a multiple of every tile width.
const Shape kNetworkLayers[] = {
    {3, 83, 32, 64, 3, 1, 1, true, true, false, 0, 0},
    {3, 83, 64, 64, 3, 2, 2, true, true, false, 0, 0},
    {3, 83, 64, 64, 2, 2, 1, true, true, false, 0, 0},
    {2, 83, 192, 64, 1, 1, 0, true, true, true, 0, 0},
    {2, 41, 384, 128, 1, 1, 0, true, true, false, 0, 0},
    {3, 41, 64, 128, 3, 1, 1, true, true, false, 0, 0},
    {3, 83, 96, 32, 3, 1, 1, true, true, false, 0, 0},
    {2, 83, 32, 3, 1, 1, 0, false, false, false, 0, 0},
};

}  // namespace

TEST(NnKernels, PortableConvMatchesNaiveOnOddShapes) {
  for (const auto& s : kShapes)
    for (int threads : {1, 3}) check_conv(s, nn::Backend::kPortable, threads);
}

TEST(NnKernels, OnednnConvMatchesNaiveOnOddShapes) {
  if (!nn::backend_available(nn::Backend::kOnednn)) GTEST_SKIP() << "this build has no oneDNN";
  for (const auto& s : kShapes)
    for (int threads : {1, 2}) check_conv(s, nn::Backend::kOnednn, threads);
}

TEST(NnKernels, Avx512ConvMatchesNaiveOnOddShapes) {
  if (!d::avx512_available()) GTEST_SKIP() << "this CPU has no AVX-512F/FMA";
  for (const auto& s : kShapes)
    for (int threads : {1, 2}) check_conv(s, nn::Backend::kNative, threads);
}

TEST(NnKernels, Avx512ConvMatchesNaiveOnTheNetworksLayers) {
  if (!d::avx512_available()) GTEST_SKIP() << "this CPU has no AVX-512F/FMA";
  for (const auto& s : kNetworkLayers)
    for (int threads : {1, 2}) check_conv(s, nn::Backend::kNative, threads);
}

TEST(NnKernels, NeonConvMatchesNaiveOnOddShapes) {
  if (!d::neon_available()) GTEST_SKIP() << "not an ARM64 CPU (or the ISA limit excludes NEON)";
  for (const auto& s : kShapes)
    for (int threads : {1, 2}) check_conv(s, nn::Backend::kNative, threads);
}

TEST(NnKernels, NeonConvMatchesNaiveOnTheNetworksLayers) {
  if (!d::neon_available()) GTEST_SKIP() << "not an ARM64 CPU (or the ISA limit excludes NEON)";
  for (const auto& s : kNetworkLayers)
    for (int threads : {1, 2}) check_conv(s, nn::Backend::kNative, threads);
}

TEST(NnKernels, Avx2ConvMatchesNaiveOnOddShapes) {
  if (!d::avx2_available()) GTEST_SKIP() << "this CPU has no AVX2/FMA";
  for (const auto& s : kShapes)
    for (int threads : {1, 2}) check_conv(s, nn::Backend::kNative, threads, nn::Isa::kAvx2);
}

TEST(NnKernels, Avx2ConvMatchesNaiveOnTheNetworksLayers) {
  if (!d::avx2_available()) GTEST_SKIP() << "this CPU has no AVX2/FMA";
  for (const auto& s : kNetworkLayers)
    for (int threads : {1, 2}) check_conv(s, nn::Backend::kNative, threads, nn::Isa::kAvx2);
}

TEST(NnKernels, AvgPoolDividesByNineWithZeroPadding) {
  const int h = 5, w = 7, c = 3;
  std::vector<float> src(h * w * c);
  std::iota(src.begin(), src.end(), 1.0f);
  const int oh = 3, ow = 4;
  std::vector<float> dst(oh * ow * c, -1.0f);
  d::avg_pool_rows({src.data(), h, w, c, c}, {dst.data(), oh, ow, c, c}, 0, oh);
  for (int oy = 0; oy < oh; ++oy)
    for (int ox = 0; ox < ow; ++ox)
      for (int ch = 0; ch < c; ++ch) {
        float s = 0;
        for (int a = -1; a <= 1; ++a)
          for (int b = -1; b <= 1; ++b) {
            const int y = 2 * oy + a, x = 2 * ox + b;
            if (y >= 0 && y < h && x >= 0 && x < w) s += src[(y * w + x) * c + ch];
          }
        EXPECT_FLOAT_EQ(dst[(oy * ow + ox) * c + ch], s / 9.0f);
      }
}

TEST(NnKernels, PixelShuffleMatchesTorchIndexing) {
  const int h = 2, w = 3, c = 2;  // src has 4c channels
  std::vector<float> src(h * w * 4 * c);
  std::iota(src.begin(), src.end(), 0.0f);
  const int ld = c + 5;
  std::vector<float> dst(4 * h * w * ld, -1.0f);
  const d::TensorView s{src.data(), h, w, 4 * c, 4 * c}, t{dst.data(), 2 * h, 2 * w, c, ld};
  d::pixel_shuffle_rows(s, t, 0, h);
  for (int ch = 0; ch < c; ++ch)
    for (int i = 0; i < h; ++i)
      for (int j = 0; j < w; ++j)
        for (int a = 0; a < 2; ++a)
          for (int b = 0; b < 2; ++b)
            EXPECT_EQ(t.at(2 * i + a, 2 * j + b)[ch], s.at(i, j)[4 * ch + 2 * a + b]);
  EXPECT_EQ(dst[c], -1.0f);  // channels beyond the view untouched
}

TEST(NnKernels, TopNineIsAStableSelection) {
  d::TopNine top;
  const float keys[] = {3, 1, 1, 0.5f, 2, 1, 7, 1, 0.5f, 1, 1, 9, 1};
  for (int i = 0; i < 13; ++i) top.offer(keys[i], i);
  const int expect[9] = {3, 8, 1, 2, 5, 7, 9, 10, 12};
  for (int k = 0; k < 9; ++k) EXPECT_EQ(top.selection().index[k], expect[k]) << k;
}

namespace {

// Naive KNNBlock straight from NETWORK.md section 2 (CHW, full stable sort, std::atan2).
void naive_knn(const std::vector<float>& cur, const std::vector<float>& pre, int H, int W,
               int key_ch, const std::vector<float>& Ws, const std::vector<float>& Wt,
               std::vector<float>& S, std::vector<float>& T, std::vector<int>& s_idx,
               std::vector<int>& t_idx) {
  const int HW = H * W;
  auto at = [&](const std::vector<float>& v, int ch, int r, int c) {
    return (r < 0 || r >= H || c < 0 || c >= W) ? 0.0f : v[ch * HW + r * W + c];
  };
  S.assign(32 * HW, 0);
  T.assign(32 * HW, 0);
  s_idx.assign(9 * HW, 0);
  t_idx.assign(9 * HW, 0);
  for (int r = 0; r < H; ++r)
    for (int c = 0; c < W; ++c) {
      const float rc = at(cur, 0, r, c);
      std::vector<std::pair<float, int>> dist;
      for (int j = 0; j < 25; ++j) {
        const float q = at(cur, 0, r + j / 5 - 2, c + j % 5 - 2);
        dist.push_back({j == 12 ? -1.0f : std::fabs(q - rc), j});
      }
      std::stable_sort(dist.begin(), dist.end(),
                       [](auto& a, auto& b) { return a.first < b.first; });
      float v[36];
      for (int k = 0; k < 9; ++k) {
        const int j = dist[k].second;
        s_idx[k * HW + r * W + c] = j;
        for (int ch = 0; ch < 4; ++ch) v[ch * 9 + k] = at(cur, ch, r + j / 5 - 2, c + j % 5 - 2);
      }
      for (int o = 0; o < 32; ++o) {
        double s = 0;
        for (int j = 0; j < 36; ++j) s += Ws[o * 36 + j] * v[j];
        S[o * HW + r * W + c] = std::max(0.0f, static_cast<float>(s));
      }
      std::vector<std::pair<float, int>> td;
      for (int j = 0; j < 49; ++j)
        td.push_back({std::fabs(at(pre, key_ch, r + j / 7 - 3, c + j % 7 - 3) - rc), j});
      std::stable_sort(td.begin(), td.end(), [](auto& a, auto& b) { return a.first < b.first; });
      float u[27];
      for (int k = 0; k < 9; ++k) {
        const int j = td[k].second;
        t_idx[k * HW + r * W + c] = j;
        const int qr = r + j / 7 - 3, qc = c + j % 7 - 3;
        const float dx = at(pre, 1, qr, qc) - at(cur, 1, r, c);
        const float dy = at(pre, 2, qr, qc) - at(cur, 2, r, c);
        const float dz = at(pre, 3, qr, qc) - at(cur, 3, r, c);
        const float xy = dx * dx + dy * dy;
        const float rho = std::sqrt(xy + dz * dz);
        const float theta = std::atan2(std::sqrt(xy), dz * dz);
        u[k] = rho;
        u[9 + k] = theta;
        u[18 + k] = std::atan2(theta * theta, rho * rho);
      }
      for (int o = 0; o < 32; ++o) {
        double s = 0;
        for (int j = 0; j < 27; ++j) s += Wt[o * 27 + j] * u[j];
        T[o * HW + r * W + c] = std::max(0.0f, static_cast<float>(s));
      }
    }
}

}  // namespace

TEST(NnKernels, FusedKnnBlockMatchesNaiveIncludingTiesAndBorders) {
  const int H = 9, W = 13, HW = H * W;
  std::mt19937 rng(11);
  // Quantised ranges produce many exact ties; some empty pixels (all zero).
  std::uniform_int_distribution<int> q(0, 6);
  std::vector<float> cur(4 * HW), pre(4 * HW);
  for (auto* img : {&cur, &pre})
    for (int p = 0; p < HW; ++p) {
      const bool empty = q(rng) == 0;
      for (int ch = 0; ch < 4; ++ch)
        (*img)[ch * HW + p] = empty ? 0.0f
                                    : (ch == 0 ? 0.25f * q(rng) : (q(rng) - 3) * 0.3f + 0.01f * ch);
    }
  const auto Ws = random_vec(1152, rng), Wt = random_vec(864, rng);
  for (int key_ch : {0, 1}) {
    std::vector<float> S, T;
    std::vector<int> si, ti;
    naive_knn(cur, pre, H, W, key_ch, Ws, Wt, S, T, si, ti);

    d::KnnWeights kw{};
    for (int o = 0; o < 32; ++o) {
      for (int j = 0; j < 36; ++j) kw.spatial[j][o] = Ws[o * 36 + j];
      for (int j = 0; j < 27; ++j) kw.temporal[j][o] = Wt[o * 27 + j];
    }
    kw.temporal_key_channel = key_ch;
    std::vector<float> cur_nhwc(4 * HW), pre_nhwc(4 * HW);
    for (int p = 0; p < HW; ++p)
      for (int ch = 0; ch < 4; ++ch) {
        cur_nhwc[p * 4 + ch] = cur[ch * HW + p];
        pre_nhwc[p * 4 + ch] = pre[ch * HW + p];
      }
    std::vector<float> s_out(32 * HW), t_out(32 * HW);
    const d::TensorView cv{cur_nhwc.data(), H, W, 4, 4}, pv{pre_nhwc.data(), H, W, 4, 4};
    d::knn_block_rows(kw, cv, pv, {s_out.data(), H, W, 32, 32}, {t_out.data(), H, W, 32, 32}, 0, H);
    std::vector<std::uint8_t> s_idx(9 * HW), t_idx(9 * HW);
    d::knn_indices_rows(cv, pv, key_ch, s_idx.data(), t_idx.data(), 0, H);
    for (int i = 0; i < 9 * HW; ++i) {
      ASSERT_EQ(s_idx[i], si[i]) << "spatial index, entry " << i;
      ASSERT_EQ(t_idx[i], ti[i]) << "temporal index, entry " << i << " key " << key_ch;
    }
    for (int p = 0; p < HW; ++p)
      for (int o = 0; o < 32; ++o) {
        ASSERT_NEAR(s_out[p * 32 + o], S[o * HW + p], 1e-5f) << "spatial p=" << p << " o=" << o;
        ASSERT_NEAR(t_out[p * 32 + o], T[o * HW + p], 1e-5f) << "temporal p=" << p << " o=" << o;
      }
  }
}

TEST(NnKernels, FirstQuadrantAtan2MatchesLibm) {
  std::mt19937 rng(3);
  std::uniform_real_distribution<float> u(0.0f, 10.0f);
  EXPECT_EQ(d::atan2_nonneg(0.0f, 0.0f), 0.0f);
  for (int i = 0; i < 100000; ++i) {
    const float y = u(rng) * (i % 7 == 0 ? 1e-4f : 1.0f), x = u(rng) * (i % 5 == 0 ? 1e-3f : 1.0f);
    ASSERT_NEAR(d::atan2_nonneg(y, x), std::atan2(y, x), 3e-7f) << y << " " << x;
  }
  EXPECT_NEAR(d::atan2_nonneg(1.0f, 0.0f), 1.5707963f, 3e-7f);
  EXPECT_NEAR(d::atan2_nonneg(0.0f, 1.0f), 0.0f, 3e-7f);
}

TEST(NnKernels, ExpOfNonPositiveMatchesLibm) {
  std::mt19937 rng(5);
  std::uniform_real_distribution<float> u(-87.0f, 0.0f), small(-1.0f, 0.0f);
  for (int i = 0; i < 100000; ++i) {
    const float x = i % 2 ? u(rng) : small(rng);
    const float want = std::exp(x);
    ASSERT_NEAR(d::exp_nonpositive(x), want, 2.5e-7f * want) << x;
  }
  EXPECT_EQ(d::exp_nonpositive(0.0f), 1.0f);
  EXPECT_EQ(d::exp_nonpositive(-100.0f), 0.0f);
  EXPECT_EQ(d::exp_nonpositive(-INFINITY), 0.0f);
}

TEST(NnKernels, ExpOfNanOrPositiveInputStaysFinite) {
  // Logits of an overflowed network: NaN must not reach the float-to-integer conversion.
  EXPECT_EQ(d::exp_nonpositive(NAN), 0.0f);
  EXPECT_EQ(d::exp_nonpositive(1e30f), 1.0f);
  EXPECT_EQ(d::exp_nonpositive(INFINITY), 1.0f);
}

namespace {

// Channels-last 4-channel image with quantised ranges (many exact ties, including ties with
// the centre and with the zero padding), empty pixels (all four channels 0), inside a wider
// buffer when ld > 4 (the view is a channel slice).
std::vector<float> tie_heavy_image(int H, int W, int ld, std::mt19937& rng) {
  std::uniform_int_distribution<int> q(0, 7);
  std::uniform_real_distribution<float> u(-3.0f, 3.0f);
  std::vector<float> img(static_cast<std::size_t>(H) * W * ld, 123.0f);  // junk outside the view
  for (int p = 0; p < H * W; ++p) {
    float* d = img.data() + static_cast<std::size_t>(p) * ld;
    if (q(rng) == 0) {
      d[0] = d[1] = d[2] = d[3] = 0.0f;
      continue;
    }
    const int kind = q(rng);
    d[0] = kind < 5 ? 0.125f * q(rng) - 0.25f : u(rng);  // quantised (ties) or continuous
    for (int ch = 1; ch < 4; ++ch) d[ch] = kind < 3 ? 0.5f * (q(rng) - 3) : u(rng);
  }
  return img;
}

using KnnBlockRows = void (*)(const d::KnnWeights&, const d::TensorView&, const d::TensorView&,
                              const d::TensorView&, const d::TensorView&, int, int) noexcept;
using KnnIndicesRows = void (*)(const d::TensorView&, const d::TensorView&, int, std::uint8_t*,
                                std::uint8_t*, int, int) noexcept;

// A vectorised kNN kernel against the scalar oracle: identical selected indices, outputs
// equal up to the rounding of a different FMA contraction (relative 1e-5), on shapes that
// leave partial 8- and 16-pixel groups and partial 128-column tiles, borders on every side,
// 1-row and 1-column images, row sub-ranges and channel-slice views, for both temporal keys.
void check_vector_knn(KnnBlockRows block_rows, KnnIndicesRows indices_rows) {
  struct Case {
    int h, w, ld, row_begin, row_end;
  };
  const Case cases[] = {{1, 1, 4, 0, 1},   {1, 37, 4, 0, 1}, {2, 1, 4, 0, 2},   {3, 17, 4, 0, 3},
                        {9, 13, 4, 0, 9},  {7, 33, 6, 2, 6}, {5, 130, 4, 0, 5}, {6, 257, 5, 1, 6},
                        {4, 144, 4, 0, 4}, {8, 16, 4, 3, 8}};
  std::mt19937 rng(2024);
  const auto Ws = random_vec(1152, rng), Wt = random_vec(864, rng);
  int compared = 0, exact = 0;
  for (const auto& cs : cases) {
    const int H = cs.h, W = cs.w, HW = H * W;
    auto cur = tie_heavy_image(H, W, cs.ld, rng);
    auto pre = tie_heavy_image(H, W, cs.ld, rng);
    // Some previous pixels equal to the current ones: exact temporal ties against rc.
    for (int p = 0; p < HW; p += 3)
      pre[static_cast<std::size_t>(p) * cs.ld] = cur[static_cast<std::size_t>(p) * cs.ld];
    const d::TensorView cv{cur.data(), H, W, 4, cs.ld}, pv{pre.data(), H, W, 4, cs.ld};
    for (int key_ch : {0, 1}) {
      d::KnnWeights kw{};
      for (int o = 0; o < 32; ++o) {
        for (int j = 0; j < 36; ++j) kw.spatial[j][o] = Ws[o * 36 + j];
        for (int j = 0; j < 27; ++j) kw.temporal[j][o] = Wt[o * 27 + j];
      }
      kw.temporal_key_channel = key_ch;
      const int out_ld = 40;  // outputs also written into a channel slice
      std::vector<float> s_ref(HW * out_ld, -7.0f), t_ref = s_ref, s_vec = s_ref, t_vec = s_ref;
      d::knn_block_rows_ref(kw, cv, pv, {s_ref.data() + 1, H, W, 32, out_ld},
                            {t_ref.data() + 1, H, W, 32, out_ld}, cs.row_begin, cs.row_end);
      block_rows(kw, cv, pv, {s_vec.data() + 1, H, W, 32, out_ld},
                 {t_vec.data() + 1, H, W, 32, out_ld}, cs.row_begin, cs.row_end);
      std::vector<std::uint8_t> si_ref(9 * HW, 255), ti_ref = si_ref, si_vec = si_ref,
                                                     ti_vec = si_ref;
      d::knn_indices_rows(cv, pv, key_ch, si_ref.data(), ti_ref.data(), cs.row_begin, cs.row_end);
      indices_rows(cv, pv, key_ch, si_vec.data(), ti_vec.data(), cs.row_begin, cs.row_end);
      for (int i = 0; i < 9 * HW; ++i) {
        ASSERT_EQ(si_vec[i], si_ref[i]) << H << "x" << W << " spatial index entry " << i;
        ASSERT_EQ(ti_vec[i], ti_ref[i])
            << H << "x" << W << " temporal index entry " << i << " key " << key_ch;
      }
      // The scalar kernel is compiled for the baseline ISA, without FMA: the vector kernels'
      // fused products round up to a few ulps of the 27- and 36-term sums differently.
      for (std::size_t i = 0; i < s_ref.size(); ++i) {
        ASSERT_NEAR(s_vec[i], s_ref[i], 1e-5f * std::max(1.0f, std::fabs(s_ref[i])))
            << H << "x" << W << " spatial float " << i;
        ASSERT_NEAR(t_vec[i], t_ref[i], 1e-5f * std::max(1.0f, std::fabs(t_ref[i])))
            << H << "x" << W << " temporal float " << i << " key " << key_ch;
        compared += 2;
        exact += (s_vec[i] == s_ref[i]) + (t_vec[i] == t_ref[i]);
      }
      // Rows outside [row_begin, row_end) and channels outside the slice stay untouched.
      EXPECT_EQ(s_vec[0], -7.0f);
      if (cs.row_begin > 0) {
        EXPECT_EQ(t_vec[5], -7.0f);
      }
    }
  }
  ::testing::Test::RecordProperty("bit_exact_fraction",
                                  std::to_string(static_cast<double>(exact) / compared));
  EXPECT_GT(exact, compared / 2);  // same summation order: nearly all outputs bit-identical
}

using KnnBlockRowsQuantized = void (*)(const d::KnnWeights&, const d::TensorView&,
                                       const d::TensorView&, const d::TensorView&,
                                       const d::TensorView&, const d::KnnQuantizedOutputs&, int,
                                       int) noexcept;

// The quantized kNN entry `quantized` against its float kernel `float_rows` followed by the
// reference quantize_rows(): the same bytes, on the odd shapes of check_vector_knn, with a
// zero point of 0 (as the int8 engine calibrates the ReLU outputs) and of 128 with a scale
// small enough to saturate at 255. With `scratch_untouched`, the float scratch keeps its
// contents (a kernel that quantizes in registers).
void check_quantized_knn(KnnBlockRows float_rows, KnnBlockRowsQuantized quantized,
                         bool scratch_untouched) {
  struct Case {
    int h, w, row_begin, row_end;
  };
  const Case cases[] = {{1, 1, 0, 1}, {3, 17, 0, 3}, {9, 13, 0, 9}, {5, 130, 1, 4}, {6, 257, 0, 6}};
  std::mt19937 rng(77);
  const auto Ws = random_vec(1152, rng), Wt = random_vec(864, rng);
  d::KnnWeights kw{};
  for (int o = 0; o < 32; ++o) {
    for (int j = 0; j < 36; ++j) kw.spatial[j][o] = Ws[o * 36 + j];
    for (int j = 0; j < 27; ++j) kw.temporal[j][o] = Wt[o * 27 + j];
  }
  int saturated = 0;
  for (const auto& cs : cases) {
    const int H = cs.h, W = cs.w, HW = H * W;
    auto cur = tie_heavy_image(H, W, 4, rng);
    auto pre = tie_heavy_image(H, W, 4, rng);
    const d::TensorView cv{cur.data(), H, W, 4, 4}, pv{pre.data(), H, W, 4, 4};
    for (const ldn::core::nn::ActivationQuant aq :
         {ldn::core::nn::ActivationQuant{0.02f, 0}, ldn::core::nn::ActivationQuant{0.003f, 128}}) {
      std::vector<float> s_f(HW * 32, -7.0f), t_f = s_f;
      const d::TensorView sv{s_f.data(), H, W, 32, 32}, tv{t_f.data(), H, W, 32, 32};
      float_rows(kw, cv, pv, sv, tv, cs.row_begin, cs.row_end);
      std::vector<std::uint8_t> s_want(HW * 32, 3), t_want = s_want;
      d::quantize_rows_ref(sv, {s_want.data(), H, W, 32, 32}, aq, cs.row_begin, cs.row_end);
      d::quantize_rows_ref(tv, {t_want.data(), H, W, 32, 32}, aq, cs.row_begin, cs.row_end);

      std::vector<float> s_scratch(HW * 32, -7.0f), t_scratch = s_scratch;
      std::vector<std::uint8_t> s_got(HW * 32, 3), t_got = s_got;
      const d::KnnQuantizedOutputs out{
          {s_got.data(), H, W, 32, 32}, {t_got.data(), H, W, 32, 32}, aq, aq};
      quantized(kw, cv, pv, {s_scratch.data(), H, W, 32, 32}, {t_scratch.data(), H, W, 32, 32}, out,
                cs.row_begin, cs.row_end);
      for (int i = 0; i < HW * 32; ++i) {
        ASSERT_EQ(s_got[i], s_want[i]) << H << "x" << W << " spatial byte " << i;
        ASSERT_EQ(t_got[i], t_want[i]) << H << "x" << W << " temporal byte " << i;
        saturated += (s_got[i] == 255) + (t_got[i] == 255);
      }
      if (scratch_untouched) {
        EXPECT_TRUE(
            std::all_of(s_scratch.begin(), s_scratch.end(), [](float v) { return v == -7.0f; }));
        EXPECT_TRUE(
            std::all_of(t_scratch.begin(), t_scratch.end(), [](float v) { return v == -7.0f; }));
      }
    }
  }
  EXPECT_GT(saturated, 0);  // the clamp at 255 was exercised
}

}  // namespace

TEST(NnKernels, Avx512KnnMatchesScalarReferenceOnOddShapesAndTies) {
  if (!d::avx512_available()) GTEST_SKIP() << "CPU or build without AVX-512";
  check_vector_knn(d::knn_block_rows_avx512, d::knn_indices_rows_avx512);
}

TEST(NnKernels, Avx512KnnQuantizesInRegistersToTheBytesOfQuantizeRows) {
  if (!d::avx512_available()) GTEST_SKIP() << "CPU or build without AVX-512";
  check_quantized_knn(d::knn_block_rows_avx512, d::knn_block_rows_quantized_avx512, true);
}

TEST(NnKernels, Avx2KnnQuantizesInRegistersToTheBytesOfQuantizeRows) {
  if (!d::avx2_available()) GTEST_SKIP() << "this CPU has no AVX2/FMA";
  check_quantized_knn(d::knn_block_rows_avx2, d::knn_block_rows_quantized_avx2, true);
}

TEST(NnKernels, NeonKnnQuantizesInRegistersToTheBytesOfQuantizeRows) {
  if (!d::neon_available()) GTEST_SKIP() << "not an ARM64 CPU with Advanced SIMD";
  check_quantized_knn(d::knn_block_rows_neon, d::knn_block_rows_quantized_neon, true);
}

TEST(NnKernels, ScalarQuantizedKnnQuantizesItsFloatScratch) {
  check_quantized_knn(d::knn_block_rows_ref, d::knn_block_rows_quantized_ref, false);
}

TEST(NnKernels, QuantizedKnnEntryGivesTheBytesOfTheFloatBlockQuantized) {
  // The dispatcher on this CPU and ISA limit.
  check_quantized_knn(d::knn_block_rows, d::knn_block_rows_quantized, false);
}

TEST(NnKernels, Avx2KnnMatchesScalarReferenceOnOddShapesAndTies) {
  if (!d::avx2_available()) GTEST_SKIP() << "this CPU has no AVX2/FMA";
  check_vector_knn(d::knn_block_rows_avx2, d::knn_indices_rows_avx2);
}

TEST(NnKernels, NeonKnnMatchesScalarReferenceOnOddShapesAndTies) {
  if (!d::neon_available()) GTEST_SKIP() << "not an ARM64 CPU with Advanced SIMD";
  check_vector_knn(d::knn_block_rows_neon, d::knn_indices_rows_neon);
}
