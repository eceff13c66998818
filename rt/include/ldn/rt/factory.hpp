#pragma once
/// @file factory.hpp
/// @brief From a validated Config to the parts of a Pipeline (set-up time only; may throw).

#include <memory>
#include <optional>

#include "ldn/drivers/io/udp_packet.hpp"
#include "ldn/drivers/io/udp_receiver.hpp"
#include "ldn/drivers/stream_router.hpp"

#include "ldn/rt/config.hpp"
#include "ldn/rt/filter.hpp"

namespace ldn::rt {

/// Router options for the configured sensor (model, calibration, metadata, cut angle, ...).
[[nodiscard]] drivers::RouterOptions router_options(const SensorConfig& sensor);

/// Which datagrams belong to the sensor: its lidar port and, when set, its source address.
[[nodiscard]] drivers::io::UdpFilter udp_filter(const SensorConfig& sensor);

/// The frame geometry the configured sensor will produce, known before its first packet when
/// the configuration pins it down: Ouster from the metadata; Velodyne when the model, the rpm
/// and a return mode other than auto are set. Lets a live run size its frame pool and prepare
/// the filter (a 4dn engine takes a while to build) before the sensor's first frame, instead
/// of dropping the frames that arrive meanwhile. Empty when the packets must decide; a guess
/// that turns out wrong is harmless (the pipeline re-prepares on the first frame).
[[nodiscard]] std::optional<core::RangeImageGeometry> expected_geometry(
    const SensorConfig& sensor) noexcept;

/// Socket settings for a live sensor.
[[nodiscard]] drivers::io::UdpReceiverConfig receiver_config(const SensorConfig& sensor);

/// The configured primary filter: PassThroughFilter, a ClassicalFilter over the
/// core::filters filter of that name built with filter.classical, or the EngineFilter (4dn).
/// @throw std::runtime_error when the model cannot be loaded (the message names filter.model
///        and the path).
[[nodiscard]] std::unique_ptr<FrameFilter> make_filter(const FilterConfig& filter);

/// The degraded-mode fallback: a ClassicalFilter over core DROR with filter.classical.dror.
[[nodiscard]] std::unique_ptr<FrameFilter> make_fallback(const FilterConfig& filter);

}  // namespace ldn::rt
