#pragma once
/// @file packet_format.hpp
/// @brief Byte layout of Ouster lidar packets, as tables computed once from the metadata.
///
/// Every field is one FieldInfo record (byte offset, byte count, bit shift, bit width, upshift),
/// in the spirit of the vendor's FieldDecodeInfo. Reads and writes are explicit little-endian
/// byte loads bounded by the field's own byte count, so nothing is read past a pixel or a packet.
/// A PacketFormat is immutable after construction; reading it from several threads is safe.

#include <bit>
#include <cstddef>
#include <cstdint>
#include <cstring>
#include <span>

#include "ldn/drivers/ouster/metadata.hpp"

namespace ldn::drivers::ouster {

/// One bit field: value = ((le_load(base + offset, bytes) >> shift) & mask(bits)) << upshift.
struct FieldInfo {
  std::uint16_t offset = 0;  ///< byte offset from the start of the structure
  std::uint8_t bytes = 0;    ///< bytes to load (1..8); 0 = field absent
  std::uint8_t shift = 0;    ///< bit shift within the loaded bytes
  std::uint8_t bits = 0;     ///< field width
  std::uint8_t upshift = 0;  ///< scale the raw value by 2^upshift (low-bandwidth profiles)

  /// Field from a bit position and width (bit 0 = least significant bit of byte 0).
  static constexpr FieldInfo at_bit(std::size_t bit_start, std::size_t bit_count,
                                    std::size_t up = 0) noexcept {
    FieldInfo f;
    f.offset = static_cast<std::uint16_t>(bit_start / 8);
    f.shift = static_cast<std::uint8_t>(bit_start % 8);
    f.bits = static_cast<std::uint8_t>(bit_count);
    f.bytes = static_cast<std::uint8_t>((f.shift + bit_count + 7) / 8);
    f.upshift = static_cast<std::uint8_t>(up);
    return f;
  }

  [[nodiscard]] constexpr bool present() const noexcept { return bytes != 0; }
  /// The low `bits` bits set: what get() keeps after the shift.
  [[nodiscard]] constexpr std::uint64_t mask() const noexcept {
    return bits < 64 ? (std::uint64_t{1} << bits) - 1 : ~std::uint64_t{0};
  }

  [[nodiscard]] std::uint64_t get(const std::uint8_t* base) const noexcept {
    std::uint64_t v = 0;
    for (std::uint8_t i = 0; i < bytes; ++i) v |= std::uint64_t{base[offset + i]} << (8 * i);
    v >>= shift;
    v &= mask();
    return v << upshift;
  }

  /// Same value as get(), with one 8-byte little-endian load. Only for callers that know 8 bytes
  /// from base + offset are inside the buffer (PacketFormat::wide_pixel_loads).
  [[nodiscard]] std::uint64_t get_wide(const std::uint8_t* base) const noexcept {
    std::uint64_t v = 0;
    std::memcpy(&v, base + offset, sizeof(v));
    if constexpr (std::endian::native == std::endian::big) v = __builtin_bswap64(v);
    v >>= shift;
    v &= mask();
    return v << upshift;
  }

  /// Writes `value` (in field units, i.e. already multiplied by 2^upshift; the low upshift bits
  /// are dropped), leaving the other bits of the touched bytes unchanged.
  void set(std::uint8_t* base, std::uint64_t value) const noexcept {
    const std::uint64_t mask = (bits < 64 ? (std::uint64_t{1} << bits) - 1 : ~std::uint64_t{0});
    const std::uint64_t raw = ((value >> upshift) & mask) << shift;
    const std::uint64_t keep = ~(mask << shift);
    for (std::uint8_t i = 0; i < bytes; ++i) {
      const auto k = static_cast<std::uint8_t>(keep >> (8 * i));
      const auto r = static_cast<std::uint8_t>(raw >> (8 * i));
      base[offset + i] = static_cast<std::uint8_t>((base[offset + i] & k) | r);
    }
  }

  /// Largest value the field can hold (in field units).
  [[nodiscard]] constexpr std::uint64_t max_value() const noexcept {
    return ((bits < 64 ? (std::uint64_t{1} << bits) - 1 : ~std::uint64_t{0})) << upshift;
  }
};

/// Packet geometry and field tables for one configured sensor.
struct PacketFormat {
  /// kOff gives packet_size 0 (no lidar packets). @throw std::invalid_argument for kUnsupported
  /// profiles or an impossible size.
  explicit PacketFormat(const SensorMetadata& metadata);

  Profile profile = Profile::kLegacy;
  bool legacy = true;
  bool fusa = false;
  std::uint32_t pixels_per_column = 0;
  std::uint32_t columns_per_packet = 0;
  std::uint32_t returns = 1;

  std::size_t packet_header_size = 0;
  std::size_t col_header_size = 0;
  std::size_t channel_data_size = 0;
  std::size_t col_footer_size = 0;
  std::size_t packet_footer_size = 0;
  std::size_t col_size = 0;
  std::size_t packet_size = 0;
  std::uint32_t max_frame_id = 0xFFFF;
  /// True when an 8-byte load at any pixel field of any pixel stays inside the packet (checked
  /// once here, so the decoder may use FieldInfo::get_wide on pixels).
  bool wide_pixel_loads = false;

  // Packet header (relative to the packet start). Legacy: frame_id is the first column's.
  FieldInfo packet_type, frame_id, init_id, prod_sn;
  // Column header/footer (relative to the column start).
  FieldInfo col_timestamp, col_measurement_id, col_status, col_frame_id, col_encoder;
  // Pixel fields (relative to the pixel start); index 0 = first return, 1 = second.
  FieldInfo range[2], reflectivity[2], flags[2], signal[2], near_ir;

  [[nodiscard]] const std::uint8_t* column(const std::uint8_t* packet,
                                           std::uint32_t index) const noexcept {
    return packet + packet_header_size + index * col_size;
  }
  [[nodiscard]] std::uint8_t* column(std::uint8_t* packet, std::uint32_t index) const noexcept {
    return packet + packet_header_size + index * col_size;
  }
  [[nodiscard]] const std::uint8_t* pixel(const std::uint8_t* col,
                                          std::uint32_t beam) const noexcept {
    return col + col_header_size + beam * channel_data_size;
  }
  [[nodiscard]] std::uint8_t* pixel(std::uint8_t* col, std::uint32_t beam) const noexcept {
    return col + col_header_size + beam * channel_data_size;
  }
};

}  // namespace ldn::drivers::ouster
