#pragma once
/// @file snowfall.hpp
/// @brief Physics-based snowfall on a clean LiDAR scan (the model of Hahner et al., CVPR 2022,
/// re-implemented from the paper's description; this comment records the model and the choices
/// made where the paper's text and its public code differ).
///
/// Model, per channel, in the channel's 2D scan plane, horizontal beam divergence only:
/// - A FlakePool holds precomputed 2D disk fields (dart throwing until the occupied area matches
///   the snowfall rate and terminal velocity) with an angular-bin index each. A scan maps its
///   channels to fields in a shuffled order, each with a random rotation, so one pool serves many
///   scans without repeating a pattern from one channel to the next.
/// - Each beam is a wedge of the sensor's divergence. Flakes nearer than the target that
///   intersect the wedge occlude parts of it (nearest first); flake j owns the fraction rho_j of
///   the wedge, the target keeps rho_t.
/// - Received power P(R) = sum_k A_k xi(R_k) sin^2(pi (R - R_k) / (c tau_H)) on
///   [R_k, R_k + c tau_H], tau_H = 10 ns; xi is the overlap function (0 up to 0.9 m, 1 from
///   1.0 m). Its peak is located exactly and continuously (closed form per piece), not
///   on a range grid; the new range then gets the sensor's own range noise and range quantum,
///   and the intensity the sensor's intensity resolution, exactly like clean returns, so that
///   neither range nor intensity granularity tells snow from non-snow.
/// - Outcome: peak within 0.2 m of the target -> the point stays where it is, dimmed
///   (attenuated; intensity: see below); elsewhere -> the point moves along its own ray to the peak
///   (scattered, label snow); no flake in the wedge -> unchanged; an attenuated point whose echo
///   falls under the sensor's noise floor (SensorModel::detectable) is lost (deleted), and so is
///   a beam whose flakes block the whole wedge but are too close to be seen (xi = 0).
///
/// Target amplitude (the paper's text and its public code differ), decided: TargetAmplitude::kReferenceReflector,
/// A_t = 0.9 I_max rho_t / R_t^2, the term the public code uses (and so SnowyKITTI), for the
/// snow-or-surface decision; an attenuated point then reports its own intensity scaled by the
/// same peak, about I rho_t. Why, from measurements of the three candidates on the same
/// generated HDL-64E scans (rates 0.5 .. 3.0 mm/h):
/// - kPaperText, A_t = I rho_t (the paper's text): compares a range-normalised surface with
///   non-normalised flakes, i.e. makes the surface R_t^2 times too strong. Snow only wins within
///   1-3 m (median 1.7-2.7 m) and, having had to beat the surface, is brighter than it (median
///   13-15 of 255, 10 % above 43): SnowyKITTI's "bright snow" artefact, the opposite of real
///   snow.
/// - kRawPower, A_t = I rho_t / R_t^2 (a like-for-like raw power): would be right in a model
///   with the full 2D beam spot, but this horizontal-only model credits a flake with the whole
///   spot height, overstating its echo about tenfold, so any flake beats any surface beyond a
///   few metres: 10-12 % of points turn to snow at every rate and, since light snow has more
///   (smaller) flakes, light snow gives as much snow as heavy snow.
/// - kReferenceReflector: snow at 2-5 % of the points, median range 3-5 m, rising with the rate,
///   median intensity 2 of 255 (real snow: WADS median 6.5 m, intensity 0; SnowyKITTI 2.9 %,
///   3.9 m). The cost is that the decision ignores the surface's reflectivity (every surface is
///   the 90 % reference reflector). The public code's other side effect is not reproduced: it
///   also reports that reference power as the attenuated point's intensity, which makes every
///   attenuated point's intensity a fixed function of range (a learnable artefact) and pushes
///   most attenuated points beyond ~20 m under the noise floor; here an attenuated point keeps
///   its own intensity, dimmed by the fraction of the beam the flakes took.
/// Snow points report the raw peak power i_max, as in the paper (a flake at 5 m filling half the
/// wedge gives 4.6 of 255), i.e. dim, as real snow is (WADS: 98.7 % exactly 0).
/// All three are selectable (SnowfallConfig::target_amplitude), e.g. to reproduce published data.
///
/// Noise floor (replaces the original's ground-plane regression): a
/// non-scattered point is lost when SensorModel::detectable(intensity, range) fails; scattered
/// points are always kept, as in the original. Optionally (off by default, the paper processes
/// existing points only) beams without a return can produce snow; those returns must clear the
/// same noise floor.
///
/// Thread-safety: a FlakePool is immutable after construction and may be shared by any number
/// of threads. Snowfall::apply() is const and uses only the caller's SnowfallScratch, so one
/// Snowfall may serve several threads, each with its own scratch.

#include <cmath>
#include <cstddef>
#include <cstdint>
#include <memory>
#include <span>
#include <vector>

#include "ldn/core/range_image.hpp"
#include "ldn/sim/random.hpp"
#include "ldn/sim/sensor_model.hpp"

namespace ldn::sim {

/// Flake size distribution (exponential in diameter, rate Lambda).
enum class SizeLaw : std::uint8_t {
  kSekhonSrivastava,  ///< Lambda = 22.9 R_r^-0.45 cm^-1
  kGunnMarshall,      ///< Lambda = 25.5 R_r^-0.48 cm^-1
};

/// Parameters of a snowfall. Both ranges are those the model was designed for. Note that the
/// paper's formulas (occupancy and size law) depend on R_s / v_t only: (3.0, 2.0) and (1.5, 1.0)
/// give statistically identical snow.
struct SnowfallParams {
  double rate_mm_h = 1.0;              ///< snowfall rate R_s, [0.5, 3.0] mm/h
  double terminal_velocity_m_s = 1.6;  ///< flake terminal velocity v_t, [0.5, 2.0] m/s
  SizeLaw size_law = SizeLaw::kSekhonSrivastava;

  /// @throw std::invalid_argument naming the parameter when it is outside its range.
  void validate() const;
};

/// Fraction of the air volume occupied by snow: rho_water R_s / (3.6e6 rho_snow v_t).
[[nodiscard]] double occupancy_ratio(const SnowfallParams& p) noexcept;
/// Rate Lambda of the exponential diameter distribution, per cm (mean diameter = 10/Lambda mm).
[[nodiscard]] double diameter_rate_per_cm(const SnowfallParams& p) noexcept;
/// Overlap function xi: 0 up to 0.9 m, linear to 1 at 1.0 m, 1 beyond.
[[nodiscard]] double overlap_xi(double range_m) noexcept;

/// One flake's slice in a channel plane: a disk seen from the sensor.
struct FlakeSlice {
  float range_m = 0.0f;      ///< distance of the disk centre from the sensor
  float azimuth_rad = 0.0f;  ///< direction of the disk centre, (-pi, pi]
  float radius_m = 0.0f;     ///< slice radius
};

/// Precomputed flake fields for one parameter set, each with an angular-bin index.
/// Immutable after construction; share it (e.g. through a shared_ptr) between scans and threads.
class FlakePool {
 public:
  /// Radius of each field (R_0 of the paper).
  static constexpr double kFieldRadius = 80.0;
  /// Diameters above this are redrawn (mm).
  static constexpr double kMaxDiameterMm = 20.0;

  /// Builds `field_count` fields by dart throwing. Deterministic for (params, seed); allocates
  /// and takes a few ms per field. @throw std::invalid_argument for bad params or a count of 0.
  FlakePool(const SnowfallParams& params, std::uint32_t field_count, std::uint64_t seed);

  [[nodiscard]] const SnowfallParams& params() const noexcept { return params_; }
  [[nodiscard]] std::uint32_t field_count() const noexcept {
    return static_cast<std::uint32_t>(fields_.size());
  }
  [[nodiscard]] std::size_t flake_count(std::uint32_t field) const noexcept {
    return fields_[field].flakes.size();
  }
  /// All flakes of a field (for tests and diagnostics).
  [[nodiscard]] std::span<const FlakeSlice> flakes(std::uint32_t field) const noexcept {
    return fields_[field].flakes;
  }
  /// Summed slice area of a field, m^2 (the dart throwing stops once it reaches the target).
  [[nodiscard]] double occupied_area(std::uint32_t field) const noexcept {
    return fields_[field].area_m2;
  }

  /// Calls `visit(const FlakeSlice&)` for every flake of `field` whose centre is nearer than
  /// `max_range` and whose angular extent overlaps [azimuth - half_width, azimuth +
  /// half_width], nearest first within each angular bin. A flake spanning several bins may be
  /// visited more than once (the caller deduplicates). No allocation.
  template <typename Visitor>
  void for_each_near(std::uint32_t field, double azimuth, double half_width, double max_range,
                     Visitor&& visit) const noexcept;

 private:
  struct Entry {
    float range_m;
    float azimuth_rad;
    float half_angle_rad;  ///< angular half-width of the disk seen from the sensor
    std::uint32_t flake;
  };
  struct Field {
    std::vector<FlakeSlice> flakes;
    std::vector<std::uint32_t> bin_begin;  ///< bins + 1 offsets into entries
    std::vector<Entry> entries;            ///< per bin, sorted by range
    double area_m2 = 0.0;
  };
  void build_field(Field& field, std::uint64_t seed) const;
  void index_field(Field& field) const;

  static constexpr std::uint32_t kBins = 4096;
  SnowfallParams params_;
  std::vector<Field> fields_;
};

/// What happened to one pixel or point.
enum class SnowOutcome : std::uint8_t {
  kEmpty = 0,        ///< no return before and after
  kUnchanged = 1,    ///< no flake in the beam
  kAttenuated = 2,   ///< kept in place, intensity reduced by occluding flakes
  kScattered = 3,    ///< moved onto a flake: snow
  kLost = 4,         ///< deleted: under the noise floor, or blocked by unseen flakes
  kSnowInEmpty = 5,  ///< a snow return in a beam that had none (option)
};

/// SnowyKITTI label convention: 0 = not snow (or empty), 1 = snow.
inline constexpr std::uint8_t kLabelNotSnow = 0;
inline constexpr std::uint8_t kLabelSnow = 1;

/// How the target's term of the received power is formed (see the file comment).
enum class TargetAmplitude : std::uint8_t {
  kReferenceReflector,  ///< A_t = 0.9 I_max rho_t / R_t^2 (default, the reference code's term)
  kPaperText,           ///< A_t = I rho_t
  kRawPower,            ///< A_t = I rho_t / R_t^2
};

/// Options of Snowfall.
struct SnowfallConfig {
  TargetAmplitude target_amplitude = TargetAmplitude::kReferenceReflector;
  double pulse_length_m = 2.99792458;  ///< c tau_H with tau_H = 10 ns
  double flake_reflectivity = 0.9;
  double attenuation_window_m = 0.2;  ///< |d_max - R_t| below this keeps the point in place
  bool snow_in_empty_beams = false;   ///< let beams without a return see flakes
  /// In images with two layers (dual return), a snow point in layer 0 keeps the surface behind
  /// it as the last return in layer 1 (when that pixel is empty and the surface's remaining
  /// echo clears the noise floor); layer 0 becomes the strongest return.
  bool dual_return_surface = true;
};

/// Result of one beam (exposed for tests and tools).
struct BeamResult {
  SnowOutcome outcome = SnowOutcome::kUnchanged;
  double range_m = 0.0;          ///< peak range d_max before noise and quantisation
  double intensity = 0.0;        ///< reported intensity (see the file comment), not yet quantised
  double target_fraction = 1.0;  ///< rho_t
  std::uint32_t flakes_owning = 0;  ///< flakes owning a non-empty part of the wedge
};

/// Which field of the pool a channel uses in one scan, and how that field is rotated.
struct ChannelField {
  std::uint32_t field = 0;
  double rotation_rad = 0.0;
};

/// Per-thread working memory of Snowfall (fixed capacity; create once, reuse for every scan).
struct SnowfallScratch {
  static constexpr std::size_t kMaxCandidates = 64;
  static constexpr std::size_t kMaxRows = 256;
  FlakeSlice candidates[kMaxCandidates];
  ChannelField channels[kMaxRows];
  std::uint32_t used[kMaxRows];
};

/// Evaluates one beam: `candidates` are the flakes that may intersect the wedge, nearer than
/// the target (any order; this sorts them in place). `target_range_m` <= 0 means a beam without
/// a return. `intensity_max` is the sensor's full scale (I_max of the paper). No allocation.
[[nodiscard]] BeamResult simulate_beam(std::span<FlakeSlice> candidates, double beam_azimuth_rad,
                                       double divergence_rad, double target_range_m,
                                       double target_intensity, double intensity_max,
                                       const SnowfallConfig& config) noexcept;

/// Counts of one scan.
struct SnowfallStats {
  std::size_t unchanged = 0;
  std::size_t attenuated = 0;
  std::size_t scattered = 0;
  std::size_t lost = 0;
  std::size_t snow_in_empty = 0;
  std::size_t truncated_beams = 0;
  std::size_t second_returns = 0;  ///< surfaces kept as the last return behind snow
};

/// Firing time (relative to the frame start) of a return added to an empty pixel of column
/// `col`: the column's measured time when the image has one, else the sensor model's.
[[nodiscard]] std::uint32_t added_return_time_offset_ns(const core::RangeImage& image,
                                                        const SensorModel& sensor,
                                                        std::uint32_t col) noexcept;

/// An unordered point with its channel (row of the sensor model).
struct SimPoint {
  float x = 0.0f, y = 0.0f, z = 0.0f, intensity = 0.0f;
  std::uint32_t ring = 0;  ///< row in SensorModel::elevation_rad (0 = top)
};

/// Adds snow to scans of one sensor. Cheap to construct; holds a shared, immutable FlakePool.
class Snowfall {
 public:
  /// @throw std::invalid_argument when the sensor model is invalid or pool is null.
  Snowfall(SensorModel sensor, std::shared_ptr<const FlakePool> pool, SnowfallConfig config = {});

  /// The channel-to-field mapping a scan with `seed` uses (for tests and diagnostics).
  void channel_fields(std::uint64_t seed, std::span<ChannelField> out) const;

  /// Applies snow in place to every layer of `image` (rows must equal the sensor's rows and
  /// cols its cols; see SnowfallConfig::dual_return_surface for two-layer images). `outcome`
  /// and `label`, when not empty, must have image.geometry().pixels() entries and receive the
  /// per-pixel result. Deterministic for (pool, image, seed).
  /// Returns false (and leaves the image untouched) on a geometry mismatch. No allocation.
  bool apply(core::RangeImage& image, std::uint64_t seed, std::span<SnowOutcome> outcome,
             std::span<std::uint8_t> label, SnowfallScratch& scratch,
             SnowfallStats* stats = nullptr) const noexcept;

  /// Point-list version: lost points are removed (the vector shrinks, order kept), scattered
  /// ones moved. `outcome`/`label` are resized to the points that remain. Points with a ring
  /// outside the model or a non-positive range are kept unchanged.
  SnowfallStats apply(std::vector<SimPoint>& points, std::uint64_t seed,
                      std::vector<SnowOutcome>& outcome, std::vector<std::uint8_t>& label) const;

  [[nodiscard]] const SensorModel& sensor() const noexcept { return sensor_; }
  [[nodiscard]] const SnowfallConfig& config() const noexcept { return config_; }

 private:
  void map_channels(std::uint64_t seed, std::uint32_t rows,
                    SnowfallScratch& scratch) const noexcept;
  BeamResult beam(const ChannelField& channel, double azimuth, double range, double intensity,
                  SnowfallScratch& scratch, bool& truncated) const noexcept;
  [[nodiscard]] double finish_range(double range, Rng& rng) const noexcept;

  SensorModel sensor_;
  std::shared_ptr<const FlakePool> pool_;
  SnowfallConfig config_;
};

// ---- template implementation -------------------------------------------------------------

template <typename Visitor>
void FlakePool::for_each_near(std::uint32_t field, double azimuth, double half_width,
                              double max_range, Visitor&& visit) const noexcept {
  constexpr double kTwoPi = 6.283185307179586476925286766559;
  const Field& f = fields_[field];
  const double bin_width = kTwoPi / kBins;
  const double lo = azimuth - half_width;
  const auto first = static_cast<std::int64_t>(std::floor((lo + kTwoPi) / bin_width));
  const auto last =
      static_cast<std::int64_t>(std::floor((azimuth + half_width + kTwoPi) / bin_width));
  for (std::int64_t b = first; b <= last; ++b) {
    const auto bin = static_cast<std::uint32_t>(((b % kBins) + kBins) % kBins);
    for (std::uint32_t e = f.bin_begin[bin]; e < f.bin_begin[bin + 1]; ++e) {
      const Entry& entry = f.entries[e];
      if (entry.range_m >= max_range) break;
      double d = entry.azimuth_rad - azimuth;
      if (d > 0.5 * kTwoPi) d -= kTwoPi;
      if (d < -0.5 * kTwoPi) d += kTwoPi;
      // Conservative by a hair (float storage): the exact clipping is done by the beam model.
      if (std::abs(d) >= entry.half_angle_rad + half_width + 1e-6) continue;
      visit(f.flakes[entry.flake]);
    }
  }
}

}  // namespace ldn::sim
