#pragma once
/// @file frame_collector.hpp
/// @brief A FrameSink that keeps a copy of the frames a decoder releases, optionally only the
/// complete ones of one sensor, or a range of them (a long capture is not held in memory for
/// the few frames wanted). For offline tools and tests: it allocates per frame kept, so it
/// never sits on the real-time path.

#include <cstdint>
#include <limits>
#include <optional>
#include <vector>

#include "ldn/core/range_image.hpp"
#include "ldn/drivers/decoder.hpp"

namespace ldn::drivers {

class FrameCollector final : public FrameSink {
 public:
  void on_frame(core::RangeImage& frame) noexcept override {
    if (complete_only && !frame.info.complete) return;
    if (sensor_id && frame.info.sensor_id != *sensor_id) return;
    const std::uint64_t index = selected++;
    if (index < skip || index - skip >= keep) return;
    frames.push_back(frame);
  }

  std::vector<core::RangeImage> frames;    ///< the frames kept, in release order
  bool complete_only = false;              ///< partial frames are ignored
  std::optional<std::uint32_t> sensor_id;  ///< frames of other sensors are ignored
  std::uint64_t skip = 0;  ///< selected frames passed over before the first one kept
  std::uint64_t keep = std::numeric_limits<std::uint64_t>::max();  ///< selected frames kept
  std::uint64_t selected = 0;  ///< frames that passed complete_only and sensor_id, kept or not
};

}  // namespace ldn::drivers
