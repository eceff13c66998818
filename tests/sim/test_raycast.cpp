// Ray casting: sensor models, single rays, frames of every sensor, motion and skew.

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstring>
#include <map>
#include <numbers>
#include <stdexcept>

#include "common/test_data.hpp"
#include "sim_fixtures.hpp"

namespace ldn::sim {
namespace {

constexpr double kPi = std::numbers::pi;
constexpr double kDeg = kPi / 180.0;

double median(std::vector<double> v) {
  std::sort(v.begin(), v.end());
  return v.empty() ? 0.0 : v[v.size() / 2];
}

// ---- sensor models ------------------------------------------------------------------------

TEST(RaycastSensorModel, BuiltInModelsHaveTheDocumentedGridsAndQuanta) {
  const auto vlp16 = make_sensor_model(SensorKind::kVlp16);
  ASSERT_EQ(vlp16.rows(), 16u);
  EXPECT_NEAR(vlp16.elevation_rad.front(), 15.0 * kDeg, 1e-6);
  EXPECT_NEAR(vlp16.elevation_rad.back(), -15.0 * kDeg, 1e-6);
  EXPECT_NEAR(vlp16.elevation_rad[0] - vlp16.elevation_rad[1], 2.0 * kDeg, 1e-6);
  EXPECT_FLOAT_EQ(vlp16.range_quantum_m, 0.002f);

  const auto vlp32 = make_sensor_model(SensorKind::kVlp32c);
  ASSERT_EQ(vlp32.rows(), 32u);
  EXPECT_NEAR(vlp32.elevation_rad.front(), 15.0 * kDeg, 1e-3);
  EXPECT_NEAR(vlp32.elevation_rad.back(), -25.0 * kDeg, 1e-3);
  EXPECT_FLOAT_EQ(vlp32.range_quantum_m, 0.004f);
  // Not uniform: dense around the horizon.
  EXPECT_LT(vlp32.elevation_rad[15] - vlp32.elevation_rad[16],
            vlp32.elevation_rad[30] - vlp32.elevation_rad[31]);

  const auto vls = make_sensor_model(SensorKind::kVls128);
  EXPECT_EQ(vls.rows(), 128u);
  EXPECT_FLOAT_EQ(vls.range_quantum_m, 0.004f);

  const auto hdl = make_sensor_model(SensorKind::kHdl64e);
  EXPECT_EQ(hdl.rows(), 64u);
  EXPECT_EQ(hdl.cols, 2048u);
  EXPECT_NEAR(hdl.elevation_rad.front(), 3.0 * kDeg, 1e-6);
  EXPECT_NEAR(hdl.elevation_rad.back(), -25.0 * kDeg, 1e-6);
  EXPECT_FLOAT_EQ(hdl.beam_divergence_rad, 3e-3f);

  const auto os1 = make_sensor_model(SensorKind::kOs1_128);
  EXPECT_EQ(os1.rows(), 128u);
  EXPECT_EQ(os1.cols, 1024u);
  EXPECT_NEAR(os1.elevation_rad.front(), 22.5 * kDeg, 1e-6);
  EXPECT_FLOAT_EQ(os1.range_quantum_m, 0.001f);
  EXPECT_FLOAT_EQ(make_ouster_model(OusterFamily::kOs0, 32, 512, 20.0f, true).range_quantum_m,
                  0.008f);
  EXPECT_NEAR(make_ouster_model(OusterFamily::kOs2, 64, 2048, 10.0f, false).elevation_rad.back(),
              -11.25 * kDeg, 1e-6);
  EXPECT_THROW(make_ouster_model(OusterFamily::kOs1, 0, 1024, 10.0f, false), std::invalid_argument);
  EXPECT_THROW(make_ouster_model(OusterFamily::kOs1, 64, 1024, 15.0f, false),
               std::invalid_argument);
}

TEST(RaycastSensorModel, GridConventionMatchesTheSnowyKittiProjection) {
  const auto m = make_sensor_model(SensorKind::kHdl64e);
  // Column 0 just below +pi, column cols/2 just below 0, azimuth decreasing (clockwise).
  EXPECT_NEAR(m.column_azimuth_rad(0), kPi - kPi / 2048, 1e-12);
  EXPECT_NEAR(m.column_azimuth_rad(1024), -kPi / 2048, 1e-12);
  for (std::uint32_t c : {0u, 1u, 700u, 1024u, 2047u}) {
    EXPECT_EQ(m.column_of_azimuth(m.column_azimuth_rad(c)), c);
  }
  EXPECT_EQ(m.row_of_elevation(10.0 * kDeg), 0u);
  EXPECT_EQ(m.row_of_elevation(-40.0 * kDeg), 63u);
  EXPECT_EQ(m.row_of_elevation(m.elevation_rad[17] + 1e-5), 17u);
  // Models from the Velodyne driver's tables follow its decoder: column 0 starts straight
  // ahead (cut angle 0), then clockwise.
  const auto vlp = make_sensor_model(SensorKind::kVlp16);
  EXPECT_NEAR(vlp.column_azimuth_rad(0), -kPi / 1800, 1e-12);
  EXPECT_NEAR(vlp.column_azimuth_rad(450), -kPi / 2 - kPi / 1800, 1e-12);
  EXPECT_NEAR(vlp.column_azimuth_rad(1799), kPi / 1800, 1e-9);
  for (std::uint32_t c : {0u, 1u, 899u, 900u, 1799u}) {
    EXPECT_EQ(vlp.column_of_azimuth(vlp.column_azimuth_rad(c)), c);
  }
  EXPECT_EQ(m.column_time_offset_ns(0), 0u);
  EXPECT_EQ(m.column_time_offset_ns(1024), 50'000'000u);
  EXPECT_FLOAT_EQ(m.quantize_range(10.0031), 10.004f);
  EXPECT_EQ(m.quantize_intensity(300.0), 255.0f);
  EXPECT_EQ(m.quantize_intensity(4.4), 4.0f);
}

TEST(RaycastSensorModel, InvalidModelsAreRejectedWithTheFieldNamed) {
  SensorModel m = make_sensor_model(SensorKind::kVlp16);
  m.cols = 0;
  EXPECT_THROW(m.validate(), std::invalid_argument);
  m = make_sensor_model(SensorKind::kVlp16);
  std::swap(m.elevation_rad[0], m.elevation_rad[1]);
  try {
    m.validate();
    ADD_FAILURE() << "unsorted elevations accepted";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("elevation_rad"), std::string::npos);
  }
  const double repeated[] = {1.0, 1.0, -1.0};
  EXPECT_THROW(make_velodyne_model(SensorKind::kVlp16, repeated), std::invalid_argument);
  EXPECT_THROW(make_velodyne_model(SensorKind::kOs1_64, repeated), std::invalid_argument);
}

TEST(RaycastSensorModel, Hdl64eFromAPerUnitCalibrationFile) {
  const auto path =
      ldn::test::shared_data("velodyne/calibration/ros-drivers-velodyne/64e_s3-xiesc.yaml");
  LDN_REQUIRE_SHARED_DATA(path);
  const SensorModel m = make_hdl64e_model_from_calibration(path.string());
  ASSERT_EQ(m.rows(), 64u);
  EXPECT_EQ(m.cols, 2048u);
  EXPECT_GT(m.elevation_rad.front(), 1.0 * kDeg);
  EXPECT_LT(m.elevation_rad.front(), 4.0 * kDeg);
  EXPECT_LT(m.elevation_rad.back(), -23.0 * kDeg);
  Raycaster caster(test::city_scene(), m);
  core::RangeImage image;
  ASSERT_TRUE(caster.render(0, image, {}, {}));
  EXPECT_GT(image.count_valid(), image.geometry().pixels() / 2);
  EXPECT_THROW(make_hdl64e_model_from_calibration("/nonexistent/calibration.yaml"),
               std::runtime_error);
}

// ---- single rays --------------------------------------------------------------------------

TEST(RaycastRay, StraightDownHitsTheRoadAtSensorHeight) {
  const Scene& scene = test::city_scene();
  Raycaster caster(scene, make_sensor_model(SensorKind::kVlp16));
  const Pose pose = scene.sensor_pose(0.0);
  const RayHit hit = caster.cast(pose.translation, {0.0, 0.0, -1.0}, 0.0, 100.0, 0.5);
  EXPECT_NEAR(hit.distance_m, scene.config().sensor_height_m, 0.01);
  EXPECT_EQ(hit.semantic, SemanticClass::kRoad);
  EXPECT_GT(hit.normal.z, 0.99);
  const RayHit sky = caster.cast(pose.translation, {0.0, 0.0, 1.0}, 0.0, 100.0, 0.5);
  EXPECT_EQ(sky.distance_m, 0.0);
  EXPECT_EQ(sky.semantic, SemanticClass::kNone);
}

TEST(RaycastRay, HorizontalRaysHitPolesAtTheirSurface) {
  const Scene& scene = test::city_scene();
  Raycaster caster(scene, make_sensor_model(SensorKind::kVlp16));
  int tested = 0, hit_pole = 0;
  for (const Primitive& p : scene.static_primitives()) {
    if (p.semantic != SemanticClass::kPole || p.shape != ShapeKind::kCylinder ||
        p.half_extent.x < 0.09) {
      continue;
    }
    // From 5 m on the road side, 2 m above the pole's base (above every car).
    const Vec3 base = p.pose.translation;
    double s = 0.0, lateral = 0.0;
    scene.centre_line().project(base.x, base.y, s, lateral);
    double x = 0.0, y = 0.0, h = 0.0;
    scene.centre_line().at(s, x, y, h);
    const Vec3 towards_road = Vec3{std::sin(h) * lateral, -std::cos(h) * lateral, 0.0}.normalized();
    const Vec3 origin = base + 5.0 * towards_road + Vec3{0.0, 0.0, 2.0};
    const RayHit hit = caster.cast(origin, -1.0 * towards_road, 0.0, 50.0, 0.5);
    ++tested;
    if (hit.semantic == SemanticClass::kPole &&
        std::abs(hit.distance_m - (5.0 - p.half_extent.x)) < 1e-3) {
      ++hit_pole;
    }
  }
  ASSERT_GT(tested, 5);
  EXPECT_GE(hit_pole, tested * 8 / 10);
}

// ---- frames -------------------------------------------------------------------------------

TEST(RaycastFrame, SameFrameRendersBitIdentically) {
  const auto& a = test::clean_frame(SensorKind::kVlp32c, 2);
  Raycaster caster(test::city_scene(), make_sensor_model(SensorKind::kVlp32c));
  core::RangeImage image;
  std::vector<SemanticClass> semantic(a.semantic.size());
  std::vector<std::uint32_t> instance(a.instance.size());
  ASSERT_TRUE(caster.render(2, image, semantic, instance));
  EXPECT_EQ(image.range_m, a.image.range_m);
  EXPECT_EQ(image.x_m, a.image.x_m);
  EXPECT_EQ(image.intensity, a.image.intensity);
  EXPECT_EQ(semantic, a.semantic);
  EXPECT_EQ(instance, a.instance);
  // Next frame differs (the ego moves).
  ASSERT_TRUE(caster.render(3, image, semantic, instance));
  EXPECT_NE(image.range_m, a.image.range_m);
  std::vector<std::uint32_t> wrong_size(7);
  EXPECT_FALSE(caster.render(3, image, {}, wrong_size));
}

TEST(RaycastFrame, EverySensorModelGivesAPlausibleScan) {
  for (const SensorKind kind : kAllSensorKinds) {
    const auto& f = test::clean_frame(kind);
    const SensorModel& m = f.sensor;
    const auto& img = f.image;
    SCOPED_TRACE(m.name);
    ASSERT_EQ(img.rows(), m.rows());
    ASSERT_EQ(img.cols(), m.cols);
    const double valid = static_cast<double>(img.count_valid()) / img.geometry().pixels();
    EXPECT_GT(valid, 0.6);
    EXPECT_LT(valid, 0.995);
    std::map<SemanticClass, std::size_t> classes;
    double top_up = 0.0, bottom_up = 0.0;
    std::size_t top_n = 0, bottom_n = 0;
    for (std::size_t p = 0; p < img.range_m.size(); ++p) {
      const bool v = img.valid(p);
      ASSERT_EQ(v, f.semantic[p] != SemanticClass::kNone) << p;
      if (!v) {
        ASSERT_EQ(img.return_type[p], core::ReturnType::kNone);
        continue;
      }
      ++classes[f.semantic[p]];
      const float r = img.range_m[p];
      ASSERT_GE(r, m.min_range_m);
      ASSERT_LE(r, m.max_range_m);
      const double steps = r / m.range_quantum_m;
      ASSERT_NEAR(steps, std::round(steps), 1e-2);
      ASSERT_GE(img.intensity[p], 0.0f);
      ASSERT_LE(img.intensity[p], 255.0f);
      ASSERT_EQ(img.intensity[p], std::round(img.intensity[p]));
      const double norm =
          std::sqrt(double(img.x_m[p]) * img.x_m[p] + double(img.y_m[p]) * img.y_m[p] +
                    double(img.z_m[p]) * img.z_m[p]);
      ASSERT_NEAR(norm, r, 1e-3);
      const std::uint32_t row = static_cast<std::uint32_t>(p / m.cols);
      if (row == 0) {
        top_up += img.z_m[p] / r;
        ++top_n;
      } else if (row == m.rows() - 1) {
        bottom_up += img.z_m[p] / r;
        ++bottom_n;
      }
    }
    ASSERT_GT(top_n, 0u);
    ASSERT_GT(bottom_n, 0u);
    EXPECT_GT(top_up / top_n, bottom_up / bottom_n);  // row 0 is the top beam
    for (const SemanticClass c : {SemanticClass::kRoad, SemanticClass::kSidewalk,
                                  SemanticClass::kBuilding, SemanticClass::kCar}) {
      EXPECT_GT(classes[c], 0u) << static_cast<int>(c);
    }
    // Timing of a rotating sensor.
    EXPECT_EQ(img.info.start_time_ns, 3 * m.period_ns());
    for (std::uint32_t c = 1; c < m.cols; ++c) {
      ASSERT_GT(img.column_time_ns[c], img.column_time_ns[c - 1]);
      ASSERT_EQ(img.column_valid[c], 1);
    }
    EXPECT_LT(img.info.end_time_ns - img.info.start_time_ns, m.period_ns());
    EXPECT_EQ(to_points(img).size(), img.count_valid());
  }
}

TEST(RaycastFrame, IntensityFollowsMaterialAndIncidence) {
  const auto& f = test::clean_frame(SensorKind::kHdl64e);
  std::map<SemanticClass, std::vector<double>> by_class;
  for (std::size_t p = 0; p < f.semantic.size(); ++p) {
    if (f.image.valid(p)) by_class[f.semantic[p]].push_back(f.image.intensity[p]);
  }
  ASSERT_FALSE(by_class[SemanticClass::kSign].empty());
  EXPECT_GT(median(by_class[SemanticClass::kSign]), 200.0);  // retro-reflective plates
  EXPECT_LT(median(by_class[SemanticClass::kRoad]), 30.0);   // asphalt at grazing incidence
  EXPECT_GT(median(by_class[SemanticClass::kBuilding]), median(by_class[SemanticClass::kRoad]));
}

// ---- motion -------------------------------------------------------------------------------

// Per-instance world-frame centroid of a frame's points, each point placed with the sensor
// pose at its own firing time, plus the mean firing time.
struct Centroid {
  Vec3 world;
  Vec3 sensor;
  double time = 0.0;
  std::size_t n = 0;
  std::uint32_t min_col = ~0u, max_col = 0;
};

// `max_z`: only points below this height in the sensor frame (e.g. to leave out lamp arms).
std::map<std::uint32_t, Centroid> centroids(const Scene& scene, const core::RangeImage& img,
                                            const std::vector<std::uint32_t>& instance,
                                            bool per_column_pose, double max_z = 1e9) {
  std::map<std::uint32_t, Centroid> out;
  const Pose start = scene.sensor_pose(img.info.start_time_ns * 1e-9);
  for (std::size_t p = 0; p < img.range_m.size(); ++p) {
    if (!img.valid(p) || instance[p] == 0 || img.z_m[p] > max_z) continue;
    const auto col = static_cast<std::uint32_t>(p % img.cols());
    const double t = (img.info.start_time_ns + img.time_offset_ns[p]) * 1e-9;
    const Pose pose = per_column_pose ? scene.sensor_pose(t) : start;
    const Vec3 local{img.x_m[p], img.y_m[p], img.z_m[p]};
    Centroid& c = out[instance[p]];
    c.world = c.world + pose.to_world(local);
    c.sensor = c.sensor + local;
    c.time += t;
    ++c.n;
    c.min_col = std::min(c.min_col, col);
    c.max_col = std::max(c.max_col, col);
  }
  for (auto& [id, c] : out) {
    const double k = 1.0 / static_cast<double>(c.n);
    c.world = k * c.world;
    c.sensor = k * c.sensor;
    c.time *= k;
  }
  return out;
}

struct MotionPair {
  std::unique_ptr<Scene> scene;
  core::RangeImage a, b;
  std::vector<std::uint32_t> ia, ib;
};

MotionPair render_pair(double speed, std::uint64_t frame) {
  MotionPair m;
  SceneConfig c;
  c.seed = 31;
  c.ego_speed_m_s = speed;
  c.moving_cars = 14;
  c.pedestrians = 12;
  m.scene = std::make_unique<Scene>(c);
  const SensorModel sensor = make_sensor_model(SensorKind::kVlp32c);
  Raycaster caster(*m.scene, sensor);
  const std::size_t pixels = static_cast<std::size_t>(sensor.rows()) * sensor.cols;
  m.ia.resize(pixels);
  m.ib.resize(pixels);
  caster.render(frame, m.a, {}, m.ia);
  caster.render(frame + 1, m.b, {}, m.ib);
  return m;
}

TEST(RaycastMotion, MovingObjectsAdvanceByTheirSpeedBetweenFrames) {
  const MotionPair m = render_pair(10.0, 5);
  const auto ca = centroids(*m.scene, m.a, m.ia, true);
  const auto cb = centroids(*m.scene, m.b, m.ib, true);
  int checked = 0;
  for (const DynamicObject& d : m.scene->dynamic_objects()) {
    const auto ia = ca.find(d.instance), ib = cb.find(d.instance);
    if (ia == ca.end() || ib == cb.end() || ia->second.n < 40 || ib->second.n < 40) continue;
    const std::uint32_t cols = m.a.cols();
    if (ia->second.min_col <= cols / 16 || ia->second.max_col >= cols - cols / 16 ||
        ib->second.min_col <= cols / 16 || ib->second.max_col >= cols - cols / 16) {
      continue;  // at the frame seam an object is seen twice, a rotation apart
    }
    const Vec3 measured = ib->second.world - ia->second.world;
    const Vec3 truth = m.scene->object_pose(d, ib->second.time).translation -
                       m.scene->object_pose(d, ia->second.time).translation;
    // About |v| / 10 Hz: 0.1 m for a pedestrian, 0.4 .. 1.6 m for a car.
    EXPECT_NEAR(truth.norm(), std::abs(d.speed_m_s) * (ib->second.time - ia->second.time), 0.05);
    EXPECT_LT((measured - truth).norm(), 0.25) << "instance " << d.instance;
    ++checked;
  }
  EXPECT_GE(checked, 3);
}

TEST(RaycastMotion, EgoMotionShowsInConsecutiveFrames) {
  const MotionPair m = render_pair(10.0, 5);
  // Pole shafts only (below the lamp arms).
  const auto ca = centroids(*m.scene, m.a, m.ia, true, 2.0);
  const auto cb = centroids(*m.scene, m.b, m.ib, true, 2.0);
  const std::uint32_t cols = m.a.cols();
  // Away from the frame seam, where one frame sees an object twice, a rotation apart.
  const auto clear_of_seam = [cols](const Centroid& c) {
    return c.min_col > cols / 16 && c.max_col < cols - cols / 16;
  };
  int checked = 0;
  for (const Primitive& p : m.scene->static_primitives()) {
    if (p.semantic != SemanticClass::kPole || p.shape != ShapeKind::kCylinder) continue;
    const auto ia = ca.find(p.instance), ib = cb.find(p.instance);
    if (ia == ca.end() || ib == cb.end() || ia->second.n < 20 || ib->second.n < 20) continue;
    if (ia->second.sensor.norm() > 25.0) continue;
    if (!clear_of_seam(ia->second) || !clear_of_seam(ib->second)) continue;
    // Horizontal position only: which part of the shaft is seen changes with the distance.
    const auto xy = [](const Vec3& v) { return std::hypot(v.x, v.y); };
    // Static in the world ...
    EXPECT_LT(xy(ib->second.world - ia->second.world), 0.1) << "pole " << p.instance;
    // ... so it moves by the ego's displacement in the sensor frame (10 m/s, 10 Hz: 1 m).
    EXPECT_NEAR(xy(ib->second.sensor - ia->second.sensor), 1.0, 0.15) << "pole " << p.instance;
    ++checked;
  }
  EXPECT_GE(checked, 2);
}

TEST(RaycastMotion, ScanIsSkewedByEgoMotionWithinARotation) {
  // At 20 m/s the sensor moves 2 m during one rotation: reconstructing with the pose of the
  // frame start misplaces late columns, reconstructing with each column's pose does not.
  SceneConfig c;
  c.seed = 5;
  c.ego_speed_m_s = 20.0;
  const Scene scene(c);
  const SensorModel sensor = make_sensor_model(SensorKind::kVlp32c);
  Raycaster caster(scene, sensor);
  core::RangeImage img;
  std::vector<std::uint32_t> instance(static_cast<std::size_t>(sensor.rows()) * sensor.cols);
  ASSERT_TRUE(caster.render(2, img, {}, instance));
  std::map<std::uint32_t, const Primitive*> poles;
  for (const Primitive& p : scene.static_primitives()) {
    if (p.semantic == SemanticClass::kPole && p.shape == ShapeKind::kCylinder)
      poles[p.instance] = &p;
  }
  const Pose start = scene.sensor_pose(img.info.start_time_ns * 1e-9);
  std::vector<double> err_column, err_start;
  for (std::size_t px = 0; px < img.range_m.size(); ++px) {
    if (!img.valid(px)) continue;
    const auto it = poles.find(instance[px]);
    if (it == poles.end()) continue;
    const std::uint32_t col = static_cast<std::uint32_t>(px % sensor.cols);
    if (col < 3 * sensor.cols / 4) continue;  // late in the rotation
    const Primitive& pole = *it->second;
    const Vec3 local{img.x_m[px], img.y_m[px], img.z_m[px]};
    const double t = (img.info.start_time_ns + img.time_offset_ns[px]) * 1e-9;
    const auto axis_error = [&](const Vec3& w) {
      if (w.z > pole.pose.translation.z + pole.half_extent.z - 0.01) return -1.0;  // lamp arm
      return std::abs(std::hypot(w.x - pole.pose.translation.x, w.y - pole.pose.translation.y) -
                      pole.half_extent.x);
    };
    const double e1 = axis_error(scene.sensor_pose(t).to_world(local));
    const double e2 = axis_error(start.to_world(local));
    if (e1 < 0.0) continue;
    err_column.push_back(e1);
    err_start.push_back(e2);
  }
  ASSERT_GT(err_column.size(), 20u);
  EXPECT_LT(median(err_column), 0.06);
  EXPECT_GT(median(err_start), 0.5);
}

}  // namespace
}  // namespace ldn::sim
