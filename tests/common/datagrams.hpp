#pragma once
// Every UDP datagram of a capture, copied out of the reader, for tests that feed decoders or the
// router from real captures (and replay, reorder or repeat them).

#include <cstdint>
#include <filesystem>
#include <vector>

#include "ldn/drivers/io/pcap.hpp"
#include "ldn/drivers/io/udp_packet.hpp"

namespace ldn::test {

struct Datagram {
  std::vector<std::uint8_t> payload;
  std::int64_t time_ns = 0;  ///< capture time
  std::uint32_t src_ip = 0;
  std::uint16_t dst_port = 0;

  /// A view for StreamRouter::route(), valid while this datagram lives.
  [[nodiscard]] drivers::io::UdpPacket packet() const {
    drivers::io::UdpPacket p;
    p.payload = payload;
    p.timestamp_ns = time_ns;
    p.src_ip = src_ip;
    p.dst_port = dst_port;
    return p;
  }
};

/// The payload, for the shared fault makers (tests/common/fault_table.hpp).
inline std::vector<std::uint8_t>& bytes_of(Datagram& d) { return d.payload; }
inline const std::vector<std::uint8_t>& bytes_of(const Datagram& d) { return d.payload; }

inline std::vector<Datagram> read_datagrams(const std::filesystem::path& path,
                                            drivers::io::UdpFilter filter = {}) {
  std::vector<Datagram> out;
  drivers::io::PcapReader reader(path, filter);
  drivers::io::UdpPacket p;
  while (reader.next(p)) {
    out.push_back({std::vector<std::uint8_t>(p.payload.begin(), p.payload.end()), p.timestamp_ns,
                   p.src_ip, p.dst_port});
  }
  return out;
}

}  // namespace ldn::test
