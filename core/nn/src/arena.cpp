#include "ldn/core/nn/arena.hpp"

#include <sys/mman.h>
#include <unistd.h>

#include <algorithm>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <new>
#include <numeric>
#include <stdexcept>
#include <string>

namespace ldn::core::nn {
int ArenaPlanner::add(std::string name, std::size_t bytes, int first, int last) {
  if (first > last)
    throw std::invalid_argument("arena buffer '" + name + "': first step after last");
  buffers_.push_back({std::move(name), bytes, first, last, 0});
  return static_cast<int>(buffers_.size()) - 1;
}

void ArenaPlanner::extend(int id, int last) {
  Buffer& b = buffers_.at(static_cast<std::size_t>(id));
  b.last = std::max(b.last, last);
}

bool ArenaPlanner::lifetimes_overlap(int a, int b) const {
  const auto& x = buffers_.at(a);
  const auto& y = buffers_.at(b);
  return x.first <= y.last && y.first <= x.last;
}

std::size_t ArenaPlanner::requested_bytes() const noexcept {
  std::size_t s = 0;
  for (const auto& b : buffers_) s += arena_align_up(b.bytes + kArenaOverread);
  return s;
}

std::size_t ArenaPlanner::plan() {
  std::vector<int> order(buffers_.size());
  std::iota(order.begin(), order.end(), 0);
  std::stable_sort(order.begin(), order.end(),
                   [&](int a, int b) { return buffers_[a].bytes > buffers_[b].bytes; });
  std::vector<int> placed;
  total_ = 0;
  for (int id : order) {
    const std::size_t need = arena_align_up(buffers_[id].bytes + kArenaOverread);
    // Candidate offsets: 0 and the end of every conflicting placed buffer; take the lowest fit.
    std::vector<std::pair<std::size_t, std::size_t>> busy;
    for (int p : placed) {
      if (lifetimes_overlap(id, p))
        busy.emplace_back(buffers_[p].offset,
                          buffers_[p].offset + arena_align_up(buffers_[p].bytes + kArenaOverread));
    }
    std::sort(busy.begin(), busy.end());
    std::size_t candidate = 0;
    for (const auto& [b, e] : busy) {
      if (candidate + need <= b) break;
      candidate = std::max(candidate, e);
    }
    buffers_[id].offset = candidate;
    total_ = std::max(total_, candidate + need);
    placed.push_back(id);
  }
  return total_;
}

void Arena::Free::operator()(std::byte* p) const noexcept { std::free(p); }

namespace {

constexpr double kGiB = 1024.0 * 1024.0 * 1024.0;

std::string gib_text(std::size_t bytes) {
  char text[32];
  std::snprintf(text, sizeof text, "%.1f GiB", static_cast<double>(bytes) / kGiB);
  return text;
}

std::size_t physical_memory_bytes() noexcept {
  const long pages = sysconf(_SC_PHYS_PAGES);
  const long page_size = sysconf(_SC_PAGESIZE);
  if (pages <= 0 || page_size <= 0) return 0;  // unknown: only kMaxArenaBytes applies
  return static_cast<std::size_t>(pages) * static_cast<std::size_t>(page_size);
}

}  // namespace

void check_arena_size(std::size_t bytes) {
  // The arena is pre-faulted, so one that the allocator grants beyond physical memory ends in
  // the OOM killer, and one it refuses in a bare std::bad_alloc: neither names the cause.
  const std::size_t physical = physical_memory_bytes();
  const std::size_t usable = physical == 0 ? kMaxArenaBytes
                                           : std::min(kMaxArenaBytes, physical / 2);
  if (bytes > usable) {
    throw std::runtime_error("the inference arena for this input size needs " +
                             std::to_string(bytes) + " bytes (" + gib_text(bytes) +
                             "), more than the " + gib_text(usable) + " allowed (" +
                             gib_text(kMaxArenaBytes) + " at most, half of the " +
                             gib_text(physical) + " of physical memory): use a smaller input size");
  }
}

Arena::Arena(std::size_t bytes) : size_(bytes) {
  check_arena_size(bytes);
  // Transparent huge pages where the kernel offers them on request (THP "madvise" mode, the
  // Debian default): the network's tensors are tens of MB, streamed layer after layer, and
  // with 4 KiB pages the TLB misses cost the convolutions up to a third of their time.
  constexpr std::size_t kHugePage = 2u << 20;
  const std::size_t rounded =
      (std::max<std::size_t>(bytes, kArenaAlignment) + kHugePage - 1) / kHugePage * kHugePage;
  auto* p = static_cast<std::byte*>(std::aligned_alloc(kHugePage, rounded));
  if (p == nullptr) throw std::bad_alloc();
#ifdef MADV_HUGEPAGE
  (void)madvise(p, rounded, MADV_HUGEPAGE);  // advice only: without THP, plain pages
#endif
  std::memset(p, 0, rounded);  // pre-faults every page now rather than in the first frame
  data_.reset(p);
}

}  // namespace ldn::core::nn
