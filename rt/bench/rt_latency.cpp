// End-to-end latency benchmark of the real-time path (not a test):
//   last packet of a frame dequeued by the pipeline -> sample received by a subscriber in
//   ANOTHER process over loopback DDS (config/cyclonedds-loopback.xml),
// plus publisher CPU per frame. A capture is replayed in a loop at its recorded speed.
//
//   bench_rt_latency PCAP [seconds=10] [model=auto] [port=2368] [metadata.json] [organized|dense]
//   bench_rt_latency PCAP [seconds=10] CONFIG.yaml
//
// The first form runs the pass-through filter; the second takes the sensor, the filter (a
// classical filter or the 4dn engine), the pipeline and the cloud layout from a configuration
// file (DDS domain and prefix are always the benchmark's own).
//
// The subscriber is forked before any DDS entity exists, so the two sides have separate
// Cyclone instances and the samples really cross the loopback interface.

#include <dds/dds.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <deque>
#include <map>
#include <string>
#include <vector>

#include "ldn/rt/assembler.hpp"
#include "ldn/rt/config.hpp"
#include "ldn/rt/dds_publisher.hpp"
#include "ldn/rt/factory.hpp"
#include "ldn/rt/pipeline.hpp"
#include "sensor_msgs/msg/PointCloud2.h"

namespace {

std::int64_t wall_ns() {
  return std::chrono::duration_cast<std::chrono::nanoseconds>(
             std::chrono::system_clock::now().time_since_epoch())
      .count();
}

/// Publishes through DDS and remembers, per frame stamp, the wall time of its last packet.
class TimedPublisher final : public ldn::rt::FramePublisher {
 public:
  explicit TimedPublisher(ldn::rt::DdsPublisher& inner) : inner_(inner) { log_.reserve(100000); }
  void prepare(const ldn::core::RangeImageGeometry& g) override { inner_.prepare(g); }
  ldn::rt::PublishStatus publish(const ldn::core::RangeImage& f,
                                 const ldn::rt::FilterResult& r) noexcept override {
    return inner_.publish(f, r);
  }
  ldn::rt::PublishStatus publish(const ldn::core::RangeImage& f, const ldn::rt::FilterResult& r,
                                 const ldn::rt::FrameTiming& t) noexcept override {
    // Convert the steady-clock packet time to the wall clock the subscriber stamps with.
    const std::int64_t last_packet_wall = wall_ns() - (ldn::rt::steady_now_ns() - t.last_packet_ns);
    if (log_.size() < log_.capacity()) log_.push_back({f.info.start_time_ns, last_packet_wall});
    return inner_.publish(f, r);
  }
  std::vector<std::pair<std::int64_t, std::int64_t>> log_;

 private:
  ldn::rt::DdsPublisher& inner_;
};

int subscriber(int fd, std::uint32_t domain, const std::string& topic_name, double seconds) {
  const dds_entity_t pp = dds_create_participant(domain, nullptr, nullptr);
  const dds_entity_t topic = dds_create_topic(pp, &sensor_msgs_msg_dds__PointCloud2__desc,
                                              topic_name.c_str(), nullptr, nullptr);
  dds_qos_t* qos = dds_create_qos();
  dds_qset_reliability(qos, DDS_RELIABILITY_RELIABLE, DDS_MSECS(100));
  dds_qset_history(qos, DDS_HISTORY_KEEP_LAST, 4);
  const dds_data_representation_id_t xcdr1[] = {DDS_DATA_REPRESENTATION_XCDR1};
  dds_qset_data_representation(qos, 1, xcdr1);
  const dds_entity_t reader = dds_create_reader(pp, topic, qos, nullptr);
  dds_delete_qos(qos);
  const dds_entity_t ws = dds_create_waitset(pp);
  const dds_entity_t rc = dds_create_readcondition(reader, DDS_ANY_STATE);
  dds_waitset_attach(ws, rc, 0);
  const auto until = std::chrono::steady_clock::now() + std::chrono::duration<double>(seconds + 15);
  FILE* out = fdopen(fd, "w");
  while (std::chrono::steady_clock::now() < until) {
    dds_waitset_wait(ws, nullptr, 0, DDS_MSECS(200));
    void* samples[1] = {nullptr};
    dds_sample_info_t info[1];
    while (dds_take(reader, samples, info, 1, 1) > 0) {
      const std::int64_t now = wall_ns();
      if (info[0].valid_data) {
        const auto* m = static_cast<const sensor_msgs_msg_dds__PointCloud2_*>(samples[0]);
        const std::int64_t stamp =
            static_cast<std::int64_t>(m->header.stamp.sec) * 1000000000 + m->header.stamp.nanosec;
        std::fprintf(out, "%lld %lld %u\n", static_cast<long long>(stamp),
                     static_cast<long long>(now), m->data._length);
        if (stamp == 0) {  // end marker from the publisher
          std::fclose(out);
          dds_delete(pp);
          return 0;
        }
      }
      dds_return_loan(reader, samples, 1);
    }
  }
  std::fclose(out);
  dds_delete(pp);
  return 0;
}

double pct(std::vector<double> v, double f) {
  if (v.empty()) return 0;
  std::sort(v.begin(), v.end());
  return v[std::min(v.size() - 1, static_cast<std::size_t>(f * (v.size() - 1) + 0.5))];
}

}  // namespace

int main(int argc, char** argv) {
  if (argc < 2) {
    std::fprintf(stderr,
                 "usage: %s PCAP [seconds] [model] [port] [metadata] [organized|dense]\n"
                 "       %s PCAP [seconds] CONFIG.yaml\n",
                 argv[0], argv[0]);
    return 2;
  }
  const std::string pcap = argv[1];
  const double seconds = argc > 2 ? std::atof(argv[2]) : 10.0;
  const std::string third = argc > 3 ? argv[3] : "auto";
  const bool from_config = third.size() > 5 && third.substr(third.size() - 5) == ".yaml";
  ldn::rt::Config config;
  if (from_config) {
    try {
      config = ldn::rt::load_config(third);
    } catch (const std::exception& e) {
      std::fprintf(stderr, "%s\n", e.what());
      return 2;
    }
  } else {
    config.sensor.model = third;
    config.sensor.port = static_cast<std::uint16_t>(argc > 4 ? std::atoi(argv[4]) : 2368);
    if (argc > 5 && std::string(argv[5]) != "-") config.sensor.metadata = argv[5];
    config.dds.layout = argc > 6 && std::string(argv[6]) == "dense"
                            ? ldn::rt::CloudLayout::kDense
                            : ldn::rt::CloudLayout::kOrganized;
  }
  const ldn::rt::SensorConfig& sensor = config.sensor;
  const bool dense = config.dds.layout == ldn::rt::CloudLayout::kDense;
  ldn::rt::keep_dds_samples_in_heap();
  if (std::getenv("CYCLONEDDS_URI") == nullptr) {
    setenv("CYCLONEDDS_URI", "file://" LDN_BENCH_SOURCE_DIR "/config/cyclonedds-loopback.xml", 1);
  }
  const std::uint32_t domain = 150 + static_cast<std::uint32_t>(getpid() % 50);
  ldn::rt::DdsConfig dds;
  dds.layout = config.dds.layout;
  dds.domain = domain;
  dds.prefix = "bench_" + std::to_string(getpid());
  dds.status = false;
  const std::string topic = ldn::rt::dds_topic_name(dds.prefix, "points");

  int fds[2];
  if (pipe(fds) != 0) return 1;
  const pid_t child = fork();
  if (child == 0) {
    close(fds[0]);
    return subscriber(fds[1], domain, topic, seconds);
  }
  close(fds[1]);

  ldn::rt::DdsPublisher dds_publisher(dds);
  TimedPublisher publisher(dds_publisher);
  if (!dds_publisher.wait_for_readers(1, std::chrono::seconds(20))) {
    std::fprintf(stderr, "subscriber did not match\n");
    return 1;
  }
  ldn::rt::ReplayOptions replay;
  replay.rate = 1.0;
  replay.loop = true;
  replay.filter = ldn::rt::udp_filter(sensor);
  ldn::rt::PipelineParts parts;
  parts.source = std::make_unique<ldn::rt::PcapSource>(pcap, replay);
  parts.assembler = std::make_unique<ldn::rt::RouterAssembler>(ldn::rt::router_options(sensor));
  parts.filter = ldn::rt::make_filter(config.filter);
  const std::string filter_name = parts.filter->name();
  if (config.pipeline.degraded_enabled) parts.fallback = ldn::rt::make_fallback(config.filter);
  parts.publisher = &publisher;
  ldn::rt::PipelineConfig pc = config.pipeline;
  pc.stats_period_s = 0;
  ldn::rt::Pipeline pipeline(pc, std::move(parts));
  if (auto g = ldn::rt::probe_geometry(pcap, ldn::rt::router_options(sensor), replay.filter)) {
    pipeline.prepare(*g);
  }
  pipeline.start();
  std::this_thread::sleep_for(std::chrono::duration<double>(seconds));
  pipeline.request_stop();
  pipeline.wait();
  pipeline.join();
  // End marker: a frame stamped 0.
  {
    ldn::core::RangeImage marker({2, 2, 1});
    ldn::rt::FilterResult r;
    r.prepare(marker.geometry());
    for (int i = 0; i < 20; ++i) {
      if (dds_publisher.publish(marker, r) == ldn::rt::PublishStatus::kOk) break;
    }
  }
  FILE* in = fdopen(fds[0], "r");
  // Stamps repeat when a capture loops (decoders that use the sensor's own clock), so samples
  // are matched to frames in order, per stamp.
  std::map<std::int64_t, std::deque<std::int64_t>> received;
  long long stamp = 0, now = 0;
  unsigned bytes = 0;
  std::size_t sample_bytes = 0;
  while (std::fscanf(in, "%lld %lld %u", &stamp, &now, &bytes) == 3) {
    if (stamp != 0) {
      received[stamp].push_back(now);
      sample_bytes = bytes;
    }
  }
  std::fclose(in);
  waitpid(child, nullptr, 0);

  std::vector<double> lat;
  for (const auto& [s, last_packet] : publisher.log_) {
    const auto it = received.find(s);
    if (it != received.end() && !it->second.empty()) {
      lat.push_back((it->second.front() - last_packet) / 1e6);
      it->second.pop_front();
    }
  }
  const auto snap = pipeline.snapshot();
  std::printf("capture %s, filter %s, %s cloud of %zu bytes, %.0f s\n", pcap.c_str(),
              filter_name.c_str(), dense ? "dense" : "organized", sample_bytes, seconds);
  std::printf("frames assembled %llu, published %llu, dropped %llu, received %zu (%.1f %%)\n",
              static_cast<unsigned long long>(snap.frames_assembled),
              static_cast<unsigned long long>(snap.frames_published),
              static_cast<unsigned long long>(snap.frames_dropped), lat.size(),
              snap.frames_published ? 100.0 * lat.size() / snap.frames_published : 0.0);
  std::printf("last packet -> subscriber: p50 %.2f ms, p99 %.2f ms, max %.2f ms\n", pct(lat, 0.5),
              pct(lat, 0.99), lat.empty() ? 0.0 : *std::max_element(lat.begin(), lat.end()));
  std::printf("filter stage: p50 %.2f ms p99 %.2f ms; deadline misses %llu, degraded frames %llu\n",
              snap.latency[2].p50_ms, snap.latency[2].p99_ms,
              static_cast<unsigned long long>(snap.deadline_misses),
              static_cast<unsigned long long>(snap.degraded_frames));
  std::printf("publish stage: p50 %.2f ms p99 %.2f ms; publisher CPU %.2f ms per frame\n",
              snap.latency[3].p50_ms, snap.latency[3].p99_ms,
              snap.frames_published ? snap.publish_cpu_ns / 1e6 / snap.frames_published : 0.0);
  return 0;
}
