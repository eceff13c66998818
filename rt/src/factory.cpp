#include "ldn/rt/factory.hpp"

#include <stdexcept>
#include <string>
#include <string_view>
#include <utility>

#include "ldn/core/filters/classical.hpp"

#include "ldn/drivers/io/udp_packet.hpp"
#include "ldn/drivers/vendor_registry.hpp"
#include "ldn/rt/engine_filter.hpp"

namespace ldn::rt {

drivers::RouterOptions router_options(const SensorConfig& sensor) {
  drivers::RouterOptions options;
  if (sensor.model != "auto") options.model = sensor.model;
  options.calibration = sensor.calibration;
  options.rpm = sensor.rpm;
  options.cut_angle_deg = sensor.cut_angle_deg;
  if (!sensor.metadata.empty()) options.metadata.push_back(sensor.metadata);
  // A single-return configuration drops the second layer; "auto" keeps what the sensor sends.
  options.keep_second_return = sensor.return_mode == "auto" || sensor.return_mode == "dual";
  options.gap_timeout_s = sensor.gap_timeout_s;
  return options;
}

std::optional<core::RangeImageGeometry> expected_geometry(const SensorConfig& sensor) noexcept {
  try {
    const drivers::RouterOptions options = router_options(sensor);
    for (const auto& vendor : drivers::vendors()) {
      if (auto geometry = vendor.expected_geometry(options, sensor.return_mode)) return geometry;
    }
    return std::nullopt;
  } catch (...) {
    // Whatever is wrong with the file is reported, with its name, when the stream starts.
    return std::nullopt;
  }
}

drivers::io::UdpFilter udp_filter(const SensorConfig& sensor) {
  drivers::io::UdpFilter filter;
  filter.dst_port = sensor.port;
  filter.src_ip = sensor.source_address;
  return filter;
}

drivers::io::UdpReceiverConfig receiver_config(const SensorConfig& sensor) {
  drivers::io::UdpReceiverConfig config;
  config.bind_address = sensor.address;
  config.port = sensor.port;
  config.rcvbuf_bytes = sensor.receive_buffer_bytes;
  if (sensor.source_address) {
    config.source_address = drivers::io::format_ipv4(*sensor.source_address);
  }
  return config;
}

namespace {

/// A classical filter by its core name, e.g. "freespace+dror".
std::unique_ptr<FrameFilter> make_classical(std::string_view name,
                                            const core::filters::FilterSettings& settings) {
  auto filter = core::filters::make_filter(name, settings);
  if (!filter) {
    throw std::runtime_error("filter.type: " + std::string(name) + ": no such classical filter");
  }
  return std::make_unique<ClassicalFilter>(std::move(filter));
}

}  // namespace

std::unique_ptr<FrameFilter> make_filter(const FilterConfig& filter) {
  switch (filter.type) {
    case FilterType::kPassThrough: return std::make_unique<PassThroughFilter>();
    case FilterType::kDror:
    case FilterType::kDsor:
    case FilterType::kLior:
    case FilterType::kFreeSpace:
    case FilterType::kFreeSpaceDror:
      return make_classical(to_string(filter.type), filter.classical);
    case FilterType::kDenoiseNet: return std::make_unique<EngineFilter>(filter);
  }
  throw std::runtime_error("filter.type: unknown");
}

std::unique_ptr<FrameFilter> make_fallback(const FilterConfig& filter) {
  return make_classical("dror", filter.classical);
}

}  // namespace ldn::rt
