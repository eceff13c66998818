#pragma once
// Branch-free float functions for the engine's per-pixel loops: unlike libm's they inline
// and vectorise, which matters where they run for every pixel of every frame.

#include <cstdint>
#include <cstring>

namespace ldn::core::nn::detail {

/// atan2(y, x) for y >= 0, x >= 0 (both arguments are squares or norms here), atan2(0, 0) = 0.
/// Branch-free so the 9-neighbour loop vectorises; libm's atan2f made the kNN stage ~10x
/// slower. t = lo / hi in [0, 1]; above tan(pi/8) it is reduced by atan(t) = pi/4 +
/// atan((lo - hi) / (lo + hi)), so either way it takes one division (the two divisions of
/// t and then (t - 1) / (t + 1) were a fifth of the kNN block's time); the odd polynomial is
/// the classic single-precision minimax one (max error ~2e-7 against libm, checked by
/// NnKernels.FirstQuadrantAtan2MatchesLibm).
inline float atan2_nonneg(float y, float x) noexcept {
  constexpr float kPi4 = 0.785398163397448f, kPi2 = 1.570796326794897f;
  const float hi = x > y ? x : y;
  const float lo = x > y ? y : x;
  const bool big = lo > 0.414213562373095f * hi;
  const float num = big ? lo - hi : lo;
  const float den = big ? lo + hi : hi;
  const float z = hi > 0.0f ? num / den : 0.0f;
  const float z2 = z * z;
  float p = 8.05374449538e-2f;
  p = p * z2 - 1.38776856032e-1f;
  p = p * z2 + 1.99777106478e-1f;
  p = p * z2 - 3.33329491539e-1f;
  float r = p * z2 * z + z;
  r = big ? r + kPi4 : r;
  return y > x ? kPi2 - r : r;
}

/// e^x for x <= 0 (softmax after subtracting the maximum); 0 below -87.3 (where e^x would
/// become denormal). Cephes' single-precision polynomial after reduction by ln 2: within
/// 2 ulp of libm (checked by NnKernels.ExpOfNonPositiveMatchesLibm). NaN gives 0 and x > 0
/// gives 1: logits of an overflowed network must not reach the float-to-integer conversion,
/// where NaN or a large n is undefined behaviour.
inline float exp_nonpositive(float x) noexcept {
  constexpr float kLog2e = 1.44269504088896341f, kLn2Hi = 0.693359375f, kLn2Lo = -2.12194440e-4f;
  constexpr float kRound = 12582912.0f;   // 1.5 * 2^23: adding it rounds to an integer
  const bool underflow = !(x >= -87.3f);  // NaN included
  x = underflow ? -87.3f : (x > 0.0f ? 0.0f : x);
  const float n = (x * kLog2e + kRound) - kRound;
  const float r = (x - n * kLn2Hi) - n * kLn2Lo;
  float p = 1.9875691500e-4f;
  p = p * r + 1.3981999507e-3f;
  p = p * r + 8.3334519073e-3f;
  p = p * r + 4.1665795894e-2f;
  p = p * r + 1.6666665459e-1f;
  p = p * r + 5.0000001201e-1f;
  const float y = p * (r * r) + r + 1.0f;
  const std::int32_t bits = (static_cast<std::int32_t>(n) + 127) << 23;  // 2^n, n >= -126
  float scale;
  std::memcpy(&scale, &bits, sizeof scale);
  return underflow ? 0.0f : y * scale;
}

}  // namespace ldn::core::nn::detail
