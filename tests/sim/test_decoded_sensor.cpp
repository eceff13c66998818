// DecodedSensor: the simulation's model of a real sensor, measured from a decoded frame, and
// the metadata of a simulated Ouster unit (what `simulate --scene capture` and the simulated
// Ouster captures rest on).

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <numbers>
#include <stdexcept>
#include <vector>

#include "ldn/drivers/ouster/metadata.hpp"
#include "ldn/sim/decoded_sensor.hpp"
#include "ldn/sim/simulated_metadata.hpp"

namespace sim = ldn::sim;
namespace core = ldn::core;

namespace {

constexpr double kPi = std::numbers::pi;

/// A frame whose pixel (r, c) sees a point at 10 m, elevation elevations[r] (+ a small
/// per-column wobble), azimuth start - 2 pi (c + 1/2) / cols (the sensors turn clockwise seen
/// from above: atan2(y, x) falls from column to column); rows listed in `empty_rows` have no
/// returns.
core::RangeImage frame_with(const std::vector<float>& elevations, std::uint32_t cols, double start,
                            std::vector<std::uint32_t> empty_rows = {}) {
  core::RangeImage frame({static_cast<std::uint32_t>(elevations.size()), cols, 1});
  for (std::uint32_t r = 0; r < frame.rows(); ++r) {
    if (std::find(empty_rows.begin(), empty_rows.end(), r) != empty_rows.end()) continue;
    for (std::uint32_t c = 0; c < cols; ++c) {
      const double el = elevations[r] + (c % 3 == 0 ? 1e-4 : 0.0);
      const double az = start - 2.0 * kPi * (c + 0.5) / cols;
      frame.set_pixel(frame.index(0, r, c), 10.0f,
                      static_cast<float>(10 * std::cos(el) * std::cos(az)),
                      static_cast<float>(10 * std::cos(el) * std::sin(az)),
                      static_cast<float>(10 * std::sin(el)), 1.0f, core::ReturnType::kStrongest, 0);
    }
  }
  return frame;
}

}  // namespace

TEST(DecodedSensor, RowElevationsAreTheMediansOfEachRowsReturns) {
  const std::vector<float> beams = {0.10f, 0.02f, -0.05f, -0.20f};
  const auto measured =
      sim::decoded_row_elevations_rad(frame_with(beams, 90, 0.3), {0.5f, 0.4f, 0.3f, 0.2f});
  ASSERT_EQ(measured.size(), beams.size());
  for (std::size_t r = 0; r < beams.size(); ++r) EXPECT_NEAR(measured[r], beams[r], 2e-5) << r;
}

TEST(DecodedSensor, RowsWithoutReturnsTakeTheDecodersTable) {
  const std::vector<float> beams = {0.10f, 0.02f, -0.05f, -0.20f};
  const std::vector<float> table = {0.11f, 0.03f, -0.04f, -0.19f};
  const auto measured = sim::decoded_row_elevations_rad(frame_with(beams, 90, 0.3, {2}), table);
  EXPECT_EQ(measured[2], table[2]);
  EXPECT_NEAR(measured[1], beams[1], 2e-5);
  // A row with neither returns nor a table entry cannot be modelled.
  EXPECT_THROW((void)sim::decoded_row_elevations_rad(frame_with(beams, 90, 0.3, {3}), {0.1f, 0.0f}),
               std::runtime_error);
}

TEST(DecodedSensor, RowsOutOfOrderFallBackToTheDecodersTable) {
  // Measured rows that do not descend would reorder the grid: the decoder's table is kept.
  const std::vector<float> crossed = {0.10f, -0.05f, 0.02f, -0.20f};
  const std::vector<float> table = {0.11f, 0.03f, -0.04f, -0.19f};
  EXPECT_EQ(sim::decoded_row_elevations_rad(frame_with(crossed, 90, 0.3), table), table);
}

TEST(DecodedSensor, FirstColumnAzimuthHoldsAcrossTheWrapBehindTheSensor) {
  for (const double start : {0.3, kPi - 0.01, -kPi + 0.005, -2.0}) {
    const double got = sim::decoded_first_column_azimuth_rad(frame_with({0.0f, -0.1f}, 360, start));
    EXPECT_NEAR(std::remainder(got - start, 2.0 * kPi), 0.0, 1e-5) << start;
  }
  EXPECT_THROW((void)sim::decoded_first_column_azimuth_rad(frame_with({0.0f}, 8, 0.0, {0})),
               std::runtime_error);
}

TEST(DecodedSensor, OusterFamilyFromTheProductLine) {
  EXPECT_EQ(sim::ouster_family("OS-1-128"), sim::OusterFamily::kOs1);
  EXPECT_EQ(sim::ouster_family("OS0-32"), sim::OusterFamily::kOs0);
  EXPECT_EQ(sim::ouster_family("OS-2-128-U1"), sim::OusterFamily::kOs2);
  for (const char* other : {"OS-3-64", "VLP-16", "OS", ""})
    EXPECT_THROW((void)sim::ouster_family(other), std::runtime_error) << other;
}

TEST(DecodedSensor, VelodyneModelsMapToTheSimulatedCharacteristics) {
  namespace velodyne = ldn::drivers::velodyne;
  EXPECT_EQ(sim::velodyne_characteristics(velodyne::Model::kHdl32e), sim::SensorKind::kVlp16);
  EXPECT_EQ(sim::velodyne_characteristics(velodyne::Model::kVlp32c), sim::SensorKind::kVlp32c);
  EXPECT_EQ(sim::velodyne_characteristics(velodyne::Model::kHdl64eS2), sim::SensorKind::kHdl64e);
  EXPECT_EQ(sim::velodyne_characteristics(velodyne::Model::kVls128), sim::SensorKind::kVls128);
}

TEST(DecodedSensor, DecodedVelodyneSensorKeepsTheMeasuredBeamsAndGrid) {
  const std::vector<float> beams = {0.10f, 0.02f, -0.05f, -0.20f};
  ldn::drivers::SensorInfo info;
  info.vendor = "velodyne";
  info.model = "VLP-16";
  info.frame_rate_hz = 10.0;
  info.row_elevation_rad = {0.11f, 0.03f, -0.04f, -0.19f};
  const auto sensor = sim::decoded_sensor_model(info, frame_with(beams, 120, 0.7));
  EXPECT_EQ(sensor.name, "VLP-16");
  EXPECT_EQ(sensor.cols, 120u);
  EXPECT_FLOAT_EQ(sensor.rate_hz, 10.0f);
  ASSERT_EQ(sensor.rows(), beams.size());
  for (std::size_t r = 0; r < beams.size(); ++r)
    EXPECT_NEAR(sensor.elevation_rad[r], beams[r], 2e-5) << r;
  EXPECT_NEAR(sensor.first_column_azimuth_rad, 0.7, 1e-5);
  info.vendor = "hesai";
  EXPECT_THROW((void)sim::decoded_sensor_model(info, frame_with(beams, 120, 0.7)),
               std::runtime_error);
}

TEST(SimulatedMetadata, StaggeredBeamsDestaggerToOneAzimuthPerColumn) {
  auto sensor = sim::make_sensor_model(sim::SensorKind::kOs1_64);
  const auto m = sim::simulated_ouster_metadata(sensor, "OS-1-64");
  EXPECT_EQ(m.pixels_per_column, sensor.rows());
  EXPECT_EQ(m.columns_per_frame, sensor.cols);
  ASSERT_EQ(m.pixel_shift_by_row.size(), sensor.rows());
  for (std::uint32_t b = 0; b < sensor.rows(); ++b) {
    // A beam shifted by s columns looks s columns ahead: its azimuth offset is exactly s bins.
    EXPECT_DOUBLE_EQ(m.beam_azimuth_angles[b], 360.0 * m.pixel_shift_by_row[b] / sensor.cols) << b;
    EXPECT_NEAR(m.beam_altitude_angles[b], sensor.elevation_rad[b] * 180.0 / kPi, 1e-9) << b;
  }
  // The metadata is a valid sensor description: it survives the product's own parser.
  const auto parsed =
      ldn::drivers::ouster::parse_metadata(ldn::drivers::ouster::write_metadata(m), "simulated");
  EXPECT_EQ(parsed.pixel_shift_by_row, m.pixel_shift_by_row);
  EXPECT_EQ(parsed.udp_profile_lidar, ldn::drivers::ouster::Profile::kLegacy);
}
