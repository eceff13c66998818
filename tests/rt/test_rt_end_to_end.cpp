#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <mutex>

#include "dds_test_support.hpp"
#include "ldn/core/dataset/label_sidecar.hpp"
#include "ldn/rt/assembler.hpp"
#include "ldn/rt/cloud.hpp"
#include "ldn/rt/dds_publisher.hpp"
#include "ldn/rt/engine_filter.hpp"
#include "ldn/rt/factory.hpp"
#include "ldn/rt/pipeline.hpp"
#include "rt_test_support.hpp"
#include "wire_reader.hpp"

namespace ldn::rt {
namespace {

using namespace std::chrono_literals;
// Liveness bound of a whole replay, not a speed check: every frame goes through the network
// (overload: block), and a CPU without AVX-512 runs it on the portable kernels, several times
// slower, on a machine that may be running other tests at the same time.
constexpr auto kPipelineDeadline = 240s;  // under ctest's 300 s per test

/// Wraps a filter and keeps a copy of what it kept (x, y, z of every pixel, NaN where not kept)
/// and the frame stamp, for every frame it sees. Its storage is allocated and touched before
/// the pipeline starts: first-touch page faults of tens of MB inside the filter stage would
/// delay the first frames by hundreds of ms and make the pipeline drop (correctly) the frames
/// that arrive meanwhile.
class TapFilter final : public FrameFilter {
 public:
  TapFilter(std::unique_ptr<FrameFilter> inner, std::size_t max_frames, std::size_t max_pixels)
      : inner_(std::move(inner)), max_frames_(max_frames), max_pixels_(max_pixels) {
    xyz_.assign(max_frames_ * max_pixels_ * 3, 0.0f);
    stamps_.assign(max_frames_, 0);
    kept_.assign(max_frames_, 0);
    complete_.assign(max_frames_, 0);
  }
  [[nodiscard]] const char* name() const noexcept override { return "tap"; }
  void prepare(const core::RangeImageGeometry& g) override {
    inner_->prepare(g);
    if (g.pixels() > max_pixels_) throw std::runtime_error("tap: frame larger than expected");
    pixels_ = g.pixels();
  }
  void filter(const core::RangeImage& in, FilterResult& out) noexcept override {
    inner_->filter(in, out);
    const std::size_t n = frames_;
    if (n >= max_frames_) return;
    float* dst = xyz_.data() + n * pixels_ * 3;
    for (std::size_t p = 0; p < pixels_; ++p) {
      const bool keep = in.valid(p) && out.keep[p] != 0;
      dst[3 * p + 0] = keep ? in.x_m[p] : std::nanf("");
      dst[3 * p + 1] = keep ? in.y_m[p] : std::nanf("");
      dst[3 * p + 2] = keep ? in.z_m[p] : std::nanf("");
    }
    stamps_[n] = frame_stamp_ns(in.info, TimeSource::kReceive);  // the publisher's default
    kept_[n] = out.kept;
    complete_[n] = in.info.complete ? 1 : 0;
    frames_ = n + 1;
  }
  std::size_t frames() const { return frames_; }
  const float* xyz(std::size_t frame) const { return xyz_.data() + frame * pixels_ * 3; }
  std::int64_t stamp(std::size_t frame) const { return stamps_[frame]; }
  std::uint32_t kept(std::size_t frame) const { return kept_[frame]; }
  bool complete(std::size_t frame) const { return complete_[frame] != 0; }
  std::size_t pixels() const { return pixels_; }

 private:
  std::unique_ptr<FrameFilter> inner_;
  std::size_t max_frames_;
  std::size_t max_pixels_;
  std::size_t pixels_ = 0;
  std::vector<float> xyz_;
  std::vector<std::int64_t> stamps_;
  std::vector<std::uint32_t> kept_;
  std::vector<std::uint8_t> complete_;
  std::atomic<std::size_t> frames_{0};
};

struct EndToEndResult {
  PipelineSnapshot snapshot;
  std::vector<std::vector<std::uint8_t>> samples;
  /// Per complete frame, per pixel of every layer: 1 when the filter did not keep the pixel (no
  /// return, or removed); where a label sidecar says there is a return, 1 means removed.
  std::vector<std::vector<std::uint8_t>> removed;
};

/// Replays `pcap` at recorded speed through the full pipeline into DDS and checks every
/// received sample against what the filter stage kept. `filter_yaml` is the filter section
/// as a YAML flow mapping, e.g. "{type: dror}".
void replay_and_check(const std::string& sensor_yaml, const std::filesystem::path& pcap,
                      const std::string& filter_yaml, CloudLayout layout, std::size_t min_frames,
                      EndToEndResult* out = nullptr) {
  test::use_loopback_dds();
  const Config config = parse_config(sensor_yaml + "filter: " + filter_yaml + "\n", "e2e.yaml");
  DdsConfig dds = config.dds;
  dds.domain = test::test_domain();
  dds.prefix = test::unique_prefix("ldn_e2e");
  dds.frame_id = "e2e";
  dds.layout = layout;
  dds.status = false;
  DdsPublisher publisher(dds);
  test::RawReader reader(dds.domain, dds_topic_name(dds.prefix, "points"));
  ASSERT_TRUE(publisher.wait_for_readers(1, 10s));

  ReplayOptions replay;
  replay.rate = 1.0;
  replay.filter = udp_filter(config.sensor);
  auto* tap = new TapFilter(make_filter(config.filter), 32, 128 * 2048);
  PipelineParts parts;
  parts.source = std::make_unique<PcapSource>(pcap, replay);
  parts.assembler = std::make_unique<RouterAssembler>(router_options(config.sensor));
  parts.filter.reset(tap);
  parts.publisher = &publisher;
  PipelineConfig pc = config.pipeline;
  pc.stats_period_s = 0;
  // Every frame must arrive, also on a loaded CI machine: later stages hold the replay back
  // instead of dropping (the drop policy itself is covered by RtPipelineOverload).
  pc.overload = OverloadPolicy::kBlock;
  Pipeline pipeline(pc, std::move(parts));
  const auto geometry = probe_geometry(pcap, router_options(config.sensor), replay.filter);
  ASSERT_TRUE(geometry.has_value());
  pipeline.prepare(*geometry);
  pipeline.start();
  ASSERT_TRUE(pipeline.wait(kPipelineDeadline));
  pipeline.join();
  const PipelineSnapshot s = pipeline.snapshot();
  ASSERT_TRUE(pipeline.error().empty()) << pipeline.error();
  std::printf("%s\n publish p50 %.2f max %.2f ms, filter max %.2f, errors %llu\n",
              s.to_line().c_str(), s.latency[3].p50_ms, s.latency[3].max_ms, s.latency[2].max_ms,
              (unsigned long long)s.publish_errors);
  EXPECT_EQ(s.ring_drops, 0u);
  EXPECT_EQ(s.frames_dropped, 0u);
  EXPECT_GE(s.frames_assembled, min_frames);
  EXPECT_EQ(s.frames_published, s.frames_assembled);
  ASSERT_EQ(tap->frames(), s.frames_published);

  const auto samples = reader.collect(s.frames_published, 20s);
  ASSERT_EQ(samples.size(), s.frames_published) << "every published frame must arrive";
  if (out != nullptr) {
    out->snapshot = s;
    out->samples = samples;
    for (std::size_t f = 0; f < tap->frames(); ++f) {
      if (!tap->complete(f)) continue;
      std::vector<std::uint8_t> removed(geometry->pixels());
      for (std::size_t p = 0; p < removed.size(); ++p) removed[p] = std::isnan(tap->xyz(f)[3 * p]);
      out->removed.push_back(std::move(removed));
    }
  }
  for (std::size_t i = 0; i < samples.size(); ++i) {
    SCOPED_TRACE("frame " + std::to_string(i));
    const test::DecodedCloud c = test::decode_point_cloud2(samples[i]);
    const std::int64_t stamp = static_cast<std::int64_t>(c.sec) * 1'000'000'000 + c.nanosec;
    EXPECT_EQ(stamp, tap->stamp(i));
    EXPECT_EQ(c.frame_id, "e2e");
    ASSERT_EQ(c.point_step, 28u);
    ASSERT_EQ(c.fields.size(), 7u);
    EXPECT_EQ(c.fields[0].name, "x");
    EXPECT_EQ(c.fields[6].name, "snow_prob");
    ASSERT_EQ(c.data.size(), static_cast<std::size_t>(c.height) * c.row_step);
    std::size_t points = 0;
    const float* expected = tap->xyz(i);
    std::size_t next_kept = 0;  // dense: walk the expected grid to the next kept pixel
    const std::size_t total = static_cast<std::size_t>(c.height) * c.width;
    for (std::size_t k = 0; k < total; ++k) {
      const std::uint8_t* pt = c.data.data() + k * c.point_step;
      const float x = test::le_f32(pt), y = test::le_f32(pt + 4), z = test::le_f32(pt + 8);
      if (layout == CloudLayout::kOrganized) {
        if (std::isnan(expected[3 * k])) {
          ASSERT_TRUE(std::isnan(x)) << "pixel " << k;
          continue;
        }
        ASSERT_FLOAT_EQ(x, expected[3 * k]) << "pixel " << k;
        ASSERT_FLOAT_EQ(y, expected[3 * k + 1]);
        ASSERT_FLOAT_EQ(z, expected[3 * k + 2]);
      } else {
        while (std::isnan(expected[3 * next_kept])) ++next_kept;
        ASSERT_FLOAT_EQ(x, expected[3 * next_kept]);
        ASSERT_FLOAT_EQ(y, expected[3 * next_kept + 1]);
        ASSERT_FLOAT_EQ(z, expected[3 * next_kept + 2]);
        ++next_kept;
      }
      ++points;
    }
    EXPECT_EQ(points, tap->kept(i)) << "point count must match the filter's own output";
    EXPECT_EQ(c.is_dense, layout == CloudLayout::kDense);
  }
}

TEST(RtEndToEnd, VelodyneHdl32ReplayOverDdsArrivesIntact) {
  const auto pcap = ldn::test::shared_data("velodyne/veloview/monterey-first-100-packets.pcap");
  LDN_REQUIRE_SHARED_DATA(pcap);
  replay_and_check("sensor: {model: HDL-32E, port: 2368}\n", pcap, "{type: passthrough}",
                   CloudLayout::kOrganized, 17);
}

TEST(RtEndToEnd, VelodyneReplayWithDrorDenseCloud) {
  const auto pcap = ldn::test::shared_data("velodyne/veloview/monterey-first-100-packets.pcap");
  LDN_REQUIRE_SHARED_DATA(pcap);
  replay_and_check("sensor: {model: HDL-32E, port: 2368}\n", pcap, "{type: dror}",
                   CloudLayout::kDense, 17);
}

TEST(RtEndToEnd, OusterOs1_128ReplayOverDdsArrivesIntact) {
  const auto pcap = ldn::test::shared_data("ouster/pcaps/OS-1-128_v2.3.0_1024x10_lb_n3.pcap");
  const auto meta = ldn::test::shared_data("ouster/pcaps/OS-1-128_v2.3.0_1024x10.json");
  LDN_REQUIRE_SHARED_DATA(pcap);
  LDN_REQUIRE_SHARED_DATA(meta);
  replay_and_check("sensor: {model: OS-1-128, port: 7502, metadata: " + meta.string() + "}\n", pcap,
                   "{type: passthrough}", CloudLayout::kOrganized, 2);
}

// The network end to end: the bundled snowy capture through the 4dn engine (fixed random
// weights: this checks the plumbing, every frame and every point; what a trained model
// removes is checked by RtEndToEnd.ShippedModelRemovesTheBundledSnow).
TEST(RtEndToEnd, EngineFilterReplayOverDdsArrivesIntact) {
  const auto pcap = ldn::test::source_file("pcaps/snowy_vlp32c.pcap");
  const auto weights = ldn::test::source_file("tests/core/nn/golden/random_weights.safetensors");
  for (const char* backend : {"onednn", "portable"}) {
    SCOPED_TRACE(backend);
    EndToEndResult result;
    replay_and_check("sensor: {model: VLP-32C, port: 2368}\n", pcap,
                     "{type: 4dn, model: " + weights.string() + ", backend: " + backend +
                         ", threads: 2, threshold: 0.5}",
                     CloudLayout::kDense, 6, &result);
    EXPECT_EQ(result.snapshot.frames_filtered, result.snapshot.frames_published);
  }
}

// --loop replays the capture again and again: the Ouster frame ids jump back at every rewind,
// which must start a new stream, not make every repeated packet "stale".
TEST(RtEndToEnd, LoopedOusterReplayDecodesEveryPass) {
  const auto pcap = ldn::test::source_file("pcaps/snowy_os1-64.pcap");
  const auto meta = ldn::test::source_file("pcaps/snowy_os1-64.json");
  const Config config = parse_config("sensor: {model: OS-1-64, port: 7502, metadata: " +
                                         meta.string() + "}\nfilter: {type: passthrough}\n",
                                     "loop.yaml");
  ReplayOptions replay;
  replay.rate = 0.0;
  replay.loop = true;
  replay.filter = udp_filter(config.sensor);
  constexpr std::uint64_t kPasses = 3;
  const std::uint64_t per_pass = count_packets(pcap, replay.filter);
  ASSERT_GT(per_pass, 0u);

  // Stops the looped source after kPasses passes over the file.
  class CountedSource final : public PacketSource {
   public:
    CountedSource(std::unique_ptr<PcapSource> inner, std::uint64_t limit)
        : inner_(std::move(inner)), limit_(limit) {}
    SourceResult next(drivers::io::UdpPacket& out, std::chrono::milliseconds t) noexcept override {
      if (delivered_ == limit_) return SourceResult::kEnd;
      const SourceResult r = inner_->next(out, t);
      if (r == SourceResult::kPacket) ++delivered_;
      return r;
    }
    [[nodiscard]] bool live() const noexcept override { return false; }
    [[nodiscard]] std::uint64_t kernel_drops() const noexcept override { return 0; }

   private:
    std::unique_ptr<PcapSource> inner_;
    std::uint64_t limit_;
    std::uint64_t delivered_ = 0;
  };

  PipelineParts parts;
  parts.source = std::make_unique<CountedSource>(std::make_unique<PcapSource>(pcap, replay),
                                                 kPasses * per_pass);
  auto assembler = std::make_unique<RouterAssembler>(router_options(config.sensor));
  const RouterAssembler* router = assembler.get();
  parts.assembler = std::move(assembler);
  parts.filter = std::make_unique<PassThroughFilter>();
  test::RecordingPublisher publisher(64);
  parts.publisher = &publisher;
  PipelineConfig pc = config.pipeline;
  pc.stats_period_s = 0;
  pc.overload = OverloadPolicy::kBlock;
  Pipeline pipeline(pc, std::move(parts));
  pipeline.start();
  ASSERT_TRUE(pipeline.wait(kPipelineDeadline));
  pipeline.join();
  const PipelineSnapshot s = pipeline.snapshot();
  ASSERT_TRUE(pipeline.error().empty()) << pipeline.error();
  EXPECT_EQ(router->restarts(), kPasses - 1);
  EXPECT_EQ(s.packets, kPasses * per_pass);
  EXPECT_EQ(s.packets_decoded, kPasses * per_pass) << "every pass decodes every packet";
  EXPECT_EQ(s.packets_rejected, 0u);
  EXPECT_EQ(s.frames_assembled, kPasses * 6);
  EXPECT_EQ(s.frames_published, s.frames_assembled);
  EXPECT_EQ(publisher.count(), s.frames_published);
}

// The product as shipped: the bundled snowy HDL-64E capture through a shipped model, scored
// pixel by pixel against the capture's labels (models/README.md has the full evaluation).
void check_shipped_model(const std::string& model_file, const std::string& precision) {
  const auto pcap = ldn::test::source_file("pcaps/snowy_hdl64e.pcap");
  const auto model = ldn::test::source_file(model_file);
  const auto calibration = ldn::test::source_file("config/calibration/hdl64e-ideal.yaml");
  const auto labels = core::dataset::read_label_sidecar(pcap.string() + ".labels");
  EndToEndResult result;
  replay_and_check(
      "sensor: {model: HDL-64E-S3, port: 2368, calibration: " + calibration.string() + "}\n", pcap,
      "{type: 4dn, model: " + model.string() + ", precision: " + precision + ", threads: 2}",
      CloudLayout::kOrganized, 6, &result);
  ASSERT_EQ(result.removed.size(), labels.frames.size());
  std::uint64_t tp = 0, fp = 0, fn = 0, nonsnow = 0;
  for (std::size_t f = 0; f < labels.frames.size(); ++f) {
    const auto truth = labels.frame(f);
    ASSERT_EQ(truth.size(), result.removed[f].size());
    for (std::size_t p = 0; p < truth.size(); ++p) {
      if (truth[p] == 0) continue;
      const bool snow = truth[p] == 2, removed = result.removed[f][p] != 0;
      tp += snow && removed;
      fp += !snow && removed;
      fn += snow && !removed;
      nonsnow += !snow;
    }
  }
  const double iou = static_cast<double>(tp) / static_cast<double>(tp + fp + fn);
  const double nonsnow_removed = 100.0 * static_cast<double>(fp) / static_cast<double>(nonsnow);
  std::printf("shipped %s model on %s: snow IoU %.3f, non-snow removed %.3f %%\n",
              precision.c_str(), pcap.filename().c_str(), iou, nonsnow_removed);
  EXPECT_GE(iou, 0.95);  // measured 0.997 (fp32 and int8, models/README.md)
  EXPECT_LE(nonsnow_removed, 0.5);
}

TEST(RtEndToEnd, ShippedModelRemovesTheBundledSnow) {
  check_shipped_model("models/4denoisenet-hdl64.safetensors", "fp32");
}

TEST(RtEndToEnd, ShippedInt8ModelRemovesTheBundledSnow) {
  check_shipped_model("models/4denoisenet-hdl64-int8.safetensors", "int8");
}

// Both returns end to end: a simulated street in snow clouds with both returns of every firing
// (`simulate --return-mode dual`: the surface behind a flake, or a second particle), replayed
// through the drivers, the sensor's shipped configuration's filter and DDS, and scored per layer
// against the capture's two-layer label sidecar. The network sees each pixel's nearest return;
// the other layer is decided by the rule of core/nn/returns.hpp, whichever order the sensor
// names its echoes in (Velodyne: strongest, last; Ouster DUAL: the stronger first).
void check_dual_return_capture(const std::string& sensor, const std::string& shipped_config,
                               std::uint64_t seed) {
  const auto dir = std::filesystem::temp_directory_path() / ("ldn_e2e_dual_return_" + sensor);
  std::filesystem::remove_all(dir);
  std::filesystem::create_directories(dir);
  const auto pcap = dir / "dual.pcap";
  const std::string simulate =
      std::string(LDN_RT_CLI) + " simulate --sensor " + sensor +
      " --return-mode dual --snow both --frames 4 --seed " + std::to_string(seed) +
      " --speed 8 --out " + (dir / "scans").string() + " --pcap " + pcap.string() + " >/dev/null";
  ASSERT_EQ(std::system(simulate.c_str()), 0) << simulate;
  const Config shipped = load_config(ldn::test::source_file(shipped_config));
  ASSERT_EQ(shipped.filter.type, FilterType::kDenoiseNet) << shipped_config << " filters with 4dn";
  const auto labels = core::dataset::read_label_sidecar(pcap.string() + ".labels");
  ASSERT_EQ(labels.layers, 2u);
  // The simulated Ouster unit's metadata lies next to its capture.
  const std::string sensor_yaml =
      !shipped.sensor.metadata.empty()
          ? "sensor: {model: " + sensor +
                ", port: 7502, metadata: " + (dir / "dual.json").string() + "}\n"
          : "sensor: {model: " + sensor + ", port: 2368, return_mode: dual}\n";
  EndToEndResult result;
  replay_and_check(sensor_yaml, pcap,
                   "{type: 4dn, model: " + shipped.filter.model.string() + ", precision: " +
                       core::nn::to_string(shipped.filter.precision) + ", threads: 2}",
                   CloudLayout::kOrganized, 3, &result);
  ASSERT_EQ(result.removed.size(), labels.frames.size());
  struct Counts {
    std::uint64_t tp = 0, fp = 0, fn = 0, nonsnow = 0;
  } layer[2];
  const std::size_t per_layer = static_cast<std::size_t>(labels.rows) * labels.cols;
  for (std::size_t f = 0; f < labels.frames.size(); ++f) {
    const auto truth = labels.frame(f);
    ASSERT_EQ(truth.size(), result.removed[f].size());
    for (std::size_t p = 0; p < truth.size(); ++p) {
      if (truth[p] == 0) continue;
      Counts& c = layer[p / per_layer];
      const bool snow = truth[p] == 2, removed = result.removed[f][p] != 0;
      c.tp += snow && removed;
      c.fp += !snow && removed;
      c.fn += snow && !removed;
      c.nonsnow += !snow;
    }
  }
  for (int l = 0; l < 2; ++l) {
    const Counts& c = layer[l];
    std::printf("%s layer %d: %llu snow, recall %.3f, %llu non-snow, removed %.2f %%\n",
                sensor.c_str(), l, static_cast<unsigned long long>(c.tp + c.fn),
                static_cast<double>(c.tp) /
                    static_cast<double>(std::max<std::uint64_t>(c.tp + c.fn, 1)),
                static_cast<unsigned long long>(c.nonsnow),
                100.0 * static_cast<double>(c.fp) /
                    static_cast<double>(std::max<std::uint64_t>(c.nonsnow, 1)));
  }
  const Counts& second = layer[1];
  ASSERT_GE(second.tp + second.fn, 200u) << "the second layer must carry snow to remove";
  ASSERT_GE(second.nonsnow, 1000u) << "and the surfaces behind flakes";
  EXPECT_GE(static_cast<double>(second.tp) / static_cast<double>(second.tp + second.fn), 0.5);
  // A surface far behind a flake is kept (returns.hpp, kMaxVoteDistanceM); without that rule
  // 2.3 % of them went on the VLP-32C street.
  EXPECT_LE(100.0 * static_cast<double>(second.fp) / static_cast<double>(second.nonsnow), 0.5);
  EXPECT_GE(static_cast<double>(layer[0].tp) / static_cast<double>(layer[0].tp + layer[0].fn), 0.5);
  EXPECT_LE(100.0 * static_cast<double>(layer[0].fp) / static_cast<double>(layer[0].nonsnow), 0.5);
  std::filesystem::remove_all(dir);
}

// Measured (the shipped int8 sensor-agnostic model): layer 1 recall 0.908, 0.07 % of its
// non-snow removed.
TEST(RtEndToEnd, DualReturnSnowInTheSecondLayerIsRemoved) {
  check_dual_return_capture("VLP-32C", "config/vlp32c.yaml", 31001);
}

// RNG19_RFL8_SIG16_NIR16_DUAL packets of a simulated OS-1-64, the stronger echo first. Measured:
// layer 1 (6,320 snow points: a flake in front of a brighter surface is the second echo) recall
// 0.954, 0.19 % of its non-snow removed; layer 0 recall 0.994, 0.06 %.
TEST(RtEndToEnd, OusterDualProfileSnowInTheSecondLayerIsRemoved) {
  check_dual_return_capture("OS-1-64", "config/os1-64.yaml", 31002);
}

TEST(RtEndToEndErrors, Int8NeedsAQuantizedModel) {
  FilterConfig config;
  config.type = FilterType::kDenoiseNet;
  config.precision = core::nn::Precision::kInt8;
  config.model = ldn::test::source_file("models/4denoisenet-hdl64.safetensors");
  try {
    EngineFilter filter(config);
    FAIL() << "a float model ran as int8";
  } catch (const std::runtime_error& e) {
    const std::string what = e.what();
    EXPECT_NE(what.find("filter.model"), std::string::npos) << what;
    EXPECT_NE(what.find("lidar-denoise quantize"), std::string::npos) << what;
  }
}

TEST(RtEndToEndErrors, UnreadableCaptureIsAClearError) {
  try {
    PcapSource source("/nonexistent/capture.pcap", ReplayOptions{});
    FAIL() << "opened a missing capture";
  } catch (const std::runtime_error& e) {
    EXPECT_NE(std::string(e.what()).find("/nonexistent/capture.pcap"), std::string::npos)
        << e.what();
  }
  const auto not_pcap = ldn::test::source_file("config/vlp16.yaml");
  EXPECT_THROW(PcapSource(not_pcap, ReplayOptions{}), std::runtime_error);
}

TEST(RtEndToEndErrors, PortInUseIsAClearError) {
  drivers::io::UdpReceiverConfig first;
  first.bind_address = "127.0.0.1";
  first.port = 0;
  first.rcvbuf_bytes = 0;
  UdpSource a(first);
  drivers::io::UdpReceiverConfig second = first;
  second.port = a.receiver().port();
  try {
    UdpSource b(second);
    FAIL() << "bound a port that is in use";
  } catch (const std::runtime_error& e) {
    EXPECT_NE(std::string(e.what()).find(std::to_string(second.port)), std::string::npos)
        << e.what();
  }
}

}  // namespace
}  // namespace ldn::rt
