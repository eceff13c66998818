#pragma once
/// @file evaluation.hpp
/// @brief Point-wise snow segmentation scores of a filter (classical or 4DenoiseNet) on a
/// labelled dataset: what `lidar-denoise eval` runs.
///
/// Per scan: read (padding and invalid points removed, see kitti.hpp), optionally jitter the
/// ranges, project with the paper's spherical projection (or the sensor's ring table, given or
/// derived from the scans, see rings.hpp), run the filter on the range image,
/// and give every input point the prediction of the pixel it landed in. A point that lost its
/// pixel to a nearer point (a collision) takes, by default, the prediction of the pixel in the
/// 3 x 3 neighbourhood whose point is nearest to it in space (its own pixel included): a wall
/// point hidden behind a flake in the same pixel is voted non-snow by its wall neighbours, as a
/// kNN post-processing would (CollisionRule::kNearest); CollisionRule::kPixel gives it its
/// pixel's prediction instead. Exact duplicates always take their pixel's prediction. A point
/// the projector dropped is predicted non-snow (kept). Every point read is
/// scored. The previous scan of a temporal filter (and of the network) is the preceding frame
/// number of the same sequence, read even when it is outside the selected frame range, so that
/// results do not depend on the selection; without it, a scan is a stream start.
/// Offline tool code: allocates freely and throws std::runtime_error / std::invalid_argument
/// with a clear message. Not thread-safe.

#include <array>
#include <cstdint>
#include <filesystem>
#include <functional>
#include <nlohmann/json_fwd.hpp>
#include <optional>
#include <span>
#include <string>
#include <vector>

#include "ldn/core/dataset/kitti.hpp"
#include "ldn/core/nn/engine.hpp"
#include "ldn/core/nn/projection.hpp"

namespace ldn::core::dataset {

/// Binary confusion counts with snow as the positive class.
struct Confusion {
  std::uint64_t tp = 0, fp = 0, fn = 0, tn = 0;

  void add(bool truth_snow, bool predicted_snow) noexcept {
    if (truth_snow)
      predicted_snow ? ++tp : ++fn;
    else
      predicted_snow ? ++fp : ++tn;
  }
  Confusion& operator+=(const Confusion& o) noexcept {
    tp += o.tp, fp += o.fp, fn += o.fn, tn += o.tn;
    return *this;
  }
  [[nodiscard]] std::uint64_t total() const noexcept { return tp + fp + fn + tn; }
  /// tp / (tp + fp + fn); nullopt when there is neither snow nor a snow prediction.
  [[nodiscard]] std::optional<double> iou() const noexcept;
  [[nodiscard]] std::optional<double> precision() const noexcept;  ///< tp / (tp + fp)
  [[nodiscard]] std::optional<double> recall() const noexcept;     ///< tp / (tp + fn)
  /// Percent of the non-snow points the filter removed: 100 fp / (fp + tn).
  [[nodiscard]] std::optional<double> nonsnow_removed_percent() const noexcept;
};

/// Points of one semantic class and how many of them a filter removed.
struct ClassRemoval {
  std::uint16_t label = 0;
  std::uint64_t points = 0;
  std::uint64_t removed = 0;
  /// 100 removed / points; nullopt without points.
  [[nodiscard]] std::optional<double> removed_percent() const noexcept;
};

/// Per-class removal counts, summed over scans.
class ClassTally {
 public:
  void add(std::uint32_t label, bool removed);
  /// One entry per class seen, by ascending label.
  [[nodiscard]] const std::vector<ClassRemoval>& classes() const noexcept { return classes_; }
  /// The entry of `label`, or nullptr when no point of that class was seen.
  [[nodiscard]] const ClassRemoval* find(std::uint16_t label) const noexcept;

 private:
  ClassRemoval& entry(std::uint16_t label);  ///< inserted, in label order, when new
  std::vector<ClassRemoval> classes_;
};

/// Which return of its pixel a point is, once the scan is projected: the only point of its
/// pixel, the nearest of a pixel that several points share (the one the filter sees), or a
/// farther one (with dual return, mostly the second return behind a nearer echo).
enum class ReturnGroup : std::uint8_t { kSingle = 0, kNearest = 1, kFarther = 2 };
inline constexpr std::size_t kReturnGroups = 3;

[[nodiscard]] const char* to_string(ReturnGroup group) noexcept;

/// Uniform range noise in [-amplitude_m, +amplitude_m] along each point's ray (the direction is
/// kept exactly; only the range changes), from a deterministic generator seeded by `seed`.
/// A point whose range would drop to <= 0 keeps a tiny positive range. No allocation.
void apply_range_jitter(std::span<Point> points, float amplitude_m, std::uint64_t seed) noexcept;

/// The seed apply_range_jitter gets for one frame: a function of the run's seed, the sequence
/// name and the frame number only, so a scan is jittered identically as current and previous.
[[nodiscard]] std::uint64_t frame_seed(std::uint64_t seed, const std::string& sequence,
                                       std::uint32_t frame) noexcept;

/// Prediction of a point that lost its pixel to a nearer point (see the file comment).
enum class CollisionRule : std::uint8_t { kNearest, kPixel };

[[nodiscard]] const char* to_string(CollisionRule rule) noexcept;

/// One scored scan as evaluate() saw it, for pictures of it (`eval --render`, `render`).
/// Valid only during the ScanObserver call.
struct ScoredScan {
  const std::string& sequence;
  std::uint32_t frame = 0;
  const RangeImage& image;                       ///< the projected scan the filter ran on
  std::span<const Point> points;                 ///< every scored point
  std::span<const std::int32_t> pixel_of_point;  ///< layer-0 pixel per point, -1 = dropped
  /// Per layer-0 pixel: the point the filter saw there (the nearest), -1 = none.
  std::span<const std::int32_t> pixel_winner;
  std::span<const std::uint8_t> truth;       ///< per point: 1 = labelled snow
  std::span<const std::uint8_t> predicted;   ///< per point: 1 = removed (collision rule)
  std::span<const std::uint8_t> pixel_snow;  ///< per pixel: the filter's decision
  std::span<const float> pixel_score;  ///< per pixel: P(snow) (4dn) or the filter's snow score
};
using ScanObserver = std::function<void(const ScoredScan&)>;

struct EvalOptions {
  std::filesystem::path dataset;
  std::optional<Layout> layout;  ///< detected from the folders when not set
  /// "4dn", "dror", "dsor", "lior", "freespace" or "freespace+dror".
  std::string filter = "dror";
  /// Classical filters: "KEY=VALUE" parameter overrides, e.g. "dror.min_neighbours=2" (see
  /// filters::apply_setting); literature defaults otherwise.
  std::vector<std::string> filter_settings;
  std::filesystem::path model;                     ///< 4dn: safetensors weights (required)
  int threads = 1;                                 ///< 4dn: engine threads
  float snow_threshold = 0.5f;                     ///< 4dn: P(snow) above which a pixel is snow
  nn::Precision precision = nn::Precision::kFp32;  ///< 4dn: int8 needs a quantized model
  /// 4dn, networks that read intensity: nn::EngineConfig::intensity_scale. Not set: the
  /// SnowyKITTI layout's intensity is a simulation artefact and unknown (0); otherwise 255 when
  /// no intensity of the first selected scan exceeds 1 (0..1 reflectance, as KITTI stores it),
  /// else 1 (0..255).
  std::optional<float> intensity_scale;
  /// 4dn, fp32: sees the network's activations of every scan (calibration for quantize).
  nn::ActivationObserver activation_observer;
  /// The positive class; default_snow_label(layout) when not set. Only this class is snow: 111
  /// (accumulated snow) stays non-snow when 110 is the snow label.
  std::optional<std::uint16_t> snow_label;
  /// Per-class removal counts; on by default for the SemanticKITTI layout, whose labels carry
  /// the SemanticKITTI classes.
  std::optional<bool> per_class;
  float jitter_m = 0.0f;  ///< 0 = off
  CollisionRule collisions = CollisionRule::kNearest;
  std::uint64_t jitter_seed = 1;
  nn::ProjectionConfig projection;  ///< defaults: HDL-64E / SnowyKITTI, 64 x 2048, +3 / -25 deg
  /// Rows from the data: the ring table derive_ring_table() finds in up to 4 of the selected
  /// scans (spread over the selection) replaces projection's rows and ring table. For 4dn, an
  /// odd ring count (given or derived) gets one empty row below the last ring: the network
  /// needs an even number of rows.
  bool rings_from_data = false;
  /// Columns from the data: the median of derive_columns() on each of those scans replaces
  /// projection.cols.
  bool columns_from_data = false;
  /// Inclusive frame-number range; every frame when not set.
  std::optional<std::pair<std::uint32_t, std::uint32_t>> frames;
  /// Called after each scan is scored.
  ScanObserver scan_observer;
  /// Upper edges of the range bins (metres, ascending); a last bin to infinity is added.
  std::vector<float> range_bin_edges = {2.0f, 5.0f, 10.0f, 20.0f, 40.0f};
};

struct ScanResult {
  std::string sequence;
  std::uint32_t frame = 0;
  Confusion confusion;
  std::size_t points = 0;      ///< scored points
  std::size_t collisions = 0;  ///< points that shared a pixel with a nearer one
  std::size_t dropped = 0;     ///< points the projector could not draw
  std::size_t padding = 0;     ///< padding slots skipped
  std::size_t invalid = 0;     ///< invalid points skipped (not scored)
  double ms = 0;               ///< projection + filter (or network), file I/O excluded
  bool has_previous = false;   ///< the temporal input was the preceding frame
};

struct RangeBin {
  float min_m = 0, max_m = 0;  ///< [min, max) of the point's range; max = inf for the last
  Confusion confusion;
};

struct EvalResult {
  std::string filter;
  std::vector<std::string> filter_settings;
  Layout layout = Layout::kSemanticKitti;
  std::uint16_t snow_label = 0;
  float jitter_m = 0;
  float intensity_scale = 0;  ///< 4dn: the resolved EvalOptions::intensity_scale
  CollisionRule collisions = CollisionRule::kNearest;
  nn::ProjectionConfig projection;  ///< the projection used, derived rows and columns included
  bool rings_from_data = false, columns_from_data = false;
  Confusion total;
  std::vector<ScanResult> scans;
  std::vector<RangeBin> range_bins;
  /// Scores of each return group (see ReturnGroup), indexed by it. Together they hold every
  /// projected point (the projector's dropped points are in none).
  std::array<Confusion, kReturnGroups> per_return;
  bool per_class = false;  ///< the per-class tallies below were kept
  /// Only the points that won their pixel: the filter's own decisions.
  ClassTally classes_decided;
  /// Every point, with the collision rule.
  ClassTally classes_all;
  /// Every projected point, with the collision rule, by return group.
  std::array<ClassTally, kReturnGroups> classes_by_return;
  std::optional<double> scan_iou_min, scan_iou_mean;  ///< over scans where IoU is defined
  double ms_per_scan = 0;
};

/// Called after each scored scan with (done, total).
using EvalProgress = std::function<void(std::size_t, std::size_t)>;

/// Runs the evaluation. Throws std::invalid_argument for a bad option (unknown filter, 4dn
/// without a model, empty frame selection) and std::runtime_error for data problems (a scan
/// without labels, unreadable files), naming the file.
[[nodiscard]] EvalResult evaluate(const EvalOptions& options, const EvalProgress& progress = {});

/// The result as JSON: snow_iou, precision, recall, nonsnow_removed (percent), scans,
/// ms_per_scan, points, tp/fp/fn/tn, scan_iou_min/mean, range_bins[], projection{rows, cols,
/// rings ("uniform", "table" or "data"), fov_up_deg/fov_down_deg or ring_elevations_deg[] and
/// ring_origin_height_m, columns ("given": the option or the sensor's metadata, or "data")}, per_return{single,
/// nearest, farther}, per_scan[], the settings and, when kept, per_class {decided[], all[],
/// by_return{single[], nearest[], farther[]}} with {label, name, points, removed, removed_pct}
/// per class; undefined ratios are null.
[[nodiscard]] nlohmann::json to_json(const EvalResult& result);

}  // namespace ldn::core::dataset
