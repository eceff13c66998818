#pragma once
// The output traversal shared by the AVX-512 direct convolutions (float and int8): a P x V
// register tile of accumulators (P pixels of one row, V vectors of 16 output channels), the
// tiles of a row left to right, rows and output-channel blocks split over the pool. Include
// it inside the kernel's target region; the kernel provides
//   template <int V, int P> void tile(int y, int x0, int pixels, int block) const noexcept;

#include <algorithm>

#include "ldn/core/nn/thread_pool.hpp"

namespace ldn::core::nn::detail {
namespace {  // each kernel's translation unit (and target) gets its own copy

constexpr int kLanes = 16;

struct TileShape {
  int vectors;  ///< V: output channels per block = 16 V
  int pixels;   ///< P
};

/// 24 accumulators leave registers for the V weight vectors and one broadcast.
TileShape tile_shape(int out_c) noexcept {
  if (out_c >= 64) return {4, 6};
  if (out_c >= 32) return {2, 12};
  return {1, 14};  // narrow layers: one (masked) vector
}

template <int V, int P, class Kernel>
void tile_row(const Kernel& kernel, int y, int w, int block) noexcept {
  for (int x0 = 0; x0 < w; x0 += P) kernel.template tile<V, P>(y, x0, std::min(P, w - x0), block);
}

/// Every tile of an h x w output, `blocks` output-channel blocks of `shape`.
template <class Kernel>
void run_tiles(ThreadPool& pool, const Kernel& kernel, int h, int w, int blocks, TileShape shape) noexcept {
  pool.parallel_for(h * blocks, [&](int begin, int end, int) noexcept {
    for (int item = begin; item < end; ++item) {
      const int y = item / blocks, block = item % blocks;
      switch (shape.vectors) {
        case 4: tile_row<4, 6>(kernel, y, w, block); break;
        case 2: tile_row<2, 12>(kernel, y, w, block); break;
        default: tile_row<1, 14>(kernel, y, w, block); break;
      }
    }
  });
}

}  // namespace
}  // namespace ldn::core::nn::detail
