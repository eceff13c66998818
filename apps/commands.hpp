#pragma once
// Each CLI subcommand lives in its own apps/cmd_<name>.cpp and registers itself here.

#include <CLI/CLI.hpp>
#include <cstdint>
#include <optional>
#include <string>
#include <utility>

namespace ldn::core::dataset {
struct EvalOptions;
}

namespace ldn::rt {
struct RecorderOptions;
}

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
void add_render_command(CLI::App& app);

/// `--record FILE.mcap` and `--record-compression` of run and replay.
struct RecordArgs {
  std::string path;
  std::string compression = "zstd";
};
void add_record_options(CLI::App& command, RecordArgs& args);
/// The recorder's options, or nothing without --record. Throws std::runtime_error naming the
/// option for a bad value.
std::optional<rt::RecorderOptions> recorder_options(const RecordArgs& args);

/// "30-39" or "30": an inclusive range of frame numbers. Throws std::invalid_argument naming
/// `what` (e.g. "eval: --frames") for anything else.
std::pair<std::uint32_t, std::uint32_t> parse_frame_range(const std::string& text,
                                                          const std::string& what);

/// The whole of `text` read as a finite number; nothing for anything else (trailing
/// characters, NaN, infinity, out of range).
std::optional<double> parse_finite_number(const std::string& text);

/// Applies `--rings VALUE` to `options`: "auto" derives the ring table from the scans; an
/// Ouster metadata file (.json) gives its beam altitudes and columns; a Velodyne calibration
/// file (ros-drivers YAML, db.xml, VeloView XML) or model name (VLP-16, VLP-32C, HDL-32E,
/// VLS-128, ...) gives the table of its vertical angles, the columns then coming from the
/// scans' azimuth spacing. `width_given` (--width) keeps options.projection.cols. Throws
/// std::invalid_argument or std::runtime_error starting with `what` (e.g. "eval: --rings").
void apply_rings_option(const std::string& value, bool width_given,
                        core::dataset::EvalOptions& options, const std::string& what);

/// Help text of `--intensity-scale`, shared by the commands that take it.
inline constexpr const char* kIntensityScaleHelp =
    "4dn, networks that read intensity: the factor to the model's 0..255; auto (SnowyKITTI: "
    "none, its intensity is a simulation artefact; 255 where a scan's intensities are 0..1 "
    "reflectance; else 1), none (intensity unknown) or a number";

/// Applies `--intensity-scale VALUE` ("auto", "none" or a finite number >= 0) to `options`.
/// Throws std::invalid_argument starting with `what`.
void apply_intensity_scale_option(const std::string& value, core::dataset::EvalOptions& options,
                                  const std::string& what);

}  // namespace ldn::apps
