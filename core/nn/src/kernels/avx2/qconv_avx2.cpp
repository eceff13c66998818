// The int8 direct convolution (direct_qconv.hpp) on AVX2, bit-exact with the reference, in
// two forms chosen per layer when it is prepared:
// - 7-bit weights (every weight in -64..63, as quantize_conv makes them): AVX2's own byte dot
//   product, vpmaddubsw, whose int16 pair sums (at most 255 * 64 * 2 = 32 640) then cannot
//   saturate, widened and summed by vpmaddwd with ones: 32 multiply-adds in three
//   instructions, the weights packed as for VNNI ([8 output channels][4 input channels]).
// - any other weights: vpmaddubsw would saturate (255 * 127 * 2 does not fit in int16), so
//   the 4 broadcast input bytes of a group are split into two int16 pairs, channels (0, 2) and
//   (1, 3), and vpmaddwd multiplies each pair by int16 weights and adds the two products into
//   int32 lanes: exact, 16 multiply-adds per instruction. Weights are packed per group of 4
//   channels as two vectors: the (0, 2) pairs of the 8 output channels, then the (1, 3) pairs.

#include <algorithm>
#include <cstdint>
#include <cstring>
#include <stdexcept>
#include <vector>

#include "kernels/kernels.hpp"

#if defined(__x86_64__) && defined(__GNUC__) && !defined(__clang__)
#include <immintrin.h>
// As conv_avx2.cpp: AVX2 for this file's own code only.
#pragma GCC push_options
#pragma GCC target("avx2,fma")
#define LDN_QCONV_HAVE_AVX2 1
#elif defined(__x86_64__) && defined(__AVX2__) && defined(__FMA__)
#include <immintrin.h>
#define LDN_QCONV_HAVE_AVX2 1
#else
#define LDN_QCONV_HAVE_AVX2 0
#endif

#if LDN_QCONV_HAVE_AVX2
#include "kernels/avx2/simd_avx2.hpp"
#include "kernels/direct_qconv.hpp"
#endif

namespace ldn::core::nn::detail {

#if LDN_QCONV_HAVE_AVX2
namespace {

struct Avx2PairDot {
  static constexpr const char* kName = "avx2:int8";
  static constexpr Isa kIsa = Isa::kAvx2;
  using W = std::int16_t;
  static constexpr int kWeightsPerVector = 32;  // 8 output channels x 4 input channels
  static constexpr int kInputOffset = 0;        // the input bytes as they are
  struct WVec {
    __m256i even, odd;  ///< weights of input channels (0, 2) and (1, 3), per output lane
  };
  struct Operand {
    __m256i even, odd;  ///< input bytes 0 and 2, 1 and 3, as int16 pairs in every lane
  };

  static std::size_t packed_index(int lane, int k) noexcept {
    return static_cast<std::size_t>((k & 1) * 16 + lane * 2 + (k >> 1));
  }
  static WVec load_weights(const W* w) noexcept {
    return {_mm256_loadu_si256(reinterpret_cast<const __m256i*>(w)),
            _mm256_loadu_si256(reinterpret_cast<const __m256i*>(w + 16))};
  }
  static Operand operand(std::int32_t four) noexcept {
    const __m256i a = _mm256_set1_epi32(four);
    return {_mm256_and_si256(a, _mm256_set1_epi32(0x00FF00FF)), _mm256_srli_epi16(a, 8)};
  }
  static __m256i dot(__m256i acc, const Operand& a, const WVec& w) noexcept {
    return _mm256_add_epi32(_mm256_add_epi32(acc, _mm256_madd_epi16(a.even, w.even)),
                            _mm256_madd_epi16(a.odd, w.odd));
  }
};

struct Avx2ByteDot : Avx2ByteWeights {
  static constexpr const char* kName = "avx2:int8-7bit";
  static constexpr Isa kIsa = Isa::kAvx2;
  static __m256i dot(__m256i acc, Operand a, WVec w) noexcept {
    const __m256i pairs = _mm256_maddubs_epi16(a, w);  // exact for 7-bit weights
    return _mm256_add_epi32(acc, _mm256_madd_epi16(pairs, _mm256_set1_epi16(1)));
  }
};

}  // namespace

std::unique_ptr<QConvKernel> make_avx2_qconv(const QConvSpec& spec, int h, int w,
                                             ThreadPool& pool) {
  if (weights_fit_7_bits(spec)) {
    // 10 accumulators, 2 weight vectors, the operand, the ones and the pair sums.
    using Tiles = RegisterTiles<8, TileShape{2, 5}, TileShape{2, 5}, TileShape{1, 10}>;
    return std::make_unique<DirectQConv<Avx2Vectors, Avx2ByteDot, Tiles>>(spec, h, w, pool);
  }
  // 8 accumulators, 4 weight vectors and the two operand halves.
  using Tiles = RegisterTiles<8, TileShape{2, 4}, TileShape{2, 4}, TileShape{1, 8}>;
  return std::make_unique<DirectQConv<Avx2Vectors, Avx2PairDot, Tiles>>(spec, h, w, pool);
}

#pragma GCC pop_options

#else  // no AVX2 build support

std::unique_ptr<QConvKernel> make_avx2_qconv(const QConvSpec& spec, int h, int w,
                                             ThreadPool& pool) {
  return make_ref_qconv(spec, h, w, pool);
}

#endif

}  // namespace ldn::core::nn::detail
