#include "ldn/core/dataset/snow_statistics.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <numbers>
#include <stdexcept>
#include <string>
#include <unordered_map>

namespace ldn::core::dataset {
namespace {

constexpr double kCell = 0.5;
constexpr double kBandEdgesDeg[3] = {-6.0, -2.0, 2.0};
constexpr std::size_t kNearest = 5;
constexpr std::size_t kMostlySnow = 3;
/// The k-nearest search stops widening here (16 cells, 8 m); farther neighbours are not looked
/// for (the point is then judged on those found).
constexpr int kMaxSearchCells = 16;

/// Points of one scan bucketed into cubic cells, for radius and nearest-neighbour queries.
class VoxelHashGrid {
 public:
  explicit VoxelHashGrid(std::span<const Point> points) : points_(points) {
    order_.resize(points.size());
    std::vector<std::uint64_t> keys(points.size());
    for (std::size_t i = 0; i < points.size(); ++i) {
      keys[i] = key(cell_of(points[i].x), cell_of(points[i].y), cell_of(points[i].z));
      order_[i] = static_cast<std::uint32_t>(i);
    }
    std::sort(order_.begin(), order_.end(), [&](std::uint32_t a, std::uint32_t b) {
      return keys[a] < keys[b] || (keys[a] == keys[b] && a < b);
    });
    cells_.reserve(points.size() / 4 + 1);
    for (std::size_t begin = 0; begin < order_.size();) {
      std::size_t end = begin + 1;
      while (end < order_.size() && keys[order_[end]] == keys[order_[begin]]) ++end;
      cells_.emplace(keys[order_[begin]],
                     Range{static_cast<std::uint32_t>(begin), static_cast<std::uint32_t>(end)});
      begin = end;
    }
  }

  static std::int64_t cell_of(float v) noexcept {
    return static_cast<std::int64_t>(std::floor(static_cast<double>(v) / kCell));
  }

  /// Calls visit(index) for every point in the cube of cells within `reach` cells of (cx, cy,
  /// cz), or only its shell at exactly `reach` cells when `shell_only`.
  template <typename Visit>
  void visit_cube(std::int64_t cx, std::int64_t cy, std::int64_t cz, int reach, bool shell_only,
                  Visit&& visit) const {
    for (std::int64_t dx = -reach; dx <= reach; ++dx) {
      for (std::int64_t dy = -reach; dy <= reach; ++dy) {
        for (std::int64_t dz = -reach; dz <= reach; ++dz) {
          if (shell_only && std::max({std::abs(dx), std::abs(dy), std::abs(dz)}) != reach) {
            continue;
          }
          const auto it = cells_.find(key(cx + dx, cy + dy, cz + dz));
          if (it == cells_.end()) continue;
          for (std::uint32_t k = it->second.begin; k < it->second.end; ++k) visit(order_[k]);
        }
      }
    }
  }

 private:
  struct Range {
    std::uint32_t begin, end;
  };
  static std::uint64_t key(std::int64_t x, std::int64_t y, std::int64_t z) noexcept {
    // 21 bits per axis: +-1048576 cells of 0.5 m, far beyond any sensor's range.
    constexpr std::int64_t kOffset = 1 << 20;
    constexpr std::uint64_t kMask = (1u << 21) - 1;
    return (static_cast<std::uint64_t>(x + kOffset) & kMask) << 42 |
           (static_cast<std::uint64_t>(y + kOffset) & kMask) << 21 |
           (static_cast<std::uint64_t>(z + kOffset) & kMask);
  }

  std::span<const Point> points_;
  std::vector<std::uint32_t> order_;
  std::unordered_map<std::uint64_t, Range> cells_;
};

double squared_distance(const Point& a, const Point& b) noexcept {
  const double dx = double(a.x) - b.x, dy = double(a.y) - b.y, dz = double(a.z) - b.z;
  return dx * dx + dy * dy + dz * dz;
}

/// Linear interpolation between order statistics (numpy's default); `sorted` not empty.
double percentile(const std::vector<double>& sorted, double q) noexcept {
  const double position = q / 100.0 * static_cast<double>(sorted.size() - 1);
  const auto below = static_cast<std::size_t>(std::floor(position));
  const std::size_t above = std::min(below + 1, sorted.size() - 1);
  return sorted[below] + (position - static_cast<double>(below)) * (sorted[above] - sorted[below]);
}

std::size_t band_of(double elevation_deg) noexcept {
  std::size_t band = 0;
  while (band < 3 && elevation_deg >= kBandEdgesDeg[band]) ++band;
  return band;
}

}  // namespace

void SnowStatisticsAccumulator::add_scan(std::span<const Point> points,
                                         std::span<const std::uint32_t> labels,
                                         std::uint16_t snow_label) {
  if (labels.size() != points.size()) {
    throw std::invalid_argument("snow statistics: " + std::to_string(labels.size()) +
                                " labels for " + std::to_string(points.size()) + " points");
  }
  std::vector<std::uint8_t> snow_flags(points.size());
  for (std::size_t i = 0; i < points.size(); ++i) snow_flags[i] = is_snow(labels[i], snow_label);
  add_scan(points, snow_flags);
}

void SnowStatisticsAccumulator::add_scan(std::span<const Point> points,
                                         std::span<const std::uint8_t> is_snow) {
  if (is_snow.size() != points.size()) {
    throw std::invalid_argument("snow statistics: " + std::to_string(is_snow.size()) +
                                " snow flags for " + std::to_string(points.size()) + " points");
  }
  ++scans_;
  points_ += points.size();
  for (std::size_t i = 0; i < points.size(); ++i) {
    const Point& p = points[i];
    const double elevation = std::atan2(p.z, std::hypot(p.x, p.y)) * 180.0 / std::numbers::pi;
    const std::size_t band = band_of(elevation);
    ++band_points_[band];
    if (is_snow[i] == 0) continue;
    ++band_snow_[band];
    ++snow_;
    ranges_.push_back(std::sqrt(double(p.x) * p.x + double(p.y) * p.y + double(p.z) * p.z));
    heights_.push_back(p.z);
    intensity_zero_ += p.intensity == 0.0f;
    intensity_max_ = std::max(intensity_max_, static_cast<double>(p.intensity));
  }

  const VoxelHashGrid grid(points);
  constexpr double kInf = std::numeric_limits<double>::infinity();
  for (std::size_t i = 0; i < points.size(); ++i) {
    if (is_snow[i] == 0) continue;
    const Point& q = points[i];
    const std::int64_t cx = VoxelHashGrid::cell_of(q.x), cy = VoxelHashGrid::cell_of(q.y),
                       cz = VoxelHashGrid::cell_of(q.z);
    double nearest_snow = kInf, nearest_any = kInf;
    // The k nearest so far, ascending: (squared distance, is snow).
    std::array<std::pair<double, bool>, kNearest> best;
    std::size_t found = 0;
    const auto consider = [&](std::uint32_t j) {
      if (j == i) return;
      const double d2 = squared_distance(q, points[j]);
      const bool snow = is_snow[j] != 0;
      nearest_any = std::min(nearest_any, d2);
      if (snow) nearest_snow = std::min(nearest_snow, d2);
      if (found == kNearest && d2 >= best[kNearest - 1].first) return;
      std::size_t k = found < kNearest ? found++ : kNearest - 1;
      while (k > 0 && best[k - 1].first > d2) {
        best[k] = best[k - 1];
        --k;
      }
      best[k] = {d2, snow};
    };
    grid.visit_cube(cx, cy, cz, 1, false, consider);
    // Every point within reach * kCell is in the cube of `reach` cells around the query's cell,
    // so the k nearest are final once the k-th is that close.
    for (int reach = 1; reach < kMaxSearchCells; ++reach) {
      const double covered = reach * kCell;
      if (found == kNearest && best[kNearest - 1].first <= covered * covered) break;
      grid.visit_cube(cx, cy, cz, reach + 1, true, consider);
    }
    within_0_5_ += nearest_snow <= 0.5 * 0.5;
    within_0_2_ += nearest_snow <= 0.2 * 0.2;
    isolated_ += !(nearest_any <= 0.5 * 0.5);
    std::size_t snow_near = 0;
    for (std::size_t k = 0; k < found; ++k) snow_near += best[k].second ? 1 : 0;
    mostly_snow_ += snow_near >= kMostlySnow;
  }
}

SnowStatistics SnowStatisticsAccumulator::result() const {
  SnowStatistics s;
  s.scans = scans_;
  s.points = points_;
  s.snow_points = snow_;
  constexpr double kInf = std::numeric_limits<double>::infinity();
  const double low[4] = {-kInf, kBandEdgesDeg[0], kBandEdgesDeg[1], kBandEdgesDeg[2]};
  const double high[4] = {kBandEdgesDeg[0], kBandEdgesDeg[1], kBandEdgesDeg[2], kInf};
  for (std::size_t b = 0; b < 4; ++b) {
    s.bands[b] = ElevationBand{low[b], high[b], band_points_[b], band_snow_[b]};
  }
  if (snow_ == 0) return s;
  const double n = static_cast<double>(snow_);
  s.snow_within_0_5m = static_cast<double>(within_0_5_) / n;
  s.snow_within_0_2m = static_cast<double>(within_0_2_) / n;
  s.nearest_five_mostly_snow = static_cast<double>(mostly_snow_) / n;
  s.isolated_0_5m = static_cast<double>(isolated_) / n;
  s.intensity_zero = static_cast<double>(intensity_zero_) / n;
  s.intensity_max = intensity_max_;
  std::vector<double> sorted = ranges_;
  std::sort(sorted.begin(), sorted.end());
  for (std::size_t k = 0; k < s.range_m.size(); ++k) {
    s.range_m[k] = percentile(sorted, SnowStatistics::kRangePercentiles[k]);
  }
  sorted = heights_;
  std::sort(sorted.begin(), sorted.end());
  for (std::size_t k = 0; k < s.height_m.size(); ++k) {
    s.height_m[k] = percentile(sorted, SnowStatistics::kHeightPercentiles[k]);
  }
  return s;
}

}  // namespace ldn::core::dataset
