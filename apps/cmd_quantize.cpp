// lidar-denoise quantize: post-training static int8 quantization of a float model. Runs the
// float network over calibration scans, records the range of every activation the int8
// engine quantizes (quantization.hpp) and writes a weight file carrying the scales.

#include <CLI/CLI.hpp>

#include <cstdio>
#include <fstream>
#include <iostream>
#include <memory>
#include <nlohmann/json.hpp>
#include <stdexcept>
#include <string>
#include <vector>

#include "commands.hpp"
#include "ldn/core/dataset/evaluation.hpp"
#include "ldn/core/nn/quantization.hpp"
#include "ldn/core/nn/weights.hpp"
#include "progress.hpp"

namespace ldn::apps {
namespace {

namespace ds = ldn::core::dataset;
namespace nn = ldn::core::nn;

struct QuantizeArgs {
  std::string model, out;
  std::vector<std::string> calibration;
  int threads = 1;
  std::string method = "mse";
  nn::ProjectionConfig projection;
  std::string rings = "uniform";
  std::string intensity_scale = "auto";
  bool width_given = false;
  bool json = false;
};

// "DIR" or "DIR@A-B": a dataset and, optionally, the frames of it to calibrate on.
struct CalibrationSet {
  std::string dir;
  std::optional<std::pair<std::uint32_t, std::uint32_t>> frames;
};

CalibrationSet parse_set(const std::string& text) {
  const auto at = text.rfind('@');
  if (at == std::string::npos) return {text, std::nullopt};
  return {text.substr(0, at), parse_frame_range(text.substr(at + 1), "quantize: --calibration")};
}

void run_quantize(const QuantizeArgs& a) {
  const nn::Weights weights = nn::load_weights(a.model);
  if (weights.quantized())
    throw std::invalid_argument("quantize: " + a.model + " is already quantized");
  nn::Calibrator calibrator(a.method == "minmax" ? nn::CalibrationMethod::kMinMax
                                                 : nn::CalibrationMethod::kMse,
                            &weights.architecture());
  nlohmann::json sets = nlohmann::json::array();
  std::size_t scans = 0;
  for (const std::string& text : a.calibration) {
    const CalibrationSet set = parse_set(text);
    ds::EvalOptions options;
    options.dataset = set.dir;
    options.frames = set.frames;
    options.filter = "4dn";
    options.model = a.model;
    options.threads = a.threads;
    options.projection = a.projection;
    if (a.rings != "uniform")
      apply_rings_option(a.rings, a.width_given, options, "quantize: --rings");
    apply_intensity_scale_option(a.intensity_scale, options, "quantize: --intensity-scale");
    options.activation_observer = [&](std::string_view name, const float* data, int h, int w, int c,
                                      int ld) { calibrator.observe(name, data, h, w, c, ld); };
    std::unique_ptr<ProgressBar> progress;
    const ds::EvalResult r = ds::evaluate(options, [&](std::size_t done, std::size_t total) {
      if (!progress) progress = std::make_unique<ProgressBar>("calibrate " + set.dir, total);
      progress->update(done);
    });
    if (progress) progress->finish();
    nlohmann::json s = {{"dataset", set.dir}, {"scans", r.scans.size()}};
    if (set.frames)
      s["frames"] = std::to_string(set.frames->first) + "-" + std::to_string(set.frames->second);
    sets.push_back(s);
    scans += r.scans.size();
  }
  const auto quant = calibrator.result();
  const std::map<std::string, std::string> metadata = {
      {"precision", "int8"},
      {"quantization",
       "post-training static: s8 weights symmetric per output channel, u8 activations per "
       "tensor (zero point 0 if never negative, else 128), " +
           a.method + " calibration"},
      {"calibration", sets.dump()},
      {"float_model_checksum",
       weights.metadata().count("checksum") ? weights.metadata().at("checksum") : ""},
  };
  const nn::Weights quantized = weights.with_quantization(quant, metadata);
  const auto bytes = quantized.to_safetensors();
  {
    std::ofstream f(a.out, std::ios::binary | std::ios::trunc);
    if (!f) throw std::runtime_error("quantize: cannot write " + a.out);
    f.write(reinterpret_cast<const char*>(bytes.data()),
            static_cast<std::streamsize>(bytes.size()));
    if (!f) throw std::runtime_error("quantize: writing " + a.out + " failed");
  }
  (void)nn::load_weights(a.out);  // what was written loads and validates

  if (a.json) {
    nlohmann::json j = {{"model", a.model},
                        {"out", a.out},
                        {"scans", scans},
                        {"method", a.method},
                        {"calibration", sets}};
    for (const auto& [name, q] : quant)
      j["activations"][name] = {{"scale", q.scale}, {"zero_point", q.zero_point}};
    std::cout << j.dump(2) << "\n";
  } else {
    std::cout << "calibrated on " << scans << " scans; wrote " << a.out << "\n";
    for (const auto& name : weights.architecture().quantized_activations()) {
      const auto& q = quant.at(name);
      std::printf("  %-22s scale %.6g  zero point %d\n", name.c_str(), q.scale, q.zero_point);
    }
  }
  std::cout.flush();
}

}  // namespace

void add_quantize_command(CLI::App& app) {
  auto args = std::make_shared<QuantizeArgs>();
  auto* cmd = app.add_subcommand(
      "quantize", "Make an int8 model: calibrate a float model's activation scales on scans");
  cmd->add_option("--model", args->model, "Float weights (.safetensors)")->required();
  cmd->add_option("--calibration", args->calibration,
                  "Dataset to calibrate on (as for eval), optionally DIR@A-B for frames A..B; "
                  "repeatable. Never the frames you validate on.")
      ->required();
  cmd->add_option("--out", args->out, "The int8 weight file to write")->required();
  cmd->add_option("--method", args->method,
                  "Scales from: mse (the clipping range with the least quantization error) or "
                  "minmax (the whole observed range)")
      ->check(CLI::IsMember({"mse", "minmax"}))
      ->capture_default_str();
  cmd->add_option("--threads", args->threads, "Engine threads")
      ->check(CLI::Range(1, 256))
      ->capture_default_str();
  cmd->add_option("--fov-up", args->projection.fov_up_deg, "Projection: top, degrees")
      ->capture_default_str();
  cmd->add_option("--fov-down", args->projection.fov_down_deg, "Projection: bottom, degrees")
      ->capture_default_str();
  cmd->add_option("--height", args->projection.rows, "Projection: rows")
      ->check(CLI::Range(2, 4096))
      ->capture_default_str();
  auto* width = cmd->add_option("--width", args->projection.cols, "Projection: columns")
                    ->check(CLI::Range(2, 65536))
                    ->capture_default_str();
  cmd->add_option("--rings", args->rings,
                  "Projection rows, as for eval: uniform, auto, a calibration file or a Velodyne "
                  "model name")
      ->capture_default_str();
  cmd->add_option("--intensity-scale", args->intensity_scale, kIntensityScaleHelp)
      ->capture_default_str();
  cmd->add_flag("--json", args->json, "Print the scales as JSON on stdout");
  cmd->callback([args, width] {
    args->width_given = width->count() > 0;
    run_quantize(*args);
  });
}

}  // namespace ldn::apps
