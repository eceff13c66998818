#pragma once
/// @file vendor.hpp
/// @brief The Velodyne vendor as the registry knows it (drivers/vendor_registry.hpp).

#include <cstddef>

#include "ldn/drivers/vendor.hpp"

namespace ldn::drivers::velodyne {

/// Data packets a stream without a configured rpm is held back for (about 20 ms of a VLP-16):
/// its rotation rate, and hence the column grid, is measured from their azimuth advance over
/// time, far more precisely than one packet allows.
inline constexpr std::size_t kRpmProbePackets = 32;

/// Velodyne: every Model by its canonical name; claims 1206-byte data packets that a Velodyne
/// layout explains (or any 1206-byte datagram when the model is given); side file: the
/// calibration, required for HDL-64E.
[[nodiscard]] const VendorDescription& vendor() noexcept;

}  // namespace ldn::drivers::velodyne
