// lidar-denoise info: what a capture holds, per sensor.

#include <cstdio>
#include <iostream>
#include <map>
#include <nlohmann/json.hpp>
#include <vector>

#include "capture.hpp"
#include "commands.hpp"

namespace ldn::apps {
namespace {

struct FrameTally : drivers::FrameSink {
  struct PerSensor {
    std::vector<std::size_t> points;
    std::vector<bool> complete;
  };
  std::map<std::uint32_t, PerSensor> sensors;

  void on_frame(core::RangeImage& frame) noexcept override {
    auto& tally = sensors[frame.info.sensor_id];
    tally.points.push_back(frame.count_valid());
    tally.complete.push_back(frame.info.complete);
  }
};

nlohmann::json describe(const drivers::SensorStream& sensor, const FrameTally& tally) {
  const auto& info = sensor.decoder->sensor();
  const auto& stats = sensor.decoder->stats();
  nlohmann::json j;
  j["address"] = drivers::io::format_ipv4(sensor.address);
  j["port"] = sensor.port;
  j["vendor"] = info.vendor;
  j["model"] = info.model;
  j["profile"] = info.profile;
  j["return_mode"] = info.return_mode;
  j["rpm"] = info.rpm;
  j["rows"] = info.geometry.rows;
  j["columns"] = info.geometry.cols;
  j["layers"] = info.geometry.layers;
  j["packets"] = stats.packets;
  j["packets_auxiliary"] = stats.packets_auxiliary;
  j["packets_lost"] = stats.packets_lost;
  j["packets_rejected"] = stats.packets_rejected;
  j["packets_stale"] = stats.packets_stale;
  j["packets_dropped"] = stats.packets_lost + stats.packets_rejected + stats.packets_stale;
  j["frames_complete"] = stats.frames_complete;
  j["frames_partial"] = stats.frames_partial;
  j["frames_dropped"] = stats.frames_dropped;
  j["returns_collided"] = stats.returns_collided;
  j["stream_restarts"] = stats.stream_restarts;
  const auto found = tally.sensors.find(sensor.id);
  j["points_per_frame"] = found == tally.sensors.end() ? std::vector<std::size_t>{}
                                                       : found->second.points;
  j["frame_complete"] = found == tally.sensors.end() ? std::vector<bool>{} : found->second.complete;
  return j;
}

void print_text(const nlohmann::json& report) {
  for (const auto& s : report["sensors"]) {
    std::printf("sensor %s:%d  %s %s  profile %s  return %s  %.0f rpm  %dx%d%s\n",
                s["address"].get<std::string>().c_str(), s["port"].get<int>(),
                s["vendor"].get<std::string>().c_str(), s["model"].get<std::string>().c_str(),
                s["profile"].get<std::string>().c_str(),
                s["return_mode"].get<std::string>().c_str(), s["rpm"].get<double>(),
                s["rows"].get<int>(), s["columns"].get<int>(),
                s["layers"].get<int>() > 1 ? "x2 returns" : "");
    std::printf(
        "  packets %llu (auxiliary %llu), dropped %llu (lost %llu, rejected %llu, "
        "stale %llu)\n",
        s["packets"].get<unsigned long long>(), s["packets_auxiliary"].get<unsigned long long>(),
        s["packets_dropped"].get<unsigned long long>(), s["packets_lost"].get<unsigned long long>(),
        s["packets_rejected"].get<unsigned long long>(),
        s["packets_stale"].get<unsigned long long>());
    std::printf("  frames: %llu complete, %llu partial; stream restarts %llu\n",
                s["frames_complete"].get<unsigned long long>(),
                s["frames_partial"].get<unsigned long long>(),
                s["stream_restarts"].get<unsigned long long>());
    const auto& points = s["points_per_frame"];
    const auto& complete = s["frame_complete"];
    for (std::size_t i = 0; i < points.size(); ++i) {
      std::printf("    frame %3zu  %7zu points%s\n", i, points[i].get<std::size_t>(),
                  complete[i].get<bool>() ? "" : "  (partial)");
    }
  }
  for (const auto& u : report["unrouted"]) {
    std::printf(
        "unrecognised: %s:%d, %llu datagrams of %d bytes (no matching sensor or "
        "metadata)\n",
        u["address"].get<std::string>().c_str(), u["port"].get<int>(),
        u["packets"].get<unsigned long long>(), u["size"].get<int>());
  }
  for (const auto& w : report["warnings"])
    std::printf("warning: %s\n", w.get<std::string>().c_str());
  if (report["sensors"].empty()) std::printf("no lidar sensor found\n");
}

}  // namespace

void add_info_command(CLI::App& app) {
  auto* cmd = app.add_subcommand("info", "List the sensors, packets and frames in a capture");
  auto args = std::make_shared<CaptureArgs>();
  auto json = std::make_shared<bool>(false);
  add_capture_options(*cmd, *args);
  cmd->add_flag("--json", *json, "One JSON object on stdout");
  cmd->callback([args, json] {
    drivers::StreamRouter router(router_options(*args));
    FrameTally tally;
    const CaptureRead read = read_capture(*args, router, tally);
    const drivers::io::PcapStats& pcap = read.stats;
    nlohmann::json report;
    report["sensors"] = nlohmann::json::array();
    for (const auto& sensor : router.sensors())
      report["sensors"].push_back(describe(sensor, tally));
    report["unrouted"] = nlohmann::json::array();
    for (const auto& u : router.unrouted()) {
      report["unrouted"].push_back({{"address", drivers::io::format_ipv4(u.address)},
                                    {"port", u.port},
                                    {"size", u.size},
                                    {"packets", u.packets}});
    }
    report["warnings"] = router.warnings();
    report["capture"] = {{"frames", pcap.frames},
                         {"udp_packets", pcap.udp_packets},
                         {"non_udp", pcap.non_udp},
                         {"truncated", pcap.truncated},
                         {"malformed", pcap.malformed},
                         {"unreadable", pcap.unreadable},
                         {"reassembly_failed", pcap.reassembly_failed},
                         {"filtered_out", pcap.filtered_out},
                         {"read_error", read.error}};
    if (*json) {
      std::cout << report.dump() << "\n";
    } else {
      print_text(report);
    }
    throw_on_read_error(*args, read);
  });
}

}  // namespace ldn::apps
