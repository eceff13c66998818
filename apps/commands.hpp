#pragma once
// Each CLI subcommand lives in its own apps/cmd_<name>.cpp and registers itself here.

#include <CLI/CLI.hpp>
#include <cstdint>
#include <string>
#include <utility>

namespace ldn::apps {

void add_info_command(CLI::App& app);
void add_decode_command(CLI::App& app);
void add_bench_command(CLI::App& app);
void add_simulate_command(CLI::App& app);
void add_eval_command(CLI::App& app);
void add_run_command(CLI::App& app);
void add_replay_command(CLI::App& app);
void add_echo_command(CLI::App& app);
void add_quantize_command(CLI::App& app);
void add_snow_stats_command(CLI::App& app);

/// "30-39" or "30": an inclusive range of frame numbers. Throws std::invalid_argument naming
/// `what` (e.g. "eval: --frames") for anything else.
std::pair<std::uint32_t, std::uint32_t> parse_frame_range(const std::string& text,
                                                         const std::string& what);

}  // namespace ldn::apps
