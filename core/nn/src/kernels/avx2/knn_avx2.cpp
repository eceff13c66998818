// KNNBlock on AVX2 + FMA: 8 adjacent pixels of a row share one register. The same algorithm
// as the AVX-512 kernel (avx512/knn_avx512.cpp: planar window rows, the stable select-9
// insertion ladder with strict "<", gathers of the neighbours, per-pixel products over the
// output channels), with what AVX2 lacks done another way: vector compares and blends for
// mask registers, scalar lane loads through the offset tables for permutes and gathers. Summation order and
// the atan2 polynomial follow the scalar kernel (knn_ref.cpp), which stays the oracle.

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <cstring>

#include "kernels/knn.hpp"

#if defined(__x86_64__) && defined(__GNUC__) && !defined(__clang__)
#include <immintrin.h>
// Compiled for AVX2 whatever -march says; only reached after the runtime CPU check. Project
// headers are included above so their inline functions keep the baseline target.
#pragma GCC push_options
#pragma GCC target("avx2,fma")
#define LDN_KNN_HAVE_AVX2 1
#elif defined(__x86_64__) && defined(__AVX2__) && defined(__FMA__)
#include <immintrin.h>
#define LDN_KNN_HAVE_AVX2 1
#else
#define LDN_KNN_HAVE_AVX2 0
#endif

namespace ldn::core::nn::detail {

#if LDN_KNN_HAVE_AVX2
namespace {

constexpr int kLanes = 8;
constexpr int kTile = 128;          // output columns per tile (a multiple of kLanes)
constexpr int kStride = kTile + 8;  // row stride of the planar tile rows (>= kTile + 2 * 3)

/// Planar copies of the window rows of one tile: [channel][window row][column], column 0 =
/// image column x0 - radius. Zero outside the image (the network's zero padding).
struct Tile {
  alignas(32) float cur[4][5][kStride];
  alignas(32) float prev[4][7][kStride];
};

template <int R>
void load_planar(const TensorView& src, int y, int x0,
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
      // 8 pixels x 4 channels -> 4 planar vectors: a 4 x 4 transpose in each 128-bit half
      // after pairing pixels (i, i + 4) in the halves.
      for (; c + kLanes <= c_hi; c += kLanes, p += 4 * kLanes) {
        const __m256 a = _mm256_loadu_ps(p), b = _mm256_loadu_ps(p + 8);
        const __m256 e = _mm256_loadu_ps(p + 16), f = _mm256_loadu_ps(p + 24);
        // Halves: pixels (0, 4), (1, 5), (2, 6), (3, 7).
        const __m256 p04 = _mm256_permute2f128_ps(a, e, 0x20),
                     p15 = _mm256_permute2f128_ps(a, e, 0x31);
        const __m256 p26 = _mm256_permute2f128_ps(b, f, 0x20),
                     p37 = _mm256_permute2f128_ps(b, f, 0x31);
        const __m256 lo01 = _mm256_unpacklo_ps(p04, p15), hi01 = _mm256_unpackhi_ps(p04, p15);
        const __m256 lo23 = _mm256_unpacklo_ps(p26, p37), hi23 = _mm256_unpackhi_ps(p26, p37);
        _mm256_storeu_ps(buf[0][r] + c, _mm256_castpd_ps(_mm256_unpacklo_pd(
                                            _mm256_castps_pd(lo01), _mm256_castps_pd(lo23))));
        _mm256_storeu_ps(buf[1][r] + c, _mm256_castpd_ps(_mm256_unpackhi_pd(
                                            _mm256_castps_pd(lo01), _mm256_castps_pd(lo23))));
        _mm256_storeu_ps(buf[2][r] + c, _mm256_castpd_ps(_mm256_unpacklo_pd(
                                            _mm256_castps_pd(hi01), _mm256_castps_pd(hi23))));
        _mm256_storeu_ps(buf[3][r] + c, _mm256_castpd_ps(_mm256_unpackhi_pd(
                                            _mm256_castps_pd(hi01), _mm256_castps_pd(hi23))));
      }
    }
    for (; c < c_hi; ++c, p += ld) {
      for (int ch = 0; ch < 4; ++ch) buf[ch][r][c] = p[ch];
    }
  }
}

__m256 abs_ps(__m256 v) noexcept { return _mm256_andnot_ps(_mm256_set1_ps(-0.0f), v); }
__m256 less(__m256 a, __m256 b) noexcept { return _mm256_cmp_ps(a, b, _CMP_LT_OQ); }
__m256i select(__m256i if_false, __m256i if_true, __m256 mask) noexcept {
  return _mm256_castps_si256(
      _mm256_blendv_ps(_mm256_castsi256_ps(if_false), _mm256_castsi256_ps(if_true), mask));
}

/// Stable select-9 over N window keys, 8 pixels per lane; the ladder of the AVX-512 kernel
/// (see there), with compare vectors for masks.
template <int N, int kFirst, int kSkip, typename KeyFn>
inline void select_nine_x8(KeyFn key, __m256 (&best)[kKnn], __m256i (&index)[kKnn]) noexcept {
#pragma GCC unroll 9
  for (int s = kFirst; s < kKnn; ++s) {
    best[s] = _mm256_set1_ps(INFINITY);
    index[s] = _mm256_setzero_si256();
  }
  for (int j = 0; j < N; ++j) {
    if (j == kSkip) continue;
    const __m256 c = key(j);
    const __m256i ci = _mm256_set1_epi32(j);
    __m256 m_hi = less(c, best[kKnn - 1]);
#pragma GCC unroll 9
    for (int s = kKnn - 1; s > kFirst; --s) {
      const __m256 m_lo = less(c, best[s - 1]);
      index[s] = select(select(index[s], ci, m_hi), index[s - 1], m_lo);
      best[s] = _mm256_max_ps(best[s - 1], _mm256_min_ps(c, best[s]));
      m_hi = m_lo;
    }
    best[kFirst] = _mm256_min_ps(c, best[kFirst]);
    index[kFirst] = select(index[kFirst], ci, m_hi);
  }
}

/// atan2_nonneg (knn.hpp) on 8 lanes, operation for operation.
inline __m256 atan2_nonneg_x8(__m256 y, __m256 x) noexcept {
  const __m256 hi = _mm256_max_ps(x, y);  // x > y ? x : y
  const __m256 lo = _mm256_min_ps(y, x);  // y < x ? y : x  (== x > y ? y : x)
  const __m256 zero = _mm256_setzero_ps(), one = _mm256_set1_ps(1.0f);
  const __m256 t = _mm256_and_ps(_mm256_cmp_ps(hi, zero, _CMP_GT_OQ), _mm256_div_ps(lo, hi));
  const __m256 big = _mm256_cmp_ps(t, _mm256_set1_ps(0.414213562373095f), _CMP_GT_OQ);
  const __m256 z =
      _mm256_blendv_ps(t, _mm256_div_ps(_mm256_sub_ps(t, one), _mm256_add_ps(t, one)), big);
  const __m256 z2 = _mm256_mul_ps(z, z);
  __m256 p =
      _mm256_fmsub_ps(_mm256_set1_ps(8.05374449538e-2f), z2, _mm256_set1_ps(1.38776856032e-1f));
  p = _mm256_fmadd_ps(p, z2, _mm256_set1_ps(1.99777106478e-1f));
  p = _mm256_fmsub_ps(p, z2, _mm256_set1_ps(3.33329491539e-1f));
  __m256 r = _mm256_fmadd_ps(_mm256_mul_ps(p, z2), z, z);
  r = _mm256_blendv_ps(r, _mm256_add_ps(r, _mm256_set1_ps(0.785398163397448f)), big);
  return _mm256_blendv_ps(r, _mm256_sub_ps(_mm256_set1_ps(1.570796326794897f), r),
                          _mm256_cmp_ps(y, x, _CMP_GT_OQ));
}

/// dst(y, x + l)[o] = ReLU(sum_j v[j][l] * w[j][o]) for l < n, j summed in order (as the
/// scalar kernel), 2 pixels at a time: 8 accumulators and the 4 vectors of a weight row.
template <int J>
inline void matvec_store(const float (&v)[J][kLanes], const float (&w)[J][kKnnOutputs],
                         const TensorView& dst, int y, int x, int n) noexcept {
  const __m256 zero = _mm256_setzero_ps();
  int l = 0;
  for (; l + 2 <= n; l += 2) {
    __m256 a[8];
#pragma GCC unroll 8
    for (int i = 0; i < 8; ++i) a[i] = zero;
    for (int j = 0; j < J; ++j) {
      __m256 wv[4];
#pragma GCC unroll 4
      for (int q = 0; q < 4; ++q) wv[q] = _mm256_loadu_ps(w[j] + 8 * q);
#pragma GCC unroll 2
      for (int i = 0; i < 2; ++i) {
        const __m256 b = _mm256_set1_ps(v[j][l + i]);
#pragma GCC unroll 4
        for (int q = 0; q < 4; ++q) a[4 * i + q] = _mm256_fmadd_ps(b, wv[q], a[4 * i + q]);
      }
    }
#pragma GCC unroll 2
    for (int i = 0; i < 2; ++i) {
      float* d = dst.at(y, x + l + i);
#pragma GCC unroll 4
      for (int q = 0; q < 4; ++q)
        _mm256_storeu_ps(d + 8 * q, _mm256_max_ps(a[4 * i + q], zero));  // acc > 0 ? acc : 0
    }
  }
  for (; l < n; ++l) {
    __m256 a[4] = {zero, zero, zero, zero};
    for (int j = 0; j < J; ++j) {
      const __m256 b = _mm256_set1_ps(v[j][l]);
#pragma GCC unroll 4
      for (int q = 0; q < 4; ++q) a[q] = _mm256_fmadd_ps(b, _mm256_loadu_ps(w[j] + 8 * q), a[q]);
    }
    float* d = dst.at(y, x + l);
#pragma GCC unroll 4
    for (int q = 0; q < 4; ++q) _mm256_storeu_ps(d + 8 * q, _mm256_max_ps(a[q], zero));
  }
}

void store_indices(const __m256i (&index)[kKnn], std::uint8_t* planes, std::size_t plane,
                   std::size_t p, int n) noexcept {
  alignas(32) std::int32_t tmp[kLanes];
  for (int k = 0; k < kKnn; ++k) {
    _mm256_store_si256(reinterpret_cast<__m256i*>(tmp), index[k]);
    for (int l = 0; l < n; ++l) planes[k * plane + p + l] = static_cast<std::uint8_t>(tmp[l]);
  }
}

/// The neighbour value of each lane: plane[offset[index[l]] + column + l]. Eight scalar loads
/// rather than vgatherdps, which is microcoded and no faster on many x86 cores.
inline __m256 gather_lanes(const float* plane, const std::int32_t* offset, __m256i index,
                           int column) noexcept {
  alignas(32) std::int32_t lane_index[kLanes];
  _mm256_store_si256(reinterpret_cast<__m256i*>(lane_index), index);
  alignas(32) float value[kLanes];
#pragma GCC unroll 8
  for (int l = 0; l < kLanes; ++l) value[l] = plane[offset[lane_index[l]] + column + l];
  return _mm256_load_ps(value);
}

void knn_rows_x8(const KnnWeights& w, const TensorView& cur, const TensorView& prev,
                 const TensorView* spatial, const TensorView* temporal, int temporal_key_channel,
                 std::uint8_t* spatial_index, std::uint8_t* temporal_index, int row_begin,
                 int row_end) noexcept {
  const int width = cur.w;
  const std::size_t plane = static_cast<std::size_t>(cur.h) * width;
  // Window index -> offset into the planar tile rows (before adding the group's column).
  alignas(32) std::int32_t soff[25];
  alignas(32) std::int32_t toff[49];
  for (int j = 0; j < 25; ++j) soff[j] = (j / 5) * kStride + j % 5;
  for (int j = 0; j < 49; ++j) toff[j] = (j / 7) * kStride + j % 7;

  Tile tile;
  alignas(32) float v[36][kLanes];
  alignas(32) float u[27][kLanes];
  __m256 best[kKnn];
  __m256i index[kKnn];
  const float* key_plane = tile.prev[temporal_key_channel][0];

  for (int y = row_begin; y < row_end; ++y) {
    for (int xt = 0; xt < width; xt += kTile) {
      load_planar<2>(cur, y, xt, tile.cur);
      load_planar<3>(prev, y, xt, tile.prev);
      const int n_tile = std::min(kTile, width - xt);
      for (int g = 0; g < n_tile; g += kLanes) {
        const int n = std::min(kLanes, n_tile - g);
        const std::size_t p = static_cast<std::size_t>(y) * width + xt + g;
        const __m256 rc = _mm256_loadu_ps(&tile.cur[0][2][g + 2]);

        // Spatial: 5 x 5 window of cur, centre forced first (key -1).
        const float* range_rows = tile.cur[0][0] + g;
        best[0] = _mm256_set1_ps(-1.0f);  // the centre is always first
        index[0] = _mm256_set1_epi32(12);
        select_nine_x8<25, 1, 12>(
            [&](int j) noexcept {
              return abs_ps(
                  _mm256_sub_ps(_mm256_loadu_ps(range_rows + (j / 5) * kStride + j % 5), rc));
            },
            best, index);
        if (spatial_index != nullptr) store_indices(index, spatial_index, plane, p, n);
        if (spatial != nullptr) {
          for (int k = 0; k < kKnn; ++k)
            for (int ch = 0; ch < 4; ++ch)
              _mm256_store_ps(v[ch * kKnn + k], gather_lanes(tile.cur[ch][0], soff, index[k], g));
          matvec_store<36>(v, w.spatial, *spatial, y, xt + g, n);
        }

        // Temporal: 7 x 7 window of prev, keyed by the chosen channel against rc.
        const float* key_rows = key_plane + g;
        select_nine_x8<49, 0, -1>(
            [&](int j) noexcept {
              return abs_ps(
                  _mm256_sub_ps(_mm256_loadu_ps(key_rows + (j / 7) * kStride + j % 7), rc));
            },
            best, index);
        if (temporal_index != nullptr) store_indices(index, temporal_index, plane, p, n);
        if (temporal != nullptr) {
          const __m256 cx = _mm256_loadu_ps(&tile.cur[1][2][g + 2]);
          const __m256 cy = _mm256_loadu_ps(&tile.cur[2][2][g + 2]);
          const __m256 cz = _mm256_loadu_ps(&tile.cur[3][2][g + 2]);
          for (int k = 0; k < kKnn; ++k) {
            const __m256 dx = _mm256_sub_ps(gather_lanes(tile.prev[1][0], toff, index[k], g), cx);
            const __m256 dy = _mm256_sub_ps(gather_lanes(tile.prev[2][0], toff, index[k], g), cy);
            const __m256 dz = _mm256_sub_ps(gather_lanes(tile.prev[3][0], toff, index[k], g), cz);
            // Contracted as GCC contracts the scalar code: xy fused, dz^2 rounded first
            // (it is also theta's argument).
            const __m256 xy = _mm256_fmadd_ps(dx, dx, _mm256_mul_ps(dy, dy));
            const __m256 dz2 = _mm256_mul_ps(dz, dz);
            const __m256 rho = _mm256_sqrt_ps(_mm256_add_ps(xy, dz2));
            const __m256 theta = atan2_nonneg_x8(_mm256_sqrt_ps(xy), dz2);
            _mm256_store_ps(u[k], rho);
            _mm256_store_ps(u[kKnn + k], theta);
            _mm256_store_ps(u[2 * kKnn + k],
                            atan2_nonneg_x8(_mm256_mul_ps(theta, theta), _mm256_mul_ps(rho, rho)));
          }
          matvec_store<27>(u, w.temporal, *temporal, y, xt + g, n);
        }
      }
    }
  }
}

}  // namespace

void knn_block_rows_avx2(const KnnWeights& w, const TensorView& cur, const TensorView& prev,
                         const TensorView& spatial, const TensorView& temporal, int row_begin,
                         int row_end) noexcept {
  knn_rows_x8(w, cur, prev, &spatial, &temporal, w.temporal_key_channel, nullptr, nullptr,
              row_begin, row_end);
}

void knn_indices_rows_avx2(const TensorView& cur, const TensorView& prev, int temporal_key_channel,
                           std::uint8_t* spatial_index, std::uint8_t* temporal_index, int row_begin,
                           int row_end) noexcept {
  static const KnnWeights kUnused{};
  knn_rows_x8(kUnused, cur, prev, nullptr, nullptr, temporal_key_channel, spatial_index,
              temporal_index, row_begin, row_end);
}

#pragma GCC pop_options

#else  // no AVX2 build support: the scalar kernel is always used.

void knn_block_rows_avx2(const KnnWeights& w, const TensorView& cur, const TensorView& prev,
                         const TensorView& spatial, const TensorView& temporal, int row_begin,
                         int row_end) noexcept {
  knn_block_rows_ref(w, cur, prev, spatial, temporal, row_begin, row_end);
}

void knn_indices_rows_avx2(const TensorView& cur, const TensorView& prev, int temporal_key_channel,
                           std::uint8_t* spatial_index, std::uint8_t* temporal_index, int row_begin,
                           int row_end) noexcept {
  knn_indices_rows(cur, prev, temporal_key_channel, spatial_index, temporal_index, row_begin,
                   row_end);
}

#endif

}  // namespace ldn::core::nn::detail
