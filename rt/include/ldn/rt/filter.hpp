#pragma once
/// @file filter.hpp
/// @brief The filter stage interface, the pass-through filter and the adapter over the
/// project's classical filters (core::filters).
///
/// A filter is prepared once for a geometry (where it may allocate and throw) and then called
/// once per frame on the filter thread: filter() is noexcept and allocation-free. It writes a
/// snow probability and a keep decision for every pixel into a FilterResult that the pipeline
/// pre-allocated for that geometry.

#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include "ldn/core/filters/snow_filter.hpp"
#include "ldn/core/range_image.hpp"

namespace ldn::rt {

/// Per-pixel output of a filter, same indexing as the RangeImage it was computed from.
/// `keep` is 1 for a valid point that stays in the cleaned cloud, 0 for a removed point or a
/// pixel without a return. Owned by a pool slot; not thread-safe.
struct FilterResult {
  std::vector<float> snow_prob;    ///< 0..1; 0 for pixels without a return
  std::vector<std::uint8_t> keep;  ///< 1 = kept
  std::uint32_t kept = 0;          ///< number of kept points
  std::uint32_t removed = 0;       ///< valid points removed as snow

  /// Sizes the arrays for `geometry`. Allocates; call at start-up.
  void prepare(const core::RangeImageGeometry& geometry);
  /// Recomputes kept/removed from `keep` and `frame` (for filters that do not count).
  void recount(const core::RangeImage& frame) noexcept;
};

class FrameFilter {
 public:
  virtual ~FrameFilter() = default;
  /// Short name for reports ("passthrough", "dror", "freespace+dror", "4dn").
  [[nodiscard]] virtual const char* name() const noexcept = 0;
  /// Called once per geometry before any frame (and again only if the geometry changes).
  /// May allocate; @throw std::runtime_error when the filter cannot handle the geometry.
  virtual void prepare(const core::RangeImageGeometry& geometry) = 0;
  /// Filters one frame. `out` was prepared for in.geometry(). Filter thread only.
  virtual void filter(const core::RangeImage& in, FilterResult& out) noexcept = 0;
};

/// Keeps every valid point with snow probability 0.
class PassThroughFilter final : public FrameFilter {
 public:
  [[nodiscard]] const char* name() const noexcept override { return "passthrough"; }
  void prepare(const core::RangeImageGeometry&) override {}
  void filter(const core::RangeImage& in, FilterResult& out) noexcept override;
};

/// Adapts one of the project's classical filters (core::filters: DROR, DSOR, LIOR, free space,
/// free space + DROR) to the pipeline's filter stage: out.snow_prob is the wrapped filter's
/// snow_score and out.keep is "valid and not snow". Temporal filters get the previous frame
/// seen by this object (nothing for the first one after prepare()); the adapter keeps a copy
/// of it in a buffer sized at prepare() time, so filter() never allocates.
///
/// A frame the wrapped filter rejects (geometry differs from the prepared one) is passed
/// through unfiltered, every valid point kept, and counted in rejected_frames(): the stage
/// must publish something for every frame.
///
/// Owns the wrapped filter. Not thread-safe: prepare() and filter() run on the filter thread
/// (prepare() before the first frame); the accessors may be read there too.
class ClassicalFilter final : public FrameFilter {
 public:
  /// Takes ownership of `filter`. @throw std::invalid_argument for nullptr.
  explicit ClassicalFilter(std::unique_ptr<core::filters::SnowFilter> filter);
  /// The wrapped filter's name ("dror", "freespace+dror", ...).
  [[nodiscard]] const char* name() const noexcept override { return name_.c_str(); }
  /// Prepares the wrapped filter and sizes the scratch and previous-frame buffers; forgets
  /// the previous frame. @throw std::invalid_argument / std::runtime_error from the wrapped
  /// filter (invalid parameters, empty geometry).
  void prepare(const core::RangeImageGeometry& geometry) override;
  void filter(const core::RangeImage& in, FilterResult& out) noexcept override;

  /// The wrapped filter (its parameters, temporal()).
  [[nodiscard]] const core::filters::SnowFilter& wrapped() const noexcept { return *filter_; }
  /// Status of the last filter() call (kNotPrepared before the first one).
  [[nodiscard]] core::filters::FilterStatus last_status() const noexcept { return last_status_; }
  /// Frames the wrapped filter rejected and that were passed through unfiltered.
  [[nodiscard]] std::uint64_t rejected_frames() const noexcept { return rejected_frames_; }
  /// Whether the next filter() call will hand the wrapped filter a previous frame.
  [[nodiscard]] bool has_previous() const noexcept { return has_previous_; }

 private:
  void remember(const core::RangeImage& frame) noexcept;

  std::unique_ptr<core::filters::SnowFilter> filter_;
  std::string name_;
  bool temporal_ = false;
  std::vector<std::uint8_t> is_snow_;  ///< wrapped filter's output, per pixel
  core::RangeImage previous_;          ///< allocated at prepare() for temporal filters only
  bool has_previous_ = false;
  core::filters::FilterStatus last_status_ = core::filters::FilterStatus::kNotPrepared;
  std::uint64_t rejected_frames_ = 0;
};

}  // namespace ldn::rt
