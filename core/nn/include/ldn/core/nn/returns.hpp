#pragma once
/// @file returns.hpp
/// @brief How one network pass decides every return of a multi-return range image.
///
/// The network sees one return per pixel: the NEAREST valid return of its layers. Falling snow
/// is mostly the nearer echo of a dual-return firing (77 % of the real snow of a dual-return
/// Velodyne is the nearer return of a pair), and the nearest surface is what a single-return
/// sensor reports, which is what the models are trained on. Every other return of a pixel (the
/// surface seen behind a flake, the far echo of a partial hit) takes the decision of the pixel,
/// within the 3 x 3 neighbourhood of its own (columns wrap around the rotation), whose nearest
/// return lies nearest to it in space, its own pixel included: a wall behind a flake is voted
/// non-snow by its wall neighbours, and a return inside a snow cloud by the cloud. A return
/// farther than kMaxVoteDistanceM from every one of those nearest returns was judged by the
/// network in no form (a wall 30 m behind a flake whose neighbours are flakes too): it is kept.
/// `eval` scores points that lose their pixel with the same rule, so the product and its figures
/// agree. All functions are noexcept and allocate nothing.

#include <cstddef>
#include <cstdint>
#include <span>

#include "ldn/core/range_image.hpp"

namespace ldn::core::nn {

/// Layer of the nearest valid return (finite coordinates, range > 0) of pixel `pixel` (a
/// layer-0 index: row * cols + col), or -1 when no layer has one.
[[nodiscard]] int nearest_return_layer(const RangeImage& image, std::size_t pixel) noexcept;

/// The layer-0 pixel of the 3 x 3 neighbourhood of `pixel` whose nearest return lies nearest to
/// the point (x, y, z); `pixel` itself when no neighbour has a return.
[[nodiscard]] std::size_t nearest_neighbour_pixel(const RangeImage& image, std::size_t pixel,
                                                  float x, float y, float z) noexcept;

/// How far a return may lie from the nearest return that decides it. Measured on the
/// real-snow development drive (wads-train 36) and a simulated dual-return VLP-32C street, for
/// 0.5 to 20 m and without a limit (README, "Second returns"): without one, 2.2 % of the
/// simulated second returns that are not snow were removed, almost all of them surfaces
/// tens of metres behind a flake; from 8 m on, the second returns' snow recall is what it
/// was without a limit.
inline constexpr float kMaxVoteDistanceM = 10.0f;

/// No pixel decides the point: see voting_pixel().
inline constexpr std::size_t kNoVotingPixel = static_cast<std::size_t>(-1);

/// The layer-0 pixel whose network decision the point (x, y, z), a return of `pixel` other than
/// its nearest, takes: nearest_neighbour_pixel(), or kNoVotingPixel when the nearest return
/// there is farther than kMaxVoteDistanceM from the point (or there is none).
[[nodiscard]] std::size_t voting_pixel(const RangeImage& image, std::size_t pixel, float x, float y,
                                       float z) noexcept;

/// P(snow) of the return in layer `layer` of pixel `pixel` (layer-0 index) from
/// `pixel_probability`, the network's P(snow) per layer-0 pixel of the nearest-return image
/// (rows * cols values): the pixel's own probability for its nearest return, that of
/// voting_pixel() for any other (0 when none votes); 0 for a slot without a return.
[[nodiscard]] float return_snow_probability(const RangeImage& image,
                                            std::span<const float> pixel_probability,
                                            std::uint32_t layer, std::size_t pixel) noexcept;

/// P(snow) of every return of `image` (indexed like RangeImage's per-pixel arrays, all layers)
/// from `pixel_probability`, the network's P(snow) per layer-0 pixel of the nearest-return
/// image (rows * cols). A pixel's nearest return takes its pixel's probability, any other
/// return the probability of voting_pixel() (0 when none votes); a slot without a return gets 0.
/// `out` must hold image.range_m.size() values; returns false (writing nothing) otherwise.
[[nodiscard]] bool per_return_snow_probability(const RangeImage& image,
                                               std::span<const float> pixel_probability,
                                               std::span<float> out) noexcept;

}  // namespace ldn::core::nn
