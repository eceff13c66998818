#include "ldn/drivers/io/ipv4_reassembler.hpp"

#include <algorithm>
#include <cstring>
#include <stdexcept>

namespace ldn::drivers::io {

const char* to_string(ReassemblyStatus status) noexcept {
  switch (status) {
    case ReassemblyStatus::kComplete: return "complete";
    case ReassemblyStatus::kPending: return "pending";
    case ReassemblyStatus::kDuplicate: return "duplicate";
    case ReassemblyStatus::kOverlap: return "overlap";
    case ReassemblyStatus::kOversize: return "oversize";
    case ReassemblyStatus::kInvalid: return "invalid";
  }
  return "unknown";
}

Ipv4Reassembler::Ipv4Reassembler(ReassemblerConfig config) : config_(config) {
  if (config_.max_datagrams == 0) {
    throw std::invalid_argument("Ipv4Reassembler: max_datagrams must be at least 1");
  }
  if (config_.timeout_ns <= 0) {
    throw std::invalid_argument("Ipv4Reassembler: timeout_ns must be positive");
  }
  slots_.resize(config_.max_datagrams);
  storage_.resize(config_.max_datagrams * kMaxPayloadBytes);
}

std::uint8_t* Ipv4Reassembler::data(const Slot& slot) noexcept {
  const auto index = static_cast<std::size_t>(&slot - slots_.data());
  return storage_.data() + index * kMaxPayloadBytes;
}

void Ipv4Reassembler::release(Slot& slot) noexcept {
  slot.in_use = false;
  slot.total_known = false;
  slot.total = 0;
  slot.max_end = 0;
  slot.received = 0;
  slot.blocks.fill(0);
}

std::size_t Ipv4Reassembler::in_flight() const noexcept {
  return static_cast<std::size_t>(
      std::count_if(slots_.begin(), slots_.end(), [](const Slot& s) { return s.in_use; }));
}

void Ipv4Reassembler::expire(std::int64_t now_ns) noexcept {
  for (Slot& slot : slots_) {
    if (slot.in_use && now_ns - slot.first_ns > config_.timeout_ns) {
      ++stats_.timed_out;
      release(slot);
    }
  }
}

void Ipv4Reassembler::abandon_all() noexcept {
  for (Slot& slot : slots_) {
    if (slot.in_use) {
      ++stats_.abandoned;
      release(slot);
    }
  }
}

void Ipv4Reassembler::clear() noexcept {
  for (Slot& slot : slots_) {
    if (slot.in_use) release(slot);
  }
}

Ipv4Reassembler::Slot* Ipv4Reassembler::find_or_allocate(const Ipv4Fragment& f) noexcept {
  Slot* free_slot = nullptr;
  Slot* oldest = nullptr;
  for (Slot& slot : slots_) {
    if (!slot.in_use) {
      if (free_slot == nullptr) free_slot = &slot;
      continue;
    }
    if (slot.id == f.id && slot.src_ip == f.src_ip && slot.dst_ip == f.dst_ip &&
        slot.protocol == f.protocol) {
      return &slot;
    }
    if (oldest == nullptr || slot.first_ns < oldest->first_ns) oldest = &slot;
  }
  if (free_slot == nullptr) {
    // All slots busy: the oldest datagram is the least likely to still complete.
    ++stats_.evicted;
    release(*oldest);
    free_slot = oldest;
  }
  free_slot->in_use = true;
  free_slot->src_ip = f.src_ip;
  free_slot->dst_ip = f.dst_ip;
  free_slot->protocol = f.protocol;
  free_slot->id = f.id;
  free_slot->first_ns = f.timestamp_ns;
  return free_slot;
}

ReassemblyStatus Ipv4Reassembler::add(const Ipv4Fragment& f,
                                      std::span<const std::uint8_t>& out) noexcept {
  if (f.offset_bytes == 0 && !f.more_fragments) {
    out = f.payload;  // not a fragment: nothing to rebuild, no copy
    return ReassemblyStatus::kComplete;
  }
  ++stats_.fragments;
  const std::size_t length = f.payload.size();
  const std::size_t begin = f.offset_bytes;
  const std::size_t end = begin + length;
  if (end > kMaxPayloadBytes) {
    ++stats_.oversize;
    return ReassemblyStatus::kOversize;
  }
  // Only the last fragment may end off an 8-byte boundary; an empty one carries nothing.
  if (length == 0 || begin % 8 != 0 || (f.more_fragments && length % 8 != 0)) {
    ++stats_.invalid;
    return ReassemblyStatus::kInvalid;
  }

  expire(f.timestamp_ns);
  Slot& slot = *find_or_allocate(f);

  const bool conflicting_end =
      f.more_fragments ? (slot.total_known && end > slot.total)
                       : ((slot.total_known && slot.total != end) || slot.max_end > end);
  if (conflicting_end) {
    ++stats_.invalid;
    release(slot);
    return ReassemblyStatus::kInvalid;
  }

  const std::size_t first_block = begin / 8;
  const std::size_t last_block = (end + 7) / 8;  // exclusive
  std::size_t already = 0;
  for (std::size_t b = first_block; b < last_block; ++b) {
    already += (slot.blocks[b / 64] >> (b % 64)) & 1U;
  }
  if (already == last_block - first_block) {
    ++stats_.duplicates;
    return ReassemblyStatus::kDuplicate;
  }
  if (already != 0) {
    ++stats_.overlaps;
    release(slot);
    return ReassemblyStatus::kOverlap;
  }

  std::memcpy(data(slot) + begin, f.payload.data(), length);
  for (std::size_t b = first_block; b < last_block; ++b) {
    slot.blocks[b / 64] |= std::uint64_t{1} << (b % 64);
  }
  slot.received += static_cast<std::uint32_t>(length);
  slot.max_end = std::max(slot.max_end, static_cast<std::uint32_t>(end));
  if (!f.more_fragments) {
    slot.total = static_cast<std::uint32_t>(end);
    slot.total_known = true;
  }
  if (slot.total_known && slot.received == slot.total) {
    ++stats_.reassembled;
    out = std::span<const std::uint8_t>(data(slot), slot.total);
    // The bytes stay in place until this slot is reused, which is after the next add().
    release(slot);
    return ReassemblyStatus::kComplete;
  }
  return ReassemblyStatus::kPending;
}

}  // namespace ldn::drivers::io
