#pragma once
/// @file decoded_sensor.hpp
/// @brief The simulation's model of a real sensor, measured from what the drivers decoded:
/// snow is then simulated on a real capture's own grid (`simulate --scene capture`).

#include <string>
#include <vector>

#include "ldn/core/range_image.hpp"
#include "ldn/drivers/decoder.hpp"
#include "ldn/drivers/velodyne/model.hpp"
#include "ldn/sim/sensor_model.hpp"

namespace ldn::sim {

/// Elevation of each row of a decoded frame: the median over the row's returns, so that the
/// model has the unit's real beams whatever the drivers decode. A row without returns takes
/// the decoder's table, and so does the whole frame when the measured rows are not strictly
/// descending (the model's rows must stay the decoder's rows).
/// @throw std::runtime_error when a row has neither returns nor a table entry.
[[nodiscard]] std::vector<float> decoded_row_elevations_rad(
    const core::RangeImage& frame, const std::vector<float>& decoder_table);

/// Azimuth where column 0 of a decoded frame starts, from the median azimuth of the first
/// column with returns. @throw std::runtime_error when the frame has no returns.
[[nodiscard]] double decoded_first_column_azimuth_rad(const core::RangeImage& frame);

/// The sim model whose range, intensity and beam characteristics stand for a decoded Velodyne
/// unit (HDL-32E has no model of its own; the VLP-16's matches it).
[[nodiscard]] SensorKind velodyne_characteristics(drivers::velodyne::Model model);

/// Ouster optical family from the product line ("OS-1-128", "OS0-32", "OS-2-128-U1").
/// @throw std::runtime_error for anything that is not an OS-0, OS-1 or OS-2.
[[nodiscard]] OusterFamily ouster_family(const std::string& prod_line);

/// The sensor model of a decoded sensor, on the decoder's grid: its kind's characteristics,
/// the beams, first column and rate measured from the decoded frame and the decoder.
/// @throw std::runtime_error for an unknown vendor or model, or a frame without returns.
[[nodiscard]] SensorModel decoded_sensor_model(const drivers::SensorInfo& info,
                                               const core::RangeImage& first_frame);

}  // namespace ldn::sim
