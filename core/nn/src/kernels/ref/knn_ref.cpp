// KNNBlock as one fused pass: per pixel, select the 9 nearest window entries by |delta range|
// (stable: ties go to the lower window index), gather, and apply the 32x36 / 32x27 matrices.
// No intermediate unfold/sort/gather tensors: everything stays in registers and L1.

#include <cmath>

#include "kernels/knn.hpp"

namespace ldn::core::nn::detail {
namespace {

constexpr int kSpatialRadius = 2;   // 5 x 5 window
constexpr int kTemporalRadius = 3;  // 7 x 7 window

inline void relu_store(const float* acc, float* dst) noexcept {
  for (int o = 0; o < kKnnOutputs; ++o) dst[o] = acc[o] > 0.0f ? acc[o] : 0.0f;
}

}  // namespace

void knn_block_rows_ref(const KnnWeights& w, const TensorView& cur, const TensorView& prev,
                        const TensorView& spatial, const TensorView& temporal, int row_begin,
                        int row_end) noexcept {
  const int width = cur.w;
  for (int y = row_begin; y < row_end; ++y) {
    for (int x = 0; x < width; ++x) {
      const float* c = cur.at(y, x);
      KnnSelection sel;
      // Spatial branch: gather (range, x, y, z) of the selected neighbours, channel-major.
      select_spatial(cur, y, x, sel);
      float v[36];
      for (int k = 0; k < kKnn; ++k) {
        const int j = sel.index[k];
        const int qy = y + j / 5 - kSpatialRadius, qx = x + j % 5 - kSpatialRadius;
        const bool inside = qy >= 0 && qy < cur.h && qx >= 0 && qx < width;
        const float* q = inside ? cur.at(qy, qx) : nullptr;
        for (int ch = 0; ch < 4; ++ch) v[ch * kKnn + k] = inside ? q[ch] : 0.0f;
      }
      float acc[kKnnOutputs] = {};
      for (int j = 0; j < 36; ++j) {
        const float vj = v[j];
        for (int o = 0; o < kKnnOutputs; ++o) acc[o] += vj * w.spatial[j][o];
      }
      relu_store(acc, spatial.at(y, x));

      // Temporal branch: offsets to the previous scan's selected points, in the reference's
      // "spherical" form (rho, theta, phi = atan2(theta^2, rho^2), see knn.hpp).
      select_temporal(cur, prev, w.temporal_key_channel, y, x, sel);
      float u[27];
      for (int k = 0; k < kKnn; ++k) {
        const int j = sel.index[k];
        const int qy = y + j / 7 - kTemporalRadius, qx = x + j % 7 - kTemporalRadius;
        const bool inside = qy >= 0 && qy < prev.h && qx >= 0 && qx < width;
        const float* q = inside ? prev.at(qy, qx) : nullptr;
        const float dx = (inside ? q[1] : 0.0f) - c[1];
        const float dy = (inside ? q[2] : 0.0f) - c[2];
        const float dz = (inside ? q[3] : 0.0f) - c[3];
        const float xy = dx * dx + dy * dy;
        const float rho = std::sqrt(xy + dz * dz);
        const float theta = atan2_nonneg(std::sqrt(xy), dz * dz);
        u[k] = rho;
        u[kKnn + k] = theta;
        u[2 * kKnn + k] = atan2_nonneg(theta * theta, rho * rho);
      }
      float tacc[kKnnOutputs] = {};
      for (int j = 0; j < 27; ++j) {
        const float uj = u[j];
        for (int o = 0; o < kKnnOutputs; ++o) tacc[o] += uj * w.temporal[j][o];
      }
      relu_store(tacc, temporal.at(y, x));
    }
  }
}

// The engine's entry point: the vectorised kernel where the CPU has it, else the reference.
void knn_block_rows(const KnnWeights& w, const TensorView& cur, const TensorView& prev,
                    const TensorView& spatial, const TensorView& temporal, int row_begin,
                    int row_end) noexcept {
  if (avx512_available())
    knn_block_rows_avx512(w, cur, prev, spatial, temporal, row_begin, row_end);
  else if (avx2_available())
    knn_block_rows_avx2(w, cur, prev, spatial, temporal, row_begin, row_end);
  else if (neon_available())
    knn_block_rows_neon(w, cur, prev, spatial, temporal, row_begin, row_end);
  else
    knn_block_rows_ref(w, cur, prev, spatial, temporal, row_begin, row_end);
}

void knn_block_rows_quantized(const KnnWeights& w, const TensorView& cur, const TensorView& prev,
                              const TensorView& spatial, const TensorView& temporal,
                              const KnnQuantizedOutputs& out, int row_begin, int row_end) noexcept {
  if (avx512_available())
    knn_block_rows_quantized_avx512(w, cur, prev, spatial, temporal, out, row_begin, row_end);
  else if (avx2_available())
    knn_block_rows_quantized_avx2(w, cur, prev, spatial, temporal, out, row_begin, row_end);
  else if (neon_available())
    knn_block_rows_quantized_neon(w, cur, prev, spatial, temporal, out, row_begin, row_end);
  else
    knn_block_rows_quantized_ref(w, cur, prev, spatial, temporal, out, row_begin, row_end);
}

void knn_block_rows_quantized_ref(const KnnWeights& w, const TensorView& cur,
                                  const TensorView& prev, const TensorView& spatial,
                                  const TensorView& temporal, const KnnQuantizedOutputs& out,
                                  int row_begin, int row_end) noexcept {
  knn_block_rows_ref(w, cur, prev, spatial, temporal, row_begin, row_end);
  quantize_rows(spatial, out.spatial, out.spatial_quant, row_begin, row_end);
  quantize_rows(temporal, out.temporal, out.temporal_quant, row_begin, row_end);
}

void knn_indices_rows(const TensorView& cur, const TensorView& prev, int temporal_key_channel,
                      std::uint8_t* spatial_index, std::uint8_t* temporal_index, int row_begin,
                      int row_end) noexcept {
  const std::size_t plane = static_cast<std::size_t>(cur.h) * cur.w;
  for (int y = row_begin; y < row_end; ++y) {
    for (int x = 0; x < cur.w; ++x) {
      const std::size_t p = static_cast<std::size_t>(y) * cur.w + x;
      KnnSelection sel;
      select_spatial(cur, y, x, sel);
      for (int k = 0; k < kKnn; ++k)
        spatial_index[k * plane + p] = static_cast<std::uint8_t>(sel.index[k]);
      select_temporal(cur, prev, temporal_key_channel, y, x, sel);
      for (int k = 0; k < kKnn; ++k)
        temporal_index[k * plane + p] = static_cast<std::uint8_t>(sel.index[k]);
    }
  }
}

}  // namespace ldn::core::nn::detail
