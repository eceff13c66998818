// lidar-denoise echo: subscribe to a sensor_msgs/PointCloud2 topic, decode each sample's point
// bytes per the ROS message definition (field list, offsets, strides), report what arrived.
// --raw keeps each sample's serialized payload exactly as it came off DDS, with the command's
// own decoding of it beside (for checks by other decoders).

#include <dds/dds.h>
#include <dds/ddsi/ddsi_serdata.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <csignal>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <memory>
#include <nlohmann/json.hpp>
#include <stdexcept>
#include <string>
#include <thread>
#include <vector>

#include "commands.hpp"
#include "frame_gaps.hpp"
#include "ldn/msg/PipelineStatus.h"
#include "sensor_msgs/msg/PointCloud2.h"

namespace ldn::apps {
namespace {

struct EchoArgs {
  std::string topic;
  std::uint64_t count = 0;
  double timeout_s = 10.0;
  std::string out;
  std::string raw;
  std::string type = "sensor_msgs/msg/PointCloud2";
  bool json = false;
  std::uint32_t domain = 0;
  bool domain_set = false;
};

volatile std::sig_atomic_t g_stop = 0;
extern "C" void on_echo_signal(int) { g_stop = 1; }

constexpr std::uint8_t kFloat32 = 7;

/// Where x, y, z and intensity live in a point, from the message's own field list.
struct Layout {
  int x = -1, y = -1, z = -1, intensity = -1;
};

Layout find_layout(const sensor_msgs_msg_dds__PointCloud2_& msg) {
  Layout l;
  for (std::uint32_t i = 0; i < msg.fields._length; ++i) {
    const auto& f = msg.fields._buffer[i];
    if (f.datatype != kFloat32 || f.count < 1 || f.name == nullptr) continue;
    if (f.offset + 4 > msg.point_step) continue;  // a field outside the point: ignore it
    const int off = static_cast<int>(f.offset);
    if (std::strcmp(f.name, "x") == 0) l.x = off;
    if (std::strcmp(f.name, "y") == 0) l.y = off;
    if (std::strcmp(f.name, "z") == 0) l.z = off;
    if (std::strcmp(f.name, "intensity") == 0) l.intensity = off;
  }
  return l;
}

float load_f32(const std::uint8_t* p, bool big_endian) {
  std::uint32_t v = big_endian ? (std::uint32_t{p[0]} << 24 | std::uint32_t{p[1]} << 16 |
                                  std::uint32_t{p[2]} << 8 | p[3])
                               : (std::uint32_t{p[3]} << 24 | std::uint32_t{p[2]} << 16 |
                                  std::uint32_t{p[1]} << 8 | p[0]);
  float f;
  std::memcpy(&f, &v, sizeof(f));
  return f;
}

struct Point {
  float x, y, z, intensity;
};

/// The valid (finite x/y/z) points of a cloud, honouring height, width, row_step, point_step.
/// Throws on a message whose sizes are inconsistent (never reads outside `data`).
std::vector<Point> decode_points(const sensor_msgs_msg_dds__PointCloud2_& msg) {
  const Layout l = find_layout(msg);
  if (l.x < 0 || l.y < 0 || l.z < 0) throw std::runtime_error("cloud has no float32 x/y/z fields");
  const std::uint64_t need_row = static_cast<std::uint64_t>(msg.width) * msg.point_step;
  if (msg.row_step < need_row ||
      static_cast<std::uint64_t>(msg.height) * msg.row_step > msg.data._length) {
    throw std::runtime_error("cloud sizes inconsistent: height " + std::to_string(msg.height) +
                             " x row_step " + std::to_string(msg.row_step) + " > data " +
                             std::to_string(msg.data._length));
  }
  std::vector<Point> points;
  points.reserve(static_cast<std::size_t>(msg.height) * msg.width);
  for (std::uint32_t r = 0; r < msg.height; ++r) {
    const std::uint8_t* row = msg.data._buffer + static_cast<std::size_t>(r) * msg.row_step;
    for (std::uint32_t c = 0; c < msg.width; ++c) {
      const std::uint8_t* p = row + static_cast<std::size_t>(c) * msg.point_step;
      Point pt{load_f32(p + l.x, msg.is_bigendian), load_f32(p + l.y, msg.is_bigendian),
               load_f32(p + l.z, msg.is_bigendian),
               l.intensity >= 0 ? load_f32(p + l.intensity, msg.is_bigendian) : 0.0f};
      if (std::isfinite(pt.x) && std::isfinite(pt.y) && std::isfinite(pt.z)) points.push_back(pt);
    }
  }
  return points;
}

void write_bin(const std::filesystem::path& path, const std::vector<Point>& points) {
  std::ofstream out(path, std::ios::binary);
  for (const auto& p : points) {
    const float v[4] = {p.x, p.y, p.z, p.intensity};
    out.write(reinterpret_cast<const char*>(v), sizeof(v));
  }
  if (!out) throw std::runtime_error(path.string() + ": cannot write");
}

void write_pcd(const std::filesystem::path& path, const std::vector<Point>& points) {
  std::ofstream out(path, std::ios::binary);
  out << "# .PCD v0.7 - Point Cloud Data file format\nVERSION 0.7\nFIELDS x y z intensity\n"
         "SIZE 4 4 4 4\nTYPE F F F F\nCOUNT 1 1 1 1\nWIDTH "
      << points.size() << "\nHEIGHT 1\nVIEWPOINT 0 0 0 1 0 0 0\nPOINTS " << points.size()
      << "\nDATA binary\n";
  for (const auto& p : points) {
    const float v[4] = {p.x, p.y, p.z, p.intensity};
    out.write(reinterpret_cast<const char*>(v), sizeof(v));
  }
  if (!out) throw std::runtime_error(path.string() + ": cannot write");
}

double percentile(std::vector<double> values, double fraction) {
  if (values.empty()) return 0.0;
  std::sort(values.begin(), values.end());
  const auto rank = static_cast<std::size_t>(std::ceil(fraction * values.size()));
  return values[std::min(values.size() - 1, rank == 0 ? 0 : rank - 1)];
}

std::string dds_name(const std::string& topic) {
  if (topic.rfind("rt/", 0) == 0) return topic;
  std::string t = topic;
  while (!t.empty() && t.front() == '/') t.erase(t.begin());
  if (t.empty()) throw std::runtime_error("--topic: empty topic name");
  return "rt/" + t;
}

constexpr const char* kCloudType = "sensor_msgs/msg/PointCloud2";
constexpr const char* kStatusType = "ldn/msg/PipelineStatus";

void write_file(const std::filesystem::path& path, const void* data, std::size_t size) {
  std::ofstream out(path, std::ios::binary);
  out.write(static_cast<const char*>(data), static_cast<std::streamsize>(size));
  if (!out) throw std::runtime_error(path.string() + ": cannot write");
}

void write_json(const std::filesystem::path& path, const nlohmann::json& j) {
  const std::string text = j.dump(1) + "\n";
  write_file(path, text.data(), text.size());
}

/// The command's own decoding of a cloud (every field; the point bytes go to .bin / .cdr).
nlohmann::json cloud_view(const sensor_msgs_msg_dds__PointCloud2_& m) {
  nlohmann::json fields = nlohmann::json::array();
  for (std::uint32_t i = 0; i < m.fields._length; ++i) {
    const auto& f = m.fields._buffer[i];
    fields.push_back({{"name", f.name != nullptr ? f.name : ""},
                      {"offset", f.offset},
                      {"datatype", f.datatype},
                      {"count", f.count}});
  }
  return {{"stamp", {{"sec", m.header.stamp.sec}, {"nanosec", m.header.stamp.nanosec}}},
          {"frame_id", m.header.frame_id != nullptr ? m.header.frame_id : ""},
          {"height", m.height},
          {"width", m.width},
          {"fields", fields},
          {"is_bigendian", m.is_bigendian},
          {"point_step", m.point_step},
          {"row_step", m.row_step},
          {"data_length", m.data._length},
          {"is_dense", m.is_dense}};
}

nlohmann::json status_view(const ldn_msg_dds__PipelineStatus_& s) {
  nlohmann::json latencies = nlohmann::json::array();
  for (std::uint32_t i = 0; i < s.latencies._length; ++i) {
    const auto& l = s.latencies._buffer[i];
    latencies.push_back({{"stage", l.stage != nullptr ? l.stage : ""},
                         {"samples", l.samples},
                         {"p50_ms", l.p50_ms},
                         {"p99_ms", l.p99_ms},
                         {"max_ms", l.max_ms}});
  }
  return {{"stamp", {{"sec", s.stamp.sec}, {"nanosec", s.stamp.nanosec}}},
          {"frame_id", s.frame_id != nullptr ? s.frame_id : ""},
          {"packets", s.packets},
          {"kernel_drops", s.kernel_drops},
          {"ring_drops", s.ring_drops},
          {"packets_lost", s.packets_lost},
          {"packets_rejected", s.packets_rejected},
          {"frames_assembled", s.frames_assembled},
          {"frames_partial", s.frames_partial},
          {"frames_dropped", s.frames_dropped},
          {"frames_filtered", s.frames_filtered},
          {"frames_published", s.frames_published},
          {"publish_timeouts", s.publish_timeouts},
          {"deadline_misses", s.deadline_misses},
          {"consecutive_misses", s.consecutive_misses},
          {"degraded", s.degraded},
          {"degraded_switches", s.degraded_switches},
          {"latencies", latencies}};
}

struct EchoTotals {
  std::uint64_t frames = 0, points = 0, bytes = 0;
  std::uint32_t last_height = 0, last_width = 0;
  std::vector<double> latencies_ms;
  double first_s = 0.0, last_s = 0.0;
  FrameGapCounter gaps;  ///< clouds the publisher sent that never arrived
};

/// Frees a sample's contents however the handling below ends.
template <typename T>
struct SampleGuard {
  T sample{};
  const dds_topic_descriptor_t* descriptor;
  explicit SampleGuard(const dds_topic_descriptor_t* d) : descriptor(d) {}
  ~SampleGuard() { dds_sample_free(&sample, descriptor, DDS_FREE_CONTENTS); }
  SampleGuard(const SampleGuard&) = delete;
  SampleGuard& operator=(const SampleGuard&) = delete;
};

void on_cloud(const ddsi_serdata* sd, const EchoArgs& args, const std::string& stem,
              EchoTotals& t) {
  SampleGuard<sensor_msgs_msg_dds__PointCloud2_> guard(&sensor_msgs_msg_dds__PointCloud2__desc);
  if (!ddsi_serdata_to_sample(sd, &guard.sample, nullptr, nullptr)) {
    throw std::runtime_error("a PointCloud2 sample could not be deserialized");
  }
  const auto& msg = guard.sample;
  const auto now_wall = std::chrono::system_clock::now().time_since_epoch();
  const double stamp_s = msg.header.stamp.sec + msg.header.stamp.nanosec * 1e-9;
  t.latencies_ms.push_back((std::chrono::duration<double>(now_wall).count() - stamp_s) * 1000.0);
  t.gaps.on_frame(static_cast<std::int64_t>(msg.header.stamp.sec) * 1'000'000'000 +
                  msg.header.stamp.nanosec);
  const std::vector<Point> points = decode_points(msg);
  if (!args.out.empty()) {
    write_bin(std::filesystem::path(args.out) / (stem + ".bin"), points);
    write_pcd(std::filesystem::path(args.out) / (stem + ".pcd"), points);
  }
  if (!args.raw.empty())
    write_json(std::filesystem::path(args.raw) / (stem + ".json"), cloud_view(msg));
  t.points += points.size();
  t.bytes += msg.data._length;
  t.last_height = msg.height;
  t.last_width = msg.width;
  if (!args.json) {
    std::printf("frame %llu: %zu points (%ux%u), stamp %d.%09u\n",
                static_cast<unsigned long long>(t.frames + 1), points.size(), msg.height, msg.width,
                msg.header.stamp.sec, msg.header.stamp.nanosec);
  }
}

void on_status(const ddsi_serdata* sd, const EchoArgs& args, const std::string& stem,
               EchoTotals& t) {
  SampleGuard<ldn_msg_dds__PipelineStatus_> guard(&ldn_msg_dds__PipelineStatus__desc);
  if (!ddsi_serdata_to_sample(sd, &guard.sample, nullptr, nullptr)) {
    throw std::runtime_error("a PipelineStatus sample could not be deserialized");
  }
  const nlohmann::json view = status_view(guard.sample);
  if (!args.raw.empty()) write_json(std::filesystem::path(args.raw) / (stem + ".json"), view);
  if (!args.json)
    std::printf("status %llu: %s\n", static_cast<unsigned long long>(t.frames + 1),
                view.dump().c_str());
}

/// Takes one sample if there is one: keeps its bytes (--raw) and hands it to its decoder.
bool take_one(dds_entity_t reader, const EchoArgs& args, bool status, EchoTotals& t,
              std::chrono::steady_clock::time_point start) {
  ddsi_serdata* sd = nullptr;
  dds_sample_info_t info;
  if (dds_takecdr(reader, &sd, 1, &info, DDS_ANY_STATE) <= 0) return false;
  struct Unref {
    ddsi_serdata* sd;
    ~Unref() { ddsi_serdata_unref(sd); }
  } unref{sd};
  if (!info.valid_data) return true;
  char stem[32];
  std::snprintf(stem, sizeof(stem), "%06llu", static_cast<unsigned long long>(t.frames));
  if (!args.raw.empty()) {
    std::vector<std::uint8_t> bytes(ddsi_serdata_size(sd));
    ddsi_serdata_to_ser(sd, 0, bytes.size(), bytes.data());
    write_file(std::filesystem::path(args.raw) / (std::string(stem) + ".cdr"), bytes.data(),
               bytes.size());
  }
  if (status) {
    on_status(sd, args, stem, t);
  } else {
    on_cloud(sd, args, stem, t);
  }
  const double now_s =
      std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  if (t.frames == 0) t.first_s = now_s;
  t.last_s = now_s;
  ++t.frames;
  return true;
}

dds_entity_t create_reader(dds_entity_t participant, const std::string& topic_name, bool status) {
  const dds_topic_descriptor_t* descriptor = status ? &ldn_msg_dds__PipelineStatus__desc
                                                    : &sensor_msgs_msg_dds__PointCloud2__desc;
  const dds_entity_t topic =
      dds_create_topic(participant, descriptor, topic_name.c_str(), nullptr, nullptr);
  if (topic < 0) {
    throw std::runtime_error("DDS: cannot create topic " + topic_name + ": " +
                             dds_strretcode(topic));
  }
  dds_qos_t* qos = dds_create_qos();
  dds_qset_reliability(qos, DDS_RELIABILITY_RELIABLE, DDS_MSECS(100));
  dds_qset_history(qos, DDS_HISTORY_KEEP_LAST, 8);
  const dds_data_representation_id_t xcdr1[] = {DDS_DATA_REPRESENTATION_XCDR1};
  dds_qset_data_representation(qos, 1, xcdr1);
  const dds_entity_t reader = dds_create_reader(participant, topic, qos, nullptr);
  dds_delete_qos(qos);
  if (reader < 0)
    throw std::runtime_error("DDS: cannot create reader: " + std::string(dds_strretcode(reader)));
  return reader;
}

/// rt/<prefix>/status beside rt/<prefix>/<name>: where the publisher counts its frames.
std::string status_topic_of(const std::string& dds_topic) {
  return dds_topic.substr(0, dds_topic.rfind('/')) + "/status";
}

/// A reader of the publisher's status beside a cloud topic; 0 (no gap count) when it cannot be
/// created.
dds_entity_t status_reader_of(dds_entity_t participant, const std::string& cloud_topic) {
  try {
    return create_reader(participant, status_topic_of(cloud_topic), true);
  } catch (const std::runtime_error&) {
    return 0;
  }
}

void take_statuses(dds_entity_t reader, FrameGapCounter& gaps) {
  if (reader <= 0) return;
  while (true) {
    void* samples[1] = {nullptr};
    dds_sample_info_t info[1];
    if (dds_take(reader, samples, info, 1, 1) <= 0) return;
    if (info[0].valid_data) {
      const auto* s = static_cast<const ldn_msg_dds__PipelineStatus_*>(samples[0]);
      gaps.on_status(s->frames_sent,
                     static_cast<std::int64_t>(s->last_frame_stamp.sec) * 1'000'000'000 +
                         s->last_frame_stamp.nanosec);
    }
    dds_return_loan(reader, samples, 1);
  }
}

/// What the subscription lost: by the publisher's count, and Cyclone's sample-lost status.
nlohmann::json losses(dds_entity_t reader, dds_entity_t status_reader, FrameGapCounter& gaps) {
  take_statuses(status_reader, gaps);
  gaps.finish();
  dds_sample_lost_status_t lost{};
  (void)dds_get_sample_lost_status(reader, &lost);
  return {
      {"frames_missed", gaps.missed()}, {"gaps", gaps.gaps()}, {"samples_lost", lost.total_count}};
}

void print_totals(const EchoArgs& args, const std::string& topic_name, std::uint32_t domain,
                  dds_entity_t reader, dds_entity_t status_reader, EchoTotals& t) {
  const double rate = t.frames > 1 && t.last_s > t.first_s ? (t.frames - 1) / (t.last_s - t.first_s)
                                                           : 0.0;
  nlohmann::json j = {{"topic", topic_name},
                      {"type", args.type},
                      {"domain", domain},
                      {"frames", t.frames},
                      {"points", t.points},
                      {"bytes", t.bytes},
                      {"rate_hz", rate},
                      {"latency_ms_p50", percentile(t.latencies_ms, 0.50)},
                      {"latency_ms_p99", percentile(t.latencies_ms, 0.99)},
                      {"last_height", t.last_height},
                      {"last_width", t.last_width}};
  j.update(losses(reader, status_reader, t.gaps));
  if (args.json) {
    std::cout << j.dump() << "\n";
  } else {
    std::printf(
        "%llu frames, %llu points, %.2f Hz, latency p50 %.2f ms p99 %.2f ms; missed %llu frames "
        "in %llu gaps (publisher's count), DDS samples lost %u\n",
        static_cast<unsigned long long>(t.frames), static_cast<unsigned long long>(t.points), rate,
        percentile(t.latencies_ms, 0.50), percentile(t.latencies_ms, 0.99),
        j["frames_missed"].get<unsigned long long>(), j["gaps"].get<unsigned long long>(),
        j["samples_lost"].get<unsigned>());
  }
}

void run_echo(const EchoArgs& args) {
  if (args.type != kCloudType && args.type != kStatusType) {
    throw std::runtime_error("--type: expected " + std::string(kCloudType) + " or " + kStatusType +
                             ", got '" + args.type + "'");
  }
  const bool status = args.type == kStatusType;
  if (status && !args.out.empty()) throw std::runtime_error("--out: clouds only");
  const std::string topic_name = dds_name(args.topic);
  std::uint32_t domain = args.domain;
  if (!args.domain_set) {
    if (const char* env = std::getenv("ROS_DOMAIN_ID"); env != nullptr && *env != '\0') {
      domain = static_cast<std::uint32_t>(std::strtoul(env, nullptr, 10));
    }
  }
  if (!args.out.empty()) std::filesystem::create_directories(args.out);
  if (!args.raw.empty()) std::filesystem::create_directories(args.raw);
  const dds_entity_t participant = dds_create_participant(domain, nullptr, nullptr);
  if (participant < 0) {
    throw std::runtime_error(std::string("DDS: cannot create a participant in domain ") +
                             std::to_string(domain) + ": " + dds_strretcode(participant));
  }
  struct Guard {
    dds_entity_t e;
    ~Guard() { dds_delete(e); }
  } guard{participant};
  const dds_entity_t reader = create_reader(participant, topic_name, status);
  // The gap count needs the publisher's frame count, which its status topic carries.
  const dds_entity_t status_reader = status ? 0 : status_reader_of(participant, topic_name);

  struct sigaction action {};
  action.sa_handler = on_echo_signal;
  sigemptyset(&action.sa_mask);
  sigaction(SIGINT, &action, nullptr);
  sigaction(SIGTERM, &action, nullptr);

  EchoTotals totals;
  const auto start = std::chrono::steady_clock::now();
  const auto deadline = start + std::chrono::milliseconds(static_cast<long>(args.timeout_s * 1000));
  while (g_stop == 0 && (args.count == 0 || totals.frames < args.count) &&
         std::chrono::steady_clock::now() < deadline) {
    take_statuses(status_reader, totals.gaps);
    if (!take_one(reader, args, status, totals, start)) {
      std::this_thread::sleep_for(std::chrono::milliseconds(2));
    }
  }
  print_totals(args, topic_name, domain, reader, status_reader, totals);
  if (totals.frames == 0) {
    throw std::runtime_error("no samples on " + topic_name + " (domain " + std::to_string(domain) +
                             ") within " + std::to_string(args.timeout_s) + " s");
  }
}

}  // namespace

void add_echo_command(CLI::App& app) {
  auto* cmd = app.add_subcommand(
      "echo", "Subscribe to a PointCloud2 topic and report frames, points, rate and latency");
  auto args = std::make_shared<EchoArgs>();
  cmd->add_option("--topic", args->topic, "ROS topic name, e.g. lidar/points (or rt/lidar/points)")
      ->required();
  cmd->add_option("--count", args->count, "Stop after N frames (0 = until the timeout)")
      ->default_val(0);
  cmd->add_option("--timeout", args->timeout_s, "Stop after S seconds")->default_val(10.0);
  cmd->add_option("--out", args->out, "Write every cloud as NNNNNN.bin (KITTI) and NNNNNN.pcd");
  cmd->add_option("--raw", args->raw,
                  "Write every sample's serialized payload as received (NNNNNN.cdr: CDR with its "
                  "encapsulation header) and the command's own decoding of it (NNNNNN.json)");
  cmd->add_option("--type", args->type,
                  "Message type: sensor_msgs/msg/PointCloud2 or "
                  "ldn/msg/PipelineStatus (the <prefix>/status topic)")
      ->default_val("sensor_msgs/msg/PointCloud2");
  cmd->add_option("--domain", args->domain, "DDS domain (default: ROS_DOMAIN_ID or 0)")
      ->each([args](const std::string&) { args->domain_set = true; });
  cmd->add_flag("--json", args->json,
                "Print one JSON object: frames, points, bytes, rate_hz, latency_ms_p50, "
                "latency_ms_p99, frames_missed and gaps (by the publisher's frame count on "
                "<prefix>/status), samples_lost (DDS sample-lost status)");
  cmd->footer(
      "Latency is receive time minus header.stamp. With sensor.time_source receive (the "
      "default) the stamp is the host receive time of the frame's first packet: latency is then "
      "the rotation plus filtering and DDS, for a live sensor or a paced replay (which "
      "restamps), not for --rate max. With time_source sensor it is wall time only for a "
      "PTP/GPS-synchronised sensor. Exit status 1 when nothing arrived.");
  cmd->callback([args] { run_echo(*args); });
}

}  // namespace ldn::apps
