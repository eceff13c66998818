#include <gtest/gtest.h>

#include <cmath>
#include <vector>

#include "ldn/rt/cloud.hpp"
#include "wire_reader.hpp"

namespace ldn::rt {
namespace {

using test::le_f32;
using test::le_u16;

struct Scene {
  core::RangeImage image{core::RangeImageGeometry{3, 4, 1}};
  FilterResult result;
  Scene() {
    result.prepare(image.geometry());
    // Pixel (r, c) valid unless r == 1 && c == 2; removed (snow) when r == 2 && c == 0.
    for (std::uint32_t r = 0; r < 3; ++r) {
      for (std::uint32_t c = 0; c < 4; ++c) {
        const std::size_t p = image.index(0, r, c);
        if (r == 1 && c == 2) continue;
        image.set_pixel(p, 5.0f, 1.0f + r, 2.0f + c, -0.5f * r, 10.0f * c,
                        core::ReturnType::kSingle, 1000000u * (c + 1));
        const bool snow = r == 2 && c == 0;
        result.keep[p] = snow ? 0 : 1;
        result.snow_prob[p] = snow ? 0.9f : 0.1f;
      }
    }
    result.recount(image);
  }
};

TEST(RtCloud, OrganizedKeepsTheGridWithNaNHoles) {
  Scene s;
  std::vector<std::uint8_t> buf(max_cloud_bytes(s.image.geometry()));
  const auto shape =
      fill_cloud(s.image, s.result, CloudSelection::kKept, CloudLayout::kOrganized, buf);
  EXPECT_EQ(shape.height, 3u);
  EXPECT_EQ(shape.width, 4u);
  EXPECT_EQ(shape.points, 10u);
  ASSERT_EQ(shape.bytes, 12u * kPointStep);
  for (std::uint32_t r = 0; r < 3; ++r) {
    for (std::uint32_t c = 0; c < 4; ++c) {
      const std::uint8_t* pt = buf.data() + (r * 4 + c) * kPointStep;
      const bool hole = (r == 1 && c == 2) || (r == 2 && c == 0);
      if (hole) {
        EXPECT_TRUE(std::isnan(le_f32(pt + 0))) << r << "," << c;
        EXPECT_TRUE(std::isnan(le_f32(pt + 4)));
        EXPECT_TRUE(std::isnan(le_f32(pt + 8)));
        continue;
      }
      EXPECT_FLOAT_EQ(le_f32(pt + 0), 1.0f + r);
      EXPECT_FLOAT_EQ(le_f32(pt + 4), 2.0f + c);
      EXPECT_FLOAT_EQ(le_f32(pt + 8), -0.5f * r);
      EXPECT_FLOAT_EQ(le_f32(pt + 12), 10.0f * c);
      EXPECT_EQ(le_u16(pt + 16), r);
      EXPECT_FLOAT_EQ(le_f32(pt + 20), 0.001f * (c + 1));
      EXPECT_FLOAT_EQ(le_f32(pt + 24), 0.1f);
    }
  }
}

TEST(RtCloud, DenseHoldsOnlySelectedPointsInImageOrder) {
  Scene s;
  std::vector<std::uint8_t> buf(max_cloud_bytes(s.image.geometry()));
  const auto kept = fill_cloud(s.image, s.result, CloudSelection::kKept, CloudLayout::kDense, buf);
  EXPECT_EQ(kept.height, 1u);
  EXPECT_EQ(kept.width, 10u);
  EXPECT_EQ(kept.bytes, 10u * kPointStep);
  const auto snow =
      fill_cloud(s.image, s.result, CloudSelection::kRemoved, CloudLayout::kDense, buf);
  ASSERT_EQ(snow.width, 1u);
  EXPECT_FLOAT_EQ(le_f32(buf.data() + 0), 3.0f);   // x of (2, 0)
  EXPECT_EQ(le_u16(buf.data() + 16), 2u);          // ring
  EXPECT_FLOAT_EQ(le_f32(buf.data() + 24), 0.9f);  // snow_prob
  const auto raw = fill_cloud(s.image, s.result, CloudSelection::kAll, CloudLayout::kDense, buf);
  EXPECT_EQ(raw.width, 11u);
}

TEST(RtCloud, TooSmallBufferWritesNothing) {
  Scene s;
  std::vector<std::uint8_t> buf(kPointStep);
  const auto shape = fill_cloud(s.image, s.result, CloudSelection::kKept, CloudLayout::kDense, buf);
  EXPECT_EQ(shape.bytes, 0u);
  EXPECT_EQ(shape.width, 0u);
}

TEST(RtCloud, FieldTableMatchesTheDocumentedLayout) {
  ASSERT_EQ(std::size(kCloudFields), 7u);
  EXPECT_STREQ(kCloudFields[4].name, "ring");
  EXPECT_EQ(kCloudFields[4].datatype, 4);  // UINT16
  EXPECT_EQ(kCloudFields[6].offset + 4, kPointStep);
}

}  // namespace
}  // namespace ldn::rt
