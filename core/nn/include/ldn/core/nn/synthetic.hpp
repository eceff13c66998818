#pragma once
/// @file synthetic.hpp
/// @brief Deterministic, realistic-looking synthetic scans for benchmarks and tests.
///
/// HDL-64E-like geometry: elevation +3 deg (row 0) to -25 deg (last row), one rotation over the
/// columns; a ground plane 1.73 m below the sensor, a street of walls 7..27 m away, sky pixels
/// left empty, ~2 % random drop-outs and ~3 % near "snow" returns. `ego_shift_m` moves the
/// sensor forward along x (a second frame of a moving car).

#include <cstdint>

#include "ldn/core/nn/weights.hpp"
#include "ldn/core/range_image.hpp"

namespace ldn::core::nn {

/// Fills layer 0 of `image` (already allocated; any rows x cols). No allocation.
void synthetic_scan(RangeImage& image, float ego_shift_m, std::uint32_t seed) noexcept;

/// `weights` with int8 activation scales calibrated on `scans` synthetic scans of `geometry`
/// (a moving car): for benchmarks and tests with random weights. Real models are calibrated
/// on real scans by `lidar-denoise quantize`.
[[nodiscard]] Weights calibrate_on_synthetic_scans(const Weights& weights,
                                                   RangeImageGeometry geometry, int scans = 3);

}  // namespace ldn::core::nn
