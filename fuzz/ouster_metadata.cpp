// Ouster metadata JSON through parse_metadata(), and what a decoder builds from accepted
// metadata: the packet format, the beam rows, the xyz table and the decoder itself.
#include <exception>
#include <string_view>

#include "ldn/drivers/ouster/decoder.hpp"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  namespace os = ldn::drivers::ouster;
  const std::string_view json(reinterpret_cast<const char*>(data), size);
  try {
    const os::SensorMetadata metadata = os::parse_metadata(json, "fuzz.json");
    (void)os::lidar_packet_size(metadata);
    (void)os::imu_packet_size(metadata);
    (void)os::write_metadata(metadata);
    (void)os::make_decoder(metadata);
  } catch (const std::exception&) {
    // refused with a message
  }
  return 0;
}
