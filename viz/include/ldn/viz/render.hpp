#pragma once
/// @file render.hpp
/// @brief Pictures of a frame and of what a snow filter did to it: the range image before and
/// after (removed points coloured by P(snow)), a bird's-eye view, and the TP/FP/FN of a
/// labelled scan.
///
/// One colour scheme throughout: a return that stays is grey (brighter = nearer), a removed
/// one is coloured (never grey) from orange (P(snow) 0) to magenta (1), a pixel without a
/// return is black. Scored scans: true positives green, false positives red, false negatives
/// blue, true negatives grey (kOutcomeColours). Range images are one column per sensor column
/// and `row_scale` image rows per sensor row, so that a 32-row sensor is not a thin strip.

#include <array>
#include <cstdint>
#include <span>

#include "ldn/core/range_image.hpp"
#include "ldn/viz/image.hpp"

namespace ldn::viz {

struct RenderOptions {
  /// Image rows per range-image row; 0 = the smallest that makes the image 128 rows or more.
  std::uint32_t row_scale = 0;
  float max_range_m = 80.0f;        ///< grey level saturates (darkest) here
  float bev_half_extent_m = 40.0f;  ///< bird's-eye view: ±this many metres around the sensor
  float bev_metres_per_pixel = 0.1f;
};

/// Image rows per range-image row under `options` for a sensor of `rows` rows.
[[nodiscard]] std::uint32_t row_scale(const RenderOptions& options, std::uint32_t rows) noexcept;

/// A kept return at `range_m`: grey (r == g == b), never black.
[[nodiscard]] Rgb kept_colour(float range_m, float max_range_m) noexcept;
/// A removed return: orange (P(snow) 0) to magenta (1); clamped, NaN as 1. Never grey.
[[nodiscard]] Rgb snow_colour(float p_snow) noexcept;
[[nodiscard]] constexpr bool is_grey(Rgb c) noexcept { return c.r == c.g && c.g == c.b; }

/// A labelled point's fate under a filter. kNone: no point (empty pixel).
enum class Outcome : std::uint8_t {
  kNone,
  kTrueNegative,
  kTruePositive,
  kFalsePositive,
  kFalseNegative
};
inline constexpr std::array<Rgb, 5> kOutcomeColours{
    Rgb{0, 0, 0}, Rgb{110, 110, 110}, Rgb{40, 200, 60}, Rgb{230, 40, 40}, Rgb{40, 120, 255}};
[[nodiscard]] constexpr Rgb colour_of(Outcome o) noexcept {
  return kOutcomeColours[static_cast<std::size_t>(o)];
}
[[nodiscard]] constexpr Outcome outcome_of(bool truth_snow, bool predicted_snow) noexcept {
  if (truth_snow) return predicted_snow ? Outcome::kTruePositive : Outcome::kFalseNegative;
  return predicted_snow ? Outcome::kFalsePositive : Outcome::kTrueNegative;
}

/// Layer 0 of `frame` with every return kept (the "before" picture).
[[nodiscard]] Image range_image(const core::RangeImage& frame, const RenderOptions& options);

/// Layer 0 of `frame` after a filter: `removed[pixel]` != 0 marks a removed return, drawn in
/// snow_colour(snow_prob[pixel]). Both spans cover at least layer 0; an empty `snow_prob`
/// draws every removed return as P(snow) 1.
[[nodiscard]] Image range_image(const core::RangeImage& frame,
                                std::span<const std::uint8_t> removed,
                                std::span<const float> snow_prob, const RenderOptions& options);

/// One colour per range-image pixel (rows × cols of layer 0, row-major).
[[nodiscard]] Image range_image_of_outcomes(std::uint32_t rows, std::uint32_t cols,
                                            std::span<const Outcome> pixels,
                                            const RenderOptions& options);

/// A point seen from above and the colour it is drawn in.
struct PlanPoint {
  float x_m = 0.0f, y_m = 0.0f;  ///< sensor frame: x forward (up in the image), y left
  Rgb colour;
};

/// Bird's-eye view: points in the order given (later ones drawn over earlier ones), those
/// outside the extent left out. Square, 2 × bev_half_extent_m / bev_metres_per_pixel wide.
[[nodiscard]] Image bird_eye(std::span<const PlanPoint> points, const RenderOptions& options);

/// Bird's-eye view of every return of `frame` (all layers): kept ones grey, removed ones in
/// snow_colour over them. Empty `removed`: everything kept.
[[nodiscard]] Image bird_eye(const core::RangeImage& frame, std::span<const std::uint8_t> removed,
                             std::span<const float> snow_prob, const RenderOptions& options);

}  // namespace ldn::viz
