#pragma once
/// @file mcap_writer.hpp
/// @brief An MCAP file writer (https://mcap.dev/spec, major version 0): chunked, indexed,
/// with CRCs, zstd or uncompressed chunks.
///
/// Layout written: magic, Header, every Schema and Channel record (added before the first
/// message), then Chunks, each followed by one Message Index record per channel it holds,
/// DataEnd (data section CRC), the summary section (Schemas, Channels, Statistics, Chunk
/// Indexes), Summary Offsets, Footer (summary CRC) and the closing magic.
///
/// Schemas and channels sit in the data section before any chunk, so that a file whose
/// writer was killed still gives a streaming reader every complete chunk: nothing a message
/// refers to is only in the summary. The file is written strictly in order (no seeks), so the
/// target may also be a pipe.
///
/// Allocation: the chunk buffers grow to the largest chunk once; after that writing a
/// message allocates nothing except one Chunk Index entry per chunk.
/// Thread-safety: none; one thread owns a writer.

#include <cstdint>
#include <filesystem>
#include <map>
#include <memory>
#include <span>
#include <string>
#include <vector>

namespace ldn::rt {

enum class McapCompression : std::uint8_t { kNone, kZstd };

/// "zstd" or "none". @throw std::runtime_error naming the accepted values.
[[nodiscard]] McapCompression parse_mcap_compression(const std::string& text);
[[nodiscard]] const char* to_string(McapCompression compression) noexcept;

struct McapWriterOptions {
  McapCompression compression = McapCompression::kZstd;
  /// A chunk is closed once its uncompressed records reach this size.
  std::size_t chunk_bytes = 4u << 20;
  int zstd_level = 1;  ///< fast: the recorder must keep up with the sensor on a small CPU
  std::string profile = "ros2";
  std::string library = "lidar-denoise";
};

struct McapWriterStats {
  std::uint64_t messages = 0;
  std::uint64_t chunks = 0;
  std::uint64_t bytes = 0;  ///< written to the file so far
};

class McapWriter {
 public:
  /// Creates (truncates) `path` and writes the magic and the Header record.
  /// @throw std::runtime_error naming the file and the system error.
  McapWriter(const std::filesystem::path& path, const McapWriterOptions& options);
  /// Closes the file as close() would, ignoring errors (a destructor cannot report them).
  ~McapWriter();
  McapWriter(const McapWriter&) = delete;
  McapWriter& operator=(const McapWriter&) = delete;

  /// Before the first message only. Returns the schema id (from 1).
  std::uint16_t add_schema(const std::string& name, const std::string& encoding,
                           const std::string& data);
  /// Before the first message only. Returns the channel id (from 1).
  std::uint16_t add_channel(std::uint16_t schema_id, const std::string& topic,
                            const std::string& message_encoding,
                            const std::map<std::string, std::string>& metadata = {});

  /// Appends one message whose data is the concatenation of `parts`; closes the chunk when it
  /// is full. @throw std::runtime_error on a write error (the file is then unusable).
  void write_message(std::uint16_t channel_id, std::uint32_t sequence, std::uint64_t log_time_ns,
                     std::uint64_t publish_time_ns,
                     std::span<const std::span<const std::uint8_t>> parts);

  /// Writes the open chunk (if it holds a message) and its message indexes now.
  void flush_chunk();
  /// Flushes, writes DataEnd, the summary and the footer, and closes the file. Idempotent.
  void close();

  [[nodiscard]] const McapWriterStats& stats() const noexcept { return stats_; }

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
  McapWriterStats stats_;
};

}  // namespace ldn::rt
