#include "ldn/core/nn/returns.hpp"

#include <cmath>
#include <limits>

namespace ldn::core::nn {
namespace {

bool usable(const RangeImage& image, std::size_t i) noexcept {
  return image.range_m[i] > 0.0f && std::isfinite(image.range_m[i]) &&
         std::isfinite(image.x_m[i]) && std::isfinite(image.y_m[i]) && std::isfinite(image.z_m[i]);
}

}  // namespace

int nearest_return_layer(const RangeImage& image, std::size_t pixel) noexcept {
  const std::size_t plane = image.geometry().pixels_per_layer();
  int best = -1;
  float best_range = std::numeric_limits<float>::infinity();
  for (std::uint32_t layer = 0; layer < image.layers(); ++layer) {
    const std::size_t i = layer * plane + pixel;
    if (usable(image, i) && image.range_m[i] < best_range) {
      best_range = image.range_m[i];
      best = static_cast<int>(layer);
    }
  }
  return best;
}

namespace {

struct Neighbour {
  std::size_t pixel;
  float distance_squared;  ///< infinity when no pixel of the neighbourhood has a return
};

Neighbour nearest_neighbour(const RangeImage& image, std::size_t pixel, float x, float y,
                            float z) noexcept {
  const int rows = static_cast<int>(image.rows()), cols = static_cast<int>(image.cols());
  const std::size_t plane = image.geometry().pixels_per_layer();
  const int r0 = static_cast<int>(pixel / static_cast<std::size_t>(cols));
  const int c0 = static_cast<int>(pixel % static_cast<std::size_t>(cols));
  std::size_t best = pixel;
  float best_d2 = std::numeric_limits<float>::infinity();
  for (int dr = -1; dr <= 1; ++dr) {
    const int r = r0 + dr;
    if (r < 0 || r >= rows) continue;
    for (int dc = -1; dc <= 1; ++dc) {
      const int c = (c0 + dc + cols) % cols;
      const std::size_t q = static_cast<std::size_t>(r) * static_cast<std::size_t>(cols) +
                            static_cast<std::size_t>(c);
      const int layer = nearest_return_layer(image, q);
      if (layer < 0) continue;
      const std::size_t i = static_cast<std::size_t>(layer) * plane + q;
      const float dx = image.x_m[i] - x, dy = image.y_m[i] - y, dz = image.z_m[i] - z;
      const float d2 = dx * dx + dy * dy + dz * dz;
      if (d2 < best_d2) {
        best_d2 = d2;
        best = q;
      }
    }
  }
  return {best, best_d2};
}

}  // namespace

std::size_t nearest_neighbour_pixel(const RangeImage& image, std::size_t pixel, float x, float y,
                                    float z) noexcept {
  return nearest_neighbour(image, pixel, x, y, z).pixel;
}

std::size_t voting_pixel(const RangeImage& image, std::size_t pixel, float x, float y,
                         float z) noexcept {
  const Neighbour n = nearest_neighbour(image, pixel, x, y, z);
  return n.distance_squared <= kMaxVoteDistanceM * kMaxVoteDistanceM ? n.pixel : kNoVotingPixel;
}

float return_snow_probability(const RangeImage& image, std::span<const float> pixel_probability,
                              std::uint32_t layer, std::size_t pixel) noexcept {
  const std::size_t i = layer * image.geometry().pixels_per_layer() + pixel;
  if (!usable(image, i)) return 0.0f;
  if (image.layers() == 1 || static_cast<int>(layer) == nearest_return_layer(image, pixel))
    return pixel_probability[pixel];
  const std::size_t voter = voting_pixel(image, pixel, image.x_m[i], image.y_m[i], image.z_m[i]);
  return voter == kNoVotingPixel ? 0.0f : pixel_probability[voter];
}

bool per_return_snow_probability(const RangeImage& image, std::span<const float> pixel_probability,
                                 std::span<float> out) noexcept {
  const std::size_t plane = image.geometry().pixels_per_layer();
  if (out.size() != image.range_m.size() || pixel_probability.size() != plane) return false;
  for (std::uint32_t layer = 0; layer < image.layers(); ++layer)
    for (std::size_t p = 0; p < plane; ++p)
      out[layer * plane + p] = return_snow_probability(image, pixel_probability, layer, p);
  return true;
}

}  // namespace ldn::core::nn
