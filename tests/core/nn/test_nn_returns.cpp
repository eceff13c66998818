// NnReturns: one network pass decides every return of a dual-return image (returns.hpp): the
// network sees each pixel's nearest return, and a farther return is voted by the nearest point
// of its 3 x 3 neighbourhood.

#include <gtest/gtest.h>

#include <cmath>
#include <limits>
#include <vector>

#include "ldn/core/nn/engine.hpp"
#include "ldn/core/nn/returns.hpp"
#include "ldn/core/nn/synthetic.hpp"
#include "ldn/core/nn/weights.hpp"

namespace nn = ldn::core::nn;
using ldn::core::RangeImage;
using ldn::core::ReturnType;

namespace {

// A return straight ahead along the pixel's ray, at `range` metres (row = elevation, col =
// azimuth, 1 degree apart: geometry only needs to be plausible here).
void put(RangeImage& image, std::uint32_t layer, std::uint32_t row, std::uint32_t col,
         float range) {
  const float az = static_cast<float>(col) * 0.0174533f, el = -static_cast<float>(row) * 0.0174533f;
  image.set_pixel(image.index(layer, row, col), range, range * std::cos(el) * std::cos(az),
                  range * std::cos(el) * std::sin(az), range * std::sin(el), 0.0f,
                  layer == 0 ? ReturnType::kStrongest : ReturnType::kLast, 0);
}

}  // namespace

TEST(NnReturns, NearestReturnLayerIsTheValidReturnWithTheSmallestRange) {
  RangeImage image({2, 4, 2});
  put(image, 0, 0, 0, 9.0f);
  put(image, 1, 0, 0, 3.0f);  // the nearer echo sits in the second layer
  put(image, 0, 0, 1, 5.0f);
  put(image, 1, 1, 1, 4.0f);  // only the second layer has a return
  put(image, 0, 1, 2, 2.0f);
  put(image, 1, 1, 2, 1.0f);
  image.x_m[image.index(1, 1, 2)] = std::numeric_limits<float>::quiet_NaN();  // unusable
  EXPECT_EQ(nn::nearest_return_layer(image, 0 * 4 + 0), 1);
  EXPECT_EQ(nn::nearest_return_layer(image, 0 * 4 + 1), 0);
  EXPECT_EQ(nn::nearest_return_layer(image, 1 * 4 + 1), 1);
  EXPECT_EQ(nn::nearest_return_layer(image, 1 * 4 + 2), 0);
  EXPECT_EQ(nn::nearest_return_layer(image, 0 * 4 + 3), -1);
}

TEST(NnReturns, AReturnBehindAFlakeIsVotedByItsWallNeighboursAndOneInACloudByTheCloud) {
  // A wall at 10 m fills a 3 x 5 patch; a flake at 4 m hides the wall in pixel (1, 2), whose
  // second return is the wall. Another pixel (1, 4) has two echoes inside a snow cloud.
  RangeImage image({3, 6, 2});
  for (std::uint32_t r = 0; r < 3; ++r)
    for (std::uint32_t c = 0; c < 4; ++c) put(image, 0, r, c, 10.0f);
  put(image, 0, 1, 2, 4.0f);   // flake (nearest)
  put(image, 1, 1, 2, 10.0f);  // wall behind it
  put(image, 0, 1, 4, 6.0f);   // cloud, nearer echo
  put(image, 1, 1, 4, 6.3f);   // cloud, farther echo
  put(image, 0, 0, 4, 6.2f);
  std::vector<float> pixel_p(18, 0.1f);  // the network's P(snow) per pixel
  pixel_p[1 * 6 + 2] = 0.95f;            // the flake
  pixel_p[1 * 6 + 4] = 0.9f;             // the cloud
  pixel_p[0 * 6 + 4] = 0.9f;
  EXPECT_FLOAT_EQ(nn::return_snow_probability(image, pixel_p, 0, 1 * 6 + 2), 0.95f);
  EXPECT_FLOAT_EQ(nn::return_snow_probability(image, pixel_p, 1, 1 * 6 + 2), 0.1f);
  EXPECT_FLOAT_EQ(nn::return_snow_probability(image, pixel_p, 1, 1 * 6 + 4), 0.9f);
  EXPECT_FLOAT_EQ(nn::return_snow_probability(image, pixel_p, 1, 0 * 6 + 0), 0.0f);  // no return

  std::vector<float> all(image.range_m.size());
  ASSERT_TRUE(nn::per_return_snow_probability(image, pixel_p, all));
  EXPECT_FLOAT_EQ(all[image.index(1, 1, 2)], 0.1f);
  EXPECT_FLOAT_EQ(all[image.index(0, 1, 2)], 0.95f);
  std::vector<float> too_small(3);
  EXPECT_FALSE(nn::per_return_snow_probability(image, pixel_p, too_small));
}

TEST(NnReturns, EngineSeesTheNearestReturnOfADualReturnImage) {
  // The same scene as one layer of nearest returns and as two layers with the nearer echo
  // sometimes in the second: the network must compute the same probabilities.
  RangeImage single({16, 64, 1}), dual({16, 64, 2}), previous({16, 64, 1});
  nn::synthetic_scan(single, 0.0f, 11);
  nn::synthetic_scan(previous, 0.2f, 12);
  for (std::size_t p = 0; p < single.geometry().pixels_per_layer(); ++p) {
    if (!single.valid(p)) continue;
    const float far = single.range_m[p] * 1.5f;
    const std::size_t near_slot = p % 3 == 0 ? p + dual.geometry().pixels_per_layer() : p;
    const std::size_t far_slot = p % 3 == 0 ? p : p + dual.geometry().pixels_per_layer();
    dual.set_pixel(near_slot, single.range_m[p], single.x_m[p], single.y_m[p], single.z_m[p], 0.0f,
                   ReturnType::kStrongest, 0);
    if (p % 2 == 0)
      dual.set_pixel(far_slot, far, single.x_m[p] * 1.5f, single.y_m[p] * 1.5f,
                     single.z_m[p] * 1.5f, 0.0f, ReturnType::kLast, 0);
  }
  nn::EngineConfig c;
  c.geometry = {16, 64, 1};
  auto engine = nn::Engine::create(nn::Weights::random(4), c);
  ASSERT_EQ(engine->run(previous), nn::RunStatus::kOk);
  ASSERT_EQ(engine->run(single), nn::RunStatus::kOk);
  const std::vector<float> want(engine->snow_probability().begin(),
                                engine->snow_probability().end());
  engine->reset();
  ASSERT_EQ(engine->run(previous), nn::RunStatus::kOk);
  ASSERT_EQ(engine->run(dual), nn::RunStatus::kOk);
  const std::vector<float> got(engine->snow_probability().begin(),
                               engine->snow_probability().end());
  EXPECT_EQ(got, want);
}

TEST(NnReturns, CleanRemovesSnowInEveryLayer) {
  RangeImage in({16, 64, 2}), out({16, 64, 2});
  nn::synthetic_scan(in, 0.0f, 21);
  // Second returns: a copy of every fourth pixel 2 m farther along the same ray.
  const std::size_t plane = in.geometry().pixels_per_layer();
  for (std::size_t p = 0; p < plane; p += 4) {
    if (!in.valid(p)) continue;
    const float k = (in.range_m[p] + 2.0f) / in.range_m[p];
    in.set_pixel(plane + p, in.range_m[p] + 2.0f, in.x_m[p] * k, in.y_m[p] * k, in.z_m[p] * k, 0.0f,
                 ReturnType::kLast, 0);
  }
  nn::EngineConfig c;
  c.geometry = {16, 64, 1};
  c.snow_threshold = 0.3f;
  auto engine = nn::Engine::create(nn::Weights::random(4), c);
  ASSERT_EQ(engine->run(in), nn::RunStatus::kOk);
  ASSERT_TRUE(engine->clean(in, out));
  const auto snow = engine->snow_probability();
  std::size_t removed_second = 0, kept_second = 0;
  for (std::size_t p = 0; p < plane; ++p) {
    for (std::uint32_t layer = 0; layer < 2; ++layer) {
      const std::size_t i = layer * plane + p;
      if (!in.valid(i)) continue;
      const bool snow_return = nn::return_snow_probability(in, snow, layer, p) > c.snow_threshold;
      EXPECT_EQ(out.valid(i), !snow_return) << "layer " << layer << " pixel " << p;
      if (layer == 1) (snow_return ? removed_second : kept_second) += 1;
    }
  }
  // Random weights put both decisions among the second returns.
  EXPECT_GT(removed_second + kept_second, 0u);
}

TEST(NnReturns, AReturnFarFromEverythingTheNetworkJudgedIsKept) {
  // A flake at 4 m hides a wall 40 m away, and every neighbour's nearest return is a flake of
  // the same cloud: no judged point lies within kMaxVoteDistanceM of the wall, so it stays.
  RangeImage image({3, 3, 2});
  for (std::uint32_t r = 0; r < 3; ++r)
    for (std::uint32_t c = 0; c < 3; ++c) put(image, 0, r, c, 4.0f + 0.1f * static_cast<float>(c));
  put(image, 1, 1, 1, 40.0f);                                // the wall, far behind
  put(image, 1, 0, 1, 4.0f + nn::kMaxVoteDistanceM - 0.5f);  // a second particle within reach
  const std::vector<float> pixel_p(9, 0.97f);                // the network calls every flake snow
  const std::size_t wall = 1 * 3 + 1, particle = 0 * 3 + 1;
  EXPECT_EQ(nn::voting_pixel(image, wall, image.x_m[image.index(1, 1, 1)],
                             image.y_m[image.index(1, 1, 1)], image.z_m[image.index(1, 1, 1)]),
            nn::kNoVotingPixel);
  EXPECT_FLOAT_EQ(nn::return_snow_probability(image, pixel_p, 1, wall), 0.0f);
  EXPECT_FLOAT_EQ(nn::return_snow_probability(image, pixel_p, 1, particle), 0.97f);
  EXPECT_FLOAT_EQ(nn::return_snow_probability(image, pixel_p, 0, wall), 0.97f);
}
