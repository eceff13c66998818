#pragma once
/// @file sources.hpp
/// @brief Where the receive stage gets its datagrams: a live socket or a paced capture.

#include <chrono>
#include <cstdint>
#include <filesystem>
#include <memory>

#include "ldn/drivers/io/pcap.hpp"
#include "ldn/drivers/io/replay_clock.hpp"
#include "ldn/drivers/io/udp_receiver.hpp"

namespace ldn::rt {

enum class SourceResult : std::uint8_t { kPacket, kTimeout, kEnd };

/// A stream of UDP datagrams. Constructed (and possibly throwing) before the pipeline starts;
/// next() runs on the receive thread, is noexcept and allocation-free.
class PacketSource {
 public:
  virtual ~PacketSource() = default;
  /// Waits up to `timeout` for one datagram. `out.payload` is valid until the next call.
  virtual SourceResult next(drivers::io::UdpPacket& out,
                            std::chrono::milliseconds timeout) noexcept = 0;
  /// Datagrams the kernel dropped before they could be read (0 for files).
  [[nodiscard]] virtual std::uint64_t kernel_drops() const noexcept { return 0; }
  /// True for a sensor, which cannot be held back: a full hand-over ring drops packets.
  [[nodiscard]] virtual bool live() const noexcept = 0;
};

/// A live sensor socket (drivers::io::UdpReceiver).
class UdpSource final : public PacketSource {
 public:
  /// @throw std::runtime_error naming the address/port (port in use, bad address, ...).
  explicit UdpSource(const drivers::io::UdpReceiverConfig& config);
  SourceResult next(drivers::io::UdpPacket& out,
                    std::chrono::milliseconds timeout) noexcept override;
  [[nodiscard]] std::uint64_t kernel_drops() const noexcept override;
  [[nodiscard]] bool live() const noexcept override { return true; }
  [[nodiscard]] const drivers::io::UdpReceiver& receiver() const noexcept { return receiver_; }

 private:
  drivers::io::UdpReceiver receiver_;
};

struct ReplayOptions {
  double rate = 1.0;  ///< 1 = recorded speed, N = N× faster, 0 = as fast as possible
  bool loop = false;  ///< start over at the end of the file (until stopped)
  /// Replace capture timestamps by the wall-clock release time when pacing (rate > 0), so that
  /// frame stamps and latencies look like a live sensor's. With rate 0 the capture time is kept.
  bool restamp = true;
  drivers::io::UdpFilter filter;
  /// With loop: each pass plays the datagrams [first_packet, end_packet) only (indices among
  /// those `filter` accepts; see find_loop_span()).
  std::uint64_t first_packet = 0;
  std::uint64_t end_packet = UINT64_MAX;
};

/// A capture file replayed at its recorded pace (or faster). Behaves like a sensor while paced.
class PcapSource final : public PacketSource {
 public:
  /// @throw std::runtime_error("<path>: <reason>") for a missing or unreadable capture.
  PcapSource(const std::filesystem::path& path, ReplayOptions options);
  SourceResult next(drivers::io::UdpPacket& out,
                    std::chrono::milliseconds timeout) noexcept override;
  /// Paced replay stands in for a sensor (drops on overload); flat-out replay does not.
  [[nodiscard]] bool live() const noexcept override { return options_.rate > 0.0; }
  [[nodiscard]] std::uint64_t packets_read() const noexcept { return packets_; }
  [[nodiscard]] std::uint32_t loops_done() const noexcept { return loops_; }
  [[nodiscard]] const drivers::io::PcapReader& reader() const noexcept { return reader_; }

 private:
  /// The next datagram of the current pass; false at its end.
  bool read_in_pass() noexcept;

  drivers::io::PcapReader reader_;
  ReplayOptions options_;
  drivers::io::ReplayClock clock_;
  std::uint64_t packets_ = 0;
  std::uint32_t loops_ = 0;
  std::uint64_t index_in_pass_ = 0;  ///< datagrams read since the last rewind
  bool pending_ = false;             ///< a packet read but not yet due
  bool restarted_ = false;           ///< the next packet delivered is the first after a rewind
  drivers::io::UdpPacket packet_{};
};

/// Counts the datagrams of a capture that `filter` accepts (for progress reporting).
/// @throw std::runtime_error for an unreadable capture.
[[nodiscard]] std::uint64_t count_packets(const std::filesystem::path& path,
                                          const drivers::io::UdpFilter& filter = {});

}  // namespace ldn::rt
