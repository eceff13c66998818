#include <algorithm>
#include <array>
#include <cerrno>
#include <cstring>
#include <stdexcept>
#include <string>
#include <vector>

#include "bytes.hpp"
#include "ldn/drivers/io/pcap.hpp"

namespace ldn::drivers::io {

namespace {

using detail::store_be16;
using detail::store_be32;
using detail::store_le16;
using detail::store_le32;

constexpr std::uint32_t kMagicMicro = 0xA1B2C3D4U;
constexpr std::uint32_t kMagicNano = 0xA1B23C4DU;
constexpr std::uint32_t kSnapLength = 262144;
constexpr std::size_t kIpHeaderBytes = 20;
constexpr std::size_t kUdpHeaderBytes = 8;
constexpr std::size_t kMaxUdpPayload = 65535 - kIpHeaderBytes - kUdpHeaderBytes;
constexpr std::size_t kMinMtu = 68;  // RFC 791: every host must forward 68-byte datagrams

// Locally administered MAC addresses: recognisably synthetic.
constexpr std::array<std::uint8_t, 6> kDstMac = {0x02, 0x00, 0x00, 0x00, 0x00, 0x02};
constexpr std::array<std::uint8_t, 6> kSrcMac = {0x02, 0x00, 0x00, 0x00, 0x00, 0x01};

bool supported_link_type(std::uint32_t link_type) {
  switch (link_type) {
    case kLinkTypeNull:
    case kLinkTypeEthernet:
    case kLinkTypeRaw:
    case kLinkTypeLoop:
    case kLinkTypeLinuxSll:
    case kLinkTypeIpv4:
    case kLinkTypeLinuxSll2: return true;
    default: return false;
  }
}

// Writes the link-layer header for an IPv4 packet; returns its size.
std::size_t link_header(std::uint32_t link_type, std::uint8_t* out) {
  switch (link_type) {
    case kLinkTypeEthernet:
      std::memcpy(out, kDstMac.data(), 6);
      std::memcpy(out + 6, kSrcMac.data(), 6);
      store_be16(out + 12, 0x0800);
      return 14;
    case kLinkTypeLinuxSll:
      store_be16(out, 0);      // packet type: addressed to this host
      store_be16(out + 2, 1);  // ARPHRD_ETHER
      store_be16(out + 4, 6);  // address length
      std::memset(out + 6, 0, 8);
      std::memcpy(out + 6, kSrcMac.data(), 6);
      store_be16(out + 14, 0x0800);
      return 16;
    case kLinkTypeLinuxSll2:
      store_be16(out, 0x0800);
      store_be16(out + 2, 0);  // reserved
      store_be32(out + 4, 1);  // interface index
      store_be16(out + 8, 1);  // ARPHRD_ETHER
      out[10] = 0;             // packet type: addressed to this host
      out[11] = 6;             // address length
      std::memset(out + 12, 0, 8);
      std::memcpy(out + 12, kSrcMac.data(), 6);
      return 20;
    case kLinkTypeNull:
      store_le32(out, 2);  // AF_INET, in the (little-endian) byte order of this writer
      return 4;
    case kLinkTypeLoop: store_be32(out, 2); return 4;
    default: return 0;  // raw IPv4
  }
}

}  // namespace

PcapWriter::PcapWriter(const std::filesystem::path& path, std::uint32_t link_type,
                       TimestampPrecision precision)
    : path_(path), link_type_(link_type), precision_(precision) {
  if (!supported_link_type(link_type)) {
    throw std::invalid_argument(path.string() + ": PcapWriter does not support link type " +
                                std::to_string(link_type));
  }
  file_ = std::fopen(path.c_str(), "wb");
  if (file_ == nullptr) {
    throw std::runtime_error(path.string() + ": cannot create pcap file: " + std::strerror(errno));
  }
  std::array<std::uint8_t, 24> header{};
  store_le32(header.data(),
             precision == TimestampPrecision::kNanosecond ? kMagicNano : kMagicMicro);
  store_le16(header.data() + 4, 2);
  store_le16(header.data() + 6, 4);
  // thiszone and sigfigs stay 0
  store_le32(header.data() + 16, kSnapLength);
  store_le32(header.data() + 20, link_type);
  try {
    put(header.data(), header.size());
  } catch (...) {
    std::fclose(file_);
    file_ = nullptr;
    throw;
  }
}

PcapWriter::~PcapWriter() {
  if (file_ != nullptr) std::fclose(file_);
}

PcapWriter::PcapWriter(PcapWriter&& other) noexcept
    : path_(std::move(other.path_)),
      file_(other.file_),
      link_type_(other.link_type_),
      precision_(other.precision_),
      next_ip_id_(other.next_ip_id_),
      records_(other.records_) {
  other.file_ = nullptr;
}

PcapWriter& PcapWriter::operator=(PcapWriter&& other) noexcept {
  if (this != &other) {
    if (file_ != nullptr) std::fclose(file_);
    path_ = std::move(other.path_);
    file_ = other.file_;
    link_type_ = other.link_type_;
    precision_ = other.precision_;
    next_ip_id_ = other.next_ip_id_;
    records_ = other.records_;
    other.file_ = nullptr;
  }
  return *this;
}

void PcapWriter::put(const void* data, std::size_t size) {
  if (file_ == nullptr) throw std::runtime_error(path_.string() + ": pcap writer is closed");
  if (size != 0 && std::fwrite(data, 1, size, file_) != size) {
    throw std::runtime_error(path_.string() + ": write failed: " + std::strerror(errno));
  }
}

void PcapWriter::flush() {
  if (file_ != nullptr && std::fflush(file_) != 0) {
    throw std::runtime_error(path_.string() + ": flush failed: " + std::strerror(errno));
  }
}

void PcapWriter::close() {
  if (file_ == nullptr) return;
  std::FILE* file = file_;
  file_ = nullptr;
  if (std::fclose(file) != 0) {
    throw std::runtime_error(path_.string() + ": close failed: " + std::strerror(errno));
  }
}

void PcapWriter::write_record(std::span<const std::uint8_t> head,
                              std::span<const std::uint8_t> body, std::int64_t timestamp_ns,
                              std::uint32_t original_length) {
  if (timestamp_ns < 0) {
    throw std::invalid_argument(path_.string() + ": negative timestamp " +
                                std::to_string(timestamp_ns));
  }
  const std::size_t captured = head.size() + body.size();
  const auto seconds = static_cast<std::uint32_t>(timestamp_ns / 1'000'000'000);
  const auto nanos = static_cast<std::uint32_t>(timestamp_ns % 1'000'000'000);
  std::array<std::uint8_t, 16> record{};
  store_le32(record.data(), seconds);
  store_le32(record.data() + 4,
             precision_ == TimestampPrecision::kNanosecond ? nanos : nanos / 1000);
  store_le32(record.data() + 8, static_cast<std::uint32_t>(captured));
  store_le32(record.data() + 12,
             original_length != 0 ? original_length : static_cast<std::uint32_t>(captured));
  put(record.data(), record.size());
  put(head.data(), head.size());
  put(body.data(), body.size());
  ++records_;
}

void PcapWriter::write_raw(std::span<const std::uint8_t> frame, std::int64_t timestamp_ns,
                           std::uint32_t original_length) {
  write_record(frame, {}, timestamp_ns, original_length);
}

void PcapWriter::write(std::span<const std::uint8_t> payload, std::int64_t timestamp_ns,
                       std::uint32_t src_ip, std::uint16_t src_port, std::uint32_t dst_ip,
                       std::uint16_t dst_port, std::size_t mtu) {
  if (payload.size() > kMaxUdpPayload) {
    throw std::invalid_argument(path_.string() + ": UDP payload of " +
                                std::to_string(payload.size()) + " bytes exceeds " +
                                std::to_string(kMaxUdpPayload));
  }
  if (mtu < kMinMtu) {
    throw std::invalid_argument(path_.string() + ": mtu " + std::to_string(mtu) +
                                " is below the IPv4 minimum of 68");
  }
  std::vector<std::uint8_t> datagram(kUdpHeaderBytes + payload.size());
  store_be16(datagram.data(), src_port);
  store_be16(datagram.data() + 2, dst_port);
  store_be16(datagram.data() + 4, static_cast<std::uint16_t>(datagram.size()));
  store_be16(datagram.data() + 6, 0);  // no UDP checksum: optional over IPv4
  if (!payload.empty())
    std::memcpy(datagram.data() + kUdpHeaderBytes, payload.data(), payload.size());

  const std::uint16_t id = next_ip_id_++;
  const std::size_t max_chunk =
      datagram.size() + kIpHeaderBytes <= mtu ? datagram.size() : ((mtu - kIpHeaderBytes) / 8) * 8;

  std::array<std::uint8_t, 64> head{};
  for (std::size_t offset = 0; offset < datagram.size(); offset += max_chunk) {
    const std::size_t chunk = std::min(max_chunk, datagram.size() - offset);
    const bool more = offset + chunk < datagram.size();
    const std::size_t link_bytes = link_header(link_type_, head.data());
    std::uint8_t* ip = head.data() + link_bytes;
    ip[0] = 0x45;
    ip[1] = 0;
    store_be16(ip + 2, static_cast<std::uint16_t>(kIpHeaderBytes + chunk));
    store_be16(ip + 4, id);
    store_be16(ip + 6, static_cast<std::uint16_t>((more ? 0x2000U : 0U) | (offset / 8)));
    ip[8] = 64;  // TTL
    ip[9] = 17;  // UDP
    store_be16(ip + 10, 0);
    store_be32(ip + 12, src_ip);
    store_be32(ip + 16, dst_ip);
    store_be16(ip + 10, detail::ipv4_header_checksum(ip, kIpHeaderBytes));
    write_record(std::span<const std::uint8_t>(head.data(), link_bytes + kIpHeaderBytes),
                 std::span<const std::uint8_t>(datagram).subspan(offset, chunk), timestamp_ns, 0);
  }
}

}  // namespace ldn::drivers::io
