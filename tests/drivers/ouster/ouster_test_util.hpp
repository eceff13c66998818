#pragma once
// Helpers shared by the Ouster test files: synthetic metadata.

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdint>
#include <vector>

#include "ldn/core/range_image.hpp"
#include "ldn/drivers/decoder.hpp"
#include "ldn/drivers/ouster/metadata.hpp"

namespace ldn::test::ouster {

namespace os = ldn::drivers::ouster;

/// Every lidar UDP profile the decoder knows.
inline constexpr std::array<os::Profile, 6> kAllProfiles{os::Profile::kLegacy,
                                                         os::Profile::kRng19Rfl8Sig16Nir16,
                                                         os::Profile::kRng19Rfl8Sig16Nir16Dual,
                                                         os::Profile::kRng15Rfl8Nir8,
                                                         os::Profile::kRng15Rfl8Nir8Dual,
                                                         os::Profile::kFusaRng15Rfl8Nir8Dual};

/// Metadata of a made-up sensor: altitude angles deliberately not in packet order (pairs
/// swapped) so that row sorting is exercised; a staggered pixel shift; non-trivial transforms.
inline os::SensorMetadata synthetic_metadata(os::Profile profile, std::uint32_t cols = 512,
                                             std::uint32_t rows = 16,
                                             std::array<std::uint32_t, 2> window = {0, 0}) {
  os::SensorMetadata m;
  m.prod_line = "OS-1-16-TEST";
  m.serial = 123456789012ull;
  m.init_id = 4242;
  m.lidar_mode = std::to_string(cols) + "x10";
  m.fps = 10.0;
  m.columns_per_frame = cols;
  m.pixels_per_column = rows;
  m.columns_per_packet = 16;
  m.udp_profile_lidar = profile;
  m.udp_profile_lidar_name = std::string(os::profile_name(profile));
  m.header_type = profile == os::Profile::kFusaRng15Rfl8Nir8Dual ? os::HeaderType::kFusa
                                                                 : os::HeaderType::kStandard;
  m.column_window = (window[0] == 0 && window[1] == 0) ? std::array<std::uint32_t, 2>{0, cols - 1}
                                                       : window;
  // 2° apart, closer for many beams so that every angle stays a real elevation (within ±90°).
  const double step = std::min(2.0, 90.0 / rows);
  for (std::uint32_t b = 0; b < rows; ++b) {
    const std::uint32_t k = (b % 2 == 0) ? b + 1 : b - 1;  // swapped pairs
    m.beam_altitude_angles.push_back(15.0 - step * k);
    m.beam_azimuth_angles.push_back(
        (b % 4 == 0) ? 3.1 : ((b % 4 == 1) ? 1.0 : ((b % 4 == 2) ? -1.0 : -3.1)));
    m.pixel_shift_by_row.push_back(static_cast<int>(3 * (3 - b % 4)));
  }
  m.lidar_origin_to_beam_origin_mm = 15.806;
  m.beam_to_lidar_transform = {1, 0, 0, 15.806, 0, 1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1};
  m.lidar_to_sensor_transform = {-1, 0, 0, 0, 0, -1, 0, 0, 0, 0, 1, 36.18, 0, 0, 0, 1};
  m.imu_to_sensor_transform = {1, 0, 0, 6.253, 0, 1, 0, -11.775, 0, 0, 1, 7.645, 0, 0, 0, 1};
  m.extrinsic = {1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1};
  m.udp_port_lidar = 7502;
  m.udp_port_imu = 7503;
  return m;
}

}  // namespace ldn::test::ouster
