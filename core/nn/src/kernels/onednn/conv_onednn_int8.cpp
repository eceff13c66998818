// oneDNN int8 convolution (u8 source, s8 weights, u8 destination), same lifecycle as the
// float kernel: primitive created once, weights reordered once (the reorder also computes the
// compensation oneDNN needs for the source zero point), user scratchpad, arguments prebuilt,
// run() through the C API.
//
// The epilogue is mapped onto oneDNN 2.6's int8 semantics, where the bias is added to the
// int32 accumulator before the output scale, and everything downstream is computed in units
// of the output quantization step (LeakyReLU commutes with a positive factor):
//   oscale[o] = s_o * inv (* bn_scale[o] when every BN scale is positive), bias' = bias / s_o
//   -> eltwise LeakyReLU -> binary mul bn_scale (only when some BN scale is not positive)
//   -> binary add bn_shift * inv (folded into bias' when there is no LeakyReLU)
//   -> sum (scale residual.scale * inv, zero point residual.zero_point)
//   -> destination zero point output.zero_point, round half even, saturate to u8.
// The float rounding differs from the documented order by a few ulps, so a value that sits on
// a rounding boundary may come out one step away from the reference.
//
// oneDNN 2.6 only has its reference implementation (ref_int8) for int8 tensors whose pixel
// stride differs from their channel count, about two orders of magnitude slower than brgconv.
// The primitive therefore always works on dense tensors; a channel-slice view is copied into a
// dense buffer in the scratch before the convolution (source; destination when accumulating)
// and the dense result copied back after it.

#include <omp.h>

#include <cmath>
#include <cstring>
#include <dnnl.hpp>
#include <stdexcept>
#include <string>
#include <vector>

#include "kernels/kernels.hpp"
#include "kernels/onednn/onednn_engine.hpp"
#include "ldn/core/nn/arena.hpp"

namespace ldn::core::nn::detail {
namespace {

using dnnl::memory;

memory::desc dense_u8_desc(int c, int h, int w) {
  return memory::desc({1, c, h, w}, memory::data_type::u8, memory::format_tag::nhwc);
}

/// Copies `c` channels of every pixel between two views of the same size, rows split over
/// the OpenMP threads.
void copy_channels(const std::uint8_t* from, int from_ld, std::uint8_t* to, int to_ld, int pixels,
                   int c, int threads) noexcept {
#pragma omp parallel for num_threads(threads) schedule(static)
  for (int p = 0; p < pixels; ++p)
    std::memcpy(to + static_cast<std::ptrdiff_t>(p) * to_ld,
                from + static_cast<std::ptrdiff_t>(p) * from_ld, static_cast<std::size_t>(c));
}

class QConvOnednn final : public QConvKernel {
 public:
  QConvOnednn(const QConvSpec& spec, int h, int w, int dst_ld, int threads)
      : in_c_(spec.in_c),
        out_c_(spec.out_c),
        h_(h),
        w_(w),
        dst_ld_(dst_ld),
        threads_(threads),
        accumulate_(spec.accumulate),
        stream_(onednn_cpu_engine()) {
    validate(spec, h, w, dst_ld, threads);
    // oneDNN partitions the work for the OpenMP thread count in force at creation.
    omp_set_num_threads(threads_);
    auto& eng = onednn_cpu_engine();
    const int o = spec.out_c;
    const float inv = 1.0f / spec.output.scale;
    const memory::desc src_md = dense_u8_desc(spec.in_c, h, w);
    dst_md_ = dense_u8_desc(o, h, w);
    const memory::desc wei_any({o, spec.in_c, spec.kh, spec.kw}, memory::data_type::s8,
                               memory::format_tag::any);
    const memory::desc bias_md({o}, memory::data_type::f32, memory::format_tag::x);
    const memory::desc channel_md({1, o, 1, 1}, memory::data_type::f32, memory::format_tag::nchw);

    const bool bn = !spec.bn_scale.empty();
    bool bn_folded = bn;
    for (int c = 0; bn && c < o; ++c) bn_folded = bn_folded && spec.bn_scale[c] > 0.0f;
    std::vector<float> oscale(o);
    bias_data_.resize(o);
    for (int c = 0; c < o; ++c) {
      const float s = spec.weight_scale[c];
      oscale[c] = s * inv * (bn_folded ? spec.bn_scale[c] : 1.0f);
      bias_data_[c] = spec.bias[c] / s;
      if (bn_folded && !spec.leaky) bias_data_[c] += spec.bn_shift[c] / (s * spec.bn_scale[c]);
    }

    dnnl::post_ops ops;
    if (spec.leaky) ops.append_eltwise(1.0f, dnnl::algorithm::eltwise_relu, kLeakySlope, 0.0f);
    if (bn && !bn_folded) {
      scale_index_ = ops.len();
      ops.append_binary(dnnl::algorithm::binary_mul, channel_md);
      scale_data_.assign(spec.bn_scale.begin(), spec.bn_scale.end());
    }
    if (bn && (spec.leaky || !bn_folded)) {
      shift_index_ = ops.len();
      ops.append_binary(dnnl::algorithm::binary_add, channel_md);
      shift_data_.resize(o);
      for (int c = 0; c < o; ++c) shift_data_[c] = spec.bn_shift[c] * inv;
    }
    if (spec.accumulate) ops.append_sum(spec.residual.scale * inv, spec.residual.zero_point);
    dnnl::primitive_attr attr;
    attr.set_output_scales(1 << 1, oscale);
    const int src_zp = spec.input_zero_point[0];
    if (src_zp != 0) attr.set_zero_points(DNNL_ARG_SRC, 0, {src_zp});
    if (spec.output.zero_point != 0)
      attr.set_zero_points(DNNL_ARG_DST, 0, {spec.output.zero_point});
    attr.set_post_ops(ops);
    attr.set_scratchpad_mode(dnnl::scratchpad_mode::user);

    // Right padding equals left padding (PyTorch pads symmetrically); for the 2x2 dilation-2
    // layers this keeps the output size: H + 2 - 3 + 1 = H.
    const memory::dims pad = {spec.pad, spec.pad};
    dnnl::convolution_forward::desc desc(
        dnnl::prop_kind::forward_inference, dnnl::algorithm::convolution_direct, src_md, wei_any,
        bias_md, dst_md_, {1, 1}, {spec.dilation - 1, spec.dilation - 1}, pad, pad);
    try {
      pd_ = dnnl::convolution_forward::primitive_desc(desc, attr, eng);
    } catch (const dnnl::error& e) {
      throw std::runtime_error(std::string("oneDNN: no int8 convolution for this layer: ") +
                               e.what());
    }
    primitive_ = dnnl::convolution_forward(pd_);
    impl_base_ = pd_.impl_info_str();
    impl_ = impl_base_;

    const std::size_t pixels = static_cast<std::size_t>(h) * w;
    // The sources are known only at bind (several, or one channel slice, need the copy):
    // the dense source buffer is always reserved.
    copy_dst_ = dst_ld != spec.out_c;
    pad_bytes_ = arena_align_up(pd_.scratchpad_desc().get_size());
    src_buf_bytes_ = arena_align_up(pixels * spec.in_c);
    dst_buf_bytes_ = copy_dst_ ? arena_align_up(pixels * o) : 0;

    std::vector<std::int8_t> user(spec.weight.begin(), spec.weight.end());
    memory user_w(
        {{o, spec.in_c, spec.kh, spec.kw}, memory::data_type::s8, memory::format_tag::oihw}, eng,
        user.data());
    weights_ = memory(pd_.weights_desc(), eng);
    dnnl::reorder(user_w, weights_).execute(stream_, user_w, weights_);
    stream_.wait();
    bias_ = memory(bias_md, eng, bias_data_.data());
    if (scale_index_ >= 0) scale_ = memory(channel_md, eng, scale_data_.data());
    if (shift_index_ >= 0) shift_ = memory(channel_md, eng, shift_data_.data());
  }

  std::size_t scratch_bytes() const override {
    return pad_bytes_ + src_buf_bytes_ + dst_buf_bytes_;
  }

  using QConvKernel::bind;
  void bind(std::span<const QTensorView> sources, const QTensorView& dst,
            std::byte* scratch) override {
    check_sources(sources, in_c_, h_, w_, 1);
    if (dst.c != out_c_ || dst.h != h_ || dst.w != w_ || dst.ld != dst_ld_ || dst.data == nullptr)
      throw std::invalid_argument("onednn qconv: tensor views do not match the layer");
    if (scratch == nullptr) throw std::invalid_argument("onednn qconv: scratch needed");
    auto& eng = onednn_cpu_engine();
    sources_ = static_cast<int>(sources.size());
    std::copy(sources.begin(), sources.end(), src_views_);
    copy_src_ = sources_ > 1 || sources[0].ld != in_c_;
    impl_ = impl_base_ + (copy_src_ || copy_dst_ ? "+dense_copy" : "");
    dst_view_ = dst;
    std::uint8_t* dense_src = copy_src_ ? reinterpret_cast<std::uint8_t*>(scratch + pad_bytes_)
                                        : sources[0].data;
    std::uint8_t* dense_dst =
        copy_dst_ ? reinterpret_cast<std::uint8_t*>(scratch + pad_bytes_ + src_buf_bytes_)
                  : dst.data;
    dense_src_ = dense_src;
    dense_dst_ = dense_dst;
    src_ = memory(dense_u8_desc(in_c_, h_, w_), eng, dense_src);
    dst_ = memory(dst_md_, eng, dense_dst);
    scratchpad_ = memory(pd_.scratchpad_desc(), eng, pad_bytes_ > 0 ? scratch : nullptr);
    args_.clear();
    args_.push_back({DNNL_ARG_SRC, src_.get()});
    args_.push_back({DNNL_ARG_WEIGHTS, weights_.get()});
    args_.push_back({DNNL_ARG_BIAS, bias_.get()});
    args_.push_back({DNNL_ARG_DST, dst_.get()});
    args_.push_back({DNNL_ARG_SCRATCHPAD, scratchpad_.get()});
    if (scale_index_ >= 0)
      args_.push_back(
          {DNNL_ARG_ATTR_MULTIPLE_POST_OP(scale_index_) | DNNL_ARG_SRC_1, scale_.get()});
    if (shift_index_ >= 0)
      args_.push_back(
          {DNNL_ARG_ATTR_MULTIPLE_POST_OP(shift_index_) | DNNL_ARG_SRC_1, shift_.get()});
  }

  void run() noexcept override {
    omp_set_num_threads(threads_);
    const int pixels = h_ * w_;
    if (copy_src_) {
      int first = 0;
      for (int i = 0; i < sources_; ++i) {
        const QTensorView& v = src_views_[i];
        copy_channels(v.data, v.ld, dense_src_ + first, in_c_, pixels, v.c, threads_);
        first += v.c;
      }
    }
    if (copy_dst_ && accumulate_)
      copy_channels(dst_view_.data, dst_ld_, dense_dst_, out_c_, pixels, out_c_, threads_);
    // Status deliberately unchecked: every argument was validated when the primitive was made.
    (void)dnnl_primitive_execute(primitive_.get(), stream_.get(), static_cast<int>(args_.size()),
                                 args_.data());
    if (copy_dst_)
      copy_channels(dense_dst_, out_c_, dst_view_.data, dst_ld_, pixels, out_c_, threads_);
  }

  const char* implementation() const noexcept override { return impl_.c_str(); }

 private:
  static void validate(const QConvSpec& s, int h, int w, int dst_ld, int threads) {
    const std::size_t taps = static_cast<std::size_t>(s.kh) * s.kw;
    if (s.in_c <= 0 || s.out_c <= 0 || s.kh <= 0 || s.kw <= 0 || s.dilation <= 0 || s.pad < 0 ||
        h <= 0 || w <= 0 || dst_ld < s.out_c || threads <= 0 ||
        s.weight.size() != static_cast<std::size_t>(s.out_c) * s.in_c * taps ||
        static_cast<int>(s.weight_scale.size()) != s.out_c ||
        static_cast<int>(s.bias.size()) != s.out_c ||
        static_cast<int>(s.input_zero_point.size()) != s.in_c ||
        (!s.bn_scale.empty() && (static_cast<int>(s.bn_scale.size()) != s.out_c ||
                                 static_cast<int>(s.bn_shift.size()) != s.out_c)) ||
        (s.bn_scale.empty() && !s.bn_shift.empty()))
      throw std::invalid_argument("onednn qconv: inconsistent layer");
    if (s.kh + (s.kh - 1) * (s.dilation - 1) != 2 * s.pad + 1 ||
        s.kw + (s.kw - 1) * (s.dilation - 1) != 2 * s.pad + 1)
      throw std::invalid_argument("onednn qconv: output size must equal input size");
    for (int c = 1; c < s.in_c; ++c)
      if (s.input_zero_point[c] != s.input_zero_point[0])
        throw std::runtime_error(
            "onednn qconv: oneDNN supports one source zero point per tensor only, but the input "
            "channels of this layer have different zero points (input channel " +
            std::to_string(c) + ": " + std::to_string(s.input_zero_point[c]) +
            ", channel 0: " + std::to_string(s.input_zero_point[0]) + ")");
    for (int c = 0; c < s.out_c; ++c)
      if (!(std::isfinite(s.weight_scale[c]) && s.weight_scale[c] != 0.0f))
        throw std::invalid_argument("onednn qconv: weight scales must be finite and non-zero");
    if (!(s.output.scale > 0.0f) || !std::isfinite(s.output.scale) || s.output.zero_point < 0 ||
        s.output.zero_point > 255 ||
        (s.accumulate && (!(s.residual.scale > 0.0f) || !std::isfinite(s.residual.scale) ||
                          s.residual.zero_point < 0 || s.residual.zero_point > 255)))
      throw std::invalid_argument("onednn qconv: invalid activation quantization");
  }

  int in_c_, out_c_, h_, w_, dst_ld_, threads_;
  bool accumulate_;
  bool copy_src_ = false, copy_dst_ = false;
  std::size_t pad_bytes_ = 0, src_buf_bytes_ = 0, dst_buf_bytes_ = 0;
  dnnl::stream stream_;
  memory::desc dst_md_;
  dnnl::convolution_forward::primitive_desc pd_;
  dnnl::primitive primitive_;
  std::string impl_;
  memory weights_, bias_, scale_, shift_, src_, dst_, scratchpad_;
  std::vector<float> bias_data_, scale_data_, shift_data_;
  int scale_index_ = -1, shift_index_ = -1;
  QTensorView dst_view_;
  std::uint8_t* dense_src_ = nullptr;
  QTensorView src_views_[kMaxSources];
  int sources_ = 0;
  std::string impl_base_;
  std::uint8_t* dense_dst_ = nullptr;
  std::vector<dnnl_exec_arg_t> args_;
};

}  // namespace

std::unique_ptr<QConvKernel> make_onednn_qconv(const QConvSpec& spec, int h, int w, int dst_ld,
                                               int threads) {
  return std::make_unique<QConvOnednn>(spec, h, w, dst_ld, threads);
}

}  // namespace ldn::core::nn::detail
