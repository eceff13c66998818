#include "ldn/sim/scene.hpp"

#include <algorithm>
#include <cmath>
#include <numbers>
#include <stdexcept>
#include <string>

#include "ldn/sim/random.hpp"

namespace ldn::sim {
namespace {

constexpr double kPi = std::numbers::pi;
constexpr double kMaxSpeed = 20.0;

void require(bool ok, const char* field, const std::string& what) {
  if (!ok) throw std::invalid_argument(std::string("SceneConfig: ") + field + " " + what);
}

Pose compose(const Pose& outer, const Pose& inner) noexcept {
  Pose p;
  p.rotation = Rotation{outer.rotation.apply(inner.rotation.ax),
                        outer.rotation.apply(inner.rotation.ay),
                        outer.rotation.apply(inner.rotation.az)};
  p.translation = outer.to_world(inner.translation);
  return p;
}

/// A part of an object: a shape whose local frame is offset (and optionally yawed) in the
/// object's frame; `centre` is the shape's own origin (box/ellipsoid centre, cylinder base).
Primitive part(ShapeKind shape, Vec3 centre, Vec3 half, float reflectivity, SemanticClass semantic,
               std::uint32_t instance) {
  Primitive p;
  p.shape = shape;
  p.pose.translation = centre;
  p.half_extent = half;
  p.reflectivity = reflectivity;
  p.semantic = semantic;
  p.instance = instance;
  return p;
}

std::vector<Primitive> car_parts(Rng& rng, std::uint32_t instance, double& radius) {
  const double length = rng.uniform(4.0, 4.9);
  const double width = rng.uniform(1.7, 1.9);
  const double body_h = rng.uniform(0.6, 0.8);
  const double cabin_h = rng.uniform(0.45, 0.6);
  const auto paint = static_cast<float>(rng.uniform(0.1, 0.8));
  std::vector<Primitive> parts;
  parts.push_back(part(ShapeKind::kBox, {0.0, 0.0, 0.3 + 0.5 * body_h},
                       {0.5 * length, 0.5 * width, 0.5 * body_h}, paint, SemanticClass::kCar,
                       instance));
  // Cabin: mostly glass, which returns little.
  parts.push_back(part(ShapeKind::kBox, {-0.1 * length, 0.0, 0.3 + body_h + 0.5 * cabin_h},
                       {0.28 * length, 0.45 * width, 0.5 * cabin_h}, 0.08f, SemanticClass::kCar,
                       instance));
  // Wheels under the body, visible below it.
  for (const double fx : {-0.32, 0.32}) {
    for (const double fy : {-0.42, 0.42}) {
      // Axis along the object's y: local z -> object y.
      Primitive wheel = part(ShapeKind::kCylinder, {fx * length, fy * width - 0.12, 0.32},
                             {0.32, 0.0, 0.24}, 0.05f, SemanticClass::kCar, instance);
      wheel.pose.rotation = Rotation{{1.0, 0.0, 0.0}, {0.0, 0.0, -1.0}, {0.0, 1.0, 0.0}};
      parts.push_back(wheel);
    }
  }
  radius = std::sqrt(0.25 * length * length + 0.25 * width * width +
                     std::pow(0.3 + body_h + cabin_h, 2.0));
  return parts;
}

std::vector<Primitive> pedestrian_parts(Rng& rng, std::uint32_t instance, double& radius) {
  const double height = rng.uniform(1.5, 1.9);
  const auto cloth = static_cast<float>(rng.uniform(0.1, 0.5));
  std::vector<Primitive> parts;
  // Two legs, a torso and a head: enough for a realistic silhouette and point count.
  parts.push_back(part(ShapeKind::kCylinder, {0.0, 0.1, 0.0}, {0.08, 0.0, 0.48 * height}, cloth,
                       SemanticClass::kPedestrian, instance));
  parts.push_back(part(ShapeKind::kCylinder, {0.0, -0.1, 0.0}, {0.08, 0.0, 0.48 * height}, cloth,
                       SemanticClass::kPedestrian, instance));
  parts.push_back(part(ShapeKind::kEllipsoid, {0.0, 0.0, 0.66 * height}, {0.14, 0.24, 0.2 * height},
                       cloth, SemanticClass::kPedestrian, instance));
  parts.push_back(part(ShapeKind::kEllipsoid, {0.0, 0.0, 0.93 * height}, {0.1, 0.09, 0.12}, 0.25f,
                       SemanticClass::kPedestrian, instance));
  radius = height + 0.2;
  return parts;
}

}  // namespace

void SceneConfig::validate() const {
  require(ego_speed_m_s >= 0.0 && ego_speed_m_s <= kMaxSpeed, "ego_speed_m_s",
          "must be in [0, 20]");
  require(std::abs(ego_accel_m_s2) <= 5.0, "ego_accel_m_s2", "must be in [-5, 5]");
  require(duration_s > 0.0 && duration_s <= 60.0, "duration_s", "must be in (0, 60]");
  require(turn_start_m >= 0.0 && turn_start_m <= 1000.0, "turn_start_m", "must be in [0, 1000]");
  require(std::abs(turn_angle_rad) <= kPi, "turn_angle_rad", "must be in [-pi, pi]");
  require(turn_radius_m >= 15.0 && turn_radius_m <= 10000.0, "turn_radius_m",
          "must be in [15, 10000]");
  require(sensor_height_m > 0.3 && sensor_height_m <= 5.0, "sensor_height_m",
          "must be in (0.3, 5]");
  require(std::abs(road_slope) <= 0.15, "road_slope", "must be in [-0.15, 0.15]");
  require(lane_width_m >= 2.5 && lane_width_m <= 5.0, "lane_width_m", "must be in [2.5, 5]");
  require(lanes_per_direction >= 1 && lanes_per_direction <= 3, "lanes_per_direction",
          "must be 1..3");
  require(parking_width_m >= 0.0 && parking_width_m <= 4.0, "parking_width_m", "must be in [0, 4]");
  require(sidewalk_width_m >= 1.5 && sidewalk_width_m <= 8.0, "sidewalk_width_m",
          "must be in [1.5, 8]");
  require(curb_height_m >= 0.0 && curb_height_m <= 0.4, "curb_height_m", "must be in [0, 0.4]");
  for (const auto& [v, name] : {std::pair{building_density, "building_density"},
                                std::pair{parked_car_density, "parked_car_density"},
                                std::pair{tree_density, "tree_density"}}) {
    require(v >= 0.0 && v <= 1.0, name, "must be in [0, 1]");
  }
  require(moving_cars <= 200, "moving_cars", "must be <= 200");
  require(pedestrians <= 200, "pedestrians", "must be <= 200");
  // The inner edge of the turn must stay outside the road and sidewalk.
  const double half = lanes_per_direction * lane_width_m + parking_width_m + sidewalk_width_m;
  require(turn_angle_rad == 0.0 || turn_radius_m > half + 2.0, "turn_radius_m",
          "must exceed the road + sidewalk half width + 2 m");
}

// ---- CentreLine ---------------------------------------------------------------------------

CentreLine::CentreLine(double turn_start_m, double turn_angle_rad, double turn_radius_m) noexcept
    : s0_(turn_start_m),
      angle_(turn_angle_rad),
      radius_(turn_radius_m),
      arc_len_(turn_radius_m * std::abs(turn_angle_rad)) {}

void CentreLine::at(double s, double& x, double& y, double& heading) const noexcept {
  if (arc_len_ == 0.0 || s <= s0_) {
    x = s;
    y = 0.0;
    heading = 0.0;
    return;
  }
  const double sign = angle_ >= 0.0 ? 1.0 : -1.0;
  const double u = std::min(s - s0_, arc_len_);
  const double phi = u / radius_;
  x = s0_ + radius_ * std::sin(phi);
  y = sign * radius_ * (1.0 - std::cos(phi));
  heading = sign * phi;
  if (s > s0_ + arc_len_) {
    const double rest = s - s0_ - arc_len_;
    x += rest * std::cos(heading);
    y += rest * std::sin(heading);
  }
}

void CentreLine::project(double px, double py, double& s_out, double& lateral) const noexcept {
  double best_d2 = 1e300;
  const auto consider = [&](double s) {
    double x = 0.0, y = 0.0, h = 0.0;
    at(s, x, y, h);
    const double dx = px - x, dy = py - y;
    const double d2 = dx * dx + dy * dy;
    if (d2 < best_d2) {
      best_d2 = d2;
      s_out = s;
      lateral = -std::sin(h) * dx + std::cos(h) * dy;
    }
  };
  if (arc_len_ == 0.0) {
    consider(px);
    return;
  }
  consider(std::min(px, s0_));
  const double sign = angle_ >= 0.0 ? 1.0 : -1.0;
  const double cx = s0_, cy = sign * radius_;
  const double phi = std::atan2(py - cy, px - cx);
  const double u = sign > 0.0 ? wrap_pi(phi + 0.5 * kPi) : wrap_pi(0.5 * kPi - phi);
  consider(s0_ + std::clamp(u * radius_, 0.0, arc_len_));
  double ex = 0.0, ey = 0.0, eh = 0.0;
  at(s0_ + arc_len_, ex, ey, eh);
  const double along = (px - ex) * std::cos(eh) + (py - ey) * std::sin(eh);
  consider(s0_ + arc_len_ + std::max(0.0, along));
}

double CentreLine::curvature(double s) const noexcept {
  if (arc_len_ == 0.0 || s <= s0_ || s > s0_ + arc_len_) return 0.0;
  return (angle_ >= 0.0 ? 1.0 : -1.0) / radius_;
}

// ---- Scene --------------------------------------------------------------------------------

Scene::Scene(const SceneConfig& config) : config_(config) {
  config_.validate();
  line_ = CentreLine(config_.turn_start_m, config_.turn_angle_rad, config_.turn_radius_m);
  generate();
}

double Scene::road_half_width() const noexcept {
  return config_.lanes_per_direction * config_.lane_width_m + config_.parking_width_m;
}

double Scene::ego_distance(double t) const noexcept {
  const double v0 = config_.ego_speed_m_s;
  const double a = config_.ego_accel_m_s2;
  t = std::max(0.0, t);
  if (a == 0.0) return v0 * t;
  // Constant acceleration until the speed reaches 0 or the 20 m/s cap, then constant speed.
  const double v_end = a > 0.0 ? kMaxSpeed : 0.0;
  const double t1 = (v_end - v0) / a;
  if (t <= t1) return v0 * t + 0.5 * a * t * t;
  return v0 * t1 + 0.5 * a * t1 * t1 + v_end * (t - t1);
}

double Scene::ego_speed(double t) const noexcept {
  return std::clamp(config_.ego_speed_m_s + config_.ego_accel_m_s2 * std::max(0.0, t), 0.0,
                    kMaxSpeed);
}

Pose Scene::surface_pose(double s, double lateral, double heading_offset) const noexcept {
  double x = 0.0, y = 0.0, h = 0.0;
  line_.at(s, x, y, h);
  const double px = x - std::sin(h) * lateral;
  const double py = y + std::cos(h) * lateral;
  const double yaw = h + heading_offset;
  const double g = config_.road_slope;
  const Vec3 forward{std::cos(yaw), std::sin(yaw), g * std::cos(yaw)};
  const Vec3 left{-std::sin(yaw), std::cos(yaw), -g * std::sin(yaw)};
  Pose p;
  p.rotation = Rotation::from_forward_left(forward, left);
  p.translation = Vec3{px, py, ground_z(px, py)};
  return p;
}

Pose Scene::upright_pose(double s, double lateral, double heading_offset) const noexcept {
  Pose p = surface_pose(s, lateral, heading_offset);
  p.rotation = Rotation::from_yaw(std::atan2(p.rotation.ax.y, p.rotation.ax.x));
  return p;
}

Pose Scene::sensor_pose(double t) const noexcept {
  Pose p = surface_pose(ego_distance(t), -0.5 * config_.lane_width_m, 0.0);
  p.translation = p.translation + config_.sensor_height_m * p.rotation.az;
  return p;
}

Pose Scene::object_pose(const DynamicObject& object, double t) const noexcept {
  const double s = object.start_s_m + object.speed_m_s * t;
  const double heading = object.speed_m_s < 0.0 ? kPi : 0.0;
  // Vehicles pitch with the road; people stand upright.
  return object.semantic == SemanticClass::kCar ? surface_pose(s, object.lateral_m, heading)
                                                : upright_pose(s, object.lateral_m, heading);
}

const DynamicObject* Scene::find_dynamic(std::uint32_t instance) const noexcept {
  for (const DynamicObject& d : dynamics_) {
    if (d.instance == instance) return &d;
  }
  return nullptr;
}

SemanticClass Scene::ground_class(double x, double y) const noexcept {
  double s = 0.0, lateral = 0.0;
  line_.project(x, y, s, lateral);
  return std::abs(lateral) <= road_half_width() ? SemanticClass::kRoad : SemanticClass::kTerrain;
}

void Scene::generate() {
  Rng rng(mix_seed(config_.seed ^ 0x7363656E65ull));
  const double W = road_half_width();
  const double sw = config_.sidewalk_width_m;
  const double s_min = -90.0;
  const double s_max = ego_distance(config_.duration_s) + 130.0;
  std::uint32_t next_instance = 1;

  const auto add_static = [&](const Pose& frame, std::vector<Primitive> parts) {
    for (Primitive& p : parts) {
      p.pose = compose(frame, p.pose);
      statics_.push_back(p);
    }
  };
  const auto offset_point = [&](double s, double lateral) {
    double x = 0.0, y = 0.0, h = 0.0;
    line_.at(s, x, y, h);
    return Vec3{x - std::sin(h) * lateral, y + std::cos(h) * lateral, 0.0};
  };
  // A box spanning the offset curve between s0 and s1 (straight chord), bottom on the ground.
  const auto chord_box = [&](double s0, double s1, double lateral, double width, double height,
                             float reflectivity, SemanticClass semantic, std::uint32_t instance) {
    Vec3 a = offset_point(s0, lateral), b = offset_point(s1, lateral);
    const double dx = b.x - a.x, dy = b.y - a.y;
    const double len = std::hypot(dx, dy);
    const Vec3 mid{0.5 * (a.x + b.x), 0.5 * (a.y + b.y), 0.0};
    const double g = config_.road_slope;
    Primitive p;
    p.shape = ShapeKind::kBox;
    p.pose.rotation = Rotation::from_forward_left({dx, dy, g * dx}, {-dy, dx, -g * dy});
    p.pose.translation =
        Vec3{mid.x, mid.y, ground_z(mid.x, mid.y)} + (0.5 * height) * p.pose.rotation.az;
    // Lengthen a little so that consecutive chords leave no gap on the outside of a curve.
    const double kappa = std::abs(line_.curvature(0.5 * (s0 + s1)));
    p.half_extent =
        Vec3{0.5 * len + 0.03 + 0.25 * width * kappa * (s1 - s0), 0.5 * width, 0.5 * height};
    p.reflectivity = reflectivity;
    p.semantic = semantic;
    p.instance = instance;
    statics_.push_back(p);
  };
  const auto clear_of_road = [&](const Pose& frame, double hx, double hy, double side) {
    for (const double cx : {-hx, hx}) {
      for (const double cy : {-hy, hy}) {
        const Vec3 w = frame.to_world({cx, cy, 0.0});
        double s = 0.0, lateral = 0.0;
        line_.project(w.x, w.y, s, lateral);
        if (lateral * side < W + sw - 0.01) return false;
      }
    }
    return true;
  };

  // Sidewalks (their road face is the curb), one slab every 4 m per side.
  for (double s = s_min; s < s_max; s += 4.0) {
    for (const double side : {-1.0, 1.0}) {
      chord_box(s, s + 4.0, side * (W + 0.5 * sw), sw, config_.curb_height_m, 0.3f,
                SemanticClass::kSidewalk, 0);
    }
  }

  for (const double side : {-1.0, 1.0}) {
    // Buildings (and a hedge in front of some), set back from the sidewalk.
    for (double s = s_min; s < s_max;) {
      const double length = rng.uniform(8.0, 30.0);
      const double gap = rng.uniform(1.0, 8.0);
      const double depth = rng.uniform(8.0, 18.0);
      const double height = rng.uniform(4.0, 22.0);
      const double setback = rng.uniform(0.5, 5.0);
      const auto refl = static_cast<float>(rng.uniform(0.2, 0.6));
      const bool place = rng.uniform() < config_.building_density;
      const bool hedge = rng.uniform() < 0.3;
      if (place) {
        const double lateral = side * (W + sw + setback + 0.5 * depth);
        const Pose frame = upright_pose(s + 0.5 * length, lateral, 0.0);
        if (clear_of_road(frame, 0.5 * length, 0.5 * depth, side)) {
          // Upright walls on a sloped ground: the foundation reaches below the plane.
          constexpr double kFoundation = 2.0;
          add_static(frame, {part(ShapeKind::kBox, {0.0, 0.0, 0.5 * (height - kFoundation)},
                                  {0.5 * length, 0.5 * depth, 0.5 * (height + kFoundation)}, refl,
                                  SemanticClass::kBuilding, next_instance++)});
          if (hedge && setback > 2.0) {
            chord_box(s, s + length, side * (W + sw + 0.6), 0.8, 1.0, 0.45f,
                      SemanticClass::kVegetation, next_instance++);
          }
        }
      }
      s += length + gap;
    }
    // Street lights near the curb.
    for (double s = s_min + rng.uniform(0.0, 25.0); s < s_max; s += rng.uniform(22.0, 28.0)) {
      const std::uint32_t id = next_instance++;
      const Pose frame = upright_pose(s, side * (W + 0.5), 0.0);
      const double h = rng.uniform(6.0, 8.0);
      add_static(frame, {part(ShapeKind::kCylinder, {0.0, 0.0, config_.curb_height_m},
                              {0.1, 0.0, h}, 0.35f, SemanticClass::kPole, id),
                         part(ShapeKind::kBox, {0.0, -side * 0.8, config_.curb_height_m + h},
                              {0.12, 0.8, 0.08}, 0.35f, SemanticClass::kPole, id)});
    }
    // Traffic signs: a thin pole with a retro-reflective plate facing the traffic.
    for (double s = s_min + rng.uniform(0.0, 40.0); s < s_max; s += rng.uniform(30.0, 60.0)) {
      const std::uint32_t id = next_instance++;
      const Pose frame = upright_pose(s, side * (W + 0.3), 0.0);
      const double h = rng.uniform(1.8, 2.4);
      Primitive plate = part(ShapeKind::kBox, {0.0, 0.0, config_.curb_height_m + h + 0.35},
                             {0.03, 0.35, 0.35}, 0.8f, SemanticClass::kSign, id);
      plate.retroreflective = true;
      add_static(frame, {part(ShapeKind::kCylinder, {0.0, 0.0, config_.curb_height_m},
                              {0.04, 0.0, h}, 0.3f, SemanticClass::kPole, id),
                         plate});
    }
    // Trees in the outer part of the sidewalk: a trunk and a porous crown.
    for (double s = s_min + rng.uniform(0.0, 12.0); s < s_max; s += rng.uniform(9.0, 15.0)) {
      const double trunk_r = rng.uniform(0.12, 0.3);
      const double trunk_h = rng.uniform(1.8, 3.5);
      const double crown_r = rng.uniform(1.2, 3.0);
      const double crown_h = rng.uniform(1.5, 3.5);
      if (rng.uniform() >= config_.tree_density) continue;
      const std::uint32_t id = next_instance++;
      const Pose frame = upright_pose(s, side * (W + sw - 0.8), 0.0);
      add_static(frame, {part(ShapeKind::kCylinder, {0.0, 0.0, config_.curb_height_m},
                              {trunk_r, 0.0, trunk_h}, 0.3f, SemanticClass::kVegetation, id),
                         part(ShapeKind::kEllipsoid,
                              {0.0, 0.0, config_.curb_height_m + trunk_h + 0.7 * crown_h},
                              {crown_r, crown_r, crown_h}, 0.5f, SemanticClass::kVegetation, id)});
    }
    // Parked cars in the parking strip, facing the traffic direction of their side.
    if (config_.parking_width_m >= 1.8) {
      for (double s = s_min + rng.uniform(0.0, 6.0); s < s_max; s += rng.uniform(5.8, 9.0)) {
        const bool place = rng.uniform() < config_.parked_car_density;
        const std::uint32_t id = next_instance++;
        double radius = 0.0;
        // Drawn even when the slot stays empty, so that the density does not reshuffle the
        // rest of the scene.
        std::vector<Primitive> parts = car_parts(rng, id, radius);
        if (!place) continue;
        add_static(surface_pose(s, side * (W - 0.5 * config_.parking_width_m),
                                side > 0.0 ? kPi : 0.0),
                   std::move(parts));
      }
    }
  }

  // Moving cars: one speed per lane, spaced so that they never overlap.
  const std::uint32_t lanes = config_.lanes_per_direction;
  std::vector<double> lane_speed(2 * lanes);
  for (double& v : lane_speed) v = rng.uniform(4.0, 16.0);
  std::vector<std::vector<double>> lane_cars(2 * lanes);
  for (std::uint32_t i = 0; i < config_.moving_cars; ++i) {
    for (int attempt = 0; attempt < 50; ++attempt) {
      // Lanes 0..lanes-1 drive with the ego (lane 0 is the ego's own and stays free),
      // lanes..2*lanes-1 drive the other way.
      const std::uint32_t lane = rng.below(2 * lanes);
      const double s = rng.uniform(s_min + 20.0, s_max - 20.0);
      if (lane == 0) continue;
      bool free = true;
      for (const double other : lane_cars[lane]) free = free && std::abs(other - s) > 10.0;
      if (!free) continue;
      lane_cars[lane].push_back(s);
      DynamicObject obj;
      obj.instance = next_instance++;
      obj.semantic = SemanticClass::kCar;
      obj.start_s_m = s;
      const bool with_ego = lane < lanes;
      const std::uint32_t k = with_ego ? lane : lane - lanes;
      obj.lateral_m = (with_ego ? -1.0 : 1.0) * (k + 0.5) * config_.lane_width_m;
      obj.speed_m_s = (with_ego ? 1.0 : -1.0) * lane_speed[lane];
      obj.parts = car_parts(rng, obj.instance, obj.bounding_radius_m);
      dynamics_.push_back(std::move(obj));
      break;
    }
  }
  // Pedestrians walking along the sidewalks.
  for (std::uint32_t i = 0; i < config_.pedestrians; ++i) {
    DynamicObject obj;
    obj.instance = next_instance++;
    obj.semantic = SemanticClass::kPedestrian;
    const double side = rng.uniform() < 0.5 ? -1.0 : 1.0;
    obj.start_s_m = rng.uniform(s_min + 10.0, s_max - 10.0);
    obj.lateral_m = side * (W + rng.uniform(0.8, sw - 0.8));
    obj.speed_m_s = (rng.uniform() < 0.5 ? -1.0 : 1.0) * rng.uniform(0.8, 1.8);
    obj.parts = pedestrian_parts(rng, obj.instance, obj.bounding_radius_m);
    // They walk on the sidewalk, not on the road surface.
    for (Primitive& p : obj.parts) p.pose.translation.z += config_.curb_height_m;
    obj.bounding_radius_m += config_.curb_height_m;
    dynamics_.push_back(std::move(obj));
  }
}

}  // namespace ldn::sim
