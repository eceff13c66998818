#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>
#include <fstream>

#include "common/frame_compare.hpp"
#include "ldn/core/point_export.hpp"
#include "ldn/core/range_image.hpp"

using ldn::core::RangeImage;
using ldn::core::RangeImageGeometry;
using ldn::core::ReturnType;

TEST(RangeImage, AllocatesStructureOfArraysForEveryLayer) {
  RangeImage image(RangeImageGeometry{4, 10, 2});
  EXPECT_EQ(image.range_m.size(), 80u);
  EXPECT_EQ(image.column_time_ns.size(), 10u);
  EXPECT_EQ(image.index(1, 2, 3), (1u * 4 + 2) * 10 + 3);
  EXPECT_EQ(image.count_valid(), 0u);
  EXPECT_EQ(image.count_missing_columns(), 10u);
}

TEST(RangeImage, ClearResetsContentsButKeepsStorage) {
  RangeImage image(RangeImageGeometry{2, 3, 1});
  const float* storage = image.range_m.data();
  image.set_pixel(image.index(0, 1, 2), 5.0f, 1, 2, 3, 7, ReturnType::kSingle, 10);
  image.set_column(2, 1234);
  image.info.frame_id = 9;
  EXPECT_EQ(image.count_valid(), 1u);
  EXPECT_EQ(image.count_missing_columns(), 2u);
  image.clear();
  EXPECT_EQ(image.count_valid(), 0u);
  EXPECT_EQ(image.count_missing_columns(), 3u);
  EXPECT_EQ(image.info.frame_id, 0u);
  EXPECT_EQ(image.range_m.data(), storage);
}

TEST(RangeImage, ClearingColumnBandsTouchesOnlyThosePixelsAndTogetherEqualsClear) {
  // Every pixel of both layers written, every column measured.
  RangeImage image(RangeImageGeometry{3, 8, 2});
  for (std::uint32_t l = 0; l < 2; ++l)
    for (std::uint32_t r = 0; r < 3; ++r)
      for (std::uint32_t c = 0; c < 8; ++c)
        image.set_pixel(image.index(l, r, c), 1.0f + c, 2, 3, 4, 5, ReturnType::kLast, 6 + c);
  for (std::uint32_t c = 0; c < 8; ++c) image.set_column(c, 100 + c);
  image.info.frame_id = 7;

  image.clear_pixel_columns(2, 5);
  for (std::uint32_t l = 0; l < 2; ++l)
    for (std::uint32_t r = 0; r < 3; ++r)
      for (std::uint32_t c = 0; c < 8; ++c) {
        const std::size_t px = image.index(l, r, c);
        const bool cleared = c >= 2 && c < 5;
        EXPECT_EQ(image.range_m[px], cleared ? 0.0f : 1.0f + c) << l << " " << r << " " << c;
        EXPECT_EQ(image.x_m[px], cleared ? 0.0f : 2.0f);
        EXPECT_EQ(image.y_m[px], cleared ? 0.0f : 3.0f);
        EXPECT_EQ(image.z_m[px], cleared ? 0.0f : 4.0f);
        EXPECT_EQ(image.intensity[px], cleared ? 0.0f : 5.0f);
        EXPECT_EQ(image.return_type[px], cleared ? ReturnType::kNone : ReturnType::kLast);
        EXPECT_EQ(image.time_offset_ns[px], cleared ? 0u : 6u + c);
      }
  // Columns and frame info are not pixels: untouched.
  EXPECT_EQ(image.count_missing_columns(), 0u);
  EXPECT_EQ(image.column_time_ns[3], 103);
  EXPECT_EQ(image.info.frame_id, 7u);
  image.clear_pixel_columns(5, 5);  // an empty band clears nothing
  EXPECT_EQ(image.count_valid(), 2u * 3 * 5);

  // The remaining bands and the columns: the same image as clear() makes.
  image.clear_pixel_columns(0, 2);
  image.clear_pixel_columns(5, 8);
  image.clear_columns_and_info();
  const RangeImage cleared(RangeImageGeometry{3, 8, 2});
  ldn::test::expect_same_frame(image, cleared);
  EXPECT_EQ(image.info.frame_id, 0u);
}

TEST(RangeImage, SwapExchangesStorageWithoutCopying) {
  RangeImage a(RangeImageGeometry{2, 3, 1});
  RangeImage b(RangeImageGeometry{2, 3, 1});
  a.set_pixel(0, 1.0f, 0, 0, 0, 0, ReturnType::kSingle, 0);
  const float* a_storage = a.range_m.data();
  a.swap(b);
  EXPECT_EQ(b.range_m.data(), a_storage);
  EXPECT_EQ(b.count_valid(), 1u);
  EXPECT_EQ(a.count_valid(), 0u);
}

TEST(RangeImage, CountsValidPixelsPerLayer) {
  RangeImage image(RangeImageGeometry{2, 2, 2});
  image.set_pixel(image.index(1, 0, 0), 3.0f, 1, 1, 1, 0, ReturnType::kLast, 0);
  EXPECT_EQ(image.count_valid(0), 0u);
  EXPECT_EQ(image.count_valid(1), 1u);
}

TEST(PointExport, KittiBinHoldsOnlyValidPoints) {
  RangeImage image(RangeImageGeometry{2, 2, 1});
  image.set_pixel(image.index(0, 1, 1), 3.0f, 1.5f, -2.0f, 0.25f, 40.0f, ReturnType::kSingle, 0);
  const auto path = std::filesystem::temp_directory_path() / "ldn_test_export.bin";
  ldn::core::write_kitti_bin(image, path);
  std::ifstream in(path, std::ios::binary);
  float values[5] = {};
  in.read(reinterpret_cast<char*>(values), sizeof(values));
  EXPECT_EQ(in.gcount(), static_cast<std::streamsize>(4 * sizeof(float)));
  EXPECT_FLOAT_EQ(values[0], 1.5f);
  EXPECT_FLOAT_EQ(values[1], -2.0f);
  EXPECT_FLOAT_EQ(values[2], 0.25f);
  EXPECT_FLOAT_EQ(values[3], 40.0f);
  std::filesystem::remove(path);
}

TEST(PointExport, OrganizedPcdWritesNanForMissingReturns) {
  RangeImage image(RangeImageGeometry{1, 2, 1});
  image.set_pixel(1, 3.0f, 1.0f, 2.0f, 3.0f, 4.0f, ReturnType::kSingle, 0);
  const auto path = std::filesystem::temp_directory_path() / "ldn_test_export.pcd";
  ldn::core::write_pcd(image, path, /*organized=*/true);
  std::ifstream in(path, std::ios::binary);
  std::string line;
  std::string last;
  while (std::getline(in, line)) {
    last = line;
    if (line == "DATA binary") break;
    if (line.rfind("WIDTH", 0) == 0) {
      EXPECT_EQ(line, "WIDTH 2");
    }
    if (line.rfind("POINTS", 0) == 0) {
      EXPECT_EQ(line, "POINTS 2");
    }
  }
  ASSERT_EQ(last, "DATA binary");
  float first_x = 0;
  in.read(reinterpret_cast<char*>(&first_x), sizeof(first_x));
  EXPECT_TRUE(std::isnan(first_x));
  std::filesystem::remove(path);
}
