// Network and sensor faults on the real Velodyne captures (skipped when the shared data is
// absent): reordering within the decoder's window, a sensor restart, a clock step back.
#include <gtest/gtest.h>

#include <cstdio>

#include "common/frame_compare.hpp"
#include "common/packet_faults.hpp"
#include "common/test_data.hpp"
#include "ldn/drivers/packet_order.hpp"
#include "ldn/drivers/velodyne/encoder.hpp"
#include "velodyne_test_util.hpp"

namespace ldn::test::velodyne {
namespace {

namespace vd = drivers::velodyne;
using drivers::PacketStatus;

struct FaultCase {
  const char* file;
  const char* name;
  bool full_rotations;  ///< false: the sensor's field of view was limited, no frame is complete
};

std::string case_name(const ::testing::TestParamInfo<FaultCase>& info) { return info.param.name; }

class VelodyneFaults : public ::testing::TestWithParam<FaultCase> {
 protected:
  void SetUp() override {
    path_ = shared_data(GetParam().file);
    if (!std::filesystem::exists(path_)) {
      GTEST_SKIP() << "shared data not found: " << path_.string()
                   << " (tests read ../shared/data in place; absent here)";
    }
    packets_ = read_capture(path_);
    clean_ = decode_capture(packets_, vd::DecoderConfig{});
    ASSERT_NE(clean_.decoder, nullptr);
    // The grid of the clean stream. The factory measures rpm and firing cycle from the first
    // 32 packets to arrive; reordered, those are a slightly different set, whose mean spacing
    // differs by a few ns on VLS-128 and VLP-32C (their firmware's spacing varies).
    grid_.rpm = clean_.decoder->sensor().rpm;
    grid_.firing_cycle_us = clean_.decoder->firing_cycle_us();
  }

  std::filesystem::path path_;
  std::vector<CapturedPacket> packets_;
  DecodeResult clean_;
  vd::DecoderConfig grid_;
};

std::size_t complete_frames(const std::vector<core::RangeImage>& frames) {
  std::size_t n = 0;
  for (const auto& f : frames) n += f.info.complete ? 1 : 0;
  return n;
}

// Packets reordered within 8 places (most of them displaced) decode exactly as the capture in
// order: every frame, pixel and counter. Before the reorder window, HDL-32E lost every complete
// frame (half of the packets counted stale and the gaps they left counted lost).
TEST_P(VelodyneFaults, ReorderedWithinEightPacketsDecodesAsInOrder) {
  const auto reordered = rearranged(packets_, reordered_within(packets_.size(), 8, 17));
  std::size_t displaced = 0;
  for (std::size_t k = 0; k < reordered.size(); ++k) {
    displaced += reordered[k].bytes != packets_[k].bytes ? 1 : 0;
  }
  ASSERT_GT(displaced, packets_.size() / 2);
  const auto got = decode_capture(reordered, grid_);
  const auto& s = got.decoder->stats();
  const auto& ref = clean_.decoder->stats();
  std::printf(
      "[ reorder  ] %s: %zu of %zu packets displaced; %llu stale, %llu lost, "
      "%zu of %zu frames complete\n",
      GetParam().name, displaced, packets_.size(), static_cast<unsigned long long>(s.packets_stale),
      static_cast<unsigned long long>(s.packets_lost), complete_frames(got.frames),
      got.frames.size());
  EXPECT_EQ(s.packets_stale, 0u);
  EXPECT_EQ(s.packets_lost, ref.packets_lost);
  EXPECT_EQ(s.packets_decoded, ref.packets_decoded);
  EXPECT_EQ(s.returns_collided, ref.returns_collided);
  EXPECT_EQ(s.frames_complete, ref.frames_complete);
  EXPECT_EQ(s.stream_restarts, 0u);
  ASSERT_EQ(got.frames.size(), clean_.frames.size());
  for (std::size_t k = 0; k < got.frames.size(); ++k) {
    SCOPED_TRACE("frame " + std::to_string(k));
    expect_same_frame(got.frames[k], clean_.frames[k]);
  }
}

// Without the window the same stream is a mess: the window is what makes it whole.
TEST_P(VelodyneFaults, ReorderedStreamLosesFramesWithoutTheWindow) {
  const auto reordered = rearranged(packets_, reordered_within(packets_.size(), 8, 17));
  vd::DecoderConfig strict = grid_;
  strict.reorder_window = 0;
  const auto got = decode_capture(reordered, strict);
  const auto& s = got.decoder->stats();
  std::printf("[ no window] %s: %llu stale, %llu lost, %zu of %zu frames complete\n",
              GetParam().name, static_cast<unsigned long long>(s.packets_stale),
              static_cast<unsigned long long>(s.packets_lost), complete_frames(got.frames),
              got.frames.size());
  EXPECT_GT(s.packets_stale, packets_.size() / 10);
  if (GetParam().full_rotations) {
    EXPECT_LT(complete_frames(got.frames), complete_frames(clean_.frames));
  }
}

// A sensor power-cycled (2 s of silence, its clock starts over) or a capture replayed twice in
// a row: the second pass is a new stream and gives every frame of the first, bit for bit.
// Before, every packet of the second pass was stale and it gave no frame at all.
TEST_P(VelodyneFaults, SameCaptureTwiceGivesEveryFrameOfTheSecondPass) {
  for (const std::int64_t silence_ns : {std::int64_t{2'000'000'000}, std::int64_t{1'000'000}}) {
    SCOPED_TRACE("silence " + std::to_string(silence_ns) + " ns");
    const auto twice = fed_twice(packets_, silence_ns);
    const auto got = decode_capture(twice, vd::DecoderConfig{});
    const auto& s = got.decoder->stats();
    const auto& ref = clean_.decoder->stats();
    EXPECT_EQ(s.stream_restarts, 1u);
    EXPECT_EQ(s.packets_stale, 0u);
    EXPECT_EQ(s.packets_decoded, 2 * ref.packets_decoded);
    EXPECT_EQ(s.packets_lost, 2 * ref.packets_lost);
    ASSERT_EQ(got.frames.size(), 2 * clean_.frames.size());
    const std::size_t n = clean_.frames.size();
    for (std::size_t k = 0; k < n; ++k) {
      SCOPED_TRACE("frame " + std::to_string(k));
      expect_same_frame(got.frames[k], clean_.frames[k]);
      expect_same_frame(got.frames[n + k], clean_.frames[k]);
    }
  }
}

// The sensor clock steps back by a second in the middle of the capture and stays there: the
// stream restarts within kRestartPackets packets, the rotation of the step is split into two
// partial frames, and nothing else is lost (before: half of the capture was stale).
TEST_P(VelodyneFaults, ClockStepBackMidStreamLosesAtMostOneRotation) {
  std::vector<CapturedPacket> stepped = packets_;
  std::size_t data = 0;
  for (const auto& p : stepped) data += p.bytes.size() == vd::kDataPacketSize ? 1 : 0;
  std::size_t seen = 0;
  for (auto& p : stepped) {
    if (p.bytes.size() != vd::kDataPacketSize || ++seen <= data / 2) continue;
    std::uint8_t* stamp = p.bytes.data() + vd::kTimestampOffset;
    std::uint32_t us = vd::detail::load_u32(stamp);
    us = us >= 1'000'000u ? us - 1'000'000u : us + 3'599'000'000u;  // 1 s back, within the hour
    vd::detail::store_u32(stamp, us);
  }
  const auto got = decode_capture(stepped, vd::DecoderConfig{});
  const auto& s = got.decoder->stats();
  const auto& ref = clean_.decoder->stats();
  std::printf(
      "[ step     ] %s: %llu stale, %llu decoded (clean %llu), %zu of %zu frames "
      "complete (clean %zu of %zu)\n",
      GetParam().name, static_cast<unsigned long long>(s.packets_stale),
      static_cast<unsigned long long>(s.packets_decoded),
      static_cast<unsigned long long>(ref.packets_decoded), complete_frames(got.frames),
      got.frames.size(), complete_frames(clean_.frames), clean_.frames.size());
  EXPECT_EQ(s.stream_restarts, 1u);
  EXPECT_EQ(s.packets_stale, 0u);
  EXPECT_EQ(s.packets_decoded, ref.packets_decoded);
  EXPECT_GE(complete_frames(got.frames) + 1, complete_frames(clean_.frames));
  // One frame more: the two halves of the rotation of the step. Where the field of view is
  // limited, the new stream's first frame can also begin in the dark sector.
  EXPECT_LE(got.frames.size(), clean_.frames.size() + (GetParam().full_rotations ? 1 : 2));
}

INSTANTIATE_TEST_SUITE_P(
    RealData, VelodyneFaults,
    ::testing::Values(
        FaultCase{"velodyne/veloview/monterey-first-100-packets.pcap", "HDL_32E", true},
        FaultCase{"velodyne/veloview/vlp-16-test-90deg-1-50-frames.pcap", "VLP_16", true},
        FaultCase{"velodyne/nebula/vlp32/1713492677464078412.pcap", "VLP_32C", false},
        FaultCase{"velodyne/nebula/vls128/1614315746471294674.pcap", "VLS_128", true}),
    case_name);

// A packet later than the window allows is stale, and only it: the packets that overtook it
// decode, the gap it left is not also counted lost, and the window goes on working after it.
TEST(VelodyneReorderWindow, OnlyAPacketLaterThanTheWindowIsStale) {
  const auto packets = vlp16_stream();
  vd::DecoderConfig cfg;
  cfg.rpm = 600.0;
  vd::VelodyneDecoder d(cfg, vd::Model::kVlp16, vd::ReturnMode::kStrongest, 600.0);
  drivers::FrameCollector sink;
  std::vector<std::size_t> order;
  for (std::size_t i = 0; i < 60; ++i) {
    if (i == 20) continue;  // arrives 12 places late, after the window gave up on it
    order.push_back(i);
    if (i == 32) order.push_back(20);
  }
  std::size_t stale = 0;
  for (std::size_t k = 0; k < order.size(); ++k) {
    const auto& p = packets[order[k]];
    const PacketStatus status = d.feed(p.bytes, packets[k].time_ns, sink);
    if (order[k] == 20) {
      EXPECT_EQ(status, PacketStatus::kStale);
    } else {
      EXPECT_EQ(status, PacketStatus::kOk) << "packet " << order[k];
    }
    stale += status == PacketStatus::kStale ? 1 : 0;
  }
  d.flush(sink);
  EXPECT_EQ(stale, 1u);
  EXPECT_EQ(d.stats().packets_stale, 1u);
  EXPECT_EQ(d.stats().packets_decoded, 59u);
  EXPECT_EQ(d.stats().packets_lost, 0u);
  EXPECT_EQ(d.stats().stream_restarts, 0u);
  // Its pixels are missing from its frame only.
  std::size_t partial = 0;
  for (const auto& f : sink.frames) partial += f.info.complete ? 0 : 1;
  EXPECT_EQ(d.stats().frames_complete + d.stats().frames_partial, sink.frames.size());
  EXPECT_GE(partial, 1u);
}

// Packets far behind the stream that do not stay there are late, never a restart.
TEST(VelodyneRestart, AFewLatePacketsDoNotRestartTheStream) {
  const auto packets = vlp16_stream();
  vd::DecoderConfig cfg;
  cfg.rpm = 600.0;
  vd::VelodyneDecoder d(cfg, vd::Model::kVlp16, vd::ReturnMode::kStrongest, 600.0);
  drivers::FrameCollector sink;
  for (std::size_t i = 50; i < 100; ++i) {
    ASSERT_EQ(d.feed(packets[i].bytes, packets[i].time_ns, sink), PacketStatus::kOk);
    // Three packets of long ago, after every tenth: behind by far more than the window.
    if (i % 10 == 0) {
      for (std::size_t k = 0; k + 1 < drivers::kRestartPackets; ++k) {
        EXPECT_EQ(d.feed(packets[k].bytes, packets[i].time_ns, sink), PacketStatus::kStale);
      }
    }
  }
  EXPECT_EQ(d.stats().stream_restarts, 0u);
  EXPECT_EQ(d.stats().packets_decoded, 50u);
  EXPECT_EQ(d.stats().packets_lost, 0u);
}

}  // namespace
}  // namespace ldn::test::velodyne
