#pragma once
/// @file engine_filter.hpp
/// @brief The 4DenoiseNet engine (core::nn::Engine) as the pipeline's filter stage.
///
/// make_filter() builds it for filter.type 4dn. prepare() loads nothing: the weights are loaded
/// once at construction, the engine (arena, kernels, worker threads) is built for the frame
/// geometry in prepare(), and filter() only runs it (noexcept, no allocation).

#include <memory>

#include "ldn/core/nn/engine.hpp"
#include "ldn/core/nn/weights.hpp"
#include "ldn/rt/config.hpp"
#include "ldn/rt/filter.hpp"

namespace ldn::rt {

class EngineFilter final : public FrameFilter {
 public:
  /// Loads and validates config.model.
  /// @throw std::runtime_error naming filter.model and the file when it cannot be loaded.
  explicit EngineFilter(const FilterConfig& config);
  ~EngineFilter() override;
  [[nodiscard]] const char* name() const noexcept override { return "4dn"; }
  /// Builds the engine for geometry.rows × geometry.cols (the network sees each pixel's nearest
  /// return over the layers: core/nn/returns.hpp).
  /// @throw whatever Engine::create throws (odd sizes, backend problems), with context.
  void prepare(const core::RangeImageGeometry& geometry) override;
  /// P(snow) of every return, in every layer: the network's for each pixel's nearest return,
  /// the rule of core/nn/returns.hpp for the others (a second return behind a flake is voted
  /// by its neighbours); a valid return is removed when core::nn::is_snow(P(snow), threshold),
  /// as Engine::clean() and `eval` decide.
  void filter(const core::RangeImage& in, FilterResult& out) noexcept override;
  /// Frames the engine could not run on (not prepared, or another geometry): passed through
  /// unfiltered, every valid point kept, as ClassicalFilter does.
  [[nodiscard]] std::uint64_t rejected_frames() const noexcept { return rejected_frames_; }

 private:
  FilterConfig config_;
  core::nn::Weights weights_;
  std::unique_ptr<core::nn::Engine> engine_;
  std::uint64_t rejected_frames_ = 0;
};

}  // namespace ldn::rt
