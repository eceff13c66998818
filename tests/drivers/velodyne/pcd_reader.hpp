#pragma once
// Minimal reader of binary PCD files (the nebula ground-truth clouds) and a point matcher.

#include <cmath>
#include <cstdint>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <stdexcept>
#include <string>
#include <unordered_map>
#include <vector>

namespace ldn::test::velodyne {

struct PcdPoint {
  float x = 0, y = 0, z = 0;
  int channel = -1;  ///< -1 when the file has no such field
  int return_type = -1;
  float distance = -1.0f;
};

/// Reads x, y, z (and channel, return_type, distance when present) of a `DATA binary` PCD.
inline std::vector<PcdPoint> read_pcd(const std::filesystem::path& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) throw std::runtime_error(path.string() + ": cannot open");
  std::vector<std::string> fields;
  std::vector<int> sizes;
  std::vector<char> types;
  std::size_t points = 0;
  std::string line;
  while (std::getline(in, line)) {
    std::istringstream ss(line);
    std::string key;
    ss >> key;
    if (key == "FIELDS") {
      for (std::string f; ss >> f;) fields.push_back(f);
    } else if (key == "SIZE") {
      for (int s; ss >> s;) sizes.push_back(s);
    } else if (key == "TYPE") {
      for (char t; ss >> t;) types.push_back(t);
    } else if (key == "POINTS") {
      ss >> points;
    } else if (key == "DATA") {
      std::string kind;
      ss >> kind;
      if (kind != "binary") throw std::runtime_error(path.string() + ": only binary PCD");
      break;
    }
  }
  if (fields.size() != sizes.size() || fields.size() != types.size())
    throw std::runtime_error(path.string() + ": inconsistent header");
  std::vector<std::size_t> offset(fields.size());
  std::size_t stride = 0;
  for (std::size_t i = 0; i < fields.size(); ++i) {
    offset[i] = stride;
    stride += static_cast<std::size_t>(sizes[i]);
  }
  std::vector<char> data(points * stride);
  in.read(data.data(), static_cast<std::streamsize>(data.size()));
  if (static_cast<std::size_t>(in.gcount()) != data.size())
    throw std::runtime_error(path.string() + ": truncated data");
  auto get = [&](std::size_t p, std::size_t f) -> double {
    const char* src = data.data() + p * stride + offset[f];
    if (types[f] == 'F' && sizes[f] == 4) {
      float v;
      std::memcpy(&v, src, 4);
      return v;
    }
    std::uint64_t v = 0;
    std::memcpy(&v, src, static_cast<std::size_t>(sizes[f]));
    return static_cast<double>(v);
  };
  std::vector<PcdPoint> out(points);
  for (std::size_t f = 0; f < fields.size(); ++f) {
    for (std::size_t p = 0; p < points; ++p) {
      const double v = get(p, f);
      PcdPoint& q = out[p];
      if (fields[f] == "x") q.x = static_cast<float>(v);
      if (fields[f] == "y") q.y = static_cast<float>(v);
      if (fields[f] == "z") q.z = static_cast<float>(v);
      if (fields[f] == "channel") q.channel = static_cast<int>(v);
      if (fields[f] == "return_type") q.return_type = static_cast<int>(v);
      if (fields[f] == "distance") q.distance = static_cast<float>(v);
    }
  }
  return out;
}

/// Nearest-neighbour lookup on a voxel hash.
class PointIndex {
 public:
  PointIndex(const std::vector<PcdPoint>& pts, float cell) : pts_(pts), cell_(cell) {
    for (std::size_t i = 0; i < pts.size(); ++i)
      cells_[key(pts[i].x, pts[i].y, pts[i].z)].push_back(i);
  }
  /// Index of the nearest point within `radius` (<= cell), or -1.
  long nearest(float x, float y, float z, float radius) const {
    const long cx = static_cast<long>(std::floor(x / cell_));
    const long cy = static_cast<long>(std::floor(y / cell_));
    const long cz = static_cast<long>(std::floor(z / cell_));
    long best = -1;
    float best_d2 = radius * radius;
    for (long dx = -1; dx <= 1; ++dx)
      for (long dy = -1; dy <= 1; ++dy)
        for (long dz = -1; dz <= 1; ++dz) {
          const auto it = cells_.find(pack(cx + dx, cy + dy, cz + dz));
          if (it == cells_.end()) continue;
          for (std::size_t i : it->second) {
            const float ex = pts_[i].x - x, ey = pts_[i].y - y, ez = pts_[i].z - z;
            const float d2 = ex * ex + ey * ey + ez * ez;
            if (d2 <= best_d2) {
              best_d2 = d2;
              best = static_cast<long>(i);
            }
          }
        }
    return best;
  }

 private:
  static std::int64_t pack(long x, long y, long z) {
    return ((static_cast<std::int64_t>(x) & 0x1FFFFF) << 42) |
           ((static_cast<std::int64_t>(y) & 0x1FFFFF) << 21) |
           (static_cast<std::int64_t>(z) & 0x1FFFFF);
  }
  std::int64_t key(float x, float y, float z) const {
    return pack(static_cast<long>(std::floor(x / cell_)), static_cast<long>(std::floor(y / cell_)),
                static_cast<long>(std::floor(z / cell_)));
  }
  const std::vector<PcdPoint>& pts_;
  float cell_;
  std::unordered_map<std::int64_t, std::vector<std::size_t>> cells_;
};

}  // namespace ldn::test::velodyne
