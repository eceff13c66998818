// Decoding the real Velodyne captures of the shared data (skipped when it is absent).
#include <gtest/gtest.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <numbers>
#include <random>
#include <tuple>

#include "common/test_data.hpp"
#include "pcd_reader.hpp"
#include "velodyne_test_util.hpp"

namespace ldn::test::velodyne {
namespace {

using drivers::velodyne::DecoderConfig;
namespace vd = drivers::velodyne;

struct CaptureCase {
  const char* file;
  const char* model;
  std::size_t min_frames;
};

class VelodyneCaptures : public ::testing::TestWithParam<CaptureCase> {};

TEST_P(VelodyneCaptures, DecodesWithoutRejectedPackets) {
  const auto path = shared_data(GetParam().file);
  LDN_REQUIRE_SHARED_DATA(path);
  const auto packets = read_capture(path);
  const auto r = decode_capture(packets, DecoderConfig{});
  ASSERT_NE(r.decoder, nullptr);
  const auto& s = r.decoder->stats();
  EXPECT_EQ(r.decoder->sensor().model, GetParam().model);
  EXPECT_EQ(s.packets, packets.size());
  EXPECT_EQ(s.packets_rejected, 0u);
  EXPECT_EQ(s.packets_stale, 0u);
  EXPECT_EQ(s.packets_decoded + s.packets_auxiliary, packets.size());
  EXPECT_GE(r.frames.size(), GetParam().min_frames);
  // Rows are sorted by elevation, top first.
  const auto& elev = r.decoder->sensor().row_elevation_rad;
  for (std::size_t i = 1; i < elev.size(); ++i) EXPECT_GE(elev[i - 1], elev[i]);
  std::int64_t previous_start = 0;
  std::int64_t previous_end = 0;
  for (const auto& f : r.frames) {
    EXPECT_EQ(f.geometry(), r.decoder->sensor().geometry);
    EXPECT_LE(f.info.start_time_ns, f.info.end_time_ns);
    // Destaggered frames overlap in time by the spread of the lasers' azimuth offsets (a few
    // ms on VLP-32C and VLS-128), never more.
    EXPECT_GT(f.info.start_time_ns, previous_start);
    if (previous_end != 0) {
      EXPECT_LT(previous_end - f.info.start_time_ns, 5'000'000);
    }
    previous_start = f.info.start_time_ns;
    previous_end = f.info.end_time_ns;
    EXPECT_EQ(f.info.columns_missing, f.count_missing_columns());
    for (std::size_t i = 0; i < f.range_m.size(); ++i) {
      if (!f.valid(i)) continue;
      ASSERT_GT(f.range_m[i], 0.0f);
      const float n = std::sqrt(f.x_m[i] * f.x_m[i] + f.y_m[i] * f.y_m[i] + f.z_m[i] * f.z_m[i]);
      ASSERT_NEAR(n, f.range_m[i], 0.05f);  // offsets of these models are a few cm at most
      ASSERT_LE(f.time_offset_ns[i],
                static_cast<std::uint64_t>(f.info.end_time_ns - f.info.start_time_ns));
    }
  }
}

INSTANTIATE_TEST_SUITE_P(
    RealData, VelodyneCaptures,
    ::testing::Values(
        CaptureCase{"velodyne/mrpt/sample_velodyne_vlp16_gps.pcap", "VLP-16", 4},
        CaptureCase{"velodyne/veloview/vlp-16-test-90deg-1-50-frames.pcap", "VLP-16", 52},
        CaptureCase{"velodyne/nebula/vlp16/1673400471837873222.pcap", "VLP-16", 4},
        CaptureCase{"velodyne/veloview/monterey-first-100-packets.pcap", "HDL-32E", 19},
        CaptureCase{"velodyne/mrpt/sample_velodyne_hdl32.pcap", "HDL-32E", 3},
        CaptureCase{"velodyne/rust-lidar-utils/hdl32_example.pcap", "HDL-32E", 6},
        CaptureCase{"velodyne/rust-lidar-utils/velodyne_example.pcap", "VLP-16", 1},
        CaptureCase{"velodyne/rust-lidar-utils/velodyne_vlp16.pcap", "VLP-16", 1},
        CaptureCase{"velodyne/rust-lidar-utils/velodyne_vlp32.pcap", "HDL-32E", 1},
        CaptureCase{"velodyne/nebula/vlp32/1713492677464078412.pcap", "VLP-32C", 5},
        CaptureCase{"velodyne/nebula/vls128/1614315746471294674.pcap", "VLS-128", 4}));

// VeloView's convention (its .test files): every return with a non-zero raw distance is a point
// (no range limits: our default min_range_m is 0 for the same reason), and a frame is split
// where the block azimuth wraps past the cut angle, a whole block at a time. We split by each
// firing's own azimuth, which is what keeps one rotation in one range image: at 1199 rpm a
// rotation is 905.0 VLP-16 firing sequences, VeloView's frames alternate 452 and 453 blocks, and
// a 453-block frame holds 906 sequences whose last lies at the azimuth of its first one rotation
// later (frame 2: first block 0.09°, last block 359.67° + 0.40° = 0.07°); no 360° image holds
// both. So at every frame boundary up to one firing sequence (16 returns on VLP-16, up to 32 on
// HDL-32E) moves to the neighbouring frame (frame 0: 5736 - 16 = 5720), and a return that finds
// its pixel and the next taken is counted in returns_collided. Nothing else differs: the
// returns over all frames plus the collided ones are VeloView's total exactly.
struct VeloViewExpectation {
  std::size_t frame;
  std::size_t veloview;  ///< VeloView's count (.test file)
  std::size_t ours;      ///< ours: equal, or off by the returns that crossed a frame boundary
};

void check_veloview(const char* file, std::size_t frames, std::size_t veloview_total,
                    std::initializer_list<VeloViewExpectation> expected,
                    std::uint64_t max_collided) {
  const auto path = shared_data(file);
  if (!std::filesystem::exists(path)) GTEST_SKIP() << "shared data not found: " << path;
  const auto r = decode_capture(read_capture(path), DecoderConfig{});
  ASSERT_EQ(r.frames.size(), frames);
  std::size_t total = 0;
  for (const auto& f : r.frames) total += f.count_valid();
  const std::uint64_t collided = r.decoder->stats().returns_collided;
  EXPECT_EQ(total + collided, veloview_total);
  EXPECT_LE(collided, max_collided);
  for (const auto& e : expected) {
    EXPECT_EQ(r.frames[e.frame].count_valid(), e.ours)
        << "frame " << e.frame << " (VeloView: " << e.veloview << ")";
  }
}

TEST(VelodyneVeloView, Vlp16FramesAndPointCounts) {
  check_veloview("velodyne/veloview/vlp-16-test-90deg-1-50-frames.pcap", 52, 700400,
                 {{0, 5736, 5720}, {2, 13898, 13880}, {16, 13860, 13848}, {51, 274, 299}}, 2451);
}

TEST(VelodyneVeloView, MontereyFramesAndPointCounts) {
  check_veloview(
      "velodyne/veloview/monterey-first-100-packets.pcap", 19, 872800,
      {{0, 27649, 27549}, {2, 49485, 49185}, {8, 49737, 49413}, {11, 49778, 49573}, {18, 396, 402}},
      4905);
}

// Collisions are counted, never silent: with a grid far coarser than the firing rate most
// returns find no pixel, and the two counts still add up to every return in the file.
TEST(VelodyneVeloView, CollidedReturnsAreCountedWithACoarseGrid) {
  const auto path = shared_data("velodyne/veloview/vlp-16-test-90deg-1-50-frames.pcap");
  LDN_REQUIRE_SHARED_DATA(path);
  DecoderConfig cfg;
  cfg.columns = 300;
  const auto r = decode_capture(read_capture(path), cfg);
  std::size_t total = 0;
  for (const auto& f : r.frames) total += f.count_valid();
  const std::uint64_t collided = r.decoder->stats().returns_collided;
  EXPECT_GT(collided, 300000u);
  EXPECT_EQ(total + collided, 700400u);
}

// Regression ceilings at the measured counts (0.2-0.8 % of the returns, the grid derived from
// the rpm of the first 32 packets): returns whose pixel and next pixel were taken.
TEST(VelodyneCollisions, CountedOnEveryCapture) {
  struct Case {
    const char* file;
    std::uint64_t max_collided;
  };
  for (const Case& c : {Case{"velodyne/mrpt/sample_velodyne_vlp16_gps.pcap", 612},
                        Case{"velodyne/veloview/vlp-16-test-90deg-1-50-frames.pcap", 2451},
                        Case{"velodyne/nebula/vlp16/1673400471837873222.pcap", 427},
                        Case{"velodyne/veloview/monterey-first-100-packets.pcap", 4905},
                        Case{"velodyne/mrpt/sample_velodyne_hdl32.pcap", 1052},
                        Case{"velodyne/rust-lidar-utils/hdl32_example.pcap", 1369},
                        Case{"velodyne/nebula/vlp32/1713492677464078412.pcap", 1043},
                        Case{"velodyne/nebula/vls128/1614315746471294674.pcap", 3260}}) {
    const auto path = shared_data(c.file);
    LDN_REQUIRE_SHARED_DATA(path);
    const auto r = decode_capture(read_capture(path), DecoderConfig{});
    std::size_t total = 0;
    for (const auto& f : r.frames) total += f.count_valid();
    const std::uint64_t collided = r.decoder->stats().returns_collided;
    std::printf("[ collided ] %s: %llu of %zu returns\n", c.file,
                static_cast<unsigned long long>(collided), total);
    EXPECT_LE(collided, c.max_collided) << c.file;
    EXPECT_GT(collided, 0u) << c.file;  // they exist at this grid: counting must see them
  }
}

// FrameInfo::complete means every packet of the rotation arrived. The VLS-128 capture ends 12
// packets into its fifth rotation: its fourth frame has all 616 of its packets (603 expected)
// and no missing column, but the stream ended before the block azimuth passed the cut by the
// largest rot_correction, so it was released by flush(), and was reported partial.
TEST(VelodyneCompleteness, FrameWithItsWholeRotationIsCompleteWhenTheStreamEnds) {
  const auto path = shared_data("velodyne/nebula/vls128/1614315746471294674.pcap");
  LDN_REQUIRE_SHARED_DATA(path);
  const auto r = decode_capture(read_capture(path), DecoderConfig{});
  ASSERT_EQ(r.frames.size(), 5u);
  EXPECT_EQ(r.decoder->stats().packets_lost, 0u);
  const auto& fourth = r.frames[3];
  EXPECT_EQ(fourth.info.columns_missing, 0u);
  EXPECT_GE(fourth.info.packets_received, fourth.info.packets_expected);
  EXPECT_TRUE(fourth.info.complete);
  // The rotations the capture begins and ends inside are partial; the three whole ones are not.
  for (std::size_t k = 0; k < r.frames.size(); ++k) {
    const auto& f = r.frames[k].info;
    EXPECT_EQ(f.complete, k >= 1 && k <= 3) << "frame " << k;
    EXPECT_EQ(f.complete, f.columns_missing == 0 && f.packets_received >= f.packets_expected)
        << "frame " << k;
  }
  EXPECT_EQ(r.decoder->stats().frames_complete, 3u);
  EXPECT_EQ(r.decoder->stats().frames_partial, 2u);
}

// A stream cut short inside a rotation still leaves that frame partial, by flush or by poll.
TEST(VelodyneCompleteness, StreamEndingInsideARotationLeavesItPartial) {
  const auto path = shared_data("velodyne/nebula/vls128/1614315746471294674.pcap");
  LDN_REQUIRE_SHARED_DATA(path);
  auto packets = read_capture(path);
  const auto whole = decode_capture(packets, DecoderConfig{});
  ASSERT_EQ(whole.frames.size(), 5u);
  // Up to the middle of the fourth rotation.
  packets.resize(packets.size() - 300);
  const auto cut = decode_capture(packets, DecoderConfig{});
  ASSERT_EQ(cut.frames.size(), 4u);
  EXPECT_TRUE(cut.frames[2].info.complete);
  EXPECT_FALSE(cut.frames[3].info.complete);
  EXPECT_GT(cut.frames[3].info.columns_missing, 0u);
}

TEST(VelodyneMrpt, Vlp16FourScansAndGpsFix) {
  const auto path = shared_data("velodyne/mrpt/sample_velodyne_vlp16_gps.pcap");
  LDN_REQUIRE_SHARED_DATA(path);
  const auto packets = read_capture(path);
  const CapturedPacket* first = first_data_packet(packets);
  ASSERT_NE(first, nullptr);
  auto decoder = vd::make_decoder(DecoderConfig{}, first->bytes);
  drivers::FrameCollector sink;
  for (const auto& p : packets) decoder->feed(p.bytes, p.time_ns, sink);
  // MRPT counts the scans completed while reading (the partial first one included), not the
  // one left in progress at the end of the file.
  EXPECT_EQ(sink.frames.size(), 4u);
  std::size_t complete = 0;
  for (const auto& f : sink.frames) complete += f.info.complete ? 1 : 0;
  EXPECT_EQ(complete, 3u);
  EXPECT_EQ(decoder->positions_received(), 57u);
  ASSERT_TRUE(decoder->last_position().has_value());
  EXPECT_EQ(decoder->last_position()->sentence, vd::PositionFix::Sentence::kGprmc);
  EXPECT_TRUE(decoder->last_position()->has_date);
  // The complete scans hold 75-77 packets of a nominal 75.
  for (const auto& f : sink.frames) {
    if (!f.info.complete) continue;
    EXPECT_GE(f.info.packets_received, 75u);
    EXPECT_LE(f.info.packets_received, 77u);
    EXPECT_EQ(f.info.packets_expected, 75u);
    EXPECT_LE(f.info.columns_missing, 5u);
  }
}

TEST(VelodyneMrpt, Hdl32OddAddressingTwoCompleteScans) {
  const auto path = shared_data("velodyne/mrpt/sample_velodyne_hdl32.pcap");
  LDN_REQUIRE_SHARED_DATA(path);
  const auto r = decode_capture(read_capture(path), DecoderConfig{});
  std::size_t complete = 0;
  for (const auto& f : r.frames) complete += f.info.complete ? 1 : 0;
  EXPECT_EQ(complete, 2u);
  EXPECT_DOUBLE_EQ(r.decoder->sensor().rpm, 542.0);
}

// nebula ground truth. Conventions, worked out against the clouds: nebula's x/y/z are the same
// as ours (ROS: x forward, y left), its scan phase 0 equals our cut angle 0, and its range
// limits are applied to the corrected distance as ours are. Its scan N is our frame N (frame 0
// is the first, partial, rotation), except that the VLP-16 file holds the LAST scan, and that
// the VLP-32C cloud is one recorded packet bundle of its 270°..90° field of view, i.e. the
// frame that a cut angle in the unlit sector (180°) gives.
struct NebulaCase {
  const char* pcap;
  const char* pcd;
  const char* calibration;
  float min_range, max_range;
  double cut_angle_deg;
  std::size_t frame;
  double reference_within_1cm;  ///< with AzimuthRule::kNebulaReference
  double own_within_1cm;        ///< with the default rule (firing-time azimuths)
  double own_within_5cm;
};

struct NebulaMatch {
  std::size_t ours = 0;
  std::size_t truth = 0;
  double within_1cm = 0.0;
  double within_5cm = 0.0;
  std::uint64_t collided = 0;
};

NebulaMatch match_nebula(const NebulaCase& c, const std::vector<PcdPoint>& gt,
                         const std::vector<CapturedPacket>& packets, vd::AzimuthRule rule) {
  DecoderConfig cfg;
  cfg.min_range_m = c.min_range;
  cfg.max_range_m = c.max_range;
  cfg.calibration = shared_data(c.calibration);
  cfg.azimuth_rule = rule;
  cfg.cut_angle_deg = c.cut_angle_deg;
  const auto r = decode_capture(packets, cfg);
  NebulaMatch m;
  if (r.frames.size() <= c.frame) return m;
  const auto& f = r.frames[c.frame];
  std::vector<PcdPoint> ours;
  for (std::size_t i = 0; i < f.range_m.size(); ++i) {
    if (f.valid(i)) ours.push_back({f.x_m[i], f.y_m[i], f.z_m[i]});
  }
  const PointIndex index(ours, 0.05f);
  std::size_t m1 = 0, m5 = 0;
  for (const PcdPoint& g : gt) {
    if (index.nearest(g.x, g.y, g.z, 0.01f) >= 0) ++m1;
    if (index.nearest(g.x, g.y, g.z, 0.05f) >= 0) ++m5;
  }
  const double n = static_cast<double>(gt.size());
  m.ours = ours.size();
  m.truth = gt.size();
  m.within_1cm = static_cast<double>(m1) / n;
  m.within_5cm = static_cast<double>(m5) / n;
  m.collided = r.decoder->stats().returns_collided;
  return m;
}

class VelodyneNebula : public ::testing::TestWithParam<NebulaCase> {};

// Point by point: every ground-truth point must have one of ours within 1 cm. With nebula's own
// azimuth rule this proves the decoding (ranges, calibration, frame split, no lost returns);
// the default rule differs from it by nebula's azimuth shortcuts only.
TEST_P(VelodyneNebula, MatchesGroundTruthCloudPointByPoint) {
  const NebulaCase& c = GetParam();
  const auto pcap = shared_data(c.pcap);
  LDN_REQUIRE_SHARED_DATA(pcap);
  const auto gt = read_pcd(shared_data(c.pcd));
  ASSERT_FALSE(gt.empty());
  const auto packets = read_capture(pcap);
  const NebulaMatch ref = match_nebula(c, gt, packets, vd::AzimuthRule::kNebulaReference);
  const NebulaMatch own = match_nebula(c, gt, packets, vd::AzimuthRule::kFiringTime);
  std::printf(
      "[ nebula   ] %s: %zu points (nebula %zu); nebula rule %.4f within 1 cm, "
      "%.4f within 5 cm; own rule %.4f / %.4f; %llu returns collided\n",
      c.pcd, ref.ours, ref.truth, ref.within_1cm, ref.within_5cm, own.within_1cm, own.within_5cm,
      static_cast<unsigned long long>(own.collided));
  // Same number of points within 1.5 %: nebula keeps every return in range, our fixed grid
  // loses the few counted in returns_collided.
  EXPECT_NEAR(static_cast<double>(ref.ours), static_cast<double>(ref.truth),
              0.015 * static_cast<double>(ref.truth));
  EXPECT_GE(ref.within_1cm, c.reference_within_1cm);
  EXPECT_GE(own.within_1cm, c.own_within_1cm);
  EXPECT_GE(own.within_5cm, c.own_within_5cm);
}

// Thresholds sit just under what we measure. Ranges agree exactly; what separates the rules is
// the azimuth of each firing. nebula (tier4/nebula Velodyne decoders) scales the azimuth step
// to the next block by each firing's share of the block, rounded to 0.01°, and: gives the last
// block of a packet a step of 0; in dual mode takes the second block of each pair's azimuth
// from the next pair (0.4° late at 600 rpm); on VLP-32C uses the channel index where the firing
// group (channel / 2) is meant, i.e. twice the advance; on VLS-128 steps 0 between the four
// banks of one sequence, so only lasers 96-127 are advanced. With that rule reproduced
// (AzimuthRule::kNebulaReference) the clouds match point by point; what is left are returns
// nebula keeps and our fixed grid loses (returns_collided).
INSTANTIATE_TEST_SUITE_P(
    RealData, VelodyneNebula,
    ::testing::Values(
        NebulaCase{"velodyne/nebula/vlp16/1673400471837873222.pcap",
                   "velodyne/nebula/vlp16/1673400472138016708.pcd",
                   "velodyne/nebula/vlp16/VLP16.yaml", 0.3f, 300.0f, 0.0, 3, 0.995, 0.95, 0.999},
        NebulaCase{"velodyne/nebula/vlp32/1713492677464078412.pcap",
                   "velodyne/nebula/vlp32/1713492677464078412.pcd",
                   "velodyne/nebula/vlp32/VLP32.yaml", 0.4f, 50.0f, 180.0, 0, 0.99, 0.82, 0.998},
        NebulaCase{"velodyne/nebula/vls128/1614315746471294674.pcap",
                   "velodyne/nebula/vls128/1585897255376374245.pcd",
                   "velodyne/nebula/vls128/VLS128.yaml", 0.3f, 300.0f, 0.0, 1, 0.988, 0.39, 0.81}));

TEST(VelodyneLoss, DroppedPacketsLeavePixelsInvalidAndTheRestIdentical) {
  const auto path = shared_data("velodyne/mrpt/sample_velodyne_vlp16_gps.pcap");
  LDN_REQUIRE_SHARED_DATA(path);
  const auto all = read_capture(path);
  std::vector<CapturedPacket> lossy;
  std::mt19937 rng(7);
  std::size_t dropped = 0;
  bool first_data = true;
  std::vector<std::uint32_t> dropped_stamps;  // sensor µs of the dropped packets
  for (const auto& p : all) {
    const bool data = p.bytes.size() == vd::kDataPacketSize;
    // Keep the first data packet (the factory's) and drop 5 % of the others.
    if (data && !first_data && rng() % 20 == 0) {
      ++dropped;
      dropped_stamps.push_back(vd::detail::load_u32(p.bytes.data() + vd::kTimestampOffset));
      continue;
    }
    if (data) first_data = false;
    lossy.push_back(p);
  }
  ASSERT_GT(dropped, 5u);
  DecoderConfig cfg;
  cfg.rpm = 600.0;  // the same grid for both runs
  const auto ref = decode_capture(all, cfg);
  const auto got = decode_capture(lossy, cfg);
  EXPECT_EQ(got.decoder->stats().packets_lost, dropped);
  EXPECT_EQ(ref.decoder->stats().packets_lost, 0u);
  ASSERT_EQ(got.frames.size(), ref.frames.size());
  std::size_t lost_pixels = 0;
  std::size_t differing = 0;
  std::size_t displaced_next_to_loss = 0;
  for (std::size_t k = 0; k < ref.frames.size(); ++k) {
    const auto& a = ref.frames[k];
    const auto& b = got.frames[k];
    EXPECT_GE(b.info.columns_missing, a.info.columns_missing);
    if (b.info.packets_received < a.info.packets_received) {
      EXPECT_FALSE(b.info.complete);
    }
    for (std::size_t i = 0; i < a.range_m.size(); ++i) {
      if (!b.valid(i)) {
        lost_pixels += a.valid(i) ? 1 : 0;
        continue;
      }
      // Every pixel the lossy stream has is the loss-free one, bit for bit (times are relative
      // to the frame start, which a loss at the start of a frame moves: compare absolute).
      const bool same =
          a.range_m[i] == b.range_m[i] && a.x_m[i] == b.x_m[i] && a.y_m[i] == b.y_m[i] &&
          a.z_m[i] == b.z_m[i] && a.intensity[i] == b.intensity[i] &&
          a.info.start_time_ns + a.time_offset_ns[i] == b.info.start_time_ns + b.time_offset_ns[i];
      if (!same) {
        // Allowed in one case: a return displaced by jitter into the next column stays there
        // when the firing that owned that column was lost (loss-free, it gives way to it).
        const std::int64_t t = a.info.start_time_ns + a.time_offset_ns[i];
        const auto us = static_cast<std::uint32_t>((t / 1000) % 3'600'000'000LL);
        bool from_dropped = false;
        for (std::uint32_t d : dropped_stamps) from_dropped |= us >= d && us < d + 1327;
        if (from_dropped) {
          ++displaced_next_to_loss;
        } else {
          ++differing;
        }
      }
    }
  }
  EXPECT_EQ(differing, 0u);
  EXPECT_LE(displaced_next_to_loss, dropped * 16);
  // Each lost packet held 24 firings of 16 lasers, some without a return.
  EXPECT_GT(lost_pixels, dropped * 24 * 16 / 2);
  EXPECT_LE(lost_pixels, dropped * 24 * 16);
}

TEST(VelodyneCutAngle, Cut90PutsTheSamePointsInRotatedFrames) {
  const auto path = shared_data("velodyne/veloview/vlp-16-test-90deg-1-50-frames.pcap");
  LDN_REQUIRE_SHARED_DATA(path);
  const auto packets = read_capture(path);
  DecoderConfig c0;
  c0.rpm = 1200.0;
  // 0.36° columns, finer than the 0.4° firing spacing: no two firings share a pixel, and 90° is
  // exactly 250 columns, so both grids have the same column edges.
  c0.columns = 1000;
  DecoderConfig c90 = c0;
  c90.cut_angle_deg = 90.0;
  const auto r0 = decode_capture(packets, c0);
  const auto r90 = decode_capture(packets, c90);
  using P = std::tuple<float, float, float>;
  auto points_of = [](const std::vector<core::RangeImage>& frames) {
    std::vector<P> v;
    for (const auto& f : frames)
      for (std::size_t i = 0; i < f.range_m.size(); ++i)
        if (f.valid(i)) v.emplace_back(f.x_m[i], f.y_m[i], f.z_m[i]);
    std::sort(v.begin(), v.end());
    return v;
  };
  const auto s0 = points_of(r0.frames);
  const auto s90 = points_of(r90.frames);
  EXPECT_GT(s0.size(), 600000u);
  EXPECT_TRUE(s0 == s90) << s0.size() << " vs " << s90.size() << " points";
  // In the 90° frames, column c starts at azimuth 90° + c·0.4°: check where the points are.
  // Sensor azimuth (clockwise from y_velodyne = x_ros) is atan2(-y_ros, x_ros).
  std::size_t checked = 0, off = 0;
  for (const auto& f : r90.frames) {
    for (std::uint32_t row = 0; row < f.rows(); ++row) {
      for (std::uint32_t col = 0; col < f.cols(); ++col) {
        const std::size_t i = f.index(0, row, col);
        if (!f.valid(i)) continue;
        double az = std::atan2(-f.y_m[i], f.x_m[i]) * 180.0 / std::numbers::pi;
        double rel = std::fmod(az - 90.0 + 720.0, 360.0);
        const double expected = col * 0.36;
        double d = std::abs(rel - expected - 0.18);
        d = std::min(d, 360.0 - d);
        ++checked;
        off += d > 0.2 ? 1 : 0;  // within the column, plus the 0.01° azimuth quantisation
      }
    }
  }
  EXPECT_GT(checked, 100000u);
  EXPECT_EQ(off, 0u);
  // 50 rotations cut at 0° give 52 frames (partial first and last); at 90° as well.
  EXPECT_EQ(r0.frames.size(), 52u);
  EXPECT_GE(r90.frames.size(), 51u);
}

TEST(VelodyneTiming, PrintsDecodeTimePerRotation) {
  const auto path = shared_data("velodyne/nebula/vls128/1614315746471294674.pcap");
  LDN_REQUIRE_SHARED_DATA(path);
  const auto packets = read_capture(path);
  const CapturedPacket* first = first_data_packet(packets);
  auto decoder = vd::make_decoder(DecoderConfig{}, first->bytes);
  struct CountingSink final : drivers::FrameSink {
    void on_frame(core::RangeImage&) noexcept override { ++frames; }
    std::size_t frames = 0;
  } sink;
  const auto t0 = std::chrono::steady_clock::now();
  constexpr int kRepeats = 3;
  for (int k = 0; k < kRepeats; ++k) {
    for (const auto& p : packets) decoder->feed(p.bytes, p.time_ns, sink);
    decoder->flush(sink);
  }
  const double s = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  const double rotations =
      kRepeats * static_cast<double>(packets.size()) / decoder->sensor().packets_per_frame;
  std::printf("[ timing   ] VLS-128: %.3f ms per rotation (%.2f us per packet)\n",
              1e3 * s / rotations, 1e6 * s / (kRepeats * static_cast<double>(packets.size())));
  EXPECT_GT(sink.frames, 0u);
}

}  // namespace
}  // namespace ldn::test::velodyne
