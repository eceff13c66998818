#include <charconv>
#include <cmath>
#include <stdexcept>
#include <string>

#include "ldn/core/filters/classical.hpp"

namespace ldn::core::filters {
namespace {

[[noreturn]] void bad(std::string_view key, const std::string& why) {
  throw std::invalid_argument("filter setting '" + std::string(key) + "': " + why);
}

std::uint32_t to_count(std::string_view key, double v, std::uint32_t max) {
  if (!(v >= 0.0) || v > max || v != std::floor(v))
    bad(key, "expected an integer in [0, " + std::to_string(max) + "]");
  return static_cast<std::uint32_t>(v);
}

bool to_bool(std::string_view key, double v) {
  if (v != 0.0 && v != 1.0) bad(key, "expected 0 or 1");
  return v != 0.0;
}

float to_float(std::string_view key, double v) {
  if (!std::isfinite(v)) bad(key, "expected a finite number");
  return static_cast<float>(v);
}

bool apply_window(Window& w, std::string_view field, std::string_view key, double v) {
  if (field == "half_rows")
    w.half_rows = to_count(key, v, 64);
  else if (field == "half_cols")
    w.half_cols = to_count(key, v, 256);
  else if (field == "wrap_columns")
    w.wrap_columns = to_bool(key, v);
  else
    return false;
  return true;
}

}  // namespace

void apply_setting(FilterSettings& s, std::string_view key, double v) {
  const auto dot = key.find('.');
  if (dot == std::string_view::npos) bad(key, "expected <filter>.<field>");
  const std::string_view filter = key.substr(0, dot), field = key.substr(dot + 1);
  bool ok = false;
  if (filter == "dror") {
    DrorParams& p = s.dror;
    ok = apply_window(p.window, field, key, v);
    if (field == "radius_multiplier") p.radius_multiplier = to_float(key, v), ok = true;
    if (field == "azimuth_resolution_deg") p.azimuth_resolution_deg = to_float(key, v), ok = true;
    if (field == "min_neighbours") p.min_neighbours = to_count(key, v, 1000), ok = true;
    if (field == "min_search_radius_m") p.min_search_radius_m = to_float(key, v), ok = true;
  } else if (filter == "dsor") {
    DsorParams& p = s.dsor;
    ok = apply_window(p.window, field, key, v);
    if (field == "neighbours")
      p.neighbours = to_count(key, v, DsorParams::kMaxNeighbours), ok = true;
    if (field == "std_multiplier") p.std_multiplier = to_float(key, v), ok = true;
    if (field == "range_multiplier") p.range_multiplier = to_float(key, v), ok = true;
  } else if (filter == "lior") {
    LiorParams& p = s.lior;
    ok = apply_window(p.window, field, key, v);
    if (field == "intensity_threshold") p.intensity_threshold = to_float(key, v), ok = true;
    if (field == "detection_range_m") p.detection_range_m = to_float(key, v), ok = true;
    if (field == "search_radius_m") p.search_radius_m = to_float(key, v), ok = true;
    if (field == "min_neighbours") p.min_neighbours = to_count(key, v, 1000), ok = true;
  } else if (filter == "freespace") {
    FreeSpaceParams& p = s.free_space;
    ok = apply_window(p.window, field, key, v);
    if (field == "margin_m") p.margin_m = to_float(key, v), ok = true;
    if (field == "relative_margin") p.relative_margin = to_float(key, v), ok = true;
    if (field == "surface")
      p.surface = static_cast<PreviousSurface>(to_count(key, v, 1)), ok = true;
    if (field == "empty_previous")
      p.empty_previous = static_cast<EmptyPrevious>(to_count(key, v, 2)), ok = true;
  }
  if (!ok) bad(key, "unknown key");
}

void apply_setting(FilterSettings& s, std::string_view assignment) {
  const auto eq = assignment.find('=');
  if (eq == std::string_view::npos) bad(assignment, "expected KEY=VALUE");
  const std::string_view key = assignment.substr(0, eq), text = assignment.substr(eq + 1);
  double v = 0.0;
  const auto [end, ec] = std::from_chars(text.data(), text.data() + text.size(), v);
  if (ec != std::errc() || end != text.data() + text.size() || text.empty())
    bad(key, "value '" + std::string(text) + "' is not a number");
  apply_setting(s, key, v);
}

}  // namespace ldn::core::filters
