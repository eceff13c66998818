#pragma once
/// @file image.hpp
/// @brief An 8-bit RGB raster and its PNG file (libpng): what `lidar-denoise render` draws on.
///
/// Offline tool code: allocates freely; file errors throw std::runtime_error naming the path.

#include <cstdint>
#include <filesystem>
#include <span>
#include <vector>

namespace ldn::viz {

struct Rgb {
  std::uint8_t r = 0, g = 0, b = 0;
  friend bool operator==(const Rgb&, const Rgb&) = default;
};

/// Row-major, top row first.
class Image {
 public:
  Image() = default;
  Image(std::uint32_t width, std::uint32_t height, Rgb fill = {});

  [[nodiscard]] std::uint32_t width() const noexcept { return width_; }
  [[nodiscard]] std::uint32_t height() const noexcept { return height_; }
  [[nodiscard]] Rgb at(std::uint32_t x, std::uint32_t y) const noexcept {
    return pixels_[static_cast<std::size_t>(y) * width_ + x];
  }
  void set(std::uint32_t x, std::uint32_t y, Rgb colour) noexcept {
    pixels_[static_cast<std::size_t>(y) * width_ + x] = colour;
  }
  [[nodiscard]] std::span<const Rgb> pixels() const noexcept { return pixels_; }

 private:
  std::uint32_t width_ = 0, height_ = 0;
  std::vector<Rgb> pixels_;
};

/// Writes `image` as an 8-bit RGB PNG. @throw std::runtime_error("<path>: ...") when the file
/// cannot be created or written (missing or read-only directory, full disk).
void write_png(const Image& image, const std::filesystem::path& path);

/// Reads a PNG of any bit depth and colour type as 8-bit RGB (alpha dropped, grey expanded).
/// @throw std::runtime_error("<path>: ...") for a missing file or one that is not a valid PNG.
[[nodiscard]] Image read_png(const std::filesystem::path& path);

}  // namespace ldn::viz
