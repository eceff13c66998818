#pragma once
// Network faults made from a clean stream, for the decoders' fault tests: reordering within a
// window, a stream fed again (sensor restart, replayed capture), a clock step.

#include <algorithm>
#include <cstddef>
#include <cstdint>
#include <numeric>
#include <random>
#include <vector>

namespace ldn::test {

/// Arrival order of `n` packets reordered within `window`: packet i arrives at the rank of
/// i + u, u uniform in [0, window] (ties keep the order), so no packet arrives more than
/// `window` places from its own, and most are displaced.
inline std::vector<std::size_t> reordered_within(std::size_t n, std::size_t window,
                                                 std::uint32_t seed) {
  std::mt19937 rng(seed);
  std::uniform_real_distribution<double> jitter(0.0, static_cast<double>(window) + 0.999);
  std::vector<double> key(n);
  for (std::size_t i = 0; i < n; ++i) key[i] = static_cast<double>(i) + jitter(rng);
  std::vector<std::size_t> order(n);
  std::iota(order.begin(), order.end(), std::size_t{0});
  std::stable_sort(order.begin(), order.end(),
                   [&](std::size_t a, std::size_t b) { return key[a] < key[b]; });
  return order;
}

/// Packets in the arrival order `order`; the k-th to arrive gets the receive time of the k-th
/// in the clean stream (a network reorders packets, the host still stamps them as they come).
template <class Packet>
std::vector<Packet> rearranged(const std::vector<Packet>& packets,
                               const std::vector<std::size_t>& order) {
  std::vector<Packet> out;
  out.reserve(order.size());
  for (std::size_t k = 0; k < order.size(); ++k) {
    out.push_back(packets[order[k]]);
    out.back().time_ns = packets[k].time_ns;
  }
  return out;
}

/// The stream, then the same stream again after `silence_ns`, receive times continuing: a
/// sensor that was power-cycled (its clock starts over), or a capture replayed twice.
template <class Packet>
std::vector<Packet> fed_twice(const std::vector<Packet>& packets, std::int64_t silence_ns) {
  std::vector<Packet> out = packets;
  if (packets.empty()) return out;
  const std::int64_t shift = packets.back().time_ns - packets.front().time_ns + silence_ns;
  for (Packet p : packets) {
    p.time_ns += shift;
    out.push_back(std::move(p));
  }
  return out;
}

}  // namespace ldn::test
