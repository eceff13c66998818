// The direct convolution (direct_conv.hpp) on AVX2 + FMA: 8 output channels per vector, 16
// registers, so tiles of 6 pixels x 2 vectors (12 accumulators, 2 weight vectors, 1
// broadcast) and 12 pixels x 1 vector for layers narrower than 16 channels.

#include <algorithm>
#include <cstdint>
#include <cstring>
#include <stdexcept>
#include <vector>

#include "kernels/kernels.hpp"

#if defined(__x86_64__) && defined(__GNUC__) && !defined(__clang__)
#include <immintrin.h>
// Compiled for AVX2 whatever -march says; only reached after the runtime CPU check. Every
// header with inline or template code is included above, so that code keeps the baseline
// target (other translation units emit it too).
#pragma GCC push_options
#pragma GCC target("avx2,fma")
#define LDN_CONV_HAVE_AVX2 1
#elif defined(__x86_64__) && defined(__AVX2__) && defined(__FMA__)
#include <immintrin.h>
#define LDN_CONV_HAVE_AVX2 1
#else
#define LDN_CONV_HAVE_AVX2 0
#endif

#if LDN_CONV_HAVE_AVX2
#include "kernels/avx2/simd_avx2.hpp"
#include "kernels/direct_conv.hpp"
#endif

namespace ldn::core::nn::detail {

#if LDN_CONV_HAVE_AVX2

std::unique_ptr<ConvKernel> make_avx2_conv(const ConvSpec& spec, int h, int w, ThreadPool& pool) {
  using Tiles = RegisterTiles<8, TileShape{2, 6}, TileShape{2, 6}, TileShape{1, 12}>;
  return std::make_unique<DirectConv<Avx2Vectors, Tiles>>(spec, h, w, pool);
}

#pragma GCC pop_options

#else  // no AVX2 build support

std::unique_ptr<ConvKernel> make_avx2_conv(const ConvSpec& spec, int h, int w, ThreadPool& pool) {
  return make_ref_conv(spec, h, w, pool);
}

#endif

}  // namespace ldn::core::nn::detail
