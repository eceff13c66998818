#pragma once
/// @file vendor.hpp
/// @brief The Ouster vendor as the registry knows it (drivers/vendor_registry.hpp).

#include "ldn/drivers/vendor.hpp"

namespace ldn::drivers::ouster {

/// Ouster: the OS-0/1/2 product lines; claims a datagram of the lidar packet size of a metadata
/// file not yet bound to a sensor; side file: the sensor metadata, one per sensor, required.
[[nodiscard]] const VendorDescription& vendor() noexcept;

}  // namespace ldn::drivers::ouster
