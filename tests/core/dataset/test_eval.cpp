// Evaluation: metrics on hand-made datasets with a known answer, the range jitter, and the eval
// subcommand called as a function.

#include <gtest/gtest.h>

#include <CLI/CLI.hpp>
#include <cmath>
#include <iostream>
#include <nlohmann/json.hpp>
#include <numbers>
#include <sstream>

#include "common/test_data.hpp"
#include "dataset_test_util.hpp"
#include "ldn/core/dataset/evaluation.hpp"
#include "ldn/core/dataset/kitti.hpp"

namespace ldn::apps {
void add_eval_command(CLI::App& app);
}

namespace {

namespace ds = ldn::core::dataset;
using ds::Point;
using ldn::test::pixel_point;
using ldn::test::small_projection;
using ldn::test::TempDir;

struct Labelled {
  std::vector<Point> points;
  std::vector<std::uint32_t> labels;
  void add(const Point& p, std::uint32_t label) {
    points.push_back(p);
    labels.push_back(label);
  }
};

// A dense wall at 10 m over the whole small image, `wall_snow` of its points labelled snow
// (snow DROR cannot see: it misses them), plus isolated flakes at 3 m on chosen rays.
Labelled wall_scan(std::uint32_t wall_snow, std::uint32_t flakes, std::uint32_t snow = 1,
                   std::uint32_t nonsnow = 0) {
  const auto pc = small_projection();
  Labelled s;
  std::uint32_t labelled_snow = 0;
  for (std::uint32_t r = 0; r < pc.rows; ++r)
    for (std::uint32_t c = 0; c < pc.cols; ++c) {
      const bool flake_ray = r == 8 && c % 100 == 50 && c / 100 < flakes;
      if (flake_ray) continue;  // the flake occludes the wall on its ray
      const bool is_snow = r == 3 && labelled_snow < wall_snow && c % 7 == 0;
      labelled_snow += is_snow;
      s.add(pixel_point(pc, r, c, 10.0f), is_snow ? snow : nonsnow);
    }
  for (std::uint32_t f = 0; f < flakes; ++f) s.add(pixel_point(pc, 8, 100 * f + 50, 3.0f), snow);
  return s;
}

ds::EvalOptions options_for(const std::filesystem::path& dir, const std::string& filter) {
  ds::EvalOptions o;
  o.dataset = dir;
  o.filter = filter;
  o.projection = small_projection();
  return o;
}

// Runs `lidar-denoise eval ARGS` in-process; returns stdout.
std::string run_eval_command(const std::vector<std::string>& args) {
  CLI::App app;
  app.require_subcommand(1);
  ldn::apps::add_eval_command(app);
  std::vector<std::string> reversed(args.rbegin(), args.rend());
  reversed.push_back("eval");
  std::ostringstream captured;
  std::streambuf* old = std::cout.rdbuf(captured.rdbuf());
  try {
    app.parse(reversed);
  } catch (...) {
    std::cout.rdbuf(old);
    throw;
  }
  std::cout.rdbuf(old);
  return captured.str();
}

}  // namespace

TEST(EvalMetrics, ConfusionRatios) {
  ds::Confusion c;
  c.tp = 6, c.fp = 2, c.fn = 4, c.tn = 88;
  EXPECT_DOUBLE_EQ(*c.iou(), 0.5);
  EXPECT_DOUBLE_EQ(*c.precision(), 0.75);
  EXPECT_DOUBLE_EQ(*c.recall(), 0.6);
  EXPECT_DOUBLE_EQ(*c.nonsnow_removed_percent(), 100.0 * 2.0 / 90.0);
  const ds::Confusion none;
  EXPECT_FALSE(none.iou().has_value());
  EXPECT_FALSE(none.precision().has_value());
}

TEST(EvalTinyDataset, DrorScoresTheKnownIoU) {
  TempDir tmp;
  // 10 flakes DROR removes (tp), 30 snow-labelled wall points it keeps (fn), one non-snow
  // isolated point it removes (fp), which also hides the wall point on its ray. With the
  // pixel rule that hidden point takes its pixel's prediction (a second fp): IoU = 10 / 42.
  // With the default nearest rule its wall neighbours vote it kept (checked below).
  Labelled s = wall_scan(30, 10);
  s.add(pixel_point(small_projection(), 12, 1500, 2.5f), 0);
  ds::write_scan(tmp.path(), ds::Layout::kSemanticKitti, 0, s.points, s.labels);
  ds::EvalOptions o = options_for(tmp.path(), "dror");
  o.snow_label = 1;
  o.collisions = ds::CollisionRule::kNearest;
  const ds::EvalResult nearest = ds::evaluate(o);
  EXPECT_EQ(nearest.total.tp, 10u);
  EXPECT_EQ(nearest.total.fp, 1u) << "the hidden wall point is voted by its neighbours";
  EXPECT_NEAR(*nearest.total.iou(), 10.0 / 41.0, 1e-12);
  o.collisions = ds::CollisionRule::kPixel;
  const ds::EvalResult r = ds::evaluate(o);
  ASSERT_EQ(r.scans.size(), 1u);
  EXPECT_EQ(r.total.tp, 10u);
  EXPECT_EQ(r.total.fn, 30u);
  EXPECT_EQ(r.total.fp, 2u);
  EXPECT_EQ(r.scans[0].collisions, 1u);
  EXPECT_EQ(r.total.total(), s.points.size());
  EXPECT_NEAR(*r.total.iou(), 10.0 / 42.0, 1e-12);
  EXPECT_NEAR(*r.scan_iou_min, 10.0 / 42.0, 1e-12);
  // Range bins partition the points; the flakes (3 m) and the fp (2.5 m) are in [2, 5).
  std::uint64_t sum = 0;
  for (const auto& b : r.range_bins) sum += b.confusion.total();
  EXPECT_EQ(sum, s.points.size());
  EXPECT_EQ(r.range_bins.at(1).confusion.tp, 10u);
  EXPECT_EQ(r.range_bins.at(1).confusion.fp, 1u);
  // The wall at 10 m straddles the [5, 10) / [10, 20) edge by float rounding.
  EXPECT_EQ(r.range_bins.at(2).confusion.total() + r.range_bins.at(3).confusion.total(),
            s.points.size() - 11);
}

TEST(EvalTinyDataset, AccumulatedSnowIsNotNoiseUnlessAsked) {
  TempDir tmp;
  Labelled s = wall_scan(0, 5, 110);
  s.labels[0] = 111;  // a wall point on the ground-snow class
  s.labels[1] = 111;
  ds::write_scan(tmp.path(), ds::Layout::kSemanticKitti, 0, s.points, s.labels);
  const ds::EvalResult r = ds::evaluate(options_for(tmp.path(), "dror"));
  EXPECT_EQ(r.snow_label, 110);
  EXPECT_EQ(r.total.tp, 5u);
  EXPECT_EQ(r.total.fn, 0u);
  EXPECT_DOUBLE_EQ(*r.total.iou(), 1.0);
  ds::EvalOptions o = options_for(tmp.path(), "dror");
  o.snow_label = 111;
  const ds::EvalResult r111 = ds::evaluate(o);
  EXPECT_EQ(r111.total.fn, 2u);
  EXPECT_EQ(r111.total.fp, 5u);
}

TEST(EvalTinyDataset, DuplicatesAndCollisionLosersTakeTheirPixelsPrediction) {
  TempDir tmp;
  Labelled s = wall_scan(0, 4);
  const Point flake = pixel_point(small_projection(), 8, 50, 3.0f);
  s.add(flake, 1);  // exact duplicate of flake 0
  Point behind = pixel_point(small_projection(), 8, 150, 3.3f);
  s.add(behind, 1);  // same pixel as flake 1, farther: loses the pixel
  ds::write_scan(tmp.path(), ds::Layout::kSemanticKitti, 0, s.points, s.labels);
  ds::EvalOptions o = options_for(tmp.path(), "dror");
  o.snow_label = 1;
  const ds::EvalResult r = ds::evaluate(o);
  EXPECT_EQ(r.scans.at(0).collisions, 2u);
  EXPECT_EQ(r.total.total(), s.points.size());
  // The two flakes' pixels have 1 point each in the image, both removed; the duplicate and the
  // loser inherit it. (DROR on the image, so the duplicate is not its own neighbour.)
  EXPECT_EQ(r.total.tp, 6u);
  EXPECT_EQ(r.total.fn, 0u);
}

TEST(EvalTinyDataset, FreeSpaceUsesThePreviousFrameEvenOutsideTheSelection) {
  TempDir tmp;
  const Labelled before = wall_scan(0, 0);
  const Labelled now = wall_scan(0, 8);
  ds::write_scan(tmp.path(), ds::Layout::kSemanticKitti, 0, before.points, before.labels);
  ds::write_scan(tmp.path(), ds::Layout::kSemanticKitti, 1, now.points, now.labels);
  ds::EvalOptions o = options_for(tmp.path(), "freespace+dror");
  o.snow_label = 1;
  o.frames = std::make_pair(1u, 1u);
  const ds::EvalResult r = ds::evaluate(o);
  ASSERT_EQ(r.scans.size(), 1u);
  EXPECT_TRUE(r.scans[0].has_previous);
  EXPECT_EQ(r.total.tp, 8u);
  EXPECT_EQ(r.total.fp, 0u);
  EXPECT_DOUBLE_EQ(*r.total.iou(), 1.0);
  // Frame 0 has no predecessor: the free-space test flags nothing there.
  o.frames = std::make_pair(0u, 0u);
  const ds::EvalResult first = ds::evaluate(o);
  EXPECT_FALSE(first.scans.at(0).has_previous);
  EXPECT_EQ(first.total.tp + first.total.fp, 0u);
  o.frames = std::make_pair(5u, 9u);
  EXPECT_THROW((void)ds::evaluate(o), std::invalid_argument);
}

TEST(EvalTinyDataset, ScanWithoutLabelsIsAnError) {
  TempDir tmp;
  const Labelled s = wall_scan(0, 1);
  ds::write_scan(tmp.path(), ds::Layout::kSemanticKitti, 0, s.points, {});
  EXPECT_THROW((void)ds::evaluate(options_for(tmp.path(), "dror")), std::runtime_error);
}

// A building wall at 10 m, 10 falling-snow flakes and one isolated pole point at 2.5 m that
// hides the wall point on its ray. DROR removes the flakes and the pole point.
Labelled street_scan() {
  Labelled s = wall_scan(0, 10, ds::kSemanticKittiFallingSnow, 50);
  s.add(pixel_point(small_projection(), 12, 1500, 2.5f), 80);
  return s;
}

TEST(EvalPerClass, CountsRemovalsPerClassForDecidedAndAllPoints) {
  TempDir tmp;
  const Labelled s = street_scan();
  ds::write_scan(tmp.path(), ds::Layout::kSemanticKitti, 0, s.points, s.labels);
  ds::EvalOptions o = options_for(tmp.path(), "dror");
  o.collisions = ds::CollisionRule::kPixel;  // the hidden wall point takes the pole's decision
  const ds::EvalResult r = ds::evaluate(o);
  ASSERT_TRUE(r.per_class) << "on by default for SemanticKITTI labels";
  const std::uint64_t wall = s.points.size() - 11;
  const ds::ClassRemoval* building = r.classes_all.find(50);
  ASSERT_NE(building, nullptr);
  EXPECT_EQ(building->points, wall);
  EXPECT_EQ(building->removed, 1u);
  building = r.classes_decided.find(50);
  ASSERT_NE(building, nullptr);
  EXPECT_EQ(building->points, wall - 1) << "the hidden wall point decided nothing";
  EXPECT_EQ(building->removed, 0u);
  for (const ds::ClassTally* view : {&r.classes_all, &r.classes_decided}) {
    const ds::ClassRemoval* pole = view->find(80);
    const ds::ClassRemoval* snow = view->find(110);
    ASSERT_NE(pole, nullptr);
    ASSERT_NE(snow, nullptr);
    EXPECT_EQ(pole->removed, 1u);
    EXPECT_DOUBLE_EQ(*pole->removed_percent(), 100.0);
    EXPECT_EQ(snow->points, 10u);
    EXPECT_EQ(snow->removed, 10u);
    EXPECT_EQ(view->classes().size(), 3u);
  }
  // The pole point is the nearest of its pixel, the wall point behind it the farther one.
  const auto group = [&](ds::ReturnGroup g) { return r.per_return[static_cast<std::size_t>(g)]; };
  EXPECT_EQ(group(ds::ReturnGroup::kNearest).fp, 1u);
  EXPECT_EQ(group(ds::ReturnGroup::kFarther).fp, 1u);
  EXPECT_EQ(group(ds::ReturnGroup::kFarther).total(), 1u);
  EXPECT_EQ(group(ds::ReturnGroup::kSingle).total(), s.points.size() - 2);
  EXPECT_EQ(group(ds::ReturnGroup::kSingle).tp, 10u);
  const ds::ClassRemoval* farther_wall =
      r.classes_by_return[static_cast<std::size_t>(ds::ReturnGroup::kFarther)].find(50);
  ASSERT_NE(farther_wall, nullptr);
  EXPECT_EQ(farther_wall->removed, 1u);
}

TEST(EvalDualReturn, SecondReturnsAreScoredAsTheFartherReturnOfTheirRingPixel) {
  // A dual-return sensor: every firing returns from the walls, and 40 of them first from a
  // flake 2 m out (the flake is the nearest return, the wall behind it the second). 20 more
  // firings see a second, farther surface through a gap. One ring = one row, so each pixel
  // holds the returns of one firing.
  TempDir tmp;
  const std::vector<float> rings = {10.0f, 4.0f, 3.5f, 0.0f, -0.3f, -12.0f};
  constexpr std::uint32_t kColumns = 1800;
  const std::vector<ds::Point> walls = ldn::test::ring_scan(rings, kColumns);
  Labelled s;
  for (const ds::Point& p : walls) s.add(p, 50);
  const auto along = [](const ds::Point& p, float metres) {
    const float r = std::sqrt(p.x * p.x + p.y * p.y + p.z * p.z);
    return ds::Point{p.x * metres / r, p.y * metres / r, p.z * metres / r, 0.0f};
  };
  for (std::size_t i = 0; i < 40; ++i) s.add(along(walls[kColumns * 3 + 20 * i + 7], 2.0f), 110);
  for (std::size_t i = 0; i < 20; ++i) {
    const ds::Point& p = walls[kColumns * 1 + 40 * i + 3];
    s.add({p.x * 1.5f, p.y * 1.5f, p.z * 1.5f, 0.0f}, 50);
  }
  ds::write_scan(tmp.path(), ds::Layout::kSemanticKitti, 0, s.points, s.labels);
  ds::EvalOptions o;
  o.dataset = tmp.path();
  o.filter = "dror";
  o.rings_from_data = true;
  o.columns_from_data = true;
  o.collisions = ds::CollisionRule::kPixel;
  const ds::EvalResult r = ds::evaluate(o);
  EXPECT_EQ(r.projection.rows, rings.size());
  EXPECT_EQ(r.projection.cols, kColumns);
  EXPECT_EQ(r.total.total(), s.points.size()) << "every input point is scored";
  const auto group = [&](ds::ReturnGroup g) { return r.per_return[static_cast<std::size_t>(g)]; };
  const ds::Confusion nearest = group(ds::ReturnGroup::kNearest);
  const ds::Confusion farther = group(ds::ReturnGroup::kFarther);
  EXPECT_EQ(nearest.total(), 60u);
  EXPECT_EQ(farther.total(), 60u);
  EXPECT_EQ(group(ds::ReturnGroup::kSingle).total(), s.points.size() - 120);
  // DROR removes the isolated flakes. With the pixel rule a second return shares the decision
  // of the nearest return of its pixel: the walls behind the flakes go with them, the second
  // surfaces go where the ring-1 walls in front of them went.
  EXPECT_EQ(nearest.tp, 40u);
  EXPECT_EQ(nearest.fn, 0u);
  EXPECT_EQ(farther.fp, 40u + nearest.fp);
  EXPECT_EQ(farther.fp + farther.tn, 60u);
  const auto& farther_classes =
      r.classes_by_return[static_cast<std::size_t>(ds::ReturnGroup::kFarther)];
  ASSERT_NE(farther_classes.find(50), nullptr);
  EXPECT_EQ(farther_classes.find(50)->removed, farther.fp);
  const ds::Confusion single = group(ds::ReturnGroup::kSingle);
  EXPECT_EQ(r.classes_decided.find(50)->removed, single.fp + nearest.fp);
  EXPECT_EQ(r.classes_all.find(50)->removed, single.fp + nearest.fp + farther.fp);
  const auto j = ds::to_json(r);
  EXPECT_DOUBLE_EQ(j["per_return"]["farther"]["nonsnow_removed"].get<double>(),
                   100.0 * static_cast<double>(farther.fp) / 60.0);
  EXPECT_EQ(j["per_return"]["nearest"]["recall"].get<double>(), 1.0);
  EXPECT_EQ(j["per_class"]["by_return"]["farther"][0]["removed"], farther.fp);
}

TEST(EvalRings, ColumnsComeFromEachScanNotFromTheFiringsOfSeveralRotationsInterleaved) {
  TempDir tmp;
  const std::vector<ds::Point> scan = ldn::test::ring_scan(ldn::test::nonuniform_rings(), 1800);
  const std::vector<std::uint32_t> labels(scan.size(), 40);
  for (std::uint32_t f = 0; f < 4; ++f) {
    // Each rotation starts at another azimuth phase, as a real sensor's do.
    const float turn = 0.05f * static_cast<float>(f) * std::numbers::pi_v<float> / 180.0f;
    std::vector<ds::Point> rotated;
    for (const ds::Point& p : scan)
      rotated.push_back({p.x * std::cos(turn) - p.y * std::sin(turn),
                         p.x * std::sin(turn) + p.y * std::cos(turn), p.z, p.intensity});
    ds::write_scan(tmp.path(), ds::Layout::kSemanticKitti, f, rotated, labels);
  }
  ds::EvalOptions o = options_for(tmp.path(), "dror");
  o.rings_from_data = true;
  o.columns_from_data = true;
  const ds::EvalResult r = ds::evaluate(o);
  EXPECT_EQ(r.projection.rows, 64u);
  EXPECT_EQ(r.projection.cols, 1800u);
}

TEST(EvalPerClass, IsOffByDefaultForSnowyKittiAndNamesItsTwoClassesWhenAsked) {
  TempDir tmp;
  const Labelled s = wall_scan(0, 4);
  ds::write_scan(tmp.path(), ds::Layout::kSnowyKitti, 0, s.points, s.labels);
  ds::EvalOptions o = options_for(tmp.path(), "dror");
  EXPECT_FALSE(ds::evaluate(o).per_class);
  o.per_class = true;
  const auto j = ds::to_json(ds::evaluate(o));
  ASSERT_TRUE(j.contains("per_class"));
  ASSERT_EQ(j["per_class"]["all"].size(), 2u);
  EXPECT_EQ(j["per_class"]["all"][0]["name"], "non-snow");
  EXPECT_EQ(j["per_class"]["all"][1]["name"], "snow");
  EXPECT_EQ(j["per_class"]["all"][1]["removed"], 4);
  EXPECT_STREQ(ds::semantic_class_name(81, ds::Layout::kSemanticKitti), "traffic-sign");
  EXPECT_STREQ(ds::semantic_class_name(254, ds::Layout::kSemanticKitti), "moving-person");
  EXPECT_STREQ(ds::semantic_class_name(111, ds::Layout::kSemanticKitti), "accumulated-snow");
  EXPECT_EQ(ds::semantic_class_name(7, ds::Layout::kSemanticKitti), nullptr);
}

TEST(EvalJitter, ChangesRangeOnlyAlongTheRayWithinTheAmplitude) {
  std::vector<Point> points;
  for (int i = 0; i < 1000; ++i)
    points.push_back(
        {1.0f + 0.01f * i, -0.5f * std::sin(0.1f * i), 0.2f + 0.001f * i, static_cast<float>(i)});
  std::vector<Point> jittered = points;
  ds::apply_range_jitter(jittered, 0.01f, 42);
  double max_change = 0.0;
  std::size_t changed = 0;
  for (std::size_t i = 0; i < points.size(); ++i) {
    const Point& a = points[i];
    const Point& b = jittered[i];
    const double ra = std::sqrt(double(a.x) * a.x + double(a.y) * a.y + double(a.z) * a.z);
    const double rb = std::sqrt(double(b.x) * b.x + double(b.y) * b.y + double(b.z) * b.z);
    // Same direction: the unit vectors agree.
    EXPECT_NEAR(a.x / ra, b.x / rb, 1e-6);
    EXPECT_NEAR(a.y / ra, b.y / rb, 1e-6);
    EXPECT_NEAR(a.z / ra, b.z / rb, 1e-6);
    EXPECT_EQ(a.intensity, b.intensity);
    EXPECT_LE(std::fabs(rb - ra), 0.01 + 1e-5);
    max_change = std::max(max_change, std::fabs(rb - ra));
    changed += std::fabs(rb - ra) > 1e-4;
  }
  EXPECT_GT(max_change, 0.009);  // uses the whole amplitude
  EXPECT_GT(changed, 900u);
  std::vector<Point> again = points;
  ds::apply_range_jitter(again, 0.01f, 42);
  EXPECT_EQ(std::memcmp(again.data(), jittered.data(), again.size() * sizeof(Point)), 0);
  std::vector<Point> other = points;
  ds::apply_range_jitter(other, 0.01f, 43);
  EXPECT_NE(std::memcmp(other.data(), jittered.data(), other.size() * sizeof(Point)), 0);
  EXPECT_NE(ds::frame_seed(1, "22", 30), ds::frame_seed(1, "22", 31));
  EXPECT_EQ(ds::frame_seed(1, "22", 30), ds::frame_seed(1, "22", 30));
}

TEST(EvalJitter, EvaluationWithJitterStillScoresEveryPoint) {
  TempDir tmp;
  const Labelled s = wall_scan(0, 10);
  ds::write_scan(tmp.path(), ds::Layout::kSemanticKitti, 0, s.points, s.labels);
  ds::EvalOptions o = options_for(tmp.path(), "dror");
  o.snow_label = 1;
  o.jitter_m = 0.01f;
  const ds::EvalResult r = ds::evaluate(o);
  EXPECT_EQ(r.total.total(), s.points.size());
  EXPECT_EQ(r.total.tp, 10u);  // 1 cm cannot make an isolated flake dense
  EXPECT_FLOAT_EQ(r.jitter_m, 0.01f);
}

TEST(EvalNetwork, RandomWeightsRunAndEveryPointGetsAPrediction) {
  const auto weights = ldn::test::source_file("tests/core/nn/golden/random_weights.safetensors");
  ASSERT_TRUE(std::filesystem::exists(weights)) << weights;
  TempDir tmp;
  ldn::core::nn::ProjectionConfig pc;
  pc.rows = 16;
  pc.cols = 64;
  pc.fov_up_deg = 2.0f;
  pc.fov_down_deg = -4.4f;
  for (std::uint32_t f = 0; f < 2; ++f) {
    Labelled s;
    for (std::uint32_t r = 0; r < pc.rows; ++r)
      for (std::uint32_t c = 0; c < pc.cols; c += 2)
        s.add(pixel_point(pc, r, c, 6.0f + 0.1f * static_cast<float>(c % 5)), (r + c) % 9 == 0);
    s.add(s.points[0], s.labels[0]);  // a duplicate
    ds::write_scan(tmp.path(), ds::Layout::kSnowyKitti, f, s.points, s.labels);
  }
  ds::EvalOptions o;
  o.dataset = tmp.path();
  o.filter = "4dn";
  o.model = weights;
  o.projection = pc;
  const ds::EvalResult r = ds::evaluate(o);
  ASSERT_EQ(r.scans.size(), 2u);
  EXPECT_FALSE(r.scans[0].has_previous);
  EXPECT_TRUE(r.scans[1].has_previous);
  EXPECT_EQ(r.scans[1].confusion.total(), 16u * 32u + 1u);
  EXPECT_EQ(r.scans[1].collisions, 1u);
  o.model.clear();
  EXPECT_THROW((void)ds::evaluate(o), std::invalid_argument);
}

TEST(EvalNetwork, OddRingCountGetsAnEmptyRowBelowTheLastRing) {
  const auto weights = ldn::test::source_file("tests/core/nn/golden/random_weights.safetensors");
  ASSERT_TRUE(std::filesystem::exists(weights)) << weights;
  TempDir tmp;
  const std::vector<float> rings = {8.0f, 3.0f, 0.0f, -2.0f, -15.0f};
  const std::vector<ds::Point> scan = ldn::test::ring_scan(rings, 256);
  ds::write_scan(tmp.path(), ds::Layout::kSemanticKitti, 0, scan,
                 std::vector<std::uint32_t>(scan.size(), 40));
  ds::EvalOptions o;
  o.dataset = tmp.path();
  o.filter = "4dn";
  o.model = weights;
  o.rings_from_data = true;
  o.columns_from_data = true;
  const ds::EvalResult r = ds::evaluate(o);
  EXPECT_EQ(r.projection.ring_elevations_deg.size(), 5u);
  EXPECT_EQ(r.projection.rows, 6u) << "the network needs an even number of rows";
  EXPECT_EQ(r.projection.cols, 256u);
  EXPECT_EQ(r.total.total(), scan.size());
  EXPECT_EQ(r.scans.at(0).collisions, 0u);
}

TEST(EvalCli, JsonHasTheDocumentedKeys) {
  TempDir tmp;
  const Labelled s = wall_scan(30, 10);
  ds::write_scan(tmp.path() / "sequences" / "00", ds::Layout::kSnowyKitti, 7, s.points, s.labels);
  const std::string out = run_eval_command({"--dataset", tmp.path().string(), "--filter", "dror",
                                            "--fov-up", "2", "--fov-down", "-4.4", "--height", "16",
                                            "--width", "2048", "--frames", "7-7", "--json"});
  const auto j = nlohmann::json::parse(out);
  for (const char* key : {"snow_iou", "precision", "recall", "nonsnow_removed", "scans",
                          "ms_per_scan", "scan_iou_min", "scan_iou_mean", "range_bins", "per_scan"})
    EXPECT_TRUE(j.contains(key)) << key;
  EXPECT_EQ(j["scans"], 1);
  EXPECT_NEAR(j["snow_iou"].get<double>(), 0.25, 1e-12);  // 10 / (10 + 30)
  EXPECT_DOUBLE_EQ(j["precision"].get<double>(), 1.0);
  EXPECT_DOUBLE_EQ(j["nonsnow_removed"].get<double>(), 0.0);
  EXPECT_EQ(j["layout"], "snowykitti");
  EXPECT_EQ(j["snow_label"], 1);
  EXPECT_EQ(j["per_scan"][0]["frame"], 7);
}

TEST(EvalCli, PerClassTableInJsonAndTextSortedByRemovedPoints) {
  TempDir tmp;
  const Labelled s = street_scan();
  ds::write_scan(tmp.path(), ds::Layout::kSemanticKitti, 0, s.points, s.labels);
  const std::vector<std::string> base = {
      "--dataset", tmp.path().string(), "--height", "16", "--fov-up", "2", "--fov-down", "-4.4"};
  auto with = [&](std::vector<std::string> extra) {
    std::vector<std::string> a = base;
    a.insert(a.end(), extra.begin(), extra.end());
    return a;
  };
  const auto j = nlohmann::json::parse(run_eval_command(with({"--json"})));
  ASSERT_TRUE(j.contains("per_class"));
  for (const char* view : {"decided", "all"}) {
    const auto& list = j["per_class"][view];
    ASSERT_EQ(list.size(), 3u) << view;
    for (const auto& c : list)
      for (const char* key : {"label", "name", "points", "removed", "removed_pct"})
        EXPECT_TRUE(c.contains(key)) << view << " " << key;
    EXPECT_EQ(list[1]["name"], "pole");
    EXPECT_EQ(list[2]["name"], "falling-snow");
    EXPECT_DOUBLE_EQ(list[2]["removed_pct"].get<double>(), 100.0);
  }
  for (const char* group : {"single", "nearest", "farther"})
    EXPECT_TRUE(j["per_return"].contains(group)) << group;
  EXPECT_EQ(j["per_return"]["farther"]["points"], 1);
  EXPECT_FALSE(nlohmann::json::parse(run_eval_command(with({"--json", "--no-per-class"})))
                   .contains("per_class"));
  const std::string text = run_eval_command(base);
  const auto snow = text.find("falling-snow"), pole = text.find("pole"),
             building = text.find("building");
  ASSERT_NE(text.find("per class"), std::string::npos) << text;
  ASSERT_NE(building, std::string::npos) << text;
  EXPECT_LT(snow, pole) << text;  // 10 removed before 1 removed before 0 removed
  EXPECT_LT(pole, building) << text;
}

TEST(EvalCli, RingsAutoProjectsOneRingPerRowWithTheSensorsColumns) {
  TempDir tmp;
  const std::vector<ds::Point> scan = ldn::test::ring_scan(ldn::test::nonuniform_rings(), 1800);
  const std::vector<std::uint32_t> labels(scan.size(), 40);
  ds::write_scan(tmp.path(), ds::Layout::kSemanticKitti, 0, scan, labels);
  const std::vector<std::string> base = {"--dataset", tmp.path().string(), "--json"};
  auto with = [&](std::vector<std::string> extra) {
    std::vector<std::string> a = base;
    a.insert(a.end(), extra.begin(), extra.end());
    return a;
  };
  const auto uniform = nlohmann::json::parse(run_eval_command(base));
  EXPECT_EQ(uniform["projection"]["rings"], "uniform");
  EXPECT_GT(uniform["collisions"].get<int>(), 10000) << "64 uniform rows merge the dense rings";
  const auto j = nlohmann::json::parse(run_eval_command(with({"--rings", "auto"})));
  EXPECT_EQ(j["projection"]["rings"], "data");
  EXPECT_EQ(j["projection"]["rows"], 64);
  EXPECT_EQ(j["projection"]["cols"], 1800);
  EXPECT_EQ(j["projection"]["columns"], "data");
  EXPECT_EQ(j["projection"]["ring_elevations_deg"].size(), 64u);
  EXPECT_EQ(j["collisions"], 0);
  EXPECT_EQ(j["points"], scan.size());
  const auto wide =
      nlohmann::json::parse(run_eval_command(with({"--rings", "auto", "--width", "2048"})));
  EXPECT_EQ(wide["projection"]["cols"], 2048);
  EXPECT_EQ(wide["projection"]["columns"], "given");
  const auto vlp16 = nlohmann::json::parse(run_eval_command(with({"--rings", "VLP-16"})));
  EXPECT_EQ(vlp16["projection"]["rings"], "table");
  EXPECT_EQ(vlp16["projection"]["rows"], 16);
  const auto calibration =
      ldn::test::shared_data("velodyne/calibration/ros-drivers-velodyne/32db.yaml");
  if (std::filesystem::exists(calibration)) {
    const auto hdl32 =
        nlohmann::json::parse(run_eval_command(with({"--rings", calibration.string()})));
    EXPECT_EQ(hdl32["projection"]["rows"], 32);
  }
  try {
    (void)run_eval_command(with({"--rings", "HDL-64E-S2"}));
    ADD_FAILURE() << "a per-unit model has no default table";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("calibration file"), std::string::npos) << e.what();
  }
  EXPECT_THROW((void)run_eval_command(with({"--rings", "lidar"})), std::invalid_argument);
  const std::string text = run_eval_command({"--dataset", tmp.path().string(), "--rings", "auto"});
  EXPECT_NE(text.find("64 rings from the scans"), std::string::npos) << text;
}

TEST(EvalCli, TextOutputAndOptionErrors) {
  TempDir tmp;
  const Labelled s = wall_scan(0, 3);
  ds::write_scan(tmp.path(), ds::Layout::kSnowyKitti, 0, s.points, s.labels);
  const std::vector<std::string> base = {
      "--dataset", tmp.path().string(), "--height", "16", "--fov-up", "2", "--fov-down", "-4.4"};
  const std::string text = run_eval_command(base);
  EXPECT_NE(text.find("snow IoU"), std::string::npos) << text;
  auto with = [&](std::vector<std::string> extra) {
    std::vector<std::string> a = base;
    a.insert(a.end(), extra.begin(), extra.end());
    return a;
  };
  // --set reaches the filter (k_min = 1 still removes the lone flakes); k_min = 0 is rejected
  // by the filter's prepare(), an unknown key by the parser.
  const auto tuned = nlohmann::json::parse(
      run_eval_command(with({"--filter", "dror", "--set", "dror.min_neighbours=1", "--set",
                             "dror.azimuth_resolution_deg=0.5", "--json"})));
  EXPECT_EQ(tuned["filter_settings"].size(), 2u);
  EXPECT_EQ(tuned["tp"], 3);
  EXPECT_THROW(run_eval_command(with({"--set", "dror.min_neighbours=0"})), std::invalid_argument);
  EXPECT_THROW(run_eval_command(with({"--set", "dror.k=2"})), std::invalid_argument);
  EXPECT_THROW(run_eval_command(with({"--filter", "median"})), CLI::ValidationError);
  EXPECT_THROW(run_eval_command(with({"--filter", "4dn"})), std::invalid_argument);
  EXPECT_THROW(run_eval_command(with({"--frames", "9-3"})), std::invalid_argument);
  EXPECT_THROW(run_eval_command(with({"--frames", "x"})), std::invalid_argument);
  EXPECT_THROW(run_eval_command(with({"--jitter", "-1"})), CLI::ValidationError);
  EXPECT_THROW(run_eval_command({"--filter", "dror"}), CLI::RequiredError);
  EXPECT_THROW(run_eval_command({"--dataset", (tmp.path() / "none").string()}), std::runtime_error);
}
