// The int8 direct convolution (direct_qconv.hpp) on AVX-512 VNNI, bit-exact with the
// reference. vpdpbusd multiplies 4 unsigned activation bytes by 4 signed weight bytes and adds
// the four products to one int32 lane, exactly: so a packed weight vector is [16 output
// channels][4 input channels] bytes and one (tap, group of 4 input channels) step is one
// instruction per accumulator.

#include <algorithm>
#include <cstdint>
#include <cstring>
#include <stdexcept>
#include <vector>

#include "kernels/kernels.hpp"

#if defined(__x86_64__) && defined(__GNUC__) && !defined(__clang__)
#include <immintrin.h>
// As conv_avx512.cpp: AVX-512 for this file's own code only.
#pragma GCC push_options
#pragma GCC target("avx512f,avx512bw,avx512vl,avx512vnni,fma")
#define LDN_QCONV_HAVE_VNNI 1
#elif defined(__x86_64__) && defined(__AVX512VNNI__) && defined(__AVX512BW__)
#include <immintrin.h>
#define LDN_QCONV_HAVE_VNNI 1
#else
#define LDN_QCONV_HAVE_VNNI 0
#endif

#if LDN_QCONV_HAVE_VNNI
#include "kernels/avx512/simd_avx512.hpp"
#include "kernels/direct_qconv.hpp"
#endif

namespace ldn::core::nn::detail {

#if LDN_QCONV_HAVE_VNNI
namespace {

struct VnniDot {
  static constexpr const char* kName = "avx512:vnni-int8";
  static constexpr Isa kIsa = Isa::kAvx512Vnni;
  using W = std::int8_t;
  static constexpr int kWeightsPerVector = 64;  // 16 output channels x 4 input channels
  static constexpr int kInputOffset = 0;        // the input bytes as they are
  using WVec = __m512i;
  using Operand = __m512i;

  static std::size_t packed_index(int lane, int k) noexcept {
    return static_cast<std::size_t>(lane * 4 + k);
  }
  static WVec load_weights(const W* w) noexcept { return _mm512_loadu_si512(w); }
  static Operand operand(std::int32_t four) noexcept { return _mm512_set1_epi32(four); }
  static __m512i dot(__m512i acc, Operand a, WVec w) noexcept {
    return _mm512_dpbusd_epi32(acc, a, w);
  }
};

}  // namespace

std::unique_ptr<QConvKernel> make_vnni_qconv(const QConvSpec& spec, int h, int w,
                                             ThreadPool& pool) {
  using Tiles = RegisterTiles<16, TileShape{4, 6}, TileShape{2, 12}, TileShape{1, 14}>;
  return std::make_unique<DirectQConv<Avx512Vectors, VnniDot, Tiles>>(spec, h, w, pool);
}

#pragma GCC pop_options

#else  // no VNNI build support

std::unique_ptr<QConvKernel> make_vnni_qconv(const QConvSpec& spec, int h, int w,
                                             ThreadPool& pool) {
  return make_ref_qconv(spec, h, w, pool);
}

#endif

}  // namespace ldn::core::nn::detail
