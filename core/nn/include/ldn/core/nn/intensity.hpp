#pragma once
/// @file intensity.hpp
/// @brief The intensity features an intensity-aware network reads (training/NETWORK.md §7).
///
/// Real falling snow returns almost always exactly 0 (98.7 % of the real-snow drive's flakes),
/// while the signs and poles right beside it return 10 and more: the features resolve the dim
/// end of the scale. Intensity is in the model's units, 0..255 (the drivers' reflectivity
/// byte); EngineConfig::intensity_scale takes a sensor's values there.

#include <algorithm>
#include <array>
#include <cmath>
#include <cstddef>

namespace ldn::core::nn {

inline constexpr int kIntensityFeatures = 4;
inline constexpr float kIntensityFullScale = 255.0f;
inline constexpr float kIntensityZeroBelow = 0.5f;  ///< "zero" flag: I < 0.5
inline constexpr float kIntensityDimBelow = 8.0f;   ///< "dim" flag: I < 8

namespace detail {
/// log1p(k) / log1p(255) for k = 0..255, computed once at start-up: drivers deliver whole
/// bytes, so the per-pixel logarithm is a table read.
extern const std::array<float, 256> kIntensityLog;
}  // namespace detail

/// The features of a return of intensity `intensity` (model units, >= 0):
/// log1p(min(I, 255)) / log1p(255), I < 0.5, I < 8, 1. A pixel without a return, or whose
/// intensity is unknown, has all four 0.
inline void intensity_features(float intensity, float out[kIntensityFeatures]) noexcept {
  const float i = std::clamp(intensity, 0.0f, kIntensityFullScale);
  const auto whole = static_cast<int>(i);
  out[0] = static_cast<float>(whole) == i ? detail::kIntensityLog[static_cast<std::size_t>(whole)]
                                          : std::log1p(i) / std::log1p(kIntensityFullScale);
  out[1] = i < kIntensityZeroBelow ? 1.0f : 0.0f;
  out[2] = i < kIntensityDimBelow ? 1.0f : 0.0f;
  out[3] = 1.0f;
}

}  // namespace ldn::core::nn
