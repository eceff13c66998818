#pragma once
/// @file quantization.hpp
/// @brief Post-training static int8 quantization of 4DenoiseNet: which activations are
/// quantized, how their scales are stored, and the calibration that computes them.
///
/// Scheme (documented in models/README.md):
/// - Weights: symmetric per output channel in 7 bits (-63..63, stored as int8), computed when
///   an int8 engine is created from the float weights and the activation scales (input scales
///   are folded in). 7 bits keep AVX2's byte dot product (vpmaddubsw) exact; on held-out data
///   they score within 0.001 IoU of 8 bits (models/README.md).
/// - Activations: u8 per tensor, real = scale * (q - zero_point). Tensors that are never
///   negative (the ReLU outputs of the kNN block) use zero point 0 and the whole 0..255;
///   signed ones (everything after LeakyReLU + BatchNorm) use 128, i.e. s8 stored with a +128
///   offset, so one u8 x s8 kernel serves both.
/// - Float stays: input normalisation, the kNN geometry and its 36/27 -> 32 matrices (0.7 % of
///   the MACs, and their selection is a comparison of ranges), the MGA attention vector and
///   its sigmoid/softmax, pooling arithmetic, logits and softmax.
/// - BatchNorm scale/shift, bias, LeakyReLU, the residual add and requantization are fused
///   into every convolution.
/// Stored in the weight file as F32 tensors `quant.<activation>.scale` and
/// `quant.<activation>.zero_point`, shape [1], for every name in quantized_activations().

#include <cstdint>
#include <map>
#include <string>
#include <string_view>
#include <vector>

namespace ldn::core::nn {

/// Quantization of one activation tensor: real = scale * (q - zero_point), q in 0..255.
struct ActivationQuant {
  float scale = 1.0f;
  int zero_point = 0;
};

struct Architecture;

/// The activations the int8 engine stores quantized for the built-in 4DenoiseNet, in network
/// order (Architecture::quantized_activations() for any description). A convolution's name
/// ("resBlock1.conv2") stands for the tensor it writes after its fused epilogue; conv5 of a
/// residual block includes the shortcut added to it. "knn.spatial", "knn.temporal" and
/// "attentionBlock.out" are the outputs of those blocks.
[[nodiscard]] const std::vector<std::string>& quantized_activations();

/// Weight-file tensor names of an activation's scale and zero point.
[[nodiscard]] std::string quant_scale_tensor(std::string_view activation);
[[nodiscard]] std::string quant_zero_point_tensor(std::string_view activation);

/// How a tensor's observed values become its scale.
enum class CalibrationMethod : std::uint8_t {
  kMinMax = 0,  ///< the whole observed range: nothing clips, rare outliers cost resolution
  kMse = 1,     ///< the clipping range that minimises the squared quantization error of a
                ///< sample of the observed values (outliers clip, the bulk gets finer steps)
};

/// Collects activation statistics over calibration frames and turns them into
/// ActivationQuant. Not for the real-time path (allocates).
class Calibrator {
 public:
  /// Calibrates the activations of `arch` (the built-in 4DenoiseNet when null; the
  /// description must outlive the calibrator).
  explicit Calibrator(CalibrationMethod method = CalibrationMethod::kMse,
                      const Architecture* arch = nullptr);
  /// Adds the values of one activation tensor (HWC, `ld` floats between pixels).
  void observe(std::string_view name, const float* data, int h, int w, int c, int ld);
  /// Scales and zero points for every quantized activation. Zero point 0 when a tensor was
  /// never negative, else 128; the slices of one concatenation share the zero point (so a
  /// library kernel with a per-tensor source zero point can run it). Throws
  /// std::runtime_error when an activation was never observed.
  [[nodiscard]] std::map<std::string, ActivationQuant> result() const;

 private:
  struct Range {
    float min = 0, max = 0;
    std::size_t tensors = 0;
    std::vector<float> sample;  ///< evenly strided values of every observation
  };
  CalibrationMethod method_;
  const Architecture* arch_;
  std::map<std::string, Range, std::less<>> ranges_;
};

}  // namespace ldn::core::nn
