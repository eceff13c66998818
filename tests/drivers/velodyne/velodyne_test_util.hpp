#pragma once
// Helpers shared by the Velodyne tests: reading captures, collecting frames.

#include <cstdint>
#include <filesystem>
#include <memory>
#include <vector>

#include "ldn/core/range_image.hpp"
#include "ldn/drivers/decoder.hpp"
#include "ldn/drivers/frame_collector.hpp"
#include "ldn/drivers/io/pcap.hpp"
#include "ldn/drivers/velodyne/decoder.hpp"
#include "ldn/drivers/velodyne/encoder.hpp"

namespace ldn::test::velodyne {

struct CapturedPacket {
  std::vector<std::uint8_t> bytes;
  std::int64_t time_ns = 0;
  std::uint16_t dst_port = 0;
};

/// The payload, for the shared fault makers (tests/common/fault_table.hpp).
inline std::vector<std::uint8_t>& bytes_of(CapturedPacket& p) { return p.bytes; }
inline const std::vector<std::uint8_t>& bytes_of(const CapturedPacket& p) { return p.bytes; }

/// Every UDP payload of a capture, in file order.
inline std::vector<CapturedPacket> read_capture(const std::filesystem::path& path) {
  drivers::io::PcapReader reader(path);
  std::vector<CapturedPacket> out;
  drivers::io::UdpPacket pkt;
  while (reader.next(pkt)) {
    out.push_back({std::vector<std::uint8_t>(pkt.payload.begin(), pkt.payload.end()),
                   pkt.timestamp_ns, pkt.dst_port});
  }
  return out;
}

/// The first 1206-byte payload of a capture (nullptr if none).
inline const CapturedPacket* first_data_packet(const std::vector<CapturedPacket>& packets) {
  for (const CapturedPacket& p : packets) {
    if (p.bytes.size() == drivers::velodyne::kDataPacketSize) return &p;
  }
  return nullptr;
}

/// Decodes a whole capture (feed every packet, then flush).
struct DecodeResult {
  std::unique_ptr<drivers::velodyne::VelodyneDecoder> decoder;
  std::vector<core::RangeImage> frames;
};

inline DecodeResult decode_capture(const std::vector<CapturedPacket>& packets,
                                   const drivers::velodyne::DecoderConfig& config) {
  DecodeResult r;
  const CapturedPacket* first = first_data_packet(packets);
  if (first == nullptr) return r;
  // The factory estimates rpm and firing cycle from the first packets, as a live driver would
  // from its first few milliseconds.
  std::vector<std::span<const std::uint8_t>> head;
  for (const CapturedPacket& p : packets) {
    if (p.bytes.size() == drivers::velodyne::kDataPacketSize) head.emplace_back(p.bytes);
    if (head.size() == 32) break;
  }
  r.decoder = drivers::velodyne::make_decoder(config, head);
  drivers::FrameCollector sink;
  for (const CapturedPacket& p : packets) r.decoder->feed(p.bytes, p.time_ns, sink);
  r.decoder->flush(sink);
  r.frames = std::move(sink.frames);
  return r;
}

/// Two rotations of a VLP-16 at 600 rpm with every laser seeing a wall at 5 m.
inline std::vector<drivers::velodyne::EncodedPacket> vlp16_stream(
    drivers::velodyne::ReturnMode mode = drivers::velodyne::ReturnMode::kStrongest,
    drivers::velodyne::Model model = drivers::velodyne::Model::kVlp16) {
  namespace vd = drivers::velodyne;
  vd::EncoderConfig ec;
  ec.model = model;
  ec.return_mode = mode;
  ec.start_time_ns = 1'700'000'000'000'000'000LL;
  vd::Encoder enc(ec);
  vd::RawFirings raw;
  const std::uint32_t lasers = vd::laser_count(model);
  raw.cycles = 2 * 1809;
  raw.distance.assign(raw.cycles * lasers, 2500);
  raw.intensity.assign(raw.cycles * lasers, 40);
  raw.last_distance.assign(raw.cycles * lasers, 3000);
  raw.last_intensity.assign(raw.cycles * lasers, 20);
  // Every third firing has one echo only: strongest == last.
  for (std::size_t i = 0; i < raw.distance.size(); i += 3) {
    raw.last_distance[i] = raw.distance[i];
    raw.last_intensity[i] = raw.intensity[i];
  }
  return enc.encode_firings(raw);
}

}  // namespace ldn::test::velodyne
