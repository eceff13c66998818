#include "ldn/rt/recorder.hpp"

#include <dds/dds.h>
#include <dds/ddsi/ddsi_cdrstream.h>

#include <array>
#include <chrono>
#include <ctime>
#include <mutex>
#include <vector>

#include "ldn/rt/queues.hpp"

namespace ldn::rt {
namespace {

constexpr std::uint32_t kXcdr1 = 1;  // CDR_ENC_VERSION_1: classic CDR, what ROS 2 accepts
constexpr std::uint8_t kZeros[4] = {0, 0, 0, 0};
constexpr std::size_t kMaxChannels = 16;

std::int64_t thread_cpu_ns() noexcept {
  timespec ts{};
  clock_gettime(CLOCK_THREAD_CPUTIME_ID, &ts);
  return static_cast<std::int64_t>(ts.tv_sec) * 1'000'000'000 + ts.tv_nsec;
}

std::uint64_t wall_ns() noexcept {
  return static_cast<std::uint64_t>(std::chrono::duration_cast<std::chrono::nanoseconds>(
                                        std::chrono::system_clock::now().time_since_epoch())
                                        .count());
}

/// One serialized sample waiting for the disk. The stream owns its buffer (Cyclone's
/// allocator); it is reused from sample to sample and only grows for a larger sample.
struct Slot {
  dds_ostreamLE_t body{};
  std::array<std::uint8_t, 4> encapsulation{};
  std::uint32_t padding = 0;
  std::uint16_t channel = 0;
  std::uint32_t sequence = 0;
  std::uint64_t log_time_ns = 0;
  std::uint64_t publish_time_ns = 0;
};

struct LaneState {
  std::vector<Slot> slots;
  IndexRing free;    // recorder thread -> producer
  IndexRing filled;  // producer -> recorder thread
  LaneState(std::uint32_t count, std::size_t slot_bytes)
      : slots(count), free(count), filled(count) {
    for (std::uint32_t i = 0; i < count; ++i) {
      dds_ostreamLE_init(&slots[i].body, static_cast<std::uint32_t>(slot_bytes), kXcdr1);
      (void)free.push(i);
    }
  }
  ~LaneState() {
    for (auto& s : slots) dds_ostreamLE_fini(&s.body);
  }
  LaneState(const LaneState&) = delete;
  LaneState& operator=(const LaneState&) = delete;
};

}  // namespace

struct Recorder::Impl {
  McapWriter writer;
  LaneState clouds;
  LaneState status;
  Event wake;
  std::thread thread;
  std::atomic<bool> stopping{false};
  std::chrono::milliseconds stop_drain_limit;
  std::chrono::steady_clock::time_point stop_deadline{};  // written before `stopping` is set
  bool started = false;
  bool stopped = false;
  bool failed = false;                                 // recorder thread only
  std::array<std::uint32_t, kMaxChannels> sequence{};  // per channel, by its one producer
  std::array<bool, kMaxChannels> channel_is_cloud{};

  std::atomic<std::uint64_t> messages{0}, clouds_written{0}, dropped{0}, clouds_dropped{0},
      dropped_at_stop{0};
  std::atomic<std::uint64_t> chunks{0}, bytes{0}, thread_cpu{0}, serialize_cpu{0};
  mutable std::mutex error_mutex;
  std::string error;

  explicit Impl(const RecorderOptions& o)
      : writer(o.path, McapWriterOptions{.compression = o.compression}),
        clouds(o.cloud_slots, o.cloud_slot_bytes),
        status(o.status_slots, 64u << 10),
        stop_drain_limit(o.stop_drain_limit) {
    bytes.store(writer.stats().bytes);
  }

  LaneState& lane(Lane l) noexcept { return l == Lane::kClouds ? clouds : status; }

  void count_drop(std::uint16_t channel) noexcept {
    dropped.fetch_add(1, std::memory_order_relaxed);
    if (channel < kMaxChannels && channel_is_cloud[channel]) {
      clouds_dropped.fetch_add(1, std::memory_order_relaxed);
    }
  }

  void write(const Slot& s) {
    const std::span<const std::uint8_t> parts[] = {
        s.encapsulation, std::span<const std::uint8_t>(s.body.x.m_buffer, s.body.x.m_index),
        std::span<const std::uint8_t>(kZeros, s.padding)};
    writer.write_message(s.channel, s.sequence, s.log_time_ns, s.publish_time_ns, parts);
  }

  /// stop() was called and its drain limit has passed.
  [[nodiscard]] bool past_stop_deadline() const noexcept {
    return stopping.load(std::memory_order_acquire) &&
           std::chrono::steady_clock::now() >= stop_deadline;
  }

  /// Writes every queued slot of `l` (past the stop deadline: drops and counts it); returns
  /// whether there was one.
  bool drain(LaneState& l) {
    bool any = false;
    std::uint32_t index = 0;
    while (l.filled.pop(index)) {
      any = true;
      const Slot& s = l.slots[index];
      const bool too_late = !failed && past_stop_deadline();
      bool written = false;
      if (!failed && !too_late) {
        try {
          write(s);
          written = true;
          messages.fetch_add(1, std::memory_order_relaxed);
          if (channel_is_cloud[s.channel]) clouds_written.fetch_add(1, std::memory_order_relaxed);
        } catch (const std::exception& e) {
          fail(e.what());
        }
      }
      if (!written) {
        count_drop(s.channel);
        if (too_late) dropped_at_stop.fetch_add(1, std::memory_order_relaxed);
      }
      (void)l.free.push(index);
    }
    return any;
  }

  void fail(const std::string& what) {
    failed = true;
    const std::lock_guard lock(error_mutex);
    if (error.empty()) error = what;
  }

  void publish_stats() noexcept {
    chunks.store(writer.stats().chunks, std::memory_order_relaxed);
    bytes.store(writer.stats().bytes, std::memory_order_relaxed);
    thread_cpu.store(static_cast<std::uint64_t>(thread_cpu_ns()), std::memory_order_relaxed);
  }

  void run() {
    auto last_flush = std::chrono::steady_clock::now();
    while (true) {
      const std::uint32_t epoch = wake.epoch();
      const bool any = drain(clouds) | drain(status);
      const auto now = std::chrono::steady_clock::now();
      // A quiet topic still reaches the disk within a second (and survives a kill).
      if (!failed && now - last_flush > std::chrono::seconds(1)) {
        try {
          writer.flush_chunk();
        } catch (const std::exception& e) {
          fail(e.what());
        }
        last_flush = now;
      }
      publish_stats();
      if (any) continue;
      if (stopping.load(std::memory_order_acquire)) break;
      wake.wait_for(epoch, std::chrono::milliseconds(200));
    }
    (void)(drain(clouds) | drain(status));
    if (!failed) {
      try {
        writer.close();
      } catch (const std::exception& e) {
        fail(e.what());
      }
    }
    publish_stats();
  }
};

Recorder::Recorder(const RecorderOptions& options) : impl_(std::make_unique<Impl>(options)) {}

Recorder::~Recorder() { stop(); }

std::uint16_t Recorder::add_channel(const std::string& topic, const std::string& type_name,
                                    const std::string& definition,
                                    const std::map<std::string, std::string>& metadata) {
  if (impl_->started) throw std::logic_error("Recorder: channel added after start()");
  const std::uint16_t schema = impl_->writer.add_schema(type_name, "ros2msg", definition);
  const std::uint16_t channel = impl_->writer.add_channel(schema, topic, "cdr", metadata);
  if (channel >= kMaxChannels) throw std::logic_error("Recorder: too many channels");
  impl_->channel_is_cloud[channel] = type_name == "sensor_msgs/msg/PointCloud2";
  impl_->bytes.store(impl_->writer.stats().bytes);
  return channel;
}

void Recorder::start() {
  if (impl_->started) return;
  impl_->started = true;
  impl_->thread = std::thread([this] { impl_->run(); });
}

void Recorder::stop() {
  Impl& m = *impl_;
  if (m.stopped) return;
  m.stopped = true;
  if (!m.started) {
    try {
      m.writer.close();
    } catch (const std::exception& e) {
      m.fail(e.what());
    }
    return;
  }
  m.stop_deadline = std::chrono::steady_clock::now() + m.stop_drain_limit;
  m.stopping.store(true, std::memory_order_release);
  m.wake.notify();
  m.thread.join();
}

bool Recorder::record(Lane lane, std::uint16_t channel, const void* sample,
                      const dds_topic_descriptor& descriptor,
                      std::int64_t publish_time_ns) noexcept {
  Impl& m = *impl_;
  if (channel == 0 || channel >= kMaxChannels) return false;
  const std::uint32_t sequence = ++m.sequence[channel];  // gaps in a channel show drops
  LaneState& l = m.lane(lane);
  std::uint32_t index = 0;
  if (!l.free.pop(index)) {
    m.count_drop(channel);
    return false;
  }
  const std::int64_t cpu0 = thread_cpu_ns();
  Slot& s = l.slots[index];
  s.body.x.m_index = 0;
  s.body.x.m_xcdr_version = kXcdr1;
  dds_stream_writeLE(&s.body, static_cast<const char*>(sample), descriptor.m_ops);
  // The DDS payload: encapsulation CDR_LE (00 01), then options holding the number of
  // padding bytes that round the body up to a multiple of 4, as Cyclone's serdata does.
  s.padding = (4 - s.body.x.m_index % 4) % 4;
  s.encapsulation = {0x00, 0x01, 0x00, static_cast<std::uint8_t>(s.padding)};
  s.channel = channel;
  s.sequence = sequence;
  s.log_time_ns = wall_ns();
  s.publish_time_ns = static_cast<std::uint64_t>(publish_time_ns);
  (void)l.filled.push(index);  // cannot be full: it holds at most every slot
  m.serialize_cpu.fetch_add(static_cast<std::uint64_t>(thread_cpu_ns() - cpu0),
                            std::memory_order_relaxed);
  m.wake.notify();
  return true;
}

RecorderStats Recorder::stats() const {
  const Impl& m = *impl_;
  RecorderStats s;
  constexpr auto r = std::memory_order_relaxed;
  s.messages = m.messages.load(r);
  s.clouds = m.clouds_written.load(r);
  s.dropped = m.dropped.load(r);
  s.clouds_dropped = m.clouds_dropped.load(r);
  s.dropped_at_stop = m.dropped_at_stop.load(r);
  s.chunks = m.chunks.load(r);
  s.bytes = m.bytes.load(r);
  s.thread_cpu_ns = m.thread_cpu.load(r);
  s.serialize_cpu_ns = m.serialize_cpu.load(r);
  const std::lock_guard lock(m.error_mutex);
  s.error = m.error;
  return s;
}

}  // namespace ldn::rt
