#include "ldn/sim/sensor_model.hpp"

#include <algorithm>
#include <cmath>
#include <functional>
#include <numbers>
#include <stdexcept>

#include "ldn/drivers/velodyne/calibration.hpp"

namespace ldn::sim {
namespace {

constexpr double kPi = std::numbers::pi;
constexpr double kDegToRad = kPi / 180.0;

// Characteristics that do not depend on the elevation table. Divergence and noise are the
// nominal datasheet figures; the range quanta are the wire units of each protocol.
SensorModel velodyne_base(SensorKind kind) {
  SensorModel m;
  m.rate_hz = 10.0f;
  m.beam_divergence_rad = 3.0e-3f;
  m.detection_floor = 0.1f;
  switch (kind) {
    case SensorKind::kHdl64e:
      m.name = "HDL-64E";
      m.cols = 2048;
      m.range_quantum_m = 0.002f;
      m.range_noise_sigma_m = 0.015f;
      m.min_range_m = 0.9f;
      m.max_range_m = 120.0f;
      break;
    case SensorKind::kVlp16:
      m.name = "VLP-16";
      m.cols = 1800;
      m.range_quantum_m = 0.002f;
      m.range_noise_sigma_m = 0.015f;
      m.min_range_m = 0.5f;
      m.max_range_m = 100.0f;
      break;
    case SensorKind::kVlp32c:
      m.name = "VLP-32C";
      m.cols = 1800;
      m.range_quantum_m = 0.004f;
      m.range_noise_sigma_m = 0.015f;
      m.min_range_m = 0.5f;
      m.max_range_m = 200.0f;
      break;
    case SensorKind::kVls128:
      m.name = "VLS-128";
      m.cols = 1800;
      m.range_quantum_m = 0.004f;
      m.range_noise_sigma_m = 0.015f;
      m.min_range_m = 0.5f;
      m.max_range_m = 245.0f;
      break;
    default: throw std::invalid_argument("make_velodyne_model: kind is not a Velodyne sensor");
  }
  return m;
}

void set_elevations(SensorModel& m, std::vector<double> deg, const char* who) {
  if (deg.empty()) throw std::invalid_argument(std::string(who) + ": empty elevation table");
  std::sort(deg.begin(), deg.end(), std::greater<>());
  for (std::size_t i = 0; i < deg.size(); ++i) {
    if (!std::isfinite(deg[i]) || std::abs(deg[i]) >= 90.0) {
      throw std::invalid_argument(std::string(who) + ": elevation " + std::to_string(deg[i]) +
                                  " deg is not in (-90, 90)");
    }
    if (i > 0 && deg[i] == deg[i - 1]) {
      throw std::invalid_argument(std::string(who) + ": repeated elevation " +
                                  std::to_string(deg[i]) + " deg");
    }
  }
  m.elevation_rad.resize(deg.size());
  for (std::size_t i = 0; i < deg.size(); ++i) {
    m.elevation_rad[i] = static_cast<float>(deg[i] * kDegToRad);
  }
}

}  // namespace

double SensorModel::column_azimuth_rad(double col) const noexcept {
  double a = first_column_azimuth_rad - 2.0 * kPi * (col + 0.5) / static_cast<double>(cols);
  // Wrap into (-pi, pi].
  a = std::fmod(a - kPi, 2.0 * kPi);
  if (a <= 0.0) a += 2.0 * kPi;
  return a - kPi;
}

std::uint32_t SensorModel::column_of_azimuth(double azimuth_rad) const noexcept {
  // Inverse of column_azimuth_rad, wrapped into one rotation.
  double u = (first_column_azimuth_rad - azimuth_rad) / (2.0 * kPi);
  u -= std::floor(u);
  auto c = static_cast<std::int64_t>(u * cols);
  if (c < 0) c = 0;
  if (c >= static_cast<std::int64_t>(cols)) c = cols - 1;
  return static_cast<std::uint32_t>(c);
}

std::uint32_t SensorModel::row_of_elevation(double elevation) const noexcept {
  // Descending table: find the first row below, then pick the nearer neighbour.
  const auto it = std::lower_bound(elevation_rad.begin(), elevation_rad.end(),
                                   static_cast<float>(elevation), std::greater<>());
  if (it == elevation_rad.begin()) return 0;
  if (it == elevation_rad.end()) return rows() - 1;
  const auto i = static_cast<std::uint32_t>(it - elevation_rad.begin());
  return (elevation_rad[i - 1] - elevation < elevation - elevation_rad[i]) ? i - 1 : i;
}

std::int64_t SensorModel::period_ns() const noexcept {
  return static_cast<std::int64_t>(std::llround(1e9 / static_cast<double>(rate_hz)));
}

std::uint32_t SensorModel::column_time_offset_ns(std::uint32_t col) const noexcept {
  return static_cast<std::uint32_t>((static_cast<std::int64_t>(col) * period_ns()) /
                                    static_cast<std::int64_t>(cols));
}

float SensorModel::quantize_range(double range_m) const noexcept {
  return static_cast<float>(std::nearbyint(range_m / range_quantum_m) * range_quantum_m);
}

float SensorModel::quantize_intensity(double intensity) const noexcept {
  double v = std::clamp(intensity, 0.0, static_cast<double>(intensity_max));
  if (intensity_resolution > 0.0f) {
    v = std::nearbyint(v / intensity_resolution) * intensity_resolution;
  }
  return static_cast<float>(v);
}

bool SensorModel::detectable(double intensity, double range_m) const noexcept {
  const double s = kDetectionReferenceRange / std::max(range_m, 1e-3);
  return intensity * s * s >= detection_floor;
}

void SensorModel::validate() const {
  const std::string who = "SensorModel '" + name + "': ";
  if (elevation_rad.empty()) throw std::invalid_argument(who + "elevation_rad is empty");
  for (std::size_t i = 1; i < elevation_rad.size(); ++i) {
    if (!(elevation_rad[i] < elevation_rad[i - 1])) {
      throw std::invalid_argument(who + "elevation_rad must be strictly descending (row " +
                                  std::to_string(i) + ")");
    }
  }
  if (cols == 0) throw std::invalid_argument(who + "cols is 0");
  if (!(rate_hz > 0.0f)) throw std::invalid_argument(who + "rate_hz must be > 0");
  if (!std::isfinite(first_column_azimuth_rad)) {
    throw std::invalid_argument(who + "first_column_azimuth_rad must be finite");
  }
  if (!(beam_divergence_rad > 0.0f && beam_divergence_rad < 0.1f)) {
    throw std::invalid_argument(who + "beam_divergence_rad must be in (0, 0.1)");
  }
  if (!(range_quantum_m > 0.0f)) throw std::invalid_argument(who + "range_quantum_m must be > 0");
  if (!(range_noise_sigma_m >= 0.0f)) {
    throw std::invalid_argument(who + "range_noise_sigma_m must be >= 0");
  }
  if (!(min_range_m >= 0.0f && max_range_m > min_range_m)) {
    throw std::invalid_argument(who + "need 0 <= min_range_m < max_range_m");
  }
  if (!(detection_floor >= 0.0f)) throw std::invalid_argument(who + "detection_floor must be >= 0");
  if (!(intensity_max > 0.0f)) throw std::invalid_argument(who + "intensity_max must be > 0");
  if (!(intensity_resolution >= 0.0f)) {
    throw std::invalid_argument(who + "intensity_resolution must be >= 0");
  }
}

std::vector<double> uniform_elevations_deg(double top_deg, double bottom_deg, std::uint32_t rows) {
  std::vector<double> deg(rows);
  for (std::uint32_t r = 0; r < rows; ++r) {
    deg[r] = rows == 1 ? top_deg
                       : top_deg + (bottom_deg - top_deg) * static_cast<double>(r) / (rows - 1);
  }
  return deg;
}

namespace {

std::vector<double> driver_elevations_deg(drivers::velodyne::Model model) {
  const drivers::velodyne::Calibration cal = drivers::velodyne::default_calibration(model);
  std::vector<double> deg;
  deg.reserve(cal.lasers.size());
  for (const auto& laser : cal.lasers) deg.push_back(laser.vert_correction_rad / kDegToRad);
  std::sort(deg.begin(), deg.end(), std::greater<>());
  return deg;
}

}  // namespace

std::vector<double> velodyne_default_elevations_deg(SensorKind kind) {
  using drivers::velodyne::Model;
  switch (kind) {
    case SensorKind::kHdl64e: return uniform_elevations_deg(3.0, -25.0, 64);
    case SensorKind::kVlp16: return driver_elevations_deg(Model::kVlp16);
    case SensorKind::kVlp32c: return driver_elevations_deg(Model::kVlp32c);
    case SensorKind::kVls128: return driver_elevations_deg(Model::kVls128);
    default: throw std::invalid_argument("velodyne_default_elevations_deg: not a Velodyne kind");
  }
}

SensorModel make_hdl64e_model_from_calibration(const std::string& calibration_file) {
  const drivers::velodyne::Calibration cal =
      drivers::velodyne::load_calibration(calibration_file, 64);
  if (cal.lasers.size() != 64) {
    throw std::invalid_argument("make_hdl64e_model_from_calibration: '" + calibration_file +
                                "' has " + std::to_string(cal.lasers.size()) +
                                " lasers, expected 64");
  }
  std::vector<double> deg;
  for (const auto& laser : cal.lasers) deg.push_back(laser.vert_correction_rad / kDegToRad);
  SensorModel m = make_velodyne_model(SensorKind::kHdl64e, deg);
  m.name += " (" + calibration_file + ")";
  return m;
}

SensorModel make_velodyne_model(SensorKind kind, std::span<const double> elevations_deg) {
  SensorModel m = velodyne_base(kind);
  m.first_column_azimuth_rad = 0.0;  // the Velodyne decoder's default cut angle
  set_elevations(m, std::vector<double>(elevations_deg.begin(), elevations_deg.end()),
                 "make_velodyne_model");
  m.validate();
  return m;
}

SensorModel make_ouster_model(OusterFamily family, std::uint32_t rows, std::uint32_t cols,
                              float rate_hz, bool low_bandwidth) {
  if (rows == 0 || cols == 0) throw std::invalid_argument("make_ouster_model: rows/cols of 0");
  if (rate_hz != 10.0f && rate_hz != 20.0f) {
    throw std::invalid_argument("make_ouster_model: rate_hz must be 10 or 20");
  }
  SensorModel m;
  double half_fov = 22.5;
  switch (family) {
    case OusterFamily::kOs0:
      m.name = "OS-0-";
      half_fov = 45.0;
      m.min_range_m = 0.3f;
      m.max_range_m = 75.0f;
      break;
    case OusterFamily::kOs1:
      m.name = "OS-1-";
      half_fov = 22.5;
      m.min_range_m = 0.3f;
      m.max_range_m = 120.0f;
      break;
    case OusterFamily::kOs2:
      m.name = "OS-2-";
      half_fov = 11.25;
      m.min_range_m = 0.8f;
      m.max_range_m = 240.0f;
      break;
  }
  m.name += std::to_string(rows) + " " + std::to_string(cols) + "x" +
            std::to_string(static_cast<int>(rate_hz));
  m.cols = cols;
  m.rate_hz = rate_hz;
  // 0.18 deg FWHM beam.
  m.beam_divergence_rad = 3.1e-3f;
  m.range_quantum_m = low_bandwidth ? 0.008f : 0.001f;
  m.range_noise_sigma_m = 0.015f;
  m.detection_floor = 0.1f;
  set_elevations(m, uniform_elevations_deg(half_fov, -half_fov, rows), "make_ouster_model");
  m.validate();
  return m;
}

SensorModel make_sensor_model(SensorKind kind) {
  switch (kind) {
    case SensorKind::kHdl64e:
    case SensorKind::kVlp16:
    case SensorKind::kVlp32c:
    case SensorKind::kVls128: {
      const std::vector<double> deg = velodyne_default_elevations_deg(kind);
      SensorModel m = make_velodyne_model(kind, deg);
      // The SnowyKITTI projection starts behind the sensor.
      if (kind == SensorKind::kHdl64e) m.first_column_azimuth_rad = kPi;
      return m;
    }
    case SensorKind::kOs1_64: return make_ouster_model(OusterFamily::kOs1, 64, 1024, 10.0f, false);
    case SensorKind::kOs1_128:
      return make_ouster_model(OusterFamily::kOs1, 128, 1024, 10.0f, false);
  }
  throw std::invalid_argument("make_sensor_model: unknown sensor kind");
}

}  // namespace ldn::sim
