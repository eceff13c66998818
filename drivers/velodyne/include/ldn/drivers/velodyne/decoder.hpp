#pragma once
/// @file decoder.hpp
/// @brief Velodyne 1206-byte data packets (and 512-byte position packets) into range images.
///
/// Range image layout:
/// - rows: lasers sorted by elevation, row 0 = top beam (ties keep laser_id order);
/// - columns: a fixed azimuth grid of one rotation, `cols = round(360° / azimuth per firing
///   cycle at the rpm)` unless `DecoderConfig::columns` is set. Column 0 starts at the cut
///   angle. Every return goes to `floor(wrap(az_point − cut)/360°·cols)`, where az_point is the
///   block azimuth advanced by the rotation rate for the firing's time offset, minus the laser's
///   rot_correction: the image is destaggered for every model. When azimuth jitter puts two
///   consecutive firings of a laser into one column, the later return moves to the next column
///   if that is empty, and gives way to a firing that belongs there. A return left without a
///   pixel this way is counted in DecoderStats::returns_collided (0.2-0.8 % of the returns on
///   the shared captures with the rpm measured over the first packets);
/// - layers: 1, or 2 in dual-return mode with DualReturnPolicy::kBothLayers.
/// - x/y/z: the ROS convention (x forward, y left, z up); range = raw·unit + dist_correction.
///
/// Frames: one rotation starting at the cut angle. Per-laser azimuth corrections mean a packet
/// can hold points of two rotations, so two frames are in progress; the current one is released
/// as soon as the block azimuth has passed the cut angle by more than the largest
/// rot_correction, after a receive gap longer than `gap_timeout_s` (poll), or on flush().
/// A frame is complete (FrameInfo::complete: every packet of its rotation arrived) when the
/// stream began before its rotation, lost no packet in it and went past its end: released by
/// the cut, or by poll()/flush() after the block azimuths passed its end.
///
/// Order: packets are decoded in the order of their timestamps (block azimuths advance with
/// them). A packet more than 1.5 nominal packet spacings after the last one decoded waits in a
/// reorder window (DecoderConfig::reorder_window, 8 packets by default) for the packets it
/// overtook; packets reordered within the window decode exactly as the in-order stream. A
/// packet older than the last one decoded is kStale, one with the same timestamp kDuplicate;
/// a stale packet whose gap was already counted lost (the window gave up on it) is then
/// counted stale only.
///
/// Loss: Velodyne packets carry no sequence number. A gap in the timestamps that the window
/// did not fill (it filled up, or the packet came further ahead than reordering explains)
/// counts the missing packets in DecoderStats::packets_lost; their pixels stay invalid and the
/// frame is released as partial.
///
/// Restart: a sensor's time that goes back and stays back (power cycle, a replayed capture, a
/// clock stepped back) starts a new stream, as an Ouster init_id change does: kRestartPackets
/// consecutive packets further back than the window explains, and close to each other, release
/// the frames in progress (as partial) and are decoded as the start of the new stream
/// (DecoderStats::stream_restarts). Until the last of them arrives they are answered kStale and
/// counted stale; then they are counted decoded. Fewer of them are late packets: stale.
///
/// Times: the packet stamp is µs since the top of the hour; the hour comes from the receive time
/// of the first packet (the nearer hour), and the decoder follows the hour rollover afterwards.
/// FrameInfo::start_time_ns/end_time_ns are the earliest/latest firing written to the frame;
/// RangeImage::time_offset_ns is relative to start_time_ns; column_time_ns is the time of the
/// first firing that fell into that column.
///
/// Packets: 1206-byte data packets are checked (block flags and azimuths -> kMalformed; another
/// model's layout, product byte or return mode -> kForeign; replayed -> kDuplicate/kStale);
/// 512-byte position packets return kAuxiliary and update last_position() when their NMEA
/// sentence parses; any other size is kWrongSize.
///
/// Thread-safety: none; one thread feeds one decoder. feed/poll/flush never allocate or throw.

#include <cstdint>
#include <filesystem>
#include <memory>
#include <optional>
#include <span>
#include <string>
#include <vector>

#include "ldn/drivers/decoder.hpp"
#include "ldn/drivers/velodyne/calibration.hpp"
#include "ldn/drivers/velodyne/model.hpp"
#include "ldn/drivers/velodyne/packet.hpp"

namespace ldn::drivers::velodyne {

/// What a dual-return stream becomes.
enum class DualReturnPolicy : std::uint8_t {
  /// geometry.layers = 2: layer 0 = strongest (ReturnType::kStrongest, or kBoth when both echoes
  /// are identical, in which case layer 1 stays empty), layer 1 = last (ReturnType::kLast).
  kBothLayers,
  kStrongestOnly,  ///< one layer: the strongest echo (kStrongest, or kBoth when identical)
  kLastOnly,       ///< one layer: the last echo (kLast, or kBoth when identical)
};

/// How the azimuth of each firing is derived from the packet.
enum class AzimuthRule : std::uint8_t {
  /// Block azimuth advanced by the packet's rotation rate times the firing's offset in the
  /// model's firing table, minus rot_correction. Physically right for every model; the default.
  kFiringTime,
  /// Test/comparison only: tier4/nebula's rule, so that its published clouds can be matched point
  /// by point (x/y/z only: the pixel is still chosen by the kFiringTime azimuth). nebula scales
  /// the azimuth step to the next block by the firing's share of the block and rounds to 0.01°;
  /// the last block of a packet gets a step of 0; in dual mode the second block of a pair takes
  /// the next pair's azimuth; VLP-32C/HDL-32E scale by the channel index (twice the real
  /// advance); VLS-128 steps 0 between the banks of one sequence, so only lasers 96-127 are
  /// advanced. HDL-64E (no nebula decoder): the nominal rate times the firing offset. Do not use
  /// for production clouds: it misplaces firings by up to a firing cycle.
  kNebulaReference,
};

/// Decoder configuration. Defaults are the product defaults.
struct DecoderConfig {
  std::optional<Model> model;         ///< overrides detection (needed for HDL-64E S2 vs S3)
  std::filesystem::path calibration;  ///< empty: built-in table (not allowed for HDL-64E)
  std::optional<double> rpm;          ///< empty: estimated from the first packet, whole rpm
  double cut_angle_deg = 0.0;         ///< start of each frame, sensor azimuth in degrees
  DualReturnPolicy dual = DualReturnPolicy::kBothLayers;
  double gap_timeout_s = 0.2;  ///< receive-time silence after which poll() releases
  /// Closer returns are dropped. 0 (the default) keeps every return with a non-zero distance,
  /// as the sensor reports them and VeloView counts them; nebula's configs use 0.3 m.
  float min_range_m = 0.0f;
  float max_range_m = 300.0f;
  std::uint32_t sensor_id = 0;
  std::optional<std::uint32_t> columns;  ///< overrides the computed column count
  /// Duration of one firing cycle (µs). Empty: the model's published value, except that
  /// make_decoder() over several packets measures it when the packet spacing disagrees with the
  /// model by more than 2 % (VLS-128 firmware sends a packet every 160, 165.5 or 173.3 µs).
  std::optional<double> firing_cycle_us;
  AzimuthRule azimuth_rule = AzimuthRule::kFiringTime;
  /// Reorder window, in packets: a packet that arrives with a gap in front of it waits for up
  /// to this many later ones, so that packets overtaken on the way still decode in order.
  /// Costs nothing in order; after a real loss the frame waits this many packets longer.
  /// 0: decode strictly in arrival order. At most kMaxReorderWindow.
  std::uint32_t reorder_window = 8;
};

inline constexpr std::uint32_t kMaxReorderWindow = 64;

class VelodyneDecoder final : public Decoder {
 public:
  /// Builds a decoder for a known model and return mode. Loads the calibration (config file or
  /// built-in table), allocates both frames. `product_byte` is the byte 1205 the stream is
  /// expected to carry (old VLP-16 firmware writes 0x21); 0 means the model's own.
  /// @throw std::runtime_error on a missing or wrong calibration, bad rpm/columns/ranges.
  VelodyneDecoder(const DecoderConfig& config, Model model, ReturnMode mode, double rpm,
                  std::uint8_t product_byte = 0);
  ~VelodyneDecoder() override;
  VelodyneDecoder(const VelodyneDecoder&) = delete;
  VelodyneDecoder& operator=(const VelodyneDecoder&) = delete;

  [[nodiscard]] const SensorInfo& sensor() const noexcept override;
  PacketStatus feed(std::span<const std::uint8_t> payload, std::int64_t receive_time_ns,
                    FrameSink& sink) noexcept override;
  void poll(std::int64_t now_ns, FrameSink& sink) noexcept override;
  void flush(FrameSink& sink) noexcept override;
  [[nodiscard]] const DecoderStats& stats() const noexcept override;

  [[nodiscard]] Model model() const noexcept;
  [[nodiscard]] ReturnMode return_mode() const noexcept;
  [[nodiscard]] const Calibration& calibration() const noexcept;
  /// Duration of one firing cycle the grid and the loss inference use (µs): the model's, or
  /// the one measured from the packet spacing or configured.
  [[nodiscard]] double firing_cycle_us() const noexcept;
  /// Row of laser `laser_id` in the range image.
  [[nodiscard]] std::uint32_t row_of_laser(std::uint32_t laser_id) const noexcept;
  /// Latest position packet whose NMEA sentence parsed, and how many position packets arrived
  /// (with or without a sentence: without GPS the sensor sends them with a timestamp only).
  [[nodiscard]] const std::optional<PositionFix>& last_position() const noexcept;
  [[nodiscard]] std::uint64_t positions_received() const noexcept;
  /// Configuration-time remarks (model override contradicting the packets, calibration unit
  /// disagreeing with the model, ...). Filled before the first feed(); never per packet.
  [[nodiscard]] const std::vector<std::string>& warnings() const noexcept;
  void add_warning(std::string warning);

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

/// Detects model (unless `config.model`) and return mode from `first_data_packet`, estimates the
/// rpm from its block azimuths (unless `config.rpm`) and builds the decoder.
/// @throw std::runtime_error: packet not a Velodyne data packet, unknown model, HDL-64E without
///        calibration, calibration laser count different from the model's, bad configuration.
[[nodiscard]] std::unique_ptr<VelodyneDecoder> make_decoder(
    const DecoderConfig& config, std::span<const std::uint8_t> first_data_packet);

/// Same, from the first few data packets of a stream (a few dozen are plenty). The rpm and,
/// where the packets need it, the firing cycle come from the azimuth advance between packets
/// over their timestamps, which is far more precise than the 0.01° azimuths within one packet.
/// Packets that are not data packets of the first packet's model are ignored.
[[nodiscard]] std::unique_ptr<VelodyneDecoder> make_decoder(
    const DecoderConfig& config, std::span<const std::span<const std::uint8_t>> first_data_packets);

/// Rotation rate (rpm, rounded to a whole number) from the block azimuths of one data packet of
/// the given model/mode; nullopt when the packet does not allow it.
[[nodiscard]] std::optional<double> estimate_rpm(std::span<const std::uint8_t> data_packet,
                                                 Model model, ReturnMode mode) noexcept;

/// What a few consecutive packets say about the rotation.
struct StreamEstimate {
  double rpm = 0.0;                ///< rounded to a whole number
  double packet_spacing_us = 0.0;  ///< mean spacing of consecutive packets
};
/// Estimate from consecutive data packets (azimuth advance over timestamp difference; pairs
/// further apart than 1.5 times the smallest spacing are skipped as gaps). The packets are
/// taken in timestamp order (the first 256), so a head reordered on the way gives the same.
[[nodiscard]] std::optional<StreamEstimate> estimate_stream(
    std::span<const std::span<const std::uint8_t>> data_packets, Model model,
    ReturnMode mode) noexcept;

/// Column count the decoder uses for `model` at `rpm`: round(360° / azimuth per firing cycle).
/// `cycle_us` > 0 overrides the model's firing cycle.
[[nodiscard]] std::uint32_t default_columns(Model model, double rpm,
                                            double cycle_us = 0.0) noexcept;

}  // namespace ldn::drivers::velodyne
