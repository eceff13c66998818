#pragma once
/// @file rings.hpp
/// @brief A sensor's ring table and column count, derived from its scans alone.
///
/// A rotating LiDAR's lasers (rings) sit at fixed elevations, usually not uniformly spaced, so
/// a uniform field-of-view projection puts several rings into one row and leaves others empty.
/// derive_ring_table() clusters the points' elevation angles into rings (peaks of the
/// elevation histogram separated by clear valleys); the rings are seen from a common apex at
/// origin_height_m above the scan's origin, the height that makes the histogram sharpest (about
/// 0 for most sensors; the HDL-64E's upper lasers sit about 0.2 m above its origin, which smears
/// every ring by 0.2 m / range). derive_columns() takes the column count from the azimuth step
/// between consecutive firings of one ring.
/// Offline code: allocates, throws std::runtime_error when the data show no ring structure.

#include <cstddef>
#include <cstdint>
#include <span>
#include <vector>

#include "ldn/core/nn/projection.hpp"

namespace ldn::core::dataset {

struct RingTable {
  std::vector<float> elevations_deg;  ///< one per ring, descending (row 0 = top ring)
  float origin_height_m = 0.0f;       ///< the rings' apex above the points' origin
  std::size_t points = 0;             ///< points the table was derived from
};

/// The rings of the sensor that took `points` (one or more scans of it). Clusters with fewer
/// than 1/50 of the points of the ring that holds the median point are taken for stray returns
/// and left out (their points go to the nearest ring). Throws std::runtime_error for fewer than 1000 points with a range of
/// at least 1 m, or fewer than 2 rings.
[[nodiscard]] RingTable derive_ring_table(std::span<const nn::Point> points);

/// `projection` with its rows set to `table`: one row per ring.
[[nodiscard]] nn::ProjectionConfig with_rings(nn::ProjectionConfig projection,
                                              const RingTable& table);

/// The column count of one rotation of the scan `points`: 360 degrees over the median azimuth
/// step between consecutive points of a row of `projection` (steps under 0.001 degrees, i.e. the second
/// return of a firing, are skipped), rounded to an even number. Throws std::runtime_error
/// when no row holds two points at different azimuths.
[[nodiscard]] std::uint32_t derive_columns(std::span<const nn::Point> points,
                                           const nn::ProjectionConfig& projection);

}  // namespace ldn::core::dataset
