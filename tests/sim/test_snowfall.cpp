// Snowfall model: parameters, flake fields, single beams and whole scans.

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <limits>
#include <numbers>
#include <stdexcept>

#include "common/test_data.hpp"
#include "sim_fixtures.hpp"

namespace ldn::sim {
namespace {

using test::clean_frame;
using test::phase_histogram;
using test::pool;
using test::snow;
using test::total_variation;

constexpr double kPi = std::numbers::pi;
constexpr double kFlakePeak = 0.9 * 255.0;

template <typename T>
bool same_bytes(const std::vector<T>& a, const std::vector<T>& b) {
  return a.size() == b.size() && std::memcmp(a.data(), b.data(), a.size() * sizeof(T)) == 0;
}

double median(std::vector<double> v) {
  std::sort(v.begin(), v.end());
  return v.empty() ? 0.0 : v[v.size() / 2];
}

// Chi-square statistic of a phase histogram against the uniform distribution.
double chi2_uniform(const std::vector<double>& count) {
  double n = 0.0;
  for (const double c : count) n += c;
  const double expected = n / static_cast<double>(count.size());
  double chi2 = 0.0;
  for (const double c : count) chi2 += (c - expected) * (c - expected) / expected;
  return chi2;
}

// Largest relative deviation of a histogram from its mean.
double max_relative_deviation(const std::vector<double>& count) {
  double n = 0.0;
  for (const double c : count) n += c;
  const double mean = n / static_cast<double>(count.size());
  double worst = 0.0;
  for (const double c : count) worst = std::max(worst, std::abs(c - mean) / mean);
  return worst;
}

// Snow IoU of the SnowyKITTI grid rule: "snow iff the range is k * 0.1 m + 1.04 mm".
double grid_rule_iou(const std::vector<double>& ranges, const std::vector<bool>& is_snow) {
  std::size_t tp = 0, fp = 0, fn = 0;
  for (std::size_t i = 0; i < ranges.size(); ++i) {
    const double off = std::abs(ranges[i] - std::round(ranges[i] / 0.1) * 0.1);
    // SnowyKITTI snow sits 1.04 mm off the 0.1 m grid (float rounding aside).
    const bool predicted = std::abs(off - 0.00104) < 5e-6;
    tp += predicted && is_snow[i];
    fp += predicted && !is_snow[i];
    fn += !predicted && is_snow[i];
  }
  return tp + fp + fn == 0 ? 0.0 : static_cast<double>(tp) / static_cast<double>(tp + fp + fn);
}

// A flake whose slice covers the angular interval [lo, hi] (radians) around the beam at 0.
FlakeSlice covering(double range, double lo, double hi) {
  const double centre = 0.5 * (lo + hi);
  const double half = 0.5 * (hi - lo);
  return FlakeSlice{static_cast<float>(range), static_cast<float>(centre),
                    static_cast<float>(range * std::sin(half))};
}

// ---- parameters ---------------------------------------------------------------------------

TEST(SnowfallParams, ValidateRejectsValuesOutsideTheModelRange) {
  EXPECT_NO_THROW((SnowfallParams{0.5, 2.0}.validate()));
  EXPECT_NO_THROW((SnowfallParams{3.0, 0.5}.validate()));
  EXPECT_THROW((SnowfallParams{0.4, 1.0}.validate()), std::invalid_argument);
  EXPECT_THROW((SnowfallParams{3.1, 1.0}.validate()), std::invalid_argument);
  EXPECT_THROW((SnowfallParams{1.0, 0.4}.validate()), std::invalid_argument);
  EXPECT_THROW((SnowfallParams{1.0, 2.1}.validate()), std::invalid_argument);
  EXPECT_THROW((SnowfallParams{std::nan(""), 1.0}.validate()), std::invalid_argument);
  EXPECT_THROW(FlakePool(SnowfallParams{1.0, 1.0}, 0, 1), std::invalid_argument);
}

TEST(SnowfallParams, OccupancyAndFlakeSizeFollowTheSpecFormulas) {
  const SnowfallParams light{0.5, 2.0};
  EXPECT_NEAR(occupancy_ratio(light), 0.5 / (3.6e6 * 0.1 * 2.0), 1e-15);
  // Spec: mean diameter about 0.6 mm at (0.5, 2.0) and 2.2 mm at (2.5, 1.6).
  EXPECT_NEAR(10.0 / diameter_rate_per_cm(light), 0.63, 0.05);
  EXPECT_NEAR(10.0 / diameter_rate_per_cm(SnowfallParams{2.5, 1.6}), 2.2, 0.15);
  // Gunn-Marshall gives a different (here larger) rate than Sekhon-Srivastava.
  EXPECT_NE(diameter_rate_per_cm(SnowfallParams{1.0, 1.6, SizeLaw::kGunnMarshall}),
            diameter_rate_per_cm(SnowfallParams{1.0, 1.6, SizeLaw::kSekhonSrivastava}));
}

TEST(SnowfallParams, OverlapFunctionRampsFromPointNineToOneMetre) {
  EXPECT_EQ(overlap_xi(0.5), 0.0);
  EXPECT_EQ(overlap_xi(0.9), 0.0);
  EXPECT_NEAR(overlap_xi(0.95), 0.5, 1e-12);
  EXPECT_EQ(overlap_xi(1.0), 1.0);
  EXPECT_EQ(overlap_xi(40.0), 1.0);
}

// ---- flake fields -------------------------------------------------------------------------

TEST(SnowfallPool, FlakeCountsAndAreaMatchTheSpecScale) {
  const auto light = pool(0.5, 2.0);
  const auto heavy = pool(2.5, 1.6);
  for (std::uint32_t f = 0; f < light->field_count(); ++f) {
    EXPECT_NEAR(static_cast<double>(light->flake_count(f)), 34000.0, 34000.0 * 0.15);
    EXPECT_NEAR(static_cast<double>(heavy->flake_count(f)), 18000.0, 18000.0 * 0.15);
    const double target = occupancy_ratio(light->params()) * kPi * 80.0 * 80.0;
    EXPECT_GE(light->occupied_area(f), target);
    EXPECT_LT(light->occupied_area(f), target + kPi * 0.01 * 0.01);
  }
}

TEST(SnowfallPool, FlakesAreDisjointDisksInsideTheFieldAwayFromTheSensor) {
  const auto heavy = pool(2.5, 1.6);
  const auto flakes = heavy->flakes(0);
  struct P {
    double x, y, r;
  };
  std::vector<P> pts;
  for (const FlakeSlice& f : flakes) {
    ASSERT_GT(f.range_m, f.radius_m);  // the disk does not contain the sensor
    ASSERT_LE(f.range_m, 80.0f);
    ASSERT_GT(f.radius_m, 0.0f);
    ASSERT_LE(f.radius_m, 0.010001f);
    pts.push_back(
        {f.range_m * std::cos(f.azimuth_rad), f.range_m * std::sin(f.azimuth_rad), f.radius_m});
  }
  std::sort(pts.begin(), pts.end(), [](const P& a, const P& b) { return a.x < b.x; });
  std::size_t overlaps = 0;
  for (std::size_t i = 0; i < pts.size(); ++i) {
    for (std::size_t j = i + 1; j < pts.size() && pts[j].x - pts[i].x < 0.02; ++j) {
      const double d = std::hypot(pts[j].x - pts[i].x, pts[j].y - pts[i].y);
      // float storage: allow rounding of the stored polar coordinates
      overlaps += d < pts[i].r + pts[j].r - 1e-5;
    }
  }
  EXPECT_EQ(overlaps, 0u);
}

TEST(SnowfallPool, SameSeedGivesTheSameFieldsAndAnotherSeedOthers) {
  const SnowfallParams params{2.5, 1.6};
  const FlakePool a(params, 2, 99), b(params, 2, 99), c(params, 2, 100);
  ASSERT_EQ(a.flake_count(1), b.flake_count(1));
  EXPECT_EQ(std::memcmp(a.flakes(1).data(), b.flakes(1).data(),
                        a.flake_count(1) * sizeof(FlakeSlice)),
            0);
  EXPECT_NE(a.flakes(1)[0].range_m, c.flakes(1)[0].range_m);
  // The fields of one pool differ from each other.
  EXPECT_NE(a.flakes(0)[0].range_m, a.flakes(1)[0].range_m);
}

TEST(SnowfallPool, AngularIndexFindsEveryFlakeThatReachesIntoTheWedge) {
  const auto heavy = pool(2.5, 1.6);
  const auto flakes = heavy->flakes(0);
  Rng rng(5);
  const double half = 1.5e-3;
  for (int trial = 0; trial < 200; ++trial) {
    const double az = rng.uniform(-kPi, kPi);
    const double max_range = rng.uniform(1.0, 80.0);
    std::size_t expected = 0;
    for (const FlakeSlice& f : flakes) {
      if (f.range_m >= max_range) continue;
      const double a = std::asin(std::min(1.0, static_cast<double>(f.radius_m) / f.range_m));
      double d = std::remainder(f.azimuth_rad - az, 2.0 * kPi);
      expected += std::abs(d) < a + half;
    }
    std::vector<const FlakeSlice*> seen;
    heavy->for_each_near(0, az, half, max_range, [&](const FlakeSlice& f) {
      if (std::find(seen.begin(), seen.end(), &f) == seen.end()) seen.push_back(&f);
    });
    std::size_t found = 0;
    for (const FlakeSlice* f : seen) {
      const double a = std::asin(std::min(1.0, static_cast<double>(f->radius_m) / f->range_m));
      double d = std::remainder(f->azimuth_rad - az, 2.0 * kPi);
      found += std::abs(d) < a + half;
    }
    ASSERT_EQ(found, expected) << "azimuth " << az << " range " << max_range;
  }
}

// ---- one beam -----------------------------------------------------------------------------

constexpr double kDiv = 3e-3;
constexpr double kHalf = 1.5e-3;

TEST(SnowfallBeam, NoFlakeLeavesThePointUnchanged) {
  const BeamResult r = simulate_beam({}, 0.0, kDiv, 12.0, 40.0, 255.0, {});
  EXPECT_EQ(r.outcome, SnowOutcome::kUnchanged);
  EXPECT_EQ(r.range_m, 12.0);
  EXPECT_EQ(r.intensity, 40.0);
}

TEST(SnowfallBeam, FlakesBehindTheTargetOrOutsideTheWedgeAreIgnored) {
  FlakeSlice flakes[] = {covering(15.0, -kHalf, kHalf), covering(3.0, 2 * kHalf, 4 * kHalf)};
  const BeamResult r = simulate_beam(flakes, 0.0, kDiv, 12.0, 40.0, 255.0, {});
  EXPECT_EQ(r.outcome, SnowOutcome::kUnchanged);
}

TEST(SnowfallBeam, BlockingFlakeScattersThePointToTheFlakeRangeOffAnyGrid) {
  const double d = 3.14159;
  FlakeSlice flakes[] = {covering(d, -2 * kHalf, 2 * kHalf)};
  const BeamResult r = simulate_beam(flakes, 0.0, kDiv, 20.0, 40.0, 255.0, {});
  EXPECT_EQ(r.outcome, SnowOutcome::kScattered);
  EXPECT_NEAR(r.range_m, static_cast<float>(d), 1e-6);  // continuous, not k * 0.1 m
  EXPECT_NEAR(r.intensity, kFlakePeak / (d * d), 1e-3);
  EXPECT_EQ(r.target_fraction, 0.0);
}

TEST(SnowfallBeam, FlakeAtFiveMetresFillingHalfTheBeamReturnsAboutFourPointSix) {
  FlakeSlice flakes[] = {covering(5.0, 0.0, kHalf)};
  const BeamResult r = simulate_beam(flakes, 0.0, kDiv, 40.0, 30.0, 255.0, {});
  EXPECT_EQ(r.outcome, SnowOutcome::kScattered);
  EXPECT_NEAR(r.intensity, 4.6, 0.02);
  EXPECT_NEAR(r.target_fraction, 0.5, 1e-4);
}

TEST(SnowfallBeam, AttenuatedPointKeepsItsRangeAndItsOwnDimmedIntensity) {
  // A small flake in front of a near wall: the wall wins, dimmed by the 10 % the flake takes.
  FlakeSlice flakes[] = {covering(6.0, 0.0, 0.2 * kHalf)};
  const BeamResult r = simulate_beam(flakes, 0.0, kDiv, 10.0, 40.0, 255.0, {});
  EXPECT_EQ(r.outcome, SnowOutcome::kAttenuated);
  EXPECT_EQ(r.range_m, 10.0);
  EXPECT_NEAR(r.intensity, 40.0 * 0.9, 1e-3);
}

TEST(SnowfallBeam, TargetAmplitudeChoiceDecidesBetweenSnowAndSurface) {
  // Bright surface at 25 m behind a flake at 4 m taking 30 % of the beam.
  FlakeSlice flakes[] = {covering(4.0, -kHalf, -kHalf + 0.3 * kDiv)};
  SnowfallConfig config;
  config.target_amplitude = TargetAmplitude::kReferenceReflector;  // 0.26 vs 4.3: snow
  EXPECT_EQ(simulate_beam(flakes, 0.0, kDiv, 25.0, 60.0, 255.0, config).outcome,
            SnowOutcome::kScattered);
  config.target_amplitude = TargetAmplitude::kPaperText;  // 42 vs 4.3: surface
  EXPECT_EQ(simulate_beam(flakes, 0.0, kDiv, 25.0, 60.0, 255.0, config).outcome,
            SnowOutcome::kAttenuated);
  config.target_amplitude = TargetAmplitude::kRawPower;  // 0.07 vs 4.3: snow
  EXPECT_EQ(simulate_beam(flakes, 0.0, kDiv, 25.0, 60.0, 255.0, config).outcome,
            SnowOutcome::kScattered);
}

TEST(SnowfallBeam, NearestFlakeOwnsTheSharedPartOfTheWedge) {
  FlakeSlice flakes[] = {covering(8.0, -kHalf, kHalf), covering(2.0, -kHalf, 0.0)};
  const BeamResult r = simulate_beam(flakes, 0.0, kDiv, 20.0, 30.0, 255.0, {});
  EXPECT_EQ(r.flakes_owning, 2u);
  EXPECT_NEAR(r.target_fraction, 0.0, 1e-6);  // float flake storage
  // The near flake (half the wedge at 2 m) outshines the far one (other half at 8 m).
  EXPECT_EQ(r.outcome, SnowOutcome::kScattered);
  EXPECT_NEAR(r.range_m, 2.0, 1e-6);
  FlakeSlice hidden[] = {covering(8.0, -kHalf, 0.0), covering(2.0, -2 * kHalf, 2 * kHalf)};
  EXPECT_EQ(simulate_beam(hidden, 0.0, kDiv, 20.0, 30.0, 255.0, {}).flakes_owning, 1u);
}

TEST(SnowfallBeam, FlakesUnderOneMetreFollowTheOverlapFunction) {
  // Nearer than 0.9 m a flake is invisible: a fully blocking one makes the point disappear.
  FlakeSlice blind[] = {covering(0.85, -2 * kHalf, 2 * kHalf)};
  EXPECT_EQ(simulate_beam(blind, 0.0, kDiv, 20.0, 30.0, 255.0, {}).outcome, SnowOutcome::kLost);
  // Between 0.9 and 1.0 m the echo is scaled by xi.
  FlakeSlice ramp[] = {covering(0.95, -2 * kHalf, 2 * kHalf)};
  FlakeSlice full[] = {covering(1.05, -2 * kHalf, 2 * kHalf)};
  const BeamResult a = simulate_beam(ramp, 0.0, kDiv, 20.0, 30.0, 255.0, {});
  const BeamResult b = simulate_beam(full, 0.0, kDiv, 20.0, 30.0, 255.0, {});
  ASSERT_EQ(a.outcome, SnowOutcome::kScattered);
  ASSERT_EQ(b.outcome, SnowOutcome::kScattered);
  EXPECT_NEAR(a.intensity, 0.5 * kFlakePeak / (0.95 * 0.95), 1e-3);
  EXPECT_NEAR(b.intensity, kFlakePeak / (1.05 * 1.05), 1e-3);
}

TEST(SnowfallBeam, OverlappingEchoesPeakBetweenThemAndNotOnAGrid) {
  // Two equal half-beam flakes 0.5 m apart: the summed echo peaks between them.
  FlakeSlice flakes[] = {covering(3.0, -kHalf, 0.0), covering(3.5, 0.0, kHalf)};
  // Equal amplitudes: scale the second flake's share so that 1/R^2 is compensated.
  const BeamResult r = simulate_beam(flakes, 0.0, kDiv, 30.0, 0.0, 255.0, {});
  ASSERT_EQ(r.outcome, SnowOutcome::kScattered);
  EXPECT_GT(r.range_m, 3.0);
  EXPECT_LT(r.range_m, 3.5);
  const double off_grid = std::abs(r.range_m * 10.0 - std::round(r.range_m * 10.0));
  EXPECT_GT(off_grid, 1e-3);
}

TEST(SnowfallBeam, EmptyBeamSeesTheNearestBrightFlake) {
  FlakeSlice flakes[] = {covering(7.0, -kHalf, kHalf)};
  const BeamResult r = simulate_beam(flakes, 0.0, kDiv, 0.0, 0.0, 255.0, {});
  EXPECT_EQ(r.outcome, SnowOutcome::kSnowInEmpty);
  EXPECT_NEAR(r.range_m, 7.0, 1e-6);
}

// ---- whole scans --------------------------------------------------------------------------

TEST(SnowfallScan, SameSeedGivesBitIdenticalOutputAndAnotherSeedDifferent) {
  const auto& clean = clean_frame(SensorKind::kHdl64e);
  const auto a = snow(clean, pool(1.5, 1.0), 11);
  const auto b = snow(clean, pool(1.5, 1.0), 11);
  const auto c = snow(clean, pool(1.5, 1.0), 12);
  ASSERT_FALSE(a.outcome.empty());
  EXPECT_TRUE(same_bytes(a.image.range_m, b.image.range_m));
  EXPECT_TRUE(same_bytes(a.image.x_m, b.image.x_m));
  EXPECT_TRUE(same_bytes(a.image.y_m, b.image.y_m));
  EXPECT_TRUE(same_bytes(a.image.z_m, b.image.z_m));
  EXPECT_TRUE(same_bytes(a.image.intensity, b.image.intensity));
  EXPECT_TRUE(same_bytes(a.outcome, b.outcome));
  EXPECT_TRUE(same_bytes(a.label, b.label));
  EXPECT_FALSE(same_bytes(a.label, c.label));
  // A separately built pool with the same seed reproduces the scan too.
  const auto fresh = std::make_shared<FlakePool>(SnowfallParams{1.5, 1.0}, 8, 42);
  const auto d = snow(clean, fresh, 11);
  EXPECT_TRUE(same_bytes(a.image.range_m, d.image.range_m));
}

TEST(SnowfallScan, HigherRatesGiveMoreSnow) {
  const auto& clean = clean_frame(SensorKind::kHdl64e);
  std::size_t counts[3] = {};
  const std::pair<double, double> params[3] = {{0.5, 2.0}, {1.5, 1.0}, {3.0, 0.5}};
  for (int i = 0; i < 3; ++i) {
    for (const std::uint64_t seed : {1u, 2u}) {
      counts[i] += snow(clean, pool(params[i].first, params[i].second), seed).stats.scattered;
    }
  }
  EXPECT_GT(counts[0], 0u);
  EXPECT_LT(counts[0], counts[1]);
  EXPECT_LT(counts[1], counts[2]);
  // Plausible share of the points: SnowyKITTI has 2.9 %.
  const double points = 2.0 * static_cast<double>(clean.image.count_valid());
  EXPECT_GT(counts[0] / points, 0.005);
  EXPECT_LT(counts[2] / points, 0.12);
}

TEST(SnowfallScan, SnowIsNearTheSensorAndDim) {
  const auto& clean = clean_frame(SensorKind::kHdl64e);
  const auto s = snow(clean, pool(1.5, 1.0), 3);
  std::vector<double> range, intensity;
  for (std::size_t p = 0; p < s.outcome.size(); ++p) {
    if (s.outcome[p] != SnowOutcome::kScattered) continue;
    range.push_back(s.image.range_m[p]);
    intensity.push_back(s.image.intensity[p]);
  }
  ASSERT_GT(range.size(), 500u);
  const double med = median(range);
  EXPECT_GT(med, 1.5);
  EXPECT_LT(med, 8.0);
  const auto within_30 =
      std::count_if(range.begin(), range.end(), [](double r) { return r < 30.0; });
  EXPECT_GT(static_cast<double>(within_30) / range.size(), 0.97);
  EXPECT_LE(median(intensity), 5.0);
  const auto dim =
      std::count_if(intensity.begin(), intensity.end(), [](double i) { return i <= 10.0; });
  EXPECT_GT(static_cast<double>(dim) / intensity.size(), 0.75);
  // Not a constant: the intensity follows the echo.
  EXPECT_GT(*std::max_element(intensity.begin(), intensity.end()),
            *std::min_element(intensity.begin(), intensity.end()));
}

TEST(SnowfallScan, LabelsFollowWhatHappenedToEachPoint) {
  const auto& clean = clean_frame(SensorKind::kHdl64e);
  const auto s = snow(clean, pool(3.0, 0.5), 4);
  const float sigma = clean.sensor.range_noise_sigma_m;
  std::size_t n[6] = {};
  std::size_t brighter = 0;
  for (std::size_t p = 0; p < s.outcome.size(); ++p) {
    const auto& before = clean.image;
    const auto& after = s.image;
    ++n[static_cast<int>(s.outcome[p])];
    EXPECT_EQ(s.label[p] == kLabelSnow, s.outcome[p] == SnowOutcome::kScattered) << p;
    switch (s.outcome[p]) {
      case SnowOutcome::kEmpty:
        EXPECT_FALSE(before.valid(p));
        EXPECT_FALSE(after.valid(p));
        break;
      case SnowOutcome::kUnchanged:
        EXPECT_EQ(after.range_m[p], before.range_m[p]);
        EXPECT_EQ(after.intensity[p], before.intensity[p]);
        break;
      case SnowOutcome::kAttenuated:
        EXPECT_EQ(after.range_m[p], before.range_m[p]);
        EXPECT_EQ(after.x_m[p], before.x_m[p]);
        // Dimmed, unless a flake's echo just in front adds to the surface's.
        brighter += after.intensity[p] > before.intensity[p] + 1.0f;
        break;
      case SnowOutcome::kScattered: {
        ASSERT_TRUE(after.valid(p));
        // Never beyond the target: the flake is in front of it.
        EXPECT_LT(after.range_m[p], before.range_m[p] - 0.2f + 6.0f * sigma);
        // Moved along its own ray.
        const double dot = (after.x_m[p] * before.x_m[p] + after.y_m[p] * before.y_m[p] +
                            after.z_m[p] * before.z_m[p]) /
                           (static_cast<double>(after.range_m[p]) * before.range_m[p]);
        EXPECT_GT(dot, 0.99999);
        EXPECT_EQ(after.time_offset_ns[p], before.time_offset_ns[p]);
        // Points under 1 m behave per xi: no snow nearer than 0.9 m (plus noise).
        EXPECT_GT(after.range_m[p], 0.9f - 5.0f * sigma);
        break;
      }
      case SnowOutcome::kLost:
        EXPECT_TRUE(before.valid(p));
        EXPECT_FALSE(after.valid(p));
        EXPECT_EQ(after.return_type[p], core::ReturnType::kNone);
        break;
      case SnowOutcome::kSnowInEmpty:
        ADD_FAILURE() << "snow in an empty beam while the option is off";
        break;
    }
  }
  EXPECT_GT(n[static_cast<int>(SnowOutcome::kAttenuated)], 0u);
  EXPECT_LT(brighter, n[static_cast<int>(SnowOutcome::kAttenuated)] / 20);
  EXPECT_GT(n[static_cast<int>(SnowOutcome::kScattered)], 0u);
  EXPECT_GT(n[static_cast<int>(SnowOutcome::kLost)], 0u);
  EXPECT_EQ(n[static_cast<int>(SnowOutcome::kScattered)], s.stats.scattered);
  EXPECT_EQ(n[static_cast<int>(SnowOutcome::kLost)], s.stats.lost);
}

// Collects ranges of snow and non-snow points over a few scans at the heaviest rate.
void collect_ranges(std::vector<double>& snow_r, std::vector<double>& other_r,
                    std::vector<double>& all_r, std::vector<bool>& all_snow) {
  const auto& clean = clean_frame(SensorKind::kHdl64e);
  for (const std::uint64_t seed : {21u, 22u, 23u}) {
    const auto s = snow(clean, pool(3.0, 0.5), seed);
    for (std::size_t p = 0; p < s.outcome.size(); ++p) {
      if (!s.image.valid(p)) continue;
      const bool is_snow = s.label[p] == kLabelSnow;
      (is_snow ? snow_r : other_r).push_back(s.image.range_m[p]);
      all_r.push_back(s.image.range_m[p]);
      all_snow.push_back(is_snow);
    }
  }
}

TEST(SnowfallScan, SnowAndNonSnowRangesAreIndistinguishableModuloTenCentimetres) {
  std::vector<double> snow_r, other_r, all_r;
  std::vector<bool> all_snow;
  collect_ranges(snow_r, other_r, all_r, all_snow);
  ASSERT_GT(snow_r.size(), 5000u);
  const auto snow_h = phase_histogram(snow_r), other_h = phase_histogram(other_r);
  // Snow: uniform (chi-square, 24 degrees of freedom; 51.2 is the 0.1 % quantile).
  EXPECT_LT(chi2_uniform(snow_h), 51.2);
  // Clean returns are near-uniform; not exactly, because a flat road puts each ring at the
  // same range in every column (real scans share that geometry).
  EXPECT_LT(max_relative_deviation(other_h), 0.25);
  // And the two are indistinguishable: no phase-only classifier gains more than a few percent.
  EXPECT_LT(total_variation(snow_h, other_h), 0.08);
}

TEST(SnowfallScan, TheTenCentimetreGridRuleScoresNothing) {
  std::vector<double> snow_r, other_r, all_r;
  std::vector<bool> all_snow;
  collect_ranges(snow_r, other_r, all_r, all_snow);
  EXPECT_LT(grid_rule_iou(all_r, all_snow), 0.05);
}

TEST(SnowfallScan, TheGridRuleDoesDetectSnowyKittiSnow) {
  // The same rule on the real SnowyKITTI data, where the leak exists: shows that the rule and
  // the IoU above can fail.
  const auto bin = ldn::test::shared_data("snowykitti-dev/sequences/22/snow_velodyne/000000.bin");
  const auto lab = ldn::test::shared_data("snowykitti-dev/sequences/22/snow_labels/000000.label");
  LDN_REQUIRE_SHARED_DATA(bin);
  LDN_REQUIRE_SHARED_DATA(lab);
  // float32 / uint32 little-endian files, read as bytes and decoded explicitly.
  const auto read_all = [](const std::filesystem::path& path) {
    std::ifstream f(path, std::ios::binary);
    return std::vector<char>(std::istreambuf_iterator<char>(f), std::istreambuf_iterator<char>());
  };
  const std::vector<char> bin_bytes = read_all(bin), lab_bytes = read_all(lab);
  ASSERT_EQ(bin_bytes.size(), 131072u * 16u);
  ASSERT_EQ(lab_bytes.size(), 131072u * 4u);
  const auto u32 = [](const std::vector<char>& b, std::size_t i) {
    return static_cast<std::uint32_t>(static_cast<unsigned char>(b[4 * i])) |
           static_cast<std::uint32_t>(static_cast<unsigned char>(b[4 * i + 1])) << 8 |
           static_cast<std::uint32_t>(static_cast<unsigned char>(b[4 * i + 2])) << 16 |
           static_cast<std::uint32_t>(static_cast<unsigned char>(b[4 * i + 3])) << 24;
  };
  std::vector<float> xyzi(131072 * 4);
  std::vector<std::uint32_t> labels(131072);
  for (std::size_t i = 0; i < xyzi.size(); ++i) {
    const std::uint32_t bits = u32(bin_bytes, i);
    std::memcpy(&xyzi[i], &bits, sizeof(float));
  }
  for (std::size_t i = 0; i < labels.size(); ++i) labels[i] = u32(lab_bytes, i);
  std::vector<double> r;
  std::vector<bool> is_snow;
  for (std::size_t i = 0; i < labels.size(); ++i) {
    const float* p = &xyzi[4 * i];
    if (p[0] == -1.0f && p[1] == -1.0f && p[2] == -1.0f && p[3] == -1.0f) continue;
    r.push_back(std::sqrt(double(p[0]) * p[0] + double(p[1]) * p[1] + double(p[2]) * p[2]));
    is_snow.push_back((labels[i] & 0xFFFFu) == 1u);
  }
  EXPECT_GT(grid_rule_iou(r, is_snow), 0.9);
  std::vector<double> snow_r, other_r;
  for (std::size_t i = 0; i < r.size(); ++i) (is_snow[i] ? snow_r : other_r).push_back(r[i]);
  EXPECT_GT(total_variation(phase_histogram(snow_r), phase_histogram(other_r)), 0.8);
}

TEST(SnowfallScan, UpperRowsSeeMoreSnow) {
  const auto& clean = clean_frame(SensorKind::kHdl64e);
  const auto s = snow(clean, pool(1.5, 1.0), 8);
  const std::uint32_t rows = clean.sensor.rows(), cols = clean.sensor.cols;
  double snow_top = 0, valid_top = 0, snow_bottom = 0, valid_bottom = 0;
  for (std::uint32_t row = 0; row < rows; ++row) {
    for (std::uint32_t col = 0; col < cols; ++col) {
      const std::size_t p = static_cast<std::size_t>(row) * cols + col;
      if (!s.image.valid(p)) continue;
      if (row < rows / 4) {
        ++valid_top;
        snow_top += s.label[p];
      } else if (row >= 3 * rows / 4) {
        ++valid_bottom;
        snow_bottom += s.label[p];
      }
    }
  }
  EXPECT_GT(snow_top / valid_top, snow_bottom / valid_bottom);
}

TEST(SnowfallScan, PointListGivesTheSameOutcomesAsTheRangeImage) {
  const auto& clean = clean_frame(SensorKind::kHdl64e);
  const auto image_result = snow(clean, pool(1.5, 1.0), 5);
  std::vector<SimPoint> points = to_points(clean.image);
  const std::size_t before = points.size();
  const Snowfall snowfall(clean.sensor, pool(1.5, 1.0));
  std::vector<SnowOutcome> outcome;
  std::vector<std::uint8_t> label;
  const SnowfallStats st = snowfall.apply(points, 5, outcome, label);
  EXPECT_EQ(points.size(), before - st.lost);
  EXPECT_EQ(outcome.size(), points.size());
  EXPECT_EQ(label.size(), points.size());
  EXPECT_EQ(st.attenuated + st.lost, image_result.stats.attenuated + image_result.stats.lost);
  // Range noise can push a rare snow point under the minimum range in one and not the other.
  EXPECT_NEAR(static_cast<double>(st.scattered), static_cast<double>(image_result.stats.scattered),
              0.01 * image_result.stats.scattered + 2.0);
  const auto snow_labels = std::count(label.begin(), label.end(), kLabelSnow);
  EXPECT_EQ(static_cast<std::size_t>(snow_labels), st.scattered);
}

TEST(SnowfallScan, EmptyBeamOptionAddsDetectableSnowWhereThereWasNoReturn) {
  const auto& clean = clean_frame(SensorKind::kHdl64e);
  SnowfallConfig config;
  config.snow_in_empty_beams = true;
  const auto s = snow(clean, pool(1.5, 1.0), 6, config);
  ASSERT_GT(s.stats.snow_in_empty, 0u);
  for (std::size_t p = 0; p < s.outcome.size(); ++p) {
    if (s.outcome[p] != SnowOutcome::kSnowInEmpty) continue;
    EXPECT_FALSE(clean.image.valid(p));
    ASSERT_TRUE(s.image.valid(p));
    EXPECT_EQ(s.label[p], kLabelSnow);
    EXPECT_LE(s.image.range_m[p], 80.5f);
    const double r = std::sqrt(double(s.image.x_m[p]) * s.image.x_m[p] +
                               double(s.image.y_m[p]) * s.image.y_m[p] +
                               double(s.image.z_m[p]) * s.image.z_m[p]);
    EXPECT_NEAR(r, s.image.range_m[p], 1e-3);
  }
}

TEST(SnowfallScan, MismatchedGeometryIsRejectedAndLeavesTheImageAlone) {
  const auto& clean = clean_frame(SensorKind::kHdl64e);
  const Snowfall snowfall(make_sensor_model(SensorKind::kVlp16), pool(1.5, 1.0));
  core::RangeImage image = clean.image;
  auto scratch = std::make_unique<SnowfallScratch>();
  EXPECT_FALSE(snowfall.apply(image, 1, {}, {}, *scratch));
  EXPECT_EQ(image.range_m, clean.image.range_m);
  const Snowfall right(clean.sensor, pool(1.5, 1.0));
  std::vector<std::uint8_t> short_labels(10);
  EXPECT_FALSE(right.apply(image, 1, {}, short_labels, *scratch));
  EXPECT_THROW(Snowfall(clean.sensor, nullptr), std::invalid_argument);
}

TEST(SnowfallScan, ChannelsUseShuffledDistinctFields) {
  const auto& clean = clean_frame(SensorKind::kHdl64e);
  const Snowfall snowfall(clean.sensor, pool(1.5, 1.0));
  std::vector<ChannelField> a(64), b(64);
  snowfall.channel_fields(1, a);
  snowfall.channel_fields(2, b);
  // Each run of 8 channels (the pool size) uses every field once.
  for (std::size_t start = 0; start < 64; start += 8) {
    std::vector<std::uint32_t> f;
    for (std::size_t k = start; k < start + 8; ++k) f.push_back(a[k].field);
    std::sort(f.begin(), f.end());
    EXPECT_EQ(std::unique(f.begin(), f.end()) - f.begin(), 8);
  }
  bool differs = false;
  for (std::size_t k = 0; k < 64; ++k) differs = differs || a[k].field != b[k].field;
  EXPECT_TRUE(differs);
}

TEST(SnowfallScan, WorksForEverySensorGeometry) {
  for (const SensorKind kind : {SensorKind::kVlp16, SensorKind::kOs1_64}) {
    const auto& clean = clean_frame(kind);
    const auto s = snow(clean, pool(3.0, 0.5), 9);
    ASSERT_FALSE(s.outcome.empty()) << clean.sensor.name;
    EXPECT_GT(s.stats.scattered, 0u) << clean.sensor.name;
    // Snow ranges carry the sensor's own range quantum.
    const double q = clean.sensor.range_quantum_m;
    for (std::size_t p = 0; p < s.outcome.size(); ++p) {
      if (s.outcome[p] != SnowOutcome::kScattered) continue;
      const double steps = s.image.range_m[p] / q;
      ASSERT_NEAR(steps, std::round(steps), 1e-2) << clean.sensor.name;
    }
  }
}

}  // namespace
}  // namespace ldn::sim

namespace ldn::sim {
namespace {

TEST(SnowfallScan, DualReturnImagesKeepTheSurfaceBehindSnowAsTheLastReturn) {
  const auto& clean = test::clean_frame(SensorKind::kHdl64e);
  const auto& g = clean.image.geometry();
  core::RangeImage dual(core::RangeImageGeometry{g.rows, g.cols, 2});
  const std::size_t n = g.pixels_per_layer();
  for (std::size_t p = 0; p < n; ++p) {
    if (!clean.image.valid(p)) continue;
    dual.set_pixel(p, clean.image.range_m[p], clean.image.x_m[p], clean.image.y_m[p],
                   clean.image.z_m[p], clean.image.intensity[p], core::ReturnType::kStrongest,
                   clean.image.time_offset_ns[p]);
  }
  std::vector<SnowOutcome> outcome(dual.geometry().pixels());
  std::vector<std::uint8_t> label(dual.geometry().pixels());
  const Snowfall snowfall(clean.sensor, test::pool(1.5, 1.0));
  auto scratch = std::make_unique<SnowfallScratch>();
  SnowfallStats stats;
  ASSERT_TRUE(snowfall.apply(dual, 5, outcome, label, *scratch, &stats));
  ASSERT_GT(stats.second_returns, 0u);
  std::size_t pairs = 0;
  for (std::size_t p = 0; p < n; ++p) {
    if (outcome[p] != SnowOutcome::kScattered || !dual.valid(p + n)) continue;
    ++pairs;
    EXPECT_EQ(label[p], kLabelSnow);
    EXPECT_EQ(label[p + n], kLabelNotSnow);
    EXPECT_EQ(dual.return_type[p], core::ReturnType::kStrongest);
    EXPECT_EQ(dual.return_type[p + n], core::ReturnType::kLast);
    EXPECT_EQ(dual.range_m[p + n], clean.image.range_m[p]);  // the surface, in place
    EXPECT_LT(dual.range_m[p], dual.range_m[p + n]);         // snow is the nearer return
    EXPECT_LE(dual.intensity[p + n], clean.image.intensity[p]);
  }
  EXPECT_EQ(pairs, stats.second_returns);
  // Most snow has its surface behind it (WADS: 77 % of falling snow is the nearer return).
  EXPECT_GT(static_cast<double>(pairs) / stats.scattered, 0.5);
}

}  // namespace
}  // namespace ldn::sim

namespace ldn::sim {
namespace {

TEST(SnowfallScan, MalformedPixelsAreHandledWithoutCrashing) {
  const auto& clean = test::clean_frame(SensorKind::kVlp16);
  core::RangeImage image = clean.image;
  const float inf = std::numeric_limits<float>::infinity();
  const float nan = std::numeric_limits<float>::quiet_NaN();
  const float bad[] = {inf, nan, -3.0f, 1e30f, 5.0f};
  for (std::size_t k = 0; k < std::size(bad); ++k) {
    // xyz 0 with a range, a NaN and an infinite range, a negative one, an absurd one.
    image.set_pixel(100 * k + 7, bad[k], 0.0f, 0.0f, 0.0f, 10.0f, core::ReturnType::kSingle, 0);
  }
  std::vector<SnowOutcome> outcome(image.geometry().pixels());
  std::vector<std::uint8_t> label(image.geometry().pixels());
  const Snowfall snowfall(clean.sensor, test::pool(3.0, 0.5));
  auto scratch = std::make_unique<SnowfallScratch>();
  ASSERT_TRUE(snowfall.apply(image, 1, outcome, label, *scratch));
  EXPECT_EQ(outcome[7], SnowOutcome::kUnchanged);  // infinite: left alone
  EXPECT_EQ(outcome[107], SnowOutcome::kEmpty);    // NaN is not a return
  EXPECT_EQ(outcome[207], SnowOutcome::kEmpty);    // nor is a negative range
  // Nothing new became NaN: only the pixel that was NaN on input is.
  EXPECT_EQ(std::count_if(image.range_m.begin(), image.range_m.end(),
                          [](float r) { return std::isnan(r); }),
            1);
  EXPECT_EQ(std::count_if(image.x_m.begin(), image.x_m.end(),
                          [](float v) { return !std::isfinite(v); }),
            0);
  // Point list: rings outside the model and zero points are kept as they are.
  std::vector<SimPoint> points = {{1.0f, 0.0f, 0.0f, 5.0f, 999u}, {0.0f, 0.0f, 0.0f, 5.0f, 0u}};
  std::vector<SnowOutcome> po;
  std::vector<std::uint8_t> pl;
  const SnowfallStats st = snowfall.apply(points, 1, po, pl);
  EXPECT_EQ(points.size(), 2u);
  EXPECT_EQ(st.unchanged, 2u);
}

}  // namespace
}  // namespace ldn::sim

namespace ldn::sim {
namespace {

TEST(SnowfallBeam, PeakMatchesABruteForceSearchOfTheReceivedPower) {
  // Flakes on disjoint parts of the wedge (no occlusion), so that each one's share is known.
  constexpr double kDivergence = 3e-3;
  constexpr double kLen = 2.99792458;
  Rng rng(77);
  int scattered = 0;
  for (int trial = 0; trial < 300; ++trial) {
    const int n = 2 + static_cast<int>(rng.below(5));
    const double target = rng.uniform(4.0, 30.0);
    std::vector<FlakeSlice> flakes;
    std::vector<std::pair<double, double>> pulses;  // range, amplitude
    const double slot = kDivergence / (n + 1);
    double taken = 0.0;
    for (int j = 0; j < n; ++j) {
      const double r = rng.uniform(1.0, std::min(target - 0.3, 6.0));
      const double share = slot * rng.uniform(0.2, 1.0);
      const double lo = -0.5 * kDivergence + j * slot;
      flakes.push_back(FlakeSlice{static_cast<float>(r), static_cast<float>(lo + 0.5 * share),
                                  static_cast<float>(r * std::sin(0.5 * share))});
      // Use the stored (float) geometry for the expected amplitude.
      const double fr = flakes.back().range_m;
      const double fshare = 2.0 * std::asin(flakes.back().radius_m / fr);
      taken += fshare;
      pulses.emplace_back(fr, 0.9 * 255.0 * (fshare / kDivergence) / (fr * fr));
    }
    const double rho_t = 1.0 - taken / kDivergence;
    pulses.emplace_back(target, 0.9 * 255.0 * rho_t / (target * target));
    const BeamResult r = simulate_beam(flakes, 0.0, kDivergence, target, 0.0, 255.0, {});
    // Brute force on a 0.1 mm grid.
    double best_p = -1.0, best_r = 0.0;
    for (double x = 0.9; x < target + kLen; x += 1e-4) {
      double p = 0.0;
      for (const auto& [pr, pa] : pulses) {
        const double u = x - pr;
        if (u >= 0.0 && u <= kLen) p += pa * std::pow(std::sin(std::numbers::pi * u / kLen), 2);
      }
      if (p > best_p) {
        best_p = p;
        best_r = x;
      }
    }
    if (r.outcome != SnowOutcome::kScattered) {
      EXPECT_LT(std::abs(best_r - 0.5 * kLen - target), 0.2 + 1e-3) << trial;
      continue;
    }
    ++scattered;
    EXPECT_NEAR(r.intensity, best_p, 1e-6 * best_p + 1e-9) << trial;
    EXPECT_NEAR(r.range_m, best_r - 0.5 * kLen, 2e-3) << trial;
  }
  EXPECT_GT(scattered, 100);
}

}  // namespace
}  // namespace ldn::sim
