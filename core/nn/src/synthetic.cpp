#include "ldn/core/nn/synthetic.hpp"

#include "ldn/core/nn/engine.hpp"
#include "ldn/core/nn/quantization.hpp"

#include <algorithm>
#include <cmath>
#include <numbers>

namespace ldn::core::nn {
namespace {
// A small xorshift generator: deterministic across platforms, no allocation.
struct Rng {
  std::uint32_t s;
  float uniform() noexcept {
    s ^= s << 13;
    s ^= s >> 17;
    s ^= s << 5;
    return static_cast<float>(s >> 8) * (1.0f / 16777216.0f);
  }
};
}  // namespace

void synthetic_scan(RangeImage& image, float ego_shift_m, std::uint32_t seed) noexcept {
  image.clear();
  const std::uint32_t rows = image.rows(), cols = image.cols();
  if (rows == 0 || cols == 0) return;
  constexpr float kPi = std::numbers::pi_v<float>;
  constexpr float kSensorHeight = 1.73f;
  Rng rng{seed * 2654435761u + 1u};
  for (std::uint32_t r = 0; r < rows; ++r) {
    const float elev_deg =
        3.0f - 28.0f * static_cast<float>(r) / static_cast<float>(rows > 1 ? rows - 1 : 1);
    const float elev = elev_deg * kPi / 180.0f;
    for (std::uint32_t c = 0; c < cols; ++c) {
      const float az = kPi - 2.0f * kPi * (static_cast<float>(c) + 0.5f) / static_cast<float>(cols);
      const float wall = 17.0f + 6.0f * std::sin(3.0f * az) + 4.0f * std::cos(7.0f * az);
      float range = wall / std::cos(elev);
      // Whole-byte intensities, as drivers give them: painted walls, a dark ground, dim flakes.
      float intensity = std::floor(12.0f + 60.0f * std::fabs(std::sin(5.0f * az)));
      if (elev < 0.0f && kSensorHeight / std::sin(-elev) < range) {
        range = kSensorHeight / std::sin(-elev);
        intensity = 6.0f;
      }
      if (range * std::sin(elev) > 4.0f) continue;  // above the walls: sky, no return
      const float drop = rng.uniform();
      if (drop < 0.02f) continue;
      if (drop > 0.97f) {  // a snowflake close to the sensor
        range = 0.6f + 7.0f * rng.uniform();
        intensity = 0.0f;
      }
      range += 0.02f * (rng.uniform() - 0.5f);
      float x = range * std::cos(elev) * std::cos(az) - ego_shift_m;
      const float y = range * std::cos(elev) * std::sin(az);
      const float z = range * std::sin(elev);
      const float rr = std::sqrt(x * x + y * y + z * z);
      image.set_pixel(image.index(0, r, c), rr, x, y, z, intensity, ReturnType::kSingle, 0);
    }
  }
}

Weights calibrate_on_synthetic_scans(const Weights& weights, RangeImageGeometry geometry,
                                     int scans) {
  EngineConfig cfg;
  cfg.geometry = geometry;
  auto engine = Engine::create(weights, cfg);
  Calibrator calibrator(CalibrationMethod::kMse, &weights.architecture());
  engine->set_activation_observer([&](std::string_view name, const float* d, int h, int w, int c,
                                      int ld) { calibrator.observe(name, d, h, w, c, ld); });
  RangeImage image(geometry);
  for (int i = 0; i < scans; ++i) {
    synthetic_scan(image, 0.3f * static_cast<float>(i), static_cast<std::uint32_t>(101 + i));
    (void)engine->run(image);
  }
  return weights.with_quantization(calibrator.result(),
                                   {{"precision", "int8"}, {"calibration", "synthetic scans"}});
}

}  // namespace ldn::core::nn
