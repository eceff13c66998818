// Decode throughput: the bytes of real captures -> complete range images, for every Velodyne
// model and every shared Ouster profile (legacy, RNG19, low bandwidth, dual).
//
// Reported per benchmark: microseconds per rotation ("us_per_rotation": the time of one pass
// over the capture's packets divided by the frames released, partial ones at the capture's
// ends included; "us_per_360deg": the same time divided by the rotations its decoded packets
// make, packets decoded / packets per rotation, the stricter figure) and decoded points per
// second. Captures come from ../shared/data; a benchmark whose capture is absent is skipped
// with a message.
//
//   build/bench/bench_decode --benchmark_repetitions=5 --benchmark_report_aggregates_only=true

#include <benchmark/benchmark.h>

#include <filesystem>
#include <memory>
#include <span>
#include <string>
#include <vector>

#include "ldn/drivers/io/pcap.hpp"
#include "ldn/drivers/ouster/decoder.hpp"
#include "ldn/drivers/ouster/metadata.hpp"
#include "ldn/drivers/velodyne/decoder.hpp"

namespace {

namespace io = ldn::drivers::io;
namespace velodyne = ldn::drivers::velodyne;
namespace ouster = ldn::drivers::ouster;

const std::filesystem::path kData = LDN_SHARED_DATA_DIR;

struct StoredPacket {
  std::vector<std::uint8_t> bytes;
  std::int64_t time_ns = 0;
};

std::vector<StoredPacket> load_packets(const std::filesystem::path& path, std::size_t size) {
  std::vector<StoredPacket> packets;
  io::PcapReader reader(path);
  io::UdpPacket packet;
  while (reader.next(packet)) {
    if (packet.payload.size() != size) continue;
    packets.push_back({{packet.payload.begin(), packet.payload.end()}, packet.timestamp_ns});
  }
  return packets;
}

/// Counts what a decoder releases; copies nothing, like the pipeline's swap-based sink.
struct CountingSink : ldn::drivers::FrameSink {
  std::size_t frames = 0;
  std::size_t points = 0;
  void on_frame(ldn::core::RangeImage& frame) noexcept override {
    ++frames;
    points += frame.count_valid();
  }
};

template <typename MakeDecoder>
void run_decode(benchmark::State& state, const std::vector<StoredPacket>& packets,
                MakeDecoder make) {
  std::size_t rotations = 0;
  double whole_rotations = 0.0;
  std::size_t points = 0;
  for (auto _ : state) {
    state.PauseTiming();
    auto decoder = make();
    CountingSink sink;
    state.ResumeTiming();
    for (const auto& p : packets) decoder->feed(p.bytes, p.time_ns, sink);
    decoder->flush(sink);
    rotations += sink.frames;
    points += sink.points;
    // The partial frames at a capture's ends count as frames above; here the packets decide.
    const std::uint32_t per_rotation = decoder->sensor().packets_per_frame;
    if (per_rotation > 0) {
      whole_rotations += static_cast<double>(decoder->stats().packets_decoded) / per_rotation;
    }
  }
  state.counters["us_per_rotation"] =
      benchmark::Counter(static_cast<double>(rotations) / 1e6,
                         benchmark::Counter::kIsRate | benchmark::Counter::kInvert);
  state.counters["us_per_360deg"] = benchmark::Counter(
      whole_rotations / 1e6, benchmark::Counter::kIsRate | benchmark::Counter::kInvert);
  state.counters["points_per_s"] =
      benchmark::Counter(static_cast<double>(points), benchmark::Counter::kIsRate);
  state.counters["rotations_per_iter"] =
      static_cast<double>(rotations) / static_cast<double>(state.iterations());
}

/// As the product's factory builds it: from the stream's first packets (rpm and, for VLS-128,
/// the firing cycle measured over them).
std::unique_ptr<velodyne::VelodyneDecoder> make_velodyne_decoder(
    const velodyne::DecoderConfig& config, const std::vector<StoredPacket>& packets) {
  std::vector<std::span<const std::uint8_t>> first;
  for (std::size_t i = 0; i < packets.size() && i < 64; ++i) first.emplace_back(packets[i].bytes);
  return velodyne::make_decoder(config, first);
}

void velodyne_capture(benchmark::State& state, const std::string& relative) {
  const auto path = kData / relative;
  if (!std::filesystem::exists(path)) {
    state.SkipWithError(("shared data not found: " + path.string()).c_str());
    return;
  }
  const auto packets = load_packets(path, velodyne::kDataPacketSize);
  run_decode(state, packets,
             [&] { return make_velodyne_decoder(velodyne::DecoderConfig{}, packets); });
}

/// Ouster: the capture's own packets, as recorded (most shared captures hold one frame, the
/// low-bandwidth OS-1-128 three); each iteration decodes them all into a fresh decoder.
void ouster_capture(benchmark::State& state, const std::string& pcap, const std::string& json) {
  const auto path = kData / pcap;
  const auto meta_path = kData / json;
  if (!std::filesystem::exists(path) || !std::filesystem::exists(meta_path)) {
    state.SkipWithError(("shared data not found: " + path.string()).c_str());
    return;
  }
  const auto metadata = ouster::load_metadata(meta_path);
  const auto packets = load_packets(path, ouster::lidar_packet_size(metadata));
  run_decode(state, packets,
             [&] { return ouster::make_decoder(metadata, ouster::DecoderConfig{}); });
}

/// The bundled HDL-64E capture (simulated packets: no real HDL-64E capture is shared) with the
/// ideal calibration its simulation used.
void hdl64e_capture(benchmark::State& state) {
  const std::filesystem::path root = LDN_SOURCE_DIR;
  const auto packets = load_packets(root / "pcaps/snowy_hdl64e.pcap", velodyne::kDataPacketSize);
  velodyne::DecoderConfig config;
  config.calibration = root / "config/calibration/hdl64e-ideal.yaml";
  config.model = velodyne::Model::kHdl64eS3;
  run_decode(state, packets, [&] { return make_velodyne_decoder(config, packets); });
}

BENCHMARK_CAPTURE(velodyne_capture, VLP16, "velodyne/veloview/vlp-16-test-90deg-1-50-frames.pcap")
    ->Unit(benchmark::kMillisecond);
BENCHMARK_CAPTURE(velodyne_capture, VLP16_dual, "velodyne/nebula/vlp16/1673400471837873222.pcap")
    ->Unit(benchmark::kMillisecond);
BENCHMARK_CAPTURE(velodyne_capture, HDL32E, "velodyne/veloview/monterey-first-100-packets.pcap")
    ->Unit(benchmark::kMillisecond);
BENCHMARK_CAPTURE(velodyne_capture, VLP32C, "velodyne/nebula/vlp32/1713492677464078412.pcap")
    ->Unit(benchmark::kMillisecond);
BENCHMARK_CAPTURE(velodyne_capture, VLS128, "velodyne/nebula/vls128/1614315746471294674.pcap")
    ->Unit(benchmark::kMillisecond);
BENCHMARK(hdl64e_capture)->Unit(benchmark::kMillisecond);
BENCHMARK_CAPTURE(ouster_capture, OS1_64_legacy, "ouster/pcaps/OS-1-64_1024x10_fw20.pcap",
                  "ouster/pcaps/OS-1-64_sensor_config_reduced.json")
    ->Unit(benchmark::kMillisecond);
BENCHMARK_CAPTURE(ouster_capture, OS1_32_legacy, "ouster/pcaps/OS-1-32-G_v2.1.1_1024x10.pcap",
                  "ouster/pcaps/OS-1-32-G_v2.1.1_1024x10.json")
    ->Unit(benchmark::kMillisecond);
BENCHMARK_CAPTURE(ouster_capture, OS2_128_rng19, "ouster/pcaps/OS-2-128-U1_v2.3.0_1024x10.pcap",
                  "ouster/pcaps/OS-2-128-U1_v2.3.0_1024x10.json")
    ->Unit(benchmark::kMillisecond);
BENCHMARK_CAPTURE(ouster_capture, OS1_128_low_bandwidth,
                  "ouster/pcaps/OS-1-128_v2.3.0_1024x10_lb_n3.pcap",
                  "ouster/pcaps/OS-1-128_v2.3.0_1024x10.json")
    ->Unit(benchmark::kMillisecond);
BENCHMARK_CAPTURE(ouster_capture, OS0_128_low_bandwidth,
                  "ouster/pcaps/OS-0-128-U1_v2.3.0_1024x10.pcap",
                  "ouster/pcaps/OS-0-128-U1_v2.3.0_1024x10.json")
    ->Unit(benchmark::kMillisecond);
BENCHMARK_CAPTURE(ouster_capture, OS0_32_dual, "ouster/pcaps/OS-0-32-U1_v2.2.0_1024x10.pcap",
                  "ouster/pcaps/OS-0-32-U1_v2.2.0_1024x10.json")
    ->Unit(benchmark::kMillisecond);

}  // namespace

BENCHMARK_MAIN();
