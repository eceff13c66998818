#pragma once
// Helpers shared by the engine tests: golden file access and input images.

#include <gtest/gtest.h>

#include <string>

#include "common/test_data.hpp"
#include "ldn/core/nn/safetensors.hpp"
#include "ldn/core/range_image.hpp"

namespace ldn::test {

inline std::filesystem::path nn_golden(const std::string& name) {
  return source_file("tests/core/nn/golden/" + name);
}

/// Fills layer 0 of `image` from the golden raw arrays "input.<which>.{range,x,y,z}".
inline void image_from_golden(const core::nn::SafeTensorsFile& g, const std::string& which,
                              core::RangeImage& image) {
  const auto& r = g.tensors.at("input." + which + ".range").data;
  const auto& x = g.tensors.at("input." + which + ".x").data;
  const auto& y = g.tensors.at("input." + which + ".y").data;
  const auto& z = g.tensors.at("input." + which + ".z").data;
  // Networks that read intensity have it in their golden files; the others see 0.
  const auto intensity = g.tensors.find("input." + which + ".intensity");
  image.clear();
  for (std::size_t p = 0; p < r.size(); ++p) {
    const float i = intensity == g.tensors.end() ? 0.0f : intensity->second.data[p];
    if (r[p] > 0.0f) image.set_pixel(p, r[p], x[p], y[p], z[p], i, core::ReturnType::kSingle, 0);
  }
}

}  // namespace ldn::test

#include "ldn/core/nn/engine.hpp"
#include "ldn/core/nn/quantization.hpp"
#include "ldn/core/nn/synthetic.hpp"
#include "ldn/core/nn/weights.hpp"

namespace ldn::test {

/// Random weights (of `arch`, default 4DenoiseNet) with int8 activation scales calibrated on
/// synthetic scans.
inline core::nn::Weights quantized_random_weights(
    std::uint32_t seed, core::RangeImageGeometry g = {32, 256, 1},
    std::shared_ptr<const core::nn::Architecture> arch = core::nn::default_architecture()) {
  return core::nn::calibrate_on_synthetic_scans(core::nn::Weights::random(seed, std::move(arch)),
                                                g);
}

/// A network description of models/arch/.
inline std::shared_ptr<const core::nn::Architecture> arch_file(const std::string& name) {
  return core::nn::load_architecture(source_file("models/arch/" + name).string());
}

}  // namespace ldn::test
