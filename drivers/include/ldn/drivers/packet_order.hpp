#pragma once
/// @file packet_order.hpp
/// @brief What the vendor decoders share to cope with packets that do not arrive in order:
/// a fixed store of packets held back for later (Ouster's future-frame cache, Velodyne's
/// reorder window and restart candidates), and the rule that tells a sensor that started over
/// (reboot, replay, clock stepped back) from packets that are merely late.
///
/// Storage is allocated once by configure(); everything else is noexcept and allocates nothing.
/// Not thread-safe: one decoder, one thread.

#include <cstddef>
#include <cstdint>
#include <cstring>
#include <limits>
#include <span>
#include <vector>

namespace ldn::drivers {

/// Consecutive packets, consistent among themselves and all behind what the stream has already
/// passed, after which a decoder starts a new stream instead of calling them stale. Enough that
/// a burst of late or replayed packets does not restart a healthy stream, few enough that a
/// restart costs a few milliseconds of data at most (the candidates are held, then decoded).
inline constexpr std::uint32_t kRestartPackets = 4;

/// Whole packets held back, each with an ordering key (Ouster: frame id, Velodyne: sensor time)
/// and the time it was received.
class HeldPackets {
 public:
  static constexpr std::uint32_t npos = std::numeric_limits<std::uint32_t>::max();

  /// Room for `capacity` packets of `packet_size` bytes. Allocates; call at configure time.
  void configure(std::uint32_t capacity, std::size_t packet_size) {
    packet_size_ = packet_size;
    bytes_.assign(static_cast<std::size_t>(capacity) * packet_size, 0);
    slots_.assign(capacity, Slot{});
    used_ = 0;
  }

  [[nodiscard]] std::uint32_t capacity() const noexcept {
    return static_cast<std::uint32_t>(slots_.size());
  }
  [[nodiscard]] std::uint32_t size() const noexcept { return used_; }
  [[nodiscard]] bool empty() const noexcept { return used_ == 0; }
  [[nodiscard]] bool full() const noexcept { return used_ >= capacity(); }

  /// Copies the packet (packet_size bytes) in; returns its slot, or npos (nothing stored) when
  /// full.
  std::uint32_t push(const std::uint8_t* packet, std::int64_t key,
                     std::int64_t receive_ns) noexcept {
    for (std::uint32_t s = 0; s < capacity(); ++s) {
      Slot& slot = slots_[s];
      if (slot.full) continue;
      std::memcpy(bytes_.data() + static_cast<std::size_t>(s) * packet_size_, packet, packet_size_);
      slot = Slot{key, receive_ns, arrivals_++, true};
      ++used_;
      return s;
    }
    return npos;
  }

  /// The held packet with the smallest key, earliest arrival first among equal keys, or npos.
  /// `difference(a, b)` is the signed distance a - b of two keys (wrap-aware where keys wrap).
  template <class Difference>
  [[nodiscard]] std::uint32_t oldest(Difference difference) const noexcept {
    std::uint32_t best = npos;
    for (std::uint32_t s = 0; s < capacity(); ++s) {
      if (!slots_[s].full) continue;
      if (best == npos) {
        best = s;
        continue;
      }
      const auto d = difference(slots_[s].key, slots_[best].key);
      if (d < 0 || (d == 0 && slots_[s].arrival < slots_[best].arrival)) best = s;
    }
    return best;
  }
  /// Same, for keys that never wrap.
  [[nodiscard]] std::uint32_t oldest() const noexcept {
    return oldest([](std::int64_t a, std::int64_t b) { return a < b ? -1 : (a > b ? 1 : 0); });
  }

  [[nodiscard]] bool holds_key(std::int64_t key) const noexcept {
    for (const Slot& slot : slots_) {
      if (slot.full && slot.key == key) return true;
    }
    return false;
  }

  [[nodiscard]] const std::uint8_t* bytes(std::uint32_t slot) const noexcept {
    return bytes_.data() + static_cast<std::size_t>(slot) * packet_size_;
  }
  [[nodiscard]] std::span<const std::uint8_t> packet(std::uint32_t slot) const noexcept {
    return {bytes(slot), packet_size_};
  }
  [[nodiscard]] std::int64_t key(std::uint32_t slot) const noexcept { return slots_[slot].key; }
  [[nodiscard]] std::int64_t receive_ns(std::uint32_t slot) const noexcept {
    return slots_[slot].receive_ns;
  }

  /// Frees a slot. Its bytes stay readable until the next push().
  void erase(std::uint32_t slot) noexcept {
    if (slots_[slot].full) --used_;
    slots_[slot].full = false;
  }
  /// Empties the store; returns how many packets it held.
  std::uint32_t clear() noexcept {
    const std::uint32_t n = used_;
    for (Slot& slot : slots_) slot.full = false;
    used_ = 0;
    return n;
  }

 private:
  struct Slot {
    std::int64_t key = 0;
    std::int64_t receive_ns = 0;
    std::uint64_t arrival = 0;
    bool full = false;
  };
  std::size_t packet_size_ = 0;
  std::vector<std::uint8_t> bytes_;
  std::vector<Slot> slots_;
  std::uint32_t used_ = 0;
  std::uint64_t arrivals_ = 0;
};

/// Counts packets that are behind the stream and consistent among themselves (their keys lie
/// within `span` of the first of them); kRestartPackets of them in a row mean the sensor
/// started over. Any packet that fits the running stream breaks the run (reset()).
class RestartDetector {
 public:
  /// Observes a packet that is behind the stream. True once kRestartPackets consistent ones
  /// came in a row (the run then starts over); a key outside the run's span starts a new run.
  bool behind(std::int64_t key, std::int64_t span) noexcept {
    if (run_ == 0 || key < first_ - span || key > first_ + span) {
      first_ = key;
      run_ = 0;
    }
    ++run_;
    if (run_ < kRestartPackets) return false;
    run_ = 0;
    return true;
  }
  /// The packet just seen fits the running stream.
  void reset() noexcept { run_ = 0; }
  /// Packets in the current run (0 when none).
  [[nodiscard]] std::uint32_t run() const noexcept { return run_; }
  /// True when `key` would continue the current run.
  [[nodiscard]] bool continues(std::int64_t key, std::int64_t span) const noexcept {
    return run_ > 0 && key >= first_ - span && key <= first_ + span;
  }

 private:
  std::int64_t first_ = 0;
  std::uint32_t run_ = 0;
};

}  // namespace ldn::drivers
