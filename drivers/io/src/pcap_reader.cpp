#include <pcap/pcap.h>

#include <array>
#include <cerrno>
#include <cstdio>
#include <cstring>
#include <fstream>
#include <stdexcept>
#include <string>
#include <system_error>

#include "bytes.hpp"
#include "ldn/drivers/io/pcap.hpp"

namespace ldn::drivers::io {

namespace {

using detail::load_be16;
using detail::load_be32;
using detail::load_le32;

constexpr std::uint16_t kEtherTypeIpv4 = 0x0800;
constexpr std::uint16_t kEtherTypeVlan = 0x8100;
constexpr std::uint16_t kEtherTypeQinQ = 0x88A8;
constexpr std::uint16_t kEtherTypeQinQOld = 0x9100;
constexpr std::uint32_t kAfInet = 2;  // AF_INET is 2 on every BSD and on Linux
constexpr std::uint8_t kProtocolUdp = 17;
constexpr int kMaxVlanTags = 4;

// libpcap reports DLT_* values, which differ from the LINKTYPE_* stored in the file for a few
// types (DLT_RAW is 12 or 14 depending on the platform); map back to the file's value.
std::uint32_t link_type_of(int dlt) noexcept {
  switch (dlt) {
    case DLT_NULL: return kLinkTypeNull;
    case DLT_EN10MB: return kLinkTypeEthernet;
    case DLT_RAW: return kLinkTypeRaw;
    case DLT_LOOP: return kLinkTypeLoop;
    case DLT_LINUX_SLL: return kLinkTypeLinuxSll;
    case DLT_IPV4: return kLinkTypeIpv4;
    case DLT_LINUX_SLL2: return kLinkTypeLinuxSll2;
    default: return 0xFFFFFFFFU;
  }
}

enum class Parse : std::uint8_t { kIpv4, kOther, kTruncated, kMalformed };

constexpr std::uint32_t kPcapngSectionHeader = 0x0A0D0D0A;

bool is_pcapng(const std::filesystem::path& path) {
  std::ifstream in(path, std::ios::binary);
  std::array<std::uint8_t, 4> magic{};
  in.read(reinterpret_cast<char*>(magic.data()), magic.size());
  return in && load_le32(magic.data()) == kPcapngSectionHeader;
}

// pcapng timestamps are 64-bit counts of the interface's unit, so libpcap can hand out seconds up
// to year 2554; nanoseconds since 1970 in an int64 end in 2262.
bool to_nanoseconds(const timeval& ts, std::int64_t& out) noexcept {
  return !__builtin_mul_overflow(std::int64_t{ts.tv_sec}, std::int64_t{1'000'000'000}, &out) &&
         !__builtin_add_overflow(out, std::int64_t{ts.tv_usec}, &out);
}

}  // namespace

struct PcapReader::Impl {
  std::filesystem::path path;
  UdpFilter filter;
  pcap_t* handle = nullptr;
  int dlt = -1;
  bool at_end = false;
  bool pcapng = false;
  /// The first libpcap error since open(): why reading stopped early, or the first block read
  /// past. Empty after a clean read.
  std::array<char, PCAP_ERRBUF_SIZE> error{};
  long last_error_position = -1;  ///< file offset at the last error read past
  Ipv4Reassembler reassembler;
  PcapStats stats;

  Impl(const std::filesystem::path& p, UdpFilter f, ReassemblerConfig r)
      : path(p), filter(f), reassembler(r) {}
  ~Impl() { close(); }

  void close() noexcept {
    if (handle != nullptr) pcap_close(handle);
    handle = nullptr;
  }

  void open() {
    const std::string name = path.string();
    std::error_code ec;
    const bool exists = std::filesystem::exists(path, ec);
    if (ec) throw std::runtime_error(name + ": cannot access: " + ec.message());
    if (!exists) throw std::runtime_error(name + ": no such file");
    if (std::filesystem::is_directory(path, ec)) {
      throw std::runtime_error(name + ": is a directory, not a pcap file");
    }
    char errbuf[PCAP_ERRBUF_SIZE] = {};
    // Nanosecond precision: libpcap scales microsecond files up, so one code path serves both.
    handle =
        pcap_open_offline_with_tstamp_precision(name.c_str(), PCAP_TSTAMP_PRECISION_NANO, errbuf);
    if (handle == nullptr) {
      throw std::runtime_error(name + ": cannot read as pcap/pcapng: " + errbuf);
    }
    dlt = pcap_datalink(handle);
    if (link_type_of(dlt) == 0xFFFFFFFFU) {
      const char* dlt_name = pcap_datalink_val_to_name(dlt);
      close();
      throw std::runtime_error(
          name + ": unsupported link type " + std::to_string(dlt) + " (" +
          (dlt_name != nullptr ? dlt_name : "unknown") +
          "); supported: Ethernet, Linux SLL/SLL2, raw IPv4, BSD loopback/NULL");
    }
    pcapng = is_pcapng(path);
    at_end = false;
    error[0] = '\0';
    last_error_position = -1;
  }

  // pcapng blocks carry their own length, so after libpcap refuses one block (a packet on an
  // interface never described, an interface of a second link type) the next block is still
  // found. Classic pcap has no such framing; nor is there a next block at the end of the file.
  // An error that did not move the file position would repeat forever.
  bool can_read_past_error() noexcept {
    if (!pcapng) return false;
    std::FILE* file = pcap_file(handle);
    if (file == nullptr || std::feof(file) != 0 || std::ferror(file) != 0) return false;
    const long position = std::ftell(file);
    if (position < 0 || position <= last_error_position) return false;
    last_error_position = position;
    return true;
  }

  // Finds the IPv4 header behind the link-layer header.
  Parse network_offset(const std::uint8_t* data, std::size_t size,
                       std::size_t& offset) const noexcept {
    switch (dlt) {
      case DLT_EN10MB: {
        if (size < 14) return Parse::kTruncated;
        std::uint16_t type = load_be16(data + 12);
        offset = 14;
        for (int tags = 0;
             type == kEtherTypeVlan || type == kEtherTypeQinQ || type == kEtherTypeQinQOld;
             ++tags) {
          if (tags == kMaxVlanTags) return Parse::kMalformed;
          if (size < offset + 4) return Parse::kTruncated;
          type = load_be16(data + offset + 2);
          offset += 4;
        }
        return type == kEtherTypeIpv4 ? Parse::kIpv4 : Parse::kOther;
      }
      case DLT_LINUX_SLL:
        if (size < 16) return Parse::kTruncated;
        offset = 16;
        return load_be16(data + 14) == kEtherTypeIpv4 ? Parse::kIpv4 : Parse::kOther;
      case DLT_LINUX_SLL2:
        if (size < 20) return Parse::kTruncated;
        offset = 20;
        return load_be16(data) == kEtherTypeIpv4 ? Parse::kIpv4 : Parse::kOther;
      case DLT_NULL:
        // The family is in the capturing host's byte order, which the file does not record.
        if (size < 4) return Parse::kTruncated;
        offset = 4;
        return (load_le32(data) == kAfInet || load_be32(data) == kAfInet) ? Parse::kIpv4
                                                                          : Parse::kOther;
      case DLT_LOOP:
        if (size < 4) return Parse::kTruncated;
        offset = 4;
        return load_be32(data) == kAfInet ? Parse::kIpv4 : Parse::kOther;
      case DLT_RAW:
      case DLT_IPV4:
        if (size < 1) return Parse::kTruncated;
        offset = 0;
        // Raw IP may carry IPv6 too.
        return (data[0] >> 4) == 4 ? Parse::kIpv4 : Parse::kOther;
      default: return Parse::kOther;
    }
  }

  void sync_stats() noexcept {
    const ReassemblerStats& r = reassembler.stats();
    stats.fragments = r.fragments;
    stats.reassembled = r.reassembled;
    stats.reassembly_failed = r.failed();
  }

  bool finish() noexcept {
    at_end = true;
    reassembler.abandon_all();
    sync_stats();
    return false;
  }

  // One record; true when `out` holds an accepted datagram.
  bool handle_record(const pcap_pkthdr& header, const std::uint8_t* data, UdpPacket& out) noexcept {
    ++stats.frames;
    std::int64_t timestamp_ns = 0;
    if (!to_nanoseconds(header.ts, timestamp_ns)) {
      ++stats.malformed;
      return false;
    }
    const std::size_t size = header.caplen;
    const bool cut_short = header.caplen < header.len;
    auto bad = [&](Parse kind) {
      if (kind == Parse::kTruncated || cut_short) {
        ++stats.truncated;
      } else {
        ++stats.malformed;
      }
      return false;
    };

    std::size_t offset = 0;
    const Parse link = network_offset(data, size, offset);
    if (link == Parse::kOther) {
      ++stats.non_udp;
      return false;
    }
    if (link != Parse::kIpv4) return bad(link);

    const std::uint8_t* ip = data + offset;
    const std::size_t available = size - offset;
    if (available < 20) return bad(Parse::kTruncated);
    if ((ip[0] >> 4) != 4) return bad(Parse::kMalformed);
    const std::size_t header_bytes = std::size_t{ip[0] & 0x0FU} * 4;
    std::size_t total_length = load_be16(ip + 2);
    if (header_bytes < 20 || total_length < header_bytes) return bad(Parse::kMalformed);
    if (header_bytes > available) return bad(cut_short ? Parse::kTruncated : Parse::kMalformed);
    if (ip[9] != kProtocolUdp) {
      ++stats.non_udp;
      return false;
    }
    const std::uint16_t flags_offset = load_be16(ip + 6);
    const bool fragmented = (flags_offset & 0x3FFFU) != 0;
    // Ethernet pads short frames, so bytes beyond total_length are normal; fewer are not,
    // except for one real quirk: Velodyne position packets claim the IP length of a data
    // packet. A complete, unfragmented record is then decoded by its UDP length.
    if (total_length > available) {
      if (cut_short) return bad(Parse::kTruncated);
      if (fragmented) return bad(Parse::kMalformed);
      ++stats.length_mismatch;
      total_length = available;
    }

    Ipv4Fragment fragment;
    fragment.src_ip = load_be32(ip + 12);
    fragment.dst_ip = load_be32(ip + 16);
    fragment.protocol = ip[9];
    fragment.id = load_be16(ip + 4);
    fragment.offset_bytes = std::uint32_t{flags_offset & 0x1FFFU} * 8;
    fragment.more_fragments = (flags_offset & 0x2000U) != 0;
    fragment.payload =
        std::span<const std::uint8_t>(ip + header_bytes, total_length - header_bytes);
    fragment.timestamp_ns = timestamp_ns;

    std::span<const std::uint8_t> datagram;
    const ReassemblyStatus status = reassembler.add(fragment, datagram);
    if (status != ReassemblyStatus::kComplete) return false;

    if (datagram.size() < 8) return bad(Parse::kMalformed);
    const std::size_t udp_length = load_be16(datagram.data() + 4);
    if (udp_length < 8 || udp_length > datagram.size()) return bad(Parse::kMalformed);

    out.payload = datagram.subspan(8, udp_length - 8);
    out.timestamp_ns = fragment.timestamp_ns;
    out.src_ip = fragment.src_ip;
    out.dst_ip = fragment.dst_ip;
    out.src_port = load_be16(datagram.data());
    out.dst_port = load_be16(datagram.data() + 2);
    if (!filter.accepts(out)) {
      ++stats.filtered_out;
      return false;
    }
    ++stats.udp_packets;
    return true;
  }

  bool next(UdpPacket& out) noexcept {
    if (at_end || handle == nullptr) return false;
    for (;;) {
      pcap_pkthdr* header = nullptr;
      const u_char* data = nullptr;
      const int rc = pcap_next_ex(handle, &header, &data);
      if (rc == PCAP_ERROR_BREAK) return finish();
      if (rc == PCAP_ERROR) {
        if (error[0] == '\0') std::snprintf(error.data(), error.size(), "%s", pcap_geterr(handle));
        if (can_read_past_error()) {
          ++stats.unreadable;
          continue;
        }
        // A record header promising more bytes than the file holds: the rest is unreadable.
        ++stats.truncated;
        return finish();
      }
      if (rc != 1) continue;
      if (handle_record(*header, data, out)) {
        sync_stats();
        return true;
      }
    }
  }
};

PcapReader::PcapReader(const std::filesystem::path& path, UdpFilter filter,
                       ReassemblerConfig reassembly)
    : impl_(std::make_unique<Impl>(path, filter, reassembly)) {
  impl_->open();
}

PcapReader::~PcapReader() = default;
PcapReader::PcapReader(PcapReader&&) noexcept = default;
PcapReader& PcapReader::operator=(PcapReader&&) noexcept = default;

bool PcapReader::next(UdpPacket& out) noexcept { return impl_ && impl_->next(out); }

void PcapReader::rewind() {
  impl_->close();
  impl_->reassembler.clear();
  impl_->open();
}

const PcapStats& PcapReader::stats() const noexcept { return impl_->stats; }
const ReassemblerStats& PcapReader::reassembly_stats() const noexcept {
  return impl_->reassembler.stats();
}
std::uint32_t PcapReader::link_type() const noexcept { return link_type_of(impl_->dlt); }
const std::filesystem::path& PcapReader::path() const noexcept { return impl_->path; }
std::string_view PcapReader::error() const noexcept { return impl_->error.data(); }

}  // namespace ldn::drivers::io
