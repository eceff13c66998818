#pragma once
/// @file projection.hpp
/// @brief The paper's spherical projection of an unordered point list into a range image, or
/// a projection with the sensor's ring table (one row per ring).
///
/// As the reference loader (RangeNet++ LaserScan): yaw = -atan2(y, x), pitch = asin(z / r),
/// column = floor(0.5 * (yaw / pi + 1) * W), row = floor((1 - (pitch - fov_down) / fov) * H)
/// with fov = fov_up - fov_down,
/// both clamped to the image; points are drawn farthest first so the nearest one wins a pixel.
/// Buffers are sized at construction; project() allocates nothing. Not thread-safe.

#include <cstddef>
#include <cstdint>
#include <span>
#include <vector>

#include "ldn/core/range_image.hpp"

namespace ldn::core::nn {

struct Point {
  float x = 0, y = 0, z = 0, intensity = 0;
};

struct ProjectionConfig {
  float fov_up_deg = 3.0f;
  float fov_down_deg = -25.0f;
  std::uint32_t rows = 64;
  std::uint32_t cols = 2048;
  /// The sensor's ring table: when not empty, one row per ring (rows below the last ring, if
  /// any, stay empty; fov_up/fov_down are unused) and a point goes to the row of the ring
  /// nearest to its elevation seen from ring_origin_height_m above the origin, the rings'
  /// common apex. Descending: row 0 is the top ring.
  std::vector<float> ring_elevations_deg;
  float ring_origin_height_m = 0.0f;
};

/// Largest image a projection may ask for (rows, columns, and pixels per layer).
inline constexpr std::uint32_t kMaxProjectionRows = 4096;
inline constexpr std::uint32_t kMaxProjectionCols = 65536;
inline constexpr std::size_t kMaxProjectionPixels = std::size_t{1} << 24;

/// Checks `config`: fov_up_deg and fov_down_deg finite, within [-90, 90] degrees, up above
/// down; 1..kMaxProjectionRows rows, 1..kMaxProjectionCols columns, at most
/// kMaxProjectionPixels pixels; a ring table with at most one finite elevation within
/// [-90, 90] per row, strictly descending, and a finite apex height within 10 m. Throws
/// std::invalid_argument naming the value otherwise.
void validate_projection(const ProjectionConfig& config);

class SphericalProjector {
 public:
  /// Throws std::invalid_argument for a configuration validate_projection() rejects.
  SphericalProjector(const ProjectionConfig& config, std::size_t max_points);

  /// Clears `out` and draws `points` into layer 0. `out` must already have geometry
  /// rows x cols (returns false otherwise). Points past max_points, with zero or non-finite
  /// range, are skipped and counted in dropped().
  [[nodiscard]] bool project(std::span<const Point> points, RangeImage& out) noexcept;
  /// As above, and also reports where each point landed: pixel_of_point[i] is the layer-0
  /// pixel index of points[i] (also for a point that lost its pixel to a nearer one), or -1 for
  /// a dropped point. An empty span skips the report; otherwise it must hold points.size()
  /// entries (returns false, drawing nothing, when it does not).
  [[nodiscard]] bool project(std::span<const Point> points, RangeImage& out,
                             std::span<std::int32_t> pixel_of_point) noexcept;
  [[nodiscard]] std::size_t dropped() const noexcept { return dropped_; }
  /// The row a point at `range` (> 0) from the origin goes to.
  [[nodiscard]] std::uint32_t row_of(const Point& p, float range) const noexcept;

 private:
  ProjectionConfig config_;
  float fov_up_ = 0, fov_down_ = 0, fov_ = 0;
  /// Ring table: the elevations (radians) halfway between consecutive rings, descending.
  std::vector<float> ring_boundaries_;
  std::vector<std::uint32_t> order_;
  std::vector<float> depth_;
  std::size_t dropped_ = 0;
};

}  // namespace ldn::core::nn
