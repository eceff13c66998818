#pragma once
/// @file runner.hpp
/// @brief A whole run: config → pipeline + DDS, until the source ends or SIGINT/SIGTERM.
///
/// Shared by the `run` and `replay` commands. Installs SIGINT/SIGTERM handlers for the
/// duration of the run (the handler only sets a flag); on a signal the pipeline drains, the
/// totals are reported and the run returns normally (exit code 0 for the caller).

#include <cstdint>
#include <functional>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "ldn/rt/config.hpp"
#include "ldn/rt/pipeline.hpp"
#include "ldn/rt/recorder.hpp"
#include "ldn/rt/sources.hpp"

namespace ldn::rt {

struct RunOptions {
  /// Wait (up to wait_timeout_s) for this many readers on <prefix>/points before starting.
  std::uint32_t wait_for_readers = 0;
  double wait_timeout_s = 10.0;
  /// Pre-allocate for this geometry before starting (see Pipeline::prepare()).
  std::optional<core::RangeImageGeometry> geometry;
  /// Called about ten times a second from the calling thread (progress bars).
  std::function<void(const PipelineSnapshot&)> on_tick;
  /// Called every pipeline.stats_period_s with the console line (default: stderr).
  std::function<void(const std::string&)> on_report;
  /// Also record every published topic to this MCAP file.
  std::optional<RecorderOptions> record;
  /// > 0: a looped replay cut by find_loop_span(), with this rotation period (see
  /// RouterAssembler::stitch_loops()).
  std::int64_t loop_period_ns = 0;
};

struct RunSummary {
  PipelineSnapshot totals;
  std::vector<std::string> warnings;  ///< thread set-up and socket warnings
  std::string error;                  ///< a fatal driver/filter/publisher error, empty if none
  bool interrupted = false;           ///< ended by SIGINT/SIGTERM
  double seconds = 0.0;
  std::optional<RecorderStats> record;  ///< when recording
};

/// Builds the filters, the assembler and the DDS publisher from `config`, runs the pipeline
/// over `source` and returns the totals.
/// @throw std::runtime_error for set-up problems (filter, DDS, metadata), before any thread.
RunSummary run_pipeline(const Config& config, std::unique_ptr<PacketSource> source,
                        const RunOptions& options);

/// The totals as JSON text (one object; keys as in PipelineSnapshot plus latency per stage,
/// and "record" when recording).
[[nodiscard]] std::string summary_json(const RunSummary& summary);

/// The recording's totals as one console line ("recorded N messages ...").
[[nodiscard]] std::string record_line(const RecorderStats& stats);

}  // namespace ldn::rt
