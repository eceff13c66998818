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

constexpr Isa kAllIsas[] = {Isa::kPortable,   Isa::kAvx2, Isa::kAvx2Vnni, Isa::kAvx512,
                            Isa::kAvx512Vnni, Isa::kNeon, Isa::kNeonDot};
#if defined(__aarch64__)
constexpr Isa kHighestIsa = Isa::kNeonDot;
#else
constexpr Isa kHighestIsa = Isa::kAvx512Vnni;
#endif

constexpr std::uint32_t bit(Isa isa) noexcept { return 1u << static_cast<std::uint8_t>(isa); }

// The chain an ISA belongs to (isa.hpp): 0 portable, 1 x86-64, 2 AArch64.
constexpr int architecture_of(Isa isa) noexcept {
  const auto value = static_cast<std::uint8_t>(isa);
  return value == 0 ? 0 : value <= static_cast<std::uint8_t>(Isa::kAvx512Vnni) ? 1 : 2;
}

// One bit per ISA whose instructions this CPU has (kPortable always).
std::uint32_t detect_cpu_isas() noexcept {
  std::uint32_t isas = bit(Isa::kPortable);
#if defined(__x86_64__) && defined(__GNUC__)
  __builtin_cpu_init();
  const bool avx2 = __builtin_cpu_supports("avx2") && __builtin_cpu_supports("fma");
  const bool avx512 = avx2 && __builtin_cpu_supports("avx512f");
  if (avx2) isas |= bit(Isa::kAvx2);
#if !defined(__clang__)
  // GCC's name of the CPUID bit of AVX-VNNI (leaf 7, sub-leaf 1, EAX bit 4).
  if (avx2 && __builtin_cpu_supports("avxvnni")) isas |= bit(Isa::kAvx2Vnni);
#endif
  if (avx512) isas |= bit(Isa::kAvx512);
  if (avx512 && __builtin_cpu_supports("avx512bw") && __builtin_cpu_supports("avx512vl") &&
      __builtin_cpu_supports("avx512vnni"))
    isas |= bit(Isa::kAvx512Vnni);
#endif
#if defined(__aarch64__) && defined(__linux__)
  const unsigned long hwcap = getauxval(AT_HWCAP);
  if (hwcap & HWCAP_ASIMD) isas |= bit(Isa::kNeon);
  if ((hwcap & HWCAP_ASIMD) && (hwcap & HWCAP_ASIMDDP)) isas |= bit(Isa::kNeonDot);
#endif
  return isas;
}

std::uint32_t cpu_isas() noexcept {
  static const std::uint32_t isas = detect_cpu_isas();
  return isas;
}

// The highest ISA of `limit`'s chain, at or below it, in `isas`.
Isa highest_at_or_below(Isa limit, std::uint32_t isas) noexcept {
  for (int value = static_cast<std::uint8_t>(limit); value > 0; --value) {
    const auto isa = static_cast<Isa>(value);
    if (architecture_of(isa) != architecture_of(limit)) break;
    if ((isas & bit(isa)) != 0) return isa;
  }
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
    case Isa::kAvx2Vnni: return "avx2-vnni";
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
  static const Isa isa = highest_at_or_below(kHighestIsa, cpu_isas());
  return isa;
}

bool cpu_supports(Isa isa) noexcept { return (cpu_isas() & bit(isa)) != 0; }

Isa isa_limit() noexcept {
  const int limit = explicit_limit.load(std::memory_order_relaxed);
  if (limit >= 0) return static_cast<Isa>(limit);
  return environment_limit().value_or(kHighestIsa);
}

Isa selected_isa() noexcept { return highest_at_or_below(isa_limit(), cpu_isas()); }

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

bool isa_allowed(Isa isa) noexcept {
  const Isa selected = selected_isa();
  return cpu_supports(isa) && architecture_of(isa) == architecture_of(selected) &&
         static_cast<std::uint8_t>(isa) <= static_cast<std::uint8_t>(selected);
}

bool avx2_available() noexcept { return isa_allowed(Isa::kAvx2); }
bool avx2_vnni_available() noexcept { return isa_allowed(Isa::kAvx2Vnni); }
bool avx512_available() noexcept { return isa_allowed(Isa::kAvx512); }
bool vnni_available() noexcept { return isa_allowed(Isa::kAvx512Vnni); }
bool neon_available() noexcept { return isa_allowed(Isa::kNeon); }
bool neon_dot_available() noexcept { return isa_allowed(Isa::kNeonDot); }

}  // namespace detail
}  // namespace ldn::core::nn
