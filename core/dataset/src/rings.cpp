#include "ldn/core/dataset/rings.hpp"

#include <algorithm>
#include <cmath>
#include <numbers>
#include <stdexcept>
#include <string>

namespace ldn::core::dataset {
namespace {

constexpr double kDegPerRad = 180.0 / std::numbers::pi;
// Histogram bins: far finer than the closest rings of any supported sensor (0.17 degrees).
constexpr double kBinDeg = 0.01;
constexpr int kBins = static_cast<int>(180.0 / kBinDeg);
// Points nearer than this carry more apex error than elevation information.
constexpr double kMinRangeM = 1.0;
constexpr std::size_t kMinPoints = 1000;
// The apex heights tried: the HDL-64E's blocks sit 0.1-0.2 m above its origin.
constexpr double kMaxOriginHeightM = 0.5;
constexpr double kOriginHeightStepM = 0.01;
// A cluster with fewer points than 1/kStrayRingRatio of the typical ring's is stray returns.
constexpr std::size_t kStrayRingRatio = 50;
// Enough points to find the apex height; the rings themselves use every point.
constexpr std::size_t kOriginSearchPoints = 200000;

struct Ray {
  double horizontal_m, z_m;
};

double elevation_deg(const Ray& r, double origin_height_m) {
  return std::atan2(r.z_m - origin_height_m, r.horizontal_m) * kDegPerRad;
}

int bin_of(double elevation_deg) {
  return std::clamp(static_cast<int>(std::floor((elevation_deg + 90.0) / kBinDeg)), 0, kBins - 1);
}

// How concentrated the elevations are: the sum of squared bin counts (larger when the rings
// are sharp lines than when they are smeared over several bins).
double sharpness(std::span<const Ray> rays, double origin_height_m, std::vector<double>& hist) {
  hist.assign(kBins, 0.0);
  for (const Ray& r : rays)
    hist[static_cast<std::size_t>(bin_of(elevation_deg(r, origin_height_m)))] += 1.0;
  double sum = 0.0;
  for (std::size_t k = 1; k + 1 < hist.size(); ++k) {
    const double c = hist[k - 1] + hist[k] + hist[k + 1];  // robust to a ring on a bin edge
    sum += c * c;
  }
  return sum;
}

double sharpest_origin_height(std::span<const Ray> rays) {
  std::vector<Ray> sample;
  const std::size_t stride = std::max<std::size_t>(1, rays.size() / kOriginSearchPoints);
  for (std::size_t i = 0; i < rays.size(); i += stride) sample.push_back(rays[i]);
  std::vector<double> hist;
  // Zero first, and only a strictly sharper height replaces it: a sensor whose rings meet at
  // its origin keeps exactly 0.
  double best_h = 0.0, best = sharpness(sample, 0.0, hist);
  const int steps = static_cast<int>(std::lround(kMaxOriginHeightM / kOriginHeightStepM));
  for (int s = -steps; s <= steps; ++s) {
    const double h = s * kOriginHeightStepM;
    if (s == 0) continue;
    if (const double v = sharpness(sample, h, hist); v > best) best = v, best_h = h;
  }
  // One finer pass around the coarse optimum.
  const double coarse = best_h;
  for (int s = -4; s <= 4; ++s) {
    const double h = coarse + s * 0.25 * kOriginHeightStepM;
    if (s == 0) continue;
    if (const double v = sharpness(sample, h, hist); v > best) best = v, best_h = h;
  }
  return best_h;
}

struct Cluster {
  int first_bin, last_bin;  // inclusive
};

// Peaks of the smoothed histogram; neighbouring peaks stay apart only where the valley between
// them falls below half the lower peak (counting noise within a ring never dips that deep), and
// always across an empty bin.
std::vector<Cluster> clusters_of(const std::vector<double>& hist) {
  const int n = static_cast<int>(hist.size());
  const auto at = [&](int k) { return k >= 0 && k < n ? hist[static_cast<std::size_t>(k)] : 0.0; };
  std::vector<double> smooth(hist.size());
  for (int k = 0; k < n; ++k) smooth[static_cast<std::size_t>(k)] = at(k - 1) + at(k) + at(k + 1);
  const auto s = [&](int k) { return smooth[static_cast<std::size_t>(k)]; };
  std::vector<Cluster> out;
  bool open = false;
  Cluster current{0, 0};
  double peak = 0.0;    // highest bin of the open cluster
  double valley = 0.0;  // lowest bin since that peak
  int valley_bin = 0;
  for (int k = 0; k < n; ++k) {
    const double v = s(k);
    if (v == 0.0) {
      if (open) out.push_back(current);
      open = false;
      continue;
    }
    if (!open) {
      current = {k, k};
      peak = valley = v;
      valley_bin = k;
      open = true;
      continue;
    }
    const bool rising_to_peak = k + 1 >= n || s(k + 1) <= v;
    if (v > valley && rising_to_peak && valley < 0.5 * std::min(peak, v)) {
      current.last_bin = valley_bin;
      out.push_back(current);
      current = {valley_bin + 1, k};
      peak = valley = v;
      valley_bin = k;
      continue;
    }
    current.last_bin = k;
    if (v >= peak) {
      peak = valley = v;
      valley_bin = k;
    } else if (v < valley) {
      valley = v;
      valley_bin = k;
    } else if (rising_to_peak && v > valley) {
      // A shallow valley: the next dip is measured from this local peak.
      valley = v;
      valley_bin = k;
    }
  }
  if (open) out.push_back(current);
  return out;
}

}  // namespace

RingTable derive_ring_table(std::span<const nn::Point> points) {
  std::vector<Ray> rays;
  rays.reserve(points.size());
  for (const nn::Point& p : points) {
    const double horizontal = std::hypot(static_cast<double>(p.x), static_cast<double>(p.y));
    const double range = std::hypot(horizontal, static_cast<double>(p.z));
    if (std::isfinite(range) && range >= kMinRangeM) rays.push_back({horizontal, p.z});
  }
  if (rays.size() < kMinPoints)
    throw std::runtime_error("rings: " + std::to_string(rays.size()) +
                             " points at 1 m or more: too few to find the sensor's rings (need " +
                             std::to_string(kMinPoints) + ")");
  RingTable table;
  table.points = rays.size();
  const double h = sharpest_origin_height(rays);
  table.origin_height_m = static_cast<float>(h);

  std::vector<double> elevations(rays.size());
  for (std::size_t i = 0; i < rays.size(); ++i) elevations[i] = elevation_deg(rays[i], h);
  std::sort(elevations.begin(), elevations.end());
  std::vector<double> hist(kBins, 0.0);
  for (const double e : elevations) hist[static_cast<std::size_t>(bin_of(e))] += 1.0;
  const std::vector<Cluster> clusters = clusters_of(hist);

  // Each cluster's points are one contiguous run of the sorted elevations: its ring is their
  // median (exact for a ring whose points all share one elevation).
  struct Ring {
    double elevation_deg;
    std::size_t points;
  };
  std::vector<Ring> rings;
  for (const Cluster& c : clusters) {
    const double lo = -90.0 + c.first_bin * kBinDeg, hi = -90.0 + (c.last_bin + 1) * kBinDeg;
    const auto first = std::lower_bound(elevations.begin(), elevations.end(), lo);
    const auto last = c.last_bin == kBins - 1 ? elevations.end()
                                              : std::lower_bound(first, elevations.end(), hi);
    const auto count = static_cast<std::size_t>(last - first);
    if (count == 0) continue;
    rings.push_back({*(first + static_cast<std::ptrdiff_t>(count / 2)), count});
  }
  // The typical ring: the size of the one holding the median point (many one-point clusters
  // of stray returns must not pull it down).
  std::vector<std::size_t> counts;
  for (const Ring& r : rings) counts.push_back(r.points);
  std::sort(counts.begin(), counts.end());
  std::size_t typical = 0, seen = 0;
  for (const std::size_t c : counts)
    if ((seen += c) * 2 >= elevations.size()) {
      typical = c;
      break;
    }
  for (auto it = rings.rbegin(); it != rings.rend(); ++it)
    if (kStrayRingRatio * it->points >= typical)
      table.elevations_deg.push_back(static_cast<float>(it->elevation_deg));
  if (table.elevations_deg.size() < 2)
    throw std::runtime_error("rings: the elevations of " + std::to_string(rays.size()) +
                             " points form " + std::to_string(table.elevations_deg.size()) +
                             " ring(s): not a rotating multi-ring scan");
  return table;
}

nn::ProjectionConfig with_rings(nn::ProjectionConfig projection, const RingTable& table) {
  projection.ring_elevations_deg = table.elevations_deg;
  projection.ring_origin_height_m = table.origin_height_m;
  projection.rows = static_cast<std::uint32_t>(table.elevations_deg.size());
  return projection;
}

std::uint32_t derive_columns(std::span<const nn::Point> points,
                             const nn::ProjectionConfig& projection) {
  const nn::SphericalProjector projector(projection, 0);
  std::vector<std::vector<double>> azimuths(projection.rows);
  for (const nn::Point& p : points) {
    const float range = std::sqrt(p.x * p.x + p.y * p.y + p.z * p.z);
    if (!(range > 0.0f) || !std::isfinite(range)) continue;
    azimuths[projector.row_of(p, range)].push_back(std::atan2(p.y, p.x) * kDegPerRad);
  }
  std::vector<double> steps;
  for (std::vector<double>& row : azimuths) {
    std::sort(row.begin(), row.end());
    for (std::size_t i = 1; i < row.size(); ++i)
      if (const double step = row[i] - row[i - 1]; step >= 1e-3) steps.push_back(step);
  }
  if (steps.empty())
    throw std::runtime_error(
        "rings: no two points of one ring at different azimuths: cannot "
        "derive the column count");
  std::nth_element(steps.begin(), steps.begin() + static_cast<std::ptrdiff_t>(steps.size() / 2),
                   steps.end());
  const double step = steps[steps.size() / 2];
  const double cols = 2.0 * std::round(180.0 / step);
  return static_cast<std::uint32_t>(
      std::clamp(cols, 2.0, static_cast<double>(nn::kMaxProjectionCols)));
}

}  // namespace ldn::core::dataset
