#include <arpa/inet.h>
#include <gtest/gtest.h>
#include <netinet/in.h>
#include <signal.h>
#include <sys/socket.h>
#include <sys/wait.h>
#include <unistd.h>

#include <chrono>
#include <csignal>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <future>
#include <nlohmann/json.hpp>
#include <sstream>
#include <string>

#include "common/datagrams.hpp"
#include "common/packet_faults.hpp"
#include "dds_test_support.hpp"
#include "ldn/drivers/frame_collector.hpp"
#include "ldn/drivers/stream_router.hpp"
#include "ldn/msg/PipelineStatus.h"
#include "ldn/rt/dds_publisher.hpp"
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

TEST(RtCli, BadRecordingOptionsAreClearErrorsAndNonZeroExit) {
  const auto path = write_config("record.yaml", "sensor: {model: VLP-16}\ndds: {domain: 232}\n");
  const std::string replay = "replay --config " + path.string() + " --pcap " +
                             ldn::test::source_file("pcaps/snowy_vlp32c.pcap").string();
  const Result compression = cli(replay + " --record x.mcap --record-compression lz4");
  EXPECT_NE(compression.status, 0);
  EXPECT_NE(compression.err.find("--record-compression"), std::string::npos) << compression.err;
  const Result unwritable = cli(replay + " --record /nonexistent/dir/x.mcap");
  EXPECT_NE(unwritable.status, 0);
  EXPECT_NE(unwritable.err.find("/nonexistent/dir/x.mcap"), std::string::npos) << unwritable.err;
  const Result type = cli("echo --topic a/points --type std_msgs/msg/String --timeout 0.1");
  EXPECT_NE(type.status, 0);
  EXPECT_NE(type.err.find("--type"), std::string::npos) << type.err;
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

/// The CLI in the background (stdout and stderr to files) until stop() sends it SIGINT, as a
/// user's Ctrl-C.
class Background {
 public:
  explicit Background(const std::string& args) {
    static int n = 0;
    const std::string stem = (temp_dir() / ("bg_" + std::to_string(n++))).string();
    out_ = stem + ".out";
    err_ = stem + ".err";
    const std::string command =
        "exec " + std::string(LDN_RT_CLI) + " " + args + " >" + out_ + " 2>" + err_;
    pid_ = fork();
    if (pid_ == 0) {
      execl("/bin/sh", "sh", "-c", command.c_str(), static_cast<char*>(nullptr));
      _exit(127);
    }
  }
  ~Background() {
    if (pid_ > 0 && !stopped_) (void)stop();
  }
  Background(const Background&) = delete;
  Background& operator=(const Background&) = delete;

  Result stop() {
    Result r;
    if (pid_ <= 0) return r;
    kill(pid_, SIGINT);
    int status = 0;
    waitpid(pid_, &status, 0);
    stopped_ = true;
    r.status = WIFEXITED(status) ? WEXITSTATUS(status) : -1;
    r.out = read_text(out_);
    r.err = read_text(err_);
    return r;
  }

 private:
  static std::string read_text(const std::string& path) {
    std::ifstream in(path);
    std::ostringstream text;
    text << in.rdbuf();
    return text.str();
  }
  pid_t pid_ = -1;
  bool stopped_ = false;
  std::string out_, err_;
};

/// A UDP port on loopback that nothing is bound to at the moment.
std::uint16_t free_udp_port() {
  const int fd = socket(AF_INET, SOCK_DGRAM, 0);
  sockaddr_in addr{};
  addr.sin_family = AF_INET;
  addr.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
  socklen_t size = sizeof(addr);
  if (fd < 0 || bind(fd, reinterpret_cast<sockaddr*>(&addr), sizeof(addr)) != 0 ||
      getsockname(fd, reinterpret_cast<sockaddr*>(&addr), &size) != 0) {
    throw std::runtime_error("no free UDP port");
  }
  close(fd);
  return ntohs(addr.sin_port);
}

/// Sends the payloads to 127.0.0.1:`port` at their recorded pace, as a sensor would.
void send_at_recorded_pace(const std::vector<ldn::test::Datagram>& datagrams, std::uint16_t port) {
  const int fd = socket(AF_INET, SOCK_DGRAM, 0);
  ASSERT_GE(fd, 0);
  sockaddr_in to{};
  to.sin_family = AF_INET;
  to.sin_port = htons(port);
  to.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
  const auto start = std::chrono::steady_clock::now();
  for (const auto& d : datagrams) {
    std::this_thread::sleep_until(start +
                                  std::chrono::nanoseconds(d.time_ns - datagrams.front().time_ns));
    ASSERT_EQ(sendto(fd, d.payload.data(), d.payload.size(), 0, reinterpret_cast<sockaddr*>(&to),
                     sizeof(to)),
              static_cast<ssize_t>(d.payload.size()));
  }
  close(fd);
}

/// Frames the router releases from `datagrams` that are complete (what `run` must publish).
std::size_t complete_frames(const std::vector<ldn::test::Datagram>& datagrams) {
  drivers::StreamRouter router({});
  drivers::FrameCollector frames;
  for (const auto& d : datagrams) {
    router.poll(d.time_ns, frames);
    (void)router.route(d.packet(), frames);
  }
  router.flush(frames);
  std::size_t n = 0;
  for (const auto& f : frames.frames) n += f.info.complete ? 1 : 0;
  return n;
}

// A live sensor over UDP, end to end: the bundled capture's payloads sent twice in a row to
// loopback at recorded pace (the sensor's clock jumps back at the seam, as a looping sender's
// does), `run` receiving and publishing, `echo` subscribed. Every complete frame of both passes
// arrives, and the header stamps are receive times: each lies between the first datagram
// sent and the echo that reports it, so the echo latency is never negative.
TEST(RtCliEndToEnd, LiveUdpSensorIntoRunAndEcho) {
  const auto pcap = ldn::test::source_file("pcaps/snowy_vlp32c.pcap");
  const auto once = ldn::test::read_datagrams(pcap);
  ASSERT_FALSE(once.empty());
  const auto twice = ldn::test::fed_twice(once, 1'000'000);
  const std::size_t expected_complete = complete_frames(twice);
  ASSERT_EQ(expected_complete, 2 * complete_frames(once));
  test::use_loopback_dds();
  const std::string prefix = test::unique_prefix("ldn_live");
  const std::string domain = std::to_string(test::test_domain());
  const std::uint16_t port = free_udp_port();
  const auto config = write_config(
      "live.yaml", "sensor: {model: VLP-32C, address: 127.0.0.1, port: " + std::to_string(port) +
                       ", time_source: receive}\nfilter: {type: passthrough}\n"
                       "pipeline: {stats_period_s: 0, queue_depth: 4}\n"
                       "dds: {domain: " +
                       domain + ", prefix: " + prefix + ", layout: dense}\n");
  test::RawReader status(test::test_domain(), dds_topic_name(prefix, "status"),
                         &ldn_msg_dds__PipelineStatus__desc);
  Background echo("echo --topic " + prefix + "/points --timeout 120 --json --domain " + domain);
  Background run("run --config " + config.string() + " --wait-subscribers 1 --json");
  // The status topic runs once the pipeline does: from then on no datagram is missed.
  ASSERT_FALSE(status.collect(1, std::chrono::seconds(30)).empty()) << "run never started";
  const auto sent_from = std::chrono::system_clock::now();
  send_at_recorded_pace(twice, port);
  // The last frame is released when the sensor falls silent (gap_timeout_s, 0.2 s).
  std::this_thread::sleep_for(std::chrono::seconds(1));
  const Result ran = run.stop();
  std::this_thread::sleep_for(std::chrono::milliseconds(500));  // the last samples on the wire
  const Result echoed = echo.stop();
  const double elapsed_ms =
      std::chrono::duration<double, std::milli>(std::chrono::system_clock::now() - sent_from)
          .count();
  ASSERT_EQ(ran.status, 0) << ran.err;
  ASSERT_EQ(echoed.status, 0) << echoed.err;
  std::printf("[ live     ] run: %s[ live     ] echo: %s", ran.out.c_str(), echoed.out.c_str());
  const auto r = nlohmann::json::parse(ran.out);
  const auto e = nlohmann::json::parse(echoed.out);
  EXPECT_EQ(r["packets"], twice.size());
  EXPECT_EQ(r["kernel_drops"], 0);
  EXPECT_EQ(r["packets_decoded"], twice.size()) << "the second pass must be decoded too";
  EXPECT_EQ(r["packets_rejected"], 0);
  EXPECT_EQ(r["frames_dropped"], 0);
  EXPECT_EQ(r["frames_assembled"].get<std::size_t>() - r["frames_partial"].get<std::size_t>(),
            expected_complete);
  EXPECT_EQ(r["frames_published"], r["frames_assembled"]);
  EXPECT_EQ(e["frames"], r["frames_published"]);
  EXPECT_EQ(e["points"], r["points_published"]);
  EXPECT_GE(e["latency_ms_p50"].get<double>(), 0.0);
  EXPECT_LE(e["latency_ms_p50"].get<double>(), e["latency_ms_p99"].get<double>());
  EXPECT_LE(e["latency_ms_p99"].get<double>(), elapsed_ms) << "a stamp from before the sender";
}

}  // namespace
}  // namespace ldn::rt
