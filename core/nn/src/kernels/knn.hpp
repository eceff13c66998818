#pragma once
// Shared pieces of the kNN block: the stable partial selection and a first-quadrant atan2.

#include <cmath>
#include <cstdint>

#include "kernels/fast_math.hpp"
#include "kernels/kernels.hpp"

namespace ldn::core::nn::detail {

inline constexpr int kKnn = 9;
inline constexpr int kKnnOutputs = 32;

struct KnnSelection {
  float key[kKnn];
  int index[kKnn];
};

/// Keeps the 9 smallest (key, window index) pairs seen so far, sorted ascending. Candidates
/// arrive in window-index order and an equal key is inserted after the existing ones, so ties
/// resolve to the lower window index (a stable sort, as the reference specifies).
class TopNine {
 public:
  void offer(float key, int index) noexcept {
    if (count_ == kKnn && !(key < sel_.key[kKnn - 1])) return;
    int pos = count_ < kKnn ? count_++ : kKnn - 1;
    while (pos > 0 && key < sel_.key[pos - 1]) {
      sel_.key[pos] = sel_.key[pos - 1];
      sel_.index[pos] = sel_.index[pos - 1];
      --pos;
    }
    sel_.key[pos] = key;
    sel_.index[pos] = index;
  }
  [[nodiscard]] const KnnSelection& selection() const noexcept { return sel_; }

 private:
  KnnSelection sel_{};
  int count_ = 0;
};

/// Stable selection of the 9 smallest of n keys by rank counting: rank(i) = number of keys
/// smaller than key i, or equal with a lower index. Ranks are a permutation, so the 9
/// smallest land at out[rank]. Branch-free (the inner loop vectorises), which beats insertion
/// with its unpredictable branches on real range images.
/// `key` holds N real keys followed by +inf padding up to a multiple of 16 (never selected,
/// never ranked below a real key) so the inner loop runs on whole vectors. Keys must be
/// finite (the engine maps non-finite inputs to empty pixels).
template <int N>
inline void select_nine(const float* key, KnnSelection& out) noexcept {
  constexpr int kPadded = (N + 15) / 16 * 16;
  for (int i = 0; i < N; ++i) {
    const float ki = key[i];
    int rank = 0;
    for (int j = 0; j < kPadded; ++j) rank += (key[j] < ki) | ((key[j] == ki) & (j < i));
    if (rank < kKnn) {
      out.index[rank] = i;
      out.key[rank] = ki;
    }
  }
}

/// 5 x 5 window of `cur` around (y, x); key |range - centre range|, the centre forced first.
inline void select_spatial(const TensorView& cur, int y, int x, KnnSelection& out) noexcept {
  const float rc = cur.at(y, x)[0];
  float key[32];
  for (int j = 25; j < 32; ++j) key[j] = INFINITY;
  for (int dy = 0; dy < 5; ++dy) {
    const int qy = y + dy - 2;
    for (int dx = 0; dx < 5; ++dx) {
      const int qx = x + dx - 2;
      const bool inside = qy >= 0 && qy < cur.h && qx >= 0 && qx < cur.w;
      const float r = inside ? cur.at(qy, qx)[0] : 0.0f;
      key[dy * 5 + dx] = std::fabs(r - rc);
    }
  }
  key[12] = -1.0f;
  select_nine<25>(key, out);
}

/// 7 x 7 window of `prev` around (y, x); key |prev[key_channel] - current centre range|.
inline void select_temporal(const TensorView& cur, const TensorView& prev, int key_channel, int y,
                            int x, KnnSelection& out) noexcept {
  const float rc = cur.at(y, x)[0];
  float key[64];
  for (int j = 49; j < 64; ++j) key[j] = INFINITY;
  for (int dy = 0; dy < 7; ++dy) {
    const int qy = y + dy - 3;
    for (int dx = 0; dx < 7; ++dx) {
      const int qx = x + dx - 3;
      const bool inside = qy >= 0 && qy < prev.h && qx >= 0 && qx < prev.w;
      const float r = inside ? prev.at(qy, qx)[key_channel] : 0.0f;
      key[dy * 7 + dx] = std::fabs(r - rc);
    }
  }
  select_nine<49>(key, out);
}

/// Writes the selected window indices ([9][h][w] planes) for rows in range; for tests.
/// Scalar reference (the oracle the vectorised kernel is checked against).
void knn_indices_rows(const TensorView& cur, const TensorView& prev, int temporal_key_channel,
                      std::uint8_t* spatial_index, std::uint8_t* temporal_index, int row_begin,
                      int row_end) noexcept;

// knn_block_rows() (kernels.hpp) dispatches at run time to one of these. Both take the
// same arguments and may run concurrently on disjoint row ranges (they only read `cur`,
// `prev` and the weights, and write the rows they are given); neither allocates.

/// Scalar reference kernel, one pixel at a time (knn_ref.cpp).
void knn_block_rows_ref(const KnnWeights& w, const TensorView& cur, const TensorView& prev,
                        const TensorView& spatial, const TensorView& temporal, int row_begin,
                        int row_end) noexcept;

/// AVX-512 kernel, 16 adjacent pixels of a row per register (avx512/knn_avx512.cpp). Same
/// selected indices as the reference; outputs equal up to float rounding of the
/// contraction order (<= ~1 ulp). Call only when avx512_available(); in a build without
/// AVX-512 support it forwards to the reference.
void knn_block_rows_avx512(const KnnWeights& w, const TensorView& cur, const TensorView& prev,
                           const TensorView& spatial, const TensorView& temporal, int row_begin,
                           int row_end) noexcept;

/// AVX2 + FMA kernel, 8 pixels per register (avx2/knn_avx2.cpp, the generic knn_vector.hpp),
/// the AVX-512 kernel's layout; the same guarantees. Call only when avx2_available().
void knn_block_rows_avx2(const KnnWeights& w, const TensorView& cur, const TensorView& prev,
                         const TensorView& spatial, const TensorView& temporal, int row_begin,
                         int row_end) noexcept;
void knn_indices_rows_avx2(const TensorView& cur, const TensorView& prev, int temporal_key_channel,
                           std::uint8_t* spatial_index, std::uint8_t* temporal_index, int row_begin,
                           int row_end) noexcept;

/// AArch64 Advanced SIMD kernel, 4 pixels per register (neon/knn_neon.cpp, the generic
/// knn_vector.hpp); the same guarantees. Call only when neon_available(); elsewhere it
/// forwards to the reference.
void knn_block_rows_neon(const KnnWeights& w, const TensorView& cur, const TensorView& prev,
                         const TensorView& spatial, const TensorView& temporal, int row_begin,
                         int row_end) noexcept;
void knn_indices_rows_neon(const TensorView& cur, const TensorView& prev, int temporal_key_channel,
                           std::uint8_t* spatial_index, std::uint8_t* temporal_index, int row_begin,
                           int row_end) noexcept;

/// knn_block_rows_quantized() per kernel: the bytes of the ISA's float kernel followed by
/// quantize_rows(). The vector kernels quantize in registers and leave the float scratch
/// `spatial` / `temporal` alone; the reference (and a build without the ISA) writes it and
/// quantizes it. Same preconditions as the float kernels.
void knn_block_rows_quantized_ref(const KnnWeights& w, const TensorView& cur,
                                  const TensorView& prev, const TensorView& spatial,
                                  const TensorView& temporal, const KnnQuantizedOutputs& out,
                                  int row_begin, int row_end) noexcept;
void knn_block_rows_quantized_avx512(const KnnWeights& w, const TensorView& cur,
                                     const TensorView& prev, const TensorView& spatial,
                                     const TensorView& temporal, const KnnQuantizedOutputs& out,
                                     int row_begin, int row_end) noexcept;
void knn_block_rows_quantized_avx2(const KnnWeights& w, const TensorView& cur,
                                   const TensorView& prev, const TensorView& spatial,
                                   const TensorView& temporal, const KnnQuantizedOutputs& out,
                                   int row_begin, int row_end) noexcept;
void knn_block_rows_quantized_neon(const KnnWeights& w, const TensorView& cur,
                                   const TensorView& prev, const TensorView& spatial,
                                   const TensorView& temporal, const KnnQuantizedOutputs& out,
                                   int row_begin, int row_end) noexcept;

/// Indices selected by the AVX-512 kernel, same layout as knn_indices_rows(); for tests.
void knn_indices_rows_avx512(const TensorView& cur, const TensorView& prev,
                             int temporal_key_channel, std::uint8_t* spatial_index,
                             std::uint8_t* temporal_index, int row_begin, int row_end) noexcept;

}  // namespace ldn::core::nn::detail
