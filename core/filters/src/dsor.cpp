#include <algorithm>
#include <array>
#include <cmath>
#include <stdexcept>

#include "ldn/core/filters/classical.hpp"
#include "window.hpp"

namespace ldn::core::filters {

void DsorFilter::prepare(const RangeImageGeometry& geometry) {
  detail::require_geometry(geometry, "dsor");
  if (params_.neighbours == 0 || params_.neighbours > DsorParams::kMaxNeighbours)
    throw std::invalid_argument("dsor: neighbours must be in [1, 32]");
  if (!(params_.range_multiplier > 0.0f) || !std::isfinite(params_.std_multiplier))
    throw std::invalid_argument("dsor: range_multiplier must be > 0 and std_multiplier finite");
  params_.window = detail::clamp_window(params_.window, geometry);
  geometry_ = geometry;
  mean_distance_.assign(geometry.pixels(), -1.0f);
  prepared_ = true;
}

FilterStatus DsorFilter::filter(const RangeImage& current, const RangeImage* /*previous*/,
                                std::span<float> snow_score,
                                std::span<std::uint8_t> is_snow) noexcept {
  const FilterStatus status = detail::check_io(prepared_, geometry_, current, snow_score, is_snow);
  if (status != FilterStatus::kOk) return status;
  const std::uint32_t k = params_.neighbours;
  // Pass 1: mean distance to the k nearest neighbours in the window, and its scan statistics.
  double sum = 0.0, sum2 = 0.0;
  std::size_t counted = 0;
  std::array<float, DsorParams::kMaxNeighbours> best{};  // ascending squared distances
  for (std::uint32_t layer = 0; layer < geometry_.layers; ++layer) {
    for (std::uint32_t row = 0; row < geometry_.rows; ++row) {
      for (std::uint32_t col = 0; col < geometry_.cols; ++col) {
        const std::size_t p = current.index(layer, row, col);
        mean_distance_[p] = -1.0f;
        if (!(current.range_m[p] > 0.0f)) continue;
        std::uint32_t n = 0;
        detail::for_each_neighbour(geometry_, params_.window, layer, row, col, [&](std::size_t q) {
          if (!(current.range_m[q] > 0.0f)) return;
          const float d2 = detail::squared_distance(current, p, q);
          if (n == k && d2 >= best[k - 1]) return;
          std::uint32_t i = n < k ? n++ : k - 1;
          while (i > 0 && best[i - 1] > d2) {
            best[i] = best[i - 1];
            --i;
          }
          best[i] = d2;
        });
        if (n < k) continue;
        float mean = 0.0f;
        for (std::uint32_t i = 0; i < k; ++i) mean += std::sqrt(best[i]);
        mean /= static_cast<float>(k);
        mean_distance_[p] = mean;
        sum += mean;
        sum2 += static_cast<double>(mean) * mean;
        ++counted;
      }
    }
  }
  double mu = 0.0, sigma = 0.0;
  if (counted > 0) {
    mu = sum / static_cast<double>(counted);
    sigma = std::sqrt(std::max(0.0, sum2 / static_cast<double>(counted) - mu * mu));
  }
  const auto global_threshold = static_cast<float>(mu + params_.std_multiplier * sigma);
  // Pass 2: the range-dependent threshold.
  for (std::size_t p = 0; p < geometry_.pixels(); ++p) {
    snow_score[p] = 0.0f;
    is_snow[p] = 0;
    const float range = current.range_m[p];
    if (!(range > 0.0f)) continue;
    const float mean = mean_distance_[p];
    if (mean < 0.0f) {
      snow_score[p] = 1.0f;
      is_snow[p] = 1;
      continue;
    }
    const float dynamic_threshold = global_threshold * params_.range_multiplier * range;
    is_snow[p] = mean > dynamic_threshold ? 1 : 0;
    snow_score[p] = dynamic_threshold > 0.0f ? std::min(1.0f, mean / (2.0f * dynamic_threshold))
                                             : 1.0f;
  }
  return FilterStatus::kOk;
}

}  // namespace ldn::core::filters
