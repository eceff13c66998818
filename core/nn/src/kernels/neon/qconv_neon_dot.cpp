// int8 direct convolution on the AArch64 dot-product extension, the counterpart of
// avx512/qconv_vnni.cpp. SDOT by element (vdotq_laneq_s32) multiplies the 4 signed bytes of
// each int32 lane of a weight vector by 4 signed bytes picked from one lane of an activation
// vector and adds the four products to that lane: so weights are repacked to
// [oc block][tap][ic / 4][4 * V][4] (one vector = 4 output channels x 4 input channels) and
// each pixel of the tile loads 16 input channels at once and serves 4 steps from its lanes.
// Activations are unsigned and SDOT multiplies signed bytes only (USDOT needs i8mm, UDOT
// unsigned weights), so each activation byte is flipped to q - 128 (XOR 0x80, exact in s8)
// and the constant sum of weight * (128 - zero_point) per output channel, computed once, is
// added back: sum weight * (q - zero_point) exactly, as int32. Taps outside the image read a
// row holding the input zero points, so they add nothing once compensated. The epilogue is
// the reference kernel's op for op (the AArch64 build does not contract multiply-adds, see
// CMakeLists.txt), so the bytes are the same.

#include <algorithm>
#include <cstring>
#include <stdexcept>
#include <vector>

#include "kernels/kernels.hpp"

#if defined(__aarch64__) && defined(__GNUC__)
#include <arm_neon.h>
#include "kernels/neon/neon_tiles.hpp"
// Compiled for Armv8.2-A with the dot-product extension whatever -march says (arm_neon.h
// declares SDOT for that architecture, which every CPU with the extension implements); reached
// only after the runtime check (neon_dot_available()). Every header is included above, so no
// inline function of the standard library is compiled for more than the baseline.
#pragma GCC push_options
#pragma GCC target("arch=armv8.2-a+dotprod")
#define LDN_QCONV_HAVE_NEON_DOT 1
#else
#define LDN_QCONV_HAVE_NEON_DOT 0
#endif

namespace ldn::core::nn::detail {

#if LDN_QCONV_HAVE_NEON_DOT
namespace {

class QConvNeonDot final : public QConvKernel {
 public:
  QConvNeonDot(const QConvSpec& spec, int h, int w, ThreadPool& pool)
      : spec_(spec), h_(h), w_(w), pool_(pool), shape_(NeonTiles::shape(spec.out_c)) {
    if (spec.in_c <= 0 || spec.in_c % 4 != 0 || spec.out_c <= 0 || spec.kh <= 0 || spec.kw <= 0 ||
        spec.dilation <= 0 ||
        spec.weight.size() !=
            static_cast<std::size_t>(spec.out_c) * spec.in_c * spec.kh * spec.kw ||
        static_cast<int>(spec.input_zero_point.size()) != spec.in_c)
      throw std::invalid_argument(
          "qconv neon-dot: inconsistent layer (input channels must be a multiple of 4)");
    block_c_ = shape_.vectors * kNeonLanes;
    blocks_ = (spec.out_c + block_c_ - 1) / block_c_;
    taps_ = spec.kh * spec.kw;
    groups_ = spec.in_c / 4;
    const int padded = blocks_ * block_c_;
    packed_.assign(static_cast<std::size_t>(padded) * taps_ * spec.in_c, 0);
    compensation_.assign(padded, 0);
    for (int oc = 0; oc < spec.out_c; ++oc) {
      const int b = oc / block_c_, lane = oc % block_c_;
      for (int i = 0; i < spec.in_c; ++i)
        for (int t = 0; t < taps_; ++t) {
          const std::int8_t wq =
              spec.weight[(static_cast<std::size_t>(oc) * spec.in_c + i) * taps_ + t];
          const std::size_t group = (static_cast<std::size_t>(b) * taps_ + t) * groups_ + i / 4;
          packed_[(group * block_c_ + lane) * 4 + i % 4] = wq;
          compensation_[oc] += static_cast<std::int32_t>(wq) * (128 - spec.input_zero_point[i]);
        }
    }
    weight_scale_ = padded_channels(spec.weight_scale, padded, 1.0f);
    bias_ = padded_channels(spec.bias, padded, 0.0f);
    bn_scale_ = padded_channels(spec.bn_scale, padded, 1.0f);
    bn_shift_ = padded_channels(spec.bn_shift, padded, 0.0f);
    zero_points_ = spec.input_zero_point;
  }

  std::size_t scratch_bytes() const override { return 0; }

  using QConvKernel::bind;
  void bind(std::span<const QTensorView> sources, const QTensorView& dst, std::byte*) override {
    check_sources(sources, spec_.in_c, h_, w_, 4);  // a group of 4 channels never straddles two
    if (dst.c != spec_.out_c || dst.h != h_ || dst.w != w_)
      throw std::invalid_argument("qconv neon-dot: destination view does not match the layer");
    sources_ = static_cast<int>(sources.size());
    int first = 0;
    for (int s = 0; s < sources_; ++s) {
      src_[s] = sources[s];
      first_channel_[s] = first;
      first += sources[s].c;
    }
    dst_ = dst;
  }

  void run() noexcept override { NeonTiles::run(pool_, *this, h_, w_, blocks_, shape_); }

  const char* implementation() const noexcept override { return "neon:dot-int8"; }
  Isa isa() const noexcept override { return Isa::kNeonDot; }

  // One P x V register tile at (y, x0..x0+n), output-channel block `block`; called by
  // NeonTiles::run() (register_tiles.hpp).
  template <int V, int P>
  void tile(int y, int x0, int n, int block) const noexcept {
    int32x4_t acc[P][V];
#pragma GCC unroll 16
    for (int p = 0; p < P; ++p)
#pragma GCC unroll 4
      for (int v = 0; v < V; ++v) acc[p][v] = vdupq_n_s32(0);
    constexpr int kGroupBytes = V * kNeonLanes * 4;  // packed weights of one group of 4 channels
    const uint8x16_t flip = vdupq_n_u8(0x80);
    std::ptrdiff_t pixel[P];  // index of each tile pixel's input pixel for this tap, -1: padding
    const std::uint8_t* in[P];
    for (int ky = 0; ky < spec_.kh; ++ky) {
      const int iy = y - spec_.pad + ky * spec_.dilation;
      const bool row_inside = iy >= 0 && iy < h_;
      for (int kx = 0; kx < spec_.kw; ++kx) {
        const int first = x0 - spec_.pad + kx * spec_.dilation;
        for (int p = 0; p < P; ++p) {
          const int ix = first + p;
          pixel[p] = (row_inside && p < n && ix >= 0 && ix < w_)
                         ? static_cast<std::ptrdiff_t>(iy) * w_ + ix
                         : -1;
        }
        const std::int8_t* wt =
            packed_.data() +
            (static_cast<std::size_t>(block) * taps_ + ky * spec_.kw + kx) * groups_ * kGroupBytes;
        for (int s = 0; s < sources_; ++s) {
          const QTensorView& src = src_[s];
          const std::uint8_t* padding = zero_points_.data() + first_channel_[s];
          for (int p = 0; p < P; ++p)
            in[p] = pixel[p] >= 0 ? src.data + pixel[p] * src.ld : padding;
          const int chunks = src.c / 16;  // 16 channels: one load per pixel, 4 groups
          for (int k = 0; k < chunks; ++k, wt += 4 * kGroupBytes) {
            int8x16_t a[P];
#pragma GCC unroll 16
            for (int p = 0; p < P; ++p)
              a[p] = vreinterpretq_s8_u8(veorq_u8(vld1q_u8(in[p] + 16 * k), flip));
            dot_lane<V, P, 0>(acc, a, wt);
            dot_lane<V, P, 1>(acc, a, wt + kGroupBytes);
            dot_lane<V, P, 2>(acc, a, wt + 2 * kGroupBytes);
            dot_lane<V, P, 3>(acc, a, wt + 3 * kGroupBytes);
          }
          for (int g = 4 * chunks; g < src.c / 4; ++g, wt += kGroupBytes) {
            int8x16_t a[P];
#pragma GCC unroll 16
            for (int p = 0; p < P; ++p) {
              std::uint32_t four;
              std::memcpy(&four, in[p] + 4 * g, sizeof four);
              a[p] = vreinterpretq_s8_u8(veorq_u8(vreinterpretq_u8_u32(vdupq_n_u32(four)), flip));
            }
            dot_lane<V, P, 0>(acc, a, wt);
          }
        }
      }
    }
    store<V, P>(acc, y, x0, n, block);
  }

 private:
  // acc[p][v] += weight vector v of one group of 4 channels . bytes of lane `Lane` of a[p].
  // Inlined before the accumulators are split into registers: called out of line, or inlined
  // late, it leaves them in memory, loaded and stored around every input step.
  template <int V, int P, int Lane>
  [[gnu::always_inline]] static void dot_lane(int32x4_t (&acc)[P][V], const int8x16_t (&a)[P],
                                              const std::int8_t* wt) noexcept {
#pragma GCC unroll 4
    for (int v = 0; v < V; ++v) {
      const int8x16_t wv = vld1q_s8(wt + v * kNeonLanes * 4);
#pragma GCC unroll 16
      for (int p = 0; p < P; ++p) acc[p][v] = vdotq_laneq_s32(acc[p][v], wv, a[p], Lane);
    }
  }

  template <int V, int P>
  [[gnu::always_inline]] void store(const int32x4_t (&acc)[P][V], int y, int x0, int n,
                                    int block) const noexcept {
    constexpr float kRound = 12582912.0f;  // 1.5 * 2^23, as quantize_value()
    const float32x4_t slope = vdupq_n_f32(kLeakySlope);
    const float32x4_t inv_out = vdupq_n_f32(1.0f / spec_.output.scale);
    const float32x4_t out_zero = vdupq_n_f32(static_cast<float>(spec_.output.zero_point));
    const float32x4_t lo = vdupq_n_f32(0.0f), hi = vdupq_n_f32(255.0f);
    const float32x4_t limit_lo = vdupq_n_f32(-512.0f), limit_hi = vdupq_n_f32(512.0f);
    const float32x4_t round = vdupq_n_f32(kRound);
    const float32x4_t residual_scale = vdupq_n_f32(spec_.residual.scale);
    const int32x4_t residual_zero = vdupq_n_s32(spec_.residual.zero_point);
    const bool bn = !spec_.bn_scale.empty();
    const int c0 = block * V * kNeonLanes;
#pragma GCC unroll 4
    for (int v = 0; v < V; ++v) {
      const int c = c0 + v * kNeonLanes;
      const int live = std::min(kNeonLanes, spec_.out_c - c);
      if (live <= 0) break;
      const int32x4_t comp = vld1q_s32(compensation_.data() + c);
      const float32x4_t ws = vld1q_f32(weight_scale_.data() + c);
      const float32x4_t bias = vld1q_f32(bias_.data() + c);
      const float32x4_t scale = vld1q_f32(bn_scale_.data() + c);
      const float32x4_t shift = vld1q_f32(bn_shift_.data() + c);
      // Constant bounds, so the unrolled loops index the accumulators with constants and
      // they stay in registers through the whole tile (a variable index would keep them in
      // memory).
#pragma GCC unroll 16
      for (int p = 0; p < P; ++p) {
        if (p >= n) break;
        const float32x4_t sum = vcvtq_f32_s32(vaddq_s32(acc[p][v], comp));
        float32x4_t r = vfmaq_f32(bias, sum, ws);
        if (spec_.leaky) r = vmaxq_f32(r, vmulq_f32(r, slope));
        if (bn) r = vfmaq_f32(shift, r, scale);
        std::uint8_t* d = dst_.at(y, x0 + p) + c;
        std::uint8_t bytes[kNeonLanes] = {};
        if (spec_.accumulate) {
          std::memcpy(bytes, d, static_cast<std::size_t>(live));
          const uint32x4_t before = vmovl_u16(vget_low_u16(vmovl_u8(vcreate_u8(load_u32(bytes)))));
          const float32x4_t residual =
              vcvtq_f32_s32(vsubq_s32(vreinterpretq_s32_u32(before), residual_zero));
          r = vaddq_f32(r, vmulq_f32(residual, residual_scale));
        }
        const float32x4_t x = vminq_f32(limit_hi, vmaxq_f32(limit_lo, vmulq_f32(r, inv_out)));
        float32x4_t q = vaddq_f32(vsubq_f32(vaddq_f32(x, round), round), out_zero);
        q = vminq_f32(hi, vmaxq_f32(lo, q));
        const uint16x4_t narrow = vmovn_u32(vcvtq_u32_f32(q));
        const uint8x8_t packed = vmovn_u16(vcombine_u16(narrow, narrow));
        vst1_lane_u32(reinterpret_cast<std::uint32_t*>(bytes), vreinterpret_u32_u8(packed), 0);
        std::memcpy(d, bytes, static_cast<std::size_t>(live));
      }
    }
  }

  static std::uint64_t load_u32(const std::uint8_t* bytes) noexcept {
    std::uint32_t four;
    std::memcpy(&four, bytes, sizeof four);
    return four;
  }

  QConvSpec spec_;
  int h_, w_;
  ThreadPool& pool_;
  TileShape shape_;
  int block_c_ = 0, blocks_ = 0, taps_ = 0, groups_ = 0;
  std::vector<std::int8_t> packed_;
  std::vector<std::int32_t> compensation_;
  std::vector<float> weight_scale_, bias_, bn_scale_, bn_shift_;
  std::vector<std::uint8_t> zero_points_;
  QTensorView src_[kMaxSources], dst_;
  int first_channel_[kMaxSources] = {};
  int sources_ = 0;
};

}  // namespace

std::unique_ptr<QConvKernel> make_neon_dot_qconv(const QConvSpec& spec, int h, int w,
                                                 ThreadPool& pool) {
  return std::make_unique<QConvNeonDot>(spec, h, w, pool);
}

#pragma GCC pop_options

#else  // not an AArch64 build

std::unique_ptr<QConvKernel> make_neon_dot_qconv(const QConvSpec& spec, int h, int w,
                                                 ThreadPool& pool) {
  return make_ref_qconv(spec, h, w, pool);
}

#endif

}  // namespace ldn::core::nn::detail
