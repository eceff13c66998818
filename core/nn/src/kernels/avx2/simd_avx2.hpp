#pragma once
// AVX2 + FMA vectors for the generic kernels (direct_conv.hpp, direct_qconv.hpp,
// knn_vector.hpp): 8 float or int32 lanes. Include it inside an AVX2 target region, after <immintrin.h>.

#include <cstddef>
#include <cstdint>

#include "ldn/core/nn/isa.hpp"

namespace ldn::core::nn::detail {
namespace {

struct Avx2Vectors {
  static constexpr int kLanes = 8;
  static constexpr Isa kIsa = Isa::kAvx2;
  static constexpr const char* kConvName = "avx2:direct";
  using F = __m256;
  using I = __m256i;

  static F zero() noexcept { return _mm256_setzero_ps(); }
  static F load(const float* p) noexcept { return _mm256_loadu_ps(p); }
  static F broadcast(float v) noexcept { return _mm256_set1_ps(v); }
  static F fmadd(F a, F b, F c) noexcept { return _mm256_fmadd_ps(a, b, c); }
  static F add(F a, F b) noexcept { return _mm256_add_ps(a, b); }
  static F sub(F a, F b) noexcept { return _mm256_sub_ps(a, b); }
  static F mul(F a, F b) noexcept { return _mm256_mul_ps(a, b); }
  static F max(F a, F b) noexcept { return _mm256_max_ps(a, b); }
  static F min(F a, F b) noexcept { return _mm256_min_ps(a, b); }
  /// Lanes below `live` all ones: the mask of vmaskmov, which leaves the others' memory alone.
  static I first_lanes(int live) noexcept {
    return _mm256_cmpgt_epi32(_mm256_set1_epi32(live), _mm256_setr_epi32(0, 1, 2, 3, 4, 5, 6, 7));
  }
  static F load_first(const float* p, int live) noexcept {
    return live == kLanes ? _mm256_loadu_ps(p) : _mm256_maskload_ps(p, first_lanes(live));
  }
  static void store_first(float* p, F v, int live) noexcept {
    if (live == kLanes)
      _mm256_storeu_ps(p, v);
    else
      _mm256_maskstore_ps(p, first_lanes(live), v);
  }

  static F div(F a, F b) noexcept { return _mm256_div_ps(a, b); }
  static F fmsub(F a, F b, F c) noexcept { return _mm256_fmsub_ps(a, b, c); }
  static F sqrt(F a) noexcept { return _mm256_sqrt_ps(a); }
  static F abs(F a) noexcept { return _mm256_andnot_ps(_mm256_set1_ps(-0.0f), a); }
  static void store(float* p, F v) noexcept { _mm256_storeu_ps(p, v); }

  /// Compare results: all ones in the lanes where true.
  using M = __m256;
  static M less(F a, F b) noexcept { return _mm256_cmp_ps(a, b, _CMP_LT_OQ); }
  static M greater(F a, F b) noexcept { return _mm256_cmp_ps(a, b, _CMP_GT_OQ); }
  static F blend(F if_false, F if_true, M mask) noexcept {
    return _mm256_blendv_ps(if_false, if_true, mask);
  }
  static I select(I if_false, I if_true, M mask) noexcept {
    return _mm256_castps_si256(
        _mm256_blendv_ps(_mm256_castsi256_ps(if_false), _mm256_castsi256_ps(if_true), mask));
  }
  static F keep(M mask, F v) noexcept { return _mm256_and_ps(mask, v); }

  /// 8 pixels x 4 interleaved channels -> 4 planar vectors: a 4 x 4 transpose in each 128-bit
  /// half after pairing pixels (i, i + 4) in the halves.
  static void deinterleave4(const float* p, F (&out)[4]) noexcept {
    const __m256 a = _mm256_loadu_ps(p), b = _mm256_loadu_ps(p + 8);
    const __m256 e = _mm256_loadu_ps(p + 16), f = _mm256_loadu_ps(p + 24);
    // Halves: pixels (0, 4), (1, 5), (2, 6), (3, 7).
    const __m256 p04 = _mm256_permute2f128_ps(a, e, 0x20), p15 = _mm256_permute2f128_ps(a, e, 0x31);
    const __m256 p26 = _mm256_permute2f128_ps(b, f, 0x20), p37 = _mm256_permute2f128_ps(b, f, 0x31);
    const __m256d lo01 = _mm256_castps_pd(_mm256_unpacklo_ps(p04, p15));
    const __m256d hi01 = _mm256_castps_pd(_mm256_unpackhi_ps(p04, p15));
    const __m256d lo23 = _mm256_castps_pd(_mm256_unpacklo_ps(p26, p37));
    const __m256d hi23 = _mm256_castps_pd(_mm256_unpackhi_ps(p26, p37));
    out[0] = _mm256_castpd_ps(_mm256_unpacklo_pd(lo01, lo23));
    out[1] = _mm256_castpd_ps(_mm256_unpackhi_pd(lo01, lo23));
    out[2] = _mm256_castpd_ps(_mm256_unpacklo_pd(hi01, hi23));
    out[3] = _mm256_castpd_ps(_mm256_unpackhi_pd(hi01, hi23));
  }

  static I zero_i() noexcept { return _mm256_setzero_si256(); }
  static void store_i(std::int32_t* p, I v) noexcept {
    _mm256_storeu_si256(reinterpret_cast<__m256i*>(p), v);
  }
  static I load_i(const std::int32_t* p) noexcept {
    return _mm256_loadu_si256(reinterpret_cast<const __m256i*>(p));
  }
  static I broadcast_i(std::int32_t v) noexcept { return _mm256_set1_epi32(v); }
  static I sub_i(I a, I b) noexcept { return _mm256_sub_epi32(a, b); }
  static F to_float(I v) noexcept { return _mm256_cvtepi32_ps(v); }
  /// Exact for the integral floats of 0..255 it is given.
  static I to_int(F v) noexcept { return _mm256_cvtps_epi32(v); }
  /// `live` bytes at p, zero-extended to int32 lanes.
  static I load_first_u8(const std::uint8_t* p, int live) noexcept {
    std::uint64_t bytes = 0;
    if (live == kLanes)
      std::memcpy(&bytes, p, sizeof bytes);
    else
      std::memcpy(&bytes, p, static_cast<std::size_t>(live));
    return _mm256_cvtepu8_epi32(_mm_cvtsi64_si128(static_cast<long long>(bytes)));
  }
  /// The low byte of lanes < live, each lane in 0..255.
  static void store_first_u8(std::uint8_t* p, I v, int live) noexcept {
    const __m128i words =
        _mm_packus_epi32(_mm256_castsi256_si128(v), _mm256_extracti128_si256(v, 1));
    const std::uint64_t bytes =
        static_cast<std::uint64_t>(_mm_cvtsi128_si64(_mm_packus_epi16(words, words)));
    if (live == kLanes)
      std::memcpy(p, &bytes, sizeof bytes);
    else
      std::memcpy(p, &bytes, static_cast<std::size_t>(live));
  }
};

/// The signed-byte weights of the 8-lane int8 kernels whose dot product takes 4 unsigned input
/// bytes by 4 signed weight bytes per int32 lane (direct_qconv.hpp's `Dot` less dot(): kName,
/// kIsa and dot() come from the kernel, vpmaddubsw + vpmaddwd in qconv_avx2.cpp, AVX-VNNI's
/// vpdpbusd in qconv_avx2_vnni.cpp): a packed vector is [8 output channels][4 input channels].
struct Avx2ByteWeights {
  using W = std::int8_t;
  static constexpr int kWeightsPerVector = 32;  // 8 output channels x 4 input channels
  static constexpr int kInputOffset = 0;        // the input bytes as they are
  using WVec = __m256i;
  using Operand = __m256i;

  static std::size_t packed_index(int lane, int k) noexcept {
    return static_cast<std::size_t>(lane * 4 + k);
  }
  static WVec load_weights(const W* w) noexcept {
    return _mm256_loadu_si256(reinterpret_cast<const __m256i*>(w));
  }
  static Operand operand(std::int32_t four) noexcept { return _mm256_set1_epi32(four); }
};

}  // namespace
}  // namespace ldn::core::nn::detail
