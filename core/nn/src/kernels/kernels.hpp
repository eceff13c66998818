#pragma once
// Internal kernel interface of the engine. Tensors are NHWC float32 views into the arena; a
// view may be a channel slice of a wider tensor (a concatenation written in place), hence the
// separate leading dimension `ld` (floats between consecutive pixels).

#include <algorithm>
#include <cmath>
#include <cstddef>
#include <cstdint>
#include <memory>
#include <span>
#include <vector>

#include "ldn/core/nn/isa.hpp"
#include "ldn/core/nn/quantization.hpp"
#include "ldn/core/nn/thread_pool.hpp"

namespace ldn::core::nn::detail {

/// An NHWC tensor view of element type T (float activations, or uint8 quantized ones).
template <class T>
struct BasicTensorView {
  T* data = nullptr;  ///< first channel of pixel (0, 0)
  int h = 0, w = 0, c = 0;
  int ld = 0;  ///< elements per pixel in the underlying tensor (>= c)
  [[nodiscard]] T* at(int y, int x) const noexcept {
    return data + (static_cast<std::ptrdiff_t>(y) * w + x) * ld;
  }
  [[nodiscard]] BasicTensorView channels(int first, int count) const noexcept {
    return {data + first, h, w, count, ld};
  }
};
using TensorView = BasicTensorView<float>;
/// Quantized activations: real value = scale * (q - zero_point), per tensor (ActivationQuant).
using QTensorView = BasicTensorView<std::uint8_t>;

/// One convolution layer with its fused epilogue, in the order the network applies it:
/// dst (+)= bn(leaky(conv(src) + bias)). Output size equals input size for every layer here.
struct ConvSpec {
  int in_c = 0, out_c = 0, kh = 1, kw = 1, dilation = 1, pad = 0;
  std::span<const float> weight;              ///< OIHW, as in the state dict
  std::span<const float> bias;                ///< out_c
  bool leaky = true;                          ///< LeakyReLU, slope 0.01
  std::span<const float> bn_scale, bn_shift;  ///< empty: no BatchNorm
  bool accumulate = false;                    ///< add to what dst holds (residual shortcut)
};

inline constexpr float kLeakySlope = 0.01f;

/// A prepared convolution. Created and bound at start-up (may throw); run() is noexcept and
/// allocates nothing.
class ConvKernel {
 public:
  virtual ~ConvKernel() = default;
  /// Scratch bytes needed by run() (shared between layers: they run one after another).
  [[nodiscard]] virtual std::size_t scratch_bytes() const = 0;
  /// Fixes the tensors and the scratch the kernel works on.
  virtual void bind(const TensorView& src, const TensorView& dst, std::byte* scratch) = 0;
  virtual void run() noexcept = 0;
  /// Implementation name (for logs and tests).
  [[nodiscard]] virtual const char* implementation() const noexcept = 0;
  /// Instruction set of the project's own code in run(); library kernels (oneDNN, which
  /// dispatches on its own) report kPortable.
  [[nodiscard]] virtual Isa isa() const noexcept { return Isa::kPortable; }
};

/// Start-up work shared by the direct convolutions of every ISA (direct_layout.cpp, compiled for
/// the baseline ISA). OIHW weights repacked to [oc block][tap][ic][block_c]: per (tap, input
/// channel) the block's block_c output channels are contiguous, zero beyond out_c.
std::vector<float> pack_direct_conv_weights(const ConvSpec& spec, int block_c, int blocks);
/// `values` followed by `fill` up to `padded` entries (all `fill` when `values` is empty).
std::vector<float> padded_channels(std::span<const float> values, int padded, float fill);

/// Portable implementation (im2col per row chunk + Eigen GEMM), split by rows over `pool`.
std::unique_ptr<ConvKernel> make_ref_conv(const ConvSpec& spec, int h, int w, ThreadPool& pool);
/// AVX-512 direct convolution (register-tiled, weights repacked here), split by rows over
/// `pool`; call only when avx512_available(). No scratch, no allocation in run().
std::unique_ptr<ConvKernel> make_avx512_conv(const ConvSpec& spec, int h, int w, ThreadPool& pool);

/// AVX2 + FMA direct convolution, the same kernel on 8-lane vectors; call only when
/// avx2_available().
std::unique_ptr<ConvKernel> make_avx2_conv(const ConvSpec& spec, int h, int w, ThreadPool& pool);

/// Whether the per-ISA kernels may run: the CPU has their instructions (checked once) and the
/// ISA limit (isa.hpp) allows them; cpu_features.cpp, thread-safe. In a build without a
/// kernel its make_* function returns the portable one instead.
[[nodiscard]] bool avx2_available() noexcept;       ///< AVX2 + FMA (float and int8 kernels)
[[nodiscard]] bool avx2_vnni_available() noexcept;  ///< AVX2 + FMA + AVX-VNNI (int8 kernels)
[[nodiscard]] bool avx512_available() noexcept;     ///< AVX-512F + FMA (float kernels, kNN)
[[nodiscard]] bool vnni_available() noexcept;       ///< AVX-512F/BW/VL + VNNI (int8 kernels)
[[nodiscard]] bool neon_available() noexcept;       ///< AArch64 Advanced SIMD (float kernels)
[[nodiscard]] bool neon_dot_available() noexcept;   ///< Advanced SIMD + SDOT/UDOT (int8 kernels)
/// AArch64 Advanced SIMD direct convolution, the counterpart of make_avx512_conv; call only
/// when neon_available(). No scratch, no allocation in run().
std::unique_ptr<ConvKernel> make_neon_conv(const ConvSpec& spec, int h, int w, ThreadPool& pool);
/// oneDNN implementation: primitive created here, user-managed scratchpad, fused post-ops.
std::unique_ptr<ConvKernel> make_onednn_conv(const ConvSpec& spec, int h, int w, int src_ld,
                                             int dst_ld, int threads);

// --- int8 ------------------------------------------------------------------------------

/// Quantization of one activation tensor (quantization.hpp): zero point 0 for tensors that are
/// never negative, 128 for signed ones (an s8 tensor stored with a +128 offset, so one u8 x s8
/// kernel serves both).
using ActivationQuant = ::ldn::core::nn::ActivationQuant;

/// One quantized convolution with its fused epilogue. With s_o = weight_scale[o]:
///   acc[o]  = sum over taps t, input channels i of weight[o][i][t] * (q_src[i] - input_zero_point[i])
///             (zero padding = a tap whose q_src equals input_zero_point: it adds nothing)
///   v       = float(acc[o]) * s_o + bias[o];  v = max(v, 0.01 v) if leaky;
///   v       = v * bn_scale[o] + bn_shift[o]    (if BN);
///   v      += residual.scale * (q_dst_before - residual.zero_point)   (if accumulate)
///   q_dst   = clamp(round_half_even(v * inv) + output.zero_point, 0, 255), inv = 1.0f / output.scale
/// Input scales are folded into weight_scale, so a concatenation whose slices have different
/// scales is one tensor here; weights are symmetric per output channel (-127..127).
struct QConvSpec {
  int in_c = 0, out_c = 0, kh = 1, kw = 1, dilation = 1, pad = 0;
  std::vector<std::int8_t> weight;             ///< OIHW
  std::vector<float> weight_scale;             ///< out_c
  std::vector<std::uint8_t> input_zero_point;  ///< in_c
  std::vector<float> bias;                     ///< out_c
  bool leaky = true;
  std::vector<float> bn_scale, bn_shift;  ///< empty: no BatchNorm
  bool accumulate = false;                ///< residual add of what dst holds
  ActivationQuant residual;               ///< quantization of dst's content (accumulate)
  ActivationQuant output;
};

/// Largest weight magnitude quantize_conv gives a layer: 7 bits (-63..63), so that AVX2's byte
/// dot product (vpmaddubsw, int16 pair sums) cannot saturate and runs exactly; the one bit less
/// costs the float-tracking of int8 nothing measurable (models/README.md). Every kernel still
/// takes any int8 weights: those of a spec made otherwise run AVX2's exact int16 path.
inline constexpr int kQuantizedWeightMax = 63;

/// True when every weight of `spec` lies in -64..63, the range in which vpmaddubsw is exact.
[[nodiscard]] bool weights_fit_7_bits(const QConvSpec& spec) noexcept;

/// A prepared int8 convolution; same lifecycle as ConvKernel. Its input may be several
/// tensors, concatenated along channels in the order given (their channel counts add up to
/// in_c): a concatenation is never materialised, each part stays a dense tensor of its own,
/// which the kernels read far faster than channel slices of a wide one.
class QConvKernel {
 public:
  static constexpr int kMaxSources = 4;
  virtual ~QConvKernel() = default;
  [[nodiscard]] virtual std::size_t scratch_bytes() const = 0;
  virtual void bind(std::span<const QTensorView> sources, const QTensorView& dst,
                    std::byte* scratch) = 0;
  void bind(const QTensorView& src, const QTensorView& dst, std::byte* scratch) {
    bind(std::span<const QTensorView>(&src, 1), dst, scratch);
  }
  virtual void run() noexcept = 0;
  [[nodiscard]] virtual const char* implementation() const noexcept = 0;
  /// As ConvKernel::isa().
  [[nodiscard]] virtual Isa isa() const noexcept { return Isa::kPortable; }
};

/// Builds the QConvSpec of a float layer: folds the per-input-channel scales into the
/// weights, quantizes them per output channel and fixes the output quantization.
QConvSpec quantize_conv(const ConvSpec& spec, std::span<const ActivationQuant> input_channels,
                        ActivationQuant output, ActivationQuant residual = {});
/// Requantization of one value (the epilogue's last step), shared by every int8 kernel.
/// Rounds half to even, as the vector kernels' roundscale/cvtps2dq: adding and subtracting
/// 1.5 * 2^23 leaves the float rounded to an integer in the default rounding mode, and unlike
/// nearbyint it vectorises. The clamp to +-512 first keeps it exact and changes nothing
/// after the final clamp to 0..255 (any zero point is in 0..255).
[[nodiscard]] inline std::uint8_t quantize_value(float v, float inv_scale,
                                                 int zero_point) noexcept {
  constexpr float kRound = 12582912.0f;  // 1.5 * 2^23
  const float x = std::min(512.0f, std::max(-512.0f, v * inv_scale));
  const float q = ((x + kRound) - kRound) + static_cast<float>(zero_point);
  return static_cast<std::uint8_t>(std::min(255.0f, std::max(0.0f, q)));
}

/// Portable int8 convolution (plain C++, int32 accumulation): the oracle of the others.
std::unique_ptr<QConvKernel> make_ref_qconv(const QConvSpec& spec, int h, int w, ThreadPool& pool);
/// AVX-512 VNNI direct convolution; call only when vnni_available(). Same integers as the
/// reference, same float epilogue: bit-exact.
std::unique_ptr<QConvKernel> make_vnni_qconv(const QConvSpec& spec, int h, int w, ThreadPool& pool);
/// AVX2 int8 direct convolution (exact int16 pair products, not the saturating vpmaddubsw);
/// call only when avx2_available(). Bit-exact with the reference, like the VNNI kernel.
std::unique_ptr<QConvKernel> make_avx2_qconv(const QConvSpec& spec, int h, int w, ThreadPool& pool);
/// AVX2 int8 direct convolution on AVX-VNNI's vpdpbusd (ymm), exact for any 8-bit weights;
/// call only when avx2_vnni_available(). Bit-exact with the reference.
std::unique_ptr<QConvKernel> make_avx2_vnni_qconv(const QConvSpec& spec, int h, int w,
                                                  ThreadPool& pool);
/// AArch64 direct convolution on the dot-product extension (SDOT); call only when
/// neon_dot_available(). Bit-exact with the reference like the VNNI kernel.
std::unique_ptr<QConvKernel> make_neon_dot_qconv(const QConvSpec& spec, int h, int w,
                                                 ThreadPool& pool);
/// Checks that `sources` fit a layer of in_c channels, h x w (throws std::invalid_argument).
void check_sources(std::span<const QTensorView> sources, int in_c, int h, int w,
                   int channel_multiple);
/// oneDNN int8 convolution (u8 source with zero points, s8 weights, fused post-ops). oneDNN
/// runs only dense single tensors fast, so several sources or channel slices are copied into
/// a dense buffer in scratch first.
std::unique_ptr<QConvKernel> make_onednn_qconv(const QConvSpec& spec, int h, int w, int dst_ld,
                                               int threads);

/// Weights of the kNN block, transposed at start-up so the 32 outputs are contiguous.
struct KnnWeights {
  float spatial[36][32];   ///< [gathered value j][output o] = range_weight.view(32, 36)[o][j]
  float temporal[27][32];  ///< [gathered value j][output o] = pre_range_weight.view(32, 27)[o][j]
  int temporal_key_channel = 0;  ///< channel of `prev` compared with the centre range (0 or 1)
};
/// KNNBlock: fused select-9 + gather + 32x36 (spatial) / 32x27 (temporal) + ReLU, over rows
/// [row_begin, row_end). `cur`, `prev`: 4-channel normalised inputs (range, x, y, z).
void knn_block_rows(const KnnWeights& w, const TensorView& cur, const TensorView& prev,
                    const TensorView& spatial, const TensorView& temporal, int row_begin,
                    int row_end) noexcept;
/// The kNN block's outputs quantized (an int8 engine): the bytes of knn_block_rows() followed
/// by quantize_rows(), bit for bit.
struct KnnQuantizedOutputs {
  QTensorView spatial, temporal;
  ActivationQuant spatial_quant, temporal_quant;
};
/// knn_block_rows() into `out`. `spatial` and `temporal` are float scratch of the output
/// shape, for the scalar kernel, which quantizes after the fact; the vector kernels quantize
/// in registers and never touch them.
void knn_block_rows_quantized(const KnnWeights& w, const TensorView& cur, const TensorView& prev,
                              const TensorView& spatial, const TensorView& temporal,
                              const KnnQuantizedOutputs& out, int row_begin, int row_end) noexcept;

/// AvgPool 3x3, stride 2, padding 1, count_include_pad (divides by 9), output rows in range.
void avg_pool_rows(const TensorView& src, const TensorView& dst, int row_begin,
                   int row_end) noexcept;

/// PixelShuffle(2): src (h, w, 4c) -> dst (2h, 2w, c), for source rows in range.
void pixel_shuffle_rows(const TensorView& src, const TensorView& dst, int row_begin,
                        int row_end) noexcept;

/// int8 counterparts. Pooling keeps the source's quantization (an average stays in its
/// range): the padded taps count as real zeros (q = zero_point), the sum is rounded half up.
void avg_pool_rows(const QTensorView& src, const QTensorView& dst, int zero_point, int row_begin,
                   int row_end) noexcept;
/// The pooled byte of a sum of nine taps (0 .. 9 * 255): sum / 9 rounded half up, i.e.
/// (2 * sum + 9) / 18, as the multiply-high (n * 3641) >> 16, which equals the division for
/// every numerator n up to 2 * 2295 + 9 (NnInt8Kernels.AverageOfNineIsTheRoundedDivision
/// checks them all) and vectorises on 16-bit lanes.
[[nodiscard]] inline std::uint8_t average_of_nine(std::uint16_t sum) noexcept {
  const auto n = static_cast<std::uint16_t>(2 * sum + 9);
  return static_cast<std::uint8_t>((static_cast<std::uint32_t>(n) * 3641u) >> 16);
}
void pixel_shuffle_rows(const QTensorView& src, const QTensorView& dst, int row_begin,
                        int row_end) noexcept;
/// The network's head: per pixel the 3 logits (weight [3][C] and bias, an int8 engine's
/// input quantization folded in), their softmax and the arg-max label, each output planar
/// ([3][plane] floats, [plane] labels) at the pixel's index y * w + x.
struct HeadParams {
  const float* weight = nullptr;
  const float* bias = nullptr;
  float* logits = nullptr;
  float* probs = nullptr;
  std::uint8_t* labels = nullptr;
  std::size_t plane = 0;
};
/// The head on u8 activations whose channels are a multiple of 4, 16 pixels per register;
/// call only when avx512_available(). The engine's scalar head is the reference: the logits
/// differ by float rounding (summation order), nothing else.
void head_rows_avx512(const QTensorView& up, const HeadParams& head, int row_begin,
                      int row_end) noexcept;
/// The same on AVX2 + FMA, 8 pixels per register; call only when avx2_available().
void head_rows_avx2(const QTensorView& up, const HeadParams& head, int row_begin,
                    int row_end) noexcept;

/// float -> u8 (quantize_value) and back, for rows in range. quantize_rows dispatches at run
/// time to the vector kernel of the CPU (AVX2 also on AVX-512 CPUs, NEON), every one bit-exact
/// with the reference; each may run on disjoint row ranges concurrently.
void quantize_rows(const TensorView& src, const QTensorView& dst, ActivationQuant q, int row_begin,
                   int row_end) noexcept;
void quantize_rows_ref(const TensorView& src, const QTensorView& dst, ActivationQuant q,
                       int row_begin, int row_end) noexcept;
/// Call only when avx2_available() (quantize_avx2.cpp).
void quantize_rows_avx2(const TensorView& src, const QTensorView& dst, ActivationQuant q,
                        int row_begin, int row_end) noexcept;
/// Call only when neon_available() (quantize_neon.cpp).
void quantize_rows_neon(const TensorView& src, const QTensorView& dst, ActivationQuant q,
                        int row_begin, int row_end) noexcept;
void dequantize_rows(const QTensorView& src, const TensorView& dst, ActivationQuant q,
                     int row_begin, int row_end) noexcept;

}  // namespace ldn::core::nn::detail
