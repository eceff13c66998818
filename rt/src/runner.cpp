#include "ldn/rt/runner.hpp"

#include <csignal>
#include <cstdio>
#include <nlohmann/json.hpp>
#include <thread>

#include "ldn/rt/assembler.hpp"
#include "ldn/rt/cloud.hpp"
#include "ldn/rt/dds_publisher.hpp"
#include "ldn/rt/factory.hpp"

namespace ldn::rt {
namespace {

volatile std::sig_atomic_t g_signal = 0;

extern "C" void on_signal(int signal_number) { g_signal = signal_number; }

/// Installs the handlers for the lifetime of a run and restores the previous ones after.
class SignalScope {
 public:
  SignalScope() {
    g_signal = 0;
    struct sigaction action {};
    action.sa_handler = on_signal;
    sigemptyset(&action.sa_mask);
    sigaction(SIGINT, &action, &old_int_);
    sigaction(SIGTERM, &action, &old_term_);
  }
  ~SignalScope() {
    sigaction(SIGINT, &old_int_, nullptr);
    sigaction(SIGTERM, &old_term_, nullptr);
  }
  SignalScope(const SignalScope&) = delete;
  SignalScope& operator=(const SignalScope&) = delete;

 private:
  struct sigaction old_int_ {};
  struct sigaction old_term_ {};
};

}  // namespace

RunSummary run_pipeline(const Config& config, std::unique_ptr<PacketSource> source,
                        const RunOptions& options) {
  RunSummary summary;
  check_files(config);
  DdsPublisher publisher(config.dds, config.sensor.time_source);
  std::unique_ptr<Recorder> recorder;
  if (options.record) {
    RecorderOptions record = *options.record;
    if (options.geometry) record.cloud_slot_bytes = max_cloud_bytes(*options.geometry) + 4096;
    recorder = std::make_unique<Recorder>(record);
    publisher.record_to(*recorder);
  }
  PipelineParts parts;
  parts.source = std::move(source);
  auto assembler = std::make_unique<RouterAssembler>(router_options(config.sensor));
  if (options.loop_period_ns > 0) assembler->stitch_loops(options.loop_period_ns);
  parts.assembler = std::move(assembler);
  parts.filter = make_filter(config.filter);
  if (config.pipeline.degraded_enabled) parts.fallback = make_fallback(config.filter);
  parts.publisher = &publisher;
  Pipeline pipeline(config.pipeline, std::move(parts));
  if (options.geometry) pipeline.prepare(*options.geometry);

  const SignalScope signals;
  if (options.wait_for_readers > 0) {
    const auto timeout =
        std::chrono::milliseconds(static_cast<long>(options.wait_timeout_s * 1000));
    if (!publisher.wait_for_readers(options.wait_for_readers, timeout)) {
      summary.warnings.push_back("only " + std::to_string(publisher.matched_readers()) + " of " +
                                 std::to_string(options.wait_for_readers) +
                                 " subscribers matched before the timeout; starting anyway");
    }
  }
  const auto report = options.on_report ? options.on_report : [](const std::string& line) {
    std::fprintf(stderr, "%s\n", line.c_str());
  };
  const auto start = std::chrono::steady_clock::now();
  if (recorder) recorder->start();
  pipeline.start();
  auto next_status = start + std::chrono::seconds(1);
  const auto report_period =
      std::chrono::milliseconds(static_cast<long>(config.pipeline.stats_period_s * 1000.0));
  auto next_report = start + report_period;
  std::size_t warnings_shown = 0;
  while (!pipeline.finished()) {
    std::this_thread::sleep_for(std::chrono::milliseconds(100));
    if (g_signal != 0 && !summary.interrupted) {
      summary.interrupted = true;
      pipeline.request_stop();
    }
    const auto warnings = pipeline.warnings();
    for (; warnings_shown < warnings.size(); ++warnings_shown) {
      report("warning: " + warnings[warnings_shown]);
    }
    const auto now = std::chrono::steady_clock::now();
    const PipelineSnapshot snap = pipeline.snapshot();
    if (options.on_tick) options.on_tick(snap);
    if (now >= next_status) {
      publisher.publish_status(snap);  // the status topic runs at 1 Hz
      next_status += std::chrono::seconds(1);
    }
    if (report_period.count() > 0 && now >= next_report) {
      report(snap.to_line());
      next_report += report_period;
    }
  }
  pipeline.join();
  summary.totals = pipeline.snapshot();
  publisher.publish_status(summary.totals);
  summary.warnings = pipeline.warnings();
  if (recorder) {
    recorder->stop();
    summary.record = recorder->stats();
    if (!summary.record->error.empty()) {
      summary.warnings.push_back("recording: " + summary.record->error);
    }
    if (summary.record->dropped_at_stop > 0) {
      summary.warnings.push_back(
          "recording: " + std::to_string(summary.record->dropped_at_stop) +
          " queued messages were not written within the stop limit (the disk is slower than "
          "the stream); they are counted as dropped");
    }
  }
  summary.error = pipeline.error();
  summary.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  return summary;
}

std::string summary_json(const RunSummary& summary) {
  const PipelineSnapshot& s = summary.totals;
  nlohmann::json j = {{"packets", s.packets},
                      {"kernel_drops", s.kernel_drops},
                      {"ring_drops", s.ring_drops},
                      {"packets_decoded", s.packets_decoded},
                      {"packets_rejected", s.packets_rejected},
                      {"packets_lost", s.packets_lost},
                      {"frames_assembled", s.frames_assembled},
                      {"frames_partial", s.frames_partial},
                      {"frames_skipped", s.frames_skipped},
                      {"stream_restarts", s.stream_restarts},
                      {"frames_dropped", s.frames_dropped},
                      {"frames_filtered", s.frames_filtered},
                      {"frames_published", s.frames_published},
                      {"publish_timeouts", s.publish_timeouts},
                      {"publish_errors", s.publish_errors},
                      {"deadline_misses", s.deadline_misses},
                      {"degraded", s.degraded},
                      {"degraded_switches", s.degraded_switches},
                      {"degraded_frames", s.degraded_frames},
                      {"points_published", s.points_published},
                      {"points_removed", s.points_removed},
                      {"publish_cpu_ms_per_frame",
                       s.frames_published > 0 ? s.publish_cpu_ns / 1e6 / s.frames_published : 0.0},
                      {"interrupted", summary.interrupted},
                      {"seconds", summary.seconds},
                      {"warnings", summary.warnings},
                      {"error", summary.error}};
  nlohmann::json latency = nlohmann::json::object();
  for (std::size_t i = 0; i < s.latency.size(); ++i) {
    latency[to_string(static_cast<Stage>(i))] = {{"samples", s.latency[i].samples},
                                                 {"p50_ms", s.latency[i].p50_ms},
                                                 {"p99_ms", s.latency[i].p99_ms},
                                                 {"max_ms", s.latency[i].max_ms}};
  }
  j["latency"] = latency;
  if (summary.record) {
    const RecorderStats& r = *summary.record;
    j["record"] = {
        {"messages", r.messages},
        {"clouds", r.clouds},
        {"dropped", r.dropped},
        {"clouds_dropped", r.clouds_dropped},
        {"dropped_at_stop", r.dropped_at_stop},
        {"chunks", r.chunks},
        {"bytes", r.bytes},
        {"bytes_per_cloud", r.clouds > 0 ? static_cast<double>(r.bytes) / r.clouds : 0.0},
        {"thread_cpu_ms_per_cloud", r.clouds > 0 ? r.thread_cpu_ns / 1e6 / r.clouds : 0.0},
        {"serialize_cpu_ms_per_cloud", r.clouds > 0 ? r.serialize_cpu_ns / 1e6 / r.clouds : 0.0},
        {"error", r.error}};
  }
  return j.dump();
}

std::string record_line(const RecorderStats& r) {
  char line[256];
  std::snprintf(line, sizeof(line),
                "recorded %llu messages (%llu clouds) in %llu chunks, %.1f MB; dropped %llu "
                "(%llu clouds)",
                static_cast<unsigned long long>(r.messages),
                static_cast<unsigned long long>(r.clouds),
                static_cast<unsigned long long>(r.chunks), r.bytes / 1e6,
                static_cast<unsigned long long>(r.dropped),
                static_cast<unsigned long long>(r.clouds_dropped));
  return std::string(line) + (r.error.empty() ? "" : "; error: " + r.error);
}

}  // namespace ldn::rt
