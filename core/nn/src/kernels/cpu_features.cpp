// Which per-ISA kernels this CPU can run, and the limit tests and benchmarks put on them.
// Compiled for the baseline ISA like everything outside the per-ISA kernel files, so it runs on
// every CPU the build supports.

#include <atomic>
#include <cstdlib>
#include <string>

#if defined(__aarch64__) && defined(__linux__)
#include <asm/hwcap.h>
#include <sys/auxv.h>
#endif

#include "kernels/kernels.hpp"
#include "ldn/core/nn/isa.hpp"

namespace ldn::core::nn {
namespace {

constexpr Isa kAllIsas[] = {Isa::kPortable,   Isa::kAvx2, Isa::kAvx512,
                            Isa::kAvx512Vnni, Isa::kNeon, Isa::kNeonDot};
#if defined(__aarch64__)
constexpr Isa kHighestIsa = Isa::kNeonDot;
#else
constexpr Isa kHighestIsa = Isa::kAvx512Vnni;
#endif

// The chain an ISA belongs to (isa.hpp): 0 portable, 1 x86-64, 2 AArch64.
constexpr int architecture_of(Isa isa) noexcept {
  const auto value = static_cast<std::uint8_t>(isa);
  return value == 0 ? 0 : value <= static_cast<std::uint8_t>(Isa::kAvx512Vnni) ? 1 : 2;
}

Isa detect_cpu_isa() noexcept {
#if defined(__x86_64__) && defined(__GNUC__)
  __builtin_cpu_init();
  const bool avx2 = __builtin_cpu_supports("avx2") && __builtin_cpu_supports("fma");
  const bool avx512 = avx2 && __builtin_cpu_supports("avx512f");
  const bool vnni = avx512 && __builtin_cpu_supports("avx512bw") &&
                    __builtin_cpu_supports("avx512vl") && __builtin_cpu_supports("avx512vnni");
  if (vnni) return Isa::kAvx512Vnni;
  if (avx512) return Isa::kAvx512;
  if (avx2) return Isa::kAvx2;
#endif
#if defined(__aarch64__) && defined(__linux__)
  const unsigned long hwcap = getauxval(AT_HWCAP);
  if ((hwcap & HWCAP_ASIMD) && (hwcap & HWCAP_ASIMDDP)) return Isa::kNeonDot;
  if (hwcap & HWCAP_ASIMD) return Isa::kNeon;
#endif
  return Isa::kPortable;
}

// The environment's limit, read once: the limit is a property of the process, like its CPU.
std::optional<Isa> environment_limit() noexcept {
  static const std::optional<Isa> limit = [] {
    const char* text = std::getenv("LDN_ISA");
    return text ? isa_from_name(text) : std::nullopt;
  }();
  return limit;
}

// -1: no explicit limit (fall back to the environment's).
std::atomic<int> explicit_limit{-1};

}  // namespace

const char* to_string(Isa isa) noexcept {
  switch (isa) {
    case Isa::kPortable: return "portable";
    case Isa::kAvx2: return "avx2";
    case Isa::kAvx512: return "avx512";
    case Isa::kAvx512Vnni: return "avx512-vnni";
    case Isa::kNeon: return "neon";
    case Isa::kNeonDot: return "neon-dot";
  }
  return "?";
}

std::optional<Isa> isa_from_name(std::string_view name) noexcept {
  for (const Isa isa : kAllIsas)
    if (name == to_string(isa)) return isa;
  return std::nullopt;
}

std::string isa_names() {
  std::string names;
  for (const Isa isa : kAllIsas) names += (names.empty() ? "" : ", ") + std::string(to_string(isa));
  return names;
}

Isa cpu_isa() noexcept {
  static const Isa isa = detect_cpu_isa();
  return isa;
}

Isa isa_limit() noexcept {
  const int limit = explicit_limit.load(std::memory_order_relaxed);
  if (limit >= 0) return static_cast<Isa>(limit);
  return environment_limit().value_or(kHighestIsa);
}

Isa selected_isa() noexcept {
  const Isa cpu = cpu_isa(), limit = isa_limit();
  if (architecture_of(cpu) != architecture_of(limit)) return Isa::kPortable;
  return static_cast<std::uint8_t>(cpu) < static_cast<std::uint8_t>(limit) ? cpu : limit;
}

void set_isa_limit(Isa limit) noexcept {
  explicit_limit.store(static_cast<int>(limit), std::memory_order_relaxed);
}

std::optional<std::string> isa_environment_error() {
  const char* text = std::getenv("LDN_ISA");
  if (text == nullptr || isa_from_name(text)) return std::nullopt;
  std::string shown(text);
  if (shown.size() > 40) shown = shown.substr(0, 40) + "...";
  return "LDN_ISA='" + shown + "' is not an instruction set (one of: " + isa_names() + ")";
}

namespace detail {

bool avx2_available() noexcept {
  const Isa isa = selected_isa();  // the x86-64 chain only: the NEON values are higher numbers
  return isa == Isa::kAvx2 || isa == Isa::kAvx512 || isa == Isa::kAvx512Vnni;
}

bool avx512_available() noexcept {
  const Isa isa = selected_isa();
  return isa == Isa::kAvx512 || isa == Isa::kAvx512Vnni;
}

bool vnni_available() noexcept { return selected_isa() == Isa::kAvx512Vnni; }

bool neon_available() noexcept {
  const Isa isa = selected_isa();
  return isa == Isa::kNeon || isa == Isa::kNeonDot;
}

bool neon_dot_available() noexcept { return selected_isa() == Isa::kNeonDot; }

}  // namespace detail
}  // namespace ldn::core::nn
