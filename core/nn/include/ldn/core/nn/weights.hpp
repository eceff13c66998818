#pragma once
/// @file weights.hpp
/// @brief The 4DenoiseNet parameter set: names and shapes, loading and validation.
///
/// Tensor names are the reference implementation's state-dict names. Every BatchNorm is stored
/// as `<bn>.scale` and `<bn>.shift` (per channel, from running statistics): it follows the
/// LeakyReLU in every block, so it cannot be folded into a convolution. A Weights object is
/// immutable after loading and may be shared read-only between engines.

#include <array>
#include <cstdint>
#include <filesystem>
#include <map>
#include <memory>
#include <span>
#include <string>
#include <string_view>
#include <vector>

#include "ldn/core/nn/architecture.hpp"
#include "ldn/core/nn/quantization.hpp"
#include "ldn/core/nn/safetensors.hpp"

namespace ldn::core::nn {

inline constexpr std::string_view kArchitectureName = "4DenoiseNet";
inline constexpr std::string_view kArchitectureVersion = "1";

/// Name and shape of one parameter tensor the network needs.
struct ParameterSpec {
  std::string name;
  std::vector<std::int64_t> shape;
};

/// Every parameter tensor of the built-in 4DenoiseNet (570,180 values), in a fixed order.
[[nodiscard]] const std::vector<ParameterSpec>& network_parameters();
/// The parameter tensors a description needs: grouped by `modules`, within a module the
/// convolutions' weights and biases in op order, then its BatchNorms (the reference's order,
/// which fixes what Weights::random draws for each).
[[nodiscard]] std::vector<ParameterSpec> network_parameters(const Architecture& arch);

/// Per-channel input normalisation (range, x, y, z): v' = (v - mean) / std.
struct Normalisation {
  std::array<float, 4> mean = {12.12f, 10.88f, 0.23f, -1.04f};
  std::array<float, 4> std = {12.32f, 11.47f, 6.91f, 0.86f};
};

/// Which previous-scan channel the temporal kNN compares with the current centre's range
/// (metadata `temporal_knn_key`): the spec's previous range, or the published code's
/// previous x (what checkpoints trained with it expect).
enum class TemporalKnnKey : std::uint8_t { kRange = 0, kPreviousX = 1 };

/// Validated network weights plus the file's metadata.
class Weights {
 public:
  /// Takes a parsed file and validates it against network_parameters() of its description
  /// (metadata `network`, the built-in 4DenoiseNet when absent): missing or extra
  /// tensors, every shape, the int8 activation scales when present (all or none; scales
  /// finite and positive, zero points whole numbers in 0..255), architecture name/version, checksum of the data section (when the
  /// metadata carries one) and non-finite values. Throws std::runtime_error naming `source`
  /// and the problem.
  static Weights from_file(SafeTensorsFile file, std::string_view source);

  /// Fixed-seed random weights with plausible scales (He-uniform convolutions, BN scale in
  /// [0.5, 1.5], shift in [-0.1, 0.1]); for benchmarks and tests.
  static Weights random(std::uint32_t seed = 1,
                        std::shared_ptr<const Architecture> arch = default_architecture());

  /// The tensor's data; throws std::out_of_range if the name is unknown (start-up only).
  [[nodiscard]] std::span<const float> tensor(std::string_view name) const;
  [[nodiscard]] bool has(std::string_view name) const;
  [[nodiscard]] const std::map<std::string, std::string>& metadata() const noexcept {
    return metadata_;
  }
  [[nodiscard]] const Normalisation& normalisation() const noexcept { return normalisation_; }
  /// The graph these weights belong to.
  [[nodiscard]] const Architecture& architecture() const noexcept { return *arch_; }
  [[nodiscard]] const std::shared_ptr<const Architecture>& architecture_ptr() const noexcept {
    return arch_;
  }
  [[nodiscard]] TemporalKnnKey temporal_knn_key() const noexcept { return temporal_key_; }
  /// Overrides the file's `temporal_knn_key` (e.g. for a checkpoint converted without it).
  void set_temporal_knn_key(TemporalKnnKey key) noexcept { temporal_key_ = key; }
  /// The file carries int8 activation scales (a `lidar-denoise quantize` output).
  [[nodiscard]] bool quantized() const noexcept { return !activation_quant_.empty(); }
  /// Scale and zero point of a quantized activation; throws std::out_of_range when the
  /// weights are not quantized or the name is not in quantized_activations().
  [[nodiscard]] ActivationQuant activation_quant(std::string_view activation) const;
  /// A copy carrying `quant` (one entry per architecture().quantized_activations() name, validated as the
  /// loader does; throws std::invalid_argument otherwise) and `metadata` added.
  [[nodiscard]] Weights with_quantization(const std::map<std::string, ActivationQuant>& quant,
                                          const std::map<std::string, std::string>& metadata) const;
  /// Serialises to safetensors bytes with a sha256 checksum in the metadata.
  [[nodiscard]] std::vector<std::byte> to_safetensors() const;

 private:
  std::shared_ptr<const Architecture> arch_ = default_architecture();
  std::map<std::string, SafeTensor, std::less<>> tensors_;
  std::map<std::string, std::string> metadata_;
  Normalisation normalisation_;
  TemporalKnnKey temporal_key_ = TemporalKnnKey::kRange;
  std::map<std::string, ActivationQuant, std::less<>> activation_quant_;
};

/// Reads and validates a weight file. Throws std::runtime_error with a message naming the
/// file and the problem (missing file, malformed container, wrong tensors, checksum, version).
[[nodiscard]] Weights load_weights(const std::filesystem::path& path);

}  // namespace ldn::core::nn
