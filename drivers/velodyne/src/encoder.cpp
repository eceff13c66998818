#include "ldn/drivers/velodyne/encoder.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <stdexcept>
#include <string>

#include "laser_geometry.hpp"
#include "layout.hpp"

namespace ldn::drivers::velodyne {
namespace {

constexpr std::int64_t kHourUs = 3'600'000'000LL;

}  // namespace

struct Encoder::Impl {
  EncoderConfig config;
  Calibration calibration;
  std::vector<detail::LaserGeometry> lasers;
  detail::PacketLayout layout;
  double unit_m = 0.002;
  double nominal_rate = 0.0;
  std::uint32_t cols = 0;
  std::uint32_t layers = 1;
  double cut_cdeg = 0.0;
  double min_rot_deg = 0.0;
  double max_rot_deg = 0.0;
  std::uint8_t product = 0;

  // Stream state: the next packet to emit.
  std::uint64_t packet_index = 0;
  std::int64_t start_us = 0;
  double start_az_deg = 0.0;  ///< unquantised azimuth of packet 0's first block
  bool have_prev = false;
  std::uint16_t prev_az0 = 0;
  std::int64_t prev_u0 = 0;
  std::int64_t next_rotation = 0;  ///< rotation index encode_frames() fills next

  /// Writes header fields of packet `packet_index` (flags, azimuths, timestamp, bytes 1204-5)
  /// and returns the unwrapped first-block azimuth, as the decoder will compute it.
  std::int64_t begin_packet(EncodedPacket& out, double& rate) {
    const double t_us = static_cast<double>(packet_index) * layout.packet_us;
    const double az_start = start_az_deg + nominal_rate * t_us;
    std::uint8_t* p = out.bytes.data();
    for (std::size_t b = 0; b < kBlocksPerPacket; ++b) {
      const detail::BlockLayout& bl = layout.blocks[b];
      std::uint8_t* block = p + b * kBlockSize;
      if (!bl.used) {
        std::fill(block, block + kBlockSize, std::uint8_t{0});
        continue;
      }
      const double az = az_start + nominal_rate * layout.cycle_us * bl.cycle;
      auto cdeg = static_cast<std::int64_t>(std::llround(az * 100.0)) % 36000;
      if (cdeg < 0) cdeg += 36000;
      detail::store_u16(block, bl.flag);
      detail::store_u16(block + 2, static_cast<std::uint16_t>(cdeg));
    }
    const std::int64_t abs_us = start_us + static_cast<std::int64_t>(std::llround(t_us));
    std::int64_t hour_us = abs_us % kHourUs;
    if (hour_us < 0) hour_us += kHourUs;
    detail::store_u32(p + kTimestampOffset, static_cast<std::uint32_t>(hour_us));
    if (requires_calibration(config.model)) {
      p[kReturnModeOffset] = 0;  // HDL-64E: status type/value bytes, not a return/product id
      p[kProductOffset] = 0;
    } else {
      p[kReturnModeOffset] = return_mode_byte(config.return_mode);
      p[kProductOffset] = product;
    }
    out.time_ns = abs_us * 1000;
    const std::span<const std::uint8_t, kDataPacketSize> view(out.bytes);
    rate = detail::packet_rate(view, layout, nominal_rate);
    const std::uint16_t az0 = block_azimuth(view, 0);
    std::int64_t u0 = az0;
    if (have_prev) {
      const std::int64_t d = detail::forward_cdeg(prev_az0, az0);
      const double expected = nominal_rate * layout.packet_us * 100.0;
      std::int64_t extra =
          static_cast<std::int64_t>(std::llround((expected - static_cast<double>(d)) / 36000.0));
      if (extra < 0) extra = 0;
      u0 = prev_u0 + d + 36000 * extra;
    }
    have_prev = true;
    prev_az0 = az0;
    prev_u0 = u0;
    ++packet_index;
    return u0;
  }

  std::uint16_t raw_distance(float range, const detail::LaserGeometry& g) const noexcept {
    if (!(range > 0.0f)) return 0;
    const double raw = (static_cast<double>(range) - g.dist_correction_m) / unit_m;
    return static_cast<std::uint16_t>(std::clamp<long long>(std::llround(raw), 1, 65535));
  }

  std::uint8_t raw_intensity(float value, std::uint16_t raw_dist,
                             const detail::LaserGeometry& g) const noexcept {
    if (!g.intensity_correction) {
      return static_cast<std::uint8_t>(std::clamp<long>(std::lround(value), 0, 255));
    }
    // Invert the focal correction: pick the raw byte that decodes closest to `value`.
    const float offset = detail::focal_term(raw_dist, g);
    long guess = std::clamp<long>(std::lround(value - offset), 0, 255);
    if (detail::intensity_of(static_cast<std::uint8_t>(guess), raw_dist, g) == value)
      return static_cast<std::uint8_t>(guess);
    float best_err = std::numeric_limits<float>::max();
    for (int r = 0; r < 256; ++r) {
      const float err =
          std::abs(detail::intensity_of(static_cast<std::uint8_t>(r), raw_dist, g) - value);
      if (err < best_err) {
        best_err = err;
        guess = r;
      }
    }
    return static_cast<std::uint8_t>(guess);
  }
};

Encoder::Encoder(const EncoderConfig& config) : impl_(std::make_unique<Impl>()) {
  Impl& e = *impl_;
  e.config = config;
  if (!(config.rpm > 0.0 && config.rpm <= 1500.0)) {
    throw std::runtime_error("velodyne encoder: rpm " + std::to_string(config.rpm) +
                             " out of range (0, 1500]");
  }
  e.calibration = config.calibration.lasers.empty() ? default_calibration(config.model)
                                                    : config.calibration;
  validate_calibration(e.calibration, config.model);
  e.lasers = detail::make_laser_geometry(e.calibration);
  e.layout =
      detail::make_layout(config.model, config.return_mode, config.firing_cycle_us.value_or(0.0));
  e.unit_m = distance_resolution_m(config.model);
  e.nominal_rate = detail::deg_per_us(config.rpm);
  e.cols = config.columns.value_or(detail::columns_for(e.layout.cycle_us, config.rpm));
  if (e.cols == 0) throw std::runtime_error("velodyne encoder: zero columns");
  e.layers = config.return_mode == ReturnMode::kDual ? 2 : 1;
  double cut = std::fmod(config.cut_angle_deg, 360.0);
  if (cut < 0) cut += 360.0;
  e.cut_cdeg = cut * 100.0;
  for (const detail::LaserGeometry& g : e.lasers) {
    e.min_rot_deg = std::min(e.min_rot_deg, g.rot_deg);
    e.max_rot_deg = std::max(e.max_rot_deg, g.rot_deg);
  }
  e.product = config.product_byte != 0 ? config.product_byte : product_id(config.model);
  e.start_us = config.start_time_ns / 1000;
  // Default start: 1° before every laser reaches the cut angle, so rotation 0 is whole.
  double start = config.start_azimuth_deg.value_or(cut + e.min_rot_deg - 1.0);
  start = std::fmod(start, 360.0);
  if (start < 0) start += 360.0;
  e.start_az_deg = start;
  // Rotation index (decoder numbering) of the first rotation that starts inside the stream.
  auto first_cdeg = static_cast<std::int64_t>(std::llround(start * 100.0)) % 36000;
  const double first_v_hi = (static_cast<double>(first_cdeg) - e.cut_cdeg) * 0.01 - e.min_rot_deg;
  e.next_rotation = static_cast<std::int64_t>(std::ceil(first_v_hi / 360.0));
}

Encoder::~Encoder() = default;

core::RangeImageGeometry Encoder::geometry() const noexcept {
  return {laser_count(impl_->config.model), impl_->cols, impl_->layers};
}

std::uint32_t Encoder::row_of_laser(std::uint32_t laser_id) const noexcept {
  return laser_id < impl_->lasers.size() ? impl_->lasers[laser_id].row : 0;
}

DecoderConfig Encoder::decoder_config() const {
  DecoderConfig c;
  c.model = impl_->config.model;
  c.rpm = impl_->config.rpm;
  c.cut_angle_deg = impl_->config.cut_angle_deg;
  c.columns = impl_->cols;
  c.firing_cycle_us = impl_->config.firing_cycle_us;
  return c;
}

std::vector<EncodedPacket> Encoder::encode_frames(std::span<const core::RangeImage> frames) {
  Impl& e = *impl_;
  const core::RangeImageGeometry g = geometry();
  for (const core::RangeImage& f : frames) {
    if (f.rows() != g.rows || f.cols() != g.cols || f.layers() == 0 || f.layers() > 2) {
      throw std::runtime_error("velodyne encoder: frame geometry " + std::to_string(f.rows()) +
                               "x" + std::to_string(f.cols()) + "x" + std::to_string(f.layers()) +
                               " does not match the grid " + std::to_string(g.rows) + "x" +
                               std::to_string(g.cols));
    }
  }
  std::vector<EncodedPacket> out;
  const std::int64_t rot0 = e.next_rotation;
  const std::int64_t rot_end = rot0 + static_cast<std::int64_t>(frames.size());  // exclusive
  const bool dual = e.config.return_mode == ReturnMode::kDual;
  // The decoder's pixel occupancy, mirrored (0 empty, 1 own column, 2 displaced from the
  // previous column), so that each firing reads the pixel the decoder will write it to.
  std::vector<std::vector<std::uint8_t>> occupancy;
  for (const core::RangeImage& f : frames) occupancy.emplace_back(f.range_m.size(), 0);
  struct Target {
    std::size_t pixel;
    bool displaced;
    bool ok;
  };
  auto place = [&](std::size_t k, std::uint32_t layer, std::uint32_t row,
                   std::uint32_t col) -> Target {
    const core::RangeImage& img = frames[k];
    const std::vector<std::uint8_t>& occ = occupancy[k];
    const std::size_t p = img.index(layer, row, col);
    if (occ[p] != 1) return {p, false, true};
    if (col + 1 >= e.cols) return {p, false, false};
    const std::size_t p2 = img.index(layer, row, col + 1);
    if (occ[p2] != 0) return {p2, true, false};
    return {p2, true, true};
  };
  for (;;) {
    EncodedPacket pkt;
    double rate = 0.0;
    const std::int64_t u0 = e.begin_packet(pkt, rate);
    const std::span<const std::uint8_t, kDataPacketSize> view(pkt.bytes);
    const std::uint16_t az0 = block_azimuth(view, 0);
    const double first_v_lo = (static_cast<double>(u0) - e.cut_cdeg) * 0.01 - e.max_rot_deg;
    // Where each strongest echo went, for a last-echo block that comes after it (HDL-64E).
    std::array<std::array<Target, kChannelsPerBlock>, kBlocksPerPacket> strongest_at{};
    for (std::size_t b = 0; b < kBlocksPerPacket; ++b) {
      const detail::BlockLayout& bl = e.layout.blocks[b];
      if (!bl.used) continue;
      const std::int64_t u_b = u0 + detail::forward_cdeg(az0, block_azimuth(view, b));
      std::uint8_t* block = pkt.bytes.data() + b * kBlockSize + 4;
      for (std::size_t c = 0; c < kChannelsPerBlock; ++c) {
        const std::uint16_t laser = e.layout.laser[b][c];
        const detail::LaserGeometry& lg = e.lasers[laser];
        const double v =
            detail::firing_v_deg(u_b, e.cut_cdeg, rate, e.layout.dt_us[b][c], lg.rot_deg);
        const detail::GridPosition gp = detail::grid_position(v, e.cols);
        std::uint16_t raw = 0;
        std::uint8_t inten = 0;
        const std::int64_t k64 = gp.rotation - rot0;
        if (k64 >= 0 && k64 < static_cast<std::int64_t>(frames.size())) {
          const auto k = static_cast<std::size_t>(k64);
          const core::RangeImage& img = frames[k];
          const bool two_layers = dual && img.layers() == 2;
          // The strongest echo's pixel (layer 0) decides whether the pair is one echo.
          const bool partner_done = bl.partner >= 0 && static_cast<std::size_t>(bl.partner) < b;
          const Target t0 = (dual && bl.ret == 1 && partner_done)
                                ? strongest_at[static_cast<std::size_t>(bl.partner)][c]
                                : place(k, 0, lg.row, gp.col);
          if (bl.ret == 0) strongest_at[b][c] = t0;
          const bool both = t0.ok && img.range_m[t0.pixel] > 0.0f &&
                            (!two_layers || img.return_type[t0.pixel] == core::ReturnType::kBoth);
          Target t = t0;
          std::uint32_t layer = 0;
          if (dual && bl.ret == 1 && two_layers && !both) {
            t = place(k, 1, lg.row, gp.col);
            layer = 1;
          }
          if (t.ok && img.range_m[t.pixel] > 0.0f) {
            raw = e.raw_distance(img.range_m[t.pixel], lg);
            inten = e.raw_intensity(img.intensity[t.pixel], raw, lg);
            // The decoder writes layer 0 from the strongest block and layer 1 from the last
            // block unless the pair is identical; mirror exactly those writes.
            const bool writes = !dual || bl.ret == 0 || (layer == 1);
            if (writes) occupancy[k][t.pixel] = t.displaced ? 2 : 1;
          }
        }
        detail::store_u16(block + c * 3, raw);
        block[c * 3 + 2] = inten;
      }
    }
    out.push_back(pkt);
    // Stop after the first packet that starts past the last rotation: it makes the decoder
    // release that rotation by the cut angle, as a live sensor would.
    if (first_v_lo >= 360.0 * static_cast<double>(rot_end)) break;
    if (out.size() > 10'000'000) break;  // a guard against a runaway loop on bad input
  }
  e.next_rotation = rot_end + 1;
  return out;
}

std::vector<EncodedPacket> Encoder::encode_firings(const RawFirings& firings) {
  Impl& e = *impl_;
  const std::size_t n_lasers = e.lasers.size();
  const std::size_t need = static_cast<std::size_t>(firings.cycles) * n_lasers;
  const bool dual = e.config.return_mode == ReturnMode::kDual;
  if (firings.distance.size() != need || firings.intensity.size() != need ||
      (dual && (firings.last_distance.size() != need || firings.last_intensity.size() != need))) {
    throw std::runtime_error("velodyne encoder: raw firing table must hold cycles x " +
                             std::to_string(n_lasers) + " entries per array");
  }
  std::vector<EncodedPacket> out;
  const std::uint32_t per_packet = e.layout.cycles;
  for (std::uint32_t first = 0; first < firings.cycles; first += per_packet) {
    EncodedPacket pkt;
    double rate = 0.0;
    (void)e.begin_packet(pkt, rate);
    for (std::size_t b = 0; b < kBlocksPerPacket; ++b) {
      const detail::BlockLayout& bl = e.layout.blocks[b];
      if (!bl.used) continue;
      std::uint8_t* block = pkt.bytes.data() + b * kBlockSize + 4;
      for (std::size_t c = 0; c < kChannelsPerBlock; ++c) {
        const std::uint16_t laser = e.layout.laser[b][c];
        const std::uint32_t cycle = first + e.layout.cycle[b][c];
        std::uint16_t raw = 0;
        std::uint8_t inten = 0;
        if (cycle < firings.cycles) {
          const std::size_t i = static_cast<std::size_t>(cycle) * n_lasers + laser;
          const bool last = dual && bl.ret == 1;
          raw = last ? firings.last_distance[i] : firings.distance[i];
          inten = last ? firings.last_intensity[i] : firings.intensity[i];
        }
        detail::store_u16(block + c * 3, raw);
        block[c * 3 + 2] = inten;
      }
    }
    out.push_back(pkt);
  }
  return out;
}

}  // namespace ldn::drivers::velodyne
