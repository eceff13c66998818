// SemanticKITTI / SnowyKITTI readers and writers, and ring tables derived from scans, on files
// made here and on the real dev sets.

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <fstream>
#include <numbers>
#include <set>
#include <string>
#include <vector>

#include "common/test_data.hpp"
#include "dataset_test_util.hpp"
#include "ldn/core/dataset/kitti.hpp"
#include "ldn/core/dataset/rings.hpp"
#include "ldn/core/range_image.hpp"

namespace {

namespace ds = ldn::core::dataset;
using ds::Point;
using ldn::test::TempDir;

void write_raw(const std::filesystem::path& path, const void* data, std::size_t bytes) {
  std::filesystem::create_directories(path.parent_path());
  std::ofstream out(path, std::ios::binary);
  out.write(static_cast<const char*>(data), static_cast<std::streamsize>(bytes));
}

bool same_bits(const Point& a, const Point& b) { return std::memcmp(&a, &b, sizeof(Point)) == 0; }

}  // namespace

TEST(DatasetSemanticKitti, WriterReaderRoundTripKeepsSnowClassesAndInstances) {
  TempDir tmp;
  const std::vector<Point> points = {
      {1.5f, -2.25f, 0.125f, 0.5f}, {10.0f, 3.0f, -1.7f, 0.0f}, {-4.0f, 0.1f, 0.2f, 0.99f}};
  const std::vector<std::uint32_t> labels = {ds::kSemanticKittiFallingSnow,
                                             (7u << 16) | ds::kSemanticKittiAccumulatedSnow, 40u};
  const auto seq = tmp.path() / "sequences" / "08";
  ds::write_scan(seq, ds::Layout::kSemanticKitti, 12, points, labels);
  EXPECT_TRUE(std::filesystem::exists(seq / "velodyne" / "000012.bin"));
  EXPECT_TRUE(std::filesystem::exists(seq / "labels" / "000012.label"));
  EXPECT_EQ(std::filesystem::file_size(seq / "velodyne" / "000012.bin"), 3u * 16u);

  const ds::Dataset dataset = ds::Dataset::open(tmp.path());
  EXPECT_EQ(dataset.layout(), ds::Layout::kSemanticKitti);
  ASSERT_EQ(dataset.frames().size(), 1u);
  EXPECT_EQ(dataset.frames()[0].sequence, "08");
  EXPECT_EQ(dataset.frames()[0].index, 12u);
  const ds::Scan scan = dataset.read(dataset.frames()[0]);
  ASSERT_EQ(scan.points.size(), 3u);
  for (std::size_t i = 0; i < 3; ++i) EXPECT_TRUE(same_bits(scan.points[i], points[i])) << i;
  EXPECT_EQ(scan.labels, labels);
  const std::uint16_t snow = ds::default_snow_label(dataset.layout());
  EXPECT_EQ(snow, 110);
  EXPECT_TRUE(ds::is_snow(scan.labels[0], snow));
  EXPECT_FALSE(ds::is_snow(scan.labels[1], snow));  // accumulated snow is a surface
  EXPECT_TRUE(ds::is_snow(scan.labels[1], 111));    // instance bits are ignored
  EXPECT_FALSE(ds::is_snow(scan.labels[2], snow));
}

TEST(DatasetSemanticKitti, SequenceDirectoryOpensDirectlyAndFramesAreSorted) {
  TempDir tmp;
  const std::vector<Point> one = {{1, 2, 3, 0}};
  const std::vector<std::uint32_t> lab = {0};
  for (std::uint32_t f : {5u, 1u, 3u})
    ds::write_scan(tmp.path() / "22", ds::Layout::kSemanticKitti, f, one, lab);
  const ds::Dataset dataset = ds::Dataset::open(tmp.path() / "22");
  ASSERT_EQ(dataset.frames().size(), 3u);
  EXPECT_EQ(dataset.frames()[0].index, 1u);
  EXPECT_EQ(dataset.frames()[2].index, 5u);
  EXPECT_EQ(dataset.frames()[0].sequence, "22");
  EXPECT_NE(dataset.find("22", 3), nullptr);
  EXPECT_EQ(dataset.find("22", 2), nullptr);
}

TEST(DatasetSemanticKitti, ExactDuplicatesAreKeptAndShareOnePixel) {
  TempDir tmp;
  const std::vector<Point> points = {{5, 1, 0, 0}, {5, 1, 0, 0}, {-3, 2, 0.5f, 0}};
  const std::vector<std::uint32_t> labels = {110, 110, 0};
  ds::write_scan(tmp.path(), ds::Layout::kSemanticKitti, 0, points, labels);
  const ds::Dataset dataset = ds::Dataset::open(tmp.path());
  const ds::Scan scan = dataset.read(dataset.frames().at(0));
  ASSERT_EQ(scan.points.size(), 3u);
  ldn::core::nn::SphericalProjector projector({}, 16);
  ldn::core::RangeImage image(ldn::core::RangeImageGeometry{64, 2048, 1});
  std::vector<std::int32_t> pixel(scan.points.size());
  const auto stats = ds::project_scan(projector, scan.points, image, pixel);
  ASSERT_TRUE(stats.has_value());
  EXPECT_EQ(pixel[0], pixel[1]);
  EXPECT_GE(pixel[0], 0);
  EXPECT_NE(pixel[0], pixel[2]);
  EXPECT_EQ(stats->distinct_pixels, 2u);
  EXPECT_EQ(stats->collisions, 1u);
  EXPECT_EQ(stats->dropped, 0u);
}

TEST(DatasetSemanticKitti, InvalidPointsAreDroppedWithTheirLabels) {
  TempDir tmp;
  const float nan = std::nanf("");
  const std::vector<Point> points = {{1, 1, 1, 0}, {nan, 0, 0, 0}, {0, 0, 0, 0}, {2, 2, 2, 0}};
  const std::vector<std::uint32_t> labels = {1, 2, 3, 4};
  ds::write_scan(tmp.path(), ds::Layout::kSemanticKitti, 0, points, labels);
  const ds::Scan scan = ds::read_scan(tmp.path() / "velodyne" / "000000.bin",
                                      tmp.path() / "labels" / "000000.label",
                                      ds::Layout::kSemanticKitti);
  EXPECT_EQ(scan.invalid_points, 2u);
  EXPECT_EQ(scan.labels, (std::vector<std::uint32_t>{1, 4}));
  EXPECT_EQ(scan.points.size(), 2u);
}

TEST(DatasetSnowyKitti, PaddingSlotsAreIgnoredAndLabelsStayAligned) {
  TempDir tmp;
  // Slots: real, pad, real, pad, pad, real (as the SnowyKITTI grid files store them).
  const float pad[4] = {-1, -1, -1, -1};
  std::vector<float> bin;
  std::vector<std::uint32_t> lab;
  const auto add = [&](const float* v, std::uint32_t l) {
    bin.insert(bin.end(), v, v + 4);
    lab.push_back(l);
  };
  const float a[4] = {1, 2, 3, 40}, b[4] = {4, 5, 6, 0}, c[4] = {-1, -1, -1, 7};
  add(a, 1), add(pad, 0), add(b, 0), add(pad, 0), add(pad, 0), add(c, 1);
  const auto seq = tmp.path() / "sequences" / "22";
  write_raw(seq / "snow_velodyne" / "000003.bin", bin.data(), bin.size() * 4);
  write_raw(seq / "snow_labels" / "000003.label", lab.data(), lab.size() * 4);
  const ds::Dataset dataset = ds::Dataset::open(tmp.path());
  EXPECT_EQ(dataset.layout(), ds::Layout::kSnowyKitti);
  EXPECT_EQ(ds::default_snow_label(dataset.layout()), 1);
  const ds::Scan scan = dataset.read(dataset.frames().at(0));
  EXPECT_EQ(scan.slots, 6u);
  EXPECT_EQ(scan.padding_slots, 3u);
  ASSERT_EQ(scan.points.size(), 3u);
  EXPECT_EQ(scan.labels, (std::vector<std::uint32_t>{1, 0, 1}));
  EXPECT_EQ(scan.points[2].intensity, 7.0f);  // -1 in x, y, z alone is a real point
  // The SemanticKITTI layout has no padding convention: the same bytes are all points.
  const ds::Scan as_semantic =
      ds::read_scan(seq / "snow_velodyne" / "000003.bin", std::nullopt, ds::Layout::kSemanticKitti);
  EXPECT_EQ(as_semantic.points.size(), 6u);
}

TEST(DatasetErrors, BadFilesAreClearErrorsNamingTheFile) {
  TempDir tmp;
  const auto bin = tmp.path() / "velodyne" / "000000.bin";
  const float five[5] = {1, 2, 3, 4, 5};
  write_raw(bin, five, sizeof five);
  try {
    (void)ds::read_scan(bin, std::nullopt, ds::Layout::kSemanticKitti);
    FAIL() << "truncated file accepted";
  } catch (const std::runtime_error& e) {
    EXPECT_NE(std::string(e.what()).find("000000.bin"), std::string::npos) << e.what();
  }
  const float eight[8] = {1, 2, 3, 4, 5, 6, 7, 8};
  write_raw(bin, eight, sizeof eight);
  const std::uint32_t three[3] = {0, 0, 0};
  const auto label = tmp.path() / "labels" / "000000.label";
  write_raw(label, three, sizeof three);
  try {
    (void)ds::read_scan(bin, label, ds::Layout::kSemanticKitti);
    FAIL() << "label count mismatch accepted";
  } catch (const std::runtime_error& e) {
    EXPECT_NE(std::string(e.what()).find("000000.label"), std::string::npos) << e.what();
  }
  EXPECT_THROW((void)ds::read_scan(tmp.path() / "missing.bin", std::nullopt,
                                   ds::Layout::kSemanticKitti),
               std::runtime_error);
  EXPECT_THROW((void)ds::Dataset::open(tmp.path() / "nothing"), std::runtime_error);
  EXPECT_THROW((void)ds::Dataset::open(tmp.path() / "labels"), std::runtime_error);
  write_raw(tmp.path() / "velodyne" / "scan_a.bin", eight, sizeof eight);
  EXPECT_THROW((void)ds::Dataset::open(tmp.path()), std::runtime_error);
  const std::vector<Point> pts(2);
  const std::vector<std::uint32_t> one_label = {0};
  EXPECT_THROW(ds::write_scan(tmp.path() / "w", ds::Layout::kSemanticKitti, 0, pts, one_label),
               std::invalid_argument);
}

TEST(DatasetSnowyKittiDev, RealScanReadsWithPaddingRemovedAndLabelsAligned) {
  const auto dir = ldn::test::shared_data("snowykitti-dev");
  LDN_REQUIRE_SHARED_DATA(dir / "sequences" / "22" / "snow_velodyne" / "000000.bin");
  const ds::Dataset dataset = ds::Dataset::open(dir);
  EXPECT_EQ(dataset.layout(), ds::Layout::kSnowyKitti);
  EXPECT_EQ(dataset.frames().size(), 40u);
  const ds::Scan scan = dataset.read(dataset.frames().at(0));
  EXPECT_EQ(scan.slots, 131072u);
  EXPECT_EQ(scan.padding_slots + scan.points.size() + scan.invalid_points, scan.slots);
  EXPECT_GT(scan.points.size(), 96000u);
  EXPECT_LT(scan.points.size(), 98000u);
  ASSERT_EQ(scan.labels.size(), scan.points.size());
  // Alignment: every real point under 1 m is snow (simulated flakes near the sensor), and snow
  // is about 2.9 % of the points. A label shifted by one padding slot breaks both.
  std::size_t snow = 0, near = 0, near_snow = 0;
  for (std::size_t i = 0; i < scan.points.size(); ++i) {
    const auto& p = scan.points[i];
    const bool s = ds::is_snow(scan.labels[i], ds::kSnowyKittiSnow);
    snow += s;
    if (std::sqrt(p.x * p.x + p.y * p.y + p.z * p.z) < 1.0f) {
      ++near;
      near_snow += s;
    }
  }
  EXPECT_GT(near, 0u);
  EXPECT_EQ(near_snow, near);
  const double share = static_cast<double>(snow) / static_cast<double>(scan.points.size());
  EXPECT_GT(share, 0.02);
  EXPECT_LT(share, 0.04);
}

TEST(DatasetSnowyKittiDev, ReprojectionPutsPointsInDistinctPixelsAndReportsCollisions) {
  const auto dir = ldn::test::shared_data("snowykitti-dev");
  LDN_REQUIRE_SHARED_DATA(dir / "sequences" / "22" / "snow_velodyne" / "000000.bin");
  const ds::Dataset dataset = ds::Dataset::open(dir);
  const ds::Scan scan = dataset.read(dataset.frames().at(0));
  ldn::core::nn::SphericalProjector projector({}, scan.points.size());
  ldn::core::RangeImage image(ldn::core::RangeImageGeometry{64, 2048, 1});
  std::vector<std::int32_t> pixel(scan.points.size());
  const auto stats = ds::project_scan(projector, scan.points, image, pixel);
  ASSERT_TRUE(stats.has_value());
  EXPECT_EQ(stats->dropped, 0u);
  std::set<std::int32_t> distinct(pixel.begin(), pixel.end());
  EXPECT_EQ(distinct.count(-1), 0u);
  EXPECT_EQ(distinct.size(), stats->distinct_pixels);
  EXPECT_EQ(stats->collisions, scan.points.size() - stats->distinct_pixels);
  EXPECT_GE(static_cast<double>(stats->distinct_pixels),
            0.99 * static_cast<double>(scan.points.size()))
      << stats->collisions << " collisions";
  // Every point sits in the pixel it reported; the winner of a shared pixel is the nearest.
  for (std::size_t i = 0; i < scan.points.size(); i += 97) {
    const auto& p = scan.points[i];
    const float r = std::sqrt(p.x * p.x + p.y * p.y + p.z * p.z);
    EXPECT_LE(image.range_m[static_cast<std::size_t>(pixel[i])], r + 1e-4f);
  }
}

namespace {

// Each point's row in `projection`.
std::vector<std::uint32_t> rows_of(const std::vector<Point>& points,
                                   const ldn::core::nn::ProjectionConfig& projection) {
  const ldn::core::nn::SphericalProjector projector(projection, 0);
  std::vector<std::uint32_t> rows;
  for (const Point& p : points)
    rows.push_back(projector.row_of(p, std::sqrt(p.x * p.x + p.y * p.y + p.z * p.z)));
  return rows;
}

}  // namespace

TEST(DatasetRings, NonUniformRingTableIsRecoveredExactlyFromOneScan) {
  const std::vector<float> rings = ldn::test::nonuniform_rings();
  const std::vector<Point> scan = ldn::test::ring_scan(rings, 1800);
  const ds::RingTable table = ds::derive_ring_table(scan);
  ASSERT_EQ(table.elevations_deg.size(), rings.size());
  EXPECT_EQ(table.origin_height_m, 0.0f);
  for (std::size_t i = 0; i < rings.size(); ++i)
    EXPECT_NEAR(table.elevations_deg[i], rings[i], 1e-4) << "ring " << i;
  const auto projection = ds::with_rings({}, table);
  EXPECT_EQ(projection.rows, rings.size());
  EXPECT_EQ(ds::derive_columns(scan, projection), 1800u);
  // One ring, one row.
  const std::vector<std::uint32_t> rows = rows_of(scan, projection);
  for (std::size_t i = 0; i < scan.size(); ++i) ASSERT_EQ(rows[i], i / 1800) << "point " << i;
}

TEST(DatasetRings, RingsMeetingAboveTheOriginAreFoundWithTheirApexHeight) {
  // The HDL-64E's upper lasers sit about 0.2 m above its origin: seen from the origin, a ring's
  // elevation then changes with range, by 0.2 m / range.
  std::vector<float> rings;
  for (int k = 0; k < 32; ++k) rings.push_back(2.0f - 0.4f * static_cast<float>(k));
  const std::vector<Point> scan = ldn::test::ring_scan(rings, 2000, 0.2f);
  const ds::RingTable table = ds::derive_ring_table(scan);
  EXPECT_NEAR(table.origin_height_m, 0.2f, 0.005f);
  ASSERT_EQ(table.elevations_deg.size(), rings.size());
  for (std::size_t i = 0; i < rings.size(); ++i)
    EXPECT_NEAR(table.elevations_deg[i], rings[i], 0.02) << "ring " << i;
  const std::vector<std::uint32_t> rows = rows_of(scan, ds::with_rings({}, table));
  for (std::size_t i = 0; i < scan.size(); ++i) ASSERT_EQ(rows[i], i / 2000) << "point " << i;
  EXPECT_EQ(ds::derive_columns(scan, ds::with_rings({}, table)), 2000u);
}

TEST(DatasetRings, StrayReturnsAndDualReturnsNeitherAddRingsNorColumns) {
  const std::vector<float> rings = {10.0f, 4.0f, 3.5f, 0.0f, -0.3f, -12.0f};
  std::vector<Point> scan = ldn::test::ring_scan(rings, 900);
  // A second return behind every tenth firing (same ray, farther), and 20 stray points.
  for (std::size_t i = 0; i < rings.size() * 900; i += 10) {
    const Point p = scan[i];
    scan.push_back({p.x * 1.5f, p.y * 1.5f, p.z * 1.5f, 1.0f});
  }
  for (int k = 0; k < 20; ++k) scan.push_back({10.0f, 0.1f * k, 3.0f + 0.05f * k, 1.0f});
  const ds::RingTable table = ds::derive_ring_table(scan);
  ASSERT_EQ(table.elevations_deg.size(), rings.size());
  EXPECT_EQ(ds::derive_columns(scan, ds::with_rings({}, table)), 900u);
}

TEST(DatasetRings, ScansWithoutRingStructureAreClearErrors) {
  EXPECT_THROW((void)ds::derive_ring_table(std::vector<Point>(10, Point{1, 2, 3, 0})),
               std::runtime_error);
  std::vector<Point> one_ring;
  for (int i = 0; i < 5000; ++i)
    one_ring.push_back({10.0f * std::cos(0.001f * i), 10.0f * std::sin(0.001f * i), 0.0f, 0.0f});
  try {
    (void)ds::derive_ring_table(one_ring);
    ADD_FAILURE() << "one ring accepted";
  } catch (const std::runtime_error& e) {
    EXPECT_NE(std::string(e.what()).find("1 ring"), std::string::npos) << e.what();
  }
}

// The real-snow sensor: 64 non-uniform rings, 1800 columns, dual return. Its scans are the
// team's real-snow development set (training data: fine to measure on).
TEST(DatasetRingsRealSnow, SixtyFourRingsAndFewCollisionsAcrossRings) {
  const auto dir = ldn::test::shared_data("real-snow/wads-train/sequences/36");
  LDN_REQUIRE_SHARED_DATA(dir);
  const ds::Dataset data = ds::Dataset::open(dir);
  ASSERT_FALSE(data.frames().empty());
  const ds::Scan scan = data.read(data.frames().front());
  const ds::RingTable table = ds::derive_ring_table(scan.points);
  EXPECT_EQ(table.elevations_deg.size(), 64u);
  auto projection = ds::with_rings({}, table);
  projection.cols = ds::derive_columns(scan.points, projection);
  EXPECT_EQ(projection.cols, 1800u);
  ldn::core::nn::SphericalProjector projector(projection, scan.points.size());
  ldn::core::RangeImage image({projection.rows, projection.cols, 1});
  std::vector<std::int32_t> pixel(scan.points.size());
  ASSERT_TRUE(projector.project(scan.points, image, pixel));
  // A point that lost its pixel to one of another ring: elevations further apart than a third
  // of the closest rings' spacing (0.17 degrees). The second return of a firing shares its ray.
  const auto elevation = [](float x, float y, float z) {
    return std::atan2(z, std::hypot(x, y)) * 180.0f / std::numbers::pi_v<float>;
  };
  std::size_t across = 0, shared = 0;
  for (std::size_t i = 0; i < scan.points.size(); ++i) {
    const Point& p = scan.points[i];
    const auto px = static_cast<std::size_t>(pixel[i]);
    if (image.x_m[px] == p.x && image.y_m[px] == p.y && image.z_m[px] == p.z) continue;
    ++shared;
    if (std::fabs(elevation(p.x, p.y, p.z) -
                  elevation(image.x_m[px], image.y_m[px], image.z_m[px])) > 0.06f)
      ++across;
  }
  const double share =
      100.0 * static_cast<double>(across) / static_cast<double>(scan.points.size());
  std::printf(
      "%zu points, %zu share a pixel with a nearer one, %zu of another ring (%.3f %%); "
      "apex %.3f m\n",
      scan.points.size(), shared, across, share, table.origin_height_m);
  RecordProperty("cross_ring_collision_percent", std::to_string(share));
  EXPECT_LE(share, 1.0);
}
