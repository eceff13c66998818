#pragma once
/// @file decoder.hpp
/// @brief The one interface every vendor decoder implements: UDP payloads in, range images out.
///
/// A decoder is configured (calibration, metadata, model) before any packet arrives; that is
/// where it validates and allocates, and where it may throw. After that, `feed`, `poll` and
/// `flush` are noexcept, allocate nothing, and report problems through PacketStatus and the
/// counters in DecoderStats: the real-time path never throws and never logs per packet.
///
/// Frames are handed over by swap: when a frame is complete the decoder calls
/// `FrameSink::on_frame(frame)`; the sink may read it, copy it, or `swap()` it with an empty
/// image of the same geometry (the zero-copy path of the pipeline). Whatever the decoder gets
/// back it clears and reuses. Not thread-safe: one thread feeds one decoder.

#include <cstdint>
#include <span>
#include <string>
#include <vector>

#include "ldn/core/range_image.hpp"

namespace ldn::drivers {

/// What happened to one packet. Everything except kOk and kAuxiliary is counted as a drop.
enum class PacketStatus : std::uint8_t {
  kOk = 0,     ///< decoded into the current (or next) frame
  kAuxiliary,  ///< a valid non-lidar packet (Velodyne position, Ouster IMU): consumed
  kWrongSize,  ///< size does not match the configured format
  kMalformed,  ///< size right, content impossible (bad block flag, bad column index, ...)
  kForeign,    ///< not from the configured sensor (other model, other init_id, ...)
  kStale,      ///< belongs to a frame that was already released
  kDuplicate,  ///< same data as a packet already decoded
};

[[nodiscard]] const char* to_string(PacketStatus status) noexcept;

/// Counters a decoder keeps from construction on. Plain integers: read them from the decoding
/// thread, or copy them out under the caller's own synchronisation.
struct DecoderStats {
  std::uint64_t packets = 0;            ///< every packet fed
  std::uint64_t packets_decoded = 0;    ///< status kOk
  std::uint64_t packets_auxiliary = 0;  ///< status kAuxiliary
  std::uint64_t packets_rejected = 0;   ///< wrong size, malformed, foreign
  std::uint64_t packets_stale = 0;      ///< late or duplicate
  std::uint64_t packets_lost = 0;       ///< expected but never seen (inferred from gaps)
  std::uint64_t frames_complete = 0;
  std::uint64_t frames_partial = 0;  ///< released with missing packets (loss, gap, flush)
  std::uint64_t frames_dropped = 0;  ///< discarded, e.g. because they held no data at all
  /// Returns that arrived but found no pixel: the fixed column grid had already been written
  /// there in this rotation (a motor running slightly faster than the grid's rpm).
  std::uint64_t returns_collided = 0;
  /// The sensor started over and a new stream began: Ouster init_id change or frame ids that
  /// went back and stayed back, Velodyne time that went back and stayed back.
  std::uint64_t stream_restarts = 0;

  void count(PacketStatus status) noexcept;
  /// A packet answered kStale was decoded after all (one of the first packets of a restarted
  /// stream, held until the restart was certain): it counts as decoded instead.
  void recount_stale_as_decoded() noexcept;
};

/// What a decoder knows about its sensor once configured.
struct SensorInfo {
  std::string vendor;       ///< "velodyne" or "ouster"
  std::string model;        ///< e.g. "VLP-16", "HDL-64E_S3", "OS-1-64"
  std::string profile;      ///< packet profile, e.g. "RNG19_RFL8_SIG16_NIR16"; Velodyne: "1206"
  std::string return_mode;  ///< "strongest", "last", "dual", ...
  double rpm = 0.0;         ///< rotation rate the column grid was built for
  double frame_rate_hz = 0.0;
  std::uint32_t packets_per_frame = 0;  ///< nominal, 0 when unknown
  core::RangeImageGeometry geometry;
  /// Elevation of each row (rad), row 0 = top beam; size = geometry.rows.
  std::vector<float> row_elevation_rad;
};

/// Receives completed frames. Called on the decoding thread, inside feed/poll/flush.
class FrameSink {
 public:
  virtual ~FrameSink() = default;
  virtual void on_frame(core::RangeImage& frame) noexcept = 0;
};

class Decoder {
 public:
  virtual ~Decoder() = default;

  [[nodiscard]] virtual const SensorInfo& sensor() const noexcept = 0;

  /// Decodes one UDP payload. `receive_time_ns` is the host receive time (pcap or kernel stamp);
  /// used for gap timeouts and, where the packet carries no absolute time, for frame times.
  virtual PacketStatus feed(std::span<const std::uint8_t> payload, std::int64_t receive_time_ns,
                            FrameSink& sink) noexcept = 0;

  /// Releases a frame that has waited longer than the gap timeout (a sensor that stopped, a
  /// stream with heavy loss). Call periodically with the current host time.
  virtual void poll(std::int64_t now_ns, FrameSink& sink) noexcept = 0;

  /// End of stream: releases whatever frame is in progress (as partial when incomplete).
  virtual void flush(FrameSink& sink) noexcept = 0;

  [[nodiscard]] virtual const DecoderStats& stats() const noexcept = 0;
};

}  // namespace ldn::drivers
