// KNNBlock vectorised across pixels: 16 adjacent pixels of a row share one AVX-512 register.
// Per group of 16 the window distances are 16-lane vectors; the stable select-9 runs as
// sorting networks on 64-bit (key, window index) lanes, where a compare-exchange is one min
// and one max; the neighbours are picked by permutes from a small planar (SoA) copy of the
// window rows (one per window row, merged by row masks), and the 32 x 36 / 32 x 27 products run per pixel as 16-lane FMAs over the
// output channels so the result is written channels-last without a transpose. Summation
// order and the atan2 polynomial follow the scalar kernel (knn_ref.cpp), which stays the
// oracle.

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <cstring>
#include <limits>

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

#if LDN_KNN_HAVE_AVX512
#include "kernels/avx512/simd_avx512.hpp"
#include "kernels/knn_output.hpp"
#endif

namespace ldn::core::nn::detail {

#if LDN_KNN_HAVE_AVX512
namespace {

constexpr int kLanes = 16;
constexpr int kTile = 128;  // output columns per tile (a multiple of kLanes)
// Row stride of the planar tile rows: each group of 16 reads two whole vectors of a row
// (columns g .. g + 31), and rows stay 64-byte aligned.
constexpr int kStride = kTile + kLanes;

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

/// The stable select-9 as sorting networks. A candidate is one 64-bit lane: its key's bits
/// above its window index. Keys are finite and >= 0, so their bits order as the keys do and
/// the lanes order as (key, index): the stable order, ties to the lower window index, with
/// every candidate distinct. Then a compare-exchange is one min and one max, and any network
/// that selects the 9 smallest yields the reference's indices. 16 pixels are two halves of
/// 8 lanes; the candidates go in groups of 8: each group sorted (19 compare-exchanges), then
/// merged into the best 8 so far (min against the reversed group gives the 8 smallest as a
/// bitonic sequence, 12 compare-exchanges sort it) while the larger halves keep the 9th.
struct Candidates {
  __m512i v[2][8];
};

inline void compare_exchange(Candidates& c, int i, int j) noexcept {
#pragma GCC unroll 2
  for (int h = 0; h < 2; ++h) {
    const __m512i lo = _mm512_min_epi64(c.v[h][i], c.v[h][j]);
    c.v[h][j] = _mm512_max_epi64(c.v[h][i], c.v[h][j]);
    c.v[h][i] = lo;
  }
}

inline void sort8(Candidates& c) noexcept {
  constexpr int kNetwork[19][2] = {{0, 2}, {1, 3}, {4, 6}, {5, 7}, {0, 4}, {1, 5}, {2, 6},
                                   {3, 7}, {0, 1}, {2, 3}, {4, 5}, {6, 7}, {2, 4}, {3, 5},
                                   {1, 4}, {3, 6}, {1, 2}, {3, 4}, {5, 6}};
#pragma GCC unroll 19
  for (const auto& e : kNetwork) compare_exchange(c, e[0], e[1]);
}

inline void sort_bitonic8(Candidates& c) noexcept {
  constexpr int kNetwork[12][2] = {{0, 4}, {1, 5}, {2, 6}, {3, 7}, {0, 2}, {1, 3},
                                   {4, 6}, {5, 7}, {0, 1}, {2, 3}, {4, 5}, {6, 7}};
#pragma GCC unroll 12
  for (const auto& e : kNetwork) compare_exchange(c, e[0], e[1]);
}

/// best := the 8 smallest of best and group (both sorted), sorted; ninth := the 9th smallest
/// of everything seen, when it held that of what best and ninth held before.
inline void merge8(Candidates& best, const Candidates& group, __m512i (&ninth)[2]) noexcept {
#pragma GCC unroll 2
  for (int h = 0; h < 2; ++h) {
    __m512i rest = ninth[h];
#pragma GCC unroll 8
    for (int i = 0; i < 8; ++i) {
      const __m512i a = best.v[h][i], b = group.v[h][7 - i];
      best.v[h][i] = _mm512_min_epi64(a, b);
      rest = _mm512_min_epi64(rest, _mm512_max_epi64(a, b));
    }
    ninth[h] = rest;
  }
  sort_bitonic8(best);
}

/// Candidate `j` with 16 keys, as two halves of (key bits << 32 | j).
inline void pack_candidate(__m512 key, int j, __m512i (&out)[2]) noexcept {
  const __m512i lo_perm = _mm512_setr_epi32(0, 16, 0, 17, 0, 18, 0, 19, 0, 20, 0, 21, 0, 22, 0, 23);
  const __m512i hi_perm = _mm512_setr_epi32(0, 24, 0, 25, 0, 26, 0, 27, 0, 28, 0, 29, 0, 30, 0, 31);
  const __m512i index = _mm512_set1_epi32(j);
  out[0] = _mm512_permutex2var_epi32(index, lo_perm, _mm512_castps_si512(key));
  out[1] = _mm512_permutex2var_epi32(index, hi_perm, _mm512_castps_si512(key));
}

/// The window indices of two halves of candidates, as 16 int32 lanes.
inline __m512i window_indices(const __m512i (&c)[2]) noexcept {
  return _mm512_inserti64x4(_mm512_castsi256_si512(_mm512_cvtepi64_epi32(c[0])),
                            _mm512_cvtepi64_epi32(c[1]), 1);
}

template <typename KeyFn>
inline void load_group(KeyFn key, const int (&window)[8], Candidates& c) noexcept {
#pragma GCC unroll 8
  for (int i = 0; i < 8; ++i) {
    __m512i pair[2];
    pack_candidate(key(window[i]), window[i], pair);
    c.v[0][i] = pair[0];
    c.v[1][i] = pair[1];
  }
}

/// best := the 8 smallest candidates of the groups of window indices, sorted; ninth := the
/// 9th smallest, when it starts as "none".
template <int G, typename KeyFn>
inline void best_eight(KeyFn key, const int (&groups)[G][8], Candidates& best,
                       __m512i (&ninth)[2]) noexcept {
  Candidates group;
  load_group(key, groups[0], best);
  sort8(best);
#pragma GCC unroll 1
  for (int g = 1; g < G; ++g) {
    load_group(key, groups[g], group);
    sort8(group);
    merge8(best, group, ninth);
  }
}

/// Spatial: the centre (12) first, then the 8 smallest of the other 24 keys of the 5 x 5 window.
template <typename KeyFn>
inline void select_spatial_x16(KeyFn key, __m512i (&index)[kKnn]) noexcept {
  constexpr int kGroups[3][8] = {
      {0, 1, 2, 3, 4, 5, 6, 7}, {8, 9, 10, 11, 13, 14, 15, 16}, {17, 18, 19, 20, 21, 22, 23, 24}};
  Candidates best;
  __m512i unused[2] = {};
  best_eight(key, kGroups, best, unused);
  index[0] = _mm512_set1_epi32(12);
#pragma GCC unroll 8
  for (int s = 0; s < 8; ++s) index[s + 1] = window_indices({best.v[0][s], best.v[1][s]});
}

/// Temporal: the 9 smallest of the 49 keys of the 7 x 7 window.
template <typename KeyFn>
inline void select_temporal_x16(KeyFn key, __m512i (&index)[kKnn]) noexcept {
  constexpr int kGroups[6][8] = {
      {0, 1, 2, 3, 4, 5, 6, 7},         {8, 9, 10, 11, 12, 13, 14, 15},
      {16, 17, 18, 19, 20, 21, 22, 23}, {24, 25, 26, 27, 28, 29, 30, 31},
      {32, 33, 34, 35, 36, 37, 38, 39}, {40, 41, 42, 43, 44, 45, 46, 47}};
  Candidates best;
  const __m512i none = _mm512_set1_epi64(std::numeric_limits<std::int64_t>::max());
  __m512i ninth[2] = {none, none};
  best_eight(key, kGroups, best, ninth);
  // The 49th candidate by insertion: best[s] = max(best[s-1], min(c, best[s])), last slot first.
  __m512i last[2];
  pack_candidate(key(48), 48, last);
#pragma GCC unroll 2
  for (int h = 0; h < 2; ++h) {
    const __m512i c = last[h];
    ninth[h] = _mm512_min_epi64(ninth[h], _mm512_max_epi64(best.v[h][7], c));
#pragma GCC unroll 7
    for (int s = 7; s > 0; --s)
      best.v[h][s] = _mm512_max_epi64(best.v[h][s - 1], _mm512_min_epi64(c, best.v[h][s]));
    best.v[h][0] = _mm512_min_epi64(c, best.v[h][0]);
  }
#pragma GCC unroll 8
  for (int s = 0; s < 8; ++s) index[s] = window_indices({best.v[0][s], best.v[1][s]});
  index[8] = window_indices(ninth);
}

/// atan2_nonneg (knn.hpp) on 16 lanes, operation for operation.
inline __m512 atan2_nonneg_x16(__m512 y, __m512 x) noexcept {
  const __m512 hi = _mm512_max_ps(x, y);  // x > y ? x : y
  const __m512 lo = _mm512_min_ps(y, x);  // y < x ? y : x  (== x > y ? y : x)
  const __m512 zero = _mm512_setzero_ps();
  const __mmask16 big =
      _mm512_cmp_ps_mask(lo, _mm512_mul_ps(_mm512_set1_ps(0.414213562373095f), hi), _CMP_GT_OQ);
  const __m512 num = _mm512_mask_sub_ps(lo, big, lo, hi);
  const __m512 den = _mm512_mask_add_ps(hi, big, lo, hi);
  const __m512 z = _mm512_maskz_div_ps(_mm512_cmp_ps_mask(hi, zero, _CMP_GT_OQ), num, den);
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

using OutputStore = KnnOutputStore<Avx512Vectors>;

/// dst(y, x + l)[o] = ReLU(sum_j v[j][l] * w[j][o]) for l < n, j summed in order (as the
/// scalar kernel), 4 pixels at a time so each weight row is loaded once per 4 pixels.
template <int J>
inline void matvec_store(const float (&v)[J][kLanes], const float (&w)[J][kKnnOutputs],
                         const OutputStore& dst, int y, int x, int n) noexcept {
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
    for (int i = 0; i < 4; ++i) {  // ReLU: acc > 0 ? acc : 0
      const __m512 out[2] = {_mm512_max_ps(a[2 * i], zero), _mm512_max_ps(a[2 * i + 1], zero)};
      dst.pixel(y, x + l + i, out);
    }
  }
  for (; l < n; ++l) {
    __m512 a0 = zero, a1 = zero;
    for (int j = 0; j < J; ++j) {
      const __m512 b = _mm512_set1_ps(v[j][l]);
      a0 = _mm512_fmadd_ps(b, _mm512_loadu_ps(w[j]), a0);
      a1 = _mm512_fmadd_ps(b, _mm512_loadu_ps(w[j] + 16), a1);
    }
    const __m512 out[2] = {_mm512_max_ps(a0, zero), _mm512_max_ps(a1, zero)};
    dst.pixel(y, x + l, out);
  }
}

/// Window index j = row * K + column of 16 lanes, split by a multiply-high (exact for
/// j < K * K, checked below): the column a neighbour lies in relative to its lane, and a mask
/// per window row.
template <int K>
struct WindowPick {
  static constexpr int kMultiplier = K == 5 ? 13 : 37;
  static constexpr int kShift = K == 5 ? 6 : 8;
  static constexpr bool exact() {
    for (int j = 0; j < K * K; ++j)
      if ((j * kMultiplier) >> kShift != j / K) return false;
    return true;
  }
  static_assert((K == 5 || K == 7) && exact());

  explicit WindowPick(__m512i j) noexcept {
    const __m512i row =
        _mm512_srli_epi32(_mm512_mullo_epi32(j, _mm512_set1_epi32(kMultiplier)), kShift);
    const __m512i iota = _mm512_setr_epi32(0, 1, 2, 3, 4, 5, 6, 7, 8, 9, 10, 11, 12, 13, 14, 15);
    column =
        _mm512_add_epi32(iota, _mm512_sub_epi32(j, _mm512_mullo_epi32(row, _mm512_set1_epi32(K))));
#pragma GCC unroll 7
    for (int r = 1; r < K; ++r) in_row[r] = _mm512_cmpeq_epi32_mask(row, _mm512_set1_epi32(r));
  }

  /// The neighbours' values in one channel's planar window rows, for the group at column g:
  /// a row's 16 + K - 1 columns lie in the two vectors at g and g + 16, so one permute per row
  /// picks them and the row masks merge the rows. Four times cheaper than a 16-lane gather.
  [[nodiscard]] __m512 pick(const float (&rows)[K][kStride], int g) const noexcept {
    __m512 v = _mm512_permutex2var_ps(_mm512_load_ps(rows[0] + g), column,
                                      _mm512_load_ps(rows[0] + g + kLanes));
#pragma GCC unroll 7
    for (int r = 1; r < K; ++r)
      v = _mm512_mask_mov_ps(v, in_row[r],
                             _mm512_permutex2var_ps(_mm512_load_ps(rows[r] + g), column,
                                                    _mm512_load_ps(rows[r] + g + kLanes)));
    return v;
  }

  __m512i column;
  __mmask16 in_row[K];  // [0] unused: row 0 is the default
};

void store_indices(const __m512i (&index)[kKnn], std::uint8_t* planes, std::size_t plane,
                   std::size_t p, int n) noexcept {
  alignas(64) std::int32_t tmp[kLanes];
  for (int k = 0; k < kKnn; ++k) {
    _mm512_store_si512(tmp, index[k]);
    for (int l = 0; l < n; ++l) planes[k * plane + p + l] = static_cast<std::uint8_t>(tmp[l]);
  }
}

void knn_rows_x16(const KnnWeights& w, const TensorView& cur, const TensorView& prev,
                  const OutputStore* spatial, const OutputStore* temporal, int temporal_key_channel,
                  std::uint8_t* spatial_index, std::uint8_t* temporal_index, int row_begin,
                  int row_end) noexcept {
  const int width = cur.w;
  const std::size_t plane = static_cast<std::size_t>(cur.h) * width;
  Tile tile{};  // also the columns past the rows' ends, which the picks load but never select
  alignas(64) float v[36][kLanes];
  alignas(64) float u[27][kLanes];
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
        select_spatial_x16(
            [&](int j) noexcept {
              const __m512 q = _mm512_loadu_ps(range_rows + (j / 5) * kStride + j % 5);
              return _mm512_abs_ps(_mm512_sub_ps(q, rc));
            },
            index);
        if (spatial_index != nullptr) store_indices(index, spatial_index, plane, p, n);
        if (spatial != nullptr) {
          for (int k = 0; k < kKnn; ++k) {
            const WindowPick<5> neighbour(index[k]);
            for (int ch = 0; ch < 4; ++ch)
              _mm512_store_ps(v[ch * kKnn + k], neighbour.pick(tile.cur[ch], g));
          }
          matvec_store<36>(v, w.spatial, *spatial, y, xt + g, n);
        }

        // Temporal: 7 x 7 window of prev, keyed by the chosen channel against rc.
        const float* key_rows = key_plane + g;
        select_temporal_x16(
            [&](int j) noexcept {
              const __m512 q = _mm512_loadu_ps(key_rows + (j / 7) * kStride + j % 7);
              return _mm512_abs_ps(_mm512_sub_ps(q, rc));
            },
            index);
        if (temporal_index != nullptr) store_indices(index, temporal_index, plane, p, n);
        if (temporal != nullptr) {
          const __m512 cx = _mm512_loadu_ps(&tile.cur[1][2][g + 2]);
          const __m512 cy = _mm512_loadu_ps(&tile.cur[2][2][g + 2]);
          const __m512 cz = _mm512_loadu_ps(&tile.cur[3][2][g + 2]);
          for (int k = 0; k < kKnn; ++k) {
            const WindowPick<7> neighbour(index[k]);
            const __m512 dx = _mm512_sub_ps(neighbour.pick(tile.prev[1], g), cx);
            const __m512 dy = _mm512_sub_ps(neighbour.pick(tile.prev[2], g), cy);
            const __m512 dz = _mm512_sub_ps(neighbour.pick(tile.prev[3], g), cz);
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
  const OutputStore s(spatial), t(temporal);
  knn_rows_x16(w, cur, prev, &s, &t, w.temporal_key_channel, nullptr, nullptr, row_begin, row_end);
}

void knn_block_rows_quantized_avx512(const KnnWeights& w, const TensorView& cur,
                                     const TensorView& prev, const TensorView&, const TensorView&,
                                     const KnnQuantizedOutputs& out, int row_begin,
                                     int row_end) noexcept {
  const OutputStore s(out.spatial, out.spatial_quant), t(out.temporal, out.temporal_quant);
  knn_rows_x16(w, cur, prev, &s, &t, w.temporal_key_channel, nullptr, nullptr, row_begin, row_end);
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

void knn_block_rows_quantized_avx512(const KnnWeights& w, const TensorView& cur,
                                     const TensorView& prev, const TensorView& spatial,
                                     const TensorView& temporal, const KnnQuantizedOutputs& out,
                                     int row_begin, int row_end) noexcept {
  knn_block_rows_quantized_ref(w, cur, prev, spatial, temporal, out, row_begin, row_end);
}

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
