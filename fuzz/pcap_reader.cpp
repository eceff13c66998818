// A capture file (classic pcap or pcapng, any link type) through PcapReader: libpcap's record
// reading, the link and IPv4/UDP parsing, and the IPv4 reassembler (four datagrams in flight,
// so that eviction happens too).
#include <exception>

#include "fuzz_input.hpp"
#include "ldn/drivers/io/pcap.hpp"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  static ldn::fuzz::MemoryFile file("capture");
  const auto& path = file.write({data, size});
  try {
    ldn::drivers::io::ReassemblerConfig reassembly;
    reassembly.max_datagrams = 4;
    ldn::drivers::io::PcapReader reader(path, {}, reassembly);
    ldn::drivers::io::UdpPacket packet;
    std::size_t bytes = 0;
    while (reader.next(packet)) bytes += packet.payload.size();
    (void)bytes;
    (void)reader.error();
  } catch (const std::exception&) {
    // not a capture libpcap opens: the reader said why
  }
  return 0;
}
