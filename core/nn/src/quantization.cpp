#include "ldn/core/nn/quantization.hpp"

#include "kernels/kernels.hpp"
#include "ldn/core/nn/architecture.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <stdexcept>

namespace ldn::core::nn {

const std::vector<std::string>& quantized_activations() {
  static const std::vector<std::string> names = default_architecture()->quantized_activations();
  return names;
}

Calibrator::Calibrator(CalibrationMethod method, const Architecture* arch)
    : method_(method), arch_(arch ? arch : default_architecture().get()) {}

std::string quant_scale_tensor(std::string_view activation) {
  return "quant." + std::string(activation) + ".scale";
}
std::string quant_zero_point_tensor(std::string_view activation) {
  return "quant." + std::string(activation) + ".zero_point";
}

void Calibrator::observe(std::string_view name, const float* data, int h, int w, int c, int ld) {
  float lo = std::numeric_limits<float>::infinity(), hi = -lo;
  const std::size_t pixels = static_cast<std::size_t>(h) * w;
  for (std::size_t p = 0; p < pixels; ++p) {
    const float* v = data + p * ld;
    for (int ch = 0; ch < c; ++ch) {
      lo = std::min(lo, v[ch]);
      hi = std::max(hi, v[ch]);
    }
  }
  auto it = ranges_.find(name);
  if (it == ranges_.end()) it = ranges_.emplace(std::string(name), Range{lo, hi, 0, {}}).first;
  Range& r = it->second;
  r.min = std::min(r.min, lo);
  r.max = std::max(r.max, hi);
  ++r.tensors;
  if (method_ == CalibrationMethod::kMse) {
    // A fixed number of values per observation, strided so every part of the image counts.
    constexpr std::size_t kPerObservation = 16384;
    const std::size_t n = pixels * static_cast<std::size_t>(c);
    const std::size_t stride = std::max<std::size_t>(1, n / kPerObservation);
    for (std::size_t k = (r.tensors * 7919) % stride; k < n; k += stride)
      r.sample.push_back(data[(k / c) * ld + k % c]);
  }
}

namespace {

// Squared error of quantizing `sample` with `q` as the kernels do (clipped values count their
// clipping error).
double quantization_error(const std::vector<float>& sample, ActivationQuant q) {
  double err = 0;
  const float inv = 1.0f / q.scale;
  for (const float v : sample) {
    const int level = detail::quantize_value(v, inv, q.zero_point);
    const double back = static_cast<double>(q.scale) * (level - q.zero_point);
    err += (back - v) * (back - v);
  }
  return err;
}

// The min/max scale shrunk to the clipping range that quantizes the sample best.
float mse_scale(const std::vector<float>& sample, float full_scale, int zero_point) {
  float best = full_scale;
  double best_err = quantization_error(sample, {full_scale, zero_point});
  for (int i = 1; i < 80; ++i) {
    const float candidate = full_scale * (1.0f - 0.01f * static_cast<float>(i));
    const double err = quantization_error(sample, {candidate, zero_point});
    if (err < best_err) {
      best_err = err;
      best = candidate;
    }
  }
  return best;
}

}  // namespace

std::map<std::string, ActivationQuant> Calibrator::result() const {
  std::map<std::string, ActivationQuant> out;
  for (const auto& name : arch_->quantized_activations()) {
    const auto it = ranges_.find(name);
    if (it == ranges_.end() || it->second.tensors == 0)
      throw std::runtime_error("calibration never saw activation '" + name + "'");
    if (!std::isfinite(it->second.min) || !std::isfinite(it->second.max))
      throw std::runtime_error("calibration saw non-finite values in '" + name + "'");
    out[name] = {1.0f, it->second.min < 0.0f ? 128 : 0};
  }
  // The slices of one concatenation (the input of one convolution) share their zero point.
  for (std::size_t i = 0; i < arch_->ops.size(); ++i) {
    if (arch_->ops[i].kind != OpKind::kConcat) continue;
    std::vector<std::string> group;
    for (int source : arch_->concat_sources(static_cast<int>(i)))
      group.push_back(arch_->activation_of(source));
    const bool signed_group = std::any_of(group.begin(), group.end(), [&](const std::string& n) {
      return out[n].zero_point != 0;
    });
    if (signed_group)
      for (const auto& n : group) out[n].zero_point = 128;
  }
  constexpr float kSmallest = 1e-8f;  // a tensor that is always 0 still needs a valid scale
  for (auto& [name, q] : out) {
    const Range& r = ranges_.find(name)->second;
    q.scale = q.zero_point == 0 ? r.max / 255.0f : std::max(-r.min / 128.0f, r.max / 127.0f);
    q.scale = std::max(q.scale, kSmallest);
    if (method_ == CalibrationMethod::kMse && !r.sample.empty())
      q.scale = std::max(mse_scale(r.sample, q.scale, q.zero_point), kSmallest);
  }
  return out;
}

}  // namespace ldn::core::nn
