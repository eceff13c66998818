#include "ldn/core/nn/safetensors.hpp"

#include <algorithm>
#include <bit>
#include <cstring>
#include <fstream>
#include <limits>
#include <nlohmann/json.hpp>
#include <stdexcept>

namespace ldn::core::nn {
namespace {

static_assert(std::endian::native == std::endian::little,
              "tensor data is little-endian and copied as is");

// A header larger than this is not a weight file of ours (protects against lying lengths).
constexpr std::uint64_t kMaxHeaderBytes = 64u << 20;

[[noreturn]] void fail(std::string_view source, const std::string& what) {
  throw std::runtime_error("weights file '" + std::string(source) + "': " + what);
}

std::uint64_t load_u64_le(const std::byte* p) noexcept {
  std::uint64_t v = 0;
  for (int i = 7; i >= 0; --i) v = (v << 8) | std::to_integer<std::uint64_t>(p[i]);
  return v;
}

}  // namespace

SafeTensorsFile parse_safetensors(std::span<const std::byte> bytes, std::string_view source) {
  if (bytes.size() < 8) fail(source, "truncated: shorter than the 8-byte header length");
  const std::uint64_t header_len = load_u64_le(bytes.data());
  if (header_len < 2 || header_len > kMaxHeaderBytes)
    fail(source, "implausible header length " + std::to_string(header_len));
  if (header_len > bytes.size() - 8)
    fail(source, "truncated: header length " + std::to_string(header_len) + " exceeds file size " +
                     std::to_string(bytes.size()));
  const auto* header_begin = reinterpret_cast<const char*>(bytes.data() + 8);
  nlohmann::json header;
  try {
    header = nlohmann::json::parse(header_begin, header_begin + header_len);
  } catch (const nlohmann::json::exception& e) {
    fail(source, std::string("header is not valid JSON: ") + e.what());
  }
  if (!header.is_object()) fail(source, "header is not a JSON object");

  SafeTensorsFile out;
  const std::span<const std::byte> data = bytes.subspan(8 + header_len);
  out.data_section.assign(data.begin(), data.end());

  struct Range {
    std::uint64_t begin, end;
    std::string name;
  };
  std::vector<Range> ranges;
  for (const auto& [name, entry] : header.items()) {
    if (name == "__metadata__") {
      if (!entry.is_object()) fail(source, "__metadata__ is not an object");
      for (const auto& [key, value] : entry.items()) {
        if (!value.is_string()) fail(source, "__metadata__ value of '" + key + "' is not a string");
        out.metadata[key] = value.get<std::string>();
      }
      continue;
    }
    const std::string where = "tensor '" + name + "': ";
    if (!entry.is_object()) fail(source, where + "entry is not an object");
    const auto dtype = entry.find("dtype");
    const auto shape = entry.find("shape");
    const auto offsets = entry.find("data_offsets");
    if (dtype == entry.end() || shape == entry.end() || offsets == entry.end())
      fail(source, where + "needs dtype, shape and data_offsets");
    if (!dtype->is_string()) fail(source, where + "dtype is not a string");
    SafeTensor tensor;
    const std::string dtype_name = dtype->get<std::string>();
    if (dtype_name == "F32") {
      tensor.dtype = DType::kF32;
    } else if (dtype_name == "U8") {
      tensor.dtype = DType::kU8;
    } else {
      fail(source, where + "unsupported dtype " + dtype_name + " (expected F32 or U8)");
    }
    const std::uint64_t element_bytes = tensor.dtype == DType::kF32 ? sizeof(float) : 1;
    if (!shape->is_array() || shape->size() > 8) fail(source, where + "shape is not a short array");
    std::uint64_t count = 1;
    for (const auto& d : *shape) {
      if (!d.is_number_unsigned()) fail(source, where + "shape has a non-integer or negative dim");
      const std::uint64_t dim = d.get<std::uint64_t>();
      if (dim != 0 && count > std::numeric_limits<std::uint32_t>::max() / dim)
        fail(source, where + "shape too large");
      count *= dim;
      tensor.shape.push_back(static_cast<std::int64_t>(dim));
    }
    if (!offsets->is_array() || offsets->size() != 2 || !(*offsets)[0].is_number_unsigned() ||
        !(*offsets)[1].is_number_unsigned())
      fail(source, where + "data_offsets must be two non-negative integers");
    const std::uint64_t begin = (*offsets)[0].get<std::uint64_t>();
    const std::uint64_t end = (*offsets)[1].get<std::uint64_t>();
    if (begin > end || end > data.size())
      fail(source, where + "data_offsets [" + std::to_string(begin) + ", " + std::to_string(end) +
                       "] outside the data section of " + std::to_string(data.size()) + " bytes");
    if (end - begin != count * element_bytes)
      fail(source, where + "data_offsets span " + std::to_string(end - begin) +
                       " bytes but the shape needs " + std::to_string(count * element_bytes));
    if (tensor.dtype == DType::kF32) {
      tensor.data.resize(count);
      if (count > 0) std::memcpy(tensor.data.data(), data.data() + begin, count * sizeof(float));
    } else {
      tensor.bytes.resize(count);
      if (count > 0) std::memcpy(tensor.bytes.data(), data.data() + begin, count);
    }
    ranges.push_back({begin, end, name});
    out.tensors.emplace(name, std::move(tensor));
  }
  std::sort(ranges.begin(), ranges.end(),
            [](const Range& a, const Range& b) { return a.begin < b.begin; });
  for (std::size_t i = 1; i < ranges.size(); ++i) {
    if (ranges[i].begin < ranges[i - 1].end)
      fail(source, "tensors '" + ranges[i - 1].name + "' and '" + ranges[i].name + "' overlap");
  }
  return out;
}

SafeTensorsFile read_safetensors(const std::filesystem::path& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) fail(path.string(), "cannot open (missing or unreadable)");
  in.seekg(0, std::ios::end);
  const std::streamoff size = in.tellg();
  if (size < 0) fail(path.string(), "cannot determine size");
  in.seekg(0);
  std::vector<std::byte> bytes(static_cast<std::size_t>(size));
  if (size > 0 && !in.read(reinterpret_cast<char*>(bytes.data()), size))
    fail(path.string(), "read error");
  return parse_safetensors(bytes, path.string());
}

std::vector<std::byte> write_safetensors(const std::map<std::string, SafeTensor>& tensors,
                                         const std::map<std::string, std::string>& metadata) {
  nlohmann::json header = nlohmann::json::object();
  std::uint64_t offset = 0;
  auto byte_size = [](const SafeTensor& t) {
    return t.dtype == DType::kF32 ? t.data.size() * sizeof(float) : t.bytes.size();
  };
  for (const auto& [name, t] : tensors) {
    const std::uint64_t bytes = byte_size(t);
    header[name] = {{"dtype", t.dtype == DType::kF32 ? "F32" : "U8"},
                    {"shape", t.shape},
                    {"data_offsets", {offset, offset + bytes}}};
    offset += bytes;
  }
  if (!metadata.empty()) header["__metadata__"] = metadata;
  std::string text = header.dump();
  while ((text.size() + 8) % 8 != 0) text.push_back(' ');  // keeps the data section aligned
  std::vector<std::byte> out(8 + text.size() + offset);
  const std::uint64_t len = text.size();
  for (int i = 0; i < 8; ++i) out[i] = static_cast<std::byte>((len >> (8 * i)) & 0xff);
  std::memcpy(out.data() + 8, text.data(), text.size());
  std::size_t pos = 8 + text.size();
  for (const auto& [name, t] : tensors) {
    const std::size_t bytes = byte_size(t);
    if (bytes > 0)
      std::memcpy(out.data() + pos,
                  t.dtype == DType::kF32 ? static_cast<const void*>(t.data.data())
                                         : static_cast<const void*>(t.bytes.data()),
                  bytes);
    pos += bytes;
  }
  return out;
}

}  // namespace ldn::core::nn
