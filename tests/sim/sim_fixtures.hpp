#pragma once
// Shared, lazily built inputs of the sim tests: building pools and rendering scans is the
// expensive part, so each is made once per test binary.

#include <cmath>
#include <map>
#include <memory>
#include <tuple>
#include <vector>

#include "ldn/core/range_image.hpp"
#include "ldn/sim/raycast.hpp"
#include "ldn/sim/scene.hpp"
#include "ldn/sim/sensor_model.hpp"
#include "ldn/sim/snowfall.hpp"

namespace ldn::sim::test {

inline SceneConfig city_config() {
  SceneConfig c;
  c.seed = 7;
  c.ego_speed_m_s = 10.0;
  return c;
}

inline const Scene& city_scene() {
  static const Scene scene(city_config());
  return scene;
}

/// A clean frame of the city scene for a sensor kind, with its labels.
struct CleanFrame {
  SensorModel sensor;
  core::RangeImage image;
  std::vector<SemanticClass> semantic;
  std::vector<std::uint32_t> instance;
};

inline const CleanFrame& clean_frame(SensorKind kind, std::uint64_t frame = 3) {
  static std::map<std::pair<SensorKind, std::uint64_t>, std::unique_ptr<CleanFrame>> cache;
  auto& slot = cache[{kind, frame}];
  if (!slot) {
    slot = std::make_unique<CleanFrame>();
    slot->sensor = make_sensor_model(kind);
    Raycaster caster(city_scene(), slot->sensor);
    const std::size_t pixels = static_cast<std::size_t>(slot->sensor.rows()) * slot->sensor.cols;
    slot->semantic.resize(pixels);
    slot->instance.resize(pixels);
    caster.render(frame, slot->image, slot->semantic, slot->instance);
  }
  return *slot;
}

/// A small pool (8 fields) per parameter set, seed 42.
inline std::shared_ptr<const FlakePool> pool(double rate, double velocity) {
  static std::map<std::pair<double, double>, std::shared_ptr<const FlakePool>> cache;
  auto& slot = cache[{rate, velocity}];
  if (!slot) {
    slot = std::make_shared<FlakePool>(SnowfallParams{rate, velocity, SizeLaw::kSekhonSrivastava},
                                       8, 42);
  }
  return slot;
}

/// Result of snowing one clean frame.
struct SnowyFrame {
  core::RangeImage image;
  std::vector<SnowOutcome> outcome;
  std::vector<std::uint8_t> label;
  SnowfallStats stats;
};

inline SnowyFrame snow(const CleanFrame& clean, std::shared_ptr<const FlakePool> flakes,
                       std::uint64_t seed, SnowfallConfig config = {}) {
  SnowyFrame out;
  out.image = clean.image;
  out.outcome.resize(out.image.geometry().pixels());
  out.label.resize(out.image.geometry().pixels());
  const Snowfall snowfall(clean.sensor, std::move(flakes), config);
  auto scratch = std::make_unique<SnowfallScratch>();
  const bool ok = snowfall.apply(out.image, seed, out.outcome, out.label, *scratch, &out.stats);
  if (!ok) out.outcome.clear();
  return out;
}

// Histogram of range mod 0.1 m in 25 bins of 4 mm. Ranges are multiples of the 2 mm quantum,
// i.e. one of 50 phases within 0.1 m; bins of two phases each keep bin edges off the lattice.
inline constexpr int kPhaseBins = 25;
inline std::vector<double> phase_histogram(const std::vector<double>& values) {
  std::vector<double> count(kPhaseBins, 0.0);
  for (const double v : values) {
    const long long q = std::llround(v / 0.002);
    count[static_cast<std::size_t>(((q % 50) + 50) % 50) / 2] += 1.0;
  }
  return count;
}

// Total variation distance between two histograms: 0 = identical, 1 = disjoint. It bounds
// what any classifier that looks only at range mod 0.1 m can gain over chance.
inline double total_variation(const std::vector<double>& a, const std::vector<double>& b) {
  double na = 0.0, nb = 0.0;
  for (std::size_t i = 0; i < a.size(); ++i) {
    na += a[i];
    nb += b[i];
  }
  double tv = 0.0;
  for (std::size_t i = 0; i < a.size(); ++i) tv += std::abs(a[i] / na - b[i] / nb);
  return 0.5 * tv;
}

}  // namespace ldn::sim::test
