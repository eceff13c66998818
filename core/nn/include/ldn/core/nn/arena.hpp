#pragma once
/// @file arena.hpp
/// @brief Start-up memory planning: one arena, liveness-based reuse of intermediate tensors.
///
/// Each buffer is requested with its size and the first/last step (op index) that uses it.
/// plan() places buffers greedily (largest first, lowest offset that does not collide with any
/// already placed buffer whose lifetime overlaps), like TFLite Micro's GreedyMemoryPlanner.
/// Not thread-safe; used at start-up only (allocates).

#include <cstddef>
#include <cstdint>
#include <memory>
#include <string>
#include <vector>

namespace ldn::core::nn {

inline constexpr std::size_t kArenaAlignment = 64;
/// Slack after every buffer so vector kernels may over-read a little.
inline constexpr std::size_t kArenaOverread = 64;
/// `bytes` rounded up to kArenaAlignment (for scratch laid out by hand inside a buffer).
[[nodiscard]] constexpr std::size_t arena_align_up(std::size_t bytes) noexcept {
  return (bytes + kArenaAlignment - 1) / kArenaAlignment * kArenaAlignment;
}

class ArenaPlanner {
 public:
  /// Requests `bytes` alive from step `first` to step `last` inclusive. Returns its id.
  /// Persistent buffers use first = 0 and last = kForever.
  int add(std::string name, std::size_t bytes, int first, int last);
  static constexpr int kForever = 1 << 30;
  /// Keeps buffer `id` alive at least until step `last` (a later reader found after add()).
  void extend(int id, int last);

  /// Assigns offsets. Returns the arena size in bytes (multiple of kArenaAlignment).
  std::size_t plan();

  [[nodiscard]] std::size_t offset(int id) const { return buffers_.at(id).offset; }
  [[nodiscard]] std::size_t size(int id) const { return buffers_.at(id).bytes; }
  [[nodiscard]] std::size_t total_bytes() const noexcept { return total_; }
  /// Sum of all requested sizes (what the arena would need without reuse).
  [[nodiscard]] std::size_t requested_bytes() const noexcept;
  [[nodiscard]] std::size_t count() const noexcept { return buffers_.size(); }
  /// True if buffers `a` and `b` are alive at a common step.
  [[nodiscard]] bool lifetimes_overlap(int a, int b) const;

 private:
  struct Buffer {
    std::string name;
    std::size_t bytes = 0;
    int first = 0, last = 0;
    std::size_t offset = 0;
  };
  std::vector<Buffer> buffers_;
  std::size_t total_ = 0;
};

/// The largest arena allowed on any machine. A 64 x 2048 scan needs a few hundred MB; a grid
/// that needs more than this is a mistyped size, not a sensor.
inline constexpr std::size_t kMaxArenaBytes = std::size_t{32} << 30;

/// Refuses an arena larger than kMaxArenaBytes or half of the physical memory, before anything
/// is allocated. @throw std::runtime_error naming the size and the limit.
void check_arena_size(std::size_t bytes);

/// One 64-byte-aligned block, zero-filled and pre-faulted at construction (first touch of a
/// page is expensive; never in the hot path). Move-only.
class Arena {
 public:
  Arena() = default;
  /// @throw std::runtime_error (check_arena_size) for a size beyond the limit.
  explicit Arena(std::size_t bytes);
  [[nodiscard]] std::byte* data() const noexcept { return data_.get(); }
  [[nodiscard]] std::size_t size() const noexcept { return size_; }

 private:
  struct Free {
    void operator()(std::byte* p) const noexcept;
  };
  std::unique_ptr<std::byte, Free> data_;
  std::size_t size_ = 0;
};

}  // namespace ldn::core::nn
