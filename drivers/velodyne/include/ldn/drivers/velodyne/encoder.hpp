#pragma once
/// @file encoder.hpp
/// @brief Builds 1206-byte Velodyne data packets: synthetic captures and round-trip tests.
///
/// The encoder simulates a sensor spinning at a constant rpm: block azimuths advance by the
/// rotation rate, packet timestamps by the nominal packet spacing, product/return bytes and the
/// HDL-64E block layout are those of the model. It uses the decoder's own column mapping, so a
/// frame encoded from a RangeImage in the decoder's grid decodes back into the same pixels:
/// range is reproduced to the distance unit (exactly for ranges already on that grid), and
/// xyz/intensity are bit-identical once the image went through one decode. Intensity: for
/// HDL-64E the intensity correction is inverted (the raw byte that decodes to the given value is
/// chosen).
///
/// Not for the real-time path: it allocates. Not thread-safe; one instance per stream.

#include <array>
#include <cstdint>
#include <memory>
#include <optional>
#include <span>
#include <vector>

#include "ldn/core/range_image.hpp"
#include "ldn/drivers/velodyne/calibration.hpp"
#include "ldn/drivers/velodyne/decoder.hpp"
#include "ldn/drivers/velodyne/model.hpp"

namespace ldn::drivers::velodyne {

struct EncoderConfig {
  Model model = Model::kVlp16;
  Calibration calibration;  ///< empty lasers: the built-in table of the model
  double rpm = 600.0;
  ReturnMode return_mode = ReturnMode::kStrongest;
  double cut_angle_deg = 0.0;             ///< must match the decoder's for encode_frames()
  std::optional<std::uint32_t> columns;   ///< must match the decoder's for encode_frames()
  std::optional<double> firing_cycle_us;  ///< as DecoderConfig::firing_cycle_us
  std::uint8_t product_byte = 0;          ///< 0: the model's own byte
  std::int64_t start_time_ns = 0;         ///< absolute time of the first packet
  /// Azimuth of the first packet's first block. The default starts just before the cut angle,
  /// far enough that the first frame's first columns are covered.
  std::optional<double> start_azimuth_deg;
};

/// One encoded packet with the time it would be received.
struct EncodedPacket {
  std::array<std::uint8_t, kDataPacketSize> bytes{};
  std::int64_t time_ns = 0;
};

/// Raw per-firing table: `cycles` firing cycles × the model's lasers, indexed
/// [cycle * lasers + laser_id]. Distances in LSB units, 0 = no return. In dual mode `last_*`
/// holds the last echo (same size), otherwise it is ignored.
struct RawFirings {
  std::uint32_t cycles = 0;
  std::vector<std::uint16_t> distance;
  std::vector<std::uint8_t> intensity;
  std::vector<std::uint16_t> last_distance;
  std::vector<std::uint8_t> last_intensity;
};

class Encoder {
 public:
  /// @throw std::runtime_error on a bad configuration (HDL-64E without calibration, wrong laser
  ///        count, rpm out of (0, 1500]).
  explicit Encoder(const EncoderConfig& config);
  ~Encoder();
  Encoder(const Encoder&) = delete;
  Encoder& operator=(const Encoder&) = delete;

  /// Encodes consecutive rotations: `frames[k]` fills rotation k of the stream (rotation 0
  /// starts at the cut angle after the start azimuth). Firings that fall outside the given
  /// frames carry no return. Frames must have the decoder's geometry (rows × cols, 1 or 2
  /// layers; layer 1 = last return in dual mode). Continues the stream on later calls.
  /// Each firing reads the pixel the decoder will write it to (its own column, or the next one
  /// when jitter puts two firings in one column), assuming the decoder keeps every range
  /// (min_range_m = 0).
  [[nodiscard]] std::vector<EncodedPacket> encode_frames(std::span<const core::RangeImage> frames);

  /// Encodes a raw per-firing table, continuing the stream.
  [[nodiscard]] std::vector<EncodedPacket> encode_firings(const RawFirings& firings);

  /// The decoder's grid for this configuration.
  [[nodiscard]] core::RangeImageGeometry geometry() const noexcept;
  [[nodiscard]] std::uint32_t row_of_laser(std::uint32_t laser_id) const noexcept;
  /// A DecoderConfig (model, rpm, cut, columns) matching this encoder; the caller adds the
  /// calibration path when the calibration did not come from the built-in table.
  [[nodiscard]] DecoderConfig decoder_config() const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace ldn::drivers::velodyne
