// Fault figures on the real Ouster captures (skipped when the shared data is absent), the same
// faults as the Velodyne table (tests/common/fault_table.hpp) plus another sensor's packets on
// the port without a source filter (told apart by their serial number). A restart is the
// sensor's own: a new init_id and frame ids starting over; a legacy-profile sensor has no
// init_id, so it comes back with the same frame ids after the silence. LDN_FAULT_TABLE=<file>
// writes the rows as a markdown table (README, "Fault figures").

#include <gtest/gtest.h>

#include <cstdlib>
#include <fstream>
#include <string>

#include "common/datagrams.hpp"
#include "common/fault_table.hpp"
#include "common/test_data.hpp"
#include "ldn/drivers/frame_collector.hpp"
#include "ldn/drivers/ouster/decoder.hpp"
#include "ldn/drivers/ouster/packet_format.hpp"

namespace ldn::test {
namespace {

namespace os = drivers::ouster;

struct Capture {
  const char* pcap;
  const char* json;
  const char* name;
};

using Stream = std::vector<Datagram>;

/// The stream with a header field of every packet rewritten (non-legacy profiles).
Stream with_field(const Stream& in, const os::FieldInfo& field, std::uint64_t value) {
  Stream out = in;
  for (auto& p : out) field.set(p.payload.data(), value);
  return out;
}

TEST(OusterFaultTable, UntouchedColumnsAreBitIdenticalAndCountersTellTheFault) {
  const Capture captures[] = {
      {"OS-1-64_1024x10_fw20.pcap", "OS-1-64_sensor_config_reduced.json", "OS-1-64 legacy"},
      {"OS-1-128_v2.3.0_1024x10_lb_n3.pcap", "OS-1-128_v2.3.0_1024x10.json",
       "OS-1-128 low-bandwidth"},
      {"OS-2-128-U1_v2.3.0_1024x10.pcap", "OS-2-128-U1_v2.3.0_1024x10.json", "OS-2-128 RNG19"},
      {"OS-0-32-U1_v2.2.0_1024x10.pcap", "OS-0-32-U1_v2.2.0_1024x10.json", "OS-0-32 dual"},
  };
  FaultTable table;
  for (const Capture& cap : captures) {
    const auto dir = shared_data("ouster/pcaps");
    if (!std::filesystem::exists(dir / cap.pcap)) continue;
    const os::SensorMetadata meta = os::load_metadata(dir / cap.json);
    const os::PacketFormat format(meta);
    Stream packets;  // lidar packets only: IMU packets are another stream
    for (auto& d : read_datagrams(dir / cap.pcap))
      if (d.payload.size() == format.packet_size) packets.push_back(std::move(d));
    ASSERT_FALSE(packets.empty()) << cap.pcap;
    const auto decode = [&meta](const Stream& stream) {
      auto decoder = os::make_decoder(meta, os::DecoderConfig{});
      drivers::FrameCollector sink;
      for (const Datagram& d : stream) decoder->feed(d.payload, d.time_ns, sink);
      decoder->flush(sink);
      return FaultDecode{std::move(sink.frames), decoder->stats()};
    };
    const FaultDecode clean = decode(packets);
    const std::uint64_t init_id = format.legacy ? 0 : format.init_id.get(packets[0].payload.data());
    const std::uint64_t serial = format.legacy ? 0 : format.prod_sn.get(packets[0].payload.data());
    const auto restarted = [&format, init_id](const Stream& p) {
      Stream twice = fed_twice(p, 2'000'000'000);
      if (format.legacy) return twice;
      for (std::size_t i = p.size(); i < twice.size(); ++i)
        format.init_id.set(twice[i].payload.data(), (init_id + 1) & 0xFFFFFF);
      return twice;
    };
    // Another sensor of the same kind: its rotation half a capture out of phase, and (where the
    // profile carries one) its own serial number.
    const auto other_sensor = [&format, serial](const Stream& p) {
      Stream other(p.begin() + static_cast<std::ptrdiff_t>(p.size() / 2), p.end());
      other.insert(other.end(), p.begin(), p.begin() + static_cast<std::ptrdiff_t>(p.size() / 2));
      return format.legacy ? other : with_field(other, format.prod_sn, serial + 1);
    };
    auto faults = common_faults<Datagram>(format.packet_size, restarted, other_sensor);
    if (!format.legacy) {
      faults.insert(faults.end() - 1,
                    Fault<Datagram>{"another sensor on the port, no source filter (serial differs)",
                                    FaultCounter::kRejected, false,
                                    [other_sensor](const Stream& p, std::size_t& n) {
                                      return interleaved(p, other_sensor(p), n);
                                    }});
    }
    // A destaggered column holds pixels of several packets (one per row shift): a gap touches
    // columns as far as the largest shift, and the decoder changes nothing in the others.
    table.add_capture<Datagram>(cap.name, packets, clean, decode, faults, 0);
  }
  std::printf("%s", table.markdown().c_str());
  if (const char* out = std::getenv("LDN_FAULT_TABLE")) std::ofstream(out) << table.markdown();
  if (table.rows_checked() == 0)
    GTEST_SKIP() << "shared data not found (tests read ../shared/data in place)";
}

}  // namespace
}  // namespace ldn::test
