// Decoder behaviour on synthetic streams: bad input, timeouts, dual-return policies, factory.
#include <gtest/gtest.h>

#include <random>

#include "common/frame_compare.hpp"
#include "common/test_data.hpp"
#include "ldn/drivers/velodyne/encoder.hpp"
#include "velodyne_test_util.hpp"

namespace ldn::test::velodyne {
namespace {

namespace vd = drivers::velodyne;
using drivers::PacketStatus;
using vd::Model;
using vd::ReturnMode;

vd::DecoderConfig grid_config() {
  vd::DecoderConfig c;
  c.model = Model::kVlp16;
  c.rpm = 600.0;
  return c;
}

TEST(VelodyneDecoderInput, EmptyStreamReleasesNothing) {
  vd::VelodyneDecoder d(grid_config(), Model::kVlp16, ReturnMode::kStrongest, 600.0);
  drivers::FrameCollector sink;
  d.poll(1'000'000'000'000LL, sink);
  d.flush(sink);
  EXPECT_TRUE(sink.frames.empty());
  EXPECT_EQ(d.stats().packets, 0u);
  EXPECT_EQ(d.stats().frames_dropped, 0u);
  EXPECT_EQ(d.sensor().geometry.rows, 16u);
  EXPECT_EQ(d.sensor().geometry.cols, 1808u);  // round(0.1 s / 55.296 µs) = round(1808.4)
}

TEST(VelodyneDecoderInput, OnePacketGivesOnePartialFrame) {
  const auto packets = vlp16_stream();
  vd::VelodyneDecoder d(grid_config(), Model::kVlp16, ReturnMode::kStrongest, 600.0);
  drivers::FrameCollector sink;
  EXPECT_EQ(d.feed(packets[0].bytes, packets[0].time_ns, sink), PacketStatus::kOk);
  d.flush(sink);
  // The encoder starts 1° before the cut angle: the packet straddles two rotations.
  ASSERT_GE(sink.frames.size(), 1u);
  ASSERT_LE(sink.frames.size(), 2u);
  std::size_t points = 0, columns = 0;
  for (const auto& f : sink.frames) {
    EXPECT_FALSE(f.info.complete);
    EXPECT_EQ(f.info.packets_received, 1u);
    EXPECT_EQ(f.info.packets_expected, 75u);
    points += f.count_valid();
    columns += f.cols() - f.info.columns_missing;
  }
  // 24 firings of 16 lasers; with 1808.4 firings per rotation on 1808 columns a firing can
  // share a column with its neighbour (its return then moves one column on, or is dropped).
  EXPECT_LE(points, 24u * 16u);
  EXPECT_GE(points, 24u * 16u - 16u);
  EXPECT_GE(columns, 24u);
  EXPECT_LE(columns, 25u);
  EXPECT_EQ(d.stats().frames_partial, sink.frames.size());
}

TEST(VelodyneDecoderInput, BadPacketsAreRejectedAndCounted) {
  const auto packets = vlp16_stream();
  vd::VelodyneDecoder d(grid_config(), Model::kVlp16, ReturnMode::kStrongest, 600.0);
  drivers::FrameCollector sink;
  ASSERT_EQ(d.feed(packets[0].bytes, packets[0].time_ns, sink), PacketStatus::kOk);
  const std::span<const std::uint8_t> full(packets[1].bytes);
  EXPECT_EQ(d.feed(full.first(1205), 0, sink), PacketStatus::kWrongSize);  // truncated
  EXPECT_EQ(d.feed(full.first(0), 0, sink), PacketStatus::kWrongSize);
  std::vector<std::uint8_t> ouster(12608, 0xAB);
  EXPECT_EQ(d.feed(ouster, 0, sink), PacketStatus::kWrongSize);
  std::mt19937 rng(3);
  std::vector<std::uint8_t> garbage(vd::kDataPacketSize);
  for (auto& b : garbage) b = static_cast<std::uint8_t>(rng());
  EXPECT_EQ(d.feed(garbage, 0, sink), PacketStatus::kMalformed);
  // Right layout, azimuth out of range.
  std::vector<std::uint8_t> bad_az(packets[1].bytes.begin(), packets[1].bytes.end());
  vd::detail::store_u16(bad_az.data() + 3 * 100 + 2, 36001);
  EXPECT_EQ(d.feed(bad_az, 0, sink), PacketStatus::kMalformed);
  // A packet of another model and of another return mode.
  const auto hdl = vlp16_stream(ReturnMode::kStrongest, Model::kHdl32e);
  EXPECT_EQ(d.feed(hdl[1].bytes, hdl[1].time_ns, sink), PacketStatus::kForeign);
  const auto dual = vlp16_stream(ReturnMode::kDual);
  EXPECT_EQ(d.feed(dual[1].bytes, dual[1].time_ns, sink), PacketStatus::kForeign);
  // A position packet without GPS is auxiliary, one with an impossible stamp malformed.
  std::vector<std::uint8_t> position(vd::kPositionPacketSize, 0);
  EXPECT_EQ(d.feed(position, 0, sink), PacketStatus::kAuxiliary);
  vd::detail::store_u32(position.data() + 198, 4'000'000'000u);
  EXPECT_EQ(d.feed(position, 0, sink), PacketStatus::kMalformed);
  // Replayed packets. packets[2] overtook packets[1]: it waits in the reorder window, and both
  // decode once packets[1] comes; packets[1] once more is then older than the last decoded.
  EXPECT_EQ(d.feed(packets[0].bytes, packets[0].time_ns, sink), PacketStatus::kDuplicate);
  ASSERT_EQ(d.feed(packets[2].bytes, packets[2].time_ns, sink), PacketStatus::kOk);
  EXPECT_EQ(d.feed(packets[2].bytes, packets[2].time_ns, sink), PacketStatus::kDuplicate);
  EXPECT_EQ(d.feed(packets[1].bytes, packets[1].time_ns, sink), PacketStatus::kOk);
  EXPECT_EQ(d.feed(packets[1].bytes, packets[1].time_ns, sink), PacketStatus::kStale);
  const auto& s = d.stats();
  EXPECT_EQ(s.packets, 15u);
  EXPECT_EQ(s.packets_decoded, 3u);
  EXPECT_EQ(s.packets_auxiliary, 1u);
  EXPECT_EQ(s.packets_rejected, 8u);
  EXPECT_EQ(s.packets_stale, 3u);
  EXPECT_EQ(d.positions_received(), 1u);
  EXPECT_FALSE(d.last_position().has_value());
  // packets[1] came, truncated (and as a bad azimuth): counted rejected, so not also lost.
  EXPECT_EQ(s.packets_lost, 0u);
}

TEST(VelodyneDecoderInput, TruncatedPacketIsCountedRejectedNotAlsoLost) {
  const auto packets = vlp16_stream();
  vd::VelodyneDecoder d(grid_config(), Model::kVlp16, ReturnMode::kStrongest, 600.0);
  drivers::FrameCollector sink;
  for (std::size_t i = 0; i < 40; ++i) {
    if (i == 20) continue;  // lost on the way
    const std::span<const std::uint8_t> bytes(packets[i].bytes);
    (void)d.feed(i == 10 ? bytes.first(1000) : bytes, packets[i].time_ns, sink);
  }
  EXPECT_EQ(d.stats().packets_rejected, 1u);
  EXPECT_EQ(d.stats().packets_lost, 1u);  // packet 20 only
}

TEST(VelodyneDecoderInput, CorruptedTimestampCostsAtMostOneRotationOfLoss) {
  auto packets = vlp16_stream();
  vd::VelodyneDecoder d(grid_config(), Model::kVlp16, ReturnMode::kStrongest, 600.0);
  drivers::FrameCollector sink;
  // 20 minutes ahead: 900,000 packet intervals, though one packet came.
  std::uint8_t* stamp_bytes = packets[30].bytes.data() + vd::kTimestampOffset;
  const std::uint32_t stamp = vd::detail::load_u32(stamp_bytes) + 1'200'000'000u;
  ASSERT_LT(stamp, 3'600'000'000u);  // still inside the hour
  vd::detail::store_u32(stamp_bytes, stamp);
  for (std::size_t i = 0; i <= 30; ++i) (void)d.feed(packets[i].bytes, packets[i].time_ns, sink);
  d.flush(sink);  // the last packet waits in the reorder window for those it might have passed
  EXPECT_LE(d.stats().packets_lost, d.sensor().packets_per_frame);
  EXPECT_GE(d.stats().packets_lost, 1u);
}

TEST(VelodyneDecoderInput, RandomBytesNeverCrash) {
  vd::VelodyneDecoder d(grid_config(), Model::kVlp16, ReturnMode::kStrongest, 600.0);
  drivers::FrameCollector sink;
  std::mt19937 rng(11);
  const auto packets = vlp16_stream();
  for (int i = 0; i < 3000; ++i) {
    std::vector<std::uint8_t> p(packets[static_cast<std::size_t>(i) % packets.size()].bytes.begin(),
                                packets[static_cast<std::size_t>(i) % packets.size()].bytes.end());
    // Corrupt a few bytes anywhere, sometimes the flags, the azimuths or the stamp.
    for (int k = 0; k < 4; ++k) p[rng() % p.size()] = static_cast<std::uint8_t>(rng());
    d.feed(p, static_cast<std::int64_t>(rng()), sink);
  }
  d.flush(sink);
  EXPECT_EQ(d.stats().packets, 3000u);
  for (const auto& f : sink.frames) EXPECT_EQ(f.geometry(), d.sensor().geometry);
}

TEST(VelodyneDecoderTimeout, PollReleasesAfterTheGapTimeout) {
  const auto packets = vlp16_stream();
  auto cfg = grid_config();
  cfg.gap_timeout_s = 0.2;
  vd::VelodyneDecoder d(cfg, Model::kVlp16, ReturnMode::kStrongest, 600.0);
  drivers::FrameCollector sink;
  const std::int64_t t0 = 5'000'000'000LL;
  for (std::size_t i = 0; i < 40; ++i)
    d.feed(packets[i].bytes, t0 + packets[i].time_ns - packets[0].time_ns, sink);
  const std::int64_t last = t0 + packets[39].time_ns - packets[0].time_ns;
  // The stream started 1° before the cut: that sliver of a rotation was released by the cut.
  const std::size_t before = sink.frames.size();
  ASSERT_LE(before, 1u);
  d.poll(last + 150'000'000, sink);
  EXPECT_EQ(sink.frames.size(), before);
  d.poll(last + 250'000'000, sink);
  ASSERT_EQ(sink.frames.size(), before + 1);
  EXPECT_FALSE(sink.frames.back().info.complete);
  EXPECT_GE(sink.frames.back().info.packets_received, 39u);
  // The stream then restarts cleanly on the next packet.
  EXPECT_EQ(d.feed(packets[60].bytes, last + 300'000'000, sink), PacketStatus::kOk);
  d.flush(sink);
  EXPECT_EQ(sink.frames.size(), before + 2);
}

TEST(VelodyneDecoderStream, CompleteRotationsAreComplete) {
  const auto packets = vlp16_stream();
  vd::VelodyneDecoder d(grid_config(), Model::kVlp16, ReturnMode::kStrongest, 600.0);
  drivers::FrameCollector sink;
  for (const auto& p : packets) d.feed(p.bytes, p.time_ns, sink);
  d.flush(sink);
  ASSERT_GE(sink.frames.size(), 2u);
  std::size_t complete = 0;
  for (const auto& f : sink.frames) {
    if (!f.info.complete) continue;
    ++complete;
    EXPECT_GE(f.count_valid(), f.geometry().pixels_per_layer() * 99 / 100);
  }
  EXPECT_GE(complete, 1u);
}

TEST(VelodyneDecoderDual, PoliciesSplitTheEchoes) {
  const auto packets = vlp16_stream(ReturnMode::kDual);
  for (auto policy : {vd::DualReturnPolicy::kBothLayers, vd::DualReturnPolicy::kStrongestOnly,
                      vd::DualReturnPolicy::kLastOnly}) {
    auto cfg = grid_config();
    cfg.dual = policy;
    vd::VelodyneDecoder d(cfg, Model::kVlp16, ReturnMode::kDual, 600.0);
    EXPECT_EQ(d.sensor().geometry.layers, policy == vd::DualReturnPolicy::kBothLayers ? 2u : 1u);
    drivers::FrameCollector sink;
    for (const auto& p : packets) ASSERT_EQ(d.feed(p.bytes, p.time_ns, sink), PacketStatus::kOk);
    d.flush(sink);
    ASSERT_FALSE(sink.frames.empty());
    std::size_t both = 0, strongest = 0, last = 0;
    for (const auto& f : sink.frames) {
      for (std::size_t i = 0; i < f.range_m.size(); ++i) {
        if (!f.valid(i)) continue;
        switch (f.return_type[i]) {
          case core::ReturnType::kBoth:
            ++both;
            EXPECT_FLOAT_EQ(f.range_m[i], 5.0f);
            break;
          case core::ReturnType::kStrongest:
            ++strongest;
            EXPECT_FLOAT_EQ(f.range_m[i], 5.0f);
            break;
          case core::ReturnType::kLast:
            ++last;
            EXPECT_FLOAT_EQ(f.range_m[i], 6.0f);
            if (policy == vd::DualReturnPolicy::kBothLayers) {
              EXPECT_GE(i, f.range_m.size() / 2);  // layer 1
            }
            break;
          default: ADD_FAILURE() << "unexpected return type";
        }
      }
    }
    EXPECT_GT(both, 0u);
    EXPECT_EQ(strongest > 0, policy != vd::DualReturnPolicy::kLastOnly);
    EXPECT_EQ(last > 0, policy != vd::DualReturnPolicy::kStrongestOnly);
  }
}

/// Keeps a copy of each frame, then hands the decoder back a used image whose every byte
/// holds something, as a pipeline's swap-based sink does with the image it consumed.
struct SwappingSink : drivers::FrameSink {
  explicit SwappingSink(const core::RangeImageGeometry& g) : used(g) {}
  void on_frame(core::RangeImage& frame) noexcept override {
    frames.push_back(frame);
    std::fill(used.range_m.begin(), used.range_m.end(), 9.5f);
    std::fill(used.x_m.begin(), used.x_m.end(), -3.0f);
    std::fill(used.y_m.begin(), used.y_m.end(), 4.0f);
    std::fill(used.z_m.begin(), used.z_m.end(), 1.5f);
    std::fill(used.intensity.begin(), used.intensity.end(), 77.0f);
    std::fill(used.return_type.begin(), used.return_type.end(), core::ReturnType::kFirst);
    std::fill(used.time_offset_ns.begin(), used.time_offset_ns.end(), 123u);
    std::fill(used.column_time_ns.begin(), used.column_time_ns.end(), 42);
    std::fill(used.column_valid.begin(), used.column_valid.end(), std::uint8_t{1});
    used.info.frame_id = 999;
    frame.swap(used);
  }
  core::RangeImage used;
  std::vector<core::RangeImage> frames;
};

TEST(VelodyneDecoderStream, ASinkThatSwapsInAUsedImageGetsTheFramesACopyingSinkGets) {
  // The decoder clears its image band by band as the rotation reaches each column, so nothing
  // of what the swapped-in image held may survive: not in the pixels it writes, not in the
  // ones it leaves empty (layer 1 where both echoes are one), not in the columns.
  const auto packets = vlp16_stream(ReturnMode::kDual);
  vd::VelodyneDecoder copying(grid_config(), Model::kVlp16, ReturnMode::kDual, 600.0);
  vd::VelodyneDecoder swapping(grid_config(), Model::kVlp16, ReturnMode::kDual, 600.0);
  drivers::FrameCollector copies;
  SwappingSink swaps(swapping.sensor().geometry);
  for (const auto& p : packets) {
    copying.feed(p.bytes, p.time_ns, copies);
    swapping.feed(p.bytes, p.time_ns, swaps);
  }
  copying.flush(copies);
  swapping.flush(swaps);
  ASSERT_GE(copies.frames.size(), 3u);
  ASSERT_EQ(swaps.frames.size(), copies.frames.size());
  for (std::size_t k = 0; k < copies.frames.size(); ++k) {
    const core::RangeImage& a = copies.frames[k];
    const core::RangeImage& b = swaps.frames[k];
    SCOPED_TRACE("frame " + std::to_string(k));
    EXPECT_LT(a.count_valid(), a.range_m.size()) << "no empty pixel";
    expect_same_frame(a, b);
    EXPECT_EQ(b.info.frame_id, a.info.frame_id);
  }
  EXPECT_EQ(swapping.stats().returns_collided, copying.stats().returns_collided);
}

TEST(VelodyneDecoderDual, Vls128DualDecodesBothEchoesFromItsEightBlocks) {
  // VLS-128 dual packets use blocks 0-7 only: what the decoder precomputes per block must
  // leave the other four alone (they name no laser).
  const auto packets = vlp16_stream(ReturnMode::kDual, Model::kVls128);
  vd::DecoderConfig cfg;
  cfg.model = Model::kVls128;
  cfg.rpm = 600.0;
  vd::VelodyneDecoder d(cfg, Model::kVls128, ReturnMode::kDual, 600.0);
  ASSERT_EQ(d.sensor().geometry.layers, 2u);
  drivers::FrameCollector sink;
  for (const auto& p : packets) ASSERT_EQ(d.feed(p.bytes, p.time_ns, sink), PacketStatus::kOk);
  d.flush(sink);
  ASSERT_FALSE(sink.frames.empty());
  std::size_t first = 0, second = 0;
  for (const auto& f : sink.frames) {
    first += f.count_valid(0);
    second += f.count_valid(1);
    for (std::size_t i = 0; i < f.range_m.size(); ++i) {
      if (!f.valid(i)) continue;
      // Raw 2500 and 3000 at the VLS-128's 4 mm unit.
      EXPECT_FLOAT_EQ(f.range_m[i], i < f.range_m.size() / 2 ? 10.0f : 12.0f);
    }
  }
  EXPECT_GT(first, 0u);
  EXPECT_GT(second, 0u);
}

TEST(VelodyneFactory, DetectsModelModeAndRpm) {
  const auto packets = vlp16_stream(ReturnMode::kDual);
  auto d = vd::make_decoder(vd::DecoderConfig{}, packets[0].bytes);
  EXPECT_EQ(d->model(), Model::kVlp16);
  EXPECT_EQ(d->return_mode(), ReturnMode::kDual);
  EXPECT_DOUBLE_EQ(d->sensor().rpm, 600.0);
  EXPECT_EQ(d->sensor().return_mode, "dual");
  EXPECT_TRUE(d->warnings().empty());
}

TEST(VelodyneFactory, OverrideThatContradictsThePacketsIsWarned) {
  const auto packets = vlp16_stream(ReturnMode::kStrongest, Model::kHdl32e);
  vd::DecoderConfig cfg;
  cfg.model = Model::kVlp16HiRes;
  auto d = vd::make_decoder(cfg, packets[0].bytes);
  EXPECT_EQ(d->model(), Model::kVlp16HiRes);
  ASSERT_EQ(d->warnings().size(), 1u);
  EXPECT_NE(d->warnings()[0].find("HDL-32E"), std::string::npos);
}

TEST(VelodyneFactory, RejectsWhatCannotBeDecoded) {
  std::vector<std::uint8_t> zeros(vd::kDataPacketSize, 0);
  EXPECT_THROW((void)vd::make_decoder(vd::DecoderConfig{}, zeros), std::runtime_error);
  EXPECT_THROW((void)vd::make_decoder(vd::DecoderConfig{}, std::vector<std::uint8_t>(100)),
               std::runtime_error);
  // HDL-64E without its calibration.
  std::vector<std::uint8_t> hdl64(vd::kDataPacketSize, 0);
  for (std::size_t b = 0; b < 12; ++b) {
    vd::detail::store_u16(hdl64.data() + b * 100, b % 2 == 0 ? vd::kFlagUpper : vd::kFlagLower);
    vd::detail::store_u16(hdl64.data() + b * 100 + 2, static_cast<std::uint16_t>(17 * (b / 2)));
  }
  try {
    (void)vd::make_decoder(vd::DecoderConfig{}, hdl64);
    ADD_FAILURE() << "HDL-64E without calibration accepted";
  } catch (const std::runtime_error& e) {
    EXPECT_NE(std::string(e.what()).find("calibration"), std::string::npos);
  }
  // A calibration for another laser count.
  const auto hdl32 = shared_data("velodyne/calibration/ros-drivers-velodyne/32db.yaml");
  if (std::filesystem::exists(hdl32)) {
    vd::DecoderConfig cfg;
    cfg.calibration = hdl32;
    const auto packets = vlp16_stream();
    try {
      (void)vd::make_decoder(cfg, packets[0].bytes);
      ADD_FAILURE() << "32-laser calibration accepted for a VLP-16";
    } catch (const std::runtime_error& e) {
      EXPECT_NE(std::string(e.what()).find("32db.yaml"), std::string::npos) << e.what();
    }
  }
  vd::DecoderConfig bad;
  bad.rpm = 5000.0;
  EXPECT_THROW(vd::VelodyneDecoder(bad, Model::kVlp16, ReturnMode::kStrongest, 5000.0),
               std::runtime_error);
}

TEST(VelodyneFactory, EstimatesRpmFromSeveralPackets) {
  vd::EncoderConfig ec;
  ec.model = Model::kHdl32e;
  ec.rpm = 706.0;
  ec.start_time_ns = 1'700'000'000'000'000'000LL;
  vd::Encoder enc(ec);
  vd::RawFirings raw;
  raw.cycles = 12 * 40;
  raw.distance.assign(raw.cycles * 32, 1000);
  raw.intensity.assign(raw.cycles * 32, 1);
  const auto packets = enc.encode_firings(raw);
  std::vector<std::span<const std::uint8_t>> head;
  for (const auto& p : packets) head.emplace_back(p.bytes);
  auto d = vd::make_decoder(vd::DecoderConfig{}, head);
  EXPECT_DOUBLE_EQ(d->sensor().rpm, 706.0);
  EXPECT_EQ(d->sensor().geometry.cols, vd::default_columns(Model::kHdl32e, 706.0));
}

}  // namespace
}  // namespace ldn::test::velodyne
