#pragma once
/// @file geometry.hpp
/// @brief Minimal 3D vector and rigid-pose types for the scene generator (header-only values).

#include <cmath>
#include <numbers>

namespace ldn::sim {

/// `angle_rad` wrapped into [-pi, pi).
[[nodiscard]] inline double wrap_pi(double angle_rad) noexcept {
  constexpr double kPi = std::numbers::pi;
  angle_rad = std::fmod(angle_rad + kPi, 2.0 * kPi);
  if (angle_rad < 0.0) angle_rad += 2.0 * kPi;
  return angle_rad - kPi;
}

struct Vec3 {
  double x = 0.0, y = 0.0, z = 0.0;

  friend Vec3 operator+(const Vec3& a, const Vec3& b) noexcept {
    return {a.x + b.x, a.y + b.y, a.z + b.z};
  }
  friend Vec3 operator-(const Vec3& a, const Vec3& b) noexcept {
    return {a.x - b.x, a.y - b.y, a.z - b.z};
  }
  friend Vec3 operator*(double s, const Vec3& a) noexcept { return {s * a.x, s * a.y, s * a.z}; }
  [[nodiscard]] double dot(const Vec3& b) const noexcept { return x * b.x + y * b.y + z * b.z; }
  [[nodiscard]] Vec3 cross(const Vec3& b) const noexcept {
    return {y * b.z - z * b.y, z * b.x - x * b.z, x * b.y - y * b.x};
  }
  [[nodiscard]] double norm() const noexcept { return std::sqrt(dot(*this)); }
  [[nodiscard]] Vec3 normalized() const noexcept {
    const double n = norm();
    return n > 0.0 ? Vec3{x / n, y / n, z / n} : Vec3{};
  }
};

/// Rotation as three orthonormal column vectors (the local x, y, z axes in world coordinates).
struct Rotation {
  Vec3 ax{1.0, 0.0, 0.0}, ay{0.0, 1.0, 0.0}, az{0.0, 0.0, 1.0};

  [[nodiscard]] Vec3 apply(const Vec3& v) const noexcept { return v.x * ax + v.y * ay + v.z * az; }
  [[nodiscard]] Vec3 apply_inverse(const Vec3& v) const noexcept {
    return {ax.dot(v), ay.dot(v), az.dot(v)};
  }
  /// Yaw about world z.
  [[nodiscard]] static Rotation from_yaw(double yaw) noexcept {
    const double c = std::cos(yaw), s = std::sin(yaw);
    return {{c, s, 0.0}, {-s, c, 0.0}, {0.0, 0.0, 1.0}};
  }
  /// Frame whose x axis is `forward` and whose y axis is as close as possible to `left`.
  [[nodiscard]] static Rotation from_forward_left(const Vec3& forward, const Vec3& left) noexcept {
    const Vec3 f = forward.normalized();
    const Vec3 u = f.cross(left).normalized();
    return {f, u.cross(f), u};
  }
};

/// Rigid transform local -> world: world = rotation * local + translation.
struct Pose {
  Rotation rotation;
  Vec3 translation;

  [[nodiscard]] Vec3 to_world(const Vec3& local) const noexcept {
    return rotation.apply(local) + translation;
  }
  [[nodiscard]] Vec3 to_local(const Vec3& world) const noexcept {
    return rotation.apply_inverse(world - translation);
  }
  /// Heading of the local x axis projected on the ground plane.
  [[nodiscard]] double yaw() const noexcept { return std::atan2(rotation.ax.y, rotation.ax.x); }
};

}  // namespace ldn::sim
