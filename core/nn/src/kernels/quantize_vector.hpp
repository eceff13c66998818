#pragma once
// quantize_value() (kernels.hpp) a vector of lanes at a time, generic over the ISA's vectors
// (simd_avx2.hpp, simd_neon.hpp, ...): the same operations in the same order, so every byte
// equals the reference's. Include it inside the ISA's target region, after its vectors.

#include <algorithm>
#include <cstdint>

#include "kernels/kernels.hpp"

namespace ldn::core::nn::detail {
namespace {

template <class Simd>
class VectorQuantizer {
 public:
  using F = typename Simd::F;
  using I = typename Simd::I;

  VectorQuantizer(float inv_scale, int zero_point) noexcept
      : inv_(Simd::broadcast(inv_scale)),
        zero_(Simd::broadcast(static_cast<float>(zero_point))),
        hi_(Simd::broadcast(255.0f)),
        bound_(Simd::broadcast(512.0f)),
        minus_bound_(Simd::broadcast(-512.0f)),
        round_(Simd::broadcast(12582912.0f)) {}  // 1.5 * 2^23, as quantize_value()

  /// int32 lanes in 0..255: clamp v / scale to +-512, round half to even, add the zero point,
  /// clamp to 0..255.
  [[gnu::always_inline]] I operator()(F v) const noexcept {
    const F x = Simd::min(bound_, Simd::max(minus_bound_, Simd::mul(v, inv_)));
    const F q = Simd::add(Simd::sub(Simd::add(x, round_), round_), zero_);
    return Simd::to_int(Simd::min(hi_, Simd::max(Simd::zero(), q)));
  }

 private:
  F inv_, zero_, hi_, bound_, minus_bound_, round_;
};

/// quantize_rows() on vectors: each pixel's channels, the last vector masked to what is left.
template <class Simd>
void quantize_rows_vector(const TensorView& src, const QTensorView& dst, ActivationQuant q,
                          int row_begin, int row_end) noexcept {
  const VectorQuantizer<Simd> quantize(1.0f / q.scale, q.zero_point);
  const int w = src.w, c = src.c;
  for (int y = row_begin; y < row_end; ++y)
    for (int x = 0; x < w; ++x) {
      const float* s = src.at(y, x);
      std::uint8_t* d = dst.at(y, x);
      for (int ch = 0; ch < c; ch += Simd::kLanes) {
        const int live = std::min(Simd::kLanes, c - ch);
        Simd::store_first_u8(d + ch, quantize(Simd::load_first(s + ch, live)), live);
      }
    }
}

}  // namespace
}  // namespace ldn::core::nn::detail
