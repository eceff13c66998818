// KNNBlock on AVX2 + FMA (knn_vector.hpp over Avx2Vectors): 8 adjacent pixels of a row share
// one register.

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <cstring>

#include "kernels/knn.hpp"

#if defined(__x86_64__) && defined(__GNUC__) && !defined(__clang__)
#include <immintrin.h>
// Compiled for AVX2 whatever -march says; only reached after the runtime CPU check. Project
// headers with inline code are included above so that code keeps the baseline target.
#pragma GCC push_options
#pragma GCC target("avx2,fma")
#define LDN_KNN_HAVE_AVX2 1
#elif defined(__x86_64__) && defined(__AVX2__) && defined(__FMA__)
#include <immintrin.h>
#define LDN_KNN_HAVE_AVX2 1
#else
#define LDN_KNN_HAVE_AVX2 0
#endif

#if LDN_KNN_HAVE_AVX2
#include "kernels/avx2/simd_avx2.hpp"
#include "kernels/knn_vector.hpp"
#endif

namespace ldn::core::nn::detail {

#if LDN_KNN_HAVE_AVX2

void knn_block_rows_avx2(const KnnWeights& w, const TensorView& cur, const TensorView& prev,
                         const TensorView& spatial, const TensorView& temporal, int row_begin,
                         int row_end) noexcept {
  KnnVector<Avx2Vectors>::block_rows(w, cur, prev, spatial, temporal, row_begin, row_end);
}

void knn_block_rows_quantized_avx2(const KnnWeights& w, const TensorView& cur,
                                   const TensorView& prev, const TensorView&, const TensorView&,
                                   const KnnQuantizedOutputs& out, int row_begin,
                                   int row_end) noexcept {
  KnnVector<Avx2Vectors>::block_rows_quantized(w, cur, prev, out, row_begin, row_end);
}

void knn_indices_rows_avx2(const TensorView& cur, const TensorView& prev, int temporal_key_channel,
                           std::uint8_t* spatial_index, std::uint8_t* temporal_index, int row_begin,
                           int row_end) noexcept {
  KnnVector<Avx2Vectors>::indices_rows(cur, prev, temporal_key_channel, spatial_index,
                                       temporal_index, row_begin, row_end);
}

#pragma GCC pop_options

#else  // no AVX2 build support: the scalar kernel is always used.

void knn_block_rows_avx2(const KnnWeights& w, const TensorView& cur, const TensorView& prev,
                         const TensorView& spatial, const TensorView& temporal, int row_begin,
                         int row_end) noexcept {
  knn_block_rows_ref(w, cur, prev, spatial, temporal, row_begin, row_end);
}

void knn_block_rows_quantized_avx2(const KnnWeights& w, const TensorView& cur,
                                   const TensorView& prev, const TensorView& spatial,
                                   const TensorView& temporal, const KnnQuantizedOutputs& out,
                                   int row_begin, int row_end) noexcept {
  knn_block_rows_quantized_ref(w, cur, prev, spatial, temporal, out, row_begin, row_end);
}

void knn_indices_rows_avx2(const TensorView& cur, const TensorView& prev, int temporal_key_channel,
                           std::uint8_t* spatial_index, std::uint8_t* temporal_index, int row_begin,
                           int row_end) noexcept {
  knn_indices_rows(cur, prev, temporal_key_channel, spatial_index, temporal_index, row_begin,
                   row_end);
}

#endif

}  // namespace ldn::core::nn::detail
