#include "ldn/sim/snowfall.hpp"

#include <algorithm>
#include <cmath>
#include <numbers>
#include <stdexcept>
#include <string>

#include "ldn/sim/geometry.hpp"

namespace ldn::sim {
namespace {

constexpr double kPi = std::numbers::pi;
constexpr double kTwoPi = 2.0 * std::numbers::pi;

// Per-scan sub-seeds: different streams for the channel mapping and the range noise.
constexpr std::uint64_t kMapStream = 0x6D61702D63686E6Cull;
constexpr std::uint64_t kNoiseStream = 0x6E6F6973652D726Eull;

struct Interval {
  double lo, hi;
};

}  // namespace

void SnowfallParams::validate() const {
  if (!(rate_mm_h >= 0.5 && rate_mm_h <= 3.0)) {
    throw std::invalid_argument("SnowfallParams: rate_mm_h = " + std::to_string(rate_mm_h) +
                                " is outside [0.5, 3.0] mm/h");
  }
  if (!(terminal_velocity_m_s >= 0.5 && terminal_velocity_m_s <= 2.0)) {
    throw std::invalid_argument(
        "SnowfallParams: terminal_velocity_m_s = " + std::to_string(terminal_velocity_m_s) +
        " is outside [0.5, 2.0] m/s");
  }
  if (size_law != SizeLaw::kSekhonSrivastava && size_law != SizeLaw::kGunnMarshall) {
    throw std::invalid_argument("SnowfallParams: unknown size_law");
  }
}

double occupancy_ratio(const SnowfallParams& p) noexcept {
  constexpr double kWaterDensity = 1.0;  // g/cm^3
  constexpr double kSnowDensity = 0.1;   // g/cm^3
  return (kWaterDensity * p.rate_mm_h) / (3.6e6 * kSnowDensity * p.terminal_velocity_m_s);
}

double diameter_rate_per_cm(const SnowfallParams& p) noexcept {
  const double rain_rate =
      std::pow(p.rate_mm_h / (487.0 * 0.1 * 0.003 * p.terminal_velocity_m_s), 1.5);
  if (p.size_law == SizeLaw::kGunnMarshall) return 25.5 * std::pow(rain_rate, -0.48);
  return 22.9 * std::pow(rain_rate, -0.45);
}

double overlap_xi(double range_m) noexcept {
  if (range_m <= 0.9) return 0.0;
  if (range_m >= 1.0) return 1.0;
  return (range_m - 0.9) / 0.1;
}

// ---- FlakePool ----------------------------------------------------------------------------

FlakePool::FlakePool(const SnowfallParams& params, std::uint32_t field_count, std::uint64_t seed)
    : params_(params) {
  params_.validate();
  if (field_count == 0) throw std::invalid_argument("FlakePool: field_count must be > 0");
  fields_.resize(field_count);
  for (std::uint32_t i = 0; i < field_count; ++i) {
    build_field(fields_[i], mix_seed(seed ^ mix_seed(i + 1)));
    index_field(fields_[i]);
  }
}

void FlakePool::build_field(Field& field, std::uint64_t seed) const {
  Rng rng(seed);
  const double target_area = occupancy_ratio(params_) * kPi * kFieldRadius * kFieldRadius;
  const double rate_per_m = diameter_rate_per_cm(params_) * 100.0;
  const double max_diameter = kMaxDiameterMm * 1e-3;
  // Overlap test through a hash grid: slices are at most 10 mm in radius, so two overlapping
  // disks have centres in the same or adjacent 20 mm cells. Open addressing over a
  // power-of-two table sized for the expected flake count keeps this a few ms per field.
  constexpr double kCell = 0.02;
  const double mean_area = kPi / (3.0 * rate_per_m * rate_per_m);
  const auto expected = static_cast<std::size_t>(target_area / mean_area) + 1024;
  std::size_t capacity = 1;
  while (capacity < 4 * expected) capacity <<= 1;
  constexpr std::uint64_t kEmptyKey = ~0ull;
  constexpr std::uint32_t kNone = 0xFFFFFFFFu;
  std::vector<std::uint64_t> slot_key(capacity, kEmptyKey);
  std::vector<std::uint32_t> slot_head(capacity, kNone);
  std::vector<std::uint32_t> next;
  const auto key = [](std::int64_t ix, std::int64_t iy) {
    return (static_cast<std::uint64_t>(ix + (1 << 20)) << 32) |
           static_cast<std::uint64_t>(iy + (1 << 20));
  };
  const auto find_slot = [&](std::uint64_t k) {
    std::size_t i = static_cast<std::size_t>(mix_seed(k)) & (capacity - 1);
    while (slot_key[i] != kEmptyKey && slot_key[i] != k) i = (i + 1) & (capacity - 1);
    return i;
  };
  std::vector<double> xs, ys;
  double area = 0.0;
  // Bounded: at the densest parameters rejection is a tiny fraction of the darts.
  const std::uint64_t max_darts = 8 * expected + 100000;
  for (std::uint64_t dart = 0; dart < max_darts && area < target_area; ++dart) {
    double d = rng.exponential(rate_per_m);
    while (d > max_diameter) d = rng.exponential(rate_per_m);
    const double h = rng.uniform(-0.5 * d, 0.5 * d);
    const double r = std::sqrt(std::max(0.0, 0.25 * d * d - h * h));
    if (r <= 0.0) continue;
    const double rho = std::sqrt(rng.uniform(0.0, kFieldRadius * kFieldRadius));
    const double phi = rng.uniform(0.0, kTwoPi);
    if (rho <= r) continue;  // the disk would contain the sensor
    const double x = rho * std::cos(phi);
    const double y = rho * std::sin(phi);
    const auto ix = static_cast<std::int64_t>(std::floor(x / kCell));
    const auto iy = static_cast<std::int64_t>(std::floor(y / kCell));
    bool overlaps = false;
    for (std::int64_t dx = -1; dx <= 1 && !overlaps; ++dx) {
      for (std::int64_t dy = -1; dy <= 1 && !overlaps; ++dy) {
        const std::size_t slot = find_slot(key(ix + dx, iy + dy));
        for (std::uint32_t k = slot_head[slot]; k != kNone; k = next[k]) {
          const double ex = xs[k] - x, ey = ys[k] - y;
          const double rr = field.flakes[k].radius_m + r;
          if (ex * ex + ey * ey < rr * rr) {
            overlaps = true;
            break;
          }
        }
      }
    }
    if (overlaps) continue;
    const auto id = static_cast<std::uint32_t>(field.flakes.size());
    if (field.flakes.size() * 2 >= capacity) break;  // cannot happen below the target area
    const std::size_t slot = find_slot(key(ix, iy));
    slot_key[slot] = key(ix, iy);
    next.push_back(slot_head[slot]);
    slot_head[slot] = id;
    xs.push_back(x);
    ys.push_back(y);
    field.flakes.push_back(FlakeSlice{static_cast<float>(rho), static_cast<float>(wrap_pi(phi)),
                                      static_cast<float>(r)});
    area += kPi * r * r;
  }
  field.area_m2 = area;
}

void FlakePool::index_field(Field& field) const {
  const double bin_width = kTwoPi / kBins;
  const auto bins_of = [&](const FlakeSlice& f, std::int64_t& first, std::int64_t& last) {
    const double half = std::asin(std::min(1.0, static_cast<double>(f.radius_m) / f.range_m));
    first = static_cast<std::int64_t>(std::floor((f.azimuth_rad - half + kTwoPi) / bin_width));
    last = static_cast<std::int64_t>(std::floor((f.azimuth_rad + half + kTwoPi) / bin_width));
  };
  std::vector<std::uint32_t> count(kBins + 1, 0);
  for (const FlakeSlice& f : field.flakes) {
    std::int64_t first = 0, last = 0;
    bins_of(f, first, last);
    for (std::int64_t b = first; b <= last; ++b) ++count[static_cast<std::size_t>(b % kBins)];
  }
  field.bin_begin.assign(kBins + 1, 0);
  for (std::uint32_t b = 0; b < kBins; ++b) field.bin_begin[b + 1] = field.bin_begin[b] + count[b];
  field.entries.resize(field.bin_begin[kBins]);
  std::vector<std::uint32_t> fill(field.bin_begin.begin(), field.bin_begin.end() - 1);
  for (std::uint32_t i = 0; i < field.flakes.size(); ++i) {
    std::int64_t first = 0, last = 0;
    bins_of(field.flakes[i], first, last);
    for (std::int64_t b = first; b <= last; ++b) {
      const FlakeSlice& f = field.flakes[i];
      const double half = std::asin(std::min(1.0, static_cast<double>(f.radius_m) / f.range_m));
      field.entries[fill[static_cast<std::size_t>(b % kBins)]++] =
          Entry{f.range_m, f.azimuth_rad, static_cast<float>(half), i};
    }
  }
  for (std::uint32_t b = 0; b < kBins; ++b) {
    std::sort(field.entries.begin() + field.bin_begin[b],
              field.entries.begin() + field.bin_begin[b + 1], [](const Entry& a, const Entry& c) {
                return a.range_m < c.range_m || (a.range_m == c.range_m && a.flake < c.flake);
              });
  }
}

// ---- one beam -----------------------------------------------------------------------------

BeamResult simulate_beam(std::span<FlakeSlice> candidates, double beam_azimuth_rad,
                         double divergence_rad, double target_range_m, double target_intensity,
                         double intensity_max, const SnowfallConfig& config) noexcept {
  BeamResult result;
  result.range_m = target_range_m;
  result.intensity = target_intensity;
  const bool has_target = target_range_m > 0.0;
  const double half = 0.5 * divergence_rad;

  // Keep the flakes that reach into the wedge, with their clipped angular intervals.
  constexpr std::size_t kMax = SnowfallScratch::kMaxCandidates;
  Interval span_of[kMax];
  double range_of[kMax];
  std::size_t n = 0;
  for (const FlakeSlice& f : candidates) {
    if (n == kMax) break;
    if (!(f.range_m > 0.0f) || (has_target && f.range_m >= target_range_m)) continue;
    const double a = std::asin(std::min(1.0, static_cast<double>(f.radius_m) / f.range_m));
    const double c = wrap_pi(f.azimuth_rad - beam_azimuth_rad);
    const double lo = std::max(c - a, -half);
    const double hi = std::min(c + a, half);
    if (hi <= lo) continue;
    // Insertion by range: candidates are few.
    std::size_t k = n++;
    while (k > 0 && range_of[k - 1] > f.range_m) {
      range_of[k] = range_of[k - 1];
      span_of[k] = span_of[k - 1];
      --k;
    }
    range_of[k] = f.range_m;
    span_of[k] = Interval{lo, hi};
  }
  if (n == 0) return result;

  // Occlusion: each part of the wedge belongs to the nearest flake covering it.
  Interval covered[kMax];
  std::size_t covered_n = 0;
  double owned[kMax];
  double owned_total = 0.0;
  for (std::size_t k = 0; k < n; ++k) {
    double overlap = 0.0;
    Interval merged = span_of[k];
    std::size_t keep = 0;
    for (std::size_t c = 0; c < covered_n; ++c) {
      const double lo = std::max(covered[c].lo, span_of[k].lo);
      const double hi = std::min(covered[c].hi, span_of[k].hi);
      if (hi > lo) overlap += hi - lo;
      if (covered[c].hi < merged.lo || covered[c].lo > merged.hi) {
        covered[keep++] = covered[c];
      } else {
        merged.lo = std::min(merged.lo, covered[c].lo);
        merged.hi = std::max(merged.hi, covered[c].hi);
      }
    }
    covered[keep++] = merged;
    covered_n = keep;
    owned[k] = std::max(0.0, (span_of[k].hi - span_of[k].lo) - overlap);
    owned_total += owned[k];
  }
  if (owned_total <= 0.0) return result;

  // Pulses of the received power.
  double pulse_r[kMax + 1];
  double pulse_a[kMax + 1];
  std::size_t pulses = 0;
  std::uint32_t owning = 0;
  const double rho_t = std::max(0.0, 1.0 - owned_total / divergence_rad);
  const double flake_peak = config.flake_reflectivity * intensity_max;
  for (std::size_t k = 0; k < n; ++k) {
    if (owned[k] <= 0.0) continue;
    ++owning;
    const double rho = owned[k] / divergence_rad;
    const double amp = flake_peak * rho / (range_of[k] * range_of[k]) * overlap_xi(range_of[k]);
    if (amp > 0.0) {
      pulse_r[pulses] = range_of[k];
      pulse_a[pulses] = amp;
      ++pulses;
    }
  }
  // Factor from the power scale back to the surface's own intensity scale, for reporting an
  // attenuated point (see TargetAmplitude).
  double to_surface = 1.0;
  if (has_target) {
    const double r2 = target_range_m * target_range_m;
    double amp = 0.0;
    switch (config.target_amplitude) {
      case TargetAmplitude::kReferenceReflector:
        amp = flake_peak * rho_t / r2;
        to_surface = target_intensity / (flake_peak / r2);
        break;
      case TargetAmplitude::kPaperText: amp = target_intensity * rho_t; break;
      case TargetAmplitude::kRawPower:
        amp = target_intensity * rho_t / r2;
        to_surface = r2;
        break;
    }
    amp *= overlap_xi(target_range_m);
    if (amp > 0.0) {
      pulse_r[pulses] = target_range_m;
      pulse_a[pulses] = amp;
      ++pulses;
    }
  }
  result.target_fraction = rho_t;
  result.flakes_owning = owning;
  if (pulses == 0) {
    result.outcome = has_target ? SnowOutcome::kLost : SnowOutcome::kEmpty;
    result.intensity = 0.0;
    return result;
  }

  // Peak of P, exactly and continuously (never on a grid). Pulses are in increasing range
  // (flakes sorted, the target farthest). A pulse that overlaps no other peaks at R_k + L/2
  // with value A_k. Within a cluster of overlapping pulses, between consecutive support
  // boundaries the active set is fixed and, with sin^2(x) = (1 - cos 2x) / 2,
  //   P(r) = SA/2 - (C cos(w r) + S sin(w r)) / 2 = SA/2 - M cos(w r - psi) / 2,
  // w = 2 pi / L, SA = sum A_k, C = sum A_k cos(w R_k), S = sum A_k sin(w R_k): its maximum on
  // the piece is either the interior crest (w r - psi = pi mod 2 pi) or an end of the piece.
  const double len = config.pulse_length_m;
  const double w = 2.0 * kPi / len;
  double peak_r = 0.0;
  double peak_p = -1.0;
  double pulse_c[kMax + 1];
  double pulse_s[kMax + 1];
  double bounds[2 * (kMax + 1)];
  for (std::size_t first = 0; first < pulses;) {
    std::size_t last = first + 1;
    while (last < pulses && pulse_r[last] - pulse_r[last - 1] < len) ++last;
    if (last == first + 1) {
      if (pulse_a[first] > peak_p) {
        peak_p = pulse_a[first];
        peak_r = pulse_r[first] + 0.5 * len;
      }
      first = last;
      continue;
    }
    std::size_t nb = 0;
    for (std::size_t k = first; k < last; ++k) {
      pulse_c[k] = pulse_a[k] * std::cos(w * pulse_r[k]);
      pulse_s[k] = pulse_a[k] * std::sin(w * pulse_r[k]);
      bounds[nb++] = pulse_r[k];
      bounds[nb++] = pulse_r[k] + len;
    }
    std::sort(bounds, bounds + nb);
    for (std::size_t i = 0; i + 1 < nb; ++i) {
      const double lo = bounds[i], hi = bounds[i + 1];
      if (!(hi > lo)) continue;
      const double mid = 0.5 * (lo + hi);
      double sa = 0.0, c = 0.0, sn = 0.0;
      for (std::size_t k = first; k < last; ++k) {
        if (pulse_r[k] <= mid && mid < pulse_r[k] + len) {
          sa += pulse_a[k];
          c += pulse_c[k];
          sn += pulse_s[k];
        }
      }
      const auto value = [&](double r) {
        return 0.5 * sa - 0.5 * (c * std::cos(w * r) + sn * std::sin(w * r));
      };
      const double m = std::hypot(c, sn);
      const double crest0 = (std::atan2(sn, c) + kPi) / w;
      const double crest = crest0 + std::ceil((lo - crest0) / len) * len;
      if (crest <= hi) {
        const double p = 0.5 * (sa + m);
        if (p > peak_p) {
          peak_p = p;
          peak_r = crest;
        }
      } else {
        for (const double r : {lo, hi}) {
          const double p = value(r);
          if (p > peak_p) {
            peak_p = p;
            peak_r = r;
          }
        }
      }
    }
    first = last;
  }
  const double d_max = peak_r - 0.5 * len;
  result.intensity = peak_p;
  if (has_target && std::abs(d_max - target_range_m) < config.attenuation_window_m) {
    result.outcome = SnowOutcome::kAttenuated;
    result.range_m = target_range_m;
    // The surface is still what the sensor measures: report it on its own intensity scale.
    result.intensity = peak_p * to_surface;
  } else {
    result.outcome = has_target ? SnowOutcome::kScattered : SnowOutcome::kSnowInEmpty;
    result.range_m = d_max;
  }
  return result;
}

// ---- Snowfall -----------------------------------------------------------------------------

Snowfall::Snowfall(SensorModel sensor, std::shared_ptr<const FlakePool> pool, SnowfallConfig config)
    : sensor_(std::move(sensor)), pool_(std::move(pool)), config_(config) {
  sensor_.validate();
  if (!pool_) throw std::invalid_argument("Snowfall: pool is null");
  if (sensor_.rows() > SnowfallScratch::kMaxRows) {
    throw std::invalid_argument("Snowfall: sensor has more than " +
                                std::to_string(SnowfallScratch::kMaxRows) + " rows");
  }
  if (!(config_.pulse_length_m > 0.0) || !(config_.attenuation_window_m >= 0.0)) {
    throw std::invalid_argument("Snowfall: pulse_length_m must be > 0, attenuation_window_m >= 0");
  }
}

void Snowfall::map_channels(std::uint64_t seed, std::uint32_t rows,
                            SnowfallScratch& scratch) const noexcept {
  Rng rng(mix_seed(seed ^ kMapStream));
  const std::uint32_t fields = pool_->field_count();
  const std::uint32_t cycle = std::min(fields, rows);
  // Shuffled order: within each run of `cycle` channels no field repeats.
  std::uint32_t in_cycle = 0;
  for (std::uint32_t r = 0; r < rows; ++r) {
    if (in_cycle == cycle) in_cycle = 0;
    std::uint32_t f = rng.below(fields);
    for (bool again = true; again;) {
      again = false;
      for (std::uint32_t k = 0; k < in_cycle; ++k) {
        if (scratch.used[k] == f) {
          again = true;
          f = rng.below(fields);
          break;
        }
      }
    }
    scratch.used[in_cycle++] = f;
    scratch.channels[r] = ChannelField{f, rng.uniform(0.0, kTwoPi)};
  }
}

void Snowfall::channel_fields(std::uint64_t seed, std::span<ChannelField> out) const {
  SnowfallScratch scratch;
  const auto rows =
      static_cast<std::uint32_t>(std::min<std::size_t>(out.size(), SnowfallScratch::kMaxRows));
  map_channels(seed, rows, scratch);
  std::copy(scratch.channels, scratch.channels + rows, out.begin());
}

BeamResult Snowfall::beam(const ChannelField& channel, double azimuth, double range,
                          double intensity, SnowfallScratch& scratch,
                          bool& truncated) const noexcept {
  const double az_field = wrap_pi(azimuth + channel.rotation_rad);
  const double half = 0.5 * sensor_.beam_divergence_rad;
  const double limit = range > 0.0 ? range
                                   : std::min<double>(sensor_.max_range_m, FlakePool::kFieldRadius);
  std::size_t n = 0;
  truncated = false;
  pool_->for_each_near(channel.field, az_field, half, limit, [&](const FlakeSlice& f) {
    for (std::size_t k = 0; k < n; ++k) {
      if (scratch.candidates[k].range_m == f.range_m &&
          scratch.candidates[k].azimuth_rad == f.azimuth_rad) {
        return;  // the same flake seen through a neighbouring bin
      }
    }
    if (n == SnowfallScratch::kMaxCandidates) {
      truncated = true;
      return;
    }
    scratch.candidates[n++] = f;
  });
  return simulate_beam(std::span<FlakeSlice>(scratch.candidates, n), az_field,
                       sensor_.beam_divergence_rad, range, intensity, sensor_.intensity_max,
                       config_);
}

double Snowfall::finish_range(double range, Rng& rng) const noexcept {
  return sensor_.quantize_range(range + sensor_.range_noise_sigma_m * rng.normal());
}

std::uint32_t added_return_time_offset_ns(const core::RangeImage& image, const SensorModel& sensor,
                                          std::uint32_t col) noexcept {
  if (image.column_valid[col] == 0) return sensor.column_time_offset_ns(col);
  return static_cast<std::uint32_t>(
      std::max<std::int64_t>(0, image.column_time_ns[col] - image.info.start_time_ns));
}

bool Snowfall::apply(core::RangeImage& image, std::uint64_t seed, std::span<SnowOutcome> outcome,
                     std::span<std::uint8_t> label, SnowfallScratch& scratch,
                     SnowfallStats* stats) const noexcept {
  const std::uint32_t rows = image.rows();
  const std::uint32_t cols = image.cols();
  const std::size_t pixels = image.geometry().pixels();
  if (rows != sensor_.rows() || cols != sensor_.cols || rows > SnowfallScratch::kMaxRows) {
    return false;
  }
  if ((!outcome.empty() && outcome.size() != pixels) ||
      (!label.empty() && label.size() != pixels)) {
    return false;
  }
  map_channels(seed, rows, scratch);
  Rng rng(mix_seed(seed ^ kNoiseStream));
  SnowfallStats local;
  const bool empty_snow = config_.snow_in_empty_beams;
  // Last layer first: layer 0 may write a second return into layer 1, which must not be
  // snowed again.
  for (std::uint32_t layer = image.layers(); layer-- > 0;) {
    for (std::uint32_t row = 0; row < rows; ++row) {
      const ChannelField& channel = scratch.channels[row];
      const double elevation = sensor_.elevation_rad[row];
      for (std::uint32_t col = 0; col < cols; ++col) {
        const std::size_t p = image.index(layer, row, col);
        SnowOutcome result = SnowOutcome::kEmpty;
        const bool valid = image.valid(p);
        if (valid && !std::isfinite(image.range_m[p])) {
          result = SnowOutcome::kUnchanged;  // not a measurement the model can work with
          ++local.unchanged;
        } else if (valid || (empty_snow && layer == 0)) {
          double range = 0.0, azimuth = 0.0, intensity = 0.0;
          if (valid) {
            range = image.range_m[p];
            azimuth = std::atan2(image.y_m[p], image.x_m[p]);
            intensity = image.intensity[p];
          } else {
            azimuth = sensor_.column_azimuth_rad(col);
          }
          bool truncated = false;
          const BeamResult b = beam(channel, azimuth, range, intensity, scratch, truncated);
          local.truncated_beams += truncated ? 1 : 0;
          result = b.outcome;
          if (result == SnowOutcome::kAttenuated && !sensor_.detectable(b.intensity, range)) {
            result = SnowOutcome::kLost;
          }
          double new_range = range;
          if (result == SnowOutcome::kScattered || result == SnowOutcome::kSnowInEmpty) {
            new_range = finish_range(b.range_m, rng);
            if (new_range < sensor_.min_range_m) {
              result = valid ? SnowOutcome::kLost : SnowOutcome::kEmpty;
            } else if (result == SnowOutcome::kSnowInEmpty &&
                       !sensor_.detectable(b.intensity * new_range * new_range, new_range)) {
              result = SnowOutcome::kEmpty;
            }
          }
          switch (result) {
            case SnowOutcome::kUnchanged: ++local.unchanged; break;
            case SnowOutcome::kAttenuated:
              ++local.attenuated;
              image.intensity[p] = sensor_.quantize_intensity(b.intensity);
              break;
            case SnowOutcome::kScattered: {
              ++local.scattered;
              const auto s = static_cast<float>(new_range / range);
              const float x = image.x_m[p], y = image.y_m[p], z = image.z_m[p];
              const std::uint32_t t = image.time_offset_ns[p];
              core::ReturnType type = image.return_type[p];
              // Dual-return images: the surface behind the flake is the last return, when its
              // share of the beam still clears the noise floor (real snow is mostly the nearer
              // return of such a pair).
              const double surface = intensity * b.target_fraction;
              if (layer == 0 && image.layers() > 1 && config_.dual_return_surface &&
                  sensor_.detectable(surface, range)) {
                const std::size_t q = image.index(1, row, col);
                if (!image.valid(q)) {
                  image.set_pixel(q, static_cast<float>(range), x, y, z,
                                  sensor_.quantize_intensity(surface), core::ReturnType::kLast, t);
                  type = core::ReturnType::kStrongest;
                  ++local.second_returns;
                  if (!outcome.empty()) outcome[q] = SnowOutcome::kAttenuated;
                  if (!label.empty()) label[q] = kLabelNotSnow;
                }
              }
              image.set_pixel(p, static_cast<float>(new_range), x * s, y * s, z * s,
                              sensor_.quantize_intensity(b.intensity), type, t);
              break;
            }
            case SnowOutcome::kSnowInEmpty: {
              ++local.snow_in_empty;
              const double ce = std::cos(elevation);
              const double r = new_range;
              const std::uint32_t t = added_return_time_offset_ns(image, sensor_, col);
              image.set_pixel(
                  p, static_cast<float>(r), static_cast<float>(r * ce * std::cos(azimuth)),
                  static_cast<float>(r * ce * std::sin(azimuth)),
                  static_cast<float>(r * std::sin(elevation)),
                  sensor_.quantize_intensity(b.intensity), core::ReturnType::kSingle, t);
              break;
            }
            case SnowOutcome::kLost:
              ++local.lost;
              image.set_pixel(p, 0.0f, 0.0f, 0.0f, 0.0f, 0.0f, core::ReturnType::kNone, 0);
              break;
            case SnowOutcome::kEmpty: break;
          }
        }
        if (!outcome.empty()) outcome[p] = result;
        if (!label.empty()) {
          label[p] = (result == SnowOutcome::kScattered || result == SnowOutcome::kSnowInEmpty)
                         ? kLabelSnow
                         : kLabelNotSnow;
        }
      }
    }
  }
  if (stats != nullptr) *stats = local;
  return true;
}

SnowfallStats Snowfall::apply(std::vector<SimPoint>& points, std::uint64_t seed,
                              std::vector<SnowOutcome>& outcome,
                              std::vector<std::uint8_t>& label) const {
  auto scratch = std::make_unique<SnowfallScratch>();
  map_channels(seed, sensor_.rows(), *scratch);
  Rng rng(mix_seed(seed ^ kNoiseStream));
  SnowfallStats stats;
  outcome.clear();
  label.clear();
  std::size_t out = 0;
  for (std::size_t i = 0; i < points.size(); ++i) {
    SimPoint pt = points[i];
    const double range =
        std::sqrt(static_cast<double>(pt.x) * pt.x + static_cast<double>(pt.y) * pt.y +
                  static_cast<double>(pt.z) * pt.z);
    SnowOutcome result = SnowOutcome::kUnchanged;
    if (pt.ring < sensor_.rows() && range > 0.0 && std::isfinite(range)) {
      bool truncated = false;
      const BeamResult b = beam(scratch->channels[pt.ring], std::atan2(pt.y, pt.x), range,
                                pt.intensity, *scratch, truncated);
      stats.truncated_beams += truncated ? 1 : 0;
      result = b.outcome;
      if (result == SnowOutcome::kAttenuated && !sensor_.detectable(b.intensity, range)) {
        result = SnowOutcome::kLost;
      }
      if (result == SnowOutcome::kAttenuated) {
        pt.intensity = sensor_.quantize_intensity(b.intensity);
      } else if (result == SnowOutcome::kScattered) {
        const double new_range = finish_range(b.range_m, rng);
        if (new_range < sensor_.min_range_m) {
          result = SnowOutcome::kLost;
        } else {
          const auto s = static_cast<float>(new_range / range);
          pt.x *= s;
          pt.y *= s;
          pt.z *= s;
          pt.intensity = sensor_.quantize_intensity(b.intensity);
        }
      }
    }
    switch (result) {
      case SnowOutcome::kUnchanged: ++stats.unchanged; break;
      case SnowOutcome::kAttenuated: ++stats.attenuated; break;
      case SnowOutcome::kScattered: ++stats.scattered; break;
      case SnowOutcome::kLost: ++stats.lost; break;
      default: break;
    }
    if (result == SnowOutcome::kLost) continue;
    points[out++] = pt;
    outcome.push_back(result);
    label.push_back(result == SnowOutcome::kScattered ? kLabelSnow : kLabelNotSnow);
  }
  points.resize(out);
  return stats;
}

}  // namespace ldn::sim
