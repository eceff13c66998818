#include "ldn/drivers/velodyne/calibration.hpp"

#include <yaml-cpp/yaml.h>

#include <boost/property_tree/ptree.hpp>
#include <boost/property_tree/xml_parser.hpp>
#include <charconv>
#include <cmath>
#include <fstream>
#include <numbers>
#include <optional>
#include <sstream>
#include <stdexcept>
#include <string>
#include <string_view>

#include "ldn/drivers/number_text.hpp"

namespace ldn::drivers::velodyne {
namespace {

constexpr double kDegToRad = std::numbers::pi / 180.0;
constexpr double kCmToM = 0.01;

// The deepest real db.xml / VeloView file nests 6 elements. The XML parser recurses once per
// level, so a hostile file of a million levels would overflow the stack.
constexpr std::size_t kMaxXmlDepth = 32;
// No Velodyne has more lasers than this; VeloView pads its files to 64 points.
constexpr double kMaxXmlLaserId = 1023;

/// One per-laser value: its key in each file format, how the XML unit converts to SI, and the
/// range a real sensor can have (SI). The largest values in the published calibrations are
/// 1.63 m of distance correction, 0.22 m of offset, 9.8° of azimuth correction and a focal
/// distance of 24 m; anything far beyond is a unit mistake or a corrupted file.
struct Field {
  const char* yaml_key;
  const char* xml_key;  ///< nullptr: not a per-point field in db.xml
  const char* xml_alias;
  bool required;
  double LaserCorrection::*member;
  double xml_to_si;
  double min_si;
  double max_si;
};

constexpr Field kFields[] = {
    {"rot_correction", "rotCorrection_", nullptr, true, &LaserCorrection::rot_correction_rad,
     kDegToRad, -std::numbers::pi / 4, std::numbers::pi / 4},
    {"vert_correction", "vertCorrection_", nullptr, true, &LaserCorrection::vert_correction_rad,
     kDegToRad, -std::numbers::pi / 2, std::numbers::pi / 2},
    {"dist_correction", "distCorrection_", nullptr, false, &LaserCorrection::dist_correction_m,
     kCmToM, -5.0, 5.0},
    {"dist_correction_x", "distCorrectionX_", nullptr, false, &LaserCorrection::dist_correction_x_m,
     kCmToM, -5.0, 5.0},
    {"dist_correction_y", "distCorrectionY_", nullptr, false, &LaserCorrection::dist_correction_y_m,
     kCmToM, -5.0, 5.0},
    {"vert_offset_correction", "vertOffsetCorrection_", nullptr, false,
     &LaserCorrection::vert_offset_m, kCmToM, -1.0, 1.0},
    // VeloView's VLS-128.xml spells "horizOffsetCorection_".
    {"horiz_offset_correction", "horizOffsetCorrection_", "horizOffsetCorection_", false,
     &LaserCorrection::horiz_offset_m, kCmToM, -1.0, 1.0},
    {"focal_distance", "focalDistance_", nullptr, false, &LaserCorrection::focal_distance_m, kCmToM,
     -200.0, 200.0},
    {"focal_slope", "focalSlope_", nullptr, false, &LaserCorrection::focal_slope, 1.0, -20.0, 20.0},
    {"min_intensity", nullptr, nullptr, false, &LaserCorrection::min_intensity, 1.0, 0.0, 255.0},
    {"max_intensity", nullptr, nullptr, false, &LaserCorrection::max_intensity, 1.0, 0.0, 255.0},
};

[[noreturn]] void fail(const std::filesystem::path& file, const std::string& problem) {
  throw std::runtime_error("velodyne calibration '" + file.string() + "': " + problem);
}

/// A decimal number, possibly surrounded by white space: what the files hold. std::stod would
/// also take hexadecimal and ignore trailing text, which turns typos into silent values.
std::optional<double> parse_decimal(std::string_view text) {
  constexpr std::string_view kSpace = " \t\r\n";
  const auto first = text.find_first_not_of(kSpace);
  if (first == std::string_view::npos) return std::nullopt;
  text = text.substr(first, text.find_last_not_of(kSpace) - first + 1);
  if (text.front() == '+') text.remove_prefix(1);
  double value = 0.0;
  const auto [end, ec] =
      std::from_chars(text.data(), text.data() + text.size(), value, std::chars_format::general);
  if (ec != std::errc{} || end != text.data() + text.size() || !std::isfinite(value)) {
    return std::nullopt;
  }
  return value;
}

[[noreturn]] void fail_not_a_number(const std::filesystem::path& file, const std::string& where,
                                    std::string_view text) {
  fail(file, where + " '" + std::string(text) + "' is not a number (decimal notation expected)");
}

/// `where` names the entry and key as the file spells them ("laser entry 3: 'dist_correction'").
double checked_si(const std::filesystem::path& file, const std::string& where,
                  std::string_view text, const Field& field, double to_si) {
  const std::optional<double> value = parse_decimal(text);
  if (!value) fail_not_a_number(file, where, text);
  const double si = *value * to_si;
  if (!(si >= field.min_si && si <= field.max_si)) {
    fail(file, where + " = " + number_text(*value) + " is outside [" +
                   number_text(field.min_si / to_si) + ", " + number_text(field.max_si / to_si) +
                   "]");
  }
  return si;
}

std::string read_text(const std::filesystem::path& file) {
  std::ifstream in(file, std::ios::binary);
  if (!in) fail(file, "cannot open file");
  std::ostringstream ss;
  ss << in.rdbuf();
  return ss.str();
}

void place(Calibration& cal, std::vector<bool>& seen, std::int64_t id, const LaserCorrection& l,
           const std::filesystem::path& file, std::size_t max_lasers) {
  if (id < 0 || static_cast<std::size_t>(id) >= max_lasers) {
    fail(file,
         "laser_id " + std::to_string(id) + " out of range 0.." + std::to_string(max_lasers - 1));
  }
  if (seen[static_cast<std::size_t>(id)]) fail(file, "duplicate laser_id " + std::to_string(id));
  seen[static_cast<std::size_t>(id)] = true;
  cal.lasers[static_cast<std::size_t>(id)] = l;
}

void check_intensity_order(const std::filesystem::path& file, const std::string& where,
                           const LaserCorrection& c) {
  if (c.min_intensity > c.max_intensity) {
    fail(file, where + ": min_intensity " + number_text(c.min_intensity) +
                   " is above max_intensity " + number_text(c.max_intensity));
  }
}

Calibration load_yaml(const std::filesystem::path& file, const std::string& text) {
  YAML::Node root;
  try {
    root = YAML::Load(text);
  } catch (const YAML::Exception& e) {
    fail(file, std::string("YAML parse error: ") + e.what());
  }
  if (!root.IsMap()) fail(file, "top level is not a YAML map");
  const YAML::Node lasers = root["lasers"];
  if (!lasers || !lasers.IsSequence()) fail(file, "missing 'lasers' list");
  if (lasers.size() == 0) fail(file, "'lasers' list is empty");
  Calibration cal;
  cal.source = file.string();
  if (root["distance_resolution"]) {
    try {
      cal.file_distance_resolution_m = root["distance_resolution"].as<double>();
    } catch (const YAML::Exception&) {
      fail(file, "'distance_resolution' is not a number");
    }
    if (!(cal.file_distance_resolution_m > 0.0 && cal.file_distance_resolution_m < 0.1))
      fail(file, "'distance_resolution' out of range");
  }
  if (root["num_lasers"]) {
    std::size_t n = 0;
    try {
      n = root["num_lasers"].as<std::size_t>();
    } catch (const YAML::Exception&) {
      fail(file, "'num_lasers' is not an integer");
    }
    if (n != lasers.size()) {
      fail(file, "'num_lasers' is " + std::to_string(n) + " but 'lasers' has " +
                     std::to_string(lasers.size()) + " entries");
    }
  }
  const std::size_t n = lasers.size();
  cal.lasers.assign(n, LaserCorrection{});
  std::vector<bool> seen(n, false);
  for (std::size_t i = 0; i < n; ++i) {
    const std::string entry = "laser entry " + std::to_string(i);
    const YAML::Node l = lasers[i];
    if (!l.IsMap()) fail(file, entry + " is not a map");
    if (!l["laser_id"]) fail(file, entry + ": missing 'laser_id'");
    if (!l["vert_correction"]) fail(file, entry + ": missing 'vert_correction'");
    std::int64_t id = -1;
    try {
      id = l["laser_id"].as<std::int64_t>();
    } catch (const YAML::Exception&) {
      fail(file, entry + ": 'laser_id' is not an integer");
    }
    LaserCorrection c;
    for (const Field& f : kFields) {
      const YAML::Node v = l[f.yaml_key];
      if (!v) continue;  // the default of LaserCorrection
      const std::string where = entry + ": '" + f.yaml_key + "'";
      if (!v.IsScalar()) fail(file, where + " is not a number");
      c.*f.member = checked_si(file, where, v.Scalar(), f, 1.0);
    }
    check_intensity_order(file, entry, c);
    if (l["two_pt_correction_available"]) {
      try {
        c.two_pt_correction = l["two_pt_correction_available"].as<bool>();
      } catch (const YAML::Exception&) {
        fail(file, entry + ": 'two_pt_correction_available' is not a boolean");
      }
    } else {
      // valgur/nebula files omit the flag; gen_calibration.py sets it when x/y are non-zero.
      c.two_pt_correction = c.dist_correction_x_m != 0.0 || c.dist_correction_y_m != 0.0;
    }
    place(cal, seen, id, c, file, n);
  }
  return cal;
}

/// Refuses XML nested deeper than kMaxXmlDepth before the recursive parser sees it. Counts
/// element starts and ends; comments, processing instructions, CDATA and declarations hold no
/// elements. Malformed markup is left for the parser to report.
void check_xml_depth(const std::filesystem::path& file, std::string_view text) {
  std::size_t depth = 0;
  std::size_t at = 0;
  auto skip_past = [&](std::string_view end) {
    const std::size_t found = text.find(end, at);
    at = found == std::string_view::npos ? text.size() : found + end.size();
  };
  while ((at = text.find('<', at)) != std::string_view::npos) {
    const std::string_view rest = text.substr(at);
    if (rest.starts_with("<!--")) {
      skip_past("-->");
    } else if (rest.starts_with("<![CDATA[")) {
      skip_past("]]>");
    } else if (rest.starts_with("<?")) {
      skip_past("?>");
    } else if (rest.starts_with("<!")) {
      skip_past(">");
    } else if (rest.starts_with("</")) {
      if (depth > 0) --depth;
      skip_past(">");
    } else {
      // An element start: find its '>' outside attribute quotes.
      char quote = 0;
      std::size_t end = at + 1;
      for (; end < text.size(); ++end) {
        const char ch = text[end];
        if (quote != 0) {
          if (ch == quote) quote = 0;
        } else if (ch == '"' || ch == '\'') {
          quote = ch;
        } else if (ch == '>') {
          break;
        }
      }
      if (end >= text.size()) return;
      if (text[end - 1] != '/' && ++depth > kMaxXmlDepth) {
        fail(file, "XML elements nested deeper than " + std::to_string(kMaxXmlDepth) +
                       " levels (at byte " + std::to_string(at) + ")");
      }
      at = end + 1;
    }
  }
}

std::optional<std::string> xml_text(const boost::property_tree::ptree& px, const Field& f) {
  auto v = px.get_optional<std::string>(f.xml_key);
  if (!v && f.xml_alias != nullptr) v = px.get_optional<std::string>(f.xml_alias);
  if (v) return *v;
  return std::nullopt;
}

/// minIntensity_ / maxIntensity_: one <item> per laser id.
std::vector<double> xml_list(const boost::property_tree::ptree& db, const char* key,
                             const Field& field, const std::filesystem::path& file) {
  std::vector<double> out;
  const auto node = db.get_child_optional(key);
  if (!node) return out;
  for (const auto& [name, child] : *node) {
    if (name != "item") continue;
    std::string where = "<";
    where.append(key).append("> item ").append(std::to_string(out.size()));
    out.push_back(checked_si(file, where, child.data(), field, 1.0));
  }
  return out;
}

const Field& field_of(double LaserCorrection::*member) {
  for (const Field& f : kFields) {
    if (f.member == member) return f;
  }
  throw std::logic_error("velodyne calibration: no field for a LaserCorrection member");
}

Calibration load_xml(const std::filesystem::path& file, const std::string& text,
                     std::uint32_t expected_lasers) {
  namespace pt = boost::property_tree;
  check_xml_depth(file, text);
  pt::ptree tree;
  try {
    std::istringstream in(text);
    pt::read_xml(in, tree);
  } catch (const pt::xml_parser_error& e) {
    fail(file, std::string("XML parse error: ") + e.what());
  }
  const auto db = tree.get_child_optional("boost_serialization.DB");
  if (!db) fail(file, "missing <boost_serialization><DB> element");
  Calibration cal;
  cal.source = file.string();
  if (const auto lsb = db->get_optional<std::string>("distLSB_")) {
    const std::optional<double> cm = parse_decimal(*lsb);
    if (!cm) fail_not_a_number(file, "<distLSB_>", *lsb);
    cal.file_distance_resolution_m = *cm * kCmToM;
  }
  const auto points = db->get_child_optional("points_");
  if (!points) fail(file, "missing <points_> list");
  std::vector<const pt::ptree*> pxs;
  for (const auto& [name, item] : *points) {
    if (name != "item") continue;
    const auto px = item.get_child_optional("px");
    if (!px) fail(file, "point " + std::to_string(pxs.size()) + ": missing <px>");
    pxs.push_back(&*px);
  }
  if (pxs.empty()) fail(file, "<points_> has no <item>");
  std::size_t n = pxs.size();
  if (expected_lasers != 0) {
    if (n < expected_lasers) {
      fail(file, "has " + std::to_string(n) + " points, the sensor has " +
                     std::to_string(expected_lasers) + " lasers");
    }
    n = expected_lasers;  // VeloView pads its files to 64 entries
  }
  const std::vector<double> min_i =
      xml_list(*db, "minIntensity_", field_of(&LaserCorrection::min_intensity), file);
  const std::vector<double> max_i =
      xml_list(*db, "maxIntensity_", field_of(&LaserCorrection::max_intensity), file);
  cal.lasers.assign(n, LaserCorrection{});
  std::vector<bool> seen(n, false);
  for (std::size_t i = 0; i < pxs.size(); ++i) {
    const std::string point = "point " + std::to_string(i);
    const pt::ptree& px = *pxs[i];
    const auto id_text = px.get_optional<std::string>("id_");
    if (!id_text) fail(file, point + ": missing <id_>");
    const std::optional<double> id_value = parse_decimal(*id_text);
    if (!id_value) fail_not_a_number(file, point + ": <id_>", *id_text);
    if (!(*id_value >= 0 && *id_value <= kMaxXmlLaserId && *id_value == std::floor(*id_value))) {
      fail(file, point + ": <id_> = " + number_text(*id_value) + " is not a laser id in [0, " +
                     number_text(kMaxXmlLaserId) + "]");
    }
    const auto id = static_cast<std::int64_t>(*id_value);
    if (expected_lasers != 0 && id >= static_cast<std::int64_t>(n)) continue;
    LaserCorrection c;
    for (const Field& f : kFields) {
      if (f.xml_key == nullptr) continue;
      const std::optional<std::string> v = xml_text(px, f);
      if (!v) {
        if (f.required) fail(file, point + ": missing <" + f.xml_key + ">");
        continue;
      }
      c.*f.member = checked_si(file, point + ": <" + f.xml_key + ">", *v, f, f.xml_to_si);
    }
    c.two_pt_correction = c.dist_correction_x_m != 0.0 || c.dist_correction_y_m != 0.0;
    const auto uid = static_cast<std::size_t>(id);
    if (uid < min_i.size()) c.min_intensity = min_i[uid];
    if (uid < max_i.size()) c.max_intensity = max_i[uid];
    check_intensity_order(file, point, c);
    place(cal, seen, id, c, file, n);
  }
  for (std::size_t i = 0; i < n; ++i) {
    if (!seen[i]) fail(file, "no entry for laser_id " + std::to_string(i));
  }
  return cal;
}

}  // namespace

bool Calibration::has_intensity_correction() const noexcept {
  for (const LaserCorrection& l : lasers) {
    if (l.focal_slope != 0.0) return true;
  }
  return false;
}

Calibration load_calibration(const std::filesystem::path& file, std::uint32_t expected_lasers) {
  if (!std::filesystem::exists(file)) fail(file, "file does not exist");
  const std::string text = read_text(file);
  const std::size_t first = text.find_first_not_of(" \t\r\n\xEF\xBB\xBF");
  if (first == std::string::npos) fail(file, "file is empty");
  if (text[first] == '<') return load_xml(file, text, expected_lasers);
  return load_yaml(file, text);
}

void validate_calibration(const Calibration& cal, Model model) {
  const std::uint32_t n = laser_count(model);
  if (cal.lasers.size() != n) {
    throw std::runtime_error("velodyne calibration '" + cal.source + "': has " +
                             std::to_string(cal.lasers.size()) + " lasers, " + model_name(model) +
                             " has " + std::to_string(n));
  }
  for (std::size_t i = 0; i < cal.lasers.size(); ++i) {
    const LaserCorrection& l = cal.lasers[i];
    for (const Field& f : kFields) {
      const double v = l.*f.member;
      if (!(v >= f.min_si && v <= f.max_si)) {
        throw std::runtime_error("velodyne calibration '" + cal.source + "': laser " +
                                 std::to_string(i) + ": '" + f.yaml_key + "' = " + number_text(v) +
                                 " is outside [" + number_text(f.min_si) + ", " +
                                 number_text(f.max_si) + "] (radians and metres expected)");
      }
    }
    check_intensity_order(cal.source, "laser " + std::to_string(i), l);
  }
}

}  // namespace ldn::drivers::velodyne
