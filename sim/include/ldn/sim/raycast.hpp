#pragma once
/// @file raycast.hpp
/// @brief Ray casting a Scene for a SensorModel: consecutive frames of a rotating sensor.
///
/// Frame k is rotation k, starting at t = k / rate_hz. Column c is fired at
/// start + SensorModel::column_time_offset_ns(c); the sensor pose and every moving object are
/// evaluated at that time, and points are expressed in the sensor frame of their own firing
/// time, as a real rotating sensor reports them without motion compensation: ego motion and
/// object motion skew the scan exactly as they do on a vehicle.
///
/// Measurement model of a clean return: range = true distance + N(0, range_noise_sigma),
/// rounded to the range quantum; intensity = 255 * reflectivity * |cos(incidence)| (range-
/// normalised, like the sensors' calibrated intensity) with a fixed surface texture, full
/// scale for retro-reflective faces, rounded to the intensity resolution; a return is kept
/// only inside [min_range, max_range] and above the sensor's noise floor. Vegetation crowns are
/// porous: a beam penetrates an exponentially distributed depth (0.3 m mean) before it hits a
/// leaf, and may pass through.

#include <cstdint>
#include <span>
#include <vector>

#include "ldn/core/range_image.hpp"
#include "ldn/sim/geometry.hpp"
#include "ldn/sim/scene.hpp"
#include "ldn/sim/sensor_model.hpp"
#include "ldn/sim/snowfall.hpp"

namespace ldn::sim {

/// The nearest surface along a ray.
struct RayHit {
  double distance_m = 0.0;  ///< 0 when nothing was hit
  Vec3 normal;              ///< unit, world frame, facing the ray
  float reflectivity = 0.0f;
  bool retroreflective = false;
  SemanticClass semantic = SemanticClass::kNone;
  std::uint32_t instance = 0;
};

/// Renders frames of one scene for one sensor. Holds a reference to the scene, which must
/// outlive it. Not thread-safe (it keeps per-ray scratch state); use one per thread.
class Raycaster {
 public:
  /// Builds the static acceleration grid (allocates). @throw std::invalid_argument for an
  /// invalid sensor model.
  Raycaster(const Scene& scene, SensorModel sensor);

  /// Renders rotation `frame_index` into `image` (allocated to rows x cols x 1 when its geometry
  /// differs, then cleared). `semantic` / `instance`, when not empty, must have rows * cols
  /// entries and receive the per-pixel labels (kNone / 0 where there is no return).
  /// Deterministic for (scene, sensor, frame_index). Returns false on a label size mismatch.
  bool render(std::uint64_t frame_index, core::RangeImage& image, std::span<SemanticClass> semantic,
              std::span<std::uint32_t> instance);

  /// Nearest hit of a world-frame ray at time `t` (moving objects at their pose at t).
  /// `leaf_draw` in [0, 1) decides the penetration into porous vegetation.
  [[nodiscard]] RayHit cast(const Vec3& origin, const Vec3& direction, double t,
                            double max_distance, double leaf_draw);

  /// Start time of a frame, seconds.
  [[nodiscard]] double frame_start_s(std::uint64_t frame_index) const noexcept {
    return static_cast<double>(frame_index) / sensor_.rate_hz;
  }
  [[nodiscard]] const SensorModel& sensor() const noexcept { return sensor_; }
  [[nodiscard]] const Scene& scene() const noexcept { return scene_; }

 private:
  void update_dynamic(double t);
  RayHit cast_prepared(const Vec3& origin, const Vec3& direction, double max_distance,
                       double leaf_draw);

  const Scene& scene_;
  SensorModel sensor_;
  // Static grid over the xy bounds of the static primitives (CSR: cell -> primitive ids).
  double grid_x0_ = 0.0, grid_y0_ = 0.0, cell_ = 4.0;
  std::int32_t grid_nx_ = 0, grid_ny_ = 0;
  std::vector<std::uint32_t> cell_begin_;
  std::vector<std::uint32_t> cell_items_;
  std::vector<std::uint32_t> stamp_;  ///< per primitive: last ray that tested it
  std::uint32_t ray_id_ = 0;
  std::vector<Pose> dynamic_pose_;  ///< pose of each dynamic object at the current time
  std::vector<double> cos_elevation_, sin_elevation_;  ///< per row
};

/// The valid pixels of a range image as points (all layers), ring = row.
[[nodiscard]] std::vector<SimPoint> to_points(const core::RangeImage& image);

}  // namespace ldn::sim
