#include "ldn/viz/render.hpp"

#include <algorithm>
#include <cmath>
#include <vector>

namespace ldn::viz {
namespace {

constexpr std::uint32_t kMinRangeImageHeight = 128;

// Draws `colour` over the row_scale image rows of range-image pixel (row, col).
void fill_cell(Image& image, std::uint32_t scale, std::uint32_t row, std::uint32_t col,
               Rgb colour) noexcept {
  for (std::uint32_t k = 0; k < scale; ++k) image.set(col, row * scale + k, colour);
}

}  // namespace

std::uint32_t row_scale(const RenderOptions& options, std::uint32_t rows) noexcept {
  if (options.row_scale > 0) return options.row_scale;
  if (rows == 0) return 1;
  return std::max<std::uint32_t>(1, (kMinRangeImageHeight + rows - 1) / rows);
}

Rgb kept_colour(float range_m, float max_range_m) noexcept {
  const float t = std::clamp(max_range_m > 0.0f ? range_m / max_range_m : 1.0f, 0.0f, 1.0f);
  // 255 near to 70 far: distinct from the black of an empty pixel at any range.
  const auto v = static_cast<std::uint8_t>(std::lround(255.0f - 185.0f * std::sqrt(t)));
  return {v, v, v};
}

Rgb snow_colour(float p_snow) noexcept {
  const float p = std::isnan(p_snow) ? 1.0f : std::clamp(p_snow, 0.0f, 1.0f);
  // r stays 255 while g <= 150 and b rises from 0: never r == g == b.
  return {255, static_cast<std::uint8_t>(std::lround(150.0f * (1.0f - p))),
          static_cast<std::uint8_t>(std::lround(40.0f + 215.0f * p))};
}

Image range_image(const core::RangeImage& frame, const RenderOptions& options) {
  return range_image(frame, {}, {}, options);
}

Image range_image(const core::RangeImage& frame, std::span<const std::uint8_t> removed,
                  std::span<const float> snow_prob, const RenderOptions& options) {
  const std::uint32_t rows = frame.rows(), cols = frame.cols();
  const std::uint32_t scale = row_scale(options, rows);
  Image image(cols, rows * scale);
  for (std::uint32_t r = 0; r < rows; ++r) {
    for (std::uint32_t c = 0; c < cols; ++c) {
      const std::size_t p = frame.index(0, r, c);
      if (!frame.valid(p)) continue;
      const bool gone = p < removed.size() && removed[p] != 0;
      const Rgb colour = !gone ? kept_colour(frame.range_m[p], options.max_range_m)
                               : snow_colour(p < snow_prob.size() ? snow_prob[p] : 1.0f);
      fill_cell(image, scale, r, c, colour);
    }
  }
  return image;
}

Image range_image_of_outcomes(std::uint32_t rows, std::uint32_t cols,
                              std::span<const Outcome> pixels, const RenderOptions& options) {
  const std::uint32_t scale = row_scale(options, rows);
  Image image(cols, rows * scale);
  for (std::uint32_t r = 0; r < rows; ++r) {
    for (std::uint32_t c = 0; c < cols; ++c) {
      const std::size_t p = static_cast<std::size_t>(r) * cols + c;
      if (p < pixels.size()) fill_cell(image, scale, r, c, colour_of(pixels[p]));
    }
  }
  return image;
}

Image bird_eye(std::span<const PlanPoint> points, const RenderOptions& options) {
  const float per_pixel = options.bev_metres_per_pixel > 0.0f ? options.bev_metres_per_pixel : 0.1f;
  const auto side = static_cast<std::uint32_t>(
      std::max(1.0f, std::round(2.0f * options.bev_half_extent_m / per_pixel)));
  Image image(side, side);
  for (const PlanPoint& pt : points) {
    // x forward is up, y left is left: the view of a map with the vehicle heading north.
    const float u = (options.bev_half_extent_m - pt.y_m) / per_pixel;
    const float v = (options.bev_half_extent_m - pt.x_m) / per_pixel;
    if (!(u >= 0.0f && v >= 0.0f && u < static_cast<float>(side) && v < static_cast<float>(side)))
      continue;
    image.set(static_cast<std::uint32_t>(u), static_cast<std::uint32_t>(v), pt.colour);
  }
  return image;
}

Image bird_eye(const core::RangeImage& frame, std::span<const std::uint8_t> removed,
               std::span<const float> snow_prob, const RenderOptions& options) {
  std::vector<PlanPoint> kept, gone;
  for (std::size_t p = 0; p < frame.range_m.size(); ++p) {
    if (!frame.valid(p)) continue;
    if (p < removed.size() && removed[p] != 0) {
      gone.push_back(
          {frame.x_m[p], frame.y_m[p], snow_colour(p < snow_prob.size() ? snow_prob[p] : 1.0f)});
    } else {
      kept.push_back(
          {frame.x_m[p], frame.y_m[p], kept_colour(frame.range_m[p], options.max_range_m)});
    }
  }
  kept.insert(kept.end(), gone.begin(), gone.end());  // snow on top: it is what the picture shows
  return bird_eye(kept, options);
}

}  // namespace ldn::viz
