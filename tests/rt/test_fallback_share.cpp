// What the classical filter of each shipped configuration (its filter.type when classical, and
// its degraded-mode fallback) removes from a clean scan of its own sensor: a filter that deletes
// real surfaces must not be a default. Clean scans are the real captures in the shared data
// (skipped when absent) and, for the sensors without one, the bundled simulated captures with
// their snow pixels taken out (label sidecar).
//
// LDN_FALLBACK_TABLE=<file> also writes the measured shares, clean and snowy, as a markdown table
// (README "Classical filters on clean scans").

#include <gtest/gtest.h>

#include <cstdlib>
#include <fstream>
#include <memory>
#include <string>
#include <vector>

#include "common/test_data.hpp"
#include "ldn/core/dataset/label_sidecar.hpp"
#include "ldn/drivers/io/pcap.hpp"
#include "ldn/drivers/stream_router.hpp"
#include "ldn/rt/config.hpp"
#include "ldn/rt/factory.hpp"
#include "ldn/rt/filter.hpp"

namespace ldn::rt {
namespace {

using ldn::test::shared_data;
using ldn::test::source_file;

constexpr double kMaxCleanShare = 0.01;

struct ScanCase {
  const char* config;   ///< below config/
  std::string capture;  ///< absolute path
  bool bundled_snowy;   ///< a bundled simulated capture: snow pixels are masked out by label
  const char* what;
};

std::vector<ScanCase> cases() {
  const auto vlp16 = shared_data("velodyne/mrpt/sample_velodyne_vlp16_gps.pcap").string();
  const auto vlp32 = shared_data("velodyne/nebula/vlp32/1713492677464078412.pcap").string();
  const auto vls128 = shared_data("velodyne/nebula/vls128/1614315746471294674.pcap").string();
  const auto os64 = shared_data("ouster/pcaps/OS-1-64_1024x10_fw20.pcap").string();
  const auto os128 = shared_data("ouster/pcaps/OS-1-128_v2.3.0_1024x10_lb_n3.pcap").string();
  const auto hdl64 = source_file("pcaps/snowy_hdl64e.pcap").string();
  const auto vlp32_sim = source_file("pcaps/snowy_vlp32c.pcap").string();
  return {
      {"vlp16.yaml", vlp16, false, "VLP-16, mrpt sample (real)"},
      {"vlp32c.yaml", vlp32, false, "VLP-32C, nebula (real, 180 deg field of view)"},
      {"vlp32c.yaml", vlp32_sim, true, "VLP-32C, pcaps/snowy_vlp32c.pcap (simulated)"},
      {"vls128.yaml", vls128, false, "VLS-128, nebula (real)"},
      {"hdl64e.yaml", hdl64, true, "HDL-64E, pcaps/snowy_hdl64e.pcap (simulated)"},
      {"demo-hdl64e.yaml", hdl64, true, "HDL-64E, pcaps/snowy_hdl64e.pcap (simulated)"},
      {"os1-64.yaml", os64, false, "OS-1-64, ouster-sdk fw 2.0 (real)"},
      {"os1-128.yaml", os128, false, "OS-1-128, ouster-sdk lb_n3 (real)"},
  };
}

struct Collector final : drivers::FrameSink {
  std::vector<core::RangeImage> frames;
  void on_frame(core::RangeImage& frame) noexcept override {
    if (frame.count_valid() > 0) frames.push_back(frame);
  }
};

/// Every frame with returns the configured sensor releases from `capture`.
std::vector<core::RangeImage> decode(const Config& config, const std::string& capture) {
  drivers::StreamRouter router(router_options(config.sensor));
  drivers::io::PcapReader reader(capture, udp_filter(config.sensor));
  drivers::io::UdpPacket packet;
  Collector sink;
  while (reader.next(packet)) (void)router.route(packet, sink);
  router.flush(sink);
  return std::move(sink.frames);
}

/// The complete frames only where there are any (a capture also holds the partial rotations at
/// both ends); a capture whose field of view was limited has none, so all of its frames count.
std::vector<core::RangeImage> scans_of(std::vector<core::RangeImage> frames) {
  std::vector<core::RangeImage> complete;
  for (auto& f : frames)
    if (f.info.complete) complete.push_back(std::move(f));
  return complete.empty() ? frames : complete;
}

/// Clears the pixels the sidecar labels snow (sidecar frame k = k-th complete frame).
void mask_snow(std::vector<core::RangeImage>& frames, const core::dataset::LabelSidecar& labels) {
  ASSERT_LE(frames.size(), labels.frames.size());
  for (std::size_t f = 0; f < frames.size(); ++f) {
    const auto l = labels.frame(f);
    ASSERT_EQ(l.size(), frames[f].geometry().pixels_per_layer());
    for (std::size_t p = 0; p < l.size(); ++p)
      if (l[p] == static_cast<std::uint8_t>(core::dataset::PixelLabel::kSnow))
        frames[f].range_m[p] = 0.0f;
  }
}

struct Share {
  std::uint64_t points = 0, removed = 0;
  [[nodiscard]] double fraction() const {
    return points == 0 ? 0.0 : static_cast<double>(removed) / static_cast<double>(points);
  }
};

Share removed_by(FrameFilter& filter, const std::vector<core::RangeImage>& frames) {
  Share share;
  for (const auto& frame : frames) {
    filter.prepare(frame.geometry());
    FilterResult result;
    result.prepare(frame.geometry());
    filter.filter(frame, result);
    share.points += result.kept + result.removed;
    share.removed += result.removed;
  }
  return share;
}

/// The classical filters a configuration may run: its type when classical, its fallback.
std::vector<std::pair<std::string, std::unique_ptr<FrameFilter>>> classical_filters(
    const Config& config) {
  std::vector<std::pair<std::string, std::unique_ptr<FrameFilter>>> out;
  const FilterType t = config.filter.type;
  if (t != FilterType::kPassThrough && t != FilterType::kDenoiseNet)
    out.emplace_back(std::string("filter.type ") + to_string(t), make_filter(config.filter));
  if (config.pipeline.degraded_enabled)
    out.emplace_back("degraded fallback", make_fallback(config.filter));
  return out;
}

std::string percent(double f) {
  char text[32];
  std::snprintf(text, sizeof text, "%.2f %%", 100.0 * f);
  return text;
}

TEST(FallbackShare, EveryShippedClassicalFilterKeepsACleanScanOfItsSensor) {
  const char* table_path = std::getenv("LDN_FALLBACK_TABLE");
  std::string table =
      "| config | filter | clean scan | frames | points | removed, clean | removed, snowy |\n"
      "|---|---|---|---|---|---|---|\n";
  std::size_t checked = 0;
  for (const ScanCase& c : cases()) {
    SCOPED_TRACE(std::string(c.config) + " on " + c.capture);
    if (!std::filesystem::exists(c.capture)) {
      std::printf("skipped %s: %s absent (shared data)\n", c.config, c.capture.c_str());
      continue;
    }
    Config config = load_config(source_file("config/" + std::string(c.config)));
    if (const char* sweep = std::getenv("LDN_DROR_SWEEP")) {
      std::string all = sweep;
      for (std::size_t b = 0; b < all.size();) {
        const auto e = std::min(all.find(',', b), all.size());
        core::filters::apply_setting(config.filter.classical, all.substr(b, e - b));
        b = e + 1;
      }
    }
    auto filters = classical_filters(config);
    if (filters.empty()) {
      table += std::string("| ") + c.config + " | " + to_string(config.filter.type) +
               " (no classical filter) | " + c.what + " | | | 0 % | 0 % |\n";
      continue;
    }
    std::vector<core::RangeImage> snowy = scans_of(decode(config, c.capture));
    ASSERT_FALSE(snowy.empty()) << "no frame decoded";
    std::vector<core::RangeImage> clean = snowy;
    if (c.bundled_snowy) mask_snow(clean, core::dataset::read_label_sidecar(c.capture + ".labels"));
    for (auto& [role, filter] : filters) {
      const Share on_clean = removed_by(*filter, clean);
      EXPECT_LE(on_clean.fraction(), kMaxCleanShare)
          << role << " (" << filter->name() << ") removes " << percent(on_clean.fraction())
          << " of a clean " << c.what << " scan";
      const std::string snowy_share =
          c.bundled_snowy ? percent(removed_by(*filter, snowy).fraction()) : "";
      table += std::string("| ") + c.config + " | " + role + " (" + filter->name() + ") | " +
               c.what + " | " + std::to_string(clean.size()) + " | " +
               std::to_string(on_clean.points) + " | " + percent(on_clean.fraction()) + " | " +
               snowy_share + " |\n";
      ++checked;
    }
  }
  std::printf("%s", table.c_str());
  if (table_path != nullptr) std::ofstream(table_path) << table;
  if (checked == 0) GTEST_SKIP() << "no clean scan available for a classical filter";
}

}  // namespace
}  // namespace ldn::rt
