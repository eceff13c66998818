// Fault figures on the real Velodyne captures (skipped when the shared data is absent): packet
// loss, reordering, duplicates, junk on the port, truncated packets, another sensor on the port
// and a sensor restart, each made from the clean capture (tests/common/fault_table.hpp). For
// every fault: the frames and points released, the decoder's counters, and whether every column
// the fault did not touch is bit for bit the clean decode's. LDN_FAULT_TABLE=<file> writes the
// figures as a markdown table (README, "Fault figures").

#include <gtest/gtest.h>

#include <cstdlib>
#include <fstream>
#include <string>

#include "common/fault_table.hpp"
#include "common/test_data.hpp"
#include "velodyne_test_util.hpp"

namespace ldn::test::velodyne {
namespace {

namespace vd = drivers::velodyne;

struct Capture {
  const char* file;
  const char* name;
};

TEST(VelodyneFaultTable, UntouchedColumnsAreBitIdenticalAndCountersTellTheFault) {
  const Capture captures[] = {
      {"velodyne/mrpt/sample_velodyne_vlp16_gps.pcap", "VLP-16"},
      {"velodyne/veloview/monterey-first-100-packets.pcap", "HDL-32E"},
      {"velodyne/nebula/vls128/1614315746471294674.pcap", "VLS-128"},
  };
  using Stream = std::vector<CapturedPacket>;
  // A Velodyne power-cycled: silence, then its clock starts over.
  const auto restarted = [](const Stream& p) { return fed_twice(p, 2'000'000'000); };
  // Another sensor of the same model, half a capture out of phase with ours.
  const auto other_sensor = [](const Stream& p) {
    Stream other(p.begin() + static_cast<std::ptrdiff_t>(p.size() / 2), p.end());
    other.insert(other.end(), p.begin(), p.begin() + static_cast<std::ptrdiff_t>(p.size() / 2));
    return other;
  };
  const auto faults = common_faults<CapturedPacket>(vd::kDataPacketSize, restarted, other_sensor);
  FaultTable table;
  for (const Capture& cap : captures) {
    const auto path = shared_data(cap.file);
    if (!std::filesystem::exists(path)) continue;
    // The lidar packets only (position packets on 8308 are another stream), so that each fault
    // is counted by one counter.
    Stream packets;
    for (auto& p : read_capture(path))
      if (p.bytes.size() == vd::kDataPacketSize) packets.push_back(std::move(p));
    auto clean_decode = decode_capture(packets, vd::DecoderConfig{});
    ASSERT_NE(clean_decode.decoder, nullptr);
    vd::DecoderConfig grid;  // the clean stream's grid (see VelodyneFaults)
    grid.rpm = clean_decode.decoder->sensor().rpm;
    grid.firing_cycle_us = clean_decode.decoder->firing_cycle_us();
    const FaultDecode clean{std::move(clean_decode.frames), clean_decode.decoder->stats()};
    const auto decode = [&grid](const Stream& faulty) {
      auto d = decode_capture(faulty, grid);
      EXPECT_NE(d.decoder, nullptr);
      return d.decoder ? FaultDecode{std::move(d.frames), d.decoder->stats()} : FaultDecode{};
    };
    // A missing packet also moves the azimuths of the block before it (the decoder interpolates
    // a block's azimuth towards the next packet's): columns up to 2 away from a gap may differ.
    table.add_capture<CapturedPacket>(cap.name, packets, clean, decode, faults, 2);
  }
  std::printf("%s", table.markdown().c_str());
  if (const char* out = std::getenv("LDN_FAULT_TABLE")) std::ofstream(out) << table.markdown();
  if (table.rows_checked() == 0)
    GTEST_SKIP() << "shared data not found (tests read ../shared/data in place)";
}

}  // namespace
}  // namespace ldn::test::velodyne
