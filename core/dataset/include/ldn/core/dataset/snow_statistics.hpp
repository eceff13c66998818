#pragma once
/// @file snow_statistics.hpp
/// @brief What the snow of a set of labelled scans looks like: how clustered it is, where it is
/// (range, height, elevation) and how bright. The yardstick that tells real snow
/// (the statistics of real labelled snow, WADS, that `lidar-denoise snow-stats` measures) from a simulation's; it works the same on real
/// labelled scans and on simulated ones.
///
/// Definitions (every radius metric, in 3D, within one scan; "another point" excludes the point
/// itself but counts an exact duplicate, e.g. the other return of a dual-return pair):
/// - neighbour shares: snow points with another snow point within 0.5 m / 0.2 m;
/// - majority: snow points whose 5 nearest other points (any class) include at least 3 snow;
/// - isolated: snow points with no other point at all (any class) within 0.5 m;
/// - range and height: percentiles of the snow points' range and z (sensor frame), linear
///   interpolation between order statistics (numpy's default);
/// - elevation bands: share of snow among all points with elevation below -6 deg,
///   [-6, -2), [-2, +2) and from +2 deg up;
/// - intensity: share of snow points whose intensity is exactly 0, and the largest.
/// Neighbour queries use a uniform voxel hash grid (0.5 m cells) per scan. Offline code: it
/// allocates; thread-safety: one accumulator per thread.

#include <array>
#include <cstddef>
#include <cstdint>
#include <span>
#include <vector>

#include "ldn/core/dataset/kitti.hpp"

namespace ldn::core::dataset {

/// One elevation band of SnowStatistics.
struct ElevationBand {
  double low_deg = 0.0;   ///< inclusive (-inf for the lowest band)
  double high_deg = 0.0;  ///< exclusive (+inf for the highest band)
  std::size_t points = 0;
  std::size_t snow_points = 0;
  [[nodiscard]] double snow_share() const noexcept {
    return points == 0 ? 0.0 : static_cast<double>(snow_points) / static_cast<double>(points);
  }
};

/// The statistics of SnowStatisticsAccumulator (see the file comment). Shares are in [0, 1];
/// everything about snow is 0 when there is no snow point.
struct SnowStatistics {
  static constexpr std::array<double, 6> kRangePercentiles = {5, 25, 50, 75, 95, 99};
  static constexpr std::array<double, 3> kHeightPercentiles = {5, 50, 95};

  std::size_t scans = 0;
  std::size_t points = 0;
  std::size_t snow_points = 0;
  double snow_within_0_5m = 0.0;
  double snow_within_0_2m = 0.0;
  double nearest_five_mostly_snow = 0.0;
  double isolated_0_5m = 0.0;
  std::array<double, 6> range_m{};   ///< at kRangePercentiles
  std::array<double, 3> height_m{};  ///< z at kHeightPercentiles
  std::array<ElevationBand, 4> bands{};
  double intensity_zero = 0.0;
  double intensity_max = 0.0;

  [[nodiscard]] double snow_share() const noexcept {
    return points == 0 ? 0.0 : static_cast<double>(snow_points) / static_cast<double>(points);
  }
};

/// Collects scans one at a time; result() can be called at any point.
class SnowStatisticsAccumulator {
 public:
  /// Adds one scan; `is_snow` has one entry per point (non-zero = snow).
  /// @throw std::invalid_argument when the sizes differ.
  void add_scan(std::span<const Point> points, std::span<const std::uint8_t> is_snow);
  /// Adds one labelled scan: snow is the semantic class `snow_label` (lower 16 bits).
  /// @throw std::invalid_argument when the sizes differ.
  void add_scan(std::span<const Point> points, std::span<const std::uint32_t> labels,
                std::uint16_t snow_label);

  [[nodiscard]] SnowStatistics result() const;

 private:
  std::size_t scans_ = 0, points_ = 0, snow_ = 0;
  std::size_t within_0_5_ = 0, within_0_2_ = 0, mostly_snow_ = 0, isolated_ = 0;
  std::size_t intensity_zero_ = 0;
  double intensity_max_ = 0.0;
  std::array<std::size_t, 4> band_points_{}, band_snow_{};
  std::vector<double> ranges_, heights_;
};

}  // namespace ldn::core::dataset
