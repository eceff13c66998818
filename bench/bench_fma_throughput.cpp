// Multiply-add throughput of one core on 512-bit and 256-bit vectors, in the register-tile
// shape of the direct convolutions (direct_conv.hpp): per step, V weight vectors loaded and P
// input values broadcast, P x V FMAs into P x V accumulators, the operands in L1. It says how
// far apart the AVX-512 and AVX2 kernels can be on this CPU at best: a CPU with full-width
// AVX-512 units does twice the multiply-adds per zmm instruction at the ymm rate, one that
// splits zmm into two halves does not. Counter: multiply-adds (lanes) per second.

#include <benchmark/benchmark.h>

#include <cstddef>

#if defined(__x86_64__) && defined(__GNUC__) && !defined(__clang__)
#include <immintrin.h>

namespace {

alignas(64) float g_weights[64][64];
alignas(64) float g_inputs[64][16];
alignas(64) float g_out[16][64];

template <int P, int V>
__attribute__((target("avx512f,fma"), noinline)) void tile_zmm() noexcept {
  __m512 acc[P][V];
#pragma GCC unroll 8
  for (int p = 0; p < P; ++p)
#pragma GCC unroll 8
    for (int v = 0; v < V; ++v) acc[p][v] = _mm512_setzero_ps();
  for (int j = 0; j < 64; ++j) {
    __m512 w[V];
#pragma GCC unroll 8
    for (int v = 0; v < V; ++v) w[v] = _mm512_load_ps(g_weights[j] + 16 * v);
#pragma GCC unroll 8
    for (int p = 0; p < P; ++p) {
      const __m512 b = _mm512_set1_ps(g_inputs[j][p]);
#pragma GCC unroll 8
      for (int v = 0; v < V; ++v) acc[p][v] = _mm512_fmadd_ps(b, w[v], acc[p][v]);
    }
  }
#pragma GCC unroll 8
  for (int p = 0; p < P; ++p)
#pragma GCC unroll 8
    for (int v = 0; v < V; ++v) _mm512_store_ps(g_out[p] + 16 * v, acc[p][v]);
}

template <int P, int V>
__attribute__((target("avx2,fma"), noinline)) void tile_ymm() noexcept {
  __m256 acc[P][V];
#pragma GCC unroll 8
  for (int p = 0; p < P; ++p)
#pragma GCC unroll 8
    for (int v = 0; v < V; ++v) acc[p][v] = _mm256_setzero_ps();
  for (int j = 0; j < 64; ++j) {
    __m256 w[V];
#pragma GCC unroll 8
    for (int v = 0; v < V; ++v) w[v] = _mm256_load_ps(g_weights[j] + 8 * v);
#pragma GCC unroll 8
    for (int p = 0; p < P; ++p) {
      const __m256 b = _mm256_broadcast_ss(&g_inputs[j][p]);
#pragma GCC unroll 8
      for (int v = 0; v < V; ++v) acc[p][v] = _mm256_fmadd_ps(b, w[v], acc[p][v]);
    }
  }
#pragma GCC unroll 8
  for (int p = 0; p < P; ++p)
#pragma GCC unroll 8
    for (int v = 0; v < V; ++v) _mm256_store_ps(g_out[p] + 8 * v, acc[p][v]);
}

template <void (*Tile)() noexcept>
void run(benchmark::State& state, bool supported, int lanes, int fmas_per_call) {
  if (!supported) {
    state.SkipWithError("this CPU lacks the instruction set");
    return;
  }
  for (auto _ : state) {
    Tile();
    benchmark::ClobberMemory();
  }
  state.counters["lane_fma_per_s"] = benchmark::Counter(
      static_cast<double>(state.iterations()) * fmas_per_call * lanes, benchmark::Counter::kIsRate);
}

// The tiles of conv_avx512.cpp (P = 6 pixels x V = 4 vectors) and conv_avx2.cpp (6 x 2), and
// a second shape of each.
bool has_avx512() { return __builtin_cpu_supports("avx512f") && __builtin_cpu_supports("fma"); }
bool has_avx2() { return __builtin_cpu_supports("avx2") && __builtin_cpu_supports("fma"); }
void zmm_6x4(benchmark::State& s) { run<tile_zmm<6, 4>>(s, has_avx512(), 16, 64 * 24); }
void zmm_4x2(benchmark::State& s) { run<tile_zmm<4, 2>>(s, has_avx512(), 16, 64 * 8); }
void ymm_6x2(benchmark::State& s) { run<tile_ymm<6, 2>>(s, has_avx2(), 8, 64 * 12); }
void ymm_4x3(benchmark::State& s) { run<tile_ymm<4, 3>>(s, has_avx2(), 8, 64 * 12); }
BENCHMARK(zmm_6x4);
BENCHMARK(zmm_4x2);
BENCHMARK(ymm_6x2);
BENCHMARK(ymm_4x3);

}  // namespace

#endif

BENCHMARK_MAIN();
