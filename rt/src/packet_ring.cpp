#include "ldn/rt/packet_ring.hpp"

#include <bit>
#include <cstring>

namespace ldn::rt {

// Records are 8-byte aligned so that the header can be copied in and out as a whole.
struct PacketRing::Header {
  std::uint32_t size;  ///< payload bytes; kSkip marks padding up to the end of the buffer
  std::uint16_t src_port;
  std::uint16_t dst_port;
  std::uint32_t src_ip;
  std::uint32_t dst_ip;
  std::uint32_t stream_restart;  ///< UdpPacket::stream_restart
  std::int64_t timestamp_ns;
};

namespace {
constexpr std::uint32_t kSkip = 0xFFFFFFFFu;
constexpr std::size_t kAlign = 8;
constexpr std::size_t kMinCapacity = 128 * 1024;
constexpr std::size_t kHeaderBytes = 32;

constexpr std::size_t record_bytes(std::size_t payload) {
  return (kHeaderBytes + payload + kAlign - 1) & ~(kAlign - 1);
}
}  // namespace

PacketRing::PacketRing(std::size_t capacity_bytes)
    : buffer_(new std::uint8_t[std::bit_ceil(capacity_bytes < kMinCapacity ? kMinCapacity
                                                                           : capacity_bytes)]),
      mask_(std::bit_ceil(capacity_bytes < kMinCapacity ? kMinCapacity : capacity_bytes) - 1) {
  static_assert(sizeof(Header) == kHeaderBytes, "record_bytes() assumes kHeaderBytes");
}

bool PacketRing::push(const drivers::io::UdpPacket& packet) noexcept {
  const std::size_t capacity = mask_ + 1;
  if (packet.payload.size() > capacity / 4) return false;
  const std::size_t need = record_bytes(packet.payload.size());
  std::uint64_t tail = tail_.load(std::memory_order_relaxed);
  const std::uint64_t head = head_.load(std::memory_order_acquire);
  const std::size_t offset = static_cast<std::size_t>(tail) & mask_;
  const std::size_t to_end = capacity - offset;
  // A record never wraps: when it does not fit before the end, the tail of the buffer is
  // skipped, which needs that much extra room.
  const std::size_t total = need <= to_end ? need : need + to_end;
  if (capacity - (tail - head) < total) return false;
  if (need > to_end) {
    Header skip{};
    skip.size = kSkip;
    std::memcpy(buffer_.get() + offset, &skip, sizeof(std::uint32_t));
    tail += to_end;
  }
  Header header{};
  header.size = static_cast<std::uint32_t>(packet.payload.size());
  header.src_port = packet.src_port;
  header.dst_port = packet.dst_port;
  header.src_ip = packet.src_ip;
  header.dst_ip = packet.dst_ip;
  header.timestamp_ns = packet.timestamp_ns;
  header.stream_restart = packet.stream_restart ? 1u : 0u;
  std::uint8_t* record = buffer_.get() + (static_cast<std::size_t>(tail) & mask_);
  std::memcpy(record, &header, sizeof(header));
  if (!packet.payload.empty()) {
    std::memcpy(record + sizeof(header), packet.payload.data(), packet.payload.size());
  }
  tail_.store(tail + need, std::memory_order_release);
  return true;
}

bool PacketRing::peek(drivers::io::UdpPacket& out) noexcept {
  std::uint64_t head = head_.load(std::memory_order_relaxed);
  const std::uint64_t tail = tail_.load(std::memory_order_acquire);
  if (head == tail) return false;
  std::uint32_t size = 0;
  std::memcpy(&size, buffer_.get() + (static_cast<std::size_t>(head) & mask_), sizeof(size));
  std::size_t skipped = 0;
  if (size == kSkip) {
    skipped = (mask_ + 1) - (static_cast<std::size_t>(head) & mask_);
    head += skipped;
    if (head == tail) return false;  // cannot happen: a skip is always followed by a record
  }
  Header header{};
  const std::uint8_t* record = buffer_.get() + (static_cast<std::size_t>(head) & mask_);
  std::memcpy(&header, record, sizeof(header));
  out.payload = std::span<const std::uint8_t>(record + sizeof(header), header.size);
  out.timestamp_ns = header.timestamp_ns;
  out.stream_restart = header.stream_restart != 0;
  out.src_ip = header.src_ip;
  out.dst_ip = header.dst_ip;
  out.src_port = header.src_port;
  out.dst_port = header.dst_port;
  pending_ = skipped + record_bytes(header.size);
  return true;
}

void PacketRing::pop() noexcept {
  if (pending_ == 0) return;
  head_.store(head_.load(std::memory_order_relaxed) + pending_, std::memory_order_release);
  pending_ = 0;
}

bool PacketRing::empty() const noexcept {
  return head_.load(std::memory_order_acquire) == tail_.load(std::memory_order_acquire);
}

std::size_t PacketRing::used() const noexcept {
  return static_cast<std::size_t>(tail_.load(std::memory_order_acquire) -
                                  head_.load(std::memory_order_acquire));
}

}  // namespace ldn::rt
