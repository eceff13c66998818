// Portable convolution: per (row, column chunk) im2col into thread-private scratch, one Eigen
// GEMM, then the fused epilogue (bias, LeakyReLU, BatchNorm, residual add) while writing the
// NHWC destination. This is also the oracle for the oneDNN kernels.

// Eigen's GEMM packs its blocks on the stack below this limit and on the heap above it; the
// column chunk below keeps every block under it, so run() never allocates.
#define EIGEN_STACK_ALLOCATION_LIMIT (2 * 1024 * 1024)
#include <Eigen/Core>
#include <algorithm>
#include <cstring>
#include <stdexcept>
#include <vector>

#include "kernels/kernels.hpp"

namespace ldn::core::nn::detail {
namespace {

// Output pixels per GEMM: small enough that im2col rows stay in L2 and Eigen's packing fits the
// stack limit, large enough for an efficient GEMM.
constexpr int kChunk = 128;

using MatMap = Eigen::Map<Eigen::MatrixXf, Eigen::Aligned16>;
using ConstMat = Eigen::Map<const Eigen::MatrixXf>;
using ConstStrided = Eigen::Map<const Eigen::MatrixXf, 0, Eigen::OuterStride<>>;

class ConvRef final : public ConvKernel {
 public:
  ConvRef(const ConvSpec& spec, int h, int w, ThreadPool& pool)
      : spec_(spec), h_(h), w_(w), pool_(pool) {
    k_ = spec.kh * spec.kw * spec.in_c;
    const int o = spec.out_c;
    // Wm (O x K), column-major, K index = (ky * kw + kx) * in_c + i, matching the im2col order.
    packed_.resize(static_cast<std::size_t>(o) * k_);
    for (int oc = 0; oc < o; ++oc)
      for (int i = 0; i < spec.in_c; ++i)
        for (int ky = 0; ky < spec.kh; ++ky)
          for (int kx = 0; kx < spec.kw; ++kx) {
            const int k = (ky * spec.kw + kx) * spec.in_c + i;
            packed_[static_cast<std::size_t>(k) * o + oc] =
                spec.weight[((static_cast<std::size_t>(oc) * spec.in_c + i) * spec.kh + ky) *
                                spec.kw +
                            kx];
          }
    bias_.assign(spec.bias.begin(), spec.bias.end());
    has_bn_ = !spec.bn_scale.empty();
    scale_.assign(o, 1.0f);
    shift_.assign(o, 0.0f);
    if (has_bn_) {
      std::copy(spec.bn_scale.begin(), spec.bn_scale.end(), scale_.begin());
      std::copy(spec.bn_shift.begin(), spec.bn_shift.end(), shift_.begin());
    }
    pointwise_ = spec.kh == 1 && spec.kw == 1 && spec.pad == 0;
    chunks_per_row_ = (w_ + kChunk - 1) / kChunk;
  }

  std::size_t per_thread_floats() const {
    const std::size_t col = pointwise_ ? 0 : static_cast<std::size_t>(k_) * kChunk;
    return col + static_cast<std::size_t>(spec_.out_c) * kChunk + 16;
  }
  std::size_t scratch_bytes() const override {
    return per_thread_floats() * sizeof(float) * static_cast<std::size_t>(pool_.threads());
  }

  void bind(const TensorView& src, const TensorView& dst, std::byte* scratch) override {
    if (src.c != spec_.in_c || dst.c != spec_.out_c || src.h != h_ || src.w != w_ || dst.h != h_ ||
        dst.w != w_)
      throw std::invalid_argument("conv: tensor views do not match the layer");
    src_ = src;
    dst_ = dst;
    scratch_ = reinterpret_cast<float*>(scratch);
  }

  void run() noexcept override {
    pool_.parallel_for(h_ * chunks_per_row_, [this](int begin, int end, int thread) noexcept {
      float* scratch = scratch_ + per_thread_floats() * static_cast<std::size_t>(thread);
      for (int item = begin; item < end; ++item)
        run_chunk(item / chunks_per_row_, (item % chunks_per_row_) * kChunk, scratch);
    });
  }

  const char* implementation() const noexcept override { return "ref:im2col+eigen"; }

 private:
  void run_chunk(int y, int x0, float* scratch) const noexcept {
    const int n = std::min(kChunk, w_ - x0);
    const int o = spec_.out_c;
    const int in_c = spec_.in_c;
    float* result = scratch + (pointwise_ ? 0 : static_cast<std::size_t>(k_) * kChunk);
    MatMap out(result, o, n);
    if (pointwise_) {
      ConstStrided in(src_.at(y, x0), in_c, n, Eigen::OuterStride<>(src_.ld));
      out.noalias() = ConstMat(packed_.data(), o, k_) * in;
    } else {
      float* col = scratch;
      for (int x = 0; x < n; ++x) {
        float* dst = col + static_cast<std::size_t>(x) * k_;
        for (int ky = 0; ky < spec_.kh; ++ky) {
          const int iy = y - spec_.pad + ky * spec_.dilation;
          for (int kx = 0; kx < spec_.kw; ++kx) {
            const int ix = x0 + x - spec_.pad + kx * spec_.dilation;
            float* d = dst + (ky * spec_.kw + kx) * in_c;
            if (iy < 0 || iy >= h_ || ix < 0 || ix >= w_) {
              std::memset(d, 0, sizeof(float) * in_c);
            } else {
              std::memcpy(d, src_.at(iy, ix), sizeof(float) * in_c);
            }
          }
        }
      }
      out.noalias() = ConstMat(packed_.data(), o, k_) * ConstMat(col, k_, n);
    }
    const float* bias = bias_.data();
    const float* scale = scale_.data();
    const float* shift = shift_.data();
    const bool leaky = spec_.leaky;
    const bool acc = spec_.accumulate;
    for (int x = 0; x < n; ++x) {
      const float* r = result + static_cast<std::size_t>(x) * o;
      float* d = dst_.at(y, x0 + x);
      for (int c = 0; c < o; ++c) {
        float v = r[c] + bias[c];
        if (leaky) v = v > 0.0f ? v : v * kLeakySlope;
        v = v * scale[c] + shift[c];
        d[c] = acc ? d[c] + v : v;
      }
    }
  }

  ConvSpec spec_;
  int h_, w_, k_ = 0;
  ThreadPool& pool_;
  std::vector<float> packed_, bias_, scale_, shift_;
  bool has_bn_ = false, pointwise_ = false;
  int chunks_per_row_ = 1;
  TensorView src_, dst_;
  float* scratch_ = nullptr;
};

}  // namespace

std::unique_ptr<ConvKernel> make_ref_conv(const ConvSpec& spec, int h, int w, ThreadPool& pool) {
  return std::make_unique<ConvRef>(spec, h, w, pool);
}

}  // namespace ldn::core::nn::detail
