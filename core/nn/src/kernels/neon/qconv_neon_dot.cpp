// The int8 direct convolution (direct_qconv.hpp) on the AArch64 dot-product extension,
// bit-exact with the reference. SDOT multiplies the 4 signed bytes of each int32 lane of a
// weight vector (one vector = 4 output channels x 4 input channels) by 4 signed bytes and adds
// the four products to that lane; SDOT by element (vdotq_laneq_s32) takes the 4 bytes from one
// lane of an activation vector, so each pixel of the tile loads 16 input channels at once and
// serves 4 groups from its lanes. Activations are unsigned and SDOT multiplies signed bytes
// only (USDOT needs i8mm, UDOT unsigned weights): each activation byte is flipped to q - 128
// (XOR 0x80, exact in s8), and the kernel folds the 128 into its per-channel compensation
// (kInputOffset). The AArch64 build does not contract multiply-adds (CMakeLists.txt), so the
// epilogue rounds as the reference does.

#include <algorithm>
#include <cstdint>
#include <cstring>
#include <stdexcept>
#include <vector>

#include "kernels/kernels.hpp"
#include "kernels/register_tiles.hpp"

#if defined(__aarch64__) && defined(__GNUC__)
#include <arm_neon.h>
#include "kernels/neon/neon_tiles.hpp"
// Compiled for Armv8.2-A with the dot-product extension whatever -march says (arm_neon.h
// declares SDOT for that architecture, which every CPU with the extension implements); reached
// only after the runtime check (neon_dot_available()). Every header with inline code is
// included above, so no inline function of the standard library is compiled for more than the
// baseline.
#pragma GCC push_options
#pragma GCC target("arch=armv8.2-a+dotprod")
#define LDN_QCONV_HAVE_NEON_DOT 1
#include "kernels/direct_qconv.hpp"
#include "kernels/neon/simd_neon.hpp"
#else
#define LDN_QCONV_HAVE_NEON_DOT 0
#endif

namespace ldn::core::nn::detail {

#if LDN_QCONV_HAVE_NEON_DOT
namespace {

struct NeonSdot {
  static constexpr const char* kName = "neon:dot-int8";
  static constexpr Isa kIsa = Isa::kNeonDot;
  using W = std::int8_t;
  static constexpr int kWeightsPerVector = 16;  // 4 output channels x 4 input channels
  static constexpr int kInputOffset = 128;      // SDOT sees q - 128
  using WVec = int8x16_t;
  using Operand = int8x16_t;

  static std::size_t packed_index(int lane, int k) noexcept {
    return static_cast<std::size_t>(lane * 4 + k);
  }
  static WVec load_weights(const W* w) noexcept { return vld1q_s8(w); }
  static int8x16_t flipped(uint8x16_t bytes) noexcept {
    return vreinterpretq_s8_u8(veorq_u8(bytes, vdupq_n_u8(0x80)));
  }
  static Operand operand(std::int32_t four) noexcept {
    return flipped(vreinterpretq_u8_s32(vdupq_n_s32(four)));
  }
  static int32x4_t dot(int32x4_t acc, Operand a, WVec w) noexcept { return vdotq_s32(acc, w, a); }

  /// Input channels one dot_by_lane step takes: 4 groups of 4 from one 16-byte load.
  static constexpr int kLaneGroupChannels = 16;
  /// acc[p][v] += the 4 groups' weights (`step` apart from `wt`) . input channels
  /// channel .. channel + 15 of pixel p.
  template <int V, int P>
  [[gnu::always_inline]] static void dot_by_lane(int32x4_t (&acc)[P][V],
                                                 const std::uint8_t* const (&in)[P], int channel,
                                                 const W* wt, int step) noexcept {
    int8x16_t a[P];
#pragma GCC unroll 16
    for (int p = 0; p < P; ++p) a[p] = flipped(vld1q_u8(in[p] + channel));
    lane<V, P, 0>(acc, a, wt);
    lane<V, P, 1>(acc, a, wt + step);
    lane<V, P, 2>(acc, a, wt + 2 * step);
    lane<V, P, 3>(acc, a, wt + 3 * step);
  }

 private:
  // Inlined before the accumulators are split into registers: called out of line, or inlined
  // late, it leaves them in memory, loaded and stored around every input step.
  template <int V, int P, int Lane>
  [[gnu::always_inline]] static void lane(int32x4_t (&acc)[P][V], const int8x16_t (&a)[P],
                                          const W* wt) noexcept {
#pragma GCC unroll 4
    for (int v = 0; v < V; ++v) {
      const int8x16_t wv = vld1q_s8(wt + v * kWeightsPerVector);
#pragma GCC unroll 16
      for (int p = 0; p < P; ++p) acc[p][v] = vdotq_laneq_s32(acc[p][v], wv, a[p], Lane);
    }
  }
};

}  // namespace

std::unique_ptr<QConvKernel> make_neon_dot_qconv(const QConvSpec& spec, int h, int w,
                                                 ThreadPool& pool) {
  return std::make_unique<DirectQConv<NeonVectors, NeonSdot, NeonTiles>>(spec, h, w, pool);
}

#pragma GCC pop_options

#else  // not an AArch64 build

std::unique_ptr<QConvKernel> make_neon_dot_qconv(const QConvSpec& spec, int h, int w,
                                                 ThreadPool& pool) {
  return make_ref_qconv(spec, h, w, pool);
}

#endif

}  // namespace ldn::core::nn::detail
