#pragma once
/// @file intensity.hpp
/// @brief The intensity features an intensity-aware network reads (training/NETWORK.md §7).
///
/// Real falling snow returns almost always exactly 0 (98.7 % of the real-snow drive's flakes),
/// while the signs and poles right beside it return 10 and more: the features resolve the dim
/// end of the scale. Intensity is in the model's units, 0..255 (the drivers' reflectivity
/// byte); EngineConfig::intensity_scale takes a sensor's values there.

namespace ldn::core::nn {

inline constexpr int kIntensityFeatures = 4;
inline constexpr float kIntensityFullScale = 255.0f;
inline constexpr float kIntensityZeroBelow = 0.5f;  ///< "zero" flag: I < 0.5
inline constexpr float kIntensityDimBelow = 8.0f;   ///< "dim" flag: I < 8

/// The features of a return of intensity `intensity` (model units, >= 0):
/// log1p(min(I, 255)) / log1p(255), I < 0.5, I < 8, 1. A pixel without a return, or whose
/// intensity is unknown, has all four 0.
void intensity_features(float intensity, float out[kIntensityFeatures]) noexcept;

}  // namespace ldn::core::nn
