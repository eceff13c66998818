// lidar-denoise replay: a capture through the real-time pipeline and DDS, paced like a sensor.

#include <cmath>
#include <cstdio>
#include <iostream>
#include <memory>
#include <optional>
#include <stdexcept>
#include <string>

#include "commands.hpp"
#include "ldn/rt/assembler.hpp"
#include "ldn/rt/config.hpp"
#include "ldn/rt/dds_publisher.hpp"
#include "ldn/rt/factory.hpp"
#include "ldn/rt/recorder.hpp"
#include "ldn/rt/runner.hpp"
#include "ldn/rt/sources.hpp"
#include "progress.hpp"

namespace ldn::apps {
namespace {

struct ReplayArgs {
  std::string config;
  std::string pcap;
  std::string rate = "1.0";
  bool loop = false;
  bool json = false;
  std::uint32_t wait_subscribers = 0;
  RecordArgs record;
  double wait_timeout_s = 10.0;
};

/// "max" (as fast as possible) or a positive speed factor.
double parse_rate(const std::string& text) {
  if (text == "max") return 0.0;
  const std::optional<double> rate = parse_finite_number(text);
  if (!rate || *rate <= 0.0 || *rate > 1000.0) {
    throw std::runtime_error("--rate: expected 'max' or a speed factor in (0, 1000], got '" + text +
                             "'");
  }
  return *rate;
}

}  // namespace

void add_replay_command(CLI::App& app) {
  auto* cmd = app.add_subcommand(
      "replay", "Replay a capture through the pipeline and publish PointCloud2 over DDS");
  auto args = std::make_shared<ReplayArgs>();
  cmd->add_option("--config", args->config, "YAML configuration (see config/*.yaml)")->required();
  cmd->add_option("--pcap", args->pcap, "Capture file (pcap or pcapng)")->required();
  cmd->add_option("--rate", args->rate,
                  "1.0 = recorded speed, N = N times faster, max = as fast as possible "
                  "(then stages wait for each other instead of dropping)")
      ->default_val("1.0");
  cmd->add_flag("--loop", args->loop,
                "Play the capture's complete frames over and over (until Ctrl-C), restamped to "
                "follow on like a live sensor's");
  cmd->add_option("--wait-subscribers", args->wait_subscribers,
                  "Wait for this many subscribers on <prefix>/points before starting");
  cmd->add_option("--wait-timeout", args->wait_timeout_s, "Seconds to wait for subscribers")
      ->default_val(10.0);
  cmd->add_flag("--json", args->json, "Print the totals as JSON on stdout at the end");
  add_record_options(*cmd, args->record);
  cmd->footer(
      "Paced replay restamps packets with the wall clock (frame stamps look live, echo latencies "
      "are meaningful); --rate max keeps the capture's timestamps.");
  cmd->callback([args] {
    const double rate = parse_rate(args->rate);
    rt::Config config = rt::load_config(args->config);
    rt::check_files(config);
    if (rate == 0.0) config.pipeline.overload = rt::OverloadPolicy::kBlock;
    rt::ReplayOptions replay;
    replay.rate = rate;
    replay.loop = args->loop;
    replay.filter = rt::udp_filter(config.sensor);
    rt::RunOptions options;
    if (args->loop) {
      // Each pass from the first complete frame to the last, restamped to go on by one period
      // at the seam: a looped capture stands for a live sensor.
      if (const auto span =
              rt::find_loop_span(args->pcap, rt::router_options(config.sensor), replay.filter)) {
        replay.first_packet = span->first_packet;
        replay.end_packet = span->end_packet;
        options.loop_period_ns = span->period_ns;
      }
    }
    auto source = std::make_unique<rt::PcapSource>(args->pcap, replay);  // throws: unreadable
    const std::uint64_t total = args->loop ? 0 : rt::count_packets(args->pcap, replay.filter);
    if (!args->loop && total == 0) {
      throw std::runtime_error(args->pcap + ": no UDP packets for port " +
                               std::to_string(config.sensor.port) + " in the capture");
    }
    rt::keep_dds_samples_in_heap();
    options.record = recorder_options(args->record);
    options.wait_for_readers = args->wait_subscribers;
    options.wait_timeout_s = args->wait_timeout_s;
    options.geometry =
        rt::probe_geometry(args->pcap, rt::router_options(config.sensor), replay.filter);
    ProgressBar progress("replay", total);
    options.on_tick = [&progress](const rt::PipelineSnapshot& s) { progress.update(s.packets); };
    const rt::RunSummary summary = rt::run_pipeline(config, std::move(source), options);
    progress.finish();
    for (const auto& w : summary.warnings) std::fprintf(stderr, "warning: %s\n", w.c_str());
    if (args->json) {
      std::cout << rt::summary_json(summary) << "\n";
    } else {
      std::printf("%s%s\n",
                  summary.interrupted ? "stopped: " : "done: ", summary.totals.to_line().c_str());
      if (summary.record) std::printf("%s\n", rt::record_line(*summary.record).c_str());
      if (summary.record) std::printf("%s\n", rt::record_line(*summary.record).c_str());
    }
    if (!summary.error.empty()) throw std::runtime_error(summary.error);
    if (summary.totals.frames_assembled == 0 && !summary.interrupted) {
      throw std::runtime_error(args->pcap +
                               ": no frame could be assembled (wrong sensor model, "
                               "port or metadata?)");
    }
  });
}

}  // namespace ldn::apps
