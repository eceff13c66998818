// oneDNN int8 convolution floor of 4DenoiseNet: every convolution of the network (resBlock1,
// resBlock_pre and upBlock6 at full resolution, resBlock7 at half resolution) as the engine's
// oneDNN int8 kernel builds it, on dense tensors with random weights and zero points 128, run
// back to back. Nothing else of the network (kNN, attention, pooling, copies) is included:
// the total is the time no int8 engine built on these kernels can beat.
// `--backend native` times the project's own int8 kernels (`--native-isa`) on the same layers, and
// `--backend both` the network on each in every run, for same-run ratios.

#include <algorithm>
#include <chrono>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <memory>
#include <random>
#include <string>
#include <vector>

#include "kernels/kernels.hpp"
#include "ldn/core/nn/thread_pool.hpp"

namespace {

using ldn::core::nn::ThreadPool;
using ldn::core::nn::detail::avx2_available;
using ldn::core::nn::detail::avx2_vnni_available;
using ldn::core::nn::detail::make_avx2_qconv;
using ldn::core::nn::detail::make_avx2_vnni_qconv;
using ldn::core::nn::detail::make_onednn_qconv;
using ldn::core::nn::detail::make_vnni_qconv;
using ldn::core::nn::detail::QConvKernel;
using ldn::core::nn::detail::QConvSpec;
using ldn::core::nn::detail::vnni_available;

struct Layer {
  std::string name;
  int in_c, out_c, k, dilation, pad;
  bool bn, accumulate;
  int h, w;
};

std::vector<Layer> network_layers(int H, int W) {
  std::vector<Layer> layers;
  auto res_block = [&](const std::string& b, int in_c, int out_c, int h, int w) {
    layers.push_back({b + ".conv1", in_c, out_c, 1, 1, 0, false, false, h, w});
    layers.push_back({b + ".conv2", in_c, out_c, 3, 1, 1, true, false, h, w});
    layers.push_back({b + ".conv3", out_c, out_c, 3, 2, 2, true, false, h, w});
    layers.push_back({b + ".conv4", out_c, out_c, 2, 2, 1, true, false, h, w});
    layers.push_back({b + ".conv5", 3 * out_c, out_c, 1, 1, 0, true, true, h, w});
  };
  res_block("resBlock1", 32, 64, H, W);
  res_block("resBlock_pre", 32, 64, H, W);
  res_block("resBlock7", 64, 128, H / 2, W / 2);
  layers.push_back({"upBlock6.conv1", 96, 32, 3, 1, 1, true, false, H, W});
  layers.push_back({"upBlock6.conv2", 32, 32, 3, 2, 2, true, false, H, W});
  layers.push_back({"upBlock6.conv3", 32, 32, 2, 2, 1, true, false, H, W});
  layers.push_back({"upBlock6.conv4", 96, 32, 1, 1, 0, true, false, H, W});
  return layers;
}

double macs(const Layer& l) {
  return static_cast<double>(l.h) * l.w * l.out_c * l.in_c * l.k * l.k;
}

QConvSpec random_spec(const Layer& l, bool bn_negative, std::mt19937& rng) {
  QConvSpec s;
  s.in_c = l.in_c;
  s.out_c = l.out_c;
  s.kh = s.kw = l.k;
  s.dilation = l.dilation;
  s.pad = l.pad;
  std::uniform_int_distribution<int> wd(-127, 127);
  std::uniform_real_distribution<float> u(-1.0f, 1.0f);
  s.weight.resize(static_cast<std::size_t>(s.out_c) * s.in_c * s.kh * s.kw);
  for (auto& x : s.weight) x = static_cast<std::int8_t>(wd(rng));
  s.weight_scale.assign(s.out_c, 1e-4f);
  s.input_zero_point.assign(s.in_c, 128);
  s.bias.resize(s.out_c);
  for (auto& x : s.bias) x = u(rng);
  s.leaky = true;
  if (l.bn) {
    s.bn_scale.resize(s.out_c);
    s.bn_shift.resize(s.out_c);
    for (int o = 0; o < s.out_c; ++o) {
      // Positive scales let the kernel fold BN into the output scales; a negative one forces
      // the per-channel multiply post-op.
      s.bn_scale[o] = 0.5f + 0.5f * u(rng);
      if (bn_negative && o % 7 == 0) s.bn_scale[o] = -s.bn_scale[o];
      s.bn_shift[o] = 0.1f * u(rng);
    }
  }
  s.accumulate = l.accumulate;
  s.residual = {0.02f, 128};
  s.output = {0.02f, 128};
  return s;
}

double median(std::vector<double> v) {
  std::sort(v.begin(), v.end());
  const std::size_t n = v.size();
  return n % 2 ? v[n / 2] : 0.5 * (v[n / 2 - 1] + v[n / 2]);
}

void usage(const char* argv0) {
  std::printf(
      "usage: %s [--size RxC] [--threads N] [--runs N] [--backend B] [--bn-negative] [--slices]\n"
      "       [--json]\n"
      "  Times every convolution of 4DenoiseNet as oneDNN int8 kernels (u8 x s8, zero points\n"
      "  128, dense tensors), back to back: the convolution-only floor of the network.\n"
      "  --size RxC     input rows x columns (default 64x2048; both even)\n"
      "  --threads N    OpenMP threads for oneDNN (default 1)\n"
      "  --runs N       timed runs after one warm-up; medians reported (default 7)\n"
      "  --backend B    onednn (default), native (the project's int8 kernels, the engine's\n"
      "                thread pool, no slices), or both (every run times the network\n"
      "                on one, then the other; adds the ratio native / onednn; with\n"
      "                OMP_WAIT_POLICY=passive OpenMP's idle workers leave the cores alone)\n"
      "  --native-isa I avx512-vnni (default), avx2-vnni or avx2: which native kernel\n"
      "  --bn-negative  some BN scales negative (per-channel multiply post-op kept)\n"
      "  --slices       source and destination are channel slices of wider tensors (32 more\n"
      "                channels per pixel), as concatenations written in place: adds the\n"
      "                kernel's copies to and from dense buffers\n"
      "  --json         one JSON object on stdout instead of the table\n",
      argv0);
}

}  // namespace

int main(int argc, char** argv) {
  int H = 64, W = 2048, threads = 1, runs = 7;
  bool json = false, bn_negative = false, slices = false;
  std::string backend = "onednn", native_isa = "avx512-vnni";
  for (int i = 1; i < argc; ++i) {
    const std::string a = argv[i];
    auto value = [&]() -> const char* {
      if (i + 1 >= argc) {
        std::fprintf(stderr, "%s needs a value\n", a.c_str());
        std::exit(2);
      }
      return argv[++i];
    };
    if (a == "--help" || a == "-h") {
      usage(argv[0]);
      return 0;
    } else if (a == "--size") {
      if (std::sscanf(value(), "%dx%d", &H, &W) != 2) {
        std::fprintf(stderr, "--size wants RxC, e.g. 64x2048\n");
        return 2;
      }
    } else if (a == "--threads") {
      threads = std::atoi(value());
    } else if (a == "--runs") {
      runs = std::atoi(value());
    } else if (a == "--backend") {
      backend = value();
      if (backend != "onednn" && backend != "native" && backend != "both") {
        std::fprintf(stderr, "--backend wants onednn, native or both\n");
        return 2;
      }
    } else if (a == "--native-isa") {
      native_isa = value();
      if (native_isa != "avx512-vnni" && native_isa != "avx2-vnni" && native_isa != "avx2") {
        std::fprintf(stderr, "--native-isa wants avx512-vnni, avx2-vnni or avx2\n");
        return 2;
      }
    } else if (a == "--json") {
      json = true;
    } else if (a == "--slices") {
      slices = true;
    } else if (a == "--bn-negative") {
      bn_negative = true;
    } else {
      std::fprintf(stderr, "unknown option %s\n", a.c_str());
      usage(argv[0]);
      return 2;
    }
  }
  if (H < 2 || W < 2 || H % 2 || W % 2 || threads < 1 || runs < 1) {
    std::fprintf(stderr, "invalid size, threads or runs\n");
    return 2;
  }
  const bool time_onednn = backend != "native", time_native = backend != "onednn";
  const bool cpu_has = native_isa == "avx512-vnni" ? vnni_available()
                       : native_isa == "avx2-vnni" ? avx2_vnni_available()
                                                   : avx2_available();
  if (time_native && (slices || !cpu_has)) {
    std::fprintf(stderr, "%s%s\n", slices ? "--slices applies to oneDNN only" : "this CPU lacks ",
                 slices ? "" : native_isa.c_str());
    return 2;
  }
  const auto make_native = native_isa == "avx512-vnni" ? make_vnni_qconv
                           : native_isa == "avx2-vnni" ? make_avx2_vnni_qconv
                                                       : make_avx2_qconv;

  const std::vector<Layer> layers = network_layers(H, W);
  std::mt19937 rng(42);
  ThreadPool pool(threads);
  // kernels[b][i]: backend b (0 oneDNN, 1 native) of layer i, the same spec for both.
  std::vector<std::unique_ptr<QConvKernel>> kernels[2];
  std::size_t src_bytes = 0, dst_bytes = 0, scratch_bytes = 0;
  double total_macs = 0;
  const int extra = slices ? 32 : 0;
  for (const Layer& l : layers) {
    const QConvSpec spec = random_spec(l, bn_negative, rng);
    if (time_onednn)
      kernels[0].push_back(make_onednn_qconv(spec, l.h, l.w, l.out_c + extra, threads));
    if (time_native) kernels[1].push_back(make_native(spec, l.h, l.w, pool));
    src_bytes = std::max(src_bytes, static_cast<std::size_t>(l.h) * l.w * (l.in_c + extra));
    dst_bytes = std::max(dst_bytes, static_cast<std::size_t>(l.h) * l.w * (l.out_c + extra));
    for (const auto& k : kernels)
      if (!k.empty()) scratch_bytes = std::max(scratch_bytes, k.back()->scratch_bytes());
    total_macs += macs(l);
  }
  // Tensors shared by all layers (each layer reads and writes one of the network's sizes);
  // filled once so that no page is first touched while timing.
  std::vector<std::uint8_t> src(src_bytes), dst(dst_bytes);
  std::vector<std::byte> scratch(scratch_bytes + 64);
  std::uniform_int_distribution<int> byte(0, 255);
  for (auto& x : src) x = static_cast<std::uint8_t>(byte(rng));
  for (auto& x : dst) x = static_cast<std::uint8_t>(byte(rng));
  for (auto& backend_kernels : kernels)
    for (std::size_t i = 0; i < backend_kernels.size(); ++i) {
      const Layer& l = layers[i];
      backend_kernels[i]->bind({src.data() + extra / 2, l.h, l.w, l.in_c, l.in_c + extra},
                               {dst.data() + extra / 2, l.h, l.w, l.out_c, l.out_c + extra},
                               scratch.data());
    }

  using clock = std::chrono::steady_clock;
  std::vector<std::vector<double>> layer_ms[2];
  std::vector<double> total_ms[2];
  for (int b = 0; b < 2; ++b) layer_ms[b].resize(layers.size());
  // With both backends each run times the whole network on one, then on the other (not layer
  // by layer: OpenMP's workers spin for a while after each oneDNN call and would steal the
  // cores from the native pool's threads right after it).
  for (int r = -1; r < runs; ++r) {  // run -1: warm-up
    for (int b = 0; b < 2; ++b) {
      if (kernels[b].empty()) continue;
      double sum = 0;
      for (std::size_t i = 0; i < layers.size(); ++i) {
        const auto t0 = clock::now();
        kernels[b][i]->run();
        const double ms = std::chrono::duration<double, std::milli>(clock::now() - t0).count();
        sum += ms;
        if (r >= 0) layer_ms[b][i].push_back(ms);
      }
      if (r >= 0) total_ms[b].push_back(sum);
    }
  }
  // The figures of the first backend timed (oneDNN unless native only); with both, native's
  // beside them.
  const int primary = time_onednn ? 0 : 1;
  const double total = median(total_ms[primary]);
  const double best = *std::min_element(total_ms[primary].begin(), total_ms[primary].end());
  const double gmacs = total_macs / (total * 1e6);
  const bool both = time_onednn && time_native;
  const double native_total = both ? median(total_ms[1]) : 0.0;

  if (json) {
    std::printf(
        "{\"size\": [%d, %d], \"threads\": %d, \"runs\": %d, \"backend\": \"%s\", "
        "\"bn_negative\": %s, \"slices\": %s, \"gmac\": %.4f, \"total_ms\": %.3f, "
        "\"best_ms\": %.3f, \"gmac_per_s\": %.1f, ",
        H, W, threads, runs, backend.c_str(), bn_negative ? "true" : "false",
        slices ? "true" : "false", total_macs * 1e-9, total, best, gmacs);
    if (both)
      std::printf("\"native_total_ms\": %.3f, \"native_over_onednn\": %.4f, ", native_total,
                  native_total / total);
    std::printf("\"layers\": [");
    for (std::size_t i = 0; i < layers.size(); ++i) {
      const double ms = median(layer_ms[primary][i]);
      std::printf(
          "%s{\"name\": \"%s\", \"implementation\": \"%s\", \"gmac\": %.4f, \"ms\": %.3f, "
          "\"gmac_per_s\": %.1f",
          i ? ", " : "", layers[i].name.c_str(), kernels[primary][i]->implementation(),
          macs(layers[i]) * 1e-9, ms, macs(layers[i]) / (ms * 1e6));
      if (both)
        std::printf(", \"native_implementation\": \"%s\", \"native_ms\": %.3f",
                    kernels[1][i]->implementation(), median(layer_ms[1][i]));
      std::printf("}");
    }
    std::printf("]}\n");
    return 0;
  }
  std::printf("%s int8 convolution%s, %dx%d, %d thread(s), median of %d runs%s%s\n",
              primary == 0 ? "oneDNN" : "Native", primary == 0 ? " floor" : "s", H, W, threads,
              runs, slices ? ", channel-slice views" : "",
              bn_negative ? ", some BN scales negative" : "");
  std::printf("%-22s %-28s %8s %9s %9s%s\n", "layer", "implementation", "GMAC", "ms", "GMAC/s",
              both ? "  native ms  native/onednn" : "");
  for (std::size_t i = 0; i < layers.size(); ++i) {
    const double ms = median(layer_ms[primary][i]);
    std::printf("%-22s %-28s %8.3f %9.3f %9.1f", layers[i].name.c_str(),
                kernels[primary][i]->implementation(), macs(layers[i]) * 1e-9, ms,
                macs(layers[i]) / (ms * 1e6));
    if (both) {
      const double native_ms = median(layer_ms[1][i]);
      std::printf("  %9.3f  %13.2f", native_ms, native_ms / ms);
    }
    std::printf("\n");
  }
  std::printf("total: %.2f GMAC, %.2f ms median (best %.2f), %.1f GMAC/s\n", total_macs * 1e-9,
              total, best, gmacs);
  if (both)
    std::printf("native (%s): %.2f ms median, %.2f x oneDNN\n", kernels[1][0]->implementation(),
                native_total, native_total / total);
  return 0;
}
