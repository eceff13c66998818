#pragma once
/// @file kitti.hpp
/// @brief Readers and writers for labelled scans in the SemanticKITTI layout and its SnowyKITTI
/// variant.
///
/// SemanticKITTI: `sequences/NN/velodyne/FFFFFF.bin` (float32 LE x, y, z, intensity per point)
/// and `sequences/NN/labels/FFFFFF.label` (uint32 LE per point: lower 16 bits semantic class,
/// upper 16 instance id). Snow datasets in this layout use 110 for falling snow (noise) and 111
/// for accumulated snow on the ground (a surface: NOT noise).
/// SnowyKITTI: `snow_velodyne/` and `snow_labels/` instead, 1 = snow, and every file is a fixed
/// grid of slots where an empty slot is all four floats = -1. The slots' column order is not a
/// range image (32-column blocks are shuffled): consumers must re-project the points.
///
/// What readers do with awkward points (documented behaviour, tested):
/// - SnowyKITTI padding slots are dropped together with their label (never scored).
/// - Points with a non-finite coordinate, or exactly at the origin, are dropped with their label
///   and counted in Scan::invalid_points (they have no ray to project along).
/// - Exact duplicate points are kept: both are scored, and both receive the prediction of the
///   one pixel they share after projection.
/// Every function here may throw std::runtime_error naming the file and the problem; none is
/// meant for the real-time path. Thread-safety: free functions and const members are safe to
/// call concurrently.

#include <cstdint>
#include <filesystem>
#include <optional>
#include <span>
#include <string>
#include <vector>

#include "ldn/core/nn/projection.hpp"

namespace ldn::core::dataset {

using Point = ::ldn::core::nn::Point;

enum class Layout : std::uint8_t {
  kSemanticKitti = 0,  ///< velodyne/, labels/
  kSnowyKitti = 1,     ///< snow_velodyne/, snow_labels/, -1 padding slots
};

[[nodiscard]] const char* to_string(Layout layout) noexcept;

inline constexpr std::uint16_t kSnowyKittiSnow = 1;
inline constexpr std::uint16_t kSemanticKittiFallingSnow = 110;
inline constexpr std::uint16_t kSemanticKittiAccumulatedSnow = 111;  ///< not noise

/// The snow class of a layout when the user does not name one (1 or 110).
[[nodiscard]] std::uint16_t default_snow_label(Layout layout) noexcept;

/// The semantic class of a label word (its lower 16 bits; the upper 16 are the instance).
[[nodiscard]] constexpr std::uint16_t semantic_class(std::uint32_t label) noexcept {
  return static_cast<std::uint16_t>(label & 0xFFFFu);
}

/// Name of a semantic class: the SemanticKITTI names ("car", "pole", "traffic-sign",
/// "moving-car", ...) plus "falling-snow" (110) and "accumulated-snow" (111) for the
/// SemanticKITTI layout; "non-snow" (0) and "snow" (1) for SnowyKITTI. nullptr for a class the
/// layout does not define.
[[nodiscard]] const char* semantic_class_name(std::uint16_t label, Layout layout) noexcept;

/// The semantic class (lower 16 bits) of a label word is `snow_label`.
[[nodiscard]] constexpr bool is_snow(std::uint32_t label, std::uint16_t snow_label) noexcept {
  return semantic_class(label) == snow_label;
}

/// One labelled scan as read from disk, awkward points already removed (see the file comment).
struct Scan {
  std::vector<Point> points;
  std::vector<std::uint32_t> labels;  ///< one word per point; empty when there is no label file
  std::size_t slots = 0;              ///< records in the .bin file
  std::size_t padding_slots = 0;      ///< SnowyKITTI empty slots dropped
  std::size_t invalid_points = 0;     ///< non-finite or zero-range points dropped
};

/// Reads one .bin, and the .label `labels` names when given (it must then exist). Throws
/// std::runtime_error for a missing/unreadable file, a size that is not a whole number of
/// records, or a label file whose count differs from the point file's.
[[nodiscard]] Scan read_scan(const std::filesystem::path& points,
                             const std::optional<std::filesystem::path>& labels, Layout layout);

/// Writes `points` (and `labels`, when not empty: then one per point) as frame `frame` of the
/// sequence directory `sequence_dir` in `layout`'s folders, creating them. SnowyKITTI files are
/// written without padding slots. Throws std::invalid_argument for a label count mismatch and
/// std::runtime_error for an I/O failure.
void write_scan(const std::filesystem::path& sequence_dir, Layout layout, std::uint32_t frame,
                std::span<const Point> points, std::span<const std::uint32_t> labels);

/// File name of frame `frame` without extension: six digits, zero padded ("000030").
[[nodiscard]] std::string frame_stem(std::uint32_t frame);

/// One scan of a dataset on disk.
struct FrameRef {
  std::string sequence;  ///< sequence directory name ("22")
  std::uint32_t index = 0;
  std::filesystem::path points;
  std::filesystem::path labels;  ///< may not exist (unlabelled test sequences)
};

/// A dataset directory: either one sequence directory (holding velodyne/ or snow_velodyne/) or a
/// root holding sequences/NN/ folders. Frames are listed in (sequence, index) order.
class Dataset {
 public:
  /// Scans `dir`. The layout is detected from the folder names unless given. Throws
  /// std::runtime_error when `dir` holds no scans in either layout, or a .bin file's name is not
  /// a frame number.
  static Dataset open(const std::filesystem::path& dir, std::optional<Layout> layout = {});

  [[nodiscard]] Layout layout() const noexcept { return layout_; }
  [[nodiscard]] const std::filesystem::path& root() const noexcept { return root_; }
  [[nodiscard]] const std::vector<FrameRef>& frames() const noexcept { return frames_; }
  /// The frame of `sequence` with number `index`, or nullptr.
  [[nodiscard]] const FrameRef* find(const std::string& sequence, std::uint32_t index) const;
  /// Reads a frame with its labels (labels empty when the label file does not exist).
  [[nodiscard]] Scan read(const FrameRef& frame) const;

 private:
  std::filesystem::path root_;
  Layout layout_ = Layout::kSemanticKitti;
  std::vector<FrameRef> frames_;
};

/// Where the points of one scan went in its range image.
struct ProjectionStats {
  std::size_t points = 0;           ///< points given
  std::size_t dropped = 0;          ///< not drawn (over capacity / no range); pixel -1
  std::size_t distinct_pixels = 0;  ///< pixels that received at least one point
  /// Points that share a pixel with a nearer one (drawn points - distinct pixels); they are
  /// not in the image, and take their pixel's prediction.
  std::size_t collisions = 0;
};

/// Projects `points` with `projector` into `image` (layer 0), reporting each point's pixel in
/// `pixel_of_point` (size points.size()). Returns nullopt when the projector refuses (image
/// geometry or span size mismatch, see SphericalProjector::project).
[[nodiscard]] std::optional<ProjectionStats> project_scan(nn::SphericalProjector& projector,
                                                          std::span<const Point> points,
                                                          RangeImage& image,
                                                          std::span<std::int32_t> pixel_of_point);

}  // namespace ldn::core::dataset
