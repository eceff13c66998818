#include "ldn/rt/mcap_writer.hpp"

#include <fcntl.h>
#include <unistd.h>
#include <zlib.h>
#include <zstd.h>

#include <algorithm>
#include <cerrno>
#include <cstring>
#include <limits>
#include <stdexcept>

namespace ldn::rt {
namespace {

constexpr std::uint8_t kMagic[] = {0x89, 'M', 'C', 'A', 'P', 0x30, '\r', '\n'};

enum Opcode : std::uint8_t {
  kHeader = 0x01,
  kFooter = 0x02,
  kSchema = 0x03,
  kChannel = 0x04,
  kMessage = 0x05,
  kChunk = 0x06,
  kMessageIndex = 0x07,
  kChunkIndex = 0x08,
  kStatistics = 0x0B,
  kSummaryOffset = 0x0E,
  kDataEnd = 0x0F,
};

/// Little-endian record builder over a reused byte vector.
class Bytes {
 public:
  void clear() noexcept { b_.clear(); }
  void reserve(std::size_t n) { b_.reserve(n); }
  void u8(std::uint8_t v) { b_.push_back(v); }
  void u16(std::uint16_t v) { le(v, 2); }
  void u32(std::uint32_t v) { le(v, 4); }
  void u64(std::uint64_t v) { le(v, 8); }
  void raw(std::span<const std::uint8_t> s) { b_.insert(b_.end(), s.begin(), s.end()); }
  void str(const std::string& s) {
    u32(static_cast<std::uint32_t>(s.size()));
    b_.insert(b_.end(), s.begin(), s.end());
  }
  /// Starts a record; end_record() fills in its content length.
  std::size_t begin_record(std::uint8_t opcode) {
    u8(opcode);
    const std::size_t at = b_.size();
    u64(0);
    return at;
  }
  void end_record(std::size_t at) { patch_u64(at, b_.size() - at - 8); }
  void patch_u32(std::size_t at, std::uint32_t v) { patch(at, v, 4); }
  void patch_u64(std::size_t at, std::uint64_t v) { patch(at, v, 8); }
  [[nodiscard]] std::size_t size() const noexcept { return b_.size(); }
  [[nodiscard]] std::span<const std::uint8_t> view() const noexcept { return b_; }
  [[nodiscard]] const std::uint8_t* data() const noexcept { return b_.data(); }

 private:
  void le(std::uint64_t v, int n) {
    for (int i = 0; i < n; ++i) b_.push_back(static_cast<std::uint8_t>(v >> (8 * i)));
  }
  void patch(std::size_t at, std::uint64_t v, int n) {
    for (int i = 0; i < n; ++i) b_[at + i] = static_cast<std::uint8_t>(v >> (8 * i));
  }
  std::vector<std::uint8_t> b_;
};

std::uint32_t crc32_update(std::uint32_t crc, std::span<const std::uint8_t> bytes) {
  // zlib's length is a uInt: feed large spans in pieces.
  while (!bytes.empty()) {
    const std::size_t n = std::min<std::size_t>(bytes.size(), 1u << 30);
    crc = static_cast<std::uint32_t>(::crc32(crc, bytes.data(), static_cast<uInt>(n)));
    bytes = bytes.subspan(n);
  }
  return crc;
}

struct ChunkIndexEntry {
  std::uint64_t start = 0, end = 0, offset = 0, length = 0;
  std::vector<std::pair<std::uint16_t, std::uint64_t>> message_index_offsets;
  std::uint64_t message_index_length = 0, compressed = 0, uncompressed = 0;
};

}  // namespace

McapCompression parse_mcap_compression(const std::string& text) {
  if (text == "zstd") return McapCompression::kZstd;
  if (text == "none") return McapCompression::kNone;
  throw std::runtime_error("--record-compression: expected zstd or none, got '" + text + "'");
}

const char* to_string(McapCompression compression) noexcept {
  return compression == McapCompression::kZstd ? "zstd" : "none";
}

struct McapWriter::Impl {
  std::filesystem::path path;
  McapWriterOptions options;
  int fd = -1;
  bool closed = false;
  std::uint64_t offset = 0;    // bytes written so far
  std::uint32_t data_crc = 0;  // over everything before DataEnd
  bool in_data = true;

  Bytes scratch;           // one record at a time
  Bytes schemas_channels;  // the same records again, for the summary
  Bytes chunk;             // uncompressed records of the open chunk
  std::vector<std::uint8_t> compressed;
  ZSTD_CCtx* zstd = nullptr;
  std::uint64_t chunk_start = 0, chunk_end = 0;
  std::uint64_t chunk_messages = 0;
  std::uint16_t schema_count = 0, channel_count = 0;
  // Per channel (index = channel id): this chunk's (log time, offset) pairs, total count.
  std::vector<std::vector<std::pair<std::uint64_t, std::uint64_t>>> message_index;
  std::vector<std::uint64_t> channel_messages;
  std::vector<ChunkIndexEntry> chunk_indexes;
  std::uint64_t message_start = std::numeric_limits<std::uint64_t>::max(), message_end = 0;
  std::uint64_t messages = 0;

  void emit(std::span<const std::uint8_t> bytes) {
    if (in_data) data_crc = crc32_update(data_crc, bytes);
    const std::uint8_t* p = bytes.data();
    std::size_t left = bytes.size();
    while (left > 0) {
      const ssize_t n = ::write(fd, p, left);
      if (n < 0 && errno == EINTR) continue;
      if (n <= 0) {
        throw std::runtime_error(path.string() + ": write failed: " + std::strerror(errno));
      }
      p += n;
      left -= static_cast<std::size_t>(n);
    }
    offset += bytes.size();
  }

  void write_chunk();
  void write_summary();
};

McapWriter::McapWriter(const std::filesystem::path& path, const McapWriterOptions& options)
    : impl_(std::make_unique<Impl>()) {
  Impl& m = *impl_;
  m.path = path;
  m.options = options;
  m.fd = ::open(path.c_str(), O_WRONLY | O_CREAT | O_TRUNC | O_CLOEXEC, 0644);
  if (m.fd < 0) {
    throw std::runtime_error(path.string() + ": cannot create: " + std::strerror(errno));
  }
  if (options.compression == McapCompression::kZstd) m.zstd = ZSTD_createCCtx();
  m.chunk.reserve(options.chunk_bytes + (1u << 20));
  m.message_index.resize(1);
  m.channel_messages.resize(1);
  try {
    m.emit(kMagic);
    const std::size_t at = m.scratch.begin_record(kHeader);
    m.scratch.str(options.profile);
    m.scratch.str(options.library);
    m.scratch.end_record(at);
    m.emit(m.scratch.view());
    stats_.bytes = m.offset;
  } catch (...) {
    ::close(m.fd);
    ZSTD_freeCCtx(m.zstd);
    throw;
  }
}

McapWriter::~McapWriter() {
  try {
    close();
  } catch (...) {  // NOLINT(bugprone-empty-catch): nowhere to report it; close() did
  }
  if (impl_->fd >= 0) ::close(impl_->fd);
  ZSTD_freeCCtx(impl_->zstd);
}

std::uint16_t McapWriter::add_schema(const std::string& name, const std::string& encoding,
                                     const std::string& data) {
  Impl& m = *impl_;
  if (m.messages > 0) throw std::logic_error("McapWriter: schema added after a message");
  const std::uint16_t id = ++m.schema_count;
  m.scratch.clear();
  const std::size_t at = m.scratch.begin_record(kSchema);
  m.scratch.u16(id);
  m.scratch.str(name);
  m.scratch.str(encoding);
  m.scratch.str(data);  // uint32-prefixed bytes: the same layout as a string
  m.scratch.end_record(at);
  m.emit(m.scratch.view());
  m.schemas_channels.raw(m.scratch.view());
  stats_.bytes = m.offset;
  return id;
}

std::uint16_t McapWriter::add_channel(std::uint16_t schema_id, const std::string& topic,
                                      const std::string& message_encoding,
                                      const std::map<std::string, std::string>& metadata) {
  Impl& m = *impl_;
  if (m.messages > 0) throw std::logic_error("McapWriter: channel added after a message");
  const std::uint16_t id = ++m.channel_count;
  m.scratch.clear();
  const std::size_t at = m.scratch.begin_record(kChannel);
  m.scratch.u16(id);
  m.scratch.u16(schema_id);
  m.scratch.str(topic);
  m.scratch.str(message_encoding);
  const std::size_t map_at = m.scratch.size();
  m.scratch.u32(0);
  for (const auto& [key, value] : metadata) {
    m.scratch.str(key);
    m.scratch.str(value);
  }
  m.scratch.patch_u32(map_at, static_cast<std::uint32_t>(m.scratch.size() - map_at - 4));
  m.scratch.end_record(at);
  m.emit(m.scratch.view());
  m.schemas_channels.raw(m.scratch.view());
  m.message_index.resize(id + 1u);
  m.message_index[id].reserve(1024);
  m.channel_messages.resize(id + 1u);
  stats_.bytes = m.offset;
  return id;
}

void McapWriter::write_message(std::uint16_t channel_id, std::uint32_t sequence,
                               std::uint64_t log_time_ns, std::uint64_t publish_time_ns,
                               std::span<const std::span<const std::uint8_t>> parts) {
  Impl& m = *impl_;
  if (channel_id == 0 || channel_id > m.channel_count) {
    throw std::logic_error("McapWriter: unknown channel " + std::to_string(channel_id));
  }
  if (m.chunk_messages == 0) {
    m.chunk_start = log_time_ns;
    m.chunk_end = log_time_ns;
  }
  m.message_index[channel_id].emplace_back(log_time_ns, m.chunk.size());
  const std::size_t at = m.chunk.begin_record(kMessage);
  m.chunk.u16(channel_id);
  m.chunk.u32(sequence);
  m.chunk.u64(log_time_ns);
  m.chunk.u64(publish_time_ns);
  for (const auto& part : parts) m.chunk.raw(part);
  m.chunk.end_record(at);
  m.chunk_start = std::min(m.chunk_start, log_time_ns);
  m.chunk_end = std::max(m.chunk_end, log_time_ns);
  m.message_start = std::min(m.message_start, log_time_ns);
  m.message_end = std::max(m.message_end, log_time_ns);
  ++m.chunk_messages;
  ++m.messages;
  ++m.channel_messages[channel_id];
  ++stats_.messages;
  if (m.chunk.size() >= m.options.chunk_bytes) flush_chunk();
}

void McapWriter::Impl::write_chunk() {
  std::span<const std::uint8_t> records = chunk.view();
  const std::uint32_t crc = crc32_update(0, records);
  const std::string compression = zstd != nullptr ? "zstd" : "";
  if (zstd != nullptr) {
    const std::size_t bound = ZSTD_compressBound(records.size());
    if (compressed.size() < bound) compressed.resize(bound);
    const std::size_t n = ZSTD_compressCCtx(zstd, compressed.data(), compressed.size(),
                                            records.data(), records.size(), options.zstd_level);
    if (ZSTD_isError(n)) {
      throw std::runtime_error(path.string() + ": zstd: " + ZSTD_getErrorName(n));
    }
    records = std::span<const std::uint8_t>(compressed.data(), n);
  }
  ChunkIndexEntry index;
  index.start = chunk_start;
  index.end = chunk_end;
  index.offset = offset;
  index.compressed = records.size();
  index.uncompressed = chunk.size();
  scratch.clear();
  const std::size_t at = scratch.begin_record(kChunk);
  scratch.u64(chunk_start);
  scratch.u64(chunk_end);
  scratch.u64(chunk.size());
  scratch.u32(crc);
  scratch.str(compression);
  scratch.u64(records.size());
  scratch.patch_u64(at, scratch.size() - at - 8 + records.size());
  emit(scratch.view());
  emit(records);
  index.length = offset - index.offset;

  const std::uint64_t indexes_start = offset;
  for (std::uint16_t ch = 1; ch < message_index.size(); ++ch) {
    auto& entries = message_index[ch];
    if (entries.empty()) continue;
    index.message_index_offsets.emplace_back(ch, offset);
    scratch.clear();
    const std::size_t mi = scratch.begin_record(kMessageIndex);
    scratch.u16(ch);
    scratch.u32(static_cast<std::uint32_t>(entries.size() * 16));
    for (const auto& [time, at_offset] : entries) {
      scratch.u64(time);
      scratch.u64(at_offset);
    }
    scratch.end_record(mi);
    emit(scratch.view());
    entries.clear();
  }
  index.message_index_length = offset - indexes_start;
  chunk_indexes.push_back(std::move(index));
  chunk.clear();
  chunk_messages = 0;
}

void McapWriter::flush_chunk() {
  Impl& m = *impl_;
  if (m.closed || m.chunk_messages == 0) return;
  m.write_chunk();
  stats_.chunks = m.chunk_indexes.size();
  stats_.bytes = m.offset;
}

void McapWriter::Impl::write_summary() {
  struct Group {
    std::uint8_t opcode;
    std::uint64_t start, length;
  };
  std::vector<Group> groups;
  Bytes& s = scratch;
  s.clear();
  const std::uint64_t summary_start = offset;
  // Schemas then channels, exactly as in the data section.
  if (schemas_channels.size() > 0) {
    std::uint64_t schemas_length = 0;
    std::span<const std::uint8_t> all = schemas_channels.view();
    for (std::size_t at = 0; at < all.size();) {
      std::uint64_t len = 0;
      for (int i = 0; i < 8; ++i) len |= std::uint64_t{all[at + 1 + i]} << (8 * i);
      if (all[at] == kSchema) schemas_length += 9 + len;
      at += 9 + len;
    }
    if (schemas_length > 0) groups.push_back({kSchema, summary_start, schemas_length});
    if (all.size() > schemas_length) {
      groups.push_back({kChannel, summary_start + schemas_length, all.size() - schemas_length});
    }
    s.raw(all);
  }
  const std::uint64_t stats_start = summary_start + s.size();
  std::size_t at = s.begin_record(kStatistics);
  s.u64(messages);
  s.u16(schema_count);
  s.u32(channel_count);
  s.u32(0);  // attachments
  s.u32(0);  // metadata
  s.u32(static_cast<std::uint32_t>(chunk_indexes.size()));
  s.u64(messages > 0 ? message_start : 0);
  s.u64(message_end);
  const std::size_t counts_at = s.size();
  s.u32(0);
  for (std::uint16_t ch = 1; ch < channel_messages.size(); ++ch) {
    s.u16(ch);
    s.u64(channel_messages[ch]);
  }
  s.patch_u32(counts_at, static_cast<std::uint32_t>(s.size() - counts_at - 4));
  s.end_record(at);
  groups.push_back({kStatistics, stats_start, summary_start + s.size() - stats_start});
  const std::uint64_t chunk_indexes_start = summary_start + s.size();
  for (const auto& c : chunk_indexes) {
    at = s.begin_record(kChunkIndex);
    s.u64(c.start);
    s.u64(c.end);
    s.u64(c.offset);
    s.u64(c.length);
    s.u32(static_cast<std::uint32_t>(c.message_index_offsets.size() * 10));
    for (const auto& [ch, off] : c.message_index_offsets) {
      s.u16(ch);
      s.u64(off);
    }
    s.u64(c.message_index_length);
    s.str(zstd != nullptr ? "zstd" : "");
    s.u64(c.compressed);
    s.u64(c.uncompressed);
    s.end_record(at);
  }
  if (!chunk_indexes.empty()) {
    groups.push_back(
        {kChunkIndex, chunk_indexes_start, summary_start + s.size() - chunk_indexes_start});
  }
  const std::uint64_t summary_offset_start = summary_start + s.size();
  for (const auto& g : groups) {
    at = s.begin_record(kSummaryOffset);
    s.u8(g.opcode);
    s.u64(g.start);
    s.u64(g.length);
    s.end_record(at);
  }
  // The summary CRC covers the summary, the offsets and the footer up to its own field.
  s.u8(kFooter);
  s.u64(20);
  s.u64(summary_start);
  s.u64(summary_offset_start);
  s.u32(crc32_update(0, s.view()));
  s.raw(kMagic);
  emit(s.view());
}

void McapWriter::close() {
  Impl& m = *impl_;
  if (m.closed) return;
  m.closed = true;
  if (m.chunk_messages > 0) m.write_chunk();
  m.scratch.clear();
  const std::size_t at = m.scratch.begin_record(kDataEnd);
  const std::uint32_t data_crc = m.data_crc;
  m.in_data = false;
  m.scratch.u32(data_crc);
  m.scratch.end_record(at);
  m.emit(m.scratch.view());
  m.write_summary();
  stats_.chunks = m.chunk_indexes.size();
  stats_.bytes = m.offset;
  if (::close(m.fd) != 0) {
    m.fd = -1;
    throw std::runtime_error(m.path.string() + ": close failed: " + std::strerror(errno));
  }
  m.fd = -1;
}

}  // namespace ldn::rt
