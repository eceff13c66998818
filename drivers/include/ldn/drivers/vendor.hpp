#pragma once
/// @file vendor.hpp
/// @brief What a vendor folder (drivers/velodyne, drivers/ouster, ...) tells the rest of the
/// product about itself: its name, its model names, how it recognises the first datagram of one
/// of its sensors, the side file its sensors need, and how it builds their decoders.
///
/// The router, the configuration, the factory and the command line know vendors only through
/// these descriptions (see vendor_registry.hpp): a new vendor is its folder plus one registry
/// line (drivers/README.md).

#include <cstdint>
#include <filesystem>
#include <memory>
#include <optional>
#include <span>
#include <string>
#include <string_view>
#include <vector>

#include "ldn/core/range_image.hpp"
#include "ldn/drivers/decoder.hpp"

namespace ldn::drivers {

/// How the sensors of a stream are to be decoded. Each vendor reads the options that apply to
/// it (rpm and cut angle are spinning-sensor settings some vendors do not have).
struct RouterOptions {
  /// A model name of any registered vendor ("VLP-16", "OS-1-64"); empty = detected from the
  /// packets. It overrides detection for the sensors of the vendor it names only.
  std::string model;
  /// Per-unit calibration table (Velodyne db.xml or ros-drivers YAML); empty = the built-in
  /// table of the detected model.
  std::filesystem::path calibration;
  /// Sensor metadata, one file per sensor in the stream (Ouster JSON).
  std::vector<std::filesystem::path> metadata;
  std::optional<double> rpm;  ///< empty = estimated from the first packets
  double cut_angle_deg = 0.0;
  bool keep_second_return = true;
  double gap_timeout_s = 0.2;
};

/// The side file the sensors of a vendor are decoded with (a RouterOptions field, a
/// configuration key and a command-line option of the same name).
enum class SideFile : std::uint8_t {
  kNone,
  kCalibration,  ///< RouterOptions::calibration: one table for the unit
  kMetadata,     ///< RouterOptions::metadata: one file per sensor
};

/// "calibration", "metadata" ("" for kNone): the configuration key of a side file.
[[nodiscard]] const char* side_file_key(SideFile file) noexcept;

/// One vendor's part of a router, made from the router's options: it tells which datagrams
/// start a sensor of its own and builds their decoders. Each router has its own (the state of
/// which metadata file is bound to which sensor lives here).
class VendorStreams {
 public:
  virtual ~VendorStreams() = default;

  /// True when `payload`, from a source that has no sensor yet, is the first lidar packet of a
  /// new sensor of this vendor. Must reject what it cannot decode: the router tries the
  /// vendors in registry order and counts a datagram no vendor claims as unrouted.
  [[nodiscard]] virtual bool claims(std::span<const std::uint8_t> payload) const noexcept = 0;

  /// Lidar packets a new sensor's decoder is built from: 1 = at once, from the first; more =
  /// the stream is held back until that many arrived, or until it ends or goes quiet (nothing
  /// is lost: the held datagrams are decoded in order afterwards).
  [[nodiscard]] virtual std::size_t probe_packets() const noexcept { return 1; }

  /// Whether a datagram of a held-back stream is a lidar packet (counts toward probe_packets).
  [[nodiscard]] virtual bool is_lidar(std::span<const std::uint8_t> payload) const noexcept = 0;

  /// Builds the decoder of a new sensor from its first lidar packets (at least one), received
  /// on `port`. Warnings worth showing once (a model override the packets contradict, ...) go
  /// to `warnings`. Returns null when, after all, no sensor of this vendor fits.
  /// @throw std::runtime_error when the sensor cannot be decoded (no or wrong side file).
  [[nodiscard]] virtual std::unique_ptr<Decoder> make_decoder(
      std::span<const std::span<const std::uint8_t>> lidar_packets, std::uint16_t port,
      std::uint32_t sensor_id, std::vector<std::string>& warnings) = 0;
};

/// A vendor, as its folder describes it. Plain function pointers, so that a description is
/// constant data.
struct VendorDescription {
  std::string_view name;  ///< lower case, as in SensorInfo::vendor: "velodyne"
  /// Its model names, as a configuration writes them ("VLP-16"); the lists in messages and
  /// --help are made of these.
  std::span<const std::string_view> models;
  /// Whether `model` names one of its models in any spelling it accepts on the command line
  /// ("vlp16", "Puck" for VLP-16).
  bool (*accepts_model)(std::string_view model) = nullptr;
  SideFile side_file = SideFile::kNone;
  /// Why sensors of `model` cannot do without their side file ("required for HDL-64E (every
  /// unit has its own table)"), or "" when they can.
  std::string (*side_file_required)(std::string_view model) = nullptr;
  /// The vendor's part of a new router.
  /// @throw std::runtime_error naming the option or file at fault.
  std::unique_ptr<VendorStreams> (*make_streams)(const RouterOptions& options) = nullptr;
  /// The frame geometry its sensor will produce, when the options (and `return_mode`: "auto",
  /// "strongest", "last" or "dual") pin it down before the first packet; empty otherwise, or
  /// when the options are not about a sensor of this vendor.
  std::optional<core::RangeImageGeometry> (*expected_geometry)(
      const RouterOptions& options, std::string_view return_mode) = nullptr;
};

}  // namespace ldn::drivers
