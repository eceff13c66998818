#pragma once
// The register tiles of the AArch64 direct convolutions (float and int8): 4 lanes per vector,
// 32 vector registers for P * V accumulators, P input vectors and a weight vector or two.

#include "kernels/register_tiles.hpp"

namespace ldn::core::nn::detail {
namespace {

constexpr int kNeonLanes = 4;
using NeonTiles = RegisterTiles<kNeonLanes, TileShape{4, 5}, TileShape{2, 8}, TileShape{1, 12}>;

}  // namespace
}  // namespace ldn::core::nn::detail
