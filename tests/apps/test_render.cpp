// `lidar-denoise render` and `eval --render`: the PNG files, read back with libpng, show what the
// command reports (removed points, TP/FP/FN counts).

#include <gtest/gtest.h>
#include <unistd.h>

#include <algorithm>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <string>

#include "apps/cli_runner.hpp"
#include "common/test_data.hpp"
#include "ldn/viz/image.hpp"
#include "ldn/viz/render.hpp"

namespace {

namespace viz = ldn::viz;

std::filesystem::path render_dir(const std::string& name) {
  const auto dir =
      std::filesystem::temp_directory_path() / ("ldn_render_" + std::to_string(getpid())) / name;
  std::filesystem::remove_all(dir);
  return dir;
}

std::size_t count_if_pixels(const viz::Image& image, auto predicate) {
  return static_cast<std::size_t>(
      std::count_if(image.pixels().begin(), image.pixels().end(), predicate));
}

std::size_t coloured(const viz::Image& image) {
  return count_if_pixels(image, [](viz::Rgb c) { return !viz::is_grey(c); });
}

std::size_t pixels_of(const viz::Image& image, viz::Outcome o) {
  return count_if_pixels(image, [o](viz::Rgb c) { return c == viz::colour_of(o); });
}

const std::filesystem::path kBundled = ldn::test::source_file("pcaps/snowy_vlp32c.pcap");

TEST(CliRender, CaptureBeforeAfterAndBirdEyeShowTheRemovedPoints) {
  const auto dir = render_dir("capture");
  const Result r = run("render " + kBundled.string() + " --frame 2 --filter dror --out " +
                           dir.string() + " --json",
                       false);
  ASSERT_EQ(r.exit_code, 0) << r.out;
  const auto j = nlohmann::json::parse(r.out);
  EXPECT_EQ(j["rows"], 32);
  EXPECT_EQ(j["row_scale"], 4);
  const auto removed = j["removed"].get<std::size_t>();
  EXPECT_GT(removed, 0u) << "the bundled capture has snow";
  ASSERT_EQ(j["files"].size(), 3u);
  const viz::Image before = viz::read_png(j["files"][0].get<std::string>());
  const viz::Image after = viz::read_png(j["files"][1].get<std::string>());
  const viz::Image bev = viz::read_png(j["files"][2].get<std::string>());
  for (const viz::Image* range : {&before, &after}) {
    EXPECT_EQ(range->width(), j["cols"].get<std::uint32_t>());
    EXPECT_EQ(range->height(), 128u);
  }
  EXPECT_EQ(coloured(before), 0u) << "nothing is removed before filtering";
  EXPECT_EQ(coloured(after), 4 * removed) << "every removed point, and only those, coloured";
  EXPECT_EQ(bev.width(), 800u);
  EXPECT_EQ(bev.height(), 800u);
  EXPECT_GT(coloured(bev), 0u);
  EXPECT_LE(coloured(bev), removed);
  for (const auto& f : j["files"]) EXPECT_EQ(f.get<std::string>().rfind(dir.string(), 0), 0u);
}

TEST(CliRender, BadInputIsAClearErrorAndNonZeroExit) {
  const auto dir = render_dir("errors");
  Result r = run("render /nonexistent/capture.pcap --out " + dir.string(), true);
  EXPECT_NE(r.exit_code, 0);
  EXPECT_NE(r.out.find("/nonexistent/capture.pcap"), std::string::npos) << r.out;
  // An output directory that cannot be created: below a regular file (also for root).
  std::filesystem::create_directories(dir);
  std::ofstream(dir / "file") << "x";
  r = run("render " + kBundled.string() + " --out " + (dir / "file" / "pictures").string(), true);
  EXPECT_NE(r.exit_code, 0);
  EXPECT_NE(r.out.find("lidar-denoise: error:"), std::string::npos) << r.out;
  EXPECT_NE(r.out.find("file/pictures"), std::string::npos) << r.out;
  r = run("render " + kBundled.string() + " --frame 99 --out " + dir.string(), true);
  EXPECT_NE(r.exit_code, 0);
  EXPECT_NE(r.out.find("no complete frame 99"), std::string::npos) << r.out;
  r = run("render --out " + dir.string(), true);
  EXPECT_NE(r.exit_code, 0);
  EXPECT_NE(r.out.find("a capture file or --dataset"), std::string::npos) << r.out;
  r = run("render " + kBundled.string() + " --filter 4dn --out " + dir.string(), true);
  EXPECT_NE(r.exit_code, 0);
  EXPECT_NE(r.out.find("--weights"), std::string::npos) << r.out;
}

// The confusion picture colours each pixel by the outcome of the point the filter saw there:
// exactly eval's single and nearest returns, which the JSON reports.
TEST(CliRender, EvalRenderColoursMatchTheCountsEvalReports) {
  const auto scans = ldn::test::shared_data("snowykitti-dev/sequences/22");
  LDN_REQUIRE_SHARED_DATA(scans);
  const auto dir = render_dir("eval");
  const Result r = run("eval --dataset " + scans.string() +
                           " --filter dror --frames 3-3 --json --render " + dir.string(),
                       false);
  ASSERT_EQ(r.exit_code, 0) << r.out;
  const auto j = nlohmann::json::parse(r.out);
  ASSERT_EQ(j["render"].size(), 5u);
  const auto confusion_path = dir / "22_000003_confusion.png";
  ASSERT_TRUE(std::filesystem::exists(confusion_path));
  const viz::Image confusion = viz::read_png(confusion_path);
  EXPECT_EQ(confusion.width(), 2048u);
  EXPECT_EQ(confusion.height(), 128u);  // 64 rows, 2 image rows each
  const auto& single = j["per_return"]["single"];
  const auto& nearest = j["per_return"]["nearest"];
  const auto expected = [&](const char* key) {
    return 2 * (single[key].get<std::size_t>() + nearest[key].get<std::size_t>());
  };
  EXPECT_GT(expected("tp"), 0u);
  EXPECT_EQ(pixels_of(confusion, viz::Outcome::kTruePositive), expected("tp"));
  EXPECT_EQ(pixels_of(confusion, viz::Outcome::kFalsePositive), expected("fp"));
  EXPECT_EQ(pixels_of(confusion, viz::Outcome::kFalseNegative), expected("fn"));
  EXPECT_EQ(pixels_of(confusion, viz::Outcome::kTrueNegative), expected("tn"));
  const viz::Image bev = viz::read_png(dir / "22_000003_bev_confusion.png");
  EXPECT_GT(pixels_of(bev, viz::Outcome::kTruePositive), 0u);
  EXPECT_GT(pixels_of(bev, viz::Outcome::kFalseNegative), 0u);
}

TEST(CliRender, DatasetFrameGetsTheConfusionPicturesToo) {
  const auto scans = ldn::test::shared_data("snowykitti-dev/sequences/22");
  LDN_REQUIRE_SHARED_DATA(scans);
  const auto dir = render_dir("dataset");
  const Result r = run("render --dataset " + scans.string() +
                           " --frame 5 --filter dror --json --out " + dir.string(),
                       false);
  ASSERT_EQ(r.exit_code, 0) << r.out;
  const auto j = nlohmann::json::parse(r.out);
  ASSERT_EQ(j["scans"].size(), 1u);
  EXPECT_EQ(j["scans"][0]["frame"], 5);
  ASSERT_EQ(j["files"].size(), 5u);
  const viz::Image after = viz::read_png(dir / "22_000005_after.png");
  const viz::Image confusion = viz::read_png(dir / "22_000005_confusion.png");
  const auto removed_pixels =
      j["scans"][0]["pixels_tp"].get<std::size_t>() + j["scans"][0]["pixels_fp"].get<std::size_t>();
  EXPECT_EQ(coloured(after), 2 * removed_pixels);
  EXPECT_EQ(pixels_of(confusion, viz::Outcome::kTruePositive) +
                pixels_of(confusion, viz::Outcome::kFalsePositive),
            2 * removed_pixels);
}

}  // namespace
