#pragma once
/// @file metadata.hpp
/// @brief Ouster sensor metadata (the JSON the sensor serves, or that a recorder stores beside a
/// capture) parsed into one plain struct, with the vendor's defaults filled in.
///
/// Both layouts are read: the legacy flat one (firmware 1.12 to 2.x: `beam_altitude_angles`,
/// `lidar_mode`, `data_format` at top level) and the current one (`sensor_info`,
/// `beam_intrinsics`, `lidar_intrinsics`, `imu_intrinsics`, `config_params`,
/// `lidar_data_format`, `calibration_status`). Reduced files that hold only beam angles and
/// `lidar_mode` get the vendor's defaults (64 beams, 16 columns per packet, gen-1 pixel shifts,
/// LEGACY profile, full column window).
///
/// Loading happens at configure time: it allocates and throws std::runtime_error with a message
/// that starts with the file name and names the key and the problem. Nothing here is used per
/// packet. Thread-safety: the functions are reentrant; a SensorMetadata is a value.

#include <array>
#include <cstddef>
#include <cstdint>
#include <filesystem>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

namespace ldn::drivers::ouster {

/// Lidar packet profile (`udp_profile_lidar`). kUnsupported is a profile the vendor defines that
/// this driver does not decode (ZONE16, RGB16, FIVE_WORD_PIXEL, RNG15_RFL8_WIN8): metadata with it
/// still loads, make_decoder() refuses it.
enum class Profile : std::uint8_t {
  kLegacy = 0,
  kRng19Rfl8Sig16Nir16,
  kRng19Rfl8Sig16Nir16Dual,
  kRng15Rfl8Nir8,
  kRng15Rfl8Nir8Dual,
  kFusaRng15Rfl8Nir8Dual,
  kOff,  ///< lidar data disabled (udp_port_lidar 0 or empty udp_dest, as the vendor reads it)
  kUnsupported,
};

/// Packet header layout of non-legacy profiles.
enum class HeaderType : std::uint8_t { kStandard = 0, kFusa };

/// IMU packet profile (`udp_profile_imu`).
enum class ImuProfile : std::uint8_t { kLegacy = 0, kAccel32Gyro32Nmea, kOff };

/// Everything the decoder and encoder need about one sensor. Transforms are 4x4 row-major,
/// translations in millimetres, as in the JSON.
struct SensorMetadata {
  // Identity.
  std::string prod_line;     ///< e.g. "OS-1-64"; empty in reduced files
  std::uint64_t serial = 0;  ///< prod_sn; 0 when absent or not a number
  std::string firmware;      ///< build_rev, e.g. "v2.3.0"
  std::string image_rev;
  std::optional<std::uint32_t> init_id;  ///< initialization_id, when the file has one
  bool legacy_layout = false;            ///< true for the flat pre-2.x layout (or reduced files)

  // Configuration.
  std::string lidar_mode;            ///< e.g. "1024x10"; empty when the file has none
  std::uint16_t udp_port_lidar = 0;  ///< 0 when absent
  std::uint16_t udp_port_imu = 0;
  double fps = 0.0;  ///< frames per second (lidar_data_format.fps or lidar_mode)

  // Data format.
  std::uint32_t columns_per_frame = 0;
  std::uint32_t pixels_per_column = 0;
  std::uint32_t columns_per_packet = 16;
  std::vector<int> pixel_shift_by_row;  ///< one per beam (packet order)
  std::array<std::uint32_t, 2>
      column_window{};  ///< first and last measurement id, inclusive; may wrap
  Profile udp_profile_lidar = Profile::kLegacy;
  std::string udp_profile_lidar_name = "LEGACY";  ///< the string from the file
  HeaderType header_type = HeaderType::kStandard;
  ImuProfile udp_profile_imu = ImuProfile::kLegacy;
  std::uint32_t imu_measurements_per_packet = 0;
  bool zone_monitoring_enabled = false;

  // Intrinsics.
  std::vector<double> beam_altitude_angles;  ///< degrees, one per beam, packet order
  std::vector<double> beam_azimuth_angles;   ///< degrees
  double lidar_origin_to_beam_origin_mm = 0.0;
  std::array<double, 16> beam_to_lidar_transform{};
  std::array<double, 16> lidar_to_sensor_transform{};
  std::array<double, 16> imu_to_sensor_transform{};
  std::array<double, 16>
      extrinsic{};  ///< 'ouster-sdk'.extrinsic (sensor to body); identity default

  /// Number of returns per pixel the profile carries (2 for the dual profiles).
  [[nodiscard]] std::uint32_t returns() const noexcept;
  /// Columns inside column_window (handles a window that wraps past column 0).
  [[nodiscard]] std::uint32_t valid_columns_per_frame() const noexcept;
  /// Lidar packets in one frame, accounting for column_window (0 when lidar is off).
  [[nodiscard]] std::uint32_t packets_per_frame() const noexcept;
  /// True when measurement id `m_id` lies inside column_window.
  [[nodiscard]] bool in_window(std::uint32_t m_id) const noexcept;

  friend bool operator==(const SensorMetadata&, const SensorMetadata&) = default;
};

/// Parses metadata JSON text. `name_for_errors` (usually the file name) starts every error message.
/// @throw std::runtime_error on invalid JSON, a mixed legacy/current layout, a missing required key,
///        a wrong beam-angle count, all-zero altitude angles, an unknown profile name, or a value no
///        real sensor reports (more than 4096 columns or 128 beams, packets larger than a UDP
///        datagram, fps outside (0, 100], beam angles beyond ±90° / ±180°, pixel shifts beyond the
///        frame width, transforms that are not rigid or move more than 10 m); the message names
///        the key and the value.
[[nodiscard]] SensorMetadata parse_metadata(std::string_view json,
                                            std::string_view name_for_errors);

/// Metadata JSON in the current layout (all seven sections), as the sensor serves it, so that
/// parse_metadata(write_metadata(m)) == m for current-layout metadata. The struct keeps no zone
/// monitoring destination, so zone monitoring is written as disabled; lidar off is written as an
/// empty `udp_dest`, which is how the parser reads it back.
[[nodiscard]] std::string write_metadata(const SensorMetadata& metadata);

/// Reads and parses a metadata file. @throw std::runtime_error (unreadable file, or as parse_metadata)
[[nodiscard]] SensorMetadata load_metadata(const std::filesystem::path& path);

/// Vendor name of a profile ("LEGACY", "RNG19_RFL8_SIG16_NIR16", ...); "UNSUPPORTED" for kUnsupported.
[[nodiscard]] std::string_view profile_name(Profile profile) noexcept;

/// Bytes of one lidar packet for this metadata (0 when lidar is off or the profile unsupported).
/// Other modules use it to recognise an Ouster stream.
[[nodiscard]] std::size_t lidar_packet_size(const SensorMetadata& metadata) noexcept;

/// Bytes of one IMU packet (48 for LEGACY; header + NMEA block + measurements + footer otherwise).
[[nodiscard]] std::size_t imu_packet_size(const SensorMetadata& metadata) noexcept;

/// Row of each beam in the range image: beams sorted by altitude, highest first (row 0 = top),
/// ties kept in packet order. Size = pixels_per_column.
[[nodiscard]] std::vector<std::uint32_t> beam_rows(const SensorMetadata& metadata);

}  // namespace ldn::drivers::ouster
