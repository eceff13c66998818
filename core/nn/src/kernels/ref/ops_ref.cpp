// Small NHWC element-wise and resampling ops. Channel loops are innermost and contiguous so
// the compiler vectorises them.

#include <algorithm>
#include <cstdint>

#include "kernels/kernels.hpp"

namespace ldn::core::nn::detail {

void avg_pool_rows(const TensorView& src, const TensorView& dst, int row_begin,
                   int row_end) noexcept {
  const int c = src.c;
  for (int oy = row_begin; oy < row_end; ++oy) {
    for (int ox = 0; ox < dst.w; ++ox) {
      float* d = dst.at(oy, ox);
      std::fill(d, d + c, 0.0f);
      for (int a = -1; a <= 1; ++a) {
        const int iy = 2 * oy + a;
        if (iy < 0 || iy >= src.h) continue;
        for (int b = -1; b <= 1; ++b) {
          const int ix = 2 * ox + b;
          if (ix < 0 || ix >= src.w) continue;
          const float* s = src.at(iy, ix);
          for (int ch = 0; ch < c; ++ch) d[ch] += s[ch];
        }
      }
      // PyTorch divides the window sum by the divisor (not a multiply by 1/9).
      for (int ch = 0; ch < c; ++ch) d[ch] /= 9.0f;
    }
  }
}

namespace {

template <class T>
void shuffle_rows(const BasicTensorView<T>& src, const BasicTensorView<T>& dst, int row_begin,
                  int row_end) noexcept {
  const int c = dst.c;
  for (int y = row_begin; y < row_end; ++y) {
    for (int x = 0; x < src.w; ++x) {
      const T* s = src.at(y, x);
      for (int a = 0; a < 2; ++a)
        for (int b = 0; b < 2; ++b) {
          T* d = dst.at(2 * y + a, 2 * x + b);
          for (int ch = 0; ch < c; ++ch) d[ch] = s[4 * ch + 2 * a + b];
        }
    }
  }
}

}  // namespace

void pixel_shuffle_rows(const TensorView& src, const TensorView& dst, int row_begin,
                        int row_end) noexcept {
  shuffle_rows(src, dst, row_begin, row_end);
}

void pixel_shuffle_rows(const QTensorView& src, const QTensorView& dst, int row_begin,
                        int row_end) noexcept {
  shuffle_rows(src, dst, row_begin, row_end);
}

namespace {

// The u8 loops below take restrict-qualified locals: a store through an uint8_t pointer may
// alias anything (it is a character type), and without them the compiler reloads every
// operand after each store and does not vectorise.
void quantize_span(const float* __restrict s, std::uint8_t* __restrict d, int n, float inv,
                   int zero_point) noexcept {
  for (int ch = 0; ch < n; ++ch) d[ch] = quantize_value(s[ch], inv, zero_point);
}

void add_span(std::uint16_t* __restrict sum, const std::uint8_t* __restrict s, int n) noexcept {
  for (int ch = 0; ch < n; ++ch) sum[ch] = static_cast<std::uint16_t>(sum[ch] + s[ch]);
}

}  // namespace

void avg_pool_rows(const QTensorView& src, const QTensorView& dst, int zero_point, int row_begin,
                   int row_end) noexcept {
  // Nine taps of at most 255, padding included, stay below 2^16: the sums are 16-bit lanes and
  // the rounded division is average_of_nine()'s multiply-high, so both loops vectorise (with
  // int32 sums and a division they did not).
  const int c = src.c, src_h = src.h, src_w = src.w, dst_w = dst.w;
  std::uint16_t sum[512];  // channels of one pixel; the network's widest pooled tensor has 64
  for (int oy = row_begin; oy < row_end; ++oy) {
    for (int ox = 0; ox < dst_w; ++ox) {
      int inside = 0;
      std::fill(sum, sum + c, 0);
      for (int a = -1; a <= 1; ++a) {
        const int iy = 2 * oy + a;
        if (iy < 0 || iy >= src_h) continue;
        for (int b = -1; b <= 1; ++b) {
          const int ix = 2 * ox + b;
          if (ix < 0 || ix >= src_w) continue;
          ++inside;
          add_span(sum, src.at(iy, ix), c);
        }
      }
      const auto padding = static_cast<std::uint16_t>((9 - inside) * zero_point);
      std::uint8_t* __restrict d = dst.at(oy, ox);
      for (int ch = 0; ch < c; ++ch)
        d[ch] = average_of_nine(static_cast<std::uint16_t>(sum[ch] + padding));
    }
  }
}

void quantize_rows_ref(const TensorView& src, const QTensorView& dst, ActivationQuant q,
                       int row_begin, int row_end) noexcept {
  const float inv = 1.0f / q.scale;
  const int w = src.w, c = src.c;
  for (int y = row_begin; y < row_end; ++y)
    for (int x = 0; x < w; ++x) quantize_span(src.at(y, x), dst.at(y, x), c, inv, q.zero_point);
}

// Without -ffinite-math-only GCC keeps the clamps of quantize_value as branches and does not
// vectorise the loop above: the ISA kernels do it by hand.
void quantize_rows(const TensorView& src, const QTensorView& dst, ActivationQuant q, int row_begin,
                   int row_end) noexcept {
  if (avx2_available())
    quantize_rows_avx2(src, dst, q, row_begin, row_end);
  else if (neon_available())
    quantize_rows_neon(src, dst, q, row_begin, row_end);
  else
    quantize_rows_ref(src, dst, q, row_begin, row_end);
}

void dequantize_rows(const QTensorView& src, const TensorView& dst, ActivationQuant q,
                     int row_begin, int row_end) noexcept {
  const int w = src.w, c = src.c, zero_point = q.zero_point;
  const float scale = q.scale;
  for (int y = row_begin; y < row_end; ++y)
    for (int x = 0; x < w; ++x) {
      const std::uint8_t* __restrict s = src.at(y, x);
      float* __restrict d = dst.at(y, x);
      for (int ch = 0; ch < c; ++ch)
        d[ch] = static_cast<float>(static_cast<int>(s[ch]) - zero_point) * scale;
    }
}

}  // namespace ldn::core::nn::detail
