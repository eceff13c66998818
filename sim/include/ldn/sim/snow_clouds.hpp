#pragma once
/// @file snow_clouds.hpp
/// @brief Spatially correlated snow: the clouds of snow a moving car sees (its own wake, wheel
/// spray, passing vehicles, gusts), on top of or instead of the isolated flakes of snowfall.hpp.
///
/// Why: real snow seen from a moving car is clustered, 4-11 m away and at about the sensor's
/// height (the statistics of real labelled snow, WADS, that `lidar-denoise snow-stats` measures); the physics model's isolated flakes crowd the
/// first 2 m and rarely have a snow neighbour within 0.2 m.
///
/// Clouds. Each source emits puffs: axis-aligned ellipsoids in the sensor frame (x forward, y
/// left, z up), each a volume of particles with a uniform extinction coefficient k = n sigma
/// (particle number density times effective cross-section, 1/m). A puff lives for a while and
/// then is replaced by the next one of its slot; while it lives it moves with its own velocity
/// relative to the car and grows. Puffs are a function of (seed, time), so consecutive scans of
/// one sequence see the same clouds moved on, as a network's temporal input needs.
/// - Wake: behind and beside the car, from about 1.3 m above the ground to above the roof,
///   drifting backwards as the car leaves the air it stirred. Length and particle load grow
///   with the ego speed (none when standing).
/// - Wheel spray: low (0.2-0.8 m above the ground), just beside and behind the wheels.
/// - Passing vehicles: a plume trailing another car in the next lane on either side, travelling
///   with it (oncoming or same direction). The plume does not need the car in the scene.
/// - Gusts: loose patches at any azimuth that drift with the wind while the car drives past.
///
/// Beam model (Beer-Lambert). A beam crossing puffs accumulates the optical depth
/// tau(r) = integral of k along the beam up to range r; it is hit by a particle before its target
/// with probability 1 - exp(-tau(target)), at the range where tau reaches an Exp(1) draw (the
/// first event of the particles' Poisson process along the beam, exact for overlapping puffs).
/// A particle within 0.2 m in front of the surface merges with the surface's echo (no snow).
/// - Snow return: at that range plus the sensor's own range noise, rounded to the sensor's
///   range quantum (never a grid of its own). Intensity: the echo of one particle of diameter
///   D ~ Exp(mean) filling the share (D / (R divergence))^2 of the beam spot, 0.9 I_max share /
///   R^2 as the physics model's flakes, rounded like the sensor's: a 1 mm flake at 6 m gives
///   0.02 of 255, a 5 mm clump at 4 m 2.5, a beam-filling one at 4 m 14: mostly exactly 0
///   (real: 98.7 % exactly 0, max about 22).
/// - The surface behind: its echo crosses the cloud twice, exp(-2 tau(target)), and loses the
///   particle's share of the spot. In a two-layer (dual return) image it becomes the second
///   layer (Velodyne last return; Ouster DUAL second return, the two swapped when the surface
///   echo is the stronger, as Ouster sends the strongest first) when that layer is free and the
///   echo clears the sensor's noise floor (SensorModel::detectable), else it is lost; in a
///   single-layer image the snow return replaces it. A second layer that already holds a
///   return (a real dual-return capture) is left as it is.
/// - Two particles in one beam: in a two-layer image whose beam keeps no surface behind its
///   snow (sky, or a surface under the noise floor), the beam goes on through the cloud and
///   meets a second particle where the optical depth reaches the first one's plus another
///   Exp(1) draw, at least dual_separation_m beyond the first (the sensor's two returns of one
///   firing are resolved only that far apart); its echo loses the first particle's share of the
///   spot, and it becomes the second layer (Velodyne last, Ouster second return). Single-layer
///   images draw nothing for it, so their snow is what it was without this rule.
/// - A beam that crosses a cloud unhit keeps its surface dimmed by the same two-way
///   transmission; under the noise floor it is lost. A clean return the noise-floor model would
///   not have detected in the first place (real scans report dark surfaces at 0) is never lost
///   for it: its echo is unknown.
/// - A beam without a return (sky, far away) can return snow; its path ends at the flat ground
///   (sensor_height_m below the sensor) or the sensor's maximum range.
///
/// Thread-safety: SnowClouds is immutable; apply() uses only the caller's SnowCloudScratch.

#include <cstddef>
#include <cstdint>
#include <span>
#include <vector>

#include "ldn/core/range_image.hpp"
#include "ldn/sim/sensor_model.hpp"
#include "ldn/sim/snowfall.hpp"

namespace ldn::sim {

/// How the two returns of a dual-return image are named.
enum class DualReturnNaming : std::uint8_t {
  kStrongestLast,  ///< Velodyne dual: layer 0 strongest, layer 1 last
  kFirstSecond,    ///< Ouster DUAL profiles: layer 0 the stronger echo, layer 1 the other
};

/// Where a puff comes from.
enum class CloudSource : std::uint8_t { kWake, kWheelSpray, kPassingVehicle, kGust };

/// Parameters of the clouds. Defaults are tuned (README, "Clustered snow") so that an HDL-64E on
/// a procedural street at 10-15 m/s reproduces the real statistics of
/// the statistics of real labelled snow (WADS) that `lidar-denoise snow-stats` measures.
struct SnowCloudConfig {
  /// Speed at which the wake and spray parameters below are given; both scale with
  /// ego_speed_m_s / kReferenceSpeed (length linearly, particle load linearly, capped at 2x).
  static constexpr double kReferenceSpeed = 12.5;

  double ego_speed_m_s = 12.5;        ///< [0, 40]
  double sensor_height_m = 1.8;       ///< optical centre above the ground, [0.3, 5]
  double vehicle_rear_m = 2.3;        ///< sensor to rear bumper, [0.5, 10]
  double vehicle_half_width_m = 0.9;  ///< [0.3, 2]

  std::uint32_t wake_puffs = 28;
  double wake_length_m = 9.0;           ///< drift behind the bumper at the reference speed
  double wake_extinction_per_m = 0.14;  ///< k of a fresh wake puff at the reference speed
  double wake_lifetime_s = 0.8;

  std::uint32_t spray_puffs = 4;
  double spray_extinction_per_m = 0.06;
  double spray_lifetime_s = 0.4;

  std::uint32_t passing_vehicles = 1;
  std::uint32_t puffs_per_passing_vehicle = 6;
  double passing_extinction_per_m = 0.1;
  double lane_offset_m = 3.5;    ///< lateral distance of the next lane's centre
  double passing_cycle_s = 4.0;  ///< one vehicle passes per cycle

  std::uint32_t gusts = 5;
  double gust_extinction_per_m = 0.14;
  double gust_lifetime_s = 1.5;
  double wind_speed_m_s = 3.0;  ///< [0, 30]

  double min_cloud_range_m = 4.0;          ///< puffs keep their near side this far from the sensor
  double particle_mean_diameter_mm = 0.7;  ///< mean of the exponential particle diameter, (0, 10]
  double particle_reflectivity = 0.9;      ///< as the physics model's flakes, (0, 1]

  bool dual_return_surface = true;  ///< two-layer images keep the surface behind snow
  bool dual_return_snow = true;     ///< two-layer images: a second particle as the second layer
  double dual_separation_m = 1.0;   ///< nearest two returns of one firing may be, [0, 10]
  DualReturnNaming dual_naming = DualReturnNaming::kStrongestLast;

  /// Total puffs (wake + spray + passing vehicles x their puffs + gusts).
  [[nodiscard]] std::uint32_t total_puffs() const noexcept {
    return wake_puffs + spray_puffs + passing_vehicles * puffs_per_passing_vehicle + gusts;
  }
  /// @throw std::invalid_argument naming the field, its value and its range.
  void validate() const;
};

/// One puff at one instant (sensor frame).
struct SnowPuff {
  float cx = 0.0f, cy = 0.0f, cz = 0.0f;  ///< centre, m
  float ax = 1.0f, ay = 1.0f, az = 1.0f;  ///< semi-axes, m
  float extinction_per_m = 0.0f;
  float azimuth_rad = 0.0f;       ///< of the centre
  float half_azimuth_rad = 0.0f;  ///< azimuth half-width of its bounding sphere (pi: any)
  CloudSource source = CloudSource::kWake;
};

/// Per-thread working memory of SnowClouds (fixed capacity; create once, reuse every scan).
struct SnowCloudScratch {
  static constexpr std::size_t kMaxPuffs = 128;
  static constexpr std::size_t kMaxCrossings = 32;  ///< puffs one beam can cross
  SnowPuff puffs[kMaxPuffs];
  std::uint32_t puff_count = 0;
  std::uint8_t column_puffs[kMaxPuffs];  ///< puffs whose azimuth range holds the column
  float enter[kMaxCrossings], leave[kMaxCrossings], extinction[kMaxCrossings];
};

/// Counts of one scan.
struct SnowCloudStats {
  std::size_t snow = 0;             ///< surfaces replaced by (or moved behind) a snow return
  std::size_t snow_in_empty = 0;    ///< snow in beams that had no return
  std::size_t second_returns = 0;   ///< surfaces kept as the second layer behind snow
  std::size_t second_snow = 0;      ///< second particles of a beam, as the second layer
  std::size_t surfaces_lost = 0;    ///< surfaces dimmed under the noise floor by a cloud (removed)
  std::size_t surfaces_hidden = 0;  ///< surfaces behind snow not kept (one layer, or too dim)
  std::size_t attenuated = 0;       ///< surfaces dimmed by a cloud they were seen through
  std::size_t beams_in_clouds = 0;  ///< beams that crossed at least one puff
  std::size_t crossings_truncated = 0;  ///< beams that crossed more puffs than kMaxCrossings
};

/// Where one beam met a cloud (exposed for tests).
struct CloudHit {
  bool hit = false;
  double range_m = 0.0;        ///< where the particle was met, before noise
  double optical_depth = 0.0;  ///< tau up to the end of the beam's path
};

/// Adds spatially correlated snow to scans of one sensor. Cheap to construct.
class SnowClouds {
 public:
  /// @throw std::invalid_argument for an invalid sensor model or config.
  SnowClouds(SensorModel sensor, SnowCloudConfig config = {});

  /// The puffs of (seed, time_s) into `scratch` (also done by apply). No allocation.
  void place_puffs(std::uint64_t seed, double time_s, SnowCloudScratch& scratch) const noexcept;

  /// First particle met along the unit direction `direction` up to `path_end_m`, with the
  /// puffs in `scratch` (placed before) and the draw `exp1` ~ Exp(1). No allocation.
  [[nodiscard]] CloudHit trace(const float direction[3], double path_end_m, double exp1,
                               SnowCloudScratch& scratch, bool& truncated) const noexcept;

  /// Applies the clouds of (seed, time_s) to `image` in place (rows and cols of the sensor; one
  /// or two layers). `outcome` and `label`, when not empty, have image.geometry().pixels()
  /// entries and are in/out: they describe the image on entry (e.g. as Snowfall::apply left
  /// it, or kUnchanged / kLabelNotSnow for a clean scan); pixels the clouds change are
  /// rewritten (snow: kScattered or kSnowInEmpty, kLabelSnow; a surface moved to the second
  /// layer carries its entry along), the others keep theirs. Returns false (image untouched)
  /// on a geometry or span size mismatch. Deterministic for (image, seed, time_s). No allocation.
  bool apply(core::RangeImage& image, std::uint64_t seed, double time_s,
             std::span<SnowOutcome> outcome, std::span<std::uint8_t> label,
             SnowCloudScratch& scratch, SnowCloudStats* stats = nullptr) const noexcept;

  /// Point-list version (datasets on disk). A point hit by snow becomes the snow return; the
  /// surface behind it, when its echo clears the noise floor, is appended as a second return.
  /// Beams of the sensor's grid that hold no input point (by ring and column) can return snow,
  /// appended too. Lost points are removed. `label` is in/out (one per input point on entry, one
  /// per output point on return); `source[j]` is the input index output point j comes from, or
  /// kNoSource for snow in an empty beam. Points with a ring outside the model or no range are
  /// kept unchanged. Allocates.
  static constexpr std::size_t kNoSource = ~std::size_t{0};
  SnowCloudStats apply(std::vector<SimPoint>& points, std::uint64_t seed, double time_s,
                       std::vector<std::uint8_t>& label, std::vector<std::size_t>& source) const;

  [[nodiscard]] const SensorModel& sensor() const noexcept { return sensor_; }
  [[nodiscard]] const SnowCloudConfig& config() const noexcept { return config_; }

 private:
  void select_column_puffs(double azimuth, SnowCloudScratch& scratch,
                           std::uint32_t& count) const noexcept;
  [[nodiscard]] double path_end(double elevation_sin) const noexcept;

  SensorModel sensor_;
  SnowCloudConfig config_;
  double column_margin_rad_ = 0.0;
};

}  // namespace ldn::sim
