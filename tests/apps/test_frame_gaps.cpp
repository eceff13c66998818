// echo's count of frames it missed, by the publisher's frame count on the status topic.

#include <gtest/gtest.h>

#include "frame_gaps.hpp"

namespace ldn::apps {
namespace {

constexpr std::int64_t kPeriod = 100'000'000;

std::int64_t stamp(int frame) { return 1'000'000'000'000 + frame * kPeriod; }

TEST(FrameGaps, EveryFrameReceivedIsNoGap) {
  FrameGapCounter gaps;
  for (int f = 0; f < 30; ++f) {
    gaps.on_frame(stamp(f));
    if (f % 10 == 9) gaps.on_status(static_cast<std::uint64_t>(f + 1), stamp(f));
  }
  gaps.finish();
  EXPECT_EQ(gaps.missed(), 0u);
  EXPECT_EQ(gaps.gaps(), 0u);
}

// A subscriber stopped for a while: frames 12..17 never arrive.
TEST(FrameGaps, FramesNeverReceivedAreCountedOnceEach) {
  FrameGapCounter gaps;
  for (int f = 0; f < 40; ++f) {
    if (f < 12 || f > 17) gaps.on_frame(stamp(f));
    if (f % 10 == 9) gaps.on_status(static_cast<std::uint64_t>(f + 1), stamp(f));
  }
  gaps.finish();
  EXPECT_EQ(gaps.missed(), 6u);
  EXPECT_EQ(gaps.gaps(), 1u);
}

// The status sample can arrive before the clouds it counts: the window waits for them.
TEST(FrameGaps, StatusAheadOfItsCloudsIsNoGap) {
  FrameGapCounter gaps;
  gaps.on_frame(stamp(0));
  gaps.on_status(1, stamp(0));
  gaps.on_status(5, stamp(4));
  for (int f = 1; f < 6; ++f) gaps.on_frame(stamp(f));
  gaps.finish();
  EXPECT_EQ(gaps.missed(), 0u);
}

// Frames sent before the subscription started are not missed, nor are those after the last
// cloud received (they may still be on their way when the subscriber stops).
TEST(FrameGaps, OnlyWindowsInsideTheSubscriptionAreJudged) {
  FrameGapCounter gaps;
  gaps.on_status(10, stamp(9));  // before any cloud arrived
  for (int f = 15; f < 20; ++f) gaps.on_frame(stamp(f));
  gaps.on_status(20, stamp(19));
  gaps.on_status(30, stamp(29));  // frames 20..29 not received yet
  gaps.finish();
  EXPECT_EQ(gaps.missed(), 0u);
  EXPECT_EQ(gaps.gaps(), 0u);
}

// A stop of several seconds spans several status windows: one outage.
TEST(FrameGaps, ALongStopIsOneGap) {
  FrameGapCounter gaps;
  for (int f = 0; f < 60; ++f) {
    if (f < 15 || f > 44) gaps.on_frame(stamp(f));
    if (f % 10 == 9) gaps.on_status(static_cast<std::uint64_t>(f + 1), stamp(f));
  }
  gaps.finish();
  EXPECT_EQ(gaps.missed(), 30u);
  EXPECT_EQ(gaps.gaps(), 1u);
}

// The publisher was killed and started again: its count and its stamps start over. Frames of
// the new run are judged against the new count only.
TEST(FrameGaps, APublisherRestartStartsAFreshCount) {
  FrameGapCounter gaps;
  for (int f = 0; f < 30; ++f) {
    gaps.on_frame(stamp(f));
    if (f % 10 == 9) gaps.on_status(static_cast<std::uint64_t>(f + 1), stamp(f));
  }
  for (int f = 0; f < 30; ++f) {  // the new run, from the capture's start again
    if (f != 15) gaps.on_frame(stamp(f));
    if (f % 10 == 9) gaps.on_status(static_cast<std::uint64_t>(f + 1), stamp(f));
  }
  gaps.finish();
  EXPECT_EQ(gaps.missed(), 1u);
  EXPECT_EQ(gaps.gaps(), 1u);
}

}  // namespace
}  // namespace ldn::apps
