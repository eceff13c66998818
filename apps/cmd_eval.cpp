// lidar-denoise eval: point-wise snow scores of a filter on a labelled dataset.

#include <CLI/CLI.hpp>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <functional>
#include <iostream>
#include <limits>
#include <memory>
#include <nlohmann/json.hpp>
#include <numbers>
#include <optional>
#include <stdexcept>
#include <string>
#include <vector>

#include "commands.hpp"
#include "ldn/core/dataset/evaluation.hpp"
#include "ldn/core/dataset/rings.hpp"
#include "ldn/drivers/ouster/metadata.hpp"
#include "ldn/drivers/velodyne/calibration.hpp"
#include "ldn/drivers/velodyne/model.hpp"
#include "ldn/viz/pictures.hpp"
#include "progress.hpp"

namespace ldn::apps {

void add_eval_command(CLI::App& app);

std::pair<std::uint32_t, std::uint32_t> parse_frame_range(const std::string& text,
                                                          const std::string& what) {
  const auto bad = [&] {
    return std::invalid_argument(what + " '" + text + "': expected A-B or A (frame numbers)");
  };
  const auto number = [&](const std::string& s) {
    if (s.empty() || s.size() > 9 || s.find_first_not_of("0123456789") != std::string::npos)
      throw bad();
    return static_cast<std::uint32_t>(std::stoul(s));
  };
  const auto dash = text.find('-');
  if (dash == std::string::npos) {
    const auto v = number(text);
    return {v, v};
  }
  const auto a = number(text.substr(0, dash)), b = number(text.substr(dash + 1));
  if (b < a) throw bad();
  return {a, b};
}

namespace {

namespace ds = ldn::core::dataset;
namespace velodyne = ldn::drivers::velodyne;

// A ring table from per-laser elevations in any order; lasers that share an elevation share a
// row (their firings then differ in azimuth only).
ds::RingTable ring_table_of(std::vector<double> elevations_deg, double origin_height_m) {
  std::sort(elevations_deg.begin(), elevations_deg.end(), std::greater<>());
  ds::RingTable table;
  for (const double e : elevations_deg)
    if (table.elevations_deg.empty() || table.elevations_deg.back() - static_cast<float>(e) > 1e-4f)
      table.elevations_deg.push_back(static_cast<float>(e));
  table.origin_height_m = static_cast<float>(origin_height_m);
  return table;
}

ds::RingTable velodyne_rings(const velodyne::Calibration& calibration) {
  std::vector<double> elevations;
  double height = 0.0;
  for (const velodyne::LaserCorrection& l : calibration.lasers) {
    elevations.push_back(l.vert_correction_rad * 180.0 / std::numbers::pi);
    height += l.vert_offset_m;
  }
  return ring_table_of(std::move(elevations),
                       calibration.lasers.empty() ? 0.0 : height / calibration.lasers.size());
}

}  // namespace

std::optional<double> parse_finite_number(const std::string& text) {
  std::size_t used = 0;
  double value = 0.0;
  try {
    value = std::stod(text, &used);
  } catch (const std::exception&) {
    return std::nullopt;
  }
  if (used != text.size() || !std::isfinite(value)) return std::nullopt;
  return value;
}

void apply_intensity_scale_option(const std::string& value, ds::EvalOptions& options,
                                  const std::string& what) {
  if (value == "auto") {
    options.intensity_scale.reset();
    return;
  }
  if (value == "none") {
    options.intensity_scale = 0.0f;
    return;
  }
  const std::optional<double> scale = parse_finite_number(value);
  if (!scale || *scale < 0.0 || *scale > std::numeric_limits<float>::max())
    throw std::invalid_argument(what + " '" + value +
                                "': expected auto, none or a finite number >= 0");
  options.intensity_scale = static_cast<float>(*scale);
}

void apply_rings_option(const std::string& value, bool width_given, ds::EvalOptions& options,
                        const std::string& what) {
  if (value == "auto") {
    options.rings_from_data = true;
    options.columns_from_data = !width_given;
    return;
  }
  std::error_code ec;
  std::optional<ds::RingTable> table;
  if (std::filesystem::is_regular_file(value, ec)) {
    try {
      if (std::filesystem::path(value).extension() == ".json") {
        const auto meta = ldn::drivers::ouster::load_metadata(value);
        // Points are in the sensor frame; the beams meet at the lidar origin above it (mm).
        table =
            ring_table_of(meta.beam_altitude_angles, meta.lidar_to_sensor_transform[11] / 1000.0);
        if (!width_given && meta.columns_per_frame > 0) {
          options.projection.cols = meta.columns_per_frame;
          width_given = true;
        }
      } else {
        table = velodyne_rings(velodyne::load_calibration(value));
      }
    } catch (const std::runtime_error& e) {
      throw std::runtime_error(what + " " + value + ": " + e.what());
    }
  } else if (const auto model = velodyne::model_from_name(value)) {
    if (velodyne::requires_calibration(*model))
      throw std::invalid_argument(what + " " + value + ": the " + velodyne::model_name(*model) +
                                  " has a per-unit calibration: pass its calibration file");
    table = velodyne_rings(velodyne::default_calibration(*model));
  } else {
    throw std::invalid_argument(what + " '" + value +
                                "': expected auto, a calibration file (Velodyne YAML/XML, Ouster "
                                "metadata JSON) or a Velodyne model (VLP-16, VLP-16-HiRes, "
                                "VLP-32C, HDL-32E, VLS-128)");
  }
  options.projection = ds::with_rings(options.projection, *table);
  options.rings_from_data = false;
  options.columns_from_data = !width_given;
}

namespace {

struct EvalArgs {
  ds::EvalOptions options;
  std::string frames;
  std::string layout = "auto";
  std::string collision_rule = "nearest";
  std::string precision = "fp32";
  std::string rings = "uniform";
  std::string intensity_scale = "auto";
  int snow_label = -1;
  bool per_class = false, no_per_class = false;
  bool json = false;
  std::string render;  ///< directory for the pictures of every scan; empty = none
};

// "30-39" or "30": an inclusive range of frame numbers.

// A ratio or a number with `digits` decimals, "n/a" when undefined.
std::string fixed(const std::optional<double>& v, int digits = 3) {
  if (!v) return "n/a";
  char buf[32];
  std::snprintf(buf, sizeof buf, "%.*f", digits, *v);
  return buf;
}

// printf-style formatting onto std::cout (where the eval tests capture the output).
template <typename... Args>
void print(const char* format, Args... args) {
  char line[256];
  std::snprintf(line, sizeof line, format, args...);
  std::cout << line;
}

// Both views of the per-class removal, the classes that lose the most points first.
void print_classes(const ds::EvalResult& r) {
  std::vector<ds::ClassRemoval> all = r.classes_all.classes();
  std::stable_sort(all.begin(), all.end(),
                   [](const ds::ClassRemoval& a, const ds::ClassRemoval& b) {
                     return a.removed > b.removed;
                   });
  std::cout << "  per class (all points, collision rule | only points that won their pixel):\n";
  print("    %-22s %5s %9s %8s %7s | %9s %8s %7s\n", "class", "label", "points", "removed", "%",
        "decided", "removed", "%");
  for (const ds::ClassRemoval& c : all) {
    const char* name = ds::semantic_class_name(c.label, r.layout);
    const ds::ClassRemoval none{c.label, 0, 0};
    const ds::ClassRemoval* decided = r.classes_decided.find(c.label);
    if (decided == nullptr) decided = &none;
    print("    %-22s %5u %9llu %8llu %7s | %9llu %8llu %7s\n", name != nullptr ? name : "?",
          static_cast<unsigned>(c.label), static_cast<unsigned long long>(c.points),
          static_cast<unsigned long long>(c.removed), fixed(c.removed_percent(), 2).c_str(),
          static_cast<unsigned long long>(decided->points),
          static_cast<unsigned long long>(decided->removed),
          fixed(decided->removed_percent(), 2).c_str());
  }
}

void print_text(const ds::EvalResult& r) {
  std::cout << "filter " << r.filter << " on " << r.scans.size() << " scans ("
            << ds::to_string(r.layout) << ", snow label " << r.snow_label << ", jitter "
            << r.jitter_m << " m";
  if (r.filter == "4dn") std::cout << ", intensity scale " << r.intensity_scale;
  std::cout << ")\n";
  const auto& pc = r.projection;
  std::cout << "  projection " << pc.rows << " x " << pc.cols << ": ";
  if (pc.ring_elevations_deg.empty())
    std::cout << "uniform " << pc.fov_up_deg << " to " << pc.fov_down_deg << " deg";
  else
    print("%zu rings %s, %.2f to %.2f deg, apex %.2f m", pc.ring_elevations_deg.size(),
          r.rings_from_data ? "from the scans" : "from the table", pc.ring_elevations_deg.front(),
          pc.ring_elevations_deg.back(), pc.ring_origin_height_m);
  std::cout << (r.columns_from_data ? ", columns from the scans\n" : "\n");
  std::cout << "  snow IoU " << fixed(r.total.iou()) << "  precision " << fixed(r.total.precision())
            << "  recall " << fixed(r.total.recall()) << "  non-snow removed "
            << fixed(r.total.nonsnow_removed_percent(), 2) << " %\n";
  std::cout << "  per-scan IoU min " << fixed(r.scan_iou_min) << "  mean " << fixed(r.scan_iou_mean)
            << "   " << fixed(r.ms_per_scan, 1) << " ms per scan\n";
  std::cout << "  by range:\n";
  for (const auto& b : r.range_bins) {
    char head[48];
    if (std::isfinite(b.max_m))
      std::snprintf(head, sizeof head, "    %5.1f-%5.1f m", b.min_m, b.max_m);
    else
      std::snprintf(head, sizeof head, "    %5.1f-  inf m", b.min_m);
    std::cout << head << "  points " << b.confusion.total() << "  snow "
              << (b.confusion.tp + b.confusion.fn) << "  IoU " << fixed(b.confusion.iou())
              << "  non-snow removed " << fixed(b.confusion.nonsnow_removed_percent(), 2) << " %\n";
  }
  const char* const groups[] = {"single", "nearest of a shared pixel", "farther of a shared pixel"};
  std::cout << "  by return:\n";
  for (std::size_t g = 0; g < ds::kReturnGroups; ++g) {
    const ds::Confusion& c = r.per_return[g];
    print("    %-26s points %8llu  snow %7llu  IoU %s  non-snow removed %s %%\n", groups[g],
          static_cast<unsigned long long>(c.total()), static_cast<unsigned long long>(c.tp + c.fn),
          fixed(c.iou()).c_str(), fixed(c.nonsnow_removed_percent(), 2).c_str());
  }
  if (r.per_class) print_classes(r);
}

}  // namespace

void add_eval_command(CLI::App& app) {
  auto args = std::make_shared<EvalArgs>();
  auto* cmd = app.add_subcommand(
      "eval", "Score a snow filter point by point on a labelled SemanticKITTI/SnowyKITTI dataset");
  cmd->add_option("--dataset", args->options.dataset,
                  "Sequence directory (velodyne/ or snow_velodyne/ inside) or a root with "
                  "sequences/NN/")
      ->required();
  cmd->add_option("--filter", args->options.filter, "Filter to score")
      ->check(CLI::IsMember({"4dn", "dror", "dsor", "lior", "freespace", "freespace+dror"}))
      ->capture_default_str();
  cmd->add_option("--set", args->options.filter_settings,
                  "Classical filter parameter KEY=VALUE, repeatable (e.g. dror.min_neighbours=2, "
                  "dsor.std_multiplier=0.1, freespace.margin_m=0.5; literature defaults)");
  cmd->add_option("--model", args->options.model, "4dn: weights (.safetensors)");
  cmd->add_option("--threads", args->options.threads, "4dn: engine threads")
      ->check(CLI::Range(1, 256))
      ->capture_default_str();
  cmd->add_option("--precision", args->precision,
                  "4dn: fp32, or int8 (needs a model made by `lidar-denoise quantize`)")
      ->check(CLI::IsMember({"fp32", "int8"}))
      ->capture_default_str();
  cmd->add_option("--threshold", args->options.snow_threshold, "4dn: P(snow) threshold")
      ->check(CLI::Range(0.0f, 1.0f))
      ->capture_default_str();
  cmd->add_option("--snow-label", args->snow_label,
                  "Semantic class that is snow (default: 1 for SnowyKITTI, 110 for SemanticKITTI; "
                  "111, accumulated snow, is never noise)")
      ->check(CLI::Range(0, 65535));
  cmd->add_option("--layout", args->layout, "Folder layout")
      ->check(CLI::IsMember({"auto", "semantickitti", "snowykitti"}))
      ->capture_default_str();
  cmd->add_option("--jitter", args->options.jitter_m,
                  "Uniform range noise (+-metres) along each ray before filtering")
      ->check(CLI::Range(0.0f, 10.0f))
      ->capture_default_str();
  cmd->add_option("--collisions", args->collision_rule,
                  "A point that lost its pixel to a nearer one takes the prediction of: nearest "
                  "(the 3x3 neighbour nearest in space) or pixel (its own pixel)")
      ->check(CLI::IsMember({"nearest", "pixel"}))
      ->capture_default_str();
  cmd->add_option("--jitter-seed", args->options.jitter_seed, "Seed of the range noise")
      ->capture_default_str();
  cmd->add_option("--fov-up", args->options.projection.fov_up_deg, "Projection: top, degrees")
      ->capture_default_str();
  cmd->add_option("--fov-down", args->options.projection.fov_down_deg,
                  "Projection: bottom, degrees")
      ->capture_default_str();
  cmd->add_option("--height", args->options.projection.rows, "Projection: rows")
      ->check(CLI::Range(1, 4096))
      ->capture_default_str();
  auto* width = cmd->add_option("--width", args->options.projection.cols, "Projection: columns")
                    ->check(CLI::Range(1, 65536))
                    ->capture_default_str();
  cmd->add_option("--rings", args->rings,
                  "Projection rows: uniform (--fov-up/--fov-down/--height), or one row per ring of "
                  "the sensor's ring table: auto (derived from the scans' elevations), a "
                  "calibration file (Velodyne YAML/XML, Ouster metadata JSON) or a Velodyne model "
                  "name; the columns then come from the sensor unless --width is given")
      ->capture_default_str();
  cmd->add_option("--frames", args->frames, "Inclusive frame-number range, e.g. 30-39");
  cmd->add_option("--intensity-scale", args->intensity_scale, kIntensityScaleHelp)
      ->capture_default_str();
  auto* per_class = cmd->add_flag(
      "--per-class", args->per_class,
      "Report points removed per semantic class (default for the SemanticKITTI layout)");
  cmd->add_flag("--no-per-class", args->no_per_class, "No per-class report")->excludes(per_class);
  cmd->add_flag("--json", args->json, "Print the result as JSON on stdout");
  cmd->add_option("--render", args->render,
                  "Write PNG pictures of every scan to this directory (created): before/after, "
                  "bird's-eye view and TP/FP/FN (see `render --help`)");
  cmd->callback([args, width] {
    ds::EvalOptions options = args->options;
    if (args->rings != "uniform")
      apply_rings_option(args->rings, width->count() > 0, options, "eval: --rings");
    if (!args->frames.empty()) options.frames = parse_frame_range(args->frames, "eval: --frames");
    apply_intensity_scale_option(args->intensity_scale, options, "eval: --intensity-scale");
    options.precision = *core::nn::precision_from_name(args->precision);  // CLI11 checked it
    if (args->per_class || args->no_per_class) options.per_class = args->per_class;
    if (args->snow_label >= 0) options.snow_label = static_cast<std::uint16_t>(args->snow_label);
    if (args->layout == "semantickitti") options.layout = ds::Layout::kSemanticKitti;
    if (args->layout == "snowykitti") options.layout = ds::Layout::kSnowyKitti;
    options.collisions = args->collision_rule == "pixel" ? ds::CollisionRule::kPixel
                                                         : ds::CollisionRule::kNearest;
    std::vector<std::filesystem::path> pictures;
    if (!args->render.empty()) {
      std::filesystem::create_directories(args->render);
      options.scan_observer = [&](const ds::ScoredScan& scan) {
        (void)viz::write_scan_pictures(scan, args->render,
                                       viz::scan_stem(scan.sequence, scan.frame), {}, pictures);
      };
    }
    std::unique_ptr<ProgressBar> progress;
    const ds::EvalResult result = ds::evaluate(options, [&](std::size_t done, std::size_t total) {
      if (!progress) progress = std::make_unique<ProgressBar>("eval " + options.filter, total);
      progress->update(done);
    });
    if (progress) progress->finish();
    if (args->json) {
      nlohmann::json j = ds::to_json(result);
      if (!args->render.empty()) {
        j["render"] = nlohmann::json::array();
        for (const auto& p : pictures) j["render"].push_back(p.string());
      }
      std::cout << j.dump(2) << "\n";
    } else {
      print_text(result);
      if (!args->render.empty())
        std::cout << "  wrote " << pictures.size() << " pictures to " << args->render << "\n";
    }
    std::cout.flush();
  });
}

}  // namespace ldn::apps
