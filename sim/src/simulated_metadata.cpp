// Ouster metadata of a simulated unit (simulated_metadata.hpp).

#include "ldn/sim/simulated_metadata.hpp"

#include <cmath>
#include <cstdint>

namespace ldn::sim {

namespace ouster = drivers::ouster;

ouster::SensorMetadata simulated_ouster_metadata(const SensorModel& sensor,
                                                 const std::string& prod_line,
                                                 ouster::Profile profile) {
  ouster::SensorMetadata m;
  m.prod_line = prod_line;
  m.firmware = "ldn-simulate";
  m.lidar_mode = std::to_string(sensor.cols) + "x" + std::to_string(std::lround(sensor.rate_hz));
  m.udp_port_lidar = 7502;
  m.udp_port_imu = 7503;
  m.fps = sensor.rate_hz;
  m.columns_per_frame = sensor.cols;
  m.pixels_per_column = sensor.rows();
  m.columns_per_packet = 16;
  m.column_window = {0, sensor.cols - 1};
  m.udp_profile_lidar = profile;
  m.udp_profile_lidar_name = std::string(ouster::profile_name(m.udp_profile_lidar));
  constexpr int kShiftAt1024[4] = {12, 4, -4, -12};
  for (std::uint32_t b = 0; b < sensor.rows(); ++b) {
    const int shift = kShiftAt1024[b % 4] * static_cast<int>(sensor.cols) / 1024;
    m.pixel_shift_by_row.push_back(shift);
    m.beam_altitude_angles.push_back(sensor.elevation_rad[b] * 180.0 / M_PI);
    m.beam_azimuth_angles.push_back(360.0 * shift / sensor.cols);
  }
  m.lidar_origin_to_beam_origin_mm = 0.0;
  m.beam_to_lidar_transform = {1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1};
  m.lidar_to_sensor_transform = {-1, 0, 0, 0, 0, -1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1};
  m.imu_to_sensor_transform = {1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1};
  m.extrinsic = {1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1};
  return m;
}

}  // namespace ldn::sim
