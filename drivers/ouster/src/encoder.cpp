#include "ldn/drivers/ouster/encoder.hpp"

#include <algorithm>
#include <cmath>
#include <stdexcept>

namespace ldn::drivers::ouster {

Encoder::Encoder(const SensorMetadata& metadata) : metadata_(metadata), format_(metadata) {
  if (format_.packet_size == 0) throw std::invalid_argument("ouster encoder: lidar profile is OFF");
  row_of_beam_ = beam_rows(metadata_);
  const auto w = static_cast<long>(metadata_.columns_per_frame);
  for (int s : metadata_.pixel_shift_by_row) {
    shift_of_beam_.push_back(static_cast<std::uint32_t>(((s % w) + w) % w));
  }
  packets_per_frame_ = metadata_.packets_per_frame();
  const std::uint32_t cpp = metadata_.columns_per_packet;
  const std::uint32_t slots = (metadata_.columns_per_frame + cpp - 1) / cpp;
  const std::uint32_t first = metadata_.column_window[0] / cpp;
  const std::uint32_t last = metadata_.column_window[1] / cpp;
  // Same packet set the decoder expects (SensorMetadata::packets_per_frame), in rotation order.
  if (metadata_.column_window[1] >= metadata_.column_window[0]) {
    for (std::uint32_t p = first; p <= last; ++p) packet_order_.push_back(p);
  } else if (first == last) {
    for (std::uint32_t i = 0; i < slots; ++i) packet_order_.push_back((first + i) % slots);
  } else {
    for (std::uint32_t p = first; p < slots; ++p) packet_order_.push_back(p);
    for (std::uint32_t p = 0; p <= last; ++p) packet_order_.push_back(p);
  }
  packets_per_frame_ = static_cast<std::uint32_t>(packet_order_.size());
}

EncodeHeader Encoder::default_header() const noexcept {
  EncodeHeader h;
  h.init_id = metadata_.init_id.value_or(0);
  h.prod_sn = metadata_.serial;
  return h;
}

bool Encoder::encode(const core::RangeImage& image, const EncodeHeader& header,
                     std::vector<std::uint8_t>& out) const {
  const std::uint32_t w = metadata_.columns_per_frame;
  const std::uint32_t h = metadata_.pixels_per_column;
  if (image.rows() != h || image.cols() != w || image.layers() == 0 ||
      image.layers() > format_.returns) {
    return false;
  }
  const std::size_t base = out.size();
  out.resize(base + packets_per_frame_ * format_.packet_size, 0);

  // Columns without a time get one from the nominal column period, anchored on the frame start.
  const double fps = metadata_.fps > 0 ? metadata_.fps : 10.0;
  const double column_ns = 1e9 / (fps * w);
  const std::int64_t t0 = image.info.start_time_ns;

  const std::uint32_t cpp = format_.columns_per_packet;
  for (std::uint32_t k = 0; k < packets_per_frame_; ++k) {
    std::uint8_t* packet = out.data() + base + k * format_.packet_size;
    if (!format_.legacy) {
      format_.packet_type.set(packet, 1);
      format_.frame_id.set(packet, header.frame_id);
      format_.init_id.set(packet, header.init_id);
      format_.prod_sn.set(packet, header.prod_sn);
    }
    const std::uint32_t slot = packet_order_[k];
    for (std::uint32_t i = 0; i < cpp; ++i) {
      std::uint8_t* col = format_.column(packet, i);
      const std::uint32_t mid = slot * cpp + i;
      // Past the end of the rotation (W not a multiple of cpp): an invalid filler column.
      const std::uint32_t id = std::min(mid, w - 1);
      const bool valid = mid < w && metadata_.in_window(mid) && image.column_valid[mid] != 0;
      const std::int64_t ts = (mid < w && image.column_valid[mid] != 0)
                                  ? image.column_time_ns[mid]
                                  : t0 + static_cast<std::int64_t>(std::llround(column_ns * id));
      format_.col_timestamp.set(col, static_cast<std::uint64_t>(ts));
      format_.col_measurement_id.set(col, id);
      if (format_.legacy) {
        format_.col_frame_id.set(col, header.frame_id);
        format_.col_encoder.set(col, static_cast<std::uint64_t>(id) * 90112u / w);
        format_.col_status.set(col, valid ? 0xFFFFFFFFu : 0u);
      } else {
        format_.col_status.set(col, valid ? 1u : 0u);
      }
      if (!valid) continue;
      for (std::uint32_t b = 0; b < h; ++b) {
        std::uint8_t* px = format_.pixel(col, b);
        std::uint32_t dst = mid + shift_of_beam_[b];
        if (dst >= w) dst -= w;
        for (std::uint32_t l = 0; l < image.layers(); ++l) {
          const std::size_t idx = image.index(l, row_of_beam_[b], dst);
          const float r = image.range_m[idx];
          if (!(r > 0.0f)) continue;
          const FieldInfo& rf = format_.range[l];
          const double unit_mm = static_cast<double>(std::uint64_t{1} << rf.upshift);
          auto raw =
              static_cast<std::uint64_t>(std::llround(static_cast<double>(r) * 1000.0 / unit_mm));
          raw = std::clamp<std::uint64_t>(raw, 1, rf.max_value() >> rf.upshift);
          rf.set(px, raw << rf.upshift);
          const float refl = std::clamp(std::round(image.intensity[idx]), 0.0f, 255.0f);
          format_.reflectivity[l].set(px, static_cast<std::uint64_t>(refl));
        }
      }
    }
  }
  return true;
}

}  // namespace ldn::drivers::ouster
