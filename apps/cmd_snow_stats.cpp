// lidar-denoise snow-stats: what the snow of a labelled dataset looks like (how clustered, how
// far, how high, in which elevation band, how bright), the same way for real and simulated
// scans: the yardstick a simulation is held to against real labelled snow (WADS).

#include <cmath>
#include <cstdio>
#include <iostream>
#include <memory>
#include <nlohmann/json.hpp>
#include <stdexcept>
#include <string>
#include <tuple>

#include "commands.hpp"
#include "ldn/core/dataset/kitti.hpp"
#include "ldn/core/dataset/snow_statistics.hpp"

namespace ldn::apps {
namespace {

namespace dataset = core::dataset;

struct SnowStatsArgs {
  std::string dataset;
  std::string frames;  ///< "A-B" or "A"; empty: every frame
  std::uint32_t snow_label = 0;
  bool snow_label_given = false;
  bool json = false;
};

nlohmann::json to_json(const dataset::SnowStatistics& s) {
  nlohmann::json range, height, bands = nlohmann::json::array();
  for (std::size_t k = 0; k < s.range_m.size(); ++k) {
    range["p" + std::to_string(static_cast<int>(dataset::SnowStatistics::kRangePercentiles[k]))] =
        s.range_m[k];
  }
  for (std::size_t k = 0; k < s.height_m.size(); ++k) {
    height["p" + std::to_string(static_cast<int>(dataset::SnowStatistics::kHeightPercentiles[k]))] =
        s.height_m[k];
  }
  for (const dataset::ElevationBand& b : s.bands) {
    // Open ends are null: JSON has no infinity.
    bands.push_back({{"low_deg", std::isfinite(b.low_deg) ? nlohmann::json(b.low_deg) : nullptr},
                     {"high_deg", std::isfinite(b.high_deg) ? nlohmann::json(b.high_deg) : nullptr},
                     {"points", b.points},
                     {"snow_points", b.snow_points},
                     {"snow_share", b.snow_share()}});
  }
  return {{"scans", s.scans},
          {"points", s.points},
          {"snow_points", s.snow_points},
          {"snow_share", s.snow_share()},
          {"snow_within_0_5m", s.snow_within_0_5m},
          {"snow_within_0_2m", s.snow_within_0_2m},
          {"nearest_five_mostly_snow", s.nearest_five_mostly_snow},
          {"isolated_0_5m", s.isolated_0_5m},
          {"range_m", range},
          {"height_m", height},
          {"elevation_bands", bands},
          {"intensity_zero", s.intensity_zero},
          {"intensity_max", s.intensity_max}};
}

void print_text(const dataset::SnowStatistics& s) {
  std::printf("%zu scans, %zu points, %zu snow (%.2f %%)\n", s.scans, s.points, s.snow_points,
              100.0 * s.snow_share());
  std::printf(
      "snow with snow within 0.5 m %.1f %%, within 0.2 m %.1f %%; 5 nearest mostly snow "
      "%.1f %%; isolated (nothing within 0.5 m) %.1f %%\n",
      100.0 * s.snow_within_0_5m, 100.0 * s.snow_within_0_2m, 100.0 * s.nearest_five_mostly_snow,
      100.0 * s.isolated_0_5m);
  std::printf("snow range p5/p25/p50/p75/p95/p99 %.2f / %.2f / %.2f / %.2f / %.2f / %.2f m\n",
              s.range_m[0], s.range_m[1], s.range_m[2], s.range_m[3], s.range_m[4], s.range_m[5]);
  std::printf("snow z p5/p50/p95 %.2f / %.2f / %.2f m\n", s.height_m[0], s.height_m[1],
              s.height_m[2]);
  std::printf("snow share below -6 deg %.2f %%, -6..-2 %.2f %%, -2..+2 %.2f %%, from +2 %.2f %%\n",
              100.0 * s.bands[0].snow_share(), 100.0 * s.bands[1].snow_share(),
              100.0 * s.bands[2].snow_share(), 100.0 * s.bands[3].snow_share());
  std::printf("snow at intensity exactly 0 %.1f %%, brightest %.1f\n", 100.0 * s.intensity_zero,
              s.intensity_max);
}

void snow_stats(const SnowStatsArgs& args) {
  const dataset::Dataset data = dataset::Dataset::open(args.dataset);
  const std::uint16_t snow_label = args.snow_label_given
                                       ? static_cast<std::uint16_t>(args.snow_label)
                                       : dataset::default_snow_label(data.layout());
  std::uint32_t first = 0, last = ~std::uint32_t{0};
  if (!args.frames.empty()) {
    std::tie(first, last) = parse_frame_range(args.frames, "snow-stats: --frames");
  }
  dataset::SnowStatisticsAccumulator statistics;
  for (const dataset::FrameRef& frame : data.frames()) {
    if (frame.index < first || frame.index > last) continue;
    const dataset::Scan scan = data.read(frame);
    if (scan.labels.size() != scan.points.size()) {
      throw std::runtime_error("snow-stats: frame " + frame.points.string() + " has no labels (" +
                               frame.labels.string() + ")");
    }
    statistics.add_scan(scan.points, scan.labels, snow_label);
  }
  const dataset::SnowStatistics s = statistics.result();
  if (s.scans == 0) {
    throw std::runtime_error("snow-stats: --dataset " + args.dataset +
                             " has no frame in --frames " + args.frames);
  }
  if (args.json) {
    nlohmann::json report = to_json(s);
    report["dataset"] = args.dataset;
    report["snow_label"] = snow_label;
    std::cout << report.dump() << "\n";
  } else {
    print_text(s);
  }
}

}  // namespace

void add_snow_stats_command(CLI::App& app) {
  auto* cmd = app.add_subcommand(
      "snow-stats",
      "Statistics of the snow of a labelled dataset (SemanticKITTI / SnowyKITTI layout): snow "
      "with another snow point within 0.5 / 0.2 m, 5 nearest mostly snow, isolated, range and "
      "height percentiles, snow share per elevation band, intensity; compare a simulation with "
      "real labelled snow");
  auto args = std::make_shared<SnowStatsArgs>();
  cmd->add_option("--dataset", args->dataset, "Dataset directory (a sequence or a root)")
      ->required();
  cmd->add_option("--frames", args->frames, "Frame numbers A-B or A (default: every frame)");
  auto* label = cmd->add_option("--snow-label", args->snow_label,
                                "Snow class (default: 1 for SnowyKITTI, 110 for SemanticKITTI)");
  cmd->add_flag("--json", args->json, "Print the statistics as JSON");
  cmd->callback([args, label] {
    args->snow_label_given = label->count() > 0;
    if (args->snow_label_given && args->snow_label > 0xFFFFu) {
      throw std::runtime_error("snow-stats: --snow-label must be a class id below 65536");
    }
    snow_stats(*args);
  });
}

}  // namespace ldn::apps
