// Calibration loaders (YAML, valgur .yml, nebula YAML, db.xml, VeloView XML) and built-in tables.
#include <gtest/gtest.h>

#include <cmath>
#include <fstream>
#include <numbers>

#include "common/test_data.hpp"
#include "ldn/drivers/velodyne/calibration.hpp"

namespace ldn::test::velodyne {
namespace {

namespace vd = drivers::velodyne;
using vd::Model;

constexpr double kDeg = std::numbers::pi / 180.0;

std::filesystem::path cal(const char* relative) {
  return shared_data(std::string("velodyne/calibration/") + relative);
}

struct FileCase {
  const char* file;
  std::uint32_t lasers;
};

class VelodyneCalibrationFiles : public ::testing::TestWithParam<FileCase> {};

TEST_P(VelodyneCalibrationFiles, LoadsWithSaneValues) {
  const auto path = cal(GetParam().file);
  LDN_REQUIRE_SHARED_DATA(path);
  const vd::Calibration c = vd::load_calibration(path, GetParam().lasers);
  ASSERT_EQ(c.lasers.size(), GetParam().lasers);
  EXPECT_EQ(c.source, path.string());
  for (const auto& l : c.lasers) {
    EXPECT_LT(std::abs(l.vert_correction_rad), 40 * kDeg);
    EXPECT_LT(std::abs(l.rot_correction_rad), 10 * kDeg);
    EXPECT_LT(std::abs(l.dist_correction_m), 2.0);
    EXPECT_LE(l.min_intensity, l.max_intensity);
  }
}

INSTANTIATE_TEST_SUITE_P(
    SharedData, VelodyneCalibrationFiles,
    ::testing::Values(FileCase{"ros-drivers-velodyne/VLP16db.yaml", 16},
                      FileCase{"ros-drivers-velodyne/VLP16_hires_db.yaml", 16},
                      FileCase{"ros-drivers-velodyne/32db.yaml", 32},
                      FileCase{"ros-drivers-velodyne/32db.xml", 32},
                      FileCase{"ros-drivers-velodyne/VeloView-VLP-32C.yaml", 32},
                      FileCase{"ros-drivers-velodyne/VLS128.yaml", 128},
                      FileCase{"ros-drivers-velodyne/64e_s2.1-sztaki.yaml", 64},
                      FileCase{"ros-drivers-velodyne/64e_s2.1-sztaki.xml", 64},
                      FileCase{"ros-drivers-velodyne/64e_s3-xiesc.yaml", 64},
                      FileCase{"ros-drivers-velodyne/64e_utexas.yaml", 64},
                      FileCase{"valgur-velodyne_decoder/VLP-16.yml", 16},
                      FileCase{"valgur-velodyne_decoder/Puck-Hi-Res.yml", 16},
                      FileCase{"valgur-velodyne_decoder/HDL-32E.yml", 32},
                      FileCase{"valgur-velodyne_decoder/VLP-32C.yml", 32},
                      FileCase{"valgur-velodyne_decoder/Alpha-Prime.yml", 128},
                      FileCase{"valgur-velodyne_decoder/HDL-64E_S3-xiesc.yml", 64},
                      FileCase{"nebula/HDL64e_s2.yaml", 64}, FileCase{"nebula/HDL64e_s3.yaml", 64},
                      FileCase{"nebula/VLP32MR.yaml", 32},
                      FileCase{"veloview/VLP-32c.xml", 32},  // padded to 64 entries
                      FileCase{"veloview/Puck-Hi-Res.xml", 16},
                      FileCase{"veloview/HDL-64.xml", 64}));

TEST(VelodyneCalibration, VeloViewVls128XmlIsRejectedForItsDuplicateLaser) {
  // This public file lists laser 68 twice (and lacks another); refusing it beats guessing.
  // It also spells "horizOffsetCorection_", which we accept.
  const auto path = cal("veloview/VLS-128.xml");
  LDN_REQUIRE_SHARED_DATA(path);
  try {
    (void)vd::load_calibration(path, 128);
    ADD_FAILURE() << "accepted";
  } catch (const std::runtime_error& e) {
    EXPECT_NE(std::string(e.what()).find("duplicate laser_id 68"), std::string::npos) << e.what();
    EXPECT_NE(std::string(e.what()).find("VLS-128.xml"), std::string::npos) << e.what();
  }
}

TEST(VelodyneCalibration, Hdl64eS3YamlValuesAndUnits) {
  const auto path = cal("ros-drivers-velodyne/64e_s3-xiesc.yaml");
  LDN_REQUIRE_SHARED_DATA(path);
  const auto c = vd::load_calibration(path);
  ASSERT_EQ(c.lasers.size(), 64u);
  EXPECT_DOUBLE_EQ(c.file_distance_resolution_m, 0.002);
  const auto& l0 = c.lasers[0];
  EXPECT_NEAR(l0.dist_correction_m, 1.414, 1e-3);
  EXPECT_NEAR(l0.vert_offset_m, 0.2157, 1e-4);
  EXPECT_NEAR(l0.focal_distance_m, 10.5, 1e-9);  // metres in the YAML
  EXPECT_NEAR(l0.focal_slope, 1.85, 1e-9);
  EXPECT_DOUBLE_EQ(l0.min_intensity, 5.0);
  EXPECT_TRUE(l0.two_pt_correction);
  EXPECT_TRUE(c.has_intensity_correction());
}

TEST(VelodyneCalibration, DbXmlAndYamlOfTheSameUnitAgree) {
  const auto xml = cal("ros-drivers-velodyne/64e_s2.1-sztaki.xml");
  const auto yaml = cal("ros-drivers-velodyne/64e_s2.1-sztaki.yaml");
  LDN_REQUIRE_SHARED_DATA(xml);
  LDN_REQUIRE_SHARED_DATA(yaml);
  const auto a = vd::load_calibration(xml);
  const auto b = vd::load_calibration(yaml);
  ASSERT_EQ(a.lasers.size(), 64u);
  ASSERT_EQ(b.lasers.size(), 64u);
  EXPECT_NEAR(a.file_distance_resolution_m, 0.002, 1e-12);  // distLSB_ 0.2 cm
  EXPECT_NEAR(a.lasers[0].rot_correction_rad, -7.1559157 * kDeg, 1e-9);
  EXPECT_NEAR(a.lasers[0].focal_distance_m, 12.0, 1e-9);  // 1200 cm
  for (std::size_t i = 0; i < 64; ++i) {
    const auto& x = a.lasers[i];
    const auto& y = b.lasers[i];
    EXPECT_NEAR(x.rot_correction_rad, y.rot_correction_rad, 1e-6) << i;
    EXPECT_NEAR(x.vert_correction_rad, y.vert_correction_rad, 1e-6) << i;
    EXPECT_NEAR(x.dist_correction_m, y.dist_correction_m, 1e-6) << i;
    EXPECT_NEAR(x.dist_correction_x_m, y.dist_correction_x_m, 1e-6) << i;
    EXPECT_NEAR(x.dist_correction_y_m, y.dist_correction_y_m, 1e-6) << i;
    EXPECT_NEAR(x.vert_offset_m, y.vert_offset_m, 1e-6) << i;
    EXPECT_NEAR(x.horiz_offset_m, y.horiz_offset_m, 1e-6) << i;
    EXPECT_NEAR(x.focal_distance_m, y.focal_distance_m, 1e-6) << i;
    EXPECT_NEAR(x.focal_slope, y.focal_slope, 1e-6) << i;
  }
  // The intensity limits are the one difference: in the YAML (converted by ros-drivers'
  // gen_calibration.py) the db.xml minIntensity_ list lost its zeros and the rest moved up. We
  // read the XML lists by index, as the boost serialization defines them.
  std::vector<double> xml_nonzero;
  for (const auto& l : a.lasers) {
    if (l.min_intensity != 0.0) xml_nonzero.push_back(l.min_intensity);
  }
  ASSERT_LT(xml_nonzero.size(), 64u);
  for (std::size_t i = 0; i < xml_nonzero.size(); ++i) {
    EXPECT_EQ(b.lasers[i].min_intensity, xml_nonzero[i]) << i;
  }
}

TEST(VelodyneCalibration, BuiltInTablesMatchTheirSourceFiles) {
  struct Pair {
    Model model;
    const char* file;
  };
  for (const Pair& p : {Pair{Model::kVlp16, "ros-drivers-velodyne/VLP16db.yaml"},
                        Pair{Model::kVlp16HiRes, "ros-drivers-velodyne/VLP16_hires_db.yaml"},
                        Pair{Model::kVlp32c, "ros-drivers-velodyne/VeloView-VLP-32C.yaml"},
                        Pair{Model::kHdl32e, "ros-drivers-velodyne/32db.yaml"},
                        Pair{Model::kVls128, "ros-drivers-velodyne/VLS128.yaml"}}) {
    const auto path = cal(p.file);
    if (!std::filesystem::exists(path)) GTEST_SKIP() << "shared data not found: " << path;
    const auto builtin = vd::default_calibration(p.model);
    const auto file = vd::load_calibration(path);
    ASSERT_EQ(builtin.lasers.size(), file.lasers.size()) << p.file;
    EXPECT_NO_THROW(vd::validate_calibration(builtin, p.model));
    for (std::size_t i = 0; i < file.lasers.size(); ++i) {
      EXPECT_EQ(builtin.lasers[i].rot_correction_rad, file.lasers[i].rot_correction_rad);
      EXPECT_EQ(builtin.lasers[i].vert_correction_rad, file.lasers[i].vert_correction_rad);
      EXPECT_EQ(builtin.lasers[i].vert_offset_m, file.lasers[i].vert_offset_m);
    }
  }
  // lidar-drivers.md 1.3: VLP-16 laser 0 is -15°, laser 1 +1°; VLS-128 rot_correction repeats.
  const auto vlp16 = vd::default_calibration(Model::kVlp16);
  EXPECT_NEAR(vlp16.lasers[0].vert_correction_rad, -15 * kDeg, 1e-9);
  EXPECT_NEAR(vlp16.lasers[1].vert_correction_rad, 1 * kDeg, 1e-9);
  EXPECT_THROW((void)vd::default_calibration(Model::kHdl64eS2), std::runtime_error);
}

class VelodyneCalibrationErrors : public ::testing::Test {
 protected:
  std::filesystem::path write(const std::string& name, const std::string& text) {
    const auto p = std::filesystem::path(::testing::TempDir()) / ("ldn_velodyne_" + name);
    std::ofstream(p) << text;
    return p;
  }
  void expect_error(const std::filesystem::path& p, const std::string& fragment,
                    std::uint32_t lasers = 0) {
    try {
      (void)vd::load_calibration(p, lasers);
      ADD_FAILURE() << "no error for " << p;
    } catch (const std::runtime_error& e) {
      const std::string what = e.what();
      EXPECT_NE(what.find(p.filename().string()), std::string::npos) << what;
      EXPECT_NE(what.find(fragment), std::string::npos) << what;
    }
  }
};

TEST_F(VelodyneCalibrationErrors, MalformedFilesNameFileAndProblem) {
  expect_error("/nonexistent/cal.yaml", "does not exist");
  expect_error(write("empty.yaml", "  \n"), "empty");
  expect_error(write("bad.yaml", "lasers: [ {laser_id: 0, vert_correction: 0.1"), "parse");
  expect_error(write("nolasers.yaml", "distance_resolution: 0.002\n"), "lasers");
  expect_error(write("dup.yaml",
                     "lasers:\n- {laser_id: 0, vert_correction: 0.1}\n"
                     "- {laser_id: 0, vert_correction: 0.2}\n"),
               "duplicate laser_id 0");
  expect_error(write("range.yaml", "lasers:\n- {laser_id: 5, vert_correction: 0.1}\n"),
               "out of range");
  expect_error(write("nan.yaml", "lasers:\n- {laser_id: 0, vert_correction: abc}\n"),
               "not a number");
  expect_error(write("novert.yaml", "lasers:\n- {laser_id: 0, rot_correction: 0.0}\n"),
               "vert_correction");
  expect_error(write("count.yaml",
                     "num_lasers: 2\nlasers:\n- {laser_id: 0, vert_correction: 0.1}\n"),
               "num_lasers");
  expect_error(write("bad.xml", "<boost_serialization><DB><points_>"), "XML");
  expect_error(write("nodb.xml", "<boost_serialization></boost_serialization>"), "DB");
  expect_error(write("nopoints.xml",
                     "<boost_serialization><DB><distLSB_>0.2</distLSB_></DB>"
                     "</boost_serialization>"),
               "points_");
  expect_error(write("short.xml",
                     "<boost_serialization><DB><points_><item><px><id_>0</id_>"
                     "<rotCorrection_>0</rotCorrection_><vertCorrection_>1</vertCorrection_>"
                     "<distCorrection_>0</distCorrection_><distCorrectionX_>0</distCorrectionX_>"
                     "<distCorrectionY_>0</distCorrectionY_>"
                     "<vertOffsetCorrection_>0</vertOffsetCorrection_>"
                     "<horizOffsetCorrection_>0</horizOffsetCorrection_>"
                     "<focalDistance_>0</focalDistance_><focalSlope_>0</focalSlope_>"
                     "</px></item></points_></DB></boost_serialization>"),
               "16 lasers", 16);
}

// One db.xml point whose fields can be replaced, for the value checks below.
std::string xml_point(const std::string& id, const std::string& rot = "0",
                      const std::string& dist = "0", const std::string& dist_x = "0") {
  return "<item><px><id_>" + id + "</id_><rotCorrection_>" + rot +
         "</rotCorrection_><vertCorrection_>1</vertCorrection_><distCorrection_>" + dist +
         "</distCorrection_><distCorrectionX_>" + dist_x +
         "</distCorrectionX_><distCorrectionY_>0</distCorrectionY_>"
         "<vertOffsetCorrection_>0</vertOffsetCorrection_>"
         "<horizOffsetCorrection_>0</horizOffsetCorrection_>"
         "<focalDistance_>0</focalDistance_><focalSlope_>0</focalSlope_></px></item>";
}

std::string db_xml(const std::string& points) {
  return "<boost_serialization><DB><points_>" + points + "</points_></DB></boost_serialization>";
}

TEST_F(VelodyneCalibrationErrors, DeeplyNestedXmlIsRefusedInsteadOfOverflowingTheStack) {
  constexpr int kLevels = 1'000'000;
  std::string text = "<boost_serialization><DB>";
  text.reserve(text.size() + kLevels * 7 + 64);
  for (int i = 0; i < kLevels; ++i) text += "<a>";
  for (int i = 0; i < kLevels; ++i) text += "</a>";
  text += "</DB></boost_serialization>";
  expect_error(write("deep.xml", text), "nested deeper than");
}

TEST_F(VelodyneCalibrationErrors, XmlLaserIdOutsideAnyLaserCountNamesTheValue) {
  expect_error(write("id_huge.xml", db_xml(xml_point("1e30"))), "<id_> = 1e+30");
  expect_error(write("id_negative.xml", db_xml(xml_point("-1"))), "<id_> = -1");
  expect_error(write("id_fraction.xml", db_xml(xml_point("0.5"))), "<id_> = 0.5");
}

TEST_F(VelodyneCalibrationErrors, ImpossibleCorrectionsNameKeyAndValue) {
  expect_error(write("dist_huge.yaml",
                     "lasers:\n- {laser_id: 0, vert_correction: 0.1, dist_correction: 1e308}\n"),
               "'dist_correction' = 1e+308");
  expect_error(write("two_point.yaml",
                     "lasers:\n- {laser_id: 0, vert_correction: 0.1, dist_correction_x: 250,"
                     " dist_correction_y: 0.1}\n"),
               "'dist_correction_x' = 250");
  expect_error(write("vert_degrees.yaml", "lasers:\n- {laser_id: 0, vert_correction: 999}\n"),
               "'vert_correction' = 999");
  expect_error(write("intensity.yaml",
                     "lasers:\n- {laser_id: 0, vert_correction: 0.1, max_intensity: 1000}\n"),
               "'max_intensity' = 1000");
  expect_error(write("dist_huge.xml", db_xml(xml_point("0", "0", "1e308"))),
               "<distCorrection_> = 1e+308");
  expect_error(write("two_point.xml", db_xml(xml_point("0", "0", "0", "-90000"))),
               "<distCorrectionX_> = -90000");
  expect_error(write("rot_range.xml", db_xml(xml_point("0", "720"))), "<rotCorrection_> = 720");
}

TEST_F(VelodyneCalibrationErrors, NumbersInHexOrWithTrailingTextAreRefused) {
  expect_error(write("rot_hex.xml", db_xml(xml_point("0", "0x1p3"))),
               "<rotCorrection_> '0x1p3' is not a number");
  expect_error(write("rot_trailing.xml", db_xml(xml_point("0", "1.5deg"))),
               "<rotCorrection_> '1.5deg' is not a number");
  expect_error(write("id_trailing.xml", db_xml(xml_point("0x0"))), "<id_> '0x0' is not a number");
  expect_error(write("rot_hex.yaml", "lasers:\n- {laser_id: 0, vert_correction: 0x10}\n"),
               "'vert_correction' '0x10' is not a number");
  // Surrounding white space is how XML files are often indented: still a number.
  const auto spaced = write("spaced.xml", db_xml(xml_point(" 0 ", "\n  1.5\n")));
  EXPECT_NEAR(vd::load_calibration(spaced).lasers[0].rot_correction_rad, 1.5 * kDeg, 1e-12);
}

TEST(VelodyneCalibration, ValidationRejectsWrongCountsAndUnits) {
  vd::Calibration c = vd::default_calibration(Model::kVlp16);
  EXPECT_THROW(vd::validate_calibration(c, Model::kHdl32e), std::runtime_error);
  c.lasers[3].vert_correction_rad = 15.0;  // degrees where radians belong
  EXPECT_THROW(vd::validate_calibration(c, Model::kVlp16), std::runtime_error);
  c = vd::default_calibration(Model::kVlp16);
  c.lasers[2].vert_offset_m = 11.2;  // millimetres where metres belong
  EXPECT_THROW(vd::validate_calibration(c, Model::kVlp16), std::runtime_error);
  c = vd::default_calibration(Model::kVlp16);
  c.lasers[5].dist_correction_y_m = 1e30;  // two-point corrections are checked too
  try {
    vd::validate_calibration(c, Model::kVlp16);
    ADD_FAILURE() << "accepted";
  } catch (const std::runtime_error& e) {
    EXPECT_NE(std::string(e.what()).find("laser 5: 'dist_correction_y' = 1e+30"), std::string::npos)
        << e.what();
  }
}

}  // namespace
}  // namespace ldn::test::velodyne
