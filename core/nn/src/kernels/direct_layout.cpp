// Weight and per-channel layouts of the direct convolutions (kernels.hpp), made once at
// start-up for every ISA's kernel.

#include <algorithm>

#include "kernels/kernels.hpp"

namespace ldn::core::nn::detail {

std::vector<float> pack_direct_conv_weights(const ConvSpec& spec, int block_c, int blocks) {
  const int taps = spec.kh * spec.kw;
  std::vector<float> packed(static_cast<std::size_t>(blocks) * block_c * taps * spec.in_c, 0.0f);
  for (int oc = 0; oc < spec.out_c; ++oc) {
    const int b = oc / block_c, lane = oc % block_c;
    for (int i = 0; i < spec.in_c; ++i)
      for (int t = 0; t < taps; ++t)
        packed[((static_cast<std::size_t>(b) * taps + t) * spec.in_c + i) * block_c + lane] =
            spec.weight[(static_cast<std::size_t>(oc) * spec.in_c + i) * taps + t];
  }
  return packed;
}

std::vector<float> padded_channels(std::span<const float> values, int padded, float fill) {
  std::vector<float> out(static_cast<std::size_t>(padded), fill);
  std::copy(values.begin(), values.end(), out.begin());
  return out;
}

}  // namespace ldn::core::nn::detail
