// A looped replay stands for a live sensor: each pass plays the capture's complete frames only,
// and the frame times go on by one rotation period across the seam.

#include <gtest/gtest.h>

#include <memory>
#include <vector>

#include "common/test_data.hpp"
#include "ldn/rt/assembler.hpp"
#include "ldn/rt/config.hpp"
#include "ldn/rt/factory.hpp"
#include "ldn/rt/sources.hpp"

namespace ldn::rt {
namespace {

using ldn::test::source_file;

struct Released {
  bool complete;
  std::size_t points;
  std::int64_t start_ns;
  std::uint32_t pass;
};

/// Records each frame with its pass: the assembler's restarts so far (a pass's last frame may be
/// released by the restart that begins the next one).
struct Recorder final : drivers::FrameSink {
  const RouterAssembler* assembler = nullptr;
  std::vector<Released> frames;
  void on_frame(core::RangeImage& frame) noexcept override {
    frames.push_back({frame.info.complete, frame.count_valid(), frame.info.start_time_ns,
                      assembler->restarts()});
  }
};

struct LoopCase {
  const char* name;
  const char* capture;
  drivers::RouterOptions router;
  std::uint16_t port;
};

std::vector<LoopCase> loop_cases() {
  drivers::RouterOptions hdl64;
  hdl64.model = "HDL-64E-S3";
  hdl64.calibration = source_file("config/calibration/hdl64e-ideal.yaml");
  drivers::RouterOptions vlp32;
  vlp32.model = "VLP-32C";
  drivers::RouterOptions os64;
  os64.metadata = {source_file("pcaps/snowy_os1-64.json")};
  return {{"HDL64E", "pcaps/snowy_hdl64e.pcap", hdl64, 2368},
          {"VLP32C", "pcaps/snowy_vlp32c.pcap", vlp32, 2368},
          {"OS1_64", "pcaps/snowy_os1-64.pcap", os64, 7502}};
}

/// Plays `passes` passes of the capture (flat out) through a stitching assembler.
std::vector<Released> play(const LoopCase& c, const LoopSpan& span, std::uint32_t passes) {
  ReplayOptions replay;
  replay.rate = 0.0;
  replay.loop = true;
  replay.filter.dst_port = c.port;
  replay.first_packet = span.first_packet;
  replay.end_packet = span.end_packet;
  PcapSource source(source_file(c.capture), replay);
  RouterAssembler assembler(c.router);
  assembler.stitch_loops(span.period_ns);
  Recorder sink;
  sink.assembler = &assembler;
  drivers::io::UdpPacket packet;
  while (source.next(packet, std::chrono::milliseconds(100)) == SourceResult::kPacket) {
    if (source.loops_done() == passes) break;  // the first packet of one pass too many
    if (packet.stream_restart) assembler.restart(sink);
    (void)assembler.route(packet, sink);
  }
  assembler.flush(sink);
  return std::move(sink.frames);
}

TEST(RtLoop, EveryPassGivesTheCompleteFramesWithStampsOnePeriodApart) {
  constexpr std::uint32_t kPasses = 3;
  for (const LoopCase& c : loop_cases()) {
    SCOPED_TRACE(c.name);
    drivers::io::UdpFilter filter;
    filter.dst_port = c.port;
    const auto span = find_loop_span(source_file(c.capture), c.router, filter);
    ASSERT_TRUE(span.has_value());
    EXPECT_EQ(span->complete_frames, 6u);  // pcaps/README.md: 6 complete rotations each
    ASSERT_GT(span->period_ns, 0);
    const std::vector<Released> frames = play(c, *span, kPasses);
    ASSERT_EQ(frames.size(), kPasses * span->complete_frames);
    for (std::size_t i = 0; i < frames.size(); ++i) {
      EXPECT_TRUE(frames[i].complete) << "frame " << i;
      EXPECT_GT(frames[i].points, 0u) << "frame " << i;
      if (i == 0) continue;
      const std::int64_t step = frames[i].start_ns - frames[i - 1].start_ns;
      if (frames[i].pass != frames[i - 1].pass) {
        EXPECT_EQ(step, span->period_ns) << "seam before frame " << i;
      } else {
        // Within a pass the capture's own spacing: the period up to the firing jitter.
        EXPECT_NEAR(static_cast<double>(step), static_cast<double>(span->period_ns),
                    0.01 * static_cast<double>(span->period_ns))
            << "frame " << i;
      }
    }
    for (std::uint32_t p = 0; p < kPasses; ++p) {
      std::size_t in_pass = 0;
      for (const auto& f : frames) in_pass += f.pass == p ? 1 : 0;
      EXPECT_EQ(in_pass, span->complete_frames) << "pass " << p;
    }
  }
}

}  // namespace
}  // namespace ldn::rt
