// The forward pass of a network description (architecture.hpp; 4DenoiseNet by default,
// training/NETWORK.md): tensors are NHWC views into one planned arena; concatenations are
// written in place as channel slices of a wider tensor, so no copy is ever made for torch.cat
// (4DenoiseNet's resBlock1 writes its skip straight into channels 32..95 of upBlock6's input).
// Create() plans from the description: where each op's tensor lives and when (Plan), which
// kernel runs it; run() walks the ops.

#include "ldn/core/nn/engine.hpp"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstring>
#include <map>
#include <stdexcept>
#include <type_traits>

#include "kernels/fast_math.hpp"
#include "kernels/kernels.hpp"
#include "kernels/knn.hpp"
#include "ldn/core/nn/architecture.hpp"
#include "ldn/core/nn/arena.hpp"
#include "ldn/core/nn/float_mode.hpp"
#include "ldn/core/nn/intensity.hpp"
#include "ldn/core/nn/returns.hpp"
#include "ldn/core/nn/thread_pool.hpp"

namespace ldn::core::nn {

using detail::ConvKernel;
using detail::ConvSpec;
using detail::QConvKernel;
using detail::QConvSpec;
using detail::QTensorView;
using detail::TensorView;

const char* to_string(Backend b) noexcept {
  switch (b) {
    case Backend::kPortable: return "portable";
    case Backend::kOnednn: return "onednn";
    case Backend::kNative: return "native";
  }
  return "unknown";
}

bool backend_available(Backend b) noexcept { return b != Backend::kOnednn || LDN_HAVE_ONEDNN; }

std::optional<Backend> backend_from_name(std::string_view name) noexcept {
  for (const Backend b : {Backend::kPortable, Backend::kOnednn, Backend::kNative})
    if (name == to_string(b)) return b;
  return std::nullopt;
}

const char* to_string(Precision p) noexcept { return p == Precision::kInt8 ? "int8" : "fp32"; }

std::optional<Precision> precision_from_name(std::string_view name) noexcept {
  for (const Precision p : {Precision::kFp32, Precision::kInt8})
    if (name == to_string(p)) return p;
  return std::nullopt;
}

namespace {

using Clock = std::chrono::steady_clock;

double ms_since(Clock::time_point& t) noexcept {
  const auto now = Clock::now();
  const double ms = std::chrono::duration<double, std::milli>(now - t).count();
  t = now;
  return ms;
}

// The kNN kernels always write kKnnOutputs channels per pixel (zero weights beyond a
// narrower op's width): its tensor is stored that wide and viewed narrower.
int storage_channels(const ArchOp& op) {
  const bool knn = op.kind == OpKind::kKnnSpatial || op.kind == OpKind::kKnnTemporal;
  return knn ? detail::kKnnOutputs : op.channels;
}

// One op of the description, bound to its tensors and kernels.
struct Node {
  const ArchOp* op = nullptr;
  int stage = 0;
  TensorView out;           // float tensor (fp32 engines; the float islands of int8 ones)
  QTensorView q;            // u8 tensor (int8 engines)
  ActivationQuant aq{};     // int8: quantization of q
  ActivationQuant in_aq{};  // int8: quantization of the first input (pooling, head)
  std::unique_ptr<ConvKernel> conv;
  std::unique_ptr<QConvKernel> qconv;
  bool copy_out = false;  // dense-only backends: `out` is copied into the slice `copy_to`
  TensorView copy_to;
  bool dequantize = false;  // int8: a float op (the attention) reads `out`
  int attention = -1;       // index into Impl::attentions
};

// MGA parameters and buffers: conv2 (C -> 1) and conv1 (C -> C), applied by our own code.
struct Attention {
  std::vector<float> w2, w1, b1;  // [C], [C][C] (out-major), [C]
  float b2 = 0;
  std::string spatial_name, channel_name;
  float* spatial = nullptr;   // [h*w]
  float* channel = nullptr;   // [C]
  double* partial = nullptr;  // [h][C]: per row, so the sum does not depend on threads
};

}  // namespace

struct Engine::Impl {
  EngineConfig config;
  std::shared_ptr<const Architecture> arch;
  int H = 0, W = 0;
  std::unique_ptr<ThreadPool> pool;
  ArenaPlanner planner;
  Arena arena;
  Normalisation norm;
  detail::KnnWeights knn_weights{};

  std::vector<Node> nodes;  // one per op, in op order
  std::vector<Attention> attentions;
  int knn_spatial = -1, knn_temporal = -1;
  // The head: [3][C] and [3]; an int8 engine folds its input's quantization in.
  std::vector<float> head_w, head_b;
  std::vector<std::string> stage_names;

  TensorView input[2];  // normalised (range, x, y, z), alternating current/previous
  // Networks that read intensity: per pixel, its nearest return's intensity in model units, or
  // -1 (none, unknown); written by normalise_input(), which picks that return anyway.
  float* pixel_intensity = nullptr;
  float* logits = nullptr;        // planar [3][H*W]
  float* probs = nullptr;         // planar [3][H*W]
  std::uint8_t* label = nullptr;  // [H*W]
  std::byte* conv_scratch = nullptr;
  bool int8 = false;
  bool dense_only = false;
  ActivationObserver observer;

  int current_slot = 0;
  bool first_frame = true;
  StageTimes times;
  std::size_t arena_no_reuse = 0;

  /// Normalises the input, runs the ops, times their stages, flips the input slots.
  void forward(const RangeImage& image) noexcept;
  void run_knn(const TensorView& cur, const TensorView& prev, bool quantize) noexcept;
  void run_node(Node& n, const TensorView& cur, const TensorView& prev) noexcept;
  void run_node_int8(Node& n, const TensorView& cur, const TensorView& prev) noexcept;
  void normalise_input(const RangeImage& image, const TensorView& dst) noexcept;
  template <class Store>
  void intensity_features(const Store& store) noexcept;
  void observe(const Node& n) const;
  void copy_channels(const TensorView& s, const TensorView& d) noexcept;
  void attention_block(const Attention& a, const TensorView& x, const TensorView& g,
                       const TensorView& out) noexcept;
  template <class T>
  void logits_softmax(const detail::BasicTensorView<T>& up) noexcept;
};

namespace {

std::unique_ptr<ConvKernel> make_conv(const Engine::Impl& e, const ConvSpec& spec, int h, int w,
                                      const TensorView& src, const TensorView& dst) {
  if (e.config.backend == Backend::kOnednn)
    return detail::make_onednn_conv(spec, h, w, src.ld, dst.ld, e.config.threads);
  if (e.config.backend == Backend::kNative && detail::avx512_available())
    return detail::make_avx512_conv(spec, h, w, *e.pool);
  if (e.config.backend == Backend::kNative && detail::avx2_available())
    return detail::make_avx2_conv(spec, h, w, *e.pool);
  if (e.config.backend == Backend::kNative && detail::neon_available())
    return detail::make_neon_conv(spec, h, w, *e.pool);
  return detail::make_ref_conv(spec, h, w, *e.pool);
}

std::unique_ptr<QConvKernel> make_qconv(const Engine::Impl& e, const QConvSpec& spec, int h, int w,
                                        const QTensorView& dst) {
  if (e.config.backend == Backend::kOnednn)
    return detail::make_onednn_qconv(spec, h, w, dst.ld, e.config.threads);
  if (e.config.backend == Backend::kNative && detail::vnni_available() && spec.in_c % 4 == 0)
    return detail::make_vnni_qconv(spec, h, w, *e.pool);
  if (e.config.backend == Backend::kNative && detail::avx2_vnni_available() && spec.in_c % 4 == 0)
    return detail::make_avx2_vnni_qconv(spec, h, w, *e.pool);
  if (e.config.backend == Backend::kNative && detail::avx2_available() && spec.in_c % 4 == 0)
    return detail::make_avx2_qconv(spec, h, w, *e.pool);
  if (e.config.backend == Backend::kNative && detail::neon_dot_available() && spec.in_c % 4 == 0)
    return detail::make_neon_dot_qconv(spec, h, w, *e.pool);
  return detail::make_ref_qconv(spec, h, w, *e.pool);
}

ConvSpec conv_spec(const Weights& wt, const Architecture& arch, const ArchOp& op) {
  ConvSpec s;
  s.in_c = arch.ops[op.inputs[0]].channels;
  s.out_c = op.channels;
  s.kh = s.kw = op.kernel;
  s.dilation = op.dilation;
  s.pad = op.pad;
  s.weight = wt.tensor(op.param + ".weight");
  s.bias = wt.tensor(op.param + ".bias");
  s.leaky = true;
  if (!op.bn.empty()) {
    s.bn_scale = wt.tensor(op.bn + ".scale");
    s.bn_shift = wt.tensor(op.bn + ".shift");
  }
  s.accumulate = op.residual >= 0;
  return s;
}

void validate(const Weights& weights, const EngineConfig& config) {
  const auto& g = config.geometry;
  if (g.rows < 2 || g.cols < 2 || g.rows % 2 != 0 || g.cols % 2 != 0 || g.rows > 4096 ||
      g.cols > 65536)
    throw std::invalid_argument("engine: geometry " + std::to_string(g.rows) + "x" +
                                std::to_string(g.cols) +
                                " not supported (rows and cols must be even, >= 2)");
  const std::uint32_t multiple = 1u << weights.architecture().max_level();
  if (g.rows % multiple != 0 || g.cols % multiple != 0)
    throw std::invalid_argument("engine: network '" + weights.architecture().name +
                                "' needs rows and cols divisible by " + std::to_string(multiple));
  if (config.threads < 1 || config.threads > 256)
    throw std::invalid_argument("engine: threads must be in [1, 256], got " +
                                std::to_string(config.threads));
  if (!(config.snow_threshold >= 0.0f && config.snow_threshold <= 1.0f))
    throw std::invalid_argument("engine: snow_threshold must be in [0, 1]");
  if (!(config.intensity_scale >= 0.0f) || !std::isfinite(config.intensity_scale))
    throw std::invalid_argument("engine: intensity_scale must be finite and >= 0");
  if (!backend_available(config.backend))
    throw std::runtime_error(std::string("engine: backend '") + to_string(config.backend) +
                             "' is not available in this build (built without oneDNN); use "
                             "'native' or 'portable'");
  if (config.precision == Precision::kInt8 && !weights.quantized())
    throw std::invalid_argument(
        "engine: precision int8 needs a quantized weight file (made by `lidar-denoise quantize`)");
}

// Parameters our own code applies (kNN, attention, head), copied into the engine's layout.
void load_parameters(Engine::Impl& e, const Weights& weights) {
  const Architecture& arch = *e.arch;
  for (std::size_t i = 0; i < arch.ops.size(); ++i) {
    const ArchOp& op = arch.ops[i];
    Node& n = e.nodes[i];
    if (op.kind == OpKind::kKnnSpatial || op.kind == OpKind::kKnnTemporal) {
      // The flat parameter read as an out x 36 (out x 27) row-major matrix, transposed.
      const bool spatial = op.kind == OpKind::kKnnSpatial;
      const int taps = spatial ? 36 : 27;
      const auto w = weights.tensor(op.param);
      for (int o = 0; o < op.channels; ++o)
        for (int j = 0; j < taps; ++j)
          (spatial ? e.knn_weights.spatial : e.knn_weights.temporal)[j][o] = w[o * taps + j];
      (spatial ? e.knn_spatial : e.knn_temporal) = static_cast<int>(i);
    } else if (op.kind == OpKind::kAttention) {
      Attention a;
      const auto w2 = weights.tensor(op.param + ".conv2.weight");
      const auto w1 = weights.tensor(op.param + ".conv1.weight");
      const auto b1 = weights.tensor(op.param + ".conv1.bias");
      a.w2.assign(w2.begin(), w2.end());
      a.b2 = weights.tensor(op.param + ".conv2.bias")[0];
      a.w1.assign(w1.begin(), w1.end());
      a.b1.assign(b1.begin(), b1.end());
      a.spatial_name = op.param + ".spatial";
      a.channel_name = op.param + ".channel";
      n.attention = static_cast<int>(e.attentions.size());
      e.attentions.push_back(std::move(a));
    } else if (op.kind == OpKind::kHead) {
      const auto w = weights.tensor(op.param + ".weight");
      const auto b = weights.tensor(op.param + ".bias");
      e.head_w.assign(w.begin(), w.end());
      e.head_b.assign(b.begin(), b.end());
    }
  }
  e.knn_weights.temporal_key_channel = weights.temporal_knn_key() == TemporalKnnKey::kPreviousX ? 1
                                                                                                : 0;
  for (std::size_t i = 0; i < arch.ops.size(); ++i) {
    const auto& stage = arch.ops[i].stage;
    if (e.stage_names.empty() || e.stage_names.back() != stage) e.stage_names.push_back(stage);
    e.nodes[i].stage = static_cast<int>(e.stage_names.size()) - 1;
  }
  if (e.stage_names.size() > StageTimes::kMaxStages)
    throw std::invalid_argument("engine: network '" + arch.name + "' has more than " +
                                std::to_string(StageTimes::kMaxStages) + " stages");
}

// Where each op's tensor lives and when: built before the arena exists (oneDNN reports its
// scratchpad size only once the primitive exists), bound to it afterwards.
class Plan {
 public:
  Plan(Engine::Impl& e, const Weights& weights) : e_(e), weights_(weights), arch_(*e.arch) {}

  void build() {
    const int n = static_cast<int>(arch_.ops.size());
    place_float();
    float_ids_.assign(n, -1);
    q_ids_.assign(n, -1);
    add_fixed();
    if (e_.int8) {
      plan_int8();
      build_int8_kernels();
    } else {
      request_float();
      build_float_kernels();
    }
    scratch_id_ = e_.planner.add("conv.scratch", scratch_, 0, ArenaPlanner::kForever);
    bind();
  }

 private:
  struct Placement {
    int root = -1, offset = 0;
    bool sliced = false;  // a channel slice of a concatenation
  };

  [[nodiscard]] int level_h(int level) const { return e_.H >> level; }
  [[nodiscard]] int level_w(int level) const { return e_.W >> level; }
  [[nodiscard]] int first(int step) const { return e_.config.keep_intermediates ? 0 : step; }
  [[nodiscard]] int last(int step) const {
    return e_.config.keep_intermediates ? ArenaPlanner::kForever : step;
  }
  // The step at which an op's tensor is written: the fused kNN pass writes both at the first.
  [[nodiscard]] int write_step(int i) const {
    const OpKind k = arch_.ops[i].kind;
    if (k == OpKind::kKnnSpatial || k == OpKind::kKnnTemporal)
      return std::min(e_.knn_spatial, e_.knn_temporal);
    return i;
  }

  // Concatenations are written in place: each input is a channel slice of the concatenation
  // (walked from the end, so a slice's own placement is known before its inputs'); a residual
  // conv shares its shortcut's tensor. Dense-only backends give sliced convs a tensor of their
  // own and copy it into the slice.
  void place_float() {
    const int n = static_cast<int>(arch_.ops.size());
    place_.assign(n, {});
    for (int i = n - 1; i >= 0; --i) {
      const ArchOp& op = arch_.ops[i];
      Placement& p = place_[i];
      if (p.root < 0) p = {i, 0, false};
      if (e_.dense_only && op.kind == OpKind::kConv && p.sliced) {
        e_.nodes[i].copy_out = true;
        copy_place_[i] = p;
        p = {i, 0, false};
      }
      if (op.kind == OpKind::kConcat) {
        int offset = p.offset;
        for (int in : op.inputs) {
          place_[in] = {p.root, offset, true};
          offset += arch_.ops[in].channels;
        }
      }
      if (op.residual >= 0) place_[op.residual] = p;
    }
  }

  [[nodiscard]] TensorView float_view(const Placement& p, int i) const {
    const ArchOp& op = arch_.ops[i];
    const int ld = storage_channels(arch_.ops[p.root]);
    return TensorView{nullptr, level_h(op.level), level_w(op.level), op.channels, ld};
  }

  void add_fixed() {
    const std::size_t full = static_cast<std::size_t>(e_.H) * e_.W;
    const int forever = ArenaPlanner::kForever;
    auto& P = e_.planner;
    input_ids_[0] = P.add("input0", full * 4 * sizeof(float), 0, forever);
    input_ids_[1] = P.add("input1", full * 4 * sizeof(float), 0, forever);
    if (arch_.reads_intensity)
      intensity_id_ = P.add("input.intensity", full * sizeof(float), 0, forever);
    e_.input[0] = e_.input[1] = TensorView{nullptr, e_.H, e_.W, 4, 4};
    const int head = static_cast<int>(arch_.ops.size()) - 1;
    logits_id_ = P.add("logits", full * 3 * sizeof(float), first(head), last(head));
    probs_id_ = P.add("probabilities", full * 3 * sizeof(float), 0, forever);
    labels_id_ = P.add("labels", full, 0, forever);
    for (std::size_t i = 0; i < arch_.ops.size(); ++i) {
      const ArchOp& op = arch_.ops[i];
      if (op.kind != OpKind::kAttention) continue;
      const int step = static_cast<int>(i);
      const std::size_t h = static_cast<std::size_t>(level_h(op.level));
      const std::size_t pixels = h * static_cast<std::size_t>(level_w(op.level));
      const std::size_t c = static_cast<std::size_t>(op.channels);
      attention_ids_.push_back(
          {P.add(op.param + ".spatial", pixels * sizeof(float), first(step), last(step)),
           P.add(op.param + ".channel", c * sizeof(float), 0, forever),
           P.add(op.param + ".partial", c * h * sizeof(double), 0, forever)});
    }
  }

  // Float tensors (fp32 engines): one arena buffer per placement root, alive from its first
  // writer to its last reader.
  void request_float() {
    const int n = static_cast<int>(arch_.ops.size());
    std::vector<int> lo(n, ArenaPlanner::kForever), hi(n, -1);
    auto touch = [&](int root, int step) {
      lo[root] = std::min(lo[root], step);
      hi[root] = std::max(hi[root], step);
    };
    for (int i = 0; i < n; ++i) {
      if (arch_.ops[i].kind != OpKind::kHead) touch(place_[i].root, write_step(i));
      if (e_.nodes[i].copy_out) touch(copy_place_.at(i).root, i);
      for (int in : arch_.ops[i].inputs)
        if (in >= 0) touch(place_[in].root, i);
    }
    for (int r = 0; r < n; ++r) {
      if (hi[r] < 0) continue;
      const ArchOp& op = arch_.ops[r];
      const std::size_t bytes = static_cast<std::size_t>(level_h(op.level)) * level_w(op.level) *
                                storage_channels(op) * sizeof(float);
      float_ids_[r] = e_.planner.add(op.name, bytes, first(lo[r]), last(hi[r]));
    }
    for (int i = 0; i < n; ++i) {
      if (arch_.ops[i].kind == OpKind::kHead) continue;
      e_.nodes[i].out = float_view(place_[i], i);
      if (e_.nodes[i].copy_out) e_.nodes[i].copy_to = float_view(copy_place_.at(i), i);
    }
  }

  void build_float_kernels() {
    for (std::size_t i = 0; i < arch_.ops.size(); ++i) {
      const ArchOp& op = arch_.ops[i];
      if (op.kind != OpKind::kConv) continue;
      Node& n = e_.nodes[i];
      const TensorView& src = e_.nodes[op.inputs[0]].out;
      n.conv = make_conv(e_, conv_spec(weights_, arch_, op), src.h, src.w, src, n.out);
      scratch_ = std::max(scratch_, n.conv->scratch_bytes());
    }
  }

  void plan_int8();
  void build_int8_kernels();
  void bind();

  Engine::Impl& e_;
  const Weights& weights_;
  const Architecture& arch_;
  std::vector<Placement> place_;
  std::map<int, Placement> copy_place_;
  std::vector<int> float_ids_, q_ids_;  // arena buffers of each op's own tensors (-1: none)
  std::vector<int> q_root_;             // int8: whose u8 tensor an op writes
  int input_ids_[2] = {-1, -1};
  int intensity_id_ = -1;
  int logits_id_ = -1, probs_id_ = -1, labels_id_ = -1, scratch_id_ = -1;
  struct AttentionIds {
    int spatial, channel, partial;
  };
  std::vector<AttentionIds> attention_ids_;
  std::size_t scratch_ = 0;
};

// int8: every op but a concatenation has a dense u8 tensor of its own (a residual conv adds
// into its shortcut's); a concatenation is the list of its inputs (QConvKernel::bind). Float
// tensors remain for the float islands: the kNN output (then quantized), the attention's
// inputs (dequantized) and output (then quantized).
void Plan::plan_int8() {
  const int n = static_cast<int>(arch_.ops.size());
  q_root_.assign(n, -1);
  for (int i = 0; i < n; ++i) {
    const ArchOp& op = arch_.ops[i];
    q_root_[i] = i;
    if (op.kind == OpKind::kAttention)
      for (int in : op.inputs) e_.nodes[in].dequantize = true;
  }
  for (int i = 0; i < n; ++i)
    if (arch_.ops[i].residual >= 0) q_root_[i] = arch_.ops[i].residual;
  std::vector<int> lo(n, ArenaPlanner::kForever), hi(n, -1);
  auto touch = [&](int root, int step) {
    lo[root] = std::min(lo[root], step);
    hi[root] = std::max(hi[root], step);
  };
  for (int i = 0; i < n; ++i) {
    const ArchOp& op = arch_.ops[i];
    if (op.kind == OpKind::kConcat) continue;
    if (op.kind != OpKind::kHead) touch(q_root_[i], write_step(i));
    for (int in : op.inputs) {
      if (in < 0) continue;
      if (arch_.ops[in].kind != OpKind::kConcat) touch(q_root_[in], i);
      if (arch_.ops[in].kind == OpKind::kConcat)
        for (int s : arch_.concat_sources(in)) touch(q_root_[s], i);
    }
  }
  for (int i = 0; i < n; ++i) {
    const ArchOp& op = arch_.ops[i];
    Node& node = e_.nodes[i];
    if (op.kind == OpKind::kConcat || op.kind == OpKind::kHead) continue;
    const int h = level_h(op.level), w = level_w(op.level);
    const std::size_t pixels = static_cast<std::size_t>(h) * w;
    if (hi[i] >= 0)
      q_ids_[i] = e_.planner.add("q." + op.name, pixels * op.channels, first(lo[i]), last(hi[i]));
    node.q = QTensorView{nullptr, h, w, op.channels, op.channels};
    node.aq = weights_.activation_quant(arch_.activation_of(i));
    if (!op.inputs.empty() && op.inputs[0] >= 0 && arch_.ops[op.inputs[0]].kind != OpKind::kConcat)
      node.in_aq = weights_.activation_quant(arch_.activation_of(op.inputs[0]));
    const bool knn = op.kind == OpKind::kKnnSpatial || op.kind == OpKind::kKnnTemporal;
    // Float written then quantized at one step: the attention output.
    const bool float_then_quantized = op.kind == OpKind::kAttention;
    if (knn || float_then_quantized || node.dequantize) {
      const int c = storage_channels(op);
      const int step = write_step(i);
      const int used_until = std::max(hi[i], step);
      float_ids_[i] = e_.planner.add(op.name, pixels * c * sizeof(float), first(step),
                                     last(float_then_quantized ? step : used_until));
      node.out = TensorView{nullptr, h, w, op.channels, c};
    }
  }
  // The head reads u8: logit = b + sum w * s (q - z) = (b - s z sum w) + sum (w s) q.
  const Node& up = e_.nodes[arch_.ops.back().inputs[0]];
  const int c = arch_.ops[arch_.ops.back().inputs[0]].channels;
  for (int k = 0; k < 3; ++k) {
    double folded = e_.head_b[k];
    for (int ch = 0; ch < c; ++ch) {
      folded -= static_cast<double>(up.aq.scale) * up.aq.zero_point * e_.head_w[k * c + ch];
      e_.head_w[k * c + ch] *= up.aq.scale;
    }
    e_.head_b[k] = static_cast<float>(folded);
  }
}

void Plan::build_int8_kernels() {
  for (std::size_t i = 0; i < arch_.ops.size(); ++i) {
    const ArchOp& op = arch_.ops[i];
    if (op.kind != OpKind::kConv) continue;
    const int in = op.inputs[0];
    const std::vector<int> sources =
        arch_.ops[in].kind == OpKind::kConcat ? arch_.concat_sources(in) : std::vector<int>{in};
    std::vector<ActivationQuant> channels;
    for (int s : sources)
      channels.insert(channels.end(), static_cast<std::size_t>(arch_.ops[s].channels),
                      weights_.activation_quant(arch_.activation_of(s)));
    const ActivationQuant residual = op.residual >= 0
                                         ? weights_.activation_quant(arch_.ops[op.residual].name)
                                         : ActivationQuant{};
    const QConvSpec qspec = detail::quantize_conv(conv_spec(weights_, arch_, op), channels,
                                                  weights_.activation_quant(op.name), residual);
    Node& n = e_.nodes[i];
    n.qconv = make_qconv(e_, qspec, n.q.h, n.q.w, n.q);
    scratch_ = std::max(scratch_, n.qconv->scratch_bytes());
  }
}

void Plan::bind() {
  const std::size_t total = e_.planner.plan();
  e_.arena_no_reuse = e_.planner.requested_bytes();
  e_.arena = Arena(total);
  std::byte* base = e_.arena.data();
  auto at = [&](int id) { return base + e_.planner.offset(id); };
  auto fptr = [&](int id) { return reinterpret_cast<float*>(at(id)); };
  e_.input[0].data = fptr(input_ids_[0]);
  e_.input[1].data = fptr(input_ids_[1]);
  if (intensity_id_ >= 0) e_.pixel_intensity = fptr(intensity_id_);
  e_.logits = fptr(logits_id_);
  e_.probs = fptr(probs_id_);
  e_.label = reinterpret_cast<std::uint8_t*>(at(labels_id_));
  e_.conv_scratch = at(scratch_id_);
  for (std::size_t k = 0; k < e_.attentions.size(); ++k) {
    e_.attentions[k].spatial = fptr(attention_ids_[k].spatial);
    e_.attentions[k].channel = fptr(attention_ids_[k].channel);
    e_.attentions[k].partial = reinterpret_cast<double*>(at(attention_ids_[k].partial));
  }
  const int n = static_cast<int>(arch_.ops.size());
  for (int i = 0; i < n; ++i) {
    Node& node = e_.nodes[i];
    if (e_.int8) {
      if (float_ids_[i] >= 0) node.out.data = fptr(float_ids_[i]);
      if (q_root_[i] >= 0 && q_ids_[q_root_[i]] >= 0)
        node.q.data = reinterpret_cast<std::uint8_t*>(at(q_ids_[q_root_[i]]));
      continue;
    }
    if (arch_.ops[i].kind == OpKind::kHead) continue;
    node.out.data = fptr(float_ids_[place_[i].root]) + place_[i].offset;
    if (node.copy_out) {
      const Placement& c = copy_place_.at(i);
      node.copy_to.data = fptr(float_ids_[c.root]) + c.offset;
    }
  }
  for (int i = 0; i < n; ++i) {
    const ArchOp& op = arch_.ops[i];
    Node& node = e_.nodes[i];
    if (node.conv) node.conv->bind(e_.nodes[op.inputs[0]].out, node.out, e_.conv_scratch);
    if (!node.qconv) continue;
    const int in = op.inputs[0];
    std::vector<QTensorView> sources;
    if (arch_.ops[in].kind == OpKind::kConcat) {
      for (int s : arch_.concat_sources(in)) sources.push_back(e_.nodes[s].q);
    } else {
      sources.push_back(e_.nodes[in].q);
    }
    node.qconv->bind(sources, node.q, e_.conv_scratch);
  }
}

}  // namespace

Engine::Engine(std::unique_ptr<Impl> impl) : impl_(std::move(impl)) {}
Engine::~Engine() = default;

std::unique_ptr<Engine> Engine::create(const Weights& weights, const EngineConfig& config) {
  validate(weights, config);
  auto e = std::make_unique<Impl>();
  e->config = config;
  e->arch = weights.architecture_ptr();
  e->int8 = config.precision == Precision::kInt8;
  // int8 kernels take lists of sources, so only float oneDNN needs dense concatenations.
  e->dense_only = config.backend == Backend::kOnednn && !e->int8;
  e->H = static_cast<int>(config.geometry.rows);
  e->W = static_cast<int>(config.geometry.cols);
  e->pool = std::make_unique<ThreadPool>(config.threads);
  e->norm = weights.normalisation();
  e->nodes.resize(e->arch->ops.size());
  for (std::size_t i = 0; i < e->nodes.size(); ++i) e->nodes[i].op = &e->arch->ops[i];
  load_parameters(*e, weights);
  Plan(*e, weights).build();
  for (std::size_t s = 0; s < e->stage_names.size(); ++s)
    e->times.stages[s].name = e->stage_names[s].c_str();
  e->times.count = static_cast<int>(e->stage_names.size());
  return std::unique_ptr<Engine>(new Engine(std::move(e)));
}

// --- Forward pass ----------------------------------------------------------------------------

void Engine::Impl::normalise_input(const RangeImage& image, const TensorView& dst) noexcept {
  const Normalisation& n = norm;
  const float* r = image.range_m.data();
  const float* xs = image.x_m.data();
  const float* ys = image.y_m.data();
  const float* zs = image.z_m.data();
  const std::size_t plane = image.geometry().pixels_per_layer();
  pool->parallel_for(H, [&](int begin, int end, int) noexcept {
    for (std::size_t p = static_cast<std::size_t>(begin) * W; p < static_cast<std::size_t>(end) * W;
         ++p) {
      float* d = dst.data + p * 4;
      // The network sees each pixel's nearest return (returns.hpp). Non-finite coordinates
      // count as "no return": the kNN selection needs finite keys.
      const int layer = nearest_return_layer(image, p);
      if (pixel_intensity) {
        const float scale = config.intensity_scale;
        const float v = layer < 0 ? -1.0f
                                  : image.intensity[static_cast<std::size_t>(layer) * plane + p];
        // Not used (scale 0), or no usable intensity (negative, NaN): unknown.
        pixel_intensity[p] = scale > 0.0f && v >= 0.0f ? v * scale : -1.0f;
      }
      if (layer < 0) {
        d[0] = d[1] = d[2] = d[3] = 0.0f;
        continue;
      }
      const std::size_t i = static_cast<std::size_t>(layer) * plane + p;
      // A true division, as the reference: the kNN selection compares these exact values.
      d[0] = (r[i] - n.mean[0]) / n.std[0];
      d[1] = (xs[i] - n.mean[1]) / n.std[1];
      d[2] = (ys[i] - n.mean[2]) / n.std[2];
      d[3] = (zs[i] - n.mean[3]) / n.std[3];
    }
  });
}

// The features of the intensity normalise_input() took from each pixel's nearest return;
// `store(y, x, features)` writes them (float, or quantized straight into the u8 tensor).
template <class Store>
void Engine::Impl::intensity_features(const Store& store) noexcept {
  pool->parallel_for(H, [&](int begin, int end, int) noexcept {
    for (int y = begin; y < end; ++y)
      for (int x = 0; x < W; ++x) {
        float f[kIntensityFeatures] = {};  // unknown: all four stay 0
        const float i = pixel_intensity[static_cast<std::size_t>(y) * W + x];
        if (i >= 0.0f) nn::intensity_features(i, f);
        store(y, x, f);
      }
  });
}

void Engine::Impl::copy_channels(const TensorView& s, const TensorView& d) noexcept {
  pool->parallel_for(s.h, [&](int begin, int end, int) noexcept {
    for (int y = begin; y < end; ++y)
      for (int x = 0; x < s.w; ++x) std::memcpy(d.at(y, x), s.at(y, x), sizeof(float) * s.c);
  });
}

// MGA: a = sigmoid(conv2(g)); s = a * x; v = softmax(conv1(mean(s))) * C; out = s * v + x.
void Engine::Impl::attention_block(const Attention& p, const TensorView& x, const TensorView& g,
                                   const TensorView& att) noexcept {
  constexpr int kMax = 256;  // the description allows no wider attention
  const int C = x.c, h = x.h, w = x.w;
  pool->parallel_for(h, [&](int begin, int end, int) noexcept {
    for (int yy = begin; yy < end; ++yy) {
      double* acc = p.partial + C * static_cast<std::size_t>(yy);
      float row_acc[kMax] = {};
      for (int xx = 0; xx < w; ++xx) {
        const float* gp = g.at(yy, xx);
        float z = 0.0f;
        for (int c = 0; c < C; ++c) z += p.w2[c] * gp[c];
        const float a = 1.0f / (1.0f + std::exp(-(z + p.b2)));
        p.spatial[static_cast<std::size_t>(yy) * w + xx] = a;
        const float* xp = x.at(yy, xx);
        for (int c = 0; c < C; ++c) row_acc[c] += a * xp[c];
      }
      for (int c = 0; c < C; ++c) acc[c] = row_acc[c];
    }
  });
  float mean[kMax];
  for (int c = 0; c < C; ++c) {
    double s = 0;
    for (int yy = 0; yy < h; ++yy) s += p.partial[C * static_cast<std::size_t>(yy) + c];
    mean[c] = static_cast<float>(s / (static_cast<double>(h) * w));
  }
  float z[kMax];
  float zmax = -INFINITY;
  for (int o = 0; o < C; ++o) {
    float s = p.b1[o];
    for (int c = 0; c < C; ++c) s += p.w1[o * C + c] * mean[c];
    z[o] = s;
    zmax = std::max(zmax, s);
  }
  float sum = 0.0f;
  for (int o = 0; o < C; ++o) {
    z[o] = std::exp(z[o] - zmax);
    sum += z[o];
  }
  for (int o = 0; o < C; ++o) p.channel[o] = z[o] / sum * static_cast<float>(C);
  pool->parallel_for(h, [&](int begin, int end, int) noexcept {
    for (int yy = begin; yy < end; ++yy)
      for (int xx = 0; xx < w; ++xx) {
        const float a = p.spatial[static_cast<std::size_t>(yy) * w + xx];
        const float* xp = x.at(yy, xx);
        float* o = att.at(yy, xx);
        for (int c = 0; c < C; ++c) {
          const float s = a * xp[c];
          o[c] = s * p.channel[c] + xp[c];
        }
      }
  });
}

template <class T>
void Engine::Impl::logits_softmax(const detail::BasicTensorView<T>& up) noexcept {
  constexpr int kMax = 256;  // the description allows no wider head input
  const int C = up.c;
  const std::size_t plane = static_cast<std::size_t>(H) * W;
  if constexpr (std::is_same_v<T, std::uint8_t>) {
    const bool avx512 = detail::avx512_available();
    if ((avx512 || detail::avx2_available()) && C % 4 == 0) {
      const detail::HeadParams head{head_w.data(), head_b.data(), logits, probs, label, plane};
      pool->parallel_for(H, [&](int begin, int end, int) noexcept {
        if (avx512)
          detail::head_rows_avx512(up, head, begin, end);
        else
          detail::head_rows_avx2(up, head, begin, end);
      });
      return;
    }
  }
  float wt[3][kMax], b[3];
  for (int k = 0; k < 3; ++k) {
    b[k] = head_b[k];
    for (int c = 0; c < C; ++c) wt[k][c] = head_w[k * C + c];
  }
  pool->parallel_for(H, [&](int begin, int end, int) noexcept {
    for (int y = begin; y < end; ++y) {
      const std::size_t row = static_cast<std::size_t>(y) * W;
      float* __restrict l0 = logits + row;
      float* __restrict l1 = logits + plane + row;
      float* __restrict l2 = logits + 2 * plane + row;
      for (int x = 0; x < W; ++x) {
        float u[kMax];
        const T* in = up.data + (row + x) * up.ld;
        for (int c = 0; c < C; ++c) u[c] = static_cast<float>(in[c]);
        // Eight partial sums added in a fixed order: one vector instead of a C-long chain.
        float l[3];
        for (int k = 0; k < 3; ++k) {
          float part[8] = {};
          for (int c0 = 0; c0 < C; c0 += 8)
            for (int j = 0; j < 8; ++j) part[j] += wt[k][c0 + j] * u[c0 + j];
          l[k] = b[k] + (((part[0] + part[4]) + (part[1] + part[5])) +
                         ((part[2] + part[6]) + (part[3] + part[7])));
        }
        l0[x] = l[0];
        l1[x] = l[1];
        l2[x] = l[2];
      }
      // Softmax and arg-max over the row's pixels, vectorised across pixels.
      float* __restrict p0 = probs + row;
      float* __restrict p1 = probs + plane + row;
      float* __restrict p2 = probs + 2 * plane + row;
      std::uint8_t* __restrict best = label + row;
      for (int x = 0; x < W; ++x) {
        const float m = std::max(l0[x], std::max(l1[x], l2[x]));
        const float e0 = detail::exp_nonpositive(l0[x] - m);
        const float e1 = detail::exp_nonpositive(l1[x] - m);
        const float e2 = detail::exp_nonpositive(l2[x] - m);
        const float inv = 1.0f / (e0 + e1 + e2);
        p0[x] = e0 * inv;
        p1[x] = e1 * inv;
        p2[x] = e2 * inv;
        // First maximum wins, as torch.argmax.
        const std::uint8_t one_or_zero = l1[x] > l0[x] ? 1 : 0;
        const float top = std::max(l0[x], l1[x]);
        best[x] = l2[x] > top ? 2 : one_or_zero;
      }
    }
  });
}

void Engine::Impl::observe(const Node& n) const {
  const TensorView& d = n.out;
  observer(n.op->name, d.data, d.h, d.w, d.c, d.ld);
}

void Engine::Impl::forward(const RangeImage& image) noexcept {
  auto t = Clock::now();
  const auto start = t;
  const TensorView& cur = input[current_slot];
  normalise_input(image, cur);
  const TensorView& prev = first_frame ? cur : input[1 - current_slot];
  times.input = ms_since(t);
  for (std::size_t i = 0; i < nodes.size(); ++i) {
    if (int8)
      run_node_int8(nodes[i], cur, prev);
    else
      run_node(nodes[i], cur, prev);
    if (i + 1 == nodes.size() || nodes[i + 1].stage != nodes[i].stage)
      times.stages[nodes[i].stage].ms = ms_since(t);
  }
  times.total = std::chrono::duration<double, std::milli>(Clock::now() - start).count();
  first_frame = false;
  current_slot = 1 - current_slot;
}

// Both kNN ops in one pass over the rows: they share the neighbour search. An int8 engine
// takes the outputs quantized (in registers where the kernel can).
void Engine::Impl::run_knn(const TensorView& cur, const TensorView& prev, bool quantize) noexcept {
  const Node& s = nodes[knn_spatial];
  const Node& t = nodes[knn_temporal];
  const detail::KnnQuantizedOutputs quantized{s.q, t.q, s.aq, t.aq};
  pool->parallel_for(H, [&](int begin, int end, int) noexcept {
    if (quantize)
      detail::knn_block_rows_quantized(knn_weights, cur, prev, s.out, t.out, quantized, begin, end);
    else
      detail::knn_block_rows(knn_weights, cur, prev, s.out, t.out, begin, end);
  });
}

void Engine::Impl::run_node(Node& n, const TensorView& cur, const TensorView& prev) noexcept {
  const ArchOp& op = *n.op;
  const auto input = [&](int k) -> const TensorView& { return nodes[op.inputs[k]].out; };
  switch (op.kind) {
    case OpKind::kKnnSpatial:
    case OpKind::kKnnTemporal:
      if (&n != &nodes[std::min(knn_spatial, knn_temporal)]) return;  // one fused pass
      run_knn(cur, prev, false);
      if (observer) {
        observe(nodes[knn_spatial]);
        observe(nodes[knn_temporal]);
      }
      return;
    case OpKind::kConv:
      n.conv->run();
      if (observer) observe(n);
      if (n.copy_out) copy_channels(n.out, n.copy_to);
      return;
    case OpKind::kConcat: return;  // written in place by its inputs
    case OpKind::kAvgPool:
      pool->parallel_for(n.out.h, [&](int begin, int end, int) noexcept {
        detail::avg_pool_rows(input(0), n.out, begin, end);
      });
      return;
    case OpKind::kPixelShuffle:
      pool->parallel_for(input(0).h, [&](int begin, int end, int) noexcept {
        detail::pixel_shuffle_rows(input(0), n.out, begin, end);
      });
      return;
    case OpKind::kAttention:
      attention_block(attentions[n.attention], input(0), input(1), n.out);
      if (observer) observe(n);
      return;
    case OpKind::kHead: logits_softmax(input(0)); return;
    case OpKind::kIntensity:
      intensity_features([&](int y, int x, const float* f) noexcept {
        std::copy(f, f + kIntensityFeatures, n.out.at(y, x));
      });
      if (observer) observe(n);
      return;
  }
}

// The same ops on u8 activations. Float islands: kNN (then quantized), the attention (on
// dequantized inputs, its output quantized) and the head (reads u8).
void Engine::Impl::run_node_int8(Node& n, const TensorView& cur, const TensorView& prev) noexcept {
  const ArchOp& op = *n.op;
  const auto input = [&](int k) -> const Node& { return nodes[op.inputs[k]]; };
  switch (op.kind) {
    case OpKind::kKnnSpatial:
    case OpKind::kKnnTemporal:
      if (&n == &nodes[std::min(knn_spatial, knn_temporal)]) run_knn(cur, prev, true);
      return;
    case OpKind::kConv: n.qconv->run(); break;
    case OpKind::kConcat: return;  // a list of sources of the convolutions reading it
    case OpKind::kAvgPool:
      pool->parallel_for(n.q.h, [&](int begin, int end, int) noexcept {
        detail::avg_pool_rows(input(0).q, n.q, n.in_aq.zero_point, begin, end);
        if (n.dequantize) detail::dequantize_rows(n.q, n.out, n.aq, begin, end);
      });
      return;
    case OpKind::kPixelShuffle:
      pool->parallel_for(input(0).q.h, [&](int begin, int end, int) noexcept {
        detail::pixel_shuffle_rows(input(0).q, n.q, begin, end);
      });
      break;
    case OpKind::kAttention:
      attention_block(attentions[n.attention], input(0).out, input(1).out, n.out);
      pool->parallel_for(n.out.h, [&](int begin, int end, int) noexcept {
        detail::quantize_rows(n.out, n.q, n.aq, begin, end);
      });
      return;
    case OpKind::kHead: logits_softmax(input(0).q); return;
    case OpKind::kIntensity: {
      const float inv = 1.0f / n.aq.scale;
      intensity_features([&](int y, int x, const float* f) noexcept {
        std::uint8_t* q = n.q.at(y, x);
        for (int c = 0; c < kIntensityFeatures; ++c)
          q[c] = detail::quantize_value(f[c], inv, n.aq.zero_point);
      });
      return;
    }
  }
  if (n.dequantize)
    pool->parallel_for(n.q.h, [&](int begin, int end, int) noexcept {
      detail::dequantize_rows(n.q, n.out, n.aq, begin, end);
    });
}

void Engine::set_activation_observer(ActivationObserver observer) {
  if (impl_->int8)
    throw std::logic_error("engine: an int8 engine has no float activations to observe");
  impl_->observer = std::move(observer);
}

RunStatus Engine::run(const RangeImage& current) noexcept {
  const auto& g = current.geometry();
  if (g.rows != impl_->config.geometry.rows || g.cols != impl_->config.geometry.cols ||
      g.layers < 1 || current.range_m.size() < g.pixels_per_layer() ||
      current.x_m.size() < g.pixels_per_layer() || current.y_m.size() < g.pixels_per_layer() ||
      current.z_m.size() < g.pixels_per_layer())
    return RunStatus::kGeometryMismatch;
  const FlushSubnormals flush;  // float_mode.hpp: the caller's mode is back on return
  impl_->forward(current);
  return RunStatus::kOk;
}

void Engine::reset() noexcept { impl_->first_frame = true; }

std::span<const float> Engine::snow_probability() const noexcept {
  const std::size_t plane = static_cast<std::size_t>(impl_->H) * impl_->W;
  return {impl_->probs + 2 * plane, plane};
}

std::span<const float> Engine::probabilities() const noexcept {
  return {impl_->probs, 3 * static_cast<std::size_t>(impl_->H) * impl_->W};
}

std::span<const std::uint8_t> Engine::labels() const noexcept {
  return {impl_->label, static_cast<std::size_t>(impl_->H) * impl_->W};
}

bool Engine::clean(const RangeImage& in, RangeImage& out) const noexcept {
  const auto& g = impl_->config.geometry;
  if (in.rows() != g.rows || in.cols() != g.cols || !(out.geometry() == in.geometry()) ||
      out.range_m.size() != in.range_m.size() ||
      out.column_time_ns.size() != in.column_time_ns.size())
    return false;
  // Element-wise copies into existing storage: no allocation.
  std::copy(in.range_m.begin(), in.range_m.end(), out.range_m.begin());
  std::copy(in.x_m.begin(), in.x_m.end(), out.x_m.begin());
  std::copy(in.y_m.begin(), in.y_m.end(), out.y_m.begin());
  std::copy(in.z_m.begin(), in.z_m.end(), out.z_m.begin());
  std::copy(in.intensity.begin(), in.intensity.end(), out.intensity.begin());
  std::copy(in.return_type.begin(), in.return_type.end(), out.return_type.begin());
  std::copy(in.time_offset_ns.begin(), in.time_offset_ns.end(), out.time_offset_ns.begin());
  std::copy(in.column_time_ns.begin(), in.column_time_ns.end(), out.column_time_ns.begin());
  std::copy(in.column_valid.begin(), in.column_valid.end(), out.column_valid.begin());
  out.info = in.info;
  const auto snow = snow_probability();
  const float threshold = impl_->config.snow_threshold;
  const std::size_t plane = snow.size();
  for (std::uint32_t layer = 0; layer < in.layers(); ++layer) {
    for (std::size_t p = 0; p < plane; ++p) {
      if (is_snow(return_snow_probability(in, snow, layer, p), threshold))
        out.set_pixel(layer * plane + p, 0.0f, 0.0f, 0.0f, 0.0f, 0.0f, ReturnType::kNone, 0);
    }
  }
  return true;
}

StageTimes Engine::last_stage_times() const noexcept { return impl_->times; }
std::size_t Engine::arena_bytes() const noexcept { return impl_->arena.size(); }
std::size_t Engine::arena_bytes_without_reuse() const noexcept { return impl_->arena_no_reuse; }
const EngineConfig& Engine::config() const noexcept { return impl_->config; }

std::vector<float> Engine::intermediate(std::string_view name) const {
  const Impl& e = *impl_;
  auto to_chw = [](const TensorView& v) {
    std::vector<float> out(static_cast<std::size_t>(v.c) * v.h * v.w);
    const std::size_t plane = static_cast<std::size_t>(v.h) * v.w;
    for (int y = 0; y < v.h; ++y)
      for (int x = 0; x < v.w; ++x) {
        const float* p = v.at(y, x);
        for (int c = 0; c < v.c; ++c) out[c * plane + static_cast<std::size_t>(y) * v.w + x] = p[c];
      }
    return out;
  };
  const std::size_t plane = static_cast<std::size_t>(e.H) * e.W;
  if (name == "probabilities") return {e.probs, e.probs + 3 * plane};
  // The previous run's input sits in the slot the next run will overwrite.
  if (name == "input.current.normalised") return to_chw(e.input[1 - e.current_slot]);
  for (const Attention& a : e.attentions)
    if (name == a.channel_name) return {a.channel, a.channel + a.w2.size()};
  if (!e.config.keep_intermediates)
    throw std::invalid_argument("engine: intermediate '" + std::string(name) +
                                "' needs EngineConfig::keep_intermediates");
  if (e.int8) throw std::invalid_argument("engine: an int8 engine keeps no float intermediates");
  if (name == e.arch->ops.back().name) return {e.logits, e.logits + 3 * plane};
  for (const Node& n : e.nodes)
    if (n.attention >= 0 && name == e.attentions[n.attention].spatial_name)
      return {e.attentions[n.attention].spatial,
              e.attentions[n.attention].spatial + static_cast<std::size_t>(n.out.h) * n.out.w};
  const int i = e.arch->find(name);
  if (i < 0) throw std::invalid_argument("engine: unknown tensor '" + std::string(name) + "'");
  return to_chw(e.nodes[i].out);
}

void Engine::knn_indices(std::vector<std::uint8_t>& spatial,
                         std::vector<std::uint8_t>& temporal) const {
  const Impl& e = *impl_;
  const std::size_t plane = static_cast<std::size_t>(e.H) * e.W;
  spatial.assign(9 * plane, 0);
  temporal.assign(9 * plane, 0);
  // After a run, the last input is in 1 - current_slot and its previous in current_slot
  // (or the same buffer after the first frame).
  const TensorView& cur = e.input[1 - e.current_slot];
  const TensorView& prev = e.input[e.current_slot];
  detail::knn_indices_rows(cur, prev, e.knn_weights.temporal_key_channel, spatial.data(),
                           temporal.data(), 0, e.H);
}

std::vector<std::string> Engine::conv_implementations() const {
  std::vector<std::string> out;
  for (const Node& n : impl_->nodes) {
    if (n.conv) out.push_back(n.op->name + ": " + n.conv->implementation());
    if (n.qconv) out.push_back(n.op->name + ": " + n.qconv->implementation());
  }
  return out;
}

Isa Engine::kernel_isa() const noexcept {
  // The kNN block runs the highest of its kernels the selected ISA allows.
  Isa best = detail::avx512_available() ? Isa::kAvx512
             : detail::avx2_available() ? Isa::kAvx2
                                        : Isa::kPortable;
  auto raise = [&best](Isa isa) {
    if (static_cast<std::uint8_t>(isa) > static_cast<std::uint8_t>(best)) best = isa;
  };
  for (const Node& n : impl_->nodes) {
    if (n.conv) raise(n.conv->isa());
    if (n.qconv) raise(n.qconv->isa());
  }
  return best;
}

}  // namespace ldn::core::nn
