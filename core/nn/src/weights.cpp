#include "ldn/core/nn/weights.hpp"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <nlohmann/json.hpp>
#include <random>
#include <span>
#include <stdexcept>

#include "ldn/core/nn/sha256.hpp"

namespace ldn::core::nn {
namespace {

[[noreturn]] void fail(std::string_view source, const std::string& what) {
  throw std::runtime_error("weights file '" + std::string(source) + "': " + what);
}

// Trained weights stay far below this (the shipped model's largest is a batch-norm scale of
// 175). Larger finite values overflow the activations to inf and the logits to NaN.
constexpr float kMaxWeightMagnitude = 1e4f;

void check_values(std::string_view source, const std::string& tensor, std::span<const float> data) {
  for (std::size_t i = 0; i < data.size(); ++i) {
    const float v = data[i];
    if (!std::isfinite(v)) fail(source, "tensor '" + tensor + "' contains a non-finite value");
    if (std::abs(v) > kMaxWeightMagnitude) {
      char value[32];
      std::snprintf(value, sizeof value, "%g", static_cast<double>(v));
      fail(source, "tensor '" + tensor + "' holds " + value + " at index " + std::to_string(i) +
                       ", beyond the ±1e4 of any trained network");
    }
  }
}

std::string shape_str(const std::vector<std::int64_t>& s) {
  std::string out = "[";
  for (std::size_t i = 0; i < s.size(); ++i) out += (i ? ", " : "") + std::to_string(s[i]);
  return out + "]";
}

const std::string* find_meta(const std::map<std::string, std::string>& m,
                             std::initializer_list<const char*> keys) {
  for (const char* k : keys) {
    const auto it = m.find(k);
    if (it != m.end()) return &it->second;
  }
  return nullptr;
}

// Accepts {"mean": [4], "std": [4]} or {"range": {"mean":..,"std":..}, "x": ...}.
Normalisation parse_normalisation(const std::string& text, std::string_view source) {
  Normalisation n;
  nlohmann::json j;
  try {
    j = nlohmann::json::parse(text);
  } catch (const nlohmann::json::exception&) {
    fail(source, "metadata 'normalisation' is not valid JSON");
  }
  auto number = [&](const nlohmann::json& v, const char* what) {
    if (!v.is_number())
      fail(source, std::string("metadata 'normalisation': ") + what + " is not a number");
    const float f = v.get<float>();
    if (!std::isfinite(f)) fail(source, "metadata 'normalisation' has a non-finite value");
    return f;
  };
  const char* channels[4] = {"range", "x", "y", "z"};
  const auto mean_key = j.is_object() ? (j.contains("mean")    ? "mean"
                                         : j.contains("means") ? "means"
                                                               : "")
                                      : "";
  const auto std_key = j.is_object() ? (j.contains("std")    ? "std"
                                        : j.contains("stds") ? "stds"
                                                             : "")
                                     : "";
  if (*mean_key && *std_key) {
    const auto& m = j[mean_key];
    const auto& s = j[std_key];
    if (!m.is_array() || !s.is_array() || m.size() < 4 || s.size() < 4)
      fail(source, "metadata 'normalisation' needs 4 means and 4 stds (range, x, y, z)");
    for (int c = 0; c < 4; ++c) {
      n.mean[c] = number(m[c], "mean");
      n.std[c] = number(s[c], "std");
    }
  } else if (j.is_object() && j.contains("range")) {
    for (int c = 0; c < 4; ++c) {
      const auto it = j.find(channels[c]);
      if (it == j.end() || !it->is_object() || !it->contains("mean") || !it->contains("std"))
        fail(source, std::string("metadata 'normalisation' lacks mean/std for ") + channels[c]);
      n.mean[c] = number((*it)["mean"], "mean");
      n.std[c] = number((*it)["std"], "std");
    }
  } else {
    fail(source, "metadata 'normalisation' has an unknown layout (expected mean/std arrays)");
  }
  for (float s : n.std)
    if (!(s > 0.0f)) fail(source, "metadata 'normalisation' has a non-positive std");
  return n;
}

// Validates one activation's quantization (shared by the loader and with_quantization).
std::string quant_problem(const ActivationQuant& q) {
  if (!std::isfinite(q.scale) || !(q.scale > 0.0f)) return "scale must be finite and positive";
  if (q.zero_point < 0 || q.zero_point > 255) return "zero point must be in 0..255";
  return {};
}

// Moves the `quant.*` tensors out of `tensors`: none (a float model) or exactly one scale and
// one zero point per quantized activation.
std::map<std::string, ActivationQuant, std::less<>> take_activation_quant(
    std::map<std::string, SafeTensor>& tensors, const Architecture& arch, std::string_view source) {
  std::map<std::string, ActivationQuant, std::less<>> out;
  const bool any = std::any_of(tensors.begin(), tensors.end(),
                               [](const auto& t) { return t.first.rfind("quant.", 0) == 0; });
  if (!any) return out;
  auto scalar = [&](const std::string& name) {
    const auto it = tensors.find(name);
    if (it == tensors.end()) fail(source, "int8 model lacks tensor '" + name + "'");
    if (it->second.dtype != DType::kF32 || it->second.data.size() != 1)
      fail(source, "tensor '" + name + "' must be one F32 value");
    const float v = it->second.data[0];
    tensors.erase(it);
    return v;
  };
  for (const auto& name : arch.quantized_activations()) {
    ActivationQuant q;
    q.scale = scalar(quant_scale_tensor(name));
    const float zp = scalar(quant_zero_point_tensor(name));
    if (!(zp >= 0.0f && zp <= 255.0f) || zp != std::floor(zp))
      fail(source,
           "tensor '" + quant_zero_point_tensor(name) + "' is not a whole number in 0..255");
    q.zero_point = static_cast<int>(zp);
    if (const auto problem = quant_problem(q); !problem.empty())
      fail(source, "activation '" + name + "': " + problem);
    out.emplace(name, q);
  }
  return out;
}

}  // namespace

std::vector<ParameterSpec> network_parameters(const Architecture& arch) {
  std::vector<std::string> modules = arch.modules;
  auto module_of = [](const std::string& param) { return param.substr(0, param.find('.')); };
  for (const auto& op : arch.ops)
    if (!op.param.empty() &&
        std::find(modules.begin(), modules.end(), module_of(op.param)) == modules.end())
      modules.push_back(module_of(op.param));
  std::vector<ParameterSpec> p;
  for (const auto& module : modules) {
    std::vector<ParameterSpec> bns;
    for (const auto& op : arch.ops) {
      if (op.param.empty() || module_of(op.param) != module) continue;
      const std::int64_t out = op.channels;
      const std::int64_t in = op.inputs[0] >= 0 ? arch.ops[op.inputs[0]].channels : 4;
      switch (op.kind) {
        case OpKind::kKnnSpatial: p.push_back({op.param, {4, out, 3, 3}}); break;
        case OpKind::kKnnTemporal: p.push_back({op.param, {3, out, 3, 3}}); break;
        case OpKind::kConv:
          p.push_back({op.param + ".weight", {out, in, op.kernel, op.kernel}});
          p.push_back({op.param + ".bias", {out}});
          if (!op.bn.empty()) {
            bns.push_back({op.bn + ".scale", {out}});
            bns.push_back({op.bn + ".shift", {out}});
          }
          break;
        case OpKind::kAttention:
          p.push_back({op.param + ".conv1.weight", {out, out, 1, 1}});
          p.push_back({op.param + ".conv1.bias", {out}});
          p.push_back({op.param + ".conv2.weight", {1, out, 1, 1}});
          p.push_back({op.param + ".conv2.bias", {1}});
          break;
        case OpKind::kHead:
          p.push_back({op.param + ".weight", {out, in, 1, 1}});
          p.push_back({op.param + ".bias", {out}});
          break;
        default: break;
      }
    }
    p.insert(p.end(), bns.begin(), bns.end());
  }
  return p;
}

const std::vector<ParameterSpec>& network_parameters() {
  static const std::vector<ParameterSpec> params = network_parameters(*default_architecture());
  return params;
}

Weights Weights::from_file(SafeTensorsFile file, std::string_view source) {
  const auto& md = file.metadata;
  if (const auto* arch = find_meta(md, {"architecture", "architecture_name", "arch"})) {
    if (*arch != kArchitectureName)
      fail(source,
           "architecture is '" + *arch + "', expected '" + std::string(kArchitectureName) + "'");
  } else {
    fail(source, "metadata lacks 'architecture'");
  }
  if (const auto* ver = find_meta(md, {"version", "architecture_version"})) {
    if (*ver != kArchitectureVersion)
      fail(source, "architecture version is '" + *ver + "', this engine supports '" +
                       std::string(kArchitectureVersion) + "'");
  } else {
    fail(source, "metadata lacks 'version'");
  }
  if (const auto* sum = find_meta(md, {"checksum"})) {
    std::string expected = *sum;
    if (expected.rfind("sha256:", 0) == 0) expected = expected.substr(7);
    if (const auto* algo = find_meta(md, {"checksum_algorithm", "checksum_algo"})) {
      if (*algo != "sha256") fail(source, "unsupported checksum algorithm '" + *algo + "'");
    }
    for (auto& c : expected) c = static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
    const std::string actual = sha256_hex(file.data_section);
    if (expected != actual)
      fail(source,
           "checksum mismatch: metadata says " + expected + ", data section hashes to " + actual);
  } else {
    fail(source, "metadata lacks 'checksum' (sha256 of the data section)");
  }

  Weights w;
  if (const auto* network = find_meta(md, {"network"}))
    w.arch_ = parse_architecture(*network, std::string(source) + " metadata 'network'");
  if (const auto* norm = find_meta(md, {"normalisation", "normalization"}))
    w.normalisation_ = parse_normalisation(*norm, source);
  if (const auto* key = find_meta(md, {"temporal_knn_key"})) {
    if (*key == "range") {
      w.temporal_key_ = TemporalKnnKey::kRange;
    } else if (*key == "previous_x") {
      w.temporal_key_ = TemporalKnnKey::kPreviousX;
    } else {
      fail(source,
           "metadata 'temporal_knn_key' is '" + *key + "', expected 'range' or 'previous_x'");
    }
  }
  std::string missing;
  for (const auto& spec : network_parameters(*w.arch_)) {
    const auto it = file.tensors.find(spec.name);
    if (it == file.tensors.end()) {
      missing += (missing.empty() ? "" : ", ") + spec.name;
      continue;
    }
    if (it->second.dtype != DType::kF32) fail(source, "tensor '" + spec.name + "' is not F32");
    if (it->second.shape != spec.shape)
      fail(source, "tensor '" + spec.name + "' has shape " + shape_str(it->second.shape) +
                       ", expected " + shape_str(spec.shape));
    check_values(source, spec.name, it->second.data);
    w.tensors_.emplace(spec.name, std::move(it->second));
    file.tensors.erase(it);
  }
  if (!missing.empty()) fail(source, "missing tensors: " + missing);
  w.activation_quant_ = take_activation_quant(file.tensors, *w.arch_, source);
  if (!file.tensors.empty()) {
    std::string extra;
    for (const auto& [name, t] : file.tensors) extra += (extra.empty() ? "" : ", ") + name;
    fail(source, "unexpected tensors: " + extra);
  }
  w.metadata_ = std::move(file.metadata);
  return w;
}

Weights Weights::random(std::uint32_t seed, std::shared_ptr<const Architecture> arch) {
  Weights w;
  w.arch_ = std::move(arch);
  std::mt19937 rng(seed);
  for (const auto& spec : network_parameters(*w.arch_)) {
    SafeTensor t;
    t.shape = spec.shape;
    std::size_t count = 1;
    for (auto d : spec.shape) count *= static_cast<std::size_t>(d);
    t.data.resize(count);
    const std::string& n = spec.name;
    float lo = -0.1f, hi = 0.1f;
    if (n.ends_with(".scale")) {
      lo = 0.5f;
      hi = 1.5f;
    } else if (n.ends_with(".weight") || n.ends_with("range_weight")) {
      // Fan-in of a conv weight (O, I, kh, kw) and of the kNN matrices (I, O, 3, 3).
      const bool knn = spec.shape.size() == 4 && spec.shape[2] == 3 && !n.ends_with(".weight");
      const double fan_in = knn ? static_cast<double>(count) / static_cast<double>(spec.shape[1])
                                : static_cast<double>(count) / spec.shape[0];
      hi = static_cast<float>(std::sqrt(3.0 / fan_in));
      lo = -hi;
    }
    std::uniform_real_distribution<float> dist(lo, hi);
    for (auto& v : t.data) v = dist(rng);
    w.tensors_.emplace(spec.name, std::move(t));
  }
  w.metadata_ = {{"architecture", std::string(kArchitectureName)},
                 {"version", std::string(kArchitectureVersion)},
                 {"temporal_knn_key", "range"},
                 {"checksum_algorithm", "sha256"},
                 {"training_data", "none (random weights, seed " + std::to_string(seed) + ")"}};
  if (w.arch_ != default_architecture()) w.metadata_["network"] = w.arch_->text;
  return w;
}

std::span<const float> Weights::tensor(std::string_view name) const {
  const auto it = tensors_.find(name);
  if (it == tensors_.end()) throw std::out_of_range("no weight tensor '" + std::string(name) + "'");
  return it->second.data;
}

bool Weights::has(std::string_view name) const { return tensors_.find(name) != tensors_.end(); }

ActivationQuant Weights::activation_quant(std::string_view activation) const {
  const auto it = activation_quant_.find(activation);
  if (it == activation_quant_.end())
    throw std::out_of_range("no int8 quantization for activation '" + std::string(activation) +
                            "'");
  return it->second;
}

Weights Weights::with_quantization(const std::map<std::string, ActivationQuant>& quant,
                                   const std::map<std::string, std::string>& metadata) const {
  Weights out = *this;
  out.activation_quant_.clear();
  for (const auto& name : arch_->quantized_activations()) {
    const auto it = quant.find(name);
    if (it == quant.end())
      throw std::invalid_argument("quantization lacks activation '" + name + "'");
    if (const auto problem = quant_problem(it->second); !problem.empty())
      throw std::invalid_argument("activation '" + name + "': " + problem);
    out.activation_quant_.emplace(name, it->second);
  }
  if (quant.size() != out.activation_quant_.size())
    throw std::invalid_argument("quantization names an activation the network does not have");
  for (const auto& [k, v] : metadata) out.metadata_[k] = v;
  return out;
}

std::vector<std::byte> Weights::to_safetensors() const {
  std::map<std::string, SafeTensor> tensors(tensors_.begin(), tensors_.end());
  for (const auto& [name, q] : activation_quant_) {
    SafeTensor scale, zero_point;
    scale.shape = zero_point.shape = {1};
    scale.data = {q.scale};
    zero_point.data = {static_cast<float>(q.zero_point)};
    tensors.emplace(quant_scale_tensor(name), std::move(scale));
    tensors.emplace(quant_zero_point_tensor(name), std::move(zero_point));
  }
  auto md = metadata_;
  md.erase("checksum");
  // The checksum covers the data section, which does not depend on the header.
  auto probe = write_safetensors(tensors, {});
  const std::uint64_t header_len = [&] {
    std::uint64_t v = 0;
    for (int i = 7; i >= 0; --i) v = (v << 8) | std::to_integer<std::uint64_t>(probe[i]);
    return v;
  }();
  md["checksum"] = sha256_hex(std::span<const std::byte>(probe).subspan(8 + header_len));
  return write_safetensors(tensors, md);
}

Weights load_weights(const std::filesystem::path& path) {
  return Weights::from_file(read_safetensors(path), path.string());
}

}  // namespace ldn::core::nn
