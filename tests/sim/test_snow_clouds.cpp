// Clustered snow (wake, spray, passing vehicles, gusts): the beam model, the scans, and the
// statistics of the simulated snow against those measured on real labelled snow (WADS).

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
  scratch->puffs[0] =
      SnowPuff{6.0f, 0.0f, 0.0f, 1.0f, 5.0f, 5.0f, 0.5f, 0.0f, 1.0f, CloudSource::kGust};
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
  scratch->puffs[0] =
      SnowPuff{6.0f, 0.0f, 0.0f, 1.0f, 5.0f, 5.0f, 0.5f, 0.0f, 1.0f, CloudSource::kWake};
  scratch->puffs[1] =
      SnowPuff{7.0f, 0.0f, 0.0f, 1.0f, 5.0f, 5.0f, 1.0f, 0.0f, 1.0f, CloudSource::kWake};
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
  RecordProperty("statistics", describe(s));
  // The defaults hold for a car at 10-15 m/s (real: about 13 m/s).
  SnowCloudConfig faster = city_clouds();
  faster.ego_speed_m_s = 15.0;
  const SnowStatistics f = clustered_statistics(SensorKind::kHdl64e, faster);
  const auto faster_differences = differences_from_real_snow(f);
  EXPECT_TRUE(faster_differences.empty()) << joined(faster_differences) << "\n" << describe(f);
}

TEST(SnowCloudScan, ClusteredSnowLooksLikeTheMeasuredRealSnowOnVlp32c) {
  const SnowStatistics s = clustered_statistics(SensorKind::kVlp32c, city_clouds());
  const auto differences = differences_from_real_snow(s);
  EXPECT_TRUE(differences.empty()) << joined(differences) << "\n" << describe(s);
  RecordProperty("statistics", describe(s));
}

template <typename T>
bool same_bytes(const std::vector<T>& a, const std::vector<T>& b) {
  return a.size() == b.size() && std::memcmp(a.data(), b.data(), a.size() * sizeof(T)) == 0;
}

TEST(SnowCloudScan, SameSeedAndTimeGiveBitIdenticalScansAndAnotherSeedOthers) {
  const auto& clean = clean_frame(SensorKind::kHdl64e, 3);
  const CloudyFrame a = cloudy(clean, 3, city_clouds(), 1, 11);
  const CloudyFrame b = cloudy(clean, 3, city_clouds(), 1, 11);
  const CloudyFrame c = cloudy(clean, 3, city_clouds(), 1, 12);
  ASSERT_FALSE(a.outcome.empty());
  ASSERT_GT(a.stats.snow + a.stats.snow_in_empty, 1000u);
  EXPECT_TRUE(same_bytes(a.image.range_m, b.image.range_m));
  EXPECT_TRUE(same_bytes(a.image.x_m, b.image.x_m));
  EXPECT_TRUE(same_bytes(a.image.intensity, b.image.intensity));
  EXPECT_TRUE(same_bytes(a.label, b.label));
  EXPECT_FALSE(same_bytes(a.label, c.label));
}

TEST(SnowCloudScan, CloudsMoveOnCoherentlyFromOneScanToTheNext) {
  // Consecutive scans of one drive see the same puffs moved on (what a temporal network sees),
  // not new clouds: most puffs are within a metre of where they were 0.1 s before.
  const SnowClouds clouds(make_sensor_model(SensorKind::kHdl64e), city_clouds());
  auto before = std::make_unique<SnowCloudScratch>();
  auto after = std::make_unique<SnowCloudScratch>();
  clouds.place_puffs(7, 1.0, *before);
  clouds.place_puffs(7, 1.1, *after);
  ASSERT_EQ(before->puff_count, after->puff_count);
  ASSERT_GT(before->puff_count, 20u);
  std::size_t near = 0;
  for (std::uint32_t i = 0; i < before->puff_count; ++i) {
    const SnowPuff& p = before->puffs[i];
    const SnowPuff& q = after->puffs[i];
    near += std::hypot(p.cx - q.cx, p.cy - q.cy, p.cz - q.cz) < 1.5;
  }
  EXPECT_GT(near, before->puff_count * 3 / 4);
  // Every puff keeps its near side away from the sensor.
  for (std::uint32_t i = 0; i < after->puff_count; ++i) {
    const SnowPuff& q = after->puffs[i];
    const double reach = std::max({q.ax, q.ay, q.az});
    EXPECT_GE(std::hypot(q.cx, q.cy, q.cz) - reach, city_clouds().min_cloud_range_m - 1e-3) << i;
  }
}

TEST(SnowCloudScan, SnowIsDimQuantisedLikeTheSensorAndOnNoRangeGrid) {
  std::vector<double> snow_r, other_r;
  std::size_t zero = 0;
  float brightest = 0.0f;
  for (const std::uint64_t seed : kSeeds) {
    const CloudyFrame s = cloudy(clean_frame(SensorKind::kHdl64e, 3), 3, city_clouds(), 1, seed);
    const double q = clean_frame(SensorKind::kHdl64e, 3).sensor.range_quantum_m;
    for (std::size_t p = 0; p < s.label.size(); ++p) {
      if (!s.image.valid(p)) continue;
      const bool snow = s.label[p] == kLabelSnow;
      (snow ? snow_r : other_r).push_back(s.image.range_m[p]);
      if (!snow) continue;
      zero += s.image.intensity[p] == 0.0f;
      brightest = std::max(brightest, s.image.intensity[p]);
      EXPECT_EQ(s.image.intensity[p], std::round(s.image.intensity[p]));
      const double steps = s.image.range_m[p] / q;
      ASSERT_NEAR(steps, std::round(steps), 1e-2);
      // On its own ray: the stored range is the point's distance.
      const double r = std::sqrt(double(s.image.x_m[p]) * s.image.x_m[p] +
                                 double(s.image.y_m[p]) * s.image.y_m[p] +
                                 double(s.image.z_m[p]) * s.image.z_m[p]);
      ASSERT_NEAR(r, s.image.range_m[p], 1e-3);
    }
  }
  ASSERT_GT(snow_r.size(), 5000u);
  EXPECT_GT(static_cast<double>(zero) / snow_r.size(), 0.95);
  EXPECT_LE(brightest, 30.0f);
  // Range modulo 0.1 m tells snow from surfaces no better than chance.
  EXPECT_LT(test::total_variation(test::phase_histogram(snow_r), test::phase_histogram(other_r)),
            0.08);
}

TEST(SnowCloudScan, DualReturnImagesKeepTheSurfaceBehindTheSnowAsTheSecondReturn) {
  for (const DualReturnNaming naming :
       {DualReturnNaming::kStrongestLast, DualReturnNaming::kFirstSecond}) {
    const auto& clean = clean_frame(SensorKind::kHdl64e, 3);
    SnowCloudConfig config = city_clouds();
    config.dual_naming = naming;
    const CloudyFrame s = cloudy(clean, 3, config, 2, 2);
    ASSERT_FALSE(s.outcome.empty());
    ASSERT_GT(s.stats.second_returns, 500u);
    const std::size_t n = s.image.geometry().pixels_per_layer();
    const bool ouster = naming == DualReturnNaming::kFirstSecond;
    std::size_t pairs = 0, two_particles = 0, surface_first = 0;
    for (std::size_t p = 0; p < n; ++p) {
      const bool scattered = s.outcome[p] == SnowOutcome::kScattered ||
                             s.outcome[p + n] == SnowOutcome::kScattered;
      if (!scattered || !s.image.valid(p) || !s.image.valid(p + n)) continue;
      if (s.label[p] == kLabelSnow && s.label[p + n] == kLabelSnow) {
        ++two_particles;  // a second particle, the surface lost behind both
        EXPECT_GE(std::abs(s.image.range_m[p + n] - s.image.range_m[p]), config.dual_separation_m);
        continue;
      }
      ++pairs;
      // Velodyne: the flake in the strongest block, the surface as the last return. Ouster:
      // the stronger echo first, which is the surface wherever it outshines the flake.
      const std::size_t flake = s.label[p] == kLabelSnow ? p : p + n;
      const std::size_t surface = flake == p ? p + n : p;
      if (!ouster) {
        EXPECT_EQ(flake, p);
      }
      if (flake != p) ++surface_first;
      EXPECT_EQ(s.label[flake], kLabelSnow);
      EXPECT_EQ(s.label[surface], kLabelNotSnow);
      if (ouster) {
        EXPECT_GE(s.image.intensity[p], s.image.intensity[p + n]) << "stronger first";
      }
      EXPECT_EQ(s.image.return_type[p],
                ouster ? core::ReturnType::kFirst : core::ReturnType::kStrongest);
      EXPECT_EQ(s.image.return_type[p + n],
                ouster ? core::ReturnType::kSecond : core::ReturnType::kLast);
      EXPECT_EQ(s.image.range_m[surface], clean.image.range_m[p]);  // the surface, in place
      EXPECT_LT(s.image.range_m[flake], s.image.range_m[surface]);  // snow is the nearer return
      EXPECT_LE(s.image.intensity[surface], clean.image.intensity[p]);
    }
    EXPECT_EQ(pairs, s.stats.second_returns);
    // Snow echoes are weak (mostly 0): an Ouster sends most surfaces behind a flake first.
    if (ouster) {
      EXPECT_GT(surface_first, pairs / 2);
    }
    EXPECT_LE(two_particles, s.stats.second_snow);  // the others are in front of the sky
    // Snow in front of a surface mostly keeps it as the second return (real: 77 % of falling
    // snow is the nearer return of a pair; the rest is in front of the sky or lost surfaces).
    EXPECT_GT(static_cast<double>(pairs) / s.stats.snow, 0.6);
    EXPECT_EQ(pairs + s.stats.surfaces_hidden, s.stats.snow);
    // The single-layer image loses those surfaces instead.
    const CloudyFrame single = cloudy(clean, 3, config, 1, 2);
    EXPECT_EQ(single.stats.second_returns, 0u);
    EXPECT_EQ(single.stats.snow, s.stats.snow);
    EXPECT_EQ(single.stats.surfaces_hidden, single.stats.snow);
  }
}

TEST(SnowCloudScan, DualReturnBeamsWithNothingBehindTheirSnowMayMeetASecondParticle) {
  const auto& clean = clean_frame(SensorKind::kHdl64e, 3);
  SnowCloudConfig config = city_clouds();
  const CloudyFrame dual = cloudy(clean, 3, config, 2, 2);
  const std::size_t n = dual.image.geometry().pixels_per_layer();
  ASSERT_GT(dual.stats.second_snow, 100u);
  std::size_t second = 0;
  for (std::size_t p = 0; p < n; ++p) {
    if (!dual.image.valid(p + n) || dual.label[p + n] != kLabelSnow) continue;
    ++second;
    EXPECT_EQ(dual.label[p], kLabelSnow) << "the nearer return is the first particle";
    EXPECT_GE(dual.image.range_m[p + n], dual.image.range_m[p] + config.dual_separation_m);
    EXPECT_EQ(dual.image.return_type[p], core::ReturnType::kStrongest);
    EXPECT_EQ(dual.image.return_type[p + n], core::ReturnType::kLast);
  }
  EXPECT_EQ(second, dual.stats.second_snow);
  // Every other draw is the one the single-layer image makes, and the rule can be switched off.
  const CloudyFrame single = cloudy(clean, 3, config, 1, 2);
  EXPECT_EQ(single.stats.second_snow, 0u);
  EXPECT_EQ(single.stats.snow, dual.stats.snow);
  EXPECT_EQ(single.stats.snow_in_empty, dual.stats.snow_in_empty);
  config.dual_return_snow = false;
  const CloudyFrame off = cloudy(clean, 3, config, 2, 2);
  EXPECT_EQ(off.stats.second_snow, 0u);
  EXPECT_EQ(off.stats.second_returns, dual.stats.second_returns);
  config.dual_separation_m = 11.0;
  EXPECT_THROW(config.validate(), std::invalid_argument);
}

TEST(SnowCloudScan, DarkReturnsTheNoiseFloorModelWouldNotDetectAreNotLostBehindClouds) {
  // Real scans report dark surfaces at intensity 0 although the sensor detected them: the noise
  // floor model cannot judge their dimmed echo, so the clouds keep them.
  test::CleanFrame dark = clean_frame(SensorKind::kHdl64e, 3);
  std::fill(dark.image.intensity.begin(), dark.image.intensity.end(), 0.0f);
  const CloudyFrame s = cloudy(dark, 3, city_clouds(), 2, 1);
  ASSERT_GT(s.stats.beams_in_clouds, 1000u);
  EXPECT_EQ(s.stats.surfaces_lost, 0u);
  EXPECT_EQ(s.stats.second_returns, s.stats.snow);
  // Bright surfaces keep being judged: with the floor raised, some are lost behind clouds.
  test::CleanFrame floor = clean_frame(SensorKind::kHdl64e, 3);
  floor.sensor.detection_floor = 2.0f;
  EXPECT_GT(cloudy(floor, 3, city_clouds(), 2, 1).stats.surfaces_lost, 0u);
}

TEST(SnowCloudScan, ApplyAllocatesNothingOnceTheScratchExists) {
  const auto& clean = clean_frame(SensorKind::kHdl64e, 3);
  const SnowClouds clouds(clean.sensor, city_clouds());
  core::RangeImage image = clean.image;
  std::vector<SnowOutcome> outcome(image.geometry().pixels(), SnowOutcome::kUnchanged);
  std::vector<std::uint8_t> label(image.geometry().pixels(), kLabelNotSnow);
  auto scratch = std::make_unique<SnowCloudScratch>();
  SnowCloudStats stats;
  const std::uint64_t before = ldn::test::allocation_count();
  ASSERT_TRUE(clouds.apply(image, 3, 0.3, outcome, label, *scratch, &stats));
  EXPECT_EQ(ldn::test::allocation_count(), before);
  EXPECT_GT(stats.snow, 0u);
}

TEST(SnowCloudScan, WorksForEverySensorGeometryAndRejectsAMismatch) {
  for (const SensorKind kind : kAllSensorKinds) {
    const auto& clean = clean_frame(kind, 3);
    const CloudyFrame s = cloudy(clean, 3, city_clouds(), 1, 4);
    ASSERT_FALSE(s.outcome.empty()) << clean.sensor.name;
    EXPECT_GT(s.stats.snow + s.stats.snow_in_empty, 100u) << clean.sensor.name;
    const double q = clean.sensor.range_quantum_m;
    for (std::size_t p = 0; p < s.label.size(); ++p) {
      if (s.label[p] != kLabelSnow) continue;
      const double steps = s.image.range_m[p] / q;
      ASSERT_NEAR(steps, std::round(steps), 1e-2) << clean.sensor.name;
    }
  }
  const SnowClouds vlp16(make_sensor_model(SensorKind::kVlp16), city_clouds());
  core::RangeImage image = clean_frame(SensorKind::kHdl64e, 3).image;
  auto scratch = std::make_unique<SnowCloudScratch>();
  EXPECT_FALSE(vlp16.apply(image, 1, 0.0, {}, {}, *scratch));
  EXPECT_EQ(image.range_m, clean_frame(SensorKind::kHdl64e, 3).image.range_m);
  const SnowClouds hdl(clean_frame(SensorKind::kHdl64e, 3).sensor, city_clouds());
  std::vector<std::uint8_t> short_labels(10);
  EXPECT_FALSE(hdl.apply(image, 1, 0.0, {}, short_labels, *scratch));
}

TEST(SnowCloudScan, AStandingCarRaisesNoWakeOrSpray) {
  SnowCloudConfig standing = city_clouds();
  standing.ego_speed_m_s = 0.0;
  const SnowClouds clouds(make_sensor_model(SensorKind::kHdl64e), standing);
  auto scratch = std::make_unique<SnowCloudScratch>();
  clouds.place_puffs(3, 0.5, *scratch);
  for (std::uint32_t i = 0; i < scratch->puff_count; ++i) {
    EXPECT_NE(scratch->puffs[i].source, CloudSource::kWake);
    EXPECT_NE(scratch->puffs[i].source, CloudSource::kWheelSpray);
  }
  const auto& clean = clean_frame(SensorKind::kHdl64e, 3);
  EXPECT_LT(cloudy(clean, 3, standing, 1, 3).stats.snow,
            cloudy(clean, 3, city_clouds(), 1, 3).stats.snow);
}

TEST(SnowCloudScan, PointListGivesSnowLikeTheRangeImage) {
  const auto& clean = clean_frame(SensorKind::kVlp32c, 3);
  std::vector<SimPoint> points = to_points(clean.image);
  const std::size_t before = points.size();
  std::vector<std::uint8_t> label(points.size(), kLabelNotSnow);
  std::vector<std::size_t> source;
  const SnowClouds clouds(clean.sensor, city_clouds());
  const SnowCloudStats st = clouds.apply(points, 4, 0.3, label, source);
  ASSERT_EQ(label.size(), points.size());
  ASSERT_EQ(source.size(), points.size());
  EXPECT_EQ(points.size(), before + st.second_returns + st.snow_in_empty - st.surfaces_lost);
  std::size_t snow = 0;
  for (std::size_t j = 0; j < points.size(); ++j) {
    snow += label[j] == kLabelSnow;
    if (source[j] == SnowClouds::kNoSource) {
      EXPECT_EQ(label[j], kLabelSnow);
    } else {
      ASSERT_LT(source[j], before);
    }
  }
  EXPECT_EQ(snow, st.snow + st.snow_in_empty);
  const CloudyFrame image = cloudy(clean, 3, city_clouds(), 1, 4);
  const double image_snow = static_cast<double>(image.stats.snow + image.stats.snow_in_empty);
  EXPECT_NEAR(static_cast<double>(snow), image_snow, 0.1 * image_snow);
  EXPECT_THROW(clouds.apply(points, 4, 0.3, label = {}, source), std::invalid_argument);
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
  // The measured real-snow table (WADS wads-train, 20 scans), to its precision.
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
  RecordProperty("statistics", describe(s));
}

TEST(SnowCloudScan, PhysicsFlakesAloneDoNotLookLikeRealSnow) {
  // The check above can fail: the isolated flakes of the physics model (SnowyKITTI-like) are
  // too near and too sparse.
  SnowStatisticsAccumulator statistics;
  for (const std::uint64_t frame : kFrames) {
    const test::SnowyFrame s =
        test::snow(clean_frame(SensorKind::kHdl64e, frame), test::pool(1.5, 1.0), frame);
    add_to(statistics, s.image, s.label);
  }
  const SnowStatistics s = statistics.result();
  EXPECT_FALSE(differences_from_real_snow(s).empty()) << describe(s);
  RecordProperty("statistics", describe(s));
}

}  // namespace
}  // namespace ldn::sim
