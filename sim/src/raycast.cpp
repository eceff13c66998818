#include "ldn/sim/raycast.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <stdexcept>

#include "ldn/sim/random.hpp"

namespace ldn::sim {
namespace {

constexpr double kEps = 1e-9;
constexpr double kInf = std::numeric_limits<double>::infinity();

struct LocalHit {
  double t = kInf;  ///< entry
  double t_exit = kInf;
  Vec3 normal;  ///< local frame, not normalised
};

// Ray (o, d) in the shape's local frame; only hits with t > kMinT count (a ray starting inside
// a solid does not see it: the sensor never sits inside one).
constexpr double kMinT = 1e-6;

bool hit_box(const Vec3& o, const Vec3& d, const Vec3& h, LocalHit& out) noexcept {
  double t_near = -kInf, t_far = kInf;
  int axis = -1;
  double sign = 0.0;
  const double oa[3] = {o.x, o.y, o.z};
  const double da[3] = {d.x, d.y, d.z};
  const double ha[3] = {h.x, h.y, h.z};
  for (int i = 0; i < 3; ++i) {
    if (std::abs(da[i]) < kEps) {
      if (std::abs(oa[i]) > ha[i]) return false;
      continue;
    }
    double t1 = (-ha[i] - oa[i]) / da[i];
    double t2 = (ha[i] - oa[i]) / da[i];
    double s = -1.0;
    if (t1 > t2) {
      std::swap(t1, t2);
      s = 1.0;
    }
    if (t1 > t_near) {
      t_near = t1;
      axis = i;
      sign = s;
    }
    t_far = std::min(t_far, t2);
    if (t_near > t_far) return false;
  }
  if (axis < 0 || t_near <= kMinT) return false;
  out.t = t_near;
  out.t_exit = t_far;
  out.normal = Vec3{axis == 0 ? sign : 0.0, axis == 1 ? sign : 0.0, axis == 2 ? sign : 0.0};
  return true;
}

bool hit_cylinder(const Vec3& o, const Vec3& d, double r, double height, LocalHit& out) noexcept {
  double best = kInf;
  Vec3 normal;
  const double a = d.x * d.x + d.y * d.y;
  if (a > kEps) {
    const double b = 2.0 * (o.x * d.x + o.y * d.y);
    const double c = o.x * o.x + o.y * o.y - r * r;
    const double disc = b * b - 4.0 * a * c;
    if (disc >= 0.0) {
      const double t = (-b - std::sqrt(disc)) / (2.0 * a);
      const double z = o.z + t * d.z;
      if (t > kMinT && z >= 0.0 && z <= height) {
        best = t;
        normal = Vec3{o.x + t * d.x, o.y + t * d.y, 0.0};
      }
    }
  }
  if (std::abs(d.z) > kEps) {
    for (const double zc : {0.0, height}) {
      const double t = (zc - o.z) / d.z;
      if (t > kMinT && t < best) {
        const double x = o.x + t * d.x, y = o.y + t * d.y;
        if (x * x + y * y <= r * r) {
          best = t;
          normal = Vec3{0.0, 0.0, zc > 0.0 ? 1.0 : -1.0};
        }
      }
    }
  }
  if (best == kInf) return false;
  out.t = best;
  out.t_exit = best;
  out.normal = normal;
  return true;
}

bool hit_ellipsoid(const Vec3& o, const Vec3& d, const Vec3& h, LocalHit& out) noexcept {
  const Vec3 os{o.x / h.x, o.y / h.y, o.z / h.z};
  const Vec3 ds{d.x / h.x, d.y / h.y, d.z / h.z};
  const double a = ds.dot(ds);
  const double b = 2.0 * os.dot(ds);
  const double c = os.dot(os) - 1.0;
  const double disc = b * b - 4.0 * a * c;
  if (disc < 0.0 || a < kEps) return false;
  const double sq = std::sqrt(disc);
  const double t0 = (-b - sq) / (2.0 * a);
  const double t1 = (-b + sq) / (2.0 * a);
  if (t1 <= kMinT) return false;
  out.t = std::max(t0, kMinT);
  out.t_exit = t1;
  const Vec3 p = o + out.t * d;
  out.normal = Vec3{p.x / (h.x * h.x), p.y / (h.y * h.y), p.z / (h.z * h.z)};
  return true;
}

bool hit_primitive(const Primitive& p, const Vec3& o_world, const Vec3& d_world, LocalHit& out) {
  const Vec3 o = p.pose.to_local(o_world);
  const Vec3 d = p.pose.rotation.apply_inverse(d_world);
  switch (p.shape) {
    case ShapeKind::kBox: return hit_box(o, d, p.half_extent, out);
    case ShapeKind::kCylinder: return hit_cylinder(o, d, p.half_extent.x, p.half_extent.z, out);
    case ShapeKind::kEllipsoid: return hit_ellipsoid(o, d, p.half_extent, out);
  }
  return false;
}

// World-frame xy bounds of a primitive (conservative: its local bounding box's corners).
void xy_bounds(const Primitive& p, double& x0, double& y0, double& x1, double& y1) {
  const Vec3& h = p.half_extent;
  double zlo = -h.z, zhi = h.z, rx = h.x, ry = h.y;
  if (p.shape == ShapeKind::kCylinder) {
    zlo = 0.0;
    ry = h.x;
  }
  x0 = y0 = kInf;
  x1 = y1 = -kInf;
  for (const double cx : {-rx, rx}) {
    for (const double cy : {-ry, ry}) {
      for (const double cz : {zlo, zhi}) {
        const Vec3 w = p.pose.to_world({cx, cy, cz});
        x0 = std::min(x0, w.x);
        y0 = std::min(y0, w.y);
        x1 = std::max(x1, w.x);
        y1 = std::max(y1, w.y);
      }
    }
  }
}

// A fixed texture over the world, so that a surface looks the same from frame to frame.
double texture(const Vec3& p) noexcept {
  const auto q = [](double v) { return static_cast<std::uint64_t>(std::llround(v * 5.0)); };
  const std::uint64_t h = mix_seed(q(p.x) ^ mix_seed(q(p.y) ^ mix_seed(q(p.z))));
  return static_cast<double>(h >> 11) * 0x1.0p-53 * 2.0 - 1.0;
}

}  // namespace

Raycaster::Raycaster(const Scene& scene, SensorModel sensor)
    : scene_(scene), sensor_(std::move(sensor)) {
  sensor_.validate();
  const auto statics = scene_.static_primitives();
  double gx0 = kInf, gy0 = kInf, gx1 = -kInf, gy1 = -kInf;
  std::vector<double> bounds(4 * statics.size());
  for (std::size_t i = 0; i < statics.size(); ++i) {
    xy_bounds(statics[i], bounds[4 * i], bounds[4 * i + 1], bounds[4 * i + 2], bounds[4 * i + 3]);
    gx0 = std::min(gx0, bounds[4 * i]);
    gy0 = std::min(gy0, bounds[4 * i + 1]);
    gx1 = std::max(gx1, bounds[4 * i + 2]);
    gy1 = std::max(gy1, bounds[4 * i + 3]);
  }
  if (statics.empty()) gx0 = gy0 = gx1 = gy1 = 0.0;
  grid_x0_ = gx0 - 1.0;
  grid_y0_ = gy0 - 1.0;
  grid_nx_ = static_cast<std::int32_t>(std::ceil((gx1 - gx0 + 2.0) / cell_));
  grid_ny_ = static_cast<std::int32_t>(std::ceil((gy1 - gy0 + 2.0) / cell_));
  const auto cells = static_cast<std::size_t>(grid_nx_) * static_cast<std::size_t>(grid_ny_);
  std::vector<std::uint32_t> count(cells + 1, 0);
  const auto cell_range = [&](std::size_t i, std::int32_t& ix0, std::int32_t& iy0,
                              std::int32_t& ix1, std::int32_t& iy1) {
    ix0 =
        std::clamp(static_cast<std::int32_t>((bounds[4 * i] - grid_x0_) / cell_), 0, grid_nx_ - 1);
    iy0 = std::clamp(static_cast<std::int32_t>((bounds[4 * i + 1] - grid_y0_) / cell_), 0,
                     grid_ny_ - 1);
    ix1 = std::clamp(static_cast<std::int32_t>((bounds[4 * i + 2] - grid_x0_) / cell_), 0,
                     grid_nx_ - 1);
    iy1 = std::clamp(static_cast<std::int32_t>((bounds[4 * i + 3] - grid_y0_) / cell_), 0,
                     grid_ny_ - 1);
  };
  for (std::size_t i = 0; i < statics.size(); ++i) {
    std::int32_t ix0, iy0, ix1, iy1;
    cell_range(i, ix0, iy0, ix1, iy1);
    for (std::int32_t iy = iy0; iy <= iy1; ++iy) {
      for (std::int32_t ix = ix0; ix <= ix1; ++ix)
        ++count[static_cast<std::size_t>(iy) * grid_nx_ + ix];
    }
  }
  cell_begin_.assign(cells + 1, 0);
  for (std::size_t c = 0; c < cells; ++c) cell_begin_[c + 1] = cell_begin_[c] + count[c];
  cell_items_.resize(cell_begin_[cells]);
  std::vector<std::uint32_t> fill(cell_begin_.begin(), cell_begin_.end() - 1);
  for (std::size_t i = 0; i < statics.size(); ++i) {
    std::int32_t ix0, iy0, ix1, iy1;
    cell_range(i, ix0, iy0, ix1, iy1);
    for (std::int32_t iy = iy0; iy <= iy1; ++iy) {
      for (std::int32_t ix = ix0; ix <= ix1; ++ix) {
        cell_items_[fill[static_cast<std::size_t>(iy) * grid_nx_ + ix]++] =
            static_cast<std::uint32_t>(i);
      }
    }
  }
  stamp_.assign(statics.size(), 0);
  dynamic_pose_.resize(scene_.dynamic_objects().size());
  for (const float e : sensor_.elevation_rad) {
    cos_elevation_.push_back(std::cos(e));
    sin_elevation_.push_back(std::sin(e));
  }
}

void Raycaster::update_dynamic(double t) {
  const auto dyn = scene_.dynamic_objects();
  for (std::size_t i = 0; i < dyn.size(); ++i) dynamic_pose_[i] = scene_.object_pose(dyn[i], t);
}

RayHit Raycaster::cast(const Vec3& origin, const Vec3& direction, double t, double max_distance,
                       double leaf_draw) {
  update_dynamic(t);
  return cast_prepared(origin, direction.normalized(), max_distance, leaf_draw);
}

RayHit Raycaster::cast_prepared(const Vec3& o, const Vec3& d, double max_distance,
                                double leaf_draw) {
  RayHit best;
  double best_t = max_distance;
  bool found = false;
  const Primitive* best_prim = nullptr;
  Vec3 best_normal;
  // Penetration into a porous crown before a leaf stops the beam.
  const double leaf_depth = -0.3 * std::log1p(-std::min(leaf_draw, 0.999999));
  const auto consider = [&](const Primitive& p, const Vec3& o_frame, const Vec3& d_frame,
                            const Rotation* frame) {
    LocalHit h;
    if (!hit_primitive(p, o_frame, d_frame, h)) return;
    double t = h.t;
    if (p.semantic == SemanticClass::kVegetation && p.shape == ShapeKind::kEllipsoid) {
      t = h.t + leaf_depth;
      if (t > h.t_exit) return;
    }
    if (t >= best_t) return;
    best_t = t;
    found = true;
    best_prim = &p;
    Vec3 n = p.pose.rotation.apply(h.normal);
    if (frame != nullptr) n = frame->apply(n);
    best_normal = n;
  };

  // Ground plane z = slope * x.
  const double g = scene_.config().road_slope;
  const double denom = d.z - g * d.x;
  bool ground = false;
  if (denom < -kEps) {
    const double t = (g * o.x - o.z) / denom;
    if (t > kMinT && t < best_t) {
      best_t = t;
      ground = true;
    }
  }

  // Static grid, 2D DDA over the ray's xy projection.
  const auto statics = scene_.static_primitives();
  if (++ray_id_ == 0) {
    std::fill(stamp_.begin(), stamp_.end(), 0);
    ray_id_ = 1;
  }
  if (!statics.empty()) {
    const double gx1 = grid_x0_ + grid_nx_ * cell_, gy1 = grid_y0_ + grid_ny_ * cell_;
    double t0 = 0.0, t1 = best_t;
    const double oa[2] = {o.x, o.y}, da[2] = {d.x, d.y};
    const double lo[2] = {grid_x0_, grid_y0_}, hi[2] = {gx1, gy1};
    bool inside = true;
    for (int i = 0; i < 2 && inside; ++i) {
      if (std::abs(da[i]) < kEps) {
        inside = oa[i] >= lo[i] && oa[i] <= hi[i];
        continue;
      }
      double a = (lo[i] - oa[i]) / da[i], b = (hi[i] - oa[i]) / da[i];
      if (a > b) std::swap(a, b);
      t0 = std::max(t0, a);
      t1 = std::min(t1, b);
      inside = t0 <= t1;
    }
    if (inside) {
      const double px = o.x + t0 * d.x, py = o.y + t0 * d.y;
      auto ix = std::clamp(static_cast<std::int32_t>((px - grid_x0_) / cell_), 0, grid_nx_ - 1);
      auto iy = std::clamp(static_cast<std::int32_t>((py - grid_y0_) / cell_), 0, grid_ny_ - 1);
      const int step_x = d.x > 0.0 ? 1 : -1;
      const int step_y = d.y > 0.0 ? 1 : -1;
      const double dtx = std::abs(d.x) > kEps ? cell_ / std::abs(d.x) : kInf;
      const double dty = std::abs(d.y) > kEps ? cell_ / std::abs(d.y) : kInf;
      double next_x = kInf, next_y = kInf;
      if (std::abs(d.x) > kEps) {
        const double bx = grid_x0_ + (ix + (step_x > 0 ? 1 : 0)) * cell_;
        next_x = (bx - o.x) / d.x;
      }
      if (std::abs(d.y) > kEps) {
        const double by = grid_y0_ + (iy + (step_y > 0 ? 1 : 0)) * cell_;
        next_y = (by - o.y) / d.y;
      }
      // Bounded: the walk visits at most nx + ny cells.
      for (std::int32_t guard = 0; guard < grid_nx_ + grid_ny_ + 2; ++guard) {
        const std::size_t cell = static_cast<std::size_t>(iy) * grid_nx_ + ix;
        for (std::uint32_t k = cell_begin_[cell]; k < cell_begin_[cell + 1]; ++k) {
          const std::uint32_t id = cell_items_[k];
          if (stamp_[id] == ray_id_) continue;
          stamp_[id] = ray_id_;
          consider(statics[id], o, d, nullptr);
        }
        const double cell_exit = std::min(next_x, next_y);
        if (cell_exit >= std::min(best_t, t1)) break;
        if (next_x < next_y) {
          ix += step_x;
          next_x += dtx;
          if (ix < 0 || ix >= grid_nx_) break;
        } else {
          iy += step_y;
          next_y += dty;
          if (iy < 0 || iy >= grid_ny_) break;
        }
      }
    }
  }

  // Moving objects: bounding sphere first, then their parts in the object frame.
  const auto dyn = scene_.dynamic_objects();
  for (std::size_t i = 0; i < dyn.size(); ++i) {
    const Pose& pose = dynamic_pose_[i];
    const Vec3 oc = pose.translation - o;
    const double along = oc.dot(d);
    const double r = dyn[i].bounding_radius_m;
    if (along + r < 0.0 || along - r > best_t) continue;
    if (oc.dot(oc) - along * along > r * r) continue;
    const Vec3 o_local = pose.to_local(o);
    const Vec3 d_local = pose.rotation.apply_inverse(d);
    for (const Primitive& p : dyn[i].parts) consider(p, o_local, d_local, &pose.rotation);
  }

  if (found) {
    best.distance_m = best_t;
    best.normal = best_normal.normalized();
    best.reflectivity = best_prim->reflectivity;
    best.retroreflective = best_prim->retroreflective;
    best.semantic = best_prim->semantic;
    best.instance = best_prim->instance;
  } else if (ground) {
    const Vec3 p = o + best_t * d;
    best.distance_m = best_t;
    best.normal = Vec3{-g, 0.0, 1.0}.normalized();
    best.semantic = scene_.ground_class(p.x, p.y);
    best.instance = 0;
    best.reflectivity = best.semantic == SemanticClass::kRoad ? 0.12f : 0.35f;
    if (best.semantic == SemanticClass::kRoad) {
      // Lane markings: solid centre line, dashed lane separators (3 m on, 3 m off).
      double s = 0.0, lateral = 0.0;
      scene_.centre_line().project(p.x, p.y, s, lateral);
      const double lane = scene_.config().lane_width_m;
      const double k = std::round(lateral / lane);
      if (std::abs(k) < scene_.config().lanes_per_direction + 0.5 &&
          std::abs(lateral - k * lane) < 0.075) {
        const bool dashed_off = k != 0.0 && std::fmod(std::abs(s) + 1000.0, 6.0) >= 3.0;
        if (!dashed_off) best.reflectivity = 0.6f;
      }
    }
  }
  if (best.distance_m > 0.0 && best.normal.dot(d) > 0.0) best.normal = -1.0 * best.normal;
  return best;
}

bool Raycaster::render(std::uint64_t frame_index, core::RangeImage& image,
                       std::span<SemanticClass> semantic, std::span<std::uint32_t> instance) {
  const core::RangeImageGeometry geometry{sensor_.rows(), sensor_.cols, 1};
  const std::size_t pixels = geometry.pixels();
  if ((!semantic.empty() && semantic.size() != pixels) ||
      (!instance.empty() && instance.size() != pixels)) {
    return false;
  }
  if (image.geometry() != geometry) {
    image.allocate(geometry);
  } else {
    image.clear();
  }
  std::fill(semantic.begin(), semantic.end(), SemanticClass::kNone);
  std::fill(instance.begin(), instance.end(), 0u);

  const std::int64_t period = sensor_.period_ns();
  const auto start_ns = static_cast<std::int64_t>(frame_index) * period;
  image.info.frame_id = frame_index;
  image.info.start_time_ns = start_ns;
  image.info.end_time_ns = start_ns + sensor_.column_time_offset_ns(sensor_.cols - 1);
  image.info.complete = true;

  Rng rng(mix_seed(scene_.config().seed ^ mix_seed(frame_index + 0x5241590000ull) ^
                   mix_seed(static_cast<std::uint64_t>(sensor_.rows()) << 32 | sensor_.cols)));
  const std::uint32_t rows = sensor_.rows();
  const std::vector<double>& cos_el = cos_elevation_;
  const std::vector<double>& sin_el = sin_elevation_;
  const double max_cast = sensor_.max_range_m + 1.0;
  for (std::uint32_t col = 0; col < sensor_.cols; ++col) {
    const std::uint32_t offset = sensor_.column_time_offset_ns(col);
    const double t = static_cast<double>(start_ns + offset) * 1e-9;
    image.set_column(col, start_ns + offset);
    const Pose pose = scene_.sensor_pose(t);
    update_dynamic(t);
    const double az = sensor_.column_azimuth_rad(col);
    const double ca = std::cos(az), sa = std::sin(az);
    for (std::uint32_t row = 0; row < rows; ++row) {
      const Vec3 dir_local{cos_el[row] * ca, cos_el[row] * sa, sin_el[row]};
      const Vec3 dir = pose.rotation.apply(dir_local);
      const double leaf = rng.uniform();
      const double noise = rng.normal();
      const double tex_draw = rng.uniform();
      const RayHit hit = cast_prepared(pose.translation, dir, max_cast, leaf);
      if (hit.distance_m <= 0.0) continue;
      const float range =
          sensor_.quantize_range(hit.distance_m + sensor_.range_noise_sigma_m * noise);
      if (range < sensor_.min_range_m || range > sensor_.max_range_m) continue;
      double intensity = 0.0;
      if (hit.retroreflective) {
        intensity = sensor_.intensity_max * (0.85 + 0.1 * tex_draw);
      } else {
        const double incidence = std::abs(hit.normal.dot(dir));
        const Vec3 world = pose.translation + hit.distance_m * dir;
        intensity =
            sensor_.intensity_max * hit.reflectivity * incidence * (1.0 + 0.15 * texture(world));
      }
      if (!sensor_.detectable(intensity, range)) continue;
      const std::size_t p = image.index(0, row, col);
      image.set_pixel(p, range, static_cast<float>(range * dir_local.x),
                      static_cast<float>(range * dir_local.y),
                      static_cast<float>(range * dir_local.z),
                      sensor_.quantize_intensity(intensity), core::ReturnType::kSingle, offset);
      if (!semantic.empty()) semantic[p] = hit.semantic;
      if (!instance.empty()) instance[p] = hit.instance;
    }
  }
  image.info.packets_received = image.info.packets_expected = 0;
  image.info.columns_missing = 0;
  return true;
}

std::vector<SimPoint> to_points(const core::RangeImage& image) {
  std::vector<SimPoint> points;
  points.reserve(image.count_valid());
  for (std::uint32_t layer = 0; layer < image.layers(); ++layer) {
    for (std::uint32_t row = 0; row < image.rows(); ++row) {
      for (std::uint32_t col = 0; col < image.cols(); ++col) {
        const std::size_t p = image.index(layer, row, col);
        if (!image.valid(p)) continue;
        points.push_back(
            SimPoint{image.x_m[p], image.y_m[p], image.z_m[p], image.intensity[p], row});
      }
    }
  }
  return points;
}

}  // namespace ldn::sim
