#pragma once
/// @file architecture.hpp
/// @brief The network as data: the ops of a 4DenoiseNet-family graph, their inputs and widths.
///
/// One JSON text (models/arch/*.json; the built-in default is models/arch/4denoisenet.json,
/// compiled in) describes the graph. The weight file carries it in its metadata (`network`);
/// files without it are the default. From it follow the parameter tensors (weights.hpp), the
/// int8 activations (quantization.hpp) and the engine's plan (engine.cpp); training/model.py
/// builds the PyTorch module from the same text.
///
/// Ops, each naming the tensor it writes ("name") and reading earlier tensors ("input" or
/// "inputs"; the network inputs are "input.current" and "input.previous"):
/// - knn_spatial / knn_temporal: the kNN block over the 5x5 / 7x7 window (exactly one of each,
///   computed in one pass), "out" channels (<= 32), ReLU; weight tensor "weight".
/// - conv: "out" channels, "kernel" x "kernel", "dilation", "pad", LeakyReLU(0.01), then the
///   BatchNorm "bn" when given, then "residual" (an earlier conv's output) added in place.
/// - concat: the channels of "inputs" side by side (written in place where the backend allows).
/// - avg_pool: 3x3, stride 2, pad 1 (AvgPool2d, padding counted): half resolution.
/// - pixel_shuffle: factor 2 (channels / 4, double resolution).
/// - attention: MGA of inputs (x, guide) with parameters "param".conv1 / .conv2.
/// - head: 1x1 logits to "classes" (3: empty, non-snow, snow), softmax and arg-max; the last op.
/// - intensity: the current scan's intensity features (training/NETWORK.md §7), "out" 4, at
///   full resolution, from ["input.current"]; only when "input" lists "intensity" after
///   range, x, y, z (and then the description must read it).
/// Optional on every op: "stage" (timing group; default the name up to its first '.'),
/// "alias" (another name for its tensor), "dropout" (training only).

#include <cstdint>
#include <memory>
#include <string>
#include <string_view>
#include <vector>

namespace ldn::core::nn {

enum class OpKind : std::uint8_t {
  kKnnSpatial,
  kKnnTemporal,
  kConv,
  kConcat,
  kAvgPool,
  kPixelShuffle,
  kAttention,
  kHead,
  kIntensity,
};

struct ArchOp {
  std::string name;
  OpKind kind = OpKind::kConv;
  std::vector<int> inputs;  ///< op indices; kInputCurrent / kInputPrevious for the network input
  int channels = 0;         ///< of the tensor it writes
  int level = 0;            ///< resolution: rows and columns divided by 2^level
  int kernel = 1, dilation = 1, pad = 0;
  int residual = -1;  ///< conv: op whose output this one adds to (and shares storage with)
  std::string bn;     ///< conv: BatchNorm parameter prefix, empty for none
  std::string param;  ///< parameter prefix (conv, attention, head) or tensor (kNN)
  std::string stage;
  std::string alias;
};

inline constexpr int kInputCurrent = -1;
inline constexpr int kInputPrevious = -2;

struct Architecture {
  std::string name;
  std::string text;                  ///< the JSON it was parsed from
  bool reads_intensity = false;      ///< "input" lists "intensity": an intensity op exists
  std::vector<std::string> modules;  ///< parameter groups in the reference's state-dict order
  std::vector<ArchOp> ops;           ///< in execution order

  /// Index of the op writing `name` (or aliased so); -1 if none.
  [[nodiscard]] int find(std::string_view name) const noexcept;
  /// Activations the int8 engine stores quantized: kNN, conv, attention and intensity outputs
  /// in op order.
  [[nodiscard]] std::vector<std::string> quantized_activations() const;
  /// The activation whose quantization op `i`'s output carries (pooling and pixel shuffle keep
  /// their input's; a conv with a residual its own).
  [[nodiscard]] const std::string& activation_of(int i) const;
  /// The ops whose outputs a concatenation puts side by side (nested concats flattened).
  [[nodiscard]] std::vector<int> concat_sources(int i) const;
  /// Highest `level` of any op (the input must divide by 2^max_level()).
  [[nodiscard]] int max_level() const noexcept;
};

/// Parses and validates a description; throws std::runtime_error naming `source` and the
/// problem (unknown op or input, widths that do not fit, a tensor in two concatenations...).
[[nodiscard]] std::shared_ptr<const Architecture> parse_architecture(std::string_view json,
                                                                     std::string_view source);
/// Reads and parses a description file.
[[nodiscard]] std::shared_ptr<const Architecture> load_architecture(const std::string& path);
/// The built-in 4DenoiseNet (models/arch/4denoisenet.json as of the build).
[[nodiscard]] const std::shared_ptr<const Architecture>& default_architecture();

}  // namespace ldn::core::nn
