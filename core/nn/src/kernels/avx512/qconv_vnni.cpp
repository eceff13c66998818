// int8 direct convolution on AVX-512 VNNI, the int8 counterpart of conv_avx512.cpp.
// vpdpbusd multiplies 4 unsigned activation bytes by 4 signed weight bytes and adds the four
// products to one int32 lane: so weights are repacked to [oc block][tap][ic / 4][16 * V][4]
// and one (tap, group of 4 input channels) step is V vector loads shared by P output pixels,
// each broadcasting its 4 input bytes: a P x V tile of int32 accumulators.
// Zero points: taps outside the image read a row holding the input zero points, so every tap
// contributes weight * q and the constant sum of weight * zero_point (per output channel,
// computed once) is subtracted before the epilogue. The epilogue follows the reference kernel
// op for op, so the bytes are the same.

#include <algorithm>
#include <cstring>
#include <stdexcept>
#include <vector>

#include "kernels/kernels.hpp"

#if defined(__x86_64__) && defined(__GNUC__) && !defined(__clang__)
#include <immintrin.h>
#pragma GCC push_options
#pragma GCC target("avx512f,avx512bw,avx512vl,avx512vnni,fma")
#define LDN_QCONV_HAVE_VNNI 1
#elif defined(__x86_64__) && defined(__AVX512VNNI__) && defined(__AVX512BW__)
#include <immintrin.h>
#define LDN_QCONV_HAVE_VNNI 1
#else
#define LDN_QCONV_HAVE_VNNI 0
#endif

#if LDN_QCONV_HAVE_VNNI
#include "kernels/avx512/register_tiles.hpp"
#endif

namespace ldn::core::nn::detail {

#if LDN_QCONV_HAVE_VNNI
namespace {

class QConvVnni final : public QConvKernel {
 public:
  QConvVnni(const QConvSpec& spec, int h, int w, ThreadPool& pool)
      : spec_(spec), h_(h), w_(w), pool_(pool), shape_(tile_shape(spec.out_c)) {
    if (spec.in_c <= 0 || spec.in_c % 4 != 0 || spec.out_c <= 0 || spec.kh <= 0 || spec.kw <= 0 ||
        spec.dilation <= 0 ||
        spec.weight.size() != static_cast<std::size_t>(spec.out_c) * spec.in_c * spec.kh * spec.kw ||
        static_cast<int>(spec.input_zero_point.size()) != spec.in_c)
      throw std::invalid_argument("qconv vnni: inconsistent layer (input channels must be a multiple of 4)");
    block_c_ = shape_.vectors * kLanes;
    blocks_ = (spec.out_c + block_c_ - 1) / block_c_;
    taps_ = spec.kh * spec.kw;
    groups_ = spec.in_c / 4;
    const int padded = blocks_ * block_c_;
    packed_.assign(static_cast<std::size_t>(padded) * taps_ * spec.in_c, 0);
    std::vector<std::int32_t> compensation(padded, 0);
    for (int oc = 0; oc < spec.out_c; ++oc) {
      const int b = oc / block_c_, lane = oc % block_c_;
      for (int i = 0; i < spec.in_c; ++i)
        for (int t = 0; t < taps_; ++t) {
          const std::int8_t wq = spec.weight[(static_cast<std::size_t>(oc) * spec.in_c + i) * taps_ + t];
          const std::size_t group = (static_cast<std::size_t>(b) * taps_ + t) * groups_ + i / 4;
          packed_[(group * block_c_ + lane) * 4 + i % 4] = wq;
          compensation[oc] += static_cast<std::int32_t>(wq) * spec.input_zero_point[i];
        }
    }
    compensation_ = std::move(compensation);
    auto pad_to = [padded](const std::vector<float>& v, float fill) {
      std::vector<float> out(padded, fill);
      std::copy(v.begin(), v.end(), out.begin());
      return out;
    };
    weight_scale_ = pad_to(spec.weight_scale, 1.0f);
    bias_ = pad_to(spec.bias, 0.0f);
    bn_scale_ = spec.bn_scale.empty() ? std::vector<float>(padded, 1.0f) : pad_to(spec.bn_scale, 1.0f);
    bn_shift_ = spec.bn_shift.empty() ? std::vector<float>(padded, 0.0f) : pad_to(spec.bn_shift, 0.0f);
    zero_points_ = spec.input_zero_point;
  }

  std::size_t scratch_bytes() const override { return 0; }

  using QConvKernel::bind;
  void bind(std::span<const QTensorView> sources, const QTensorView& dst, std::byte*) override {
    check_sources(sources, spec_.in_c, h_, w_, 4);  // a group of 4 channels never straddles two
    if (dst.c != spec_.out_c || dst.h != h_ || dst.w != w_)
      throw std::invalid_argument("qconv vnni: destination view does not match the layer");
    sources_ = static_cast<int>(sources.size());
    int first = 0;
    for (int s = 0; s < sources_; ++s) {
      src_[s] = sources[s];
      first_channel_[s] = first;
      first += sources[s].c;
    }
    dst_ = dst;
  }

  void run() noexcept override { run_tiles(pool_, *this, h_, w_, blocks_, shape_); }

  const char* implementation() const noexcept override { return "avx512:vnni-int8"; }
  Isa isa() const noexcept override { return Isa::kAvx512Vnni; }

  // One P x V register tile at (y, x0..x0+n), output-channel block `block`; called by
  // run_tiles() (register_tiles.hpp).
  template <int V, int P>
  void tile(int y, int x0, int n, int block) const noexcept {
    __m512i acc[P][V];
#pragma GCC unroll 16
    for (int p = 0; p < P; ++p)
#pragma GCC unroll 4
      for (int v = 0; v < V; ++v) acc[p][v] = _mm512_setzero_si512();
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
            (static_cast<std::size_t>(block) * taps_ + ky * spec_.kw + kx) * groups_ * (V * kLanes * 4);
        for (int s = 0; s < sources_; ++s) {
          const QTensorView& src = src_[s];
          const std::uint8_t* padding = zero_points_.data() + first_channel_[s];
          for (int p = 0; p < P; ++p) in[p] = pixel[p] >= 0 ? src.data + pixel[p] * src.ld : padding;
          const int groups = src.c / 4;
          for (int g = 0; g < groups; ++g, wt += V * kLanes * 4) {
            __m512i wv[V];
#pragma GCC unroll 4
            for (int v = 0; v < V; ++v) wv[v] = _mm512_loadu_si512(wt + v * kLanes * 4);
#pragma GCC unroll 16
            for (int p = 0; p < P; ++p) {
              std::int32_t four;
              std::memcpy(&four, in[p] + 4 * g, sizeof four);
              const __m512i a = _mm512_set1_epi32(four);
#pragma GCC unroll 4
              for (int v = 0; v < V; ++v) acc[p][v] = _mm512_dpbusd_epi32(acc[p][v], a, wv[v]);
            }
          }
        }
      }
    }
    store<V, P>(acc, y, x0, n, block);
  }

 private:
  template <int V, int P>
  void store(const __m512i (&acc)[P][V], int y, int x0, int n, int block) const noexcept {
    const __m512 slope = _mm512_set1_ps(kLeakySlope);
    const __m512 inv_out = _mm512_set1_ps(1.0f / spec_.output.scale);
    const __m512 out_zero = _mm512_set1_ps(static_cast<float>(spec_.output.zero_point));
    const __m512 lo = _mm512_setzero_ps(), hi = _mm512_set1_ps(255.0f);
    const __m512 residual_scale = _mm512_set1_ps(spec_.residual.scale);
    const __m512i residual_zero = _mm512_set1_epi32(spec_.residual.zero_point);
    const bool bn = !spec_.bn_scale.empty();
    const int c0 = block * V * kLanes;
    for (int v = 0; v < V; ++v) {
      const int c = c0 + v * kLanes;
      const int live = std::min(kLanes, spec_.out_c - c);
      if (live <= 0) break;
      const __mmask16 mask = static_cast<__mmask16>(live == kLanes ? 0xFFFFu : (1u << live) - 1u);
      const __m512i comp = _mm512_loadu_si512(compensation_.data() + c);
      const __m512 ws = _mm512_loadu_ps(weight_scale_.data() + c);
      const __m512 bias = _mm512_loadu_ps(bias_.data() + c);
      const __m512 scale = _mm512_loadu_ps(bn_scale_.data() + c);
      const __m512 shift = _mm512_loadu_ps(bn_shift_.data() + c);
      for (int p = 0; p < n; ++p) {
        const __m512 sum = _mm512_cvtepi32_ps(_mm512_sub_epi32(acc[p][v], comp));
        __m512 r = _mm512_fmadd_ps(sum, ws, bias);
        if (spec_.leaky) r = _mm512_max_ps(r, _mm512_mul_ps(r, slope));
        if (bn) r = _mm512_fmadd_ps(r, scale, shift);
        std::uint8_t* d = dst_.at(y, x0 + p) + c;
        if (spec_.accumulate) {
          const __m512i before = _mm512_cvtepu8_epi32(_mm_maskz_loadu_epi8(mask, d));
          const __m512 residual = _mm512_cvtepi32_ps(_mm512_sub_epi32(before, residual_zero));
          r = _mm512_add_ps(r, _mm512_mul_ps(residual, residual_scale));
        }
        __m512 q = _mm512_roundscale_ps(_mm512_mul_ps(r, inv_out), _MM_FROUND_TO_NEAREST_INT | _MM_FROUND_NO_EXC);
        q = _mm512_min_ps(hi, _mm512_max_ps(lo, _mm512_add_ps(q, out_zero)));
        _mm_mask_storeu_epi8(d, mask, _mm512_cvtepi32_epi8(_mm512_cvtps_epi32(q)));
      }
    }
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

std::unique_ptr<QConvKernel> make_vnni_qconv(const QConvSpec& spec, int h, int w, ThreadPool& pool) {
  return std::make_unique<QConvVnni>(spec, h, w, pool);
}

#pragma GCC pop_options

#else  // no VNNI build support

std::unique_ptr<QConvKernel> make_vnni_qconv(const QConvSpec& spec, int h, int w, ThreadPool& pool) {
  return make_ref_qconv(spec, h, w, pool);
}

#endif

}  // namespace ldn::core::nn::detail
