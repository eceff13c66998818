#pragma once
/// @file scene.hpp
/// @brief Procedural street scenes with static geometry, moving objects and an ego trajectory.
///
/// A Scene is generated once from a SceneConfig (deterministic for its seed) and is immutable
/// afterwards: every query is const and thread-safe. The world frame is right-handed, z up; the
/// road's centre line starts at the origin heading +x, runs straight for `turn_start_m`, turns by
/// `turn_angle_rad` on a circular arc of `turn_radius_m` (positive = left) and runs straight
/// again. The ground is a plane with gradient `road_slope` along +x (every object sits on it).
/// Traffic drives on the right: the ego vehicle is in the lane just right of the centre line.
///
/// What a scene holds: the road (label road) with parking strips, raised sidewalks whose road
/// faces are the curbs, terrain beyond them, buildings, street-light poles, traffic signs
/// (retro-reflective plates), trees (trunk + crown) and hedges, parked cars, moving cars in both
/// directions and pedestrians walking along the sidewalks. Moving objects follow their lane at a
/// constant speed along the centre line's arc length.
///
/// Ray casting of the scene for a sensor is in raycast.hpp.

#include <cstdint>
#include <span>
#include <vector>

#include "ldn/sim/geometry.hpp"

namespace ldn::sim {

/// Semantic class of a surface (per-pixel label of the clean geometry).
enum class SemanticClass : std::uint8_t {
  kNone = 0,  ///< no return
  kRoad,
  kSidewalk,  ///< the sidewalk's top and its curb face
  kTerrain,
  kBuilding,
  kCar,
  kPole,
  kSign,
  kVegetation,
  kPedestrian,
};

/// Parameters of a generated scene.
struct SceneConfig {
  std::uint64_t seed = 1;
  // Ego motion.
  double ego_speed_m_s = 10.0;   ///< initial speed along the centre line, [0, 20]
  double ego_accel_m_s2 = 0.0;   ///< constant acceleration; speed is kept within [0, 20]
  double duration_s = 3.0;       ///< the scene covers the ego's path for this long
  double turn_start_m = 25.0;    ///< centre-line arc length where the turn begins
  double turn_angle_rad = 0.0;   ///< heading change of the turn, positive = left
  double turn_radius_m = 30.0;   ///< radius of the centre line in the turn, >= 15
  double sensor_height_m = 1.8;  ///< optical centre above the ground
  // Road.
  double road_slope = 0.02;  ///< gradient of the ground along +x, |slope| <= 0.15
  double lane_width_m = 3.5;
  std::uint32_t lanes_per_direction = 2;  ///< 1..3
  double parking_width_m = 2.2;           ///< parking strip between the lanes and each curb
  double sidewalk_width_m = 3.0;
  double curb_height_m = 0.15;
  // Content (densities are probabilities per slot, in [0, 1]).
  double building_density = 0.8;
  double parked_car_density = 0.5;
  double tree_density = 0.5;
  std::uint32_t moving_cars = 8;
  std::uint32_t pedestrians = 8;

  /// @throw std::invalid_argument naming the field that is out of range.
  void validate() const;
};

/// Shapes a primitive can have, in its own local frame.
enum class ShapeKind : std::uint8_t {
  kBox,        ///< |x| <= hx, |y| <= hy, |z| <= hz
  kCylinder,   ///< x^2 + y^2 <= r^2 (r = hx), 0 <= z <= hz
  kEllipsoid,  ///< (x/hx)^2 + (y/hy)^2 + (z/hz)^2 <= 1
};

/// One solid of the scene.
struct Primitive {
  ShapeKind shape = ShapeKind::kBox;
  Pose pose;                     ///< local -> world (for a dynamic object: local -> object frame)
  Vec3 half_extent;              ///< see ShapeKind
  float reflectivity = 0.3f;     ///< diffuse reflectivity in [0, 1]
  bool retroreflective = false;  ///< returns full scale regardless of incidence (sign faces)
  SemanticClass semantic = SemanticClass::kNone;
  std::uint32_t instance = 0;  ///< 0 for "stuff" (road, sidewalk, terrain)
};

/// A rigid object moving along a lane.
struct DynamicObject {
  std::uint32_t instance = 0;
  SemanticClass semantic = SemanticClass::kCar;
  double start_s_m = 0.0;        ///< centre-line arc length at t = 0
  double speed_m_s = 0.0;        ///< along the centre line; negative drives towards -s
  double lateral_m = 0.0;        ///< offset from the centre line, positive = left
  std::vector<Primitive> parts;  ///< in the object's frame (x forward, z up, origin on the ground)
  double bounding_radius_m = 0.0;  ///< of all parts around the object's origin
};

/// The road's centre line: straight, arc, straight.
class CentreLine {
 public:
  CentreLine() = default;
  CentreLine(double turn_start_m, double turn_angle_rad, double turn_radius_m) noexcept;

  /// Position (z = 0) and heading at arc length s (any s; the straight parts extend forever).
  void at(double s, double& x, double& y, double& heading) const noexcept;
  /// Nearest centre-line arc length and signed lateral offset (positive = left) of (x, y).
  void project(double x, double y, double& s, double& lateral) const noexcept;
  /// Curvature at s (1/m, positive = left).
  [[nodiscard]] double curvature(double s) const noexcept;

 private:
  double s0_ = 0.0, angle_ = 0.0, radius_ = 30.0, arc_len_ = 0.0;
};

/// A generated scene. Immutable after construction; all queries are const and thread-safe.
class Scene {
 public:
  /// Generates the scene. Deterministic for `config` (seed included); allocates.
  /// @throw std::invalid_argument from SceneConfig::validate().
  explicit Scene(const SceneConfig& config);

  [[nodiscard]] const SceneConfig& config() const noexcept { return config_; }
  [[nodiscard]] const CentreLine& centre_line() const noexcept { return line_; }
  [[nodiscard]] std::span<const Primitive> static_primitives() const noexcept { return statics_; }
  [[nodiscard]] std::span<const DynamicObject> dynamic_objects() const noexcept {
    return dynamics_;
  }

  /// Ground height of the plane at (x, y).
  [[nodiscard]] double ground_z(double x, double /*y*/) const noexcept {
    return config_.road_slope * x;
  }
  /// Ego arc length travelled at time t (seconds from the start of the scene).
  [[nodiscard]] double ego_distance(double t) const noexcept;
  /// Ego speed at time t.
  [[nodiscard]] double ego_speed(double t) const noexcept;
  /// Sensor pose (sensor frame x forward, y left, z up -> world) at time t.
  [[nodiscard]] Pose sensor_pose(double t) const noexcept;
  /// Pose of a dynamic object's frame at time t.
  [[nodiscard]] Pose object_pose(const DynamicObject& object, double t) const noexcept;
  /// The dynamic object with this instance id, or nullptr.
  [[nodiscard]] const DynamicObject* find_dynamic(std::uint32_t instance) const noexcept;
  /// Semantic class of a ground-plane hit at (x, y): road, or terrain beyond the sidewalks.
  [[nodiscard]] SemanticClass ground_class(double x, double y) const noexcept;
  /// Half width of the drivable road (lanes + parking), to the curb.
  [[nodiscard]] double road_half_width() const noexcept;

 private:
  void generate();
  /// Frame on the ground at (s, lateral), x along the road (+ heading_offset), tilted with the
  /// ground plane (vehicles, slabs).
  [[nodiscard]] Pose surface_pose(double s, double lateral, double heading_offset) const noexcept;
  /// Same origin, but upright (z = world z): buildings, poles, trees, people.
  [[nodiscard]] Pose upright_pose(double s, double lateral, double heading_offset) const noexcept;

  SceneConfig config_;
  CentreLine line_;
  std::vector<Primitive> statics_;
  std::vector<DynamicObject> dynamics_;
};

}  // namespace ldn::sim
