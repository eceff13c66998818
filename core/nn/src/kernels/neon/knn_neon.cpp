// KNNBlock on AArch64 Advanced SIMD (knn_vector.hpp over NeonVectors): 4 adjacent pixels of a
// row share one register. Advanced SIMD is part of the AArch64 baseline: no target region.

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <cstring>

#include "kernels/knn.hpp"

#if defined(__aarch64__) && defined(__ARM_NEON)
#include <arm_neon.h>
#define LDN_KNN_HAVE_NEON 1
#include "kernels/knn_vector.hpp"
#include "kernels/neon/simd_neon.hpp"
#else
#define LDN_KNN_HAVE_NEON 0
#endif

namespace ldn::core::nn::detail {

#if LDN_KNN_HAVE_NEON

void knn_block_rows_neon(const KnnWeights& w, const TensorView& cur, const TensorView& prev,
                         const TensorView& spatial, const TensorView& temporal, int row_begin,
                         int row_end) noexcept {
  KnnVector<NeonVectors>::block_rows(w, cur, prev, spatial, temporal, row_begin, row_end);
}

void knn_block_rows_quantized_neon(const KnnWeights& w, const TensorView& cur,
                                   const TensorView& prev, const TensorView&, const TensorView&,
                                   const KnnQuantizedOutputs& out, int row_begin,
                                   int row_end) noexcept {
  KnnVector<NeonVectors>::block_rows_quantized(w, cur, prev, out, row_begin, row_end);
}

void knn_indices_rows_neon(const TensorView& cur, const TensorView& prev, int temporal_key_channel,
                           std::uint8_t* spatial_index, std::uint8_t* temporal_index, int row_begin,
                           int row_end) noexcept {
  KnnVector<NeonVectors>::indices_rows(cur, prev, temporal_key_channel, spatial_index,
                                       temporal_index, row_begin, row_end);
}

#else  // not an AArch64 build: the scalar kernel.

void knn_block_rows_neon(const KnnWeights& w, const TensorView& cur, const TensorView& prev,
                         const TensorView& spatial, const TensorView& temporal, int row_begin,
                         int row_end) noexcept {
  knn_block_rows_ref(w, cur, prev, spatial, temporal, row_begin, row_end);
}

void knn_block_rows_quantized_neon(const KnnWeights& w, const TensorView& cur,
                                   const TensorView& prev, const TensorView& spatial,
                                   const TensorView& temporal, const KnnQuantizedOutputs& out,
                                   int row_begin, int row_end) noexcept {
  knn_block_rows_quantized_ref(w, cur, prev, spatial, temporal, out, row_begin, row_end);
}

void knn_indices_rows_neon(const TensorView& cur, const TensorView& prev, int temporal_key_channel,
                           std::uint8_t* spatial_index, std::uint8_t* temporal_index, int row_begin,
                           int row_end) noexcept {
  knn_indices_rows(cur, prev, temporal_key_channel, spatial_index, temporal_index, row_begin,
                   row_end);
}

#endif

}  // namespace ldn::core::nn::detail
