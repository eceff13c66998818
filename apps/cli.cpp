// The whole command line: the global options, every subcommand, and how errors reach the user.

#include "cli.hpp"

#include <CLI/CLI.hpp>

#include <cstdio>
#include <exception>
#include <stdexcept>
#include <string>

#include "commands.hpp"
#include "ldn/core/nn/isa.hpp"

namespace ldn::apps {

int run_cli(int argc, char** argv) {
  CLI::App app{"lidar-denoise: real-time LiDAR snow filter (4DenoiseNet)"};
  app.require_subcommand(1);
  std::string isa;
  app.add_option("--isa", isa,
                 "Highest instruction set the network kernels may use (" +
                     ldn::core::nn::isa_names() + "); default: the best this CPU has, or LDN_ISA")
      ->check([](const std::string& name) {
        return ldn::core::nn::isa_from_name(name) ? std::string()
                                                  : "not one of: " + ldn::core::nn::isa_names();
      });
  // Applied before any subcommand runs: engines pick their kernels when they are created.
  app.parse_complete_callback([&isa] {
    if (const auto env_error = ldn::core::nn::isa_environment_error())
      throw std::invalid_argument(*env_error);
    if (!isa.empty()) ldn::core::nn::set_isa_limit(*ldn::core::nn::isa_from_name(isa));
  });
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
  ldn::apps::add_render_command(app);
  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    return app.exit(e);
  } catch (const std::exception& e) {
    // Bad input (unreadable capture, unknown sensor, bad metadata): one clear line, after
    // whatever the command already printed.
    std::fflush(stdout);
    std::fprintf(stderr, "lidar-denoise: error: %s\n", e.what());
    return 1;
  }
  return 0;
}

}  // namespace ldn::apps
