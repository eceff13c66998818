#pragma once
// The KNNBlock written once over a vector type and instantiated per ISA (avx2/knn_avx2.cpp,
// neon/knn_neon.cpp), inside each file's target region: kLanes adjacent pixels of a row share
// one register. The layout of the AVX-512 kernel (avx512/knn_avx512.cpp): planar window rows,
// the neighbours gathered through offset tables, per-pixel products over the output channels;
// scalar lane loads stand in for its permutes and gathers. The select-9 is an insertion
// ladder with strict "<" on 32-bit lanes (AVX-512 sorts 64-bit (key, index) lanes with
// networks, but neither AVX2 nor NEON has a 64-bit min or max). Summation order and the atan2
// polynomial follow the scalar kernel (knn_ref.cpp), which stays the oracle.
//
// `Simd` provides, besides what direct_conv.hpp uses (kLanes, F, zero, load, broadcast, add,
// sub, mul, fmadd, min, max): the int32 vector I with zero_i, broadcast_i, store_i; a mask
// type M from less(a, b) and greater(a, b); select(I, I, M) and blend(F, F, M) (the second
// where the mask is set); keep(M, F) (F where set, else +0); div, fmsub (a * b - c), sqrt,
// abs, store; and deinterleave4(p, out): kLanes pixels of 4 interleaved channels as 4 planar
// vectors.

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <cstring>

#include "kernels/knn.hpp"
#include "kernels/knn_output.hpp"

namespace ldn::core::nn::detail {
namespace {  // instantiated in each ISA's translation unit, with that unit's target

template <class Simd>
struct KnnVector {
  using F = typename Simd::F;
  using I = typename Simd::I;
  static constexpr int kLanes = Simd::kLanes;
  static constexpr int kTile = 128;          // output columns per tile (a multiple of kLanes)
  static constexpr int kStride = kTile + 8;  // row stride of the planar tile rows (>= kTile + 6)
  static constexpr int kOutputVectors = kKnnOutputs / kLanes;
  using OutputStore = KnnOutputStore<Simd>;
  static_assert(kTile % kLanes == 0 && kKnnOutputs % kLanes == 0);

  /// Planar copies of the window rows of one tile: [channel][window row][column], column 0 =
  /// image column x0 - radius. Zero outside the image (the network's zero padding).
  struct Tile {
    alignas(64) float cur[4][5][kStride];
    alignas(64) float prev[4][7][kStride];
  };

  template <int R>
  static void load_planar(const TensorView& src, int y, int x0,
                          float (&buf)[4][2 * R + 1][kStride]) noexcept {
    constexpr int kCols = kTile + 2 * R;  // columns any group of the tile can touch
    const int first = x0 - R;             // image column of buffer column 0
    const int c_lo = std::max(0, -first);
    const int c_hi = std::max(c_lo, std::min(kCols, src.w - first));
    for (int r = 0; r < 2 * R + 1; ++r) {
      const int qy = y + r - R;
      if (qy < 0 || qy >= src.h) {
        for (int ch = 0; ch < 4; ++ch) std::memset(buf[ch][r], 0, sizeof(float) * kCols);
        continue;
      }
      for (int ch = 0; ch < 4; ++ch) {
        std::memset(buf[ch][r], 0, sizeof(float) * c_lo);
        std::memset(buf[ch][r] + c_hi, 0, sizeof(float) * (kCols - c_hi));
      }
      const float* p = src.at(qy, first + c_lo);
      const std::ptrdiff_t ld = src.ld;
      int c = c_lo;
      if (ld == 4) {
        for (; c + kLanes <= c_hi; c += kLanes, p += 4 * kLanes) {
          F planar[4];
          Simd::deinterleave4(p, planar);
          for (int ch = 0; ch < 4; ++ch) Simd::store(buf[ch][r] + c, planar[ch]);
        }
      }
      for (; c < c_hi; ++c, p += ld) {
        for (int ch = 0; ch < 4; ++ch) buf[ch][r][c] = p[ch];
      }
    }
  }

  /// Stable select-9 over N window keys, one pixel per lane. A sorted insertion per
  /// candidate: m[s] = candidate < best[s] (strict, so the candidate lands after equal keys of
  /// lower window index); the masks are monotonic in s, every slot at or after the insertion
  /// point shifts down by one and the last drops out. For the keys that is
  /// best[s] = max(best[s-1], min(c, best[s])), no mask needed. Slots start at +inf (keys are
  /// finite, so the first candidates always enter); slots below kFirst are preset by the
  /// caller with keys no candidate undercuts (the forced spatial centre), and window index
  /// `skip` is not offered.
  template <int N, int kFirst, int kSkip, typename KeyFn>
  static void select_nine(KeyFn key, F (&best)[kKnn], I (&index)[kKnn]) noexcept {
#pragma GCC unroll 9
    for (int s = kFirst; s < kKnn; ++s) {
      best[s] = Simd::broadcast(INFINITY);
      index[s] = Simd::zero_i();
    }
    for (int j = 0; j < N; ++j) {
      if (j == kSkip) continue;
      const F c = key(j);
      const I ci = Simd::broadcast_i(j);
      auto m_hi = Simd::less(c, best[kKnn - 1]);
#pragma GCC unroll 9
      for (int s = kKnn - 1; s > kFirst; --s) {
        const auto m_lo = Simd::less(c, best[s - 1]);
        index[s] = Simd::select(Simd::select(index[s], ci, m_hi), index[s - 1], m_lo);
        best[s] = Simd::max(best[s - 1], Simd::min(c, best[s]));
        m_hi = m_lo;
      }
      best[kFirst] = Simd::min(c, best[kFirst]);
      index[kFirst] = Simd::select(index[kFirst], ci, m_hi);
    }
  }

  /// atan2_nonneg (knn.hpp) on every lane, operation for operation.
  static F atan2_nonneg(F y, F x) noexcept {
    const F hi = Simd::max(x, y);  // x > y ? x : y
    const F lo = Simd::min(y, x);  // y < x ? y : x  (== x > y ? y : x)
    const auto big = Simd::greater(lo, Simd::mul(Simd::broadcast(0.414213562373095f), hi));
    const F num = Simd::blend(lo, Simd::sub(lo, hi), big);
    const F den = Simd::blend(hi, Simd::add(lo, hi), big);
    const F z = Simd::keep(Simd::greater(hi, Simd::zero()), Simd::div(num, den));
    const F z2 = Simd::mul(z, z);
    F p = Simd::fmsub(Simd::broadcast(8.05374449538e-2f), z2, Simd::broadcast(1.38776856032e-1f));
    p = Simd::fmadd(p, z2, Simd::broadcast(1.99777106478e-1f));
    p = Simd::fmsub(p, z2, Simd::broadcast(3.33329491539e-1f));
    F r = Simd::fmadd(Simd::mul(p, z2), z, z);
    r = Simd::blend(r, Simd::add(r, Simd::broadcast(0.785398163397448f)), big);
    return Simd::blend(r, Simd::sub(Simd::broadcast(1.570796326794897f), r), Simd::greater(y, x));
  }

  /// dst(y, x + l)[o] = ReLU(sum_j v[j][l] * w[j][o]) for l < n, j summed in order (as the
  /// scalar kernel), 2 pixels at a time: 2 * kOutputVectors accumulators and one weight row.
  template <int J>
  static void matvec_store(const float (&v)[J][kLanes], const float (&w)[J][kKnnOutputs],
                           const OutputStore& dst, int y, int x, int n) noexcept {
    constexpr int Q = kOutputVectors;
    const F zero = Simd::zero();
    int l = 0;
    for (; l + 2 <= n; l += 2) {
      F a[2 * Q];
#pragma GCC unroll 16
      for (int i = 0; i < 2 * Q; ++i) a[i] = zero;
      for (int j = 0; j < J; ++j) {
        F wv[Q];
#pragma GCC unroll 8
        for (int q = 0; q < Q; ++q) wv[q] = Simd::load(w[j] + kLanes * q);
#pragma GCC unroll 2
        for (int i = 0; i < 2; ++i) {
          const F b = Simd::broadcast(v[j][l + i]);
#pragma GCC unroll 8
          for (int q = 0; q < Q; ++q) a[Q * i + q] = Simd::fmadd(b, wv[q], a[Q * i + q]);
        }
      }
#pragma GCC unroll 2
      for (int i = 0; i < 2; ++i) {
        F out[Q];
#pragma GCC unroll 8
        for (int q = 0; q < Q; ++q) out[q] = Simd::max(a[Q * i + q], zero);  // acc > 0 ? acc : 0
        dst.pixel(y, x + l + i, out);
      }
    }
    for (; l < n; ++l) {
      F a[Q];
#pragma GCC unroll 8
      for (int q = 0; q < Q; ++q) a[q] = zero;
      for (int j = 0; j < J; ++j) {
        const F b = Simd::broadcast(v[j][l]);
#pragma GCC unroll 8
        for (int q = 0; q < Q; ++q) a[q] = Simd::fmadd(b, Simd::load(w[j] + kLanes * q), a[q]);
      }
#pragma GCC unroll 8
      for (int q = 0; q < Q; ++q) a[q] = Simd::max(a[q], zero);
      dst.pixel(y, x + l, a);
    }
  }

  static void store_indices(const I (&index)[kKnn], std::uint8_t* planes, std::size_t plane,
                            std::size_t p, int n) noexcept {
    alignas(64) std::int32_t lanes[kLanes];
    for (int k = 0; k < kKnn; ++k) {
      Simd::store_i(lanes, index[k]);
      for (int l = 0; l < n; ++l) planes[k * plane + p + l] = static_cast<std::uint8_t>(lanes[l]);
    }
  }

  /// The neighbour value of each lane: plane[offset[index[l]] + column + l]. Scalar loads
  /// rather than a gather instruction, which is microcoded and no faster on many cores.
  static F gather_lanes(const float* plane, const std::int32_t* offset, I index,
                        int column) noexcept {
    alignas(64) std::int32_t lane_index[kLanes];
    Simd::store_i(lane_index, index);
    alignas(64) float value[kLanes];
#pragma GCC unroll 16
    for (int l = 0; l < kLanes; ++l) value[l] = plane[offset[lane_index[l]] + column + l];
    return Simd::load(value);
  }

  /// Rows [row_begin, row_end): the block's outputs where `spatial` / `temporal` are given,
  /// the selected indices where the index planes are.
  static void rows(const KnnWeights& w, const TensorView& cur, const TensorView& prev,
                   const OutputStore* spatial, const OutputStore* temporal,
                   int temporal_key_channel, std::uint8_t* spatial_index,
                   std::uint8_t* temporal_index, int row_begin, int row_end) noexcept {
    const int width = cur.w;
    const std::size_t plane = static_cast<std::size_t>(cur.h) * width;
    // Window index -> offset into the planar tile rows (before adding the group's column).
    alignas(64) std::int32_t soff[25];
    alignas(64) std::int32_t toff[49];
    for (int j = 0; j < 25; ++j) soff[j] = (j / 5) * kStride + j % 5;
    for (int j = 0; j < 49; ++j) toff[j] = (j / 7) * kStride + j % 7;

    Tile tile;
    alignas(64) float v[36][kLanes];
    alignas(64) float u[27][kLanes];
    F best[kKnn];
    I index[kKnn];
    const float* key_plane = tile.prev[temporal_key_channel][0];

    for (int y = row_begin; y < row_end; ++y) {
      for (int xt = 0; xt < width; xt += kTile) {
        load_planar<2>(cur, y, xt, tile.cur);
        load_planar<3>(prev, y, xt, tile.prev);
        const int n_tile = std::min(kTile, width - xt);
        for (int g = 0; g < n_tile; g += kLanes) {
          const int n = std::min(kLanes, n_tile - g);
          const std::size_t p = static_cast<std::size_t>(y) * width + xt + g;
          const F rc = Simd::load(&tile.cur[0][2][g + 2]);

          // Spatial: 5 x 5 window of cur, centre forced first (key -1).
          const float* range_rows = tile.cur[0][0] + g;
          best[0] = Simd::broadcast(-1.0f);  // the centre is always first
          index[0] = Simd::broadcast_i(12);
          select_nine<25, 1, 12>(
              [&](int j) noexcept {
                return Simd::abs(Simd::sub(Simd::load(range_rows + (j / 5) * kStride + j % 5), rc));
              },
              best, index);
          if (spatial_index != nullptr) store_indices(index, spatial_index, plane, p, n);
          if (spatial != nullptr) {
            for (int k = 0; k < kKnn; ++k)
              for (int ch = 0; ch < 4; ++ch)
                Simd::store(v[ch * kKnn + k], gather_lanes(tile.cur[ch][0], soff, index[k], g));
            matvec_store<36>(v, w.spatial, *spatial, y, xt + g, n);
          }

          // Temporal: 7 x 7 window of prev, keyed by the chosen channel against rc.
          const float* key_rows = key_plane + g;
          select_nine<49, 0, -1>(
              [&](int j) noexcept {
                return Simd::abs(Simd::sub(Simd::load(key_rows + (j / 7) * kStride + j % 7), rc));
              },
              best, index);
          if (temporal_index != nullptr) store_indices(index, temporal_index, plane, p, n);
          if (temporal != nullptr) {
            const F cx = Simd::load(&tile.cur[1][2][g + 2]);
            const F cy = Simd::load(&tile.cur[2][2][g + 2]);
            const F cz = Simd::load(&tile.cur[3][2][g + 2]);
            for (int k = 0; k < kKnn; ++k) {
              const F dx = Simd::sub(gather_lanes(tile.prev[1][0], toff, index[k], g), cx);
              const F dy = Simd::sub(gather_lanes(tile.prev[2][0], toff, index[k], g), cy);
              const F dz = Simd::sub(gather_lanes(tile.prev[3][0], toff, index[k], g), cz);
              // Contracted as GCC contracts the scalar code for x86-64: xy fused, dz^2 rounded
              // first (it is also theta's argument).
              const F xy = Simd::fmadd(dx, dx, Simd::mul(dy, dy));
              const F dz2 = Simd::mul(dz, dz);
              const F rho = Simd::sqrt(Simd::add(xy, dz2));
              const F theta = atan2_nonneg(Simd::sqrt(xy), dz2);
              Simd::store(u[k], rho);
              Simd::store(u[kKnn + k], theta);
              Simd::store(u[2 * kKnn + k],
                          atan2_nonneg(Simd::mul(theta, theta), Simd::mul(rho, rho)));
            }
            matvec_store<27>(u, w.temporal, *temporal, y, xt + g, n);
          }
        }
      }
    }
  }

  static void block_rows(const KnnWeights& w, const TensorView& cur, const TensorView& prev,
                         const TensorView& spatial, const TensorView& temporal, int row_begin,
                         int row_end) noexcept {
    const OutputStore s(spatial), t(temporal);
    rows(w, cur, prev, &s, &t, w.temporal_key_channel, nullptr, nullptr, row_begin, row_end);
  }

  static void block_rows_quantized(const KnnWeights& w, const TensorView& cur,
                                   const TensorView& prev, const KnnQuantizedOutputs& out,
                                   int row_begin, int row_end) noexcept {
    const OutputStore s(out.spatial, out.spatial_quant), t(out.temporal, out.temporal_quant);
    rows(w, cur, prev, &s, &t, w.temporal_key_channel, nullptr, nullptr, row_begin, row_end);
  }

  static void indices_rows(const TensorView& cur, const TensorView& prev, int temporal_key_channel,
                           std::uint8_t* spatial_index, std::uint8_t* temporal_index, int row_begin,
                           int row_end) noexcept {
    static const KnnWeights kUnused{};
    rows(kUnused, cur, prev, nullptr, nullptr, temporal_key_channel, spatial_index, temporal_index,
         row_begin, row_end);
  }
};

}  // namespace
}  // namespace ldn::core::nn::detail
