#include <algorithm>
#include <numbers>
#include <stdexcept>
#include <string>

#include "ldn/core/filters/classical.hpp"
#include "window.hpp"

namespace ldn::core::filters {

void DrorFilter::prepare(const RangeImageGeometry& geometry) {
  detail::require_geometry(geometry, "dror");
  if (params_.min_neighbours == 0 || !(params_.radius_multiplier > 0.0f) ||
      !(params_.azimuth_resolution_deg >= 0.0f) || !(params_.min_search_radius_m >= 0.0f))
    throw std::invalid_argument(
        "dror: radius_multiplier must be > 0, azimuth_resolution_deg >= 0 (0 = the sensor's), "
        "min_neighbours >= 1, min_search_radius_m >= 0");
  params_.window = detail::clamp_window(params_.window, geometry);
  alpha_deg_ = params_.azimuth_resolution_deg > 0.0f ? params_.azimuth_resolution_deg
                                                     : 360.0f / static_cast<float>(geometry.cols);
  geometry_ = geometry;
  prepared_ = true;
}

FilterStatus DrorFilter::filter(const RangeImage& current, const RangeImage* /*previous*/,
                                std::span<float> snow_score,
                                std::span<std::uint8_t> is_snow) noexcept {
  const FilterStatus status = detail::check_io(prepared_, geometry_, current, snow_score, is_snow);
  if (status != FilterStatus::kOk) return status;
  const float alpha = alpha_deg_ * std::numbers::pi_v<float> / 180.0f;
  const std::uint32_t k_min = params_.min_neighbours;
  for (std::uint32_t layer = 0; layer < geometry_.layers; ++layer) {
    for (std::uint32_t row = 0; row < geometry_.rows; ++row) {
      for (std::uint32_t col = 0; col < geometry_.cols; ++col) {
        const std::size_t p = current.index(layer, row, col);
        snow_score[p] = 0.0f;
        is_snow[p] = 0;
        const float range = current.range_m[p];
        if (!(range > 0.0f)) continue;
        const float radius =
            std::max(params_.min_search_radius_m, params_.radius_multiplier * range * alpha);
        const float radius2 = radius * radius;
        const std::uint32_t found = detail::count_neighbours_within(
            geometry_, params_.window, current, layer, row, col, p, radius2, k_min);
        snow_score[p] = 1.0f - static_cast<float>(found) / static_cast<float>(k_min);
        is_snow[p] = found < k_min ? 1 : 0;
      }
    }
  }
  return FilterStatus::kOk;
}

}  // namespace ldn::core::filters
