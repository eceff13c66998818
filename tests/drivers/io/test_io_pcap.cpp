#include <gtest/gtest.h>

#include <algorithm>
#include <cstdint>
#include <filesystem>
#include <limits>
#include <map>
#include <random>
#include <stdexcept>
#include <string>
#include <vector>

#include "common/alloc_counter.hpp"
#include "common/test_data.hpp"
#include "io_test_util.hpp"
#include "ldn/drivers/io/pcap.hpp"

namespace io = ldn::drivers::io;
using ldn::test::io::ethernet_frame;
using ldn::test::io::ipv4_packet;
using ldn::test::io::Ipv4Spec;
using ldn::test::io::pattern;
using ldn::test::io::TempDir;
using ldn::test::io::udp_datagram;

namespace {

constexpr std::uint32_t kSensorIp = 0xC0A801C9;  // 192.168.1.201
constexpr std::uint32_t kHostIp = 0xC0A80164;    // 192.168.1.100

std::vector<io::UdpPacket> read_all(io::PcapReader& reader,
                                    std::vector<std::vector<std::uint8_t>>* payloads = nullptr) {
  std::vector<io::UdpPacket> packets;
  io::UdpPacket packet;
  while (reader.next(packet)) {
    packets.push_back(packet);
    if (payloads != nullptr) payloads->emplace_back(packet.payload.begin(), packet.payload.end());
  }
  return packets;
}

std::string thrown_message(const std::filesystem::path& path) {
  try {
    io::PcapReader reader(path);
  } catch (const std::runtime_error& e) {
    return e.what();
  }
  return "<no exception>";
}

// ---------------------------------------------------------------------------------------------
// Real captures

struct RealCapture {
  const char* path;
  std::uint64_t udp_packets;
  std::size_t lidar_size;  ///< 0: no lidar packets expected
  std::uint64_t lidar_packets;
  std::uint64_t reassembled;
  std::uint64_t reassembly_failed;
  std::uint64_t length_mismatch = 0;  ///< position packets with a data packet's IP length
};

void PrintTo(const RealCapture& c, std::ostream* os) { *os << c.path; }

class PcapReaderRealData : public ::testing::TestWithParam<RealCapture> {};

TEST_P(PcapReaderRealData, YieldsEveryDatagramWithExactProfileSizes) {
  const RealCapture& c = GetParam();
  const auto path = ldn::test::shared_data(c.path);
  LDN_REQUIRE_SHARED_DATA(path);
  io::PcapReader reader(path);
  std::map<std::size_t, std::uint64_t> sizes;
  io::UdpPacket packet;
  std::int64_t first_ns = 0;
  while (reader.next(packet)) {
    if (first_ns == 0) first_ns = packet.timestamp_ns;
    ++sizes[packet.payload.size()];
  }
  const io::PcapStats& s = reader.stats();
  EXPECT_EQ(s.udp_packets, c.udp_packets);
  if (c.lidar_size != 0) {
    EXPECT_EQ(sizes[c.lidar_size], c.lidar_packets);
  }
  EXPECT_EQ(s.reassembled, c.reassembled);
  EXPECT_EQ(s.reassembly_failed, c.reassembly_failed);
  EXPECT_EQ(s.truncated, 0U);
  EXPECT_EQ(s.malformed, 0U);
  EXPECT_EQ(s.length_mismatch, c.length_mismatch);
  EXPECT_EQ(s.filtered_out, 0U);
  EXPECT_TRUE(reader.error().empty()) << reader.error();
  if (c.udp_packets > 0) {
    EXPECT_GT(first_ns, 1'000'000'000'000'000'000LL);  // after 2001
  }
  // Ending is sticky: no more packets, no crash.
  EXPECT_FALSE(reader.next(packet));
}

// Expected values counted independently from the raw records (see the data README).
INSTANTIATE_TEST_SUITE_P(
    Captures, PcapReaderRealData,
    ::testing::Values(
        RealCapture{"velodyne/mrpt/sample_velodyne_hdl32.pcap", 500, 1206, 500, 0, 0},
        RealCapture{"velodyne/mrpt/sample_velodyne_vlp16_gps.pcap", 350, 1206, 293, 0, 0},
        RealCapture{"velodyne/nebula/vlp16/1673400471837873222.pcap", 603, 1206, 603, 0, 0},
        RealCapture{"velodyne/nebula/vlp32/1713492677464078412.pcap", 379, 1206, 379, 0, 0},
        RealCapture{"velodyne/nebula/vls128/1614315746471294674.pcap", 2193, 1206, 2193, 0, 0},
        RealCapture{"velodyne/rust-lidar-utils/hdl32_example.pcap", 976, 1206, 876, 0, 0},
        RealCapture{"velodyne/rust-lidar-utils/velodyne_example.pcap", 84, 1206, 84, 0, 0},
        RealCapture{"velodyne/rust-lidar-utils/velodyne_vlp16.pcap", 100, 1206, 84, 0, 0, 16},
        RealCapture{"velodyne/rust-lidar-utils/velodyne_vlp32.pcap", 100, 1206, 91, 0, 0},
        RealCapture{"velodyne/veloview/monterey-first-100-packets.pcap", 3001, 1206, 2702, 0, 0},
        RealCapture{"velodyne/veloview/vlp-16-test-90deg-1-50-frames.pcap", 2269, 1206, 1902, 0, 0,
                    367},
        // Ouster: 12608 = OS-1-64 LEGACY, 8448 = 128-beam RNG15_RFL8_NIR8, 6464 = 32-beam
        // LEGACY, 24832 = 128-beam RNG19 single, 24896 = 128-beam LEGACY, 48 = IMU.
        RealCapture{"ouster/pcaps/OS-1-64_1024x10_fw20.pcap", 75, 12608, 64, 0, 0},
        RealCapture{"ouster/pcaps/OS-1-32-G_v2.1.1_1024x10.pcap", 64, 6464, 64, 0, 0},
        RealCapture{"ouster/pcaps/OS-2-32-U0_v2.0.0_1024x10.pcap", 64, 6464, 64, 0, 0},
        RealCapture{"ouster/pcaps/OS-2-128-U1_v2.3.0_1024x10.pcap", 74, 24832, 64, 0, 0},
        RealCapture{"ouster/pcaps/OS-0-32-U1_v2.2.0_1024x10.pcap", 74, 8448, 64, 0, 0},
        RealCapture{"ouster/pcaps/OS-0-32-U1_v2.2.0_1024x10-single-packet.pcap", 1, 8448, 1, 0, 0},
        RealCapture{"ouster/pcaps/OS-0-128-U1_v2.3.0_1024x10.pcap", 74, 8448, 64, 0, 0},
        RealCapture{"ouster/pcaps/OS-1-128_v2.3.0_1024x10_lb_n3.pcap", 222, 8448, 192, 0, 0},
        RealCapture{"ouster/pcaps/OS-1-128_767798045_1024x10_20230712_120049.pcap", 10, 16640, 8, 0,
                    0},
        RealCapture{"ouster/pcaps/crc_test.pcap", 44, 8448, 34, 0, 0},
        RealCapture{"ouster/pcaps/windowed_frame1.pcap", 27, 8448, 17, 0, 0},
        RealCapture{"ouster/pcaps/windowed_frame2.pcap", 25, 8448, 15, 0, 0},
        RealCapture{"ouster/pcaps/shot_limiting_test.pcap", 1, 24832, 1, 0, 0},
        RealCapture{"ouster/pcaps/imu_zm_no_lidar.pcap", 9, 0, 0, 0, 0},
        RealCapture{"ouster/pcaps/VLI-16-one-packet.pcap", 1, 1212, 1, 0, 0},
        // IP-fragmented captures (1500-byte MTU).
        RealCapture{"ouster/pcaps/same_ports_legacy.pcap", 2, 24896, 1, 2, 0},
        RealCapture{"ouster/pcaps/same_ports.pcap", 4, 16640, 1, 2, 0},
        RealCapture{"ouster/pcaps/same_ports_nonlegacy.pcap", 4, 16640, 2, 2, 0},
        // A lone first fragment, then 88 s later the same IP id again in full: the stale
        // fragment times out instead of being merged into the later datagram.
        RealCapture{"ouster/pcaps/duplicate_id.pcap", 1, 8448, 1, 1, 1},
        RealCapture{"ouster/pcaps/empty_pcap.pcap", 0, 0, 0, 0, 0}));

TEST(PcapReaderRealDataAll, EveryCaptureOpensAndYieldsUdp) {
  std::uint64_t files = 0;
  for (const char* dir : {"velodyne", "ouster/pcaps"}) {
    const auto root = ldn::test::shared_data(dir);
    LDN_REQUIRE_SHARED_DATA(root);
    for (const auto& entry : std::filesystem::recursive_directory_iterator(root)) {
      if (entry.path().extension() != ".pcap") continue;
      SCOPED_TRACE(entry.path().string());
      io::PcapReader reader(entry.path());
      const auto packets = read_all(reader);
      if (entry.path().filename() == "empty_pcap.pcap") {
        EXPECT_TRUE(packets.empty());
      } else {
        EXPECT_FALSE(packets.empty());
      }
      EXPECT_EQ(reader.stats().truncated + reader.stats().malformed, 0U);
      ++files;
    }
  }
  EXPECT_GE(files, 30U);
}

TEST(PcapReaderRealDataAll, OusterFragmentPayloadsMatchTheSensorHeader) {
  // The reassembled OS-1-128 LEGACY packet must be byte-identical in layout: its first column
  // header sits at offset 0, so the frame id read from it must be plausible in both packets.
  const auto path = ldn::test::shared_data("ouster/pcaps/same_ports_legacy.pcap");
  LDN_REQUIRE_SHARED_DATA(path);
  io::PcapReader reader(path);
  std::vector<std::vector<std::uint8_t>> payloads;
  const auto packets = read_all(reader, &payloads);
  ASSERT_EQ(packets.size(), 2U);
  for (std::size_t i = 0; i < packets.size(); ++i) {
    EXPECT_EQ(packets[i].dst_port, 7502);
    EXPECT_EQ(io::format_ipv4(packets[i].dst_ip), "169.254.100.204");
    // LEGACY packets end with the last column's 0xFFFFFFFF "valid" status word.
    const auto& p = payloads[i];
    ASSERT_GE(p.size(), 4U);
    EXPECT_EQ(p[p.size() - 1], 0xFF);
    EXPECT_EQ(p[p.size() - 4], 0xFF);
  }
}

TEST(PcapReaderFilter, DestinationPortAndAddressFilters) {
  const auto path = ldn::test::shared_data("velodyne/mrpt/sample_velodyne_vlp16_gps.pcap");
  LDN_REQUIRE_SHARED_DATA(path);
  {
    io::UdpFilter filter;
    filter.dst_port = 8308;
    io::PcapReader reader(path, filter);
    const auto packets = read_all(reader);
    EXPECT_EQ(packets.size(), 57U);
    for (const auto& p : packets) EXPECT_EQ(p.payload.size(), 512U);
    EXPECT_EQ(reader.stats().filtered_out, 293U);
  }
  {
    io::UdpFilter filter;
    filter.src_ip = io::parse_ipv4("10.255.255.254");
    io::PcapReader reader(path, filter);
    EXPECT_TRUE(read_all(reader).empty());
    EXPECT_EQ(reader.stats().filtered_out, 350U);
  }
}

// ---------------------------------------------------------------------------------------------
// Errors at open

TEST(PcapReaderErrors, MissingFileThrowsWithPath) {
  TempDir dir;
  const auto path = dir.file("does_not_exist.pcap");
  const std::string message = thrown_message(path);
  EXPECT_NE(message.find(path.string()), std::string::npos) << message;
  EXPECT_NE(message.find("no such file"), std::string::npos) << message;
}

TEST(PcapReaderErrors, NonPcapFileThrowsWithPath) {
  TempDir dir;
  const auto path = dir.file("notes.pcap");
  ldn::test::io::write_bytes(path, std::vector<std::uint8_t>(100, 'x'));
  const std::string message = thrown_message(path);
  EXPECT_EQ(message.rfind(path.string() + ":", 0), 0U) << message;
  EXPECT_NE(message.find("pcap"), std::string::npos) << message;
}

TEST(PcapReaderErrors, ZeroByteFileAndDirectoryThrow) {
  TempDir dir;
  const auto empty = dir.file("zero.pcap");
  ldn::test::io::write_bytes(empty, {});
  EXPECT_NE(thrown_message(empty).find(empty.string()), std::string::npos);
  const auto sub = dir.file("subdir.pcap");
  std::filesystem::create_directories(sub);
  EXPECT_NE(thrown_message(sub).find("directory"), std::string::npos);
}

TEST(PcapReaderErrors, UnsupportedLinkTypeThrows) {
  TempDir dir;
  const auto path = dir.file("wifi.pcap");
  std::vector<std::uint8_t> header;
  ldn::test::io::put_le32(header, 0xA1B2C3D4);
  ldn::test::io::put_le16(header, 2);
  ldn::test::io::put_le16(header, 4);
  ldn::test::io::put_le32(header, 0);
  ldn::test::io::put_le32(header, 0);
  ldn::test::io::put_le32(header, 65535);
  ldn::test::io::put_le32(header, 105);  // LINKTYPE_IEEE802_11
  ldn::test::io::write_bytes(path, header);
  const std::string message = thrown_message(path);
  EXPECT_NE(message.find(path.string()), std::string::npos) << message;
  EXPECT_NE(message.find("unsupported link type"), std::string::npos) << message;
}

TEST(PcapReaderErrors, HeaderOnlyFileYieldsNothing) {
  TempDir dir;
  const auto path = dir.file("empty.pcap");
  { io::PcapWriter writer(path); }
  io::PcapReader reader(path);
  io::UdpPacket packet;
  EXPECT_FALSE(reader.next(packet));
  EXPECT_EQ(reader.stats().frames, 0U);
}

// ---------------------------------------------------------------------------------------------
// Writer -> reader round trips

TEST(PcapWriterRoundTrip, SmallDatagramsKeepAddressesPortsAndNanoseconds) {
  TempDir dir;
  const auto path = dir.file("small.pcap");
  const std::int64_t t0 = 1'700'000'000'123'456'789LL;
  {
    io::PcapWriter writer(path);
    for (std::uint32_t i = 0; i < 10; ++i) {
      writer.write(pattern(1206, i), t0 + i * 1'000'001LL, kSensorIp, 2368 + (i % 2), kHostIp,
                   2368);
    }
    EXPECT_EQ(writer.records(), 10U);
  }
  io::PcapReader reader(path);
  std::vector<std::vector<std::uint8_t>> payloads;
  const auto packets = read_all(reader, &payloads);
  ASSERT_EQ(packets.size(), 10U);
  for (std::uint32_t i = 0; i < 10; ++i) {
    EXPECT_EQ(payloads[i], pattern(1206, i));
    EXPECT_EQ(packets[i].timestamp_ns, t0 + i * 1'000'001LL);
    EXPECT_EQ(packets[i].src_ip, kSensorIp);
    EXPECT_EQ(packets[i].dst_ip, kHostIp);
    EXPECT_EQ(packets[i].src_port, 2368 + (i % 2));
    EXPECT_EQ(packets[i].dst_port, 2368);
  }
  EXPECT_EQ(reader.stats().fragments, 0U);
}

TEST(PcapWriterRoundTrip, MicrosecondPrecisionTruncatesTimestamps) {
  TempDir dir;
  const auto path = dir.file("micro.pcap");
  {
    io::PcapWriter writer(path, io::kLinkTypeEthernet, io::TimestampPrecision::kMicrosecond);
    writer.write(pattern(10), 5'000'000'123'456'789LL, kSensorIp, 1, kHostIp, 2);
  }
  io::PcapReader reader(path);
  const auto packets = read_all(reader);
  ASSERT_EQ(packets.size(), 1U);
  EXPECT_EQ(packets[0].timestamp_ns, 5'000'000'123'456'000LL);
}

TEST(PcapWriterRoundTrip, LargeDatagramIsFragmentedAndReassembled) {
  TempDir dir;
  const auto path = dir.file("dual.pcap");
  const auto payload = pattern(33024, 9);  // OS-x-128 RNG19_RFL8_SIG16_NIR16_DUAL
  {
    io::PcapWriter writer(path);
    writer.write(payload, 1'000'000'000, kSensorIp, 7502, kHostIp, 7502);
    writer.write(pattern(48, 2), 1'000'500'000, kSensorIp, 7503, kHostIp, 7503);
    // UDP header + payload = 33032 bytes, 1480 per fragment: 22 full + 1 partial.
    EXPECT_EQ(writer.records(), 23U + 1U);
  }
  io::PcapReader reader(path);
  std::vector<std::vector<std::uint8_t>> payloads;
  const auto packets = read_all(reader, &payloads);
  ASSERT_EQ(packets.size(), 2U);
  EXPECT_EQ(payloads[0], payload);
  EXPECT_EQ(packets[0].dst_port, 7502);
  EXPECT_EQ(payloads[1], pattern(48, 2));
  EXPECT_EQ(reader.stats().frames, 24U);
  EXPECT_EQ(reader.stats().fragments, 23U);
  EXPECT_EQ(reader.stats().reassembled, 1U);
  EXPECT_EQ(reader.stats().reassembly_failed, 0U);
}

TEST(PcapWriterRoundTrip, SmallMtuAndMaximumDatagram) {
  TempDir dir;
  const auto path = dir.file("max.pcap");
  const auto payload = pattern(65507, 4);
  {
    io::PcapWriter writer(path);
    writer.write(payload, 1, kSensorIp, 1, kHostIp, 2, 576);
    EXPECT_THROW(writer.write(pattern(65508), 1, kSensorIp, 1, kHostIp, 2), std::invalid_argument);
    EXPECT_THROW(writer.write(pattern(10), 1, kSensorIp, 1, kHostIp, 2, 40), std::invalid_argument);
    EXPECT_THROW(writer.write(pattern(10), -1, kSensorIp, 1, kHostIp, 2), std::invalid_argument);
  }
  io::PcapReader reader(path);
  std::vector<std::vector<std::uint8_t>> payloads;
  ASSERT_EQ(read_all(reader, &payloads).size(), 1U);
  EXPECT_EQ(payloads[0], payload);
  EXPECT_EQ(reader.stats().fragments, (65515U + 551U) / 552U);
}

TEST(PcapWriterRoundTrip, EveryLinkTypeRoundTrips) {
  TempDir dir;
  for (std::uint32_t link :
       {io::kLinkTypeEthernet, io::kLinkTypeRaw, io::kLinkTypeIpv4, io::kLinkTypeLinuxSll,
        io::kLinkTypeLinuxSll2, io::kLinkTypeNull, io::kLinkTypeLoop}) {
    SCOPED_TRACE("link type " + std::to_string(link));
    const auto path = dir.file("link" + std::to_string(link) + ".pcap");
    {
      io::PcapWriter writer(path, link);
      writer.write(pattern(1206, link), 42, kSensorIp, 2368, kHostIp, 2368);
      writer.write(pattern(12608, link), 43, kSensorIp, 7502, kHostIp, 7502);
    }
    io::PcapReader reader(path);
    EXPECT_EQ(reader.link_type(), link);
    std::vector<std::vector<std::uint8_t>> payloads;
    const auto packets = read_all(reader, &payloads);
    ASSERT_EQ(packets.size(), 2U);
    EXPECT_EQ(payloads[0], pattern(1206, link));
    EXPECT_EQ(payloads[1], pattern(12608, link));
    EXPECT_EQ(packets[1].src_ip, kSensorIp);
    EXPECT_EQ(reader.stats().reassembled, 1U);
  }
  EXPECT_THROW(io::PcapWriter(dir.file("bad.pcap"), 105), std::invalid_argument);
}

TEST(PcapWriterErrors, UncreatableFileThrowsWithPath) {
  TempDir dir;
  const auto path = dir.file("no_such_dir") / "out.pcap";
  try {
    io::PcapWriter writer(path);
    FAIL() << "no exception";
  } catch (const std::runtime_error& e) {
    EXPECT_NE(std::string(e.what()).find(path.string()), std::string::npos) << e.what();
  }
}

TEST(PcapReaderRewind, RewindReplaysTheSameDatagrams) {
  TempDir dir;
  const auto path = dir.file("loop.pcap");
  {
    io::PcapWriter writer(path);
    for (std::uint32_t i = 0; i < 5; ++i) {
      writer.write(pattern(8448, i), 100 + i, kSensorIp, 7502, kHostIp, 7502);
    }
  }
  io::PcapReader reader(path);
  std::vector<std::vector<std::uint8_t>> first;
  std::vector<std::vector<std::uint8_t>> second;
  EXPECT_EQ(read_all(reader, &first).size(), 5U);
  reader.rewind();
  EXPECT_EQ(read_all(reader, &second).size(), 5U);
  EXPECT_EQ(first, second);
  EXPECT_EQ(reader.stats().udp_packets, 10U);  // counters accumulate over loops
  EXPECT_EQ(reader.stats().reassembly_failed, 0U);

  // Rewinding in the middle of a fragmented datagram must not merge old and new fragments.
  reader.rewind();
  io::UdpPacket packet;
  ASSERT_TRUE(reader.next(packet));
  reader.rewind();
  EXPECT_EQ(read_all(reader).size(), 5U);
}

TEST(PcapReaderMove, MovedReaderKeepsReading) {
  TempDir dir;
  const auto path = dir.file("move.pcap");
  {
    io::PcapWriter writer(path);
    writer.write(pattern(100, 1), 1, kSensorIp, 1, kHostIp, 2);
    writer.write(pattern(100, 2), 2, kSensorIp, 1, kHostIp, 2);
  }
  io::PcapReader a(path);
  io::UdpPacket packet;
  ASSERT_TRUE(a.next(packet));
  io::PcapReader b(std::move(a));
  ASSERT_TRUE(b.next(packet));
  EXPECT_EQ(std::vector<std::uint8_t>(packet.payload.begin(), packet.payload.end()),
            pattern(100, 2));
  EXPECT_EQ(b.stats().udp_packets, 2U);
}

// ---------------------------------------------------------------------------------------------
// Damaged files and crafted frames

TEST(PcapReaderTruncated, TruncatedLastRecordEndsCleanly) {
  TempDir dir;
  const auto path = dir.file("cut.pcap");
  {
    io::PcapWriter writer(path);
    for (std::uint32_t i = 0; i < 3; ++i)
      writer.write(pattern(1206, i), i, kSensorIp, 1, kHostIp, 2);
  }
  auto bytes = ldn::test::io::read_bytes(path);
  bytes.resize(bytes.size() - 500);  // the last record's data is cut
  ldn::test::io::write_bytes(path, bytes);
  io::PcapReader reader(path);
  std::vector<std::vector<std::uint8_t>> payloads;
  EXPECT_EQ(read_all(reader, &payloads).size(), 2U);
  EXPECT_EQ(payloads[1], pattern(1206, 1));
  EXPECT_EQ(reader.stats().truncated, 1U);
  EXPECT_NE(reader.error().find("truncated"), std::string_view::npos) << reader.error();
  reader.rewind();
  EXPECT_TRUE(reader.error().empty());

  // Cut inside the record header too.
  bytes.resize(24 + 16 + 1248 + 7);
  ldn::test::io::write_bytes(path, bytes);
  io::PcapReader reader2(path);
  EXPECT_EQ(read_all(reader2).size(), 1U);
}

TEST(PcapReaderTruncated, TruncatedFragmentedDatagramIsCountedAsFailed) {
  TempDir dir;
  const auto path = dir.file("cutfrag.pcap");
  {
    io::PcapWriter writer(path);
    writer.write(pattern(12608), 1, kSensorIp, 7502, kHostIp, 7502);
  }
  auto bytes = ldn::test::io::read_bytes(path);
  bytes.resize(bytes.size() - 700);  // most of the last fragment is gone
  ldn::test::io::write_bytes(path, bytes);
  io::PcapReader reader(path);
  EXPECT_TRUE(read_all(reader).empty());
  EXPECT_EQ(reader.stats().truncated, 1U);
  EXPECT_EQ(reader.stats().fragments, 8U);
  EXPECT_EQ(reader.stats().reassembly_failed, 1U);  // incomplete at end of file
}

TEST(PcapReaderTruncated, SnaplenShortRecordIsCountedNotRead) {
  TempDir dir;
  const auto path = dir.file("snap.pcap");
  const auto frame = ethernet_frame(ipv4_packet(udp_datagram(pattern(1206), 2368, 2368)));
  {
    io::PcapWriter writer(path);
    // Captured 100 bytes of a 1248-byte frame (tcpdump -s 100).
    writer.write_raw(std::span(frame).first(100), 1, static_cast<std::uint32_t>(frame.size()));
    writer.write_raw(std::span(frame).first(10), 2, static_cast<std::uint32_t>(frame.size()));
    writer.write_raw(std::span(frame).first(30), 3, static_cast<std::uint32_t>(frame.size()));
    writer.write_raw(frame, 4);
  }
  io::PcapReader reader(path);
  EXPECT_EQ(read_all(reader).size(), 1U);
  EXPECT_EQ(reader.stats().truncated, 3U);
  EXPECT_EQ(reader.stats().frames, 4U);
}

TEST(PcapReaderMalformed, BogusHeadersAreCountedAndSkipped) {
  TempDir dir;
  const auto path = dir.file("bogus.pcap");
  const auto udp = udp_datagram(pattern(64), 10, 20);
  std::uint64_t written = 0;
  {
    io::PcapWriter writer(path);
    auto raw = [&](const std::vector<std::uint8_t>& f) {
      writer.write_raw(f, static_cast<std::int64_t>(++written));
    };
    Ipv4Spec spec;
    spec.version_ihl = 0x43;  // IHL 12 bytes
    raw(ethernet_frame(ipv4_packet(udp, spec)));
    spec.version_ihl = 0x4F;  // IHL 60 bytes, longer than the packet
    raw(ethernet_frame(ipv4_packet(std::vector<std::uint8_t>(10), spec)));
    spec = {};
    spec.total_length = 19;  // shorter than the header
    raw(ethernet_frame(ipv4_packet(udp, spec)));
    spec.total_length = 5000;  // longer than the frame, but the UDP length fits: accepted
    raw(ethernet_frame(ipv4_packet(udp, spec)));
    raw(ethernet_frame(ipv4_packet(udp_datagram(pattern(64), 10, 20, 5000), spec)));  // not
    spec.flags_offset = 0x2000;  // ... and never for a fragment
    raw(ethernet_frame(ipv4_packet(udp, spec)));
    spec = {};
    spec.version_ihl = 0x55;  // version 5 behind ethertype IPv4
    raw(ethernet_frame(ipv4_packet(udp, spec)));
    raw(ethernet_frame(ipv4_packet(udp_datagram(pattern(64), 10, 20, 5000))));  // UDP len > IP
    raw(ethernet_frame(ipv4_packet(udp_datagram(pattern(64), 10, 20, 4))));     // UDP len < 8
    raw(ethernet_frame(ipv4_packet(std::vector<std::uint8_t>(5))));             // no UDP header
    raw(ethernet_frame(std::vector<std::uint8_t>(10)));                         // IPv4 < 20 B
    raw(std::vector<std::uint8_t>(5));                                          // no Ethernet
    // Valid ones interleaved must still come through, with Ethernet padding ignored.
    auto padded = ethernet_frame(ipv4_packet(udp_datagram(pattern(4, 3), 10, 20)));
    padded.resize(60, 0xEE);
    raw(padded);
    raw(ethernet_frame(ipv4_packet(udp)));
  }
  io::PcapReader reader(path);
  std::vector<std::vector<std::uint8_t>> payloads;
  ASSERT_EQ(read_all(reader, &payloads).size(), 3U);
  EXPECT_EQ(payloads[0], pattern(64));
  EXPECT_EQ(payloads[1], pattern(4, 3));
  EXPECT_EQ(payloads[2], pattern(64));
  const io::PcapStats& s = reader.stats();
  EXPECT_EQ(s.frames, written);
  EXPECT_EQ(s.length_mismatch, 2U);
  EXPECT_EQ(s.malformed, 9U);
  EXPECT_EQ(s.truncated, 2U);
  EXPECT_EQ(s.udp_packets + s.malformed + s.truncated + s.non_udp, s.frames);
}

TEST(PcapReaderMalformed, Ipv4OptionsAreSkipped) {
  TempDir dir;
  const auto path = dir.file("options.pcap");
  const auto udp = udp_datagram(pattern(300, 6), 2368, 2368);
  std::vector<std::uint8_t> options_and_udp = {0x94, 0x04, 0x00, 0x00};  // Router Alert
  options_and_udp.insert(options_and_udp.end(), udp.begin(), udp.end());
  Ipv4Spec spec;
  spec.version_ihl = 0x46;
  {
    io::PcapWriter writer(path);
    writer.write_raw(ethernet_frame(ipv4_packet(options_and_udp, spec)), 1);
  }
  io::PcapReader reader(path);
  std::vector<std::vector<std::uint8_t>> payloads;
  ASSERT_EQ(read_all(reader, &payloads).size(), 1U);
  EXPECT_EQ(payloads[0], pattern(300, 6));
}

TEST(PcapReaderMalformed, OtherProtocolsAreNonUdp) {
  TempDir dir;
  const auto path = dir.file("other.pcap");
  {
    io::PcapWriter writer(path);
    writer.write_raw(ethernet_frame(std::vector<std::uint8_t>(28), 0x0806), 1);  // ARP
    writer.write_raw(ethernet_frame(std::vector<std::uint8_t>(40), 0x86DD), 2);  // IPv6
    Ipv4Spec tcp;
    tcp.protocol = 6;
    writer.write_raw(ethernet_frame(ipv4_packet(std::vector<std::uint8_t>(20), tcp)), 3);
    Ipv4Spec tcp_fragment = tcp;
    tcp_fragment.flags_offset = 0x2000;
    writer.write_raw(ethernet_frame(ipv4_packet(std::vector<std::uint8_t>(16), tcp_fragment)), 4);
  }
  io::PcapReader reader(path);
  EXPECT_TRUE(read_all(reader).empty());
  EXPECT_EQ(reader.stats().non_udp, 4U);
  EXPECT_EQ(reader.stats().fragments, 0U);
}

TEST(PcapReaderLinkLayers, VlanTaggedFramesAreUnwrapped) {
  TempDir dir;
  const auto path = dir.file("vlan.pcap");
  const auto ip = ipv4_packet(udp_datagram(pattern(100), 2368, 2368));
  {
    io::PcapWriter writer(path);
    writer.write_raw(ethernet_frame(ip, 0x0800, {0x8100}), 1);
    writer.write_raw(ethernet_frame(ip, 0x0800, {0x88A8, 0x8100}), 2);
    // Five stacked tags: beyond any real network, rejected without looping.
    writer.write_raw(ethernet_frame(ip, 0x0800, {0x8100, 0x8100, 0x8100, 0x8100, 0x8100}), 3);
    // A tag header cut off by the end of the frame.
    auto cut = ethernet_frame({}, 0x0800, {0x8100});
    cut.resize(16);
    writer.write_raw(cut, 4);
  }
  io::PcapReader reader(path);
  EXPECT_EQ(read_all(reader).size(), 2U);
  EXPECT_EQ(reader.stats().malformed, 1U);
  EXPECT_EQ(reader.stats().truncated, 1U);
}

TEST(PcapReaderLinkLayers, RawLinkCarryingIpv6IsNonUdp) {
  TempDir dir;
  const auto path = dir.file("raw6.pcap");
  {
    io::PcapWriter writer(path, io::kLinkTypeRaw);
    std::vector<std::uint8_t> ipv6(48, 0);
    ipv6[0] = 0x60;
    writer.write_raw(ipv6, 1);
    writer.write_raw(ipv4_packet(udp_datagram(pattern(10), 1, 2)), 2);
    writer.write_raw({}, 3);
  }
  io::PcapReader reader(path);
  EXPECT_EQ(read_all(reader).size(), 1U);
  EXPECT_EQ(reader.stats().non_udp, 1U);
  EXPECT_EQ(reader.stats().truncated, 1U);
}

TEST(PcapReaderLinkLayers, NullLinkAcceptsBothByteOrders) {
  TempDir dir;
  const auto path = dir.file("null.pcap");
  const auto ip = ipv4_packet(udp_datagram(pattern(10), 1, 2));
  {
    io::PcapWriter writer(path, io::kLinkTypeNull);
    std::vector<std::uint8_t> big = {0, 0, 0, 2};  // written by a big-endian host
    big.insert(big.end(), ip.begin(), ip.end());
    writer.write_raw(big, 1);
    std::vector<std::uint8_t> v6 = {30, 0, 0, 0};  // AF_INET6 (Darwin)
    v6.insert(v6.end(), ip.begin(), ip.end());
    writer.write_raw(v6, 2);
  }
  io::PcapReader reader(path);
  EXPECT_EQ(read_all(reader).size(), 1U);
  EXPECT_EQ(reader.stats().non_udp, 1U);
}

TEST(PcapReaderLinkLayers, SllAndSll2WithOtherProtocols) {
  TempDir dir;
  for (std::uint32_t link : {io::kLinkTypeLinuxSll, io::kLinkTypeLinuxSll2}) {
    const auto path = dir.file("sll" + std::to_string(link) + ".pcap");
    {
      io::PcapWriter writer(path, link);
      writer.write(pattern(30), 1, kSensorIp, 1, kHostIp, 2);
      std::vector<std::uint8_t> arp(link == io::kLinkTypeLinuxSll ? 16 : 20, 0);
      // protocol field: SLL at 14, SLL2 at 0
      arp[link == io::kLinkTypeLinuxSll ? 14 : 0] = 0x08;
      arp[link == io::kLinkTypeLinuxSll ? 15 : 1] = 0x06;
      writer.write_raw(arp, 2);
      writer.write_raw(std::vector<std::uint8_t>(8, 0), 3);  // shorter than the SLL header
    }
    io::PcapReader reader(path);
    EXPECT_EQ(read_all(reader).size(), 1U);
    EXPECT_EQ(reader.stats().non_udp, 1U);
    EXPECT_EQ(reader.stats().truncated, 1U);
  }
}

/// How to_pcapng departs from a plain one-interface file, record by record.
struct PcapngVariant {
  std::vector<std::uint64_t> timestamps_ns;  ///< replaces the first records' timestamps
  std::vector<std::uint32_t> interface_ids;  ///< the first records' interface ids (else 0)
  /// A second interface description of this link type, right after the first one (0: none).
  std::uint16_t second_interface_link_type = 0;
};

// pcapng: section header, one interface (nanosecond resolution), enhanced packet blocks holding
// the records of a classic file written by PcapWriter.
std::vector<std::uint8_t> to_pcapng(const std::vector<std::uint8_t>& classic,
                                    const PcapngVariant& variant = {}) {
  using ldn::test::io::put_le16;
  using ldn::test::io::put_le32;
  std::vector<std::uint8_t> out;
  put_le32(out, 0x0A0D0D0A);  // SHB
  put_le32(out, 28);
  put_le32(out, 0x1A2B3C4D);
  put_le16(out, 1);
  put_le16(out, 0);
  put_le32(out, 0xFFFFFFFF);  // section length unknown (-1)
  put_le32(out, 0xFFFFFFFF);
  put_le32(out, 28);
  auto interface_description = [&](std::uint16_t link_type) {
    put_le32(out, 1);  // IDB
    put_le32(out, 32);
    put_le16(out, link_type);
    put_le16(out, 0);
    put_le32(out, 0);
    put_le16(out, 9);  // if_tsresol
    put_le16(out, 1);
    out.insert(out.end(), {9, 0, 0, 0});  // 10^-9, padded
    put_le32(out, 0);                     // opt_endofopt
    put_le32(out, 32);
  };
  interface_description(1);  // LINKTYPE_ETHERNET
  if (variant.second_interface_link_type != 0) {
    interface_description(variant.second_interface_link_type);
  }
  auto le32 = [&](std::size_t at) {
    return std::uint32_t{classic[at]} | (std::uint32_t{classic[at + 1]} << 8) |
           (std::uint32_t{classic[at + 2]} << 16) | (std::uint32_t{classic[at + 3]} << 24);
  };
  for (std::size_t at = 24, record = 0; at + 16 <= classic.size(); ++record) {
    const std::uint64_t ts = record < variant.timestamps_ns.size()
                                 ? variant.timestamps_ns[record]
                                 : std::uint64_t{le32(at)} * 1'000'000'000ULL + le32(at + 4);
    const std::uint32_t caplen = le32(at + 8);
    const std::uint32_t len = le32(at + 12);
    const std::uint32_t padded = (caplen + 3) & ~3U;
    const std::uint32_t total = 32 + padded;
    put_le32(out, 6);  // EPB
    put_le32(out, total);
    put_le32(out, record < variant.interface_ids.size() ? variant.interface_ids[record] : 0);
    put_le32(out, static_cast<std::uint32_t>(ts >> 32));
    put_le32(out, static_cast<std::uint32_t>(ts));
    put_le32(out, caplen);
    put_le32(out, len);
    out.insert(out.end(), classic.begin() + static_cast<std::ptrdiff_t>(at + 16),
               classic.begin() + static_cast<std::ptrdiff_t>(at + 16 + caplen));
    out.resize(out.size() + (padded - caplen), 0);
    put_le32(out, total);
    at += 16 + caplen;
  }
  return out;
}

TEST(PcapReaderPcapng, HandWrittenPcapngWithFragments) {
  TempDir dir;
  const auto classic = dir.file("classic.pcap");
  const std::int64_t t0 = 1'600'000'000'987'654'321LL;
  {
    io::PcapWriter writer(classic);
    writer.write(pattern(8448, 1), t0, kSensorIp, 7502, kHostIp, 7502);
    writer.write(pattern(48, 2), t0 + 5, kSensorIp, 7503, kHostIp, 7503);
  }
  const auto path = dir.file("capture.pcapng");
  ldn::test::io::write_bytes(path, to_pcapng(ldn::test::io::read_bytes(classic)));
  io::PcapReader reader(path);
  EXPECT_EQ(reader.link_type(), io::kLinkTypeEthernet);
  std::vector<std::vector<std::uint8_t>> payloads;
  const auto packets = read_all(reader, &payloads);
  ASSERT_EQ(packets.size(), 2U);
  EXPECT_EQ(payloads[0], pattern(8448, 1));
  EXPECT_EQ(payloads[1], pattern(48, 2));
  EXPECT_EQ(packets[0].timestamp_ns, t0);
  EXPECT_EQ(packets[1].timestamp_ns, t0 + 5);
  EXPECT_EQ(reader.stats().reassembled, 1U);
  reader.rewind();
  EXPECT_EQ(read_all(reader).size(), 2U);
}

/// Three small datagrams, 1 ms apart, as a pcapng file built from `variant`.
std::filesystem::path three_datagram_pcapng(TempDir& dir, const std::string& name,
                                            const PcapngVariant& variant) {
  const auto classic = dir.file(name + ".pcap");
  {
    io::PcapWriter writer(classic);
    for (std::uint8_t i = 0; i < 3; ++i) {
      writer.write(pattern(100, i), 1'000'000'000LL + i * 1'000'000LL, kSensorIp, 2368, kHostIp,
                   2368);
    }
  }
  const auto path = dir.file(name + ".pcapng");
  ldn::test::io::write_bytes(path, to_pcapng(ldn::test::io::read_bytes(classic), variant));
  return path;
}

TEST(PcapReaderPcapng, TimestampsBeyondTheNanosecondRangeAreRejectedAndCounted) {
  TempDir dir;
  constexpr auto kMax = static_cast<std::uint64_t>(std::numeric_limits<std::int64_t>::max());
  // 2^64 - 1 ns is year 2554: seconds x 1e9 no longer fits the signed 64-bit nanoseconds.
  PcapngVariant variant;
  variant.timestamps_ns = {std::numeric_limits<std::uint64_t>::max(), kMax};
  const auto path = three_datagram_pcapng(dir, "far_future", variant);
  io::PcapReader reader(path);
  std::vector<std::vector<std::uint8_t>> payloads;
  const auto packets = read_all(reader, &payloads);
  ASSERT_EQ(packets.size(), 2U);
  EXPECT_EQ(payloads[0], pattern(100, 1));
  EXPECT_EQ(packets[0].timestamp_ns, std::numeric_limits<std::int64_t>::max());
  EXPECT_EQ(reader.stats().malformed, 1U);
  EXPECT_EQ(reader.stats().frames, 3U);
}

TEST(PcapReaderPcapng, PacketOnAnUndescribedInterfaceIsCountedAndReadingGoesOn) {
  TempDir dir;
  PcapngVariant variant;
  variant.interface_ids = {0, 7, 0};
  const auto path = three_datagram_pcapng(dir, "no_idb", variant);
  io::PcapReader reader(path);
  std::vector<std::vector<std::uint8_t>> payloads;
  const auto packets = read_all(reader, &payloads);
  ASSERT_EQ(packets.size(), 2U);
  EXPECT_EQ(payloads[1], pattern(100, 2));
  EXPECT_EQ(reader.stats().unreadable, 1U);
  EXPECT_NE(reader.error().find("interface"), std::string_view::npos) << reader.error();
}

TEST(PcapReaderPcapng, InterfaceOfAnotherLinkTypeIsCountedAndItsPacketsSkipped) {
  TempDir dir;
  // Interface 1 is raw IP, which one libpcap handle cannot mix with Ethernet.
  PcapngVariant variant;
  variant.interface_ids = {0, 1, 0};
  variant.second_interface_link_type = 101;
  const auto path = three_datagram_pcapng(dir, "two_links", variant);
  io::PcapReader reader(path);
  std::vector<std::vector<std::uint8_t>> payloads;
  const auto packets = read_all(reader, &payloads);
  ASSERT_EQ(packets.size(), 2U);
  EXPECT_EQ(payloads[0], pattern(100, 0));
  EXPECT_EQ(payloads[1], pattern(100, 2));
  EXPECT_EQ(reader.stats().unreadable, 2U);  // the interface, then its packet
  EXPECT_NE(reader.error().find("different from the type of the first interface"),
            std::string_view::npos)
      << reader.error();
  reader.rewind();
  EXPECT_TRUE(reader.error().empty());
  EXPECT_EQ(read_all(reader).size(), 2U);
}

TEST(PcapReaderFuzz, RandomAndMutatedFramesNeverCrash) {
  TempDir dir;
  std::mt19937 rng(1234);
  const auto path = dir.file("fuzz.pcap");
  std::uint64_t written = 0;
  {
    io::PcapWriter writer(path);
    const auto good = ethernet_frame(ipv4_packet(udp_datagram(pattern(200), 1, 2)));
    for (int i = 0; i < 3000; ++i) {
      std::vector<std::uint8_t> frame = good;
      if (i % 3 == 0) {
        frame.resize(rng() % 120);
        for (auto& b : frame) b = static_cast<std::uint8_t>(rng());
      } else {
        // Mutate a few header bytes, including flags/offset, lengths and IHL.
        const int flips = 1 + static_cast<int>(rng() % 4);
        for (int f = 0; f < flips; ++f) frame[rng() % 50] = static_cast<std::uint8_t>(rng());
        if (rng() % 4 == 0) frame.resize(rng() % frame.size());
      }
      writer.write_raw(frame, i);
      ++written;
    }
  }
  io::PcapReader reader(path);
  io::UdpPacket packet;
  std::uint64_t returned = 0;
  while (reader.next(packet)) {
    ++returned;
    EXPECT_LE(packet.payload.size(), 65535U);
  }
  const io::PcapStats& s = reader.stats();
  EXPECT_EQ(s.frames, written);
  EXPECT_EQ(s.udp_packets, returned);
  EXPECT_GT(s.malformed + s.truncated + s.non_udp, 0U);
}

TEST(PcapReaderAllocation, NextAllocatesNothing) {
  TempDir dir;
  const auto path = dir.file("alloc.pcap");
  {
    io::PcapWriter writer(path);
    for (std::uint32_t i = 0; i < 20; ++i) {
      writer.write(pattern(i % 2 == 0 ? 1206 : 24896, i), i, kSensorIp, 7502, kHostIp, 7502);
    }
  }
  io::PcapReader reader(path);
  io::UdpPacket packet;
  ASSERT_TRUE(reader.next(packet));  // warm-up
  const std::size_t before = ldn::test::allocation_count();
  int read = 1;
  while (reader.next(packet)) ++read;
  EXPECT_EQ(ldn::test::allocation_count(), before);
  EXPECT_EQ(read, 20);
}

}  // namespace
