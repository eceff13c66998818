// Encoder -> decoder round trips over every profile and column window, and the frame assembly
// rules (reordering, early next frame, stale, duplicate, init_id change, loss, gap timeout).

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstring>
#include <random>
#include <span>
#include <stdexcept>
#include <tuple>
#include <vector>

#include "common/frame_compare.hpp"
#include "ldn/drivers/frame_collector.hpp"
#include "ldn/drivers/ouster/decoder.hpp"
#include "ldn/drivers/ouster/encoder.hpp"
#include "ldn/drivers/packet_order.hpp"
#include "ouster_test_util.hpp"

namespace os = ldn::drivers::ouster;
using ldn::core::RangeImage;
using ldn::core::ReturnType;
using ldn::drivers::FrameCollector;
using ldn::drivers::PacketStatus;
using ldn::test::ouster::synthetic_metadata;

namespace {

using Packets = std::vector<std::vector<std::uint8_t>>;

/// A synthetic image in the decoder's layout: every pixel fired inside the window has a return
/// (a few deliberately empty), ranges between 0.5 and 120 m, integer reflectivity.
RangeImage synthetic_image(const os::SensorMetadata& m, std::uint32_t layers, std::uint32_t seed) {
  RangeImage img({m.pixels_per_column, m.columns_per_frame, layers});
  const auto rows = os::beam_rows(m);
  std::mt19937 rng(seed);
  std::uniform_real_distribution<float> range(0.5f, 120.0f);
  std::uniform_int_distribution<int> refl(0, 255);
  const std::int64_t t0 = 1'000'000'000'000ll + seed;
  img.info.start_time_ns = t0;
  for (std::uint32_t mid = 0; mid < m.columns_per_frame; ++mid) {
    if (!m.in_window(mid)) continue;
    img.set_column(mid, t0 + static_cast<std::int64_t>(mid) * 97'656);
    for (std::uint32_t b = 0; b < m.pixels_per_column; ++b) {
      const auto w = static_cast<int>(m.columns_per_frame);
      const auto dst = static_cast<std::uint32_t>(
          ((static_cast<int>(mid) + m.pixel_shift_by_row[b]) % w + w) % w);
      for (std::uint32_t l = 0; l < layers; ++l) {
        if ((mid * 7 + b * 3 + l) % 23 == 0) continue;  // no return here
        const float r = range(rng) + 10.0f * static_cast<float>(l);
        img.set_pixel(img.index(l, rows[b], dst), r, 0, 0, 0, static_cast<float>(refl(rng)),
                      ReturnType::kSingle, 0);
      }
    }
  }
  return img;
}

Packets encode_frame(const os::Encoder& enc, const RangeImage& img, std::uint32_t frame_id,
                     std::uint32_t init_id = 0, bool keep_init = false) {
  std::vector<std::uint8_t> bytes;
  auto header = enc.default_header();
  header.frame_id = frame_id;
  if (keep_init) header.init_id = init_id;
  EXPECT_TRUE(enc.encode(img, header, bytes));
  Packets out;
  for (std::size_t off = 0; off < bytes.size(); off += enc.packet_size()) {
    out.emplace_back(bytes.begin() + static_cast<std::ptrdiff_t>(off),
                     bytes.begin() + static_cast<std::ptrdiff_t>(off + enc.packet_size()));
  }
  return out;
}

std::vector<PacketStatus> feed_all(os::OusterDecoder& dec, const Packets& packets,
                                   FrameCollector& sink, std::int64_t t0 = 0) {
  std::vector<PacketStatus> st;
  for (std::size_t i = 0; i < packets.size(); ++i) {
    st.push_back(dec.feed(packets[i], t0 + static_cast<std::int64_t>(i) * 100'000, sink));
  }
  return st;
}

using ldn::test::expect_same_image;

struct Case {
  os::Profile profile;
  std::array<std::uint32_t, 2> window;
};

class OusterRoundTrip : public ::testing::TestWithParam<Case> {};

TEST_P(OusterRoundTrip, EncodeDecodeReproducesRangesXyzReflectivity) {
  const auto [profile, window] = GetParam();
  const auto m = synthetic_metadata(profile, 512, 16, window);
  const std::uint32_t layers = m.returns();
  const RangeImage src = synthetic_image(m, layers, 7);
  const os::Encoder enc(m);
  const auto packets = encode_frame(enc, src, 100);
  ASSERT_EQ(packets.size(), m.packets_per_frame());

  auto dec = os::make_decoder(m);
  FrameCollector sink;
  for (auto s : feed_all(*dec, packets, sink)) EXPECT_EQ(s, PacketStatus::kOk);
  ASSERT_EQ(sink.frames.size(), 1u) << "released on its own last packet";
  const RangeImage& out = sink.frames[0];
  ASSERT_EQ(out.geometry(), src.geometry());
  EXPECT_TRUE(out.info.complete);
  EXPECT_EQ(out.info.packets_expected, m.packets_per_frame());
  EXPECT_EQ(out.info.packets_received, m.packets_per_frame());
  EXPECT_EQ(out.info.columns_missing, 0u);
  EXPECT_EQ(out.info.start_time_ns,
            src.info.start_time_ns +
                (m.column_window[0] > m.column_window[1] ? 0 : m.column_window[0] * 97'656));

  const double unit_m = (profile == os::Profile::kRng15Rfl8Nir8 ||
                         profile == os::Profile::kRng15Rfl8Nir8Dual ||
                         profile == os::Profile::kFusaRng15Rfl8Nir8Dual)
                            ? 0.008
                            : 0.001;
  const auto& lut = dec->lut();
  const auto& rows = dec->rows();
  std::size_t checked = 0;
  for (std::uint32_t b = 0; b < m.pixels_per_column; ++b) {
    for (std::uint32_t mid = 0; mid < m.columns_per_frame; ++mid) {
      const std::uint32_t dst =
          (mid + static_cast<std::uint32_t>(m.pixel_shift_by_row[b])) % m.columns_per_frame;
      for (std::uint32_t l = 0; l < layers; ++l) {
        const std::size_t i = src.index(l, rows[b], dst);
        ASSERT_EQ(out.valid(i), src.valid(i)) << "beam " << b << " mid " << mid;
        if (!src.valid(i)) continue;
        ++checked;
        EXPECT_NEAR(out.range_m[i], src.range_m[i], unit_m / 2 + 1e-5);
        EXPECT_EQ(out.intensity[i], src.intensity[i]);
        EXPECT_EQ(out.return_type[i], layers == 2
                                          ? (l == 0 ? ReturnType::kFirst : ReturnType::kSecond)
                                          : ReturnType::kSingle);
        const double mm = std::round(out.range_m[i] * 1000.0);
        const auto& e = lut.at(b, mid);
        EXPECT_NEAR(out.x_m[i], mm * e.dx + e.ox, 1e-4);
        EXPECT_NEAR(out.y_m[i], mm * e.dy + e.oy, 1e-4);
        EXPECT_NEAR(out.z_m[i], mm * e.dz + e.oz, 1e-4);
        EXPECT_EQ(out.time_offset_ns[i],
                  static_cast<std::uint32_t>(src.column_time_ns[mid] - out.info.start_time_ns));
      }
    }
  }
  EXPECT_GT(checked, m.valid_columns_per_frame() * m.pixels_per_column * layers * 9 / 10);

  // Second round on the decoded image: now everything is exactly representable.
  const auto again = encode_frame(enc, out, 101);
  auto dec2 = os::make_decoder(m);
  FrameCollector sink2;
  feed_all(*dec2, again, sink2);
  ASSERT_EQ(sink2.frames.size(), 1u);
  expect_same_image(sink2.frames[0], out);
}

INSTANTIATE_TEST_SUITE_P(ProfilesAndWindows, OusterRoundTrip,
                         ::testing::Values(Case{os::Profile::kLegacy, {0, 0}},
                                           Case{os::Profile::kRng19Rfl8Sig16Nir16, {0, 0}},
                                           Case{os::Profile::kRng19Rfl8Sig16Nir16Dual, {0, 0}},
                                           Case{os::Profile::kRng15Rfl8Nir8, {0, 0}},
                                           Case{os::Profile::kRng15Rfl8Nir8Dual, {0, 0}},
                                           Case{os::Profile::kFusaRng15Rfl8Nir8Dual, {0, 0}},
                                           Case{os::Profile::kLegacy, {100, 300}},
                                           Case{os::Profile::kRng19Rfl8Sig16Nir16Dual, {1, 256}},
                                           Case{os::Profile::kRng15Rfl8Nir8, {370, 85}},
                                           Case{os::Profile::kFusaRng15Rfl8Nir8Dual, {400, 90}}),
                         [](const ::testing::TestParamInfo<Case>& info) {
                           std::string name(os::profile_name(info.param.profile));
                           if (info.param.window[1] != 0) {
                             name += "_win" + std::to_string(info.param.window[0]) + "_" +
                                     std::to_string(info.param.window[1]);
                           }
                           return name;
                         });

// A fixture with one dual-return stream of two consecutive frames.
class OusterFrames : public ::testing::Test {
 protected:
  OusterFrames()
      : meta_(synthetic_metadata(os::Profile::kRng19Rfl8Sig16Nir16Dual, 512, 16)), enc_(meta_) {
    img_a_ = synthetic_image(meta_, 2, 1);
    img_b_ = synthetic_image(meta_, 2, 2);
    a_ = encode_frame(enc_, img_a_, 10);
    b_ = encode_frame(enc_, img_b_, 11);
    auto dec = os::make_decoder(meta_);
    FrameCollector sink;
    feed_all(*dec, a_, sink);
    feed_all(*dec, b_, sink);
    ref_a_ = sink.frames.at(0);
    ref_b_ = sink.frames.at(1);
  }
  os::SensorMetadata meta_;
  os::Encoder enc_;
  RangeImage img_a_, img_b_, ref_a_, ref_b_;
  Packets a_, b_;
};

TEST_F(OusterFrames, ShuffledPacketsGiveTheSameImage) {
  Packets shuffled = a_;
  std::mt19937 rng(3);
  std::shuffle(shuffled.begin(), shuffled.end(), rng);
  auto dec = os::make_decoder(meta_);
  FrameCollector sink;
  feed_all(*dec, shuffled, sink);
  ASSERT_EQ(sink.frames.size(), 1u);
  EXPECT_TRUE(sink.frames[0].info.complete);
  expect_same_image(sink.frames[0], ref_a_);
}

TEST_F(OusterFrames, NextFramePacketsArrivingEarlyAreCachedAndReplayed) {
  Packets stream(a_.begin(), a_.end() - 1);
  stream.push_back(b_[0]);
  stream.push_back(b_[1]);
  stream.push_back(a_.back());
  stream.insert(stream.end(), b_.begin() + 2, b_.end());
  auto dec = os::make_decoder(meta_);
  FrameCollector sink;
  const auto st = feed_all(*dec, stream, sink);
  for (auto s : st) EXPECT_EQ(s, PacketStatus::kOk);
  ASSERT_EQ(sink.frames.size(), 2u);
  EXPECT_TRUE(sink.frames[0].info.complete);
  EXPECT_TRUE(sink.frames[1].info.complete);
  expect_same_image(sink.frames[0], ref_a_);
  expect_same_image(sink.frames[1], ref_b_);
  EXPECT_EQ(sink.frames[1].info.frame_id, sink.frames[0].info.frame_id + 1);
  EXPECT_EQ(dec->stats().frames_complete, 2u);
  EXPECT_EQ(dec->stats().packets_lost, 0u);
}

TEST_F(OusterFrames, CachedPacketsOfTwoLaterFramesReplayOldestFirst) {
  const RangeImage img_c = synthetic_image(meta_, 2, 3);
  const Packets c = encode_frame(enc_, img_c, 12);
  Packets stream(a_.begin(), a_.end() - 1);
  stream.push_back(c[0]);  // two frames ahead
  stream.push_back(b_[0]);
  stream.push_back(b_[1]);
  stream.push_back(a_.back());
  stream.insert(stream.end(), b_.begin() + 2, b_.end());
  stream.insert(stream.end(), c.begin() + 1, c.end());
  auto dec = os::make_decoder(meta_);
  FrameCollector sink;
  for (auto s : feed_all(*dec, stream, sink)) EXPECT_EQ(s, PacketStatus::kOk);
  ASSERT_EQ(sink.frames.size(), 3u);
  for (const auto& f : sink.frames) EXPECT_TRUE(f.info.complete);
  expect_same_image(sink.frames[0], ref_a_);
  expect_same_image(sink.frames[1], ref_b_);
  auto ref_dec = os::make_decoder(meta_);
  FrameCollector ref;
  feed_all(*ref_dec, c, ref);
  ASSERT_EQ(ref.frames.size(), 1u);
  expect_same_image(sink.frames[2], ref.frames[0]);
  EXPECT_EQ(sink.frames[2].info.frame_id, sink.frames[0].info.frame_id + 2);
  EXPECT_EQ(dec->stats().packets_lost, 0u);
}

TEST_F(OusterFrames, MinRangeDropsCloseReturns) {
  os::DecoderConfig cfg;
  cfg.min_range_m = 50.0f;
  auto dec = os::make_decoder(meta_, cfg);
  FrameCollector sink;
  feed_all(*dec, a_, sink);
  ASSERT_EQ(sink.frames.size(), 1u);
  std::size_t kept = 0;
  for (std::size_t i = 0; i < ref_a_.range_m.size(); ++i) {
    const float r = ref_a_.range_m[i];
    EXPECT_EQ(sink.frames[0].range_m[i], r >= 50.0f ? r : 0.0f);
    kept += r >= 50.0f;
  }
  EXPECT_GT(kept, 0u);
}

TEST_F(OusterFrames, FullCacheReleasesTheIncompleteFrame) {
  const std::uint32_t cache = os::DecoderConfig{}.cache_size;
  ASSERT_LT(cache, b_.size());
  Packets stream(a_.begin(), a_.begin() + 10);
  stream.insert(stream.end(), b_.begin(), b_.begin() + (cache - 1));
  auto dec = os::make_decoder(meta_);
  FrameCollector sink;
  feed_all(*dec, stream, sink);
  EXPECT_EQ(sink.frames.size(), 0u);
  EXPECT_EQ(dec->cached_packets(), cache - 1);
  EXPECT_EQ(dec->feed(b_[cache - 1], 0, sink), PacketStatus::kOk);  // this one fills the cache
  ASSERT_EQ(sink.frames.size(), 1u);
  EXPECT_FALSE(sink.frames[0].info.complete);
  EXPECT_EQ(sink.frames[0].info.packets_received, 10u);
  EXPECT_EQ(dec->cached_packets(), 0u);
  feed_all(*dec, Packets(b_.begin() + cache, b_.end()), sink);
  ASSERT_EQ(sink.frames.size(), 2u);
  expect_same_image(sink.frames[1], ref_b_);
  EXPECT_EQ(dec->stats().frames_partial, 1u);
  EXPECT_EQ(dec->stats().packets_lost, a_.size() - 10);
}

TEST_F(OusterFrames, StaleAndDuplicatePacketsAreDroppedAndCounted) {
  auto dec = os::make_decoder(meta_);
  FrameCollector sink;
  EXPECT_EQ(dec->feed(a_[0], 0, sink), PacketStatus::kOk);
  EXPECT_EQ(dec->feed(a_[0], 0, sink), PacketStatus::kDuplicate);
  feed_all(*dec, Packets(a_.begin() + 1, a_.end()), sink);
  ASSERT_EQ(sink.frames.size(), 1u);
  EXPECT_EQ(dec->feed(a_[5], 0, sink), PacketStatus::kStale);  // its frame was released
  EXPECT_EQ(dec->feed(b_[0], 0, sink), PacketStatus::kOk);
  const auto old = encode_frame(enc_, img_a_, 9);
  EXPECT_EQ(dec->feed(old[3], 0, sink), PacketStatus::kStale);  // older than the open frame
  EXPECT_EQ(dec->stats().packets_stale, 3u);
  feed_all(*dec, Packets(b_.begin() + 1, b_.end()), sink);
  ASSERT_EQ(sink.frames.size(), 2u);
  expect_same_image(sink.frames[1], ref_b_);
}

TEST_F(OusterFrames, InitIdChangeReleasesAndRestarts) {
  auto dec = os::make_decoder(meta_);
  FrameCollector sink;
  feed_all(*dec, Packets(a_.begin(), a_.begin() + 5), sink);
  // The sensor restarted: new init_id, frame ids start over (lower than before).
  const auto restarted = encode_frame(enc_, img_b_, 0, 777, true);
  const auto st = feed_all(*dec, restarted, sink);
  for (auto s : st) EXPECT_EQ(s, PacketStatus::kOk);
  ASSERT_EQ(sink.frames.size(), 2u);
  EXPECT_FALSE(sink.frames[0].info.complete);
  EXPECT_EQ(sink.frames[0].info.packets_received, 5u);
  EXPECT_TRUE(sink.frames[1].info.complete);
  expect_same_image(sink.frames[1], ref_b_);
}

// The same init_id, frame ids back: a replayed capture, or a legacy-profile sensor rebooted.
// kRestartPackets packets that repeat the released frame start a new stream, which then gives
// the same frames again; fewer of them, or late packets that fill a slot their frame missed,
// are only stale.
TEST_F(OusterFrames, FrameIdsBackWithTheSameInitIdRestartTheStream) {
  auto dec = os::make_decoder(meta_);
  FrameCollector sink;
  feed_all(*dec, a_, sink);
  feed_all(*dec, b_, sink);
  ASSERT_EQ(sink.frames.size(), 2u);
  // A few repeated packets of frame b, then its successor (fired a second later): no restart.
  RangeImage later = img_b_;
  for (auto& t : later.column_time_ns) t += 1'000'000'000;
  const auto c = encode_frame(enc_, later, 12);
  for (std::size_t k = 0; k + 1 < ldn::drivers::kRestartPackets; ++k) {
    EXPECT_EQ(dec->feed(b_[k], 0, sink), PacketStatus::kStale);
  }
  EXPECT_EQ(dec->feed(c[0], 0, sink), PacketStatus::kOk);
  EXPECT_EQ(dec->stats().stream_restarts, 0u);
  feed_all(*dec, Packets(c.begin() + 1, c.end()), sink);
  ASSERT_EQ(sink.frames.size(), 3u);
  // Now the whole stream again.
  std::vector<PacketStatus> st;
  for (const auto& p : a_) st.push_back(dec->feed(p, 0, sink));
  for (const auto& p : b_) st.push_back(dec->feed(p, 0, sink));
  EXPECT_EQ(dec->stats().stream_restarts, 1u);
  for (std::size_t i = ldn::drivers::kRestartPackets - 1; i < st.size(); ++i) {
    EXPECT_EQ(st[i], PacketStatus::kOk) << "packet " << i;
  }
  ASSERT_EQ(sink.frames.size(), 5u);
  EXPECT_TRUE(sink.frames[3].info.complete);
  EXPECT_TRUE(sink.frames[4].info.complete);
  expect_same_image(sink.frames[3], ref_a_);
  expect_same_image(sink.frames[4], ref_b_);
  // The candidates answered stale were decoded after all: counted decoded, not stale.
  EXPECT_EQ(dec->stats().packets_stale, ldn::drivers::kRestartPackets - 1);
  EXPECT_EQ(dec->stats().packets_decoded, 2 * a_.size() + 2 * b_.size() + c.size());
}

TEST_F(OusterFrames, LatePacketOfAReleasedFrameIsStaleNotARestart) {
  auto dec = os::make_decoder(meta_);
  FrameCollector sink;
  // Frame a without its last packets, released when the cache fills with frame b's.
  const std::uint32_t cache = os::DecoderConfig{}.cache_size;
  feed_all(*dec, Packets(a_.begin(), a_.end() - 6), sink);
  feed_all(*dec, Packets(b_.begin(), b_.begin() + cache), sink);
  ASSERT_EQ(sink.frames.size(), 1u);
  for (auto it = a_.end() - 6; it != a_.end(); ++it) {
    EXPECT_EQ(dec->feed(*it, 0, sink), PacketStatus::kStale);
  }
  EXPECT_EQ(dec->stats().stream_restarts, 0u);
  feed_all(*dec, Packets(b_.begin() + cache, b_.end()), sink);
  ASSERT_EQ(sink.frames.size(), 2u);
  expect_same_image(sink.frames[1], ref_b_);
}

TEST_F(OusterFrames, RandomLossInvalidatesOnlyTheLostColumns) {
  std::mt19937 rng(11);
  std::vector<bool> lost(a_.size(), false);
  Packets kept;
  std::size_t n_lost = 0;
  for (std::size_t i = 0; i < a_.size(); ++i) {
    if (rng() % 8 == 0) {
      lost[i] = true;
      ++n_lost;
    } else {
      kept.push_back(a_[i]);
    }
  }
  ASSERT_GT(n_lost, 0u);
  auto dec = os::make_decoder(meta_);
  FrameCollector sink;
  feed_all(*dec, kept, sink);
  EXPECT_TRUE(sink.frames.empty());
  dec->flush(sink);
  ASSERT_EQ(sink.frames.size(), 1u);
  const RangeImage& out = sink.frames[0];
  EXPECT_FALSE(out.info.complete);
  EXPECT_EQ(out.info.packets_received, a_.size() - n_lost);
  EXPECT_EQ(out.info.columns_missing, n_lost * 16);
  EXPECT_EQ(dec->stats().packets_lost, n_lost);
  EXPECT_EQ(dec->stats().frames_partial, 1u);
  const auto& rows = dec->rows();
  for (std::uint32_t mid = 0; mid < 512; ++mid) {
    const bool gone = lost[mid / 16];
    ASSERT_EQ(out.column_valid[mid], gone ? 0 : 1) << mid;
    for (std::uint32_t b = 0; b < 16; ++b) {
      const std::uint32_t dst =
          (mid + static_cast<std::uint32_t>(meta_.pixel_shift_by_row[b])) % 512;
      for (std::uint32_t l = 0; l < 2; ++l) {
        const std::size_t i = out.index(l, rows[b], dst);
        if (gone) {
          EXPECT_EQ(out.range_m[i], 0.0f);
          EXPECT_EQ(out.return_type[i], ReturnType::kNone);
        } else {
          EXPECT_EQ(out.range_m[i], ref_a_.range_m[i]);
          EXPECT_EQ(out.x_m[i], ref_a_.x_m[i]);
          EXPECT_EQ(out.intensity[i], ref_a_.intensity[i]);
        }
      }
    }
  }
}

TEST_F(OusterFrames, GapTimeoutReleasesInPoll) {
  auto dec = os::make_decoder(meta_);
  FrameCollector sink;
  const std::int64_t t = 5'000'000'000;
  for (std::size_t i = 0; i < 6; ++i) dec->feed(a_[i], t, sink);
  dec->poll(t + 100'000'000, sink);
  EXPECT_TRUE(sink.frames.empty());
  dec->poll(t + 300'000'000, sink);
  ASSERT_EQ(sink.frames.size(), 1u);
  EXPECT_EQ(sink.frames[0].info.packets_received, 6u);
  EXPECT_FALSE(sink.frames[0].info.complete);
  dec->poll(t + 900'000'000, sink);
  dec->flush(sink);
  EXPECT_EQ(sink.frames.size(), 1u);
}

TEST_F(OusterFrames, KeepOnlyFirstReturn) {
  os::DecoderConfig cfg;
  cfg.keep_second_return = false;
  auto dec = os::make_decoder(meta_, cfg);
  EXPECT_EQ(dec->sensor().geometry.layers, 1u);
  FrameCollector sink;
  feed_all(*dec, a_, sink);
  ASSERT_EQ(sink.frames.size(), 1u);
  const RangeImage& out = sink.frames[0];
  ASSERT_EQ(out.layers(), 1u);
  const auto first = ref_a_.layer_view(ref_a_.range_m, 0);
  EXPECT_TRUE(std::equal(first.begin(), first.end(), out.range_m.begin()));
  for (std::size_t i = 0; i < out.range_m.size(); ++i) {
    if (out.valid(i)) {
      ASSERT_EQ(out.return_type[i], ReturnType::kFirst);
    }
  }
}

TEST_F(OusterFrames, BadPacketsAreRejectedAndCounted) {
  auto dec = os::make_decoder(meta_);
  FrameCollector sink;
  std::vector<std::uint8_t> small(a_[0].begin(), a_[0].end() - 1);
  EXPECT_EQ(dec->feed(small, 0, sink), PacketStatus::kWrongSize);
  std::vector<std::uint8_t> big(a_[0]);
  big.push_back(0);
  EXPECT_EQ(dec->feed(big, 0, sink), PacketStatus::kWrongSize);
  EXPECT_EQ(dec->feed({}, 0, sink), PacketStatus::kWrongSize);
  std::vector<std::uint8_t> imu(48, 0);
  EXPECT_EQ(dec->feed(imu, 0, sink), PacketStatus::kAuxiliary);
  // Another sensor's serial on the same port.
  auto foreign = a_[0];
  enc_.format().prod_sn.set(foreign.data(), 999);
  EXPECT_EQ(dec->feed(foreign, 0, sink), PacketStatus::kForeign);
  // A measurement id beyond the frame width.
  auto bad_mid = a_[0];
  enc_.format().col_measurement_id.set(enc_.format().column(bad_mid.data(), 0), 600);
  EXPECT_EQ(dec->feed(bad_mid, 0, sink), PacketStatus::kMalformed);
  const auto& s = dec->stats();
  EXPECT_EQ(s.packets, 6u);
  EXPECT_EQ(s.packets_rejected, 5u);
  EXPECT_EQ(s.packets_auxiliary, 1u);
  EXPECT_EQ(s.packets_decoded, 0u);
  EXPECT_TRUE(sink.frames.empty());
}

TEST_F(OusterFrames, ColumnTimestampsNoClockCanGiveRejectThePacket) {
  auto dec = os::make_decoder(meta_);
  FrameCollector sink;
  const os::PacketFormat& f = enc_.format();
  // Beyond the signed 64-bit nanoseconds: differences to the other columns would overflow.
  auto beyond = a_[1];
  f.col_timestamp.set(f.column(beyond.data(), 3), 0xFFFF'FFFF'FFFF'FFF0ull);
  // One column a minute after its neighbours in the same packet.
  auto spread = a_[2];
  std::uint8_t* column = f.column(spread.data(), 5);
  f.col_timestamp.set(column, f.col_timestamp.get(column) + 60'000'000'000ull);
  std::vector<PacketStatus> statuses;
  for (std::size_t i = 0; i < a_.size(); ++i) {
    const auto& packet = i == 1 ? beyond : (i == 2 ? spread : a_[i]);
    statuses.push_back(dec->feed(packet, 0, sink));
  }
  dec->flush(sink);
  EXPECT_EQ(statuses[1], PacketStatus::kMalformed);
  EXPECT_EQ(statuses[2], PacketStatus::kMalformed);
  EXPECT_EQ(dec->stats().packets_rejected, 2u);
  ASSERT_EQ(sink.frames.size(), 1u);
  const RangeImage& frame = sink.frames[0];
  EXPECT_EQ(frame.info.start_time_ns, ref_a_.info.start_time_ns);
  EXPECT_EQ(frame.info.end_time_ns, ref_a_.info.end_time_ns);
  EXPECT_FALSE(frame.info.complete);
}

TEST_F(OusterFrames, TruncatedPacketIsCountedRejectedNotAlsoLost) {
  auto dec = os::make_decoder(meta_);
  FrameCollector sink;
  for (std::size_t i = 0; i < a_.size(); ++i) {
    if (i == 5) continue;  // lost on the way
    const std::span<const std::uint8_t> bytes(a_[i]);
    (void)dec->feed(i == 3 ? bytes.first(bytes.size() / 2) : bytes, 0, sink);
  }
  dec->flush(sink);
  EXPECT_EQ(dec->stats().packets_rejected, 1u);
  EXPECT_EQ(dec->stats().packets_lost, 1u);  // packet 5 only
}

TEST_F(OusterFrames, RandomBytesNeverCrash) {
  auto dec = os::make_decoder(meta_);
  FrameCollector sink;
  std::mt19937 rng(5);
  std::vector<std::uint8_t> buf(a_[0].size());
  for (int k = 0; k < 300; ++k) {
    for (auto& byte : buf) byte = static_cast<std::uint8_t>(rng());
    enc_.format().prod_sn.set(buf.data(), meta_.serial);  // get past the serial check
    const auto n = (k % 3 == 0) ? buf.size() - (rng() % 64) : buf.size();
    (void)dec->feed(std::span<const std::uint8_t>(buf.data(), n), k * 1000, sink);
  }
  dec->flush(sink);
  EXPECT_EQ(dec->stats().packets, 300u);
  for (const auto& f : sink.frames) {
    for (std::size_t i = 0; i < f.range_m.size(); ++i) {
      ASSERT_TRUE(std::isfinite(f.x_m[i]) && std::isfinite(f.range_m[i]));
    }
  }
}

TEST(OusterFrameIds, FrameIdWrapsAreNotStale) {
  for (auto profile : {os::Profile::kRng15Rfl8Nir8, os::Profile::kFusaRng15Rfl8Nir8Dual}) {
    const auto m = synthetic_metadata(profile, 512, 16);
    const os::Encoder enc(m);
    const auto img = synthetic_image(m, m.returns(), 3);
    const std::uint32_t last = profile == os::Profile::kFusaRng15Rfl8Nir8Dual ? 0xFFFFFFFFu
                                                                              : 0xFFFFu;
    auto dec = os::make_decoder(m);
    FrameCollector sink;
    for (auto s : feed_all(*dec, encode_frame(enc, img, last), sink))
      EXPECT_EQ(s, PacketStatus::kOk);
    for (auto s : feed_all(*dec, encode_frame(enc, img, 0), sink)) EXPECT_EQ(s, PacketStatus::kOk);
    ASSERT_EQ(sink.frames.size(), 2u);
    EXPECT_EQ(sink.frames[1].info.frame_id, sink.frames[0].info.frame_id + 1);
    EXPECT_EQ(dec->feed(encode_frame(enc, img, last)[0], 0, sink), PacketStatus::kStale);
  }
}

TEST(OusterFrameIds, FusaFrameIdIsThirtyTwoBits) {
  const auto m = synthetic_metadata(os::Profile::kFusaRng15Rfl8Nir8Dual, 512, 16);
  const os::Encoder enc(m);
  const auto img = synthetic_image(m, 2, 4);
  const auto p = encode_frame(enc, img, 0x12345678u);
  EXPECT_EQ(enc.format().frame_id.get(p[0].data()), 0x12345678u);
  EXPECT_EQ(enc.format().init_id.get(p[0].data()), 4242u);
  EXPECT_EQ(enc.format().prod_sn.get(p[0].data()), 123456789012ull);
  EXPECT_EQ(p[0][0], 1u);  // packet type, 8 bits in the FUSA header
}

TEST(OusterFactory, UnsupportedProfilesThrow) {
  auto m = synthetic_metadata(os::Profile::kRng15Rfl8Nir8, 512, 16);
  m.udp_profile_lidar = os::Profile::kUnsupported;
  m.udp_profile_lidar_name = "RNG19_RFL8_SIG16_NIR16_ZONE16";
  EXPECT_THROW((void)os::make_decoder(m), std::invalid_argument);
  EXPECT_THROW((void)os::Encoder(m), std::invalid_argument);
}

TEST(OusterFactory, SensorInfoDescribesTheImage) {
  const auto m = synthetic_metadata(os::Profile::kRng19Rfl8Sig16Nir16Dual, 1024, 16);
  const auto dec = os::make_decoder(m);
  const auto& s = dec->sensor();
  EXPECT_EQ(s.vendor, "ouster");
  EXPECT_EQ(s.profile, "RNG19_RFL8_SIG16_NIR16_DUAL");
  EXPECT_EQ(s.return_mode, "dual");
  EXPECT_EQ(s.geometry.rows, 16u);
  EXPECT_EQ(s.geometry.cols, 1024u);
  EXPECT_EQ(s.geometry.layers, 2u);
  EXPECT_EQ(s.packets_per_frame, 64u);
  ASSERT_EQ(s.row_elevation_rad.size(), 16u);
  for (std::size_t r = 1; r < 16; ++r)
    EXPECT_GT(s.row_elevation_rad[r - 1], s.row_elevation_rad[r]);
  EXPECT_DOUBLE_EQ(s.frame_rate_hz, 10.0);
}

TEST(OusterPacketFormat, FieldInfoReadsAndWritesBitFields) {
  std::array<std::uint8_t, 16> buf{};
  const auto f = os::FieldInfo::at_bit(19, 5);
  f.set(buf.data(), 0x1F);
  EXPECT_EQ(f.get(buf.data()), 0x1Fu);
  EXPECT_EQ(buf[2], 0xF8);
  const auto r = os::FieldInfo::at_bit(0, 15, 3);
  r.set(buf.data(), 8 * 1234);
  EXPECT_EQ(r.get(buf.data()), 8u * 1234u);
  EXPECT_EQ(f.get(buf.data()), 0x1Fu) << "neighbouring bits untouched";
  const auto sn = os::FieldInfo::at_bit(56, 40);
  sn.set(buf.data(), 122247000785ull);
  EXPECT_EQ(sn.get(buf.data()), 122247000785ull);
  EXPECT_EQ(sn.bytes, 5u);
}

}  // namespace
