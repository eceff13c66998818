#pragma once
/// @file decoder.hpp
/// @brief Ouster lidar packets into destaggered range images (ldn::drivers::Decoder).
///
/// Image layout: rows = beams sorted by altitude (row 0 = top beam), cols = columns_per_frame,
/// layers = 2 for dual-return profiles (layer 0 = first return, ReturnType::kFirst; layer 1 =
/// second return, kSecond) unless DecoderConfig::keep_second_return is false, else 1 (kSingle).
/// A measurement with measurement_id m of beam b lands in column (m + pixel_shift_by_row[b]) mod W
/// (destaggered, as the vendor's destagger()). range_m is the range in metres, intensity is the
/// reflectivity byte (0..255, the vendor's calibrated reflectivity), xyz follows the vendor's XYZ
/// LUT (beam angles, beam_to_lidar, lidar_origin_to_beam_origin, lidar_to_sensor, extrinsic).
///
/// Per-column arrays (column_time_ns, column_valid) are indexed by measurement_id, i.e. they hold
/// the column header of measurement c: its timestamp (ns, sensor clock) and whether its status
/// bit was set. Pixel (r, c) was fired at info.start_time_ns + time_offset_ns[pixel]
/// (= column_time_ns[(c - shift[r]) mod W]). FrameInfo::columns_missing counts the measurement
/// ids inside column_window that had no valid column at release.
///
/// Frame assembly follows the vendor's FrameBatcher (1.0): a frame is released on its own last
/// expected packet; packets of later frames wait in a fixed cache (DecoderConfig::cache_size) and
/// are replayed after the release; when the cache is full the current frame is released as
/// partial; packets of released or older frames (wrap-aware frame_id) are kStale; a repeated
/// packet of the current frame is kDuplicate; an init_id change releases and restarts, and so do
/// kRestartPackets consecutive packets of frames already passed (same or adjacent frame ids)
/// that each either repeat a packet of the last frame released or were fired before it (a
/// replayed capture, a legacy-profile sensor rebooted: frame ids went back with the same
/// init_id); those are decoded as the new stream's first packets
/// (DecoderStats::stream_restarts). A packet of a released frame that fills a slot it missed is
/// simply late: kStale. Non-legacy
/// packets whose prod_sn differs from the metadata serial are kForeign (several sensors on one
/// port). All storage (image, LUT, cache) is allocated by the constructor; feed/poll/flush
/// allocate nothing and never throw. Not thread-safe: one thread per decoder.

#include <cstddef>
#include <cstdint>
#include <memory>
#include <span>
#include <vector>

#include "ldn/core/range_image.hpp"
#include "ldn/drivers/decoder.hpp"
#include "ldn/drivers/ouster/metadata.hpp"
#include "ldn/drivers/ouster/packet_format.hpp"
#include "ldn/drivers/packet_order.hpp"

namespace ldn::drivers::ouster {

/// Decoder options.
struct DecoderConfig {
  bool keep_second_return = true;  ///< dual profiles: keep layer 1 (else only the first return)
  double gap_timeout_s = 0.2;      ///< poll() releases a frame idle for longer than this
  float min_range_m = 0.0f;        ///< returns closer than this are dropped (vendor: no limit)
  std::uint32_t sensor_id = 0;     ///< copied into FrameInfo::sensor_id
  /// Future-frame packets held while a frame is open: reordering within this many packets
  /// across a frame boundary costs nothing, as the Velodyne decoder's reorder window (vendor: 4).
  std::uint32_t cache_size = 8;
  bool check_serial = true;  ///< reject non-legacy packets whose prod_sn != metadata serial
};

/// One LUT entry: p = range_mm * (dx, dy, dz) + (ox, oy, oz), metres.
struct XyzEntry {
  float dx, dy, dz;  ///< unit direction scaled to metres per mm
  float ox, oy, oz;  ///< offset, metres
};

/// Precomputed direction and offset of every (beam, measurement_id), in the sensor frame (or the
/// body frame when the metadata has an extrinsic). Beam-major, like the image rows: the decoder
/// walks one beam across the columns of a packet, so LUT reads and image writes are contiguous.
struct XyzLut {
  std::uint32_t rows = 0;  ///< beams (pixels_per_column)
  std::uint32_t cols = 0;  ///< columns_per_frame
  std::vector<XyzEntry> entries;

  [[nodiscard]] std::size_t index(std::uint32_t beam, std::uint32_t m_id) const noexcept {
    return static_cast<std::size_t>(beam) * cols + m_id;
  }
  [[nodiscard]] const XyzEntry& at(std::uint32_t beam, std::uint32_t m_id) const noexcept {
    return entries[index(beam, m_id)];
  }
};

/// Builds the vendor's XYZ LUT (xyzlut.cpp make_xyz_lut), computed in double, stored as float.
[[nodiscard]] XyzLut make_xyz_lut(const SensorMetadata& metadata);

class OusterDecoder final : public Decoder {
 public:
  /// @throw std::invalid_argument for a profile this driver cannot decode, or inconsistent metadata.
  OusterDecoder(const SensorMetadata& metadata, const DecoderConfig& config);

  [[nodiscard]] const SensorInfo& sensor() const noexcept override { return info_; }
  PacketStatus feed(std::span<const std::uint8_t> payload, std::int64_t receive_time_ns,
                    FrameSink& sink) noexcept override;
  void poll(std::int64_t now_ns, FrameSink& sink) noexcept override;
  void flush(FrameSink& sink) noexcept override;
  [[nodiscard]] const DecoderStats& stats() const noexcept override { return stats_; }

  [[nodiscard]] const SensorMetadata& metadata() const noexcept { return metadata_; }
  [[nodiscard]] const PacketFormat& format() const noexcept { return format_; }
  [[nodiscard]] const XyzLut& lut() const noexcept { return lut_; }
  /// Range-image row of each beam (packet order).
  [[nodiscard]] const std::vector<std::uint32_t>& rows() const noexcept { return row_of_beam_; }
  /// Packets currently waiting in the future-frame cache.
  [[nodiscard]] std::uint32_t cached_packets() const noexcept { return cache_.size(); }
  /// Packets rejected because a column's measurement_id was >= columns_per_frame.
  [[nodiscard]] std::uint64_t bad_columns() const noexcept { return bad_columns_; }

 private:
  enum class Placement : std::uint8_t { kCurrent, kFuture, kStale, kReset };

  PacketStatus process(const std::uint8_t* packet, std::int64_t receive_time_ns,
                       FrameSink& sink) noexcept;
  PacketStatus decode_into_frame(const std::uint8_t* packet) noexcept;
  [[nodiscard]] bool column_times_plausible(const std::uint8_t* packet) const noexcept;
  template <bool kWide>
  void decode_columns(const std::uint8_t* packet) noexcept;
  void start_frame(std::uint32_t frame_id, std::uint32_t init_id, std::int64_t receive_ns) noexcept;
  void release(FrameSink& sink) noexcept;
  /// Writes every pixel's time offset from the frame start `start_ns`, for a frame whose start
  /// is earlier than time_origin_ns_.
  void rewrite_time_offsets(std::int64_t start_ns) noexcept;
  void drain_cache(FrameSink& sink) noexcept;
  /// The sensor started over: releases the frame, drops the cache, forgets the frame ids.
  void start_over(FrameSink& sink) noexcept;
  /// A packet of a frame already released or passed: late (stale), or part of a restart.
  PacketStatus behind(const std::uint8_t* packet, std::uint32_t frame_id, std::int64_t t,
                      FrameSink& sink) noexcept;
  /// Earliest timestamp of the packet's valid columns (ns, sensor clock), -1 when none.
  [[nodiscard]] std::int64_t earliest_column_time(const std::uint8_t* packet) const noexcept;
  [[nodiscard]] std::int64_t frame_id_difference(std::uint32_t a, std::uint32_t b) const noexcept;

  SensorMetadata metadata_;
  DecoderConfig config_;
  PacketFormat format_;
  SensorInfo info_;
  XyzLut lut_;
  std::vector<std::uint32_t> row_of_beam_;
  std::vector<std::uint32_t> shift_of_beam_;  // pixel shift mod W
  std::vector<const std::uint8_t*> col_ptr_;  // valid columns of the packet being decoded
  std::vector<std::uint32_t> col_mid_;
  std::vector<std::uint32_t> col_offset_ns_;  // their time offsets from time_origin_ns_
  std::size_t imu_size_ = 0;
  std::size_t zone_size_ = 0;
  std::uint32_t width_ = 0;
  std::uint32_t layers_ = 1;
  std::uint32_t packets_per_frame_ = 0;
  std::uint32_t packet_slots_ = 0;  // packets in a full rotation

  core::RangeImage frame_;
  std::vector<std::int64_t> stagger_ts_;              // per measurement_id, this frame
  std::vector<std::uint32_t> measurement_offset_ns_;  // per measurement_id, at release
  /// The earliest column time of the open frame's first decoded packet. Pixels take their time
  /// offsets from it as they are decoded; it is the frame start unless a packet fired earlier
  /// arrives later (reordering), which release then repairs.
  std::int64_t time_origin_ns_ = 0;
  bool have_time_origin_ = false;
  std::vector<std::uint8_t> packet_seen_;    // per packet slot (first measurement_id / cpp)
  std::vector<std::uint8_t> released_seen_;  // packet_seen_ of the last frame released
  bool open_ = false;
  std::uint32_t frame_id_ = 0;
  std::uint32_t init_id_ = 0;
  bool have_init_id_ = false;
  bool have_last_released_ = false;
  std::uint32_t last_released_ = 0;
  std::uint64_t unwrapped_frame_id_ = 0;
  bool have_unwrapped_ = false;
  std::uint32_t frame_packets_ = 0;
  /// Packets rejected (wrong size, malformed) while the frame was open: they took the place of
  /// some of its missing packets, which are then counted rejected and not also lost.
  std::uint32_t rejected_in_frame_ = 0;
  std::int64_t last_receive_ns_ = 0;
  std::int64_t first_receive_ns_ = 0;  ///< receive time of the open frame's first packet

  // Future-frame cache: packets of later frames, keyed by frame id.
  HeldPackets cache_;
  // Restart with the same init_id: packets behind the stream, held until kRestartPackets of
  // them say it started over.
  HeldPackets restart_candidates_;
  RestartDetector restart_;
  bool replaying_restart_ = false;
  std::vector<std::uint8_t> replay_packet_;  // the candidate being decoded
  bool have_last_start_ = false;
  std::int64_t last_start_ns_ = 0;  // first firing of the last frame released

  DecoderStats stats_;
  std::uint64_t bad_columns_ = 0;
};

/// Builds a decoder for `metadata`. @throw std::invalid_argument on an unsupported profile.
[[nodiscard]] std::unique_ptr<OusterDecoder> make_decoder(const SensorMetadata& metadata,
                                                          const DecoderConfig& config = {});

}  // namespace ldn::drivers::ouster
