// lidar-denoise run: filter a live sensor and publish the clouds over DDS until SIGINT/SIGTERM.

#include <cstdio>
#include <iostream>
#include <memory>
#include <stdexcept>
#include <string>

#include "commands.hpp"
#include "ldn/rt/config.hpp"
#include "ldn/rt/dds_publisher.hpp"
#include "ldn/rt/factory.hpp"
#include "ldn/rt/recorder.hpp"
#include "ldn/rt/runner.hpp"
#include "ldn/rt/sources.hpp"

namespace ldn::apps {
namespace {

struct RunArgs {
  std::string config;
  bool json = false;
  std::uint32_t wait_subscribers = 0;
  RecordArgs record;
};

void print_summary(const rt::RunSummary& summary, bool json) {
  if (json) {
    std::cout << rt::summary_json(summary) << "\n";
  } else {
    std::printf("%s%s\n",
                summary.interrupted ? "stopped: " : "done: ", summary.totals.to_line().c_str());
    if (summary.record) std::printf("%s\n", rt::record_line(*summary.record).c_str());
  }
}

}  // namespace

void add_run_command(CLI::App& app) {
  auto* cmd = app.add_subcommand(
      "run", "Filter a live sensor and publish PointCloud2 over DDS (until Ctrl-C)");
  auto args = std::make_shared<RunArgs>();
  cmd->add_option("--config", args->config, "YAML configuration (see config/*.yaml)")->required();
  cmd->add_option("--wait-subscribers", args->wait_subscribers,
                  "Wait up to 10 s for this many subscribers before starting");
  cmd->add_flag("--json", args->json, "Print the totals as JSON on stdout at the end");
  add_record_options(*cmd, args->record);
  cmd->footer(
      "Topics: <prefix>/points (cleaned), optional <prefix>/points_raw and <prefix>/points_snow, "
      "<prefix>/status at 1 Hz. DDS settings come from dds.cyclone_config or CYCLONEDDS_URI.");
  cmd->callback([args] {
    const rt::Config config = rt::load_config(args->config);
    rt::check_files(config);
    // Binding first: a port in use is reported before any DDS or thread set-up.
    auto source = std::make_unique<rt::UdpSource>(rt::receiver_config(config.sensor));
    for (const auto& w : source->receiver().warnings()) {
      std::fprintf(stderr, "warning: %s\n", w.c_str());
    }
    std::fprintf(stderr, "listening on %s:%u, publishing rt/%s/points (domain %u); Ctrl-C stops\n",
                 config.sensor.address.c_str(), static_cast<unsigned>(config.sensor.port),
                 config.dds.prefix.c_str(), config.dds.domain);
    rt::keep_dds_samples_in_heap();
    rt::RunOptions options;
    options.record = recorder_options(args->record);
    options.wait_for_readers = args->wait_subscribers;
    options.geometry = rt::expected_geometry(config.sensor);
    const rt::RunSummary summary = rt::run_pipeline(config, std::move(source), options);
    print_summary(summary, args->json);
    if (!summary.error.empty()) throw std::runtime_error(summary.error);
  });
}

}  // namespace ldn::apps
