// The network's head on u8 activations with AVX-512: logits (1 x 1 convolution to 3 classes),
// softmax and arg-max, 16 adjacent pixels of a row per register. Each pixel's channels are
// fetched four at a time by 32-bit gathers (one per group of 4 channels for 16 pixels) and
// the products run across pixels, so no horizontal sums are needed; the scalar head of the
// engine stays the reference (its eight partial sums round differently, within float noise).

#include <cstdint>
#include <cstring>

#include "kernels/kernels.hpp"

#if defined(__x86_64__) && defined(__GNUC__) && !defined(__clang__)
#include <immintrin.h>
#pragma GCC push_options
#pragma GCC target("avx512f,fma")
#define LDN_HEAD_HAVE_AVX512 1
#elif defined(__x86_64__) && defined(__AVX512F__) && defined(__FMA__)
#include <immintrin.h>
#define LDN_HEAD_HAVE_AVX512 1
#else
#define LDN_HEAD_HAVE_AVX512 0
#endif

namespace ldn::core::nn::detail {

#if LDN_HEAD_HAVE_AVX512
namespace {

/// exp_nonpositive (fast_math.hpp) on 16 lanes: the same reduction, polynomial and limits,
/// its products fused into FMAs.
inline __m512 exp_nonpositive_x16(__m512 x) noexcept {
  const __mmask16 underflow = _mm512_cmp_ps_mask(x, _mm512_set1_ps(-87.3f), _CMP_NGE_UQ);
  x = _mm512_min_ps(x, _mm512_setzero_ps());
  x = _mm512_mask_mov_ps(x, underflow, _mm512_set1_ps(-87.3f));
  const __m512 round = _mm512_set1_ps(12582912.0f);
  const __m512 n =
      _mm512_sub_ps(_mm512_fmadd_ps(x, _mm512_set1_ps(1.44269504088896341f), round), round);
  const __m512 r = _mm512_fnmadd_ps(n, _mm512_set1_ps(-2.12194440e-4f),
                                    _mm512_fnmadd_ps(n, _mm512_set1_ps(0.693359375f), x));
  __m512 p = _mm512_set1_ps(1.9875691500e-4f);
  p = _mm512_fmadd_ps(p, r, _mm512_set1_ps(1.3981999507e-3f));
  p = _mm512_fmadd_ps(p, r, _mm512_set1_ps(8.3334519073e-3f));
  p = _mm512_fmadd_ps(p, r, _mm512_set1_ps(4.1665795894e-2f));
  p = _mm512_fmadd_ps(p, r, _mm512_set1_ps(1.6666665459e-1f));
  p = _mm512_fmadd_ps(p, r, _mm512_set1_ps(5.0000001201e-1f));
  const __m512 y = _mm512_add_ps(_mm512_fmadd_ps(p, _mm512_mul_ps(r, r), r), _mm512_set1_ps(1.0f));
  const __m512i bits = _mm512_slli_epi32(
      _mm512_add_epi32(_mm512_cvttps_epi32(n), _mm512_set1_epi32(127)), 23);  // 2^n, n >= -126
  return _mm512_maskz_mul_ps(static_cast<__mmask16>(~underflow), y, _mm512_castsi512_ps(bits));
}

}  // namespace

void head_rows_avx512(const QTensorView& up, const HeadParams& head, int row_begin,
                      int row_end) noexcept {
  const int w = up.w, groups = up.c / 4;
  const std::size_t plane = head.plane;
  const __m512i lane_offset =
      _mm512_mullo_epi32(_mm512_setr_epi32(0, 1, 2, 3, 4, 5, 6, 7, 8, 9, 10, 11, 12, 13, 14, 15),
                         _mm512_set1_epi32(up.ld));
  const __m512i byte = _mm512_set1_epi32(0xff);
  for (int y = row_begin; y < row_end; ++y) {
    const std::size_t row = static_cast<std::size_t>(y) * w;
    for (int x0 = 0; x0 < w; x0 += 16) {
      const int n = w - x0 < 16 ? w - x0 : 16;
      const auto live = static_cast<__mmask16>(n == 16 ? 0xFFFFu : (1u << n) - 1u);
      const std::uint8_t* base = up.at(y, x0);
      __m512 l[3];
      for (int k = 0; k < 3; ++k) l[k] = _mm512_set1_ps(head.bias[k]);
      for (int g = 0; g < groups; ++g) {
        const __m512i four =
            _mm512_mask_i32gather_epi32(_mm512_setzero_si512(), live, lane_offset, base + 4 * g, 1);
#pragma GCC unroll 4
        for (int j = 0; j < 4; ++j) {
          const __m512 u =
              _mm512_cvtepi32_ps(_mm512_and_si512(_mm512_srli_epi32(four, 8 * j), byte));
          const int c = 4 * g + j;
#pragma GCC unroll 3
          for (int k = 0; k < 3; ++k)
            l[k] = _mm512_fmadd_ps(u, _mm512_set1_ps(head.weight[k * up.c + c]), l[k]);
        }
      }
      const std::size_t at = row + x0;
      for (int k = 0; k < 3; ++k) _mm512_mask_storeu_ps(head.logits + k * plane + at, live, l[k]);
      const __m512 m = _mm512_max_ps(l[0], _mm512_max_ps(l[1], l[2]));
      __m512 e[3];
      for (int k = 0; k < 3; ++k) e[k] = exp_nonpositive_x16(_mm512_sub_ps(l[k], m));
      const __m512 inv =
          _mm512_div_ps(_mm512_set1_ps(1.0f), _mm512_add_ps(_mm512_add_ps(e[0], e[1]), e[2]));
      for (int k = 0; k < 3; ++k)
        _mm512_mask_storeu_ps(head.probs + k * plane + at, live, _mm512_mul_ps(e[k], inv));
      // First maximum wins, as torch.argmax.
      const __mmask16 one = _mm512_cmp_ps_mask(l[1], l[0], _CMP_GT_OQ);
      const __mmask16 two = _mm512_cmp_ps_mask(l[2], _mm512_max_ps(l[0], l[1]), _CMP_GT_OQ);
      __m512i label = _mm512_maskz_mov_epi32(one, _mm512_set1_epi32(1));
      label = _mm512_mask_mov_epi32(label, two, _mm512_set1_epi32(2));
      _mm512_mask_cvtepi32_storeu_epi8(head.labels + at, live, label);
    }
  }
}

#pragma GCC pop_options

#else  // no AVX-512 build support: never called, avx512_available() is false

void head_rows_avx512(const QTensorView&, const HeadParams&, int, int) noexcept {}

#endif

}  // namespace ldn::core::nn::detail
