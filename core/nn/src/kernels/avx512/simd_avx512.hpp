#pragma once
// AVX-512F vectors for the generic kernels (direct_conv.hpp, direct_qconv.hpp): 16 float or
// int32 lanes, partial vectors through lane masks. Include it inside an AVX-512 target
// region (avx512f, plus avx512bw/vl for the byte loads and stores), after <immintrin.h>.

#include "ldn/core/nn/isa.hpp"

namespace ldn::core::nn::detail {
namespace {

struct Avx512Vectors {
  static constexpr int kLanes = 16;
  static constexpr Isa kIsa = Isa::kAvx512;
  static constexpr const char* kConvName = "avx512:direct";
  using F = __m512;
  using I = __m512i;

  static __mmask16 first_lanes(int live) noexcept {
    return static_cast<__mmask16>(live >= kLanes ? 0xFFFFu : (1u << live) - 1u);
  }
  static F zero() noexcept { return _mm512_setzero_ps(); }
  static F load(const float* p) noexcept { return _mm512_loadu_ps(p); }
  static F broadcast(float v) noexcept { return _mm512_set1_ps(v); }
  static F fmadd(F a, F b, F c) noexcept { return _mm512_fmadd_ps(a, b, c); }
  static F add(F a, F b) noexcept { return _mm512_add_ps(a, b); }
  static F sub(F a, F b) noexcept { return _mm512_sub_ps(a, b); }
  static F mul(F a, F b) noexcept { return _mm512_mul_ps(a, b); }
  static F max(F a, F b) noexcept { return _mm512_max_ps(a, b); }
  static F min(F a, F b) noexcept { return _mm512_min_ps(a, b); }
  static F load_first(const float* p, int live) noexcept {
    return _mm512_maskz_loadu_ps(first_lanes(live), p);
  }
  static void store(float* p, F v) noexcept { _mm512_storeu_ps(p, v); }
  static void store_first(float* p, F v, int live) noexcept {
    _mm512_mask_storeu_ps(p, first_lanes(live), v);
  }

  static I zero_i() noexcept { return _mm512_setzero_si512(); }
  static I load_i(const std::int32_t* p) noexcept { return _mm512_loadu_si512(p); }
  static I broadcast_i(std::int32_t v) noexcept { return _mm512_set1_epi32(v); }
  static I sub_i(I a, I b) noexcept { return _mm512_sub_epi32(a, b); }
  static F to_float(I v) noexcept { return _mm512_cvtepi32_ps(v); }
  static I to_int(F v) noexcept { return _mm512_cvtps_epi32(v); }
  // The byte loads and stores need avx512bw/vl; only the int8 kernel's region has them.
  static I load_first_u8(const std::uint8_t* p, int live) noexcept {
    return _mm512_cvtepu8_epi32(_mm_maskz_loadu_epi8(first_lanes(live), p));
  }
  static void store_first_u8(std::uint8_t* p, I v, int live) noexcept {
    _mm_mask_storeu_epi8(p, first_lanes(live), _mm512_cvtepi32_epi8(v));
  }
  /// The low byte of all 16 lanes (each in 0..255), with AVX-512F alone.
  static void store_u8(std::uint8_t* p, I v) noexcept {
    _mm_storeu_si128(reinterpret_cast<__m128i*>(p), _mm512_cvtepi32_epi8(v));
  }
};

}  // namespace
}  // namespace ldn::core::nn::detail
