#include <gtest/gtest.h>
#include <unistd.h>

#include <algorithm>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <string>
#include <vector>

#include "ldn/viz/image.hpp"
#include "ldn/viz/render.hpp"

namespace ldn::viz {
namespace {

std::filesystem::path temp_dir() {
  const auto dir = std::filesystem::temp_directory_path() / ("ldn_viz_" + std::to_string(getpid()));
  std::filesystem::create_directories(dir);
  return dir;
}

std::string error_of(const auto& action) {
  try {
    action();
  } catch (const std::runtime_error& e) {
    return e.what();
  }
  return "";
}

TEST(VizPng, WrittenImageReadsBackPixelForPixel) {
  Image image(37, 11);
  for (std::uint32_t y = 0; y < image.height(); ++y)
    for (std::uint32_t x = 0; x < image.width(); ++x)
      image.set(x, y,
                {static_cast<std::uint8_t>(7 * x), static_cast<std::uint8_t>(23 * y),
                 static_cast<std::uint8_t>(x ^ y)});
  const auto path = temp_dir() / "pattern.png";
  write_png(image, path);
  const Image back = read_png(path);
  ASSERT_EQ(back.width(), 37u);
  ASSERT_EQ(back.height(), 11u);
  EXPECT_TRUE(std::equal(back.pixels().begin(), back.pixels().end(), image.pixels().begin()));
}

TEST(VizPng, BadFilesAreClearErrors) {
  const auto dir = temp_dir();
  const auto missing = dir / "no-such-dir" / "x.png";
  std::string e = error_of([&] { write_png(Image(2, 2), missing); });
  EXPECT_NE(e.find(missing.string()), std::string::npos) << e;
  EXPECT_NE(e.find("cannot write"), std::string::npos) << e;
  e = error_of([&] { (void)read_png(dir / "absent.png"); });
  EXPECT_NE(e.find("absent.png: cannot read"), std::string::npos) << e;
  std::ofstream(dir / "text.png") << "not a picture";
  e = error_of([&] { (void)read_png(dir / "text.png"); });
  EXPECT_NE(e.find("not a PNG"), std::string::npos) << e;
  // A PNG cut short: the signature is right, the data ends early.
  write_png(Image(64, 64, {1, 2, 3}), dir / "whole.png");
  std::ifstream whole(dir / "whole.png", std::ios::binary);
  const std::string bytes((std::istreambuf_iterator<char>(whole)), {});
  std::ofstream(dir / "cut.png", std::ios::binary) << bytes.substr(0, 40);
  e = error_of([&] { (void)read_png(dir / "cut.png"); });
  EXPECT_NE(e.find("cut.png: invalid PNG"), std::string::npos) << e;
}

TEST(VizColours, RemovedIsNeverGreyAndKeptIsAlwaysGreyNotBlack) {
  for (int i = 0; i <= 100; ++i) {
    EXPECT_FALSE(is_grey(snow_colour(i / 100.0f))) << i;
    const Rgb kept = kept_colour(static_cast<float>(i), 80.0f);
    EXPECT_TRUE(is_grey(kept)) << i;
    EXPECT_GT(kept.r, 0) << i;
  }
  EXPECT_NE(snow_colour(0.0f), snow_colour(1.0f));
  EXPECT_EQ(snow_colour(2.0f), snow_colour(1.0f));  // clamped
  for (const Rgb c : kOutcomeColours)
    EXPECT_EQ(std::count(kOutcomeColours.begin(), kOutcomeColours.end(), c), 1);
}

core::RangeImage small_frame() {
  core::RangeImage frame({4, 6, 1});
  frame.set_pixel(frame.index(0, 0, 0), 5.0f, 5.0f, 0.0f, 0.0f, 1.0f, core::ReturnType::kSingle, 0);
  frame.set_pixel(frame.index(0, 2, 3), 9.0f, 0.0f, 9.0f, 0.0f, 1.0f, core::ReturnType::kSingle, 0);
  frame.set_pixel(frame.index(0, 3, 5), 2.0f, -2.0f, 0.0f, 0.0f, 1.0f, core::ReturnType::kSingle,
                  0);
  return frame;
}

TEST(VizRangeImage, KeptGreyRemovedBySnowProbabilityEmptyBlack) {
  const core::RangeImage frame = small_frame();
  std::vector<std::uint8_t> removed(frame.range_m.size(), 0);
  std::vector<float> prob(frame.range_m.size(), 0.0f);
  removed[frame.index(0, 2, 3)] = 1;
  prob[frame.index(0, 2, 3)] = 0.8f;
  RenderOptions options;
  options.row_scale = 3;
  const Image after = range_image(frame, removed, prob, options);
  ASSERT_EQ(after.width(), 6u);
  ASSERT_EQ(after.height(), 12u);
  for (std::uint32_t k = 0; k < 3; ++k) {
    EXPECT_EQ(after.at(0, k), kept_colour(5.0f, options.max_range_m));
    EXPECT_EQ(after.at(3, 6 + k), snow_colour(0.8f));
    EXPECT_EQ(after.at(5, 9 + k), kept_colour(2.0f, options.max_range_m));
  }
  EXPECT_EQ(after.at(1, 0), Rgb{});
  const Image before = range_image(frame, options);
  EXPECT_EQ(before.at(3, 6), kept_colour(9.0f, options.max_range_m));
  // Automatic scale: at least 128 image rows.
  EXPECT_EQ(range_image(frame, RenderOptions{}).height(), 128u);
  EXPECT_EQ(row_scale(RenderOptions{}, 32), 4u);
  EXPECT_EQ(row_scale(RenderOptions{}, 64), 2u);
}

TEST(VizBirdEye, ForwardIsUpLeftIsLeftAndSnowIsDrawnOnTop) {
  const core::RangeImage frame = small_frame();
  std::vector<std::uint8_t> removed(frame.range_m.size(), 0);
  removed[frame.index(0, 2, 3)] = 1;
  RenderOptions options;
  options.bev_metres_per_pixel = 0.25f;  // exact in binary: ±40 m is 320 × 320
  const Image bev = bird_eye(frame, removed, {}, options);
  ASSERT_EQ(bev.width(), 320u);
  ASSERT_EQ(bev.height(), 320u);
  EXPECT_EQ(bev.at(160, 140), kept_colour(5.0f, options.max_range_m));  // 5 m ahead
  EXPECT_EQ(bev.at(124, 160), snow_colour(1.0f));                       // 9 m to the left
  EXPECT_EQ(bev.at(160, 168), kept_colour(2.0f, options.max_range_m));  // 2 m behind
  const std::vector<PlanPoint> overlap = {
      {1.0f, 1.0f, {1, 1, 1}}, {1.0f, 1.0f, {9, 9, 9}}, {500.0f, 0.0f, {7, 7, 7}}};
  const Image drawn = bird_eye(overlap, options);
  EXPECT_EQ(drawn.at(156, 156), (Rgb{9, 9, 9}));
  EXPECT_EQ(std::count(drawn.pixels().begin(), drawn.pixels().end(), Rgb{7, 7, 7}), 0);
  EXPECT_EQ(bird_eye(overlap, RenderOptions{}).width(), 800u);
}

TEST(VizOutcomes, EveryOutcomeHasItsColour) {
  EXPECT_EQ(outcome_of(true, true), Outcome::kTruePositive);
  EXPECT_EQ(outcome_of(false, true), Outcome::kFalsePositive);
  EXPECT_EQ(outcome_of(true, false), Outcome::kFalseNegative);
  EXPECT_EQ(outcome_of(false, false), Outcome::kTrueNegative);
  const std::vector<Outcome> pixels = {Outcome::kTruePositive, Outcome::kNone,
                                       Outcome::kFalseNegative, Outcome::kFalsePositive};
  RenderOptions options;
  options.row_scale = 1;
  const Image image = range_image_of_outcomes(2, 2, pixels, options);
  EXPECT_EQ(image.at(0, 0), colour_of(Outcome::kTruePositive));
  EXPECT_EQ(image.at(1, 0), Rgb{});
  EXPECT_EQ(image.at(0, 1), colour_of(Outcome::kFalseNegative));
  EXPECT_EQ(image.at(1, 1), colour_of(Outcome::kFalsePositive));
}

}  // namespace
}  // namespace ldn::viz
