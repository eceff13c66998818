#include "ldn/core/nn/intensity.hpp"

#include <algorithm>
#include <array>
#include <cmath>

namespace ldn::core::nn {

namespace {

// Drivers deliver whole bytes: their logarithms come from a table, exactly as computed.
const std::array<float, 256>& log_table() {
  static const std::array<float, 256> table = [] {
    std::array<float, 256> t{};
    for (int k = 0; k < 256; ++k)
      t[k] = std::log1p(static_cast<float>(k)) / std::log1p(kIntensityFullScale);
    return t;
  }();
  return table;
}

}  // namespace

void intensity_features(float intensity, float out[kIntensityFeatures]) noexcept {
  const float i = std::clamp(intensity, 0.0f, kIntensityFullScale);
  const auto whole = static_cast<int>(i);
  out[0] = static_cast<float>(whole) == i ? log_table()[whole]
                                          : std::log1p(i) / std::log1p(kIntensityFullScale);
  out[1] = i < kIntensityZeroBelow ? 1.0f : 0.0f;
  out[2] = i < kIntensityDimBelow ? 1.0f : 0.0f;
  out[3] = 1.0f;
}

}  // namespace ldn::core::nn
