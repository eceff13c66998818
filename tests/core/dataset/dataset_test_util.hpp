#pragma once
// Shared by the dataset and eval suites: temporary directories and synthetic scans whose points
// fall on the centres of the spherical projection's pixels.

#include <gtest/gtest.h>

#include <cmath>
#include <cstdint>
#include <filesystem>
#include <numbers>
#include <random>
#include <string>
#include <vector>

#include "ldn/core/dataset/kitti.hpp"
#include "ldn/core/nn/projection.hpp"

namespace ldn::test {

/// A fresh directory under the system temp dir, removed with the object.
class TempDir {
 public:
  TempDir() {
    const auto* info = ::testing::UnitTest::GetInstance()->current_test_info();
    path_ = std::filesystem::temp_directory_path() /
            ("ldn_" + std::string(info->test_suite_name()) + "_" + info->name() + "_" +
             std::to_string(std::random_device{}()));
    std::filesystem::remove_all(path_);
    std::filesystem::create_directories(path_);
  }
  ~TempDir() {
    std::error_code ec;
    std::filesystem::remove_all(path_, ec);
  }
  TempDir(const TempDir&) = delete;
  TempDir& operator=(const TempDir&) = delete;
  [[nodiscard]] const std::filesystem::path& path() const { return path_; }

 private:
  std::filesystem::path path_;
};

/// The point at `range` on the ray through the centre of pixel (row, col) of `config`.
inline core::dataset::Point pixel_point(const core::nn::ProjectionConfig& config, std::uint32_t row,
                                        std::uint32_t col, float range, float intensity = 10.0f) {
  const double pi = std::numbers::pi;
  const double yaw = ((col + 0.5) / config.cols * 2.0 - 1.0) * pi;  // column = (yaw/pi+1)/2 W
  const double fov_down = std::fabs(config.fov_down_deg) * pi / 180.0;
  const double fov = fov_down + std::fabs(config.fov_up_deg) * pi / 180.0;
  const double pitch = (1.0 - (row + 0.5) / config.rows) * fov - fov_down;
  const double azimuth = -yaw;
  return {static_cast<float>(range * std::cos(pitch) * std::cos(azimuth)),
          static_cast<float>(range * std::cos(pitch) * std::sin(azimuth)),
          static_cast<float>(range * std::sin(pitch)), intensity};
}

/// 64 ring elevations, top first, as non-uniform as the real-snow sensor's: a few wide steps
/// above, 48 rings 0.17 degrees apart around the horizon, wider steps down to -25 degrees.
inline std::vector<float> nonuniform_rings() {
  std::vector<float> rings = {15.0f, 11.0f, 8.0f, 5.0f};
  for (int k = 0; k < 48; ++k) rings.push_back(1.8f - 0.17f * static_cast<float>(k));
  for (const float e : {-7.3f, -8.2f, -9.1f, -10.1f, -11.1f, -12.0f, -13.0f, -14.0f, -16.0f, -19.0f,
                        -22.0f, -25.0f})
    rings.push_back(e);
  return rings;
}

/// One rotation of a sensor with ring table `rings` (degrees) whose rings meet `apex_m` above
/// the origin: `columns` firings per ring (the first at half a step), every one returning from
/// a street-like scene: a ground plane 1.8 m below the sensor, and walls 6 to 40 m away.
inline std::vector<core::dataset::Point> ring_scan(const std::vector<float>& rings,
                                                   std::uint32_t columns, float apex_m = 0.0f) {
  std::vector<core::dataset::Point> points;
  for (const float elevation : rings)
    for (std::uint32_t c = 0; c < columns; ++c) {
      const double a = (c + 0.5) * 2.0 * std::numbers::pi / columns;
      const double e = elevation * std::numbers::pi / 180.0;
      const double wall = 6.0 + 34.0 * (0.5 + 0.5 * std::sin(3.0 * a + 0.3 * std::cos(7.0 * a)));
      double horizontal = wall;
      if (e < 0.0) horizontal = std::min(wall, (1.8 + apex_m) / std::tan(-e));
      points.push_back({static_cast<float>(horizontal * std::cos(a)),
                        static_cast<float>(horizontal * std::sin(a)),
                        static_cast<float>(apex_m + horizontal * std::tan(e)), 1.0f});
    }
  return points;
}

/// 16 rows 0.4 deg apart, 2048 columns: HDL-64E-like density in a small image.
inline core::nn::ProjectionConfig small_projection() {
  core::nn::ProjectionConfig c;
  c.fov_up_deg = 2.0f;
  c.fov_down_deg = -4.4f;
  c.rows = 16;
  c.cols = 2048;
  return c;
}

}  // namespace ldn::test
