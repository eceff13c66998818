// Metadata JSON parsing: every real file loads, every malformed one is rejected with a message that
// names the file and the problem, reduced files get the vendor's defaults.

#include <gtest/gtest.h>

#include <nlohmann/json.hpp>

#include <filesystem>
#include <limits>
#include <stdexcept>
#include <string>
#include <vector>

#include "common/test_data.hpp"
#include "ldn/drivers/ouster/metadata.hpp"
#include "ouster_test_util.hpp"

namespace os = ldn::drivers::ouster;
namespace fs = std::filesystem;

namespace {

std::vector<fs::path> json_files(const fs::path& dir) {
  std::vector<fs::path> out;
  if (!fs::is_directory(dir)) return out;
  for (const auto& e : fs::directory_iterator(dir)) {
    const auto name = e.path().filename().string();
    if (e.is_regular_file() && e.path().extension() == ".json" &&
        name.find("_digest") == std::string::npos) {
      out.push_back(e.path());
    }
  }
  std::sort(out.begin(), out.end());
  return out;
}

std::string error_of(const fs::path& path) {
  try {
    (void)os::load_metadata(path);
  } catch (const std::runtime_error& e) {
    return e.what();
  }
  return {};
}

}  // namespace

TEST(OusterMetadata, EveryMetadataFileLoads) {
  const auto dir = ldn::test::shared_data("ouster/metadata");
  LDN_REQUIRE_SHARED_DATA(dir);
  auto files = json_files(dir);
  const auto pcaps = json_files(ldn::test::shared_data("ouster/pcaps"));
  files.insert(files.end(), pcaps.begin(), pcaps.end());
  ASSERT_GE(files.size(), 40u);
  for (const auto& f : files) {
    SCOPED_TRACE(f.string());
    os::SensorMetadata m;
    ASSERT_NO_THROW(m = os::load_metadata(f));
    EXPECT_GT(m.columns_per_frame, 0u);
    EXPECT_GT(m.pixels_per_column, 0u);
    EXPECT_EQ(m.beam_altitude_angles.size(), m.pixels_per_column);
    EXPECT_EQ(m.beam_azimuth_angles.size(), m.pixels_per_column);
    EXPECT_EQ(m.pixel_shift_by_row.size(), m.pixels_per_column);
    EXPECT_LT(m.column_window[0], m.columns_per_frame);
    EXPECT_LT(m.column_window[1], m.columns_per_frame);
    EXPECT_GT(m.fps, 0.0);
    EXPECT_EQ(os::beam_rows(m).size(), m.pixels_per_column);
  }
}

TEST(OusterMetadata, MalformedFilesAreRejectedWithFileAndReason) {
  const auto dir = ldn::test::shared_data("ouster/metadata/malformed");
  LDN_REQUIRE_SHARED_DATA(dir);
  // File -> a fragment the message must contain (the problem, in words).
  const std::vector<std::pair<std::string, std::string>> expected{
      {"complete_but_all_zeros_legacy.json", "all zero"},
      {"garbled_legacy_and_nonlegacy.json", "mixes the legacy and the current layout"},
      {"incomplete_data_format_legacy.json", "missing key data_format.columns_per_frame"},
      {"incomplete_data_format_nonlegacy.json", "missing key lidar_data_format.pixels_per_column"},
      {"incomplete_no_calref_nonlegacy.json", "calibration_status"},
      {"incomplete_no_sensor_info_nonlegacy.json", "sensor_info"},
      {"incorrect_nbeam_angles_legacy_113.json", "beam_altitude_angles has 63 entries"},
      {"legacy_with_calibration_status.json", "mixes the legacy and the current layout"},
  };
  EXPECT_EQ(json_files(dir).size(), expected.size()) << "a malformed fixture is not covered";
  for (const auto& [file, reason] : expected) {
    SCOPED_TRACE(file);
    const std::string what = error_of(dir / file);
    ASSERT_FALSE(what.empty()) << "accepted, should have been rejected";
    EXPECT_NE(what.find(file), std::string::npos) << what;
    EXPECT_NE(what.find(reason), std::string::npos) << what;
  }
}

TEST(OusterMetadata, ReducedConfigGetsVendorDefaults) {
  const auto path = ldn::test::shared_data("ouster/pcaps/OS-1-64_sensor_config_reduced.json");
  LDN_REQUIRE_SHARED_DATA(path);
  const auto m = os::load_metadata(path);
  EXPECT_TRUE(m.legacy_layout);
  EXPECT_EQ(m.columns_per_frame, 1024u);
  EXPECT_EQ(m.pixels_per_column, 64u);
  EXPECT_EQ(m.columns_per_packet, 16u);
  EXPECT_EQ(m.udp_profile_lidar, os::Profile::kLegacy);
  EXPECT_EQ(m.column_window[0], 0u);
  EXPECT_EQ(m.column_window[1], 1023u);
  EXPECT_EQ(m.pixel_shift_by_row[0], 18);
  EXPECT_EQ(m.pixel_shift_by_row[1], 12);
  EXPECT_EQ(m.pixel_shift_by_row[2], 6);
  EXPECT_EQ(m.pixel_shift_by_row[3], 0);
  EXPECT_EQ(m.pixel_shift_by_row[63], 0);
  EXPECT_DOUBLE_EQ(m.lidar_origin_to_beam_origin_mm, 12.163);  // gen-1 default, no prod_line
  EXPECT_DOUBLE_EQ(m.beam_to_lidar_transform[3], 12.163);
  EXPECT_DOUBLE_EQ(m.lidar_to_sensor_transform[0], -1.0);
  EXPECT_DOUBLE_EQ(m.lidar_to_sensor_transform[11], 36.18);
  EXPECT_DOUBLE_EQ(m.fps, 10.0);
  EXPECT_FALSE(m.init_id.has_value());
  EXPECT_EQ(os::lidar_packet_size(m), 12608u);

  const auto studio =
      ldn::test::shared_data("ouster/metadata/ouster-studio-reduced-config-v1.json");
  const auto s = os::load_metadata(studio);
  EXPECT_EQ(s.columns_per_frame, 2048u);
  EXPECT_EQ(s.pixel_shift_by_row[0], 36);
  EXPECT_EQ(s.packets_per_frame(), 128u);
}

TEST(OusterMetadata, CurrentLayoutFieldsAreRead) {
  const auto path = ldn::test::shared_data("ouster/pcaps/windowed_frame2_0.json");
  LDN_REQUIRE_SHARED_DATA(path);
  const auto m = os::load_metadata(path);
  EXPECT_FALSE(m.legacy_layout);
  EXPECT_EQ(m.prod_line, "OS-0-128");
  EXPECT_EQ(m.columns_per_frame, 512u);
  EXPECT_EQ(m.pixels_per_column, 128u);
  EXPECT_EQ(m.udp_profile_lidar, os::Profile::kRng15Rfl8Nir8);
  EXPECT_EQ(m.column_window[0], 370u);
  EXPECT_EQ(m.column_window[1], 85u);
  EXPECT_EQ(m.valid_columns_per_frame(), 512u - 370u + 86u);
  EXPECT_EQ(m.packets_per_frame(), 15u);  // packets 23..31 and 0..5
  EXPECT_TRUE(m.in_window(0));
  EXPECT_TRUE(m.in_window(85));
  EXPECT_FALSE(m.in_window(86));
  EXPECT_FALSE(m.in_window(369));
  EXPECT_TRUE(m.in_window(511));
  EXPECT_EQ(os::lidar_packet_size(m), 8448u);
  EXPECT_EQ(m.udp_port_lidar, 53750u);
  ASSERT_TRUE(m.init_id.has_value());
  EXPECT_NE(m.serial, 0u);

  const auto fusa = os::load_metadata(
      ldn::test::shared_data("ouster/pcaps/OS-1-128_767798045_1024x10_20230712_120049.json"));
  EXPECT_EQ(fusa.udp_profile_lidar, os::Profile::kFusaRng15Rfl8Nir8Dual);
  EXPECT_EQ(fusa.header_type, os::HeaderType::kFusa);
  EXPECT_EQ(fusa.returns(), 2u);
  EXPECT_EQ(os::lidar_packet_size(fusa), 16640u);
  EXPECT_EQ(fusa.serial, 122246000293ull);
}

TEST(OusterMetadata, LidarOffAndUnsupportedProfilesStillLoad) {
  const auto path = ldn::test::shared_data("ouster/pcaps/imu_zm_no_lidar_0.json");
  LDN_REQUIRE_SHARED_DATA(path);
  const auto m = os::load_metadata(path);
  // udp_port_lidar is 0: the vendor reads that as lidar off, whatever the profile says.
  EXPECT_EQ(m.udp_profile_lidar, os::Profile::kOff);
  EXPECT_EQ(m.packets_per_frame(), 0u);
  EXPECT_EQ(m.udp_profile_imu, os::ImuProfile::kAccel32Gyro32Nmea);
  EXPECT_EQ(os::imu_packet_size(m), 452u);
  EXPECT_TRUE(m.zone_monitoring_enabled);
}

TEST(OusterMetadata, OsTwoThirtyTwoMetadataSaysTwentyHertz) {
  const auto path = ldn::test::shared_data("ouster/pcaps/OS-2-32-U0_v2.0.0_1024x10.json");
  LDN_REQUIRE_SHARED_DATA(path);
  const auto m = os::load_metadata(path);
  EXPECT_EQ(m.lidar_mode, "1024x20");
  EXPECT_DOUBLE_EQ(m.fps, 20.0);
  EXPECT_EQ(m.columns_per_frame, 1024u);
}

TEST(OusterMetadata, SyntheticErrorsNameKeyAndProblem) {
  auto expect_error = [](const std::string& json, const std::string& fragment) {
    try {
      (void)os::parse_metadata(json, "inline.json");
      ADD_FAILURE() << "accepted: " << json;
    } catch (const std::runtime_error& e) {
      const std::string what = e.what();
      EXPECT_NE(what.find("inline.json"), std::string::npos) << what;
      EXPECT_NE(what.find(fragment), std::string::npos) << what;
    }
  };
  expect_error("{not json", "invalid JSON");
  expect_error("[1, 2]", "top level must be a JSON object");
  expect_error(R"({"beam_altitude_angles": [1], "beam_azimuth_angles": [1]})", "lidar_mode");
  expect_error(R"({"lidar_mode": "1000x7", "beam_altitude_angles": [], "beam_azimuth_angles": []})",
               "not a known lidar mode");
  expect_error(R"({"lidar_mode": "1024x10", "beam_azimuth_angles": []})",
               "missing key beam_altitude_angles");
  expect_error(R"({"lidar_mode": "512x10", "data_format": {"columns_per_frame": 512,
                  "pixels_per_column": 1, "column_window": [0, 512]},
                  "beam_altitude_angles": [1], "beam_azimuth_angles": [0]})",
               "column_window");
  expect_error(R"({"lidar_mode": "512x10", "data_format": {"columns_per_frame": 512,
                  "pixels_per_column": 1, "udp_profile_lidar": "BOGUS"},
                  "beam_altitude_angles": [1], "beam_azimuth_angles": [0]})",
               "udp_profile_lidar \"BOGUS\"");
  expect_error(R"({"lidar_mode": "512x10", "data_format": {"columns_per_frame": 512,
                  "pixels_per_column": 2, "pixel_shift_by_row": [1]},
                  "beam_altitude_angles": [1, 2], "beam_azimuth_angles": [0, 0]})",
               "pixel_shift_by_row has 1 entries");
  expect_error(R"({"lidar_mode": "512x10", "data_format": {"columns_per_frame": 512,
                  "pixels_per_column": 1}, "lidar_to_sensor_transform": [1, 2, 3],
                  "beam_altitude_angles": [1], "beam_azimuth_angles": [0]})",
               "lidar_to_sensor_transform must have 16 values");
  EXPECT_THROW((void)os::load_metadata("/nonexistent/dir/meta.json"), std::runtime_error);
}

// The current-layout JSON of a synthetic 1024 x 64 sensor, for one key to be spoiled.
nlohmann::json current_layout_json() {
  const auto m = ldn::test::ouster::synthetic_metadata(os::Profile::kRng19Rfl8Sig16Nir16, 1024, 64);
  return nlohmann::json::parse(os::write_metadata(m));
}

void expect_rejected(const nlohmann::json& j, const std::string& fragment) {
  try {
    (void)os::parse_metadata(j.dump(), "spoiled.json");
    ADD_FAILURE() << "accepted; expected an error with: " << fragment;
  } catch (const std::runtime_error& e) {
    const std::string what = e.what();
    EXPECT_NE(what.find("spoiled.json"), std::string::npos) << what;
    EXPECT_NE(what.find(fragment), std::string::npos) << what;
  }
}

TEST(OusterMetadata, PixelShiftBeyondTheFrameWidthIsRejected) {
  ASSERT_NO_THROW((void)os::parse_metadata(current_layout_json().dump(), "good.json"));
  auto j = current_layout_json();
  j["lidar_data_format"]["pixel_shift_by_row"][5] = 1e30;
  expect_rejected(j, "lidar_data_format.pixel_shift_by_row[5] = 1e+30");
  j["lidar_data_format"]["pixel_shift_by_row"][5] = 2.5;
  expect_rejected(j, "lidar_data_format.pixel_shift_by_row[5] = 2.5");
}

TEST(OusterMetadata, ImpossibleBeamAnglesAndTransformsAreRejected) {
  auto j = current_layout_json();
  j["beam_intrinsics"]["beam_altitude_angles"][3] = 1e308;
  expect_rejected(j, "beam_intrinsics.beam_altitude_angles[3] = 1e+308");
  j = current_layout_json();
  j["beam_intrinsics"]["beam_altitude_angles"][0] = 999;
  expect_rejected(j, "beam_intrinsics.beam_altitude_angles[0] = 999");
  j = current_layout_json();
  j["beam_intrinsics"]["beam_azimuth_angles"][63] = -720;
  expect_rejected(j, "beam_intrinsics.beam_azimuth_angles[63] = -720");
  j = current_layout_json();
  j["lidar_intrinsics"]["lidar_to_sensor_transform"][11] = 1e30;
  expect_rejected(j, "lidar_to_sensor_transform[11] = 1e+30");
  j = current_layout_json();
  j["lidar_intrinsics"]["lidar_to_sensor_transform"][0] = 1e30;
  expect_rejected(j, "lidar_to_sensor_transform[0] = 1e+30");
  j = current_layout_json();
  j["beam_intrinsics"]["lidar_origin_to_beam_origin_mm"] = -1e300;
  expect_rejected(j, "beam_intrinsics.lidar_origin_to_beam_origin_mm = -1e+300");
}

TEST(OusterMetadata, FrameRateAndGridBeyondAnySensorAreRejected) {
  for (const double fps : {0.0, -1.0, 1e308}) {
    auto j = current_layout_json();
    j["lidar_data_format"]["fps"] = fps;
    expect_rejected(j, "lidar_data_format.fps = ");
  }
  auto j = current_layout_json();
  j["lidar_data_format"]["fps"] = "ten";
  expect_rejected(j, "lidar_data_format.fps must be a number");

  // 1024 beams x 65536 columns: 537 M pixels a frame, and packets no UDP datagram can hold.
  j = current_layout_json();
  auto& format = j["lidar_data_format"];
  format["pixels_per_column"] = 1024;
  format["columns_per_frame"] = 65536;
  format["column_window"] = {0, 65535};
  format["pixel_shift_by_row"] = std::vector<int>(1024, 0);
  j["beam_intrinsics"]["beam_altitude_angles"] = std::vector<double>(1024, 1.0);
  j["beam_intrinsics"]["beam_azimuth_angles"] = std::vector<double>(1024, 0.0);
  expect_rejected(j, "lidar_data_format.columns_per_frame = 65536 is outside [1, 4096]");
  format["columns_per_frame"] = 1024;
  format["column_window"] = {0, 1023};
  expect_rejected(j, "lidar_data_format.pixels_per_column = 1024 is outside [1, 128]");
  // 128 beams of a dual-return profile in 64-column packets: more than a UDP datagram holds.
  j = current_layout_json();
  j["lidar_data_format"]["udp_profile_lidar"] = "RNG19_RFL8_SIG16_NIR16_DUAL";
  j["lidar_data_format"]["pixels_per_column"] = 128;
  j["lidar_data_format"]["columns_per_packet"] = 64;
  j["lidar_data_format"]["pixel_shift_by_row"] = std::vector<int>(128, 0);
  j["beam_intrinsics"]["beam_altitude_angles"] = std::vector<double>(128, 1.0);
  j["beam_intrinsics"]["beam_azimuth_angles"] = std::vector<double>(128, 0.0);
  expect_rejected(j, "lidar packets of 131904 bytes");
}

TEST(OusterMetadata, HugeUnsignedValueIsReportedOutOfRangeNotNegative) {
  auto j = current_layout_json();
  j["config_params"]["udp_port_lidar"] = std::numeric_limits<std::uint64_t>::max();
  expect_rejected(j, "config_params.udp_port_lidar = 18446744073709551615 is outside [0, 65535]");
}

TEST(OusterMetadata, ProfileNamesAndPacketSizes) {
  EXPECT_EQ(os::profile_name(os::Profile::kLegacy), "LEGACY");
  EXPECT_EQ(os::profile_name(os::Profile::kRng19Rfl8Sig16Nir16), "RNG19_RFL8_SIG16_NIR16");
  EXPECT_EQ(os::profile_name(os::Profile::kRng19Rfl8Sig16Nir16Dual), "RNG19_RFL8_SIG16_NIR16_DUAL");
  EXPECT_EQ(os::profile_name(os::Profile::kRng15Rfl8Nir8), "RNG15_RFL8_NIR8");
  EXPECT_EQ(os::profile_name(os::Profile::kRng15Rfl8Nir8Dual), "RNG15_RFL8_NIR8_DUAL");
  EXPECT_EQ(os::profile_name(os::Profile::kFusaRng15Rfl8Nir8Dual), "FUSA_RNG15_RFL8_NIR8_DUAL");
  EXPECT_EQ(os::profile_name(os::Profile::kUnsupported), "UNSUPPORTED");

  os::SensorMetadata m;
  m.pixels_per_column = 128;
  m.columns_per_packet = 16;
  // Derived sizes from the packet spec (lidar-drivers.md section 2.1).
  m.udp_profile_lidar = os::Profile::kLegacy;
  EXPECT_EQ(os::lidar_packet_size(m), 24896u);
  m.udp_profile_lidar = os::Profile::kRng19Rfl8Sig16Nir16;
  EXPECT_EQ(os::lidar_packet_size(m), 24832u);
  m.udp_profile_lidar = os::Profile::kRng19Rfl8Sig16Nir16Dual;
  EXPECT_EQ(os::lidar_packet_size(m), 33024u);
  m.udp_profile_lidar = os::Profile::kRng15Rfl8Nir8;
  EXPECT_EQ(os::lidar_packet_size(m), 8448u);
  m.udp_profile_lidar = os::Profile::kRng15Rfl8Nir8Dual;
  EXPECT_EQ(os::lidar_packet_size(m), 16640u);
  m.udp_profile_lidar = os::Profile::kUnsupported;
  EXPECT_EQ(os::lidar_packet_size(m), 0u);
}

TEST(OusterMetadata, WrittenMetadataParsesBackUnchanged) {
  for (const os::Profile profile :
       {os::Profile::kLegacy, os::Profile::kRng19Rfl8Sig16Nir16, os::Profile::kRng15Rfl8Nir8Dual,
        os::Profile::kFusaRng15Rfl8Nir8Dual}) {
    os::SensorMetadata m = ldn::test::ouster::synthetic_metadata(profile, 1024, 64, {100, 900});
    m.firmware = "v2.5.3";
    m.image_rev = "ousteros-image-prod-aries-v2.5.3";
    m.udp_profile_imu = os::ImuProfile::kAccel32Gyro32Nmea;
    m.imu_measurements_per_packet = 8;
    m.extrinsic[3] = 0.25;
    EXPECT_EQ(os::parse_metadata(os::write_metadata(m), "written.json"), m)
        << os::profile_name(profile);
  }
  os::SensorMetadata off = ldn::test::ouster::synthetic_metadata(os::Profile::kLegacy);
  off.udp_profile_lidar = os::Profile::kOff;
  off.init_id.reset();
  EXPECT_EQ(os::parse_metadata(os::write_metadata(off), "off.json"), off);
}
