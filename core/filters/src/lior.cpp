#include <stdexcept>

#include "ldn/core/filters/classical.hpp"
#include "window.hpp"

namespace ldn::core::filters {

void LiorFilter::prepare(const RangeImageGeometry& geometry) {
  detail::require_geometry(geometry, "lior");
  if (params_.min_neighbours == 0 || !(params_.search_radius_m > 0.0f) ||
      !(params_.detection_range_m > 0.0f))
    throw std::invalid_argument(
        "lior: search_radius_m and detection_range_m must be > 0, min_neighbours >= 1");
  params_.window = detail::clamp_window(params_.window, geometry);
  geometry_ = geometry;
  prepared_ = true;
}

FilterStatus LiorFilter::filter(const RangeImage& current, const RangeImage* /*previous*/,
                                std::span<float> snow_score,
                                std::span<std::uint8_t> is_snow) noexcept {
  const FilterStatus status = detail::check_io(prepared_, geometry_, current, snow_score, is_snow);
  if (status != FilterStatus::kOk) return status;
  const float radius2 = params_.search_radius_m * params_.search_radius_m;
  const std::uint32_t k_min = params_.min_neighbours;
  for (std::uint32_t layer = 0; layer < geometry_.layers; ++layer) {
    for (std::uint32_t row = 0; row < geometry_.rows; ++row) {
      for (std::uint32_t col = 0; col < geometry_.cols; ++col) {
        const std::size_t p = current.index(layer, row, col);
        snow_score[p] = 0.0f;
        is_snow[p] = 0;
        const float range = current.range_m[p];
        if (!(range > 0.0f)) continue;
        // Stage 1: only dim, near returns can be snow.
        if (!(current.intensity[p] < params_.intensity_threshold) ||
            !(range < params_.detection_range_m))
          continue;
        // Stage 2: a dim return with dense neighbours is a dark surface, not a flake.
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
