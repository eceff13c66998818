// The CLI as users run it: a real process, its exit code, its stdout.

#include <gtest/gtest.h>

#include <algorithm>
#include <array>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <nlohmann/json.hpp>
#include <sstream>
#include <string>
#include <vector>

#include "apps/cli_runner.hpp"
#include "common/test_data.hpp"
#include "ldn/core/dataset/kitti.hpp"

namespace {

Result run_cli(const std::string& arguments) { return run(arguments, true); }
Result run_cli_stdout(const std::string& arguments) { return run(arguments, false); }

}  // namespace

TEST(CliHelp, EverySubcommandHasHelp) {
  for (const char* sub : {"", "info", "decode", "bench", "simulate", "eval", "run", "replay",
                          "echo", "quantize", "snow-stats", "render"}) {
    const Result r = run_cli(std::string(sub) + " --help");
    EXPECT_EQ(r.exit_code, 0) << sub << ": " << r.out;
    EXPECT_NE(r.out.find("Usage"), std::string::npos) << sub;
  }
}

TEST(CliErrors, MissingCaptureIsOneClearLineAndNonZeroExit) {
  const Result r = run_cli("info /nonexistent/capture.pcap");
  EXPECT_NE(r.exit_code, 0);
  EXPECT_NE(r.out.find("/nonexistent/capture.pcap"), std::string::npos) << r.out;
  EXPECT_EQ(std::count(r.out.begin(), r.out.end(), '\n'), 1) << r.out;
}

TEST(CliErrors, NotAPcapIsRejected) {
  const auto path = std::filesystem::temp_directory_path() / "ldn_cli_not_a.pcap";
  std::ofstream(path) << "this is not a capture\n";
  const Result r = run_cli("info " + quoted(path));
  EXPECT_NE(r.exit_code, 0);
  EXPECT_NE(r.out.find("error"), std::string::npos) << r.out;
  std::filesystem::remove(path);
}

TEST(CliErrors, UnknownModelIsRejected) {
  const auto pcap = ldn::test::shared_data("velodyne/mrpt/sample_velodyne_hdl32.pcap");
  LDN_REQUIRE_SHARED_DATA(pcap);
  const Result r = run_cli("info " + quoted(pcap) + " --model HDL-999");
  EXPECT_NE(r.exit_code, 0);
  EXPECT_NE(r.out.find("HDL-999"), std::string::npos) << r.out;
}

TEST(CliErrors, BadOusterMetadataIsRejected) {
  const auto pcap = ldn::test::shared_data("ouster/pcaps/OS-2-128-U1_v2.3.0_1024x10.pcap");
  const auto bad =
      ldn::test::shared_data("ouster/metadata/malformed/incomplete_data_format_nonlegacy.json");
  LDN_REQUIRE_SHARED_DATA(pcap);
  const Result r = run_cli("info " + quoted(pcap) + " --metadata " + quoted(bad));
  EXPECT_NE(r.exit_code, 0);
  EXPECT_NE(r.out.find("incomplete_data_format_nonlegacy.json"), std::string::npos) << r.out;
}

TEST(CliErrors, ReadErrorShowsLibpcapsMessageAndExitsNonZero) {
  const auto pcap = ldn::test::shared_data("velodyne/mrpt/sample_velodyne_hdl32.pcap");
  LDN_REQUIRE_SHARED_DATA(pcap);
  // The capture cut inside its last record, as a recorder killed mid-write leaves it.
  const auto cut = std::filesystem::temp_directory_path() / "ldn_cli_cut.pcap";
  {
    std::ifstream in(pcap, std::ios::binary);
    std::string bytes((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
    bytes.resize(bytes.size() - 500);
    std::ofstream(cut, std::ios::binary) << bytes;
  }
  const Result info = run_cli("info " + quoted(cut));
  EXPECT_NE(info.exit_code, 0) << info.out;
  EXPECT_NE(info.out.find("truncated dump file"), std::string::npos) << info.out;
  EXPECT_NE(info.out.find("HDL-32E"), std::string::npos) << info.out;  // what was read is shown
  const auto out = std::filesystem::temp_directory_path() / "ldn_cli_cut_decode";
  const Result decode = run_cli("decode " + quoted(cut) + " --out " + quoted(out));
  EXPECT_NE(decode.exit_code, 0) << decode.out;
  EXPECT_NE(decode.out.find("truncated dump file"), std::string::npos) << decode.out;
  std::filesystem::remove_all(out);
  std::filesystem::remove(cut);
}

TEST(CliBench, TimesANetworkDescriptionWithRandomWeights) {
  const auto half = ldn::test::source_file("models/arch/4denoisenet-half.json");
  const Result r = run_cli("bench --random-weights --arch " + quoted(half) +
                           " --size 8x32 --runs 1 --warmup 0 --json");
  ASSERT_EQ(r.exit_code, 0) << r.out;
  const auto report = nlohmann::json::parse(r.out.substr(r.out.find('{')));
  EXPECT_EQ(report["network"], "4DenoiseNet-half");
  EXPECT_TRUE(report["stages"].contains("attention")) << r.out;  // named by the description
  const Result with_model = run_cli("bench --model any.safetensors --arch " + quoted(half));
  EXPECT_NE(with_model.exit_code, 0);
  EXPECT_NE(with_model.out.find("--arch goes with --random-weights"), std::string::npos)
      << with_model.out;
}

TEST(CliBench, StageScriptTimesEachPartOfABlockOnItsOwn) {
  if (std::system("command -v python3 > /dev/null 2>&1") != 0) GTEST_SKIP() << "no python3";
  const std::string script = "python3 " +
                             quoted(ldn::test::source_file("scripts/bench-stages.py")) + " --cli " +
                             quoted(LDN_CLI_PATH) + " --arch ";
  const Result r =
      run_command(script + quoted(ldn::test::source_file("models/arch/4denoisenet.json")) +
                  " --json -- --size 8x32 --runs 1 --warmup 0 2>&1");
  ASSERT_EQ(r.exit_code, 0) << r.out;
  const auto report = nlohmann::json::parse(r.out.substr(r.out.find('{')));
  for (const char* stage :
       {"knn", "resBlock1.convs", "resBlock1.conv-last", "resBlock1.pool", "resBlock7.conv-last",
        "upBlock6.shuffle", "upBlock6.convs", "attention", "head"})
    EXPECT_TRUE(report["stages"].contains(stage)) << stage << ": " << r.out;
  const Result missing = run_command(script + "no-such-description.json 2>&1");
  EXPECT_NE(missing.exit_code, 0);
  EXPECT_NE(missing.out.find("cannot read network description"), std::string::npos) << missing.out;
}

TEST(CliErrors, AbsurdInputSizeNamesTheArenaSizeInsteadOfBadAlloc) {
  const Result bench = run_cli("bench --random-weights --size 4096x65536 --runs 1 --warmup 0");
  EXPECT_NE(bench.exit_code, 0) << bench.out;
  EXPECT_NE(bench.out.find("inference arena for this input size needs"), std::string::npos)
      << bench.out;
  EXPECT_EQ(bench.out.find("bad_alloc"), std::string::npos) << bench.out;
  const auto scans = ldn::test::shared_data("snowykitti-dev/sequences/22");
  LDN_REQUIRE_SHARED_DATA(scans);
  const auto out = std::filesystem::temp_directory_path() / "ldn_cli_huge_int8.safetensors";
  const Result quantize = run_cli(
      "quantize --model " +
      quoted(std::filesystem::path(LDN_SOURCE_DIR) / "models/4denoisenet-hdl64.safetensors") +
      " --calibration " + quoted(scans) + "@0-1 --out " + quoted(out) +
      " --width 65536 --height 4096");
  EXPECT_NE(quantize.exit_code, 0) << quantize.out;
  // The projection refuses the image size before any arena is planned; either way the
  // message names the size, never an allocator failure.
  EXPECT_NE(quantize.out.find("4096 x 65536 pixels is more than"), std::string::npos)
      << quantize.out;
  EXPECT_EQ(quantize.out.find("bad_alloc"), std::string::npos) << quantize.out;
  EXPECT_FALSE(std::filesystem::exists(out));
}

// A sensor that started over (power cycle, or a capture recorded twice into one file) is
// counted: its packets repeat the stream from its beginning.
TEST(CliInfo, ReportsAStreamThatStartedOver) {
  const auto pcap = ldn::test::source_file("pcaps/snowy_vlp32c.pcap");
  const auto twice = std::filesystem::temp_directory_path() / "ldn_cli_twice.pcap";
  {
    std::ifstream in(pcap, std::ios::binary);
    const std::string bytes((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
    constexpr std::size_t kPcapHeader = 24;
    std::ofstream(twice, std::ios::binary) << bytes << bytes.substr(kPcapHeader);
  }
  const Result once = run_cli_stdout("info " + quoted(pcap) + " --json");
  const Result r = run_cli_stdout("info " + quoted(twice) + " --json");
  std::filesystem::remove(twice);
  ASSERT_EQ(once.exit_code, 0) << once.out;
  ASSERT_EQ(r.exit_code, 0) << r.out;
  EXPECT_EQ(nlohmann::json::parse(once.out)["sensors"][0]["stream_restarts"], 0);
  EXPECT_EQ(nlohmann::json::parse(r.out)["sensors"][0]["stream_restarts"], 1);
}

TEST(CliInfo, VeloviewVlp16JsonMatchesExpectedFrames) {
  const auto pcap = ldn::test::shared_data("velodyne/veloview/vlp-16-test-90deg-1-50-frames.pcap");
  LDN_REQUIRE_SHARED_DATA(pcap);
  const Result r = run_cli_stdout("info " + quoted(pcap) + " --json");
  ASSERT_EQ(r.exit_code, 0) << r.out;
  const auto report = nlohmann::json::parse(r.out);
  ASSERT_EQ(report["sensors"].size(), 1u);
  const auto& s = report["sensors"][0];
  for (const char* key : {"address", "port", "model", "profile", "return_mode", "rpm", "rows",
                          "columns", "packets", "packets_dropped", "frames_complete",
                          "frames_partial", "points_per_frame", "frame_complete"}) {
    EXPECT_TRUE(s.contains(key)) << key;
  }
  EXPECT_EQ(s["model"], "VLP-16");  // although the product byte says HDL-32E
  EXPECT_EQ(s["rows"], 16);
  const auto& points = s["points_per_frame"];
  ASSERT_EQ(points.size(), 52u);  // VeloView: 52 frames when cutting at 0 degrees
  // VeloView counts every non-zero return and cuts frames a whole block at a time; we assign
  // each firing to a frame by its own azimuth, so up to one firing sequence (16 returns) per
  // frame edge lands in the neighbouring frame, and a few returns are counted as collided.
  const auto near = [](const nlohmann::json& ours, int veloview) {
    return std::abs(ours.get<int>() - veloview) <= 32;
  };
  EXPECT_PRED2(near, points[0], 5736);
  EXPECT_PRED2(near, points[2], 13898);
  EXPECT_PRED2(near, points[16], 13860);
  EXPECT_PRED2(near, points[51], 274);
  std::size_t total = 0;
  for (const auto& p : points) total += p.get<std::size_t>();
  // Every return of the capture is either a point or counted as collided.
  EXPECT_EQ(total + s["returns_collided"].get<std::size_t>(), 700400u);
  EXPECT_EQ(s["frame_complete"].size(), points.size());
  EXPECT_FALSE(s["frame_complete"][0].get<bool>());
  EXPECT_TRUE(s["frame_complete"][2].get<bool>());
}

TEST(CliInfo, OusterMetadataIsFoundBesideTheCapture) {
  const auto pcap = ldn::test::shared_data("ouster/pcaps/OS-2-128-U1_v2.3.0_1024x10.pcap");
  LDN_REQUIRE_SHARED_DATA(pcap);
  const Result r = run_cli_stdout("info " + quoted(pcap) + " --json");
  ASSERT_EQ(r.exit_code, 0) << r.out;
  const auto report = nlohmann::json::parse(r.out);
  ASSERT_EQ(report["sensors"].size(), 1u);
  const auto& s = report["sensors"][0];
  EXPECT_EQ(s["rows"], 128);
  EXPECT_EQ(s["columns"], 1024);
  EXPECT_EQ(s["profile"], "RNG19_RFL8_SIG16_NIR16");
  EXPECT_EQ(s["frames_complete"], 1);
}

TEST(CliInfo, TwoOusterSensorsOnOnePortAreSeparated) {
  const auto dir = ldn::test::shared_data("ouster/pcaps");
  LDN_REQUIRE_SHARED_DATA(dir / "same_ports.pcap");
  const Result r = run_cli_stdout("info " + quoted(dir / "same_ports.pcap") + " --metadata " +
                                  quoted(dir / "same_ports.1.json") + " --metadata " +
                                  quoted(dir / "same_ports.2.json") + " --json");
  ASSERT_EQ(r.exit_code, 0) << r.out;
  const auto report = nlohmann::json::parse(r.out);
  ASSERT_EQ(report["sensors"].size(), 2u) << r.out;
  EXPECT_NE(report["sensors"][0]["address"], report["sensors"][1]["address"]);
}

TEST(CliDecode, WritesKittiFramesAndSummary) {
  const auto pcap = ldn::test::shared_data("velodyne/mrpt/sample_velodyne_hdl32.pcap");
  LDN_REQUIRE_SHARED_DATA(pcap);
  const auto out = std::filesystem::temp_directory_path() / "ldn_cli_decode";
  std::filesystem::remove_all(out);
  const Result r =
      run_cli_stdout("decode " + quoted(pcap) + " --out " + quoted(out) + " --format both --json");
  ASSERT_EQ(r.exit_code, 0) << r.out;
  const auto summary = nlohmann::json::parse(r.out);
  ASSERT_FALSE(summary["frames"].empty());
  const auto& first = summary["frames"][0];
  const auto bin = out / "sensor0" / "000000.bin";
  ASSERT_TRUE(std::filesystem::exists(bin));
  EXPECT_EQ(std::filesystem::file_size(bin), first["points"].get<std::size_t>() * 16);
  EXPECT_TRUE(std::filesystem::exists(out / "sensor0" / "000000.pcd"));
  EXPECT_TRUE(std::filesystem::exists(out / "summary.json"));
  std::filesystem::remove_all(out);
}

// A field of view the projection cannot draw used to reach a float-to-integer cast of NaN;
// it is now one clear line and a non-zero exit.
TEST(CliEval, UnusableFieldOfViewIsOneClearErrorAndNonZeroExit) {
  const auto dir = std::filesystem::temp_directory_path() / "ldn_cli_eval_fov";
  std::filesystem::remove_all(dir);
  const std::vector<ldn::core::dataset::Point> points = {{10, 0, 0, 1}, {0, 10, 1, 1}};
  ldn::core::dataset::write_scan(dir, ldn::core::dataset::Layout::kSemanticKitti, 0, points,
                                 std::vector<std::uint32_t>{40, 110});
  const std::string eval = "eval --dataset " + quoted(dir) + " --filter dror";
  ASSERT_EQ(run_cli(eval).exit_code, 0);
  for (const char* fov : {"--fov-up 1e308 --fov-down -1e308", "--fov-up nan",
                          "--fov-up -30 --fov-down -25", "--fov-up 95"}) {
    const Result r = run_cli(eval + " " + fov);
    EXPECT_NE(r.exit_code, 0) << fov << ": " << r.out;
    EXPECT_NE(r.out.find("fov_up_deg (--fov-up)"), std::string::npos) << fov << ": " << r.out;
    EXPECT_EQ(std::count(r.out.begin(), r.out.end(), '\n'), 1) << fov << ": " << r.out;
  }
  std::filesystem::remove_all(dir);
}

// A network that reads intensity takes it in its 0..255: eval finds the factor from the data
// (0..1 reflectance as KITTI stores it x 255; SnowyKITTI's artefact intensity unknown) or is
// told it; anything else is one clear error.
TEST(CliEval, IntensityScaleComesFromTheDataOrTheOption) {
  const auto model = ldn::test::source_file(
      "tests/core/nn/golden/4denoisenet-intensity/random_weights.safetensors");
  const auto dir = std::filesystem::temp_directory_path() / "ldn_cli_eval_intensity";
  std::filesystem::remove_all(dir);
  namespace ds = ldn::core::dataset;
  const auto write = [&](const std::filesystem::path& d, ds::Layout layout, float intensity) {
    const std::vector<ds::Point> points = {
        {10, 0, 0, intensity}, {0, 10, 1, 0}, {5, 5, 0, intensity}};
    ds::write_scan(d, layout, 0, points, std::vector<std::uint32_t>{40, 110, 50});
    ds::write_scan(d, layout, 1, points, std::vector<std::uint32_t>{40, 110, 50});
  };
  write(dir / "reflectance", ds::Layout::kSemanticKitti, 0.4f);
  write(dir / "bytes", ds::Layout::kSemanticKitti, 40.0f);
  write(dir / "snowykitti", ds::Layout::kSnowyKitti, 40.0f);
  const auto scale_of = [&](const std::string& set, const std::string& option) {
    const Result r = run_cli_stdout("eval --dataset " + quoted(dir / set) +
                                    " --filter 4dn --height 16 --width 64 --model " +
                                    quoted(model) + " --json " + option);
    EXPECT_EQ(r.exit_code, 0) << set << " " << option << ": " << r.out;
    return r.exit_code == 0 ? nlohmann::json::parse(r.out)["intensity_scale"].get<double>() : -1.0;
  };
  EXPECT_EQ(scale_of("reflectance", ""), 255.0);
  EXPECT_EQ(scale_of("bytes", ""), 1.0);
  EXPECT_EQ(scale_of("snowykitti", ""), 0.0);
  EXPECT_EQ(scale_of("bytes", "--intensity-scale none"), 0.0);
  EXPECT_EQ(scale_of("bytes", "--intensity-scale 2.5"), 2.5);
  for (const char* bad : {"dim", "-1", "nan", "1e40"}) {
    const Result r = run_cli("eval --dataset " + quoted(dir / "bytes") + " --filter 4dn --model " +
                             quoted(model) + " --intensity-scale " + bad);
    EXPECT_NE(r.exit_code, 0) << bad;
    EXPECT_NE(r.out.find("--intensity-scale"), std::string::npos) << bad << ": " << r.out;
  }
  std::filesystem::remove_all(dir);
}

// models/real-snow-eval.args holds, on one line, the eval arguments of the real-snow figure
// (paths relative to the repository root), for scripts and CI to run exactly that.
TEST(CliEval, RealSnowArgsFileRunsAndScoresEveryPointOfBothReturns) {
  std::ifstream in(ldn::test::source_file("models/real-snow-eval.args"));
  ASSERT_TRUE(in) << "models/real-snow-eval.args is missing";
  std::string line, rest;
  ASSERT_TRUE(std::getline(in, line));
  EXPECT_FALSE(std::getline(in, rest) && !rest.empty()) << "one line only";
  EXPECT_NE(line.find("--dataset ../shared/data/real-snow/wads-sample"), std::string::npos) << line;
  EXPECT_NE(line.find("--snow-label 110"), std::string::npos) << line;
  std::istringstream words(line);
  std::string word, arguments;
  const std::string shared_prefix = "../shared/data/";
  while (words >> word) {
    if (word.rfind(shared_prefix, 0) == 0)
      word = quoted(ldn::test::shared_data(word.substr(shared_prefix.size())));
    else if (word.rfind("models/", 0) == 0)
      word = quoted(ldn::test::source_file(word));
    arguments += " " + word;
  }
  const auto scan =
      ldn::test::shared_data("real-snow/wads-sample/sequences/00/velodyne/000000.bin");
  LDN_REQUIRE_SHARED_DATA(scan);
  const Result r = run_cli_stdout("eval" + arguments + " --json");
  ASSERT_EQ(r.exit_code, 0) << r.out;
  const auto j = nlohmann::json::parse(r.out);
  EXPECT_EQ(j["points"], 115881) << "every point of both returns is scored";
  EXPECT_EQ(j["snow_label"], 110);
  EXPECT_GT(j["per_return"]["farther"]["points"].get<int>(), 10000);
  EXPECT_TRUE(j.contains("per_class"));
}

// The int8 path as a user walks it: simulate scans, calibrate the shipped float model on them,
// score the int8 model with eval; a second quantize of an int8 file is refused.
TEST(CliQuantize, MakesAnInt8ModelThatEvalRuns) {
  const auto dir = std::filesystem::temp_directory_path() / "ldn_cli_quantize";
  std::filesystem::remove_all(dir);
  const auto data = dir / "scans";
  const auto int8 = dir / "int8.safetensors";
  ASSERT_EQ(run_cli("simulate --sensor VLP-16 --frames 2 --seed 5 --out " + quoted(data)).exit_code,
            0);
  const std::string grid = " --height 16 --width 1800 --fov-up 15 --fov-down -15";
  const auto model = ldn::test::source_file("models/4denoisenet-hdl64.safetensors");
  const Result q = run_cli_stdout("quantize --model " + quoted(model) + " --calibration " +
                                  quoted(data) + "@0-1 --out " + quoted(int8) + grid + " --json");
  ASSERT_EQ(q.exit_code, 0) << q.out;
  const auto report = nlohmann::json::parse(q.out);
  EXPECT_EQ(report["scans"], 2);
  EXPECT_EQ(report["method"], "mse");
  EXPECT_EQ(report["activations"]["knn.spatial"]["zero_point"], 0);
  EXPECT_EQ(report["activations"]["resBlock7.conv5"]["zero_point"], 128);
  EXPECT_GT(report["activations"]["upBlock6.conv4"]["scale"].get<double>(), 0.0);
  for (const char* precision : {"int8", "fp32"}) {
    const Result e = run_cli_stdout("eval --dataset " + quoted(data) + " --filter 4dn --model " +
                                    quoted(int8) + " --precision " + precision + grid + " --json");
    ASSERT_EQ(e.exit_code, 0) << precision << ": " << e.out;
    EXPECT_GT(nlohmann::json::parse(e.out)["points"].get<int>(), 1000) << precision;
  }
  const Result again = run_cli("quantize --model " + quoted(int8) + " --calibration " +
                               quoted(data) + " --out " + quoted(dir / "twice.safetensors"));
  EXPECT_NE(again.exit_code, 0);
  EXPECT_NE(again.out.find("already quantized"), std::string::npos) << again.out;
  const Result float_as_int8 = run_cli("eval --dataset " + quoted(data) + " --filter 4dn --model " +
                                       quoted(model) + " --precision int8" + grid);
  EXPECT_NE(float_as_int8.exit_code, 0);
  EXPECT_NE(float_as_int8.out.find("lidar-denoise quantize"), std::string::npos)
      << float_as_int8.out;
  std::filesystem::remove_all(dir);
}
