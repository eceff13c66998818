#pragma once
/// @file cloud.hpp
/// @brief The point layout of the published sensor_msgs/PointCloud2 and how frames fill it.
///
/// One point is 28 bytes, little-endian:
///
///   offset  0 x          float32  metres, sensor frame
///   offset  4 y          float32
///   offset  8 z          float32
///   offset 12 intensity  float32  Velodyne intensity / Ouster reflectivity
///   offset 16 ring       uint16   range-image row, 0 = top beam
///   offset 18            2 bytes padding (zero) so that the next floats stay aligned
///   offset 20 t          float32  seconds since the frame start (header.stamp)
///   offset 24 snow_prob  float32  0..1 from the filter
///
/// Organized clouds keep the range-image grid: height = rows × layers (layer 0 rows first),
/// width = columns, and every pixel that is not selected (no return, or removed) has NaN x/y/z
/// with its other fields zero; is_dense = false. Dense clouds hold only the selected points:
/// height = 1, width = count, is_dense = true.

#include <cstddef>
#include <cstdint>
#include <span>

#include "ldn/core/range_image.hpp"
#include "ldn/rt/config.hpp"
#include "ldn/rt/filter.hpp"

namespace ldn::rt {

inline constexpr std::uint32_t kPointStep = 28;

/// One entry of the PointCloud2 field list (datatype uses the ROS PointField constants).
struct CloudField {
  const char* name;
  std::uint32_t offset;
  std::uint8_t datatype;
  std::uint32_t count;
};
inline constexpr std::uint8_t kPointFieldUint16 = 4;
inline constexpr std::uint8_t kPointFieldFloat32 = 7;
inline constexpr CloudField kCloudFields[] = {
    {"x", 0, kPointFieldFloat32, 1},          {"y", 4, kPointFieldFloat32, 1},
    {"z", 8, kPointFieldFloat32, 1},          {"intensity", 12, kPointFieldFloat32, 1},
    {"ring", 16, kPointFieldUint16, 1},       {"t", 20, kPointFieldFloat32, 1},
    {"snow_prob", 24, kPointFieldFloat32, 1},
};

/// Which points of a frame a cloud carries.
enum class CloudSelection : std::uint8_t {
  kKept,     ///< <prefix>/points: what the filter kept
  kAll,      ///< <prefix>/points_raw: every valid point, unfiltered
  kRemoved,  ///< <prefix>/points_snow: only what the filter removed
};

struct CloudShape {
  std::uint32_t height = 0;
  std::uint32_t width = 0;
  std::uint32_t points = 0;  ///< selected points (the valid ones, in both layouts)
  std::size_t bytes = 0;     ///< height × width × kPointStep
};

/// Bytes needed for the largest cloud of `geometry` (organized, every pixel).
[[nodiscard]] std::size_t max_cloud_bytes(const core::RangeImageGeometry& geometry) noexcept;

/// Writes the selected points of `frame` into `out` (which must hold max_cloud_bytes()).
/// noexcept and allocation-free; returns the shape written (bytes 0 if `out` is too small).
CloudShape fill_cloud(const core::RangeImage& frame, const FilterResult& result,
                      CloudSelection selection, CloudLayout layout,
                      std::span<std::uint8_t> out) noexcept;

}  // namespace ldn::rt
