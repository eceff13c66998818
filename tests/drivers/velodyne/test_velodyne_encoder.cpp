// Encoder -> decoder round trips for every model, including HDL-64E S2/S3 from real per-unit
// calibrations (no real HDL-64E capture exists: these are the HDL-64E tests).
#include <gtest/gtest.h>

#include <optional>

#include "common/test_data.hpp"
#include "ldn/drivers/velodyne/encoder.hpp"
#include "velodyne_test_util.hpp"

namespace ldn::test::velodyne {
namespace {

namespace vd = drivers::velodyne;
using core::RangeImage;
using core::ReturnType;
using vd::Model;
using vd::ReturnMode;

struct RoundTripCase {
  Model model;
  ReturnMode mode;
  const char* calibration;  ///< below the shared data, or nullptr for the built-in table
  double rpm;
};

std::string case_name(const ::testing::TestParamInfo<RoundTripCase>& info) {
  std::string n = std::string(vd::model_name(info.param.model)) + "_" +
                  vd::return_mode_name(info.param.mode) + "_" +
                  std::to_string(static_cast<int>(info.param.rpm)) +
                  (info.param.calibration ? "_cal" + std::to_string(info.index) : "");
  for (char& c : n) {
    if (c == '-') c = '_';
  }
  return n;
}

/// A synthetic scene in the encoder's grid: ranges on a smooth pattern, some holes.
RangeImage synthetic_scene(const core::RangeImageGeometry& g, bool dual) {
  RangeImage img(g);
  for (std::uint32_t r = 0; r < g.rows; ++r) {
    for (std::uint32_t c = 0; c < g.cols; ++c) {
      if ((r * 31 + c * 7) % 23 == 0) continue;  // no return
      const float range = 2.0f + static_cast<float>((r * 37 + c * 11) % 6000) * 0.01f;
      const auto inten = static_cast<float>((r * 13 + c * 5) % 256);
      const std::size_t p0 = img.index(0, r, c);
      img.set_pixel(p0, range, 0, 0, 0, inten, ReturnType::kStrongest, 0);
      if (dual) {
        if ((r + c) % 3 == 0) {
          img.return_type[p0] = ReturnType::kBoth;
        } else {
          img.set_pixel(img.index(1, r, c), range + 5.0f, 0, 0, 0, inten * 0.5f, ReturnType::kLast,
                        0);
        }
      }
    }
  }
  return img;
}

struct Decoded {
  std::vector<RangeImage> frames;
  std::unique_ptr<vd::VelodyneDecoder> decoder;
};

Decoded decode(const std::vector<vd::EncodedPacket>& packets, const vd::DecoderConfig& cfg,
               Model model, ReturnMode mode, double rpm) {
  Decoded d;
  d.decoder = std::make_unique<vd::VelodyneDecoder>(cfg, model, mode, rpm);
  drivers::FrameCollector sink;
  for (const auto& p : packets) {
    EXPECT_EQ(d.decoder->feed(p.bytes, p.time_ns, sink), drivers::PacketStatus::kOk);
  }
  d.decoder->flush(sink);
  d.frames = std::move(sink.frames);
  return d;
}

const RangeImage* fullest(const std::vector<RangeImage>& frames) {
  const RangeImage* best = nullptr;
  for (const auto& f : frames) {
    if (!best || f.count_valid() > best->count_valid()) best = &f;
  }
  return best;
}

class VelodyneRoundTrip : public ::testing::TestWithParam<RoundTripCase> {};

TEST_P(VelodyneRoundTrip, EncodeDecodeReproducesTheFrame) {
  const RoundTripCase& c = GetParam();
  vd::EncoderConfig ec;
  ec.model = c.model;
  ec.return_mode = c.mode;
  ec.rpm = c.rpm;
  ec.cut_angle_deg = 30.0;
  ec.start_time_ns = 1'700'000'000'000'000'000LL;
  vd::DecoderConfig dc;
  dc.min_range_m = 0.0f;
  if (c.calibration) {
    const auto path = shared_data(c.calibration);
    LDN_REQUIRE_SHARED_DATA(path);
    ec.calibration = vd::load_calibration(path, vd::laser_count(c.model));
    dc.calibration = path;
  }
  vd::Encoder encoder(ec);
  const vd::DecoderConfig grid = encoder.decoder_config();
  dc.rpm = grid.rpm;
  dc.cut_angle_deg = grid.cut_angle_deg;
  dc.columns = grid.columns;
  const bool dual = c.mode == ReturnMode::kDual;
  const RangeImage scene = synthetic_scene(encoder.geometry(), dual);
  const auto packets = encoder.encode_frames(std::span(&scene, 1));
  for (const auto& p : packets) {
    // The wire format itself: size, model and return mode as the model writes them.
    const auto m = vd::detect_model(p.bytes);
    ASSERT_TRUE(m.has_value());
    EXPECT_EQ(vd::requires_calibration(*m), vd::requires_calibration(c.model));
    if (!vd::requires_calibration(c.model)) {
      EXPECT_EQ(*m, c.model);
    }
    EXPECT_EQ(vd::detect_return_mode(p.bytes, *m), c.mode);
  }
  const Decoded first = decode(packets, dc, c.model, c.mode, c.rpm);
  const RangeImage* img1 = fullest(first.frames);
  ASSERT_NE(img1, nullptr);
  EXPECT_EQ(img1->geometry(), encoder.geometry());
  EXPECT_TRUE(img1->info.complete);
  EXPECT_EQ(first.decoder->stats().packets_lost, 0u);
  // Ranges come back on the distance grid, in the same pixels.
  const double unit = vd::distance_resolution_m(c.model);
  std::size_t same = 0, total = 0;
  for (std::size_t i = 0; i < img1->range_m.size(); ++i) {
    if (!img1->valid(i)) continue;
    ++total;
    if (std::abs(img1->range_m[i] - scene.range_m[i]) <= 0.5 * unit + 1e-5) ++same;
  }
  ASSERT_GT(total, scene.count_valid() * 9 / 10);
  EXPECT_GE(same, total * 99 / 100);
  // One more trip: the decoded frame is a fixed point, bit for bit.
  vd::Encoder again(ec);
  const auto packets2 = again.encode_frames(std::span(img1, 1));
  ASSERT_EQ(packets2.size(), packets.size());
  const Decoded second = decode(packets2, dc, c.model, c.mode, c.rpm);
  const RangeImage* img2 = fullest(second.frames);
  ASSERT_NE(img2, nullptr);
  EXPECT_EQ(img2->range_m, img1->range_m);
  EXPECT_EQ(img2->x_m, img1->x_m);
  EXPECT_EQ(img2->y_m, img1->y_m);
  EXPECT_EQ(img2->z_m, img1->z_m);
  EXPECT_EQ(img2->intensity, img1->intensity);
  EXPECT_EQ(img2->return_type, img1->return_type);
  EXPECT_EQ(img2->time_offset_ns, img1->time_offset_ns);
  EXPECT_EQ(img2->info.start_time_ns, img1->info.start_time_ns);
  if (dual) {
    std::size_t both = 0, last = 0;
    for (std::size_t i = 0; i < img1->return_type.size(); ++i) {
      both += img1->return_type[i] == ReturnType::kBoth ? 1 : 0;
      last += img1->return_type[i] == ReturnType::kLast ? 1 : 0;
    }
    EXPECT_GT(both, 0u);
    EXPECT_GT(last, 0u);
  }
}

INSTANTIATE_TEST_SUITE_P(
    AllModels, VelodyneRoundTrip,
    ::testing::Values(
        RoundTripCase{Model::kVlp16, ReturnMode::kStrongest, nullptr, 600},
        RoundTripCase{Model::kVlp16, ReturnMode::kDual, nullptr, 600},
        RoundTripCase{Model::kVlp16HiRes, ReturnMode::kLast, nullptr, 1200},
        RoundTripCase{Model::kVlp32c, ReturnMode::kStrongest, nullptr, 600},
        RoundTripCase{Model::kVlp32c, ReturnMode::kDual, nullptr, 900},
        RoundTripCase{Model::kHdl32e, ReturnMode::kStrongest, nullptr, 600},
        RoundTripCase{Model::kHdl32e, ReturnMode::kDual, nullptr, 300},
        RoundTripCase{Model::kVls128, ReturnMode::kStrongest, nullptr, 600},
        RoundTripCase{Model::kVls128, ReturnMode::kDual, nullptr, 600},
        RoundTripCase{Model::kHdl64eS2, ReturnMode::kStrongest,
                      "velodyne/calibration/ros-drivers-velodyne/64e_s2.1-sztaki.xml", 600},
        RoundTripCase{Model::kHdl64eS2, ReturnMode::kDual,
                      "velodyne/calibration/ros-drivers-velodyne/64e_s2.1-sztaki.yaml", 600},
        RoundTripCase{Model::kHdl64eS3, ReturnMode::kStrongest,
                      "velodyne/calibration/ros-drivers-velodyne/64e_s3-xiesc.yaml", 600},
        RoundTripCase{Model::kHdl64eS3, ReturnMode::kDual,
                      "velodyne/calibration/valgur-velodyne_decoder/HDL-64E_S3-VeloView.yml", 900},
        RoundTripCase{Model::kHdl64eS3, ReturnMode::kStrongest,
                      "velodyne/calibration/nebula/HDL64e_s3.yaml", 1200}),
    case_name);

TEST(VelodyneEncoder, Hdl64eUsesTheTwoPointAndIntensityCorrections) {
  const auto path = shared_data("velodyne/calibration/ros-drivers-velodyne/64e_s3-xiesc.yaml");
  LDN_REQUIRE_SHARED_DATA(path);
  vd::EncoderConfig ec;
  ec.model = Model::kHdl64eS3;
  ec.calibration = vd::load_calibration(path, 64);
  vd::Encoder enc(ec);
  vd::RawFirings raw;
  raw.cycles = 1200;
  raw.distance.assign(raw.cycles * 64, 5000);  // 10 m + dist_correction
  raw.intensity.assign(raw.cycles * 64, 100);
  const auto packets = enc.encode_firings(raw);
  EXPECT_EQ(packets.size(), 200u);
  vd::DecoderConfig dc = enc.decoder_config();
  dc.calibration = path;
  const Decoded d = decode(packets, dc, Model::kHdl64eS3, ReturnMode::kStrongest, 600);
  ASSERT_FALSE(d.frames.empty());
  const auto& cal = d.decoder->calibration();
  const RangeImage& f = *fullest(d.frames);
  bool saw_intensity_change = false;
  for (std::uint32_t laser = 0; laser < 64; ++laser) {
    const std::uint32_t row = d.decoder->row_of_laser(laser);
    for (std::uint32_t col = 0; col < f.cols(); ++col) {
      const std::size_t i = f.index(0, row, col);
      if (!f.valid(i)) continue;
      // range = raw * 2 mm + dist_correction; xyz include the two-point correction, so |xyz|
      // differs from range by the offsets and that correction only (a few cm).
      EXPECT_NEAR(f.range_m[i], 10.0 + cal.lasers[laser].dist_correction_m, 1e-4);
      saw_intensity_change |= f.intensity[i] != 100.0f;
      EXPECT_GE(f.intensity[i], cal.lasers[laser].min_intensity);
      EXPECT_LE(f.intensity[i], cal.lasers[laser].max_intensity);
      break;
    }
  }
  EXPECT_TRUE(saw_intensity_change);
}

TEST(VelodyneEncoder, PerPixelTimeFollowsTheVlp16FiringTable) {
  vd::EncoderConfig ec;
  ec.model = Model::kVlp16;
  ec.start_time_ns = 1'700'000'000'000'000'000LL;
  vd::Encoder enc(ec);
  vd::RawFirings raw;
  raw.cycles = 4000;
  raw.distance.assign(raw.cycles * 16, 2500);
  raw.intensity.assign(raw.cycles * 16, 7);
  const auto packets = enc.encode_firings(raw);
  vd::DecoderConfig dc = enc.decoder_config();
  const Decoded d = decode(packets, dc, Model::kVlp16, ReturnMode::kStrongest, 600);
  const RangeImage& f = *fullest(d.frames);
  // Laser 15 fires 15 x 2.304 µs after laser 0 of the same sequence; destaggering puts it in
  // the column of its own azimuth, so in one column it is either from the same sequence or,
  // 34.56 µs being more than half a sequence, from the previous one (55.296 µs earlier).
  const std::uint32_t r0 = d.decoder->row_of_laser(0), r15 = d.decoder->row_of_laser(15);
  std::size_t ok = 0, n = 0;
  for (std::uint32_t col = 0; col < f.cols(); ++col) {
    const std::size_t a = f.index(0, r0, col), b = f.index(0, r15, col);
    if (!f.valid(a) || !f.valid(b)) continue;
    ++n;
    const auto dt = static_cast<std::int64_t>(f.time_offset_ns[b]) - f.time_offset_ns[a];
    ok += (std::abs(dt - 34560) <= 1 || std::abs(dt - (34560 - 55296)) <= 1) ? 1 : 0;
  }
  EXPECT_GT(n, 1700u);
  EXPECT_GE(ok, n * 98 / 100);  // the rest: returns displaced one column by jitter
  EXPECT_NEAR(static_cast<double>(f.info.end_time_ns - f.info.start_time_ns), 0.1e9, 0.001e9);
}

TEST(VelodyneEncoder, FramesStayContinuousAcrossTheTopOfTheHour) {
  vd::EncoderConfig ec;
  ec.model = Model::kHdl32e;
  const std::int64_t hour = 3'600'000'000'000LL;
  ec.start_time_ns = 1'700'000'000LL / 3600 * hour + hour - 150'000'000;  // 0.15 s before
  vd::Encoder enc(ec);
  vd::RawFirings raw;
  raw.cycles = 9000;  // about 0.41 s
  raw.distance.assign(raw.cycles * 32, 3000);
  raw.intensity.assign(raw.cycles * 32, 1);
  const auto packets = enc.encode_firings(raw);
  const Decoded d =
      decode(packets, enc.decoder_config(), Model::kHdl32e, ReturnMode::kStrongest, 600);
  ASSERT_GE(d.frames.size(), 4u);
  for (std::size_t k = 1; k < d.frames.size(); ++k) {
    const auto gap = d.frames[k].info.start_time_ns - d.frames[k - 1].info.end_time_ns;
    EXPECT_GE(gap, 0);
    EXPECT_LT(gap, 1'000'000);
  }
  EXPECT_GE(d.frames.front().info.start_time_ns, ec.start_time_ns);
  EXPECT_LE(d.frames.back().info.end_time_ns, ec.start_time_ns + 500'000'000);
  EXPECT_EQ(d.decoder->stats().packets_stale, 0u);
}

}  // namespace
}  // namespace ldn::test::velodyne
