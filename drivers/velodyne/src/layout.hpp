#pragma once
// Internal: the per-model packet layout tables and the azimuth/column arithmetic shared by the
// decoder and the encoder (sharing it is what makes encode -> decode exact).

#include <array>
#include <cmath>
#include <cstdint>
#include <span>

#include "ldn/drivers/velodyne/model.hpp"
#include "ldn/drivers/velodyne/packet.hpp"

namespace ldn::drivers::velodyne::detail {

/// What one block of a packet holds in a given model/return mode. Built once at configure time.
struct BlockLayout {
  bool used = false;         ///< VLS-128 dual leaves blocks 8-11 empty
  std::uint16_t flag = 0;    ///< expected block flag
  std::uint8_t cycle = 0;    ///< firing cycle (within the packet) of channel 0's column
  std::uint8_t ret = 0;      ///< 0 = strongest (or the single return), 1 = last
  std::int8_t partner = -1;  ///< dual mode: the block with the other echo of the same firings
};

struct PacketLayout {
  Model model = Model::kVlp16;
  ReturnMode mode = ReturnMode::kStrongest;
  std::uint32_t cycles = 0;  ///< firing cycles per packet
  double cycle_us = 0.0;
  double packet_us = 0.0;  ///< nominal packet spacing
  std::array<BlockLayout, kBlocksPerPacket> blocks{};
  /// Laser id of (block, channel).
  std::array<std::array<std::uint16_t, kChannelsPerBlock>, kBlocksPerPacket> laser{};
  /// Firing cycle (within the packet) of (block, channel).
  std::array<std::array<std::uint8_t, kChannelsPerBlock>, kBlocksPerPacket> cycle{};
  /// Firing time of (block, channel) since the packet's first firing, µs.
  std::array<std::array<float, kChannelsPerBlock>, kBlocksPerPacket> time_us{};
  /// time_us in whole nanoseconds (rounded to nearest), as the decoder stamps firings.
  std::array<std::array<std::int64_t, kChannelsPerBlock>, kBlocksPerPacket> time_ns{};
  /// Time since the block's own azimuth was sampled (the start of its first cycle), µs.
  std::array<std::array<float, kChannelsPerBlock>, kBlocksPerPacket> dt_us{};
  /// Blocks whose azimuths give the in-packet rotation rate (first and last cycle), and the time
  /// between them. rate_dt_us = 0 when the packet has one cycle only.
  std::uint8_t rate_first = 0;
  std::uint8_t rate_last = 0;
  double rate_dt_us = 0.0;
};

/// `cycle_us` > 0 overrides the model's firing cycle (firmware variants, e.g. VLS-128 at
/// 55.2 µs instead of 53.3 µs); the in-cycle firing times are scaled with it.
[[nodiscard]] PacketLayout make_layout(Model model, ReturnMode mode,
                                       double cycle_us = 0.0) noexcept;

/// Rotation rate in degrees per µs at `rpm`.
[[nodiscard]] inline double deg_per_us(double rpm) noexcept { return rpm * 360.0 / 60.0 * 1e-6; }

/// Forward azimuth difference b - a in 0.01°, in [0, 36000).
[[nodiscard]] inline std::int64_t forward_cdeg(std::uint16_t a, std::uint16_t b) noexcept {
  std::int64_t d = static_cast<std::int64_t>(b) - static_cast<std::int64_t>(a);
  if (d < 0) d += 36000;
  return d;
}

/// In-packet rotation rate (°/µs) from the layout's rate blocks, or `nominal` when the packet
/// has one cycle or the measured value is implausible (a corrupt azimuth must not bend the grid).
[[nodiscard]] inline double packet_rate(std::span<const std::uint8_t, kDataPacketSize> p,
                                        const PacketLayout& layout, double nominal) noexcept {
  if (layout.rate_dt_us <= 0.0) return nominal;
  const std::int64_t d =
      forward_cdeg(block_azimuth(p, layout.rate_first), block_azimuth(p, layout.rate_last));
  const double rate = static_cast<double>(d) * 0.01 / layout.rate_dt_us;
  if (!(rate > 0.5 * nominal && rate < 2.0 * nominal)) return nominal;
  return rate;
}

/// Position of a firing in the column grid.
struct GridPosition {
  std::int64_t rotation;  ///< rotation index in the stream (floor of v/360°)
  std::uint32_t col;
};

/// grid_position_in()'s column before its clamp (`rotation_start_deg` = 360° × the rotation,
/// `cols_per_deg` = cols / 360°): the column itself wherever inside_rotation() holds.
[[nodiscard]] inline std::int64_t unclamped_column(double v_deg, double rotation_start_deg,
                                                   double cols_per_deg) noexcept {
  return static_cast<std::int64_t>((v_deg - rotation_start_deg) * cols_per_deg);
}

/// The column of `v_deg` in rotation `rotation` (which must be floor(v_deg / 360)).
[[nodiscard]] inline GridPosition grid_position_in(double v_deg, std::int64_t rotation,
                                                   std::uint32_t cols) noexcept {
  auto col = unclamped_column(v_deg, static_cast<double>(rotation) * 360.0,
                              static_cast<double>(cols) / 360.0);
  if (col < 0) col = 0;
  if (col >= static_cast<std::int64_t>(cols)) col = static_cast<std::int64_t>(cols) - 1;
  return {rotation, static_cast<std::uint32_t>(col)};
}

/// `v_deg` = firing azimuth relative to the cut angle, unwrapped across rotations.
[[nodiscard]] inline GridPosition grid_position(double v_deg, std::uint32_t cols) noexcept {
  return grid_position_in(v_deg, static_cast<std::int64_t>(std::floor(v_deg / 360.0)), cols);
}

/// True when [lo_deg, hi_deg] lies inside rotation `rotation`, farther than 0.001° from its
/// ends. There the quotient v/360 cannot round across an integer for streams shorter than
/// 2^30 rotations, so floor(v/360) is `rotation` for every v in it: grid_position() is
/// grid_position_in(v, rotation), whose clamp never applies.
[[nodiscard]] inline bool inside_rotation(double lo_deg, double hi_deg,
                                          std::int64_t rotation) noexcept {
  constexpr double kMarginDeg = 1e-3;
  const double start = static_cast<double>(rotation) * 360.0;
  return lo_deg >= start + kMarginDeg && hi_deg < start + 360.0 - kMarginDeg;
}

/// grid_position() when `v_deg` is known to lie near rotation `rotation` or the next: the same
/// result, without its division and floor for every firing not within 0.001° of a rotation
/// boundary (inside_rotation()).
[[nodiscard]] inline GridPosition grid_position_near(double v_deg, std::uint32_t cols,
                                                     std::int64_t rotation) noexcept {
  if (inside_rotation(v_deg, v_deg, rotation)) return grid_position_in(v_deg, rotation, cols);
  if (inside_rotation(v_deg, v_deg, rotation + 1)) {
    return grid_position_in(v_deg, rotation + 1, cols);
  }
  return grid_position(v_deg, cols);
}

/// Unwrapped firing azimuth relative to the cut angle, in degrees. `block_u_cdeg` is the
/// block's unwrapped azimuth (0.01°), `cut_cdeg` the cut angle in 0.01°.
[[nodiscard]] inline double firing_v_deg(std::int64_t block_u_cdeg, double cut_cdeg, double rate,
                                         float dt_us, double rot_deg) noexcept {
  return (static_cast<double>(block_u_cdeg) - cut_cdeg) * 0.01 + rate * dt_us - rot_deg;
}

/// Default grid size: round(360° / azimuth per firing cycle).
[[nodiscard]] std::uint32_t columns_for(double cycle_us, double rpm) noexcept;

}  // namespace ldn::drivers::velodyne::detail
