#include "ldn/core/range_image.hpp"

#include <algorithm>
#include <utility>

namespace ldn::core {

void RangeImage::allocate(const RangeImageGeometry& geometry) {
  geometry_ = geometry;
  const std::size_t pixels = geometry.pixels();
  range_m.assign(pixels, 0.0f);
  x_m.assign(pixels, 0.0f);
  y_m.assign(pixels, 0.0f);
  z_m.assign(pixels, 0.0f);
  intensity.assign(pixels, 0.0f);
  return_type.assign(pixels, ReturnType::kNone);
  time_offset_ns.assign(pixels, 0);
  column_time_ns.assign(geometry.cols, 0);
  column_valid.assign(geometry.cols, 0);
  info = FrameInfo{};
}

void RangeImage::clear() noexcept {
  std::fill(range_m.begin(), range_m.end(), 0.0f);
  std::fill(x_m.begin(), x_m.end(), 0.0f);
  std::fill(y_m.begin(), y_m.end(), 0.0f);
  std::fill(z_m.begin(), z_m.end(), 0.0f);
  std::fill(intensity.begin(), intensity.end(), 0.0f);
  std::fill(return_type.begin(), return_type.end(), ReturnType::kNone);
  std::fill(time_offset_ns.begin(), time_offset_ns.end(), 0u);
  clear_columns_and_info();
}

void RangeImage::clear_pixel_columns(std::uint32_t first_col, std::uint32_t last_col) noexcept {
  if (first_col >= last_col) return;
  const std::size_t n = last_col - first_col;
  const std::uint32_t lines = geometry_.layers * geometry_.rows;
  for (std::uint32_t line = 0; line < lines; ++line) {
    const std::size_t at = static_cast<std::size_t>(line) * geometry_.cols + first_col;
    std::fill_n(range_m.begin() + at, n, 0.0f);
    std::fill_n(x_m.begin() + at, n, 0.0f);
    std::fill_n(y_m.begin() + at, n, 0.0f);
    std::fill_n(z_m.begin() + at, n, 0.0f);
    std::fill_n(intensity.begin() + at, n, 0.0f);
    std::fill_n(return_type.begin() + at, n, ReturnType::kNone);
    std::fill_n(time_offset_ns.begin() + at, n, 0u);
  }
}

void RangeImage::clear_columns_and_info() noexcept {
  std::fill(column_time_ns.begin(), column_time_ns.end(), 0);
  std::fill(column_valid.begin(), column_valid.end(), 0);
  info = FrameInfo{};
}

void RangeImage::swap(RangeImage& other) noexcept {
  range_m.swap(other.range_m);
  x_m.swap(other.x_m);
  y_m.swap(other.y_m);
  z_m.swap(other.z_m);
  intensity.swap(other.intensity);
  return_type.swap(other.return_type);
  time_offset_ns.swap(other.time_offset_ns);
  column_time_ns.swap(other.column_time_ns);
  column_valid.swap(other.column_valid);
  std::swap(info, other.info);
  std::swap(geometry_, other.geometry_);
}

std::size_t RangeImage::count_valid() const noexcept {
  return static_cast<std::size_t>(
      std::count_if(range_m.begin(), range_m.end(), [](float r) { return r > 0.0f; }));
}

std::size_t RangeImage::count_valid(std::uint32_t layer) const noexcept {
  const auto view = layer_view(range_m, layer);
  return static_cast<std::size_t>(
      std::count_if(view.begin(), view.end(), [](float r) { return r > 0.0f; }));
}

std::uint32_t RangeImage::count_missing_columns() const noexcept {
  return static_cast<std::uint32_t>(
      std::count(column_valid.begin(), column_valid.end(), std::uint8_t{0}));
}

}  // namespace ldn::core
