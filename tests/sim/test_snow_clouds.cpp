// Clustered snow (wake, spray, passing vehicles, gusts): the beam model, the scans, and the
// statistics of the simulated snow against the measured real ones of
// docs/snowfall-simulation.md section 6.

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstring>
#include <memory>
#include <sstream>
#include <stdexcept>
#include <string>
#include <vector>

#include "common/alloc_counter.hpp"
#include "common/test_data.hpp"
#include "ldn/core/dataset/kitti.hpp"
#include "ldn/core/dataset/snow_statistics.hpp"
#include "ldn/sim/snow_clouds.hpp"
#include "sim_fixtures.hpp"

namespace ldn::sim {
namespace {

using core::dataset::SnowStatistics;
using core::dataset::SnowStatisticsAccumulator;
using test::clean_frame;

/// Frames of the city scene (10 m/s) and seeds of the clouds the statistics are measured on:
/// one seed is one drive, whose few scans may be dominated by one passing car.
constexpr std::uint64_t kFrames[] = {2, 3, 4};
constexpr std::uint64_t kSeeds[] = {1, 2, 3};
constexpr std::uint64_t kSeed = 5;

SnowCloudConfig city_clouds() {
  SnowCloudConfig config;
  config.ego_speed_m_s = test::city_config().ego_speed_m_s;
  config.sensor_height_m = test::city_config().sensor_height_m;
  return config;
}

/// The clustered snow of one clean frame (optionally after the physics model's flakes).
struct CloudyFrame {
  core::RangeImage image;
  std::vector<SnowOutcome> outcome;
  std::vector<std::uint8_t> label;
  SnowCloudStats stats;
};

CloudyFrame cloudy(const test::CleanFrame& clean, std::uint64_t frame, SnowCloudConfig config,
                   std::uint32_t layers = 1, std::uint64_t seed = kSeed) {
  CloudyFrame out;
  const auto& g = clean.image.geometry();
  out.image.allocate({g.rows, g.cols, layers});
  for (std::size_t p = 0; p < g.pixels_per_layer(); ++p) {
    if (!clean.image.valid(p)) continue;
    out.image.set_pixel(p, clean.image.range_m[p], clean.image.x_m[p], clean.image.y_m[p],
                        clean.image.z_m[p], clean.image.intensity[p],
                        layers == 1 ? core::ReturnType::kSingle : core::ReturnType::kStrongest,
                        clean.image.time_offset_ns[p]);
  }
  out.image.info = clean.image.info;
  std::copy(clean.image.column_time_ns.begin(), clean.image.column_time_ns.end(),
            out.image.column_time_ns.begin());
  std::copy(clean.image.column_valid.begin(), clean.image.column_valid.end(),
            out.image.column_valid.begin());
  out.outcome.assign(out.image.geometry().pixels(), SnowOutcome::kUnchanged);
  out.label.assign(out.image.geometry().pixels(), kLabelNotSnow);
  const SnowClouds clouds(clean.sensor, config);
  auto scratch = std::make_unique<SnowCloudScratch>();
  const double time_s = static_cast<double>(frame) / clean.sensor.rate_hz;
  if (!clouds.apply(out.image, seed, time_s, out.outcome, out.label, *scratch, &out.stats)) {
    out.outcome.clear();
  }
  return out;
}

void add_to(SnowStatisticsAccumulator& statistics, const core::RangeImage& image,
            const std::vector<std::uint8_t>& label) {
  std::vector<core::dataset::Point> points;
  std::vector<std::uint8_t> snow;
  for (std::size_t p = 0; p < image.geometry().pixels(); ++p) {
    if (!image.valid(p)) continue;
    points.push_back({image.x_m[p], image.y_m[p], image.z_m[p], image.intensity[p]});
    snow.push_back(label[p] == kLabelSnow);
  }
  statistics.add_scan(points, snow);
}

SnowStatistics clustered_statistics(SensorKind kind, const SnowCloudConfig& config,
                                    std::span<const std::uint64_t> seeds = kSeeds) {
  SnowStatisticsAccumulator statistics;
  for (const std::uint64_t seed : seeds) {
    for (const std::uint64_t frame : kFrames) {
      const CloudyFrame s = cloudy(clean_frame(kind, frame), frame, config, 1, seed);
      add_to(statistics, s.image, s.label);
    }
  }
  return statistics.result();
}

std::string describe(const SnowStatistics& s) {
  std::ostringstream o;
  o.precision(3);
  o << s.scans << " scans, " << s.points << " points, snow " << 100.0 * s.snow_share()
    << " %: within 0.5 m " << 100.0 * s.snow_within_0_5m << " %, 0.2 m "
    << 100.0 * s.snow_within_0_2m << " %, 5-NN mostly snow " << 100.0 * s.nearest_five_mostly_snow
    << " %, isolated " << 100.0 * s.isolated_0_5m << " %; range";
  for (const double r : s.range_m) o << " " << r;
  o << "; z";
  for (const double z : s.height_m) o << " " << z;
  o << "; bands";
  for (const auto& b : s.bands) o << " " << 100.0 * b.snow_share() << "%";
  o << "; intensity 0: " << 100.0 * s.intensity_zero << " %, max " << s.intensity_max;
  return o.str();
}

/// The ways simulated snow statistics differ from the measured real ones (section 6: 20 real
/// scans, 97.7 % within 0.5 m, 84.3 % within 0.2 m, 2.3 % isolated, range p5 4.0 / p50 6.6 m,
/// z p50 -0.03 m, <= 1 % of the points below -6 deg are snow against 8-9 % from -2 deg up,
/// 98.7 % of snow at intensity 0). Empty when the simulation looks like real snow.
std::vector<std::string> differences_from_real_snow(const SnowStatistics& s) {
  std::vector<std::string> out;
  const auto check = [&](bool ok, const std::string& what) {
    if (!ok) out.push_back(what);
  };
  check(s.snow_points >= 1000, "fewer than 1000 snow points");
  check(std::abs(s.snow_within_0_2m - 0.843) <= 0.08, "share with a snow point within 0.2 m");
  check(std::abs(s.snow_within_0_5m - 0.977) <= 0.03, "share with a snow point within 0.5 m");
  check(s.isolated_0_5m <= 0.05, "isolated share");
  check(std::abs(s.range_m[2] - 6.6) <= 1.5, "median range");
  check(s.range_m[0] >= 3.0, "range p5");
  check(std::abs(s.height_m[1] - (-0.03)) <= 0.3, "median height");
  const std::size_t up_points = s.bands[2].points + s.bands[3].points;
  const std::size_t up_snow = s.bands[2].snow_points + s.bands[3].snow_points;
  const double up_share = up_points == 0 ? 0.0 : static_cast<double>(up_snow) / up_points;
  check(s.bands[0].snow_share() < up_share, "elevation trend (below -6 deg vs above -2 deg)");
  check(s.intensity_zero >= 0.95, "share of snow at intensity exactly 0");
  return out;
}

std::string joined(const std::vector<std::string>& items) {
  std::string out;
  for (const auto& item : items) out += (out.empty() ? "" : ", ") + item;
  return out;
}

// ---- configuration -------------------------------------------------------------------------

TEST(SnowCloudConfig, ValidateNamesTheFieldAndItsValue) {
  EXPECT_NO_THROW(SnowCloudConfig{}.validate());
  SnowCloudConfig c;
  c.ego_speed_m_s = -1.0;
  try {
    c.validate();
    ADD_FAILURE() << "a negative speed was accepted";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("ego_speed_m_s = -1"), std::string::npos) << e.what();
  }
  c = {};
  c.particle_mean_diameter_mm = 0.0;
  EXPECT_THROW(c.validate(), std::invalid_argument);
  c = {};
  c.wake_extinction_per_m = std::nan("");
  EXPECT_THROW(c.validate(), std::invalid_argument);
  c = {};
  c.wake_puffs = 200;
  EXPECT_THROW(c.validate(), std::invalid_argument);
  EXPECT_THROW(SnowClouds(make_sensor_model(SensorKind::kVlp16), c), std::invalid_argument);
}

// ---- the beam model ------------------------------------------------------------------------

TEST(SnowCloudBeam, HitProbabilityFollowsBeerLambert) {
  // One puff straddling the beam: 2 m of path at k = 0.5 / m, so P(hit) = 1 - exp(-1).
  const SnowClouds clouds(make_sensor_model(SensorKind::kHdl64e), SnowCloudConfig{});
  auto scratch = std::make_unique<SnowCloudScratch>();
  scratch->puff_count = 1;
  scratch->puffs[0] = SnowPuff{6.0f, 0.0f, 0.0f, 1.0f, 5.0f, 5.0f, 0.5f, 0.0f, 1.0f,
                               CloudSource::kGust};
  const float ahead[3] = {1.0f, 0.0f, 0.0f};
  Rng rng(3);
  int hits = 0;
  double range_sum = 0.0;
  constexpr int kTrials = 20000;
  for (int k = 0; k < kTrials; ++k) {
    bool truncated = false;
    const CloudHit h = clouds.trace(ahead, 30.0, rng.exponential(1.0), *scratch, truncated);
    EXPECT_NEAR(h.optical_depth, 1.0, 1e-5);
    if (!h.hit) continue;
    ++hits;
    EXPECT_GE(h.range_m, 5.0 - 1e-5);
    EXPECT_LE(h.range_m, 7.0 + 1e-5);
    range_sum += h.range_m;
  }
  EXPECT_NEAR(static_cast<double>(hits) / kTrials, 1.0 - std::exp(-1.0), 0.01);
  // Truncated exponential over [5, 7] with rate 0.5: mean 5 + 2 - 2 / (e - 1) ... = 5.92.
  const double mean_offset = 1.0 / 0.5 - 2.0 / (std::exp(1.0) - 1.0);
  EXPECT_NEAR(range_sum / hits - 5.0, mean_offset, 0.03);
  // A target in front of the puff stops the beam before it: no optical depth.
  bool truncated = false;
  EXPECT_EQ(clouds.trace(ahead, 4.0, 0.0, *scratch, truncated).optical_depth, 0.0);
}

TEST(SnowCloudBeam, OverlappingPuffsAddTheirExtinction) {
  const SnowClouds clouds(make_sensor_model(SensorKind::kHdl64e), SnowCloudConfig{});
  auto scratch = std::make_unique<SnowCloudScratch>();
  scratch->puff_count = 2;
  scratch->puffs[0] = SnowPuff{6.0f, 0.0f, 0.0f, 1.0f, 5.0f, 5.0f, 0.5f, 0.0f, 1.0f,
                               CloudSource::kWake};
  scratch->puffs[1] = SnowPuff{7.0f, 0.0f, 0.0f, 1.0f, 5.0f, 5.0f, 1.0f, 0.0f, 1.0f,
                               CloudSource::kWake};
  const float ahead[3] = {1.0f, 0.0f, 0.0f};
  bool truncated = false;
  // [5, 7] at 0.5 and [6, 8] at 1.0: tau = 1 + 2 = 3; 0.5 at 6, then 1.5 / m: 1.25 at 6.5.
  const CloudHit h = clouds.trace(ahead, 30.0, 1.25, *scratch, truncated);
  EXPECT_NEAR(h.optical_depth, 3.0, 1e-5);
  ASSERT_TRUE(h.hit);
  EXPECT_NEAR(h.range_m, 6.0 + 0.75 / 1.5, 1e-5);
}

// ---- whole scans ---------------------------------------------------------------------------

TEST(SnowCloudScan, ClusteredSnowLooksLikeTheMeasuredRealSnowOnHdl64e) {
  const SnowStatistics s = clustered_statistics(SensorKind::kHdl64e, city_clouds());
  const auto differences = differences_from_real_snow(s);
  EXPECT_TRUE(differences.empty()) << joined(differences) << "\n" << describe(s);
  std::cout << "HDL-64E " << describe(s) << "\n";
}

TEST(SnowCloudScan, ClusteredSnowLooksLikeTheMeasuredRealSnowOnVlp32c) {
  const SnowStatistics s = clustered_statistics(SensorKind::kVlp32c, city_clouds());
  const auto differences = differences_from_real_snow(s);
  EXPECT_TRUE(differences.empty()) << joined(differences) << "\n" << describe(s);
  std::cout << "VLP-32C " << describe(s) << "\n";
}

TEST(SnowStatisticsOnRealSnow, WadsTrainMatchesTheMeasuredTable) {
  const auto root = ldn::test::shared_data("real-snow/wads-train");
  LDN_REQUIRE_SHARED_DATA(root);
  const auto dataset = core::dataset::Dataset::open(root);
  SnowStatisticsAccumulator statistics;
  for (const auto& frame : dataset.frames()) {
    const core::dataset::Scan scan = dataset.read(frame);
    statistics.add_scan(scan.points, scan.labels, core::dataset::kSemanticKittiFallingSnow);
  }
  const SnowStatistics s = statistics.result();
  // The table of docs/snowfall-simulation.md section 6, "real, 20 scans", to its precision.
  EXPECT_EQ(s.scans, 20u);
  EXPECT_NEAR(s.snow_share(), 0.053, 0.0005);
  EXPECT_NEAR(s.snow_within_0_5m, 0.977, 0.0005);
  EXPECT_NEAR(s.snow_within_0_2m, 0.843, 0.0005);
  EXPECT_NEAR(s.nearest_five_mostly_snow, 0.991, 0.0005);
  EXPECT_NEAR(s.isolated_0_5m, 0.023, 0.0005);
  const double range[] = {4.0, 5.4, 6.6, 8.0, 11.0, 15.5};
  for (std::size_t k = 0; k < 6; ++k) EXPECT_NEAR(s.range_m[k], range[k], 0.05) << k;
  const double height[] = {-0.53, -0.03, 1.07};
  for (std::size_t k = 0; k < 3; ++k) EXPECT_NEAR(s.height_m[k], height[k], 0.005) << k;
  EXPECT_LE(s.bands[0].snow_share(), 0.01);
  EXPECT_NEAR(s.bands[1].snow_share(), 0.03, 0.005);
  EXPECT_NEAR(s.bands[2].snow_share(), 0.085, 0.005);
  EXPECT_NEAR(s.bands[3].snow_share(), 0.09, 0.005);
  // Section 5 quotes 98.7 % for WADS as a whole; these 20 scans have 98.0 %.
  EXPECT_NEAR(s.intensity_zero, 0.98, 0.005);
  // And the real snow passes the check the simulation is held to.
  const auto differences = differences_from_real_snow(s);
  EXPECT_TRUE(differences.empty()) << joined(differences);
  std::cout << "WADS " << describe(s) << "\n";
}

TEST(SnowCloudScan, PhysicsFlakesAloneDoNotLookLikeRealSnow) {
  // The check above can fail: the isolated flakes of the physics model (SnowyKITTI-like) are
  // too near and too sparse.
  SnowStatisticsAccumulator statistics;
  for (const std::uint64_t frame : kFrames) {
    const test::SnowyFrame s = test::snow(clean_frame(SensorKind::kHdl64e, frame),
                                          test::pool(1.5, 1.0), frame);
    add_to(statistics, s.image, s.label);
  }
  const SnowStatistics s = statistics.result();
  EXPECT_FALSE(differences_from_real_snow(s).empty()) << describe(s);
  std::cout << "physics " << describe(s) << "\n";
}

}  // namespace
}  // namespace ldn::sim
