#pragma once
/// @file engine.hpp
/// @brief The 4DenoiseNet inference engine: range image in, per-pixel snow probability out. The
/// graph is the weights' description (architecture.hpp), planned once at create().
///
/// Lifecycle (TFLite Micro style): Engine::create() validates the weights and the geometry,
/// builds every kernel, plans one arena (liveness-based reuse of intermediate tensors) and
/// starts the thread pool; it throws on any problem. run() then works blindly on that plan:
/// noexcept, no heap allocation, no locks other than the pool's hand-off.
///
/// Thread-safety: one Engine is driven by one thread at a time (run/clean/accessors must not
/// race). The engine keeps the previous frame's normalised input: the first frame of a stream
/// (or after reset()) runs with previous = current. Outputs stay valid until the next run().

#include <array>
#include <cstddef>
#include <cstdint>
#include <functional>
#include <memory>
#include <optional>
#include <span>
#include <string>
#include <string_view>
#include <vector>

#include "ldn/core/nn/isa.hpp"
#include "ldn/core/nn/weights.hpp"
#include "ldn/core/range_image.hpp"

namespace ldn::core::nn {

/// Convolution backend; everything else (kNN, attention, pooling, head) is shared code.
enum class Backend : std::uint8_t {
  kPortable = 0,  ///< im2col + Eigen GEMM; the reference for the others
  kOnednn = 1,    ///< oneDNN primitives with fused post-ops (the library allocates a little
                  ///< inside every primitive execution: not allocation-free)
  kNative = 2,    ///< the project's own per-ISA kernels: AVX-512 (x86-64) or Advanced SIMD
                  ///< (ARM64) direct convolution where the CPU has it, else the portable
                  ///< kernel; allocation-free like kPortable
};

[[nodiscard]] const char* to_string(Backend b) noexcept;
/// Whether this build has the backend: kOnednn is absent where oneDNN is not packaged (the
/// ARM64 build); Engine::create() refuses it there with std::runtime_error.
[[nodiscard]] bool backend_available(Backend b) noexcept;

/// Arithmetic of the convolutions (quantization.hpp for int8).
enum class Precision : std::uint8_t {
  kFp32 = 0,
  kInt8 = 1,  ///< u8 activations x s8 weights; needs a quantized weight file
};
[[nodiscard]] const char* to_string(Precision p) noexcept;
/// "fp32" or "int8"; empty for anything else.
[[nodiscard]] std::optional<Precision> precision_from_name(std::string_view name) noexcept;

/// Calibration hook (fp32 engines): sees every activation the int8 engine stores quantized
/// (quantized_activations() names) as the float network computes it, HWC with `ld` floats
/// between pixels, synchronously inside run(). Not for the real-time path.
using ActivationObserver =
    std::function<void(std::string_view name, const float* data, int h, int w, int c, int ld)>;
/// "portable", "onednn" or "native"; empty for anything else.
[[nodiscard]] std::optional<Backend> backend_from_name(std::string_view name) noexcept;

struct EngineConfig {
  Backend backend = Backend::kNative;
  /// kInt8: every convolution in int8 with the weight file's activation scales (create()
  /// throws std::invalid_argument for a float-only file). kNative runs the AVX-512 VNNI kernel
  /// (the SDOT kernel on ARM64) where the CPU has it, else the portable int8 kernel.
  Precision precision = Precision::kFp32;
  int threads = 1;              ///< worker threads (>= 1), created once at start-up
  RangeImageGeometry geometry;  ///< rows x cols of the network input (both even, >= 2)
  float snow_threshold = 0.5f;  ///< clean(): a pixel is removed when is_snow()
  /// Networks that read intensity (Architecture::reads_intensity): the factor that takes the
  /// range image's intensity to the model's 0..255 (intensity.hpp). 1 for every driver (the
  /// reflectivity byte); 255 for 0..1 reflectance; 0: the sensor's intensity is not used (the
  /// network then sees it as unknown). Ignored by networks that do not read it.
  float intensity_scale = 1.0f;
  /// Keep every intermediate tensor alive after run() (no arena reuse) so tests can compare
  /// them layer by layer via intermediate(). Costs memory; off in production.
  bool keep_intermediates = false;
};

/// Wall time of one stage of the network (the ops a description groups under one `stage`).
struct StageTime {
  const char* name = nullptr;  ///< owned by the engine: valid while it lives
  double ms = 0;
};

/// Wall time of the stages of the last run(), milliseconds. Trivially copyable: reading it
/// allocates nothing.
struct StageTimes {
  static constexpr std::size_t kMaxStages = 16;
  double input = 0;                            ///< normalisation of the range image
  std::array<StageTime, kMaxStages> stages{};  ///< in network order (4DenoiseNet: knn,
                                               ///< resBlock1, resBlock_pre, attention,
                                               ///< resBlock7, upBlock6, head)
  int count = 0;
  double total = 0;
  [[nodiscard]] std::span<const StageTime> named() const noexcept {
    return {stages.data(), static_cast<std::size_t>(count)};
  }
};

enum class RunStatus : std::uint8_t {
  kOk = 0,
  kGeometryMismatch = 1,  ///< the image's rows/cols differ from the configured geometry
};

/// The snow decision, shared by Engine::clean(), the pipeline's filter stage and `eval` so
/// that they agree at the threshold: a pixel is snow when P(snow) is strictly above it
/// (threshold 1 removes nothing; threshold 0 removes every pixel with any snow probability).
[[nodiscard]] constexpr bool is_snow(float snow_probability, float threshold) noexcept {
  return snow_probability > threshold;
}

/// Classes of the softmax output, in channel order.
enum class PixelClass : std::uint8_t { kEmpty = 0, kNonSnow = 1, kSnow = 2 };

class Engine {
 public:
  /// Builds an engine for `config.geometry`. Throws std::invalid_argument for a bad
  /// configuration (odd or zero size, threads < 1) and std::runtime_error if a backend cannot
  /// build a layer. Allocates the arena (pre-faulted) and starts config.threads - 1 workers.
  static std::unique_ptr<Engine> create(const Weights& weights, const EngineConfig& config);
  ~Engine();
  Engine(const Engine&) = delete;
  Engine& operator=(const Engine&) = delete;

  /// Runs the network on `current` (range, x, y, z; range <= 0 = empty pixel), each pixel
  /// represented by its nearest return over the layers (returns.hpp). No allocation. The
  /// current input becomes the next run's previous frame.
  [[nodiscard]] RunStatus run(const RangeImage& current) noexcept;
  /// The next run() starts a new stream (previous = current).
  void reset() noexcept;

  /// P(snow) per pixel of the nearest-return image, row-major rows x cols (the decision of
  /// each return follows from it: return_snow_probability()). Valid until the next run().
  [[nodiscard]] std::span<const float> snow_probability() const noexcept;
  /// All three class probabilities, planar [3][rows*cols] (empty, non-snow, snow).
  [[nodiscard]] std::span<const float> probabilities() const noexcept;
  /// Arg-max class per pixel (PixelClass values).
  [[nodiscard]] std::span<const std::uint8_t> labels() const noexcept;

  /// Copies `in` (the image of the last run()) to `out` (same geometry, already allocated: no
  /// allocation here) with every return that is_snow(P(snow), snow_threshold) removed (range/xyz/
  /// intensity 0, ReturnType::kNone), in every layer (returns.hpp says how a return that is not
  /// its pixel's nearest is decided). Returns false, leaving `out` untouched, if a geometry
  /// differs from the engine's.
  [[nodiscard]] bool clean(const RangeImage& in, RangeImage& out) const noexcept;

  /// Installs (or, with an empty function, removes) the calibration hook. Throws
  /// std::logic_error on an int8 engine, which has no float activations to show.
  void set_activation_observer(ActivationObserver observer);

  [[nodiscard]] StageTimes last_stage_times() const noexcept;
  [[nodiscard]] std::size_t arena_bytes() const noexcept;
  /// What the arena would take without liveness-based reuse (for reports).
  [[nodiscard]] std::size_t arena_bytes_without_reuse() const noexcept;
  [[nodiscard]] const EngineConfig& config() const noexcept;

  /// A copy (CHW, batch dim dropped) of a named tensor of the last run, using the names of
  /// training/NETWORK.md, i.e. the description's op names and aliases ("knn.spatial",
  /// "resBlock1.out", ..., "logits", "probabilities", "input.current.normalised"). Needs keep_intermediates for tensors the arena reuses;
  /// throws std::invalid_argument otherwise or for an unknown name. Allocates: tests only.
  [[nodiscard]] std::vector<float> intermediate(std::string_view name) const;
  /// The selected kNN window indices of the last run's input, [9][rows][cols] each; tests only.
  void knn_indices(std::vector<std::uint8_t>& spatial, std::vector<std::uint8_t>& temporal) const;
  /// Implementation chosen for each convolution ("<layer>: <impl>"), for logs and tests.
  [[nodiscard]] std::vector<std::string> conv_implementations() const;
  /// The highest instruction set among the project's own kernels this engine runs (kNN, and
  /// the convolutions of the native backend; oneDNN's are its own business): what actually
  /// ran, after the CPU check and the ISA limit of isa.hpp.
  [[nodiscard]] Isa kernel_isa() const noexcept;

  struct Impl;  ///< implementation detail (engine.cpp)

 private:
  explicit Engine(std::unique_ptr<Impl> impl);
  std::unique_ptr<Impl> impl_;
};

}  // namespace ldn::core::nn
