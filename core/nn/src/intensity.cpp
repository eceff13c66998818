#include "ldn/core/nn/intensity.hpp"

namespace ldn::core::nn::detail {

const std::array<float, 256> kIntensityLog = [] {
  std::array<float, 256> t{};
  for (std::size_t k = 0; k < t.size(); ++k)
    t[k] = std::log1p(static_cast<float>(k)) / std::log1p(kIntensityFullScale);
  return t;
}();

}  // namespace ldn::core::nn::detail
