#pragma once
/// @file stream_router.hpp
/// @brief From UDP datagrams of any number of sensors to one decoder per sensor.
///
/// A capture (or a socket) can carry several sensors, on one port or several, and each sensor
/// sends more than lidar data (Velodyne position packets, Ouster IMU packets). The router keys
/// sensors by source address, asks the registered vendors (vendor_registry.hpp), in order,
/// which of them claims the first lidar packet of a new source, creates the sensor's decoder
/// through that vendor, and routes every later datagram of that source to it. Nothing is
/// silently discarded: datagrams that belong to no sensor are counted per source.
///
/// A vendor may need several lidar packets to build a decoder (a Velodyne stream without a
/// configured rpm measures its rotation rate from its first packets): the stream is then held
/// back until they arrived, and the held packets are decoded in order; nothing is lost. A
/// stream that ends (flush) or goes quiet (poll) before that is decoded with what arrived.
///
/// Creating a decoder allocates (once per sensor, when its geometry becomes known); routing
/// afterwards does not. Not thread-safe: one thread routes.

#include <cstdint>
#include <filesystem>
#include <memory>
#include <optional>
#include <span>
#include <string>
#include <vector>

#include "ldn/drivers/decoder.hpp"
#include "ldn/drivers/io/pcap.hpp"
#include "ldn/drivers/vendor.hpp"

namespace ldn::drivers {

/// One sensor found in the stream.
struct SensorStream {
  std::uint32_t id = 0;       ///< index in order of appearance; FrameInfo::sensor_id
  std::uint32_t address = 0;  ///< IPv4 source address, host order
  std::uint16_t port = 0;     ///< UDP destination port of its lidar packets
  std::unique_ptr<Decoder> decoder;
};

/// Datagrams of a source that matched no sensor (no metadata, unknown size, no lidar yet).
struct UnroutedSource {
  std::uint32_t address = 0;
  std::uint16_t port = 0;
  std::uint32_t size = 0;  ///< size of the first such datagram
  std::uint64_t packets = 0;
};

class StreamRouter {
 public:
  /// Makes every vendor's part of the router (the Ouster one loads its metadata) and validates
  /// the options: a model no vendor accepts is an error.
  /// @throw std::runtime_error naming the file or option at fault.
  explicit StreamRouter(RouterOptions options);
  ~StreamRouter();
  StreamRouter(const StreamRouter&) = delete;
  StreamRouter& operator=(const StreamRouter&) = delete;

  /// Routes one datagram. Returns the decoder's status, or kForeign when it reached no decoder.
  /// May throw std::runtime_error only while creating a sensor's decoder (a sensor whose
  /// calibration does not fit, an HDL-64E without calibration): the stream cannot be decoded.
  PacketStatus route(const io::UdpPacket& packet, FrameSink& sink);

  /// Releases frames whose sensors went quiet (gap timeout), for every sensor, and decodes the
  /// packets of held-back streams that went quiet (a decoder that cannot be created then is
  /// reported in warnings()).
  void poll(std::int64_t now_ns, FrameSink& sink) noexcept;
  /// End of stream: decodes held-back packets and releases every frame in progress.
  /// May throw std::runtime_error, as route() does, while creating a held-back sensor's decoder.
  void flush(FrameSink& sink);

  [[nodiscard]] const std::vector<SensorStream>& sensors() const noexcept { return sensors_; }
  [[nodiscard]] const std::vector<UnroutedSource>& unrouted() const noexcept { return unrouted_; }
  /// Decoder warnings collected at creation (a model override that contradicts the packets, ...).
  [[nodiscard]] const std::vector<std::string>& warnings() const noexcept { return warnings_; }

 private:
  struct PendingStream;
  SensorStream* find_sensor(std::uint32_t address, std::uint16_t port) noexcept;
  PendingStream* find_pending(std::uint32_t address, std::uint16_t port) noexcept;
  /// The vendor that claims `packet` as the first lidar packet of a new sensor, or null.
  [[nodiscard]] VendorStreams* claiming_vendor(const io::UdpPacket& packet) const noexcept;
  /// Creates the sensor through `vendor`; null when the vendor finds no sensor that fits.
  SensorStream* add_sensor(std::uint32_t address, std::uint16_t port, VendorStreams& vendor,
                           std::span<const std::span<const std::uint8_t>> lidar_packets);
  /// Builds the decoder of a held-back stream and decodes what it held.
  void release_pending(std::size_t index, FrameSink& sink);
  void count_unrouted(const io::UdpPacket& packet);

  RouterOptions options_;
  std::vector<std::unique_ptr<VendorStreams>> vendors_;  ///< in registry order
  std::vector<PendingStream> pending_;
  std::vector<SensorStream> sensors_;
  std::vector<UnroutedSource> unrouted_;
  std::vector<std::string> warnings_;
};

}  // namespace ldn::drivers
