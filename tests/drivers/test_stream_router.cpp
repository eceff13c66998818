// The router on a capture replayed twice in a row, as `run` received it over UDP: the sensor's
// time (Velodyne) or frame ids (Ouster) go back while the receive times go on, and nothing
// marks the seam. A sensor reboot or a clock step looks the same. Both vendors must pick the
// stream up again within one rotation. Real captures of the shared data; skipped when absent.
#include <gtest/gtest.h>

#include <cstdio>
#include <set>
#include <string>
#include <vector>

#include "common/datagrams.hpp"
#include "common/packet_faults.hpp"
#include "common/test_data.hpp"
#include "ldn/drivers/frame_collector.hpp"
#include "ldn/drivers/stream_router.hpp"

namespace ldn::test {
namespace {

struct Routed {
  drivers::FrameCollector frames;
  drivers::DecoderStats stats;  ///< the one sensor's decoder
  std::size_t sensors = 0;
};

/// Routes the datagrams as the assemble stage does (poll before each, flush at the end).
Routed route(const std::vector<Datagram>& datagrams, const drivers::RouterOptions& options) {
  Routed r;
  drivers::StreamRouter router(options);
  for (std::size_t i = 0; i < datagrams.size(); ++i) {
    router.poll(datagrams[i].time_ns, r.frames);
    (void)router.route(datagrams[i].packet(), r.frames);
  }
  router.flush(r.frames);
  r.sensors = router.sensors().size();
  if (!router.sensors().empty()) r.stats = router.sensors().front().decoder->stats();
  return r;
}

std::size_t complete(const std::vector<core::RangeImage>& frames) {
  std::size_t n = 0;
  for (const auto& f : frames) n += f.info.complete ? 1 : 0;
  return n;
}

// sensor.time_source receive stamps clouds with FrameInfo::receive_time_ns: the receive time of
// the frame's first packet, whatever the sensor's clock says. Receive times here run 7 s ahead
// of the sensor's, as a host clock does next to a sensor without PTP/GPS.
// `captured_at_sensor_time`: the capture's times are the sensor's (Velodyne: µs past the hour);
// the simulated Ouster's clock counts from its boot instead.
void expect_first_packet_receive_times(const std::filesystem::path& pcap,
                                       const drivers::RouterOptions& options,
                                       bool captured_at_sensor_time) {
  constexpr std::int64_t kHostAhead = 7'000'000'000;
  auto datagrams = read_datagrams(pcap);
  ASSERT_FALSE(datagrams.empty());
  std::set<std::int64_t> received;
  for (auto& d : datagrams) received.insert(d.time_ns += kHostAhead);
  const Routed r = route(datagrams, options);
  ASSERT_GE(complete(r.frames.frames), 5u);
  std::int64_t previous = 0;
  for (const auto& f : r.frames.frames) {
    SCOPED_TRACE("frame " + std::to_string(f.info.frame_id));
    EXPECT_EQ(received.count(f.info.receive_time_ns), 1u) << "not the time of a packet";
    // Non-decreasing: the packet at the cut starts the next frame while it ends this one.
    EXPECT_GE(f.info.receive_time_ns, previous);
    previous = f.info.receive_time_ns;
    if (!f.info.complete || !captured_at_sensor_time) continue;
    // The first packet carries the first firing: captured within a packet's span of it.
    const std::int64_t after_first_firing =
        f.info.receive_time_ns - kHostAhead - f.info.start_time_ns;
    EXPECT_GE(after_first_firing, -2'000'000) << "before the rotation started";
    EXPECT_LE(after_first_firing, 2'000'000) << "later than the first packet";
  }
}

TEST(RouterReceiveTime, VelodyneFramesCarryTheirFirstPacketsReceiveTime) {
  const auto pcap = source_file("pcaps/snowy_vlp32c.pcap");
  drivers::RouterOptions options;
  expect_first_packet_receive_times(pcap, options, true);
}

TEST(RouterReceiveTime, OusterFramesCarryTheirFirstPacketsReceiveTime) {
  drivers::RouterOptions options;
  options.metadata.push_back(source_file("pcaps/snowy_os1-64.json"));
  expect_first_packet_receive_times(source_file("pcaps/snowy_os1-64.pcap"), options, false);
}

struct ReplayCase {
  const char* pcap;
  const char* metadata;  ///< Ouster only
  const char* name;
};

class RouterTimeJump : public ::testing::TestWithParam<ReplayCase> {};

// Before: Velodyne answered every packet of the second pass stale (no frame from it), Ouster
// every packet whose frame id had not yet passed the first pass's. Now the seam costs the
// frames in progress there (released as partial) and nothing else: the second pass gives the
// first pass's frames, as many of them complete, and no datagram of it is rejected.
TEST_P(RouterTimeJump, CaptureReplayedTwiceInARowResynchronisesAtOnce) {
  const ReplayCase& c = GetParam();
  const auto path = shared_data(c.pcap);
  LDN_REQUIRE_SHARED_DATA(path);
  drivers::RouterOptions options;
  if (c.metadata != nullptr) {
    const auto metadata = shared_data(c.metadata);
    LDN_REQUIRE_SHARED_DATA(metadata);
    options.metadata.push_back(metadata);
  }
  const auto once = read_datagrams(path);
  ASSERT_FALSE(once.empty());
  // Back to back: the next datagram a packet spacing after the last one (about 1 ms).
  const auto twice = fed_twice(once, 1'000'000);
  const Routed single = route(once, options);
  const Routed replayed = route(twice, options);
  const auto not_decoded = [](const drivers::DecoderStats& s) {
    return s.packets_rejected + s.packets_stale + s.packets_lost;
  };
  const std::uint64_t after_seam = not_decoded(replayed.stats) - 2 * not_decoded(single.stats);
  std::printf(
      "[ replay   ] %s: %zu datagrams per pass; first pass %zu frames (%zu complete), "
      "both passes %zu (%zu complete); %llu more rejected, stale or lost than twice one "
      "pass, %llu restarts\n",
      c.name, once.size(), single.frames.frames.size(), complete(single.frames.frames),
      replayed.frames.frames.size(), complete(replayed.frames.frames),
      static_cast<unsigned long long>(after_seam),
      static_cast<unsigned long long>(replayed.stats.stream_restarts));
  EXPECT_EQ(replayed.sensors, 1u);
  EXPECT_EQ(after_seam, 0u);
  EXPECT_EQ(replayed.stats.stream_restarts, 1u);
  EXPECT_EQ(replayed.stats.packets_stale, 0u);
  EXPECT_EQ(replayed.stats.packets_decoded, 2 * single.stats.packets_decoded);
  EXPECT_EQ(replayed.frames.frames.size(), 2 * single.frames.frames.size());
  EXPECT_EQ(complete(replayed.frames.frames), 2 * complete(single.frames.frames));
}

INSTANTIATE_TEST_SUITE_P(
    RealData, RouterTimeJump,
    ::testing::Values(
        ReplayCase{"velodyne/veloview/vlp-16-test-90deg-1-50-frames.pcap", nullptr, "VLP_16"},
        ReplayCase{"velodyne/mrpt/sample_velodyne_vlp16_gps.pcap", nullptr, "VLP_16_gps"},
        ReplayCase{"velodyne/veloview/monterey-first-100-packets.pcap", nullptr, "HDL_32E"},
        ReplayCase{"ouster/pcaps/OS-1-128_v2.3.0_1024x10_lb_n3.pcap",
                   "ouster/pcaps/OS-1-128_v2.3.0_1024x10.json", "OS_1_128"},
        ReplayCase{"ouster/pcaps/OS-1-64_1024x10_fw20.pcap",
                   "ouster/pcaps/OS-1-64_sensor_config_reduced.json", "OS_1_64_legacy"}),
    [](const ::testing::TestParamInfo<ReplayCase>& info) { return std::string(info.param.name); });

}  // namespace
}  // namespace ldn::test
