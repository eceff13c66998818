#pragma once
// The output traversal shared by the AArch64 direct convolutions (float and int8): a P x V
// register tile of accumulators (P pixels of one row, V vectors of 4 output channels), the
// tiles of a row left to right, rows and output-channel blocks split over the pool. The
// kernel provides
//   template <int V, int P> void tile(int y, int x0, int pixels, int block) const noexcept;
// and keeps per (tap, input step) one input vector per pixel and one weight vector live.

#include <algorithm>

#include "ldn/core/nn/thread_pool.hpp"

namespace ldn::core::nn::detail {
namespace {  // each kernel's translation unit gets its own copy

constexpr int kNeonLanes = 4;

struct NeonTileShape {
  int vectors;  ///< V: output channels per block = 4 V
  int pixels;   ///< P
};

/// 32 vector registers: P * V accumulators, P input vectors and a weight vector or two.
NeonTileShape neon_tile_shape(int out_c) noexcept {
  if (out_c >= 16) return {4, 5};
  if (out_c >= 8) return {2, 8};
  return {1, 12};  // narrow layers: one (partial) vector
}

template <int V, int P, class Kernel>
void neon_tile_row(const Kernel& kernel, int y, int w, int block) noexcept {
  for (int x0 = 0; x0 < w; x0 += P) kernel.template tile<V, P>(y, x0, std::min(P, w - x0), block);
}

/// Every tile of an h x w output, `blocks` output-channel blocks of `shape`.
template <class Kernel>
void neon_run_tiles(ThreadPool& pool, const Kernel& kernel, int h, int w, int blocks,
                    NeonTileShape shape) noexcept {
  pool.parallel_for(h * blocks, [&](int begin, int end, int) noexcept {
    for (int item = begin; item < end; ++item) {
      const int y = item / blocks, block = item % blocks;
      switch (shape.vectors) {
        case 4: neon_tile_row<4, 5>(kernel, y, w, block); break;
        case 2: neon_tile_row<2, 8>(kernel, y, w, block); break;
        default: neon_tile_row<1, 12>(kernel, y, w, block); break;
      }
    }
  });
}

}  // namespace
}  // namespace ldn::core::nn::detail
