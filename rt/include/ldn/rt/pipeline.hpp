#pragma once
/// @file pipeline.hpp
/// @brief receive → assemble → filter → publish, each on its own thread.
///
/// Frames live in a fixed pool of slots (range image + filter result), allocated for the
/// sensor geometry when its first frame arrives; after that nothing is allocated. Slots move
/// between threads by index through bounded lock-free queues:
///
///   receive --PacketRing--> assemble --LatestQueue--> filter --LatestQueue--> publish
///       ^ never waits          ^ swaps the decoder's frame with a free slot        |
///                              +------------- free slots (IndexRing × 2) ----------+
///
/// Overload (OverloadPolicy::kDropOldest, the default): when filter or publish is slower than
/// the sensor, the newest frame wins; the older waiting frame is reclaimed and counted in
/// frames_dropped. The receive thread never waits: it only drops (and counts) when the packet
/// ring itself is full, i.e. when decoding cannot keep up. OverloadPolicy::kBlock makes every
/// stage wait for the next one instead (offline replay as fast as possible; never for a live
/// sensor, for which the receive thread drops instead of waiting).
///
/// Deadline: a frame is late when "decoder handed it over" → "publish returned" exceeds
/// deadline_ms (0 = one frame period). With degraded mode on, after N consecutive late frames
/// the filter stage switches to the fallback filter, and back after M on-time frames.
///
/// Thread-safety: start(), request_stop() and snapshot() may be called from any thread;
/// request_stop() is async-signal-safe (one atomic store).

#include <array>
#include <atomic>
#include <chrono>
#include <cstdint>
#include <memory>
#include <mutex>
#include <string>
#include <thread>
#include <vector>

#include "ldn/rt/assembler.hpp"
#include "ldn/rt/config.hpp"
#include "ldn/rt/filter.hpp"
#include "ldn/rt/packet_ring.hpp"
#include "ldn/rt/publisher.hpp"
#include "ldn/rt/queues.hpp"
#include "ldn/rt/sources.hpp"
#include "ldn/rt/stats.hpp"

namespace ldn::rt {

/// What the stages are made of. The pipeline owns source, assembler and filters; the
/// publisher is borrowed and must outlive the pipeline.
struct PipelineParts {
  std::unique_ptr<PacketSource> source;
  std::unique_ptr<FrameAssembler> assembler;
  std::unique_ptr<FrameFilter> filter;    ///< the primary filter
  std::unique_ptr<FrameFilter> fallback;  ///< degraded-mode filter; required when enabled
  FramePublisher* publisher = nullptr;
};

class Pipeline {
 public:
  /// @throw std::invalid_argument when a part is missing or the config is inconsistent.
  Pipeline(const PipelineConfig& config, PipelineParts parts);
  /// Stops (as request_stop) and joins the threads.
  ~Pipeline();
  Pipeline(const Pipeline&) = delete;
  Pipeline& operator=(const Pipeline&) = delete;

  /// Allocates the frame pool and prepares filters and publisher for `geometry` now, before
  /// start(), instead of on the first frame (where first-touch page faults of tens of MB
  /// would delay the first frames and make the pipeline drop the ones arriving meanwhile).
  /// Optional. @throw std::logic_error after start(); whatever prepare() of a part throws.
  void prepare(const core::RangeImageGeometry& geometry);

  /// Starts the four stage threads. Affinity/priority that cannot be applied produce a warning
  /// (see warnings()), never a failure.
  void start();
  /// Asks the receive stage to stop reading; later stages drain what is in flight.
  void request_stop() noexcept { stop_.store(true, std::memory_order_release); }
  /// True once every stage has finished (end of a capture, or a stop request drained).
  [[nodiscard]] bool finished() const noexcept {
    return publish_done_.load(std::memory_order_acquire);
  }
  /// Waits until finished() (or `timeout`, when positive). Returns finished().
  bool wait(std::chrono::milliseconds timeout = std::chrono::milliseconds(0));
  /// Joins the threads; call after finished() or request_stop().
  void join();

  [[nodiscard]] PipelineSnapshot snapshot() const noexcept;
  [[nodiscard]] const PipelineCounters& counters() const noexcept { return counters_; }
  /// Warnings from thread set-up (affinity, SCHED_FIFO). Thread-safe.
  [[nodiscard]] std::vector<std::string> warnings() const;
  /// A fatal driver error seen by the assemble stage (the stream could not be decoded).
  [[nodiscard]] std::string error() const;
  /// The deadline in force (ns; 0 until the frame rate is known).
  [[nodiscard]] std::int64_t deadline_ns() const noexcept {
    return deadline_ns_.load(std::memory_order_relaxed);
  }

 private:
  struct Slot;
  class Sink;

  void receive_loop() noexcept;
  void assemble_loop() noexcept;
  void filter_loop() noexcept;
  void publish_loop() noexcept;
  void on_frame(core::RangeImage& frame) noexcept;
  bool take_free_slot(std::uint32_t& index) noexcept;
  void configure_thread(const StageConfig& stage, const char* name);
  void sync_assembler_stats() noexcept;

  PipelineConfig config_;
  PipelineParts parts_;
  PipelineCounters counters_;
  std::array<LatencyHistogram, static_cast<std::size_t>(Stage::kCount)> latency_;

  std::vector<Slot> slots_;
  core::RangeImageGeometry geometry_{};
  bool pool_ready_ = false;        ///< assemble thread only (or prepare() before start)
  bool first_frame_seen_ = false;  ///< assemble thread only
  bool parts_prepared_ = false;    ///< prepare() ran: filter/publish need not prepare again
  void allocate_pool(const core::RangeImageGeometry& geometry);
  std::uint32_t spare_ = 0;  ///< the slot the assembler swaps into next
  PacketRing packets_;
  LatestQueue ready_;            ///< assemble → filter
  LatestQueue filtered_;         ///< filter → publish
  IndexRing free_from_filter_;   ///< slots the filter reclaimed (dropped before publish)
  IndexRing free_from_publish_;  ///< slots published
  Event packet_event_, ready_event_, filtered_event_, free_event_, space_event_;

  std::atomic<bool> stop_{false};
  std::atomic<bool> receive_done_{false}, assemble_done_{false}, filter_done_{false},
      publish_done_{false};
  std::atomic<std::int64_t> deadline_ns_{0};
  std::atomic<std::uint32_t> consecutive_on_time_{0};
  std::int64_t last_packet_steady_ns_ = 0;  ///< assemble thread

  std::vector<std::thread> threads_;
  mutable std::mutex mutex_;  ///< warnings_ and error_ only (set-up and shutdown paths)
  std::vector<std::string> warnings_;
  std::string error_;
};

/// Steady-clock time in ns (the pipeline's internal clock).
[[nodiscard]] std::int64_t steady_now_ns() noexcept;

/// Applies affinity and SCHED_FIFO priority to the calling thread. Returns an empty string on
/// success, else a warning naming the stage and the reason (e.g. missing CAP_SYS_NICE).
[[nodiscard]] std::string apply_thread_config(const StageConfig& stage, const char* name);

}  // namespace ldn::rt
