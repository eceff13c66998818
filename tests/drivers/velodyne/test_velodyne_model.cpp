// Model names and packet-level detection.
#include <gtest/gtest.h>

#include "common/test_data.hpp"
#include "ldn/drivers/velodyne/model.hpp"
#include "ldn/drivers/velodyne/packet.hpp"
#include "velodyne_test_util.hpp"

namespace ldn::test::velodyne {
namespace {

using drivers::velodyne::Model;
using drivers::velodyne::ReturnMode;
namespace vd = drivers::velodyne;

TEST(VelodyneModel, NamesRoundTrip) {
  for (Model m : {Model::kVlp16, Model::kVlp16HiRes, Model::kVlp32c, Model::kHdl32e,
                  Model::kHdl64eS2, Model::kHdl64eS3, Model::kVls128}) {
    const auto parsed = vd::model_from_name(vd::model_name(m));
    ASSERT_TRUE(parsed.has_value()) << vd::model_name(m);
    EXPECT_EQ(*parsed, m);
  }
}

TEST(VelodyneModel, AcceptsCommonSpellings) {
  EXPECT_EQ(vd::model_from_name("VLP16"), Model::kVlp16);
  EXPECT_EQ(vd::model_from_name("vlp_16"), Model::kVlp16);
  EXPECT_EQ(vd::model_from_name("VLP-16-HiRes"), Model::kVlp16HiRes);
  EXPECT_EQ(vd::model_from_name("Puck Hi-Res"), Model::kVlp16HiRes);
  EXPECT_EQ(vd::model_from_name("VLP-32C"), Model::kVlp32c);
  EXPECT_EQ(vd::model_from_name("HDL-32E"), Model::kHdl32e);
  EXPECT_EQ(vd::model_from_name("HDL-64E-S3"), Model::kHdl64eS3);
  EXPECT_EQ(vd::model_from_name("HDL-64E_S2.1"), Model::kHdl64eS2);
  EXPECT_EQ(vd::model_from_name("vls128"), Model::kVls128);
  EXPECT_EQ(vd::model_from_name("Alpha Prime"), Model::kVls128);
  EXPECT_FALSE(vd::model_from_name("OS-1-64").has_value());
  EXPECT_FALSE(vd::model_from_name("").has_value());
  EXPECT_FALSE(vd::model_from_name(std::string(200, 'x')).has_value());
}

TEST(VelodyneModel, PerModelConstants) {
  EXPECT_EQ(vd::laser_count(Model::kVlp16), 16u);
  EXPECT_EQ(vd::laser_count(Model::kHdl64eS3), 64u);
  EXPECT_EQ(vd::laser_count(Model::kVls128), 128u);
  EXPECT_DOUBLE_EQ(vd::distance_resolution_m(Model::kHdl32e), 0.002);
  EXPECT_DOUBLE_EQ(vd::distance_resolution_m(Model::kHdl64eS2), 0.002);
  EXPECT_DOUBLE_EQ(vd::distance_resolution_m(Model::kVlp32c), 0.004);
  EXPECT_DOUBLE_EQ(vd::distance_resolution_m(Model::kVls128), 0.004);
  EXPECT_EQ(vd::product_id(Model::kVls128), 0xA1);  // not 0x31 (Velarray)
  EXPECT_TRUE(vd::requires_calibration(Model::kHdl64eS2));
  EXPECT_FALSE(vd::requires_calibration(Model::kVlp32c));
}

std::vector<std::uint8_t> first_packet_of(const char* relative) {
  const auto packets = read_capture(shared_data(relative));
  const CapturedPacket* p = first_data_packet(packets);
  return p ? p->bytes : std::vector<std::uint8_t>{};
}

struct DetectCase {
  const char* file;
  Model model;
  ReturnMode mode;
};

class VelodyneDetect : public ::testing::TestWithParam<DetectCase> {};

TEST_P(VelodyneDetect, ModelAndReturnModeFromFirstPacket) {
  const auto path = shared_data(GetParam().file);
  LDN_REQUIRE_SHARED_DATA(path);
  const auto packet = first_packet_of(GetParam().file);
  ASSERT_EQ(packet.size(), vd::kDataPacketSize);
  const auto model = vd::detect_model(packet);
  ASSERT_TRUE(model.has_value());
  EXPECT_EQ(*model, GetParam().model) << vd::model_name(*model);
  EXPECT_EQ(vd::detect_return_mode(packet, *model), GetParam().mode);
}

INSTANTIATE_TEST_SUITE_P(
    RealCaptures, VelodyneDetect,
    ::testing::Values(DetectCase{"velodyne/mrpt/sample_velodyne_vlp16_gps.pcap", Model::kVlp16,
                                 ReturnMode::kStrongest},
                      // Early VLP-16 firmware: product byte 0x21 (HDL-32E), layout says VLP-16.
                      DetectCase{"velodyne/veloview/vlp-16-test-90deg-1-50-frames.pcap",
                                 Model::kVlp16, ReturnMode::kStrongest},
                      DetectCase{"velodyne/rust-lidar-utils/velodyne_vlp16.pcap", Model::kVlp16,
                                 ReturnMode::kStrongest},
                      DetectCase{"velodyne/nebula/vlp16/1673400471837873222.pcap", Model::kVlp16,
                                 ReturnMode::kDual},
                      DetectCase{"velodyne/veloview/monterey-first-100-packets.pcap",
                                 Model::kHdl32e, ReturnMode::kStrongest},
                      DetectCase{"velodyne/mrpt/sample_velodyne_hdl32.pcap", Model::kHdl32e,
                                 ReturnMode::kStrongest},
                      DetectCase{"velodyne/rust-lidar-utils/velodyne_vlp32.pcap", Model::kHdl32e,
                                 ReturnMode::kStrongest},
                      DetectCase{"velodyne/nebula/vlp32/1713492677464078412.pcap", Model::kVlp32c,
                                 ReturnMode::kStrongest},
                      DetectCase{"velodyne/nebula/vls128/1614315746471294674.pcap", Model::kVls128,
                                 ReturnMode::kStrongest}));

TEST(VelodyneDetectPacket, RejectsWrongSizesAndGarbage) {
  EXPECT_FALSE(vd::detect_model(std::vector<std::uint8_t>{}).has_value());
  EXPECT_FALSE(vd::detect_model(std::vector<std::uint8_t>(1205, 0xFF)).has_value());
  EXPECT_FALSE(vd::detect_model(std::vector<std::uint8_t>(1206, 0x00)).has_value());
  EXPECT_FALSE(vd::detect_model(std::vector<std::uint8_t>(12608, 0x00)).has_value());
  EXPECT_FALSE(vd::detect_return_mode(std::vector<std::uint8_t>(100), Model::kVlp16).has_value());
}

TEST(VelodyneDetectPacket, Hdl64eFromAlternatingBanks) {
  std::vector<std::uint8_t> p(vd::kDataPacketSize, 0);
  for (std::size_t b = 0; b < 12; ++b) {
    vd::detail::store_u16(p.data() + b * 100, b % 2 == 0 ? vd::kFlagUpper : vd::kFlagLower);
    vd::detail::store_u16(p.data() + b * 100 + 2, static_cast<std::uint16_t>(100 + 17 * (b / 2)));
  }
  const auto m = vd::detect_model(p);
  ASSERT_TRUE(m.has_value());
  EXPECT_TRUE(vd::requires_calibration(*m));
  EXPECT_EQ(vd::detect_return_mode(p, *m), ReturnMode::kStrongest);
  // Dual: blocks 0 and 2 share their azimuth.
  for (std::size_t b = 0; b < 12; ++b) {
    vd::detail::store_u16(p.data() + b * 100 + 2, static_cast<std::uint16_t>(100 + 17 * (b / 4)));
  }
  EXPECT_EQ(vd::detect_return_mode(p, *m), ReturnMode::kDual);
}

}  // namespace
}  // namespace ldn::test::velodyne
