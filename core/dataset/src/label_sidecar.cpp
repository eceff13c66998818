#include "ldn/core/dataset/label_sidecar.hpp"

#include <algorithm>
#include <array>
#include <cstring>
#include <fstream>
#include <iterator>
#include <stdexcept>
#include <string>

namespace ldn::core::dataset {
namespace {

constexpr char kMagic[8] = {'L', 'D', 'N', 'L', 'A', 'B', 'E', 'L'};
constexpr std::uint32_t kOneLayerVersion = 1;
constexpr std::uint32_t kLayersVersion = 2;
constexpr std::uint32_t kMaxLayers = 2;

void put_u32(std::ofstream& out, std::uint32_t v) {
  const std::array<char, 4> b = {static_cast<char>(v & 0xFF), static_cast<char>((v >> 8) & 0xFF),
                                 static_cast<char>((v >> 16) & 0xFF),
                                 static_cast<char>((v >> 24) & 0xFF)};
  out.write(b.data(), b.size());
}

std::uint32_t get_u32(const std::vector<char>& bytes, std::size_t at) {
  std::uint32_t v = 0;
  for (int i = 3; i >= 0; --i) v = (v << 8) | static_cast<std::uint8_t>(bytes[at + i]);
  return v;
}

bool valid_labels(std::span<const std::uint8_t> labels) {
  return std::all_of(labels.begin(), labels.end(), [](std::uint8_t v) { return v <= 2; });
}

}  // namespace

void write_label_sidecar(const std::filesystem::path& path, const LabelSidecar& sidecar) {
  if (sidecar.layers == 0 || sidecar.layers > kMaxLayers) {
    throw std::invalid_argument("label sidecar: " + std::to_string(sidecar.layers) +
                                " layers, expected 1 or 2");
  }
  const std::size_t pixels = static_cast<std::size_t>(sidecar.rows) * sidecar.cols * sidecar.layers;
  for (std::size_t f = 0; f < sidecar.frames.size(); ++f) {
    if (sidecar.frames[f].size() != pixels || !valid_labels(sidecar.frames[f])) {
      throw std::invalid_argument("label sidecar: frame " + std::to_string(f) +
                                  " is not layers x rows x cols labels of 0, 1 or 2");
    }
  }
  std::ofstream out(path, std::ios::binary | std::ios::trunc);
  if (!out) throw std::runtime_error("cannot write " + path.string());
  out.write(kMagic, sizeof(kMagic));
  put_u32(out, sidecar.layers == 1 ? kOneLayerVersion : kLayersVersion);
  put_u32(out, static_cast<std::uint32_t>(sidecar.frames.size()));
  put_u32(out, sidecar.rows);
  put_u32(out, sidecar.cols);
  if (sidecar.layers != 1) put_u32(out, sidecar.layers);
  for (const auto& f : sidecar.frames) {
    out.write(reinterpret_cast<const char*>(f.data()), static_cast<std::streamsize>(f.size()));
  }
  if (!out) throw std::runtime_error("write failed: " + path.string());
}

LabelSidecar read_label_sidecar(const std::filesystem::path& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) throw std::runtime_error(path.string() + ": cannot open the label sidecar");
  const std::vector<char> bytes{std::istreambuf_iterator<char>(in),
                                std::istreambuf_iterator<char>()};
  constexpr std::size_t kOneLayerHeader = sizeof(kMagic) + 16;
  if (bytes.size() < kOneLayerHeader || std::memcmp(bytes.data(), kMagic, sizeof(kMagic)) != 0) {
    throw std::runtime_error(path.string() + ": not a label sidecar (no LDNLABEL header)");
  }
  const std::uint32_t version = get_u32(bytes, 8);
  if (version != kOneLayerVersion && version != kLayersVersion) {
    throw std::runtime_error(path.string() + ": label sidecar version " + std::to_string(version) +
                             " is not supported");
  }
  const std::size_t header = version == kOneLayerVersion ? kOneLayerHeader : kOneLayerHeader + 4;
  if (bytes.size() < header) {
    throw std::runtime_error(path.string() + ": label sidecar header cut short");
  }
  LabelSidecar s;
  const std::uint32_t frames = get_u32(bytes, 12);
  s.rows = get_u32(bytes, 16);
  s.cols = get_u32(bytes, 20);
  s.layers = version == kOneLayerVersion ? 1 : get_u32(bytes, 24);
  if (s.layers == 0 || s.layers > kMaxLayers) {
    throw std::runtime_error(path.string() + ": label sidecar with " + std::to_string(s.layers) +
                             " layers (expected 1 or 2)");
  }
  // 64-bit sizes: a header's u32 product may not overflow into a size that happens to match.
  const std::uint64_t pixels = std::uint64_t{s.rows} * s.cols * s.layers;
  if (std::uint64_t{bytes.size() - header} != pixels * frames) {
    throw std::runtime_error(path.string() + ": " + std::to_string(bytes.size() - header) +
                             " label bytes for " + std::to_string(frames) + " frames of " +
                             std::to_string(s.layers) + "x" + std::to_string(s.rows) + "x" +
                             std::to_string(s.cols));
  }
  s.frames.resize(frames);
  for (std::uint32_t f = 0; f < frames; ++f) {
    const auto* begin = reinterpret_cast<const std::uint8_t*>(bytes.data()) + header + f * pixels;
    s.frames[f].assign(begin, begin + pixels);
    if (!valid_labels(s.frames[f])) {
      throw std::runtime_error(path.string() + ": frame " + std::to_string(f) +
                               " holds a label other than 0, 1, 2");
    }
  }
  return s;
}

}  // namespace ldn::core::dataset
