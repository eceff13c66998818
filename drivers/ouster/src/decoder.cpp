#include "ldn/drivers/ouster/decoder.hpp"

#include <algorithm>
#include <cmath>
#include <cstring>
#include <limits>
#include <numbers>
#include <stdexcept>
#include <string>

namespace ldn::drivers::ouster {
namespace {

constexpr double kRangeUnit = 0.001;  // metres per mm

// 4x4 row-major product a * b.
std::array<double, 16> multiply(const std::array<double, 16>& a, const std::array<double, 16>& b) {
  std::array<double, 16> out{};
  for (int r = 0; r < 4; ++r) {
    for (int c = 0; c < 4; ++c) {
      double s = 0.0;
      for (int k = 0; k < 4; ++k) s += a[r * 4 + k] * b[k * 4 + c];
      out[r * 4 + c] = s;
    }
  }
  return out;
}

}  // namespace

XyzLut make_xyz_lut(const SensorMetadata& m) {
  const std::size_t w = m.columns_per_frame;
  const std::size_t h = m.pixels_per_column;
  if (w == 0 || h == 0 || m.beam_altitude_angles.size() != h || m.beam_azimuth_angles.size() != h) {
    throw std::invalid_argument("ouster: XYZ LUT needs one altitude and azimuth angle per beam");
  }
  const auto& b = m.beam_to_lidar_transform;
  const double b03 = b[3];
  const double b23 = b[11];
  const double n = (b23 != 0.0) ? std::sqrt(b03 * b03 + b23 * b23) : b03;

  // The extrinsic goes after lidar_to_sensor; its translation is in metres, the rest in mm.
  auto ext = m.extrinsic;
  ext[3] /= kRangeUnit;
  ext[7] /= kRangeUnit;
  ext[11] /= kRangeUnit;
  const auto t = multiply(ext, m.lidar_to_sensor_transform);

  XyzLut lut;
  lut.rows = static_cast<std::uint32_t>(h);
  lut.cols = static_cast<std::uint32_t>(w);
  lut.entries.assign(w * h, XyzEntry{});
  const double azimuth_step = 2.0 * std::numbers::pi / static_cast<double>(w);
  for (std::size_t beam = 0; beam < h; ++beam) {
    const double theta_a = -m.beam_azimuth_angles[beam] * std::numbers::pi / 180.0;
    const double phi = m.beam_altitude_angles[beam] * std::numbers::pi / 180.0;
    for (std::size_t col = 0; col < w; ++col) {
      const double theta_e = 2.0 * std::numbers::pi - static_cast<double>(col) * azimuth_step;
      const double dx = std::cos(theta_e + theta_a) * std::cos(phi);
      const double dy = std::sin(theta_e + theta_a) * std::cos(phi);
      const double dz = std::sin(phi);
      const double ox = std::cos(theta_e) * b03 - dx * n;
      const double oy = std::sin(theta_e) * b03 - dy * n;
      const double oz = -dz * n + b23;
      XyzEntry& e = lut.entries[beam * w + col];
      e.dx = static_cast<float>((t[0] * dx + t[1] * dy + t[2] * dz) * kRangeUnit);
      e.dy = static_cast<float>((t[4] * dx + t[5] * dy + t[6] * dz) * kRangeUnit);
      e.dz = static_cast<float>((t[8] * dx + t[9] * dy + t[10] * dz) * kRangeUnit);
      e.ox = static_cast<float>((t[0] * ox + t[1] * oy + t[2] * oz + t[3]) * kRangeUnit);
      e.oy = static_cast<float>((t[4] * ox + t[5] * oy + t[6] * oz + t[7]) * kRangeUnit);
      e.oz = static_cast<float>((t[8] * ox + t[9] * oy + t[10] * oz + t[11]) * kRangeUnit);
    }
  }
  return lut;
}

OusterDecoder::OusterDecoder(const SensorMetadata& metadata, const DecoderConfig& config)
    : metadata_(metadata), config_(config), format_(metadata) {
  width_ = metadata_.columns_per_frame;
  const std::uint32_t h = metadata_.pixels_per_column;
  if (metadata_.pixel_shift_by_row.size() != h) {
    throw std::invalid_argument("ouster: pixel_shift_by_row must have one entry per beam");
  }
  lut_ = make_xyz_lut(metadata_);
  row_of_beam_ = beam_rows(metadata_);
  shift_of_beam_.resize(h);
  const auto w = static_cast<long>(width_);
  for (std::uint32_t b = 0; b < h; ++b) {
    shift_of_beam_[b] = static_cast<std::uint32_t>(((metadata_.pixel_shift_by_row[b] % w) + w) % w);
  }
  col_ptr_.assign(format_.columns_per_packet, nullptr);
  col_mid_.assign(format_.columns_per_packet, 0);
  col_offset_ns_.assign(format_.columns_per_packet, 0);
  layers_ = (format_.returns == 2 && config_.keep_second_return) ? 2 : 1;
  packets_per_frame_ = metadata_.packets_per_frame();
  packet_slots_ = (width_ + format_.columns_per_packet - 1) / format_.columns_per_packet;
  imu_size_ = imu_packet_size(metadata_);
  if (metadata_.zone_monitoring_enabled && !format_.legacy) {
    zone_size_ = 32 + 8 + 32 + 36 * 16 + 32;
  }

  frame_.allocate({h, width_, layers_});
  stagger_ts_.assign(width_, 0);
  measurement_offset_ns_.assign(width_, 0);
  packet_seen_.assign(packet_slots_, 0);
  released_seen_.assign(packet_slots_, 0);

  cache_.configure(config_.cache_size, format_.packet_size);
  restart_candidates_.configure(kRestartPackets, format_.packet_size);
  replay_packet_.assign(format_.packet_size, 0);

  info_.vendor = "ouster";
  info_.model = metadata_.prod_line;
  info_.profile = std::string(profile_name(metadata_.udp_profile_lidar));
  info_.return_mode = layers_ == 2 ? "dual" : (format_.returns == 2 ? "first" : "single");
  info_.frame_rate_hz = metadata_.fps;
  info_.rpm = metadata_.fps * 60.0;
  info_.packets_per_frame = packets_per_frame_;
  info_.geometry = frame_.geometry();
  info_.row_elevation_rad.assign(h, 0.0f);
  for (std::uint32_t b = 0; b < h; ++b) {
    info_.row_elevation_rad[row_of_beam_[b]] =
        static_cast<float>(metadata_.beam_altitude_angles[b] * std::numbers::pi / 180.0);
  }
}

std::int64_t OusterDecoder::frame_id_difference(std::uint32_t a, std::uint32_t b) const noexcept {
  if (format_.max_frame_id == 0xFFFFu) {
    return static_cast<std::int16_t>(static_cast<std::uint16_t>(a - b));
  }
  return static_cast<std::int32_t>(a - b);
}

PacketStatus OusterDecoder::feed(std::span<const std::uint8_t> payload,
                                 std::int64_t receive_time_ns, FrameSink& sink) noexcept {
  PacketStatus status = PacketStatus::kWrongSize;
  if (format_.packet_size != 0 && payload.size() == format_.packet_size) {
    status = process(payload.data(), receive_time_ns, sink);
  } else if ((imu_size_ != 0 && payload.size() == imu_size_) ||
             (zone_size_ != 0 && payload.size() == zone_size_)) {
    status = PacketStatus::kAuxiliary;
  }
  if (open_ && (status == PacketStatus::kWrongSize || status == PacketStatus::kMalformed)) {
    ++rejected_in_frame_;
  }
  stats_.count(status);
  return status;
}

PacketStatus OusterDecoder::process(const std::uint8_t* packet, std::int64_t t,
                                    FrameSink& sink) noexcept {
  if (!format_.legacy && config_.check_serial && metadata_.serial != 0 &&
      format_.prod_sn.get(packet) != metadata_.serial) {
    return PacketStatus::kForeign;
  }
  // Column 0 decides which slot of the rotation this packet fills.
  const auto m0 =
      static_cast<std::uint32_t>(format_.col_measurement_id.get(format_.column(packet, 0)));
  if (m0 >= width_) {
    ++bad_columns_;
    return PacketStatus::kMalformed;
  }
  if (!column_times_plausible(packet)) return PacketStatus::kMalformed;
  const auto fid = static_cast<std::uint32_t>(format_.frame_id.get(packet));
  const auto init = static_cast<std::uint32_t>(format_.legacy ? 0 : format_.init_id.get(packet));

  if (have_init_id_ && init != init_id_) {
    // Sensor reconfigured or restarted: its frame ids start over, so nothing queued still applies.
    start_over(sink);
  }
  init_id_ = init;
  have_init_id_ = true;

  const bool behind_open = open_ && frame_id_difference(fid, frame_id_) < 0;
  const bool behind_released = !open_ && have_last_released_ &&
                               frame_id_difference(fid, last_released_) <= 0;
  if (behind_open || behind_released) return behind(packet, fid, t, sink);
  if (!replaying_restart_) {
    restart_.reset();
    restart_candidates_.clear();
  }

  if (open_ && fid != frame_id_) {
    if (config_.cache_size == 0) {
      release(sink);
    } else {
      cache_.push(packet, fid, t);
      if (cache_.full()) {
        // The vendor gives up on the current frame once the queue is full.
        release(sink);
        drain_cache(sink);
      }
      return PacketStatus::kOk;
    }
  }
  if (!open_) start_frame(fid, init, t);
  last_receive_ns_ = t;
  const PacketStatus status = decode_into_frame(packet);
  if (status == PacketStatus::kOk && frame_packets_ >= packets_per_frame_) {
    release(sink);
    drain_cache(sink);
  }
  return status;
}

void OusterDecoder::start_over(FrameSink& sink) noexcept {
  release(sink);
  stats_.packets_stale += cache_.clear();
  have_last_released_ = false;
  have_last_start_ = false;
  ++stats_.stream_restarts;
}

std::int64_t OusterDecoder::earliest_column_time(const std::uint8_t* packet) const noexcept {
  std::int64_t earliest = -1;
  for (std::uint32_t i = 0; i < format_.columns_per_packet; ++i) {
    const std::uint8_t* col = format_.column(packet, i);
    if (format_.col_measurement_id.get(col) >= width_ || (format_.col_status.get(col) & 1u) == 0) {
      continue;
    }
    const auto ts = static_cast<std::int64_t>(format_.col_timestamp.get(col));  // plausible
    if (earliest < 0 || ts < earliest) earliest = ts;
  }
  return earliest;
}

PacketStatus OusterDecoder::behind(const std::uint8_t* packet, std::uint32_t fid, std::int64_t t,
                                   FrameSink& sink) noexcept {
  // A packet of a frame already released or passed: late, or the sensor started over with the
  // same init_id (a replayed capture, a legacy profile that has none) and its frame ids went
  // back. A late packet fills a slot its frame missed, and was fired after the last frame
  // released began; a stream that started over repeats what was decoded, or fires before it.
  const std::int64_t fired = earliest_column_time(packet);
  const std::uint32_t slot =
      static_cast<std::uint32_t>(format_.col_measurement_id.get(format_.column(packet, 0))) /
      format_.columns_per_packet;
  const bool repeats_released = have_last_released_ && fid == last_released_ &&
                                released_seen_[slot] != 0;
  const bool fired_before = have_last_start_ && fired >= 0 && fired < last_start_ns_;
  if (!repeats_released && !fired_before) return PacketStatus::kStale;
  if (!restart_.continues(fid, 1)) restart_candidates_.clear();
  const std::uint32_t own_slot = restart_candidates_.push(packet, fid, t);
  if (!restart_.behind(fid, 1)) return PacketStatus::kStale;

  // kRestartPackets packets of the same or adjacent frames, all fired before the last frame:
  // a new stream. Its first packets are decoded (in arrival order); they were answered stale.
  start_over(sink);
  replaying_restart_ = true;
  PacketStatus own = PacketStatus::kOk;
  while (!restart_candidates_.empty()) {
    const std::uint32_t slot = restart_candidates_.oldest([this](std::int64_t a, std::int64_t b) {
      return frame_id_difference(static_cast<std::uint32_t>(a), static_cast<std::uint32_t>(b));
    });
    const std::int64_t received = restart_candidates_.receive_ns(slot);
    std::memcpy(replay_packet_.data(), restart_candidates_.bytes(slot), format_.packet_size);
    restart_candidates_.erase(slot);
    const PacketStatus status = process(replay_packet_.data(), received, sink);
    if (slot == own_slot) {
      own = status;
    } else if (status == PacketStatus::kOk) {
      stats_.recount_stale_as_decoded();
    }
  }
  replaying_restart_ = false;
  return own;
}

bool OusterDecoder::column_times_plausible(const std::uint8_t* packet) const noexcept {
  // Frame times are signed 64-bit nanoseconds, and the columns of one packet lie a fraction of a
  // rotation apart (at most 0.2 s, at 5 Hz). A time beyond either comes from a corrupted packet,
  // and its difference to the other columns' times would overflow.
  constexpr auto kMaxTimeNs = static_cast<std::uint64_t>(std::numeric_limits<std::int64_t>::max());
  constexpr std::uint64_t kMaxSpreadNs = 1'000'000'000;
  std::uint64_t earliest = kMaxTimeNs;
  std::uint64_t latest = 0;
  for (std::uint32_t i = 0; i < format_.columns_per_packet; ++i) {
    const std::uint8_t* col = format_.column(packet, i);
    if (format_.col_measurement_id.get(col) >= width_ || (format_.col_status.get(col) & 1u) == 0) {
      continue;  // not decoded
    }
    const std::uint64_t ts = format_.col_timestamp.get(col);
    if (ts > kMaxTimeNs) return false;
    earliest = std::min(earliest, ts);
    latest = std::max(latest, ts);
  }
  return latest < earliest || latest - earliest <= kMaxSpreadNs;
}

void OusterDecoder::start_frame(std::uint32_t fid, std::uint32_t init,
                                std::int64_t receive_ns) noexcept {
  if (!have_unwrapped_) {
    unwrapped_frame_id_ = fid;
    have_unwrapped_ = true;
  } else {
    const std::int64_t d = frame_id_difference(fid, frame_id_);
    unwrapped_frame_id_ += d > 0 ? static_cast<std::uint64_t>(d) : 1u;
  }
  open_ = true;
  frame_id_ = fid;
  init_id_ = init;
  frame_packets_ = 0;
  first_receive_ns_ = receive_ns;
  have_time_origin_ = false;
}

namespace {

/// A pixel field (range, reflectivity) as the pixel loop reads it: FieldInfo::get_wide with
/// its parts in registers and a 32-bit result (the range and reflectivity fields of every profile
/// in packet_format.cpp have at most 20 bits, upshift included), so the conversion to float is
/// a plain one. kWide false: FieldInfo::get, byte by byte, for formats whose last pixel leaves
/// no 8 bytes to load (PacketFormat::wide_pixel_loads). Calling FieldInfo::get_wide on a
/// local copy instead costs 15 % more instructions in decode_columns (callgrind, OS-1-64 and
/// OS-2-128 captures of bench_decode).
template <bool kWide>
struct PixelField {
  explicit PixelField(const FieldInfo& f) noexcept
      : field(f), offset(f.offset), shift(f.shift), upshift(f.upshift), mask(f.mask()) {}
  [[nodiscard]] std::uint32_t get(const std::uint8_t* px) const noexcept {
    if constexpr (!kWide) {
      return static_cast<std::uint32_t>(field.get(px));
    } else {
      std::uint64_t v = 0;
      std::memcpy(&v, px + offset, sizeof(v));
      if constexpr (std::endian::native == std::endian::big) v = __builtin_bswap64(v);
      return static_cast<std::uint32_t>((v >> shift) & mask) << upshift;
    }
  }
  FieldInfo field;
  std::size_t offset;
  unsigned shift, upshift;
  std::uint64_t mask;
};

}  // namespace

template <bool kWide>
void OusterDecoder::decode_columns(const std::uint8_t* packet) noexcept {
  // Column headers first, then one beam at a time across the packet's columns: image rows and
  // LUT rows are then written and read contiguously instead of one cache line per beam.
  std::uint32_t n = 0;
  for (std::uint32_t i = 0; i < format_.columns_per_packet; ++i) {
    const std::uint8_t* col = format_.column(packet, i);
    const auto mid = static_cast<std::uint32_t>(format_.col_measurement_id.get(col));
    if (mid >= width_) {
      ++bad_columns_;  // the vendor drops out-of-range measurement ids
      continue;
    }
    if ((format_.col_status.get(col) & 1u) == 0) continue;
    if (frame_.column_valid[mid] != 0) continue;  // same measurement twice in one frame
    const auto ts = static_cast<std::int64_t>(format_.col_timestamp.get(col));
    stagger_ts_[mid] = ts;
    frame_.set_column(mid, ts);
    col_ptr_[n] = col;
    col_mid_[n] = mid;
    ++n;
  }
  if (n == 0) return;
  if (!have_time_origin_) {
    time_origin_ns_ = stagger_ts_[col_mid_[0]];
    for (std::uint32_t k = 1; k < n; ++k)
      time_origin_ns_ = std::min(time_origin_ns_, stagger_ts_[col_mid_[k]]);
    have_time_origin_ = true;
  }
  for (std::uint32_t k = 0; k < n; ++k)
    col_offset_ns_[k] = core::clamped_time_offset_ns(stagger_ts_[col_mid_[k]] - time_origin_ns_);

  const std::uint32_t h = format_.pixels_per_column;
  const float min_range = config_.min_range_m;
  const bool single = format_.returns == 1;
  const std::uint32_t width = width_;
  // Everything the pixel loop reads, in locals: its return-type stores are bytes, which may
  // alias any member, so members read inside it would be reloaded after every pixel.
  const std::uint8_t* const* const columns = col_ptr_.data();
  const std::uint32_t* const measurement = col_mid_.data();
  const std::uint32_t* const column_offset_ns = col_offset_ns_.data();
  float* const range_m = frame_.range_m.data();
  float* const x_m = frame_.x_m.data();
  float* const y_m = frame_.y_m.data();
  float* const z_m = frame_.z_m.data();
  float* const intensity = frame_.intensity.data();
  core::ReturnType* const return_type = frame_.return_type.data();
  std::uint32_t* const time_offset_ns = frame_.time_offset_ns.data();
  for (std::uint32_t b = 0; b < h; ++b) {
    const std::uint32_t shift = shift_of_beam_[b];
    const XyzEntry* lut_row = lut_.entries.data() + lut_.index(b, 0);
    const std::size_t pixel_offset = format_.col_header_size + b * format_.channel_data_size;
    for (std::uint32_t l = 0; l < layers_; ++l) {
      const PixelField<kWide> rf(format_.range[l]);
      const PixelField<kWide> ff(format_.reflectivity[l]);
      const core::ReturnType type =
          single ? core::ReturnType::kSingle
                 : (l == 0 ? core::ReturnType::kFirst : core::ReturnType::kSecond);
      const std::size_t row_base = frame_.index(l, row_of_beam_[b], 0);
      for (std::uint32_t k = 0; k < n; ++k) {
        const std::uint8_t* px = columns[k] + pixel_offset;
        const auto raw = static_cast<float>(rf.get(px));
        if (raw == 0.0f) continue;
        const float r = raw * 0.001f;
        if (r < min_range) continue;
        const std::uint32_t mid = measurement[k];
        std::uint32_t dst = mid + shift;
        if (dst >= width) dst -= width;
        const XyzEntry& e = lut_row[mid];
        const auto refl = static_cast<float>(ff.get(px));
        // RangeImage::set_pixel's writes. A miss keeps the empty pixel of clear().
        const std::size_t i = row_base + dst;
        range_m[i] = r;
        x_m[i] = raw * e.dx + e.ox;
        y_m[i] = raw * e.dy + e.oy;
        z_m[i] = raw * e.dz + e.oz;
        intensity[i] = refl;
        return_type[i] = type;
        time_offset_ns[i] = column_offset_ns[k];
      }
    }
  }
}

PacketStatus OusterDecoder::decode_into_frame(const std::uint8_t* packet) noexcept {
  const auto m0 =
      static_cast<std::uint32_t>(format_.col_measurement_id.get(format_.column(packet, 0)));
  const std::uint32_t slot = m0 / format_.columns_per_packet;
  if (packet_seen_[slot] != 0) return PacketStatus::kDuplicate;
  packet_seen_[slot] = 1;
  ++frame_packets_;

  if (format_.wide_pixel_loads) {
    decode_columns<true>(packet);
  } else {
    decode_columns<false>(packet);
  }
  return PacketStatus::kOk;
}

void OusterDecoder::release(FrameSink& sink) noexcept {
  if (!open_) return;
  open_ = false;
  have_last_released_ = true;
  last_released_ = frame_id_;

  std::int64_t start = std::numeric_limits<std::int64_t>::max();
  std::int64_t end = std::numeric_limits<std::int64_t>::min();
  std::uint32_t valid_columns = 0;
  std::uint32_t missing_in_window = 0;
  for (std::uint32_t c = 0; c < width_; ++c) {
    if (frame_.column_valid[c] != 0) {
      ++valid_columns;
      start = std::min(start, stagger_ts_[c]);
      end = std::max(end, stagger_ts_[c]);
    } else if (metadata_.in_window(c)) {
      ++missing_in_window;
    }
  }

  if (packets_per_frame_ > frame_packets_) {
    const std::uint32_t missing = packets_per_frame_ - frame_packets_;
    stats_.packets_lost += missing - std::min(missing, rejected_in_frame_);
  }
  rejected_in_frame_ = 0;
  if (valid_columns == 0) {
    ++stats_.frames_dropped;
  } else {
    // Pixels took their time offsets from the frame's first packet as they were decoded:
    // right unless a packet fired earlier arrived later.
    if (start != time_origin_ns_) rewrite_time_offsets(start);
    auto& fi = frame_.info;
    fi.sensor_id = config_.sensor_id;
    fi.frame_id = unwrapped_frame_id_;
    fi.start_time_ns = start;
    fi.end_time_ns = end;
    fi.receive_time_ns = first_receive_ns_;
    fi.packets_received = frame_packets_;
    fi.packets_expected = packets_per_frame_;
    fi.columns_missing = missing_in_window;
    fi.complete = frame_packets_ >= packets_per_frame_;
    have_last_start_ = true;
    last_start_ns_ = start;
    if (fi.complete) {
      ++stats_.frames_complete;
    } else {
      ++stats_.frames_partial;
    }
    sink.on_frame(frame_);
  }

  if (frame_.geometry() != info_.geometry) {
    // Only when a sink swapped in an image of another shape: a contract breach, repaired here.
    frame_.allocate(info_.geometry);
  } else {
    frame_.clear();
  }
  std::fill(stagger_ts_.begin(), stagger_ts_.end(), 0);
  std::copy(packet_seen_.begin(), packet_seen_.end(), released_seen_.begin());
  std::fill(packet_seen_.begin(), packet_seen_.end(), std::uint8_t{0});
  frame_packets_ = 0;
}

void OusterDecoder::rewrite_time_offsets(std::int64_t start_ns) noexcept {
  // One offset per measurement, then each row's returns take their measurement's (destaggered
  // column c of a beam with shift s is measurement c - s, wrapped), in two contiguous runs.
  for (std::uint32_t m = 0; m < width_; ++m)
    measurement_offset_ns_[m] = core::clamped_time_offset_ns(stagger_ts_[m] - start_ns);
  const std::uint32_t h = format_.pixels_per_column;
  const std::uint32_t* const offset = measurement_offset_ns_.data();
  for (std::uint32_t b = 0; b < h; ++b) {
    const std::uint32_t shift = shift_of_beam_[b];
    for (std::uint32_t l = 0; l < layers_; ++l) {
      const std::size_t base = frame_.index(l, row_of_beam_[b], 0);
      const float* const range = frame_.range_m.data() + base;
      std::uint32_t* const time = frame_.time_offset_ns.data() + base;
      for (std::uint32_t c = shift; c < width_; ++c)
        time[c] = range[c] > 0.0f ? offset[c - shift] : 0u;
      for (std::uint32_t c = 0; c < shift; ++c)
        time[c] = range[c] > 0.0f ? offset[c + width_ - shift] : 0u;
    }
  }
}

void OusterDecoder::drain_cache(FrameSink& sink) noexcept {
  const auto difference = [this](std::int64_t a, std::int64_t b) {
    return frame_id_difference(static_cast<std::uint32_t>(a), static_cast<std::uint32_t>(b));
  };
  while (!cache_.empty()) {
    // Oldest frame first; within a frame, arrival order.
    const std::uint32_t best = cache_.oldest(difference);
    const auto fid = static_cast<std::uint32_t>(cache_.key(best));
    if (open_ && fid != frame_id_) break;
    const std::int64_t t = cache_.receive_ns(best);
    const std::uint8_t* packet = cache_.bytes(best);
    cache_.erase(best);  // the bytes stay valid until the next push, which decoding never does
    if (!open_ && have_last_released_ && frame_id_difference(fid, last_released_) <= 0) {
      ++stats_.packets_stale;
      continue;
    }
    if (!open_) start_frame(fid, init_id_, t);
    last_receive_ns_ = std::max(last_receive_ns_, t);
    if (decode_into_frame(packet) == PacketStatus::kDuplicate) {
      ++stats_.packets_stale;
      continue;
    }
    if (frame_packets_ >= packets_per_frame_) release(sink);
  }
}

void OusterDecoder::poll(std::int64_t now_ns, FrameSink& sink) noexcept {
  if (!open_) return;
  const auto timeout_ns = static_cast<std::int64_t>(config_.gap_timeout_s * 1e9);
  if (now_ns - last_receive_ns_ > timeout_ns) {
    release(sink);
    drain_cache(sink);
  }
}

void OusterDecoder::flush(FrameSink& sink) noexcept {
  // Bounded: every pass empties at least one cache slot.
  for (std::uint32_t pass = 0; pass <= config_.cache_size + 1; ++pass) {
    release(sink);
    if (cache_.empty()) break;
    drain_cache(sink);
  }
}

std::unique_ptr<OusterDecoder> make_decoder(const SensorMetadata& metadata,
                                            const DecoderConfig& config) {
  return std::make_unique<OusterDecoder>(metadata, config);
}

}  // namespace ldn::drivers::ouster
