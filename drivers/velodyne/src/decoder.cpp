#include "ldn/drivers/velodyne/decoder.hpp"

#include <algorithm>
#include <array>
#include <cmath>
#include <cstring>
#include <limits>
#include <numbers>
#include <stdexcept>
#include <string>

#include "laser_geometry.hpp"
#include "layout.hpp"
#include "ldn/drivers/packet_order.hpp"

namespace ldn::drivers::velodyne {
namespace {

using core::RangeImage;
using core::ReturnType;
using Packet = std::span<const std::uint8_t, kDataPacketSize>;

constexpr std::int64_t kHourNs = 3'600'000'000'000LL;
constexpr std::int64_t kHalfHourNs = kHourNs / 2;
constexpr std::uint32_t kHourUs = 3'600'000'000u;
constexpr double kDegToRad = std::numbers::pi / 180.0;

enum class PixelState : std::uint8_t {
  kEmpty,
  kOwn,        ///< holds the return of a firing whose own column this is
  kDisplaced,  ///< holds a return moved one column on (see place_return)
};

/// A frame in progress.
struct Frame {
  RangeImage image;
  /// Per pixel: what place_return() needs to know, kept apart from the image so that the check
  /// reads one byte per pixel in a small array that stays in cache, not a fresh line of
  /// range_m (a rotation's image is larger than the cache: that load missed for every firing).
  std::vector<PixelState> pixel_state;
  /// Columns [0, cleared_cols) of the image and of pixel_state are cleared; the rest still
  /// holds whatever the image held before (see clear_through()).
  std::uint32_t cleared_cols = 0;
  /// Columns cleared at a time: about 96 KiB of image, so that a band stays in cache until
  /// the firings fill it, in as few calls as that allows (sensors with few rows get wider bands).
  std::uint32_t band_cols = 32;
  /// Earliest and latest time offset written (a return that is overwritten later is neither:
  /// see place_return()), so that release() need not search the image for them.
  std::uint32_t min_offset = std::numeric_limits<std::uint32_t>::max();
  std::uint32_t max_offset = 0;
  std::int64_t base_time_ns = 0;      ///< time offsets are relative to this until release
  std::int64_t first_receive_ns = 0;  ///< receive time of the packet that set base_time_ns
  bool has_base = false;
  bool any_column = false;
  bool lossy = false;
  bool clean_start = false;
  std::uint32_t packets = 0;
  std::uint64_t last_packet_seq = std::numeric_limits<std::uint64_t>::max();

  /// Empties the frame. Its pixels are cleared lazily, column band by column band, as the
  /// rotation reaches them (clear_through()) and at release.
  void reset() noexcept {
    image.clear_columns_and_info();
    cleared_cols = 0;
    min_offset = std::numeric_limits<std::uint32_t>::max();
    max_offset = 0;
    base_time_ns = 0;
    first_receive_ns = 0;
    has_base = false;
    any_column = false;
    lossy = false;
    clean_start = false;
    packets = 0;
    last_packet_seq = std::numeric_limits<std::uint64_t>::max();
  }
};

/// Clears the pixels of columns up to `end_col` (exclusive) and a band beyond, unless done.
/// Columns are written in rotation order, so the band is cleared just before the firings reach
/// it and its cache lines are still there when they do.
inline void clear_through(Frame& f, std::uint32_t end_col) noexcept {
  if (end_col <= f.cleared_cols) return;
  const std::uint32_t cols = f.image.cols();
  const std::uint32_t to = std::min(cols, end_col + f.band_cols);
  f.image.clear_pixel_columns(f.cleared_cols, to);
  const std::size_t n = to - f.cleared_cols;
  for (std::size_t line = 0; line < f.pixel_state.size() / cols; ++line) {
    std::fill_n(f.pixel_state.begin() + static_cast<std::ptrdiff_t>(line * cols + f.cleared_cols),
                n, PixelState::kEmpty);
  }
  f.cleared_cols = to;
}

/// Counts the packet once per frame, and bases the frame's time offsets on its first packet.
inline void count_packet(Frame& f, std::int64_t packet_ns, std::int64_t receive_ns,
                         std::uint64_t packet_seq) noexcept {
  if (!f.has_base) {
    f.base_time_ns = packet_ns;
    f.first_receive_ns = receive_ns;
    f.has_base = true;
  }
  if (f.last_packet_seq != packet_seq) {
    f.last_packet_seq = packet_seq;
    ++f.packets;
  }
  f.any_column = true;
}

/// Marks `col` of the frame as fired at `fire_ns` (the first firing there).
inline void mark_column(Frame& f, std::uint32_t col, std::int64_t fire_ns) noexcept {
  if (!f.image.column_valid[col]) f.image.set_column(col, fire_ns);
}

/// A firing reached column `col` of the frame: count_packet() and mark_column().
inline void touch(Frame& f, std::uint32_t col, std::int64_t packet_ns, std::int64_t receive_ns,
                  std::int64_t fire_ns, std::uint64_t packet_seq) noexcept {
  count_packet(f, packet_ns, receive_ns, packet_seq);
  mark_column(f, col, fire_ns);
}

/// The layer and return type of a dual-return firing (`ch`, its echo partner `other`) under
/// `policy`; false when the policy leaves it out.
inline bool select_return(DualReturnPolicy policy, const std::uint8_t* ch,
                          const std::uint8_t* other, bool strongest, std::uint32_t& layer,
                          ReturnType& type) noexcept {
  const bool identical = std::memcmp(ch, other, 3) == 0;
  switch (policy) {
    case DualReturnPolicy::kBothLayers:
      if (strongest) {
        type = identical ? ReturnType::kBoth : ReturnType::kStrongest;
        return true;
      }
      if (identical) return false;
      layer = 1;
      type = ReturnType::kLast;
      return true;
    case DualReturnPolicy::kStrongestOnly:
      if (!strongest) return false;
      type = identical ? ReturnType::kBoth : ReturnType::kStrongest;
      return true;
    case DualReturnPolicy::kLastOnly:
      if (strongest) return false;
      type = identical ? ReturnType::kBoth : ReturnType::kLast;
      return true;
  }
  return true;
}

/// A return in the Velodyne frame (x right, y forward).
struct FiringPoint {
  float x_v;
  float y_v;
  float z;
};

/// The point of a return at `range` from laser `g`, fired `advance_deg` after its block's
/// azimuth (given by its sin and cos).
inline FiringPoint firing_point(float range, double advance_deg, double sin_b, double cos_b,
                                const detail::LaserGeometry& g) noexcept {
  // alpha = az_b - rot + e, with e = rate·dt below 0.01 rad: a short series is exact to double
  // precision there.
  const double e = advance_deg * kDegToRad;
  const double e2 = e * e;
  const double sin_e = e * (1.0 - e2 * (1.0 / 6.0));
  const double cos_e = 1.0 - e2 * (0.5 - e2 * (1.0 / 24.0));
  const double s1 = sin_b * g.cos_rot - cos_b * g.sin_rot;  // sin(az_b - rot)
  const double c1 = cos_b * g.cos_rot + sin_b * g.sin_rot;  // cos(az_b - rot)
  const auto sin_a = static_cast<float>(s1 * cos_e + c1 * sin_e);
  const auto cos_a = static_cast<float>(c1 * cos_e - s1 * sin_e);
  const float xy = range * g.cos_vert - g.vert_offset_m * g.sin_vert;
  if (!g.two_pt) {
    return {xy * sin_a - g.horiz_offset_m * cos_a, xy * cos_a + g.horiz_offset_m * sin_a,
            range * g.sin_vert + g.vert_offset_m * g.cos_vert};
  }
  // HDL-64E two-point correction: the x and y distance corrections are interpolated between
  // their near calibration points (2.4 m / 1.93 m) and 25.04 m.
  const float xx = std::abs(xy * sin_a - g.horiz_offset_m * cos_a);
  const float yy = std::abs(xy * cos_a + g.horiz_offset_m * sin_a);
  const float dc = static_cast<float>(g.dist_correction_m);
  const float corr_x =
      (dc - g.dist_correction_x_m) * (xx - 2.4f) / (25.04f - 2.4f) + g.dist_correction_x_m - dc;
  const float corr_y =
      (dc - g.dist_correction_y_m) * (yy - 1.93f) / (25.04f - 1.93f) + g.dist_correction_y_m - dc;
  const float dist_x = range + corr_x;
  const float dist_y = range + corr_y;
  const float xy_x = dist_x * g.cos_vert - g.vert_offset_m * g.sin_vert;
  const float xy_y = dist_y * g.cos_vert - g.vert_offset_m * g.sin_vert;
  return {xy_x * sin_a - g.horiz_offset_m * cos_a, xy_y * cos_a + g.horiz_offset_m * sin_a,
          dist_y * g.sin_vert + g.vert_offset_m * g.cos_vert};
}

/// Finds the pixel of a return in column `col` (updated when it moves one column on); false,
/// counted in `collided`, when it finds none.
///
/// Azimuth jitter (0.01° quantisation, motor speed) lets two consecutive firings of a laser
/// fall into one column when the grid is as fine as the firing rate; the later return then
/// takes the next column if that is free instead of overwriting the earlier one. A displaced
/// return yields to the firing whose own column that is, so displacement never chains: what a
/// packet writes does not depend on earlier packets beyond one column (which keeps encode ->
/// decode a fixed point and packet loss local).
inline bool place_return(Frame& f, std::uint32_t layer, std::uint32_t row, std::uint32_t cols,
                         std::uint32_t& col, std::uint64_t& collided) noexcept {
  const RangeImage& im = f.image;
  const std::size_t own_px = im.index(layer, row, col);
  PixelState& own = f.pixel_state[own_px];
  if (own == PixelState::kOwn) {
    if (col + 1 >= cols) {
      ++collided;
      return false;
    }
    PixelState& later = f.pixel_state[own_px + 1];
    if (later != PixelState::kEmpty) {
      ++collided;
      return false;
    }
    ++col;
    later = PixelState::kDisplaced;
  } else if (own == PixelState::kDisplaced) {
    // The displaced return gives way to the firing whose own column this is.
    ++collided;
    own = PixelState::kOwn;
  } else {
    own = PixelState::kOwn;
  }
  return true;
}

}  // namespace

struct VelodyneDecoder::Impl {
  DecoderConfig config;
  Model model;
  ReturnMode mode;
  std::uint8_t product_byte;
  std::uint8_t mode_byte;
  Calibration calibration;
  std::vector<detail::LaserGeometry> lasers;
  detail::PacketLayout layout;
  SensorInfo info;
  DecoderStats stats;
  std::vector<std::string> warnings;
  std::optional<PositionFix> last_position;
  std::uint64_t positions = 0;

  double unit_m = 0.002;
  double rpm = 600.0;
  double nominal_rate = 0.0;  ///< °/µs
  std::uint32_t cols = 0;
  std::uint32_t layers = 1;
  double cut_cdeg = 0.0;
  double max_rot_deg = 0.0;
  double min_rot_deg = 0.0;
  std::int64_t gap_timeout_ns = 0;
  std::uint32_t packets_per_rotation = 0;
  bool is_64e = false;
  bool dual = false;

  // Stream state.
  bool started = false;
  std::uint16_t prev_az0 = 0;
  std::int64_t prev_u0 = 0;
  std::int64_t hour_base_ns = 0;
  std::uint32_t last_ts_us = 0;
  std::int64_t last_packet_ns = 0;   ///< sensor time of the last packet decoded
  std::int64_t last_arrival_ns = 0;  ///< receive time of the last packet decoded or held
  std::uint64_t packet_seq = 0;
  std::int64_t packet_receive_ns = 0;  ///< receive time of the packet being decoded
  double first_v_hi = 0.0;    ///< highest firing azimuth of the stream's first packet start
  std::int64_t rotation = 0;  ///< rotation index of frames[cur]
  std::array<Frame, 2> frames;
  int cur = 0;
  std::uint64_t next_frame_id = 0;
  bool gap_before_packet = false;  ///< packets were lost right before the one being decoded
  /// Data packets that arrived but were rejected (truncated, malformed) since the last one
  /// decoded: they fill part of the next time gap, and are counted rejected, not also lost.
  std::uint64_t rejected_since_decoded = 0;

  // Reordering. Packets are decoded in sensor-time order: one that arrives with a gap in front
  // of it waits in `early` (the reorder window) until the gap is filled by the packets it
  // overtook, or until the window is full, when the gap is loss. Block azimuths advance with the
  // time within a rotation, so this is also their order.
  HeldPackets early;
  std::int64_t successor_ns = 0;    ///< at most this after the last packet: no packet between
  std::int64_t window_span_ns = 0;  ///< how far apart reordering within the window puts packets
  /// Packets far behind the stream, held until kRestartPackets of them say it started over.
  HeldPackets restart_candidates;
  RestartDetector restart;
  bool replaying_restart = false;  ///< decoding the candidates of a confirmed restart
  /// The latest gaps counted as loss: a packet of one that comes after all is late, not lost.
  struct LossGap {
    std::int64_t after_ns = 0;   ///< sensor time of the packet before the gap
    std::int64_t before_ns = 0;  ///< sensor time of the packet after it
    std::uint64_t counted = 0;   ///< packets of the gap still counted lost
  };
  std::array<LossGap, 4> recent_gaps{};
  std::size_t next_gap = 0;
  /// Block azimuth of the last block decoded, relative to the cut and unwrapped (°): how far
  /// the stream got into its rotations.
  double last_block_v_deg = 0.0;

  Frame& current() noexcept { return frames[static_cast<std::size_t>(cur)]; }
  Frame& next() noexcept { return frames[static_cast<std::size_t>(1 - cur)]; }

  /// `whole_rotation`: every packet of the frame's rotation arrived (the stream passed its end).
  void release(Frame& f, bool whole_rotation, FrameSink& sink) noexcept;
  /// True once the block azimuths passed the end of rotation `r`: all its packets were sent.
  /// Its last firings of lasers with a positive rot_correction may still lie in packets of the
  /// next rotation (which is why the cut waits for them), but no column is left without data.
  [[nodiscard]] bool passed_rotation(std::int64_t r) const noexcept {
    return last_block_v_deg >= 360.0 * static_cast<double>(r + 1);
  }
  void advance(FrameSink& sink) noexcept {
    release(current(), true, sink);
    cur = 1 - cur;
    ++rotation;
    // The new next frame's rotation has not begun yet, so it sees all its packets unless the
    // gap in front of this packet already swallowed some.
    next().clean_start = true;
    next().lossy = gap_before_packet;
  }
  void end_stream(FrameSink& sink) noexcept {
    if (!started) return;
    drain_early(sink);
    restart.reset();
    recent_gaps.fill(LossGap{});
    // A stream that ends (flush, gap timeout, restart) after a rotation's last packet has that
    // rotation complete, even if the cut did not come in time to release it.
    release(current(), passed_rotation(rotation), sink);
    release(next(), passed_rotation(rotation + 1), sink);
    started = false;
  }
  [[nodiscard]] PacketStatus validate(Packet p) const noexcept;
  /// Absolute sensor time of a packet stamp: the hour from the receive time at the stream's
  /// start, then following the rollover from the last decoded stamp.
  [[nodiscard]] std::int64_t stream_time_ns(std::uint32_t ts_us,
                                            std::int64_t receive_time_ns) const noexcept;
  /// A valid data packet: decodes it now, holds it in the reorder window, or rejects it.
  PacketStatus accept(Packet p, std::int64_t receive_time_ns, FrameSink& sink) noexcept;
  /// A packet older than the last one decoded: late, or part of a restart.
  PacketStatus behind(Packet p, std::int64_t packet_ns, std::int64_t receive_time_ns,
                      FrameSink& sink) noexcept;
  /// Decodes a packet that is later than every packet decoded so far.
  void decode_at(Packet p, std::int64_t packet_ns, std::int64_t receive_time_ns,
                 FrameSink& sink) noexcept;
  /// Azimuth unwrapping and loss inference: moves the stream on to the packet and returns the
  /// unwrapped azimuth (0.01°) of its first block.
  std::int64_t follow_stream(Packet p, std::int64_t packet_ns,
                             std::int64_t receive_time_ns) noexcept;
  /// Counts the packets lost in a time gap of `dt_us` in front of the packet at `packet_ns`.
  void count_gap(double dt_us, std::int64_t packet_ns) noexcept;
  /// The stream's first packet: the rotation its first block starts in, and both frames empty.
  void start_rotations(std::int64_t u0, std::int64_t receive_time_ns) noexcept;
  /// Per block, what AzimuthRule::kNebulaReference takes from a packet.
  struct NebulaBlocks {
    std::array<double, kBlocksPerPacket> base_cdeg{};  ///< base azimuth minus block azimuth
    std::array<double, kBlocksPerPacket> step_cdeg{};
  };
  [[nodiscard]] NebulaBlocks nebula_blocks(Packet p) const noexcept;
  /// What the firings of one block share.
  struct BlockFirings {
    Packet p;
    std::size_t b = 0;
    std::int64_t packet_ns = 0;
    double rate = 0.0;                        ///< °/µs
    const NebulaBlocks* reference = nullptr;  ///< set for AzimuthRule::kNebulaReference only
    std::uint16_t az = 0;                     ///< block azimuth, 0.01°
    std::int64_t u = 0;                       ///< the same, unwrapped across the stream
    double v_deg = 0.0;                       ///< u relative to the cut angle, degrees
    double sin_az = 0.0;
    double cos_az = 0.0;
    const std::uint8_t* bytes = nullptr;    ///< the block's first channel
    const std::uint8_t* partner = nullptr;  ///< its echo partner's, in dual mode
    bool strongest = false;                 ///< the strongest-return block of a pair
    double rotation_start_deg = 0.0;        ///< 360° × the current rotation
  };
  /// Per block of the layout: the range of its firings' time advance and of its lasers'
  /// rot_correction, which bound its firing azimuths.
  struct BlockSpan {
    double dt_min_us = 0.0, dt_max_us = 0.0;
    double rot_min_deg = 0.0, rot_max_deg = 0.0;
  };
  std::array<BlockSpan, kBlocksPerPacket> block_spans{};
  double cols_per_deg = 0.0;  ///< cols / 360°, as grid_position_in() takes it
  /// Releases the frames that no firing of the block at unwrapped azimuth `u_b` can reach.
  void release_before(std::int64_t u_b, FrameSink& sink) noexcept;
  void decode_block(Packet p, std::size_t b, std::int64_t u0, double rate, std::int64_t packet_ns,
                    const NebulaBlocks* reference, FrameSink& sink) noexcept;
  /// Inlined: they run for every firing, and a call there costs measurably.
  [[gnu::always_inline]] void decode_firing(const BlockFirings& block, std::size_t c) noexcept;
  [[gnu::always_inline]] void decode_firing_in_current(const BlockFirings& block,
                                                       std::size_t c) noexcept;
  /// A firing's laser, its advance over the block azimuth for its firing time (°), and its
  /// azimuth relative to the cut angle, unwrapped (°): what the grid position is taken from.
  struct FiringAzimuth {
    const detail::LaserGeometry* laser;
    double advance_deg;
    double v_deg;
  };
  [[gnu::always_inline]] FiringAzimuth firing_azimuth(const BlockFirings& block,
                                                      std::size_t c) const noexcept {
    const detail::LaserGeometry& g = lasers[layout.laser[block.b][c]];
    const double advance_deg = block.rate * layout.dt_us[block.b][c];
    return {&g, advance_deg, block.v_deg + advance_deg - g.rot_deg};
  }
  /// What decode_firing() does once the firing's frame and column are known.
  [[gnu::always_inline]] void write_return(const BlockFirings& block, std::size_t c,
                                           const detail::LaserGeometry& g, double advance_deg,
                                           Frame& f, std::uint32_t grid_col,
                                           std::int64_t fire_ns) noexcept;
  /// AzimuthRule::kNebulaReference: the advance (°) of channel `c` of the block over its
  /// azimuth, for x/y/z.
  [[nodiscard]] double nebula_advance_deg(const BlockFirings& block, std::size_t c,
                                          double rot_deg) const noexcept;
  void decode_held(std::uint32_t slot, FrameSink& sink) noexcept;
  /// Decodes the held packets that now follow the last one without a gap.
  void decode_successors(FrameSink& sink) noexcept;
  /// Decodes every held packet, in order (end of stream, or a jump forward).
  void drain_early(FrameSink& sink) noexcept;

  /// AzimuthRule::kNebulaReference: the advance (°) of channel `c` of block `b` over its block
  /// azimuth such that block azimuth + advance - rot_deg is nebula's azimuth: its base
  /// (`base_cdeg` from the block azimuth) plus its step share, minus rot_correction, rounded
  /// to 0.01°.
  [[nodiscard]] double reference_advance_deg(double base_cdeg, double step_cdeg, std::size_t b,
                                             std::size_t c, double rot_deg) const noexcept {
    double frac = 0.0;
    switch (model) {
      case Model::kVlp16:
      case Model::kVlp16HiRes:
        frac =
            (2.304 * static_cast<double>(c % 16) + 55.296 * static_cast<double>(c / 16)) / 110.592;
        break;
      case Model::kVlp32c:
      case Model::kHdl32e:
        // The channel index, not the firing group (lasers fire in pairs): twice the advance.
        frac = 2.304 / 55.296 * static_cast<double>(c);
        break;
      case Model::kVls128: {
        const std::uint32_t group = layout.laser[b][c] / 8u;
        frac = (2.665 / 53.3) * static_cast<double>(group + group / 8);
        break;
      }
      case Model::kHdl64eS2:
      case Model::kHdl64eS3: return static_cast<double>(layout.dt_us[b][c]) * nominal_rate;
    }
    return 0.01 * std::round(base_cdeg + step_cdeg * frac - rot_deg * 100.0) + rot_deg;
  }
};

void VelodyneDecoder::Impl::release(Frame& f, bool whole_rotation, FrameSink& sink) noexcept {
  if (!f.any_column) {
    if (f.packets > 0) ++stats.frames_dropped;
    f.reset();
    return;
  }
  RangeImage& img = f.image;
  clear_through(f, cols);
  // Offsets were taken against a provisional base (the first packet's time): rebase them on the
  // earliest firing actually written.
  const std::uint32_t min_off = f.min_offset;
  const std::uint32_t max_off = f.max_offset;
  std::int64_t start = 0;
  std::int64_t end = 0;
  if (min_off == std::numeric_limits<std::uint32_t>::max()) {
    // No returns at all (sky): the frame spans its column times.
    start = std::numeric_limits<std::int64_t>::max();
    end = std::numeric_limits<std::int64_t>::min();
    for (std::uint32_t c = 0; c < cols; ++c) {
      if (img.column_valid[c]) {
        start = std::min(start, img.column_time_ns[c]);
        end = std::max(end, img.column_time_ns[c]);
      }
    }
  } else {
    // Pixels without a return hold 0, which stays 0; every return's offset is >= min_off.
    if (min_off > 0) {
      for (std::uint32_t& t : img.time_offset_ns) t = std::max(t, min_off) - min_off;
    }
    start = f.base_time_ns + min_off;
    end = f.base_time_ns + max_off;
  }
  core::FrameInfo& fi = img.info;
  fi.sensor_id = config.sensor_id;
  fi.frame_id = next_frame_id++;
  fi.start_time_ns = start;
  fi.end_time_ns = end;
  fi.receive_time_ns = f.first_receive_ns;
  fi.packets_received = f.packets;
  fi.packets_expected = packets_per_rotation;
  fi.columns_missing = img.count_missing_columns();
  fi.complete = whole_rotation && f.clean_start && !f.lossy;
  if (fi.complete) {
    ++stats.frames_complete;
  } else {
    ++stats.frames_partial;
  }
  sink.on_frame(img);
  if (img.geometry() != info.geometry) {
    // The sink broke the contract (swapped in an image of another shape): restore ours rather
    // than write out of bounds.
    img.allocate(info.geometry);
  }
  f.reset();
}

PacketStatus VelodyneDecoder::Impl::validate(Packet p) const noexcept {
  // Layout, bytes 1204/1205, azimuth range, stamp range.
  bool flags_ok = true;
  bool flags_known = true;
  for (std::size_t b = 0; b < kBlocksPerPacket; ++b) {
    const detail::BlockLayout& bl = layout.blocks[b];
    if (!bl.used) continue;
    const std::uint16_t f = block_flag(p, b);
    if (f != bl.flag) flags_ok = false;
    if (f != kFlagUpper && f != kFlagLower && f != kFlagBank2 && f != kFlagBank3)
      flags_known = false;
    if (block_azimuth_raw(p, b) > 36000) return PacketStatus::kMalformed;
  }
  if (!flags_ok) return flags_known ? PacketStatus::kForeign : PacketStatus::kMalformed;
  if (is_64e) {
    const bool pkt_dual = block_azimuth(p, 0) == block_azimuth(p, 2);
    if (pkt_dual != dual) return PacketStatus::kForeign;
  } else {
    if (p[kProductOffset] != product_byte || p[kReturnModeOffset] != mode_byte)
      return PacketStatus::kForeign;
    if (dual) {
      // Each echo pair shares its azimuth; a mismatch is a corrupt packet.
      for (std::size_t b = 0; b < kBlocksPerPacket; ++b) {
        const detail::BlockLayout& bl = layout.blocks[b];
        if (bl.used && bl.partner > static_cast<int>(b) &&
            block_azimuth(p, b) != block_azimuth(p, static_cast<std::size_t>(bl.partner)))
          return PacketStatus::kMalformed;
      }
    }
  }
  if (packet_timestamp_us(p) >= kHourUs) return PacketStatus::kMalformed;
  return PacketStatus::kOk;
}

std::int64_t VelodyneDecoder::Impl::stream_time_ns(std::uint32_t ts_us,
                                                   std::int64_t receive_time_ns) const noexcept {
  const auto stamp_ns = static_cast<std::int64_t>(ts_us) * 1000;
  if (!started) {
    // The hour comes from the receive time: the nearer one.
    std::int64_t hour_base = receive_time_ns - (receive_time_ns % kHourNs + kHourNs) % kHourNs;
    const std::int64_t t = hour_base + stamp_ns;
    if (t - receive_time_ns > kHalfHourNs) hour_base -= kHourNs;
    if (receive_time_ns - t > kHalfHourNs) hour_base += kHourNs;
    return hour_base + stamp_ns;
  }
  // Then the rollover is followed from the last decoded stamp.
  if (static_cast<std::uint64_t>(ts_us) + 1'800'000'000ull < last_ts_us) {
    return hour_base_ns + kHourNs + stamp_ns;  // the stamp wrapped at the top of the hour
  }
  if (static_cast<std::uint64_t>(last_ts_us) + 1'800'000'000ull < ts_us) {
    return hour_base_ns - kHourNs + stamp_ns;  // from before the previous rollover
  }
  return hour_base_ns + stamp_ns;
}

PacketStatus VelodyneDecoder::Impl::accept(Packet p, std::int64_t receive_time_ns,
                                           FrameSink& sink) noexcept {
  const PacketStatus valid = validate(p);
  if (valid != PacketStatus::kOk) return valid;
  if (started && (receive_time_ns - last_arrival_ns > kHalfHourNs ||
                  last_arrival_ns - receive_time_ns > kHalfHourNs)) {
    // The host clock jumped (or a capture was spliced): start a new stream.
    end_stream(sink);
  }
  const std::int64_t packet_ns = stream_time_ns(packet_timestamp_us(p), receive_time_ns);
  if (!started) {
    decode_at(p, packet_ns, receive_time_ns, sink);
    return PacketStatus::kOk;
  }
  const std::int64_t dt_ns = packet_ns - last_packet_ns;
  if (dt_ns == 0 || early.holds_key(packet_ns)) return PacketStatus::kDuplicate;
  if (dt_ns < 0) return behind(p, packet_ns, receive_time_ns, sink);
  // The packet fits the running stream: whatever looked like a restart was not one (those
  // packets were answered stale already).
  if (!replaying_restart) {
    restart.reset();
    restart_candidates.clear();
  }
  last_arrival_ns = receive_time_ns;
  if (dt_ns <= successor_ns || early.capacity() == 0) {
    decode_at(p, packet_ns, receive_time_ns, sink);
    decode_successors(sink);
    return PacketStatus::kOk;
  }
  // A gap in front of this packet: hold it, in case the missing packets were only overtaken.
  // However long the gap (an outage, a clock step forward, the dark sector of a sensor whose
  // field of view is limited): the packets before it can still be on their way.
  if (early.full()) {
    // The window is full: the oldest packet waits no longer, and the gap in front of it is loss.
    const std::uint32_t oldest = early.oldest();
    if (packet_ns < early.key(oldest)) {
      decode_at(p, packet_ns, receive_time_ns, sink);
      decode_successors(sink);
      return PacketStatus::kOk;
    }
    decode_held(oldest, sink);
    decode_successors(sink);
    if (packet_ns - last_packet_ns <= successor_ns) {
      decode_at(p, packet_ns, receive_time_ns, sink);
      decode_successors(sink);
      return PacketStatus::kOk;
    }
  }
  early.push(p.data(), packet_ns, receive_time_ns);
  return PacketStatus::kOk;
}

PacketStatus VelodyneDecoder::Impl::behind(Packet p, std::int64_t packet_ns,
                                           std::int64_t receive_time_ns, FrameSink& sink) noexcept {
  // Within the window's span: a packet overtaken by more than the window allows, whose
  // firings' frame may already be gone. Further back: late, or the sensor started over (power
  // cycle, replay, clock stepped back), which only the packets after it can tell.
  if (last_packet_ns - packet_ns <= window_span_ns) {
    // Its gap was counted lost when the window gave up on it: it is stale instead.
    for (LossGap& g : recent_gaps) {
      if (g.counted > 0 && packet_ns > g.after_ns && packet_ns < g.before_ns) {
        --g.counted;
        --stats.packets_lost;
        break;
      }
    }
    return PacketStatus::kStale;
  }
  if (restart_candidates.holds_key(packet_ns)) return PacketStatus::kDuplicate;
  if (!restart.continues(packet_ns, window_span_ns)) restart_candidates.clear();
  restart_candidates.push(p.data(), packet_ns, receive_time_ns);
  if (!restart.behind(packet_ns, window_span_ns)) return PacketStatus::kStale;

  // kRestartPackets consistent packets behind the stream: it started over. Release what the old
  // stream holds and decode the candidates as the first packets of the new one; the earlier
  // candidates were answered stale, and are counted decoded instead.
  end_stream(sink);
  ++stats.stream_restarts;
  PacketStatus own = PacketStatus::kOk;
  replaying_restart = true;
  while (!restart_candidates.empty()) {
    const std::uint32_t slot = restart_candidates.oldest();
    const bool is_own = restart_candidates.key(slot) == packet_ns;
    const PacketStatus status = accept(Packet(restart_candidates.bytes(slot), kDataPacketSize),
                                       restart_candidates.receive_ns(slot), sink);
    restart_candidates.erase(slot);
    if (is_own) {
      own = status;
    } else if (status == PacketStatus::kOk) {
      stats.recount_stale_as_decoded();
    }
  }
  replaying_restart = false;
  return own;
}

void VelodyneDecoder::Impl::decode_held(std::uint32_t slot, FrameSink& sink) noexcept {
  const std::int64_t key = early.key(slot);
  const std::int64_t receive_ns = early.receive_ns(slot);
  const Packet held(early.bytes(slot), kDataPacketSize);
  early.erase(slot);  // its bytes stay valid: decoding pushes nothing
  decode_at(held, key, receive_ns, sink);
}

void VelodyneDecoder::Impl::decode_successors(FrameSink& sink) noexcept {
  while (!early.empty()) {
    const std::uint32_t oldest = early.oldest();
    if (early.key(oldest) - last_packet_ns > successor_ns) return;
    decode_held(oldest, sink);
  }
}

void VelodyneDecoder::Impl::drain_early(FrameSink& sink) noexcept {
  while (!early.empty()) decode_held(early.oldest(), sink);
}

std::int64_t VelodyneDecoder::Impl::follow_stream(Packet p, std::int64_t packet_ns,
                                                  std::int64_t receive_time_ns) noexcept {
  const std::uint32_t ts_us = packet_timestamp_us(p);
  const std::uint16_t az0 = block_azimuth(p, 0);
  std::int64_t u0 = az0;
  bool lost_here = false;
  if (started) {
    const double dt_us = static_cast<double>(packet_ns - last_packet_ns) * 1e-3;
    const std::int64_t d = detail::forward_cdeg(prev_az0, az0);
    // Whole rotations hidden in a long gap come from the timestamps.
    const double expected_cdeg = nominal_rate * dt_us * 100.0;
    std::int64_t extra =
        static_cast<std::int64_t>(std::llround((expected_cdeg - static_cast<double>(d)) / 36000.0));
    if (extra < 0) extra = 0;
    u0 = prev_u0 + d + 36000 * extra;
    lost_here = dt_us > 1.5 * layout.packet_us;
    if (lost_here) count_gap(dt_us, packet_ns);
  } else {
    start_rotations(u0, receive_time_ns);
  }
  rejected_since_decoded = 0;
  gap_before_packet = lost_here;
  if (lost_here) {
    current().lossy = true;
    next().lossy = true;
  }
  started = true;
  hour_base_ns = packet_ns - static_cast<std::int64_t>(ts_us) * 1000;
  last_ts_us = ts_us;
  last_packet_ns = packet_ns;
  prev_az0 = az0;
  prev_u0 = u0;
  ++packet_seq;
  return u0;
}

void VelodyneDecoder::Impl::count_gap(double dt_us, std::int64_t packet_ns) noexcept {
  // A gap longer than a rotation is an outage or a corrupted or stepped clock, whose length
  // says nothing about packets: it costs at most one rotation's worth.
  const auto gap =
      static_cast<std::uint64_t>(std::clamp<double>(std::round(dt_us / layout.packet_us) - 1.0, 1.0,
                                                    std::max<double>(packets_per_rotation, 1.0)));
  const std::uint64_t lost = gap - std::min(gap, rejected_since_decoded);
  stats.packets_lost += lost;
  recent_gaps[next_gap] = LossGap{last_packet_ns, packet_ns, lost};
  next_gap = (next_gap + 1) % recent_gaps.size();
}

void VelodyneDecoder::Impl::start_rotations(std::int64_t u0,
                                            std::int64_t receive_time_ns) noexcept {
  rotation = static_cast<std::int64_t>(
      std::floor(((static_cast<double>(u0) - cut_cdeg) * 0.01 - max_rot_deg) / 360.0));
  first_v_hi = (static_cast<double>(u0) - cut_cdeg) * 0.01 - min_rot_deg;
  current().reset();
  next().reset();
  current().clean_start = 360.0 * static_cast<double>(rotation) >= first_v_hi;
  next().clean_start = 360.0 * static_cast<double>(rotation + 1) >= first_v_hi;
  last_arrival_ns = receive_time_ns;
}

VelodyneDecoder::Impl::NebulaBlocks VelodyneDecoder::Impl::nebula_blocks(Packet p) const noexcept {
  // Replayed block by block as nebula walks the packet: the block's base azimuth is the "next"
  // azimuth it fetched at the previous block (in dual mode that is the next pair's, for the
  // second block of each pair), and its step to the block `step` ahead; the last block gets a
  // step of 0, blocks without a block ahead reuse the last.
  NebulaBlocks ref;
  const std::size_t step = dual ? 2 : 1;
  const bool vls = model == Model::kVls128;
  const std::size_t blocks = (vls && dual) ? 8 : kBlocksPerPacket;
  const std::size_t last = (model == Model::kVlp16 || model == Model::kVlp16HiRes)
                               ? kBlocksPerPacket - step
                               : blocks - 1;
  std::uint16_t next_az = 0;
  double previous = 0.0;
  for (std::size_t b = 0; b < blocks; ++b) {
    const std::uint16_t own = block_azimuth(p, b);
    const std::uint16_t base = b == 0 ? own : next_az;
    std::int64_t rel = static_cast<std::int64_t>(base) - own;
    if (rel > 18000) rel -= 36000;
    if (rel <= -18000) rel += 36000;
    ref.base_cdeg[b] = static_cast<double>(rel);
    if (b + step < kBlocksPerPacket) {
      next_az = block_azimuth(p, b + step);
      previous = static_cast<double>(detail::forward_cdeg(base, next_az));
      ref.step_cdeg[b] = previous;
    } else {
      ref.step_cdeg[b] = b == last ? 0.0 : previous;
    }
  }
  return ref;
}

double VelodyneDecoder::Impl::nebula_advance_deg(const BlockFirings& block, std::size_t c,
                                                 double rot_deg) const noexcept {
  // Only x/y/z follow the reference rule; the pixel stays the one of the firing's own azimuth.
  // nebula emits an echo pair with equal distances from the first block of the pair, so that
  // block's azimuth is the one to reproduce.
  std::size_t ref_b = block.b;
  if (dual && block.partner != nullptr && block.b % 2 == 1 &&
      std::memcmp(block.bytes + c * 3, block.partner + c * 3, 2) == 0) {
    ref_b = static_cast<std::size_t>(layout.blocks[block.b].partner);
  }
  const NebulaBlocks& ref = *block.reference;
  return reference_advance_deg(ref.base_cdeg[ref_b], ref.step_cdeg[ref_b], ref_b, c, rot_deg) +
         0.01 * static_cast<double>(detail::forward_cdeg(block.az, block_azimuth(block.p, ref_b)));
}

void VelodyneDecoder::Impl::decode_at(Packet p, std::int64_t packet_ns,
                                      std::int64_t receive_time_ns, FrameSink& sink) noexcept {
  const std::int64_t u0 = follow_stream(p, packet_ns, receive_time_ns);
  packet_receive_ns = receive_time_ns;
  const double rate = detail::packet_rate(p, layout, nominal_rate);
  if (config.azimuth_rule == AzimuthRule::kNebulaReference) {
    const NebulaBlocks reference = nebula_blocks(p);
    for (std::size_t b = 0; b < kBlocksPerPacket; ++b) {
      decode_block(p, b, u0, rate, packet_ns, &reference, sink);
    }
  } else {
    for (std::size_t b = 0; b < kBlocksPerPacket; ++b) {
      decode_block(p, b, u0, rate, packet_ns, nullptr, sink);
    }
  }
}

void VelodyneDecoder::Impl::release_before(std::int64_t u_b, FrameSink& sink) noexcept {
  last_block_v_deg = (static_cast<double>(u_b) - cut_cdeg) * 0.01;
  // Release the current frame once no firing of this block can still belong to it.
  const double v_lo = (static_cast<double>(u_b) - cut_cdeg) * 0.01 - max_rot_deg;
  if (v_lo >= 360.0 * static_cast<double>(rotation + 3)) {
    // A jump over more than two rotations: drop both frames in progress and restart there.
    release(current(), false, sink);
    release(next(), false, sink);
    rotation = static_cast<std::int64_t>(std::floor(v_lo / 360.0));
    current().lossy = true;
    next().lossy = true;
  }
  while (v_lo >= 360.0 * static_cast<double>(rotation + 1)) advance(sink);
}

inline void VelodyneDecoder::Impl::decode_firing(const BlockFirings& block,
                                                 std::size_t c) noexcept {
  const FiringAzimuth az = firing_azimuth(block, c);
  const detail::GridPosition gp = detail::grid_position_near(az.v_deg, cols, rotation);
  Frame* f = nullptr;
  if (gp.rotation == rotation) {
    f = &current();
  } else if (gp.rotation == rotation + 1) {
    f = &next();
  } else {
    return;  // cannot happen for in-order packets: the release rule keeps it out
  }
  const std::int64_t fire_ns = block.packet_ns + layout.time_ns[block.b][c];
  touch(*f, gp.col, block.packet_ns, packet_receive_ns, fire_ns, packet_seq);
  write_return(block, c, *az.laser, az.advance_deg, *f, gp.col, fire_ns);
}

inline void VelodyneDecoder::Impl::decode_firing_in_current(const BlockFirings& block,
                                                            std::size_t c) noexcept {
  // decode_firing() for a block that lies wholly inside the current rotation
  // (detail::inside_rotation()): grid_position_near()'s first case for every firing, and the
  // frame's packet counted once by the block.
  const FiringAzimuth az = firing_azimuth(block, c);
  const auto col = static_cast<std::uint32_t>(
      detail::unclamped_column(az.v_deg, block.rotation_start_deg, cols_per_deg));
  Frame& f = current();
  const std::int64_t fire_ns = block.packet_ns + layout.time_ns[block.b][c];
  mark_column(f, col, fire_ns);
  write_return(block, c, *az.laser, az.advance_deg, f, col, fire_ns);
}

inline void VelodyneDecoder::Impl::write_return(const BlockFirings& block, std::size_t c,
                                                const detail::LaserGeometry& g, double advance_deg,
                                                Frame& f, std::uint32_t grid_col,
                                                std::int64_t fire_ns) noexcept {
  const std::uint8_t* ch = block.bytes + c * 3;
  const std::uint16_t raw = detail::load_u16(ch);
  const std::uint8_t raw_i = ch[2];
  std::uint32_t layer = 0;
  ReturnType type = ReturnType::kSingle;
  if (dual && !select_return(config.dual, ch, block.partner + c * 3, block.strongest, layer, type))
    return;
  if (raw == 0) return;
  const float range = detail::range_of(raw, unit_m, g);
  if (!(range > 0.0f) || range < config.min_range_m || range > config.max_range_m) return;

  if (block.reference != nullptr) advance_deg = nebula_advance_deg(block, c, g.rot_deg);
  const FiringPoint point = firing_point(range, advance_deg, block.sin_az, block.cos_az, g);
  const float intensity = detail::intensity_of(raw_i, raw, g);
  std::uint32_t col = grid_col;
  clear_through(f, col + 2);  // place_return() may look one column on
  if (!place_return(f, layer, g.row, cols, col, stats.returns_collided)) return;
  if (col != grid_col) touch(f, col, block.packet_ns, packet_receive_ns, fire_ns, packet_seq);
  RangeImage& img = f.image;
  const std::size_t px = img.index(layer, g.row, col);
  const std::uint32_t off32 = core::clamped_time_offset_ns(fire_ns - f.base_time_ns);
  f.min_offset = std::min(f.min_offset, off32);
  f.max_offset = std::max(f.max_offset, off32);
  // Velodyne frame (x right, y forward) to ROS (x forward, y left).
  img.set_pixel(px, range, point.y_v, -point.x_v, point.z, intensity, type, off32);
}

void VelodyneDecoder::Impl::decode_block(Packet p, std::size_t b, std::int64_t u0, double rate,
                                         std::int64_t packet_ns, const NebulaBlocks* reference,
                                         FrameSink& sink) noexcept {
  const detail::BlockLayout& bl = layout.blocks[b];
  if (!bl.used) return;
  BlockFirings block{p, b, packet_ns, rate, reference};
  block.az = block_azimuth(p, b);
  block.u = u0 + detail::forward_cdeg(block_azimuth(p, 0), block.az);
  block.v_deg = (static_cast<double>(block.u) - cut_cdeg) * 0.01;
  release_before(block.u, sink);
  // sin/cos of the block azimuth once per block; each firing adds its laser's rotation
  // correction (precomputed) and its small time-advance angle by angle addition.
  const double az_rad = static_cast<double>(block.az) * 0.01 * kDegToRad;
  block.sin_az = std::sin(az_rad);
  block.cos_az = std::cos(az_rad);
  block.bytes = p.data() + b * kBlockSize + 4;
  block.partner = bl.partner >= 0 ? p.data() + static_cast<std::size_t>(bl.partner) * kBlockSize + 4
                                  : nullptr;
  block.strongest = bl.ret == 0;
  // The block's firing azimuths lie within [lowest, highest] (the rate is positive; the
  // margin covers the rounding of each firing's own sum).
  constexpr double kRoundingDeg = 1e-4;
  const BlockSpan& span = block_spans[b];
  const double lowest = block.v_deg + rate * span.dt_min_us - span.rot_max_deg - kRoundingDeg;
  const double highest = block.v_deg + rate * span.dt_max_us - span.rot_min_deg + kRoundingDeg;
  if (detail::inside_rotation(lowest, highest, rotation)) {
    block.rotation_start_deg = static_cast<double>(rotation) * 360.0;
    count_packet(current(), packet_ns, packet_receive_ns, packet_seq);
    for (std::size_t c = 0; c < kChannelsPerBlock; ++c) decode_firing_in_current(block, c);
  } else {
    for (std::size_t c = 0; c < kChannelsPerBlock; ++c) decode_firing(block, c);
  }
}

VelodyneDecoder::VelodyneDecoder(const DecoderConfig& config, Model model, ReturnMode mode,
                                 double rpm, std::uint8_t product_byte)
    : impl_(std::make_unique<Impl>()) {
  Impl& d = *impl_;
  d.config = config;
  d.model = model;
  d.mode = mode;
  d.product_byte = product_byte != 0 ? product_byte : product_id(model);
  d.mode_byte = return_mode_byte(mode);
  d.is_64e = requires_calibration(model);
  d.dual = mode == ReturnMode::kDual;
  if (!(rpm >= 60.0 && rpm <= 1500.0) || !std::isfinite(rpm)) {
    throw std::runtime_error("velodyne decoder: rpm " + std::to_string(rpm) +
                             " out of range [60, 1500]");
  }
  if (!(config.min_range_m >= 0.0f) || !(config.max_range_m > config.min_range_m)) {
    throw std::runtime_error("velodyne decoder: need 0 <= min_range_m < max_range_m");
  }
  if (!(config.gap_timeout_s > 0.0) || !std::isfinite(config.cut_angle_deg)) {
    throw std::runtime_error("velodyne decoder: gap_timeout_s must be > 0 and cut_angle finite");
  }
  if (config.calibration.empty()) {
    d.calibration = default_calibration(model);  // throws for HDL-64E
  } else {
    d.calibration = load_calibration(config.calibration, laser_count(model));
  }
  validate_calibration(d.calibration, model);
  d.unit_m = distance_resolution_m(model);
  if (d.calibration.file_distance_resolution_m != 0.0 &&
      std::abs(d.calibration.file_distance_resolution_m - d.unit_m) > 1e-9) {
    d.warnings.push_back("calibration '" + d.calibration.source + "' states a distance unit of " +
                         std::to_string(d.calibration.file_distance_resolution_m * 1000.0) +
                         " mm; " + model_name(model) + " uses " +
                         std::to_string(d.unit_m * 1000.0) + " mm, which is what is used");
  }
  d.lasers = detail::make_laser_geometry(d.calibration);
  if (config.firing_cycle_us &&
      !(*config.firing_cycle_us > 0.5 * velodyne::firing_cycle_us(model) &&
        *config.firing_cycle_us < 2.0 * velodyne::firing_cycle_us(model))) {
    throw std::runtime_error("velodyne decoder: firing_cycle_us " +
                             std::to_string(*config.firing_cycle_us) + " implausible for " +
                             model_name(model));
  }
  d.layout = detail::make_layout(model, mode, config.firing_cycle_us.value_or(0.0));
  d.rpm = rpm;
  d.nominal_rate = detail::deg_per_us(rpm);
  d.cols = config.columns.value_or(detail::columns_for(d.layout.cycle_us, rpm));
  if (d.cols == 0 || d.cols > 36000) {
    throw std::runtime_error("velodyne decoder: columns " + std::to_string(d.cols) +
                             " out of range [1, 36000]");
  }
  d.cols_per_deg = static_cast<double>(d.cols) / 360.0;
  for (std::size_t b = 0; b < kBlocksPerPacket; ++b) {
    if (!d.layout.blocks[b].used) continue;  // VLS-128 dual: blocks 8-11 name no laser
    Impl::BlockSpan& span = d.block_spans[b];
    span.dt_min_us = span.dt_max_us = d.layout.dt_us[b][0];
    span.rot_min_deg = span.rot_max_deg = d.lasers[d.layout.laser[b][0]].rot_deg;
    for (std::size_t c = 1; c < kChannelsPerBlock; ++c) {
      const double dt = d.layout.dt_us[b][c];
      const double rot = d.lasers[d.layout.laser[b][c]].rot_deg;
      span.dt_min_us = std::min(span.dt_min_us, dt);
      span.dt_max_us = std::max(span.dt_max_us, dt);
      span.rot_min_deg = std::min(span.rot_min_deg, rot);
      span.rot_max_deg = std::max(span.rot_max_deg, rot);
    }
  }
  double cut = std::fmod(config.cut_angle_deg, 360.0);
  if (cut < 0) cut += 360.0;
  d.cut_cdeg = cut * 100.0;
  d.max_rot_deg = 0.0;
  d.min_rot_deg = 0.0;
  for (const detail::LaserGeometry& g : d.lasers) {
    d.max_rot_deg = std::max(d.max_rot_deg, g.rot_deg);
    d.min_rot_deg = std::min(d.min_rot_deg, g.rot_deg);
  }
  d.gap_timeout_ns = static_cast<std::int64_t>(config.gap_timeout_s * 1e9);
  const double rotation_us = 60.0e6 / rpm;
  d.packets_per_rotation =
      static_cast<std::uint32_t>(std::llround(rotation_us / d.layout.packet_us));
  d.layers = (d.dual && config.dual == DualReturnPolicy::kBothLayers) ? 2 : 1;
  if (config.reorder_window > kMaxReorderWindow) {
    throw std::runtime_error("velodyne decoder: reorder_window " +
                             std::to_string(config.reorder_window) + " out of range [0, " +
                             std::to_string(kMaxReorderWindow) + "]");
  }
  const double packet_ns = d.layout.packet_us * 1000.0;
  d.early.configure(config.reorder_window, kDataPacketSize);
  d.restart_candidates.configure(kRestartPackets, kDataPacketSize);
  d.successor_ns = static_cast<std::int64_t>(1.5 * packet_ns);
  d.window_span_ns = static_cast<std::int64_t>((2.0 * config.reorder_window + 2.0) * packet_ns);

  SensorInfo& s = d.info;
  s.vendor = "velodyne";
  s.model = model_name(model);
  s.profile = "1206";
  s.return_mode = return_mode_name(mode);
  s.rpm = rpm;
  s.frame_rate_hz = rpm / 60.0;
  s.packets_per_frame = d.packets_per_rotation;
  s.geometry = core::RangeImageGeometry{laser_count(model), d.cols, d.layers};
  s.row_elevation_rad.assign(laser_count(model), 0.0f);
  for (std::size_t i = 0; i < d.lasers.size(); ++i) {
    s.row_elevation_rad[d.lasers[i].row] =
        static_cast<float>(d.calibration.lasers[i].vert_correction_rad);
  }
  for (Frame& f : d.frames) {
    f.image.allocate(s.geometry);
    f.pixel_state.assign(s.geometry.pixels(), PixelState::kEmpty);
    constexpr std::size_t kBandBytes = 96 * 1024;
    constexpr std::size_t kBytesPerPixel = 6 * sizeof(float) + sizeof(ReturnType) + 1;
    const std::size_t column_bytes =
        std::size_t{s.geometry.rows} * s.geometry.layers * kBytesPerPixel;
    f.band_cols =
        static_cast<std::uint32_t>(std::clamp<std::size_t>(kBandBytes / column_bytes, 16, 256));
    f.reset();
  }
}

VelodyneDecoder::~VelodyneDecoder() = default;

const SensorInfo& VelodyneDecoder::sensor() const noexcept { return impl_->info; }
const DecoderStats& VelodyneDecoder::stats() const noexcept { return impl_->stats; }
Model VelodyneDecoder::model() const noexcept { return impl_->model; }
ReturnMode VelodyneDecoder::return_mode() const noexcept { return impl_->mode; }
const Calibration& VelodyneDecoder::calibration() const noexcept { return impl_->calibration; }
double VelodyneDecoder::firing_cycle_us() const noexcept { return impl_->layout.cycle_us; }
std::uint32_t VelodyneDecoder::row_of_laser(std::uint32_t laser_id) const noexcept {
  return laser_id < impl_->lasers.size() ? impl_->lasers[laser_id].row : 0;
}
const std::optional<PositionFix>& VelodyneDecoder::last_position() const noexcept {
  return impl_->last_position;
}
std::uint64_t VelodyneDecoder::positions_received() const noexcept { return impl_->positions; }
const std::vector<std::string>& VelodyneDecoder::warnings() const noexcept {
  return impl_->warnings;
}
void VelodyneDecoder::add_warning(std::string warning) {
  impl_->warnings.push_back(std::move(warning));
}

PacketStatus VelodyneDecoder::feed(std::span<const std::uint8_t> payload,
                                   std::int64_t receive_time_ns, FrameSink& sink) noexcept {
  Impl& d = *impl_;
  PacketStatus status;
  if (payload.size() == kPositionPacketSize) {
    // A position packet without GPS attached carries a timestamp and no sentence: it is still a
    // valid auxiliary packet. Only an impossible stamp or PPS byte makes it malformed.
    const std::uint32_t ts_us = detail::load_u32(payload.data() + 198);
    if (ts_us >= kHourUs || payload[202] > 3) {
      status = PacketStatus::kMalformed;
    } else {
      if (auto fix = parse_position_packet(payload)) d.last_position = *fix;
      ++d.positions;
      status = PacketStatus::kAuxiliary;
    }
  } else if (payload.size() != kDataPacketSize) {
    status = PacketStatus::kWrongSize;
    ++d.rejected_since_decoded;
  } else {
    status = d.accept(Packet(payload.data(), kDataPacketSize), receive_time_ns, sink);
    if (status == PacketStatus::kMalformed) {
      ++d.rejected_since_decoded;
    }
  }
  d.stats.count(status);
  return status;
}

void VelodyneDecoder::poll(std::int64_t now_ns, FrameSink& sink) noexcept {
  Impl& d = *impl_;
  if (d.started && now_ns - d.last_arrival_ns > d.gap_timeout_ns) d.end_stream(sink);
}

void VelodyneDecoder::flush(FrameSink& sink) noexcept { impl_->end_stream(sink); }

std::optional<double> estimate_rpm(std::span<const std::uint8_t> data_packet, Model model,
                                   ReturnMode mode) noexcept {
  if (data_packet.size() != kDataPacketSize) return std::nullopt;
  const detail::PacketLayout layout = detail::make_layout(model, mode);
  if (layout.rate_dt_us <= 0.0) return std::nullopt;
  const Packet p(data_packet.data(), kDataPacketSize);
  const std::int64_t d =
      detail::forward_cdeg(block_azimuth(p, layout.rate_first), block_azimuth(p, layout.rate_last));
  const double rpm = static_cast<double>(d) * 0.01 / layout.rate_dt_us * 1e6 / 6.0;
  if (!(rpm >= 60.0 && rpm <= 1500.0)) return std::nullopt;
  return std::round(rpm);
}

std::uint32_t default_columns(Model model, double rpm, double cycle_us) noexcept {
  return detail::columns_for(cycle_us > 0.0 ? cycle_us : firing_cycle_us(model), rpm);
}

std::optional<StreamEstimate> estimate_stream(
    std::span<const std::span<const std::uint8_t>> data_packets, Model model,
    ReturnMode mode) noexcept {
  auto usable = [&](std::span<const std::uint8_t> p) {
    return p.size() == kDataPacketSize && detect_return_mode(p, model) == mode;
  };
  auto dt_of = [](std::span<const std::uint8_t> a, std::span<const std::uint8_t> b) {
    std::int64_t dt =
        static_cast<std::int64_t>(packet_timestamp_us(Packet(b.data(), kDataPacketSize))) -
        static_cast<std::int64_t>(packet_timestamp_us(Packet(a.data(), kDataPacketSize)));
    if (dt < -1'800'000'000LL) dt += static_cast<std::int64_t>(kHourUs);  // hour rollover
    if (dt > 1'800'000'000LL) dt -= static_cast<std::int64_t>(kHourUs);
    return dt;
  };
  // In timestamp order: packets reordered on the way would otherwise look like gaps and
  // backward steps (a fixed number of them, so that this allocates nothing).
  constexpr std::size_t kMaxPackets = 256;
  std::array<const std::span<const std::uint8_t>*, kMaxPackets> sorted{};
  std::size_t n = 0;
  for (const auto& p : data_packets) {
    if (n == kMaxPackets) break;
    if (usable(p)) sorted[n++] = &p;
  }
  if (n < 2) return std::nullopt;
  const std::span<const std::uint8_t> origin = *sorted[0];
  std::stable_sort(sorted.begin(), sorted.begin() + static_cast<std::ptrdiff_t>(n),
                   [&](const auto* a, const auto* b) {
                     return dt_of(origin, *a) < dt_of(origin, *b);
                   });
  // Smallest spacing first, to recognise gaps.
  double min_dt = std::numeric_limits<double>::max();
  for (std::size_t i = 1; i < n; ++i) {
    const std::int64_t dt = dt_of(*sorted[i - 1], *sorted[i]);
    if (dt > 0) min_dt = std::min(min_dt, static_cast<double>(dt));
  }
  if (min_dt == std::numeric_limits<double>::max()) return std::nullopt;
  double sum_dt = 0.0;
  double sum_az = 0.0;
  int pairs = 0;
  for (std::size_t i = 1; i < n; ++i) {
    const std::span<const std::uint8_t> prev = *sorted[i - 1];
    const std::span<const std::uint8_t> p = *sorted[i];
    const std::int64_t dt = dt_of(prev, p);
    if (dt > 0 && static_cast<double>(dt) <= 1.5 * min_dt) {
      sum_dt += static_cast<double>(dt);
      sum_az += 0.01 * static_cast<double>(detail::forward_cdeg(
                           block_azimuth(Packet(prev.data(), kDataPacketSize), 0),
                           block_azimuth(Packet(p.data(), kDataPacketSize), 0)));
      ++pairs;
    }
  }
  if (pairs == 0 || !(sum_dt > 0.0)) return std::nullopt;
  StreamEstimate e;
  e.rpm = std::round(sum_az / sum_dt * 1e6 / 6.0);
  e.packet_spacing_us = sum_dt / pairs;
  if (!(e.rpm >= 60.0 && e.rpm <= 1500.0)) return std::nullopt;
  return e;
}

std::unique_ptr<VelodyneDecoder> make_decoder(
    const DecoderConfig& config,
    std::span<const std::span<const std::uint8_t>> first_data_packets) {
  const std::span<const std::uint8_t>* first = nullptr;
  for (const auto& p : first_data_packets) {
    if (p.size() == kDataPacketSize) {
      first = &p;
      break;
    }
  }
  if (first == nullptr) throw std::runtime_error("velodyne: no 1206-byte data packet given");
  if (config.rpm && config.firing_cycle_us) return make_decoder(config, *first);
  const std::optional<Model> detected = detect_model(*first);
  const std::optional<Model> model = config.model ? config.model : detected;
  std::optional<ReturnMode> mode;
  if (model) mode = detect_return_mode(*first, *model);
  DecoderConfig c = config;
  std::string note;
  if (model && mode) {
    if (const auto est = estimate_stream(first_data_packets, *model, *mode)) {
      if (!c.rpm) c.rpm = est->rpm;
      const double nominal = firing_cycle_us(*model) * cycles_per_packet(*model, *mode);
      const double ratio = est->packet_spacing_us / nominal;
      if (!c.firing_cycle_us && (ratio > 1.02 || ratio < 0.98) && ratio < 1.2 && ratio > 0.8) {
        c.firing_cycle_us = est->packet_spacing_us / cycles_per_packet(*model, *mode);
        note = "packet spacing " + std::to_string(est->packet_spacing_us) + " us differs from " +
               model_name(*model) + "'s nominal " + std::to_string(nominal) +
               " us: using a firing cycle of " + std::to_string(*c.firing_cycle_us) + " us";
      }
    }
  }
  auto decoder = make_decoder(c, *first);
  if (!note.empty()) decoder->add_warning(note);
  return decoder;
}

std::unique_ptr<VelodyneDecoder> make_decoder(const DecoderConfig& config,
                                              std::span<const std::uint8_t> first_data_packet) {
  if (first_data_packet.size() != kDataPacketSize) {
    throw std::runtime_error("velodyne: first packet has " +
                             std::to_string(first_data_packet.size()) +
                             " bytes, a data packet has 1206");
  }
  const std::optional<Model> detected = detect_model(first_data_packet);
  if (!config.model && !detected) {
    throw std::runtime_error("velodyne: unknown model (product byte 0x" + [&] {
      const char* hex = "0123456789abcdef";
      const std::uint8_t b = first_data_packet[kProductOffset];
      return std::string{hex[b >> 4], hex[b & 15]};
    }() + ", block flags not a known pattern); set DecoderConfig::model");
  }
  const Model model = config.model.value_or(*detected);
  std::vector<std::string> warnings;
  if (config.model && detected && *detected != *config.model &&
      !(requires_calibration(*detected) && requires_calibration(*config.model))) {
    warnings.push_back(std::string("configured model ") + model_name(*config.model) +
                       " contradicts the packets, which look like " + model_name(*detected));
  }
  if (config.model && !detected) {
    warnings.push_back(std::string("configured model ") + model_name(*config.model) +
                       ": the first packet matches no known model");
  }
  if (requires_calibration(model) && config.calibration.empty()) {
    throw std::runtime_error(std::string("velodyne: ") + model_name(model) +
                             " needs its per-unit calibration (DecoderConfig::calibration)");
  }
  const std::optional<ReturnMode> mode = detect_return_mode(first_data_packet, model);
  if (!mode) {
    throw std::runtime_error("velodyne: unknown return mode byte in the first packet");
  }
  double rpm = 600.0;
  if (config.rpm) {
    rpm = *config.rpm;
  } else if (const auto est = estimate_rpm(first_data_packet, model, *mode)) {
    rpm = *est;
  } else {
    warnings.push_back("rpm could not be estimated from the first packet; using 600");
  }
  const std::uint8_t product = requires_calibration(model) ? 0 : first_data_packet[kProductOffset];
  auto decoder = std::make_unique<VelodyneDecoder>(config, model, *mode, rpm, product);
  for (std::string& w : warnings) decoder->add_warning(std::move(w));
  return decoder;
}

}  // namespace ldn::drivers::velodyne
