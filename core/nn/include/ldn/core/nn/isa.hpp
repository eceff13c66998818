#pragma once
/// @file isa.hpp
/// @brief Which instruction set the project's own kernels run on, chosen at run time.
///
/// The whole project is compiled for the baseline ISA of its target (x86-64, AArch64); only the
/// per-ISA kernels are compiled for more, each in its own translation unit, and the engine
/// picks them when the CPU it runs on has the instructions. A limit (`LDN_ISA` environment
/// variable, the CLI's `--isa`, or set_isa_limit()) caps the choice, so tests and benchmarks
/// can run a lower ISA's kernels on a machine that has a higher one.

#include <cstdint>
#include <optional>
#include <string>
#include <string_view>

namespace ldn::core::nn {

/// Kernel instruction sets: kPortable, then one chain per architecture, each in increasing
/// order. A limit caps the chain: the kernels run on the highest entry at or below it that the
/// CPU has. A CPU need not have every entry below its highest one (AVX-512 CPUs before Sapphire
/// Rapids and Zen 5 have no AVX-VNNI): a limit of kAvx2Vnni there runs the AVX2 kernels. Chains
/// do not include each other: a limit naming another architecture's ISA leaves only the
/// portable kernels.
enum class Isa : std::uint8_t {
  kPortable = 0,  ///< plain C++ (and Eigen at the baseline ISA): every CPU
  // x86-64
  kAvx2 = 1,        ///< AVX2 + FMA (Haswell and later)
  kAvx2Vnni = 2,    ///< AVX2 + FMA + AVX-VNNI (int8 dot products on ymm; Alder Lake, Zen 5)
  kAvx512 = 3,      ///< AVX-512F + FMA
  kAvx512Vnni = 4,  ///< AVX-512F/BW/VL + VNNI (int8 dot products on zmm)
  // AArch64
  kNeon = 5,     ///< Advanced SIMD (every AArch64 CPU): the float kernels
  kNeonDot = 6,  ///< Advanced SIMD + the dot-product extension (SDOT/UDOT, Armv8.2-A+)
};

/// "portable", "avx2", "avx2-vnni", "avx512", "avx512-vnni", "neon", "neon-dot".
[[nodiscard]] const char* to_string(Isa isa) noexcept;
/// The names of to_string(); empty for anything else.
[[nodiscard]] std::optional<Isa> isa_from_name(std::string_view name) noexcept;
/// Every accepted name, comma-separated (for help texts and errors).
[[nodiscard]] std::string isa_names();

/// The highest ISA this CPU supports (detected once).
[[nodiscard]] Isa cpu_isa() noexcept;
/// Whether this CPU has the instructions of `isa` (kPortable: always).
[[nodiscard]] bool cpu_supports(Isa isa) noexcept;
/// The cap in force: set_isa_limit()'s, else `LDN_ISA`'s, else the highest of the build's
/// architecture.
[[nodiscard]] Isa isa_limit() noexcept;
/// What the kernels may use: the highest ISA at or below isa_limit() that the CPU supports
/// (kPortable when the limit names another architecture). Kernels are picked when
/// an engine is created; changing the limit later does not change a running engine.
[[nodiscard]] Isa selected_isa() noexcept;
/// Caps the kernels' ISA for engines created from now on (thread-safe).
void set_isa_limit(Isa limit) noexcept;
/// Why `LDN_ISA` cannot be used (an unknown name), or nothing when it is unset or valid. An
/// invalid value imposes no limit; programs should report this at start-up.
[[nodiscard]] std::optional<std::string> isa_environment_error();

}  // namespace ldn::core::nn
