#include <gtest/gtest.h>

#include <array>
#include <atomic>
#include <thread>
#include <vector>

#include "ldn/rt/packet_ring.hpp"
#include "ldn/rt/queues.hpp"
#include "ldn/rt/stats.hpp"

namespace ldn::rt {
namespace {

TEST(RtIndexRing, FifoOrderAndCapacity) {
  IndexRing ring(3);  // rounded up to 4
  EXPECT_EQ(ring.capacity(), 4u);
  for (std::uint32_t i = 0; i < 4; ++i) EXPECT_TRUE(ring.push(i));
  EXPECT_FALSE(ring.push(99));
  std::uint32_t v = 0;
  for (std::uint32_t i = 0; i < 4; ++i) {
    ASSERT_TRUE(ring.pop(v));
    EXPECT_EQ(v, i);
  }
  EXPECT_FALSE(ring.pop(v));
}

TEST(RtLatestQueue, FullQueueEvictsOldest) {
  LatestQueue q(2);
  std::uint32_t evicted = 0;
  EXPECT_FALSE(q.push(1, evicted));
  EXPECT_FALSE(q.push(2, evicted));
  EXPECT_TRUE(q.full());
  EXPECT_TRUE(q.push(3, evicted));
  EXPECT_EQ(evicted, 1u);
  std::uint32_t v = 0;
  ASSERT_TRUE(q.pop(v));
  EXPECT_EQ(v, 2u);
  ASSERT_TRUE(q.pop(v));
  EXPECT_EQ(v, 3u);
  EXPECT_FALSE(q.pop(v));
}

// Producer pushes (evicting when full) while a consumer pops: every index must end up exactly
// once either consumed or evicted, never both, never lost.
TEST(RtLatestQueue, ConcurrentPushPopLosesNothingAndDuplicatesNothing) {
  constexpr std::uint32_t kCount = 200000;
  LatestQueue q(1);
  std::vector<std::uint8_t> seen(kCount, 0);
  std::atomic<bool> done{false};
  std::vector<std::uint32_t> consumed;
  consumed.reserve(kCount);
  std::thread consumer([&] {
    std::uint32_t v = 0;
    while (true) {
      if (q.pop(v)) {
        consumed.push_back(v);
      } else if (done.load(std::memory_order_acquire)) {
        if (!q.pop(v)) break;
        consumed.push_back(v);
      }
    }
  });
  std::vector<std::uint32_t> evicted_list;
  evicted_list.reserve(kCount);
  for (std::uint32_t i = 0; i < kCount; ++i) {
    std::uint32_t evicted = 0;
    if (q.push(i, evicted)) evicted_list.push_back(evicted);
  }
  done.store(true, std::memory_order_release);
  consumer.join();
  for (auto v : consumed) ++seen[v];
  for (auto v : evicted_list) ++seen[v];
  for (std::uint32_t i = 0; i < kCount; ++i) ASSERT_EQ(seen[i], 1) << "index " << i;
  // The consumer sees a strictly increasing sequence (newest wins, order kept).
  for (std::size_t i = 1; i < consumed.size(); ++i) ASSERT_LT(consumed[i - 1], consumed[i]);
}

drivers::io::UdpPacket make_packet(const std::vector<std::uint8_t>& bytes, std::int64_t ts) {
  drivers::io::UdpPacket p;
  p.payload = bytes;
  p.timestamp_ns = ts;
  p.src_ip = 0x0A000001;
  p.dst_ip = 0x0A000002;
  p.src_port = 1234;
  p.dst_port = 2368;
  return p;
}

TEST(RtPacketRing, RoundTripKeepsPayloadAndMetadata) {
  PacketRing ring(1 << 17);
  std::vector<std::uint8_t> a(1206), b(37);
  for (std::size_t i = 0; i < a.size(); ++i) a[i] = static_cast<std::uint8_t>(i * 7);
  for (std::size_t i = 0; i < b.size(); ++i) b[i] = static_cast<std::uint8_t>(255 - i);
  ASSERT_TRUE(ring.push(make_packet(a, 11)));
  ASSERT_TRUE(ring.push(make_packet(b, 22)));
  drivers::io::UdpPacket out;
  ASSERT_TRUE(ring.peek(out));
  EXPECT_EQ(out.timestamp_ns, 11);
  EXPECT_EQ(out.dst_port, 2368);
  EXPECT_EQ(out.src_ip, 0x0A000001u);
  ASSERT_EQ(out.payload.size(), a.size());
  EXPECT_TRUE(std::equal(a.begin(), a.end(), out.payload.begin()));
  ring.pop();
  ASSERT_TRUE(ring.peek(out));
  EXPECT_EQ(out.timestamp_ns, 22);
  EXPECT_TRUE(std::equal(b.begin(), b.end(), out.payload.begin(), out.payload.end()));
  ring.pop();
  EXPECT_TRUE(ring.empty());
  EXPECT_FALSE(ring.peek(out));
}

TEST(RtPacketRing, WrapsAroundWithoutSplittingRecords) {
  PacketRing ring(1 << 17);
  std::vector<std::uint8_t> payload(12608);
  std::uint64_t pushed = 0, popped = 0;
  // Push/pop far more bytes than the capacity with an odd size so records hit the end.
  for (int round = 0; round < 200; ++round) {
    for (int k = 0; k < 5; ++k) {
      payload[0] = static_cast<std::uint8_t>(pushed);
      payload.back() = static_cast<std::uint8_t>(pushed * 3);
      if (ring.push(make_packet(payload, static_cast<std::int64_t>(pushed)))) ++pushed;
    }
    drivers::io::UdpPacket out;
    while (ring.peek(out)) {
      ASSERT_EQ(out.timestamp_ns, static_cast<std::int64_t>(popped));
      ASSERT_EQ(out.payload.size(), payload.size());
      ASSERT_EQ(out.payload[0], static_cast<std::uint8_t>(popped));
      ASSERT_EQ(out.payload.back(), static_cast<std::uint8_t>(popped * 3));
      ring.pop();
      ++popped;
    }
  }
  EXPECT_EQ(pushed, popped);
  EXPECT_EQ(pushed, 1000u);
}

TEST(RtPacketRing, FullRingRejectsInsteadOfOverwriting) {
  PacketRing ring(1 << 17);
  std::vector<std::uint8_t> payload(8000);
  int accepted = 0;
  while (ring.push(make_packet(payload, accepted))) ++accepted;
  EXPECT_GT(accepted, 10);
  EXPECT_LE(static_cast<std::size_t>(accepted) * 8000, ring.capacity());
  drivers::io::UdpPacket out;
  ASSERT_TRUE(ring.peek(out));
  EXPECT_EQ(out.timestamp_ns, 0);  // the oldest is intact
  std::vector<std::uint8_t> huge(ring.capacity() / 2);
  ring.pop();
  EXPECT_FALSE(ring.push(make_packet(huge, 0)));  // larger than a quarter: never accepted
}

TEST(RtEvent, WaitReturnsOnTimeoutAndOnNotify) {
  Event event;
  const auto epoch = event.epoch();
  const auto t0 = std::chrono::steady_clock::now();
  event.wait_for(epoch, std::chrono::milliseconds(5));
  EXPECT_GE(std::chrono::steady_clock::now() - t0, std::chrono::milliseconds(4));
  std::atomic<bool> woke{false};
  const auto e2 = event.epoch();
  std::thread waiter([&] {
    event.wait_for(e2, std::chrono::seconds(30));
    woke = true;
  });
  std::this_thread::sleep_for(std::chrono::milliseconds(5));
  event.notify();
  waiter.join();  // would take 30 s if notify() did not wake it
  EXPECT_TRUE(woke.load());
  EXPECT_NE(event.epoch(), e2);
}

TEST(RtLatencyHistogram, PercentilesWithinBucketResolution) {
  LatencyHistogram h;
  for (int i = 1; i <= 1000; ++i)
    h.record(static_cast<std::int64_t>(i) * 10'000);  // 10 µs .. 10 ms
  const auto s = h.summary();
  EXPECT_EQ(s.samples, 1000u);
  EXPECT_NEAR(s.p50_ms, 5.0, 5.0 * 0.07);
  EXPECT_NEAR(s.p99_ms, 9.9, 9.9 * 0.07);
  EXPECT_DOUBLE_EQ(s.max_ms, 10.0);
  EXPECT_LE(s.p99_ms, s.max_ms);
}

TEST(RtLatencyHistogram, BucketsAreMonotonic) {
  double previous = 0.0;
  for (int b = 0; b < LatencyHistogram::kBuckets; ++b) {
    const double upper = LatencyHistogram::bucket_upper_us(b);
    ASSERT_GT(upper, previous) << b;
    previous = upper;
  }
  for (std::uint64_t us : {0ull, 1ull, 15ull, 16ull, 17ull, 1000ull, 123456ull}) {
    const int b = LatencyHistogram::bucket_of(us);
    EXPECT_LE(static_cast<double>(us), LatencyHistogram::bucket_upper_us(b)) << us;
    if (b > 0) {
      EXPECT_GT(static_cast<double>(us) + 1, LatencyHistogram::bucket_upper_us(b - 1)) << us;
    }
  }
}

}  // namespace
}  // namespace ldn::rt
