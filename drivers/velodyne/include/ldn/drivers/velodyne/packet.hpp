#pragma once
/// @file packet.hpp
/// @brief The Velodyne wire format: sizes, field readers, model detection, position packets.
///
/// All functions read explicit little-endian fields from a byte span and never read outside
/// it; they are noexcept, allocate nothing and are thread-safe.

#include <cstddef>
#include <cstdint>
#include <optional>
#include <span>

#include "ldn/drivers/velodyne/model.hpp"

namespace ldn::drivers::velodyne {

constexpr std::size_t kDataPacketSize = 1206;
constexpr std::size_t kPositionPacketSize = 512;
constexpr std::size_t kBlocksPerPacket = 12;
constexpr std::size_t kChannelsPerBlock = 32;
constexpr std::size_t kBlockSize = 100;
constexpr std::size_t kTimestampOffset = 1200;
constexpr std::size_t kReturnModeOffset = 1204;
constexpr std::size_t kProductOffset = 1205;

/// Block flags as read little-endian (the wire carries FF EE for 0xEEFF).
constexpr std::uint16_t kFlagUpper = 0xEEFF;  ///< lasers 0-31
constexpr std::uint16_t kFlagLower = 0xDDFF;  ///< lasers 32-63
constexpr std::uint16_t kFlagBank2 = 0xCCFF;  ///< lasers 64-95 (VLS-128)
constexpr std::uint16_t kFlagBank3 = 0xBBFF;  ///< lasers 96-127 (VLS-128)

namespace detail {
[[nodiscard]] inline std::uint16_t load_u16(const std::uint8_t* p) noexcept {
  return static_cast<std::uint16_t>(p[0] | (p[1] << 8));
}
[[nodiscard]] inline std::uint32_t load_u32(const std::uint8_t* p) noexcept {
  return static_cast<std::uint32_t>(p[0]) | (static_cast<std::uint32_t>(p[1]) << 8) |
         (static_cast<std::uint32_t>(p[2]) << 16) | (static_cast<std::uint32_t>(p[3]) << 24);
}
inline void store_u16(std::uint8_t* p, std::uint16_t v) noexcept {
  p[0] = static_cast<std::uint8_t>(v & 0xFF);
  p[1] = static_cast<std::uint8_t>(v >> 8);
}
inline void store_u32(std::uint8_t* p, std::uint32_t v) noexcept {
  for (int i = 0; i < 4; ++i) p[i] = static_cast<std::uint8_t>((v >> (8 * i)) & 0xFF);
}
}  // namespace detail

/// Block flag of block `b` (< 12) of a 1206-byte packet.
[[nodiscard]] inline std::uint16_t block_flag(std::span<const std::uint8_t, kDataPacketSize> p,
                                              std::size_t b) noexcept {
  return detail::load_u16(p.data() + b * kBlockSize);
}
/// Azimuth of block `b` in 0.01° as sent (0..36000; some firmware sends 36000 for 0).
[[nodiscard]] inline std::uint16_t block_azimuth_raw(
    std::span<const std::uint8_t, kDataPacketSize> p, std::size_t b) noexcept {
  return detail::load_u16(p.data() + b * kBlockSize + 2);
}
/// Azimuth of block `b` in 0.01°, with 36000 folded to 0 (values above 36000 are malformed and
/// come back unchanged: check block_azimuth_raw() first).
[[nodiscard]] inline std::uint16_t block_azimuth(std::span<const std::uint8_t, kDataPacketSize> p,
                                                 std::size_t b) noexcept {
  const std::uint16_t az = block_azimuth_raw(p, b);
  return az == 36000 ? std::uint16_t{0} : az;
}
/// µs since the top of the hour of the first firing in the packet.
[[nodiscard]] inline std::uint32_t packet_timestamp_us(
    std::span<const std::uint8_t, kDataPacketSize> p) noexcept {
  return detail::load_u32(p.data() + kTimestampOffset);
}

/// Model from the product byte, cross-checked with the block-flag pattern and the azimuth step
/// per block (old VLP-16 firmware writes 0x21; HDL-64E writes no product byte and alternates
/// upper/lower flags). nullopt when the packet is not a 1206-byte data packet of a known model.
[[nodiscard]] std::optional<Model> detect_model(std::span<const std::uint8_t> data_packet) noexcept;

/// Return mode from byte 1204, or for HDL-64E from the layout (blocks 0 and 2 share an azimuth
/// in dual mode). nullopt for an unknown byte or a packet of the wrong size.
[[nodiscard]] std::optional<ReturnMode> detect_return_mode(
    std::span<const std::uint8_t> data_packet, Model model) noexcept;

/// PPS status byte of a position packet.
enum class PpsStatus : std::uint8_t { kAbsent = 0, kSynchronizing = 1, kLocked = 2, kError = 3 };

/// A fix decoded from the NMEA sentence of a 512-byte position packet (port 8308).
struct PositionFix {
  enum class Sentence : std::uint8_t { kGprmc, kGpgga };
  Sentence sentence = Sentence::kGprmc;
  bool valid = false;                ///< RMC status 'A', or GGA fix quality > 0
  bool has_date = false;             ///< RMC carries the date; GGA only the time of day
  std::int64_t time_utc_ns = 0;      ///< Unix time (RMC) or time since UTC midnight (GGA)
  double latitude_deg = 0.0;         ///< north positive
  double longitude_deg = 0.0;        ///< east positive
  std::optional<double> altitude_m;  ///< GGA only
  PpsStatus pps = PpsStatus::kAbsent;
  std::uint32_t timestamp_us = 0;  ///< sensor µs since the top of the hour (bytes 198-201)
};

/// Parses a position packet: finds the "$GPRMC" or "$GPGGA" sentence (normally at byte 206),
/// checks its "*hh" checksum when present. nullopt for another size, no sentence, a bad checksum
/// or unparsable fields.
[[nodiscard]] std::optional<PositionFix> parse_position_packet(
    std::span<const std::uint8_t> packet) noexcept;

}  // namespace ldn::drivers::velodyne
