#pragma once
// int8 direct convolution, the int8 counterpart of direct_conv.hpp, written once over a vector
// type and a dot-product step and instantiated per ISA (avx512/qconv_vnni.cpp,
// avx2/qconv_avx2.cpp, neon/qconv_neon_dot.cpp) inside each file's target region.
// Weights are repacked to [oc block][tap][ic / 4][V vectors], each vector holding the weights
// of 4 input channels for Lanes output channels in the layout the ISA's dot product wants.
// One (tap, group of 4 input channels) step is V weight loads shared by P output pixels, each
// broadcasting its 4 input bytes: a P x V tile of int32 accumulators.
// Zero points: taps outside the image read a row holding the input zero points, so every tap
// contributes weight * q and the constant sum of weight * zero_point (per output channel,
// computed once) is subtracted before the epilogue. The epilogue follows the reference kernel
// op for op (qconv_ref.cpp, quantize_value), so the bytes are the same; the translation units
// are compiled with -ffp-contract=off so no multiply-add is fused that the reference keeps
// apart.
//
// `Simd`: the float and int32 vectors of direct_conv.hpp plus zero_i, load_i, broadcast_i,
// sub_i, to_float, to_int, load_first_u8, store_first_u8.
// `Dot`: kName, kIsa, the weight element type W, kWeightsPerVector, packed_index(lane, k) (k: channel in
// the group of 4), the packed-vector type WVec with load_weights(), operand(four input bytes)
// and dot(acc, operand, weights): acc + sum over k of weight[k] * (byte[k] - kInputOffset),
// exactly (a dot product of signed bytes only sees q - 128: kInputOffset 128, folded into the
// compensation). A Dot that multiplies by one lane of a vector (NEON SDOT by element) also
// provides kLaneGroupChannels and dot_by_lane: each pixel then loads that many input channels
// at once and serves several groups of 4 from its lanes.

#include <algorithm>
#include <cstring>
#include <stdexcept>
#include <vector>

#include "kernels/kernels.hpp"
#include "kernels/quantize_vector.hpp"
#include "kernels/register_tiles.hpp"

namespace ldn::core::nn::detail {
namespace {  // instantiated in each ISA's translation unit, with that unit's target

template <class Simd, class Dot, class Tiles>
class DirectQConv final : public QConvKernel {
  using F = typename Simd::F;
  using I = typename Simd::I;
  using W = typename Dot::W;
  static constexpr int kLanes = Simd::kLanes;
  static constexpr int kVector = Dot::kWeightsPerVector;  // weights per packed vector
  static_assert(Tiles::kLanes == kLanes && kVector == 4 * kLanes);

 public:
  DirectQConv(const QConvSpec& spec, int h, int w, ThreadPool& pool)
      : spec_(spec), h_(h), w_(w), pool_(pool), shape_(Tiles::shape(spec.out_c)) {
    if (spec.in_c <= 0 || spec.in_c % 4 != 0 || spec.out_c <= 0 || spec.kh <= 0 || spec.kw <= 0 ||
        spec.dilation <= 0 ||
        spec.weight.size() !=
            static_cast<std::size_t>(spec.out_c) * spec.in_c * spec.kh * spec.kw ||
        static_cast<int>(spec.input_zero_point.size()) != spec.in_c)
      throw std::invalid_argument(
          "qconv: inconsistent layer (input channels must be a multiple of 4)");
    block_c_ = shape_.vectors * kLanes;
    blocks_ = (spec.out_c + block_c_ - 1) / block_c_;
    taps_ = spec.kh * spec.kw;
    groups_ = spec.in_c / 4;
    const int padded = blocks_ * block_c_;
    packed_.assign(static_cast<std::size_t>(padded) * taps_ * spec.in_c, 0);
    std::vector<std::int32_t> compensation(padded, 0);
    for (int oc = 0; oc < spec.out_c; ++oc) {
      const int b = oc / block_c_, v = (oc % block_c_) / kLanes, lane = oc % kLanes;
      for (int i = 0; i < spec.in_c; ++i)
        for (int t = 0; t < taps_; ++t) {
          const std::int8_t wq =
              spec.weight[(static_cast<std::size_t>(oc) * spec.in_c + i) * taps_ + t];
          const std::size_t group = (static_cast<std::size_t>(b) * taps_ + t) * groups_ + i / 4;
          const std::size_t vector = group * shape_.vectors + v;
          packed_[vector * kVector + Dot::packed_index(lane, i % 4)] = wq;
          compensation[oc] +=
              static_cast<std::int32_t>(wq) * (spec.input_zero_point[i] - Dot::kInputOffset);
        }
    }
    compensation_ = std::move(compensation);
    weight_scale_ = padded_channels(spec.weight_scale, padded, 1.0f);
    bias_ = padded_channels(spec.bias, padded, 0.0f);
    bn_scale_ = padded_channels(spec.bn_scale, padded, 1.0f);
    bn_shift_ = padded_channels(spec.bn_shift, padded, 0.0f);
    zero_points_ = spec.input_zero_point;
  }

  std::size_t scratch_bytes() const override { return 0; }

  using QConvKernel::bind;
  void bind(std::span<const QTensorView> sources, const QTensorView& dst, std::byte*) override {
    check_sources(sources, spec_.in_c, h_, w_, 4);  // a group of 4 channels never straddles two
    if (dst.c != spec_.out_c || dst.h != h_ || dst.w != w_)
      throw std::invalid_argument("qconv: destination view does not match the layer");
    sources_ = static_cast<int>(sources.size());
    int first = 0;
    for (int s = 0; s < sources_; ++s) {
      src_[s] = sources[s];
      first_channel_[s] = first;
      first += sources[s].c;
    }
    dst_ = dst;
  }

  void run() noexcept override { Tiles::run(pool_, *this, h_, w_, blocks_, shape_); }

  const char* implementation() const noexcept override { return Dot::kName; }
  Isa isa() const noexcept override { return Dot::kIsa; }

  // One P x V register tile at (y, x0..x0+n), output-channel block `block`; called by
  // Tiles::run() (register_tiles.hpp).
  template <int V, int P>
  void tile(int y, int x0, int n, int block) const noexcept {
    I acc[P][V];
#pragma GCC unroll 16
    for (int p = 0; p < P; ++p)
#pragma GCC unroll 4
      for (int v = 0; v < V; ++v) acc[p][v] = Simd::zero_i();
    std::ptrdiff_t pixel[P];  // index of each tile pixel's input pixel for this tap, -1: padding
    const std::uint8_t* in[P];
    for (int ky = 0; ky < spec_.kh; ++ky) {
      const int iy = y - spec_.pad + ky * spec_.dilation;
      const bool row_inside = iy >= 0 && iy < h_;
      for (int kx = 0; kx < spec_.kw; ++kx) {
        const int first = x0 - spec_.pad + kx * spec_.dilation;
        for (int p = 0; p < P; ++p) {
          const int ix = first + p;
          pixel[p] = (row_inside && p < n && ix >= 0 && ix < w_)
                         ? static_cast<std::ptrdiff_t>(iy) * w_ + ix
                         : -1;
        }
        const W* wt =
            packed_.data() + (static_cast<std::size_t>(block) * taps_ + ky * spec_.kw + kx) *
                                 groups_ * (V * kVector);
        for (int s = 0; s < sources_; ++s) {
          const QTensorView& src = src_[s];
          const std::uint8_t* padding = zero_points_.data() + first_channel_[s];
          for (int p = 0; p < P; ++p)
            in[p] = pixel[p] >= 0 ? src.data + pixel[p] * src.ld : padding;
          const int groups = src.c / 4;
          int g = 0;
          if constexpr (requires { Dot::kLaneGroupChannels; }) {
            constexpr int kGroups = Dot::kLaneGroupChannels / 4;
            for (; g + kGroups <= groups; g += kGroups, wt += kGroups * V * kVector)
              Dot::template dot_by_lane<V, P>(acc, in, 4 * g, wt, V * kVector);
          }
          for (; g < groups; ++g, wt += V * kVector) {
            typename Dot::WVec wv[V];
#pragma GCC unroll 4
            for (int v = 0; v < V; ++v) wv[v] = Dot::load_weights(wt + v * kVector);
#pragma GCC unroll 16
            for (int p = 0; p < P; ++p) {
              std::int32_t four;
              std::memcpy(&four, in[p] + 4 * g, sizeof four);
              const auto a = Dot::operand(four);
#pragma GCC unroll 4
              for (int v = 0; v < V; ++v) acc[p][v] = Dot::dot(acc[p][v], a, wv[v]);
            }
          }
        }
      }
    }
    store<V, P>(acc, y, x0, n, block);
  }

 private:
  // The reference's epilogue (qconv_ref.cpp), one vector of output channels at a time.
  // Inlined, with constant loop bounds, so that the accumulators stay in registers (see
  // direct_conv.hpp).
  template <int V, int P>
  [[gnu::always_inline]] void store(const I (&acc)[P][V], int y, int x0, int n,
                                    int block) const noexcept {
    const F slope = Simd::broadcast(kLeakySlope);
    const VectorQuantizer<Simd> quantize(1.0f / spec_.output.scale, spec_.output.zero_point);
    const F residual_scale = Simd::broadcast(spec_.residual.scale);
    const I residual_zero = Simd::broadcast_i(spec_.residual.zero_point);
    const bool bn = !spec_.bn_scale.empty();
    const int c0 = block * V * kLanes;
#pragma GCC unroll 4
    for (int v = 0; v < V; ++v) {
      const int c = c0 + v * kLanes;
      const int live = std::min(kLanes, spec_.out_c - c);
      if (live <= 0) break;
      const I comp = Simd::load_i(compensation_.data() + c);
      const F ws = Simd::load(weight_scale_.data() + c);
      const F bias = Simd::load(bias_.data() + c);
      const F scale = Simd::load(bn_scale_.data() + c);
      const F shift = Simd::load(bn_shift_.data() + c);
#pragma GCC unroll 16
      for (int p = 0; p < P; ++p) {
        if (p >= n) break;
        F r = Simd::fmadd(Simd::to_float(Simd::sub_i(acc[p][v], comp)), ws, bias);
        if (spec_.leaky) r = Simd::max(r, Simd::mul(r, slope));
        if (bn) r = Simd::fmadd(r, scale, shift);
        std::uint8_t* d = dst_.at(y, x0 + p) + c;
        if (spec_.accumulate) {
          const F residual =
              Simd::to_float(Simd::sub_i(Simd::load_first_u8(d, live), residual_zero));
          r = Simd::add(r, Simd::mul(residual, residual_scale));
        }
        Simd::store_first_u8(d, quantize(r), live);
      }
    }
  }

  QConvSpec spec_;
  int h_, w_;
  ThreadPool& pool_;
  TileShape shape_;
  int block_c_ = 0, blocks_ = 0, taps_ = 0, groups_ = 0;
  std::vector<W> packed_;
  std::vector<std::int32_t> compensation_;
  std::vector<float> weight_scale_, bias_, bn_scale_, bn_shift_;
  std::vector<std::uint8_t> zero_points_;
  QTensorView src_[kMaxSources], dst_;
  int first_channel_[kMaxSources] = {};
  int sources_ = 0;
};

}  // namespace
}  // namespace ldn::core::nn::detail
