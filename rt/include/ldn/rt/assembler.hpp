#pragma once
/// @file assembler.hpp
/// @brief The assemble stage's view of the drivers: datagrams in, completed frames out.

#include <cstdint>
#include <filesystem>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "ldn/drivers/decoder.hpp"
#include "ldn/drivers/io/udp_packet.hpp"
#include "ldn/drivers/stream_router.hpp"

namespace ldn::rt {

/// Counters of the decoders behind an assembler, summed over sensors.
struct AssemblerStats {
  std::uint64_t packets_decoded = 0;
  std::uint64_t packets_rejected = 0;  ///< wrong size, malformed, foreign, unrouted, stale
  std::uint64_t packets_lost = 0;
  std::uint64_t frames_partial = 0;
  std::uint64_t stream_restarts = 0;  ///< the sensor started over (DecoderStats::stream_restarts)
  /// Partial rotations at the seams of a looped replay (RouterAssembler::stitch_loops), not
  /// handed on.
  std::uint64_t seam_fragments = 0;
};

/// Turns datagrams into frames on the assemble thread. route/poll/flush are noexcept: a
/// problem the drivers raise while creating a decoder (e.g. an HDL-64E without calibration) is
/// recorded in error() and the stream is then ignored.
class FrameAssembler {
 public:
  virtual ~FrameAssembler() = default;
  virtual drivers::PacketStatus route(const drivers::io::UdpPacket& packet,
                                      drivers::FrameSink& sink) noexcept = 0;
  virtual void poll(std::int64_t now_ns, drivers::FrameSink& sink) noexcept = 0;
  virtual void flush(drivers::FrameSink& sink) noexcept = 0;
  /// The source started over (UdpPacket::stream_restart): release what is in progress and
  /// forget every stream's state, so the repeated packets decode as a new stream instead of
  /// being rejected as stale. Counters keep accumulating.
  virtual void restart(drivers::FrameSink& sink) noexcept = 0;
  [[nodiscard]] virtual AssemblerStats stats() const noexcept = 0;
  /// Frame rate of the first sensor once known (0 before), for the default deadline.
  [[nodiscard]] virtual double frame_rate_hz() const noexcept = 0;
  /// First fatal driver error, empty when none. Assemble thread, or after the pipeline stopped.
  [[nodiscard]] virtual const std::string& error() const noexcept = 0;
};

/// The production assembler: drivers::StreamRouter (any Velodyne/Ouster stream).
class RouterAssembler final : public FrameAssembler {
 public:
  /// @throw std::runtime_error from the router (bad metadata file, bad options).
  explicit RouterAssembler(drivers::RouterOptions options);
  drivers::PacketStatus route(const drivers::io::UdpPacket& packet,
                              drivers::FrameSink& sink) noexcept override;
  void poll(std::int64_t now_ns, drivers::FrameSink& sink) noexcept override;
  void flush(drivers::FrameSink& sink) noexcept override;
  /// Replaces the router with a fresh one (the decoders are created again from the next
  /// packets: this allocates, once per rewind of a looped replay; never on a live stream).
  void restart(drivers::FrameSink& sink) noexcept override;
  [[nodiscard]] AssemblerStats stats() const noexcept override;
  [[nodiscard]] double frame_rate_hz() const noexcept override;
  [[nodiscard]] const std::string& error() const noexcept override { return error_; }
  [[nodiscard]] const drivers::StreamRouter& router() const noexcept { return *router_; }
  [[nodiscard]] std::uint32_t restarts() const noexcept { return restarts_; }
  /// A looped replay of a capture cut by find_loop_span(): only complete frames are handed on
  /// (the fragments of rotation at each seam are counted in AssemblerStats::seam_fragments),
  /// and after each restart() the frame times are shifted so that they go on by `period_ns`
  /// across the seam, as a live sensor's do. Call before the first packet.
  void stitch_loops(std::int64_t period_ns) noexcept { loop_period_ns_ = period_ns; }

 private:
  /// Forwards what a looped replay may publish, restamped (see stitch_loops()).
  class LoopSink final : public drivers::FrameSink {
   public:
    explicit LoopSink(RouterAssembler& owner) : owner_(owner) {}
    void on_frame(core::RangeImage& frame) noexcept override;
    drivers::FrameSink* target = nullptr;

   private:
    RouterAssembler& owner_;
  };
  [[nodiscard]] AssemblerStats router_stats() const noexcept;
  [[nodiscard]] drivers::FrameSink& sink_for(drivers::FrameSink& sink) noexcept;

  drivers::RouterOptions options_;
  std::unique_ptr<drivers::StreamRouter> router_;
  AssemblerStats before_restart_;  ///< counters of the routers replaced by restart()
  std::uint32_t restarts_ = 0;
  std::string error_;
  std::uint64_t unrouted_ = 0;
  std::int64_t loop_period_ns_ = 0;  ///< > 0: stitch_loops()
  LoopSink loop_sink_{*this};
  std::uint64_t seam_fragments_ = 0;
  bool seam_pending_ = false;       ///< restarted, next complete frame sets the shift
  std::int64_t loop_shift_ns_ = 0;  ///< added to the frame times of this pass
  std::int64_t last_start_ns_ = 0;  ///< shifted start of the last frame handed on
  bool handed_on_ = false;
};

/// Where a looped replay cuts its capture so that one pass joins the next without a fragment:
/// the datagrams [first_packet, end_packet) (indices among those the filter accepts) hold the
/// complete frames and, at both ends, the packets they share with the partial rotations before
/// and after them.
struct LoopSpan {
  std::uint64_t first_packet = 0;
  std::uint64_t end_packet = 0;
  std::uint64_t complete_frames = 0;
  std::int64_t period_ns = 0;  ///< mean spacing of the complete frames' starts
};

/// Decodes the capture once to find its LoopSpan. Empty when it has no complete frame (a
/// sensor whose field of view was limited): such a capture loops whole.
/// @throw std::runtime_error as probe_geometry().
[[nodiscard]] std::optional<LoopSpan> find_loop_span(const std::filesystem::path& pcap,
                                                     const drivers::RouterOptions& options,
                                                     const drivers::io::UdpFilter& filter);

/// The frame geometry of the first sensor found in a capture (the decoder is created from the
/// first lidar packets and thrown away), for Pipeline::prepare(). Empty when no sensor is
/// found within `max_packets`. @throw std::runtime_error for an unreadable capture or when
/// the drivers cannot decode the stream (message from the drivers).
[[nodiscard]] std::optional<core::RangeImageGeometry> probe_geometry(
    const std::filesystem::path& pcap, const drivers::RouterOptions& options,
    const drivers::io::UdpFilter& filter, std::size_t max_packets = 20000);

}  // namespace ldn::rt
