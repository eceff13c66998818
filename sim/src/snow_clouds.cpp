#include "ldn/sim/snow_clouds.hpp"

#include <algorithm>
#include <cmath>
#include <memory>
#include <numbers>
#include <stdexcept>
#include <string>
#include <utility>

#include "ldn/sim/random.hpp"

namespace ldn::sim {
namespace {

constexpr double kPi = std::numbers::pi;
constexpr double kTwoPi = 2.0 * std::numbers::pi;

// Sub-seeds: the puff slots' phases, each generation of a slot, the per-beam draws, the wind.
constexpr std::uint64_t kPhaseStream = 0x636C6F75642D7068ull;
constexpr std::uint64_t kGenerationStream = 0x636C6F75642D6765ull;
constexpr std::uint64_t kBeamStream = 0x636C6F75642D6265ull;
// The second particles of dual-return beams draw from their own stream, so that every other
// draw of a scan is the same in one- and two-layer images.
constexpr std::uint64_t kSecondParticleStream = 0x6265686966642D32ull;
constexpr std::uint64_t kWindStream = 0x636C6F75642D7769ull;

/// A hit this close in front of the surface merges with the surface's own echo (the physics
/// model's attenuation window).
constexpr double kMergeWindowM = 0.2;
/// Largest particle (a clump), as the physics model's redraw limit.
constexpr double kMaxDiameterM = 0.02;

double angle_difference(double a, double b) noexcept { return std::remainder(a - b, kTwoPi); }

void require(bool ok, const char* field, double value, const char* range) {
  if (!ok) {
    throw std::invalid_argument(std::string("SnowCloudConfig: ") + field + " = " +
                                std::to_string(value) + " is outside " + range);
  }
}

/// Where slot `slot` (lifetime `lifetime`) is at time t: its generation's generator and age.
struct SlotState {
  Rng rng;
  double age;
};

SlotState slot_state(std::uint64_t seed, std::uint64_t slot, double lifetime, double t) noexcept {
  Rng phase_rng(mix_seed(seed ^ kPhaseStream ^ mix_seed(slot + 1)));
  const double shifted = t + phase_rng.uniform(0.0, lifetime);
  const double generation = std::floor(shifted / lifetime);
  const auto g = static_cast<std::uint64_t>(static_cast<std::int64_t>(generation));
  return {Rng(mix_seed(seed ^ kGenerationStream ^ mix_seed(slot + 1) ^ mix_seed(g))),
          shifted - generation * lifetime};
}

}  // namespace

void SnowCloudConfig::validate() const {
  require(ego_speed_m_s >= 0.0 && ego_speed_m_s <= 40.0, "ego_speed_m_s", ego_speed_m_s,
          "[0, 40] m/s");
  require(sensor_height_m >= 0.3 && sensor_height_m <= 5.0, "sensor_height_m", sensor_height_m,
          "[0.3, 5] m");
  require(vehicle_rear_m >= 0.5 && vehicle_rear_m <= 10.0, "vehicle_rear_m", vehicle_rear_m,
          "[0.5, 10] m");
  require(vehicle_half_width_m >= 0.3 && vehicle_half_width_m <= 2.0, "vehicle_half_width_m",
          vehicle_half_width_m, "[0.3, 2] m");
  require(wake_length_m > 0.0 && wake_length_m <= 50.0, "wake_length_m", wake_length_m,
          "(0, 50] m");
  require(lane_offset_m >= 1.0 && lane_offset_m <= 15.0, "lane_offset_m", lane_offset_m,
          "[1, 15] m");
  require(wind_speed_m_s >= 0.0 && wind_speed_m_s <= 30.0, "wind_speed_m_s", wind_speed_m_s,
          "[0, 30] m/s");
  require(min_cloud_range_m >= 0.5 && min_cloud_range_m <= 30.0, "min_cloud_range_m",
          min_cloud_range_m, "[0.5, 30] m");
  require(particle_mean_diameter_mm > 0.0 && particle_mean_diameter_mm <= 10.0,
          "particle_mean_diameter_mm", particle_mean_diameter_mm, "(0, 10] mm");
  require(particle_reflectivity > 0.0 && particle_reflectivity <= 1.0, "particle_reflectivity",
          particle_reflectivity, "(0, 1]");
  const struct {
    const char* name;
    double value;
  } extinctions[] = {{"wake_extinction_per_m", wake_extinction_per_m},
                     {"spray_extinction_per_m", spray_extinction_per_m},
                     {"passing_extinction_per_m", passing_extinction_per_m},
                     {"gust_extinction_per_m", gust_extinction_per_m}};
  for (const auto& e : extinctions) {
    require(e.value >= 0.0 && e.value <= 20.0, e.name, e.value, "[0, 20] 1/m");
  }
  const struct {
    const char* name;
    double value;
  } times[] = {{"wake_lifetime_s", wake_lifetime_s},
               {"spray_lifetime_s", spray_lifetime_s},
               {"passing_cycle_s", passing_cycle_s},
               {"gust_lifetime_s", gust_lifetime_s}};
  for (const auto& e : times) {
    require(e.value >= 0.05 && e.value <= 60.0, e.name, e.value, "[0.05, 60] s");
  }
  if (total_puffs() > SnowCloudScratch::kMaxPuffs) {
    throw std::invalid_argument("SnowCloudConfig: " + std::to_string(total_puffs()) +
                                " puffs in all (wake_puffs + spray_puffs + passing_vehicles x "
                                "puffs_per_passing_vehicle + gusts) exceed " +
                                std::to_string(SnowCloudScratch::kMaxPuffs));
  }
  require(dual_separation_m >= 0.0 && dual_separation_m <= 10.0, "dual_separation_m",
          dual_separation_m, "[0, 10] m");
  if (dual_naming != DualReturnNaming::kStrongestLast &&
      dual_naming != DualReturnNaming::kFirstSecond) {
    throw std::invalid_argument("SnowCloudConfig: unknown dual_naming");
  }
}

SnowClouds::SnowClouds(SensorModel sensor, SnowCloudConfig config)
    : sensor_(std::move(sensor)), config_(config) {
  sensor_.validate();
  config_.validate();
  // A pixel's measured azimuth may sit a column or two off its column's centre (staggered
  // firing, decoder placement); puffs are selected per column with that much to spare.
  column_margin_rad_ = 3.0 * kTwoPi / sensor_.cols + sensor_.beam_divergence_rad;
}

// ---- puffs --------------------------------------------------------------------------------

void SnowClouds::place_puffs(std::uint64_t seed, double time_s,
                             SnowCloudScratch& scratch) const noexcept {
  const SnowCloudConfig& c = config_;
  const double height = c.sensor_height_m;
  const double speed = c.ego_speed_m_s;
  const double speed_ratio = speed / SnowCloudConfig::kReferenceSpeed;
  const double load = std::min(speed_ratio, 2.0);
  std::uint32_t n = 0;
  std::uint64_t slot = 0;
  const auto add = [&](double cx, double cy, double cz, double ax, double ay, double az,
                       double extinction, CloudSource source) {
    if (!(extinction > 0.0) || n == SnowCloudScratch::kMaxPuffs) return;
    // Keep the near side at min_cloud_range_m, moving the puff outwards horizontally.
    const double reach = std::max({ax, ay, az});
    const double need = c.min_cloud_range_m + reach;
    const double horizontal = std::hypot(cx, cy);
    if (std::hypot(horizontal, cz) < need) {
      const double wanted = std::sqrt(std::max(0.0, need * need - cz * cz));
      if (horizontal > 1e-6) {
        cx *= wanted / horizontal;
        cy *= wanted / horizontal;
      } else {
        cx = -wanted;
      }
    }
    SnowPuff& p = scratch.puffs[n++];
    p.cx = static_cast<float>(cx);
    p.cy = static_cast<float>(cy);
    p.cz = static_cast<float>(cz);
    p.ax = static_cast<float>(ax);
    p.ay = static_cast<float>(ay);
    p.az = static_cast<float>(az);
    p.extinction_per_m = static_cast<float>(extinction);
    p.azimuth_rad = static_cast<float>(std::atan2(cy, cx));
    const double h = std::hypot(cx, cy);
    p.half_azimuth_rad = h > reach * 1.001 ? static_cast<float>(std::asin(reach / h))
                                           : static_cast<float>(kPi);
    p.source = source;
  };

  // Wake: born at the bumper, drifting back and sideways, rising, growing and thinning.
  for (std::uint32_t i = 0; i < c.wake_puffs; ++i, ++slot) {
    auto [rng, age] = slot_state(seed, slot, c.wake_lifetime_s, time_s);
    const double life = age / c.wake_lifetime_s;
    const double x0 = -(c.vehicle_rear_m + rng.uniform(1.0, 2.5));
    const double y0 = rng.uniform(-1.2, 1.2) * c.vehicle_half_width_m;
    const double z0 = rng.uniform(-0.5, 0.6);
    const double vx = -rng.uniform(0.3, 1.0) * c.wake_length_m * speed_ratio / c.wake_lifetime_s;
    const double vy = (y0 >= 0.0 ? 1.0 : -1.0) * rng.uniform(0.0, 2.0);
    const double vz = rng.uniform(0.1, 0.8);
    const double ax = rng.uniform(0.6, 1.4) + 1.0 * age;
    const double ay = rng.uniform(0.5, 1.0) + 0.8 * age;
    const double az = rng.uniform(0.3, 0.6) + 0.4 * age;
    const double k = c.wake_extinction_per_m * load * rng.uniform(0.6, 1.4) * (1.0 - 0.7 * life);
    add(x0 + vx * age, y0 + vy * age, z0 + vz * age, ax, ay, az, k, CloudSource::kWake);
  }
  // Wheel spray: low, beside and behind the wheels, thrown backwards.
  for (std::uint32_t i = 0; i < c.spray_puffs; ++i, ++slot) {
    auto [rng, age] = slot_state(seed, slot, c.spray_lifetime_s, time_s);
    const double side = (i % 2 == 0) ? 1.0 : -1.0;
    const double x0 = -rng.uniform(1.0, c.vehicle_rear_m + 0.5);
    const double y0 = side * (c.vehicle_half_width_m + rng.uniform(0.0, 0.4));
    const double z0 = -height + rng.uniform(0.25, 0.6);
    const double vx = -rng.uniform(0.3, 0.6) * speed;
    const double vy = side * rng.uniform(0.5, 1.5);
    const double vz = rng.uniform(0.0, 0.5);
    const double ax = rng.uniform(0.5, 0.9) + 1.5 * age;
    const double ay = rng.uniform(0.3, 0.6) + 0.6 * age;
    const double az = rng.uniform(0.2, 0.4) + 0.4 * age;
    const double k = c.spray_extinction_per_m * load * rng.uniform(0.6, 1.4);
    add(x0 + vx * age, y0 + vy * age, z0 + vz * age, ax, ay, az, k, CloudSource::kWheelSpray);
  }
  // Passing vehicles: one per cycle and slot, passing the ego half-way through the cycle, with
  // a plume trailing behind it.
  for (std::uint32_t v = 0; v < c.passing_vehicles; ++v, ++slot) {
    auto [rng, age] = slot_state(seed, slot, c.passing_cycle_s, time_s);
    const bool oncoming = rng.uniform() < 0.5;
    const double own_speed = rng.uniform(8.0, 15.0);
    const double relative = oncoming ? -(speed + own_speed)
                                     : (rng.uniform() < 0.5 ? 1.0 : -1.0) * rng.uniform(2.0, 6.0);
    const double lateral = (oncoming ? 1.0 : -1.0) * c.lane_offset_m;
    const double vehicle_x = relative * (age - 0.5 * c.passing_cycle_s);
    const double behind = oncoming ? 1.0 : -1.0;  // its rear, in the sensor frame
    const double plume_load = std::min(own_speed / SnowCloudConfig::kReferenceSpeed, 2.0);
    for (std::uint32_t k = 0; k < c.puffs_per_passing_vehicle; ++k) {
      const double d = 2.5 + 1.5 * k + rng.uniform(0.0, 1.0);
      const double cy = lateral + 0.3 * rng.normal();
      const double cz = -height + rng.uniform(0.8, 2.6);
      const double ext =
          c.passing_extinction_per_m * plume_load * rng.uniform(0.6, 1.4) * (1.0 - 0.08 * k);
      add(vehicle_x + behind * d, cy, cz, 1.0 + 0.15 * d, 0.8 + 0.1 * d, 0.6 + 0.05 * d, ext,
          CloudSource::kPassingVehicle);
    }
  }
  // Gusts: loose patches carried by the wind while the car drives past them; they fade in and
  // out over their life.
  Rng wind_rng(mix_seed(seed ^ kWindStream));
  const double wind_direction = wind_rng.uniform(0.0, kTwoPi);
  const double wind_x = c.wind_speed_m_s * std::cos(wind_direction) - speed;
  const double wind_y = c.wind_speed_m_s * std::sin(wind_direction);
  for (std::uint32_t i = 0; i < c.gusts; ++i, ++slot) {
    auto [rng, age] = slot_state(seed, slot, c.gust_lifetime_s, time_s);
    const double azimuth = rng.uniform(-kPi, kPi);
    const double range = rng.uniform(5.0, 16.0);
    const double from_middle = age - 0.5 * c.gust_lifetime_s;
    const double cx = range * std::cos(azimuth) + wind_x * from_middle;
    const double cy = range * std::sin(azimuth) + wind_y * from_middle;
    const double cz = rng.uniform(-0.8, 1.5);
    const double ax = rng.uniform(1.0, 2.5), ay = rng.uniform(1.0, 2.5);
    const double az = rng.uniform(0.6, 1.2);
    const double k =
        c.gust_extinction_per_m * rng.uniform(0.5, 1.5) * std::sin(kPi * age / c.gust_lifetime_s);
    add(cx, cy, cz, ax, ay, az, k, CloudSource::kGust);
  }
  scratch.puff_count = n;
}

void SnowClouds::select_column_puffs(double azimuth, SnowCloudScratch& scratch,
                                     std::uint32_t& count) const noexcept {
  count = 0;
  for (std::uint32_t i = 0; i < scratch.puff_count; ++i) {
    const SnowPuff& p = scratch.puffs[i];
    const double reach = p.half_azimuth_rad + column_margin_rad_;
    if (p.half_azimuth_rad >= kPi || std::abs(angle_difference(azimuth, p.azimuth_rad)) <= reach) {
      scratch.column_puffs[count++] = static_cast<std::uint8_t>(i);
    }
  }
}

// ---- one beam -----------------------------------------------------------------------------

namespace {

/// Optical depth along direction d (unit) up to `path_end`, with the crossed intervals kept in
/// the scratch for locate().
struct Crossings {
  std::uint32_t n = 0;
  double depth = 0.0;
};

Crossings cross(const float d[3], double path_end, std::span<const std::uint8_t> candidates,
                SnowCloudScratch& s, bool& truncated) noexcept {
  Crossings out;
  for (const std::uint8_t index : candidates) {
    const SnowPuff& p = s.puffs[index];
    // |(t d - c) / a|^2 = 1.
    const double ux = d[0] / p.ax, uy = d[1] / p.ay, uz = d[2] / p.az;
    const double cx = p.cx / p.ax, cy = p.cy / p.ay, cz = p.cz / p.az;
    const double a = ux * ux + uy * uy + uz * uz;
    const double b = -2.0 * (ux * cx + uy * cy + uz * cz);
    const double c = cx * cx + cy * cy + cz * cz - 1.0;
    const double disc = b * b - 4.0 * a * c;
    if (disc <= 0.0) continue;
    const double root = std::sqrt(disc);
    const double t0 = std::max(0.0, (-b - root) / (2.0 * a));
    const double t1 = std::min(path_end, (-b + root) / (2.0 * a));
    if (!(t1 > t0)) continue;
    if (out.n == SnowCloudScratch::kMaxCrossings) {
      truncated = true;
      break;
    }
    s.enter[out.n] = static_cast<float>(t0);
    s.leave[out.n] = static_cast<float>(t1);
    s.extinction[out.n] = p.extinction_per_m;
    ++out.n;
    out.depth += p.extinction_per_m * (t1 - t0);
  }
  return out;
}

/// Range at which the optical depth reaches `depth` (< the crossings' total): piecewise linear
/// between the crossings' ends.
double locate(const Crossings& crossings, double depth, const SnowCloudScratch& s) noexcept {
  double bounds[2 * SnowCloudScratch::kMaxCrossings];
  std::uint32_t nb = 0;
  for (std::uint32_t i = 0; i < crossings.n; ++i) {
    bounds[nb++] = s.enter[i];
    bounds[nb++] = s.leave[i];
  }
  std::sort(bounds, bounds + nb);
  double accumulated = 0.0;
  for (std::uint32_t i = 0; i + 1 < nb; ++i) {
    const double lo = bounds[i], hi = bounds[i + 1];
    if (!(hi > lo)) continue;
    const double mid = 0.5 * (lo + hi);
    double rate = 0.0;
    for (std::uint32_t k = 0; k < crossings.n; ++k) {
      if (s.enter[k] <= mid && mid < s.leave[k]) rate += s.extinction[k];
    }
    if (rate <= 0.0) continue;
    const double piece = rate * (hi - lo);
    if (accumulated + piece >= depth) return lo + (depth - accumulated) / rate;
    accumulated += piece;
  }
  return bounds[nb - 1];
}

}  // namespace

CloudHit SnowClouds::trace(const float direction[3], double path_end_m, double exp1,
                           SnowCloudScratch& scratch, bool& truncated) const noexcept {
  std::uint8_t all[SnowCloudScratch::kMaxPuffs];
  for (std::uint32_t i = 0; i < scratch.puff_count; ++i) all[i] = static_cast<std::uint8_t>(i);
  truncated = false;
  const Crossings c =
      cross(direction, path_end_m, std::span(all, scratch.puff_count), scratch, truncated);
  CloudHit hit;
  hit.optical_depth = c.depth;
  if (c.n > 0 && exp1 < c.depth) {
    hit.hit = true;
    hit.range_m = locate(c, exp1, scratch);
  }
  return hit;
}

double SnowClouds::path_end(double elevation_sin) const noexcept {
  double end = sensor_.max_range_m;
  if (elevation_sin < -1e-6) end = std::min(end, config_.sensor_height_m / -elevation_sin);
  return end;
}

// ---- whole scans --------------------------------------------------------------------------

namespace {

/// Whether a surface of (range-normalised) intensity `original`, dimmed to `dimmed` by the cloud
/// in front of it, is still detected. A clean return the noise-floor model would not detect in
/// the first place (real scans report dark surfaces at 0) says nothing about its echo: it stays.
bool still_detected(const SensorModel& sensor, double original, double dimmed,
                    double range) noexcept {
  return !sensor.detectable(original, range) || sensor.detectable(dimmed, range);
}

/// The beams' draws of one scan: their own stream per (seed, time), bit for bit; `stream`
/// tells the kinds of draw apart.
Rng beam_rng(std::uint64_t seed, double time_s, std::uint64_t stream = kBeamStream) noexcept {
  const auto microseconds = static_cast<std::int64_t>(std::round(time_s * 1e6));
  return Rng(mix_seed(seed ^ stream ^ mix_seed(static_cast<std::uint64_t>(microseconds))));
}

/// A snow return drawn for a beam that crosses puffs: where its particle is (with the sensor's
/// range noise and quantum), the share of the beam spot it fills and its echo.
struct SnowDraw {
  double range_m = 0.0;
  double share = 0.0;
  double intensity = 0.0;
  double depth = 0.0;  ///< optical depth along the beam where the particle sits
};

/// Draws whether the beam meets a particle before `limit` (see the file comment), where the
/// optical depth passes `depth_before` plus an Exp(1) draw (0: the beam's first particle; a
/// first particle's depth: the next one behind it); no draw beyond the first one when it does
/// not.
bool draw_snow(const Crossings& c, double limit, const SensorModel& sensor,
               const SnowCloudConfig& config, const SnowCloudScratch& scratch, Rng& rng,
               SnowDraw& out, double depth_before = 0.0) noexcept {
  const double draw = depth_before + rng.exponential(1.0);
  if (!(draw < c.depth)) return false;
  out.depth = draw;
  const double at = locate(c, draw, scratch);
  const double rate = 1.0 / (config.particle_mean_diameter_mm * 1e-3);
  double diameter = rng.exponential(rate);
  while (diameter > kMaxDiameterM) diameter = rng.exponential(rate);
  out.range_m = sensor.quantize_range(at + sensor.range_noise_sigma_m * rng.normal());
  const double spot = std::max(at * sensor.beam_divergence_rad, 1e-6);
  out.share = std::min(1.0, (diameter / spot) * (diameter / spot));
  out.intensity = config.particle_reflectivity * sensor.intensity_max * out.share / (at * at);
  return out.range_m >= sensor.min_range_m && out.range_m < limit;
}

}  // namespace

bool SnowClouds::apply(core::RangeImage& image, std::uint64_t seed, double time_s,
                       std::span<SnowOutcome> outcome, std::span<std::uint8_t> label,
                       SnowCloudScratch& scratch, SnowCloudStats* stats) const noexcept {
  const std::uint32_t rows = image.rows(), cols = image.cols();
  const std::size_t pixels = image.geometry().pixels();
  if (rows != sensor_.rows() || cols != sensor_.cols || image.layers() == 0 || image.layers() > 2) {
    return false;
  }
  if ((!outcome.empty() && outcome.size() != pixels) ||
      (!label.empty() && label.size() != pixels)) {
    return false;
  }
  place_puffs(seed, time_s, scratch);
  Rng rng = beam_rng(seed, time_s);
  Rng behind_rng = beam_rng(seed, time_s, kSecondParticleStream);
  SnowCloudStats local;
  const bool dual = image.layers() == 2;
  const bool first_second = config_.dual_naming == DualReturnNaming::kFirstSecond;
  const core::ReturnType snow_type_dual = first_second ? core::ReturnType::kFirst
                                                       : core::ReturnType::kStrongest;
  const core::ReturnType surface_type_dual = first_second ? core::ReturnType::kSecond
                                                          : core::ReturnType::kLast;

  for (std::uint32_t col = 0; col < cols; ++col) {
    const double column_azimuth = sensor_.column_azimuth_rad(col);
    std::uint32_t count = 0;
    select_column_puffs(column_azimuth, scratch, count);
    if (count == 0) continue;
    const std::span<const std::uint8_t> candidates(scratch.column_puffs, count);
    const double ca = std::cos(column_azimuth), sa = std::sin(column_azimuth);
    for (std::uint32_t row = 0; row < rows; ++row) {
      const std::size_t p = image.index(0, row, col);
      const float range = image.range_m[p];
      if (image.valid(p) && !std::isfinite(range)) continue;  // not a measurement to work with
      const bool has_target = image.valid(p);
      float d[3];
      double end = 0.0;
      if (has_target) {
        d[0] = image.x_m[p] / range;
        d[1] = image.y_m[p] / range;
        d[2] = image.z_m[p] / range;
        if (!(std::abs(d[0] * d[0] + d[1] * d[1] + d[2] * d[2] - 1.0f) < 1e-2f)) continue;
        end = range;
      } else {
        if (std::isnan(range) || range < 0.0f) continue;  // not a return, nor an empty pixel
        const double el = sensor_.elevation_rad[row];
        d[0] = static_cast<float>(std::cos(el) * ca);
        d[1] = static_cast<float>(std::cos(el) * sa);
        d[2] = static_cast<float>(std::sin(el));
        end = path_end(d[2]);
      }
      bool truncated = false;
      const Crossings c = cross(d, end, candidates, scratch, truncated);
      local.crossings_truncated += truncated ? 1 : 0;
      if (c.n == 0) continue;
      ++local.beams_in_clouds;
      SnowDraw drawn;
      const bool snow = draw_snow(c, has_target ? range - kMergeWindowM : end, sensor_, config_,
                                  scratch, rng, drawn);
      // Where the beam keeps nothing behind its snow, a two-layer image may hold the next
      // particle of the cloud as its second return (see the file comment).
      const auto second_particle = [&](std::uint32_t time_offset_ns) {
        const std::size_t q = image.index(1, row, col);
        if (!dual || !config_.dual_return_snow || image.valid(q)) return false;
        SnowDraw behind;
        if (!draw_snow(c, end, sensor_, config_, scratch, behind_rng, behind, drawn.depth) ||
            behind.range_m < drawn.range_m + config_.dual_separation_m) {
          return false;
        }
        const auto r = static_cast<float>(behind.range_m);
        image.set_pixel(q, r, r * d[0], r * d[1], r * d[2],
                        sensor_.quantize_intensity(behind.intensity * (1.0 - drawn.share)),
                        surface_type_dual, time_offset_ns);
        ++local.second_snow;
        if (!outcome.empty()) outcome[q] = SnowOutcome::kSnowInEmpty;
        if (!label.empty()) label[q] = kLabelSnow;
        return true;
      };
      // Ouster DUAL profiles send the stronger echo of a pair first (in a real OS-0-32 dual
      // capture the second return is the nearer one in 21 of 57 pairs of a frame): the two
      // returns written here trade layers when the farther one is the stronger. Velodyne's
      // strongest block already holds the nearer echo then (strongest = last is sent once).
      const auto stronger_first = [&](std::size_t first, std::size_t second) {
        if (!first_second || !(image.intensity[second] > image.intensity[first])) return;
        std::swap(image.range_m[first], image.range_m[second]);
        std::swap(image.x_m[first], image.x_m[second]);
        std::swap(image.y_m[first], image.y_m[second]);
        std::swap(image.z_m[first], image.z_m[second]);
        std::swap(image.intensity[first], image.intensity[second]);
        std::swap(image.time_offset_ns[first], image.time_offset_ns[second]);
        if (!outcome.empty()) std::swap(outcome[first], outcome[second]);
        if (!label.empty()) std::swap(label[first], label[second]);
      };
      if (!has_target) {
        if (!snow) continue;
        const std::uint32_t t = added_return_time_offset_ns(image, sensor_, col);
        const bool two_returns = second_particle(t);
        const auto r = static_cast<float>(drawn.range_m);
        const core::ReturnType one_echo = first_second ? core::ReturnType::kFirst
                                                       : core::ReturnType::kBoth;
        image.set_pixel(
            p, r, r * d[0], r * d[1], r * d[2], sensor_.quantize_intensity(drawn.intensity),
            dual ? (two_returns ? snow_type_dual : one_echo) : core::ReturnType::kSingle, t);
        ++local.snow_in_empty;
        if (!outcome.empty()) outcome[p] = SnowOutcome::kSnowInEmpty;
        if (!label.empty()) label[p] = kLabelSnow;
        if (two_returns) stronger_first(p, image.index(1, row, col));
        continue;
      }
      // The surface's echo crosses the cloud twice, less the particle's share when one was hit.
      const double surface =
          image.intensity[p] * std::exp(-2.0 * c.depth) * (1.0 - (snow ? drawn.share : 0.0));
      const bool surface_detected = still_detected(sensor_, image.intensity[p], surface, range);
      if (!snow) {
        if (!surface_detected) {
          image.set_pixel(p, 0.0f, 0.0f, 0.0f, 0.0f, 0.0f, core::ReturnType::kNone, 0);
          ++local.surfaces_lost;
          if (!outcome.empty()) outcome[p] = SnowOutcome::kLost;
          if (!label.empty()) label[p] = kLabelNotSnow;
        } else {
          image.intensity[p] = sensor_.quantize_intensity(surface);
          ++local.attenuated;
          if (!outcome.empty() && outcome[p] == SnowOutcome::kUnchanged) {
            outcome[p] = SnowOutcome::kAttenuated;
          }
        }
        continue;
      }
      const std::size_t q = dual ? image.index(1, row, col) : p;
      bool pair = false;  // this pixel's two returns are written here
      if (dual && config_.dual_return_surface && !image.valid(q) && surface_detected) {
        image.set_pixel(q, range, image.x_m[p], image.y_m[p], image.z_m[p],
                        sensor_.quantize_intensity(surface), surface_type_dual,
                        image.time_offset_ns[p]);
        ++local.second_returns;
        if (!outcome.empty()) outcome[q] = SnowOutcome::kAttenuated;
        if (!label.empty()) label[q] = label[p];
        pair = true;
      } else {
        ++local.surfaces_hidden;
        // The surface's end of the beam is gone: a particle up to it may be the last echo.
        if (!surface_detected) pair = second_particle(image.time_offset_ns[p]);
      }
      const core::ReturnType type = dual ? snow_type_dual : image.return_type[p];
      const auto r = static_cast<float>(drawn.range_m);
      image.set_pixel(p, r, r * d[0], r * d[1], r * d[2],
                      sensor_.quantize_intensity(drawn.intensity), type, image.time_offset_ns[p]);
      ++local.snow;
      if (!outcome.empty()) outcome[p] = SnowOutcome::kScattered;
      if (!label.empty()) label[p] = kLabelSnow;
      if (pair) stronger_first(p, q);
    }
  }
  if (stats != nullptr) *stats = local;
  return true;
}

SnowCloudStats SnowClouds::apply(std::vector<SimPoint>& points, std::uint64_t seed, double time_s,
                                 std::vector<std::uint8_t>& label,
                                 std::vector<std::size_t>& source) const {
  if (label.size() != points.size()) {
    throw std::invalid_argument("SnowClouds::apply: " + std::to_string(label.size()) +
                                " labels for " + std::to_string(points.size()) + " points");
  }
  auto scratch = std::make_unique<SnowCloudScratch>();
  place_puffs(seed, time_s, *scratch);
  Rng rng = beam_rng(seed, time_s);
  const std::uint32_t rows = sensor_.rows(), cols = sensor_.cols;
  std::vector<std::uint8_t> occupied(static_cast<std::size_t>(rows) * cols, 0);
  std::vector<SimPoint> out;
  std::vector<std::uint8_t> out_label;
  out.reserve(points.size() + points.size() / 8);
  out_label.reserve(out.capacity());
  source.clear();
  source.reserve(out.capacity());
  std::vector<SimPoint> behind;  // second returns, appended after the input's points
  std::vector<std::uint8_t> behind_label;
  std::vector<std::size_t> behind_source;
  SnowCloudStats stats;

  for (std::size_t i = 0; i < points.size(); ++i) {
    SimPoint pt = points[i];
    const double range = std::sqrt(double(pt.x) * pt.x + double(pt.y) * pt.y + double(pt.z) * pt.z);
    if (pt.ring >= rows || !(range > 0.0) || !std::isfinite(range)) {
      out.push_back(pt);
      out_label.push_back(label[i]);
      source.push_back(i);
      continue;
    }
    const double azimuth = std::atan2(pt.y, pt.x);
    occupied[static_cast<std::size_t>(pt.ring) * cols + sensor_.column_of_azimuth(azimuth)] = 1;
    std::uint32_t count = 0;
    select_column_puffs(azimuth, *scratch, count);
    const float d[3] = {static_cast<float>(pt.x / range), static_cast<float>(pt.y / range),
                        static_cast<float>(pt.z / range)};
    bool truncated = false;
    const Crossings c =
        count == 0 ? Crossings{}
                   : cross(d, range, std::span(scratch->column_puffs, count), *scratch, truncated);
    stats.crossings_truncated += truncated ? 1 : 0;
    if (c.n == 0) {
      out.push_back(pt);
      out_label.push_back(label[i]);
      source.push_back(i);
      continue;
    }
    ++stats.beams_in_clouds;
    SnowDraw drawn;
    const bool snow = draw_snow(c, range - kMergeWindowM, sensor_, config_, *scratch, rng, drawn);
    const double surface =
        pt.intensity * std::exp(-2.0 * c.depth) * (1.0 - (snow ? drawn.share : 0.0));
    const bool surface_detected = still_detected(sensor_, pt.intensity, surface, range);
    if (snow) {
      if (surface_detected && config_.dual_return_surface) {
        SimPoint kept = pt;
        kept.intensity = sensor_.quantize_intensity(surface);
        behind.push_back(kept);
        behind_label.push_back(label[i]);
        behind_source.push_back(i);
        ++stats.second_returns;
      } else {
        ++stats.surfaces_hidden;
      }
      const auto s = static_cast<float>(drawn.range_m / range);
      out.push_back(SimPoint{pt.x * s, pt.y * s, pt.z * s,
                             sensor_.quantize_intensity(drawn.intensity), pt.ring});
      out_label.push_back(kLabelSnow);
      source.push_back(i);
      ++stats.snow;
    } else if (surface_detected) {
      pt.intensity = sensor_.quantize_intensity(surface);
      out.push_back(pt);
      out_label.push_back(label[i]);
      source.push_back(i);
      ++stats.attenuated;
    } else {
      ++stats.surfaces_lost;
    }
  }
  out.insert(out.end(), behind.begin(), behind.end());
  out_label.insert(out_label.end(), behind_label.begin(), behind_label.end());
  source.insert(source.end(), behind_source.begin(), behind_source.end());

  for (std::uint32_t col = 0; col < cols; ++col) {
    const double azimuth = sensor_.column_azimuth_rad(col);
    std::uint32_t count = 0;
    select_column_puffs(azimuth, *scratch, count);
    if (count == 0) continue;
    for (std::uint32_t row = 0; row < rows; ++row) {
      if (occupied[static_cast<std::size_t>(row) * cols + col] != 0) continue;
      const double el = sensor_.elevation_rad[row];
      const float d[3] = {static_cast<float>(std::cos(el) * std::cos(azimuth)),
                          static_cast<float>(std::cos(el) * std::sin(azimuth)),
                          static_cast<float>(std::sin(el))};
      bool truncated = false;
      const Crossings c =
          cross(d, path_end(d[2]), std::span(scratch->column_puffs, count), *scratch, truncated);
      stats.crossings_truncated += truncated ? 1 : 0;
      if (c.n == 0) continue;
      ++stats.beams_in_clouds;
      SnowDraw drawn;
      if (!draw_snow(c, path_end(d[2]), sensor_, config_, *scratch, rng, drawn)) continue;
      const auto rf = static_cast<float>(drawn.range_m);
      out.push_back(SimPoint{rf * d[0], rf * d[1], rf * d[2],
                             sensor_.quantize_intensity(drawn.intensity), row});
      out_label.push_back(kLabelSnow);
      source.push_back(kNoSource);
      ++stats.snow_in_empty;
    }
  }
  points.swap(out);
  label.swap(out_label);
  return stats;
}

}  // namespace ldn::sim
