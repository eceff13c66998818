// KNNBlock vectorised across pixels: 16 adjacent pixels of a row share one AVX-512 register.
// Per group of 16 the window distances are 16-lane vectors, the stable select-9 is an
// insertion ladder of vector compares/min/max/blends (strict "<", so an equal key never passes
// an earlier one: ties keep the lower window index, exactly as the scalar rank counting), the
// neighbours are fetched with gathers from a small planar (SoA) copy of the window rows, and
// the 32 x 36 / 32 x 27 products run per pixel as 16-lane FMAs over the output channels so
// the result is written channels-last without a transpose. Summation order and the atan2
// polynomial follow the scalar kernel (knn_ref.cpp), which stays the oracle.

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <cstring>

#include "kernels/knn.hpp"

#if defined(__x86_64__) && defined(__GNUC__) && !defined(__clang__)
#include <immintrin.h>
// Compiled for AVX-512 whatever -march says; only reached after the runtime CPU check below.
// Project headers are included above this point so their inline functions keep the baseline
// target (they are also emitted by other translation units).
#pragma GCC push_options
#pragma GCC target("avx512f,fma")
#define LDN_KNN_HAVE_AVX512 1
#elif defined(__x86_64__) && defined(__AVX512F__) && defined(__FMA__)
#include <immintrin.h>
#define LDN_KNN_HAVE_AVX512 1
#else
#define LDN_KNN_HAVE_AVX512 0
#endif

namespace ldn::core::nn::detail {

#if LDN_KNN_HAVE_AVX512
namespace {

constexpr int kLanes = 16;
constexpr int kTile = 128;          // output columns per tile (a multiple of kLanes)
constexpr int kStride = kTile + 8;  // row stride of the planar tile rows (>= kTile + 2 * 3)

/// Planar copies of the window rows of one tile: [channel][window row][column], column 0 =
/// image column x0 - radius. Zero outside the image (the network's zero padding).
struct Tile {
  alignas(64) float cur[4][5][kStride];
  alignas(64) float prev[4][7][kStride];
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
      // 16 pixels x 4 channels -> 4 planar vectors (two rounds of 2-source permutes).
      const __m512i even =
          _mm512_setr_epi32(0, 2, 4, 6, 8, 10, 12, 14, 16, 18, 20, 22, 24, 26, 28, 30);
      const __m512i odd =
          _mm512_setr_epi32(1, 3, 5, 7, 9, 11, 13, 15, 17, 19, 21, 23, 25, 27, 29, 31);
      for (; c + kLanes <= c_hi; c += kLanes, p += 4 * kLanes) {
        const __m512 a = _mm512_loadu_ps(p), b = _mm512_loadu_ps(p + 16);
        const __m512 e = _mm512_loadu_ps(p + 32), f = _mm512_loadu_ps(p + 48);
        // Pairs (ch0, ch2) and (ch1, ch3) of 8 pixels each, then split by channel.
        const __m512 ab_e = _mm512_permutex2var_ps(a, even, b),
                     ab_o = _mm512_permutex2var_ps(a, odd, b);
        const __m512 ef_e = _mm512_permutex2var_ps(e, even, f),
                     ef_o = _mm512_permutex2var_ps(e, odd, f);
        _mm512_storeu_ps(buf[0][r] + c, _mm512_permutex2var_ps(ab_e, even, ef_e));
        _mm512_storeu_ps(buf[2][r] + c, _mm512_permutex2var_ps(ab_e, odd, ef_e));
        _mm512_storeu_ps(buf[1][r] + c, _mm512_permutex2var_ps(ab_o, even, ef_o));
        _mm512_storeu_ps(buf[3][r] + c, _mm512_permutex2var_ps(ab_o, odd, ef_o));
      }
    }
    for (; c < c_hi; ++c, p += ld) {
      for (int ch = 0; ch < 4; ++ch) buf[ch][r][c] = p[ch];
    }
  }
}

/// Stable select-9 over N window keys (16 pixels per lane); key(j) yields the 16-lane key of
/// window index j. A sorted insertion per candidate: m[s] = candidate < best[s] (strict, so
/// the candidate lands after equal keys of lower window index); the masks are monotonic in s,
/// every slot at or after the insertion point shifts down by one and the last drops out. For
/// the keys that is best[s] = max(best[s-1], min(c, best[s])), no mask needed. Slots start at
/// +inf: keys are finite, so the first candidates always enter. Slots below kFirst are
/// preset by the caller with keys no candidate undercuts (the forced spatial centre), and
/// window index `skip` is not offered.
template <int N, int kFirst, int kSkip, typename KeyFn>
inline void select_nine_x16(KeyFn key, __m512 (&best)[kKnn], __m512i (&index)[kKnn]) noexcept {
#pragma GCC unroll 9
  for (int s = kFirst; s < kKnn; ++s) {
    best[s] = _mm512_set1_ps(INFINITY);
    index[s] = _mm512_setzero_si512();
  }
  for (int j = 0; j < N; ++j) {
    if (j == kSkip) continue;
    const __m512 c = key(j);
    const __m512i ci = _mm512_set1_epi32(j);
    // Descending, so best[s - 1] is still the old value when its mask is taken; two masks
    // live at a time (there are only seven usable mask registers).
    __mmask16 m_hi = _mm512_cmp_ps_mask(c, best[kKnn - 1], _CMP_LT_OQ);
#pragma GCC unroll 9
    for (int s = kKnn - 1; s > kFirst; --s) {
      const __mmask16 m_lo = _mm512_cmp_ps_mask(c, best[s - 1], _CMP_LT_OQ);
      index[s] =
          _mm512_mask_mov_epi32(_mm512_mask_mov_epi32(index[s], m_hi, ci), m_lo, index[s - 1]);
      best[s] = _mm512_max_ps(best[s - 1], _mm512_min_ps(c, best[s]));
      m_hi = m_lo;
    }
    best[kFirst] = _mm512_min_ps(c, best[kFirst]);
    index[kFirst] = _mm512_mask_mov_epi32(index[kFirst], m_hi, ci);
  }
}

/// atan2_nonneg (knn.hpp) on 16 lanes, operation for operation.
inline __m512 atan2_nonneg_x16(__m512 y, __m512 x) noexcept {
  const __m512 hi = _mm512_max_ps(x, y);  // x > y ? x : y
  const __m512 lo = _mm512_min_ps(y, x);  // y < x ? y : x  (== x > y ? y : x)
  const __m512 zero = _mm512_setzero_ps(), one = _mm512_set1_ps(1.0f);
  const __m512 t = _mm512_maskz_div_ps(_mm512_cmp_ps_mask(hi, zero, _CMP_GT_OQ), lo, hi);
  const __mmask16 big = _mm512_cmp_ps_mask(t, _mm512_set1_ps(0.414213562373095f), _CMP_GT_OQ);
  const __m512 z = _mm512_mask_div_ps(t, big, _mm512_sub_ps(t, one), _mm512_add_ps(t, one));
  const __m512 z2 = _mm512_mul_ps(z, z);
  __m512 p =
      _mm512_fmsub_ps(_mm512_set1_ps(8.05374449538e-2f), z2, _mm512_set1_ps(1.38776856032e-1f));
  p = _mm512_fmadd_ps(p, z2, _mm512_set1_ps(1.99777106478e-1f));
  p = _mm512_fmsub_ps(p, z2, _mm512_set1_ps(3.33329491539e-1f));
  __m512 r = _mm512_fmadd_ps(_mm512_mul_ps(p, z2), z, z);
  r = _mm512_mask_add_ps(r, big, r, _mm512_set1_ps(0.785398163397448f));
  return _mm512_mask_sub_ps(r, _mm512_cmp_ps_mask(y, x, _CMP_GT_OQ),
                            _mm512_set1_ps(1.570796326794897f), r);
}

/// dst(y, x + l)[o] = ReLU(sum_j v[j][l] * w[j][o]) for l < n, j summed in order (as the
/// scalar kernel), 4 pixels at a time so each weight row is loaded once per 4 pixels.
template <int J>
inline void matvec_store(const float (&v)[J][kLanes], const float (&w)[J][kKnnOutputs],
                         const TensorView& dst, int y, int x, int n) noexcept {
  const __m512 zero = _mm512_setzero_ps();
  int l = 0;
  for (; l + 4 <= n; l += 4) {
    __m512 a[8];
#pragma GCC unroll 8
    for (int i = 0; i < 8; ++i) a[i] = zero;
    for (int j = 0; j < J; ++j) {
      const __m512 w0 = _mm512_loadu_ps(w[j]), w1 = _mm512_loadu_ps(w[j] + 16);
#pragma GCC unroll 4
      for (int i = 0; i < 4; ++i) {
        const __m512 b = _mm512_set1_ps(v[j][l + i]);
        a[2 * i] = _mm512_fmadd_ps(b, w0, a[2 * i]);
        a[2 * i + 1] = _mm512_fmadd_ps(b, w1, a[2 * i + 1]);
      }
    }
#pragma GCC unroll 4
    for (int i = 0; i < 4; ++i) {
      float* d = dst.at(y, x + l + i);
      _mm512_storeu_ps(d, _mm512_max_ps(a[2 * i], zero));  // acc > 0 ? acc : 0
      _mm512_storeu_ps(d + 16, _mm512_max_ps(a[2 * i + 1], zero));
    }
  }
  for (; l < n; ++l) {
    __m512 a0 = zero, a1 = zero;
    for (int j = 0; j < J; ++j) {
      const __m512 b = _mm512_set1_ps(v[j][l]);
      a0 = _mm512_fmadd_ps(b, _mm512_loadu_ps(w[j]), a0);
      a1 = _mm512_fmadd_ps(b, _mm512_loadu_ps(w[j] + 16), a1);
    }
    float* d = dst.at(y, x + l);
    _mm512_storeu_ps(d, _mm512_max_ps(a0, zero));
    _mm512_storeu_ps(d + 16, _mm512_max_ps(a1, zero));
  }
}

void store_indices(const __m512i (&index)[kKnn], std::uint8_t* planes, std::size_t plane,
                   std::size_t p, int n) noexcept {
  alignas(64) std::int32_t tmp[kLanes];
  for (int k = 0; k < kKnn; ++k) {
    _mm512_store_si512(tmp, index[k]);
    for (int l = 0; l < n; ++l) planes[k * plane + p + l] = static_cast<std::uint8_t>(tmp[l]);
  }
}

void knn_rows_x16(const KnnWeights& w, const TensorView& cur, const TensorView& prev,
                  const TensorView* spatial, const TensorView* temporal, int temporal_key_channel,
                  std::uint8_t* spatial_index, std::uint8_t* temporal_index, int row_begin,
                  int row_end) noexcept {
  const int width = cur.w;
  const std::size_t plane = static_cast<std::size_t>(cur.h) * width;
  const __m512i iota = _mm512_setr_epi32(0, 1, 2, 3, 4, 5, 6, 7, 8, 9, 10, 11, 12, 13, 14, 15);
  // Window index -> offset into the planar tile rows (before adding the group's column).
  alignas(64) std::int32_t soff[32] = {};
  alignas(64) std::int32_t toff[64] = {};
  for (int j = 0; j < 25; ++j) soff[j] = (j / 5) * kStride + j % 5;
  for (int j = 0; j < 49; ++j) toff[j] = (j / 7) * kStride + j % 7;
  const __m512i s0 = _mm512_load_si512(soff), s1 = _mm512_load_si512(soff + 16);
  const __m512i t0 = _mm512_load_si512(toff), t1 = _mm512_load_si512(toff + 16);
  const __m512i t2 = _mm512_load_si512(toff + 32), t3 = _mm512_load_si512(toff + 48);
  const __m512i thirty_one = _mm512_set1_epi32(31);

  Tile tile;
  alignas(64) float v[36][kLanes];
  alignas(64) float u[27][kLanes];
  __m512 best[kKnn];
  __m512i index[kKnn];
  const float* key_plane = tile.prev[temporal_key_channel][0];

  for (int y = row_begin; y < row_end; ++y) {
    for (int xt = 0; xt < width; xt += kTile) {
      load_planar<2>(cur, y, xt, tile.cur);
      load_planar<3>(prev, y, xt, tile.prev);
      const int n_tile = std::min(kTile, width - xt);
      for (int g = 0; g < n_tile; g += kLanes) {
        const int n = std::min(kLanes, n_tile - g);
        const std::size_t p = static_cast<std::size_t>(y) * width + xt + g;
        const __m512 rc = _mm512_loadu_ps(&tile.cur[0][2][g + 2]);

        // Spatial: 5 x 5 window of cur, centre forced first (key -1).
        const float* range_rows = tile.cur[0][0] + g;
        best[0] = _mm512_set1_ps(-1.0f);  // the centre is always first
        index[0] = _mm512_set1_epi32(12);
        select_nine_x16<25, 1, 12>(
            [&](int j) noexcept {
              const __m512 q = _mm512_loadu_ps(range_rows + (j / 5) * kStride + j % 5);
              return _mm512_abs_ps(_mm512_sub_ps(q, rc));
            },
            best, index);
        if (spatial_index != nullptr) store_indices(index, spatial_index, plane, p, n);
        if (spatial != nullptr) {
          for (int k = 0; k < kKnn; ++k) {
            const __m512i off = _mm512_add_epi32(_mm512_permutex2var_epi32(s0, index[k], s1),
                                                 _mm512_add_epi32(iota, _mm512_set1_epi32(g)));
            for (int ch = 0; ch < 4; ++ch)
              _mm512_store_ps(v[ch * kKnn + k], _mm512_i32gather_ps(off, tile.cur[ch][0], 4));
          }
          matvec_store<36>(v, w.spatial, *spatial, y, xt + g, n);
        }

        // Temporal: 7 x 7 window of prev, keyed by the chosen channel against rc.
        const float* key_rows = key_plane + g;
        select_nine_x16<49, 0, -1>(
            [&](int j) noexcept {
              const __m512 q = _mm512_loadu_ps(key_rows + (j / 7) * kStride + j % 7);
              return _mm512_abs_ps(_mm512_sub_ps(q, rc));
            },
            best, index);
        if (temporal_index != nullptr) store_indices(index, temporal_index, plane, p, n);
        if (temporal != nullptr) {
          const __m512 cx = _mm512_loadu_ps(&tile.cur[1][2][g + 2]);
          const __m512 cy = _mm512_loadu_ps(&tile.cur[2][2][g + 2]);
          const __m512 cz = _mm512_loadu_ps(&tile.cur[3][2][g + 2]);
          for (int k = 0; k < kKnn; ++k) {
            const __m512i j = index[k];
            const __m512i lo = _mm512_permutex2var_epi32(t0, j, t1);
            const __m512i hi = _mm512_permutex2var_epi32(t2, _mm512_and_si512(j, thirty_one), t3);
            const __mmask16 upper = _mm512_cmp_epi32_mask(j, thirty_one, _MM_CMPINT_GT);
            const __m512i off = _mm512_add_epi32(_mm512_mask_blend_epi32(upper, lo, hi),
                                                 _mm512_add_epi32(iota, _mm512_set1_epi32(g)));
            const __m512 dx = _mm512_sub_ps(_mm512_i32gather_ps(off, tile.prev[1][0], 4), cx);
            const __m512 dy = _mm512_sub_ps(_mm512_i32gather_ps(off, tile.prev[2][0], 4), cy);
            const __m512 dz = _mm512_sub_ps(_mm512_i32gather_ps(off, tile.prev[3][0], 4), cz);
            // Contracted as GCC contracts the scalar code: xy fused, dz^2 rounded first
            // (it is also theta's argument).
            const __m512 xy = _mm512_fmadd_ps(dx, dx, _mm512_mul_ps(dy, dy));
            const __m512 dz2 = _mm512_mul_ps(dz, dz);
            const __m512 rho = _mm512_sqrt_ps(_mm512_add_ps(xy, dz2));
            const __m512 theta = atan2_nonneg_x16(_mm512_sqrt_ps(xy), dz2);
            _mm512_store_ps(u[k], rho);
            _mm512_store_ps(u[kKnn + k], theta);
            _mm512_store_ps(u[2 * kKnn + k],
                            atan2_nonneg_x16(_mm512_mul_ps(theta, theta), _mm512_mul_ps(rho, rho)));
          }
          matvec_store<27>(u, w.temporal, *temporal, y, xt + g, n);
        }
      }
    }
  }
}

}  // namespace

void knn_block_rows_avx512(const KnnWeights& w, const TensorView& cur, const TensorView& prev,
                           const TensorView& spatial, const TensorView& temporal, int row_begin,
                           int row_end) noexcept {
  knn_rows_x16(w, cur, prev, &spatial, &temporal, w.temporal_key_channel, nullptr, nullptr,
               row_begin, row_end);
}

void knn_indices_rows_avx512(const TensorView& cur, const TensorView& prev,
                             int temporal_key_channel, std::uint8_t* spatial_index,
                             std::uint8_t* temporal_index, int row_begin, int row_end) noexcept {
  static const KnnWeights kUnused{};
  knn_rows_x16(kUnused, cur, prev, nullptr, nullptr, temporal_key_channel, spatial_index,
               temporal_index, row_begin, row_end);
}

#pragma GCC pop_options

#else  // no AVX-512 build support: the scalar kernel is always used.

void knn_block_rows_avx512(const KnnWeights& w, const TensorView& cur, const TensorView& prev,
                           const TensorView& spatial, const TensorView& temporal, int row_begin,
                           int row_end) noexcept {
  knn_block_rows_ref(w, cur, prev, spatial, temporal, row_begin, row_end);
}

void knn_indices_rows_avx512(const TensorView& cur, const TensorView& prev,
                             int temporal_key_channel, std::uint8_t* spatial_index,
                             std::uint8_t* temporal_index, int row_begin, int row_end) noexcept {
  knn_indices_rows(cur, prev, temporal_key_channel, spatial_index, temporal_index, row_begin,
                   row_end);
}

#endif

}  // namespace ldn::core::nn::detail
