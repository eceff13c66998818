#include "ldn/core/dataset/evaluation.hpp"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <limits>
#include <memory>
#include <nlohmann/json.hpp>
#include <stdexcept>

#include "ldn/core/dataset/rings.hpp"
#include "ldn/core/filters/classical.hpp"
#include "ldn/core/filters/snow_filter.hpp"
#include "ldn/core/nn/engine.hpp"
#include "ldn/core/nn/returns.hpp"
#include "ldn/core/nn/weights.hpp"

namespace ldn::core::dataset {

namespace {

std::optional<double> ratio(std::uint64_t num, std::uint64_t den) noexcept {
  if (den == 0) return std::nullopt;
  return static_cast<double>(num) / static_cast<double>(den);
}

// splitmix64: tiny, fast, and the same sequence on every platform (unlike std distributions).
std::uint64_t splitmix64(std::uint64_t& state) noexcept {
  std::uint64_t z = (state += 0x9E3779B97F4A7C15ull);
  z = (z ^ (z >> 30)) * 0xBF58476D1CE4E5B9ull;
  z = (z ^ (z >> 27)) * 0x94D049BB133111EBull;
  return z ^ (z >> 31);
}

// What turns a projected range image into a per-pixel snow decision.
class Predictor {
 public:
  virtual ~Predictor() = default;
  // A new stream starts (no usable previous scan).
  virtual void reset() {}
  // `previous` is the preceding scan when there is one. Writes one 0/1 per layer-0 pixel.
  virtual void predict(const RangeImage& current, const RangeImage* previous,
                       std::span<std::uint8_t> pixel_snow) = 0;
  // Sees a scan that is only context for the next one (the network keeps its own history).
  virtual void observe(const RangeImage& /*scan*/) {}
  // Per pixel of the last predict(): P(snow) or the filter's snow score.
  [[nodiscard]] virtual std::span<const float> scores() const = 0;
};

class ClassicalPredictor final : public Predictor {
 public:
  ClassicalPredictor(std::unique_ptr<filters::SnowFilter> filter, const RangeImageGeometry& g)
      : filter_(std::move(filter)), score_(g.pixels()) {
    filter_->prepare(g);
  }
  void predict(const RangeImage& current, const RangeImage* previous,
               std::span<std::uint8_t> pixel_snow) override {
    const filters::FilterStatus s = filter_->filter(current, previous, score_, pixel_snow);
    if (s != filters::FilterStatus::kOk)
      throw std::runtime_error(std::string("eval: filter ") + std::string(filter_->name()) +
                               " failed: " + filters::to_string(s));
  }
  [[nodiscard]] std::span<const float> scores() const override { return score_; }

 private:
  std::unique_ptr<filters::SnowFilter> filter_;
  std::vector<float> score_;
};

class NetworkPredictor final : public Predictor {
 public:
  NetworkPredictor(const EvalOptions& o, const RangeImageGeometry& g, float intensity_scale)
      : threshold_(o.snow_threshold) {
    const nn::Weights weights = nn::load_weights(o.model);
    nn::EngineConfig config;
    config.geometry = g;
    config.threads = o.threads;
    config.snow_threshold = o.snow_threshold;
    config.precision = o.precision;
    config.intensity_scale = intensity_scale;
    engine_ = nn::Engine::create(weights, config);
    if (o.activation_observer) engine_->set_activation_observer(o.activation_observer);
  }
  void reset() override { engine_->reset(); }
  void observe(const RangeImage& scan) override { run(scan); }
  void predict(const RangeImage& current, const RangeImage* /*previous*/,
               std::span<std::uint8_t> pixel_snow) override {
    run(current);
    const std::span<const float> p = engine_->snow_probability();
    const std::size_t n = std::min(p.size(), pixel_snow.size());
    for (std::size_t i = 0; i < n; ++i) pixel_snow[i] = nn::is_snow(p[i], threshold_) ? 1 : 0;
  }
  [[nodiscard]] std::span<const float> scores() const override {
    return engine_->snow_probability();
  }

 private:
  void run(const RangeImage& scan) {
    if (engine_->run(scan) != nn::RunStatus::kOk)
      throw std::runtime_error("eval: 4dn: range image geometry differs from the engine's");
  }
  std::unique_ptr<nn::Engine> engine_;
  float threshold_;
};

// One scan read, jittered and projected.
struct Prepared {
  Scan scan;
  std::vector<std::int32_t> pixel_of_point;
  ProjectionStats stats;
};

class ScanLoader {
 public:
  ScanLoader(const Dataset& ds, const EvalOptions& o, const nn::ProjectionConfig& projection)
      : ds_(ds),
        options_(o),
        projection_(projection),
        projector_(std::make_unique<nn::SphericalProjector>(projection_, capacity_)) {}

  // Reads `frame` into `out` and projects it into `image`; returns the projection time in ms.
  // `ranges`, when given, receives each point's range as read (before any jitter).
  double load(const FrameRef& frame, Prepared& out, RangeImage& image, bool need_labels,
              std::vector<float>* ranges = nullptr) {
    out.scan = ds_.read(frame);
    if (need_labels && out.scan.labels.size() != out.scan.points.size())
      throw std::runtime_error(frame.labels.string() +
                               ": label file missing (eval needs labelled scans)");
    if (ranges != nullptr) {
      ranges->resize(out.scan.points.size());
      for (std::size_t i = 0; i < out.scan.points.size(); ++i) {
        const Point& p = out.scan.points[i];
        (*ranges)[i] = std::sqrt(p.x * p.x + p.y * p.y + p.z * p.z);
      }
    }
    if (options_.jitter_m > 0.0f)
      apply_range_jitter(out.scan.points, options_.jitter_m,
                         frame_seed(options_.jitter_seed, frame.sequence, frame.index));
    if (out.scan.points.size() > capacity_) {
      // Offline tool: growing the projector here is fine (never in the real-time path).
      capacity_ = std::max(out.scan.points.size(), 2 * capacity_);
      projector_ = std::make_unique<nn::SphericalProjector>(projection_, capacity_);
    }
    out.pixel_of_point.assign(out.scan.points.size(), -1);
    const auto t0 = std::chrono::steady_clock::now();
    const auto stats = project_scan(*projector_, out.scan.points, image, out.pixel_of_point);
    const auto t1 = std::chrono::steady_clock::now();
    if (!stats) throw std::runtime_error(frame.points.string() + ": projection failed");
    out.stats = *stats;
    return std::chrono::duration<double, std::milli>(t1 - t0).count();
  }

 private:
  const Dataset& ds_;
  const EvalOptions& options_;
  nn::ProjectionConfig projection_;
  std::size_t capacity_ = 131072;
  std::unique_ptr<nn::SphericalProjector> projector_;
};

nlohmann::json opt(const std::optional<double>& v) {
  return v ? nlohmann::json(*v) : nlohmann::json(nullptr);
}

nlohmann::json confusion_json(const Confusion& c) {
  return {{"snow_iou", opt(c.iou())},
          {"precision", opt(c.precision())},
          {"recall", opt(c.recall())},
          {"nonsnow_removed", opt(c.nonsnow_removed_percent())},
          {"points", c.total()},
          {"tp", c.tp},
          {"fp", c.fp},
          {"fn", c.fn},
          {"tn", c.tn}};
}

}  // namespace

std::optional<double> ClassRemoval::removed_percent() const noexcept {
  const auto r = ratio(removed, points);
  return r ? std::optional<double>(100.0 * *r) : std::nullopt;
}

namespace {

// Where `label` is, or belongs, in a label-ordered class list.
template <typename Classes>
auto class_position(Classes& classes, std::uint16_t label) {
  return std::lower_bound(classes.begin(), classes.end(), label,
                          [](const ClassRemoval& e, std::uint16_t l) { return e.label < l; });
}

}  // namespace

ClassRemoval& ClassTally::entry(std::uint16_t label) {
  auto it = class_position(classes_, label);
  if (it == classes_.end() || it->label != label)
    it = classes_.insert(it, ClassRemoval{label, 0, 0});
  return *it;
}

void ClassTally::add(std::uint32_t label, bool removed) {
  ClassRemoval& e = entry(semantic_class(label));
  ++e.points;
  e.removed += removed ? 1 : 0;
}

const ClassRemoval* ClassTally::find(std::uint16_t label) const noexcept {
  const auto it = class_position(classes_, label);
  return it != classes_.end() && it->label == label ? &*it : nullptr;
}

const char* to_string(ReturnGroup group) noexcept {
  switch (group) {
    case ReturnGroup::kSingle: return "single";
    case ReturnGroup::kNearest: return "nearest";
    case ReturnGroup::kFarther: return "farther";
  }
  return "?";
}

std::optional<double> Confusion::iou() const noexcept { return ratio(tp, tp + fp + fn); }
std::optional<double> Confusion::precision() const noexcept { return ratio(tp, tp + fp); }
std::optional<double> Confusion::recall() const noexcept { return ratio(tp, tp + fn); }
std::optional<double> Confusion::nonsnow_removed_percent() const noexcept {
  const auto r = ratio(fp, fp + tn);
  return r ? std::optional<double>(100.0 * *r) : std::nullopt;
}

void apply_range_jitter(std::span<Point> points, float amplitude_m, std::uint64_t seed) noexcept {
  if (!(amplitude_m > 0.0f)) return;
  std::uint64_t state = seed;
  for (Point& p : points) {
    // 24 random bits -> u in [0, 1), exactly representable in float.
    const float u = static_cast<float>(splitmix64(state) >> 40) * (1.0f / 16777216.0f);
    const float noise = (2.0f * u - 1.0f) * amplitude_m;
    const float r = std::sqrt(p.x * p.x + p.y * p.y + p.z * p.z);
    if (!(r > 0.0f) || !std::isfinite(r)) continue;
    const float jittered = std::max(r + noise, 1e-3f * r);
    const float scale = jittered / r;
    p.x *= scale;
    p.y *= scale;
    p.z *= scale;
  }
}

std::uint64_t frame_seed(std::uint64_t seed, const std::string& sequence,
                         std::uint32_t frame) noexcept {
  std::uint64_t h = 0xCBF29CE484222325ull;  // FNV-1a over the sequence name
  for (const char c : sequence) {
    h ^= static_cast<unsigned char>(c);
    h *= 0x100000001B3ull;
  }
  std::uint64_t state = seed ^ h ^ (static_cast<std::uint64_t>(frame) << 32);
  return splitmix64(state);
}

const char* to_string(CollisionRule rule) noexcept {
  return rule == CollisionRule::kPixel ? "pixel" : "nearest";
}

namespace {

/// The image shows `p` in `pixel`: `p` won it (or is an exact duplicate of the point that did).
bool shows(const RangeImage& image, std::size_t pixel, const Point& p) noexcept {
  return image.x_m[pixel] == p.x && image.y_m[pixel] == p.y && image.z_m[pixel] == p.z;
}

/// For a point that lost pixel `px` to a nearer one: the pixel of the 3 x 3 neighbourhood
/// (columns wrap around the rotation) whose point lies nearest to it, or -1 (kept) when that
/// point is farther than nn::kMaxVoteDistanceM. The point that won `px` (same coordinates)
/// keeps `px`.
std::int32_t nearest_pixel(const RangeImage& image, const Point& p, std::int32_t px) {
  if (shows(image, static_cast<std::size_t>(px), p)) return px;
  // The product decides a pixel's other returns with the same rule (returns.hpp).
  const std::size_t voter = nn::voting_pixel(image, static_cast<std::size_t>(px), p.x, p.y, p.z);
  return voter == nn::kNoVotingPixel ? -1 : static_cast<std::int32_t>(voter);
}

/// For every pixel: the point it shows (the one whose coordinates the image holds; of exact
/// duplicates, the last) or -1, and how many points landed in it.
void mark_pixel_winners(const RangeImage& image, std::span<const Point> points,
                        std::span<const std::int32_t> pixel_of_point,
                        std::span<std::int32_t> winner, std::span<std::uint32_t> count) {
  std::fill(winner.begin(), winner.end(), -1);
  std::fill(count.begin(), count.end(), 0u);
  for (std::size_t i = 0; i < points.size(); ++i) {
    if (pixel_of_point[i] < 0) continue;
    const auto px = static_cast<std::size_t>(pixel_of_point[i]);
    ++count[px];
    if (shows(image, px, points[i])) winner[px] = static_cast<std::int32_t>(i);
  }
}

// The scans rings and columns are derived from: up to 4, spread over the selection.
constexpr std::size_t kRingScans = 4;

/// options.projection, with the rows and columns the options take from the data.
nn::ProjectionConfig projection_for(const Dataset& ds, std::span<const FrameRef* const> selected,
                                    const EvalOptions& options) {
  nn::ProjectionConfig pc = options.projection;
  if (!options.rings_from_data && !options.columns_from_data) return pc;
  std::vector<Scan> scans;
  std::vector<Point> points;
  const std::size_t n = std::min(kRingScans, selected.size());
  for (std::size_t k = 0; k < n; ++k) {
    scans.push_back(ds.read(*selected[n == 1 ? 0 : k * (selected.size() - 1) / (n - 1)]));
    points.insert(points.end(), scans.back().points.begin(), scans.back().points.end());
  }
  try {
    if (options.rings_from_data) pc = with_rings(pc, derive_ring_table(points));
    if (options.columns_from_data) {
      // Scan by scan: the firings of two rotations interleave in azimuth.
      std::vector<std::uint32_t> columns;
      for (const Scan& scan : scans) columns.push_back(derive_columns(scan.points, pc));
      std::sort(columns.begin(), columns.end());
      pc.cols = columns[columns.size() / 2];
    }
  } catch (const std::runtime_error& e) {
    throw std::runtime_error("eval: " + options.dataset.string() + ": " + e.what());
  }
  return pc;
}

/// EvalOptions::intensity_scale, resolved for this dataset.
float intensity_scale_for(const Dataset& ds, const FrameRef& first, const EvalOptions& options) {
  if (options.intensity_scale) {
    if (!(*options.intensity_scale >= 0.0f) || !std::isfinite(*options.intensity_scale))
      throw std::invalid_argument("eval: --intensity-scale must be finite and >= 0");
    return *options.intensity_scale;
  }
  if (ds.layout() == Layout::kSnowyKitti) return 0.0f;
  const Scan scan = ds.read(first);
  const bool reflectance = std::all_of(scan.points.begin(), scan.points.end(),
                                       [](const Point& p) { return !(p.intensity > 1.0f); });
  return reflectance ? 255.0f : 1.0f;
}

/// The network needs an even number of rows: an odd ring count gets an empty row below the
/// last ring.
nn::ProjectionConfig network_rows(nn::ProjectionConfig pc, const EvalOptions& options) {
  if (options.filter == "4dn" && !pc.ring_elevations_deg.empty() && pc.rows % 2 != 0) ++pc.rows;
  return pc;
}

}  // namespace

namespace {

// The filter or network that decides per pixel.
std::unique_ptr<Predictor> make_predictor(const EvalOptions& options,
                                          const RangeImageGeometry& geometry,
                                          float intensity_scale) {
  if (options.filter == "4dn") {
    if (options.model.empty())
      throw std::invalid_argument("eval: --filter 4dn needs --model FILE (safetensors weights)");
    return std::make_unique<NetworkPredictor>(options, geometry, intensity_scale);
  }
  filters::FilterSettings settings;
  for (const std::string& assignment : options.filter_settings)
    filters::apply_setting(settings, assignment);
  auto filter = filters::make_filter(options.filter, settings);
  if (!filter)
    throw std::invalid_argument("eval: unknown filter '" + options.filter +
                                "' (expected 4dn, dror, dsor, lior, freespace or "
                                "freespace+dror)");
  return std::make_unique<ClassicalPredictor>(std::move(filter), geometry);
}

// The result before any scan is scored: the settings, and empty range bins.
EvalResult empty_result(const EvalOptions& options, const Dataset& ds,
                        const nn::ProjectionConfig& pc) {
  EvalResult result;
  result.filter = options.filter;
  result.filter_settings = options.filter_settings;
  result.layout = ds.layout();
  result.snow_label = options.snow_label.value_or(default_snow_label(ds.layout()));
  result.jitter_m = options.jitter_m;
  result.collisions = options.collisions;
  result.per_class = options.per_class.value_or(ds.layout() == Layout::kSemanticKitti);
  result.projection = pc;
  result.rings_from_data = options.rings_from_data;
  result.columns_from_data = options.columns_from_data;
  float lo = 0.0f;
  for (const float edge : options.range_bin_edges) {
    result.range_bins.push_back({lo, edge, {}});
    lo = edge;
  }
  result.range_bins.push_back({lo, std::numeric_limits<float>::infinity(), {}});
  return result;
}

}  // namespace

EvalResult evaluate(const EvalOptions& options, const EvalProgress& progress) {
  const Dataset ds = Dataset::open(options.dataset, options.layout);
  if (!(options.jitter_m >= 0.0f) || !std::isfinite(options.jitter_m))
    throw std::invalid_argument("eval: --jitter must be a finite, non-negative number of metres");
  if (options.range_bin_edges.size() > 64)
    throw std::invalid_argument("eval: at most 64 range bin edges");
  for (std::size_t i = 0; i < options.range_bin_edges.size(); ++i)
    if (!(options.range_bin_edges[i] > (i ? options.range_bin_edges[i - 1] : 0.0f)))
      throw std::invalid_argument("eval: range bin edges must be positive and ascending");
  std::vector<const FrameRef*> selected;
  for (const FrameRef& f : ds.frames())
    if (!options.frames || (f.index >= options.frames->first && f.index <= options.frames->second))
      selected.push_back(&f);
  if (selected.empty())
    throw std::invalid_argument("eval: no frames of " + options.dataset.string() +
                                " in the selected range");
  const nn::ProjectionConfig pc = network_rows(projection_for(ds, selected, options), options);
  try {
    nn::validate_projection(pc);
  } catch (const std::invalid_argument& e) {
    throw std::invalid_argument(std::string("eval: ") + e.what());
  }

  const RangeImageGeometry geometry{pc.rows, pc.cols, 1};
  const float intensity_scale =
      options.filter == "4dn" ? intensity_scale_for(ds, *selected.front(), options) : 0.0f;
  const std::unique_ptr<Predictor> predictor = make_predictor(options, geometry, intensity_scale);
  EvalResult result = empty_result(options, ds, pc);
  result.intensity_scale = intensity_scale;

  ScanLoader loader(ds, options, pc);
  RangeImage current(geometry), previous(geometry);
  Prepared cur, context;
  std::vector<std::uint8_t> pixel_snow(geometry.pixels_per_layer());
  std::vector<std::uint8_t> bin_of_point;
  std::vector<float> ranges;
  std::vector<std::int32_t> pixel_winner(geometry.pixels_per_layer());
  std::vector<std::uint32_t> points_in_pixel(geometry.pixels_per_layer());
  std::vector<std::uint8_t> truth_of_point, predicted_of_point;
  const FrameRef* last = nullptr;  // frame whose image `previous` holds
  double total_ms = 0.0;
  double iou_sum = 0.0;
  std::size_t iou_count = 0;

  for (std::size_t s = 0; s < selected.size(); ++s) {
    const FrameRef& frame = *selected[s];
    bool has_previous = false;
    if (frame.index > 0) {
      if (last != nullptr && last->sequence == frame.sequence && last->index + 1 == frame.index) {
        has_previous = true;
      } else if (const FrameRef* pred = ds.find(frame.sequence, frame.index - 1)) {
        (void)loader.load(*pred, context, previous, false);
        predictor->reset();
        predictor->observe(previous);
        has_previous = true;
      }
    }
    if (!has_previous) predictor->reset();

    const double projection_ms = loader.load(frame, cur, current, true, &ranges);
    bin_of_point.resize(ranges.size());
    for (std::size_t i = 0; i < ranges.size(); ++i) {
      std::size_t b = 0;
      while (b + 1 < result.range_bins.size() && !(ranges[i] < result.range_bins[b].max_m)) ++b;
      bin_of_point[i] = static_cast<std::uint8_t>(b);
    }
    const auto t0 = std::chrono::steady_clock::now();
    predictor->predict(current, has_previous ? &previous : nullptr, pixel_snow);
    const auto t1 = std::chrono::steady_clock::now();

    ScanResult sr;
    sr.sequence = frame.sequence;
    sr.frame = frame.index;
    sr.points = cur.scan.points.size();
    sr.collisions = cur.stats.collisions;
    sr.dropped = cur.stats.dropped;
    sr.padding = cur.scan.padding_slots;
    sr.invalid = cur.scan.invalid_points;
    sr.has_previous = has_previous;
    sr.ms = projection_ms + std::chrono::duration<double, std::milli>(t1 - t0).count();
    mark_pixel_winners(current, cur.scan.points, cur.pixel_of_point, pixel_winner, points_in_pixel);
    truth_of_point.resize(cur.scan.points.size());
    predicted_of_point.resize(cur.scan.points.size());
    for (std::size_t i = 0; i < cur.scan.points.size(); ++i) {
      const std::int32_t own = cur.pixel_of_point[i];
      std::int32_t px = own;
      if (px >= 0 && options.collisions == CollisionRule::kNearest)
        px = nearest_pixel(current, cur.scan.points[i], px);
      const bool predicted = px >= 0 && pixel_snow[static_cast<std::size_t>(px)] != 0;
      const std::uint32_t label = cur.scan.labels[i];
      const bool truth = is_snow(label, result.snow_label);
      sr.confusion.add(truth, predicted);
      truth_of_point[i] = truth ? 1 : 0;
      predicted_of_point[i] = predicted ? 1 : 0;
      result.range_bins[bin_of_point[i]].confusion.add(truth, predicted);
      if (result.per_class) result.classes_all.add(label, predicted);
      if (own < 0) continue;
      const auto at = static_cast<std::size_t>(own);
      const bool decided = pixel_winner[at] == static_cast<std::int32_t>(i);
      const ReturnGroup group = points_in_pixel[at] == 1 ? ReturnGroup::kSingle
                                : decided                ? ReturnGroup::kNearest
                                                         : ReturnGroup::kFarther;
      result.per_return[static_cast<std::size_t>(group)].add(truth, predicted);
      if (!result.per_class) continue;
      result.classes_by_return[static_cast<std::size_t>(group)].add(label, predicted);
      if (decided) result.classes_decided.add(label, predicted);
    }
    if (options.scan_observer)
      options.scan_observer({frame.sequence, frame.index, current, cur.scan.points,
                             cur.pixel_of_point, pixel_winner, truth_of_point, predicted_of_point,
                             pixel_snow, predictor->scores()});
    result.total += sr.confusion;
    total_ms += sr.ms;
    if (const auto iou = sr.confusion.iou()) {
      iou_sum += *iou;
      ++iou_count;
      result.scan_iou_min = std::min(result.scan_iou_min.value_or(1.0), *iou);
    }
    result.scans.push_back(std::move(sr));
    previous.swap(current);
    last = &frame;
    if (progress) progress(s + 1, selected.size());
  }
  result.ms_per_scan = total_ms / static_cast<double>(result.scans.size());
  if (iou_count > 0) result.scan_iou_mean = iou_sum / static_cast<double>(iou_count);
  return result;
}

nlohmann::json to_json(const EvalResult& r) {
  nlohmann::json j = confusion_json(r.total);
  j["filter"] = r.filter;
  j["filter_settings"] = r.filter_settings;
  j["layout"] = to_string(r.layout);
  j["snow_label"] = r.snow_label;
  j["jitter_m"] = r.jitter_m;
  if (r.filter == "4dn") j["intensity_scale"] = r.intensity_scale;
  j["collisions_rule"] = to_string(r.collisions);
  j["scans"] = r.scans.size();
  j["ms_per_scan"] = r.ms_per_scan;
  j["scan_iou_min"] = opt(r.scan_iou_min);
  j["scan_iou_mean"] = opt(r.scan_iou_mean);
  std::size_t collisions = 0, dropped = 0;
  nlohmann::json per_scan = nlohmann::json::array();
  for (const ScanResult& s : r.scans) {
    collisions += s.collisions;
    dropped += s.dropped;
    nlohmann::json e = confusion_json(s.confusion);
    e["sequence"] = s.sequence;
    e["frame"] = s.frame;
    e["collisions"] = s.collisions;
    e["dropped"] = s.dropped;
    e["padding_slots"] = s.padding;
    e["invalid_points"] = s.invalid;
    e["has_previous"] = s.has_previous;
    e["ms"] = s.ms;
    per_scan.push_back(std::move(e));
  }
  j["collisions"] = collisions;
  j["dropped"] = dropped;
  nlohmann::json bins = nlohmann::json::array();
  for (const RangeBin& b : r.range_bins) {
    nlohmann::json e = confusion_json(b.confusion);
    e["min_m"] = b.min_m;
    e["max_m"] = std::isfinite(b.max_m) ? nlohmann::json(b.max_m) : nlohmann::json(nullptr);
    bins.push_back(std::move(e));
  }
  j["range_bins"] = std::move(bins);
  const nn::ProjectionConfig& pc = r.projection;
  nlohmann::json projection = {
      {"rows", pc.rows}, {"cols", pc.cols}, {"columns", r.columns_from_data ? "data" : "given"}};
  if (pc.ring_elevations_deg.empty()) {
    projection["rings"] = "uniform";
    projection["fov_up_deg"] = pc.fov_up_deg;
    projection["fov_down_deg"] = pc.fov_down_deg;
  } else {
    projection["rings"] = r.rings_from_data ? "data" : "table";
    projection["ring_elevations_deg"] = pc.ring_elevations_deg;
    projection["ring_origin_height_m"] = pc.ring_origin_height_m;
  }
  j["projection"] = std::move(projection);
  nlohmann::json per_return;
  for (std::size_t g = 0; g < kReturnGroups; ++g)
    per_return[to_string(static_cast<ReturnGroup>(g))] = confusion_json(r.per_return[g]);
  j["per_return"] = std::move(per_return);
  if (r.per_class) {
    const auto classes = [&](const ClassTally& t) {
      nlohmann::json list = nlohmann::json::array();
      for (const ClassRemoval& c : t.classes()) {
        const char* name = semantic_class_name(c.label, r.layout);
        list.push_back({{"label", c.label},
                        {"name", name != nullptr ? nlohmann::json(name) : nlohmann::json(nullptr)},
                        {"points", c.points},
                        {"removed", c.removed},
                        {"removed_pct", opt(c.removed_percent())}});
      }
      return list;
    };
    nlohmann::json by_return;
    for (std::size_t g = 0; g < kReturnGroups; ++g)
      by_return[to_string(static_cast<ReturnGroup>(g))] = classes(r.classes_by_return[g]);
    j["per_class"] = {{"decided", classes(r.classes_decided)},
                      {"all", classes(r.classes_all)},
                      {"by_return", std::move(by_return)}};
  }
  j["per_scan"] = std::move(per_scan);
  return j;
}

}  // namespace ldn::core::dataset
