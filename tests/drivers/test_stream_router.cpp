// The router on a capture replayed twice in a row, as `run` received it over UDP: the sensor's
// time (Velodyne) or frame ids (Ouster) go back while the receive times go on, and nothing
// marks the seam. A sensor reboot or a clock step looks the same. Both vendors must pick the
// stream up again within one rotation. Real captures of the shared data; skipped when absent.
#include <gtest/gtest.h>

#include <cstdio>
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
