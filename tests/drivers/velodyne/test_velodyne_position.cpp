// NMEA position packets (port 8308).
#include <gtest/gtest.h>

#include <cstring>
#include <string>

#include "common/test_data.hpp"
#include "ldn/drivers/velodyne/packet.hpp"
#include "velodyne_test_util.hpp"

namespace ldn::test::velodyne {
namespace {

namespace vd = drivers::velodyne;

std::vector<std::uint8_t> position_packet(const std::string& sentence, std::uint32_t ts_us = 0,
                                          std::uint8_t pps = 2) {
  std::vector<std::uint8_t> p(vd::kPositionPacketSize, 0);
  vd::detail::store_u32(p.data() + 198, ts_us);
  p[202] = pps;
  std::memcpy(p.data() + 206, sentence.data(), sentence.size());
  return p;
}

std::string with_checksum(const std::string& body) {
  std::uint8_t sum = 0;
  for (char c : body) sum ^= static_cast<std::uint8_t>(c);
  char buf[8];
  std::snprintf(buf, sizeof buf, "*%02X\r\n", sum);
  return "$" + body + buf;
}

TEST(VelodynePosition, ParsesGprmc) {
  const auto p = position_packet(
      with_checksum("GPRMC,123519,A,4807.038,N,01131.000,E,022.4,084.4,230394,003.1,W"), 1234, 2);
  const auto fix = vd::parse_position_packet(p);
  ASSERT_TRUE(fix.has_value());
  EXPECT_EQ(fix->sentence, vd::PositionFix::Sentence::kGprmc);
  EXPECT_TRUE(fix->valid);
  EXPECT_TRUE(fix->has_date);
  EXPECT_NEAR(fix->latitude_deg, 48.1173, 1e-4);
  EXPECT_NEAR(fix->longitude_deg, 11.516667, 1e-5);
  // 1994-03-23 12:35:19 UTC
  EXPECT_EQ(fix->time_utc_ns, 764426119LL * 1'000'000'000LL);
  EXPECT_EQ(fix->pps, vd::PpsStatus::kLocked);
  EXPECT_EQ(fix->timestamp_us, 1234u);
}

TEST(VelodynePosition, ParsesGpggaWithAltitudeAndSouthWest) {
  const auto p = position_packet(
      with_checksum("GPGGA,010203.50,3342.6618,S,07036.0012,W,1,08,0.9,545.4,M,46.9,M,,"));
  const auto fix = vd::parse_position_packet(p);
  ASSERT_TRUE(fix.has_value());
  EXPECT_EQ(fix->sentence, vd::PositionFix::Sentence::kGpgga);
  EXPECT_TRUE(fix->valid);
  EXPECT_FALSE(fix->has_date);
  EXPECT_LT(fix->latitude_deg, -33.7);
  EXPECT_LT(fix->longitude_deg, -70.6);
  ASSERT_TRUE(fix->altitude_m.has_value());
  EXPECT_DOUBLE_EQ(*fix->altitude_m, 545.4);
  EXPECT_EQ(fix->time_utc_ns, (3600LL + 2 * 60 + 3) * 1'000'000'000LL + 500'000'000LL);
}

TEST(VelodynePosition, VoidFixIsReportedInvalid) {
  const auto fix =
      vd::parse_position_packet(position_packet(with_checksum("GPRMC,000000,V,,,,,,,010120,,")));
  ASSERT_TRUE(fix.has_value());
  EXPECT_FALSE(fix->valid);
}

TEST(VelodynePosition, RejectsBadChecksumGarbageAndWrongSize) {
  auto good = with_checksum("GPRMC,123519,A,4807.038,N,01131.000,E,022.4,084.4,230394,003.1,W");
  auto bad = good;
  bad[bad.size() - 3] = bad[bad.size() - 3] == '0' ? '1' : '0';
  EXPECT_FALSE(vd::parse_position_packet(position_packet(bad)).has_value());
  EXPECT_FALSE(vd::parse_position_packet(std::vector<std::uint8_t>(512, 0)).has_value());
  EXPECT_FALSE(vd::parse_position_packet(std::vector<std::uint8_t>(512, '$')).has_value());
  auto truncated = position_packet(good);
  truncated.resize(300);
  EXPECT_FALSE(vd::parse_position_packet(truncated).has_value());
  // A sentence running to the end of the packet without terminator must not read past it.
  std::vector<std::uint8_t> full(512, '9');
  std::memcpy(full.data() + 206, "$GPRMC,", 7);
  EXPECT_FALSE(vd::parse_position_packet(full).has_value());
}

TEST(VelodynePosition, MrptCaptureHasGprmcFixes) {
  const auto path = shared_data("velodyne/mrpt/sample_velodyne_vlp16_gps.pcap");
  LDN_REQUIRE_SHARED_DATA(path);
  const auto packets = read_capture(path);
  int position_packets = 0;
  int parsed = 0;
  int valid = 0;
  for (const auto& p : packets) {
    if (p.bytes.size() != vd::kPositionPacketSize) continue;
    ++position_packets;
    EXPECT_EQ(p.dst_port, 8308);
    if (const auto fix = vd::parse_position_packet(p.bytes)) {
      ++parsed;
      EXPECT_EQ(fix->sentence, vd::PositionFix::Sentence::kGprmc);
      if (fix->valid) ++valid;
    }
  }
  EXPECT_EQ(position_packets, 57);
  EXPECT_EQ(parsed, 57);
  EXPECT_GE(valid, 1);
}

}  // namespace
}  // namespace ldn::test::velodyne
