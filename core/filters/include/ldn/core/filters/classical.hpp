#pragma once
/// @file classical.hpp
/// @brief DROR, DSOR, LIOR and the temporal free-space test, on the range image.
///
/// Every params struct carries the published values as defaults (the sensor-specific ones are
/// marked as such); all of them are configurable. See snow_filter.hpp for the lifecycle and
/// thread-safety rules shared by all filters.

#include <cstdint>
#include <span>
#include <string_view>
#include <vector>

#include "ldn/core/filters/snow_filter.hpp"

namespace ldn::core::filters {

/// Dynamic Radius Outlier Removal (Charron, Phillips, Waslander, CRV 2018). A point is snow when
/// fewer than min_neighbours other points lie within
/// SR = max(min_search_radius_m, radius_multiplier * range * azimuth_resolution).
/// The paper's alpha is its sensor's horizontal resolution; here it is, by default, the
/// sensor's own: 360 degrees over the columns of the range image it is prepared for.
struct DrorParams {
  float radius_multiplier = 3.0f;  ///< beta_d, paper: 3
  /// alpha; 0 = the sensor's (360 / columns). Paper: 0.16 deg, its sensor's resolution.
  float azimuth_resolution_deg = 0.0f;
  std::uint32_t min_neighbours = 3;   ///< k_min, paper: 3
  float min_search_radius_m = 0.04f;  ///< SR_min, paper: 0.04 m
  Window window{};                    ///< stands in for the paper's k-d tree radius search
};

class DrorFilter final : public SnowFilter {
 public:
  explicit DrorFilter(const DrorParams& params = {}) : params_(params) {}
  [[nodiscard]] std::string_view name() const noexcept override { return "dror"; }
  void prepare(const RangeImageGeometry& geometry) override;
  /// snow_score = 1 - min(neighbours, k_min) / k_min.
  [[nodiscard]] FilterStatus filter(const RangeImage& current, const RangeImage* previous,
                                    std::span<float> snow_score,
                                    std::span<std::uint8_t> is_snow) noexcept override;
  [[nodiscard]] const DrorParams& params() const noexcept { return params_; }
  /// alpha in use: the configured one, or the prepared geometry's (0 before prepare()).
  [[nodiscard]] float azimuth_resolution_deg() const noexcept { return alpha_deg_; }

 private:
  DrorParams params_;
  RangeImageGeometry geometry_{};
  float alpha_deg_ = 0.0f;
  bool prepared_ = false;
};

/// Dynamic Statistical Outlier Removal (Kurup, Bos, arXiv:2109.07078, 2021). For each point the
/// mean distance to its k nearest neighbours; over the scan their mean mu and standard
/// deviation sigma give T_g = mu + std_multiplier * sigma, and a point is snow when its mean
/// distance exceeds T_d = T_g * range_multiplier * range.
/// A point with fewer than k neighbours inside the window is at least that sparse: it is snow,
/// and it is left out of mu and sigma.
struct DsorParams {
  std::uint32_t neighbours = 5;    ///< k, paper: 5 (at most kMaxNeighbours)
  float std_multiplier = 0.01f;    ///< s, paper: 0.01
  float range_multiplier = 0.05f;  ///< r, paper: 0.05
  Window window{};

  static constexpr std::uint32_t kMaxNeighbours = 32;
};

class DsorFilter final : public SnowFilter {
 public:
  explicit DsorFilter(const DsorParams& params = {}) : params_(params) {}
  [[nodiscard]] std::string_view name() const noexcept override { return "dsor"; }
  void prepare(const RangeImageGeometry& geometry) override;
  /// snow_score = min(1, mean_distance / (2 T_d)), 1 for a point short of neighbours.
  [[nodiscard]] FilterStatus filter(const RangeImage& current, const RangeImage* previous,
                                    std::span<float> snow_score,
                                    std::span<std::uint8_t> is_snow) noexcept override;
  [[nodiscard]] const DsorParams& params() const noexcept { return params_; }

 private:
  DsorParams params_;
  RangeImageGeometry geometry_{};
  std::vector<float> mean_distance_;  ///< per pixel; < 0 = short of neighbours
  bool prepared_ = false;
};

/// Low-Intensity Outlier Removal (Park, Park, Kim, IEEE Access 2020). Points dimmer than
/// intensity_threshold and nearer than detection_range_m are snow candidates; a candidate with
/// at least min_neighbours points within search_radius_m is given back (radius outlier removal
/// of the candidates). Its premise is that snow is dim; the intensity threshold depends on the
/// sensor's intensity scale (here 0..255).
struct LiorParams {
  float intensity_threshold = 8.0f;   ///< sensor- and scale-specific; paper derives it per sensor
  float detection_range_m = 71.235f;  ///< paper: snow is not detected beyond this range
  float search_radius_m = 0.1f;       ///< radius of the outlier-removal stage
  std::uint32_t min_neighbours = 3;   ///< k_min of the outlier-removal stage
  Window window{};
};

class LiorFilter final : public SnowFilter {
 public:
  explicit LiorFilter(const LiorParams& params = {}) : params_(params) {}
  [[nodiscard]] std::string_view name() const noexcept override { return "lior"; }
  void prepare(const RangeImageGeometry& geometry) override;
  [[nodiscard]] FilterStatus filter(const RangeImage& current, const RangeImage* previous,
                                    std::span<float> snow_score,
                                    std::span<std::uint8_t> is_snow) noexcept override;
  [[nodiscard]] const LiorParams& params() const noexcept { return params_; }

 private:
  LiorParams params_;
  RangeImageGeometry geometry_{};
  bool prepared_ = false;
};

/// Temporal free-space test: a return lying well in front of the surface the previous scan saw
/// along the same ray is in space that was just observed to be empty, which falling snow is and
/// static structure is not. "The same ray" is the same pixel, widened by `window` to absorb ego
/// motion and projection jitter: the point is snow only when it is in front of every previous
/// return in the window by more than margin_m + relative_margin * previous range (so a depth
/// edge or a moving object's border must clear all neighbours). Empty previous pixels are
/// handled as `empty_previous` says; nothing is flagged in the first scan of a stream. Assumes a sensor that is
/// close to standing still between scans (no ego-motion compensation here).
/// What a pixel without a return in the previous scan says about the ray.
enum class EmptyPrevious : std::uint8_t {
  kIgnore = 0,  ///< nothing: the other pixels of the window decide; none left = no test
  kVeto = 1,    ///< unknown space: no test for this point (most conservative)
  kFree = 2,    ///< free up to the sensor's maximum range (sky); a dropout on a dark surface
                ///< looks the same, so pair it with a spatial filter (freespace+dror)
};

/// Which previous return of the window is "the surface" a point is compared with.
enum class PreviousSurface : std::uint8_t {
  kNearest = 0,   ///< in front of every previous return: safest at depth edges
  kFarthest = 1,  ///< in front of the farthest one: a flake the previous scan caught on one
                  ///< ray of the window does not hide the surface behind it
};

struct FreeSpaceParams {
  float margin_m = 0.3f;          ///< fixed part of "well in front"
  float relative_margin = 0.05f;  ///< part proportional to the previous range
  EmptyPrevious empty_previous = EmptyPrevious::kIgnore;
  PreviousSurface surface = PreviousSurface::kNearest;
  Window window{0, 0, true};
};

class FreeSpaceFilter final : public SnowFilter {
 public:
  explicit FreeSpaceFilter(const FreeSpaceParams& params = {}) : params_(params) {}
  [[nodiscard]] std::string_view name() const noexcept override { return "freespace"; }
  void prepare(const RangeImageGeometry& geometry) override;
  /// snow_score = clamp((nearest previous range - range) / previous range, 0, 1); 1 for a
  /// point on a ray the previous scan saw free (EmptyPrevious::kFree).
  [[nodiscard]] FilterStatus filter(const RangeImage& current, const RangeImage* previous,
                                    std::span<float> snow_score,
                                    std::span<std::uint8_t> is_snow) noexcept override;
  [[nodiscard]] bool temporal() const noexcept override { return true; }
  [[nodiscard]] const FreeSpaceParams& params() const noexcept { return params_; }

 private:
  FreeSpaceParams params_;
  RangeImageGeometry geometry_{};
  bool prepared_ = false;
};

/// Free-space test AND DROR: snow only where both agree (the free-space test alone flags
/// foreground objects that moved in; DROR alone removes every sparse real point).
/// snow_score = min of the two scores.
class FreeSpaceDrorFilter final : public SnowFilter {
 public:
  explicit FreeSpaceDrorFilter(const FreeSpaceParams& free_space = {}, const DrorParams& dror = {})
      : free_space_(free_space), dror_(dror) {}
  [[nodiscard]] std::string_view name() const noexcept override { return "freespace+dror"; }
  void prepare(const RangeImageGeometry& geometry) override;
  [[nodiscard]] FilterStatus filter(const RangeImage& current, const RangeImage* previous,
                                    std::span<float> snow_score,
                                    std::span<std::uint8_t> is_snow) noexcept override;
  [[nodiscard]] bool temporal() const noexcept override { return true; }

 private:
  FreeSpaceFilter free_space_;
  DrorFilter dror_;
  std::vector<float> score_;
  std::vector<std::uint8_t> flag_;
};

/// Every filter's parameters in one place, for configuration by key.
struct FilterSettings {
  DrorParams dror;
  DsorParams dsor;
  LiorParams lior;
  FreeSpaceParams free_space;
};

/// Sets one parameter by key, "<filter>.<field>" with filter dror, dsor, lior or freespace and
/// field the params member's name; window fields are half_rows, half_cols and wrap_columns
/// (0/1), booleans take 0/1, freespace.empty_previous takes 0 ignore, 1 veto, 2 free, and
/// freespace.surface 0 nearest, 1 farthest. Configuration time only. Throws std::invalid_argument naming the
/// key for an unknown key or a value out of the field's range.
void apply_setting(FilterSettings& settings, std::string_view key, double value);

/// Parses "KEY=VALUE" and applies it (see apply_setting). Throws std::invalid_argument.
void apply_setting(FilterSettings& settings, std::string_view assignment);

}  // namespace ldn::core::filters
