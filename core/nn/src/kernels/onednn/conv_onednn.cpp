// oneDNN convolution: the primitive is created once for fixed tensors (NHWC views with the
// arena's strides), weights reordered to the primitive's preferred layout at start-up, the
// scratchpad user-managed (it lives in the arena), and the epilogue fused as post-ops:
// eltwise LeakyReLU -> binary mul (BN scale, per channel) -> binary add (BN shift) -> sum
// (residual, when the destination already holds the shortcut).
// run() goes through the C API with a prebuilt argument array: the C++ execute() takes an
// std::unordered_map, which would allocate every frame.

#include <omp.h>

#include <dnnl.hpp>
#include <stdexcept>
#include <string>
#include <vector>

#include "kernels/kernels.hpp"
#include "kernels/onednn/onednn_engine.hpp"

namespace ldn::core::nn::detail {

dnnl::engine& onednn_cpu_engine() {
  static dnnl::engine engine(dnnl::engine::kind::cpu, 0);
  return engine;
}

namespace {

using dnnl::memory;

memory::desc nhwc_view_desc(int c, int h, int w, int ld) {
  return memory::desc({1, c, h, w}, memory::data_type::f32,
                      memory::dims{static_cast<memory::dim>(h) * w * ld, 1,
                                   static_cast<memory::dim>(w) * ld, ld});
}

class ConvOnednn final : public ConvKernel {
 public:
  ConvOnednn(const ConvSpec& spec, int h, int w, int src_ld, int dst_ld, int threads)
      : spec_(spec), h_(h), w_(w), threads_(threads), stream_(onednn_cpu_engine()) {
    // oneDNN partitions the work of a primitive for the OpenMP thread count in force when the
    // primitive is created; setting it only before execution does not cap the threads used.
    omp_set_num_threads(threads_);
    auto& eng = onednn_cpu_engine();
    const int o = spec.out_c;
    src_md_ = nhwc_view_desc(spec.in_c, h, w, src_ld);
    dst_md_ = nhwc_view_desc(o, h, w, dst_ld);
    const memory::desc wei_any({o, spec.in_c, spec.kh, spec.kw}, memory::data_type::f32,
                               memory::format_tag::any);
    const memory::desc bias_md({o}, memory::data_type::f32, memory::format_tag::x);
    const memory::desc channel_md({1, o, 1, 1}, memory::data_type::f32, memory::format_tag::nchw);
    // Right padding equals left padding (PyTorch pads symmetrically); for the 2x2 dilation-2
    // layers this keeps the output size: H + 2 - 3 + 1 = H.
    const memory::dims pad = {spec.pad, spec.pad};
    dnnl::convolution_forward::desc desc(
        dnnl::prop_kind::forward_inference, dnnl::algorithm::convolution_direct, src_md_, wei_any,
        bias_md, dst_md_, {1, 1}, {spec.dilation - 1, spec.dilation - 1}, pad, pad);
    dnnl::post_ops ops;
    if (spec.leaky) ops.append_eltwise(1.0f, dnnl::algorithm::eltwise_relu, kLeakySlope, 0.0f);
    if (!spec.bn_scale.empty()) {
      scale_index_ = ops.len();
      ops.append_binary(dnnl::algorithm::binary_mul, channel_md);
      shift_index_ = ops.len();
      ops.append_binary(dnnl::algorithm::binary_add, channel_md);
    }
    if (spec.accumulate) ops.append_sum(1.0f);
    dnnl::primitive_attr attr;
    attr.set_post_ops(ops);
    attr.set_scratchpad_mode(dnnl::scratchpad_mode::user);
    try {
      pd_ = dnnl::convolution_forward::primitive_desc(desc, attr, eng);
    } catch (const dnnl::error& e) {
      throw std::runtime_error(std::string("oneDNN: no convolution for this layer: ") + e.what());
    }
    primitive_ = dnnl::convolution_forward(pd_);
    impl_ = pd_.impl_info_str();

    // Weights: OIHW user copy reordered once into the layout the primitive chose.
    std::vector<float> user(spec.weight.begin(), spec.weight.end());
    memory user_w(
        {{o, spec.in_c, spec.kh, spec.kw}, memory::data_type::f32, memory::format_tag::oihw}, eng,
        user.data());
    weights_ = memory(pd_.weights_desc(), eng);
    dnnl::reorder(user_w, weights_).execute(stream_, user_w, weights_);
    stream_.wait();
    bias_data_.assign(spec.bias.begin(), spec.bias.end());
    bias_ = memory(bias_md, eng, bias_data_.data());
    if (scale_index_ >= 0) {
      scale_data_.assign(spec.bn_scale.begin(), spec.bn_scale.end());
      shift_data_.assign(spec.bn_shift.begin(), spec.bn_shift.end());
      scale_ = memory(channel_md, eng, scale_data_.data());
      shift_ = memory(channel_md, eng, shift_data_.data());
    }
  }

  std::size_t scratch_bytes() const override { return pd_.scratchpad_desc().get_size(); }

  void bind(const TensorView& src, const TensorView& dst, std::byte* scratch) override {
    auto& eng = onednn_cpu_engine();
    src_ = memory(src_md_, eng, src.data);
    dst_ = memory(dst_md_, eng, dst.data);
    scratchpad_ = memory(pd_.scratchpad_desc(), eng, scratch_bytes() > 0 ? scratch : nullptr);
    args_.clear();
    args_.push_back({DNNL_ARG_SRC, src_.get()});
    args_.push_back({DNNL_ARG_WEIGHTS, weights_.get()});
    args_.push_back({DNNL_ARG_BIAS, bias_.get()});
    args_.push_back({DNNL_ARG_DST, dst_.get()});
    args_.push_back({DNNL_ARG_SCRATCHPAD, scratchpad_.get()});
    if (scale_index_ >= 0) {
      args_.push_back(
          {DNNL_ARG_ATTR_MULTIPLE_POST_OP(scale_index_) | DNNL_ARG_SRC_1, scale_.get()});
      args_.push_back(
          {DNNL_ARG_ATTR_MULTIPLE_POST_OP(shift_index_) | DNNL_ARG_SRC_1, shift_.get()});
    }
  }

  void run() noexcept override {
    omp_set_num_threads(threads_);
    // Status deliberately unchecked: every argument was validated when the primitive was made.
    (void)dnnl_primitive_execute(primitive_.get(), stream_.get(), static_cast<int>(args_.size()),
                                 args_.data());
  }

  const char* implementation() const noexcept override { return impl_.c_str(); }

 private:
  ConvSpec spec_;
  int h_, w_, threads_;
  dnnl::stream stream_;
  memory::desc src_md_, dst_md_;
  dnnl::convolution_forward::primitive_desc pd_;
  dnnl::primitive primitive_;
  std::string impl_;
  memory weights_, bias_, scale_, shift_, src_, dst_, scratchpad_;
  std::vector<float> bias_data_, scale_data_, shift_data_;
  int scale_index_ = -1, shift_index_ = -1;
  std::vector<dnnl_exec_arg_t> args_;
};

}  // namespace

std::unique_ptr<ConvKernel> make_onednn_conv(const ConvSpec& spec, int h, int w, int src_ld,
                                             int dst_ld, int threads) {
  return std::make_unique<ConvOnednn>(spec, h, w, src_ld, dst_ld, threads);
}

}  // namespace ldn::core::nn::detail
