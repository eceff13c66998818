// The 4DenoiseNet forward pass (training/NETWORK.md): tensors are NHWC views into one planned
// arena; concatenations are written in place as channel slices of a wider tensor, so no copy
// is ever made for torch.cat. The skip that feeds upBlock6 is written by resBlock1 straight
// into channels 32..95 of upBlock6's input (upB = cat(upA, skip)).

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
#include "ldn/core/nn/arena.hpp"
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

// Steps of the forward pass, for buffer lifetimes.
enum Step : int {
  kStepInput = 0,
  kStepKnn,
  kStepResBlock1,
  kStepResBlockPre,
  kStepAttention,
  kStepResBlock7,
  kStepUpBlock6,
  kStepHead,
};

// The steps of a ResBlock / UpBlock: convolutions and, where a backend needs dense tensors,
// channel copies that assemble a concatenation.
struct LayerStep {
  std::string name;
  std::unique_ptr<ConvKernel> conv;  // null: a copy src -> dst
  TensorView src, dst;
};

struct ConvLayers {
  std::vector<LayerStep> steps;
  void run(ThreadPool& pool, const ActivationObserver& observer) noexcept {
    for (auto& step : steps) {
      if (step.conv) {
        step.conv->run();
        if (observer) {
          const TensorView& d = step.dst;
          observer(step.name, d.data, d.h, d.w, d.c, d.ld);
        }
        continue;
      }
      const TensorView& s = step.src;
      const TensorView& d = step.dst;
      pool.parallel_for(s.h, [&](int begin, int end, int) noexcept {
        for (int y = begin; y < end; ++y)
          for (int x = 0; x < s.w; ++x) std::memcpy(d.at(y, x), s.at(y, x), sizeof(float) * s.c);
      });
    }
  }
};

// The int8 counterpart: convolutions only (concatenations are always written in place).
struct QLayerStep {
  std::string name;
  std::unique_ptr<QConvKernel> conv;
};

struct QConvLayers {
  std::vector<QLayerStep> steps;
  void run() noexcept {
    for (auto& step : steps) step.conv->run();
  }
};

}  // namespace

struct Engine::Impl {
  EngineConfig config;
  int H = 0, W = 0, h = 0, w = 0;
  std::unique_ptr<ThreadPool> pool;
  ArenaPlanner planner;
  Arena arena;
  Normalisation norm;

  detail::KnnWeights knn_weights{};
  ConvLayers resBlock1, resBlock_pre, resBlock7, upBlock6;
  // attentionBlock: conv2 (64 -> 1) and conv1 (64 -> 64), applied by our own code.
  std::vector<float> att_w2, att_w1;  // [64], [64][64] (out-major)
  float att_b2 = 0;
  std::vector<float> att_b1;
  std::vector<float> logits_w, logits_b;  // [3][32], [3]
  // int8: the same with upBlock6's output quantization folded in (they read q, not its value).
  std::vector<float> q_logits_w, q_logits_b;

  // Views (resolved once the arena exists).
  TensorView input[2];  // normalised (range, x, y, z), alternating current/previous
  TensorView knn_s, knn_t;
  TensorView cat1, up_cat, skip1, down;
  TensorView cat_pre, skip_pre, pre_down;
  TensorView att, cat7, bottom;
  TensorView ucat, up;
  // Dense per-layer outputs for backends whose kernels reject strided channel slices (oneDNN
  // picks its reference kernel for them): a1..a3 full resolution 64 ch (shared by resBlock1
  // and resBlock_pre), b1..b3 half resolution 128 ch, u1..u3 full resolution 32 ch, and the
  // dense skip of resBlock1.
  TensorView a1, a2, a3, b1, b2, b3, u1, u2, u3, skip1_dense;
  bool dense_only = false;
  ActivationObserver observer;

  // int8 (precision kInt8): u8 activations mirroring the float views above. Of the float
  // views only input, knn_s/knn_t (kNN output before quantization), down/pre_down
  // (dequantized for the attention) and att (its output before quantization) are used.
  bool int8 = false;
  QConvLayers q_resBlock1, q_resBlock_pre, q_resBlock7, q_upBlock6;
  // Every convolution writes a dense tensor of its own (conv5 adds into conv1's); the
  // concatenations of the float graph are lists of sources (QConvKernel::bind).
  QTensorView q_knn_s, q_knn_t, q_down, q_pre_down, q_att, q_upA;  // fixed tensors
  QTensorView q_skip1, q_skip_pre, q_bottom, q_up;  // the block outputs, among the layer tensors
  ActivationQuant aq_knn_s, aq_knn_t, aq_skip1, aq_skip_pre, aq_att, aq_up;
  float* att_spatial = nullptr;   // [h*w]
  float* att_channel = nullptr;   // [64]
  double* att_partial = nullptr;  // [h][64]: per row, so the sum does not depend on threads
  float* logits = nullptr;        // planar [3][H*W]
  float* probs = nullptr;         // planar [3][H*W]
  std::uint8_t* label = nullptr;  // [H*W]
  std::byte* conv_scratch = nullptr;

  int current_slot = 0;
  bool first_frame = true;
  StageTimes times;
  std::size_t arena_no_reuse = 0;

  /// Normalises the input, runs the float or the int8 graph, times it, flips the input slots.
  void forward(const RangeImage& image) noexcept;
  void network_fp32(const TensorView& cur, const TensorView& prev, Clock::time_point& t) noexcept;
  void network_int8(const TensorView& cur, const TensorView& prev, Clock::time_point& t) noexcept;
  void normalise_input(const RangeImage& image, const TensorView& dst) noexcept;
  void knn_block(const TensorView& cur, const TensorView& prev) noexcept;
  void pool_rows(const TensorView& src, const TensorView& dst) noexcept;
  void attention_block() noexcept;
  template <class T>
  void logits_softmax(const detail::BasicTensorView<T>& up, const std::vector<float>& weight,
                      const std::vector<float>& bias) noexcept;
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
  if (e.config.backend == Backend::kNative && detail::avx2_available() && spec.in_c % 4 == 0)
    return detail::make_avx2_qconv(spec, h, w, *e.pool);
  if (e.config.backend == Backend::kNative && detail::neon_dot_available() && spec.in_c % 4 == 0)
    return detail::make_neon_dot_qconv(spec, h, w, *e.pool);
  return detail::make_ref_qconv(spec, h, w, *e.pool);
}

ConvSpec conv_spec(const Weights& wt, const std::string& name, int in_c, int out_c, int k, int dil,
                   int pad, const std::string& bn, bool accumulate) {
  ConvSpec s;
  s.in_c = in_c;
  s.out_c = out_c;
  s.kh = s.kw = k;
  s.dilation = dil;
  s.pad = pad;
  s.weight = wt.tensor(name + ".weight");
  s.bias = wt.tensor(name + ".bias");
  s.leaky = true;
  if (!bn.empty()) {
    s.bn_scale = wt.tensor(bn + ".scale");
    s.bn_shift = wt.tensor(bn + ".shift");
  }
  s.accumulate = accumulate;
  return s;
}

struct PendingConv {
  ConvLayers* block;
  std::string name;
  ConvSpec spec;  // in_c == 0: a channel copy
  int h, w;
  TensorView Engine::Impl::*src;
  int src_first, src_count;
  TensorView Engine::Impl::*dst;
  int dst_first, dst_count;
};

}  // namespace

Engine::Engine(std::unique_ptr<Impl> impl) : impl_(std::move(impl)) {}
Engine::~Engine() = default;

std::unique_ptr<Engine> Engine::create(const Weights& weights, const EngineConfig& config) {
  const auto& g = config.geometry;
  if (g.rows < 2 || g.cols < 2 || g.rows % 2 != 0 || g.cols % 2 != 0 || g.rows > 4096 ||
      g.cols > 65536)
    throw std::invalid_argument("engine: geometry " + std::to_string(g.rows) + "x" +
                                std::to_string(g.cols) +
                                " not supported (rows and cols must be even, >= 2)");
  if (config.threads < 1 || config.threads > 256)
    throw std::invalid_argument("engine: threads must be in [1, 256], got " +
                                std::to_string(config.threads));
  if (!(config.snow_threshold >= 0.0f && config.snow_threshold <= 1.0f))
    throw std::invalid_argument("engine: snow_threshold must be in [0, 1]");
  if (!backend_available(config.backend))
    throw std::runtime_error(std::string("engine: backend '") + to_string(config.backend) +
                             "' is not available in this build (built without oneDNN); use "
                             "'native' or 'portable'");

  const bool int8 = config.precision == Precision::kInt8;
  if (int8 && !weights.quantized())
    throw std::invalid_argument(
        "engine: precision int8 needs a quantized weight file (made by `lidar-denoise quantize`)");

  auto e = std::make_unique<Impl>();
  e->config = config;
  e->int8 = int8;
  e->H = static_cast<int>(g.rows);
  e->W = static_cast<int>(g.cols);
  e->h = e->H / 2;
  e->w = e->W / 2;
  e->pool = std::make_unique<ThreadPool>(config.threads);
  e->norm = weights.normalisation();
  const int H = e->H, W = e->W, h = e->h, w = e->w;

  // kNN weights: the flat parameter read as a 32 x 36 (32 x 27) row-major matrix, transposed.
  {
    const auto rw = weights.tensor("KNNBlock.range_weight");
    const auto pw = weights.tensor("KNNBlock.pre_range_weight");
    for (int o = 0; o < 32; ++o) {
      for (int j = 0; j < 36; ++j) e->knn_weights.spatial[j][o] = rw[o * 36 + j];
      for (int j = 0; j < 27; ++j) e->knn_weights.temporal[j][o] = pw[o * 27 + j];
    }
    e->knn_weights.temporal_key_channel =
        weights.temporal_knn_key() == TemporalKnnKey::kPreviousX ? 1 : 0;
  }
  {
    const auto w2 = weights.tensor("attentionBlock.conv2.weight");
    const auto w1 = weights.tensor("attentionBlock.conv1.weight");
    e->att_w2.assign(w2.begin(), w2.end());
    e->att_b2 = weights.tensor("attentionBlock.conv2.bias")[0];
    e->att_w1.assign(w1.begin(), w1.end());
    const auto b1 = weights.tensor("attentionBlock.conv1.bias");
    e->att_b1.assign(b1.begin(), b1.end());
    const auto lw = weights.tensor("logits.weight");
    const auto lb = weights.tensor("logits.bias");
    e->logits_w.assign(lw.begin(), lw.end());
    e->logits_b.assign(lb.begin(), lb.end());
  }

  // --- Arena plan -------------------------------------------------------------------------
  const bool keep = config.keep_intermediates;
  auto& P = e->planner;
  const std::size_t full = static_cast<std::size_t>(H) * W, half = static_cast<std::size_t>(h) * w;
  auto add = [&](const char* name, std::size_t floats, int first, int last) {
    if (keep) {
      first = 0;
      last = ArenaPlanner::kForever;
    }
    return P.add(name, floats * sizeof(float), first, last);
  };
  // Tensors of the float convolutions only; an int8 engine has u8 ones instead (below).
  auto add_fp32 = [&](const char* name, std::size_t floats, int first, int last) {
    return int8 ? -1 : add(name, floats, first, last);
  };
  auto add_u8 = [&](const char* name, std::size_t bytes, int first, int last) {
    if (!int8) return -1;
    if (keep) {
      first = 0;
      last = ArenaPlanner::kForever;
    }
    return P.add(name, bytes, first, last);
  };
  const int forever = ArenaPlanner::kForever;
  const int id_in0 = add("input0", full * 4, 0, forever);
  const int id_in1 = add("input1", full * 4, 0, forever);
  const int id_knn_s = add("knn.spatial", full * 32, kStepKnn, kStepResBlock1);
  const int id_knn_t = add("knn.temporal", full * 32, kStepKnn, kStepResBlockPre);
  const int id_cat1 = add_fp32("resBlock1.cat", full * 192, kStepResBlock1, kStepResBlock1);
  const int id_up_cat = add_fp32("upBlock6.upB", full * 96, kStepResBlock1, kStepUpBlock6);
  const int id_down = add("resBlock1.out", half * 64, kStepResBlock1, kStepAttention);
  const int id_cat_pre =
      add_fp32("resBlock_pre.cat", full * 192, kStepResBlockPre, kStepResBlockPre);
  const int id_skip_pre =
      add_fp32("resBlock_pre.skip", full * 64, kStepResBlockPre, kStepResBlockPre);
  const int id_pre_down = add("resBlock_pre.out", half * 64, kStepResBlockPre, kStepAttention);
  const int id_att = add("attentionBlock.out", half * 64, kStepAttention, kStepResBlock7);
  const int id_att_spatial = add("attentionBlock.spatial", half, kStepAttention, kStepAttention);
  const int id_att_channel = add("attentionBlock.channel", 64, 0, forever);
  const int id_att_partial = P.add("attentionBlock.partial",
                                   sizeof(double) * 64 * static_cast<std::size_t>(h), 0, forever);
  const int id_cat7 = add_fp32("resBlock7.cat", half * 384, kStepResBlock7, kStepResBlock7);
  const int id_bottom = add_fp32("resBlock7.out", half * 128, kStepResBlock7, kStepUpBlock6);
  const int id_ucat = add_fp32("upBlock6.cat", full * 96, kStepUpBlock6, kStepUpBlock6);
  const int id_up = add_fp32("upBlock6.out", full * 32, kStepUpBlock6, kStepHead);
  const int id_logits = add("logits", full * 3, kStepHead, kStepHead);
  const int id_probs = P.add("probabilities", full * 3 * sizeof(float), 0, forever);
  const int id_labels = P.add("labels", full, 0, forever);
  int id_a[3] = {-1, -1, -1}, id_b[3] = {-1, -1, -1}, id_u[3] = {-1, -1, -1}, id_skip1_dense = -1;
  if (config.backend == Backend::kOnednn && !int8) {
    for (int i = 0; i < 3; ++i) {
      id_a[i] = add("resBlock.resA", full * 64, kStepResBlock1, kStepResBlockPre);
      id_b[i] = add("resBlock7.resA", half * 128, kStepResBlock7, kStepResBlock7);
      id_u[i] = add("upBlock6.upE", full * 32, kStepUpBlock6, kStepUpBlock6);
    }
    id_skip1_dense = add("resBlock1.skip.dense", full * 64, kStepResBlock1, kStepResBlock1);
  }

  const int id_q_knn_s = add_u8("q.knn.spatial", full * 32, kStepKnn, kStepResBlock1);
  const int id_q_knn_t = add_u8("q.knn.temporal", full * 32, kStepKnn, kStepResBlockPre);
  const int id_q_down = add_u8("q.resBlock1.out", half * 64, kStepResBlock1, kStepAttention);
  const int id_q_pre_down =
      add_u8("q.resBlock_pre.out", half * 64, kStepResBlockPre, kStepAttention);
  const int id_q_att = add_u8("q.attentionBlock.out", half * 64, kStepAttention, kStepResBlock7);
  const int id_q_upA = add_u8("q.upBlock6.upA", full * 32, kStepUpBlock6, kStepUpBlock6);

  // Views with null data for now: kernels are built before the arena (oneDNN reports its
  // scratchpad size only once the primitive exists); pointers are bound afterwards.
  auto view = [](int hh, int ww, int c) { return TensorView{nullptr, hh, ww, c, c}; };
  e->input[0] = view(H, W, 4);
  e->input[1] = view(H, W, 4);
  e->knn_s = view(H, W, 32);
  e->knn_t = view(H, W, 32);
  e->cat1 = view(H, W, 192);
  e->up_cat = view(H, W, 96);
  e->skip1 = TensorView{nullptr, H, W, 64, 96};  // channels 32..95 of up_cat
  e->down = view(h, w, 64);
  e->cat_pre = view(H, W, 192);
  e->skip_pre = view(H, W, 64);
  e->pre_down = view(h, w, 64);
  e->att = view(h, w, 64);
  e->cat7 = view(h, w, 384);
  e->bottom = view(h, w, 128);
  e->ucat = view(H, W, 96);
  e->up = view(H, W, 32);
  for (TensorView* v : {&e->a1, &e->a2, &e->a3, &e->skip1_dense}) *v = view(H, W, 64);
  for (TensorView* v : {&e->b1, &e->b2, &e->b3}) *v = view(h, w, 128);
  for (TensorView* v : {&e->u1, &e->u2, &e->u3}) *v = view(H, W, 32);
  auto qview = [](int hh, int ww, int c) { return QTensorView{nullptr, hh, ww, c, c}; };
  e->q_knn_s = qview(H, W, 32);
  e->q_knn_t = qview(H, W, 32);
  e->q_down = qview(h, w, 64);
  e->q_pre_down = qview(h, w, 64);
  e->q_att = qview(h, w, 64);
  e->q_upA = qview(H, W, 32);

  // --- Convolutions -----------------------------------------------------------------------
  std::vector<PendingConv> pending;
  // int8 kernels take channel slices, so int8 always writes concatenations in place.
  const bool dense = config.backend == Backend::kOnednn && !int8;
  e->dense_only = dense;
  using V = TensorView Impl::*;
  auto conv = [&](ConvLayers& block, const std::string& name, ConvSpec spec, int hh, int ww, V src,
                  int src_first, V dst, int dst_first) {
    const int in_c = spec.in_c, out_c = spec.out_c;
    pending.push_back(
        {&block, name, std::move(spec), hh, ww, src, src_first, in_c, dst, dst_first, out_c});
  };
  auto copy = [&](ConvLayers& block, const std::string& name, int hh, int ww, V src, V dst,
                  int dst_first, int c) {
    pending.push_back({&block, name, ConvSpec{}, hh, ww, src, 0, c, dst, dst_first, c});
  };
  // resA1..3 go straight into their slice of `cat` (portable), or into dense buffers that are
  // then copied into `cat` (dense-only backends).
  auto res_block = [&](ConvLayers& block, const std::string& b, int in_c, int out_c, int hh, int ww,
                       V x, V cat, V out, V r1, V r2, V r3) {
    conv(block, b + ".conv1", conv_spec(weights, b + ".conv1", in_c, out_c, 1, 1, 0, "", false), hh,
         ww, x, 0, out, 0);
    if (dense) {
      conv(block, b + ".conv2",
           conv_spec(weights, b + ".conv2", in_c, out_c, 3, 1, 1, b + ".bn1", false), hh, ww, x, 0,
           r1, 0);
      conv(block, b + ".conv3",
           conv_spec(weights, b + ".conv3", out_c, out_c, 3, 2, 2, b + ".bn2", false), hh, ww, r1,
           0, r2, 0);
      conv(block, b + ".conv4",
           conv_spec(weights, b + ".conv4", out_c, out_c, 2, 2, 1, b + ".bn3", false), hh, ww, r2,
           0, r3, 0);
      copy(block, b + ".cat.resA1", hh, ww, r1, cat, 0, out_c);
      copy(block, b + ".cat.resA2", hh, ww, r2, cat, out_c, out_c);
      copy(block, b + ".cat.resA3", hh, ww, r3, cat, 2 * out_c, out_c);
    } else {
      conv(block, b + ".conv2",
           conv_spec(weights, b + ".conv2", in_c, out_c, 3, 1, 1, b + ".bn1", false), hh, ww, x, 0,
           cat, 0);
      conv(block, b + ".conv3",
           conv_spec(weights, b + ".conv3", out_c, out_c, 3, 2, 2, b + ".bn2", false), hh, ww, cat,
           0, cat, out_c);
      conv(block, b + ".conv4",
           conv_spec(weights, b + ".conv4", out_c, out_c, 2, 2, 1, b + ".bn3", false), hh, ww, cat,
           out_c, cat, 2 * out_c);
    }
    // resA = BN4(LReLU(conv5(cat))); skip = shortcut + resA: accumulate onto conv1's output.
    conv(block, b + ".conv5",
         conv_spec(weights, b + ".conv5", 3 * out_c, out_c, 1, 1, 0, b + ".bn4", true), hh, ww, cat,
         0, out, 0);
  };
  res_block(e->resBlock1, "resBlock1", 32, 64, H, W, &Impl::knn_s, &Impl::cat1,
            dense ? &Impl::skip1_dense : &Impl::skip1, &Impl::a1, &Impl::a2, &Impl::a3);
  res_block(e->resBlock_pre, "resBlock_pre", 32, 64, H, W, &Impl::knn_t, &Impl::cat_pre,
            &Impl::skip_pre, &Impl::a1, &Impl::a2, &Impl::a3);
  res_block(e->resBlock7, "resBlock7", 64, 128, h, w, &Impl::att, &Impl::cat7, &Impl::bottom,
            &Impl::b1, &Impl::b2, &Impl::b3);
  if (dense) copy(e->resBlock1, "resBlock1.skip", H, W, &Impl::skip1_dense, &Impl::up_cat, 32, 64);
  {
    const std::string b = "upBlock6";
    auto& u = e->upBlock6;
    const V e1 = dense ? &Impl::u1 : &Impl::ucat, e2 = dense ? &Impl::u2 : &Impl::ucat,
            e3 = dense ? &Impl::u3 : &Impl::ucat;
    const int o1 = dense ? 0 : 0, o2 = dense ? 0 : 32, o3 = dense ? 0 : 64;
    conv(u, b + ".conv1", conv_spec(weights, b + ".conv1", 96, 32, 3, 1, 1, b + ".bn1", false), H,
         W, &Impl::up_cat, 0, e1, o1);
    conv(u, b + ".conv2", conv_spec(weights, b + ".conv2", 32, 32, 3, 2, 2, b + ".bn2", false), H,
         W, e1, o1, e2, o2);
    conv(u, b + ".conv3", conv_spec(weights, b + ".conv3", 32, 32, 2, 2, 1, b + ".bn3", false), H,
         W, e2, o2, e3, o3);
    if (dense) {
      copy(u, b + ".cat.upE1", H, W, &Impl::u1, &Impl::ucat, 0, 32);
      copy(u, b + ".cat.upE2", H, W, &Impl::u2, &Impl::ucat, 32, 32);
      copy(u, b + ".cat.upE3", H, W, &Impl::u3, &Impl::ucat, 64, 32);
    }
    conv(u, b + ".conv4", conv_spec(weights, b + ".conv4", 96, 32, 1, 1, 0, b + ".bn4", false), H,
         W, &Impl::ucat, 0, &Impl::up, 0);
  }
  std::size_t scratch = 0;
  // int8: the same layer list. Each convolution gets a dense u8 tensor of its own (conv5
  // adds into conv1's); following which layer last wrote each channel of the float graph's
  // tensors gives every convolution its list of sources and their scales.
  struct QTensor {
    int arena_id = -1;
    QTensorView view;
    int first_step = 0, last_step = 0;
  };
  std::vector<QTensor> q_tensors;
  auto new_q_tensor = [&](int id, const QTensorView& v, int step) {
    q_tensors.push_back({id, v, step, step});
    return static_cast<int>(q_tensors.size()) - 1;
  };
  const int qt_knn_s = new_q_tensor(id_q_knn_s, e->q_knn_s, kStepKnn);
  const int qt_knn_t = new_q_tensor(id_q_knn_t, e->q_knn_t, kStepKnn);
  const int qt_att = new_q_tensor(id_q_att, e->q_att, kStepAttention);
  const int qt_upA = new_q_tensor(id_q_upA, e->q_upA, kStepUpBlock6);
  struct Writer {
    std::string activation;  // whose quantization the channel has
    int tensor = -1;         // q_tensors index
  };
  // Per float tensor, per channel: the last writer. Channel slices are folded onto the tensor
  // they slice (skip1 is channels 32..95 of up_cat).
  std::map<std::pair<const void*, int>, Writer> writer;
  auto base_of = [&](TensorView Impl::*v, int first) -> std::pair<const void*, int> {
    if (v == &Impl::skip1) return {&e->up_cat, 32 + first};
    return {&((*e).*v), first};
  };
  auto set_writer = [&](TensorView Impl::*v, int first, int count, const Writer& w) {
    for (int c = 0; c < count; ++c) {
      const auto [base, channel] = base_of(v, first + c);
      writer[{base, channel}] = w;
    }
  };
  auto writer_of = [&](TensorView Impl::*v, int channel) -> const Writer& {
    const auto [base, c] = base_of(v, channel);
    const auto it = writer.find({base, c});
    if (it == writer.end())
      throw std::logic_error("engine: an int8 layer reads a channel nobody wrote");
    return it->second;
  };
  auto block_step = [&](const ConvLayers* block) {
    return block == &e->resBlock1      ? kStepResBlock1
           : block == &e->resBlock_pre ? kStepResBlockPre
           : block == &e->resBlock7    ? kStepResBlock7
                                       : kStepUpBlock6;
  };
  if (int8) {
    set_writer(&Impl::knn_s, 0, 32, {"knn.spatial", qt_knn_s});
    set_writer(&Impl::knn_t, 0, 32, {"knn.temporal", qt_knn_t});
    set_writer(&Impl::att, 0, 64, {"attentionBlock.out", qt_att});
    set_writer(&Impl::up_cat, 0, 32, {"resBlock7.conv5", qt_upA});  // PixelShuffle(bottom)
  }
  struct QBinding {
    QConvKernel* kernel;
    std::vector<int> sources;  // q_tensors indices
    int dst;
  };
  std::vector<QBinding> q_bindings;
  auto q_block = [&](ConvLayers* block) -> QConvLayers& {
    if (block == &e->resBlock1) return e->q_resBlock1;
    if (block == &e->resBlock_pre) return e->q_resBlock_pre;
    if (block == &e->resBlock7) return e->q_resBlock7;
    return e->q_upBlock6;
  };
  for (auto& p : pending) {
    if (!int8) break;
    const int step = block_step(p.block);
    std::vector<ActivationQuant> inputs(static_cast<std::size_t>(p.src_count));
    std::vector<int> sources;
    for (int i = 0; i < p.src_count; ++i) {
      const Writer& w = writer_of(p.src, p.src_first + i);
      inputs[i] = weights.activation_quant(w.activation);
      if (sources.empty() || sources.back() != w.tensor) sources.push_back(w.tensor);
      q_tensors[w.tensor].last_step = std::max(q_tensors[w.tensor].last_step, step);
    }
    int dst = -1;
    ActivationQuant residual{};
    if (p.spec.accumulate) {
      const Writer& w = writer_of(p.dst, p.dst_first);
      dst = w.tensor;
      residual = weights.activation_quant(w.activation);
    } else {
      const std::size_t bytes = static_cast<std::size_t>(p.h) * p.w * p.dst_count;
      const int id = add_u8(p.name.c_str(), bytes, step, step);
      dst = new_q_tensor(id, QTensorView{nullptr, p.h, p.w, p.dst_count, p.dst_count}, step);
    }
    set_writer(p.dst, p.dst_first, p.dst_count, {p.name, dst});
    const QConvSpec qspec =
        detail::quantize_conv(p.spec, inputs, weights.activation_quant(p.name), residual);
    auto kernel = make_qconv(*e, qspec, p.h, p.w, q_tensors[dst].view);
    scratch = std::max(scratch, kernel->scratch_bytes());
    q_bindings.push_back({kernel.get(), std::move(sources), dst});
    q_block(p.block).steps.push_back({p.name, std::move(kernel)});
  }
  int qt_skip1 = -1, qt_skip_pre = -1, qt_bottom = -1, qt_up = -1;
  if (int8) {
    // Consumers outside the convolutions: pooling, PixelShuffle and the head.
    qt_skip1 = writer_of(&Impl::skip1, 0).tensor;
    qt_skip_pre = writer_of(&Impl::skip_pre, 0).tensor;
    qt_bottom = writer_of(&Impl::bottom, 0).tensor;
    qt_up = writer_of(&Impl::up, 0).tensor;
    q_tensors[qt_bottom].last_step = kStepUpBlock6;
    q_tensors[qt_up].last_step = kStepHead;
    if (!keep)
      for (const QTensor& t : q_tensors) P.extend(t.arena_id, t.last_step);
    pending.clear();  // the float layers are not built
    e->aq_knn_s = weights.activation_quant("knn.spatial");
    e->aq_knn_t = weights.activation_quant("knn.temporal");
    e->aq_skip1 = weights.activation_quant("resBlock1.conv5");
    e->aq_skip_pre = weights.activation_quant("resBlock_pre.conv5");
    e->aq_att = weights.activation_quant("attentionBlock.out");
    e->aq_up = weights.activation_quant("upBlock6.conv4");
    // logit = b + sum w * s (q - z) = (b - s z sum w) + sum (w s) q
    e->q_logits_w = e->logits_w;
    e->q_logits_b = e->logits_b;
    for (int k = 0; k < 3; ++k) {
      double folded = e->logits_b[k];
      for (int c = 0; c < 32; ++c) {
        folded -=
            static_cast<double>(e->aq_up.scale) * e->aq_up.zero_point * e->logits_w[k * 32 + c];
        e->q_logits_w[k * 32 + c] = e->logits_w[k * 32 + c] * e->aq_up.scale;
      }
      e->q_logits_b[k] = static_cast<float>(folded);
    }
  }
  for (auto& p : pending) {
    const TensorView src = ((*e).*(p.src)).channels(p.src_first, p.src_count);
    const TensorView dst = ((*e).*(p.dst)).channels(p.dst_first, p.dst_count);
    std::unique_ptr<ConvKernel> kernel;
    if (p.spec.in_c > 0) {
      kernel = make_conv(*e, p.spec, p.h, p.w, src, dst);
      scratch = std::max(scratch, kernel->scratch_bytes());
    }
    p.block->steps.push_back({p.name, std::move(kernel), {}, {}});
  }
  const int id_scratch = P.add("conv.scratch", scratch, 0, forever);

  // --- Arena --------------------------------------------------------------------------------
  const std::size_t total = P.plan();
  e->arena_no_reuse = P.requested_bytes();
  e->arena = Arena(total);
  std::byte* base = e->arena.data();
  auto fptr = [&](int id) {
    return id < 0 ? nullptr : reinterpret_cast<float*>(base + P.offset(id));
  };
  auto bptr = [&](int id) {
    return id < 0 ? nullptr : reinterpret_cast<std::uint8_t*>(base + P.offset(id));
  };
  e->input[0].data = fptr(id_in0);
  e->input[1].data = fptr(id_in1);
  e->knn_s.data = fptr(id_knn_s);
  e->knn_t.data = fptr(id_knn_t);
  e->cat1.data = fptr(id_cat1);
  e->up_cat.data = fptr(id_up_cat);
  e->skip1.data = int8 ? nullptr : fptr(id_up_cat) + 32;
  e->down.data = fptr(id_down);
  e->cat_pre.data = fptr(id_cat_pre);
  e->skip_pre.data = fptr(id_skip_pre);
  e->pre_down.data = fptr(id_pre_down);
  e->att.data = fptr(id_att);
  e->cat7.data = fptr(id_cat7);
  e->bottom.data = fptr(id_bottom);
  e->ucat.data = fptr(id_ucat);
  e->up.data = fptr(id_up);
  e->att_spatial = fptr(id_att_spatial);
  e->att_channel = fptr(id_att_channel);
  e->att_partial = reinterpret_cast<double*>(base + P.offset(id_att_partial));
  e->logits = fptr(id_logits);
  e->probs = fptr(id_probs);
  e->label = reinterpret_cast<std::uint8_t*>(base + P.offset(id_labels));
  e->conv_scratch = base + P.offset(id_scratch);
  if (id_skip1_dense >= 0) {
    TensorView* a[3] = {&e->a1, &e->a2, &e->a3};
    TensorView* b[3] = {&e->b1, &e->b2, &e->b3};
    TensorView* u[3] = {&e->u1, &e->u2, &e->u3};
    for (int i = 0; i < 3; ++i) {
      a[i]->data = fptr(id_a[i]);
      b[i]->data = fptr(id_b[i]);
      u[i]->data = fptr(id_u[i]);
    }
    e->skip1_dense.data = fptr(id_skip1_dense);
  }

  if (int8) {
    for (QTensor& t : q_tensors) t.view.data = bptr(t.arena_id);
    e->q_knn_s = q_tensors[qt_knn_s].view;
    e->q_knn_t = q_tensors[qt_knn_t].view;
    e->q_att = q_tensors[qt_att].view;
    e->q_upA = q_tensors[qt_upA].view;
    e->q_down.data = bptr(id_q_down);
    e->q_pre_down.data = bptr(id_q_pre_down);
    e->q_skip1 = q_tensors[qt_skip1].view;
    e->q_skip_pre = q_tensors[qt_skip_pre].view;
    e->q_bottom = q_tensors[qt_bottom].view;
    e->q_up = q_tensors[qt_up].view;
    for (const auto& b : q_bindings) {
      std::vector<QTensorView> sources;
      for (int t : b.sources) sources.push_back(q_tensors[t].view);
      b.kernel->bind(sources, q_tensors[b.dst].view, e->conv_scratch);
    }
  }
  // Steps were appended to their blocks in `pending` order; walk both in that order.
  std::map<ConvLayers*, std::size_t> next;
  for (const auto& p : pending) {
    LayerStep& step = p.block->steps[next[p.block]++];
    step.src = ((*e).*(p.src)).channels(p.src_first, p.src_count);
    step.dst = ((*e).*(p.dst)).channels(p.dst_first, p.dst_count);
    if (step.conv) step.conv->bind(step.src, step.dst, e->conv_scratch);
  }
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

void Engine::Impl::knn_block(const TensorView& cur, const TensorView& prev) noexcept {
  pool->parallel_for(H, [&](int begin, int end, int) noexcept {
    detail::knn_block_rows(knn_weights, cur, prev, knn_s, knn_t, begin, end);
  });
}

void Engine::Impl::pool_rows(const TensorView& src, const TensorView& dst) noexcept {
  pool->parallel_for(dst.h, [&](int begin, int end, int) noexcept {
    detail::avg_pool_rows(src, dst, begin, end);
  });
}

// MGA: a = sigmoid(conv2(pre_down)); s = a * x; v = softmax(conv1(mean(s))) * 64;
// out = s * v + x.
void Engine::Impl::attention_block() noexcept {
  const TensorView& x = down;
  const TensorView& g = pre_down;
  pool->parallel_for(h, [&](int begin, int end, int) noexcept {
    for (int yy = begin; yy < end; ++yy) {
      double* acc = att_partial + 64 * static_cast<std::size_t>(yy);
      float row_acc[64] = {};
      for (int xx = 0; xx < w; ++xx) {
        const float* gp = g.at(yy, xx);
        float z = 0.0f;
        for (int c = 0; c < 64; ++c) z += att_w2[c] * gp[c];
        const float a = 1.0f / (1.0f + std::exp(-(z + att_b2)));
        att_spatial[static_cast<std::size_t>(yy) * w + xx] = a;
        const float* xp = x.at(yy, xx);
        for (int c = 0; c < 64; ++c) row_acc[c] += a * xp[c];
      }
      for (int c = 0; c < 64; ++c) acc[c] = row_acc[c];
    }
  });
  float mean[64];
  for (int c = 0; c < 64; ++c) {
    double s = 0;
    for (int yy = 0; yy < h; ++yy) s += att_partial[64 * static_cast<std::size_t>(yy) + c];
    mean[c] = static_cast<float>(s / (static_cast<double>(h) * w));
  }
  float z[64];
  float zmax = -INFINITY;
  for (int o = 0; o < 64; ++o) {
    float s = att_b1[o];
    for (int c = 0; c < 64; ++c) s += att_w1[o * 64 + c] * mean[c];
    z[o] = s;
    zmax = std::max(zmax, s);
  }
  float sum = 0.0f;
  for (int o = 0; o < 64; ++o) {
    z[o] = std::exp(z[o] - zmax);
    sum += z[o];
  }
  for (int o = 0; o < 64; ++o) att_channel[o] = z[o] / sum * 64.0f;
  pool->parallel_for(h, [&](int begin, int end, int) noexcept {
    for (int yy = begin; yy < end; ++yy)
      for (int xx = 0; xx < w; ++xx) {
        const float a = att_spatial[static_cast<std::size_t>(yy) * w + xx];
        const float* xp = x.at(yy, xx);
        float* o = att.at(yy, xx);
        for (int c = 0; c < 64; ++c) {
          const float s = a * xp[c];
          o[c] = s * att_channel[c] + xp[c];
        }
      }
  });
}

template <class T>
void Engine::Impl::logits_softmax(const detail::BasicTensorView<T>& up,
                                  const std::vector<float>& weight,
                                  const std::vector<float>& bias) noexcept {
  const std::size_t plane = static_cast<std::size_t>(H) * W;
  float wt[3][32], b[3];
  for (int k = 0; k < 3; ++k) {
    b[k] = bias[k];
    for (int c = 0; c < 32; ++c) wt[k][c] = weight[k * 32 + c];
  }
  pool->parallel_for(H, [&](int begin, int end, int) noexcept {
    for (int y = begin; y < end; ++y) {
      const std::size_t row = static_cast<std::size_t>(y) * W;
      float* __restrict l0 = logits + row;
      float* __restrict l1 = logits + plane + row;
      float* __restrict l2 = logits + 2 * plane + row;
      for (int x = 0; x < W; ++x) {
        float u[32];
        const T* in = up.data + (row + x) * 32;
        for (int c = 0; c < 32; ++c) u[c] = static_cast<float>(in[c]);
        // Eight partial sums added in a fixed order: one vector instead of a 32-long chain.
        float l[3];
        for (int k = 0; k < 3; ++k) {
          float part[8] = {};
          for (int c0 = 0; c0 < 32; c0 += 8)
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

void Engine::Impl::forward(const RangeImage& image) noexcept {
  auto t = Clock::now();
  const auto start = t;
  const TensorView& cur = input[current_slot];
  normalise_input(image, cur);
  const TensorView& prev = first_frame ? cur : input[1 - current_slot];
  times.input = ms_since(t);
  if (int8)
    network_int8(cur, prev, t);
  else
    network_fp32(cur, prev, t);
  times.total = std::chrono::duration<double, std::milli>(Clock::now() - start).count();
  first_frame = false;
  current_slot = 1 - current_slot;
}

void Engine::Impl::network_fp32(const TensorView& cur, const TensorView& prev,
                                Clock::time_point& t) noexcept {
  knn_block(cur, prev);  // S, T = KNNBlock(cur, pre)
  if (observer) {
    observer("knn.spatial", knn_s.data, knn_s.h, knn_s.w, knn_s.c, knn_s.ld);
    observer("knn.temporal", knn_t.data, knn_t.h, knn_t.w, knn_t.c, knn_t.ld);
  }
  times.knn = ms_since(t);

  resBlock1.run(*pool, observer);  // down, down_skip = resBlock1(S)
  pool_rows(dense_only ? skip1_dense : skip1, down);
  times.resBlock1 = ms_since(t);

  resBlock_pre.run(*pool, observer);  // pre_down, _ = resBlock_pre(T)
  pool_rows(skip_pre, pre_down);
  times.resBlock_pre = ms_since(t);

  attention_block();  // att = attentionBlock(down, pre_down)
  if (observer) observer("attentionBlock.out", att.data, att.h, att.w, att.c, att.ld);
  times.attention = ms_since(t);

  resBlock7.run(*pool, observer);  // bottom = resBlock7(att)
  times.resBlock7 = ms_since(t);

  // up = upBlock6(bottom, down_skip): upB = cat(PixelShuffle2(bottom), skip), skip in place.
  const TensorView upA = up_cat.channels(0, 32);
  pool->parallel_for(h, [&](int begin, int end, int) noexcept {
    detail::pixel_shuffle_rows(bottom, upA, begin, end);
  });
  upBlock6.run(*pool, observer);
  times.upBlock6 = ms_since(t);

  logits_softmax(up, logits_w, logits_b);
  times.head = ms_since(t);
}

// The same graph on u8 activations. Float islands: kNN (then quantized), the attention
// (on dequantized inputs, its output quantized) and the head (reads u8).
void Engine::Impl::network_int8(const TensorView& cur, const TensorView& prev,
                                Clock::time_point& t) noexcept {
  pool->parallel_for(H, [&](int begin, int end, int) noexcept {
    detail::knn_block_rows(knn_weights, cur, prev, knn_s, knn_t, begin, end);
    detail::quantize_rows(knn_s, q_knn_s, aq_knn_s, begin, end);
    detail::quantize_rows(knn_t, q_knn_t, aq_knn_t, begin, end);
  });
  times.knn = ms_since(t);

  q_resBlock1.run();
  pool->parallel_for(h, [&](int begin, int end, int) noexcept {
    detail::avg_pool_rows(q_skip1, q_down, aq_skip1.zero_point, begin, end);
    detail::dequantize_rows(q_down, down, aq_skip1, begin, end);
  });
  times.resBlock1 = ms_since(t);

  q_resBlock_pre.run();
  pool->parallel_for(h, [&](int begin, int end, int) noexcept {
    detail::avg_pool_rows(q_skip_pre, q_pre_down, aq_skip_pre.zero_point, begin, end);
    detail::dequantize_rows(q_pre_down, pre_down, aq_skip_pre, begin, end);
  });
  times.resBlock_pre = ms_since(t);

  attention_block();
  pool->parallel_for(h, [&](int begin, int end, int) noexcept {
    detail::quantize_rows(att, q_att, aq_att, begin, end);
  });
  times.attention = ms_since(t);

  q_resBlock7.run();
  times.resBlock7 = ms_since(t);

  pool->parallel_for(h, [&](int begin, int end, int) noexcept {
    detail::pixel_shuffle_rows(q_bottom, q_upA, begin, end);
  });
  q_upBlock6.run();
  times.upBlock6 = ms_since(t);

  logits_softmax(q_up, q_logits_w, q_logits_b);
  times.head = ms_since(t);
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
  if (name == "attentionBlock.channel") return {e.att_channel, e.att_channel + 64};
  if (!e.config.keep_intermediates)
    throw std::invalid_argument("engine: intermediate '" + std::string(name) +
                                "' needs EngineConfig::keep_intermediates");
  if (e.int8) throw std::invalid_argument("engine: an int8 engine keeps no float intermediates");
  if (name == "logits") return {e.logits, e.logits + 3 * plane};
  if (name == "attentionBlock.spatial")
    return {e.att_spatial, e.att_spatial + static_cast<std::size_t>(e.h) * e.w};
  const std::map<std::string_view, const TensorView*> views = {
      {"knn.spatial", &e.knn_s},
      {"knn.temporal", &e.knn_t},
      {"resBlock1.skip", &e.skip1},
      {"resBlock1.out", &e.down},
      {"resBlock_pre.skip", &e.skip_pre},
      {"resBlock_pre.out", &e.pre_down},
      {"attentionBlock.out", &e.att},
      {"resBlock7.out", &e.bottom},
      {"upBlock6.out", &e.up},
  };
  const auto it = views.find(name);
  if (it == views.end())
    throw std::invalid_argument("engine: unknown tensor '" + std::string(name) + "'");
  return to_chw(*it->second);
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
  for (const ConvLayers* block :
       {&impl_->resBlock1, &impl_->resBlock_pre, &impl_->resBlock7, &impl_->upBlock6})
    for (const auto& step : block->steps)
      if (step.conv) out.push_back(step.name + ": " + step.conv->implementation());
  for (const QConvLayers* block :
       {&impl_->q_resBlock1, &impl_->q_resBlock_pre, &impl_->q_resBlock7, &impl_->q_upBlock6})
    for (const auto& step : block->steps)
      out.push_back(step.name + ": " + step.conv->implementation());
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
  for (const ConvLayers* block :
       {&impl_->resBlock1, &impl_->resBlock_pre, &impl_->resBlock7, &impl_->upBlock6})
    for (const auto& step : block->steps)
      if (step.conv) raise(step.conv->isa());
  for (const QConvLayers* block :
       {&impl_->q_resBlock1, &impl_->q_resBlock_pre, &impl_->q_resBlock7, &impl_->q_upBlock6})
    for (const auto& step : block->steps) raise(step.conv->isa());
  return best;
}

}  // namespace ldn::core::nn
