#pragma once
/// @file range_image.hpp
/// @brief The ordered, destaggered range image every stage of the product works on.
///
/// Ownership and lifetime: a RangeImage owns its storage, allocated once by `allocate()` when
/// the sensor geometry is known. `clear()` resets the contents without touching capacity, and
/// `swap()` exchanges two images in O(1) without allocating, which is how decoders hand a
/// completed frame to their caller. Not thread-safe: one writer at a time.

#include <cstddef>
#include <cstdint>
#include <limits>
#include <span>
#include <vector>

namespace ldn::core {

/// What a pixel's return is, when a sensor reports more than one return per firing.
enum class ReturnType : std::uint8_t {
  kNone = 0,       ///< no return in this pixel
  kSingle = 1,     ///< the only return the sensor was configured to send
  kStrongest = 2,  ///< strongest of a dual-return pair
  kLast = 3,       ///< last of a dual-return pair
  kBoth = 4,       ///< strongest and last were the same echo
  kFirst = 5,      ///< first return (Ouster dual profiles)
  kSecond = 6,     ///< second return (Ouster dual profiles)
};

/// Shape of a range image: rows = beams sorted by elevation (row 0 = top beam), columns = the
/// azimuth bins of one rotation, layers = returns kept per pixel (1, or 2 for dual return).
struct RangeImageGeometry {
  std::uint32_t rows = 0;
  std::uint32_t cols = 0;
  std::uint32_t layers = 1;

  [[nodiscard]] std::size_t pixels_per_layer() const noexcept {
    return static_cast<std::size_t>(rows) * cols;
  }
  [[nodiscard]] std::size_t pixels() const noexcept { return pixels_per_layer() * layers; }
  friend bool operator==(const RangeImageGeometry&, const RangeImageGeometry&) = default;
};

/// Per-frame bookkeeping, filled by the decoder that assembled the frame.
struct FrameInfo {
  std::uint32_t sensor_id = 0;     ///< index of the sensor stream within the process
  std::uint64_t frame_id = 0;      ///< monotonically increasing per stream
  std::int64_t start_time_ns = 0;  ///< time of the first firing in the frame
  std::int64_t end_time_ns = 0;    ///< time of the last firing in the frame
  /// Host receive time of the first packet decoded into the frame (the receive stage's clock:
  /// the wall clock live, the capture or replay clock otherwise). ROS drivers stamp clouds
  /// with it when the sensor clock is not synchronised (no PTP/GPS).
  std::int64_t receive_time_ns = 0;
  std::uint32_t packets_received = 0;
  std::uint32_t packets_expected = 0;
  std::uint32_t columns_missing = 0;  ///< columns with no data at release time
  bool complete = false;              ///< every expected packet arrived
};

/// A return's time offset as RangeImage::time_offset_ns stores it, from its time after the frame
/// start: 0 for a return fired before the start, saturated at 2^32 - 1 ns (4.3 s; a frame
/// lasts at most 0.2 s, only a corrupted time more).
[[nodiscard]] constexpr std::uint32_t clamped_time_offset_ns(std::int64_t after_start_ns) noexcept {
  if (after_start_ns <= 0) return 0;
  constexpr auto kMax = static_cast<std::int64_t>(std::numeric_limits<std::uint32_t>::max());
  return static_cast<std::uint32_t>(after_start_ns < kMax ? after_start_ns : kMax);
}

/// Structure-of-arrays range image. Pixel (layer, row, col) lives at
/// `index(layer, row, col) = (layer * rows + row) * cols + col` in every per-pixel array.
/// A pixel without a return has range 0, xyz 0 and ReturnType::kNone: it is never a fake point;
/// exporters write NaN xyz for it.
class RangeImage {
 public:
  RangeImage() = default;
  explicit RangeImage(const RangeImageGeometry& geometry) { allocate(geometry); }

  /// Allocates storage for `geometry` and clears it. Call once at start-up; allocates.
  void allocate(const RangeImageGeometry& geometry);

  /// Resets every pixel and column to "no data" and the frame info to defaults. No allocation.
  void clear() noexcept;

  /// Resets the pixels of columns [first_col, last_col) in every row and layer to "no data";
  /// columns and frame info are left as they are. No allocation. A decoder that fills the image
  /// column by column clears each band just before it writes there, so that the band's cache
  /// lines are loaded once, instead of a whole-image clear whose lines are gone again by the
  /// time the rotation reaches them.
  void clear_pixel_columns(std::uint32_t first_col, std::uint32_t last_col) noexcept;

  /// Resets the columns and the frame info, not the pixels: with clear_pixel_columns() over
  /// every column, the same as clear().
  void clear_columns_and_info() noexcept;

  /// Exchanges contents (storage included) with another image in O(1). No allocation.
  void swap(RangeImage& other) noexcept;

  [[nodiscard]] const RangeImageGeometry& geometry() const noexcept { return geometry_; }
  [[nodiscard]] std::uint32_t rows() const noexcept { return geometry_.rows; }
  [[nodiscard]] std::uint32_t cols() const noexcept { return geometry_.cols; }
  [[nodiscard]] std::uint32_t layers() const noexcept { return geometry_.layers; }
  [[nodiscard]] bool empty() const noexcept { return geometry_.pixels() == 0; }

  [[nodiscard]] std::size_t index(std::uint32_t layer, std::uint32_t row,
                                  std::uint32_t col) const noexcept {
    return (static_cast<std::size_t>(layer) * geometry_.rows + row) * geometry_.cols + col;
  }

  [[nodiscard]] bool valid(std::size_t pixel) const noexcept { return range_m[pixel] > 0.0f; }

  /// Writes one return. `time_offset_ns` is relative to the frame start.
  void set_pixel(std::size_t pixel, float range, float x, float y, float z, float intensity,
                 ReturnType type, std::uint32_t time_offset_ns) noexcept {
    range_m[pixel] = range;
    x_m[pixel] = x;
    y_m[pixel] = y;
    z_m[pixel] = z;
    this->intensity[pixel] = intensity;
    return_type[pixel] = type;
    this->time_offset_ns[pixel] = time_offset_ns;
  }

  /// Marks column `col` as measured at `time_ns`.
  void set_column(std::uint32_t col, std::int64_t time_ns) noexcept {
    column_time_ns[col] = time_ns;
    column_valid[col] = 1;
  }

  /// Number of pixels with a return, over all layers or one layer.
  [[nodiscard]] std::size_t count_valid() const noexcept;
  [[nodiscard]] std::size_t count_valid(std::uint32_t layer) const noexcept;
  /// Number of columns never written since the last clear().
  [[nodiscard]] std::uint32_t count_missing_columns() const noexcept;

  /// One layer's view of a per-pixel array.
  template <typename T>
  [[nodiscard]] std::span<const T> layer_view(const std::vector<T>& field,
                                              std::uint32_t layer) const noexcept {
    return std::span<const T>(field).subspan(layer * geometry_.pixels_per_layer(),
                                             geometry_.pixels_per_layer());
  }

  // Per pixel (rows * cols * layers).
  std::vector<float> range_m;
  std::vector<float> x_m, y_m, z_m;  ///< sensor frame, metres
  std::vector<float> intensity;      ///< Velodyne intensity / Ouster reflectivity, sensor units
  std::vector<ReturnType> return_type;
  std::vector<std::uint32_t> time_offset_ns;  ///< firing time relative to info.start_time_ns
  // Per column (cols).
  std::vector<std::int64_t> column_time_ns;
  std::vector<std::uint8_t> column_valid;
  // Per frame.
  FrameInfo info;

 private:
  RangeImageGeometry geometry_;
};

}  // namespace ldn::core
