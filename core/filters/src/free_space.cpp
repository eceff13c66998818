#include <algorithm>
#include <cmath>
#include <limits>
#include <stdexcept>

#include "ldn/core/filters/classical.hpp"
#include "window.hpp"

namespace ldn::core::filters {

void FreeSpaceFilter::prepare(const RangeImageGeometry& geometry) {
  detail::require_geometry(geometry, "freespace");
  if (!(params_.margin_m >= 0.0f) || !(params_.relative_margin >= 0.0f))
    throw std::invalid_argument("freespace: margin_m and relative_margin must be >= 0");
  params_.window = detail::clamp_window(params_.window, geometry);
  geometry_ = geometry;
  prepared_ = true;
}

FilterStatus FreeSpaceFilter::filter(const RangeImage& current, const RangeImage* previous,
                                     std::span<float> snow_score,
                                     std::span<std::uint8_t> is_snow) noexcept {
  const FilterStatus status = detail::check_io(prepared_, geometry_, current, snow_score, is_snow);
  if (status != FilterStatus::kOk) return status;
  if (previous != nullptr &&
      (previous->geometry() != geometry_ || previous->range_m.size() != geometry_.pixels()))
    return FilterStatus::kGeometryMismatch;
  std::fill(snow_score.begin(), snow_score.end(), 0.0f);
  std::fill(is_snow.begin(), is_snow.end(), std::uint8_t{0});
  if (previous == nullptr) return FilterStatus::kOk;
  const RangeImage& prev = *previous;
  for (std::uint32_t layer = 0; layer < geometry_.layers; ++layer) {
    for (std::uint32_t row = 0; row < geometry_.rows; ++row) {
      for (std::uint32_t col = 0; col < geometry_.cols; ++col) {
        const std::size_t p = current.index(layer, row, col);
        const float range = current.range_m[p];
        if (!(range > 0.0f)) continue;
        // The nearest surface the previous scan saw along this ray (and its neighbours).
        const bool farthest = params_.surface == PreviousSurface::kFarthest;
        float nearest = std::numeric_limits<float>::infinity();  // the reference surface
        float far = 0.0f;
        bool any_empty = false;
        const auto visit = [&](std::size_t q) {
          const float r = prev.range_m[q];
          if (r > 0.0f) {
            nearest = std::min(nearest, r);
            far = std::max(far, r);
          } else {
            any_empty = true;
          }
        };
        visit(p);
        detail::for_each_neighbour(geometry_, params_.window, layer, row, col, visit);
        if (any_empty && params_.empty_previous == EmptyPrevious::kVeto) continue;
        if (!std::isfinite(nearest)) {
          if (params_.empty_previous == EmptyPrevious::kFree) {
            snow_score[p] = 1.0f;
            is_snow[p] = 1;
          }
          continue;
        }
        if (farthest) nearest = far;
        const float margin = params_.margin_m + params_.relative_margin * nearest;
        const float gap = nearest - range;
        snow_score[p] = std::clamp(gap / nearest, 0.0f, 1.0f);
        is_snow[p] = gap > margin ? 1 : 0;
      }
    }
  }
  return FilterStatus::kOk;
}

void FreeSpaceDrorFilter::prepare(const RangeImageGeometry& geometry) {
  free_space_.prepare(geometry);
  dror_.prepare(geometry);
  score_.assign(geometry.pixels(), 0.0f);
  flag_.assign(geometry.pixels(), 0);
}

FilterStatus FreeSpaceDrorFilter::filter(const RangeImage& current, const RangeImage* previous,
                                         std::span<float> snow_score,
                                         std::span<std::uint8_t> is_snow) noexcept {
  if (score_.empty()) return FilterStatus::kNotPrepared;
  if (snow_score.size() != score_.size() || is_snow.size() != flag_.size())
    return FilterStatus::kOutputSizeMismatch;
  FilterStatus status = free_space_.filter(current, previous, snow_score, is_snow);
  if (status != FilterStatus::kOk) return status;
  status = dror_.filter(current, previous, score_, flag_);
  if (status != FilterStatus::kOk) return status;
  for (std::size_t p = 0; p < score_.size(); ++p) {
    snow_score[p] = std::min(snow_score[p], score_[p]);
    is_snow[p] = (is_snow[p] != 0 && flag_[p] != 0) ? 1 : 0;
  }
  return FilterStatus::kOk;
}

}  // namespace ldn::core::filters
