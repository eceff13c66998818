#pragma once
/// @file stats.hpp
/// @brief Pipeline counters and per-stage latency histograms.
///
/// Every counter and bucket is a relaxed atomic written by exactly one stage thread; any thread
/// may take a snapshot at any time (values are individually exact, mutually only roughly
/// consistent, which is all a 1 Hz report needs). No allocation after construction.

#include <array>
#include <atomic>
#include <cstdint>
#include <string>

namespace ldn::rt {

/// Log-linear histogram of durations: 16 sub-buckets per power of two from 1 µs to ~68 s, so
/// percentiles are within ~6 % of the true value. record() is wait-free.
/// Thread-safety: one recording thread, any number of readers.
class LatencyHistogram {
 public:
  static constexpr int kSubBits = 4;
  static constexpr int kOctaves = 27;  ///< 2^26 µs ≈ 67 s
  static constexpr int kBuckets = kOctaves << kSubBits;

  void record(std::int64_t duration_ns) noexcept;

  struct Summary {
    std::uint64_t samples = 0;
    double p50_ms = 0.0;
    double p99_ms = 0.0;
    double max_ms = 0.0;
  };
  [[nodiscard]] Summary summary() const noexcept;
  /// The value below which `fraction` (0..1] of the samples lie, in ms (bucket upper bound).
  [[nodiscard]] double percentile_ms(double fraction) const noexcept;
  [[nodiscard]] std::uint64_t samples() const noexcept {
    return samples_.load(std::memory_order_relaxed);
  }

  /// Bucket of a duration in µs, and the upper bound of a bucket in µs (exposed for tests).
  [[nodiscard]] static int bucket_of(std::uint64_t micros) noexcept;
  [[nodiscard]] static double bucket_upper_us(int bucket) noexcept;

 private:
  std::array<std::atomic<std::uint64_t>, kBuckets> buckets_{};
  std::atomic<std::uint64_t> samples_{0};
  std::atomic<std::int64_t> max_ns_{0};
};

/// The stages whose latency is measured. Receive: packet timestamp → in the packet ring;
/// assemble: last packet of a frame dequeued → frame handed over (decode of that packet);
/// filter: filter call; publish: serialise + write; end_to_end: frame handed over by the
/// decoder → write returned (the deadline is checked against this one).
enum class Stage : std::uint8_t { kReceive = 0, kAssemble, kFilter, kPublish, kEndToEnd, kCount };
[[nodiscard]] const char* to_string(Stage stage) noexcept;

/// Counters from start-up. Each is written by one stage (named in its comment).
struct PipelineCounters {
  std::atomic<std::uint64_t> packets{0};          ///< receive: datagrams read
  std::atomic<std::uint64_t> kernel_drops{0};     ///< receive: kernel socket-buffer drops
  std::atomic<std::uint64_t> ring_drops{0};       ///< receive: packet ring full (assembler stalled)
  std::atomic<std::uint64_t> packets_decoded{0};  ///< assemble
  std::atomic<std::uint64_t> packets_rejected{0};  ///< assemble: wrong size, malformed, foreign
  std::atomic<std::uint64_t> packets_lost{0};      ///< assemble: gaps reported by the decoders
  std::atomic<std::uint64_t> frames_assembled{0};  ///< assemble
  std::atomic<std::uint64_t> frames_partial{0};    ///< assemble
  std::atomic<std::uint64_t> frames_empty{0};      ///< assemble: released without a point
  std::atomic<std::uint64_t> seam_fragments{0};    ///< assemble: AssemblerStats::seam_fragments
  std::atomic<std::uint64_t> stream_restarts{0};   ///< assemble: the sensor started over
  std::atomic<std::uint64_t> frames_dropped_filter{0};   ///< assemble: newer frame replaced it
  std::atomic<std::uint64_t> frames_dropped_publish{0};  ///< filter: newer frame replaced it
  std::atomic<std::uint64_t> frames_filtered{0};         ///< filter
  std::atomic<std::uint64_t> degraded_frames{0};         ///< filter: frames the fallback filtered
  std::atomic<std::uint64_t> degraded_switches{0};       ///< filter: switches into degraded mode
  std::atomic<std::uint32_t> degraded{0};                ///< filter: 1 while degraded
  std::atomic<std::uint64_t> frames_published{0};        ///< publish
  std::atomic<std::uint64_t> publish_timeouts{0};        ///< publish: write timed out
  std::atomic<std::uint64_t> publish_errors{0};          ///< publish: other write failures
  std::atomic<std::uint64_t> deadline_misses{0};         ///< publish
  std::atomic<std::uint32_t> consecutive_misses{0};      ///< publish; read by filter
  std::atomic<std::uint64_t> points_published{0};        ///< publish: points in the cleaned cloud
  std::atomic<std::uint64_t> points_removed{0};          ///< publish: points the filter removed
  std::atomic<std::uint64_t> publish_cpu_ns{0};          ///< publish: thread CPU time in publish()
};

/// A plain copy of everything, for printing and the status topic.
struct PipelineSnapshot {
  std::uint64_t packets = 0, kernel_drops = 0, ring_drops = 0, packets_decoded = 0,
                packets_rejected = 0, packets_lost = 0, frames_assembled = 0, frames_partial = 0,
                frames_dropped = 0, frames_filtered = 0, degraded_frames = 0, degraded_switches = 0,
                frames_published = 0, publish_timeouts = 0, publish_errors = 0, deadline_misses = 0,
                points_published = 0, points_removed = 0, publish_cpu_ns = 0;
  /// Frames not handed to the filter: without a point, or a partial rotation at the seam of a
  /// looped replay.
  std::uint64_t frames_skipped = 0;
  std::uint64_t stream_restarts = 0;  ///< the sensor started over (reboot, capture replayed)
  std::uint32_t consecutive_misses = 0;
  bool degraded = false;
  std::array<LatencyHistogram::Summary, static_cast<std::size_t>(Stage::kCount)> latency{};

  /// One human-readable line (allocates; not for the real-time threads).
  [[nodiscard]] std::string to_line() const;
};

}  // namespace ldn::rt
