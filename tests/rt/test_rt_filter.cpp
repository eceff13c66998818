#include <gtest/gtest.h>

#include <cmath>
#include <memory>
#include <stdexcept>
#include <string>

#include "common/alloc_counter.hpp"
#include "common/test_data.hpp"
#include "ldn/core/filters/classical.hpp"
#include "ldn/core/nn/engine.hpp"
#include "ldn/core/nn/synthetic.hpp"
#include "ldn/rt/config.hpp"
#include "ldn/rt/engine_filter.hpp"
#include "ldn/rt/factory.hpp"
#include "ldn/rt/filter.hpp"

namespace ldn::rt {
namespace {

namespace cf = core::filters;

constexpr std::uint32_t kRows = 8;
constexpr std::uint32_t kCols = 360;

// A wall 10 m away filling every row and column, one isolated point floating at 2 m in front
// of it (pixel 3/100) unless `flake` is false, and one pixel without a return (5/7).
core::RangeImage make_scene(bool flake = true) {
  core::RangeImage img({kRows, kCols, 1});
  for (std::uint32_t r = 0; r < kRows; ++r) {
    for (std::uint32_t c = 0; c < kCols; ++c) {
      const float az = 6.2831853f * static_cast<float>(c) / static_cast<float>(kCols);
      const float el = 0.02f * (static_cast<float>(kRows) / 2 - static_cast<float>(r));
      const float range = 10.0f;
      img.set_pixel(img.index(0, r, c), range, range * std::cos(el) * std::cos(az),
                    range * std::cos(el) * std::sin(az), range * std::sin(el), 10.0f,
                    core::ReturnType::kSingle, 0);
    }
  }
  if (flake) {
    // The snowflake: 2 m away, its neighbours are all 8 m behind it.
    const std::size_t p = img.index(0, 3, 100);
    img.x_m[p] *= 0.2f;
    img.y_m[p] *= 0.2f;
    img.z_m[p] *= 0.2f;
    img.range_m[p] = 2.0f;
  }
  img.set_pixel(img.index(0, 5, 7), 0.0f, 0, 0, 0, 0, core::ReturnType::kNone, 0);
  return img;
}

std::size_t flake_pixel(const core::RangeImage& img) { return img.index(0, 3, 100); }

// The scene has 1 degree columns: DROR's azimuth resolution must say so, or the radius
// (paper default 0.16 degrees) is smaller than the wall's point spacing.
cf::FilterSettings scene_settings() {
  cf::FilterSettings s;
  s.dror.azimuth_resolution_deg = 1.0f;
  return s;
}

std::unique_ptr<ClassicalFilter> make_classical(std::string_view name,
                                                const cf::FilterSettings& s = scene_settings()) {
  return std::make_unique<ClassicalFilter>(cf::make_filter(name, s));
}

TEST(RtFilter, PassThroughKeepsEveryValidPoint) {
  const auto img = make_scene();
  FilterResult out;
  out.prepare(img.geometry());
  PassThroughFilter f;
  f.prepare(img.geometry());
  f.filter(img, out);
  EXPECT_EQ(out.kept, kRows * kCols - 1);
  EXPECT_EQ(out.removed, 0u);
  EXPECT_EQ(out.keep[img.index(0, 5, 7)], 0);
  EXPECT_EQ(out.keep[flake_pixel(img)], 1);
  EXPECT_FLOAT_EQ(out.snow_prob[flake_pixel(img)], 0.0f);
}

TEST(RtClassicalFilter, DrorRemovesAnIsolatedNearPointAndKeepsTheWall) {
  const auto img = make_scene();
  FilterResult out;
  out.prepare(img.geometry());
  auto f = make_classical("dror");
  EXPECT_STREQ(f->name(), "dror");
  f->prepare(img.geometry());
  f->filter(img, out);
  EXPECT_EQ(f->last_status(), cf::FilterStatus::kOk);
  const std::size_t flake = flake_pixel(img);
  EXPECT_EQ(out.keep[flake], 0);
  EXPECT_FLOAT_EQ(out.snow_prob[flake], 1.0f);   // no neighbour at all
  EXPECT_EQ(out.keep[img.index(0, 3, 101)], 1);  // the wall next to it
  EXPECT_FLOAT_EQ(out.snow_prob[img.index(0, 3, 101)], 0.0f);
  EXPECT_EQ(out.keep[img.index(0, 0, 0)], 1);  // image corner, wrap-around column
  EXPECT_EQ(out.keep[img.index(0, 5, 7)], 0);  // no return: never kept
  EXPECT_FLOAT_EQ(out.snow_prob[img.index(0, 5, 7)], 0.0f);
}

TEST(RtClassicalFilter, CountsMatchTheKeepMask) {
  const auto img = make_scene();
  FilterResult out;
  out.prepare(img.geometry());
  auto f = make_classical("dror");
  f->prepare(img.geometry());
  f->filter(img, out);
  EXPECT_EQ(out.removed, 1u);
  EXPECT_EQ(out.kept, kRows * kCols - 2);  // less the flake and the empty pixel
  std::uint32_t ones = 0;
  for (const auto k : out.keep) ones += k;
  EXPECT_EQ(ones, out.kept);
  FilterResult recount = out;
  recount.recount(img);
  EXPECT_EQ(recount.kept, out.kept);
  EXPECT_EQ(recount.removed, out.removed);
  // Stale counts from an earlier frame are overwritten, not accumulated.
  f->filter(make_scene(false), out);
  EXPECT_EQ(out.removed, 0u);
  EXPECT_EQ(out.kept, kRows * kCols - 1);
}

TEST(RtClassicalFilter, SnowProbIsTheWrappedFiltersScore) {
  // One neighbour short of k_min = 3: DROR's score is 1 - found / k_min.
  core::RangeImage img({4, 16, 1});
  img.set_pixel(img.index(0, 1, 1), 5.0f, 5.0f, 0.0f, 0.0f, 1, core::ReturnType::kSingle, 0);
  img.set_pixel(img.index(0, 1, 2), 5.0f, 5.0f, 0.01f, 0.0f, 1, core::ReturnType::kSingle, 0);
  img.set_pixel(img.index(0, 2, 1), 5.0f, 5.0f, 0.0f, 0.01f, 1, core::ReturnType::kSingle, 0);
  FilterResult out;
  out.prepare(img.geometry());
  auto f = make_classical("dror");
  f->prepare(img.geometry());
  f->filter(img, out);
  EXPECT_NEAR(out.snow_prob[img.index(0, 1, 1)], 1.0f / 3.0f, 1e-6f);
  EXPECT_EQ(out.keep[img.index(0, 1, 1)], 0);
  EXPECT_EQ(out.removed, 3u);
  EXPECT_EQ(out.kept, 0u);
}

TEST(RtClassicalFilter, TemporalFilterGetsThePreviousFrame) {
  auto f = make_classical("freespace");
  ASSERT_TRUE(f->wrapped().temporal());
  const auto wall = make_scene(false);
  const auto snowy = make_scene(true);
  FilterResult out;
  out.prepare(wall.geometry());
  f->prepare(wall.geometry());
  EXPECT_FALSE(f->has_previous());

  // First frame: nothing to compare with, nothing removed, even the flake.
  f->filter(snowy, out);
  EXPECT_EQ(out.removed, 0u);
  EXPECT_EQ(out.keep[flake_pixel(snowy)], 1);
  EXPECT_TRUE(f->has_previous());

  // The flake's pixel was at 2 m in the previous frame: the wall behind it now is not in
  // front of anything.
  f->filter(wall, out);
  EXPECT_EQ(out.removed, 0u);

  // Now the previous frame saw the wall there: the flake is in observed free space.
  f->filter(snowy, out);
  EXPECT_EQ(out.removed, 1u);
  EXPECT_EQ(out.keep[flake_pixel(snowy)], 0);
  EXPECT_GT(out.snow_prob[flake_pixel(snowy)], 0.5f);
  EXPECT_EQ(out.kept, kRows * kCols - 2);

  // prepare() forgets the previous frame.
  f->prepare(wall.geometry());
  EXPECT_FALSE(f->has_previous());
  f->filter(snowy, out);
  EXPECT_EQ(out.removed, 0u);
}

TEST(RtClassicalFilter, FreeSpaceAndDrorMustAgree) {
  auto f = make_classical("freespace+dror");
  ASSERT_TRUE(f->wrapped().temporal());
  const auto wall = make_scene(false);
  const auto snowy = make_scene(true);
  FilterResult out;
  out.prepare(wall.geometry());
  f->prepare(wall.geometry());
  f->filter(snowy, out);  // DROR alone would remove the flake; free space has no history yet
  EXPECT_EQ(out.removed, 0u);
  f->filter(wall, out);
  f->filter(snowy, out);
  EXPECT_EQ(out.removed, 1u);
  EXPECT_EQ(out.keep[flake_pixel(snowy)], 0);
}

TEST(RtClassicalFilter, NoAllocationPerFrame) {
  const auto wall = make_scene(false);
  const auto snowy = make_scene(true);
  for (const char* name : {"dror", "dsor", "lior", "freespace", "freespace+dror"}) {
    SCOPED_TRACE(name);
    auto f = make_classical(name);
    FilterResult out;
    out.prepare(wall.geometry());
    f->prepare(wall.geometry());
    const std::uint64_t before = ldn::test::allocation_count();
    for (int i = 0; i < 4; ++i) {
      f->filter(i % 2 == 0 ? wall : snowy, out);
    }
    EXPECT_EQ(ldn::test::allocation_count() - before, 0u);
    EXPECT_EQ(f->last_status(), cf::FilterStatus::kOk);
    EXPECT_EQ(f->rejected_frames(), 0u);
  }
}

TEST(RtClassicalFilter, FrameOfAnotherGeometryIsPassedThroughAndCounted) {
  auto f = make_classical("freespace+dror");
  const auto img = make_scene();
  f->prepare(img.geometry());
  FilterResult out;
  out.prepare(img.geometry());
  f->filter(img, out);
  ASSERT_TRUE(f->has_previous());

  core::RangeImage other({4, 16, 1});
  other.set_pixel(other.index(0, 1, 1), 5.0f, 5.0f, 0, 0, 1, core::ReturnType::kSingle, 0);
  FilterResult other_out;
  other_out.prepare(other.geometry());
  const std::uint64_t before = ldn::test::allocation_count();
  f->filter(other, other_out);
  EXPECT_EQ(ldn::test::allocation_count() - before, 0u);
  // Geometry and output size both differ; which one is reported is the wrapped filter's call.
  EXPECT_NE(f->last_status(), cf::FilterStatus::kOk);
  EXPECT_EQ(f->rejected_frames(), 1u);
  EXPECT_EQ(other_out.kept, 1u);
  EXPECT_EQ(other_out.removed, 0u);
  EXPECT_EQ(other_out.keep[other.index(0, 1, 1)], 1);
  EXPECT_EQ(other_out.keep[other.index(0, 0, 0)], 0);
  // The history is dropped rather than mixed with a frame of another shape.
  EXPECT_FALSE(f->has_previous());

  // Outputs sized for another geometry are rejected the same way, without writing past them.
  FilterResult small;
  small.prepare(other.geometry());
  f->filter(img, small);
  EXPECT_EQ(f->last_status(), cf::FilterStatus::kOutputSizeMismatch);
  EXPECT_EQ(f->rejected_frames(), 2u);
}

TEST(RtClassicalFilter, FilterBeforePrepareIsRejectedNotCrashed) {
  auto f = make_classical("dror");
  const auto img = make_scene();
  FilterResult out;
  out.prepare(img.geometry());
  f->filter(img, out);
  EXPECT_EQ(f->last_status(), cf::FilterStatus::kNotPrepared);
  EXPECT_EQ(f->rejected_frames(), 1u);
  EXPECT_EQ(out.kept, kRows * kCols - 1);
}

TEST(RtClassicalFilter, RejectsNonsense) {
  EXPECT_THROW(ClassicalFilter{nullptr}, std::invalid_argument);
  cf::FilterSettings bad = scene_settings();
  bad.dror.radius_multiplier = 0.0f;
  auto f = make_classical("dror", bad);
  EXPECT_THROW(f->prepare({kRows, kCols, 1}), std::invalid_argument);
  auto ok = make_classical("dror");
  EXPECT_ANY_THROW(ok->prepare({0, 0, 1}));
}

TEST(RtClassicalFilter, FactoryBuildsEveryConfiguredType) {
  struct Case {
    FilterType type;
    const char* name;
  };
  for (const Case c : {Case{FilterType::kPassThrough, "passthrough"},
                       Case{FilterType::kDror, "dror"}, Case{FilterType::kDsor, "dsor"},
                       Case{FilterType::kLior, "lior"}, Case{FilterType::kFreeSpace, "freespace"},
                       Case{FilterType::kFreeSpaceDror, "freespace+dror"}}) {
    SCOPED_TRACE(c.name);
    FilterConfig config;
    config.type = c.type;
    const auto f = make_filter(config);
    ASSERT_NE(f, nullptr);
    EXPECT_STREQ(f->name(), c.name);
    EXPECT_STREQ(to_string(c.type), c.name);
  }
}

TEST(RtClassicalFilter, FactoryPassesTheConfiguredParameters) {
  FilterConfig config;
  config.type = FilterType::kLior;
  config.classical.dror.min_neighbours = 7;
  config.classical.lior.intensity_threshold = 42.0f;
  const auto primary = make_filter(config);
  const auto* lior = dynamic_cast<const ClassicalFilter*>(primary.get());
  ASSERT_NE(lior, nullptr);
  const auto* lior_core = dynamic_cast<const cf::LiorFilter*>(&lior->wrapped());
  ASSERT_NE(lior_core, nullptr);
  EXPECT_FLOAT_EQ(lior_core->params().intensity_threshold, 42.0f);

  // The degraded-mode fallback is DROR with the dror parameters, whatever the primary is.
  const auto fallback = make_fallback(config);
  const auto* dror = dynamic_cast<const ClassicalFilter*>(fallback.get());
  ASSERT_NE(dror, nullptr);
  EXPECT_STREQ(dror->name(), "dror");
  const auto* dror_core = dynamic_cast<const cf::DrorFilter*>(&dror->wrapped());
  ASSERT_NE(dror_core, nullptr);
  EXPECT_EQ(dror_core->params().min_neighbours, 7u);
}

// The pipeline's 4dn stage and Engine::clean() (and so `eval`) must agree on every pixel,
// the one whose P(snow) equals the threshold included.
TEST(RtEngineFilter, PointAtExactlyTheThresholdIsKeptAsTheEngineKeepsIt) {
  core::RangeImage scan({16, 64, 1});
  core::nn::synthetic_scan(scan, 0.0f, 4);
  FilterConfig config;
  config.type = FilterType::kDenoiseNet;
  config.model = ldn::test::source_file("models/4denoisenet-hdl64.safetensors");
  FilterResult out;
  out.prepare(scan.geometry());
  EngineFilter probe(config);
  probe.prepare(scan.geometry());
  probe.filter(scan, out);
  // A valid pixel with a probability strictly between 0 and 1 becomes the threshold.
  std::size_t at = out.snow_prob.size();
  for (std::size_t p = 0; p < out.snow_prob.size() && at == out.snow_prob.size(); ++p) {
    if (scan.valid(p) && out.snow_prob[p] > 0.0f && out.snow_prob[p] < 1.0f) at = p;
  }
  ASSERT_LT(at, out.snow_prob.size());
  config.threshold = out.snow_prob[at];

  EngineFilter filter(config);
  filter.prepare(scan.geometry());
  filter.filter(scan, out);
  EXPECT_FLOAT_EQ(out.snow_prob[at], static_cast<float>(config.threshold));
  EXPECT_EQ(out.keep[at], 1) << "P(snow) == threshold is not snow";

  core::nn::EngineConfig engine_config;
  engine_config.geometry = scan.geometry();
  engine_config.snow_threshold = static_cast<float>(config.threshold);
  const auto engine = core::nn::Engine::create(core::nn::load_weights(config.model), engine_config);
  ASSERT_EQ(engine->run(scan), core::nn::RunStatus::kOk);
  core::RangeImage cleaned(scan.geometry());
  ASSERT_TRUE(engine->clean(scan, cleaned));
  for (std::size_t p = 0; p < scan.range_m.size(); ++p) {
    if (!scan.valid(p)) continue;
    EXPECT_EQ(out.keep[p] != 0, cleaned.valid(p)) << "pixel " << p;
  }
}

}  // namespace
}  // namespace ldn::rt
