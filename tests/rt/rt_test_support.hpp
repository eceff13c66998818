#pragma once
// Test doubles for the pipeline: a synthetic packet source and assembler, slow filters, a
// recording publisher, and DDS helpers (loopback configuration, per-run random domain).

#include <gtest/gtest.h>
#include <unistd.h>

#include <array>
#include <atomic>
#include <chrono>
#include <cmath>
#include <cstdlib>
#include <random>
#include <string>
#include <thread>
#include <vector>

#include "common/test_data.hpp"
#include "ldn/rt/assembler.hpp"
#include "ldn/rt/filter.hpp"
#include "ldn/rt/publisher.hpp"
#include "ldn/rt/sources.hpp"

namespace ldn::rt::test {

/// `total` datagrams of 16 bytes (a little-endian sequence number first), optionally paced.
class SyntheticSource final : public PacketSource {
 public:
  SyntheticSource(std::uint64_t total, std::chrono::microseconds spacing, bool live)
      : total_(total), spacing_(spacing), live_(live) {}
  SourceResult next(drivers::io::UdpPacket& out, std::chrono::milliseconds) noexcept override {
    if (sent_ >= total_) return SourceResult::kEnd;
    if (spacing_.count() > 0) std::this_thread::sleep_for(spacing_);
    for (int i = 0; i < 8; ++i) bytes_[i] = static_cast<std::uint8_t>(sent_ >> (8 * i));
    out.payload = std::span<const std::uint8_t>(bytes_.data(), bytes_.size());
    out.timestamp_ns = std::chrono::duration_cast<std::chrono::nanoseconds>(
                           std::chrono::system_clock::now().time_since_epoch())
                           .count();
    out.dst_port = 2368;
    ++sent_;
    return SourceResult::kPacket;
  }
  [[nodiscard]] bool live() const noexcept override { return live_; }

 private:
  std::uint64_t total_;
  std::chrono::microseconds spacing_;
  bool live_;
  std::uint64_t sent_ = 0;
  std::array<std::uint8_t, 16> bytes_{};
};

/// Every `packets_per_frame` datagrams make one complete frame of `rows` × `cols` in which
/// every pixel has a return (a cylinder of radius 10 m) and pixel (0, 0) carries the frame id
/// in its intensity. Checks that sequence numbers arrive in order, with no gap.
class SyntheticAssembler final : public FrameAssembler {
 public:
  SyntheticAssembler(std::uint32_t rows, std::uint32_t cols, std::uint32_t packets_per_frame,
                     double frame_rate_hz = 10.0)
      : packets_per_frame_(packets_per_frame), rate_(frame_rate_hz) {
    frame_.allocate({rows, cols, 1});
  }
  drivers::PacketStatus route(const drivers::io::UdpPacket& packet,
                              drivers::FrameSink& sink) noexcept override {
    std::uint64_t seq = 0;
    for (int i = 0; i < 8; ++i) seq |= static_cast<std::uint64_t>(packet.payload[i]) << (8 * i);
    if (seq != expected_seq_) ++out_of_order_;
    expected_seq_ = seq + 1;
    ++stats_.packets_decoded;
    if (++in_frame_ == packets_per_frame_) {
      in_frame_ = 0;
      fill(packet.timestamp_ns);
      sink.on_frame(frame_);
      frame_.clear();
    }
    return drivers::PacketStatus::kOk;
  }
  void poll(std::int64_t, drivers::FrameSink&) noexcept override {}
  void flush(drivers::FrameSink&) noexcept override {}
  void restart(drivers::FrameSink&) noexcept override { in_frame_ = 0; }
  [[nodiscard]] AssemblerStats stats() const noexcept override { return stats_; }
  [[nodiscard]] double frame_rate_hz() const noexcept override { return rate_; }
  [[nodiscard]] const std::string& error() const noexcept override { return error_; }
  [[nodiscard]] std::uint64_t out_of_order() const noexcept { return out_of_order_; }
  [[nodiscard]] std::uint64_t frames_made() const noexcept { return next_id_; }

 private:
  void fill(std::int64_t time_ns) noexcept {
    const std::uint32_t rows = frame_.rows(), cols = frame_.cols();
    for (std::uint32_t r = 0; r < rows; ++r) {
      for (std::uint32_t c = 0; c < cols; ++c) {
        const float az = 6.2831853f * static_cast<float>(c) / static_cast<float>(cols);
        const float z = 1.0f - 0.1f * static_cast<float>(r);
        frame_.set_pixel(frame_.index(0, r, c), 10.0f, 10.0f * std::cos(az), 10.0f * std::sin(az),
                         z, static_cast<float>(r), core::ReturnType::kSingle, c * 1000u);
      }
    }
    frame_.intensity[0] = static_cast<float>(next_id_);
    for (std::uint32_t c = 0; c < cols; ++c) frame_.set_column(c, time_ns);
    frame_.info.frame_id = next_id_++;
    frame_.info.start_time_ns = time_ns;
    frame_.info.end_time_ns = time_ns;
    frame_.info.complete = true;
    frame_.info.packets_received = packets_per_frame_;
    frame_.info.packets_expected = packets_per_frame_;
  }

  core::RangeImage frame_;
  std::uint32_t packets_per_frame_;
  std::uint32_t in_frame_ = 0;
  double rate_;
  std::uint64_t expected_seq_ = 0;
  std::uint64_t out_of_order_ = 0;
  std::uint64_t next_id_ = 0;
  AssemblerStats stats_;
  std::string error_;
};

/// Pass-through that takes `delay` per frame: a filter slower than the sensor.
class SlowFilter final : public FrameFilter {
 public:
  explicit SlowFilter(std::chrono::microseconds delay) : delay_(delay) {}
  [[nodiscard]] const char* name() const noexcept override { return "slow"; }
  void prepare(const core::RangeImageGeometry&) override {}
  void filter(const core::RangeImage& in, FilterResult& out) noexcept override {
    std::this_thread::sleep_for(delay_);
    inner_.filter(in, out);
    calls_.fetch_add(1);
  }
  [[nodiscard]] std::uint64_t calls() const noexcept { return calls_.load(); }

 private:
  std::chrono::microseconds delay_;
  PassThroughFilter inner_;
  std::atomic<std::uint64_t> calls_{0};
};

/// Remembers the frame ids it published (capacity fixed up front: publish() never allocates).
class RecordingPublisher final : public FramePublisher {
 public:
  explicit RecordingPublisher(std::size_t capacity) { ids_.resize(capacity); }
  void prepare(const core::RangeImageGeometry& g) override {
    prepared_ = true;
    geometry_ = g;
  }
  using FramePublisher::publish;
  PublishStatus publish(const core::RangeImage& frame,
                        const FilterResult& result) noexcept override {
    const auto n = count_.load();
    if (n < ids_.size()) ids_[n] = frame.info.frame_id;
    kept_total_ += result.kept;
    count_.store(n + 1);
    return PublishStatus::kOk;
  }
  [[nodiscard]] std::vector<std::uint64_t> ids() const {
    return {ids_.begin(),
            ids_.begin() + static_cast<std::ptrdiff_t>(std::min(count_.load(), ids_.size()))};
  }
  [[nodiscard]] std::size_t count() const noexcept { return count_.load(); }
  [[nodiscard]] std::uint64_t kept_total() const noexcept { return kept_total_; }
  [[nodiscard]] bool prepared() const noexcept { return prepared_; }

 private:
  std::vector<std::uint64_t> ids_;
  std::atomic<std::size_t> count_{0};
  std::uint64_t kept_total_ = 0;
  bool prepared_ = false;
  core::RangeImageGeometry geometry_{};
};

/// Points every DDS participant of this process at the shipped loopback configuration.
/// Called before the first DDS entity is created.
inline void use_loopback_dds() {
  static const bool done = [] {
    const std::string uri =
        "file://" + ldn::test::source_file("config/cyclonedds-loopback.xml").string();
    setenv("CYCLONEDDS_URI", uri.c_str(), 1);
    return true;
  }();
  (void)done;
}

/// A DDS domain id chosen at random once per process, so that test runs in parallel (and
/// other users of the machine) do not see each other's samples.
inline std::uint32_t test_domain() {
  static const std::uint32_t domain = [] {
    std::random_device rd;
    return static_cast<std::uint32_t>(1 + rd() % 200);
  }();
  return domain;
}

/// A topic prefix unique to this process and call.
inline std::string unique_prefix(const std::string& base) {
  static std::atomic<int> counter{0};
  return base + "_" + std::to_string(getpid()) + "_" + std::to_string(counter.fetch_add(1));
}

}  // namespace ldn::rt::test
