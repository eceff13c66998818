// float -> u8 activations on AVX2 (quantize_vector.hpp over Avx2Vectors), 8 channels per
// register. The AVX-512 engines use it too: the work is a pass over memory, which wider
// registers do not shorten.

#include <cstdint>
#include <cstring>

#include "kernels/kernels.hpp"

#if defined(__x86_64__) && defined(__GNUC__) && !defined(__clang__)
#include <immintrin.h>
// As conv_avx2.cpp: AVX2 for this file's own code only.
#pragma GCC push_options
#pragma GCC target("avx2,fma")
#define LDN_QUANTIZE_HAVE_AVX2 1
#elif defined(__x86_64__) && defined(__AVX2__) && defined(__FMA__)
#include <immintrin.h>
#define LDN_QUANTIZE_HAVE_AVX2 1
#else
#define LDN_QUANTIZE_HAVE_AVX2 0
#endif

#if LDN_QUANTIZE_HAVE_AVX2
#include "kernels/avx2/simd_avx2.hpp"
#include "kernels/quantize_vector.hpp"
#endif

namespace ldn::core::nn::detail {

#if LDN_QUANTIZE_HAVE_AVX2

void quantize_rows_avx2(const TensorView& src, const QTensorView& dst, ActivationQuant q,
                        int row_begin, int row_end) noexcept {
  quantize_rows_vector<Avx2Vectors>(src, dst, q, row_begin, row_end);
}

#pragma GCC pop_options

#else  // no AVX2 build support: the reference is always used.

void quantize_rows_avx2(const TensorView& src, const QTensorView& dst, ActivationQuant q,
                        int row_begin, int row_end) noexcept {
  quantize_rows_ref(src, dst, q, row_begin, row_end);
}

#endif

}  // namespace ldn::core::nn::detail
