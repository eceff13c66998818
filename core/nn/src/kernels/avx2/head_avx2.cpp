// The network's head on u8 activations with AVX2 + FMA (the AVX-512 kernel, head_avx512.cpp,
// on 8 lanes): logits, softmax and arg-max, 8 adjacent pixels of a row per register, each
// pixel's channels fetched four at a time by 32-bit gathers, the products across pixels.

#include <cstdint>

#include "kernels/kernels.hpp"

#if defined(__x86_64__) && defined(__GNUC__) && !defined(__clang__)
#include <immintrin.h>
#pragma GCC push_options
#pragma GCC target("avx2,fma")
#define LDN_HEAD_HAVE_AVX2 1
#elif defined(__x86_64__) && defined(__AVX2__) && defined(__FMA__)
#include <immintrin.h>
#define LDN_HEAD_HAVE_AVX2 1
#else
#define LDN_HEAD_HAVE_AVX2 0
#endif

namespace ldn::core::nn::detail {

#if LDN_HEAD_HAVE_AVX2
namespace {

/// exp_nonpositive (fast_math.hpp) on 8 lanes: the same reduction, polynomial and limits,
/// its products fused into FMAs.
inline __m256 exp_nonpositive_x8(__m256 x) noexcept {
  const __m256 underflow = _mm256_cmp_ps(x, _mm256_set1_ps(-87.3f), _CMP_NGE_UQ);
  x = _mm256_blendv_ps(_mm256_min_ps(x, _mm256_setzero_ps()), _mm256_set1_ps(-87.3f), underflow);
  const __m256 round = _mm256_set1_ps(12582912.0f);
  const __m256 n =
      _mm256_sub_ps(_mm256_fmadd_ps(x, _mm256_set1_ps(1.44269504088896341f), round), round);
  const __m256 r = _mm256_fnmadd_ps(n, _mm256_set1_ps(-2.12194440e-4f),
                                    _mm256_fnmadd_ps(n, _mm256_set1_ps(0.693359375f), x));
  __m256 p = _mm256_set1_ps(1.9875691500e-4f);
  p = _mm256_fmadd_ps(p, r, _mm256_set1_ps(1.3981999507e-3f));
  p = _mm256_fmadd_ps(p, r, _mm256_set1_ps(8.3334519073e-3f));
  p = _mm256_fmadd_ps(p, r, _mm256_set1_ps(4.1665795894e-2f));
  p = _mm256_fmadd_ps(p, r, _mm256_set1_ps(1.6666665459e-1f));
  p = _mm256_fmadd_ps(p, r, _mm256_set1_ps(5.0000001201e-1f));
  const __m256 y = _mm256_add_ps(_mm256_fmadd_ps(p, _mm256_mul_ps(r, r), r), _mm256_set1_ps(1.0f));
  const __m256i bits = _mm256_slli_epi32(
      _mm256_add_epi32(_mm256_cvttps_epi32(n), _mm256_set1_epi32(127)), 23);  // 2^n, n >= -126
  return _mm256_andnot_ps(underflow, _mm256_mul_ps(y, _mm256_castsi256_ps(bits)));
}

}  // namespace

void head_rows_avx2(const QTensorView& up, const HeadParams& head, int row_begin,
                    int row_end) noexcept {
  const int w = up.w, groups = up.c / 4;
  const std::size_t plane = head.plane;
  const __m256i lane = _mm256_setr_epi32(0, 1, 2, 3, 4, 5, 6, 7);
  const __m256i lane_offset = _mm256_mullo_epi32(lane, _mm256_set1_epi32(up.ld));
  const __m256i byte = _mm256_set1_epi32(0xff);
  for (int y = row_begin; y < row_end; ++y) {
    const std::size_t row = static_cast<std::size_t>(y) * w;
    for (int x0 = 0; x0 < w; x0 += 8) {
      const int n = w - x0 < 8 ? w - x0 : 8;
      const __m256i live = _mm256_cmpgt_epi32(_mm256_set1_epi32(n), lane);
      const std::uint8_t* base = up.at(y, x0);
      __m256 l[3];
      for (int k = 0; k < 3; ++k) l[k] = _mm256_set1_ps(head.bias[k]);
      for (int g = 0; g < groups; ++g) {
        const __m256i four = _mm256_mask_i32gather_epi32(_mm256_setzero_si256(),
                                                         reinterpret_cast<const int*>(base + 4 * g),
                                                         lane_offset, live, 1);
#pragma GCC unroll 4
        for (int j = 0; j < 4; ++j) {
          const __m256 u =
              _mm256_cvtepi32_ps(_mm256_and_si256(_mm256_srli_epi32(four, 8 * j), byte));
          const int c = 4 * g + j;
#pragma GCC unroll 3
          for (int k = 0; k < 3; ++k)
            l[k] = _mm256_fmadd_ps(u, _mm256_set1_ps(head.weight[k * up.c + c]), l[k]);
        }
      }
      const std::size_t at = row + x0;
      for (int k = 0; k < 3; ++k) _mm256_maskstore_ps(head.logits + k * plane + at, live, l[k]);
      const __m256 m = _mm256_max_ps(l[0], _mm256_max_ps(l[1], l[2]));
      __m256 e[3];
      for (int k = 0; k < 3; ++k) e[k] = exp_nonpositive_x8(_mm256_sub_ps(l[k], m));
      const __m256 inv =
          _mm256_div_ps(_mm256_set1_ps(1.0f), _mm256_add_ps(_mm256_add_ps(e[0], e[1]), e[2]));
      for (int k = 0; k < 3; ++k)
        _mm256_maskstore_ps(head.probs + k * plane + at, live, _mm256_mul_ps(e[k], inv));
      // First maximum wins, as torch.argmax.
      const __m256i one = _mm256_castps_si256(_mm256_cmp_ps(l[1], l[0], _CMP_GT_OQ));
      const __m256i two =
          _mm256_castps_si256(_mm256_cmp_ps(l[2], _mm256_max_ps(l[0], l[1]), _CMP_GT_OQ));
      const __m256i label = _mm256_blendv_epi8(_mm256_and_si256(one, _mm256_set1_epi32(1)),
                                               _mm256_set1_epi32(2), two);
      const __m128i words =
          _mm_packus_epi32(_mm256_castsi256_si128(label), _mm256_extracti128_si256(label, 1));
      alignas(16) std::uint8_t bytes[16];
      _mm_store_si128(reinterpret_cast<__m128i*>(bytes), _mm_packus_epi16(words, words));
      for (int i = 0; i < n; ++i) head.labels[at + i] = bytes[i];
    }
  }
}

#pragma GCC pop_options

#else  // no AVX2 build support: never called, avx2_available() is false

void head_rows_avx2(const QTensorView&, const HeadParams&, int, int) noexcept {}

#endif

}  // namespace ldn::core::nn::detail
