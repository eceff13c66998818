#include "ldn/core/nn/architecture.hpp"

#include <algorithm>
#include <fstream>
#include <map>
#include <nlohmann/json.hpp>
#include <set>
#include <sstream>
#include <stdexcept>

#include "default_architecture.hpp"  // generated from models/arch/4denoisenet.json
#include "ldn/core/nn/intensity.hpp"

namespace ldn::core::nn {
namespace {

using nlohmann::json;

[[noreturn]] void fail(std::string_view source, const std::string& what) {
  throw std::runtime_error("network description '" + std::string(source) + "': " + what);
}

const std::map<std::string, OpKind, std::less<>>& op_kinds() {
  static const std::map<std::string, OpKind, std::less<>> kinds = {
      {"knn_spatial", OpKind::kKnnSpatial},
      {"knn_temporal", OpKind::kKnnTemporal},
      {"conv", OpKind::kConv},
      {"concat", OpKind::kConcat},
      {"avg_pool", OpKind::kAvgPool},
      {"pixel_shuffle", OpKind::kPixelShuffle},
      {"attention", OpKind::kAttention},
      {"head", OpKind::kHead},
      {"intensity", OpKind::kIntensity},
  };
  return kinds;
}

// The kernels behind each op support these settings only; anything else is refused here
// rather than computed wrongly.
struct Checker {
  std::string_view source;
  const json& op;
  const std::string& name;
  void require(bool ok, const std::string& what) const {
    if (!ok) fail(source, "op '" + name + "': " + what);
  }
  int integer(const char* key, int fallback) const {
    if (!op.contains(key)) return fallback;
    require(op[key].is_number_integer(), std::string("'") + key + "' must be an integer");
    return op[key].get<int>();
  }
  std::string text(const char* key) const {
    if (!op.contains(key)) return {};
    require(op[key].is_string(), std::string("'") + key + "' must be a string");
    return op[key].get<std::string>();
  }
};

std::vector<std::string> input_names(const Checker& c) {
  std::vector<std::string> names;
  if (c.op.contains("input")) names.push_back(c.text("input"));
  if (c.op.contains("inputs")) {
    c.require(c.op["inputs"].is_array(), "'inputs' must be a list");
    for (const auto& v : c.op["inputs"]) {
      c.require(v.is_string(), "'inputs' must name tensors");
      names.push_back(v.get<std::string>());
    }
  }
  return names;
}

// Shape rules of each op: sets `a.channels` and `a.level` from its inputs.
void infer_shape(const Checker& c, const Architecture& arch, ArchOp& a) {
  const auto in = [&](std::size_t i) -> const ArchOp& { return arch.ops[a.inputs[i]]; };
  const auto arity = [&](std::size_t n) {
    c.require(a.inputs.size() == n, "expects " + std::to_string(n) + " input(s)");
  };
  const bool net_inputs =
      std::all_of(a.inputs.begin(), a.inputs.end(), [](int i) { return i < 0; });
  const bool no_net_inputs =
      std::all_of(a.inputs.begin(), a.inputs.end(), [](int i) { return i >= 0; });
  c.require(net_inputs || no_net_inputs, "mixes network inputs and tensors");
  if (a.kind != OpKind::kKnnSpatial && a.kind != OpKind::kKnnTemporal &&
      a.kind != OpKind::kIntensity)
    c.require(no_net_inputs, "only the kNN and intensity ops read the network input");
  switch (a.kind) {
    case OpKind::kKnnSpatial:
    case OpKind::kKnnTemporal: {
      const bool spatial = a.kind == OpKind::kKnnSpatial;
      c.require(spatial ? a.inputs == std::vector<int>{kInputCurrent}
                        : a.inputs == std::vector<int>{kInputCurrent, kInputPrevious},
                spatial ? "reads [\"input.current\"]"
                        : "reads [\"input.current\", \"input.previous\"]");
      c.require(c.integer("window", 0) == (spatial ? 5 : 7),
                spatial ? "the kernel's window is 5" : "the kernel's window is 7");
      c.require(c.integer("neighbours", 0) == 9, "the kernel selects 9 neighbours");
      a.channels = c.integer("out", 0);
      c.require(a.channels >= 1 && a.channels <= 32, "'out' must be in 1..32");
      c.require(!a.param.empty(), "needs 'weight'");
      a.level = 0;
      return;
    }
    case OpKind::kConv:
      arity(1);
      a.channels = c.integer("out", 0);
      c.require(a.channels >= 1 && a.channels <= 4096, "'out' must be in 1..4096");
      c.require(a.kernel >= 1 && a.kernel <= 7 && a.dilation >= 1 && a.dilation <= 4 &&
                    a.pad >= 0 && a.pad <= 8,
                "kernel 1..7, dilation 1..4, pad 0..8");
      // Same-size output only: the next op reads the grid this one was given.
      c.require((a.kernel - 1) * a.dilation == 2 * a.pad,
                "must keep the size (pad = dilation * (kernel - 1) / 2)");
      a.level = in(0).level;
      return;
    case OpKind::kConcat: {
      c.require(a.inputs.size() >= 2, "concatenates at least 2 tensors");
      a.level = in(0).level;
      for (std::size_t i = 0; i < a.inputs.size(); ++i) {
        c.require(in(i).level == a.level, "inputs differ in resolution");
        a.channels += in(i).channels;
      }
      return;
    }
    case OpKind::kAvgPool:
      arity(1);
      c.require(c.integer("kernel", 3) == 3 && c.integer("stride", 2) == 2 &&
                    c.integer("pad", 1) == 1,
                "the pooling kernel is 3x3, stride 2, pad 1");
      a.channels = in(0).channels;
      a.level = in(0).level + 1;
      return;
    case OpKind::kPixelShuffle:
      arity(1);
      c.require(c.integer("factor", 2) == 2, "factor must be 2");
      c.require(in(0).channels % 4 == 0 && in(0).level >= 1,
                "needs channels divisible by 4 at a reduced resolution");
      a.channels = in(0).channels / 4;
      a.level = in(0).level - 1;
      return;
    case OpKind::kAttention:
      arity(2);
      c.require(in(0).channels == in(1).channels && in(0).level == in(1).level,
                "x and guide must have the same shape");
      a.channels = in(0).channels;
      c.require(a.channels <= 256, "at most 256 channels");
      a.level = in(0).level;
      return;
    case OpKind::kIntensity:
      c.require(a.inputs == std::vector<int>{kInputCurrent}, "reads [\"input.current\"]");
      c.require(arch.reads_intensity, "needs \"intensity\" in 'input.channels'");
      a.channels = c.integer("out", 0);
      c.require(a.channels == kIntensityFeatures, "'out' must be 4 (NETWORK.md §7)");
      a.level = 0;
      return;
    case OpKind::kHead:
      arity(1);
      c.require(c.integer("classes", 0) == 3, "'classes' must be 3 (empty, non-snow, snow)");
      a.channels = 3;
      c.require(in(0).level == 0, "reads a full-resolution tensor");
      c.require(in(0).channels % 8 == 0 && in(0).channels <= 256,
                "its input needs a multiple of 8 channels, at most 256");
      a.level = 0;
      return;
  }
}

ArchOp parse_op(std::string_view source, const json& op, const Architecture& arch) {
  if (!op.is_object() || !op.contains("name") || !op["name"].is_string() || !op.contains("op") ||
      !op["op"].is_string())
    fail(source, "every op needs a string 'name' and 'op'");
  ArchOp a;
  a.name = op["name"].get<std::string>();
  const Checker c{source, op, a.name};
  c.require(arch.find(a.name) < 0, "the name is used twice");
  const auto kind = op_kinds().find(op["op"].get<std::string>());
  c.require(kind != op_kinds().end(), "unknown op '" + op["op"].get<std::string>() + "'");
  a.kind = kind->second;
  for (const auto& in : input_names(c)) {
    if (in == "input.current" || in == "input.previous") {
      a.inputs.push_back(in == "input.current" ? kInputCurrent : kInputPrevious);
      continue;
    }
    const int i = arch.find(in);
    c.require(i >= 0, "input '" + in + "' is not written by an earlier op");
    a.inputs.push_back(i);
  }
  a.kernel = c.integer("kernel", 1);
  a.dilation = c.integer("dilation", 1);
  a.pad = c.integer("pad", 0);
  a.bn = c.text("bn");
  a.alias = c.text("alias");
  a.param = a.kind == OpKind::kKnnSpatial || a.kind == OpKind::kKnnTemporal ? c.text("weight")
                                                                            : c.text("param");
  if (a.param.empty() && a.kind != OpKind::kKnnSpatial && a.kind != OpKind::kKnnTemporal &&
      a.kind != OpKind::kIntensity)
    a.param = a.name;
  a.stage = c.text("stage");
  if (a.stage.empty()) a.stage = a.name.substr(0, a.name.find('.'));
  if (const auto r = c.text("residual"); !r.empty()) {
    c.require(a.kind == OpKind::kConv, "only a conv takes a residual");
    a.residual = arch.find(r);
    c.require(a.residual >= 0 && arch.ops[a.residual].kind == OpKind::kConv,
              "residual '" + r + "' is not an earlier conv");
  }
  if (op.contains("dropout"))
    c.require(op["dropout"].is_number() && op["dropout"].get<double>() >= 0.0 &&
                  op["dropout"].get<double>() < 1.0,
              "'dropout' must be in [0, 1)");
  infer_shape(c, arch, a);
  if (a.residual >= 0) {
    const ArchOp& r = arch.ops[a.residual];
    c.require(r.channels == a.channels && r.level == a.level, "residual shape differs");
  }
  return a;
}

// Graph-wide rules: the storage sharing the engine relies on, one kNN pass, one head last,
// timing stages in one piece each.
void check_graph(std::string_view source, const Architecture& arch) {
  const int n = static_cast<int>(arch.ops.size());
  std::vector<int> in_concat(n, -1), consumers(n, 0), residual_of(n, -1);
  int knn_spatial = 0, knn_temporal = 0, heads = 0, intensity = 0;
  for (int i = 0; i < n; ++i) {
    const ArchOp& op = arch.ops[i];
    knn_spatial += op.kind == OpKind::kKnnSpatial;
    knn_temporal += op.kind == OpKind::kKnnTemporal;
    heads += op.kind == OpKind::kHead;
    intensity += op.kind == OpKind::kIntensity;
    for (int in : op.inputs) {
      if (in < 0) continue;
      ++consumers[in];
      if (op.kind != OpKind::kConcat) continue;
      if (in_concat[in] >= 0) fail(source, "'" + arch.ops[in].name + "' feeds two concatenations");
      in_concat[in] = i;
      const OpKind k = arch.ops[in].kind;
      if (k == OpKind::kConcat || k == OpKind::kKnnSpatial || k == OpKind::kKnnTemporal ||
          k == OpKind::kHead)
        fail(source, "concatenation '" + op.name +
                         "' takes a conv, pooling, pixel shuffle, attention or "
                         "intensity output, not '" +
                         arch.ops[in].name + "'");
    }
    if (op.residual >= 0) {
      if (residual_of[op.residual] >= 0)
        fail(source, "'" + arch.ops[op.residual].name + "' is the residual of two convs");
      residual_of[op.residual] = i;
    }
  }
  for (int i = 0; i < n; ++i)
    if (residual_of[i] >= 0 && (consumers[i] > 0 || in_concat[i] >= 0))
      fail(source, "'" + arch.ops[i].name + "' is a residual: its storage is overwritten by '" +
                       arch.ops[residual_of[i]].name + "', so nothing else may read it");
  if (knn_spatial != 1 || knn_temporal != 1)
    fail(source, "needs exactly one knn_spatial and one knn_temporal op");
  if (arch.reads_intensity != (intensity == 1))
    fail(source, arch.reads_intensity ? "lists \"intensity\" as an input but has no intensity op"
                                      : "has more than one intensity op");
  if (heads != 1 || arch.ops.back().kind != OpKind::kHead)
    fail(source, "needs exactly one head, as the last op");
  std::set<std::string> finished;
  for (int i = 0; i < n; ++i) {
    if (i > 0 && arch.ops[i].stage != arch.ops[i - 1].stage) finished.insert(arch.ops[i - 1].stage);
    if (finished.count(arch.ops[i].stage))
      fail(source, "stage '" + arch.ops[i].stage + "' is split by other ops");
  }
}

}  // namespace

int Architecture::find(std::string_view n) const noexcept {
  for (std::size_t i = 0; i < ops.size(); ++i)
    if (ops[i].name == n || (!ops[i].alias.empty() && ops[i].alias == n))
      return static_cast<int>(i);
  return -1;
}

std::vector<std::string> Architecture::quantized_activations() const {
  std::vector<std::string> names;
  for (const auto& op : ops)
    if (op.kind == OpKind::kKnnSpatial || op.kind == OpKind::kKnnTemporal ||
        op.kind == OpKind::kConv || op.kind == OpKind::kAttention || op.kind == OpKind::kIntensity)
      names.push_back(op.name);
  return names;
}

const std::string& Architecture::activation_of(int i) const {
  const ArchOp& op = ops.at(static_cast<std::size_t>(i));
  if (op.kind == OpKind::kAvgPool || op.kind == OpKind::kPixelShuffle)
    return activation_of(op.inputs[0]);
  return op.name;
}

std::vector<int> Architecture::concat_sources(int i) const {
  std::vector<int> out;
  for (int in : ops.at(static_cast<std::size_t>(i)).inputs) {
    if (ops[in].kind == OpKind::kConcat) {
      const auto inner = concat_sources(in);
      out.insert(out.end(), inner.begin(), inner.end());
    } else {
      out.push_back(in);
    }
  }
  return out;
}

int Architecture::max_level() const noexcept {
  int level = 0;
  for (const auto& op : ops) level = std::max(level, op.level);
  return level;
}

std::shared_ptr<const Architecture> parse_architecture(std::string_view text,
                                                       std::string_view source) {
  json j;
  try {
    j = json::parse(text);
  } catch (const json::exception& e) {
    fail(source, std::string("not valid JSON (") + e.what() + ")");
  }
  if (!j.is_object() || !j.contains("name") || !j["name"].is_string() || !j.contains("ops") ||
      !j["ops"].is_array() || j["ops"].empty())
    fail(source, "needs a string 'name' and a non-empty list 'ops'");
  auto arch = std::make_shared<Architecture>();
  arch->name = j["name"].get<std::string>();
  arch->text = std::string(text);
  const json channels = j.value("input", json::object()).value("channels", json::array());
  if (channels != json::array({"range", "x", "y", "z"}) &&
      channels != json::array({"range", "x", "y", "z", "intensity"}))
    fail(source,
         "the engine's input is [\"range\", \"x\", \"y\", \"z\"], optionally followed by "
         "\"intensity\" ('input.channels')");
  arch->reads_intensity = channels.size() == 5;
  if (j.contains("modules")) {
    if (!j["modules"].is_array()) fail(source, "'modules' must be a list of names");
    for (const auto& m : j["modules"]) {
      if (!m.is_string()) fail(source, "'modules' must be a list of names");
      arch->modules.push_back(m.get<std::string>());
    }
  }
  for (const auto& op : j["ops"]) arch->ops.push_back(parse_op(source, op, *arch));
  check_graph(source, *arch);
  return arch;
}

std::shared_ptr<const Architecture> load_architecture(const std::string& path) {
  std::ifstream in(path);
  if (!in) throw std::runtime_error("network description '" + path + "': cannot open");
  std::stringstream text;
  text << in.rdbuf();
  return parse_architecture(text.str(), path);
}

const std::shared_ptr<const Architecture>& default_architecture() {
  static const std::shared_ptr<const Architecture> arch =
      parse_architecture(detail::kDefaultArchitectureJson, "built-in 4denoisenet.json");
  return arch;
}

}  // namespace ldn::core::nn
