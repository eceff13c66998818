#include "ldn/rt/sources.hpp"

#include <chrono>
#include <thread>

namespace ldn::rt {
namespace {
std::int64_t wall_now_ns() noexcept {
  return std::chrono::duration_cast<std::chrono::nanoseconds>(
             std::chrono::system_clock::now().time_since_epoch())
      .count();
}
}  // namespace

UdpSource::UdpSource(const drivers::io::UdpReceiverConfig& config) : receiver_(config) {}

SourceResult UdpSource::next(drivers::io::UdpPacket& out,
                             std::chrono::milliseconds timeout) noexcept {
  return receiver_.receive(out, timeout) ? SourceResult::kPacket : SourceResult::kTimeout;
}

std::uint64_t UdpSource::kernel_drops() const noexcept { return receiver_.stats().kernel_drops; }

PcapSource::PcapSource(const std::filesystem::path& path, ReplayOptions options)
    : reader_(path, options.filter), options_(options), clock_(options.rate) {}

SourceResult PcapSource::next(drivers::io::UdpPacket& out,
                              std::chrono::milliseconds timeout) noexcept {
  if (!pending_) {
    if (!read_in_pass()) {
      if (!options_.loop || packets_ == 0) return SourceResult::kEnd;
      try {
        reader_.rewind();
      } catch (...) {
        return SourceResult::kEnd;
      }
      index_in_pass_ = 0;
      clock_.rebase();
      ++loops_;
      if (!read_in_pass()) return SourceResult::kEnd;
      restarted_ = true;
    }
    pending_ = true;
  }
  // Sleep in slices no longer than the caller's timeout so that a stop request is seen.
  const auto delay = clock_.delay_for(packet_.timestamp_ns);
  if (delay > timeout) {
    std::this_thread::sleep_for(timeout);
    return SourceResult::kTimeout;
  }
  if (delay.count() > 0) std::this_thread::sleep_for(delay);
  pending_ = false;
  ++packets_;
  out = packet_;
  out.stream_restart = restarted_;
  restarted_ = false;
  if (options_.restamp && options_.rate > 0.0) out.timestamp_ns = wall_now_ns();
  return SourceResult::kPacket;
}

bool PcapSource::read_in_pass() noexcept {
  const bool cut = options_.loop;
  while (true) {
    if (cut && index_in_pass_ >= options_.end_packet) return false;
    if (!reader_.next(packet_)) return false;
    const std::uint64_t index = index_in_pass_++;
    if (!cut || index >= options_.first_packet) return true;
  }
}

std::uint64_t count_packets(const std::filesystem::path& path,
                            const drivers::io::UdpFilter& filter) {
  drivers::io::PcapReader reader(path, filter);
  drivers::io::UdpPacket packet;
  std::uint64_t n = 0;
  while (reader.next(packet)) ++n;
  return n;
}

}  // namespace ldn::rt
