// lidar-denoise render: PNG pictures of one frame of a capture or of a labelled dataset, before
// and after a snow filter (the drawing is ldn::viz).

#include <CLI/CLI.hpp>

#include <filesystem>
#include <iostream>
#include <memory>
#include <nlohmann/json.hpp>
#include <optional>
#include <stdexcept>
#include <string>
#include <vector>

#include "capture.hpp"
#include "commands.hpp"
#include "ldn/core/dataset/evaluation.hpp"
#include "ldn/rt/config.hpp"
#include "ldn/rt/factory.hpp"
#include "ldn/rt/filter.hpp"
#include "ldn/viz/pictures.hpp"
#include "progress.hpp"

namespace ldn::apps {
namespace {

struct RenderArgs {
  CaptureArgs capture;
  std::string dataset;
  std::optional<std::uint32_t> frame;
  std::string filter = "dror";
  std::vector<std::string> settings;
  std::string weights;
  std::string precision = "fp32";
  float threshold = 0.5f;
  int threads = 1;
  std::string out;
  viz::RenderOptions view;
  bool json = false;
};

rt::FilterConfig filter_config(const RenderArgs& args) {
  rt::FilterConfig config;
  config.type = *rt::filter_type_from_name(args.filter);  // CLI11 checked the name
  config.model = args.weights;
  config.precision = *core::nn::precision_from_name(args.precision);
  config.threshold = args.threshold;
  config.threads = static_cast<std::uint32_t>(args.threads);
  for (const auto& assignment : args.settings)
    core::filters::apply_setting(config.classical, assignment);
  if (config.type == rt::FilterType::kDenoiseNet && config.model.empty())
    throw std::invalid_argument("render: --filter 4dn needs --weights FILE (safetensors)");
  return config;
}

/// Filters every complete frame in order (temporal filters see their predecessor) and keeps
/// the `wanted`-th with the filter's result.
class FrameSelector final : public drivers::FrameSink {
 public:
  FrameSelector(std::unique_ptr<rt::FrameFilter> filter, std::uint32_t wanted)
      : filter_(std::move(filter)), wanted_(wanted) {}

  void on_frame(core::RangeImage& frame) noexcept override {
    if (!frame.info.complete || found() || !error_.empty()) return;
    try {
      if (frame.geometry() != prepared_) {
        filter_->prepare(frame.geometry());
        result_.prepare(frame.geometry());
        prepared_ = frame.geometry();
      }
      filter_->filter(frame, result_);
      if (seen_++ == wanted_) frame_ = frame;
    } catch (const std::exception& e) {
      error_ = e.what();
    }
  }

  [[nodiscard]] bool found() const noexcept { return !frame_.empty(); }
  [[nodiscard]] std::uint32_t complete_frames() const noexcept { return seen_; }
  [[nodiscard]] const core::RangeImage& frame() const noexcept { return frame_; }
  [[nodiscard]] const rt::FilterResult& result() const noexcept { return result_; }
  [[nodiscard]] const std::string& error() const noexcept { return error_; }

 private:
  std::unique_ptr<rt::FrameFilter> filter_;
  std::uint32_t wanted_;
  std::uint32_t seen_ = 0;
  core::RangeImageGeometry prepared_{};
  rt::FilterResult result_;
  core::RangeImage frame_;
  std::string error_;
};

nlohmann::json files_json(const std::vector<std::filesystem::path>& files) {
  nlohmann::json list = nlohmann::json::array();
  for (const auto& f : files) list.push_back(f.string());
  return list;
}

nlohmann::json render_capture(const RenderArgs& args) {
  if (!std::filesystem::is_regular_file(args.capture.pcap))
    throw std::runtime_error(args.capture.pcap + ": no such capture file");
  const std::uint32_t wanted = args.frame.value_or(0);
  drivers::StreamRouter router(router_options(args.capture));
  FrameSelector selector(rt::make_filter(filter_config(args)), wanted);
  const CaptureRead read = read_capture(args.capture, router, selector);
  if (!selector.error().empty()) throw std::runtime_error("render: " + selector.error());
  throw_on_read_error(args.capture, read);
  if (!selector.found()) {
    throw std::runtime_error(args.capture.pcap + ": no complete frame " + std::to_string(wanted) +
                             " (the capture has " + std::to_string(selector.complete_frames()) +
                             ")");
  }
  const core::RangeImage& frame = selector.frame();
  const rt::FilterResult& result = selector.result();
  std::vector<std::uint8_t> removed(frame.range_m.size());
  for (std::size_t p = 0; p < removed.size(); ++p)
    removed[p] = frame.valid(p) && result.keep[p] == 0 ? 1 : 0;
  const auto stem = viz::scan_stem(std::filesystem::path(args.capture.pcap).stem(), wanted);
  const auto files =
      viz::write_frame_pictures(frame, removed, result.snow_prob, args.out, stem, args.view);
  return {{"source", args.capture.pcap}, {"frame", wanted},
          {"filter", args.filter},       {"points", result.kept + result.removed},
          {"removed", result.removed},   {"rows", frame.rows()},
          {"cols", frame.cols()},        {"row_scale", viz::row_scale(args.view, frame.rows())},
          {"files", files_json(files)}};
}

std::uint32_t first_frame(const std::string& dataset) {
  const auto ds = core::dataset::Dataset::open(dataset, std::nullopt);
  if (ds.frames().empty()) throw std::runtime_error(dataset + ": no scans");
  return ds.frames().front().index;
}

nlohmann::json render_dataset(const RenderArgs& args) {
  core::dataset::EvalOptions options;
  options.dataset = args.dataset;
  options.filter = args.filter;
  options.filter_settings = args.settings;
  options.model = args.weights;
  options.threads = args.threads;
  options.snow_threshold = args.threshold;
  options.precision = *core::nn::precision_from_name(args.precision);
  const std::uint32_t frame = args.frame ? *args.frame : first_frame(args.dataset);
  options.frames = {{frame, frame}};
  nlohmann::json scans = nlohmann::json::array();
  std::vector<std::filesystem::path> files;
  options.scan_observer = [&](const core::dataset::ScoredScan& scan) {
    const viz::OutcomePixels px = viz::write_scan_pictures(
        scan, args.out, viz::scan_stem(scan.sequence, scan.frame), args.view, files);
    scans.push_back({{"sequence", scan.sequence},
                     {"frame", scan.frame},
                     {"points", scan.points.size()},
                     {"pixels_tp", px.tp},
                     {"pixels_fp", px.fp},
                     {"pixels_fn", px.fn},
                     {"pixels_tn", px.tn}});
  };
  const core::dataset::EvalResult result = core::dataset::evaluate(options);
  return {{"source", args.dataset},
          {"filter", args.filter},
          {"scans", scans},
          {"rows", result.projection.rows},
          {"cols", result.projection.cols},
          {"row_scale", viz::row_scale(args.view, result.projection.rows)},
          {"files", files_json(files)}};
}

void add_filter_options(CLI::App& cmd, RenderArgs& args) {
  cmd.add_option("--filter", args.filter, "Filter whose removals are drawn")
      ->check(CLI::IsMember({"dror", "dsor", "lior", "freespace", "freespace+dror", "4dn"}))
      ->capture_default_str();
  cmd.add_option("--set", args.settings,
                 "Classical filter parameter KEY=VALUE, repeatable (e.g. dror.min_neighbours=2)");
  cmd.add_option("--weights", args.weights, "4dn: network weights (.safetensors)");
  cmd.add_option("--precision", args.precision, "4dn: fp32 or int8")
      ->check(CLI::IsMember({"fp32", "int8"}))
      ->capture_default_str();
  cmd.add_option("--threshold", args.threshold, "4dn: P(snow) above which a point is removed")
      ->check(CLI::Range(0.0f, 1.0f))
      ->capture_default_str();
  cmd.add_option("--threads", args.threads, "4dn: engine threads")
      ->check(CLI::Range(1, 256))
      ->capture_default_str();
}

}  // namespace

void add_render_command(CLI::App& app) {
  auto* cmd = app.add_subcommand(
      "render", "Draw one frame before and after a snow filter as PNG (range image, bird's-eye)");
  auto args = std::make_shared<RenderArgs>();
  add_capture_options(*cmd, args->capture);
  auto* pcap = cmd->get_option("pcap");
  pcap->required(false);
  cmd->add_option("--dataset", args->dataset,
                  "Labelled SemanticKITTI/SnowyKITTI sequence instead of a capture (adds the "
                  "TP/FP/FN pictures)")
      ->excludes(pcap);
  cmd->add_option("--frame", args->frame,
                  "Capture: the Nth complete frame (default 0); dataset: the frame number "
                  "(default: the first)");
  add_filter_options(*cmd, *args);
  cmd->add_option("--out", args->out, "Output directory (created)")->required();
  cmd->add_option("--row-scale", args->view.row_scale,
                  "Image rows per sensor row (default: enough for 128 image rows)")
      ->check(CLI::Range(0, 64));
  cmd->add_option("--bev-range", args->view.bev_half_extent_m,
                  "Bird's-eye view: metres shown around the sensor")
      ->check(CLI::Range(5.0f, 200.0f))
      ->capture_default_str();
  cmd->add_flag("--json", args->json, "Print the files written and the counts as JSON");
  cmd->footer(
      "Writes <stem>_before.png and <stem>_after.png (range image: kept returns grey, nearer "
      "brighter; removed returns orange to magenta by P(snow)), <stem>_bev.png (bird's-eye view, "
      "removed returns drawn over the rest) and, for a dataset, <stem>_confusion.png and "
      "<stem>_bev_confusion.png (true positives green, false positives red, false negatives "
      "blue, true negatives grey).");
  cmd->callback([args] {
    if (args->capture.pcap.empty() == args->dataset.empty())
      throw std::invalid_argument("render: give a capture file or --dataset DIR");
    std::filesystem::create_directories(args->out);
    const nlohmann::json summary = args->dataset.empty() ? render_capture(*args)
                                                         : render_dataset(*args);
    if (args->json) {
      std::cout << summary.dump(2) << "\n";
    } else {
      for (const auto& f : summary["files"]) std::cout << "wrote " << f.get<std::string>() << "\n";
    }
  });
}

}  // namespace ldn::apps
