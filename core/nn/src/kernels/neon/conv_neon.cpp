// Direct convolution on AArch64 Advanced SIMD, NHWC: the float kernel of the native backend on
// ARM64, the counterpart of avx512/conv_avx512.cpp. Weights are repacked once at start-up to
// [oc block][tap][ic][4 * V] so one input channel's weights for the block are V aligned
// vector loads. Per group of 4 input channels each of the P output pixels of the tile loads its
// 4 input values as one vector, and FMLA by element (vfmaq_laneq_f32) multiplies a weight
// vector by one lane of it: a P x V register tile of accumulators, with one input load per
// pixel per 4 channels instead of 4 broadcasts. Input channels beyond the last group of 4 take
// a broadcast each. Taps outside the image read a row of zeros (the network's zero padding)
// instead of branching per pixel. The epilogue (bias, LeakyReLU, BatchNorm, residual add) is
// fused into the stores in the reference kernel's order. Advanced SIMD is part of the AArch64
// baseline, so this file needs no target attribute; nothing is allocated after construction.

#include <algorithm>
#include <cstring>
#include <stdexcept>
#include <vector>

#include "kernels/kernels.hpp"

#if defined(__aarch64__) && defined(__ARM_NEON)
#include <arm_neon.h>
#define LDN_CONV_HAVE_NEON 1
#include "kernels/neon/neon_tiles.hpp"
#else
#define LDN_CONV_HAVE_NEON 0
#endif

namespace ldn::core::nn::detail {

#if LDN_CONV_HAVE_NEON
namespace {

class ConvNeon final : public ConvKernel {
 public:
  ConvNeon(const ConvSpec& spec, int h, int w, ThreadPool& pool)
      : spec_(spec), h_(h), w_(w), pool_(pool), shape_(NeonTiles::shape(spec.out_c)) {
    if (spec.in_c <= 0 || spec.out_c <= 0 || spec.kh <= 0 || spec.kw <= 0 || spec.dilation <= 0)
      throw std::invalid_argument("conv: empty layer");
    block_c_ = shape_.vectors * kNeonLanes;
    blocks_ = (spec.out_c + block_c_ - 1) / block_c_;
    taps_ = spec.kh * spec.kw;
    const int padded = blocks_ * block_c_;
    packed_ = pack_direct_conv_weights(spec, block_c_, blocks_);
    bias_ = padded_channels(spec.bias, padded, 0.0f);
    scale_ = padded_channels(spec.bn_scale, padded, 1.0f);
    shift_ = padded_channels(spec.bn_shift, padded, 0.0f);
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

  void run() noexcept override { NeonTiles::run(pool_, *this, h_, w_, blocks_, shape_); }

  const char* implementation() const noexcept override { return "neon:direct"; }
  Isa isa() const noexcept override { return Isa::kNeon; }

  // One P x V register tile at (y, x0..x0+n), output-channel block `block`; called by
  // NeonTiles::run() (register_tiles.hpp).
  template <int V, int P>
  void tile(int y, int x0, int n, int block) const noexcept {
    float32x4_t acc[P][V];
#pragma GCC unroll 16
    for (int p = 0; p < P; ++p)
#pragma GCC unroll 4
      for (int v = 0; v < V; ++v) acc[p][v] = vdupq_n_f32(0.0f);
    const int in_c = spec_.in_c, groups = in_c / 4;
    constexpr int kStep = V * kNeonLanes;  // floats of one input channel's packed weights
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
        const float* wt =
            packed_.data() +
            (static_cast<std::size_t>(block) * taps_ + ky * spec_.kw + kx) * in_c * kStep;
        for (int g = 0; g < groups; ++g, wt += 4 * kStep) {
          float32x4_t a[P];
#pragma GCC unroll 16
          for (int p = 0; p < P; ++p) a[p] = vld1q_f32(in[p] + 4 * g);
          fma_lane<V, P, 0>(acc, a, wt);
          fma_lane<V, P, 1>(acc, a, wt + kStep);
          fma_lane<V, P, 2>(acc, a, wt + 2 * kStep);
          fma_lane<V, P, 3>(acc, a, wt + 3 * kStep);
        }
        for (int i = 4 * groups; i < in_c; ++i, wt += kStep) {
#pragma GCC unroll 4
          for (int v = 0; v < V; ++v) {
            const float32x4_t wv = vld1q_f32(wt + v * kNeonLanes);
#pragma GCC unroll 16
            for (int p = 0; p < P; ++p) acc[p][v] = vfmaq_n_f32(acc[p][v], wv, in[p][i]);
          }
        }
      }
    }
    store<V, P>(acc, y, x0, n, block);
  }

 private:
  // acc[p][v] += weights of one input channel (vector v) * lane `Lane` of pixel p's inputs.
  // Inlined before the accumulators are split into registers: called out of line, or inlined
  // late, it leaves them in memory, loaded and stored around every input step.
  template <int V, int P, int Lane>
  [[gnu::always_inline]] static void fma_lane(float32x4_t (&acc)[P][V], const float32x4_t (&a)[P],
                                              const float* wt) noexcept {
#pragma GCC unroll 4
    for (int v = 0; v < V; ++v) {
      const float32x4_t wv = vld1q_f32(wt + v * kNeonLanes);
#pragma GCC unroll 16
      for (int p = 0; p < P; ++p) acc[p][v] = vfmaq_laneq_f32(acc[p][v], wv, a[p], Lane);
    }
  }

  template <int V, int P>
  [[gnu::always_inline]] void store(const float32x4_t (&acc)[P][V], int y, int x0, int n,
                                    int block) const noexcept {
    const float32x4_t slope = vdupq_n_f32(kLeakySlope);
    const int c0 = block * V * kNeonLanes;
#pragma GCC unroll 4
    for (int v = 0; v < V; ++v) {
      const int c = c0 + v * kNeonLanes;
      const int live = std::min(kNeonLanes, spec_.out_c - c);
      if (live <= 0) break;
      const float32x4_t bias = vld1q_f32(bias_.data() + c);
      const float32x4_t scale = vld1q_f32(scale_.data() + c);
      const float32x4_t shift = vld1q_f32(shift_.data() + c);
      // Constant bounds, so the unrolled loops index the accumulators with constants and
      // they stay in registers through the whole tile (a variable index would keep them in
      // memory).
#pragma GCC unroll 16
      for (int p = 0; p < P; ++p) {
        if (p >= n) break;
        float32x4_t r = vaddq_f32(acc[p][v], bias);
        if (spec_.leaky) r = vmaxq_f32(r, vmulq_f32(r, slope));  // slope < 1
        r = vfmaq_f32(shift, r, scale);
        float* d = dst_.at(y, x0 + p) + c;
        if (live == kNeonLanes) {
          if (spec_.accumulate) r = vaddq_f32(vld1q_f32(d), r);
          vst1q_f32(d, r);
        } else {  // the last, partial vector of a layer whose width is not a multiple of 4
          float lanes[kNeonLanes];
          vst1q_f32(lanes, r);
          for (int k = 0; k < live; ++k) d[k] = spec_.accumulate ? d[k] + lanes[k] : lanes[k];
        }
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

std::unique_ptr<ConvKernel> make_neon_conv(const ConvSpec& spec, int h, int w, ThreadPool& pool) {
  return std::make_unique<ConvNeon>(spec, h, w, pool);
}

#else  // not an AArch64 build

std::unique_ptr<ConvKernel> make_neon_conv(const ConvSpec& spec, int h, int w, ThreadPool& pool) {
  return make_ref_conv(spec, h, w, pool);
}

#endif

}  // namespace ldn::core::nn::detail
