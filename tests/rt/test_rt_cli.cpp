#include <gtest/gtest.h>
#include <sys/wait.h>

#include <cstdio>
#include <filesystem>
#include <fstream>
#include <future>
#include <nlohmann/json.hpp>
#include <sstream>
#include <string>

#include "ldn/rt/sources.hpp"
#include "rt_test_support.hpp"

namespace ldn::rt {
namespace {

struct Result {
  int status = -1;
  std::string out;
  std::string err;
};

std::filesystem::path temp_dir() {
  const auto dir =
      std::filesystem::temp_directory_path() / ("ldn_rt_cli_" + std::to_string(getpid()));
  std::filesystem::create_directories(dir);
  return dir;
}

/// Runs the CLI with `args` (shell words), capturing stdout and stderr.
Result cli(const std::string& args) {
  static int n = 0;
  const auto err_path = temp_dir() / ("stderr_" + std::to_string(n++) + ".txt");
  const std::string command = std::string(LDN_RT_CLI) + " " + args + " 2>" + err_path.string();
  Result r;
  FILE* pipe = popen(command.c_str(), "r");
  if (pipe == nullptr) return r;
  char buffer[4096];
  std::size_t got = 0;
  while ((got = fread(buffer, 1, sizeof(buffer), pipe)) > 0) r.out.append(buffer, got);
  const int status = pclose(pipe);
  r.status = WIFEXITED(status) ? WEXITSTATUS(status) : -1;
  std::ifstream err(err_path);
  std::ostringstream text;
  text << err.rdbuf();
  r.err = text.str();
  return r;
}

std::filesystem::path write_config(const std::string& name, const std::string& yaml) {
  const auto path = temp_dir() / name;
  std::ofstream(path) << yaml;
  return path;
}

TEST(RtCli, EveryCommandHasHelp) {
  for (const char* command : {"run", "replay", "echo"}) {
    const Result r = cli(std::string(command) + " --help");
    EXPECT_EQ(r.status, 0) << command;
    EXPECT_NE(r.out.find("--"), std::string::npos) << command << ": " << r.out;
  }
  EXPECT_NE(cli("replay --help").out.find("--rate"), std::string::npos);
  EXPECT_NE(cli("echo --help").out.find("--json"), std::string::npos);
}

TEST(RtCli, BadConfigIsAClearErrorAndNonZeroExit) {
  const auto path = write_config("bad.yaml", "sensor: {model: VLP-16}\npipeline: {deadline: 3}\n");
  const Result r = cli("run --config " + path.string());
  EXPECT_NE(r.status, 0);
  EXPECT_NE(r.err.find("pipeline.deadline"), std::string::npos) << r.err;
  EXPECT_NE(r.err.find("bad.yaml"), std::string::npos) << r.err;
  const Result missing = cli("run --config /nonexistent/none.yaml");
  EXPECT_NE(missing.status, 0);
  EXPECT_NE(missing.err.find("/nonexistent/none.yaml"), std::string::npos) << missing.err;
}

TEST(RtCli, MissingModelIsAClearErrorAndNonZeroExit) {
  const auto path = write_config(
      "nomodel.yaml", "sensor: {model: VLP-16}\nfilter: {type: 4dn, model: missing.safetensors}\n");
  const Result r = cli("run --config " + path.string());
  EXPECT_NE(r.status, 0);
  EXPECT_NE(r.err.find("filter.model"), std::string::npos) << r.err;
  EXPECT_NE(r.err.find("missing.safetensors"), std::string::npos) << r.err;
}

TEST(RtCli, UnreadablePcapIsAClearErrorAndNonZeroExit) {
  const auto path = write_config("replay.yaml", "sensor: {model: VLP-16}\n");
  const Result r = cli("replay --config " + path.string() + " --pcap /nonexistent/x.pcap");
  EXPECT_NE(r.status, 0);
  EXPECT_NE(r.err.find("/nonexistent/x.pcap"), std::string::npos) << r.err;
  const Result rate = cli("replay --config " + path.string() + " --pcap x.pcap --rate fast");
  EXPECT_NE(rate.status, 0);
  EXPECT_NE(rate.err.find("--rate"), std::string::npos) << rate.err;
}

TEST(RtCli, PortInUseIsAClearErrorAndNonZeroExit) {
  drivers::io::UdpReceiverConfig taken;
  taken.bind_address = "127.0.0.1";
  taken.port = 0;
  taken.rcvbuf_bytes = 0;
  UdpSource holder(taken);
  const std::uint16_t port = holder.receiver().port();
  const auto path = write_config("port.yaml", "sensor: {model: VLP-16, address: 127.0.0.1, port: " +
                                                  std::to_string(port) + "}\ndds: {domain: 231}\n");
  const Result r = cli("run --config " + path.string());
  EXPECT_NE(r.status, 0);
  EXPECT_NE(r.err.find(std::to_string(port)), std::string::npos) << r.err;
}

TEST(RtCli, EchoWithoutPublisherTimesOutWithNonZeroExit) {
  test::use_loopback_dds();
  const Result r = cli("echo --topic nobody/points --timeout 0.5 --json --domain " +
                       std::to_string(test::test_domain()));
  EXPECT_NE(r.status, 0);
  const auto j = nlohmann::json::parse(r.out);
  EXPECT_EQ(j["frames"], 0);
  EXPECT_NE(r.err.find("no samples"), std::string::npos) << r.err;
}

// Two processes over loopback DDS: echo subscribes, replay publishes a real capture.
TEST(RtCliEndToEnd, ReplayToEchoAcrossProcesses) {
  const auto pcap = ldn::test::shared_data("velodyne/veloview/monterey-first-100-packets.pcap");
  LDN_REQUIRE_SHARED_DATA(pcap);
  test::use_loopback_dds();
  const std::string prefix = test::unique_prefix("ldn_cli");
  const std::string domain = std::to_string(test::test_domain());
  const auto config = write_config("e2e.yaml",
                                   "sensor: {model: HDL-32E, port: 2368}\nfilter: {type: dror}\n"
                                   "pipeline: {stats_period_s: 0}\n"
                                   "dds: {domain: " +
                                       domain + ", prefix: " + prefix + ", layout: dense}\n");
  const auto out_dir = temp_dir() / "echo_out";
  auto echo = std::async(std::launch::async, [&] {
    return cli("echo --topic " + prefix + "/points --count 19 --timeout 30 --json --domain " +
               domain + " --out " + out_dir.string());
  });
  const Result replay = cli("replay --config " + config.string() + " --pcap " + pcap.string() +
                            " --rate 1.0 --wait-subscribers 1 --wait-timeout 20 --json");
  const Result echoed = echo.get();
  ASSERT_EQ(replay.status, 0) << replay.err;
  ASSERT_EQ(echoed.status, 0) << echoed.err;
  const auto r = nlohmann::json::parse(replay.out);
  const auto e = nlohmann::json::parse(echoed.out);
  EXPECT_EQ(r["frames_assembled"], 19);
  EXPECT_EQ(e["frames"], r["frames_published"]) << replay.out << "\n" << echoed.out;
  EXPECT_EQ(e["points"], r["points_published"]);
  // The publisher's frame count on <prefix>/status against what arrived: nothing lost.
  EXPECT_EQ(e["frames_missed"], 0) << echoed.out;
  EXPECT_EQ(e["gaps"], 0);
  EXPECT_EQ(e["samples_lost"], 0);
  EXPECT_EQ(r["stream_restarts"], 0);
  EXPECT_EQ(r["frames_skipped"], 0);
  EXPECT_GT(e["rate_hz"].get<double>(), 5.0);
  EXPECT_TRUE(e.contains("latency_ms_p50"));
  EXPECT_TRUE(e.contains("latency_ms_p99"));
  EXPECT_TRUE(std::filesystem::exists(out_dir / "000000.bin"));
  EXPECT_TRUE(std::filesystem::exists(out_dir / "000000.pcd"));
}

}  // namespace
}  // namespace ldn::rt
