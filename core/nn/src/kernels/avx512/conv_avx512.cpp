// The direct convolution (direct_conv.hpp) on AVX-512: 16 output channels per vector, 32
// registers, so tiles of 6 pixels x 4 vectors for layers of 64 channels or more, 12 x 2 from
// 32, and 14 x 1 (masked) below: 24 accumulators leave registers for the weight vectors and
// one broadcast.

#include <algorithm>
#include <cstdint>
#include <cstring>
#include <stdexcept>
#include <vector>

#include "kernels/kernels.hpp"

#if defined(__x86_64__) && defined(__GNUC__) && !defined(__clang__)
#include <immintrin.h>
// Compiled for AVX-512 whatever -march says; only reached after the runtime CPU check. Every
// header with inline or template code is included above, so that code keeps the baseline
// target (other translation units emit it too).
#pragma GCC push_options
#pragma GCC target("avx512f,fma")
#define LDN_CONV_HAVE_AVX512 1
#elif defined(__x86_64__) && defined(__AVX512F__) && defined(__FMA__)
#include <immintrin.h>
#define LDN_CONV_HAVE_AVX512 1
#else
#define LDN_CONV_HAVE_AVX512 0
#endif

#if LDN_CONV_HAVE_AVX512
#include "kernels/avx512/simd_avx512.hpp"
#include "kernels/direct_conv.hpp"
#endif

namespace ldn::core::nn::detail {

#if LDN_CONV_HAVE_AVX512

std::unique_ptr<ConvKernel> make_avx512_conv(const ConvSpec& spec, int h, int w, ThreadPool& pool) {
  using Tiles = RegisterTiles<16, TileShape{4, 6}, TileShape{2, 12}, TileShape{1, 14}>;
  return std::make_unique<DirectConv<Avx512Vectors, Tiles>>(spec, h, w, pool);
}

#pragma GCC pop_options

#else  // no AVX-512 build support

std::unique_ptr<ConvKernel> make_avx512_conv(const ConvSpec& spec, int h, int w, ThreadPool& pool) {
  return make_ref_conv(spec, h, w, pool);
}

#endif

}  // namespace ldn::core::nn::detail
