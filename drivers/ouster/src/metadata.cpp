#include "ldn/drivers/ouster/metadata.hpp"

#include <nlohmann/json.hpp>

#include <algorithm>
#include <charconv>
#include <cmath>
#include <fstream>
#include <numeric>
#include <sstream>
#include <stdexcept>

#include "ldn/drivers/number_text.hpp"

namespace ldn::drivers::ouster {
namespace {

using nlohmann::json;

constexpr std::array<double, 16> kIdentity{1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1};
// Vendor defaults (ouster-sdk sensor_info.cpp / metadata.cpp).
constexpr std::array<double, 16> kDefaultLidarToSensor{-1, 0, 0, 0,     0, -1, 0, 0,
                                                       0,  0, 1, 36.18, 0, 0,  0, 1};
constexpr std::array<double, 16> kDefaultImuToSensor{1, 0, 0, 6.253, 0, 1, 0, -11.775,
                                                     0, 0, 1, 7.645, 0, 0, 0, 1};
constexpr std::uint32_t kDefaultPixelsPerColumn = 64;  // gen-1 OS-1-64
constexpr std::uint32_t kDefaultColumnsPerPacket = 16;

// What a real sensor can report: lidar modes go up to 4096 columns (4096x5), sensors up to 128
// beams, frame rates from 5 to 20 Hz (100 Hz leaves room for what may come). Larger grids only
// cost memory (a 1024 x 65536 grid is gigabytes of frames) and no sensor sends them.
constexpr std::uint64_t kMaxColumnsPerFrame = 4096;
constexpr std::uint64_t kMaxPixelsPerColumn = 128;
constexpr double kMaxFps = 100.0;
constexpr std::size_t kMaxUdpPayload = 65507;
// Beam intrinsics (degrees) and transform translations (mm); the real files stay below 47°,
// 12° and 80 mm.
constexpr double kMaxAltitudeDeg = 90.0;
constexpr double kMaxAzimuthDeg = 180.0;
constexpr double kMaxTranslationMm = 10'000.0;
constexpr double kMaxExtrinsicTranslationM = 1'000.0;  // sensor to body, metres
// Rotation entries lie in [-1, 1]; this leaves room for rounding in the files.
constexpr double kMaxRotationEntry = 1.001;

// Sections whose joint presence marks the current (non-legacy) layout. A file with some but not
// all of them is neither layout, and the vendor rejects it as such.
constexpr std::array<const char*, 7> kCurrentSections{
    "sensor_info",   "beam_intrinsics",   "imu_intrinsics",    "lidar_intrinsics",
    "config_params", "lidar_data_format", "calibration_status"};

struct ProfileName {
  const char* name;
  Profile profile;
};
constexpr std::array<ProfileName, 14> kProfileNames{{
    {"LEGACY", Profile::kLegacy},
    {"RNG19_RFL8_SIG16_NIR16", Profile::kRng19Rfl8Sig16Nir16},
    {"RNG19_RFL8_SIG16_NIR16_DUAL", Profile::kRng19Rfl8Sig16Nir16Dual},
    {"RNG15_RFL8_NIR8", Profile::kRng15Rfl8Nir8},
    {"RNG15_RFL8_NIR8_DUAL", Profile::kRng15Rfl8Nir8Dual},
    {"FUSA_RNG15_RFL8_NIR8_DUAL", Profile::kFusaRng15Rfl8Nir8Dual},
    {"OFF", Profile::kOff},
    {"FIVE_WORD_PIXEL", Profile::kUnsupported},
    {"RNG15_RFL8_NIR8_ZONE16", Profile::kUnsupported},
    {"RNG19_RFL8_SIG16_NIR16_ZONE16", Profile::kUnsupported},
    {"RNG15_RFL8_WIN8", Profile::kUnsupported},
    {"RNG19_RFL8_SIG16_ZONE16_DUAL", Profile::kUnsupported},
    {"RNG19_RFL8_SIG16_NIR16_RGB16", Profile::kUnsupported},
    {"RNG19_RFL8_SIG16_NIR16_RGB16_DUAL", Profile::kUnsupported},
}};

class Parser {
 public:
  explicit Parser(std::string_view name) : name_(name) {}

  [[noreturn]] void fail(const std::string& what) const {
    throw std::runtime_error("ouster metadata " + name_ + ": " + what);
  }

  // Returns the member or nullptr; never throws for a missing key.
  static const json* find(const json* obj, const char* key) {
    if (obj == nullptr || !obj->is_object()) return nullptr;
    const auto it = obj->find(key);
    return it == obj->end() ? nullptr : &*it;
  }

  std::uint64_t get_uint(const json& v, const std::string& path, std::uint64_t min,
                         std::uint64_t max) const {
    if (!v.is_number_integer() && !v.is_number_unsigned()) fail(path + " must be an integer");
    if (!v.is_number_unsigned() && v.get<std::int64_t>() < 0) fail(path + " must not be negative");
    const auto value = v.get<std::uint64_t>();
    if (value < min || value > max) {
      fail(path + " = " + std::to_string(value) + " is outside [" + std::to_string(min) + ", " +
           std::to_string(max) + "]");
    }
    return value;
  }

  void check_range(double value, const std::string& path, double min, double max) const {
    if (!(value >= min && value <= max)) {
      fail(path + " = " + number_text(value) + " is outside [" + number_text(min) + ", " +
           number_text(max) + "]");
    }
  }

  std::vector<double> get_numbers(const json& v, const std::string& path) const {
    if (!v.is_array()) fail(path + " must be an array of numbers");
    std::vector<double> out;
    out.reserve(v.size());
    for (const auto& e : v) {
      if (e.is_array()) fail(path + ": per-column (2-D) beam angle tables are not supported");
      if (!e.is_number()) fail(path + " must be an array of numbers");
      out.push_back(e.get<double>());
    }
    return out;
  }

  /// A 4x4 row-major rigid transform: rotation entries within [-1, 1], translations within
  /// `max_translation`, bottom row 0 0 0 1.
  std::array<double, 16> get_transform(const json* v, const std::string& path,
                                       const std::array<double, 16>& fallback,
                                       double max_translation) const {
    if (v == nullptr || v->is_null()) return fallback;
    const auto values = get_numbers(*v, path);
    if (values.size() != 16) {
      fail(path + " must have 16 values (4x4 row-major), has " + std::to_string(values.size()));
    }
    std::array<double, 16> out{};
    for (std::size_t i = 0; i < out.size(); ++i) {
      const std::string entry = path + "[" + std::to_string(i) + "]";
      const std::size_t row = i / 4;
      const std::size_t col = i % 4;
      if (row == 3) {
        const double expected = col == 3 ? 1.0 : 0.0;
        check_range(values[i], entry, expected, expected);
      } else if (col == 3) {
        check_range(values[i], entry, -max_translation, max_translation);
      } else {
        check_range(values[i], entry, -kMaxRotationEntry, kMaxRotationEntry);
      }
      out[i] = values[i];
    }
    return out;
  }

  std::string get_string(const json* v) const {
    return (v != nullptr && v->is_string()) ? v->get<std::string>() : std::string{};
  }

 private:
  std::string name_;
};

double default_lidar_origin_to_beam_origin(const std::string& prod_line) {
  if (prod_line.rfind("OS-0-", 0) == 0) return 27.67;
  if (prod_line.rfind("OS-1-", 0) == 0) return 15.806;
  if (prod_line.rfind("OS-2-", 0) == 0) return 13.762;
  return 12.163;  // gen 1
}

// Gen-1 staggering pattern of the vendor's default data format, repeated over 64 beams.
std::vector<int> default_pixel_shift(std::uint32_t columns, std::uint32_t rows) {
  int base = 0;
  switch (columns) {
    case 512: base = 3; break;
    case 1024: base = 6; break;
    case 2048: base = 12; break;
    case 4096: base = 24; break;
    default: base = 0; break;
  }
  std::vector<int> shifts(kDefaultPixelsPerColumn);
  for (std::uint32_t i = 0; i < kDefaultPixelsPerColumn; ++i) {
    shifts[i] = base * static_cast<int>(3 - (i % 4));
  }
  // As the vendor does: pad with zeros or cut to the real beam count.
  shifts.resize(rows, 0);
  return shifts;
}

// "1024x10" -> columns 1024, fps 10.
bool parse_lidar_mode(const std::string& mode, std::uint32_t& columns, double& fps) {
  const auto x = mode.find('x');
  if (x == std::string::npos) return false;
  std::uint32_t c = 0;
  std::uint32_t f = 0;
  const char* b = mode.data();
  auto r1 = std::from_chars(b, b + x, c);
  auto r2 = std::from_chars(b + x + 1, b + mode.size(), f);
  if (r1.ec != std::errc{} || r1.ptr != b + x || r2.ec != std::errc{} ||
      r2.ptr != b + mode.size()) {
    return false;
  }
  static constexpr std::array<std::pair<std::uint32_t, std::uint32_t>, 6> kModes{
      {{512, 10}, {512, 20}, {1024, 10}, {1024, 20}, {2048, 10}, {4096, 5}}};
  const bool known = std::any_of(kModes.begin(), kModes.end(),
                                 [&](const auto& m) { return m.first == c && m.second == f; });
  if (!known) return false;
  columns = c;
  fps = f;
  return true;
}

SensorMetadata parse_root(const json& root, const Parser& p) {
  if (!root.is_object()) p.fail("top level must be a JSON object");

  std::size_t present = 0;
  std::string missing;
  for (const char* key : kCurrentSections) {
    if (root.contains(key)) {
      ++present;
    } else {
      missing += missing.empty() ? key : std::string(", ") + key;
    }
  }
  if (present > 0 && present < kCurrentSections.size()) {
    p.fail("mixes the legacy and the current layout: current-layout sections missing: " + missing);
  }

  SensorMetadata m;
  m.legacy_layout = (present == 0);
  // In the legacy layout every section is the root object itself.
  const json* sensor = m.legacy_layout ? &root : Parser::find(&root, "sensor_info");
  const json* config = m.legacy_layout ? &root : Parser::find(&root, "config_params");
  const json* beam = m.legacy_layout ? &root : Parser::find(&root, "beam_intrinsics");
  const json* lidar_intr = m.legacy_layout ? &root : Parser::find(&root, "lidar_intrinsics");
  const json* imu_intr = m.legacy_layout ? &root : Parser::find(&root, "imu_intrinsics");
  const json* format = Parser::find(&root, m.legacy_layout ? "data_format" : "lidar_data_format");
  const std::string fmt = m.legacy_layout ? "data_format." : "lidar_data_format.";
  const std::string cfg = m.legacy_layout ? "" : "config_params.";
  // Old firmware answered unknown commands with a string; the vendor treats it as absent.
  if (format != nullptr && !format->is_object()) format = nullptr;

  // Identity.
  m.prod_line = p.get_string(Parser::find(sensor, "prod_line"));
  m.firmware = p.get_string(Parser::find(sensor, "build_rev"));
  m.image_rev = p.get_string(Parser::find(sensor, "image_rev"));
  const json* sn_value = Parser::find(sensor, "prod_sn");
  if (sn_value != nullptr && sn_value->is_number_unsigned())
    m.serial = sn_value->get<std::uint64_t>();
  const std::string sn = p.get_string(sn_value);
  if (!sn.empty()) {
    std::uint64_t value = 0;
    const auto r = std::from_chars(sn.data(), sn.data() + sn.size(), value);
    if (r.ec == std::errc{} && r.ptr == sn.data() + sn.size()) m.serial = value;
  }
  if (const json* v = Parser::find(sensor, "initialization_id"); v != nullptr && !v->is_null()) {
    m.init_id = static_cast<std::uint32_t>(p.get_uint(*v, "initialization_id", 0, 0xFFFFFFu));
  }

  // Configuration.
  std::uint32_t mode_columns = 0;
  double mode_fps = 0.0;
  if (const json* v = Parser::find(config, "lidar_mode"); v != nullptr) {
    if (!v->is_string()) p.fail(cfg + "lidar_mode must be a string");
    m.lidar_mode = v->get<std::string>();
    if (!parse_lidar_mode(m.lidar_mode, mode_columns, mode_fps)) {
      p.fail(cfg + "lidar_mode \"" + m.lidar_mode + "\" is not a known lidar mode");
    }
  }
  if (const json* v = Parser::find(config, "udp_port_lidar"); v != nullptr && !v->is_null()) {
    m.udp_port_lidar = static_cast<std::uint16_t>(p.get_uint(*v, cfg + "udp_port_lidar", 0, 65535));
  }
  if (const json* v = Parser::find(config, "udp_port_imu"); v != nullptr && !v->is_null()) {
    m.udp_port_imu = static_cast<std::uint16_t>(p.get_uint(*v, cfg + "udp_port_imu", 0, 65535));
  }

  // Data format: a present block must be complete; an absent one means the vendor's defaults
  // for the lidar mode.
  if (format != nullptr) {
    const json* cols = Parser::find(format, "columns_per_frame");
    if (cols == nullptr) p.fail("missing key " + fmt + "columns_per_frame");
    m.columns_per_frame = static_cast<std::uint32_t>(
        p.get_uint(*cols, fmt + "columns_per_frame", 1, kMaxColumnsPerFrame));
    const json* rows = Parser::find(format, "pixels_per_column");
    if (rows == nullptr) p.fail("missing key " + fmt + "pixels_per_column");
    m.pixels_per_column = static_cast<std::uint32_t>(
        p.get_uint(*rows, fmt + "pixels_per_column", 1, kMaxPixelsPerColumn));
    if (const json* v = Parser::find(format, "columns_per_packet"); v != nullptr) {
      m.columns_per_packet = static_cast<std::uint32_t>(
          p.get_uint(*v, fmt + "columns_per_packet", 1, kMaxColumnsPerFrame));
    }
  } else {
    if (m.lidar_mode.empty()) {
      p.fail("missing key " + cfg + "lidar_mode (needed when there is no " +
             fmt.substr(0, fmt.size() - 1) + ")");
    }
    m.columns_per_frame = mode_columns;
    m.pixels_per_column = kDefaultPixelsPerColumn;
    m.columns_per_packet = kDefaultColumnsPerPacket;
  }
  if (m.columns_per_packet > m.columns_per_frame) {
    p.fail(fmt + "columns_per_packet = " + std::to_string(m.columns_per_packet) +
           " must be in [1, columns_per_frame]");
  }

  if (const json* v = Parser::find(format, "pixel_shift_by_row"); v != nullptr) {
    const auto shifts = p.get_numbers(*v, fmt + "pixel_shift_by_row");
    if (shifts.size() != m.pixels_per_column) {
      p.fail(fmt + "pixel_shift_by_row has " + std::to_string(shifts.size()) +
             " entries, expected pixels_per_column = " + std::to_string(m.pixels_per_column));
    }
    m.pixel_shift_by_row.reserve(shifts.size());
    const auto width = static_cast<double>(m.columns_per_frame);
    for (std::size_t i = 0; i < shifts.size(); ++i) {
      const std::string entry = fmt + "pixel_shift_by_row[" + std::to_string(i) + "]";
      if (shifts[i] != std::floor(shifts[i]))
        p.fail(entry + " = " + number_text(shifts[i]) + " is not an integer");
      p.check_range(shifts[i], entry, -width, width);
      m.pixel_shift_by_row.push_back(static_cast<int>(shifts[i]));
    }
  } else {
    m.pixel_shift_by_row = default_pixel_shift(m.columns_per_frame, m.pixels_per_column);
  }

  m.column_window = {0, m.columns_per_frame - 1};
  if (const json* v = Parser::find(format, "column_window"); v != nullptr) {
    const auto w = p.get_numbers(*v, fmt + "column_window");
    if (w.size() != 2) p.fail(fmt + "column_window must have 2 entries");
    for (std::size_t i = 0; i < 2; ++i) {
      if (w[i] < 0 || w[i] >= m.columns_per_frame || w[i] != std::floor(w[i])) {
        p.fail(fmt + "column_window entry " + std::to_string(w[i]) + " outside [0, " +
               std::to_string(m.columns_per_frame - 1) + "]");
      }
      m.column_window[i] = static_cast<std::uint32_t>(w[i]);
    }
  }

  const json* profile = Parser::find(format, "udp_profile_lidar");
  if (profile == nullptr) profile = Parser::find(config, "udp_profile_lidar");
  if (profile != nullptr) {
    if (!profile->is_string()) p.fail(fmt + "udp_profile_lidar must be a string");
    m.udp_profile_lidar_name = profile->get<std::string>();
    const auto it = std::find_if(kProfileNames.begin(), kProfileNames.end(),
                                 [&](const auto& e) { return m.udp_profile_lidar_name == e.name; });
    if (it == kProfileNames.end()) {
      p.fail(fmt + "udp_profile_lidar \"" + m.udp_profile_lidar_name + "\" is not a known profile");
    }
    m.udp_profile_lidar = it->profile;
  }

  const json* imu_profile = Parser::find(format, "udp_profile_imu");
  if (imu_profile == nullptr) imu_profile = Parser::find(config, "udp_profile_imu");
  if (imu_profile != nullptr) {
    const std::string name = p.get_string(imu_profile);
    if (name == "LEGACY") {
      m.udp_profile_imu = ImuProfile::kLegacy;
    } else if (name == "ACCEL32_GYRO32_NMEA") {
      m.udp_profile_imu = ImuProfile::kAccel32Gyro32Nmea;
    } else if (name == "OFF") {
      m.udp_profile_imu = ImuProfile::kOff;
    } else {
      p.fail(fmt + "udp_profile_imu \"" + name + "\" is not a known IMU profile");
    }
  }
  if (const json* imu_fmt = Parser::find(&root, "imu_data_format"); imu_fmt != nullptr) {
    if (const json* v = Parser::find(imu_fmt, "imu_measurements_per_packet"); v != nullptr) {
      m.imu_measurements_per_packet = static_cast<std::uint32_t>(
          p.get_uint(*v, "imu_data_format.imu_measurements_per_packet", 0, 1024));
    }
  }

  const json* header = Parser::find(format, "header_type");
  if (header == nullptr) header = Parser::find(config, "header_type");
  if (header != nullptr) {
    const std::string name = p.get_string(header);
    if (name == "STANDARD") {
      m.header_type = HeaderType::kStandard;
    } else if (name == "FUSA") {
      m.header_type = HeaderType::kFusa;
    } else {
      p.fail(fmt + "header_type \"" + name + "\" is not STANDARD or FUSA");
    }
  } else if (m.udp_profile_lidar == Profile::kFusaRng15Rfl8Nir8Dual) {
    m.header_type = HeaderType::kFusa;
  }

  if (const json* v = Parser::find(format, "fps"); v != nullptr && !v->is_null()) {
    if (!v->is_number()) p.fail(fmt + "fps must be a number");
    m.fps = v->get<double>();
    if (!(m.fps > 0.0 && m.fps <= kMaxFps)) {
      p.fail(fmt + "fps = " + number_text(m.fps) + " is outside (0, " + number_text(kMaxFps) + "]");
    }
  } else {
    m.fps = mode_fps;
  }

  const std::string zm_dest = p.get_string(Parser::find(config, "udp_dest_zm"));
  const json* zm_port = Parser::find(config, "udp_port_zm");
  m.zone_monitoring_enabled = !zm_dest.empty() && zm_port != nullptr && zm_port->is_number() &&
                              zm_port->get<double>() != 0;

  // The vendor reads a zero lidar port or an empty destination as "lidar data disabled".
  const json* port = Parser::find(config, "udp_port_lidar");
  const json* dest = Parser::find(config, "udp_dest");
  if (dest == nullptr) dest = Parser::find(config, "udp_ip");
  if ((port != nullptr && port->is_number() && port->get<double>() == 0) ||
      (dest != nullptr && dest->is_string() && dest->get<std::string>().empty())) {
    m.udp_profile_lidar = Profile::kOff;
  }

  // Beam intrinsics.
  const std::string bi = m.legacy_layout ? "" : "beam_intrinsics.";
  for (const auto* key : {"beam_altitude_angles", "beam_azimuth_angles"}) {
    const json* v = Parser::find(beam, key);
    if (v == nullptr || v->is_null()) p.fail("missing key " + bi + key);
    auto angles = p.get_numbers(*v, bi + key);
    if (angles.size() != m.pixels_per_column) {
      p.fail(bi + key + " has " + std::to_string(angles.size()) +
             " entries, expected pixels_per_column = " + std::to_string(m.pixels_per_column));
    }
    const bool altitude = std::string_view(key) == "beam_altitude_angles";
    const double limit = altitude ? kMaxAltitudeDeg : kMaxAzimuthDeg;
    for (std::size_t i = 0; i < angles.size(); ++i) {
      p.check_range(angles[i], bi + key + "[" + std::to_string(i) + "]", -limit, limit);
    }
    if (altitude) {
      if (std::all_of(angles.begin(), angles.end(), [](double a) { return a == 0.0; })) {
        p.fail(bi + key + " are all zero (uncalibrated sensor)");
      }
      m.beam_altitude_angles = std::move(angles);
    } else {
      m.beam_azimuth_angles = std::move(angles);
    }
  }
  if (const json* v = Parser::find(beam, "lidar_origin_to_beam_origin_mm");
      v != nullptr && v->is_number()) {
    m.lidar_origin_to_beam_origin_mm = v->get<double>();
    p.check_range(m.lidar_origin_to_beam_origin_mm, bi + "lidar_origin_to_beam_origin_mm",
                  -kMaxTranslationMm, kMaxTranslationMm);
  } else {
    m.lidar_origin_to_beam_origin_mm = default_lidar_origin_to_beam_origin(m.prod_line);
  }
  auto beam_default = kIdentity;
  beam_default[3] = m.lidar_origin_to_beam_origin_mm;
  m.beam_to_lidar_transform = p.get_transform(Parser::find(beam, "beam_to_lidar_transform"),
                                              bi + "beam_to_lidar_transform", beam_default,
                                              kMaxTranslationMm);
  m.lidar_to_sensor_transform =
      p.get_transform(Parser::find(lidar_intr, "lidar_to_sensor_transform"),
                      "lidar_to_sensor_transform", kDefaultLidarToSensor, kMaxTranslationMm);
  m.imu_to_sensor_transform = p.get_transform(Parser::find(imu_intr, "imu_to_sensor_transform"),
                                              "imu_to_sensor_transform", kDefaultImuToSensor,
                                              kMaxTranslationMm);
  m.extrinsic = p.get_transform(Parser::find(Parser::find(&root, "ouster-sdk"), "extrinsic"),
                                "ouster-sdk.extrinsic", kIdentity, kMaxExtrinsicTranslationM);

  if (const std::size_t bytes = lidar_packet_size(m); bytes > kMaxUdpPayload) {
    p.fail(fmt + "pixels_per_column = " + std::to_string(m.pixels_per_column) +
           " and columns_per_packet = " + std::to_string(m.columns_per_packet) + " make " +
           m.udp_profile_lidar_name + " lidar packets of " + std::to_string(bytes) +
           " bytes, more than a UDP datagram holds (" + std::to_string(kMaxUdpPayload) + ")");
  }
  return m;
}

}  // namespace

std::uint32_t SensorMetadata::returns() const noexcept {
  switch (udp_profile_lidar) {
    case Profile::kRng19Rfl8Sig16Nir16Dual:
    case Profile::kRng15Rfl8Nir8Dual:
    case Profile::kFusaRng15Rfl8Nir8Dual: return 2;
    default: return 1;
  }
}

std::uint32_t SensorMetadata::valid_columns_per_frame() const noexcept {
  const auto [first, last] = column_window;
  return first <= last ? last - first + 1 : last + (columns_per_frame - first) + 1;
}

std::uint32_t SensorMetadata::packets_per_frame() const noexcept {
  if (udp_profile_lidar == Profile::kOff || columns_per_packet == 0) return 0;
  const std::uint32_t first_packet = column_window[0] / columns_per_packet;
  const std::uint32_t last_packet = column_window[1] / columns_per_packet;
  const std::uint32_t max_packets =
      (columns_per_frame + columns_per_packet - 1) / columns_per_packet;
  if (column_window[1] < column_window[0]) {
    // The window wraps through 0: packets [first, max) and [0, last].
    if (first_packet == last_packet) return max_packets;
    return (max_packets - first_packet) + last_packet + 1;
  }
  return last_packet - first_packet + 1;
}

bool SensorMetadata::in_window(std::uint32_t m_id) const noexcept {
  const auto [first, last] = column_window;
  return first <= last ? (m_id >= first && m_id <= last) : (m_id >= first || m_id <= last);
}

SensorMetadata parse_metadata(std::string_view text, std::string_view name_for_errors) {
  const Parser p(name_for_errors);
  json root;
  try {
    root = json::parse(text.begin(), text.end());
  } catch (const json::parse_error& e) {
    p.fail(std::string("invalid JSON: ") + e.what());
  }
  try {
    return parse_root(root, p);
  } catch (const json::exception& e) {
    // Type surprises deep in the file; keep the file name in the message.
    p.fail(std::string("unexpected JSON content: ") + e.what());
  }
}

SensorMetadata load_metadata(const std::filesystem::path& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) throw std::runtime_error("ouster metadata " + path.string() + ": cannot open file");
  std::ostringstream buf;
  buf << in.rdbuf();
  if (in.bad()) throw std::runtime_error("ouster metadata " + path.string() + ": read error");
  return parse_metadata(buf.str(), path.filename().string());
}

std::string write_metadata(const SensorMetadata& m) {
  json sensor_info = {{"prod_line", m.prod_line},
                      {"prod_sn", std::to_string(m.serial)},
                      {"build_rev", m.firmware},
                      {"image_rev", m.image_rev}};
  if (m.init_id) sensor_info["initialization_id"] = *m.init_id;

  json config = {{"udp_port_lidar", m.udp_port_lidar},
                 {"udp_port_imu", m.udp_port_imu},
                 {"udp_profile_lidar", m.udp_profile_lidar_name}};
  if (!m.lidar_mode.empty()) config["lidar_mode"] = m.lidar_mode;
  if (m.udp_profile_lidar == Profile::kOff) config["udp_dest"] = "";

  const char* imu_profile = m.udp_profile_imu == ImuProfile::kAccel32Gyro32Nmea
                                ? "ACCEL32_GYRO32_NMEA"
                            : m.udp_profile_imu == ImuProfile::kOff ? "OFF"
                                                                    : "LEGACY";
  json format = {{"columns_per_frame", m.columns_per_frame},
                 {"pixels_per_column", m.pixels_per_column},
                 {"columns_per_packet", m.columns_per_packet},
                 {"pixel_shift_by_row", m.pixel_shift_by_row},
                 {"column_window", m.column_window},
                 {"udp_profile_lidar", m.udp_profile_lidar_name},
                 {"udp_profile_imu", imu_profile},
                 {"header_type", m.header_type == HeaderType::kFusa ? "FUSA" : "STANDARD"},
                 {"fps", m.fps}};

  json root = {{"sensor_info", sensor_info},
               {"config_params", config},
               {"lidar_data_format", format},
               {"beam_intrinsics",
                {{"beam_altitude_angles", m.beam_altitude_angles},
                 {"beam_azimuth_angles", m.beam_azimuth_angles},
                 {"lidar_origin_to_beam_origin_mm", m.lidar_origin_to_beam_origin_mm},
                 {"beam_to_lidar_transform", m.beam_to_lidar_transform}}},
               {"lidar_intrinsics", {{"lidar_to_sensor_transform", m.lidar_to_sensor_transform}}},
               {"imu_intrinsics", {{"imu_to_sensor_transform", m.imu_to_sensor_transform}}},
               {"calibration_status", json::object()},
               {"ouster-sdk", {{"extrinsic", m.extrinsic}}}};
  if (m.imu_measurements_per_packet != 0) {
    root["imu_data_format"] = {{"imu_measurements_per_packet", m.imu_measurements_per_packet}};
  }
  return root.dump(2) + "\n";
}

std::string_view profile_name(Profile profile) noexcept {
  for (const auto& e : kProfileNames) {
    if (e.profile == profile && profile != Profile::kUnsupported) return e.name;
  }
  return "UNSUPPORTED";
}

std::size_t lidar_packet_size(const SensorMetadata& m) noexcept {
  std::size_t chan = 0;
  switch (m.udp_profile_lidar) {
    case Profile::kLegacy: chan = 12; break;
    case Profile::kRng19Rfl8Sig16Nir16: chan = 12; break;
    case Profile::kRng19Rfl8Sig16Nir16Dual: chan = 16; break;
    case Profile::kRng15Rfl8Nir8: chan = 4; break;
    case Profile::kRng15Rfl8Nir8Dual:
    case Profile::kFusaRng15Rfl8Nir8Dual: chan = 8; break;
    case Profile::kOff:
    case Profile::kUnsupported: return 0;
  }
  const bool legacy = m.udp_profile_lidar == Profile::kLegacy;
  const std::size_t col = (legacy ? 16 : 12) + m.pixels_per_column * chan + (legacy ? 4 : 0);
  return (legacy ? 0 : 64) + m.columns_per_packet * col;
}

std::size_t imu_packet_size(const SensorMetadata& m) noexcept {
  switch (m.udp_profile_imu) {
    case ImuProfile::kLegacy: return 48;
    case ImuProfile::kAccel32Gyro32Nmea: return 32 + 100 + m.imu_measurements_per_packet * 36 + 32;
    case ImuProfile::kOff: return 0;
  }
  return 0;
}

std::vector<std::uint32_t> beam_rows(const SensorMetadata& m) {
  const std::size_t n = m.pixels_per_column;
  std::vector<std::uint32_t> order(n);
  std::iota(order.begin(), order.end(), 0u);
  std::stable_sort(order.begin(), order.end(), [&](std::uint32_t a, std::uint32_t b) {
    return m.beam_altitude_angles[a] > m.beam_altitude_angles[b];
  });
  std::vector<std::uint32_t> rows(n);
  for (std::uint32_t r = 0; r < n; ++r) rows[order[r]] = r;
  return rows;
}

}  // namespace ldn::drivers::ouster
