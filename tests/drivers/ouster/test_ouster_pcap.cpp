// Real Ouster captures (ouster-sdk test data, read in place from the shared data directory):
// frame counts, plausibility, an independent XYZ computation, destaggering, windows, edge cases.

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstring>
#include <filesystem>
#include <numbers>
#include <string>
#include <vector>

#include "common/datagrams.hpp"
#include "common/test_data.hpp"
#include "ldn/drivers/frame_collector.hpp"
#include "ldn/drivers/io/pcap.hpp"
#include "ldn/drivers/ouster/decoder.hpp"
#include "ldn/drivers/ouster/encoder.hpp"
#include "ouster_test_util.hpp"

namespace os = ldn::drivers::ouster;
namespace io = ldn::drivers::io;
using ldn::core::RangeImage;
using ldn::drivers::FrameCollector;
using ldn::drivers::PacketStatus;

namespace {

using ldn::test::Datagram;

std::vector<Datagram> read_pcap(const std::filesystem::path& path, io::UdpFilter filter = {}) {
  return ldn::test::read_datagrams(path, filter);
}

std::filesystem::path pcap_dir() { return ldn::test::shared_data("ouster/pcaps"); }

struct Decoded {
  std::vector<RangeImage> frames;
  ldn::drivers::DecoderStats stats;
  std::vector<PacketStatus> status;
};

Decoded decode_file(const std::string& pcap, const std::string& json, io::UdpFilter filter = {},
                    os::DecoderConfig cfg = {}) {
  const auto meta = os::load_metadata(pcap_dir() / json);
  auto dec = os::make_decoder(meta, cfg);
  FrameCollector sink;
  Decoded d;
  for (const auto& g : read_pcap(pcap_dir() / pcap, filter)) {
    d.status.push_back(dec->feed(g.payload, g.time_ns, sink));
  }
  dec->flush(sink);
  d.frames = std::move(sink.frames);
  d.stats = dec->stats();
  return d;
}

struct FileCase {
  const char* pcap;
  const char* json;
  std::uint32_t complete_frames;
  std::uint32_t lidar_packets;
};

class OusterPcap : public ::testing::TestWithParam<FileCase> {};

TEST_P(OusterPcap, DecodesExpectedFramesWithPlausiblePoints) {
  const auto c = GetParam();
  LDN_REQUIRE_SHARED_DATA(pcap_dir() / c.pcap);
  const auto meta = os::load_metadata(pcap_dir() / c.json);
  const Decoded d = decode_file(c.pcap, c.json);
  EXPECT_EQ(d.stats.packets_decoded, c.lidar_packets);
  EXPECT_EQ(d.stats.packets_rejected, 0u);
  EXPECT_EQ(d.stats.packets_stale, 0u);
  EXPECT_EQ(d.stats.frames_complete, c.complete_frames);
  std::uint32_t complete = 0;
  for (const auto& f : d.frames) {
    if (!f.info.complete) continue;
    ++complete;
    EXPECT_EQ(f.info.packets_received, meta.packets_per_frame());
    EXPECT_EQ(f.info.columns_missing, 0u);
    EXPECT_EQ(f.layers(), meta.returns());
    const std::size_t valid = f.count_valid(0);
    const double window_share = double(meta.valid_columns_per_frame()) / meta.columns_per_frame;
    EXPECT_GT(valid, f.geometry().pixels_per_layer() * window_share / 4) << "first-return points";
    std::vector<float> ranges;
    for (std::size_t i = 0; i < f.range_m.size(); ++i) {
      if (!f.valid(i)) {
        ASSERT_EQ(f.x_m[i], 0.0f);
        continue;
      }
      ranges.push_back(f.range_m[i]);
      ASSERT_LT(f.range_m[i], 525.0f);  // 19 bits of mm; OS-2 reaches past 300 m
      const double norm = std::sqrt(double(f.x_m[i]) * f.x_m[i] + double(f.y_m[i]) * f.y_m[i] +
                                    double(f.z_m[i]) * f.z_m[i]);
      // |p| differs from the range only by the beam and lidar origin offsets (a few cm).
      ASSERT_NEAR(norm, f.range_m[i], 0.08) << "pixel " << i;
      ASSERT_LE(f.intensity[i], 255.0f);
    }
    std::nth_element(ranges.begin(), ranges.begin() + ranges.size() / 2, ranges.end());
    const float median = ranges[ranges.size() / 2];
    EXPECT_GT(median, 0.5f);
    EXPECT_LT(median, 60.0f);
    // Frame duration: the window's share of one rotation at the metadata's frame rate (a window
    // that wraps spans the whole rotation in time).
    const bool wraps = meta.column_window[1] < meta.column_window[0];
    const double share = wraps ? 1.0 : window_share;
    const double duration_s = double(f.info.end_time_ns - f.info.start_time_ns) * 1e-9;
    EXPECT_NEAR(duration_s, share / meta.fps, 0.15 / meta.fps) << c.pcap;
  }
  EXPECT_EQ(complete, c.complete_frames);
}

INSTANTIATE_TEST_SUITE_P(
    Captures, OusterPcap,
    ::testing::Values(
        FileCase{"OS-1-64_1024x10_fw20.pcap", "OS-1-64_sensor_config_reduced.json", 1, 64},
        FileCase{"OS-1-32-G_v2.1.1_1024x10.pcap", "OS-1-32-G_v2.1.1_1024x10.json", 1, 64},
        FileCase{"OS-2-32-U0_v2.0.0_1024x10.pcap", "OS-2-32-U0_v2.0.0_1024x10.json", 1, 64},
        FileCase{"OS-2-128-U1_v2.3.0_1024x10.pcap", "OS-2-128-U1_v2.3.0_1024x10.json", 1, 64},
        FileCase{"OS-0-32-U1_v2.2.0_1024x10.pcap", "OS-0-32-U1_v2.2.0_1024x10.json", 1, 64},
        FileCase{"OS-0-128-U1_v2.3.0_1024x10.pcap", "OS-0-128-U1_v2.3.0_1024x10.json", 1, 64},
        FileCase{"OS-1-128_v2.3.0_1024x10_lb_n3.pcap", "OS-1-128_v2.3.0_1024x10.json", 3, 192},
        FileCase{"crc_test.pcap", "crc_test.json", 1, 34},
        FileCase{"windowed_frame1.pcap", "windowed_frame1_0.json", 1, 17},
        FileCase{"windowed_frame2.pcap", "windowed_frame2_0.json", 1, 15}),
    [](const ::testing::TestParamInfo<FileCase>& info) {
      std::string n = info.param.pcap;
      n = n.substr(0, n.find(".pcap"));
      for (auto& ch : n) {
        if (!std::isalnum(static_cast<unsigned char>(ch))) ch = '_';
      }
      return n;
    });

// Raw fields read straight from the packet bytes with offsets written out here, independent of
// the driver's tables.
struct RawPixel {
  std::uint32_t mid;
  std::uint32_t beam;
  double range_mm;
  std::uint32_t refl;
};

std::vector<RawPixel> raw_pixels(const std::vector<std::uint8_t>& p, const os::SensorMetadata& m) {
  std::vector<RawPixel> out;
  const std::uint32_t h = m.pixels_per_column;
  auto u16 = [&](std::size_t o) { return std::uint32_t(p[o]) | (std::uint32_t(p[o + 1]) << 8); };
  auto u32 = [&](std::size_t o) { return u16(o) | (u16(o + 2) << 16); };
  for (std::uint32_t c = 0; c < 16; ++c) {
    if (m.udp_profile_lidar == os::Profile::kLegacy) {
      const std::size_t col = c * (16 + h * 12 + 4);
      if ((u32(col + 16 + h * 12) & 1u) == 0) continue;
      for (std::uint32_t b = 0; b < h; ++b) {
        const std::size_t px = col + 16 + b * 12;
        out.push_back({u16(col + 8), b, double(u32(px) & 0xFFFFFu), p[px + 4]});
      }
    } else if (m.udp_profile_lidar == os::Profile::kRng19Rfl8Sig16Nir16) {
      const std::size_t col = 32 + c * (12 + h * 12);
      if ((u16(col + 10) & 1u) == 0) continue;
      for (std::uint32_t b = 0; b < h; ++b) {
        const std::size_t px = col + 12 + b * 12;
        out.push_back({u16(col + 8), b, double(u32(px) & 0x7FFFFu), p[px + 4]});
      }
    } else if (m.udp_profile_lidar == os::Profile::kRng15Rfl8Nir8) {
      const std::size_t col = 32 + c * (12 + h * 4);
      if ((u16(col + 10) & 1u) == 0) continue;
      for (std::uint32_t b = 0; b < h; ++b) {
        const std::size_t px = col + 12 + b * 4;
        out.push_back({u16(col + 8), b, double(u16(px) & 0x7FFFu) * 8.0, p[px + 2]});
      }
    }
  }
  return out;
}

// The vendor formula (lidar-drivers.md 2.3) in double, written out independently of the LUT code.
std::array<double, 3> vendor_xyz(const os::SensorMetadata& m, std::uint32_t beam, std::uint32_t mid,
                                 double range_mm) {
  const double pi = std::numbers::pi;
  const double theta_e = 2 * pi - mid * 2 * pi / m.columns_per_frame;
  const double theta_a = -m.beam_azimuth_angles[beam] * pi / 180;
  const double phi = m.beam_altitude_angles[beam] * pi / 180;
  const auto& b = m.beam_to_lidar_transform;
  const double n = b[11] == 0 ? b[3] : std::hypot(b[3], b[11]);
  const double d[3] = {std::cos(theta_e + theta_a) * std::cos(phi),
                       std::sin(theta_e + theta_a) * std::cos(phi), std::sin(phi)};
  const double o[3] = {std::cos(theta_e) * b[3] - d[0] * n, std::sin(theta_e) * b[3] - d[1] * n,
                       -d[2] * n + b[11]};
  const double lidar[3] = {range_mm * d[0] + o[0], range_mm * d[1] + o[1], range_mm * d[2] + o[2]};
  const auto& t = m.lidar_to_sensor_transform;
  std::array<double, 3> s{};
  for (int r = 0; r < 3; ++r) {
    s[r] =
        (t[r * 4] * lidar[0] + t[r * 4 + 1] * lidar[1] + t[r * 4 + 2] * lidar[2] + t[r * 4 + 3]) *
        1e-3;
  }
  return s;
}

class OusterXyz : public ::testing::TestWithParam<FileCase> {};
class OusterDestagger : public ::testing::TestWithParam<FileCase> {};

// The captures of one frame each that the geometry checks run on.
const std::vector<FileCase> kOneFrameCaptures{
    {"OS-1-64_1024x10_fw20.pcap", "OS-1-64_sensor_config_reduced.json", 1, 64},
    {"OS-2-128-U1_v2.3.0_1024x10.pcap", "OS-2-128-U1_v2.3.0_1024x10.json", 1, 64},
    {"OS-0-128-U1_v2.3.0_1024x10.pcap", "OS-0-128-U1_v2.3.0_1024x10.json", 1, 64}};

std::string case_name(const ::testing::TestParamInfo<FileCase>& info) {
  return std::string("case") + std::to_string(info.index);
}

TEST_P(OusterXyz, MatchesIndependentVendorFormula) {
  const auto c = GetParam();
  LDN_REQUIRE_SHARED_DATA(pcap_dir() / c.pcap);
  const auto meta = os::load_metadata(pcap_dir() / c.json);
  const Decoded d = decode_file(c.pcap, c.json);
  ASSERT_FALSE(d.frames.empty());
  const RangeImage& f = d.frames[0];
  const auto rows = os::beam_rows(meta);
  const auto packets = read_pcap(pcap_dir() / c.pcap);
  std::size_t checked = 0;
  for (const auto& g : packets) {
    if (g.payload.size() != os::lidar_packet_size(meta)) continue;
    for (const auto& px : raw_pixels(g.payload, meta)) {
      const int w = static_cast<int>(meta.columns_per_frame);
      const auto dst = static_cast<std::uint32_t>(
          ((int(px.mid) + meta.pixel_shift_by_row[px.beam]) % w + w) % w);
      const std::size_t i = f.index(0, rows[px.beam], dst);
      if (px.range_mm == 0) {
        ASSERT_FALSE(f.valid(i));
        continue;
      }
      const auto ref = vendor_xyz(meta, px.beam, px.mid, px.range_mm);
      ASSERT_FLOAT_EQ(f.range_m[i], float(px.range_mm * 1e-3));
      ASSERT_EQ(f.intensity[i], float(px.refl));
      ASSERT_NEAR(f.x_m[i], ref[0], 2e-4);
      ASSERT_NEAR(f.y_m[i], ref[1], 2e-4);
      ASSERT_NEAR(f.z_m[i], ref[2], 2e-4);
      ++checked;
    }
  }
  EXPECT_GT(checked, f.count_valid(0) * 9 / 10);
}

INSTANTIATE_TEST_SUITE_P(Captures, OusterXyz, ::testing::ValuesIn(kOneFrameCaptures), case_name);

// Mean |range difference| between vertically adjacent pixels (same column, rows r and r + 1)
// with returns. A per-row shift leaves horizontal neighbours unchanged, so the staggering shows
// up between rows: a staggered image is torn between rows of different shift.
double mean_adjacent_delta(const std::vector<float>& range, std::uint32_t rows,
                           std::uint32_t cols) {
  double sum = 0;
  std::size_t n = 0;
  for (std::uint32_t r = 0; r + 1 < rows; ++r) {
    for (std::uint32_t c = 0; c < cols; ++c) {
      const float a = range[r * cols + c];
      const float b = range[(r + 1) * cols + c];
      if (a > 0 && b > 0) {
        sum += std::abs(a - b);
        ++n;
      }
    }
  }
  return n ? sum / n : 0.0;
}

TEST_P(OusterDestagger, DestaggeredColumnsAreGeometricallyContinuous) {
  const auto c = GetParam();
  LDN_REQUIRE_SHARED_DATA(pcap_dir() / c.pcap);
  const auto meta = os::load_metadata(pcap_dir() / c.json);
  const Decoded d = decode_file(c.pcap, c.json);
  ASSERT_EQ(d.frames.size(), 1u);
  const RangeImage& f = d.frames[0];
  const auto rows = os::beam_rows(meta);
  // Undo the destaggering to get the image as the packets hold it (column = measurement_id).
  std::vector<float> staggered(f.rows() * f.cols(), 0.0f);
  for (std::uint32_t b = 0; b < f.rows(); ++b) {
    for (std::uint32_t mid = 0; mid < f.cols(); ++mid) {
      const std::uint32_t dst = (mid + meta.pixel_shift_by_row[b]) % f.cols();
      staggered[rows[b] * f.cols() + mid] = f.range_m[f.index(0, rows[b], dst)];
    }
  }
  const std::vector<float> destaggered(f.range_m.begin(), f.range_m.begin() + f.rows() * f.cols());
  const double d_de = mean_adjacent_delta(destaggered, f.rows(), f.cols());
  const double d_st = mean_adjacent_delta(staggered, f.rows(), f.cols());
  EXPECT_GT(d_de, 0.0);
  EXPECT_LT(d_de * 2.0, d_st) << "destaggered " << d_de << " m, staggered " << d_st << " m";
}

INSTANTIATE_TEST_SUITE_P(Captures, OusterDestagger, ::testing::ValuesIn(kOneFrameCaptures),
                         case_name);

TEST(OusterPcapFacts, Os232PacketsSayTwentyHertz) {
  const std::string pcap = "OS-2-32-U0_v2.0.0_1024x10.pcap";
  LDN_REQUIRE_SHARED_DATA(pcap_dir() / pcap);
  const Decoded d = decode_file(pcap, "OS-2-32-U0_v2.0.0_1024x10.json");
  ASSERT_EQ(d.frames.size(), 1u);
  const auto& f = d.frames[0];
  // 1024 columns in about 50 ms: the file name's "1024x10" is wrong, the metadata's 1024x20 right.
  const double column_us = double(f.info.end_time_ns - f.info.start_time_ns) / 1023.0 / 1000.0;
  EXPECT_NEAR(column_us, 1e6 / (20.0 * 1024.0), 2.0);
}

TEST(OusterPcapFacts, ThreeConsecutiveLowBandwidthFrames) {
  const std::string pcap = "OS-1-128_v2.3.0_1024x10_lb_n3.pcap";
  LDN_REQUIRE_SHARED_DATA(pcap_dir() / pcap);
  const Decoded d = decode_file(pcap, "OS-1-128_v2.3.0_1024x10.json");
  ASSERT_EQ(d.frames.size(), 3u);
  for (std::size_t i = 1; i < 3; ++i) {
    EXPECT_EQ(d.frames[i].info.frame_id, d.frames[i - 1].info.frame_id + 1);
    EXPECT_GT(d.frames[i].info.start_time_ns, d.frames[i - 1].info.end_time_ns);
  }
  EXPECT_EQ(d.stats.packets_auxiliary, 30u);  // IMU
}

TEST(OusterPcapFacts, WindowedFramesCoverExactlyTheWindow) {
  for (const auto& [pcap, json] : {std::pair{"windowed_frame1.pcap", "windowed_frame1_0.json"},
                                   std::pair{"windowed_frame2.pcap", "windowed_frame2_0.json"}}) {
    SCOPED_TRACE(pcap);
    LDN_REQUIRE_SHARED_DATA(pcap_dir() / pcap);
    const auto meta = os::load_metadata(pcap_dir() / json);
    const Decoded d = decode_file(pcap, json);
    ASSERT_EQ(d.frames.size(), 1u);
    const auto& f = d.frames[0];
    EXPECT_TRUE(f.info.complete);
    EXPECT_EQ(f.info.packets_expected, meta.packets_per_frame());
    EXPECT_EQ(f.info.columns_missing, 0u);
    std::uint32_t valid_columns = 0;
    for (std::uint32_t mid = 0; mid < f.cols(); ++mid) {
      valid_columns += f.column_valid[mid];
      EXPECT_EQ(f.column_valid[mid] != 0, meta.in_window(mid)) << "mid " << mid;
    }
    EXPECT_EQ(valid_columns, meta.valid_columns_per_frame());
  }
}

TEST(OusterPcapEdge, SinglePacketCapturesGivePartialFrames) {
  for (const auto& [pcap, json] :
       {std::pair{"OS-0-32-U1_v2.2.0_1024x10-single-packet.pcap", "OS-0-32-U1_v2.2.0_1024x10.json"},
        std::pair{"duplicate_id.pcap", "duplicate_id.json"},
        std::pair{"shot_limiting_test.pcap", "shot_limiting_test.json"},
        std::pair{"OS-1-128_767798045_1024x10_20230712_120049.pcap",
                  "OS-1-128_767798045_1024x10_20230712_120049.json"}}) {
    SCOPED_TRACE(pcap);
    LDN_REQUIRE_SHARED_DATA(pcap_dir() / pcap);
    const auto meta = os::load_metadata(pcap_dir() / json);
    const Decoded d = decode_file(pcap, json);
    ASSERT_EQ(d.frames.size(), 1u);
    const auto& f = d.frames[0];
    EXPECT_FALSE(f.info.complete);
    EXPECT_EQ(f.info.packets_received, d.stats.packets_decoded);
    EXPECT_EQ(d.stats.frames_partial, 1u);
    EXPECT_EQ(d.stats.packets_lost, meta.packets_per_frame() - d.stats.packets_decoded);
    EXPECT_GT(f.count_valid(), 0u);
    EXPECT_EQ(f.info.columns_missing,
              meta.valid_columns_per_frame() - d.stats.packets_decoded * 16);
  }
}

TEST(OusterPcapEdge, FusaDualReturnHasSecondReturns) {
  const std::string pcap = "OS-1-128_767798045_1024x10_20230712_120049.pcap";
  LDN_REQUIRE_SHARED_DATA(pcap_dir() / pcap);
  const Decoded d = decode_file(pcap, "OS-1-128_767798045_1024x10_20230712_120049.json");
  ASSERT_EQ(d.frames.size(), 1u);
  EXPECT_EQ(d.frames[0].layers(), 2u);
  EXPECT_GT(d.frames[0].count_valid(0), 0u);
  EXPECT_GT(d.frames[0].count_valid(1), 0u);
  EXPECT_EQ(d.stats.packets_decoded, 8u);
}

TEST(OusterPcapEdge, EmptyCaptureGivesNothing) {
  LDN_REQUIRE_SHARED_DATA(pcap_dir() / "empty_pcap.pcap");
  const Decoded d = decode_file("empty_pcap.pcap", "empty_pcap.json");
  EXPECT_TRUE(d.frames.empty());
  EXPECT_EQ(d.stats.packets, 0u);
}

TEST(OusterPcapEdge, ImuOnlyCaptureCountsAuxiliaryPackets) {
  LDN_REQUIRE_SHARED_DATA(pcap_dir() / "imu_zm_no_lidar.pcap");
  const Decoded d = decode_file("imu_zm_no_lidar.pcap", "imu_zm_no_lidar_0.json");
  EXPECT_TRUE(d.frames.empty());
  EXPECT_EQ(d.stats.packets, 9u);
  EXPECT_EQ(d.stats.packets_auxiliary, 9u);  // 8 IMU (452 B) + 1 zone monitor (680 B)
  EXPECT_EQ(d.stats.packets_decoded, 0u);
}

TEST(OusterPcapEdge, VelodynePacketIsRejectedAsWrongSize) {
  LDN_REQUIRE_SHARED_DATA(pcap_dir() / "VLI-16-one-packet.pcap");
  const Decoded d = decode_file("VLI-16-one-packet.pcap", "OS-0-128-U1_v2.3.0_1024x10.json");
  ASSERT_EQ(d.status.size(), 1u);
  EXPECT_EQ(d.status[0], PacketStatus::kWrongSize);
  EXPECT_EQ(d.stats.packets_rejected, 1u);
  EXPECT_TRUE(d.frames.empty());
}

TEST(OusterPcapEdge, TwoSensorsOnOnePortAreSeparated) {
  struct Pair {
    const char* pcap;
    const char* json_1;  // 169.254.92.158
    const char* json_2;  // 169.254.238.111
  };
  for (const auto& c :
       {Pair{"same_ports.pcap", "same_ports.1.json", "same_ports.2.json"},
        Pair{"same_ports_legacy.pcap", "same_ports_legacy.1.json", "same_ports_legacy.2.json"},
        Pair{"same_ports_nonlegacy.pcap", "same_ports_nonlegacy.1.json",
             "same_ports_nonlegacy.2.json"}}) {
    SCOPED_TRACE(c.pcap);
    LDN_REQUIRE_SHARED_DATA(pcap_dir() / c.pcap);
    const std::uint32_t ip_1 = io::parse_ipv4("169.254.92.158");
    const std::uint32_t ip_2 = io::parse_ipv4("169.254.238.111");
    const auto packets = read_pcap(pcap_dir() / c.pcap);
    auto d1 = os::make_decoder(os::load_metadata(pcap_dir() / c.json_1));
    auto d2 = os::make_decoder(os::load_metadata(pcap_dir() / c.json_2));
    FrameCollector s1, s2;
    for (const auto& g : packets) {
      EXPECT_EQ(g.dst_port, 7502u);
      const bool lidar = g.payload.size() > 48;
      // Without any address filter, size and serial alone keep the streams apart.
      const PacketStatus a = d1->feed(g.payload, g.time_ns, s1);
      const PacketStatus b = d2->feed(g.payload, g.time_ns, s2);
      if (!lidar) {
        EXPECT_EQ(a, PacketStatus::kAuxiliary);
        EXPECT_EQ(b, PacketStatus::kAuxiliary);
      } else if (g.src_ip == ip_1) {
        EXPECT_EQ(a, PacketStatus::kOk);
        EXPECT_TRUE(b == PacketStatus::kWrongSize || b == PacketStatus::kForeign) << to_string(b);
      } else {
        ASSERT_EQ(g.src_ip, ip_2);
        EXPECT_EQ(b, PacketStatus::kOk);
        EXPECT_TRUE(a == PacketStatus::kWrongSize || a == PacketStatus::kForeign) << to_string(a);
      }
    }
    d1->flush(s1);
    d2->flush(s2);
    ASSERT_EQ(s1.frames.size(), 1u);
    ASSERT_EQ(s2.frames.size(), 1u);
    EXPECT_GT(s1.frames[0].count_valid(), 0u);
    EXPECT_GT(s2.frames[0].count_valid(), 0u);
    EXPECT_EQ(d1->stats().packets_decoded, 1u);
    EXPECT_EQ(d2->stats().packets_decoded, 1u);

    // With a source-address filter each decoder sees only its own sensor (IMU included).
    const auto only_2 =
        read_pcap(pcap_dir() / c.pcap, io::UdpFilter{std::nullopt, ip_2, std::nullopt});
    auto d2b = os::make_decoder(os::load_metadata(pcap_dir() / c.json_2));
    FrameCollector s2b;
    for (const auto& g : only_2)
      EXPECT_NE(d2b->feed(g.payload, g.time_ns, s2b), PacketStatus::kWrongSize);
    d2b->flush(s2b);
    ASSERT_EQ(s2b.frames.size(), 1u);
    EXPECT_EQ(s2b.frames[0].range_m, s2.frames[0].range_m);
  }
}

TEST(OusterPcapEdge, RealFrameSurvivesEncodeDecodeBitExactly) {
  const std::string pcap = "OS-0-32-U1_v2.2.0_1024x10.pcap";
  LDN_REQUIRE_SHARED_DATA(pcap_dir() / pcap);
  const std::string json = "OS-0-32-U1_v2.2.0_1024x10.json";
  const auto meta = os::load_metadata(pcap_dir() / json);
  const Decoded d = decode_file(pcap, json);
  ASSERT_EQ(d.frames.size(), 1u);
  const os::Encoder enc(meta);
  std::vector<std::uint8_t> bytes;
  ASSERT_TRUE(enc.encode(d.frames[0], enc.default_header(), bytes));
  auto dec = os::make_decoder(meta);
  FrameCollector sink;
  for (std::size_t off = 0; off < bytes.size(); off += enc.packet_size()) {
    EXPECT_EQ(dec->feed(std::span<const std::uint8_t>(bytes.data() + off, enc.packet_size()), 0,
                        sink),
              PacketStatus::kOk);
  }
  ASSERT_EQ(sink.frames.size(), 1u);
  const auto& a = d.frames[0];
  const auto& b = sink.frames[0];
  EXPECT_EQ(a.range_m, b.range_m);
  EXPECT_EQ(a.x_m, b.x_m);
  EXPECT_EQ(a.y_m, b.y_m);
  EXPECT_EQ(a.z_m, b.z_m);
  EXPECT_EQ(a.intensity, b.intensity);
  EXPECT_EQ(a.time_offset_ns, b.time_offset_ns);
  EXPECT_EQ(a.column_time_ns, b.column_time_ns);
  EXPECT_GT(a.count_valid(1), 0u) << "dual profile: second returns present";
}

}  // namespace
