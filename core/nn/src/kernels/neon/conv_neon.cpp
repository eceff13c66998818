// The direct convolution (direct_conv.hpp) on AArch64 Advanced SIMD: 4 output channels per
// vector, 32 registers (neon_tiles.hpp), groups of 4 input channels multiplied by lane
// (simd_neon.hpp). Advanced SIMD is part of the AArch64 baseline, so this file needs no target
// region.

#include <algorithm>
#include <cstring>
#include <stdexcept>
#include <vector>

#include "kernels/kernels.hpp"

#if defined(__aarch64__) && defined(__ARM_NEON)
#include <arm_neon.h>
#define LDN_CONV_HAVE_NEON 1
#include "kernels/direct_conv.hpp"
#include "kernels/neon/neon_tiles.hpp"
#include "kernels/neon/simd_neon.hpp"
#else
#define LDN_CONV_HAVE_NEON 0
#endif

namespace ldn::core::nn::detail {

#if LDN_CONV_HAVE_NEON

std::unique_ptr<ConvKernel> make_neon_conv(const ConvSpec& spec, int h, int w, ThreadPool& pool) {
  return std::make_unique<DirectConv<NeonVectors, NeonTiles>>(spec, h, w, pool);
}

#else  // not an AArch64 build

std::unique_ptr<ConvKernel> make_neon_conv(const ConvSpec& spec, int h, int w, ThreadPool& pool) {
  return make_ref_conv(spec, h, w, pool);
}

#endif

}  // namespace ldn::core::nn::detail
