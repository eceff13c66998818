// lidar-denoise bench: times the forward pass of 4DenoiseNet (or another network description)
// on realistic synthetic range images.

#include <sys/resource.h>

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <iostream>
#include <memory>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "commands.hpp"
#include "ldn/core/nn/engine.hpp"
#include "ldn/core/nn/synthetic.hpp"
#include "ldn/core/nn/weights.hpp"

namespace ldn::apps {
namespace {

struct BenchArgs {
  std::string model;
  bool random_weights = false;
  std::string arch;
  std::string size = "64x2048";
  int threads = 1;
  std::string backend = "native";
  std::string precision = "fp32";
  int runs = 10;
  int warmup = 2;
  bool json = false;
};

// CLI11 exits quietly on RuntimeError, so the message is printed here.
[[noreturn]] void fail(const std::string& what) {
  std::fprintf(stderr, "lidar-denoise bench: %s\n", what.c_str());
  throw CLI::RuntimeError(2);
}

core::RangeImageGeometry parse_size(const std::string& s) {
  const auto x = s.find('x');
  auto number = [&](const std::string& part) -> std::uint32_t {
    if (part.empty() || part.size() > 6 ||
        part.find_first_not_of("0123456789") != std::string::npos)
      fail("--size '" + s + "' is not ROWSxCOLS (e.g. 64x2048)");
    return static_cast<std::uint32_t>(std::stoul(part));
  };
  if (x == std::string::npos) fail("--size '" + s + "' is not ROWSxCOLS (e.g. 64x2048)");
  const std::uint32_t rows = number(s.substr(0, x)), cols = number(s.substr(x + 1));
  if (rows < 2 || cols < 2 || rows % 2 || cols % 2)
    fail("--size '" + s + "': rows and columns must be even and at least 2");
  return {rows, cols, 1};
}

double median(std::vector<double> v) {
  std::sort(v.begin(), v.end());
  const std::size_t n = v.size();
  return n % 2 ? v[n / 2] : 0.5 * (v[n / 2 - 1] + v[n / 2]);
}

double peak_rss_mb() {
  rusage usage{};
  getrusage(RUSAGE_SELF, &usage);
  return static_cast<double>(usage.ru_maxrss) / 1024.0;  // Linux reports KiB
}

void run_bench(const BenchArgs& a) {
  if (a.model.empty() == !a.random_weights)
    fail("give exactly one of --model FILE or --random-weights");
  const auto geometry = parse_size(a.size);
  if (a.threads < 1 || a.threads > 256) fail("--threads must be in [1, 256]");
  if (a.runs < 1) fail("--runs must be >= 1");
  if (a.warmup < 0) fail("--warmup must be >= 0");
  if (!a.arch.empty() && !a.random_weights)
    fail("--arch goes with --random-weights (a weight file names its own network)");

  core::nn::Weights weights;
  try {
    const auto arch = a.arch.empty() ? core::nn::default_architecture()
                                     : core::nn::load_architecture(a.arch);
    weights = a.random_weights ? core::nn::Weights::random(1, arch)
                               : core::nn::load_weights(a.model);
  } catch (const std::exception& e) {
    fail(e.what());
  }
  core::nn::EngineConfig cfg;
  cfg.backend = *core::nn::backend_from_name(a.backend);  // CLI11 checked the names
  cfg.precision = *core::nn::precision_from_name(a.precision);
  // Random weights have no calibration: give them one on synthetic scans, as a real model
  // gets from `lidar-denoise quantize`.
  if (cfg.precision == core::nn::Precision::kInt8 && a.random_weights)
    weights = core::nn::calibrate_on_synthetic_scans(weights, geometry);
  cfg.threads = a.threads;
  cfg.geometry = geometry;
  std::unique_ptr<core::nn::Engine> engine;
  try {
    engine = core::nn::Engine::create(weights, cfg);
  } catch (const std::exception& e) {
    fail(e.what());
  }

  // Two frames of a moving car, alternated so the temporal branch sees real motion.
  core::RangeImage frames[2] = {core::RangeImage(geometry), core::RangeImage(geometry)};
  core::nn::synthetic_scan(frames[0], 0.0f, 1);
  core::nn::synthetic_scan(frames[1], 0.35f, 2);

  using Clock = std::chrono::steady_clock;
  const auto start = Clock::now();
  bool progress = false;
  auto report_progress = [&](const char* phase, int i, int n, double ms) {
    const double elapsed = std::chrono::duration<double>(Clock::now() - start).count();
    if (elapsed > 3.0) progress = true;  // only for benches long enough to need it
    if (progress) std::fprintf(stderr, "\r%s %d/%d (%.1f ms)   ", phase, i, n, ms);
  };
  for (int i = 0; i < a.warmup; ++i) {
    (void)engine->run(frames[i % 2]);
    report_progress("warm-up", i + 1, a.warmup, engine->last_stage_times().total);
  }
  std::vector<double> total;
  std::vector<core::nn::StageTimes> stages;
  for (int i = 0; i < a.runs; ++i) {
    (void)engine->run(frames[i % 2]);
    stages.push_back(engine->last_stage_times());
    total.push_back(stages.back().total);
    report_progress("run", i + 1, a.runs, total.back());
  }
  if (progress) std::fprintf(stderr, "\n");

  // Stages as the network description names them, after the input normalisation.
  auto stage_median = [&](int k) {
    std::vector<double> v;
    for (const auto& s : stages) v.push_back(k < 0 ? s.input : s.stages[k].ms);
    return median(v);
  };
  std::vector<std::string> stage_names = {"input"};
  for (const auto& s : stages.front().named()) stage_names.push_back(s.name);
  nlohmann::json stage_json = nlohmann::json::object();
  for (std::size_t k = 0; k < stage_names.size(); ++k)
    stage_json[stage_names[k]] = stage_median(static_cast<int>(k) - 1);

  nlohmann::json report;
  report["backend"] = core::nn::to_string(cfg.backend);
  report["precision"] = core::nn::to_string(cfg.precision);
  report["threads"] = a.threads;
  report["isa"] = core::nn::to_string(engine->kernel_isa());
  report["cpu_isa"] = core::nn::to_string(core::nn::cpu_isa());
  report["network"] = weights.architecture().name;
  report["size"] = a.size;
  report["weights"] = a.random_weights ? "random" : a.model;
  report["runs"] = a.runs;
  report["warmup"] = a.warmup;
  report["ms_median"] = median(total);
  report["ms_min"] = *std::min_element(total.begin(), total.end());
  report["ms_max"] = *std::max_element(total.begin(), total.end());
  report["stages"] = stage_json;
  report["arena_mb"] = static_cast<double>(engine->arena_bytes()) / (1024.0 * 1024.0);
  report["peak_rss_mb"] = peak_rss_mb();
  if (a.json) {
    std::cout << report.dump() << "\n";
    return;
  }
  std::printf(
      "%s %s, backend %s, %s, kernels %s (CPU: %s), %d thread(s), %d runs after %d warm-up\n",
      weights.architecture().name.c_str(), a.size.c_str(),
      report["backend"].get<std::string>().c_str(), a.precision.c_str(),
      report["isa"].get<std::string>().c_str(), report["cpu_isa"].get<std::string>().c_str(),
      a.threads, a.runs, a.warmup);
  std::printf("  forward: median %.1f ms, min %.1f ms, max %.1f ms\n",
              report["ms_median"].get<double>(), report["ms_min"].get<double>(),
              report["ms_max"].get<double>());
  std::printf("  stages (median ms):");
  for (const auto& name : stage_names)
    std::printf(" %s %.1f", name.c_str(), stage_json[name].get<double>());
  std::printf("\n  arena %.1f MiB, peak RSS %.1f MiB\n", report["arena_mb"].get<double>(),
              report["peak_rss_mb"].get<double>());
}

}  // namespace

void add_bench_command(CLI::App& app) {
  auto* cmd = app.add_subcommand("bench", "Time the 4DenoiseNet forward pass");
  auto args = std::make_shared<BenchArgs>();
  cmd->add_option("--model", args->model, "Weight file (.safetensors)");
  cmd->add_flag("--random-weights", args->random_weights, "Use fixed-seed random weights");
  cmd->add_option("--arch", args->arch,
                  "Network description (.json, e.g. models/arch/4denoisenet-half.json) for "
                  "--random-weights; default the built-in 4DenoiseNet");
  cmd->add_option("--size", args->size, "Input ROWSxCOLS")->default_val("64x2048");
  cmd->add_option("--threads", args->threads, "Worker threads")->default_val(1);
  cmd->add_option(
         "--backend", args->backend,
         "Convolution backend: native (own AVX-512 kernels, no allocation), onednn, portable")
      ->check(CLI::IsMember({"portable", "onednn", "native"}))
      ->default_val("native");
  cmd->add_option("--precision", args->precision,
                  "fp32, or int8 (a model made by `lidar-denoise quantize`; random weights are "
                  "calibrated on synthetic scans)")
      ->check(CLI::IsMember({"fp32", "int8"}))
      ->default_val("fp32");
  cmd->add_option("--runs", args->runs, "Timed runs (median reported)")->default_val(10);
  cmd->add_option("--warmup", args->warmup, "Untimed warm-up runs")->default_val(2);
  cmd->add_flag("--json", args->json, "One JSON object on stdout");
  cmd->callback([args] { run_bench(*args); });
}

}  // namespace ldn::apps
