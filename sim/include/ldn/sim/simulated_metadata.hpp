#pragma once
/// @file simulated_metadata.hpp
/// @brief The Ouster sensor metadata of a simulated unit, so that simulated frames travel
/// through the Ouster encoder and the product's own decoder like a real sensor's.

#include <string>

#include "ldn/drivers/ouster/metadata.hpp"
#include "ldn/sim/sensor_model.hpp"

namespace ldn::sim {

/// Metadata of a simulated Ouster unit: the sensor model's beams, lidar mode COLSxRATE, packets
/// of `profile` (LEGACY by default; RNG19_RFL8_SIG16_NIR16_DUAL for both returns), staggered like a gen-2 OS-1 with beam azimuths that match the shifts exactly (every
/// destaggered column has one azimuth for all rows, as the simulated grid has), no beam origin
/// offset and no lidar-to-sensor translation (the simulated rays start at the sensor origin).
[[nodiscard]] drivers::ouster::SensorMetadata simulated_ouster_metadata(
    const SensorModel& sensor, const std::string& prod_line,
    drivers::ouster::Profile profile = drivers::ouster::Profile::kLegacy);

}  // namespace ldn::sim
