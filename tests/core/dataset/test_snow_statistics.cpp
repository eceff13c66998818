// Snow statistics on hand-made scans whose answers are known.

#include <gtest/gtest.h>

#include <cmath>
#include <stdexcept>
#include <vector>

#include "ldn/core/dataset/snow_statistics.hpp"

namespace ldn::core::dataset {
namespace {

TEST(SnowStatistics, NeighbourSharesCountOtherSnowPointsWithinEachRadius) {
  // A row of snow 0.15 m apart (each has a snow neighbour within 0.2 m), a snow pair 0.3 m apart
  // (within 0.5 m only), one snow point next to a wall of non-snow (not isolated, no snow near)
  // and one snow point alone (isolated).
  std::vector<Point> points;
  std::vector<std::uint8_t> snow;
  for (int k = 0; k < 4; ++k) {
    points.push_back({10.0f + 0.15f * k, 0.0f, 0.0f, 0.0f});
    snow.push_back(1);
  }
  points.push_back({0.0f, 10.0f, 0.0f, 0.0f});
  points.push_back({0.0f, 10.3f, 0.0f, 3.0f});
  snow.insert(snow.end(), {1, 1});
  points.push_back({-10.0f, 0.0f, 0.0f, 0.0f});
  snow.push_back(1);
  for (int k = 1; k <= 6; ++k) {
    points.push_back({-10.0f - 0.05f * k, 0.0f, 0.0f, 20.0f});
    snow.push_back(0);
  }
  points.push_back({0.0f, -20.0f, 0.0f, 0.0f});
  snow.push_back(1);
  SnowStatisticsAccumulator statistics;
  statistics.add_scan(points, snow);
  const SnowStatistics s = statistics.result();
  EXPECT_EQ(s.scans, 1u);
  EXPECT_EQ(s.points, points.size());
  EXPECT_EQ(s.snow_points, 8u);
  EXPECT_DOUBLE_EQ(s.snow_within_0_2m, 4.0 / 8.0);
  EXPECT_DOUBLE_EQ(s.snow_within_0_5m, 6.0 / 8.0);
  EXPECT_DOUBLE_EQ(s.isolated_0_5m, 1.0 / 8.0);
  // Nearest five: the row (3 other snow + far points) is mostly snow; the pair, the point at
  // the wall and the lone point are not.
  EXPECT_DOUBLE_EQ(s.nearest_five_mostly_snow, 4.0 / 8.0);
  EXPECT_DOUBLE_EQ(s.intensity_zero, 7.0 / 8.0);
  EXPECT_DOUBLE_EQ(s.intensity_max, 3.0);
}

TEST(SnowStatistics, PercentilesInterpolateLikeNumpyAndBandsSplitByElevation) {
  // Snow at ranges 1..11 m straight ahead (elevation 0): p50 = 6, p5 = 1.5, p99 = 10.9.
  std::vector<Point> points;
  std::vector<std::uint32_t> labels;
  for (int k = 1; k <= 11; ++k) {
    points.push_back({static_cast<float>(k), 0.0f, 0.0f, 0.0f});
    labels.push_back(110);
  }
  // Non-snow at -10, -4, 0 and +5 deg (10 m), and accumulated snow (111, a surface) at -4.
  for (const double deg : {-10.0, -4.0, 0.0, 5.0, -4.0}) {
    const double e = deg * M_PI / 180.0;
    points.push_back({static_cast<float>(10.0 * std::cos(e)), 3.0f,
                      static_cast<float>(10.0 * std::sin(e)), 5.0f});
  }
  labels.insert(labels.end(), {40, 40, 40, 40, 111});
  SnowStatisticsAccumulator statistics;
  statistics.add_scan(points, labels, 110);
  const SnowStatistics s = statistics.result();
  EXPECT_NEAR(s.range_m[0], 1.5, 1e-6);
  EXPECT_NEAR(s.range_m[2], 6.0, 1e-6);
  EXPECT_NEAR(s.range_m[5], 10.9, 1e-6);
  EXPECT_NEAR(s.height_m[1], 0.0, 1e-6);
  EXPECT_EQ(s.bands[0].points, 1u);
  EXPECT_EQ(s.bands[1].points, 2u);
  EXPECT_EQ(s.bands[2].points, 12u);
  EXPECT_EQ(s.bands[2].snow_points, 11u);
  EXPECT_EQ(s.bands[3].points, 1u);
  EXPECT_DOUBLE_EQ(s.bands[0].snow_share(), 0.0);
  EXPECT_DOUBLE_EQ(s.bands[2].snow_share(), 11.0 / 12.0);
}

TEST(SnowStatistics, ScansAreKeptApartAndEmptyInputIsHarmless) {
  // Two snow points at the same place in two scans are not neighbours.
  const std::vector<Point> one = {{5.0f, 0.0f, 0.0f, 0.0f}};
  const std::vector<std::uint8_t> snow = {1};
  SnowStatisticsAccumulator statistics;
  EXPECT_EQ(statistics.result().snow_points, 0u);
  statistics.add_scan(one, snow);
  statistics.add_scan(one, snow);
  statistics.add_scan(std::vector<Point>{}, std::vector<std::uint8_t>{});
  const SnowStatistics s = statistics.result();
  EXPECT_EQ(s.scans, 3u);
  EXPECT_EQ(s.snow_points, 2u);
  EXPECT_DOUBLE_EQ(s.snow_within_0_5m, 0.0);
  EXPECT_DOUBLE_EQ(s.isolated_0_5m, 1.0);
  const std::vector<std::uint8_t> too_few;
  EXPECT_THROW(statistics.add_scan(one, too_few), std::invalid_argument);
  EXPECT_THROW(statistics.add_scan(one, std::vector<std::uint32_t>{}, 110), std::invalid_argument);
}

}  // namespace
}  // namespace ldn::core::dataset
