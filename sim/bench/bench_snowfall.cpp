// Cost of adding snow to one scan: 64 x 2048 (HDL-64E, SnowyKITTI grid) and the other sensor
// grids, for a light, a medium and a heavy snowfall, and the clustered snow (default clouds).
// Pools and clean scans are built once, outside the timed region; each iteration snows a fresh
// copy of the clean scan.
//
// Report the median: bench_snowfall --benchmark_repetitions=10 --benchmark_report_aggregates_only

#include <benchmark/benchmark.h>

#include <map>
#include <memory>

#include "ldn/sim/raycast.hpp"
#include "ldn/sim/scene.hpp"
#include "ldn/sim/snow_clouds.hpp"
#include "ldn/sim/snowfall.hpp"

namespace {

using namespace ldn::sim;

const Scene& scene() {
  static const Scene s([] {
    SceneConfig c;
    c.seed = 7;
    return c;
  }());
  return s;
}

const ldn::core::RangeImage& clean(SensorKind kind) {
  static std::map<SensorKind, ldn::core::RangeImage> cache;
  auto it = cache.find(kind);
  if (it == cache.end()) {
    Raycaster caster(scene(), make_sensor_model(kind));
    ldn::core::RangeImage image;
    caster.render(3, image, {}, {});
    it = cache.emplace(kind, std::move(image)).first;
  }
  return it->second;
}

std::shared_ptr<const FlakePool> pool(int level) {
  static std::map<int, std::shared_ptr<const FlakePool>> cache;
  auto& slot = cache[level];
  if (!slot) {
    const SnowfallParams params[] = {{0.5, 2.0}, {1.5, 1.0}, {3.0, 0.5}};
    slot = std::make_shared<FlakePool>(params[level], 32, 42);
  }
  return slot;
}

void BM_SnowfallScan(benchmark::State& state) {
  const auto kind = static_cast<SensorKind>(state.range(0));
  const int level = static_cast<int>(state.range(1));
  const ldn::core::RangeImage& input = clean(kind);
  const Snowfall snowfall(make_sensor_model(kind), pool(level));
  ldn::core::RangeImage work = input;
  std::vector<SnowOutcome> outcome(input.geometry().pixels());
  std::vector<std::uint8_t> label(input.geometry().pixels());
  auto scratch = std::make_unique<SnowfallScratch>();
  std::uint64_t seed = 1;
  SnowfallStats stats;
  for (auto _ : state) {
    state.PauseTiming();
    std::copy(input.range_m.begin(), input.range_m.end(), work.range_m.begin());
    std::copy(input.x_m.begin(), input.x_m.end(), work.x_m.begin());
    std::copy(input.y_m.begin(), input.y_m.end(), work.y_m.begin());
    std::copy(input.z_m.begin(), input.z_m.end(), work.z_m.begin());
    std::copy(input.intensity.begin(), input.intensity.end(), work.intensity.begin());
    std::copy(input.return_type.begin(), input.return_type.end(), work.return_type.begin());
    state.ResumeTiming();
    snowfall.apply(work, seed++, outcome, label, *scratch, &stats);
    benchmark::DoNotOptimize(work.range_m.data());
  }
  state.counters["points"] = static_cast<double>(input.count_valid());
  state.counters["snow"] = static_cast<double>(stats.scattered);
  state.SetLabel(make_sensor_model(kind).name);
}

// Args: sensor kind, snowfall level (0 light 0.5 mm/h @ 2 m/s, 1 medium 1.5 @ 1, 2 heavy 3 @ 0.5).
BENCHMARK(BM_SnowfallScan)
    ->ArgsProduct({{static_cast<int>(SensorKind::kHdl64e)}, {0, 1, 2}})
    ->Args({static_cast<int>(SensorKind::kVlp16), 1})
    ->Args({static_cast<int>(SensorKind::kOs1_128), 1})
    ->Unit(benchmark::kMicrosecond);

void BM_SnowCloudScan(benchmark::State& state) {
  const auto kind = static_cast<SensorKind>(state.range(0));
  const ldn::core::RangeImage& input = clean(kind);
  const SnowClouds clouds(make_sensor_model(kind));
  ldn::core::RangeImage work = input;
  auto scratch = std::make_unique<SnowCloudScratch>();
  std::uint64_t frame = 0;
  SnowCloudStats stats;
  for (auto _ : state) {
    state.PauseTiming();
    work = input;  // same geometry: copies into the existing storage
    state.ResumeTiming();
    clouds.apply(work, 1, 0.1 * static_cast<double>(frame++), {}, {}, *scratch, &stats);
    benchmark::DoNotOptimize(work.range_m.data());
  }
  state.counters["points"] = static_cast<double>(input.count_valid());
  state.counters["snow"] = static_cast<double>(stats.snow + stats.snow_in_empty);
  state.SetLabel(make_sensor_model(kind).name);
}
BENCHMARK(BM_SnowCloudScan)
    ->Arg(static_cast<int>(SensorKind::kHdl64e))
    ->Arg(static_cast<int>(SensorKind::kVlp32c))
    ->Arg(static_cast<int>(SensorKind::kOs1_128))
    ->Unit(benchmark::kMicrosecond);

void BM_FlakePoolField(benchmark::State& state) {
  for (auto _ : state) {
    const FlakePool p(SnowfallParams{1.5, 1.0}, 1, 7);
    benchmark::DoNotOptimize(p.flake_count(0));
  }
}
BENCHMARK(BM_FlakePoolField)->Unit(benchmark::kMillisecond);

void BM_RaycastFrame(benchmark::State& state) {
  Raycaster caster(scene(), make_sensor_model(static_cast<SensorKind>(state.range(0))));
  ldn::core::RangeImage image;
  std::uint64_t frame = 0;
  for (auto _ : state) {
    caster.render(frame++ % 30, image, {}, {});
    benchmark::DoNotOptimize(image.range_m.data());
  }
}
BENCHMARK(BM_RaycastFrame)
    ->Arg(static_cast<int>(SensorKind::kHdl64e))
    ->Unit(benchmark::kMillisecond);

}  // namespace

BENCHMARK_MAIN();
