#include "ldn/core/nn/projection.hpp"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <numbers>
#include <stdexcept>
#include <string>
#include <utility>

namespace ldn::core::nn {

namespace {

std::string degrees(float v) {
  char buf[32];
  std::snprintf(buf, sizeof buf, "%g", static_cast<double>(v));
  return buf;
}

}  // namespace

void validate_projection(const ProjectionConfig& config) {
  // Checked here, not at the cast: a NaN or infinite row is undefined behaviour in the
  // float-to-integer conversion of project().
  for (const auto& [name, value] : {std::pair{"fov_up_deg (--fov-up)", config.fov_up_deg},
                                    std::pair{"fov_down_deg (--fov-down)", config.fov_down_deg}})
    if (!std::isfinite(value) || std::fabs(value) > 90.0f)
      throw std::invalid_argument(std::string("projection: ") + name + " = " + degrees(value) +
                                  ": expected a finite elevation within [-90, 90] degrees");
  if (!(config.fov_up_deg > config.fov_down_deg))
    throw std::invalid_argument(
        "projection: fov_up_deg (--fov-up) = " + degrees(config.fov_up_deg) +
        " must be above fov_down_deg (--fov-down) = " + degrees(config.fov_down_deg));
  if (config.rows == 0 || config.rows > kMaxProjectionRows)
    throw std::invalid_argument("projection: rows (--height) = " + std::to_string(config.rows) +
                                ": expected 1.." + std::to_string(kMaxProjectionRows));
  if (config.cols == 0 || config.cols > kMaxProjectionCols)
    throw std::invalid_argument("projection: cols (--width) = " + std::to_string(config.cols) +
                                ": expected 1.." + std::to_string(kMaxProjectionCols));
  if (!config.ring_elevations_deg.empty()) {
    const auto& rings = config.ring_elevations_deg;
    if (rings.size() > config.rows)
      throw std::invalid_argument("projection: " + std::to_string(rings.size()) +
                                  " ring elevations for " + std::to_string(config.rows) +
                                  " rows: expected at most one per row");
    for (std::size_t i = 0; i < rings.size(); ++i) {
      if (!std::isfinite(rings[i]) || std::fabs(rings[i]) > 90.0f)
        throw std::invalid_argument("projection: ring " + std::to_string(i) + " elevation " +
                                    degrees(rings[i]) +
                                    ": expected a finite elevation within [-90, 90] degrees");
      if (i > 0 && !(rings[i] < rings[i - 1]))
        throw std::invalid_argument("projection: ring " + std::to_string(i) + " elevation " +
                                    degrees(rings[i]) + " is not below ring " +
                                    std::to_string(i - 1) + "'s " + degrees(rings[i - 1]) +
                                    " (rings are listed top first, each elevation once)");
    }
    if (!std::isfinite(config.ring_origin_height_m) ||
        std::fabs(config.ring_origin_height_m) > 10.0f)
      throw std::invalid_argument("projection: ring origin height " +
                                  degrees(config.ring_origin_height_m) +
                                  " m: expected a finite height within 10 m");
  }
  if (static_cast<std::size_t>(config.rows) * config.cols > kMaxProjectionPixels)
    throw std::invalid_argument("projection: " + std::to_string(config.rows) + " x " +
                                std::to_string(config.cols) + " pixels is more than " +
                                std::to_string(kMaxProjectionPixels));
}

SphericalProjector::SphericalProjector(const ProjectionConfig& config, std::size_t max_points)
    : config_(config) {
  validate_projection(config);
  fov_up_ = config.fov_up_deg / 180.0f * std::numbers::pi_v<float>;
  fov_down_ = config.fov_down_deg / 180.0f * std::numbers::pi_v<float>;
  fov_ = fov_up_ - fov_down_;
  const auto& rings = config.ring_elevations_deg;
  for (std::size_t i = 1; i < rings.size(); ++i)
    ring_boundaries_.push_back(0.5f * (rings[i - 1] + rings[i]) / 180.0f *
                               std::numbers::pi_v<float>);
  order_.reserve(max_points);
  depth_.resize(max_points);
}

std::uint32_t SphericalProjector::row_of(const Point& p, float range) const noexcept {
  if (!config_.ring_elevations_deg.empty()) {
    const float elevation =
        std::atan2(p.z - config_.ring_origin_height_m, std::sqrt(p.x * p.x + p.y * p.y));
    // Rows above the point's elevation: the boundaries at or above it.
    const auto above = std::partition_point(ring_boundaries_.begin(), ring_boundaries_.end(),
                                            [&](float b) { return b >= elevation; });
    return static_cast<std::uint32_t>(above - ring_boundaries_.begin());
  }
  const float h = static_cast<float>(config_.rows);
  const float pitch = std::asin(std::clamp(p.z / range, -1.0f, 1.0f));
  const float py = (1.0f - (pitch - fov_down_) / fov_) * h;
  return static_cast<std::uint32_t>(std::clamp(std::floor(py), 0.0f, h - 1.0f));
}

bool SphericalProjector::project(std::span<const Point> points, RangeImage& out) noexcept {
  return project(points, out, {});
}

bool SphericalProjector::project(std::span<const Point> points, RangeImage& out,
                                 std::span<std::int32_t> pixel_of_point) noexcept {
  if (out.rows() != config_.rows || out.cols() != config_.cols) return false;
  const bool report = !pixel_of_point.empty();
  if (report && pixel_of_point.size() != points.size()) return false;
  if (report) std::fill(pixel_of_point.begin(), pixel_of_point.end(), -1);
  out.clear();
  dropped_ = 0;
  order_.clear();
  const std::size_t n = std::min(points.size(), depth_.size());
  dropped_ += points.size() - n;
  for (std::size_t i = 0; i < n; ++i) {
    const Point& p = points[i];
    const float d = std::sqrt(p.x * p.x + p.y * p.y + p.z * p.z);
    if (!(d > 0.0f) || !std::isfinite(d)) {
      ++dropped_;
      continue;
    }
    depth_[i] = d;
    order_.push_back(static_cast<std::uint32_t>(i));  // within reserved capacity
  }
  // Farthest first: nearer points overwrite.
  std::sort(order_.begin(), order_.end(), [&](std::uint32_t a, std::uint32_t b) {
    return depth_[a] > depth_[b] || (depth_[a] == depth_[b] && a < b);
  });
  const float w = static_cast<float>(config_.cols);
  for (const std::uint32_t i : order_) {
    const Point& p = points[i];
    const float d = depth_[i];
    const float yaw = -std::atan2(p.y, p.x);
    const float px = 0.5f * (yaw / std::numbers::pi_v<float> + 1.0f) * w;
    const auto col = static_cast<std::uint32_t>(std::clamp(std::floor(px), 0.0f, w - 1.0f));
    const std::size_t pixel = out.index(0, row_of(p, d), col);
    out.set_pixel(pixel, d, p.x, p.y, p.z, p.intensity, ReturnType::kSingle, 0);
    if (report) pixel_of_point[i] = static_cast<std::int32_t>(pixel);
  }
  return true;
}

}  // namespace ldn::core::nn
