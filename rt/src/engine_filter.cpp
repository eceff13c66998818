#include "ldn/rt/engine_filter.hpp"

#include <algorithm>
#include <stdexcept>

#include "ldn/core/nn/returns.hpp"

namespace ldn::rt {
namespace {

core::nn::Weights load(const FilterConfig& config) {
  core::nn::Weights weights;
  try {
    weights = core::nn::load_weights(config.model);
  } catch (const std::exception& e) {
    throw std::runtime_error(std::string("filter.model: ") + e.what());
  }
  if (config.precision == core::nn::Precision::kInt8 && !weights.quantized())
    throw std::runtime_error("filter.model: " + config.model.string() +
                             " is a float model; filter.precision int8 needs one made by "
                             "`lidar-denoise quantize`");
  return weights;
}

}  // namespace

EngineFilter::EngineFilter(const FilterConfig& config) : config_(config), weights_(load(config)) {}

EngineFilter::~EngineFilter() = default;

void EngineFilter::prepare(const core::RangeImageGeometry& geometry) {
  core::nn::EngineConfig ec;
  ec.threads = static_cast<int>(config_.threads);
  ec.backend = config_.backend;
  ec.precision = config_.precision;
  ec.geometry = {geometry.rows, geometry.cols, 1};
  ec.snow_threshold = static_cast<float>(config_.threshold);
  ec.intensity_scale = static_cast<float>(config_.intensity_scale);
  try {
    engine_ = core::nn::Engine::create(weights_, ec);
  } catch (const std::exception& e) {
    throw std::runtime_error("4dn engine for " + std::to_string(geometry.rows) + "x" +
                             std::to_string(geometry.cols) + ": " + e.what());
  }
}

void EngineFilter::filter(const core::RangeImage& in, FilterResult& out) noexcept {
  const std::size_t n = std::min(out.keep.size(), in.range_m.size());
  const std::size_t layer0 = in.geometry().pixels_per_layer();
  const bool ran = engine_ && engine_->run(in) == core::nn::RunStatus::kOk;
  if (!ran) ++rejected_frames_;
  const std::span<const float> snow = ran ? engine_->snow_probability() : std::span<const float>();
  const float threshold = static_cast<float>(config_.threshold);
  std::uint32_t kept = 0;
  std::uint32_t removed = 0;
  for (std::size_t p = 0; p < n; ++p) {
    if (!in.valid(p)) {
      out.keep[p] = 0;
      out.snow_prob[p] = 0.0f;
      continue;
    }
    // Without a result (geometry mismatch) the frame passes through unfiltered. Every layer
    // is decided: a second return by the rule of returns.hpp.
    const float prob = ran ? core::nn::return_snow_probability(
                                 in, snow, static_cast<std::uint32_t>(p / layer0), p % layer0)
                           : 0.0f;
    const bool keep = !core::nn::is_snow(prob, threshold);
    out.keep[p] = keep ? 1 : 0;
    out.snow_prob[p] = prob;
    if (keep) {
      ++kept;
    } else {
      ++removed;
    }
  }
  out.kept = kept;
  out.removed = removed;
}

}  // namespace ldn::rt
