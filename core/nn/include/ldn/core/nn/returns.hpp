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
/// non-snow by its wall neighbours, and a return inside a snow cloud by the cloud. `eval`
/// scores points that lose their pixel with the same rule, so the product and its figures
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

/// P(snow) of the return in layer `layer` of pixel `pixel` (layer-0 index) from
/// `pixel_probability`, the network's P(snow) per layer-0 pixel of the nearest-return image
/// (rows * cols values): the pixel's own probability for its nearest return, that of
/// nearest_neighbour_pixel() for any other; 0 for a slot without a return.
[[nodiscard]] float return_snow_probability(const RangeImage& image,
                                            std::span<const float> pixel_probability,
                                            std::uint32_t layer, std::size_t pixel) noexcept;

/// P(snow) of every return of `image` (indexed like RangeImage's per-pixel arrays, all layers)
/// from `pixel_probability`, the network's P(snow) per layer-0 pixel of the nearest-return
/// image (rows * cols). A pixel's nearest return takes its pixel's probability, any other
/// return the probability of nearest_neighbour_pixel(); a slot without a return gets 0.
/// `out` must hold image.range_m.size() values; returns false (writing nothing) otherwise.
[[nodiscard]] bool per_return_snow_probability(const RangeImage& image,
                                               std::span<const float> pixel_probability,
                                               std::span<float> out) noexcept;

}  // namespace ldn::core::nn
