// The sim sensor model of a decoded real sensor (decoded_sensor.hpp).

#include "ldn/sim/decoded_sensor.hpp"

#include <algorithm>
#include <cmath>
#include <functional>
#include <stdexcept>
#include <string_view>

#include "ldn/sim/geometry.hpp"

namespace ldn::sim {
namespace {

namespace velodyne = drivers::velodyne;

/// Middle value of `values` (reordered); `values` must not be empty.
float median(std::vector<float>& values) {
  const auto middle = values.begin() + static_cast<std::ptrdiff_t>(values.size() / 2);
  std::nth_element(values.begin(), middle, values.end());
  return *middle;
}

}  // namespace

/// Elevation of each row of a decoded frame: the median over the row's returns, so that the
/// model has the unit's real beams whatever the drivers decode. A row without returns takes the
/// decoder's table, and so does the whole frame when the measured rows are not strictly
/// descending (the model's rows must stay the decoder's rows).
std::vector<float> decoded_row_elevations_rad(const core::RangeImage& frame,
                                              const std::vector<float>& decoder_table) {
  std::vector<float> elevations(frame.rows());
  std::vector<float> row_values;
  for (std::uint32_t r = 0; r < frame.rows(); ++r) {
    row_values.clear();
    for (std::uint32_t c = 0; c < frame.cols(); ++c) {
      const std::size_t p = frame.index(0, r, c);
      if (!frame.valid(p)) continue;
      row_values.push_back(std::atan2(frame.z_m[p], std::hypot(frame.x_m[p], frame.y_m[p])));
    }
    if (row_values.empty()) {
      if (r >= decoder_table.size()) {
        throw std::runtime_error("simulate: the decoder has no elevation for row " +
                                 std::to_string(r) + ", which has no returns either");
      }
      elevations[r] = decoder_table[r];
    } else {
      elevations[r] = median(row_values);
    }
  }
  const bool descending = std::adjacent_find(elevations.begin(), elevations.end(),
                                             std::less_equal<>()) == elevations.end();
  if (!descending && decoder_table.size() == elevations.size()) return decoder_table;
  return elevations;
}

/// Azimuth where column 0 of a decoded frame starts, from the median azimuth of the first
/// column with returns (relative to one of them, so that columns behind the sensor, where
/// azimuths wrap at +-pi, give the right median): Snowfall's beams then point at the pixels.
double decoded_first_column_azimuth_rad(const core::RangeImage& frame) {
  std::vector<float> offsets;
  for (std::uint32_t c = 0; c < frame.cols(); ++c) {
    double reference = 0.0;
    offsets.clear();
    for (std::uint32_t r = 0; r < frame.rows(); ++r) {
      const std::size_t p = frame.index(0, r, c);
      if (!frame.valid(p)) continue;
      const double azimuth = std::atan2(frame.y_m[p], frame.x_m[p]);
      if (offsets.empty()) reference = azimuth;
      offsets.push_back(static_cast<float>(wrap_pi(azimuth - reference)));
    }
    if (offsets.empty()) continue;
    // Column c is centred 2 pi (c + 1/2) / cols after the start of column 0.
    return wrap_pi(reference + median(offsets) + 2.0 * M_PI * (c + 0.5) / frame.cols());
  }
  throw std::runtime_error("simulate: the first frame of the capture has no returns");
}

/// The sim model whose range, intensity and beam characteristics stand for a decoded Velodyne
/// unit. HDL-32E has no model of its own; the VLP-16's (2 mm range unit, 100 m) matches it.
SensorKind velodyne_characteristics(velodyne::Model model) {
  switch (model) {
    case velodyne::Model::kVlp16:
    case velodyne::Model::kVlp16HiRes:
    case velodyne::Model::kHdl32e: return SensorKind::kVlp16;
    case velodyne::Model::kVlp32c: return SensorKind::kVlp32c;
    case velodyne::Model::kHdl64eS2:
    case velodyne::Model::kHdl64eS3: return SensorKind::kHdl64e;
    case velodyne::Model::kVls128: return SensorKind::kVls128;
  }
  throw std::runtime_error("simulate: unknown Velodyne model");
}

/// Ouster optical family from the product line ("OS-1-128", "OS0-32", "OS-2-128-U1").
OusterFamily ouster_family(const std::string& prod_line) {
  std::string_view rest(prod_line);
  if (rest.starts_with("OS-")) {
    rest.remove_prefix(3);
  } else if (rest.starts_with("OS")) {
    rest.remove_prefix(2);
  }
  if (!rest.empty() && rest.size() < prod_line.size()) {
    if (rest[0] == '0') return OusterFamily::kOs0;
    if (rest[0] == '1') return OusterFamily::kOs1;
    if (rest[0] == '2') return OusterFamily::kOs2;
  }
  throw std::runtime_error("simulate: Ouster product line '" + prod_line +
                           "' is not an OS-0, OS-1 or OS-2");
}

/// The sensor model of a decoded sensor, on the decoder's grid: its kind's characteristics,
/// the beams, first column and rate measured from the decoded frame and the decoder.
SensorModel decoded_sensor_model(const drivers::SensorInfo& info,
                                 const core::RangeImage& first_frame) {
  const std::vector<float> elevations =
      decoded_row_elevations_rad(first_frame, info.row_elevation_rad);
  SensorModel sensor;
  if (info.vendor == "velodyne") {
    const auto model = velodyne::model_from_name(info.model);
    if (!model) throw std::runtime_error("simulate: unknown Velodyne model '" + info.model + "'");
    std::vector<double> elevations_deg;
    for (const float e : elevations) elevations_deg.push_back(e * 180.0 / M_PI);
    sensor = make_velodyne_model(velodyne_characteristics(*model), elevations_deg);
  } else if (info.vendor == "ouster") {
    // The RNG15 profiles carry range in 8 mm units.
    const bool low_bandwidth = info.profile.starts_with("RNG15");
    sensor = make_ouster_model(ouster_family(info.model), first_frame.rows(), first_frame.cols(),
                               static_cast<float>(info.frame_rate_hz), low_bandwidth);
    sensor.elevation_rad = elevations;  // the unit's own beams, not the family's uniform table
  } else {
    throw std::runtime_error("simulate: sensor vendor '" + info.vendor + "' is not supported");
  }
  sensor.name = info.model;
  sensor.cols = first_frame.cols();
  sensor.rate_hz = static_cast<float>(info.frame_rate_hz);
  sensor.first_column_azimuth_rad = decoded_first_column_azimuth_rad(first_frame);
  sensor.validate();
  return sensor;
}

}  // namespace ldn::sim
