#include <CLI/CLI.hpp>

#include <cstdio>
#include <exception>

#include "commands.hpp"

int main(int argc, char** argv) {
  CLI::App app{"lidar-denoise: real-time LiDAR snow filter (4DenoiseNet)"};
  app.require_subcommand(1);
  ldn::apps::add_info_command(app);
  ldn::apps::add_decode_command(app);
  ldn::apps::add_bench_command(app);
  ldn::apps::add_simulate_command(app);
  ldn::apps::add_eval_command(app);
  ldn::apps::add_run_command(app);
  ldn::apps::add_replay_command(app);
  ldn::apps::add_echo_command(app);
  ldn::apps::add_quantize_command(app);
  ldn::apps::add_snow_stats_command(app);
  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    return app.exit(e);
  } catch (const std::exception& e) {
    // Bad input (unreadable capture, unknown sensor, bad metadata): one clear line.
    std::fprintf(stderr, "lidar-denoise: error: %s\n", e.what());
    return 1;
  }
  return 0;
}
