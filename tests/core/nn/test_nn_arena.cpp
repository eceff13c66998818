// NnArena: the planner never lets two simultaneously live buffers overlap, and reuses memory
// when lifetimes are disjoint.

#include <gtest/gtest.h>

#include <limits>
#include <random>
#include <stdexcept>
#include <string>

#include "ldn/core/nn/arena.hpp"
#include "ldn/core/nn/float_mode.hpp"
#include "ldn/core/nn/thread_pool.hpp"

namespace nn = ldn::core::nn;

namespace {
void expect_no_live_overlap(const nn::ArenaPlanner& p) {
  for (std::size_t a = 0; a < p.count(); ++a) {
    EXPECT_EQ(p.offset(static_cast<int>(a)) % nn::kArenaAlignment, 0u);
    EXPECT_LE(p.offset(static_cast<int>(a)) + p.size(static_cast<int>(a)), p.total_bytes());
    for (std::size_t b = a + 1; b < p.count(); ++b) {
      if (!p.lifetimes_overlap(static_cast<int>(a), static_cast<int>(b))) continue;
      const auto a0 = p.offset(static_cast<int>(a)), a1 = a0 + p.size(static_cast<int>(a));
      const auto b0 = p.offset(static_cast<int>(b)), b1 = b0 + p.size(static_cast<int>(b));
      EXPECT_TRUE(a1 <= b0 || b1 <= a0) << "buffers " << a << " and " << b << " overlap";
    }
  }
}
}  // namespace

TEST(NnArena, ChainReusesMemory) {
  nn::ArenaPlanner p;
  // a -> b -> c -> d: only neighbours are alive together.
  p.add("a", 1000, 0, 1);
  p.add("b", 1000, 1, 2);
  p.add("c", 1000, 2, 3);
  p.add("d", 1000, 3, 4);
  const auto total = p.plan();
  expect_no_live_overlap(p);
  EXPECT_LT(total, p.requested_bytes());
  EXPECT_EQ(p.offset(0), p.offset(2));  // a and c share memory
}

TEST(NnArena, RandomProblemsNeverOverlapLiveBuffers) {
  std::mt19937 rng(5);
  for (int trial = 0; trial < 50; ++trial) {
    nn::ArenaPlanner p;
    const int n = 2 + static_cast<int>(rng() % 30);
    for (int i = 0; i < n; ++i) {
      const int first = static_cast<int>(rng() % 10);
      const int last = first + static_cast<int>(rng() % 5);
      p.add(std::to_string(i), 1 + rng() % 5000, first, last);
    }
    const auto total = p.plan();
    expect_no_live_overlap(p);
    EXPECT_LE(total, p.requested_bytes());
  }
}

TEST(NnArena, RejectsInvertedLifetime) {
  nn::ArenaPlanner p;
  EXPECT_THROW(p.add("x", 10, 3, 2), std::invalid_argument);
}

TEST(NnArena, ArenaIsAlignedAndZeroed) {
  nn::Arena a(1000);
  ASSERT_NE(a.data(), nullptr);
  EXPECT_EQ(reinterpret_cast<std::uintptr_t>(a.data()) % nn::kArenaAlignment, 0u);
  for (std::size_t i = 0; i < a.size(); ++i) ASSERT_EQ(a.data()[i], std::byte{0});
}

TEST(NnArena, AbsurdSizeIsRefusedNamingItBeforeAllocating) {
  // 137 GB: what a 4096 x 65536 input plans. The allocator would answer with a bare bad_alloc.
  constexpr std::size_t kBytes = std::size_t{137} << 30;
  try {
    nn::Arena arena(kBytes);
    ADD_FAILURE() << "allocated " << arena.size() << " bytes";
  } catch (const std::runtime_error& e) {
    EXPECT_NE(std::string(e.what()).find(std::to_string(kBytes) + " bytes (137.0 GiB)"),
              std::string::npos)
        << e.what();
  }
  EXPECT_NO_THROW(nn::check_arena_size(std::size_t{256} << 20));
}

TEST(NnThreadPool, EveryIndexRunsExactlyOnce) {
  for (int threads : {1, 2, 3, 5}) {
    nn::ThreadPool pool(threads);
    for (int n : {0, 1, 2, 3, 7, 64, 101}) {
      std::vector<int> hits(static_cast<std::size_t>(n), 0);
      for (int rep = 0; rep < 3; ++rep)
        pool.parallel_for(n, [&](int b, int e, int t) noexcept {
          EXPECT_GE(t, 0);
          EXPECT_LT(t, threads);
          for (int i = b; i < e; ++i) ++hits[static_cast<std::size_t>(i)];
        });
      for (int i = 0; i < n; ++i)
        EXPECT_EQ(hits[static_cast<std::size_t>(i)], 3) << threads << " " << n;
    }
  }
  EXPECT_THROW(nn::ThreadPool(0), std::invalid_argument);
}

TEST(NnThreadPool, WorkersRunInTheCallersFloatingPointMode) {
  // Engine::run() flushes subnormals (float_mode.hpp); a chunk on a worker must compute as it
  // would on the caller, under either mode.
  const std::uint64_t normal = nn::float_mode();
  const std::uint64_t flushed = nn::with_subnormals_flushed(normal);
  nn::ThreadPool pool(3);
  for (const std::uint64_t mode : {flushed, normal, flushed}) {
    nn::set_float_mode(mode);
    std::vector<std::uint64_t> seen(64, 0);
    // Each item divides the smallest normal float by 4: subnormal, or 0 when flushed.
    std::vector<float> quarter(64, -1.0f);
    volatile float smallest = std::numeric_limits<float>::min();
    pool.parallel_for(64, [&](int b, int e, int) noexcept {
      for (int i = b; i < e; ++i) {
        seen[static_cast<std::size_t>(i)] = nn::float_mode();
        quarter[static_cast<std::size_t>(i)] = smallest / 4.0f;
      }
    });
    for (int i = 0; i < 64; ++i) {
      EXPECT_EQ(seen[static_cast<std::size_t>(i)], mode) << i;
      if (mode == flushed && flushed != normal) {
        EXPECT_EQ(quarter[static_cast<std::size_t>(i)], 0.0f) << i;
      } else {
        EXPECT_GT(quarter[static_cast<std::size_t>(i)], 0.0f) << i;
      }
    }
  }
  nn::set_float_mode(normal);
}

TEST(NnThreadPool, FlushSubnormalsRestoresTheThreadsMode) {
  const std::uint64_t before = nn::float_mode();
  {
    const nn::FlushSubnormals flush;
    EXPECT_EQ(nn::float_mode(), nn::with_subnormals_flushed(before));
  }
  EXPECT_EQ(nn::float_mode(), before);
}
