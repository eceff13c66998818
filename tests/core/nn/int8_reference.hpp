#pragma once
// Naive int8 convolution written straight from the QConvSpec documentation (plain loops, int32
// accumulation, float epilogue op by op), the yardstick of the int8 kernel tests. Views may
// have any pixel stride; with spec.accumulate, dst's current content is the residual.

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <vector>

#include "kernels/kernels.hpp"

namespace ldn::test {

using QTensorView = core::nn::detail::QTensorView;

inline void naive_qconv(const core::nn::detail::QConvSpec& s, const QTensorView& src,
                        const QTensorView& dst) {
  const int h = src.h, w = src.w;
  const float inv = 1.0f / s.output.scale;
  // Results go to a copy first: dst may be read (accumulate) while it is written.
  std::vector<std::uint8_t> out(static_cast<std::size_t>(h) * w * s.out_c);
  for (int y = 0; y < h; ++y)
    for (int x = 0; x < w; ++x)
      for (int o = 0; o < s.out_c; ++o) {
        std::int32_t acc = 0;
        for (int i = 0; i < s.in_c; ++i)
          for (int ky = 0; ky < s.kh; ++ky)
            for (int kx = 0; kx < s.kw; ++kx) {
              const int iy = y - s.pad + ky * s.dilation;
              const int ix = x - s.pad + kx * s.dilation;
              // Zero padding: the tap's q equals the zero point.
              const int q = (iy < 0 || iy >= h || ix < 0 || ix >= w) ? s.input_zero_point[i]
                                                                     : src.at(iy, ix)[i];
              const int wt =
                  s.weight[((static_cast<std::size_t>(o) * s.in_c + i) * s.kh + ky) * s.kw + kx];
              acc += wt * (q - s.input_zero_point[i]);
            }
        float v = std::fma(static_cast<float>(acc), s.weight_scale[o], s.bias[o]);
        if (s.leaky) v = std::max(v, core::nn::detail::kLeakySlope * v);
        if (!s.bn_scale.empty()) v = std::fma(v, s.bn_scale[o], s.bn_shift[o]);
        if (s.accumulate)
          v += s.residual.scale *
               static_cast<float>(static_cast<int>(dst.at(y, x)[o]) - s.residual.zero_point);
        const float q = std::nearbyint(v * inv) + static_cast<float>(s.output.zero_point);
        out[(static_cast<std::size_t>(y) * w + x) * s.out_c + o] =
            static_cast<std::uint8_t>(std::clamp(q, 0.0f, 255.0f));
      }
  for (int y = 0; y < h; ++y)
    for (int x = 0; x < w; ++x)
      std::copy_n(&out[(static_cast<std::size_t>(y) * w + x) * s.out_c], s.out_c, dst.at(y, x));
}

}  // namespace ldn::test
