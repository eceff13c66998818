#pragma once
/// @file float_mode.hpp
/// @brief The thread's floating-point control word, and a scope in which subnormal floats are
/// flushed to zero.
///
/// A trained network can hold subnormal parameters (channels that weight decay drove towards
/// zero: the shipped HDL-64E model has about 2 600 of them, all in resBlock_pre), and products
/// with them are subnormal too. Arithmetic on subnormals is slow on many cores (measured here:
/// the int8 engine 8 % faster with them flushed, 89 -> 82 ms per 64 x 2048 frame on Zen 5),
/// and a value below 1.2e-38 changes no output the network makes: every stage ends in a
/// softmax, a quantization step or a threshold far above it. Engine::run() therefore runs
/// inside FlushSubnormals, and ThreadPool::parallel_for() gives its workers the caller's mode,
/// so every thread of one run computes alike (the int8 kernels stay bit-exact with the
/// portable oracle under any mode both run in).

#include <cstdint>

namespace ldn::core::nn {

#if defined(__x86_64__)
/// MXCSR's sticky exception flags (bits 0-5): state, not mode.
inline constexpr unsigned kMxcsrFlags = 0x3Fu;
#endif

/// The calling thread's floating-point control bits (MXCSR less its exception flags on
/// x86-64, FPCR on AArch64; 0 elsewhere).
[[nodiscard]] inline std::uint64_t float_mode() noexcept {
#if defined(__x86_64__) && defined(__GNUC__)
  return __builtin_ia32_stmxcsr() & ~kMxcsrFlags;
#elif defined(__aarch64__) && defined(__GNUC__)
  std::uint64_t fpcr = 0;
  __asm__ volatile("mrs %0, fpcr" : "=r"(fpcr));
  return fpcr;
#else
  return 0;
#endif
}

/// Sets the calling thread's control bits to ones float_mode() returned (x86-64: the exception
/// flags stay as they are).
inline void set_float_mode(std::uint64_t mode) noexcept {
#if defined(__x86_64__) && defined(__GNUC__)
  __builtin_ia32_ldmxcsr((__builtin_ia32_stmxcsr() & kMxcsrFlags) |
                         (static_cast<unsigned>(mode) & ~kMxcsrFlags));
#elif defined(__aarch64__) && defined(__GNUC__)
  __asm__ volatile("msr fpcr, %0" : : "r"(mode));
#else
  (void)mode;
#endif
}

/// `mode` with subnormal results flushed to zero and, where the ISA separates the two,
/// subnormal inputs read as zero (x86-64: FTZ and DAZ; AArch64: FZ, which does both).
[[nodiscard]] constexpr std::uint64_t with_subnormals_flushed(std::uint64_t mode) noexcept {
#if defined(__x86_64__)
  return mode | (1u << 15) | (1u << 6);
#elif defined(__aarch64__)
  return mode | (1u << 24);
#else
  return mode;
#endif
}

/// Flushes subnormals on the calling thread for its lifetime, then restores the thread's mode.
class FlushSubnormals {
 public:
  FlushSubnormals() noexcept : saved_(float_mode()) {
    set_float_mode(with_subnormals_flushed(saved_));
  }
  ~FlushSubnormals() { set_float_mode(saved_); }
  FlushSubnormals(const FlushSubnormals&) = delete;
  FlushSubnormals& operator=(const FlushSubnormals&) = delete;

 private:
  std::uint64_t saved_;
};

}  // namespace ldn::core::nn
