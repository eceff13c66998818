#include "ldn/drivers/stream_router.hpp"

#include <stdexcept>
#include <utility>

#include "ldn/drivers/ouster/decoder.hpp"
#include "ldn/drivers/ouster/metadata.hpp"
#include "ldn/drivers/velodyne/decoder.hpp"
#include "ldn/drivers/velodyne/model.hpp"

namespace ldn::drivers {

/// A Velodyne stream held back until its rotation rate is measured.
struct StreamRouter::PendingVelodyne {
  struct Held {
    std::vector<std::uint8_t> bytes;
    std::int64_t time_ns = 0;
  };
  std::uint32_t address = 0;
  std::uint16_t port = 0;
  std::vector<Held> packets;  ///< every datagram of the source, in arrival order
  std::size_t data_packets = 0;
};

/// An Ouster metadata file not yet bound to a sensor, and the lidar packet size it implies.
struct StreamRouter::OusterCandidate {
  ouster::SensorMetadata metadata;
  std::filesystem::path path;
  std::size_t lidar_packet_size = 0;
  bool bound = false;
};

StreamRouter::StreamRouter(RouterOptions options) : options_(std::move(options)) {
  if (!options_.velodyne_model.empty() &&
      !velodyne::model_from_name(options_.velodyne_model).has_value()) {
    throw std::runtime_error("unknown Velodyne model '" + options_.velodyne_model +
                             "' (known: VLP-16, VLP-16-HiRes, VLP-32C, HDL-32E, HDL-64E-S2, "
                             "HDL-64E-S3, VLS-128)");
  }
  if (!options_.velodyne_calibration.empty() &&
      !std::filesystem::exists(options_.velodyne_calibration)) {
    throw std::runtime_error(options_.velodyne_calibration.string() + ": no such file");
  }
  for (const auto& path : options_.ouster_metadata) {
    OusterCandidate candidate;
    candidate.metadata = ouster::load_metadata(path);
    candidate.path = path;
    candidate.lidar_packet_size = ouster::lidar_packet_size(candidate.metadata);
    ouster_candidates_.push_back(std::move(candidate));
  }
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

StreamRouter::PendingVelodyne* StreamRouter::find_pending(std::uint32_t address,
                                                          std::uint16_t port) noexcept {
  PendingVelodyne* same_address = nullptr;
  for (auto& pending : pending_) {
    if (pending.address != address) continue;
    if (pending.port == port) return &pending;
    if (same_address == nullptr) same_address = &pending;
  }
  return same_address;
}

bool StreamRouter::starts_new_sensor(const io::UdpPacket& packet) const noexcept {
  const std::size_t size = packet.payload.size();
  if (size == velodyne::kDataPacketSize) {
    // A 1206-byte datagram that no Velodyne layout explains is somebody else's traffic.
    return !options_.velodyne_model.empty() || velodyne::detect_model(packet.payload).has_value();
  }
  for (const auto& candidate : ouster_candidates_) {
    if (!candidate.bound && candidate.lidar_packet_size == size) return true;
  }
  return false;
}

SensorStream* StreamRouter::add_sensor(const io::UdpPacket& first,
                                       std::unique_ptr<Decoder> decoder) {
  SensorStream sensor;
  sensor.id = static_cast<std::uint32_t>(sensors_.size());
  sensor.address = first.src_ip;
  sensor.port = first.dst_port;
  sensor.decoder = std::move(decoder);
  sensors_.push_back(std::move(sensor));
  return &sensors_.back();
}

std::unique_ptr<Decoder> StreamRouter::create_velodyne(
    std::span<const std::span<const std::uint8_t>> first_data_packets) {
  velodyne::DecoderConfig config;
  if (!options_.velodyne_model.empty()) {
    config.model = velodyne::model_from_name(options_.velodyne_model);
  }
  config.calibration = options_.velodyne_calibration;
  config.rpm = options_.velodyne_rpm;
  config.cut_angle_deg = options_.cut_angle_deg;
  config.gap_timeout_s = options_.gap_timeout_s;
  config.dual = options_.keep_second_return ? velodyne::DualReturnPolicy::kBothLayers
                                            : velodyne::DualReturnPolicy::kStrongestOnly;
  config.sensor_id = static_cast<std::uint32_t>(sensors_.size());
  auto decoder = velodyne::make_decoder(config, first_data_packets);
  for (const auto& warning : decoder->warnings()) warnings_.push_back(warning);
  return decoder;
}

SensorStream* StreamRouter::create_ouster(const io::UdpPacket& packet) {
  // The first unbound metadata whose packet size fits, preferring a port match.
  OusterCandidate* match = nullptr;
  for (auto& candidate : ouster_candidates_) {
    if (candidate.bound || candidate.lidar_packet_size != packet.payload.size()) continue;
    if (match == nullptr || candidate.metadata.udp_port_lidar == packet.dst_port)
      match = &candidate;
  }
  if (match == nullptr) return nullptr;
  ouster::DecoderConfig config;
  config.keep_second_return = options_.keep_second_return;
  config.gap_timeout_s = options_.gap_timeout_s;
  config.sensor_id = static_cast<std::uint32_t>(sensors_.size());
  auto decoder = ouster::make_decoder(match->metadata, config);
  match->bound = true;
  return add_sensor(packet, std::move(decoder));
}

void StreamRouter::release_pending(std::size_t index, FrameSink& sink) {
  PendingVelodyne pending = std::move(pending_[index]);
  pending_.erase(pending_.begin() + static_cast<std::ptrdiff_t>(index));
  std::vector<std::span<const std::uint8_t>> data;
  for (const auto& held : pending.packets) {
    if (held.bytes.size() == velodyne::kDataPacketSize) data.emplace_back(held.bytes);
  }
  io::UdpPacket first;
  first.src_ip = pending.address;
  first.dst_port = pending.port;
  SensorStream* sensor = add_sensor(first, create_velodyne(data));
  for (const auto& held : pending.packets) {
    sensor->decoder->feed(held.bytes, held.time_ns, sink);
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
  PendingVelodyne* pending = find_pending(packet.src_ip, packet.dst_port);
  const bool lidar = starts_new_sensor(packet);
  if (pending != nullptr && (pending->port == packet.dst_port || !lidar)) {
    pending->packets.push_back(
        {{packet.payload.begin(), packet.payload.end()}, packet.timestamp_ns});
    if (packet.payload.size() == velodyne::kDataPacketSize &&
        ++pending->data_packets >= kRpmProbePackets) {
      release_pending(static_cast<std::size_t>(pending - pending_.data()), sink);
    }
    return PacketStatus::kOk;
  }
  if (lidar) {
    if (packet.payload.size() != velodyne::kDataPacketSize) {
      sensor = create_ouster(packet);
    } else if (options_.velodyne_rpm) {
      const std::span<const std::uint8_t> first[] = {packet.payload};
      sensor = add_sensor(packet, create_velodyne(first));
    } else {
      PendingVelodyne held;
      held.address = packet.src_ip;
      held.port = packet.dst_port;
      held.packets.push_back({{packet.payload.begin(), packet.payload.end()}, packet.timestamp_ns});
      held.data_packets = 1;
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
