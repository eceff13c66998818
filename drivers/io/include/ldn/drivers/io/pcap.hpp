#pragma once
/// @file pcap.hpp
/// @brief Reading UDP datagrams out of capture files, and writing such files for tests/tools.
///
/// PcapReader reads classic pcap and pcapng (through libpcap) with Ethernet (802.1Q/802.1ad
/// tags included), Linux cooked SLL and SLL2, raw IPv4, and BSD loopback/NULL link layers,
/// reassembles IPv4 fragments, and yields only complete UDP datagrams. Everything else is
/// skipped and counted; malformed records never crash it or make it read out of bounds.

#include <cstddef>
#include <cstdint>
#include <cstdio>
#include <filesystem>
#include <memory>
#include <span>
#include <string_view>

#include "ldn/drivers/io/ipv4_reassembler.hpp"
#include "ldn/drivers/io/udp_packet.hpp"

namespace ldn::drivers::io {

/// Reader counters, cumulative from construction (a rewind does not reset them).
struct PcapStats {
  std::uint64_t frames = 0;             ///< every record read from the file
  std::uint64_t udp_packets = 0;        ///< complete UDP datagrams returned by next()
  std::uint64_t non_udp = 0;            ///< other link/network/transport protocols
  std::uint64_t truncated = 0;          ///< records (or a last record) cut short, bad lengths
  std::uint64_t fragments = 0;          ///< IPv4 fragments seen
  std::uint64_t reassembled = 0;        ///< datagrams rebuilt from fragments
  std::uint64_t reassembly_failed = 0;  ///< overlap, oversize, timeout, eviction, incomplete at end
  std::uint64_t filtered_out = 0;       ///< complete UDP datagrams the filter rejected
  /// Bogus IPv4 version/IHL/lengths, bad UDP length, a timestamp beyond year 2262 (the end of
  /// int64 nanoseconds; pcapng can state later ones).
  std::uint64_t malformed = 0;
  /// Unfragmented IPv4 packets claiming more bytes than the complete record holds (Velodyne
  /// position packets do); decoded by their UDP length when it fits, else counted malformed.
  std::uint64_t length_mismatch = 0;
  /// pcapng blocks libpcap refuses though the file goes on (a packet naming an interface the file
  /// never described, an interface of another link type than the first): skipped, and the first
  /// such message kept in PcapReader::error().
  std::uint64_t unreadable = 0;
};

/// Link-layer header types (LINKTYPE_* values as stored in a pcap file header).
inline constexpr std::uint32_t kLinkTypeNull = 0;
inline constexpr std::uint32_t kLinkTypeEthernet = 1;
inline constexpr std::uint32_t kLinkTypeRaw = 101;
inline constexpr std::uint32_t kLinkTypeLoop = 108;
inline constexpr std::uint32_t kLinkTypeLinuxSll = 113;
inline constexpr std::uint32_t kLinkTypeIpv4 = 228;
inline constexpr std::uint32_t kLinkTypeLinuxSll2 = 276;

/// Sequential reader of UDP datagrams from a pcap or pcapng file.
/// Owns its libpcap handle and a reassembler (about 1 MiB, allocated in the constructor);
/// next() allocates nothing. Not thread-safe; movable (a moved-from reader may only be
/// destroyed or assigned to), not copyable.
class PcapReader {
 public:
  /// Opens `path`. @throw std::runtime_error("<path>: <reason>") when the file is missing,
  /// unreadable, not a pcap/pcapng file, or of an unsupported link type.
  explicit PcapReader(const std::filesystem::path& path, UdpFilter filter = {},
                      ReassemblerConfig reassembly = {});
  ~PcapReader();
  PcapReader(PcapReader&&) noexcept;
  PcapReader& operator=(PcapReader&&) noexcept;
  PcapReader(const PcapReader&) = delete;
  PcapReader& operator=(const PcapReader&) = delete;

  /// Reads up to the next complete UDP datagram the filter accepts. Returns false at the end of
  /// the file (or at a damaged record that makes the rest unreadable, counted as truncated).
  /// pcapng blocks libpcap refuses mid-file are read past and counted as unreadable.
  /// `out.payload` stays valid until the next call to next() or rewind().
  bool next(UdpPacket& out) noexcept;

  /// Goes back to the first packet (for looping). Drops fragments in flight; counters keep
  /// accumulating. @throw std::runtime_error if the file cannot be reopened.
  void rewind();

  [[nodiscard]] const PcapStats& stats() const noexcept;
  /// Counters of the reassembler (finer-grained than PcapStats::reassembly_failed).
  [[nodiscard]] const ReassemblerStats& reassembly_stats() const noexcept;
  /// LINKTYPE_* of the file.
  [[nodiscard]] std::uint32_t link_type() const noexcept;
  [[nodiscard]] const std::filesystem::path& path() const noexcept;
  /// libpcap's first error message since opening or rewinding: why next() stopped before the end
  /// of the file (e.g. "truncated dump file; ..."), or the first pcapng block it read past.
  /// Empty when the whole file was read. Valid until the next call to next() or rewind().
  [[nodiscard]] std::string_view error() const noexcept;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

enum class TimestampPrecision : std::uint8_t { kMicrosecond, kNanosecond };

/// Writes a classic pcap file. Not thread-safe; movable, not copyable.
class PcapWriter {
 public:
  /// Creates (truncates) `path` and writes the file header.
  /// `link_type` is one of the kLinkType* constants above; write() builds that link header.
  /// @throw std::runtime_error("<path>: <reason>") when the file cannot be created;
  ///        std::invalid_argument for an unsupported link type.
  explicit PcapWriter(const std::filesystem::path& path,
                      std::uint32_t link_type = kLinkTypeEthernet,
                      TimestampPrecision precision = TimestampPrecision::kNanosecond);
  ~PcapWriter();
  PcapWriter(PcapWriter&&) noexcept;
  PcapWriter& operator=(PcapWriter&&) noexcept;
  PcapWriter(const PcapWriter&) = delete;
  PcapWriter& operator=(const PcapWriter&) = delete;

  /// Writes one UDP datagram as link/IPv4/UDP frames, fragmenting at `mtu` (the IP packet size
  /// limit, default 1500) like a real NIC: every fragment but the last carries a multiple of 8
  /// payload bytes. Addresses are host byte order. Each datagram gets the next IP id.
  /// @throw std::invalid_argument for a payload over 65507 bytes, an mtu under 68, or a
  ///        negative timestamp; std::runtime_error on a write error.
  void write(std::span<const std::uint8_t> payload, std::int64_t timestamp_ns, std::uint32_t src_ip,
             std::uint16_t src_port, std::uint32_t dst_ip, std::uint16_t dst_port,
             std::size_t mtu = 1500);

  /// Writes raw link-layer bytes as one record (for tests that craft broken frames).
  /// `original_length` 0 means frame.size(); a larger value marks the record as truncated.
  void write_raw(std::span<const std::uint8_t> frame, std::int64_t timestamp_ns,
                 std::uint32_t original_length = 0);

  /// Flushes buffered records to the file. @throw std::runtime_error on a write error.
  void flush();
  /// Flushes and closes; further writes throw. Called by the destructor (which never throws).
  void close();

  [[nodiscard]] std::uint64_t records() const noexcept { return records_; }

 private:
  void write_record(std::span<const std::uint8_t> head, std::span<const std::uint8_t> body,
                    std::int64_t timestamp_ns, std::uint32_t original_length);
  void put(const void* data, std::size_t size);

  std::filesystem::path path_;
  std::FILE* file_ = nullptr;
  std::uint32_t link_type_ = kLinkTypeEthernet;
  TimestampPrecision precision_ = TimestampPrecision::kNanosecond;
  std::uint16_t next_ip_id_ = 1;
  std::uint64_t records_ = 0;
};

}  // namespace ldn::drivers::io
