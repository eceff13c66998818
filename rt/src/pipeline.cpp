#include "ldn/rt/pipeline.hpp"

#include <pthread.h>
#include <sched.h>

#include <cerrno>
#include <cstring>
#include <ctime>
#include <stdexcept>

namespace ldn::rt {
namespace {

constexpr std::chrono::milliseconds kReceiveTimeout{50};
constexpr std::chrono::milliseconds kIdleWait{10};
constexpr std::int64_t kPollPeriodNs = 10'000'000;

std::int64_t wall_now_ns() noexcept {
  return std::chrono::duration_cast<std::chrono::nanoseconds>(
             std::chrono::system_clock::now().time_since_epoch())
      .count();
}

std::int64_t thread_cpu_ns() noexcept {
  timespec ts{};
  clock_gettime(CLOCK_THREAD_CPUTIME_ID, &ts);
  return static_cast<std::int64_t>(ts.tv_sec) * 1'000'000'000 + ts.tv_nsec;
}

std::size_t stage_index(Stage stage) { return static_cast<std::size_t>(stage); }

/// Block policy: waits until the consumer has made room in `queue` (it signals `space`).
template <typename Queue, typename Event>
void wait_while_full(const Queue& queue, Event& space) noexcept {
  while (queue.full()) {
    const std::uint32_t epoch = space.epoch();
    if (!queue.full()) break;
    space.wait_for(epoch, kIdleWait);
  }
}

}  // namespace

std::int64_t steady_now_ns() noexcept {
  return std::chrono::duration_cast<std::chrono::nanoseconds>(
             std::chrono::steady_clock::now().time_since_epoch())
      .count();
}

std::string apply_thread_config(const StageConfig& stage, const char* name) {
  std::string warning;
  if (stage.cpu >= 0) {
    cpu_set_t set;
    CPU_ZERO(&set);
    CPU_SET(static_cast<unsigned>(stage.cpu), &set);
    const int rc = pthread_setaffinity_np(pthread_self(), sizeof(set), &set);
    if (rc != 0) {
      warning += std::string("stage ") + name + ": cannot pin to CPU " + std::to_string(stage.cpu) +
                 " (" + std::strerror(rc) + "); running unpinned";
    }
  }
  if (stage.priority > 0) {
    sched_param param{};
    param.sched_priority = stage.priority;
    const int rc = pthread_setschedparam(pthread_self(), SCHED_FIFO, &param);
    if (rc != 0) {
      if (!warning.empty()) warning += "; ";
      warning += std::string("stage ") + name + ": SCHED_FIFO priority " +
                 std::to_string(stage.priority) + " not permitted (" + std::strerror(rc) +
                 "; needs CAP_SYS_NICE or an rtprio limit); running with normal scheduling";
    }
  }
  return warning;
}

struct Pipeline::Slot {
  core::RangeImage image;
  FilterResult result;
  std::int64_t complete_ns = 0;     ///< steady time the decoder handed the frame over
  std::int64_t last_packet_ns = 0;  ///< steady time its completing packet was dequeued
  bool degraded = false;
};

class Pipeline::Sink final : public drivers::FrameSink {
 public:
  explicit Sink(Pipeline& pipeline) : pipeline_(pipeline) {}
  void on_frame(core::RangeImage& frame) noexcept override { pipeline_.on_frame(frame); }

 private:
  Pipeline& pipeline_;
};

Pipeline::Pipeline(const PipelineConfig& config, PipelineParts parts)
    : config_(config),
      parts_(std::move(parts)),
      packets_(config.packet_ring_bytes),
      ready_(config.queue_depth),
      filtered_(config.queue_depth),
      free_from_filter_(2 * config.queue_depth + 4),
      free_from_publish_(2 * config.queue_depth + 4) {
  if (!parts_.source) throw std::invalid_argument("pipeline: no packet source");
  if (!parts_.assembler) throw std::invalid_argument("pipeline: no assembler");
  if (!parts_.filter) throw std::invalid_argument("pipeline: no filter");
  if (parts_.publisher == nullptr) throw std::invalid_argument("pipeline: no publisher");
  if (config_.degraded_enabled && !parts_.fallback) {
    throw std::invalid_argument("pipeline: degraded mode enabled without a fallback filter");
  }
  // Enough slots that, with every queue full and each stage holding one, a free slot is left
  // for the assembler: it then never has to wait for (or steal from) a later stage.
  slots_.resize(2 * config_.queue_depth + 3);
  if (config_.deadline_ms > 0.0) {
    deadline_ns_.store(static_cast<std::int64_t>(config_.deadline_ms * 1e6));
  }
}

Pipeline::~Pipeline() {
  request_stop();
  join();
}

void Pipeline::allocate_pool(const core::RangeImageGeometry& geometry) {
  geometry_ = geometry;
  for (auto& slot : slots_) {
    slot.image.allocate(geometry_);
    slot.result.prepare(geometry_);
  }
  spare_ = 0;
  for (std::uint32_t i = 1; i < slots_.size(); ++i) (void)free_from_publish_.push(i);
  pool_ready_ = true;
}

void Pipeline::prepare(const core::RangeImageGeometry& geometry) {
  if (!threads_.empty()) throw std::logic_error("pipeline: prepare() after start()");
  if (geometry.pixels() == 0) throw std::invalid_argument("pipeline: empty geometry");
  if (pool_ready_) return;
  allocate_pool(geometry);
  parts_.filter->prepare(geometry);
  if (parts_.fallback) parts_.fallback->prepare(geometry);
  parts_.publisher->prepare(geometry);
  parts_prepared_ = true;
}

void Pipeline::start() {
  if (!threads_.empty()) throw std::logic_error("pipeline: already started");
  threads_.emplace_back([this] { publish_loop(); });
  threads_.emplace_back([this] { filter_loop(); });
  threads_.emplace_back([this] { assemble_loop(); });
  threads_.emplace_back([this] { receive_loop(); });
}

bool Pipeline::wait(std::chrono::milliseconds timeout) {
  const auto until = std::chrono::steady_clock::now() + timeout;
  while (!finished()) {
    if (timeout.count() > 0 && std::chrono::steady_clock::now() >= until) break;
    std::this_thread::sleep_for(std::chrono::milliseconds(5));
  }
  return finished();
}

void Pipeline::join() {
  for (auto& t : threads_) {
    if (t.joinable()) t.join();
  }
}

void Pipeline::configure_thread(const StageConfig& stage, const char* name) {
  char thread_name[16];
  std::snprintf(thread_name, sizeof(thread_name), "ldn-%s", name);
  pthread_setname_np(pthread_self(), thread_name);
  if (stage.cpu < 0 && stage.priority <= 0) return;
  std::string warning = apply_thread_config(stage, name);
  if (!warning.empty()) {
    const std::lock_guard lock(mutex_);
    warnings_.push_back(std::move(warning));
  }
}

std::vector<std::string> Pipeline::warnings() const {
  const std::lock_guard lock(mutex_);
  return warnings_;
}

std::string Pipeline::error() const {
  const std::lock_guard lock(mutex_);
  return error_;
}

// ---------------------------------------------------------------------------------------------
// receive

void Pipeline::receive_loop() noexcept {
  configure_thread(config_.receive, "receive");
  PacketSource& source = *parts_.source;
  const bool live = source.live();
  drivers::io::UdpPacket packet;
  while (!stop_.load(std::memory_order_acquire)) {
    const SourceResult result = source.next(packet, kReceiveTimeout);
    counters_.kernel_drops.store(source.kernel_drops(), std::memory_order_relaxed);
    if (result == SourceResult::kEnd) break;
    if (result == SourceResult::kTimeout) continue;
    counters_.packets.fetch_add(1, std::memory_order_relaxed);
    bool pushed = packets_.push(packet);
    // A sensor cannot be held back: a full ring is a counted drop. A file can wait.
    while (!pushed && !live && !stop_.load(std::memory_order_acquire)) {
      std::this_thread::sleep_for(std::chrono::microseconds(200));
      pushed = packets_.push(packet);
    }
    if (!pushed) {
      counters_.ring_drops.fetch_add(1, std::memory_order_relaxed);
      continue;
    }
    if (live) latency_[stage_index(Stage::kReceive)].record(wall_now_ns() - packet.timestamp_ns);
    packet_event_.notify();
  }
  receive_done_.store(true, std::memory_order_release);
  packet_event_.notify();
}

// ---------------------------------------------------------------------------------------------
// assemble

void Pipeline::sync_assembler_stats() noexcept {
  const AssemblerStats s = parts_.assembler->stats();
  counters_.packets_decoded.store(s.packets_decoded, std::memory_order_relaxed);
  counters_.packets_rejected.store(s.packets_rejected, std::memory_order_relaxed);
  counters_.packets_lost.store(s.packets_lost, std::memory_order_relaxed);
  counters_.seam_fragments.store(s.seam_fragments, std::memory_order_relaxed);
  counters_.stream_restarts.store(s.stream_restarts, std::memory_order_relaxed);
}

void Pipeline::assemble_loop() noexcept {
  configure_thread(config_.assemble, "assemble");
  Sink sink(*this);
  FrameAssembler& assembler = *parts_.assembler;
  std::int64_t last_packet_time = 0;  // stream clock (packet timestamps)
  std::int64_t last_packet_steady = 0;
  std::int64_t last_poll = 0;
  bool seen_packet = false;
  while (true) {
    const std::uint32_t epoch = packet_event_.epoch();
    drivers::io::UdpPacket packet;
    if (packets_.peek(packet)) {
      last_packet_steady_ns_ = steady_now_ns();
      last_packet_steady = last_packet_steady_ns_;
      last_packet_time = packet.timestamp_ns;
      seen_packet = true;
      if (packet.stream_restart) assembler.restart(sink);
      (void)assembler.route(packet, sink);
      packets_.pop();
      if (last_packet_steady - last_poll > kPollPeriodNs) {
        last_poll = last_packet_steady;
        sync_assembler_stats();
      }
      continue;
    }
    if (receive_done_.load(std::memory_order_acquire) && packets_.empty()) break;
    if (seen_packet) {
      // Gap timeouts run on the stream's own clock, so that a capture replayed with its
      // original timestamps is not cut into partial frames by the host clock.
      const std::int64_t now = steady_now_ns();
      assembler.poll(last_packet_time + (now - last_packet_steady), sink);
    }
    sync_assembler_stats();
    packet_event_.wait_for(epoch, kIdleWait);
  }
  assembler.flush(sink);
  sync_assembler_stats();
  if (!assembler.error().empty()) {
    const std::lock_guard lock(mutex_);
    error_ = assembler.error();
  }
  assemble_done_.store(true, std::memory_order_release);
  ready_event_.notify();
}

bool Pipeline::take_free_slot(std::uint32_t& index) noexcept {
  while (true) {
    const std::uint32_t epoch = free_event_.epoch();
    if (free_from_publish_.pop(index) || free_from_filter_.pop(index)) return true;
    if (config_.overload == OverloadPolicy::kDropOldest && ready_.steal(index)) {
      counters_.frames_dropped_filter.fetch_add(1, std::memory_order_relaxed);
      return true;
    }
    // Block policy, or (impossible by pool sizing) every slot busy downstream.
    free_event_.wait_for(epoch, kIdleWait);
  }
}

void Pipeline::on_frame(core::RangeImage& frame) noexcept {
  if (frame.empty()) return;
  if (frame.count_valid() == 0) {
    // A cloud without a point is no frame of the scene (e.g. the sliver of rotation a capture
    // starts with): a subscriber must not take it for an empty street.
    counters_.frames_empty.fetch_add(1, std::memory_order_relaxed);
    return;
  }
  if (!first_frame_seen_ && pool_ready_ && frame.geometry() != geometry_) {
    // prepare() guessed another geometry (e.g. the second return not kept): nothing is in
    // flight yet, so the pool can still be rebuilt; filter and publisher re-prepare by
    // themselves when they see the new geometry.
    while (free_from_publish_.pop(spare_)) {
    }
    pool_ready_ = false;
  }
  first_frame_seen_ = true;
  if (!pool_ready_) {
    // First frame: the geometry is known now. This is the one allocation of the pool.
    try {
      allocate_pool(frame.geometry());
    } catch (...) {
      const std::lock_guard lock(mutex_);
      error_ = "cannot allocate the frame pool";
      stop_.store(true);
      return;
    }
  }
  if (deadline_ns_.load(std::memory_order_relaxed) == 0) {
    const double rate = parts_.assembler->frame_rate_hz();
    if (rate > 0.0) deadline_ns_.store(static_cast<std::int64_t>(1e9 / rate));
  }
  counters_.frames_assembled.fetch_add(1, std::memory_order_relaxed);
  if (!frame.info.complete) counters_.frames_partial.fetch_add(1, std::memory_order_relaxed);
  if (frame.geometry() != geometry_ || frame.info.sensor_id != 0) {
    // One pipeline serves one sensor; other streams on the port are counted, not published.
    counters_.frames_dropped_filter.fetch_add(1, std::memory_order_relaxed);
    return;
  }
  Slot& slot = slots_[spare_];
  slot.image.swap(frame);
  slot.complete_ns = steady_now_ns();
  slot.last_packet_ns = last_packet_steady_ns_;
  latency_[stage_index(Stage::kAssemble)].record(slot.complete_ns - slot.last_packet_ns);

  if (config_.overload == OverloadPolicy::kBlock) wait_while_full(ready_, free_event_);
  std::uint32_t evicted = 0;
  if (ready_.push(spare_, evicted)) {
    counters_.frames_dropped_filter.fetch_add(1, std::memory_order_relaxed);
    spare_ = evicted;
  } else {
    (void)take_free_slot(spare_);
  }
  ready_event_.notify();
}

// ---------------------------------------------------------------------------------------------
// filter

void Pipeline::filter_loop() noexcept {
  configure_thread(config_.filter, "filter");
  core::RangeImageGeometry prepared = parts_prepared_ ? geometry_ : core::RangeImageGeometry{};
  bool degraded = false;
  bool failed = false;
  PassThroughFilter pass_through;
  while (true) {
    const std::uint32_t epoch = ready_event_.epoch();
    std::uint32_t index = 0;
    if (ready_.pop(index)) {
      free_event_.notify();  // room in the ready queue (block policy)
      Slot& slot = slots_[index];
      if (!failed && !(slot.image.geometry() == prepared)) {
        try {
          parts_.filter->prepare(slot.image.geometry());
          if (parts_.fallback) parts_.fallback->prepare(slot.image.geometry());
          prepared = slot.image.geometry();
        } catch (const std::exception& e) {
          failed = true;
          const std::lock_guard lock(mutex_);
          error_ = std::string("filter: ") + e.what();
          stop_.store(true);
        }
      }
      if (config_.degraded_enabled && parts_.fallback) {
        if (!degraded && counters_.consecutive_misses.load(std::memory_order_relaxed) >=
                             config_.degraded_after_misses) {
          degraded = true;
          consecutive_on_time_.store(0, std::memory_order_relaxed);
          counters_.degraded_switches.fetch_add(1, std::memory_order_relaxed);
        } else if (degraded && consecutive_on_time_.load(std::memory_order_relaxed) >=
                                   config_.degraded_recover_after) {
          degraded = false;
          counters_.consecutive_misses.store(0, std::memory_order_relaxed);
        }
        counters_.degraded.store(degraded ? 1 : 0, std::memory_order_relaxed);
      }
      FrameFilter& filter = failed ? pass_through : degraded ? *parts_.fallback : *parts_.filter;
      const std::int64_t t0 = steady_now_ns();
      filter.filter(slot.image, slot.result);
      latency_[stage_index(Stage::kFilter)].record(steady_now_ns() - t0);
      slot.degraded = degraded;
      counters_.frames_filtered.fetch_add(1, std::memory_order_relaxed);
      if (degraded) counters_.degraded_frames.fetch_add(1, std::memory_order_relaxed);

      if (config_.overload == OverloadPolicy::kBlock) wait_while_full(filtered_, space_event_);
      std::uint32_t evicted = 0;
      if (filtered_.push(index, evicted)) {
        counters_.frames_dropped_publish.fetch_add(1, std::memory_order_relaxed);
        (void)free_from_filter_.push(evicted);  // capacity exceeds the pool: cannot fail
        free_event_.notify();
      }
      filtered_event_.notify();
      continue;
    }
    if (assemble_done_.load(std::memory_order_acquire) && ready_.size() == 0) break;
    ready_event_.wait_for(epoch, std::chrono::milliseconds(50));
  }
  filter_done_.store(true, std::memory_order_release);
  filtered_event_.notify();
}

// ---------------------------------------------------------------------------------------------
// publish

void Pipeline::publish_loop() noexcept {
  configure_thread(config_.publish, "publish");
  core::RangeImageGeometry prepared = parts_prepared_ ? geometry_ : core::RangeImageGeometry{};
  bool failed = false;
  while (true) {
    const std::uint32_t epoch = filtered_event_.epoch();
    std::uint32_t index = 0;
    if (filtered_.pop(index)) {
      space_event_.notify();
      Slot& slot = slots_[index];
      if (!failed && !(slot.image.geometry() == prepared)) {
        try {
          parts_.publisher->prepare(slot.image.geometry());
          prepared = slot.image.geometry();
        } catch (const std::exception& e) {
          failed = true;
          const std::lock_guard lock(mutex_);
          error_ = std::string("publisher: ") + e.what();
          stop_.store(true);
        }
      }
      PublishStatus status = PublishStatus::kError;
      const std::int64_t cpu0 = thread_cpu_ns();
      const std::int64_t t0 = steady_now_ns();
      if (!failed) {
        status = parts_.publisher->publish(slot.image, slot.result,
                                           FrameTiming{slot.last_packet_ns, slot.complete_ns});
      }
      const std::int64_t t1 = steady_now_ns();
      counters_.publish_cpu_ns.fetch_add(static_cast<std::uint64_t>(thread_cpu_ns() - cpu0),
                                         std::memory_order_relaxed);
      latency_[stage_index(Stage::kPublish)].record(t1 - t0);
      const std::int64_t end_to_end = t1 - slot.complete_ns;
      latency_[stage_index(Stage::kEndToEnd)].record(end_to_end);
      switch (status) {
        case PublishStatus::kOk:
          counters_.frames_published.fetch_add(1, std::memory_order_relaxed);
          counters_.points_published.fetch_add(slot.result.kept, std::memory_order_relaxed);
          counters_.points_removed.fetch_add(slot.result.removed, std::memory_order_relaxed);
          break;
        case PublishStatus::kTimeout:
          counters_.publish_timeouts.fetch_add(1, std::memory_order_relaxed);
          break;
        case PublishStatus::kError:
          counters_.publish_errors.fetch_add(1, std::memory_order_relaxed);
          break;
      }
      const std::int64_t deadline = deadline_ns_.load(std::memory_order_relaxed);
      if (deadline > 0 && end_to_end > deadline) {
        counters_.deadline_misses.fetch_add(1, std::memory_order_relaxed);
        counters_.consecutive_misses.fetch_add(1, std::memory_order_relaxed);
        consecutive_on_time_.store(0, std::memory_order_relaxed);
      } else {
        counters_.consecutive_misses.store(0, std::memory_order_relaxed);
        consecutive_on_time_.fetch_add(1, std::memory_order_relaxed);
      }
      (void)free_from_publish_.push(index);
      free_event_.notify();
      continue;
    }
    if (filter_done_.load(std::memory_order_acquire) && filtered_.size() == 0) break;
    filtered_event_.wait_for(epoch, std::chrono::milliseconds(50));
  }
  publish_done_.store(true, std::memory_order_release);
}

PipelineSnapshot Pipeline::snapshot() const noexcept {
  PipelineSnapshot s;
  const auto& c = counters_;
  const auto r = std::memory_order_relaxed;
  s.packets = c.packets.load(r);
  s.kernel_drops = c.kernel_drops.load(r);
  s.ring_drops = c.ring_drops.load(r);
  s.packets_decoded = c.packets_decoded.load(r);
  s.packets_rejected = c.packets_rejected.load(r);
  s.packets_lost = c.packets_lost.load(r);
  s.frames_assembled = c.frames_assembled.load(r);
  s.frames_partial = c.frames_partial.load(r);
  s.frames_skipped = c.frames_empty.load(r) + c.seam_fragments.load(r);
  s.stream_restarts = c.stream_restarts.load(r);
  s.publish_timeouts = c.publish_timeouts.load(r);
  s.frames_dropped =
      c.frames_dropped_filter.load(r) + c.frames_dropped_publish.load(r) + s.publish_timeouts;
  s.frames_filtered = c.frames_filtered.load(r);
  s.degraded_frames = c.degraded_frames.load(r);
  s.degraded_switches = c.degraded_switches.load(r);
  s.frames_published = c.frames_published.load(r);
  s.publish_errors = c.publish_errors.load(r);
  s.deadline_misses = c.deadline_misses.load(r);
  s.points_published = c.points_published.load(r);
  s.points_removed = c.points_removed.load(r);
  s.publish_cpu_ns = c.publish_cpu_ns.load(r);
  s.consecutive_misses = c.consecutive_misses.load(r);
  s.degraded = c.degraded.load(r) != 0;
  for (std::size_t i = 0; i < latency_.size(); ++i) s.latency[i] = latency_[i].summary();
  return s;
}

}  // namespace ldn::rt
