#pragma once
// The output traversal shared by the direct convolutions of every ISA (float and int8): a
// P x V register tile of accumulators (P pixels of one row, V vectors of `Lanes` output
// channels), the tiles of a row left to right, rows and output-channel blocks split over the
// pool. Include it inside the kernel's target region; the kernel provides
//   template <int V, int P> void tile(int y, int x0, int pixels, int block) const noexcept;

#include <algorithm>

#include "ldn/core/nn/thread_pool.hpp"

namespace ldn::core::nn::detail {
namespace {  // each kernel's translation unit (and target) gets its own copy

struct TileShape {
  int vectors;  ///< V: output channels per block = Lanes * V
  int pixels;   ///< P
};

/// The register tiles of one ISA: `Lanes` channels per vector and three shapes, widest first,
/// each sized so its P * V accumulators, V weight vectors and one broadcast fit the register
/// file. A layer takes the widest shape whose block its output channels fill.
template <int Lanes, TileShape Wide, TileShape Medium, TileShape Narrow>
struct RegisterTiles {
  static constexpr int kLanes = Lanes;

  static TileShape shape(int out_c) noexcept {
    if (out_c >= Wide.vectors * Lanes) return Wide;
    if (out_c >= Medium.vectors * Lanes) return Medium;
    return Narrow;
  }

  /// Every tile of an h x w output, `blocks` output-channel blocks of `shape` (one of the three).
  template <class Kernel>
  static void run(ThreadPool& pool, const Kernel& kernel, int h, int w, int blocks,
                  TileShape shape) noexcept {
    const bool wide = shape.vectors == Wide.vectors && shape.pixels == Wide.pixels;
    const bool medium = shape.vectors == Medium.vectors && shape.pixels == Medium.pixels;
    pool.parallel_for(h * blocks, [&](int begin, int end, int) noexcept {
      for (int item = begin; item < end; ++item) {
        const int y = item / blocks, block = item % blocks;
        if (wide)
          row<Wide>(kernel, y, w, block);
        else if (medium)
          row<Medium>(kernel, y, w, block);
        else
          row<Narrow>(kernel, y, w, block);
      }
    });
  }

 private:
  template <TileShape S, class Kernel>
  static void row(const Kernel& kernel, int y, int w, int block) noexcept {
    for (int x0 = 0; x0 < w; x0 += S.pixels)
      kernel.template tile<S.vectors, S.pixels>(y, x0, std::min(S.pixels, w - x0), block);
  }
};

}  // namespace
}  // namespace ldn::core::nn::detail
