#pragma once
/// @file fuzz_input.hpp
/// @brief What the fuzz targets share: the fuzzer's bytes read as option bytes and
/// length-prefixed records, and an in-memory file for the readers that open a path.
#include <sys/mman.h>
#include <unistd.h>

#include <cstddef>
#include <cstdint>
#include <filesystem>
#include <optional>
#include <span>
#include <stdexcept>
#include <string>
#include <vector>

namespace ldn::fuzz {

/// Consumes an input from the front. Packet targets see it as one option byte then records of
/// a u16 little-endian length and that many bytes (the last one may be cut short): so an input
/// is a sequence of datagrams of any size, as a socket delivers them.
class FuzzInput {
 public:
  FuzzInput(const std::uint8_t* data, std::size_t size) noexcept : rest_(data, size) {}

  /// The next byte, 0 once the input is used up.
  std::uint8_t take_byte() noexcept {
    if (rest_.empty()) return 0;
    const std::uint8_t b = rest_[0];
    rest_ = rest_.subspan(1);
    return b;
  }

  /// The next record, nullopt at the end of the input.
  std::optional<std::span<const std::uint8_t>> next_record() noexcept {
    if (rest_.size() < 2) return std::nullopt;
    const std::size_t length = rest_[0] | (static_cast<std::size_t>(rest_[1]) << 8);
    rest_ = rest_.subspan(2);
    const std::span<const std::uint8_t> record = rest_.first(std::min(length, rest_.size()));
    rest_ = rest_.subspan(record.size());
    return record;
  }

  [[nodiscard]] std::span<const std::uint8_t> rest() const noexcept { return rest_; }

 private:
  std::span<const std::uint8_t> rest_;
};

/// Appends `record` in FuzzInput's framing (seed corpus writer).
inline void append_record(std::vector<std::uint8_t>& out, std::span<const std::uint8_t> record) {
  const std::size_t length = std::min<std::size_t>(record.size(), 0xFFFF);
  out.push_back(static_cast<std::uint8_t>(length & 0xFF));
  out.push_back(static_cast<std::uint8_t>(length >> 8));
  out.insert(out.end(), record.begin(), record.begin() + static_cast<std::ptrdiff_t>(length));
}

/// A memfd rewritten with each input, for readers that take a path: they open
/// /proc/self/fd/N as they would a file, and nothing is left on disk when the fuzzer dies.
class MemoryFile {
 public:
  explicit MemoryFile(const char* name) : fd_(memfd_create(name, 0)) {
    if (fd_ < 0) throw std::runtime_error(std::string("memfd_create failed for ") + name);
    path_ = "/proc/self/fd/" + std::to_string(fd_);
  }
  ~MemoryFile() { close(fd_); }
  MemoryFile(const MemoryFile&) = delete;
  MemoryFile& operator=(const MemoryFile&) = delete;

  /// Replaces the content with `bytes` and returns the path to open.
  const std::filesystem::path& write(std::span<const std::uint8_t> bytes) {
    if (ftruncate(fd_, 0) != 0) throw std::runtime_error("memfd truncate failed");
    std::size_t done = 0;
    while (done < bytes.size()) {
      const ssize_t n =
          pwrite(fd_, bytes.data() + done, bytes.size() - done, static_cast<off_t>(done));
      if (n <= 0) throw std::runtime_error("memfd write failed");
      done += static_cast<std::size_t>(n);
    }
    return path_;
  }

 private:
  int fd_;
  std::filesystem::path path_;
};

}  // namespace ldn::fuzz
