#pragma once
// Direct convolution, NHWC, no im2col and no library: the project's own float kernel, written
// once over a vector type and instantiated per ISA (avx512/conv_avx512.cpp,
// avx2/conv_avx2.cpp, neon/conv_neon.cpp), inside each file's target region. The reference im2col + Eigen kernel
// stays the oracle; oneDNN is the other backend.
// Weights are repacked once at start-up to [oc block][tap][ic][Lanes * V] so one (tap, input
// channel) step is V vector loads; P output pixels of one row share those loads and each
// broadcasts its input value: a P x V register tile of accumulators, FMA-bound (P * V FMAs
// per V loads + P broadcasts). Taps that fall outside the image read a row of zeros instead
// of branching, which is the network's zero padding. The epilogue (bias, LeakyReLU,
// BatchNorm scale/shift, residual add) is fused into the stores, in the reference kernel's
// order. Nothing is allocated after construction.
//
// `Simd` provides: kLanes, kIsa, kConvName, the vector type F and zero, load, broadcast, fmadd,
// add, mul, max, load_first(p, live) (lanes >= live read as 0, never touching their memory),
// store_first(p, v, live) (writes lanes < live only). An ISA that multiplies by one lane of a
// vector (NEON) also provides kLaneGroup and fma_by_lane: groups of kLaneGroup input channels
// then take one input load per pixel instead of a broadcast per channel, with the same FMAs
// in the same order. `Tiles` is a RegisterTiles.

#include <algorithm>
#include <stdexcept>
#include <vector>

#include "kernels/kernels.hpp"
#include "kernels/register_tiles.hpp"

namespace ldn::core::nn::detail {
namespace {  // instantiated in each ISA's translation unit, with that unit's target

template <class Simd, class Tiles>
class DirectConv final : public ConvKernel {
  using F = typename Simd::F;
  static constexpr int kLanes = Simd::kLanes;
  static_assert(Tiles::kLanes == kLanes);

 public:
  DirectConv(const ConvSpec& spec, int h, int w, ThreadPool& pool)
      : spec_(spec), h_(h), w_(w), pool_(pool), shape_(Tiles::shape(spec.out_c)) {
    if (spec.in_c <= 0 || spec.out_c <= 0 || spec.kh <= 0 || spec.kw <= 0 || spec.dilation <= 0)
      throw std::invalid_argument("conv: empty layer");
    block_c_ = shape_.vectors * kLanes;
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

  void run() noexcept override { Tiles::run(pool_, *this, h_, w_, blocks_, shape_); }

  const char* implementation() const noexcept override { return Simd::kConvName; }
  Isa isa() const noexcept override { return Simd::kIsa; }

  // One P x V register tile at (y, x0..x0+n), output-channel block `block`; called by
  // Tiles::run() (register_tiles.hpp).
  template <int V, int P>
  void tile(int y, int x0, int n, int block) const noexcept {
    F acc[P][V];
#pragma GCC unroll 16
    for (int p = 0; p < P; ++p)
#pragma GCC unroll 4
      for (int v = 0; v < V; ++v) acc[p][v] = Simd::zero();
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
        const float* wt =
            packed_.data() +
            (static_cast<std::size_t>(block) * taps_ + ky * spec_.kw + kx) * in_c * (V * kLanes);
        int i = 0;
        if constexpr (requires { Simd::kLaneGroup; }) {
          constexpr int kGroup = Simd::kLaneGroup;
          for (; i + kGroup <= in_c; i += kGroup, wt += kGroup * V * kLanes)
            Simd::template fma_by_lane<V, P>(acc, in, i, wt, V * kLanes);
        }
        for (; i < in_c; ++i, wt += V * kLanes) {
          F wv[V];
#pragma GCC unroll 4
          for (int v = 0; v < V; ++v) wv[v] = Simd::load(wt + v * kLanes);
#pragma GCC unroll 16
          for (int p = 0; p < P; ++p) {
            const F b = Simd::broadcast(in[p][i]);
#pragma GCC unroll 4
            for (int v = 0; v < V; ++v) acc[p][v] = Simd::fmadd(b, wv[v], acc[p][v]);
          }
        }
      }
    }
    store<V, P>(acc, y, x0, n, block);
  }

 private:
  // Inlined, with constant loop bounds, so that the unrolled loops index the accumulators with
  // constants and they stay in registers through the whole tile (a call, or a variable
  // index, keeps them in memory).
  template <int V, int P>
  [[gnu::always_inline]] void store(const F (&acc)[P][V], int y, int x0, int n,
                                    int block) const noexcept {
    const F slope = Simd::broadcast(kLeakySlope);
    const int c0 = block * V * kLanes;
#pragma GCC unroll 4
    for (int v = 0; v < V; ++v) {
      const int c = c0 + v * kLanes;
      const int live = std::min(kLanes, spec_.out_c - c);
      if (live <= 0) break;
      const F bias = Simd::load(bias_.data() + c);
      const F scale = Simd::load(scale_.data() + c);
      const F shift = Simd::load(shift_.data() + c);
#pragma GCC unroll 16
      for (int p = 0; p < P; ++p) {
        if (p >= n) break;
        F r = Simd::add(acc[p][v], bias);
        if (spec_.leaky) r = Simd::max(r, Simd::mul(r, slope));  // slope < 1
        r = Simd::fmadd(r, scale, shift);
        float* d = dst_.at(y, x0 + p) + c;
        if (spec_.accumulate) r = Simd::add(Simd::load_first(d, live), r);
        Simd::store_first(d, r, live);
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
}  // namespace ldn::core::nn::detail
