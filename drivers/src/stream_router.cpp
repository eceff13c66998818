#include "ldn/drivers/stream_router.hpp"

#include <stdexcept>
#include <utility>

#include "ldn/drivers/vendor_registry.hpp"

namespace ldn::drivers {

/// A stream held back until its vendor has the lidar packets it builds the decoder from.
struct StreamRouter::PendingStream {
  struct Held {
    std::vector<std::uint8_t> bytes;
    std::int64_t time_ns = 0;
  };
  std::uint32_t address = 0;
  std::uint16_t port = 0;
  VendorStreams* vendor = nullptr;
  std::vector<Held> packets;  ///< every datagram of the source, in arrival order
  std::size_t lidar_packets = 0;
};

StreamRouter::StreamRouter(RouterOptions options) : options_(std::move(options)) {
  if (!options_.model.empty() && vendor_accepting(options_.model) == nullptr) {
    throw std::runtime_error("unknown sensor model '" + options_.model +
                             "' (known: " + model_names() + ")");
  }
  for (const auto& vendor : vendors()) vendors_.push_back(vendor.make_streams(options_));
}

StreamRouter::~StreamRouter() = default;

SensorStream* StreamRouter::find_sensor(std::uint32_t address, std::uint16_t port) noexcept {
  SensorStream* same_address = nullptr;
  for (auto& sensor : sensors_) {
    if (sensor.address != address) continue;
    if (sensor.port == port) return &sensor;
    if (same_address == nullptr) same_address = &sensor;
  }
  return same_address;
}

StreamRouter::PendingStream* StreamRouter::find_pending(std::uint32_t address,
                                                        std::uint16_t port) noexcept {
  PendingStream* same_address = nullptr;
  for (auto& pending : pending_) {
    if (pending.address != address) continue;
    if (pending.port == port) return &pending;
    if (same_address == nullptr) same_address = &pending;
  }
  return same_address;
}

VendorStreams* StreamRouter::claiming_vendor(const io::UdpPacket& packet) const noexcept {
  for (const auto& vendor : vendors_) {
    if (vendor->claims(packet.payload)) return vendor.get();
  }
  return nullptr;
}

SensorStream* StreamRouter::add_sensor(
    std::uint32_t address, std::uint16_t port, VendorStreams& vendor,
    std::span<const std::span<const std::uint8_t>> lidar_packets) {
  const auto id = static_cast<std::uint32_t>(sensors_.size());
  auto decoder = vendor.make_decoder(lidar_packets, port, id, warnings_);
  if (decoder == nullptr) return nullptr;
  SensorStream sensor;
  sensor.id = id;
  sensor.address = address;
  sensor.port = port;
  sensor.decoder = std::move(decoder);
  sensors_.push_back(std::move(sensor));
  return &sensors_.back();
}

void StreamRouter::release_pending(std::size_t index, FrameSink& sink) {
  PendingStream pending = std::move(pending_[index]);
  pending_.erase(pending_.begin() + static_cast<std::ptrdiff_t>(index));
  std::vector<std::span<const std::uint8_t>> lidar;
  for (const auto& held : pending.packets) {
    if (pending.vendor->is_lidar(held.bytes)) lidar.emplace_back(held.bytes);
  }
  SensorStream* sensor = add_sensor(pending.address, pending.port, *pending.vendor, lidar);
  for (const auto& held : pending.packets) {
    if (sensor != nullptr) {
      sensor->decoder->feed(held.bytes, held.time_ns, sink);
      continue;
    }
    io::UdpPacket packet;
    packet.src_ip = pending.address;
    packet.dst_port = pending.port;
    packet.payload = held.bytes;
    count_unrouted(packet);
  }
}

void StreamRouter::count_unrouted(const io::UdpPacket& packet) {
  for (auto& source : unrouted_) {
    if (source.address == packet.src_ip && source.port == packet.dst_port) {
      ++source.packets;
      return;
    }
  }
  unrouted_.push_back(UnroutedSource{packet.src_ip, packet.dst_port,
                                     static_cast<std::uint32_t>(packet.payload.size()), 1});
}

PacketStatus StreamRouter::route(const io::UdpPacket& packet, FrameSink& sink) {
  // A sensor is its source address and lidar port; its auxiliary packets (Velodyne position on
  // 8308, Ouster IMU) come from the same address, possibly to another port. Lidar data from a
  // known address to a new port is a second sensor behind the same address (e.g. a replay).
  SensorStream* sensor = find_sensor(packet.src_ip, packet.dst_port);
  if (sensor != nullptr && sensor->port == packet.dst_port) {
    return sensor->decoder->feed(packet.payload, packet.timestamp_ns, sink);
  }
  PendingStream* pending = find_pending(packet.src_ip, packet.dst_port);
  VendorStreams* vendor = claiming_vendor(packet);
  if (pending != nullptr && (pending->port == packet.dst_port || vendor == nullptr)) {
    pending->packets.push_back(
        {{packet.payload.begin(), packet.payload.end()}, packet.timestamp_ns});
    if (pending->vendor->is_lidar(packet.payload) &&
        ++pending->lidar_packets >= pending->vendor->probe_packets()) {
      release_pending(static_cast<std::size_t>(pending - pending_.data()), sink);
    }
    return PacketStatus::kOk;
  }
  if (vendor != nullptr) {
    if (vendor->probe_packets() <= 1) {
      const std::span<const std::uint8_t> first[] = {packet.payload};
      sensor = add_sensor(packet.src_ip, packet.dst_port, *vendor, first);
    } else {
      PendingStream held;
      held.address = packet.src_ip;
      held.port = packet.dst_port;
      held.vendor = vendor;
      held.packets.push_back({{packet.payload.begin(), packet.payload.end()}, packet.timestamp_ns});
      held.lidar_packets = 1;
      pending_.push_back(std::move(held));
      return PacketStatus::kOk;
    }
  }
  if (sensor == nullptr) {
    count_unrouted(packet);
    return PacketStatus::kForeign;
  }
  return sensor->decoder->feed(packet.payload, packet.timestamp_ns, sink);
}

void StreamRouter::poll(std::int64_t now_ns, FrameSink& sink) noexcept {
  const auto quiet_ns = static_cast<std::int64_t>(options_.gap_timeout_s * 1e9);
  for (std::size_t i = pending_.size(); i-- > 0;) {
    if (now_ns - pending_[i].packets.back().time_ns > quiet_ns) {
      try {
        release_pending(i, sink);
      } catch (const std::exception& e) {
        warnings_.push_back(e.what());
      }
    }
  }
  for (auto& sensor : sensors_) sensor.decoder->poll(now_ns, sink);
}

void StreamRouter::flush(FrameSink& sink) {
  while (!pending_.empty()) release_pending(pending_.size() - 1, sink);
  for (auto& sensor : sensors_) sensor.decoder->flush(sink);
}

}  // namespace ldn::drivers
