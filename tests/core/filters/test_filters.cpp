// Classical snow filters on synthetic range images whose answer is known by construction.

#include <gtest/gtest.h>

#include <cmath>
#include <cstdint>
#include <numbers>
#include <stdexcept>
#include <string>
#include <vector>

#include "common/alloc_counter.hpp"
#include "ldn/core/filters/classical.hpp"
#include "ldn/core/filters/snow_filter.hpp"
#include "ldn/core/range_image.hpp"

namespace {

using ldn::core::RangeImage;
using ldn::core::RangeImageGeometry;
using ldn::core::ReturnType;
using namespace ldn::core::filters;

// HDL-64E-like angular grid: 2048 columns (0.176 deg), rows 0.4 deg apart.
constexpr std::uint32_t kRows = 16;
constexpr std::uint32_t kCols = 2048;
const RangeImageGeometry kGeometry{kRows, kCols, 1};

void put(RangeImage& img, std::uint32_t row, std::uint32_t col, float range,
         float intensity = 50.0f) {
  const float az = 2.0f * std::numbers::pi_v<float> * static_cast<float>(col) / kCols;
  const float el = (2.0f - 0.4f * static_cast<float>(row)) * std::numbers::pi_v<float> / 180.0f;
  img.set_pixel(img.index(0, row, col), range, range * std::cos(el) * std::cos(az),
                range * std::cos(el) * std::sin(az), range * std::sin(el), intensity,
                ReturnType::kSingle, 0);
}

// A wall around the sensor at `range` in every pixel.
RangeImage wall(float range, float intensity = 50.0f) {
  RangeImage img(kGeometry);
  for (std::uint32_t r = 0; r < kRows; ++r)
    for (std::uint32_t c = 0; c < kCols; ++c) put(img, r, c, range, intensity);
  return img;
}

// Near wall on half the rotation, far wall on the other half: the scene statistics DSOR's global
// threshold needs (a scan is never one uniform surface).
RangeImage near_and_far_walls() {
  RangeImage img(kGeometry);
  for (std::uint32_t r = 0; r < kRows; ++r)
    for (std::uint32_t c = 0; c < kCols; ++c) put(img, r, c, c < kCols / 2 ? 8.0f : 60.0f);
  return img;
}

struct Output {
  std::vector<float> score = std::vector<float>(kGeometry.pixels(), -1.0f);
  std::vector<std::uint8_t> snow = std::vector<std::uint8_t>(kGeometry.pixels(), 7);
  [[nodiscard]] std::size_t flagged() const {
    std::size_t n = 0;
    for (auto s : snow) n += s != 0;
    return n;
  }
};

Output run(SnowFilter& f, const RangeImage& current, const RangeImage* previous = nullptr) {
  Output out;
  EXPECT_EQ(f.filter(current, previous, out.score, out.snow), FilterStatus::kOk);
  return out;
}

}  // namespace

TEST(Dror, RemovesIsolatedNearPointInFrontOfWall) {
  RangeImage img = wall(10.0f);
  put(img, 8, 500, 3.0f);  // a flake on the ray of one wall pixel
  DrorFilter dror;
  dror.prepare(kGeometry);
  const Output out = run(dror, img);
  EXPECT_EQ(out.snow[img.index(0, 8, 500)], 1);
  EXPECT_FLOAT_EQ(out.score[img.index(0, 8, 500)], 1.0f);
  EXPECT_EQ(out.flagged(), 1u);
}

TEST(Dror, KeepsDenseWallIncludingImageBorders) {
  const RangeImage img = wall(10.0f);
  DrorFilter dror;
  dror.prepare(kGeometry);
  const Output out = run(dror, img);
  EXPECT_EQ(out.flagged(), 0u);
  EXPECT_FLOAT_EQ(out.score[img.index(0, 0, 0)], 0.0f);
}

TEST(Dror, EmptyPixelsAreNeverSnow) {
  RangeImage img(kGeometry);
  put(img, 3, 3, 5.0f);
  DrorFilter dror;
  dror.prepare(kGeometry);
  const Output out = run(dror, img);
  EXPECT_EQ(out.flagged(), 1u);  // only the lone real point
  EXPECT_EQ(out.snow[img.index(0, 3, 4)], 0);
  EXPECT_EQ(out.score[img.index(0, 3, 4)], 0.0f);
}

TEST(Dror, TwoCloseFlakesAreStillBelowMinNeighbours) {
  RangeImage img = wall(20.0f);
  put(img, 5, 100, 2.0f);
  put(img, 5, 101, 2.0f);  // 6 mm apart: one neighbour each, k_min is 3
  DrorFilter dror;
  dror.prepare(kGeometry);
  const Output out = run(dror, img);
  EXPECT_EQ(out.snow[img.index(0, 5, 100)], 1);
  EXPECT_EQ(out.snow[img.index(0, 5, 101)], 1);
  EXPECT_NEAR(out.score[img.index(0, 5, 100)], 2.0f / 3.0f, 1e-6f);
  DrorParams loose;
  loose.min_neighbours = 1;
  DrorFilter dror1(loose);
  dror1.prepare(kGeometry);
  const Output out1 = run(dror1, img);
  EXPECT_EQ(out1.snow[img.index(0, 5, 100)], 0);
}

TEST(Dror, ColumnsWrapAroundTheRotation) {
  // Three points straddling column 0 / 2047: neighbours only through the wrap.
  RangeImage img(kGeometry);
  put(img, 4, kCols - 2, 5.0f);
  put(img, 4, kCols - 1, 5.0f);
  put(img, 4, 0, 5.0f);
  put(img, 4, 1, 5.0f);
  DrorParams p;
  p.min_neighbours = 2;
  DrorFilter wrapped(p);
  wrapped.prepare(kGeometry);
  EXPECT_EQ(run(wrapped, img).snow[img.index(0, 4, 0)], 0);
  p.window.wrap_columns = false;
  DrorFilter clipped(p);
  clipped.prepare(kGeometry);
  // Without wrap the point at column 0 sees only column 1.
  EXPECT_EQ(run(clipped, img).snow[img.index(0, 4, 0)], 1);
}

TEST(Dror, ReportsMisuseWithoutTouchingOutputs) {
  DrorFilter dror;
  const RangeImage img = wall(10.0f);
  Output out;
  EXPECT_EQ(dror.filter(img, nullptr, out.score, out.snow), FilterStatus::kNotPrepared);
  dror.prepare(kGeometry);
  std::vector<float> short_score(10);
  EXPECT_EQ(dror.filter(img, nullptr, short_score, out.snow), FilterStatus::kOutputSizeMismatch);
  const RangeImage other(RangeImageGeometry{8, 64, 1});
  EXPECT_EQ(dror.filter(other, nullptr, out.score, out.snow), FilterStatus::kGeometryMismatch);
  EXPECT_EQ(out.snow[0], 7);  // untouched
  EXPECT_THROW(dror.prepare(RangeImageGeometry{0, 0, 1}), std::invalid_argument);
  DrorParams bad;
  bad.min_neighbours = 0;
  DrorFilter bad_filter(bad);
  EXPECT_THROW(bad_filter.prepare(kGeometry), std::invalid_argument);
}

// The paper's alpha is its sensor's resolution: by default each sensor's own, so that the
// search radius follows the point spacing of a 1024-column Ouster as well as of a 2048-column
// grid (with the paper's fixed 0.16 deg, a 1024-column wall has no neighbour within 3 alpha r).
TEST(Dror, AzimuthResolutionIsTheSensorsOwnUnlessSet) {
  DrorFilter by_sensor;
  by_sensor.prepare(kGeometry);
  EXPECT_FLOAT_EQ(by_sensor.azimuth_resolution_deg(), 360.0f / kCols);
  by_sensor.prepare(RangeImageGeometry{kRows, 1024, 1});
  EXPECT_FLOAT_EQ(by_sensor.azimuth_resolution_deg(), 360.0f / 1024);
  DrorParams fixed;
  fixed.azimuth_resolution_deg = 0.16f;
  DrorFilter paper(fixed);
  paper.prepare(RangeImageGeometry{kRows, 1024, 1});
  EXPECT_FLOAT_EQ(paper.azimuth_resolution_deg(), 0.16f);
  DrorParams negative;
  negative.azimuth_resolution_deg = -1.0f;
  DrorFilter bad(negative);
  EXPECT_THROW(bad.prepare(kGeometry), std::invalid_argument);
}

TEST(Dsor, RemovesIsolatedNearPointAndKeepsWalls) {
  RangeImage img = near_and_far_walls();
  put(img, 8, 300, 3.0f);  // in front of the 8 m wall
  DsorFilter dsor;
  dsor.prepare(kGeometry);
  const Output out = run(dsor, img);
  EXPECT_EQ(out.snow[img.index(0, 8, 300)], 1);
  EXPECT_EQ(out.flagged(), 1u);
}

TEST(Dsor, PointShortOfNeighboursInWindowIsSnow) {
  RangeImage img(kGeometry);
  put(img, 2, 10, 4.0f);
  put(img, 2, 11, 4.0f);
  DsorFilter dsor;  // k = 5
  dsor.prepare(kGeometry);
  const Output out = run(dsor, img);
  EXPECT_EQ(out.flagged(), 2u);
  EXPECT_FLOAT_EQ(out.score[img.index(0, 2, 10)], 1.0f);
}

TEST(Dsor, RejectsTooManyNeighbours) {
  DsorParams p;
  p.neighbours = DsorParams::kMaxNeighbours + 1;
  DsorFilter dsor(p);
  EXPECT_THROW(dsor.prepare(kGeometry), std::invalid_argument);
}

TEST(Lior, RemovesDimIsolatedPointOnly) {
  RangeImage img = wall(8.0f, 0.0f);  // a dim but dense surface is restored by the ROR stage
  put(img, 8, 500, 3.0f, 2.0f);       // dim flake
  put(img, 8, 900, 3.0f, 100.0f);     // bright flake: LIOR's premise says not snow
  LiorFilter lior;
  lior.prepare(kGeometry);
  const Output out = run(lior, img);
  EXPECT_EQ(out.snow[img.index(0, 8, 500)], 1);
  EXPECT_EQ(out.snow[img.index(0, 8, 900)], 0);
  EXPECT_EQ(out.flagged(), 1u);
}

TEST(Lior, IgnoresReturnsBeyondDetectionRange) {
  RangeImage img(kGeometry);
  put(img, 8, 500, 80.0f, 0.0f);
  put(img, 8, 700, 50.0f, 0.0f);
  LiorFilter lior;
  lior.prepare(kGeometry);
  const Output out = run(lior, img);
  EXPECT_EQ(out.snow[img.index(0, 8, 500)], 0);
  EXPECT_EQ(out.snow[img.index(0, 8, 700)], 1);
}

TEST(FreeSpace, FlagsPointInFrontOfLastScansSurfaceNotBehindIt) {
  const RangeImage previous = wall(8.0f);
  RangeImage current = wall(8.0f);
  put(current, 8, 500, 3.0f);   // in space the previous scan saw empty
  put(current, 8, 600, 12.0f);  // behind the previous surface (it moved away): not snow
  put(current, 8, 700, 7.8f);   // in front, but within the margin
  FreeSpaceFilter fs;
  fs.prepare(kGeometry);
  const Output out = run(fs, current, &previous);
  EXPECT_EQ(out.snow[current.index(0, 8, 500)], 1);
  EXPECT_EQ(out.snow[current.index(0, 8, 600)], 0);
  EXPECT_EQ(out.snow[current.index(0, 8, 700)], 0);
  EXPECT_EQ(out.flagged(), 1u);
  EXPECT_NEAR(out.score[current.index(0, 8, 500)], 5.0f / 8.0f, 1e-5f);
}

TEST(FreeSpace, FirstScanAndEmptyPreviousRaysFlagNothing) {
  RangeImage current = wall(8.0f);
  put(current, 8, 500, 3.0f);
  FreeSpaceFilter fs;
  fs.prepare(kGeometry);
  EXPECT_EQ(run(fs, current, nullptr).flagged(), 0u);
  const RangeImage empty_previous(kGeometry);  // sky: nothing measured along any ray
  EXPECT_EQ(run(fs, current, &empty_previous).flagged(), 0u);
}

TEST(FreeSpace, WindowRequiresClearingEveryNeighbouringRay) {
  RangeImage previous = wall(8.0f);
  put(previous, 8, 501, 2.0f);  // the previous scan had something near on the next ray
  RangeImage current = wall(8.0f);
  put(current, 8, 500, 3.0f);
  FreeSpaceParams p;
  FreeSpaceFilter same_ray(p);
  same_ray.prepare(kGeometry);
  EXPECT_EQ(run(same_ray, current, &previous).snow[current.index(0, 8, 500)], 1);
  p.window = Window{1, 1, true};
  FreeSpaceFilter widened(p);
  widened.prepare(kGeometry);
  EXPECT_EQ(run(widened, current, &previous).snow[current.index(0, 8, 500)], 0);
}

TEST(FreeSpace, PreviousOfAnotherGeometryIsRejected) {
  FreeSpaceFilter fs;
  fs.prepare(kGeometry);
  const RangeImage current = wall(8.0f);
  const RangeImage previous(RangeImageGeometry{8, 64, 1});
  Output out;
  EXPECT_EQ(fs.filter(current, &previous, out.score, out.snow), FilterStatus::kGeometryMismatch);
}

TEST(FreeSpaceDror, KeepsAnObjectThatMovedInAndRemovesTheFlake) {
  const RangeImage previous = wall(10.0f);
  RangeImage current = wall(10.0f);
  for (std::uint32_t r = 4; r < 10; ++r)
    for (std::uint32_t c = 200; c < 230; ++c) put(current, r, c, 4.0f);  // a car pulled in
  put(current, 8, 900, 3.0f);                                            // a flake
  FreeSpaceFilter fs_only;
  fs_only.prepare(kGeometry);
  EXPECT_GT(run(fs_only, current, &previous).flagged(), 100u);  // free space alone eats the car
  FreeSpaceDrorFilter both;
  both.prepare(kGeometry);
  const Output out = run(both, current, &previous);
  EXPECT_EQ(out.snow[current.index(0, 8, 900)], 1);
  EXPECT_EQ(out.flagged(), 1u);
}

TEST(FreeSpaceAndSpatialFilters, FactoryBuildsEveryNamedFilter) {
  for (const char* name : {"dror", "dsor", "lior", "freespace", "freespace+dror"}) {
    const auto f = make_filter(name);
    ASSERT_NE(f, nullptr) << name;
    EXPECT_EQ(f->name(), name);
  }
  EXPECT_EQ(make_filter("median"), nullptr);
  EXPECT_TRUE(make_filter("freespace")->temporal());
  EXPECT_FALSE(make_filter("dror")->temporal());
}

TEST(FreeSpaceAndSpatialFilters, NoFilterAllocatesPerFrame) {
  const RangeImage previous = near_and_far_walls();
  RangeImage current = near_and_far_walls();
  put(current, 8, 300, 3.0f);
  Output out;
  for (const char* name : {"dror", "dsor", "lior", "freespace", "freespace+dror"}) {
    auto f = make_filter(name);
    f->prepare(kGeometry);
    ASSERT_EQ(f->filter(current, &previous, out.score, out.snow), FilterStatus::kOk);
    const std::uint64_t before = ldn::test::allocation_count();
    const FilterStatus s = f->filter(current, &previous, out.score, out.snow);
    const std::uint64_t after = ldn::test::allocation_count();
    EXPECT_EQ(s, FilterStatus::kOk);
    EXPECT_EQ(after - before, 0u) << name;
  }
}

TEST(FreeSpace, EmptyPreviousRaysFollowTheConfiguredPolicy) {
  RangeImage previous = wall(8.0f);
  previous.set_pixel(previous.index(0, 8, 500), 0, 0, 0, 0, 0, ReturnType::kNone, 0);  // sky
  RangeImage current = wall(8.0f);
  put(current, 8, 500, 3.0f);
  put(current, 8, 900, 3.0f);
  FreeSpaceParams p;
  p.window = Window{0, 1, true};
  p.empty_previous = EmptyPrevious::kIgnore;  // the two neighbouring rays decide
  FreeSpaceFilter ignore(p);
  ignore.prepare(kGeometry);
  EXPECT_EQ(run(ignore, current, &previous).snow[current.index(0, 8, 500)], 1);
  p.empty_previous = EmptyPrevious::kVeto;
  FreeSpaceFilter veto(p);
  veto.prepare(kGeometry);
  const Output vetoed = run(veto, current, &previous);
  EXPECT_EQ(vetoed.snow[current.index(0, 8, 500)], 0);
  EXPECT_EQ(vetoed.snow[current.index(0, 8, 900)], 1);
  // Same-ray only: an empty ray is free space with kFree, no test with kIgnore.
  p.window = Window{0, 0, true};
  p.empty_previous = EmptyPrevious::kFree;
  FreeSpaceFilter free_ray(p);
  free_ray.prepare(kGeometry);
  EXPECT_EQ(run(free_ray, current, &previous).snow[current.index(0, 8, 500)], 1);
  p.empty_previous = EmptyPrevious::kIgnore;
  FreeSpaceFilter ignore_ray(p);
  ignore_ray.prepare(kGeometry);
  EXPECT_EQ(run(ignore_ray, current, &previous).snow[current.index(0, 8, 500)], 0);
}

TEST(FreeSpace, FarthestSurfaceSeesPastAFlakeInThePreviousScan) {
  RangeImage previous = wall(8.0f);
  put(previous, 8, 500, 2.0f);  // last scan caught a flake on this ray
  RangeImage current = wall(8.0f);
  put(current, 8, 500, 4.0f);  // a new flake, behind the old one but well in front of the wall
  FreeSpaceParams p;
  p.window = Window{0, 1, true};
  FreeSpaceFilter nearest(p);
  nearest.prepare(kGeometry);
  EXPECT_EQ(run(nearest, current, &previous).snow[current.index(0, 8, 500)], 0);
  p.surface = PreviousSurface::kFarthest;
  FreeSpaceFilter farthest(p);
  farthest.prepare(kGeometry);
  const Output out = run(farthest, current, &previous);
  EXPECT_EQ(out.snow[current.index(0, 8, 500)], 1);
  EXPECT_EQ(out.flagged(), 1u);
}

TEST(FreeSpaceAndSpatialFilters, SettingsByKeyReachTheFilters) {
  FilterSettings s;
  apply_setting(s, "dror.min_neighbours=1");
  apply_setting(s, "dror.half_cols", 2);
  apply_setting(s, "dsor.std_multiplier=0.5");
  apply_setting(s, "lior.intensity_threshold=20");
  apply_setting(s, "freespace.empty_previous=2");
  apply_setting(s, "freespace.surface=1");
  apply_setting(s, "freespace.margin_m=1e-1");
  EXPECT_EQ(s.dror.min_neighbours, 1u);
  EXPECT_EQ(s.dror.window.half_cols, 2u);
  EXPECT_FLOAT_EQ(s.dsor.std_multiplier, 0.5f);
  EXPECT_FLOAT_EQ(s.lior.intensity_threshold, 20.0f);
  EXPECT_EQ(s.free_space.empty_previous, EmptyPrevious::kFree);
  EXPECT_EQ(s.free_space.surface, PreviousSurface::kFarthest);
  EXPECT_FLOAT_EQ(s.free_space.margin_m, 0.1f);
  // The settings change behaviour: with k_min = 1 two flakes side by side survive.
  RangeImage img = wall(20.0f);
  put(img, 5, 100, 2.0f);
  put(img, 5, 101, 2.0f);
  auto dror = make_filter("dror", s);
  dror->prepare(kGeometry);
  EXPECT_EQ(run(*dror, img).snow[img.index(0, 5, 100)], 0);
  for (const char* bad :
       {"dror.nope=1", "median.k=3", "dror", "dror.min_neighbours=x", "dror.min_neighbours=1.5",
        "dsor.neighbours=99", "freespace.empty_previous=3", "dror.radius_multiplier=inf"}) {
    try {
      apply_setting(s, std::string_view(bad));
      ADD_FAILURE() << bad << " accepted";
    } catch (const std::invalid_argument& e) {
      EXPECT_NE(std::string(e.what()).find("filter setting"), std::string::npos) << e.what();
    }
  }
}
