// Which per-ISA kernels this CPU can run, asked of the CPU at run time. The answer protects
// the kernels only where this file and its callers are compiled for the baseline ISA: with
// LDN_NATIVE (-march=native) the compiler may use the build machine's instructions anywhere.

#include "kernels/kernels.hpp"

namespace ldn::core::nn::detail {

bool avx512_available() noexcept {
#if defined(__x86_64__) && defined(__GNUC__)
  static const bool available = __builtin_cpu_supports("avx512f") && __builtin_cpu_supports("fma");
  return available;
#else
  return false;
#endif
}

bool vnni_available() noexcept {
#if defined(__x86_64__) && defined(__GNUC__)
  static const bool available = avx512_available() && __builtin_cpu_supports("avx512bw") &&
                                __builtin_cpu_supports("avx512vl") &&
                                __builtin_cpu_supports("avx512vnni");
  return available;
#else
  return false;
#endif
}

}  // namespace ldn::core::nn::detail
