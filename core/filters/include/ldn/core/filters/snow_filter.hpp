#pragma once
/// @file snow_filter.hpp
/// @brief Common interface of the classical (non-learned) snow filters that work on the
/// ordered range image: the real-time pipeline's fallback filter and the evaluation baselines.
///
/// Lifecycle: configure with a params struct, call prepare() once the geometry is known (it
/// allocates every scratch buffer), then filter() per frame: noexcept, no allocation, bounded
/// loops. Neighbours are searched in a fixed window around each pixel of the same layer (rows
/// clipped at the image border, columns wrapped around the full rotation), the range-image
/// equivalent of the papers' k-d tree search, as 4DenoiseNet's kNN convolution does.
///
/// Thread-safety: one filter object is driven by one thread at a time; distinct objects are
/// independent.

#include <cstdint>
#include <memory>
#include <span>
#include <string_view>

#include "ldn/core/range_image.hpp"

namespace ldn::core::filters {

/// Search window around a pixel: (2 * half_rows + 1) x (2 * half_cols + 1) pixels.
struct Window {
  std::uint32_t half_rows = 2;
  std::uint32_t half_cols = 4;
  /// Columns wrap around (a full 360 degree rotation); off for a partial field of view.
  bool wrap_columns = true;
};

enum class FilterStatus : std::uint8_t {
  kOk = 0,
  kNotPrepared = 1,         ///< filter() before prepare()
  kGeometryMismatch = 2,    ///< an image's geometry differs from the prepared one
  kOutputSizeMismatch = 3,  ///< snow_score / is_snow do not hold geometry.pixels() entries
};

[[nodiscard]] const char* to_string(FilterStatus status) noexcept;

class SnowFilter {
 public:
  virtual ~SnowFilter() = default;

  /// Short name as used on the command line ("dror", "freespace+dror", ...).
  [[nodiscard]] virtual std::string_view name() const noexcept = 0;

  /// Sizes the scratch buffers for `geometry`. Allocates; call at start-up. Throws
  /// std::invalid_argument for an empty geometry or invalid parameters.
  virtual void prepare(const RangeImageGeometry& geometry) = 0;

  /// Labels every pixel of `current` (all layers). `previous` is the previous scan of the same
  /// sensor, or nullptr for the first scan (temporal filters then flag nothing). Writes
  /// snow_score (0 = surely not snow .. 1 = surely snow; what it measures depends on the
  /// filter) and is_snow (0/1) for every pixel; empty pixels get 0 and 0. On an error status
  /// the outputs are left untouched. No allocation.
  [[nodiscard]] virtual FilterStatus filter(const RangeImage& current, const RangeImage* previous,
                                            std::span<float> snow_score,
                                            std::span<std::uint8_t> is_snow) noexcept = 0;

  /// Whether the filter uses the previous scan at all.
  [[nodiscard]] virtual bool temporal() const noexcept { return false; }
};

struct FilterSettings;  // classical.hpp

/// Filters the eval command and the pipeline can build by name, with literature defaults:
/// "dror", "dsor", "lior", "freespace", "freespace+dror". Returns nullptr for an unknown name.
[[nodiscard]] std::unique_ptr<SnowFilter> make_filter(std::string_view name);
/// As above with the parameters of `settings` (the combined filter uses its dror and
/// free_space members).
[[nodiscard]] std::unique_ptr<SnowFilter> make_filter(std::string_view name,
                                                      const FilterSettings& settings);

}  // namespace ldn::core::filters
