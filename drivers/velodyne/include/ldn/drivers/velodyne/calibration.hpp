#pragma once
/// @file calibration.hpp
/// @brief Per-laser corrections of a Velodyne sensor: built-in tables and file loaders.
///
/// Loaders run at configuration time: they allocate and throw std::runtime_error with a message
/// that names the file and the problem. A loaded Calibration is plain data, safe to share
/// read-only between threads.
///
/// Units inside Calibration are always SI: radians and metres, whatever the file used.
/// HDL-64E intensity correction: the Velodyne formula uses the focal distance in centimetres
/// divided by 13100 (the 131 m maximum range in cm). YAML files (ros-drivers gen_calibration.py)
/// store it in metres, db.xml in centimetres; we convert both to metres and divide by 131 m,
/// which is what valgur/velodyne_decoder does. ros-drivers divides the metre value by 13100,
/// which makes the focal term almost constant: we treat that as a unit bug and do not repeat it.

#include <cstdint>
#include <filesystem>
#include <string>
#include <vector>

#include "ldn/drivers/velodyne/model.hpp"

namespace ldn::drivers::velodyne {

/// Corrections of one laser, indexed by laser_id (its position in the packet).
struct LaserCorrection {
  double rot_correction_rad = 0.0;   ///< azimuth offset, subtracted from the firing azimuth
  double vert_correction_rad = 0.0;  ///< elevation
  double dist_correction_m = 0.0;    ///< added to the raw distance
  double dist_correction_x_m = 0.0;  ///< HDL-64E two-point correction, x axis
  double dist_correction_y_m = 0.0;  ///< HDL-64E two-point correction, y axis
  double vert_offset_m = 0.0;
  double horiz_offset_m = 0.0;
  double focal_distance_m = 0.0;  ///< HDL-64E intensity correction (metres, see file comment)
  double focal_slope = 0.0;
  double min_intensity = 0.0;
  double max_intensity = 255.0;
  bool two_pt_correction = false;  ///< dist_correction_x/_y are used
};

/// A full calibration. `lasers.size()` equals the model's laser count once validated.
struct Calibration {
  std::vector<LaserCorrection> lasers;
  /// Distance LSB (m) stated by the file; 0 when the file did not say. The decoder uses the
  /// model's unit (2 or 4 mm) and reports a warning when the two disagree.
  double file_distance_resolution_m = 0.0;
  std::string source;  ///< file name or "built-in <model>"
  /// True when any laser has an intensity correction (focal_slope != 0).
  [[nodiscard]] bool has_intensity_correction() const noexcept;
};

/// The built-in table of a fixed-angle model (VLP-16, Hi-Res, VLP-32C, HDL-32E, VLS-128).
/// Values are the public ros-drivers/velodyne `params/*.yaml` (BSD-3): VLP16db.yaml,
/// VLP16_hires_db.yaml, VeloView-VLP-32C.yaml, 32db.yaml, VLS128.yaml.
/// @throw std::runtime_error for HDL-64E (per-unit calibration only).
[[nodiscard]] Calibration default_calibration(Model model);

/// Loads a ros-drivers/velodyne YAML (`lasers:` list, radians/metres; the valgur `.yml` and
/// nebula variants use the same keys), a db.xml or a VeloView XML (boost serialization,
/// degrees/centimetres). The format is chosen from the content, not the extension.
/// XML files may list more points than the sensor has lasers (VeloView pads to 64); pass
/// `expected_lasers` to keep only the first ones, 0 to keep all.
/// @throw std::runtime_error naming the file and the problem (missing file, parse error, XML
///        nested too deep, missing key, duplicate or out-of-range laser_id, a value that is not a
///        decimal number or lies outside what a sensor can have), with the key and the value.
[[nodiscard]] Calibration load_calibration(const std::filesystem::path& file,
                                           std::uint32_t expected_lasers = 0);

/// Checks a calibration against a model: laser count, and every value within what a sensor can
/// have (elevation within ±90°, azimuth correction within ±45°, distance corrections within
/// ±5 m, offsets within ±1 m, intensities within 0..255).
/// @throw std::runtime_error with `cal.source` in the message.
void validate_calibration(const Calibration& cal, Model model);

}  // namespace ldn::drivers::velodyne
