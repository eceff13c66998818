#pragma once
// Where the kNN kernels put the 32 outputs of a pixel: float channels, or (an int8 engine) their
// bytes quantized as quantize_value() does, straight from the registers. Quantizing the float
// tensors afterwards read them back from memory, a third of the block's time on AVX-512.
// Generic over the ISA's vectors (simd_avx512.hpp, simd_avx2.hpp, simd_neon.hpp); include it
// inside the kernel's target region, after its vectors.

#include "kernels/knn.hpp"
#include "kernels/quantize_vector.hpp"

namespace ldn::core::nn::detail {
namespace {  // each kernel's translation unit (and target) gets its own copy

template <class Simd>
class KnnOutputStore {
 public:
  using F = typename Simd::F;
  static constexpr int kVectors = kKnnOutputs / Simd::kLanes;

  explicit KnnOutputStore(const TensorView& out) noexcept : out_(&out), quantize_(1.0f, 0) {}
  KnnOutputStore(const QTensorView& out, ActivationQuant q) noexcept
      : quantized_(&out), quantize_(1.0f / q.scale, q.zero_point) {}

  void pixel(int y, int x, const F (&a)[kVectors]) const noexcept {
    if (quantized_ == nullptr) {
      float* d = out_->at(y, x);
#pragma GCC unroll 8
      for (int q = 0; q < kVectors; ++q) Simd::store(d + Simd::kLanes * q, a[q]);
      return;
    }
    std::uint8_t* d = quantized_->at(y, x);
#pragma GCC unroll 8
    for (int q = 0; q < kVectors; ++q) {
      std::uint8_t* p = d + Simd::kLanes * q;
      if constexpr (requires { Simd::store_u8(p, quantize_(a[q])); })
        Simd::store_u8(p, quantize_(a[q]));  // a whole vector without byte masks
      else
        Simd::store_first_u8(p, quantize_(a[q]), Simd::kLanes);
    }
  }

 private:
  const TensorView* out_ = nullptr;
  const QTensorView* quantized_ = nullptr;
  VectorQuantizer<Simd> quantize_;
};

}  // namespace
}  // namespace ldn::core::nn::detail
