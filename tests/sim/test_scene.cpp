// Procedural scene: configuration checks, determinism, content, centre line and ego motion.

#include <gtest/gtest.h>

#include <cmath>
#include <cstring>
#include <numbers>
#include <set>
#include <stdexcept>

#include "sim_fixtures.hpp"

namespace ldn::sim {
namespace {

constexpr double kPi = std::numbers::pi;

TEST(SceneConfig, ValidateRejectsOutOfRangeValues) {
  EXPECT_NO_THROW(SceneConfig{}.validate());
  const auto bad = [](auto edit) {
    SceneConfig c;
    edit(c);
    return c;
  };
  EXPECT_THROW(bad([](SceneConfig& c) { c.ego_speed_m_s = 25.0; }).validate(),
               std::invalid_argument);
  EXPECT_THROW(bad([](SceneConfig& c) { c.ego_speed_m_s = -1.0; }).validate(),
               std::invalid_argument);
  EXPECT_THROW(bad([](SceneConfig& c) { c.road_slope = 0.3; }).validate(), std::invalid_argument);
  EXPECT_THROW(bad([](SceneConfig& c) { c.turn_radius_m = 10.0; }).validate(),
               std::invalid_argument);
  EXPECT_THROW(bad([](SceneConfig& c) { c.lanes_per_direction = 0; }).validate(),
               std::invalid_argument);
  EXPECT_THROW(bad([](SceneConfig& c) { c.tree_density = 1.5; }).validate(), std::invalid_argument);
  EXPECT_THROW(bad([](SceneConfig& c) { c.duration_s = 0.0; }).validate(), std::invalid_argument);
  EXPECT_THROW(bad([](SceneConfig& c) {
                 c.turn_angle_rad = 1.0;
                 c.lanes_per_direction = 3;
                 c.turn_radius_m = 16.0;  // tighter than the road is wide
               }).validate(),
               std::invalid_argument);
  EXPECT_THROW(Scene(bad([](SceneConfig& c) { c.sensor_height_m = 0.0; })), std::invalid_argument);
}

bool same_primitives(const Scene& a, const Scene& b) {
  const auto pa = a.static_primitives(), pb = b.static_primitives();
  if (pa.size() != pb.size()) return false;
  for (std::size_t i = 0; i < pa.size(); ++i) {
    if (std::memcmp(&pa[i].pose, &pb[i].pose, sizeof(Pose)) != 0 ||
        std::memcmp(&pa[i].half_extent, &pb[i].half_extent, sizeof(Vec3)) != 0 ||
        pa[i].semantic != pb[i].semantic || pa[i].instance != pb[i].instance) {
      return false;
    }
  }
  const auto da = a.dynamic_objects(), db = b.dynamic_objects();
  if (da.size() != db.size()) return false;
  for (std::size_t i = 0; i < da.size(); ++i) {
    if (da[i].start_s_m != db[i].start_s_m || da[i].speed_m_s != db[i].speed_m_s ||
        da[i].lateral_m != db[i].lateral_m || da[i].parts.size() != db[i].parts.size()) {
      return false;
    }
  }
  return true;
}

TEST(SceneGenerator, SameSeedGivesTheSameSceneAndAnotherSeedAnother) {
  SceneConfig c;
  c.seed = 3;
  const Scene a(c), b(c);
  c.seed = 4;
  const Scene other(c);
  EXPECT_TRUE(same_primitives(a, b));
  EXPECT_FALSE(same_primitives(a, other));
}

TEST(SceneGenerator, ContainsEveryKindOfObject) {
  const Scene& scene = test::city_scene();
  std::set<SemanticClass> statics;
  for (const Primitive& p : scene.static_primitives()) statics.insert(p.semantic);
  for (const SemanticClass c :
       {SemanticClass::kSidewalk, SemanticClass::kBuilding, SemanticClass::kCar,
        SemanticClass::kPole, SemanticClass::kSign, SemanticClass::kVegetation}) {
    EXPECT_TRUE(statics.count(c)) << static_cast<int>(c);
  }
  std::size_t moving_cars = 0, pedestrians = 0;
  for (const DynamicObject& d : scene.dynamic_objects()) {
    moving_cars += d.semantic == SemanticClass::kCar;
    pedestrians += d.semantic == SemanticClass::kPedestrian;
    EXPECT_NE(d.speed_m_s, 0.0);
    EXPECT_FALSE(d.parts.empty());
    EXPECT_EQ(scene.find_dynamic(d.instance), &d);
  }
  EXPECT_EQ(moving_cars, scene.config().moving_cars);
  EXPECT_EQ(pedestrians, scene.config().pedestrians);
  EXPECT_EQ(scene.find_dynamic(0), nullptr);
}

TEST(SceneGenerator, BuildingsStayOffTheRoadAndTrafficStaysInItsLanes) {
  SceneConfig c;
  c.seed = 9;
  c.turn_angle_rad = kPi / 2;
  c.turn_radius_m = 25.0;
  const Scene scene(c);
  const double road = scene.road_half_width();
  for (const Primitive& p : scene.static_primitives()) {
    if (p.semantic != SemanticClass::kBuilding) continue;
    for (const double sx : {-1.0, 1.0}) {
      for (const double sy : {-1.0, 1.0}) {
        const Vec3 corner = p.pose.to_world({sx * p.half_extent.x, sy * p.half_extent.y, 0.0});
        double s = 0.0, lateral = 0.0;
        scene.centre_line().project(corner.x, corner.y, s, lateral);
        EXPECT_GE(std::abs(lateral), road + c.sidewalk_width_m - 0.02);
      }
    }
  }
  for (const DynamicObject& d : scene.dynamic_objects()) {
    if (d.semantic == SemanticClass::kCar) {
      EXPECT_LT(std::abs(d.lateral_m), road - c.parking_width_m);
      // Never in the ego lane.
      EXPECT_GT(std::abs(d.lateral_m + 0.5 * c.lane_width_m), 0.1);
    } else {
      EXPECT_GT(std::abs(d.lateral_m), road);
      EXPECT_LT(std::abs(d.lateral_m), road + c.sidewalk_width_m);
    }
  }
}

TEST(SceneCentreLine, FollowsStraightArcStraight) {
  const CentreLine line(20.0, kPi / 2, 30.0);
  double x = 0.0, y = 0.0, h = 0.0;
  line.at(10.0, x, y, h);
  EXPECT_NEAR(x, 10.0, 1e-12);
  EXPECT_NEAR(y, 0.0, 1e-12);
  line.at(20.0 + 30.0 * kPi / 2, x, y, h);  // end of a quarter turn to the left
  EXPECT_NEAR(x, 50.0, 1e-9);
  EXPECT_NEAR(y, 30.0, 1e-9);
  EXPECT_NEAR(h, kPi / 2, 1e-12);
  line.at(20.0 + 30.0 * kPi / 2 + 10.0, x, y, h);
  EXPECT_NEAR(x, 50.0, 1e-9);
  EXPECT_NEAR(y, 40.0, 1e-9);
  EXPECT_NEAR(line.curvature(30.0), 1.0 / 30.0, 1e-12);
  EXPECT_EQ(line.curvature(10.0), 0.0);
  // project() inverts at() with the lateral offset, on every piece.
  for (const double s : {-30.0, 5.0, 25.0, 40.0, 60.0, 90.0}) {
    for (const double lat : {-9.0, -2.0, 0.0, 3.0, 8.0}) {
      line.at(s, x, y, h);
      const double px = x - std::sin(h) * lat, py = y + std::cos(h) * lat;
      double ps = 0.0, pl = 0.0;
      line.project(px, py, ps, pl);
      EXPECT_NEAR(ps, s, 1e-6) << s << " " << lat;
      EXPECT_NEAR(pl, lat, 1e-6) << s << " " << lat;
    }
  }
  const CentreLine right(0.0, -kPi / 4, 40.0);
  right.at(40.0 * kPi / 4, x, y, h);
  EXPECT_NEAR(h, -kPi / 4, 1e-12);
  EXPECT_LT(y, 0.0);
}

TEST(SceneEgo, SpeedProfileFromStandstillToTheCap) {
  SceneConfig c;
  c.ego_speed_m_s = 0.0;
  const Scene standing(c);
  EXPECT_EQ(standing.ego_distance(2.0), 0.0);
  const Pose p0 = standing.sensor_pose(0.0), p1 = standing.sensor_pose(2.0);
  EXPECT_EQ(std::memcmp(&p0, &p1, sizeof(Pose)), 0);

  c.ego_speed_m_s = 16.0;
  c.ego_accel_m_s2 = 2.0;
  c.duration_s = 5.0;
  const Scene accelerating(c);
  EXPECT_NEAR(accelerating.ego_distance(1.0), 17.0, 1e-12);
  EXPECT_NEAR(accelerating.ego_speed(4.0), 20.0, 1e-12);  // capped at 20 m/s after 2 s
  EXPECT_NEAR(accelerating.ego_distance(3.0), 36.0 + 20.0, 1e-9);

  c.ego_speed_m_s = 4.0;
  c.ego_accel_m_s2 = -2.0;
  const Scene braking(c);
  EXPECT_NEAR(braking.ego_distance(5.0), 4.0, 1e-12);  // stops after 2 s
  EXPECT_EQ(braking.ego_speed(3.0), 0.0);
}

TEST(SceneEgo, SensorRidesAtItsHeightInItsLaneAndTurnsWithTheRoad) {
  SceneConfig c;
  c.ego_speed_m_s = 12.0;
  c.turn_start_m = 10.0;
  c.turn_angle_rad = kPi / 3;
  c.turn_radius_m = 40.0;
  c.road_slope = 0.05;
  const Scene scene(c);
  for (const double t : {0.0, 1.0, 2.5}) {
    const Pose p = scene.sensor_pose(t);
    const double ground = scene.ground_z(p.translation.x, p.translation.y);
    EXPECT_NEAR(p.translation.z - ground, c.sensor_height_m, 0.01);
    double s = 0.0, lateral = 0.0;
    scene.centre_line().project(p.translation.x, p.translation.y, s, lateral);
    // The mast is perpendicular to the sloped road: height * slope = 9 cm of offset.
    EXPECT_NEAR(lateral, -0.5 * c.lane_width_m, 0.1);
    EXPECT_NEAR(s, scene.ego_distance(t), 0.1);
  }
  EXPECT_NEAR(scene.sensor_pose(0.0).yaw(), 0.0, 1e-9);
  EXPECT_NEAR(scene.sensor_pose(3.0).yaw(), (36.0 - 10.0) / 40.0, 1e-9);  // inside the arc
  EXPECT_NEAR(scene.sensor_pose(5.0).yaw(), kPi / 3, 1e-9);               // after it
  // On a slope the sensor pitches with the road.
  EXPECT_NEAR(scene.sensor_pose(0.0).rotation.ax.z, 0.05 / std::sqrt(1.0 + 0.05 * 0.05), 1e-9);
}

}  // namespace
}  // namespace ldn::sim
