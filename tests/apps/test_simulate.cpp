// The bundled simulated captures (VLP-32C, HDL-64E, OS-1-64): reproducible from their commands,
// and their label sidecars match what the decoders make of the packets, pixel for pixel.

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <limits>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "apps/cli_runner.hpp"
#include "common/test_data.hpp"
#include "ldn/core/dataset/kitti.hpp"
#include "ldn/core/dataset/label_sidecar.hpp"
#include "ldn/core/dataset/snow_statistics.hpp"
#include "ldn/core/nn/projection.hpp"
#include "ldn/drivers/frame_collector.hpp"
#include "ldn/drivers/io/pcap.hpp"
#include "ldn/drivers/ouster/metadata.hpp"
#include "ldn/drivers/stream_router.hpp"

namespace {

std::vector<char> read_bytes(const std::filesystem::path& path) {
  std::ifstream in(path, std::ios::binary);
  return {std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>()};
}

/// Collects the complete frames the decoders release.
ldn::drivers::FrameCollector complete_frames() {
  ldn::drivers::FrameCollector collector;
  collector.complete_only = true;
  return collector;
}

/// A bundled capture, the command that made it and what decodes it.
struct BundledCapture {
  std::string file;             ///< under pcaps/
  std::string options;          ///< simulate options besides --out and --pcap
  std::string model;            ///< the decoder's sensor model
  std::string info_options;     ///< what `info` needs besides the capture
  float range_unit_m = 0.002f;  ///< the sensor's distance resolution
};

const BundledCapture kVlp32c{"snowy_vlp32c.pcap",
                             "--sensor VLP-32C --frames 6 --seed 7 --snowfall-rate 2.0 --speed 8",
                             "VLP-32C", "", 0.004f};
const BundledCapture kHdl64e{
    "snowy_hdl64e.pcap",
    "--sensor HDL-64E --calibration '" +
        ldn::test::source_file("config/calibration/hdl64e-ideal.yaml").string() +
        "' --frames 6 --seed 11 --snowfall-rate 2.0 --speed 8",
    "HDL-64E-S3",
    "--calibration '" + ldn::test::source_file("config/calibration/hdl64e-ideal.yaml").string() +
        "'"};
// The Ouster metadata sits beside the capture (snowy_os1-64.json), where info looks for it.
const BundledCapture kOs1_64{"snowy_os1-64.pcap",
                             "--sensor OS-1-64 --frames 6 --seed 13 --snowfall-rate 2.0 --speed 8",
                             "OS-1-64", "", 0.001f};

std::filesystem::path capture_path(const BundledCapture& capture) {
  return ldn::test::source_file("pcaps/" + capture.file);
}

/// Router options that decode `capture` written at `path` (its metadata beside it).
ldn::drivers::RouterOptions router_options(const BundledCapture& capture,
                                           const std::filesystem::path& path) {
  ldn::drivers::RouterOptions options;
  if (capture.model == "HDL-64E-S3") {
    options.calibration = ldn::test::source_file("config/calibration/hdl64e-ideal.yaml");
  }
  if (capture.model == "OS-1-64") {
    options.metadata = {std::filesystem::path(path).replace_extension(".json")};
  }
  return options;
}

void expect_sidecar_matches_decoded_pixels(const BundledCapture& capture) {
  const std::filesystem::path path = capture_path(capture);
  const auto sidecar = ldn::core::dataset::read_label_sidecar(path.string() + ".labels");
  ASSERT_EQ(sidecar.frames.size(), 6u);

  ldn::drivers::StreamRouter router(router_options(capture, path));
  ldn::drivers::FrameCollector sink = complete_frames();
  ldn::drivers::io::PcapReader reader(path);
  ldn::drivers::io::UdpPacket packet;
  while (reader.next(packet)) router.route(packet, sink);
  router.flush(sink);
  ASSERT_EQ(router.sensors().size(), 1u);
  EXPECT_EQ(router.sensors()[0].decoder->sensor().model, capture.model);
  ASSERT_EQ(sink.frames.size(), sidecar.frames.size());

  std::size_t snow = 0;
  for (std::uint32_t f = 0; f < sidecar.frames.size(); ++f) {
    const auto& image = sink.frames[f];
    ASSERT_EQ(image.rows(), sidecar.rows);
    ASSERT_EQ(image.cols(), sidecar.cols);
    std::size_t decoded_only = 0, simulated_only = 0;
    for (std::size_t p = 0; p < image.geometry().pixels_per_layer(); ++p) {
      const std::uint8_t label = sidecar.frame(f)[p];
      decoded_only += image.valid(p) && label == 0;
      simulated_only += !image.valid(p) && label != 0;
      snow += label == 2;
    }
    // Every decoded return is labelled; a labelled pixel is always a decoded return.
    EXPECT_EQ(decoded_only, 0u) << "frame " << f;
    EXPECT_EQ(simulated_only, 0u) << "frame " << f;
  }
  EXPECT_GT(snow, 1000u);  // 2 mm/h: a few percent of the points are snow
}

// How far a regenerated capture is from the bundled one. The simulation is floating point, and
// its last bits depend on the compiler's flags (optimisation level, sanitizers, FMA contraction
// on another -march): a range can round to the neighbouring distance unit, an intensity to the
// neighbouring level, a ray that grazes an edge can hit or miss. Everything else, which is
// what shows that the command made this capture, must be the same: the datagrams (count,
// sizes, addresses, times), the frames (count, packets, completeness), every return and its
// label. Another seed, or another scene, differs in thousands of pixels and labels.
struct CaptureDifference {
  std::size_t datagrams = 0;            ///< in the bundled capture
  std::size_t datagram_mismatches = 0;  ///< size, addresses or time (beyond 1 us) differ
  std::size_t frames = 0;
  std::size_t frame_mismatches = 0;      ///< geometry, packets or completeness differ
  std::size_t returns = 0;               ///< valid pixels of the bundled capture
  std::size_t presence_mismatches = 0;   ///< a return in one capture only
  std::size_t range_steps = 0;           ///< same return, range one distance unit apart
  std::size_t range_mismatches = 0;      ///< same return, range further apart
  std::size_t intensity_mismatches = 0;  ///< more than one level apart
  std::size_t labels = 0;                ///< labelled pixels of the bundled sidecar
  std::size_t label_mismatches = 0;
  bool metadata_same = true;  ///< Ouster metadata JSON, numbers within 1e-9
};

struct Datagram {
  std::size_t size;
  std::int64_t time_ns;
  std::uint32_t src_ip;
  std::uint16_t dst_port;
};

std::vector<Datagram> datagrams_of(const std::filesystem::path& pcap) {
  std::vector<Datagram> out;
  ldn::drivers::io::PcapReader reader(pcap);
  ldn::drivers::io::UdpPacket packet;
  while (reader.next(packet)) {
    out.push_back({packet.payload.size(), packet.timestamp_ns, packet.src_ip, packet.dst_port});
  }
  return out;
}

std::vector<ldn::core::RangeImage> all_frames(const BundledCapture& capture,
                                              const std::filesystem::path& pcap) {
  ldn::drivers::StreamRouter router(router_options(capture, pcap));
  ldn::drivers::FrameCollector sink;
  ldn::drivers::io::PcapReader reader(pcap);
  ldn::drivers::io::UdpPacket packet;
  while (reader.next(packet)) router.route(packet, sink);
  router.flush(sink);
  return std::move(sink.frames);
}

bool json_close(const nlohmann::json& a, const nlohmann::json& b) {
  if (a.is_number() && b.is_number()) {
    const double x = a.get<double>();
    const double y = b.get<double>();
    return std::abs(x - y) <= 1e-9 * std::max({1.0, std::abs(x), std::abs(y)});
  }
  if (a.type() != b.type() || a.size() != b.size()) return false;
  if (a.is_object()) {
    for (auto it = a.begin(); it != a.end(); ++it) {
      if (!b.contains(it.key()) || !json_close(it.value(), b[it.key()])) return false;
    }
    return true;
  }
  if (a.is_array()) {
    for (std::size_t i = 0; i < a.size(); ++i) {
      if (!json_close(a[i], b[i])) return false;
    }
    return true;
  }
  return a == b;
}

CaptureDifference compare_captures(const BundledCapture& capture,
                                   const std::filesystem::path& bundled,
                                   const std::filesystem::path& regenerated) {
  CaptureDifference d;
  const auto da = datagrams_of(bundled);
  const auto db = datagrams_of(regenerated);
  d.datagrams = da.size();
  d.datagram_mismatches = da.size() > db.size() ? da.size() - db.size() : db.size() - da.size();
  for (std::size_t i = 0; i < std::min(da.size(), db.size()); ++i) {
    const bool same = da[i].size == db[i].size && da[i].src_ip == db[i].src_ip &&
                      da[i].dst_port == db[i].dst_port &&
                      std::abs(da[i].time_ns - db[i].time_ns) <= 1000;
    d.datagram_mismatches += same ? 0 : 1;
  }

  const auto fa = all_frames(capture, bundled);
  const auto fb = all_frames(capture, regenerated);
  d.frames = fa.size();
  d.frame_mismatches = fa.size() > fb.size() ? fa.size() - fb.size() : fb.size() - fa.size();
  const float unit = capture.range_unit_m;
  for (std::size_t k = 0; k < std::min(fa.size(), fb.size()); ++k) {
    const auto& a = fa[k];
    const auto& b = fb[k];
    if (a.geometry() != b.geometry() || a.info.packets_received != b.info.packets_received ||
        a.info.complete != b.info.complete) {
      ++d.frame_mismatches;
      continue;
    }
    for (std::size_t i = 0; i < a.range_m.size(); ++i) {
      d.returns += a.valid(i) ? 1 : 0;
      if (a.valid(i) != b.valid(i)) {
        ++d.presence_mismatches;
        continue;
      }
      if (!a.valid(i)) continue;
      const float dr = std::abs(a.range_m[i] - b.range_m[i]);
      if (dr > 1.5f * unit) {
        ++d.range_mismatches;
      } else if (dr > 0.5f * unit) {
        ++d.range_steps;
      }
      if (std::abs(a.intensity[i] - b.intensity[i]) > 1.0f) ++d.intensity_mismatches;
    }
  }

  const auto la = ldn::core::dataset::read_label_sidecar(bundled.string() + ".labels");
  const auto lb = ldn::core::dataset::read_label_sidecar(regenerated.string() + ".labels");
  if (la.rows != lb.rows || la.cols != lb.cols || la.frames.size() != lb.frames.size()) {
    d.label_mismatches = std::numeric_limits<std::size_t>::max();
  } else {
    for (std::size_t f = 0; f < la.frames.size(); ++f) {
      for (std::size_t p = 0; p < la.frames[f].size(); ++p) {
        d.labels += la.frames[f][p] != 0 ? 1 : 0;
        d.label_mismatches += la.frames[f][p] != lb.frames[f][p] ? 1 : 0;
      }
    }
  }
  const auto ma = std::filesystem::path(bundled).replace_extension(".json");
  if (std::filesystem::exists(ma)) {
    const auto mb = std::filesystem::path(regenerated).replace_extension(".json");
    std::ifstream ia(ma), ib(mb);
    d.metadata_same = ib.good() && json_close(nlohmann::json::parse(ia), nlohmann::json::parse(ib));
  }
  return d;
}

/// Runs `simulate` with the capture's options into a fresh folder; returns the pcap path.
std::filesystem::path simulate_capture(const BundledCapture& capture,
                                       const std::filesystem::path& dir) {
  std::filesystem::remove_all(dir);
  std::filesystem::create_directories(dir);
  const auto pcap = dir / capture.file;
  const std::string command = std::string(LDN_CLI_PATH) + " simulate " + capture.options +
                              " --out '" + dir.string() + "' --pcap '" + pcap.string() +
                              "' > /dev/null";
  EXPECT_EQ(std::system(command.c_str()), 0) << command;
  return pcap;
}

// The bundled capture is what its command makes, up to the last bits of floating point, which
// depend on the compiler's flags (the bundled captures were written by the default Release
// build; a sanitizer or -march=native build rounds a few values differently): at most 0.1 % of
// the returns or labels may differ, and a range by one distance unit at most in 1 %.
void expect_capture_reproducible(const BundledCapture& capture) {
  const auto dir = std::filesystem::temp_directory_path() / ("ldn_simulate_repro_" + capture.file);
  const auto pcap = simulate_capture(capture, dir);
  const std::filesystem::path bundled = capture_path(capture);
  const CaptureDifference d = compare_captures(capture, bundled, pcap);
  std::printf(
      "[ repro    ] %s: %zu datagrams (%zu differ), %zu frames (%zu differ), %zu returns: "
      "%zu present in one only, %zu one unit apart, %zu further, %zu intensities; "
      "%zu labels, %zu differ\n",
      capture.file.c_str(), d.datagrams, d.datagram_mismatches, d.frames, d.frame_mismatches,
      d.returns, d.presence_mismatches, d.range_steps, d.range_mismatches, d.intensity_mismatches,
      d.labels, d.label_mismatches);
  EXPECT_GT(d.datagrams, 0u);
  EXPECT_EQ(d.datagram_mismatches, 0u);
  EXPECT_GE(d.frames, 6u);
  EXPECT_EQ(d.frame_mismatches, 0u);
  EXPECT_GT(d.returns, 100000u);
  EXPECT_LE(d.presence_mismatches, d.returns / 1000);
  EXPECT_LE(d.range_steps, d.returns / 100);
  EXPECT_EQ(d.range_mismatches, 0u);
  EXPECT_LE(d.intensity_mismatches, d.returns / 1000);
  EXPECT_GT(d.labels, 100000u);
  EXPECT_LE(d.label_mismatches, d.labels / 1000);
  EXPECT_TRUE(d.metadata_same);
  EXPECT_TRUE(std::filesystem::exists(dir / "sequences" / "00" / "velodyne" / "000005.bin"));
  EXPECT_TRUE(std::filesystem::exists(dir / "sequences" / "00" / "labels" / "000005.label"));
  std::filesystem::remove_all(dir);
}

void expect_info_reports_six_complete_frames(const BundledCapture& capture) {
  const Result r = run(
      "info '" + capture_path(capture).string() + "' " + capture.info_options + " --json", false);
  ASSERT_EQ(r.exit_code, 0) << r.out;
  const auto report = nlohmann::json::parse(r.out);
  ASSERT_EQ(report["sensors"].size(), 1u) << r.out;
  const auto& sensor = report["sensors"][0];
  EXPECT_EQ(sensor["model"], capture.model);
  EXPECT_EQ(sensor["address"], "192.168.1.201");
  EXPECT_EQ(sensor["frames_complete"], 6);
  EXPECT_EQ(sensor["packets_lost"], 0);
  EXPECT_TRUE(report["unrouted"].empty()) << r.out;
}

}  // namespace

TEST(SimulateCapture, SidecarLabelsMatchTheDecodedPixels) {
  expect_sidecar_matches_decoded_pixels(kVlp32c);
}

TEST(SimulateCapture, Hdl64eSidecarLabelsMatchTheDecodedPixels) {
  expect_sidecar_matches_decoded_pixels(kHdl64e);
}

TEST(SimulateCapture, OusterSidecarLabelsMatchTheDecodedPixels) {
  expect_sidecar_matches_decoded_pixels(kOs1_64);
}

TEST(SimulateCapture, BundledCaptureIsReproducible) { expect_capture_reproducible(kVlp32c); }

TEST(SimulateCapture, BundledHdl64eCaptureIsReproducible) { expect_capture_reproducible(kHdl64e); }

TEST(SimulateCapture, BundledOusterCaptureIsReproducible) { expect_capture_reproducible(kOs1_64); }

// The comparison still tells captures apart: the same command with another seed (other snow,
// the same street) is far outside what rounding explains.
TEST(SimulateCapture, ReproducibilityCheckRejectsAnotherSeed) {
  const auto dir = std::filesystem::temp_directory_path() / "ldn_simulate_repro_other_seed";
  BundledCapture other = kVlp32c;
  const std::size_t seed = other.options.find("--seed 7");
  ASSERT_NE(seed, std::string::npos);
  other.options.replace(seed, 8, "--seed 8");
  const auto pcap = simulate_capture(other, dir);
  const CaptureDifference d = compare_captures(kVlp32c, capture_path(kVlp32c), pcap);
  std::printf(
      "[ repro    ] seed 8 against seed 7: %zu of %zu returns present in one only, "
      "%zu of %zu labels differ\n",
      d.presence_mismatches, d.returns, d.label_mismatches, d.labels);
  EXPECT_GT(d.label_mismatches, 10 * (d.labels / 1000));
  std::filesystem::remove_all(dir);
}

TEST(SimulateCapture, InfoReportsSixCompleteFramesOfEveryBundledCapture) {
  for (const BundledCapture* capture : {&kVlp32c, &kHdl64e, &kOs1_64}) {
    SCOPED_TRACE(capture->file);
    expect_info_reports_six_complete_frames(*capture);
  }
}

TEST(SimulateCapture, CalibrationIsForHdl64eOnly) {
  const Result r = run("simulate --sensor VLP-32C --calibration '" +
                           ldn::test::source_file("config/calibration/hdl64e-ideal.yaml").string() +
                           "' --frames 1 --out /tmp/ldn_sim_bad",
                       true);
  EXPECT_NE(r.exit_code, 0);
  EXPECT_NE(r.out.find("HDL-64E"), std::string::npos) << r.out;
}

TEST(SimulateCapture, UnsupportedSensorIsAClearError) {
  const Result r = run("simulate --sensor HDL-99 --out /tmp/ldn_sim_bad", true);
  EXPECT_NE(r.exit_code, 0);
  const std::string& out = r.out;
  EXPECT_NE(out.find("HDL-99"), std::string::npos) << out;
}

// ---- sensors without packets, and dataset scenes ---------------------------------------------

namespace {

namespace dataset = ldn::core::dataset;

struct OutputFrame {
  std::vector<ldn::core::nn::Point> points;
  std::vector<std::uint32_t> labels;
};

OutputFrame read_output_frame(const std::filesystem::path& out, std::uint32_t frame) {
  const auto sequence = out / "sequences" / "00";
  const std::string stem = dataset::frame_stem(frame);
  dataset::Scan scan = dataset::read_scan(sequence / "velodyne" / (stem + ".bin"),
                                          sequence / "labels" / (stem + ".label"),
                                          dataset::Layout::kSemanticKitti);
  return {std::move(scan.points), std::move(scan.labels)};
}

std::size_t count_label(const OutputFrame& frame, std::uint32_t label) {
  return static_cast<std::size_t>(
      std::count_if(frame.labels.begin(), frame.labels.end(),
                    [label](std::uint32_t l) { return (l & 0xFFFFu) == label; }));
}

/// A small clean street in the SemanticKITTI layout: ground (40) and two walls (50), some
/// points labelled as falling snow (110) and accumulated snow (111), on the HDL-64E's rows.
std::filesystem::path write_tiny_dataset(const std::string& name, std::uint32_t frames) {
  const auto root = std::filesystem::temp_directory_path() / name;
  std::filesystem::remove_all(root);
  const auto sequence = root / "sequences" / "08";
  for (std::uint32_t f = 0; f < frames; ++f) {
    std::vector<ldn::core::nn::Point> points;
    std::vector<std::uint32_t> labels;
    for (int i = 0; i < 3000; ++i) {
      const double azimuth = 2.0 * M_PI * i / 3000.0 + 0.001 * f;
      const double distance = 5.0 + 35.0 * ((i * 7919) % 1000) / 1000.0;
      const bool wall = i % 3 == 0;
      const double x = distance * std::cos(azimuth), y = distance * std::sin(azimuth);
      const double z = wall ? 1.0 + 0.3 * (i % 7) : -1.7;
      std::uint32_t label = wall ? 50u : 40u;
      if (i % 50 == 0) label = 110u;
      if (i % 97 == 0) label = 111u | (3u << 16);
      points.push_back({static_cast<float>(x), static_cast<float>(y), static_cast<float>(z),
                        static_cast<float>(20 + i % 200)});
      labels.push_back(label);
    }
    dataset::write_scan(sequence, dataset::Layout::kSemanticKitti, f, points, labels);
  }
  return root;
}

}  // namespace

TEST(SimulateSensors, Hdl64eProceduralDatasetIsOnTheSnowyKittiGrid) {
  const auto out = std::filesystem::temp_directory_path() / "ldn_simulate_hdl64e";
  std::filesystem::remove_all(out);
  const Result r = run(
      "simulate --sensor HDL-64E --frames 2 --seed 3 --out '" + out.string() + "' --json", false);
  ASSERT_EQ(r.exit_code, 0) << r.out;
  const auto report = nlohmann::json::parse(r.out);
  EXPECT_EQ(report["rows"], 64);
  EXPECT_EQ(report["columns"], 2048);
  for (std::uint32_t f = 0; f < 2; ++f) {
    const OutputFrame frame = read_output_frame(out, f);
    ASSERT_GT(frame.points.size(), 10000u) << "frame " << f;
    const double snow_share =
        static_cast<double>(count_label(frame, 110)) / static_cast<double>(frame.points.size());
    EXPECT_GE(snow_share, 0.005) << "frame " << f;
    EXPECT_LE(snow_share, 0.15) << "frame " << f;
    // Every point lies in the projection's field of view, one point per pixel.
    ldn::core::nn::SphericalProjector projector({}, frame.points.size());
    ldn::core::RangeImage image;
    image.allocate({64, 2048, 1});
    std::vector<std::int32_t> pixel_of_point(frame.points.size());
    const auto stats = dataset::project_scan(projector, frame.points, image, pixel_of_point);
    ASSERT_TRUE(stats.has_value());
    EXPECT_EQ(stats->dropped, 0u);
    EXPECT_LT(stats->collisions, frame.points.size() / 100) << "frame " << f;
    for (const auto& p : frame.points) {
      const double pitch_deg =
          std::asin(p.z / std::sqrt(p.x * p.x + p.y * p.y + p.z * p.z)) * 180.0 / M_PI;
      ASSERT_GE(pitch_deg, -25.01);
      ASSERT_LE(pitch_deg, 3.01);
    }
  }
  std::filesystem::remove_all(out);
}

TEST(SimulateSensors, OusterProceduralDatasetIsWritten) {
  const auto out = std::filesystem::temp_directory_path() / "ldn_simulate_os1";
  std::filesystem::remove_all(out);
  const Result r =
      run("simulate --sensor OS-1-64 --frames 1 --out '" + out.string() + "' --json", false);
  ASSERT_EQ(r.exit_code, 0) << r.out;
  EXPECT_EQ(nlohmann::json::parse(r.out)["rows"], 64);
  EXPECT_GT(read_output_frame(out, 0).points.size(), 1000u);
  std::filesystem::remove_all(out);
}

TEST(SimulateDirScene, ReplacesTheInputSnowAndKeepsTheRest) {
  const auto input = write_tiny_dataset("ldn_simulate_dir_input", 3);
  const auto out = std::filesystem::temp_directory_path() / "ldn_simulate_dir_out";
  std::filesystem::remove_all(out);
  const std::string common = "simulate --scene dir --sensor HDL-64E --input '" + input.string() +
                             "' --start 1 --frames 2 --snowfall-rate 3.0 --terminal-velocity 0.5";
  const Result r = run(common + " --seed 5 --out '" + out.string() + "' --json", false);
  ASSERT_EQ(r.exit_code, 0) << r.out;
  const auto report = nlohmann::json::parse(r.out);
  EXPECT_EQ(report["scene"], "dir");
  EXPECT_EQ(report["input_snow_label"], 110);
  // Per frame: i % 50 == 0 is snow (60), except i = 0, which is accumulated snow.
  EXPECT_EQ(report["input_snow_removed"], 2u * 59u);

  const auto input_sequence = input / "sequences" / "08";
  std::size_t new_snow = 0;
  for (std::uint32_t f = 1; f <= 2; ++f) {
    const std::string stem = dataset::frame_stem(f);
    const dataset::Scan clean = dataset::read_scan(input_sequence / "velodyne" / (stem + ".bin"),
                                                   input_sequence / "labels" / (stem + ".label"),
                                                   dataset::Layout::kSemanticKitti);
    const OutputFrame snowy = read_output_frame(out, f);  // the input's frame numbers
    new_snow += count_label(snowy, 110);
    // Every non-snow output point is an input point with its own label word, unmoved.
    std::size_t kept = 0;
    for (std::size_t j = 0, i = 0; j < snowy.points.size(); ++j) {
      if ((snowy.labels[j] & 0xFFFFu) == 110u) continue;
      while (i < clean.points.size() &&
             !(clean.points[i].x == snowy.points[j].x && clean.points[i].y == snowy.points[j].y &&
               clean.points[i].z == snowy.points[j].z)) {
        ++i;
      }
      ASSERT_LT(i, clean.points.size())
          << "frame " << f << " point " << j << " is not an input point";
      EXPECT_EQ(snowy.labels[j], clean.labels[i]);
      ++kept;
      ++i;
    }
    // Accumulated snow (31 points) is a surface: kept unless the snowfall took it.
    EXPECT_GT(count_label(snowy, 111), 25u);
    const std::size_t clean_non_snow = clean.points.size() - 59;
    EXPECT_GT(kept, clean_non_snow * 8 / 10) << "frame " << f;  // only attenuated points lost
  }
  EXPECT_GT(new_snow, 0u);

  // Deterministic for the seed; another seed gives other snow.
  const auto again = std::filesystem::temp_directory_path() / "ldn_simulate_dir_again";
  const auto other = std::filesystem::temp_directory_path() / "ldn_simulate_dir_other";
  ASSERT_EQ(run(common + " --seed 5 --out '" + again.string() + "'", false).exit_code, 0);
  ASSERT_EQ(run(common + " --seed 6 --out '" + other.string() + "'", false).exit_code, 0);
  const auto bin = [](const std::filesystem::path& root) {
    return read_bytes(root / "sequences" / "00" / "velodyne" / "000002.bin");
  };
  EXPECT_EQ(bin(out), bin(again));
  EXPECT_NE(bin(out), bin(other));
  for (const auto& dir : {input, out, again, other}) std::filesystem::remove_all(dir);
}

TEST(SimulateDirScene, ErrorsAreClear) {
  const auto input = write_tiny_dataset("ldn_simulate_dir_errors", 2);
  const std::string out = " --out /tmp/ldn_simulate_dir_errors_out";
  const Result no_input = run("simulate --scene dir" + out, true);
  EXPECT_NE(no_input.exit_code, 0);
  EXPECT_NE(no_input.out.find("--input"), std::string::npos) << no_input.out;

  const Result missing =
      run("simulate --scene dir --input '" + input.string() + "' --start 1 --frames 3" + out, true);
  EXPECT_NE(missing.exit_code, 0);
  EXPECT_NE(missing.out.find("000002"), std::string::npos) << missing.out;

  const Result pcap = run("simulate --sensor HDL-64E --pcap /tmp/ldn_simulate_x.pcap" + out, true);
  EXPECT_NE(pcap.exit_code, 0);
  // Without a calibration HDL-64E is the SnowyKITTI grid: the error says what to pass.
  EXPECT_NE(pcap.out.find("--calibration"), std::string::npos) << pcap.out;

  const Result scene = run("simulate --scene forest" + out, true);
  EXPECT_NE(scene.exit_code, 0);
  EXPECT_NE(scene.out.find("forest"), std::string::npos) << scene.out;

  const Result speed =
      run("simulate --scene dir --speed 3 --input '" + input.string() + "'" + out, true);
  EXPECT_NE(speed.exit_code, 0);
  EXPECT_NE(speed.out.find("--speed"), std::string::npos) << speed.out;
  std::filesystem::remove_all(input);
  std::filesystem::remove_all("/tmp/ldn_simulate_dir_errors_out");
}

TEST(SimulateDirScene, SnowyKittiDevGetsPlausibleSnow) {
  const auto input = ldn::test::shared_data("snowykitti-dev");
  LDN_REQUIRE_SHARED_DATA(input);
  const auto out = std::filesystem::temp_directory_path() / "ldn_simulate_snowykitti";
  std::filesystem::remove_all(out);
  const Result r = run("simulate --scene dir --sensor HDL-64E --input '" + input.string() +
                           "' --start 0 --frames 2 --out '" + out.string() + "' --json",
                       false);
  ASSERT_EQ(r.exit_code, 0) << r.out;
  EXPECT_GT(nlohmann::json::parse(r.out)["input_snow_removed"].get<std::size_t>(), 0u);
  for (std::uint32_t f = 0; f < 2; ++f) {
    const OutputFrame frame = read_output_frame(out, f);
    ASSERT_GT(frame.points.size(), 10000u);
    const double snow_share =
        static_cast<double>(count_label(frame, 110)) / static_cast<double>(frame.points.size());
    EXPECT_GE(snow_share, 0.005) << "frame " << f;
    EXPECT_LE(snow_share, 0.10) << "frame " << f;
    EXPECT_EQ(count_label(frame, dataset::kSnowyKittiSnow), 0u) << "frame " << f;
  }
  std::filesystem::remove_all(out);
}

// ---- capture scenes: a real, snow-free capture's geometry, decoded by the drivers -----------

namespace {

const std::string kMonterey = "velodyne/veloview/monterey-first-100-packets.pcap";  // HDL-32E
const std::string kOusterCapture = "ouster/pcaps/OS-1-128_v2.3.0_1024x10_lb_n3.pcap";
const std::string kOusterMetadata = "ouster/pcaps/OS-1-128_v2.3.0_1024x10.json";

/// The complete frames of a capture's first sensor, as the drivers decode them.
std::vector<ldn::core::RangeImage> decode_first_sensor(const std::filesystem::path& capture) {
  ldn::drivers::StreamRouter router({});
  ldn::drivers::FrameCollector sink = complete_frames();
  ldn::drivers::io::PcapReader reader(capture);
  ldn::drivers::io::UdpPacket packet;
  while (reader.next(packet)) router.route(packet, sink);
  router.flush(sink);
  std::erase_if(sink.frames, [](const auto& frame) { return frame.info.sensor_id != 0; });
  return std::move(sink.frames);
}

std::vector<char> output_file(const std::filesystem::path& out, const std::string& folder,
                              std::uint32_t frame, const std::string& extension) {
  return read_bytes(out / "sequences" / "00" / folder / (dataset::frame_stem(frame) + extension));
}

}  // namespace

TEST(SimulateCaptureScene, VelodyneCaptureKeepsTheDecodedPointsAndAddsSnow) {
  const auto capture = ldn::test::shared_data(kMonterey);
  LDN_REQUIRE_SHARED_DATA(capture);
  const auto out = std::filesystem::temp_directory_path() / "ldn_simulate_capture_hdl32e";
  const auto again = std::filesystem::temp_directory_path() / "ldn_simulate_capture_hdl32e_again";
  std::filesystem::remove_all(out);
  std::filesystem::remove_all(again);
  const std::string command = "simulate --scene capture --input '" + capture.string() +
                              "' --frames 3 --snowfall-rate 1.5 --terminal-velocity 1.5 --seed 4";
  const Result r = run(command + " --out '" + out.string() + "' --json", false);
  ASSERT_EQ(r.exit_code, 0) << r.out;
  const auto report = nlohmann::json::parse(r.out);
  EXPECT_EQ(report["scene"], "capture");
  EXPECT_EQ(report["input"], capture.string());
  EXPECT_EQ(report["sensor"], "HDL-32E");
  EXPECT_EQ(report["rows"], 32);
  EXPECT_EQ(report["frames"], 3);
  EXPECT_EQ(report["capture_frames_complete"], 17);

  const std::vector<ldn::core::RangeImage> decoded = decode_first_sensor(capture);
  ASSERT_EQ(decoded.size(), 17u);
  EXPECT_EQ(report["columns"], decoded[0].cols());
  std::size_t points = 0, snow_points = 0;
  for (std::uint32_t f = 0; f < 3; ++f) {
    const OutputFrame snowy = read_output_frame(out, f);
    ASSERT_GT(snowy.points.size(), 10000u) << "frame " << f;
    const std::size_t snow = count_label(snowy, 110);
    points += snowy.points.size();
    snow_points += snow;
    const double snow_share = static_cast<double>(snow) / static_cast<double>(snowy.points.size());
    EXPECT_GE(snow_share, 0.003) << "frame " << f;
    EXPECT_LE(snow_share, 0.15) << "frame " << f;
    // Every other point is a decoded return, unmoved, in the decoder's pixel order, labelled 0.
    const ldn::core::RangeImage& image = decoded[f];
    std::size_t p = 0, kept = 0;
    for (std::size_t j = 0; j < snowy.points.size(); ++j) {
      if (snowy.labels[j] == 110u) continue;
      EXPECT_EQ(snowy.labels[j], 0u);
      while (p < image.geometry().pixels_per_layer() &&
             !(image.valid(p) && image.x_m[p] == snowy.points[j].x &&
               image.y_m[p] == snowy.points[j].y && image.z_m[p] == snowy.points[j].z)) {
        ++p;
      }
      ASSERT_LT(p, image.geometry().pixels_per_layer())
          << "frame " << f << " point " << j << " is not a decoded return";
      ++p;
      ++kept;
    }
    EXPECT_GT(kept, image.count_valid() * 8 / 10) << "frame " << f;
  }
  EXPECT_EQ(report["points"], points);
  EXPECT_EQ(report["snow_points"], snow_points);

  // Deterministic for the seed.
  ASSERT_EQ(run(command + " --out '" + again.string() + "'", false).exit_code, 0);
  for (std::uint32_t f = 0; f < 3; ++f) {
    EXPECT_EQ(output_file(out, "velodyne", f, ".bin"), output_file(again, "velodyne", f, ".bin"));
    EXPECT_EQ(output_file(out, "labels", f, ".label"), output_file(again, "labels", f, ".label"));
  }
  EXPECT_FALSE(std::filesystem::exists(out / "sequences" / "00" / "velodyne" / "000003.bin"));
  std::filesystem::remove_all(out);
  std::filesystem::remove_all(again);
}

TEST(SimulateCaptureScene, OusterCaptureGetsSnow) {
  const auto capture = ldn::test::shared_data(kOusterCapture);
  const auto metadata = ldn::test::shared_data(kOusterMetadata);
  LDN_REQUIRE_SHARED_DATA(capture);
  LDN_REQUIRE_SHARED_DATA(metadata);
  const auto out = std::filesystem::temp_directory_path() / "ldn_simulate_capture_os1";
  std::filesystem::remove_all(out);
  const Result r = run("simulate --scene capture --input '" + capture.string() + "' --metadata '" +
                           metadata.string() + "' --frames 2 --out '" + out.string() + "' --json",
                       false);
  ASSERT_EQ(r.exit_code, 0) << r.out;
  const auto report = nlohmann::json::parse(r.out);
  EXPECT_EQ(report["sensor"], "OS-1-128");
  EXPECT_EQ(report["rows"], 128);
  EXPECT_EQ(report["columns"], 1024);
  EXPECT_GT(report["snow_points"].get<std::size_t>(), 0u);
  for (std::uint32_t f = 0; f < 2; ++f) {
    const OutputFrame frame = read_output_frame(out, f);
    ASSERT_GT(frame.points.size(), 10000u) << "frame " << f;
    EXPECT_GT(count_label(frame, 110), 0u) << "frame " << f;
  }
  std::filesystem::remove_all(out);
}

TEST(SimulateCaptureScene, ErrorsAreClear) {
  const auto capture = ldn::test::shared_data(kMonterey);
  LDN_REQUIRE_SHARED_DATA(capture);
  const std::string out = " --out /tmp/ldn_simulate_capture_errors_out";
  const std::string input = " --scene capture --input '" + capture.string() + "'";

  const Result too_many = run("simulate" + input + " --start 10 --frames 8" + out, true);
  EXPECT_NE(too_many.exit_code, 0);
  EXPECT_NE(too_many.out.find("has 17 complete frames"), std::string::npos) << too_many.out;

  const Result missing =
      run("simulate --scene capture --input /tmp/ldn_no_such_capture.pcap" + out, true);
  EXPECT_NE(missing.exit_code, 0);
  EXPECT_NE(missing.out.find("/tmp/ldn_no_such_capture.pcap"), std::string::npos) << missing.out;

  const Result pcap =
      run("simulate" + input + " --pcap /tmp/ldn_simulate_capture_x.pcap" + out, true);
  EXPECT_NE(pcap.exit_code, 0);
  EXPECT_NE(pcap.out.find("not supported for capture scenes"), std::string::npos) << pcap.out;

  const Result speed = run("simulate" + input + " --speed 3" + out, true);
  EXPECT_NE(speed.exit_code, 0);
  EXPECT_NE(speed.out.find("--speed"), std::string::npos) << speed.out;
  std::filesystem::remove_all("/tmp/ldn_simulate_capture_errors_out");
}

// ---- snow models -----------------------------------------------------------------------------

namespace {

/// Snow statistics of the first `frames` scans of a simulated dataset.
dataset::SnowStatistics output_statistics(const std::filesystem::path& out, std::uint32_t frames,
                                          std::uint32_t first = 0) {
  dataset::SnowStatisticsAccumulator statistics;
  for (std::uint32_t f = first; f < first + frames; ++f) {
    const OutputFrame frame = read_output_frame(out, f);
    statistics.add_scan(frame.points, frame.labels, 110);
  }
  return statistics.result();
}

}  // namespace

TEST(SimulateSnowModels, ClusteredSnowIsClusteredInEverySceneKind) {
  const auto tmp = std::filesystem::temp_directory_path();
  const auto procedural = tmp / "ldn_simulate_clustered_procedural";
  const auto dir = tmp / "ldn_simulate_clustered_dir";
  const auto capture = tmp / "ldn_simulate_clustered_capture";
  for (const auto& path : {procedural, dir, capture}) std::filesystem::remove_all(path);

  const Result p =
      run("simulate --sensor HDL-64E --snow clustered --speed 12 --frames 2 --seed 2 "
          "--out '" +
              procedural.string() + "' --json",
          false);
  ASSERT_EQ(p.exit_code, 0) << p.out;
  EXPECT_EQ(nlohmann::json::parse(p.out)["snow"], "clustered");
  const dataset::SnowStatistics s = output_statistics(procedural, 2);
  EXPECT_GT(s.snow_share(), 0.01);
  EXPECT_GT(s.snow_within_0_5m, 0.95);
  EXPECT_NEAR(s.snow_within_0_2m, 0.843, 0.08);
  EXPECT_NEAR(s.range_m[2], 6.6, 1.5);
  EXPECT_GE(s.range_m[0], 3.0);

  // The procedural scans as a dataset: their snow is removed and new clouds are added.
  const Result d =
      run("simulate --scene dir --sensor HDL-64E --snow clustered --frames 2 "
          "--input '" +
              procedural.string() + "' --out '" + dir.string() + "' --json",
          false);
  ASSERT_EQ(d.exit_code, 0) << d.out;
  const auto dir_report = nlohmann::json::parse(d.out);
  EXPECT_EQ(dir_report["snow"], "clustered");
  EXPECT_GT(dir_report["input_snow_removed"].get<std::size_t>(), 0u);
  const dataset::SnowStatistics ds = output_statistics(dir, 2);
  EXPECT_GT(ds.snow_share(), 0.01);
  EXPECT_GT(ds.snow_within_0_5m, 0.95);
  EXPECT_GE(ds.range_m[0], 3.0);

  // The same scans with KITTI-style reflectance (0..1 in steps of 0.01): cloud snow comes in
  // the dataset's steps too, mostly exactly 0, not "tiny but not 0".
  const auto kitti_style = tmp / "ldn_simulate_clustered_kitti_style";
  const auto kitti_out = tmp / "ldn_simulate_clustered_kitti_style_out";
  std::filesystem::remove_all(kitti_style);
  std::filesystem::remove_all(kitti_out);
  for (std::uint32_t f = 0; f < 2; ++f) {
    OutputFrame frame = read_output_frame(procedural, f);
    for (auto& p : frame.points) p.intensity = std::round(p.intensity / 2.55f) / 100.0f;
    dataset::write_scan(kitti_style / "sequences" / "00", dataset::Layout::kSemanticKitti, f,
                        frame.points, frame.labels);
  }
  const Result k =
      run("simulate --scene dir --sensor HDL-64E --snow clustered --frames 2 "
          "--input '" +
              kitti_style.string() + "' --out '" + kitti_out.string() + "'",
          false);
  ASSERT_EQ(k.exit_code, 0) << k.out;
  const dataset::SnowStatistics ks = output_statistics(kitti_out, 2);
  EXPECT_GT(ks.snow_points, 1000u);
  EXPECT_GT(ks.intensity_zero, 0.95);
  std::filesystem::remove_all(kitti_style);
  std::filesystem::remove_all(kitti_out);

  // A capture decoded by the drivers.
  const Result c =
      run("simulate --scene capture --snow clustered --frames 2 --input '" +
              capture_path(kVlp32c).string() + "' --out '" + capture.string() + "' --json",
          false);
  ASSERT_EQ(c.exit_code, 0) << c.out;
  const dataset::SnowStatistics cs = output_statistics(capture, 2);
  EXPECT_GT(cs.snow_points, 500u);
  EXPECT_GE(cs.range_m[0], 3.0);
  for (const auto& path : {procedural, dir, capture}) std::filesystem::remove_all(path);
}

TEST(SimulateSnowModels, BothAddsCloudsToTheFlakesAndPhysicsStaysTheDefault) {
  const auto tmp = std::filesystem::temp_directory_path();
  const auto physics = tmp / "ldn_simulate_snow_physics";
  const auto fallback = tmp / "ldn_simulate_snow_default";
  const auto both = tmp / "ldn_simulate_snow_both";
  const std::string common = "simulate --sensor HDL-64E --frames 1 --seed 4 --speed 12 --json";
  const Result a = run(common + " --snow physics --out '" + physics.string() + "'", false);
  const Result b = run(common + " --out '" + fallback.string() + "'", false);
  const Result c = run(common + " --snow both --out '" + both.string() + "'", false);
  ASSERT_EQ(a.exit_code, 0) << a.out;
  ASSERT_EQ(b.exit_code, 0) << b.out;
  ASSERT_EQ(c.exit_code, 0) << c.out;
  EXPECT_EQ(output_file(physics, "velodyne", 0, ".bin"),
            output_file(fallback, "velodyne", 0, ".bin"));
  EXPECT_EQ(output_file(physics, "labels", 0, ".label"),
            output_file(fallback, "labels", 0, ".label"));
  const dataset::SnowStatistics flakes = output_statistics(physics, 1);
  const dataset::SnowStatistics mixed = output_statistics(both, 1);
  EXPECT_GT(mixed.snow_points, flakes.snow_points);
  // The flakes still crowd the first metres; the clouds add the snow 4-11 m away.
  EXPECT_LT(mixed.range_m[0], 3.0);
  EXPECT_GT(mixed.range_m[2], flakes.range_m[2]);
  for (const auto& path : {physics, fallback, both}) std::filesystem::remove_all(path);

  const Result bad = run("simulate --snow flurries --out /tmp/ldn_simulate_snow_bad", true);
  EXPECT_NE(bad.exit_code, 0);
  EXPECT_NE(bad.out.find("--snow 'flurries' is not supported"), std::string::npos) << bad.out;
}

TEST(SimulateSnowModels, ClusteredSnowOnADualReturnCaptureWritesBothLayers) {
  const auto capture = ldn::test::shared_data("velodyne/nebula/vlp16/1673400471837873222.pcap");
  LDN_REQUIRE_SHARED_DATA(capture);
  const auto tmp = std::filesystem::temp_directory_path();
  const auto physics = tmp / "ldn_simulate_dual_physics";
  const auto clustered = tmp / "ldn_simulate_dual_clustered";
  const std::string common =
      "simulate --scene capture --frames 1 --input '" + capture.string() + "' --json";
  ASSERT_EQ(run(common + " --out '" + physics.string() + "'", false).exit_code, 0);
  ASSERT_EQ(run(common + " --snow clustered --out '" + clustered.string() + "'", false).exit_code,
            0);
  // Physics snow writes the first layer, as before; clustered snow both layers, where the
  // surfaces behind snow go too: the decoded second returns are in its dataset only.
  const std::vector<ldn::core::RangeImage> decoded = decode_first_sensor(capture);
  ASSERT_FALSE(decoded.empty());
  const ldn::core::RangeImage& image = decoded.front();
  ASSERT_EQ(image.layers(), 2u);
  const auto found_in = [](const OutputFrame& frame, const ldn::core::RangeImage& image,
                           std::size_t p) {
    for (const auto& q : frame.points) {
      if (q.x == image.x_m[p] && q.y == image.y_m[p] && q.z == image.z_m[p]) return true;
    }
    return false;
  };
  const OutputFrame first = read_output_frame(physics, 0);
  const OutputFrame all = read_output_frame(clustered, 0);
  std::size_t second = 0, in_first = 0, in_all = 0;
  for (std::size_t p = image.geometry().pixels_per_layer(); p < image.geometry().pixels(); ++p) {
    if (!image.valid(p)) continue;
    ++second;
    in_first += found_in(first, image, p);
    in_all += found_in(all, image, p);
  }
  ASSERT_GT(second, 50u);
  EXPECT_LT(in_first, second / 10);
  EXPECT_GT(in_all, second * 9 / 10);
  EXPECT_GT(count_label(all, 110), 20u);
  std::filesystem::remove_all(physics);
  std::filesystem::remove_all(clustered);
}

TEST(SimulateSnowModels, OusterDualReturnCapturesUseTheDualProfileAndLabelBothLayers) {
  const auto dir = std::filesystem::temp_directory_path() / "ldn_simulate_ouster_dual";
  std::filesystem::remove_all(dir);
  const auto pcap = dir / "dual.pcap";
  const Result r =
      run("simulate --sensor OS-1-64 --return-mode dual --snow clustered --frames 2 "
          "--seed 8 --speed 8 --out '" +
              (dir / "scans").string() + "' --pcap '" + pcap.string() + "' --json",
          false);
  ASSERT_EQ(r.exit_code, 0) << r.out;
  const auto report = nlohmann::json::parse(r.out);
  EXPECT_EQ(report["return_mode"], "dual");
  EXPECT_NE(report["sensor"].get<std::string>().find("RNG19_RFL8_SIG16_NIR16_DUAL"),
            std::string::npos)
      << report.dump();
  const auto metadata = ldn::drivers::ouster::load_metadata(dir / "dual.json");
  EXPECT_EQ(metadata.udp_profile_lidar, ldn::drivers::ouster::Profile::kRng19Rfl8Sig16Nir16Dual);
  const auto labels = dataset::read_label_sidecar(pcap.string() + ".labels");
  ASSERT_EQ(labels.layers, 2u);
  ASSERT_EQ(labels.frames.size(), 2u);
  // Snow in both layers: in front of a brighter surface a flake is the second echo, and the
  // surface the first (clouds only, 2 frames: measured 21 surfaces and 4,013 flakes in layer 1,
  // 1,765 flakes in layer 0).
  const std::size_t per_layer = static_cast<std::size_t>(labels.rows) * labels.cols;
  std::size_t snow[2] = {0, 0}, surfaces[2] = {0, 0};
  for (std::size_t f = 0; f < labels.frames.size(); ++f) {
    const auto truth = labels.frame(f);
    for (std::size_t p = 0; p < truth.size(); ++p) {
      snow[p / per_layer] += truth[p] == 2;
      surfaces[p / per_layer] += truth[p] == 1;
    }
  }
  EXPECT_GT(snow[0], 500u);
  EXPECT_GT(snow[1], 500u);
  EXPECT_GT(surfaces[1], 0u);
  EXPECT_LT(surfaces[1], snow[1]);
  std::printf("layer 0: %zu snow, %zu surfaces; layer 1: %zu snow, %zu surfaces\n", snow[0],
              surfaces[0], snow[1], surfaces[1]);
  // The dataset holds the points of both layers.
  EXPECT_EQ(report["points"].get<std::size_t>(), snow[0] + snow[1] + surfaces[0] + surfaces[1]);
  std::filesystem::remove_all(dir);

  const Result bad = run("simulate --sensor HDL-64E --return-mode dual --frames 1 --out '" +
                             (dir / "bad").string() + "'",
                         true);
  EXPECT_NE(bad.exit_code, 0);
  EXPECT_NE(bad.out.find("without --calibration has one return"), std::string::npos) << bad.out;
}

TEST(SnowStatsCommand, ReportsTheStatisticsOfASimulatedDataset) {
  const auto out = std::filesystem::temp_directory_path() / "ldn_snow_stats_input";
  std::filesystem::remove_all(out);
  const Result s =
      run("simulate --sensor HDL-64E --snow clustered --speed 12 --frames 2 --seed 2 "
          "--out '" +
              out.string() + "' --json",
          false);
  ASSERT_EQ(s.exit_code, 0) << s.out;
  const auto simulated = nlohmann::json::parse(s.out);
  const Result r = run("snow-stats --dataset '" + out.string() + "' --json", false);
  ASSERT_EQ(r.exit_code, 0) << r.out;
  const auto report = nlohmann::json::parse(r.out);
  EXPECT_EQ(report["scans"], 2);
  EXPECT_EQ(report["snow_label"], 110);
  EXPECT_EQ(report["points"], simulated["points"]);
  EXPECT_EQ(report["snow_points"], simulated["snow_points"]);
  // The same figures as the library's on the same scans.
  const dataset::SnowStatistics expected = output_statistics(out, 2);
  EXPECT_DOUBLE_EQ(report["snow_within_0_2m"].get<double>(), expected.snow_within_0_2m);
  EXPECT_DOUBLE_EQ(report["isolated_0_5m"].get<double>(), expected.isolated_0_5m);
  EXPECT_DOUBLE_EQ(report["range_m"]["p50"].get<double>(), expected.range_m[2]);
  EXPECT_DOUBLE_EQ(report["height_m"]["p95"].get<double>(), expected.height_m[2]);
  ASSERT_EQ(report["elevation_bands"].size(), 4u);
  EXPECT_TRUE(report["elevation_bands"][0]["low_deg"].is_null());
  EXPECT_EQ(report["elevation_bands"][1]["low_deg"], -6.0);
  EXPECT_TRUE(report["elevation_bands"][3]["high_deg"].is_null());
  // One frame, and the text form.
  const Result one = run("snow-stats --dataset '" + out.string() + "' --frames 1", false);
  ASSERT_EQ(one.exit_code, 0) << one.out;
  EXPECT_NE(one.out.find("1 scans"), std::string::npos) << one.out;
  EXPECT_NE(one.out.find("within 0.2 m"), std::string::npos) << one.out;

  const Result none = run("snow-stats --dataset '" + out.string() + "' --frames 5-9", true);
  EXPECT_NE(none.exit_code, 0);
  EXPECT_NE(none.out.find("has no frame in --frames 5-9"), std::string::npos) << none.out;
  std::filesystem::remove(out / "sequences" / "00" / "labels" / "000000.label");
  const Result unlabelled = run("snow-stats --dataset '" + out.string() + "'", true);
  EXPECT_NE(unlabelled.exit_code, 0);
  EXPECT_NE(unlabelled.out.find("has no labels"), std::string::npos) << unlabelled.out;
  std::filesystem::remove_all(out);
}
