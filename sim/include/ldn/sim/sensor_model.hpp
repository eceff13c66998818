#pragma once
/// @file sensor_model.hpp
/// @brief What the simulation needs to know about a rotating LiDAR: its grid, timing, beam and
/// range characteristics.
///
/// Grid convention (shared with core::RangeImage): row 0 is the top beam (elevations sorted in
/// descending order); column c covers the azimuth bin centred on `column_azimuth_rad(c)`,
/// azimuth = atan2(y, x) in the sensor frame (x forward, y left, z up), starting at
/// `first_column_azimuth_rad` and decreasing with the column index, i.e. a clockwise rotation
/// seen from above, as Velodyne and Ouster units spin. Column 0 starts behind the sensor (+pi)
/// for the SnowyKITTI projection and for Ouster (as the Ouster decoder's destaggered image), and
/// straight ahead (0) for the models built from the Velodyne driver's tables, as that decoder
/// cuts frames at its default cut angle of 0 deg.
/// Columns are fired in increasing order, so column c is measured `column_time_offset_ns(c)`
/// after the start of the rotation.
///
/// Elevation tables come from one place per vendor (see the factories below). A SensorModel is a
/// plain value: copy it freely; it is immutable in use and safe to share between threads.

#include <cstdint>
#include <span>
#include <string>
#include <vector>

namespace ldn::sim {

/// The sensor families the simulation knows out of the box.
enum class SensorKind : std::uint8_t {
  kHdl64e,   ///< HDL-64E on the SnowyKITTI projection (64 x 2048, +3 deg .. -25 deg)
  kVlp16,    ///< VLP-16, 16 x 1800 at 10 Hz
  kVlp32c,   ///< VLP-32C, 32 x 1800 at 10 Hz
  kVls128,   ///< VLS-128, 128 x 1800 at 10 Hz
  kOs1_64,   ///< Ouster OS-1-64, 1024 x 10, legacy profile (1 mm range quantum)
  kOs1_128,  ///< Ouster OS-1-128, 1024 x 10, legacy profile (1 mm range quantum)
};

/// All kinds, for tests and tools that iterate over them.
inline constexpr SensorKind kAllSensorKinds[] = {SensorKind::kHdl64e, SensorKind::kVlp16,
                                                 SensorKind::kVlp32c, SensorKind::kVls128,
                                                 SensorKind::kOs1_64, SensorKind::kOs1_128};

/// Ouster optical families: they differ in vertical field of view.
enum class OusterFamily : std::uint8_t {
  kOs0,  ///< +-45 deg
  kOs1,  ///< +-22.5 deg
  kOs2,  ///< +-11.25 deg
};

/// Geometry, timing and measurement model of one rotating LiDAR.
struct SensorModel {
  std::string name;
  /// Per row, radians, strictly descending (row 0 = top beam).
  std::vector<float> elevation_rad;
  std::uint32_t cols = 0;  ///< azimuth bins per rotation
  /// Azimuth where column 0 starts (atan2(y, x), radians); the Velodyne decoder's cut angle
  /// `cut_deg` corresponds to -cut_deg.
  double first_column_azimuth_rad = 3.14159265358979323846;
  float rate_hz = 10.0f;              ///< rotations per second
  float beam_divergence_rad = 3e-3f;  ///< full horizontal opening of one beam
  float range_quantum_m = 0.002f;     ///< the unit of the range field on the wire
  float range_noise_sigma_m = 0.01f;  ///< 1-sigma range noise of a single return
  float min_range_m = 0.5f;           ///< closer returns are not reported
  float max_range_m = 120.0f;         ///< farther returns are not reported
  /// Detection threshold (the noise floor): a return of range-normalised intensity I at range
  /// R is detected iff I * (kDetectionReferenceRange / R)^2 >= detection_floor. The sensor
  /// reports range-normalised intensity, but what it has to detect is the raw echo power,
  /// which falls with 1/R^2; this one number per sensor stands for that.
  float detection_floor = 0.1f;
  float intensity_max = 255.0f;  ///< full scale of the intensity field
  /// Step of the intensity field (1 for the integer 0..255 of Velodyne and Ouster); 0 keeps
  /// intensities continuous (e.g. KITTI's 0..1 reflectance with intensity_max = 1).
  float intensity_resolution = 1.0f;
  static constexpr float kDetectionReferenceRange = 10.0f;

  [[nodiscard]] std::uint32_t rows() const noexcept {
    return static_cast<std::uint32_t>(elevation_rad.size());
  }
  /// Centre azimuth of column `col` (radians, in (-pi, pi]).
  [[nodiscard]] double column_azimuth_rad(double col) const noexcept;
  /// Column containing azimuth `azimuth_rad` (any angle; wrapped), in [0, cols).
  [[nodiscard]] std::uint32_t column_of_azimuth(double azimuth_rad) const noexcept;
  /// Row whose elevation is nearest to `elevation_rad`.
  [[nodiscard]] std::uint32_t row_of_elevation(double elevation_rad) const noexcept;
  /// Time of column `col` after the start of the rotation.
  [[nodiscard]] std::uint32_t column_time_offset_ns(std::uint32_t col) const noexcept;
  /// Duration of one rotation.
  [[nodiscard]] std::int64_t period_ns() const noexcept;
  /// Rounds a range to the sensor's range quantum.
  [[nodiscard]] float quantize_range(double range_m) const noexcept;
  /// Clamps to [0, intensity_max] and rounds to intensity_resolution.
  [[nodiscard]] float quantize_intensity(double intensity) const noexcept;
  /// True when a return of range-normalised `intensity` at `range_m` clears the noise floor.
  [[nodiscard]] bool detectable(double intensity, double range_m) const noexcept;

  /// Checks every field; throws std::invalid_argument naming the field and the problem.
  void validate() const;
};

/// The model of a built-in sensor kind (see SensorKind for the grid of each).
/// @throw std::invalid_argument for an unknown kind.
[[nodiscard]] SensorModel make_sensor_model(SensorKind kind);

/// A Velodyne model with the given per-unit elevation table (degrees, any order: sorted here),
/// e.g. the table of a calibration file read by the Velodyne driver's calibration loader.
/// The remaining characteristics are those of `kind`'s built-in model.
/// @throw std::invalid_argument when the table is empty or has repeated elevations.
[[nodiscard]] SensorModel make_velodyne_model(SensorKind kind,
                                              std::span<const double> elevations_deg);

/// An Ouster model with a uniform beam-altitude table over the family's vertical field of view.
/// `low_bandwidth` selects the 8 mm range quantum of the RNG15 profiles (1 mm otherwise).
/// @throw std::invalid_argument for rows or cols of 0 or rate not in {10, 20}.
[[nodiscard]] SensorModel make_ouster_model(OusterFamily family, std::uint32_t rows,
                                            std::uint32_t cols, float rate_hz, bool low_bandwidth);

/// `rows` elevations (degrees, descending) evenly spaced from `top_deg` to `bottom_deg`.
[[nodiscard]] std::vector<double> uniform_elevations_deg(double top_deg, double bottom_deg,
                                                         std::uint32_t rows);

/// The elevation table used for a built-in Velodyne kind (degrees, descending).
/// The single place where the simulation takes Velodyne beam angles from: the fixed-angle
/// models (VLP-16, VLP-32C, VLS-128) use the Velodyne driver's built-in default calibration
/// (drivers::velodyne::default_calibration); HDL-64E, which has per-unit tables only, uses the
/// SnowyKITTI projection (+3 deg .. -25 deg, 64 rows, evenly spaced); for a real unit use
/// make_hdl64e_model_from_calibration().
/// @throw std::invalid_argument for a non-Velodyne kind.
[[nodiscard]] std::vector<double> velodyne_default_elevations_deg(SensorKind kind);

/// HDL-64E with a per-unit calibration file (e.g. ros-drivers' 64e_s3-xiesc.yaml), read by the
/// Velodyne driver's calibration loader; keeps the 2048-column grid of kHdl64e but, like the
/// other models from the driver, the decoder's column convention (column 0 straight ahead).
/// @throw std::runtime_error from the loader (file/parse errors), std::invalid_argument when
///        the table does not have 64 distinct elevations.
[[nodiscard]] SensorModel make_hdl64e_model_from_calibration(const std::string& calibration_file);

}  // namespace ldn::sim
