#pragma once
/// @file label_sidecar.hpp
/// @brief Per-pixel labels of a simulated capture, stored beside the pcap as `<pcap>.labels`.
///
/// One byte per pixel of every complete decoded frame, in the decoder's grid (0 = no return,
/// 1 = not snow, 2 = snow), frames in capture order; a dual-return capture has both layers,
/// indexed as core::RangeImage indexes them (layer 1 after layer 0).
/// Layout, integers little-endian:
/// - version 1 (one layer): "LDNLABEL" | u32 1 | u32 frames | u32 rows | u32 cols |
///   frames * rows * cols bytes;
/// - version 2: "LDNLABEL" | u32 2 | u32 frames | u32 rows | u32 cols | u32 layers |
///   frames * layers * rows * cols bytes.
/// One-layer sidecars are written as version 1, so existing files stay byte-identical.

#include <cstdint>
#include <filesystem>
#include <span>
#include <vector>

namespace ldn::core::dataset {

enum class PixelLabel : std::uint8_t { kNoReturn = 0, kNotSnow = 1, kSnow = 2 };

struct LabelSidecar {
  std::uint32_t rows = 0;
  std::uint32_t cols = 0;
  std::vector<std::vector<std::uint8_t>> frames;  ///< each layers * rows * cols PixelLabel values
  std::uint32_t layers = 1;                       ///< 1 or 2 (dual return)

  /// Labels of frame `f` (layers * rows * cols bytes).
  [[nodiscard]] std::span<const std::uint8_t> frame(std::size_t f) const { return frames.at(f); }
};

/// Writes `sidecar`. @throw std::invalid_argument when layers is not 1 or 2, a frame is not
/// layers * rows * cols bytes or holds a value above 2; std::runtime_error naming the file on an I/O failure.
void write_label_sidecar(const std::filesystem::path& path, const LabelSidecar& sidecar);

/// Reads a sidecar. @throw std::runtime_error naming the file for a missing file, a wrong magic
/// or version, a size that does not match the header, or a value above 2.
[[nodiscard]] LabelSidecar read_label_sidecar(const std::filesystem::path& path);

}  // namespace ldn::core::dataset
