// The int8 direct convolution (direct_qconv.hpp) on AVX2 with AVX-VNNI (the VEX-encoded
// vpdpbusd on ymm: Alder Lake and later, Zen 5), bit-exact with the reference. As on AVX-512
// VNNI, one instruction multiplies 4 unsigned activation bytes by 4 signed weight bytes and
// adds the four products to an int32 lane exactly, without the int16 pair sums of vpmaddubsw
// that qconv_avx2.cpp must keep from saturating: any 8-bit weights, one instruction per 32
// multiply-adds instead of three. A packed weight vector is [8 output channels][4 input
// channels] bytes.

#include <algorithm>
#include <cstdint>
#include <cstring>
#include <stdexcept>
#include <vector>

#include "kernels/kernels.hpp"

#if defined(__x86_64__) && defined(__GNUC__) && !defined(__clang__)
#include <immintrin.h>
// As conv_avx2.cpp: AVX2 and AVX-VNNI for this file's own code only. Without AVX-512VL the
// compiler keeps to the 16 ymm registers VEX can name, which the tiles below are sized for.
#pragma GCC push_options
#pragma GCC target("avx2,fma,avxvnni")
#define LDN_QCONV_HAVE_AVX_VNNI 1
#elif defined(__x86_64__) && defined(__AVXVNNI__) && defined(__AVX2__) && defined(__FMA__)
#include <immintrin.h>
#define LDN_QCONV_HAVE_AVX_VNNI 1
#else
#define LDN_QCONV_HAVE_AVX_VNNI 0
#endif

#if LDN_QCONV_HAVE_AVX_VNNI
#include "kernels/avx2/simd_avx2.hpp"
#include "kernels/direct_qconv.hpp"
#endif

namespace ldn::core::nn::detail {

#if LDN_QCONV_HAVE_AVX_VNNI
namespace {

struct AvxVnniDot : Avx2ByteWeights {
  static constexpr const char* kName = "avx2-vnni:int8";
  static constexpr Isa kIsa = Isa::kAvx2Vnni;
  static __m256i dot(__m256i acc, Operand a, WVec w) noexcept {
    return _mm256_dpbusd_avx_epi32(acc, a, w);
  }
};

}  // namespace

std::unique_ptr<QConvKernel> make_avx2_vnni_qconv(const QConvSpec& spec, int h, int w,
                                                  ThreadPool& pool) {
  // 12 accumulators, 2 weight vectors and the broadcast operand: 15 of the 16 registers.
  using Tiles = RegisterTiles<8, TileShape{2, 6}, TileShape{2, 6}, TileShape{1, 12}>;
  return std::make_unique<DirectQConv<Avx2Vectors, AvxVnniDot, Tiles>>(spec, h, w, pool);
}

#pragma GCC pop_options

#else  // no AVX-VNNI build support

std::unique_ptr<QConvKernel> make_avx2_vnni_qconv(const QConvSpec& spec, int h, int w,
                                                  ThreadPool& pool) {
  return make_avx2_qconv(spec, h, w, pool);
}

#endif

}  // namespace ldn::core::nn::detail
