#include "ldn/rt/config.hpp"

#include <yaml-cpp/eventhandler.h>
#include <yaml-cpp/yaml.h>

#include <array>
#include <cmath>
#include <cstddef>
#include <fstream>
#include <initializer_list>
#include <limits>
#include <optional>
#include <set>
#include <sstream>
#include <stdexcept>
#include <string_view>
#include <utility>
#include <vector>

#include "ldn/drivers/io/udp_packet.hpp"
#include "ldn/drivers/vendor_registry.hpp"

namespace ldn::rt {
namespace {

/// How one value of an enum is spelled in the configuration. The parser and to_string() read
/// the same table, so a name and its value cannot drift apart.
template <typename Enum>
struct EnumName {
  Enum value;
  const char* name;
};

constexpr std::array<EnumName<FilterType>, 7> kFilterTypeNames{{
    {FilterType::kPassThrough, "passthrough"},
    {FilterType::kDror, "dror"},
    {FilterType::kDsor, "dsor"},
    {FilterType::kLior, "lior"},
    {FilterType::kFreeSpace, "freespace"},
    {FilterType::kFreeSpaceDror, "freespace+dror"},
    {FilterType::kDenoiseNet, "4dn"},
}};
constexpr std::array<EnumName<OverloadPolicy>, 2> kOverloadPolicyNames{{
    {OverloadPolicy::kDropOldest, "drop_oldest"},
    {OverloadPolicy::kBlock, "block"},
}};
constexpr std::array<EnumName<TimeSource>, 2> kTimeSourceNames{{
    {TimeSource::kReceive, "receive"},
    {TimeSource::kSensor, "sensor"},
}};
constexpr std::array<EnumName<CloudLayout>, 2> kCloudLayoutNames{{
    {CloudLayout::kOrganized, "organized"},
    {CloudLayout::kDense, "dense"},
}};
constexpr std::array<EnumName<core::filters::EmptyPrevious>, 3> kEmptyPreviousNames{{
    {core::filters::EmptyPrevious::kIgnore, "ignore"},
    {core::filters::EmptyPrevious::kVeto, "veto"},
    {core::filters::EmptyPrevious::kFree, "free"},
}};
constexpr std::array<EnumName<core::filters::PreviousSurface>, 2> kPreviousSurfaceNames{{
    {core::filters::PreviousSurface::kNearest, "nearest"},
    {core::filters::PreviousSurface::kFarthest, "farthest"},
}};
/// The engine's own names (core::nn::to_string) are the configuration's.
template <typename Enum>
EnumName<Enum> engine_name(Enum value) noexcept {
  return {value, core::nn::to_string(value)};
}
const std::array<EnumName<core::nn::Backend>, 3> kBackendNames{
    engine_name(core::nn::Backend::kOnednn), engine_name(core::nn::Backend::kPortable),
    engine_name(core::nn::Backend::kNative)};
const std::array<EnumName<core::nn::Precision>, 2> kPrecisionNames{
    engine_name(core::nn::Precision::kInt8), engine_name(core::nn::Precision::kFp32)};
/// sensor.return_mode stays a string (the decoders' option); these are the accepted ones.
constexpr std::array<std::string_view, 4> kReturnModes{"auto", "strongest", "last", "dual"};

/// The name a choice is written as (read_choice).
std::string_view name_of(std::string_view name) noexcept { return name; }
template <typename Enum>
std::string_view name_of(const EnumName<Enum>& entry) noexcept {
  return entry.name;
}

template <typename Enum, std::size_t N>
const char* name_in(const std::array<EnumName<Enum>, N>& table, Enum value) noexcept {
  for (const auto& entry : table) {
    if (entry.value == value) return entry.name;
  }
  return "?";
}

/// User text as it appears in a message, cut when long: a multi-megabyte value must not
/// become a multi-megabyte error.
std::string shown(std::string_view text) {
  constexpr std::size_t kShown = 64;
  if (text.size() <= kShown) return std::string(text);
  return std::string(text.substr(0, kShown)) + "... (" + std::to_string(text.size()) + " bytes)";
}

std::string in_quotes(std::string_view text) { return "'" + shown(text) + "'"; }

/// True for an integer literal in plain decimal, whatever its size.
bool is_decimal_integer(std::string_view text) noexcept {
  if (!text.empty() && (text.front() == '-' || text.front() == '+')) text.remove_prefix(1);
  if (text.empty()) return false;
  for (const char ch : text) {
    if (ch < '0' || ch > '9') return false;
  }
  return true;
}

/// One mapping of the document, with its dotted key path, that remembers which keys were
/// read so that anything left over can be reported as unknown.
class Section {
 public:
  Section(const YAML::Node& node, std::string path, const std::string& file)
      : node_(node), path_(std::move(path)), file_(file) {
    if (node_ && !node_.IsNull() && !node_.IsMap()) fail(path_, "must be a mapping");
  }

  [[noreturn]] void fail(const std::string& key, const std::string& problem) const {
    throw std::runtime_error(file_ + ": " + (key.empty() ? std::string("(document)") : key) + ": " +
                             problem);
  }

  [[nodiscard]] std::string key_path(std::string_view key) const {
    return path_.empty() ? std::string(key) : path_ + "." + std::string(key);
  }

  /// Rejects keys not in `allowed`.
  void allow(std::initializer_list<std::string_view> allowed) const {
    if (!node_ || !node_.IsMap()) return;
    for (const auto& item : node_) {
      const auto key = item.first.as<std::string>();
      bool known = false;
      for (const auto a : allowed) known = known || a == key;
      if (!known) {
        std::string list;
        for (const auto a : allowed) list += (list.empty() ? "" : ", ") + std::string(a);
        fail(key_path(shown(key)), "unknown key (expected one of: " + list + ")");
      }
    }
  }

  [[nodiscard]] YAML::Node get(std::string_view key) const {
    if (!node_ || !node_.IsMap()) return YAML::Node();
    return node_[std::string(key)];
  }

  [[nodiscard]] Section child(std::string_view key) const {
    return Section(get(key), key_path(key), file_);
  }

  template <typename T>
  void read(std::string_view key, T& out, const char* type_name) const {
    const YAML::Node value = get(key);
    if (!value || value.IsNull()) return;
    if (!value.IsScalar()) fail(key_path(key), std::string("must be ") + type_name);
    try {
      out = value.as<T>();
    } catch (const YAML::Exception&) {
      fail(key_path(key),
           std::string("must be ") + type_name + ", got " + in_quotes(value.as<std::string>()));
    }
  }

  void read_bool(std::string_view key, bool& out) const {
    const YAML::Node value = get(key);
    if (!value || value.IsNull()) return;
    const std::string text = value.IsScalar() ? value.as<std::string>() : "";
    if (text == "true") {
      out = true;
    } else if (text == "false") {
      out = false;
    } else {
      fail(key_path(key), "must be true or false, got " + in_quotes(text));
    }
  }

  void read_string(std::string_view key, std::string& out) const { read(key, out, "a string"); }

  void read_path(std::string_view key, std::filesystem::path& out,
                 const std::filesystem::path& base) const {
    std::string text;
    const YAML::Node value = get(key);
    if (!value || value.IsNull()) return;
    read_string(key, text);
    if (text.empty()) {
      out.clear();
      return;
    }
    const std::filesystem::path p(text);
    out = p.is_absolute() || base.empty() ? p : base / p;
  }

  void read_double(std::string_view key, double& out, double lo, double hi) const {
    double v = out;
    read(key, v, "a number");
    if (!std::isfinite(v) || v < lo || v > hi) {
      std::ostringstream os;
      os << "must be in [" << lo << ", " << hi << "], got " << v;
      fail(key_path(key), os.str());
    }
    out = v;
  }

  template <typename Int>
  void read_int(std::string_view key, Int& out, long long lo, long long hi) const {
    const YAML::Node value = get(key);
    if (!value || value.IsNull()) return;
    const auto out_of_range = [&](const std::string& got) {
      fail(key_path(key),
           "must be in [" + std::to_string(lo) + ", " + std::to_string(hi) + "], got " + got);
    };
    // An integer beyond 64 bits is out of range, not "not an integer".
    if (value.IsScalar() && is_decimal_integer(value.Scalar())) {
      long long v = 0;
      try {
        v = value.as<long long>();
      } catch (const YAML::Exception&) {
        out_of_range(in_quotes(value.Scalar()));
      }
      if (v < lo || v > hi) out_of_range(std::to_string(v));
      out = static_cast<Int>(v);
      return;
    }
    long long v = 0;
    read(key, v, "an integer");
    if (v < lo || v > hi) out_of_range(std::to_string(v));
    out = static_cast<Int>(v);
  }

  /// Reads a string that must be the name of one of `choices`; the one it names, or nullptr
  /// when absent.
  template <typename Choice, std::size_t N>
  [[nodiscard]] const Choice* read_choice(std::string_view key,
                                          const std::array<Choice, N>& choices) const {
    const YAML::Node value = get(key);
    if (!value || value.IsNull()) return nullptr;
    std::string text;
    read_string(key, text);
    std::string list;
    for (const Choice& choice : choices) {
      if (name_of(choice) == text) return &choice;
      list += (list.empty() ? "" : ", ") + std::string(name_of(choice));
    }
    fail(key_path(key), "must be one of " + list + ", got " + in_quotes(text));
  }

  /// read_choice() over an enum's name table; empty when absent.
  template <typename Enum, std::size_t N>
  [[nodiscard]] std::optional<Enum> read_enum(std::string_view key,
                                              const std::array<EnumName<Enum>, N>& table) const {
    const EnumName<Enum>* entry = read_choice(key, table);
    if (entry == nullptr) return std::nullopt;
    return entry->value;
  }

  [[nodiscard]] bool present() const { return node_ && !node_.IsNull(); }

 private:
  YAML::Node node_;
  std::string path_;
  const std::string& file_;
};

void read_stage(const Section& parent, std::string_view name, StageConfig& stage) {
  const Section s = parent.child(name);
  s.allow({"cpu", "priority"});
  s.read_int("cpu", stage.cpu, -1, 1023);
  s.read_int("priority", stage.priority, 0, 99);
}

/// The side file the vendor cannot decode the configured model without.
void require_side_file(const Section& s, const drivers::VendorDescription& vendor,
                       const SensorConfig& c) {
  const std::string reason = vendor.side_file_required(c.model);
  if (reason.empty()) return;
  const bool given = vendor.side_file == drivers::SideFile::kCalibration ? !c.calibration.empty()
                     : vendor.side_file == drivers::SideFile::kMetadata  ? !c.metadata.empty()
                                                                         : true;
  if (!given) s.fail(s.key_path(drivers::side_file_key(vendor.side_file)), reason);
}

void parse_sensor(const Section& s, SensorConfig& c, const std::filesystem::path& base) {
  s.allow({"model", "calibration", "metadata", "address", "port", "source_address", "cut_angle_deg",
           "return_mode", "rpm", "receive_buffer_bytes", "gap_timeout_s", "time_source"});
  s.read_string("model", c.model);
  const drivers::VendorDescription* vendor = drivers::vendor_of_model(c.model);
  if (vendor == nullptr && c.model != "auto") {
    s.fail(s.key_path("model"), "unknown sensor model " + in_quotes(c.model));
  }
  s.read_path("calibration", c.calibration, base);
  s.read_path("metadata", c.metadata, base);
  s.read_string("address", c.address);
  try {
    (void)drivers::io::parse_ipv4(c.address);
  } catch (const std::exception&) {
    s.fail(s.key_path("address"), "not an IPv4 address: " + in_quotes(c.address));
  }
  s.read_int("port", c.port, 1, 65535);
  std::string source;
  s.read_string("source_address", source);
  if (!source.empty()) {
    try {
      c.source_address = drivers::io::parse_ipv4(source);
    } catch (const std::exception&) {
      s.fail(s.key_path("source_address"), "not an IPv4 address: " + in_quotes(source));
    }
  }
  s.read_double("cut_angle_deg", c.cut_angle_deg, 0.0, 360.0);
  if (const auto* mode = s.read_choice("return_mode", kReturnModes)) c.return_mode = *mode;
  if (s.get("rpm") && !s.get("rpm").IsNull()) {
    double rpm = 600.0;
    s.read_double("rpm", rpm, 60.0, 1500.0);
    c.rpm = rpm;
  }
  s.read_int("receive_buffer_bytes", c.receive_buffer_bytes, 65536, 1ll << 30);
  s.read_double("gap_timeout_s", c.gap_timeout_s, 0.001, 10.0);
  if (const auto source = s.read_enum("time_source", kTimeSourceNames)) c.time_source = *source;
  if (vendor != nullptr) require_side_file(s, *vendor, c);
}

/// The core params are float; the Section helpers read doubles.
void read_float(const Section& s, std::string_view key, float& out, double lo, double hi) {
  double v = out;
  s.read_double(key, v, lo, hi);
  out = static_cast<float>(v);
}

/// half_window_rows, half_window_cols and wrap_columns of a classical filter's section.
/// `spatial`: the filter counts neighbours, so the window must hold at least one.
void read_window(const Section& s, core::filters::Window& w, bool spatial) {
  s.read_int("half_window_rows", w.half_rows, 0, 64);
  s.read_int("half_window_cols", w.half_cols, 0, 256);
  s.read_bool("wrap_columns", w.wrap_columns);
  if (spatial && w.half_rows == 0 && w.half_cols == 0) {
    s.fail(s.key_path("half_window_cols"), "the window must contain at least one neighbour");
  }
}

void parse_dror(const Section& d, core::filters::DrorParams& p) {
  d.allow({"radius_multiplier", "azimuth_resolution_deg", "min_search_radius_m", "min_neighbours",
           "half_window_rows", "half_window_cols", "wrap_columns"});
  read_float(d, "radius_multiplier", p.radius_multiplier, 0.01, 100.0);
  // auto (the default): the sensor's horizontal resolution, from its range image.
  const YAML::Node alpha = d.get("azimuth_resolution_deg");
  if (alpha && alpha.IsScalar() && alpha.Scalar() == "auto") {
    p.azimuth_resolution_deg = 0.0f;
  } else if (alpha && !alpha.IsNull()) {
    read_float(d, "azimuth_resolution_deg", p.azimuth_resolution_deg, 0.001, 10.0);
  }
  read_float(d, "min_search_radius_m", p.min_search_radius_m, 0.0, 10.0);
  d.read_int("min_neighbours", p.min_neighbours, 1, 100);
  read_window(d, p.window, true);
}

void parse_dsor(const Section& d, core::filters::DsorParams& p) {
  d.allow({"neighbours", "std_multiplier", "range_multiplier", "half_window_rows",
           "half_window_cols", "wrap_columns"});
  d.read_int("neighbours", p.neighbours, 1, core::filters::DsorParams::kMaxNeighbours);
  read_float(d, "std_multiplier", p.std_multiplier, -100.0, 100.0);
  read_float(d, "range_multiplier", p.range_multiplier, 1e-6, 100.0);
  read_window(d, p.window, true);
}

void parse_lior(const Section& d, core::filters::LiorParams& p) {
  d.allow({"intensity_threshold", "detection_range_m", "search_radius_m", "min_neighbours",
           "half_window_rows", "half_window_cols", "wrap_columns"});
  read_float(d, "intensity_threshold", p.intensity_threshold, 0.0, 65535.0);
  read_float(d, "detection_range_m", p.detection_range_m, 0.1, 1000.0);
  read_float(d, "search_radius_m", p.search_radius_m, 0.001, 10.0);
  d.read_int("min_neighbours", p.min_neighbours, 1, 100);
  read_window(d, p.window, true);
}

void parse_free_space(const Section& d, core::filters::FreeSpaceParams& p) {
  d.allow({"margin_m", "relative_margin", "empty_previous", "surface", "half_window_rows",
           "half_window_cols", "wrap_columns"});
  read_float(d, "margin_m", p.margin_m, 0.0, 100.0);
  read_float(d, "relative_margin", p.relative_margin, 0.0, 10.0);
  if (const auto empty = d.read_enum("empty_previous", kEmptyPreviousNames)) {
    p.empty_previous = *empty;
  }
  if (const auto surface = d.read_enum("surface", kPreviousSurfaceNames)) p.surface = *surface;
  read_window(d, p.window, false);
}

void parse_filter(const Section& s, FilterConfig& c, const std::filesystem::path& base) {
  s.allow({"type", "model", "precision", "backend", "threads", "threshold", "intensity_scale",
           "dror", "dsor", "lior", "freespace"});
  if (const auto type = s.read_enum("type", kFilterTypeNames)) c.type = *type;
  s.read_path("model", c.model, base);
  // bf16 is a precision users ask for (other engines have it): say so instead of "unknown".
  const YAML::Node precision = s.get("precision");
  if (precision && precision.IsScalar() && precision.Scalar() == "bf16") {
    s.fail(s.key_path("precision"), "bf16 is not available in this build (use fp32 or int8)");
  }
  if (const auto p = s.read_enum("precision", kPrecisionNames)) c.precision = *p;
  if (const auto backend = s.read_enum("backend", kBackendNames)) c.backend = *backend;
  s.read_int("threads", c.threads, 1, 64);
  s.read_double("threshold", c.threshold, 0.0, 1.0);
  s.read_double("intensity_scale", c.intensity_scale, 0.0, 255.0);
  parse_dror(s.child("dror"), c.classical.dror);
  parse_dsor(s.child("dsor"), c.classical.dsor);
  parse_lior(s.child("lior"), c.classical.lior);
  parse_free_space(s.child("freespace"), c.classical.free_space);
  if (c.type == FilterType::kDenoiseNet && c.model.empty()) {
    s.fail(s.key_path("model"), "required when filter.type is 4dn");
  }
}

void parse_pipeline(const Section& s, PipelineConfig& c) {
  s.allow({"deadline_ms", "overload", "queue_depth", "packet_ring_bytes", "degraded",
           "stats_period_s", "stages"});
  s.read_double("deadline_ms", c.deadline_ms, 0.0, 10000.0);
  if (const auto overload = s.read_enum("overload", kOverloadPolicyNames)) c.overload = *overload;
  s.read_int("queue_depth", c.queue_depth, 1, 16);
  s.read_int("packet_ring_bytes", c.packet_ring_bytes, 1 << 17, 1ll << 30);
  s.read_double("stats_period_s", c.stats_period_s, 0.0, 3600.0);
  const Section d = s.child("degraded");
  d.allow({"enabled", "after_misses", "recover_after"});
  d.read_bool("enabled", c.degraded_enabled);
  d.read_int("after_misses", c.degraded_after_misses, 1, 1000);
  d.read_int("recover_after", c.degraded_recover_after, 1, 100000);
  const Section stages = s.child("stages");
  stages.allow({"receive", "assemble", "filter", "publish"});
  read_stage(stages, "receive", c.receive);
  read_stage(stages, "assemble", c.assemble);
  read_stage(stages, "filter", c.filter);
  read_stage(stages, "publish", c.publish);
}

bool valid_ros_name(const std::string& name) {
  if (name.empty() || name.front() == '/' || name.back() == '/') return false;
  char previous = '/';
  for (const char ch : name) {
    const bool ok = (ch >= 'a' && ch <= 'z') || (ch >= 'A' && ch <= 'Z') ||
                    (ch >= '0' && ch <= '9') || ch == '_' || ch == '/';
    if (!ok) return false;
    // A segment may not start with a digit or be empty.
    if (previous == '/' && (ch == '/' || (ch >= '0' && ch <= '9'))) return false;
    previous = ch;
  }
  return true;
}

void parse_dds(const Section& s, DdsConfig& c, const std::filesystem::path& base) {
  s.allow(
      {"domain", "prefix", "frame_id", "topics", "layout", "max_blocking_ms", "cyclone_config"});
  s.read_int("domain", c.domain, 0, 232);
  s.read_string("prefix", c.prefix);
  if (!valid_ros_name(c.prefix)) {
    s.fail(s.key_path("prefix"),
           "must be a ROS name: letters, digits, '_' and '/' separators, no leading or trailing "
           "'/', got " +
               in_quotes(c.prefix));
  }
  s.read_string("frame_id", c.frame_id);
  if (c.frame_id.empty()) s.fail(s.key_path("frame_id"), "must not be empty");
  const Section t = s.child("topics");
  t.allow({"points", "points_raw", "points_snow", "status"});
  t.read_bool("points", c.points);
  t.read_bool("points_raw", c.points_raw);
  t.read_bool("points_snow", c.points_snow);
  t.read_bool("status", c.status);
  if (const auto layout = s.read_enum("layout", kCloudLayoutNames)) c.layout = *layout;
  s.read_double("max_blocking_ms", c.max_blocking_ms, 1.0, 10000.0);
  std::filesystem::path xml;
  s.read_path("cyclone_config", xml, base);
  c.cyclone_config = xml.string();
}

/// yaml-cpp keeps every entry of a mapping and node[key] returns the first, so a key given
/// twice would lose its second value without a word: refuse it anywhere in the document.
void reject_duplicate_keys(const YAML::Node& root, const std::string& file) {
  // A configuration has a few hundred nodes; the bound also ends alias loops.
  constexpr std::size_t kMaxNodes = 100000;
  const auto fail = [&](const std::string& key, const std::string& problem) {
    throw std::runtime_error(file + ": " + (key.empty() ? std::string("(document)") : key) + ": " +
                             problem);
  };
  std::vector<std::pair<YAML::Node, std::string>> pending{{root, ""}};
  std::size_t visited = 0;
  while (!pending.empty()) {
    const auto [node, path] = std::move(pending.back());
    pending.pop_back();
    if (++visited > kMaxNodes) fail(path, "more than 100000 values: not a configuration");
    if (node.IsMap()) {
      std::set<std::string> keys;
      for (const auto& item : node) {
        if (!item.first.IsScalar()) fail(path, "a key must be a plain name, not a list or mapping");
        const std::string& key = item.first.Scalar();
        std::string key_path = (path.empty() ? "" : path + ".") + shown(key);
        if (!keys.insert(key).second) fail(key_path, "duplicate key (given more than once)");
        pending.emplace_back(item.second, std::move(key_path));
      }
    } else if (node.IsSequence()) {
      std::size_t index = 0;
      for (const auto& element : node) {
        pending.emplace_back(element, path + "[" + std::to_string(index++) + "]");
      }
    }
  }
}

/// Counts the documents of a YAML stream, stopping at the second: whether there is more than
/// one is all parse_config() needs. Not YAML::LoadAll(): the yaml-cpp of Debian 12 (0.7) loops
/// forever on some malformed streams, "," for one, appending an empty document each turn until
/// memory runs out (jbeder/yaml-cpp#1040, fixed upstream by stopping at the first empty
/// document, as this does).
class DocumentCounter final : public YAML::EventHandler {
 public:
  static bool more_than_one(const std::string& yaml) {
    std::istringstream in(yaml);
    YAML::Parser parser(in);
    DocumentCounter counter;
    std::size_t documents = 0;
    while (documents < 2) {
      counter.content_ = false;
      if (!parser.HandleNextDocument(counter)) break;
      if (documents > 0 && !counter.content_) break;
      ++documents;
    }
    return documents > 1;
  }

  void OnDocumentStart(const YAML::Mark&) override {}
  void OnDocumentEnd() override {}
  void OnNull(const YAML::Mark&, YAML::anchor_t) override {}
  void OnAlias(const YAML::Mark&, YAML::anchor_t) override { content_ = true; }
  void OnScalar(const YAML::Mark&, const std::string&, YAML::anchor_t,
                const std::string&) override {
    content_ = true;
  }
  void OnSequenceStart(const YAML::Mark&, const std::string&, YAML::anchor_t,
                       YAML::EmitterStyle::value) override {
    content_ = true;
  }
  void OnSequenceEnd() override {}
  void OnMapStart(const YAML::Mark&, const std::string&, YAML::anchor_t,
                  YAML::EmitterStyle::value) override {
    content_ = true;
  }
  void OnMapEnd() override {}

 private:
  bool content_ = false;
};

}  // namespace

Config parse_config(const std::string& yaml, const std::string& name,
                    const std::filesystem::path& base_dir) {
  YAML::Node root;
  bool several_documents = false;
  try {
    several_documents = DocumentCounter::more_than_one(yaml);
    root = YAML::Load(yaml);
  } catch (const YAML::Exception& e) {
    throw std::runtime_error(name + ": not valid YAML: " + e.what());
  }
  // One file configures one pipeline; a second document would otherwise be ignored.
  if (several_documents) {
    throw std::runtime_error(name +
                             ": (document): more than one YAML document (separated by '---'); a "
                             "configuration is one");
  }
  Config config;
  const Section top(root, "", name);
  if (!root || root.IsNull()) top.fail("", "empty configuration");
  reject_duplicate_keys(root, name);
  top.allow({"sensor", "filter", "pipeline", "dds"});
  if (!top.get("sensor")) top.fail("sensor", "missing section");
  parse_sensor(top.child("sensor"), config.sensor, base_dir);
  parse_filter(top.child("filter"), config.filter, base_dir);
  parse_pipeline(top.child("pipeline"), config.pipeline);
  parse_dds(top.child("dds"), config.dds, base_dir);
  return config;
}

Config load_config(const std::filesystem::path& path) {
  std::ifstream in(path);
  if (!in) throw std::runtime_error(path.string() + ": cannot open configuration file");
  std::ostringstream text;
  text << in.rdbuf();
  Config config = parse_config(text.str(), path.string(), path.parent_path());
  config.source = path;
  return config;
}

void check_files(const Config& config) {
  const std::string file = config.source.empty() ? "config" : config.source.string();
  auto need = [&](const std::filesystem::path& p, const char* key) {
    if (p.empty()) return;
    std::error_code ec;
    if (!std::filesystem::is_regular_file(p, ec)) {
      throw std::runtime_error(file + ": " + key + ": file not found: " + p.string());
    }
    std::ifstream probe(p, std::ios::binary);
    if (!probe) throw std::runtime_error(file + ": " + key + ": cannot read " + p.string());
  };
  need(config.sensor.calibration, "sensor.calibration");
  need(config.sensor.metadata, "sensor.metadata");
  if (config.filter.type == FilterType::kDenoiseNet) need(config.filter.model, "filter.model");
  const std::string& xml = config.dds.cyclone_config;
  if (!xml.empty() && xml.front() != '<') need(xml, "dds.cyclone_config");
}

const char* to_string(FilterType type) noexcept { return name_in(kFilterTypeNames, type); }

const char* to_string(OverloadPolicy policy) noexcept {
  return name_in(kOverloadPolicyNames, policy);
}

const char* to_string(TimeSource source) noexcept { return name_in(kTimeSourceNames, source); }

std::optional<FilterType> filter_type_from_name(std::string_view name) noexcept {
  for (const auto& entry : kFilterTypeNames)
    if (name == entry.name) return entry.value;
  return std::nullopt;
}

std::optional<TimeSource> time_source_from_name(std::string_view name) noexcept {
  for (const auto& entry : kTimeSourceNames)
    if (name == entry.name) return entry.value;
  return std::nullopt;
}

}  // namespace ldn::rt
