#include "ldn/core/dataset/kitti.hpp"

#include <algorithm>
#include <bit>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <fstream>
#include <stdexcept>
#include <system_error>

namespace ldn::core::dataset {
namespace fs = std::filesystem;

namespace {

struct LayoutDirs {
  const char* points;
  const char* labels;
};

LayoutDirs dirs(Layout layout) noexcept {
  return layout == Layout::kSnowyKitti ? LayoutDirs{"snow_velodyne", "snow_labels"}
                                       : LayoutDirs{"velodyne", "labels"};
}

std::vector<std::byte> read_file(const fs::path& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) throw std::runtime_error(path.string() + ": cannot open");
  std::error_code ec;
  const auto size = fs::file_size(path, ec);
  if (ec) throw std::runtime_error(path.string() + ": cannot read size: " + ec.message());
  std::vector<std::byte> bytes(size);
  if (size > 0 &&
      !in.read(reinterpret_cast<char*>(bytes.data()), static_cast<std::streamsize>(size)))
    throw std::runtime_error(path.string() + ": read failed");
  return bytes;
}

// Files are little-endian on disk whatever the host is.
float load_f32(const std::byte* p) noexcept {
  std::uint32_t u = static_cast<std::uint32_t>(p[0]) | (static_cast<std::uint32_t>(p[1]) << 8) |
                    (static_cast<std::uint32_t>(p[2]) << 16) |
                    (static_cast<std::uint32_t>(p[3]) << 24);
  return std::bit_cast<float>(u);
}

std::uint32_t load_u32(const std::byte* p) noexcept {
  return static_cast<std::uint32_t>(p[0]) | (static_cast<std::uint32_t>(p[1]) << 8) |
         (static_cast<std::uint32_t>(p[2]) << 16) | (static_cast<std::uint32_t>(p[3]) << 24);
}

void store_u32(std::byte* p, std::uint32_t v) noexcept {
  for (int i = 0; i < 4; ++i) p[i] = static_cast<std::byte>((v >> (8 * i)) & 0xFFu);
}

void write_file(const fs::path& path, const std::vector<std::byte>& bytes) {
  std::ofstream out(path, std::ios::binary | std::ios::trunc);
  if (!out) throw std::runtime_error(path.string() + ": cannot create");
  out.write(reinterpret_cast<const char*>(bytes.data()),
            static_cast<std::streamsize>(bytes.size()));
  if (!out) throw std::runtime_error(path.string() + ": write failed");
}

bool parse_frame_number(const std::string& stem, std::uint32_t& out) noexcept {
  if (stem.empty() || stem.size() > 9) return false;
  std::uint32_t v = 0;
  for (const char c : stem) {
    if (c < '0' || c > '9') return false;
    v = v * 10 + static_cast<std::uint32_t>(c - '0');
  }
  out = v;
  return true;
}

bool has_layout(const fs::path& seq, Layout layout) {
  std::error_code ec;
  return fs::is_directory(seq / dirs(layout).points, ec);
}

void list_sequence(const fs::path& seq, const std::string& name, Layout layout,
                   std::vector<FrameRef>& out) {
  const LayoutDirs d = dirs(layout);
  std::error_code ec;
  for (const auto& entry : fs::directory_iterator(seq / d.points, ec)) {
    if (!entry.is_regular_file() || entry.path().extension() != ".bin") continue;
    FrameRef ref;
    ref.sequence = name;
    if (!parse_frame_number(entry.path().stem().string(), ref.index))
      throw std::runtime_error(entry.path().string() +
                               ": file name is not a frame number (expected e.g. 000030.bin)");
    ref.points = entry.path();
    ref.labels = seq / d.labels / (entry.path().stem().string() + ".label");
    out.push_back(std::move(ref));
  }
  if (ec) throw std::runtime_error((seq / d.points).string() + ": cannot list: " + ec.message());
}

}  // namespace

const char* to_string(Layout layout) noexcept {
  return layout == Layout::kSnowyKitti ? "snowykitti" : "semantickitti";
}

std::uint16_t default_snow_label(Layout layout) noexcept {
  return layout == Layout::kSnowyKitti ? kSnowyKittiSnow : kSemanticKittiFallingSnow;
}

const char* semantic_class_name(std::uint16_t label, Layout layout) noexcept {
  if (layout == Layout::kSnowyKitti) return label == 0 ? "non-snow" : label == 1 ? "snow" : nullptr;
  // semantic-kitti.yaml (Behley et al. 2019) and the WADS snow classes.
  struct Named {
    std::uint16_t label;
    const char* name;
  };
  static constexpr Named kClasses[] = {
      {0, "unlabeled"},
      {1, "outlier"},
      {10, "car"},
      {11, "bicycle"},
      {13, "bus"},
      {15, "motorcycle"},
      {16, "on-rails"},
      {18, "truck"},
      {20, "other-vehicle"},
      {30, "person"},
      {31, "bicyclist"},
      {32, "motorcyclist"},
      {40, "road"},
      {44, "parking"},
      {48, "sidewalk"},
      {49, "other-ground"},
      {50, "building"},
      {51, "fence"},
      {52, "other-structure"},
      {60, "lane-marking"},
      {70, "vegetation"},
      {71, "trunk"},
      {72, "terrain"},
      {80, "pole"},
      {81, "traffic-sign"},
      {99, "other-object"},
      {110, "falling-snow"},
      {111, "accumulated-snow"},
      {252, "moving-car"},
      {253, "moving-bicyclist"},
      {254, "moving-person"},
      {255, "moving-motorcyclist"},
      {256, "moving-on-rails"},
      {257, "moving-bus"},
      {258, "moving-truck"},
      {259, "moving-other-vehicle"},
  };
  for (const Named& c : kClasses)
    if (c.label == label) return c.name;
  return nullptr;
}

std::string frame_stem(std::uint32_t frame) {
  char buf[16];
  std::snprintf(buf, sizeof buf, "%06u", frame);
  return buf;
}

Scan read_scan(const fs::path& points, const std::optional<fs::path>& labels, Layout layout) {
  const std::vector<std::byte> bytes = read_file(points);
  if (bytes.size() % 16 != 0)
    throw std::runtime_error(points.string() + ": size " + std::to_string(bytes.size()) +
                             " is not a whole number of 16-byte (x, y, z, intensity) records");
  const std::size_t n = bytes.size() / 16;
  std::vector<std::byte> label_bytes;
  if (labels) {
    label_bytes = read_file(*labels);
    if (label_bytes.size() != n * 4)
      throw std::runtime_error(labels->string() + ": holds " +
                               std::to_string(label_bytes.size() / 4) + " labels (" +
                               std::to_string(label_bytes.size()) + " bytes) but " +
                               points.string() + " holds " + std::to_string(n) + " points");
  }
  Scan scan;
  scan.slots = n;
  scan.points.reserve(n);
  if (labels) scan.labels.reserve(n);
  for (std::size_t i = 0; i < n; ++i) {
    const std::byte* rec = bytes.data() + 16 * i;
    const Point p{load_f32(rec), load_f32(rec + 4), load_f32(rec + 8), load_f32(rec + 12)};
    if (layout == Layout::kSnowyKitti && p.x == -1.0f && p.y == -1.0f && p.z == -1.0f &&
        p.intensity == -1.0f) {
      ++scan.padding_slots;
      continue;
    }
    if (!std::isfinite(p.x) || !std::isfinite(p.y) || !std::isfinite(p.z) ||
        (p.x == 0.0f && p.y == 0.0f && p.z == 0.0f)) {
      ++scan.invalid_points;
      continue;
    }
    scan.points.push_back(p);
    if (labels) scan.labels.push_back(load_u32(label_bytes.data() + 4 * i));
  }
  return scan;
}

void write_scan(const fs::path& sequence_dir, Layout layout, std::uint32_t frame,
                std::span<const Point> points, std::span<const std::uint32_t> labels) {
  if (!labels.empty() && labels.size() != points.size())
    throw std::invalid_argument("write_scan: " + std::to_string(labels.size()) + " labels for " +
                                std::to_string(points.size()) + " points");
  const LayoutDirs d = dirs(layout);
  std::error_code ec;
  fs::create_directories(sequence_dir / d.points, ec);
  if (ec) throw std::runtime_error((sequence_dir / d.points).string() + ": " + ec.message());
  std::vector<std::byte> bytes(points.size() * 16);
  for (std::size_t i = 0; i < points.size(); ++i) {
    const float v[4] = {points[i].x, points[i].y, points[i].z, points[i].intensity};
    for (int k = 0; k < 4; ++k)
      store_u32(bytes.data() + 16 * i + 4 * k, std::bit_cast<std::uint32_t>(v[k]));
  }
  write_file(sequence_dir / d.points / (frame_stem(frame) + ".bin"), bytes);
  if (labels.empty()) return;
  fs::create_directories(sequence_dir / d.labels, ec);
  if (ec) throw std::runtime_error((sequence_dir / d.labels).string() + ": " + ec.message());
  std::vector<std::byte> lb(labels.size() * 4);
  for (std::size_t i = 0; i < labels.size(); ++i) store_u32(lb.data() + 4 * i, labels[i]);
  write_file(sequence_dir / d.labels / (frame_stem(frame) + ".label"), lb);
}

Dataset Dataset::open(const fs::path& dir, std::optional<Layout> layout) {
  std::error_code ec;
  if (!fs::is_directory(dir, ec))
    throw std::runtime_error(dir.string() + ": dataset directory not found");
  Dataset ds;
  ds.root_ = dir;
  // One sequence directory, or a root with sequences/NN/.
  std::vector<std::pair<fs::path, std::string>> sequences;
  const auto detect = [&](const fs::path& seq) -> std::optional<Layout> {
    if (layout) return has_layout(seq, *layout) ? layout : std::nullopt;
    if (has_layout(seq, Layout::kSnowyKitti)) return Layout::kSnowyKitti;
    if (has_layout(seq, Layout::kSemanticKitti)) return Layout::kSemanticKitti;
    return std::nullopt;
  };
  std::optional<Layout> found;
  if (auto l = detect(dir)) {
    found = l;
    sequences.emplace_back(dir, fs::absolute(dir, ec).lexically_normal().filename().string());
    if (sequences.back().second.empty())
      sequences.back().second =
          fs::absolute(dir, ec).lexically_normal().parent_path().filename().string();
  } else if (fs::is_directory(dir / "sequences", ec)) {
    for (const auto& entry : fs::directory_iterator(dir / "sequences", ec)) {
      if (!entry.is_directory()) continue;
      const auto l = detect(entry.path());
      if (!l) continue;
      if (found && *found != *l)
        throw std::runtime_error(dir.string() +
                                 ": sequences mix the SemanticKITTI and SnowyKITTI layouts");
      found = l;
      sequences.emplace_back(entry.path(), entry.path().filename().string());
    }
  }
  if (!found)
    throw std::runtime_error(dir.string() +
                             ": no scans found (expected velodyne/ or snow_velodyne/ here, or "
                             "sequences/NN/ folders holding them)");
  ds.layout_ = *found;
  for (const auto& [path, name] : sequences) list_sequence(path, name, ds.layout_, ds.frames_);
  std::sort(ds.frames_.begin(), ds.frames_.end(), [](const FrameRef& a, const FrameRef& b) {
    return a.sequence != b.sequence ? a.sequence < b.sequence : a.index < b.index;
  });
  if (ds.frames_.empty()) throw std::runtime_error(dir.string() + ": no .bin scans found");
  return ds;
}

const FrameRef* Dataset::find(const std::string& sequence, std::uint32_t index) const {
  const auto it = std::lower_bound(
      frames_.begin(), frames_.end(), std::make_pair(sequence, index),
      [](const FrameRef& f, const std::pair<std::string, std::uint32_t>& key) {
        return f.sequence != key.first ? f.sequence < key.first : f.index < key.second;
      });
  if (it == frames_.end() || it->sequence != sequence || it->index != index) return nullptr;
  return &*it;
}

Scan Dataset::read(const FrameRef& frame) const {
  std::error_code ec;
  const bool labelled = fs::exists(frame.labels, ec);
  return read_scan(frame.points, labelled ? std::optional<fs::path>(frame.labels) : std::nullopt,
                   layout_);
}

std::optional<ProjectionStats> project_scan(nn::SphericalProjector& projector,
                                            std::span<const Point> points, RangeImage& image,
                                            std::span<std::int32_t> pixel_of_point) {
  if (pixel_of_point.size() != points.size()) return std::nullopt;
  if (!projector.project(points, image, pixel_of_point)) return std::nullopt;
  ProjectionStats stats;
  stats.points = points.size();
  stats.dropped = projector.dropped();
  stats.distinct_pixels = image.count_valid(0);
  const std::size_t drawn = stats.points - stats.dropped;
  stats.collisions = drawn > stats.distinct_pixels ? drawn - stats.distinct_pixels : 0;
  return stats;
}

}  // namespace ldn::core::dataset
