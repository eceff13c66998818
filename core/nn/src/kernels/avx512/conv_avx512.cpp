// Direct convolution on AVX-512, NHWC, no im2col and no library: the project's own kernel for
// the native backend (the reference im2col + Eigen kernel stays the oracle; oneDNN is the
// other backend). Weights are repacked once at start-up to [oc block][tap][ic][16 * V] so one
// (tap, input channel) step is V aligned vector loads; P output pixels of one row share those
// loads and each broadcasts its input value: a P x V register tile of accumulators, FMA-bound
// (P * V FMAs per V loads + P broadcasts). Taps that fall outside the image read a row of
// zeros instead of branching, which is the network's zero padding. The epilogue (bias,
// LeakyReLU, BatchNorm scale/shift, residual add) is fused into the stores, in the reference
// kernel's order. Nothing is allocated after construction.

#include <algorithm>
#include <cstring>
#include <stdexcept>
#include <vector>

#include "kernels/kernels.hpp"

#if defined(__x86_64__) && defined(__GNUC__) && !defined(__clang__)
#include <immintrin.h>
#pragma GCC push_options
#pragma GCC target("avx512f,fma")
#define LDN_CONV_HAVE_AVX512 1
#elif defined(__x86_64__) && defined(__AVX512F__) && defined(__FMA__)
#include <immintrin.h>
#define LDN_CONV_HAVE_AVX512 1
#else
#define LDN_CONV_HAVE_AVX512 0
#endif

#if LDN_CONV_HAVE_AVX512
#include "kernels/avx512/register_tiles.hpp"
#endif

namespace ldn::core::nn::detail {

#if LDN_CONV_HAVE_AVX512
namespace {

class ConvAvx512 final : public ConvKernel {
 public:
  ConvAvx512(const ConvSpec& spec, int h, int w, ThreadPool& pool)
      : spec_(spec), h_(h), w_(w), pool_(pool), shape_(tile_shape(spec.out_c)) {
    if (spec.in_c <= 0 || spec.out_c <= 0 || spec.kh <= 0 || spec.kw <= 0 || spec.dilation <= 0)
      throw std::invalid_argument("conv: empty layer");
    block_c_ = shape_.vectors * kLanes;
    blocks_ = (spec.out_c + block_c_ - 1) / block_c_;
    taps_ = spec.kh * spec.kw;
    const int padded = blocks_ * block_c_;
    packed_.assign(static_cast<std::size_t>(padded) * taps_ * spec.in_c, 0.0f);
    for (int oc = 0; oc < spec.out_c; ++oc) {
      const int b = oc / block_c_, lane = oc % block_c_;
      for (int i = 0; i < spec.in_c; ++i)
        for (int ky = 0; ky < spec.kh; ++ky)
          for (int kx = 0; kx < spec.kw; ++kx) {
            const int tap = ky * spec.kw + kx;
            packed_[((static_cast<std::size_t>(b) * taps_ + tap) * spec.in_c + i) * block_c_ + lane] =
                spec.weight[((static_cast<std::size_t>(oc) * spec.in_c + i) * spec.kh + ky) * spec.kw + kx];
          }
    }
    auto pad_to = [padded](std::span<const float> v, float fill) {
      std::vector<float> out(padded, fill);
      std::copy(v.begin(), v.end(), out.begin());
      return out;
    };
    bias_ = pad_to(spec.bias, 0.0f);
    scale_ = spec.bn_scale.empty() ? std::vector<float>(padded, 1.0f) : pad_to(spec.bn_scale, 1.0f);
    shift_ = spec.bn_shift.empty() ? std::vector<float>(padded, 0.0f) : pad_to(spec.bn_shift, 0.0f);
    zeros_.assign(static_cast<std::size_t>(spec.in_c), 0.0f);
  }

  std::size_t scratch_bytes() const override { return 0; }

  void bind(const TensorView& src, const TensorView& dst, std::byte*) override {
    if (src.c != spec_.in_c || dst.c != spec_.out_c || src.h != h_ || src.w != w_ || dst.h != h_ ||
        dst.w != w_)
      throw std::invalid_argument("conv: tensor views do not match the layer");
    src_ = src;
    dst_ = dst;
  }

  void run() noexcept override { run_tiles(pool_, *this, h_, w_, blocks_, shape_); }

  const char* implementation() const noexcept override { return "avx512:direct"; }
  Isa isa() const noexcept override { return Isa::kAvx512; }

  // One P x V register tile at (y, x0..x0+n), output-channel block `block`; called by
  // run_tiles() (register_tiles.hpp).
  template <int V, int P>
  void tile(int y, int x0, int n, int block) const noexcept {
    __m512 acc[P][V];
#pragma GCC unroll 16
    for (int p = 0; p < P; ++p)
#pragma GCC unroll 4
      for (int v = 0; v < V; ++v) acc[p][v] = _mm512_setzero_ps();
    const int in_c = spec_.in_c;
    const float* in[P];
    for (int ky = 0; ky < spec_.kh; ++ky) {
      const int iy = y - spec_.pad + ky * spec_.dilation;
      if (iy < 0 || iy >= h_) continue;  // the whole tap row is zero padding
      for (int kx = 0; kx < spec_.kw; ++kx) {
        const int first = x0 - spec_.pad + kx * spec_.dilation;
        for (int p = 0; p < P; ++p) {
          const int ix = first + p;
          in[p] = (p < n && ix >= 0 && ix < w_) ? src_.at(iy, ix) : zeros_.data();
        }
        const float* wt = packed_.data() +
                          (static_cast<std::size_t>(block) * taps_ + ky * spec_.kw + kx) * in_c * (V * kLanes);
        for (int i = 0; i < in_c; ++i, wt += V * kLanes) {
          __m512 wv[V];
#pragma GCC unroll 4
          for (int v = 0; v < V; ++v) wv[v] = _mm512_loadu_ps(wt + v * kLanes);
#pragma GCC unroll 16
          for (int p = 0; p < P; ++p) {
            const __m512 b = _mm512_set1_ps(in[p][i]);
#pragma GCC unroll 4
            for (int v = 0; v < V; ++v) acc[p][v] = _mm512_fmadd_ps(b, wv[v], acc[p][v]);
          }
        }
      }
    }
    store<V, P>(acc, y, x0, n, block);
  }

 private:
  template <int V, int P>
  void store(const __m512 (&acc)[P][V], int y, int x0, int n, int block) const noexcept {
    const __m512 slope = _mm512_set1_ps(kLeakySlope);
    const int c0 = block * V * kLanes;
    for (int v = 0; v < V; ++v) {
      const int c = c0 + v * kLanes;
      const int live = std::min(kLanes, spec_.out_c - c);
      if (live <= 0) break;
      const __mmask16 mask = static_cast<__mmask16>(live == kLanes ? 0xFFFFu : (1u << live) - 1u);
      const __m512 bias = _mm512_loadu_ps(bias_.data() + c);
      const __m512 scale = _mm512_loadu_ps(scale_.data() + c);
      const __m512 shift = _mm512_loadu_ps(shift_.data() + c);
      for (int p = 0; p < n; ++p) {
        __m512 r = _mm512_add_ps(acc[p][v], bias);
        if (spec_.leaky) r = _mm512_max_ps(r, _mm512_mul_ps(r, slope));  // slope < 1
        r = _mm512_fmadd_ps(r, scale, shift);
        float* d = dst_.at(y, x0 + p) + c;
        if (spec_.accumulate) r = _mm512_add_ps(_mm512_maskz_loadu_ps(mask, d), r);
        _mm512_mask_storeu_ps(d, mask, r);
      }
    }
  }

  ConvSpec spec_;
  int h_, w_;
  ThreadPool& pool_;
  TileShape shape_;
  int block_c_ = 0, blocks_ = 0, taps_ = 0;
  std::vector<float> packed_, bias_, scale_, shift_, zeros_;
  TensorView src_, dst_;
};

}  // namespace

std::unique_ptr<ConvKernel> make_avx512_conv(const ConvSpec& spec, int h, int w, ThreadPool& pool) {
  return std::make_unique<ConvAvx512>(spec, h, w, pool);
}

#pragma GCC pop_options

#else  // no AVX-512 build support

std::unique_ptr<ConvKernel> make_avx512_conv(const ConvSpec& spec, int h, int w, ThreadPool& pool) {
  return make_ref_conv(spec, h, w, pool);
}

#endif

}  // namespace ldn::core::nn::detail
