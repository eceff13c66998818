// float -> u8 activations on AArch64 Advanced SIMD (quantize_vector.hpp over NeonVectors),
// 4 channels per register. Advanced SIMD is part of the AArch64 baseline: no target region.

#include <cstdint>
#include <cstring>

#include "kernels/kernels.hpp"

#if defined(__aarch64__) && defined(__ARM_NEON)
#include <arm_neon.h>
#define LDN_QUANTIZE_HAVE_NEON 1
#include "kernels/neon/simd_neon.hpp"
#include "kernels/quantize_vector.hpp"
#else
#define LDN_QUANTIZE_HAVE_NEON 0
#endif

namespace ldn::core::nn::detail {

void quantize_rows_neon(const TensorView& src, const QTensorView& dst, ActivationQuant q,
                        int row_begin, int row_end) noexcept {
#if LDN_QUANTIZE_HAVE_NEON
  quantize_rows_vector<NeonVectors>(src, dst, q, row_begin, row_end);
#else  // not an AArch64 build: the reference.
  quantize_rows_ref(src, dst, q, row_begin, row_end);
#endif
}

}  // namespace ldn::core::nn::detail
