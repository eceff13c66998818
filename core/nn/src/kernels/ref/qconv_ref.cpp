// Portable int8 convolution: the oracle of the int8 kernels and the path for CPUs without
// VNNI. Plain C++ with int32 accumulation; the inner loop runs over output channels of a
// tap-major weight copy so the compiler vectorises it. The float epilogue is written op for
// op as the VNNI kernel's (fma where it fuses, separate multiply/max where it does not) so
// both produce the same bytes.

#include <algorithm>
#include <cmath>
#include <stdexcept>
#include <string>
#include <vector>

#include "kernels/kernels.hpp"

namespace ldn::core::nn::detail {

QConvSpec quantize_conv(const ConvSpec& f, std::span<const ActivationQuant> input_channels,
                        ActivationQuant output, ActivationQuant residual) {
  if (static_cast<int>(input_channels.size()) != f.in_c)
    throw std::invalid_argument("quantize_conv: one input quantization per input channel needed");
  if (!(output.scale > 0.0f) || !std::isfinite(output.scale) || output.zero_point < 0 ||
      output.zero_point > 255)
    throw std::invalid_argument("quantize_conv: invalid output quantization");
  QConvSpec q;
  q.in_c = f.in_c;
  q.out_c = f.out_c;
  q.kh = f.kh;
  q.kw = f.kw;
  q.dilation = f.dilation;
  q.pad = f.pad;
  q.leaky = f.leaky;
  q.bias.assign(f.bias.begin(), f.bias.end());
  q.bn_scale.assign(f.bn_scale.begin(), f.bn_scale.end());
  q.bn_shift.assign(f.bn_shift.begin(), f.bn_shift.end());
  q.accumulate = f.accumulate;
  q.residual = residual;
  q.output = output;
  q.input_zero_point.resize(f.in_c);
  for (int i = 0; i < f.in_c; ++i) {
    const ActivationQuant& a = input_channels[i];
    if (!(a.scale > 0.0f) || a.zero_point < 0 || a.zero_point > 255)
      throw std::invalid_argument("quantize_conv: invalid input quantization");
    q.input_zero_point[i] = static_cast<std::uint8_t>(a.zero_point);
  }
  // One input step of channel i is worth scale_i: fold it into the weight, then quantize the
  // folded weights symmetrically per output channel (-63..63 for each row: kernels.hpp).
  const int taps = f.kh * f.kw;
  const std::size_t per_oc = static_cast<std::size_t>(f.in_c) * taps;
  q.weight.resize(per_oc * f.out_c);
  q.weight_scale.resize(f.out_c);
  std::vector<double> folded(per_oc);
  for (int o = 0; o < f.out_c; ++o) {
    double peak = 0;
    for (int i = 0; i < f.in_c; ++i)
      for (int t = 0; t < taps; ++t) {
        const std::size_t k = static_cast<std::size_t>(i) * taps + t;
        folded[k] = static_cast<double>(f.weight[o * per_oc + k]) * input_channels[i].scale;
        peak = std::max(peak, std::fabs(folded[k]));
      }
    constexpr double kMax = kQuantizedWeightMax;
    const double step = peak > 0 ? peak / kMax : 1.0;
    q.weight_scale[o] = static_cast<float>(step);
    for (std::size_t k = 0; k < per_oc; ++k)
      q.weight[o * per_oc + k] =
          static_cast<std::int8_t>(std::clamp(std::nearbyint(folded[k] / step), -kMax, kMax));
  }
  return q;
}

bool weights_fit_7_bits(const QConvSpec& spec) noexcept {
  return std::all_of(spec.weight.begin(), spec.weight.end(),
                     [](std::int8_t w) { return w >= -64 && w <= 63; });
}

namespace {

// acc[o] += a * w[o]. The restrict qualifiers matter: int8 weights are char-typed, which may
// alias anything, and without them the compiler does not vectorise the loop.
void multiply_add(std::int32_t* __restrict acc, const std::int8_t* __restrict w, std::int32_t a,
                  int n) noexcept {
  for (int o = 0; o < n; ++o) acc[o] += a * static_cast<std::int32_t>(w[o]);
}

class QConvRef final : public QConvKernel {
 public:
  QConvRef(const QConvSpec& spec, int h, int w, ThreadPool& pool)
      : spec_(spec), h_(h), w_(w), pool_(pool) {
    if (spec.in_c <= 0 || spec.out_c <= 0 || spec.kh <= 0 || spec.kw <= 0 || spec.dilation <= 0 ||
        spec.weight.size() !=
            static_cast<std::size_t>(spec.out_c) * spec.in_c * spec.kh * spec.kw ||
        static_cast<int>(spec.input_zero_point.size()) != spec.in_c)
      throw std::invalid_argument("qconv: inconsistent layer");
    taps_ = spec.kh * spec.kw;
    // [tap][ic][oc] so the innermost loop is over contiguous output channels.
    packed_.resize(spec.weight.size());
    for (int o = 0; o < spec.out_c; ++o)
      for (int i = 0; i < spec.in_c; ++i)
        for (int t = 0; t < taps_; ++t)
          packed_[(static_cast<std::size_t>(t) * spec.in_c + i) * spec.out_c + o] =
              spec.weight[(static_cast<std::size_t>(o) * spec.in_c + i) * taps_ + t];
  }

  std::size_t scratch_bytes() const override {
    return sizeof(std::int32_t) * spec_.out_c * static_cast<std::size_t>(pool_.threads());
  }

  using QConvKernel::bind;
  void bind(std::span<const QTensorView> sources, const QTensorView& dst,
            std::byte* scratch) override {
    check_sources(sources, spec_.in_c, h_, w_, 1);
    if (dst.c != spec_.out_c || dst.h != h_ || dst.w != w_)
      throw std::invalid_argument("qconv: destination view does not match the layer");
    sources_ = static_cast<int>(sources.size());
    std::copy(sources.begin(), sources.end(), src_);
    dst_ = dst;
    acc_ = reinterpret_cast<std::int32_t*>(scratch);
  }

  void run() noexcept override {
    pool_.parallel_for(h_, [this](int begin, int end, int thread) noexcept {
      std::int32_t* acc = acc_ + static_cast<std::size_t>(thread) * spec_.out_c;
      for (int y = begin; y < end; ++y)
        for (int x = 0; x < w_; ++x) pixel(y, x, acc);
    });
  }

  const char* implementation() const noexcept override { return "ref:int8"; }

 private:
  void pixel(int y, int x, std::int32_t* acc) const noexcept {
    const QConvSpec& s = spec_;
    std::fill(acc, acc + s.out_c, 0);
    for (int ky = 0; ky < s.kh; ++ky) {
      const int iy = y - s.pad + ky * s.dilation;
      if (iy < 0 || iy >= h_) continue;  // zero padding: q = zero point, adds nothing
      for (int kx = 0; kx < s.kw; ++kx) {
        const int ix = x - s.pad + kx * s.dilation;
        if (ix < 0 || ix >= w_) continue;
        const std::int8_t* wt =
            packed_.data() + static_cast<std::size_t>(ky * s.kw + kx) * s.in_c * s.out_c;
        int i = 0;
        for (int part = 0; part < sources_; ++part) {
          const std::uint8_t* in = src_[part].at(iy, ix);
          for (int k = 0; k < src_[part].c; ++k, ++i, wt += s.out_c)
            multiply_add(acc, wt, static_cast<std::int32_t>(in[k]) - s.input_zero_point[i],
                         s.out_c);
        }
      }
    }
    const float inv_out = 1.0f / s.output.scale;
    std::uint8_t* d = dst_.at(y, x);
    for (int o = 0; o < s.out_c; ++o) {
      float v = std::fma(static_cast<float>(acc[o]), s.weight_scale[o], s.bias[o]);
      if (s.leaky) v = std::max(v, v * kLeakySlope);
      if (!s.bn_scale.empty()) v = std::fma(v, s.bn_scale[o], s.bn_shift[o]);
      if (s.accumulate)
        v += static_cast<float>(static_cast<int>(d[o]) - s.residual.zero_point) * s.residual.scale;
      d[o] = quantize_value(v, inv_out, s.output.zero_point);
    }
  }

  QConvSpec spec_;
  int h_, w_;
  ThreadPool& pool_;
  int taps_ = 0;
  std::vector<std::int8_t> packed_;
  QTensorView src_[kMaxSources], dst_;
  int sources_ = 0;
  std::int32_t* acc_ = nullptr;
};

}  // namespace

void check_sources(std::span<const QTensorView> sources, int in_c, int h, int w,
                   int channel_multiple) {
  if (sources.empty() || sources.size() > static_cast<std::size_t>(QConvKernel::kMaxSources))
    throw std::invalid_argument("qconv: 1 to " + std::to_string(QConvKernel::kMaxSources) +
                                " source tensors supported");
  int channels = 0;
  for (const QTensorView& v : sources) {
    if (v.h != h || v.w != w || v.c <= 0 || v.c % channel_multiple != 0 || v.ld < v.c ||
        v.data == nullptr)
      throw std::invalid_argument("qconv: a source view does not match the layer");
    channels += v.c;
  }
  if (channels != in_c)
    throw std::invalid_argument("qconv: the sources do not add up to the layer's input channels");
}

std::unique_ptr<QConvKernel> make_ref_qconv(const QConvSpec& spec, int h, int w, ThreadPool& pool) {
  return std::make_unique<QConvRef>(spec, h, w, pool);
}

}  // namespace ldn::core::nn::detail
