#pragma once
/// @file queues.hpp
/// @brief Lock-free hand-over between pipeline threads: index rings and a wake-up event.
///
/// Frames never move between threads: pool slots do, by index. Every queue here is bounded,
/// allocated once at construction, and push/pop are noexcept and allocation-free.

#include <atomic>
#include <chrono>
#include <cstdint>
#include <memory>

namespace ldn::rt {

/// Wakes a waiting consumer thread without the producer ever blocking. `notify()` costs one
/// atomic increment, plus a futex wake only when a consumer is actually asleep.
/// Thread-safety: any number of notifiers, one waiter.
class Event {
 public:
  /// The value to pass to wait_for(); read it before checking the condition you wait on.
  [[nodiscard]] std::uint32_t epoch() const noexcept {
    return epoch_.load(std::memory_order_acquire);
  }

  void notify() noexcept;

  /// Sleeps until notify() was called after `epoch` was read, or `timeout` passed.
  void wait_for(std::uint32_t epoch, std::chrono::nanoseconds timeout) noexcept;

 private:
  std::atomic<std::uint32_t> epoch_{0};
  std::atomic<std::uint32_t> waiters_{0};
};

/// Bounded single-producer/single-consumer FIFO of slot indices.
/// Thread-safety: push() from one thread, pop() from one (other) thread.
class IndexRing {
 public:
  /// @param capacity rounded up to a power of two. Allocates.
  explicit IndexRing(std::uint32_t capacity);

  /// False when full (nothing is written).
  [[nodiscard]] bool push(std::uint32_t index) noexcept;
  /// False when empty.
  [[nodiscard]] bool pop(std::uint32_t& index) noexcept;
  [[nodiscard]] std::uint32_t size() const noexcept;
  [[nodiscard]] std::uint32_t capacity() const noexcept { return mask_ + 1; }

 private:
  std::unique_ptr<std::uint32_t[]> slots_;
  std::uint32_t mask_;
  alignas(64) std::atomic<std::uint64_t> head_{0};
  alignas(64) std::atomic<std::uint64_t> tail_{0};
};

/// Bounded queue of slot indices where the newest entry wins: a producer that finds the queue
/// full takes the oldest waiting entry back (`push` returns it as evicted) instead of waiting.
/// This is what lets the receive side never wait on a slow filter.
///
/// Both pop() and the eviction in push() claim the head with a compare-and-swap; the value is
/// read before the claim, which is safe because the producer never overwrites the slot at the
/// head while the queue is non-empty.
/// Thread-safety: push() from one thread, pop() from one (other) thread.
class LatestQueue {
 public:
  /// @param depth the number of entries that may wait (>= 1). Allocates.
  explicit LatestQueue(std::uint32_t depth);

  /// Appends `index`. Returns true and sets `evicted` when the oldest entry was removed to
  /// make room; that entry now belongs to the caller.
  bool push(std::uint32_t index, std::uint32_t& evicted) noexcept;
  /// Claims the oldest entry. Safe against a concurrent push() eviction.
  [[nodiscard]] bool pop(std::uint32_t& index) noexcept;
  /// Removes the oldest entry from the producer side (when the producer needs a slot back).
  [[nodiscard]] bool steal(std::uint32_t& index) noexcept { return pop(index); }
  [[nodiscard]] bool full() const noexcept;
  [[nodiscard]] std::uint32_t size() const noexcept;
  [[nodiscard]] std::uint32_t depth() const noexcept { return depth_; }

 private:
  std::unique_ptr<std::atomic<std::uint32_t>[]> slots_;
  std::uint32_t depth_;
  alignas(64) std::atomic<std::uint64_t> head_{0};
  alignas(64) std::atomic<std::uint64_t> tail_{0};
};

}  // namespace ldn::rt
