#pragma once
// AArch64 Advanced SIMD vectors for the generic kernels (direct_conv.hpp, direct_qconv.hpp,
// knn_vector.hpp): 4 float or int32 lanes. Besides the broadcast step every ISA has, NEON multiplies a vector by one lane of
// another (FMLA by element): each pixel then loads 4 input channels as one vector instead of
// 4 broadcasts (kLaneGroup, fma_by_lane). Advanced SIMD is part of the AArch64 baseline:
// include it after <arm_neon.h>, no target region needed.

#include <cstdint>
#include <cstring>

#include "ldn/core/nn/isa.hpp"

namespace ldn::core::nn::detail {
namespace {

struct NeonVectors {
  static constexpr int kLanes = 4;
  static constexpr Isa kIsa = Isa::kNeon;
  static constexpr const char* kConvName = "neon:direct";
  using F = float32x4_t;

  static F zero() noexcept { return vdupq_n_f32(0.0f); }
  static F load(const float* p) noexcept { return vld1q_f32(p); }
  static F broadcast(float v) noexcept { return vdupq_n_f32(v); }
  static F fmadd(F a, F b, F c) noexcept { return vfmaq_f32(c, a, b); }
  static F add(F a, F b) noexcept { return vaddq_f32(a, b); }
  static F sub(F a, F b) noexcept { return vsubq_f32(a, b); }
  static F mul(F a, F b) noexcept { return vmulq_f32(a, b); }
  static F max(F a, F b) noexcept { return vmaxq_f32(a, b); }
  static F min(F a, F b) noexcept { return vminq_f32(a, b); }
  static F div(F a, F b) noexcept { return vdivq_f32(a, b); }
  /// a * b - c, fused: -(c - a * b) is the same rounding.
  static F fmsub(F a, F b, F c) noexcept { return vnegq_f32(vfmsq_f32(c, a, b)); }
  static F sqrt(F a) noexcept { return vsqrtq_f32(a); }
  static F abs(F a) noexcept { return vabsq_f32(a); }
  static void store(float* p, F v) noexcept { vst1q_f32(p, v); }

  using I = int32x4_t;
  static I zero_i() noexcept { return vdupq_n_s32(0); }
  static I broadcast_i(std::int32_t v) noexcept { return vdupq_n_s32(v); }
  static void store_i(std::int32_t* p, I v) noexcept { vst1q_s32(p, v); }
  static I load_i(const std::int32_t* p) noexcept { return vld1q_s32(p); }
  static I sub_i(I a, I b) noexcept { return vsubq_s32(a, b); }
  static F to_float(I v) noexcept { return vcvtq_f32_s32(v); }
  /// Exact for the integral floats of 0..255 it is given.
  static I to_int(F v) noexcept { return vcvtq_s32_f32(v); }
  /// `live` bytes at p, zero-extended to int32 lanes.
  static I load_first_u8(const std::uint8_t* p, int live) noexcept {
    std::uint32_t bytes = 0;
    std::memcpy(&bytes, p, static_cast<std::size_t>(live));
    const uint16x4_t words = vget_low_u16(vmovl_u8(vcreate_u8(bytes)));
    return vreinterpretq_s32_u32(vmovl_u16(words));
  }
  /// The low byte of lanes < live, each lane in 0..255.
  static void store_first_u8(std::uint8_t* p, I v, int live) noexcept {
    const uint16x4_t words = vmovn_u32(vreinterpretq_u32_s32(v));
    const uint8x8_t narrow = vmovn_u16(vcombine_u16(words, words));
    const std::uint32_t bytes = vget_lane_u32(vreinterpret_u32_u8(narrow), 0);
    std::memcpy(p, &bytes, static_cast<std::size_t>(live));
  }

  /// Compare results: all ones in the lanes where true.
  using M = uint32x4_t;
  static M less(F a, F b) noexcept { return vcltq_f32(a, b); }
  static M greater(F a, F b) noexcept { return vcgtq_f32(a, b); }
  static F blend(F if_false, F if_true, M mask) noexcept {
    return vbslq_f32(mask, if_true, if_false);
  }
  static I select(I if_false, I if_true, M mask) noexcept {
    return vbslq_s32(mask, if_true, if_false);
  }
  static F keep(M mask, F v) noexcept {
    return vreinterpretq_f32_u32(vandq_u32(mask, vreinterpretq_u32_f32(v)));
  }
  /// 4 pixels x 4 interleaved channels -> 4 planar vectors (LD4).
  static void deinterleave4(const float* p, F (&out)[4]) noexcept {
    const float32x4x4_t planar = vld4q_f32(p);
    for (int ch = 0; ch < 4; ++ch) out[ch] = planar.val[ch];
  }

  static F load_first(const float* p, int live) noexcept {
    if (live == kLanes) return vld1q_f32(p);
    float lanes[kLanes] = {};
    for (int k = 0; k < live; ++k) lanes[k] = p[k];
    return vld1q_f32(lanes);
  }
  static void store_first(float* p, F v, int live) noexcept {
    if (live == kLanes) {
      vst1q_f32(p, v);
      return;
    }
    float lanes[kLanes];
    vst1q_f32(lanes, v);
    for (int k = 0; k < live; ++k) p[k] = lanes[k];
  }

  /// Input channels one fma_by_lane step takes.
  static constexpr int kLaneGroup = 4;
  /// acc[p][v] += w[c][v] * in[p][i + c] for the 4 channels c of the group: `wt` holds their
  /// packed weights one after the other, `step` floats apart.
  template <int V, int P>
  [[gnu::always_inline]] static void fma_by_lane(F (&acc)[P][V], const float* const (&in)[P], int i,
                                                 const float* wt, int step) noexcept {
    F a[P];
#pragma GCC unroll 16
    for (int p = 0; p < P; ++p) a[p] = vld1q_f32(in[p] + i);
    lane<V, P, 0>(acc, a, wt);
    lane<V, P, 1>(acc, a, wt + step);
    lane<V, P, 2>(acc, a, wt + 2 * step);
    lane<V, P, 3>(acc, a, wt + 3 * step);
  }

 private:
  // Inlined before the accumulators are split into registers: called out of line, or inlined
  // late, it leaves them in memory, loaded and stored around every input step.
  template <int V, int P, int Lane>
  [[gnu::always_inline]] static void lane(F (&acc)[P][V], const F (&a)[P],
                                          const float* wt) noexcept {
#pragma GCC unroll 4
    for (int v = 0; v < V; ++v) {
      const F wv = vld1q_f32(wt + v * kLanes);
#pragma GCC unroll 16
      for (int p = 0; p < P; ++p) acc[p][v] = vfmaq_laneq_f32(acc[p][v], wv, a[p], Lane);
    }
  }
};

}  // namespace
}  // namespace ldn::core::nn::detail
