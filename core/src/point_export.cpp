#include "ldn/core/point_export.hpp"

#include <cmath>
#include <cstring>
#include <fstream>
#include <limits>
#include <stdexcept>
#include <string>
#include <vector>

namespace ldn::core {
namespace {

std::ofstream open_for_writing(const std::filesystem::path& path) {
  std::ofstream out(path, std::ios::binary | std::ios::trunc);
  if (!out) throw std::runtime_error("cannot write " + path.string());
  return out;
}

void finish(std::ofstream& out, const std::filesystem::path& path) {
  out.flush();
  if (!out) throw std::runtime_error("write failed: " + path.string());
}

#pragma pack(push, 1)
struct PcdPoint {
  float x, y, z, intensity;
  std::uint16_t ring;
  std::uint8_t return_type;
  float t;
};
#pragma pack(pop)
static_assert(sizeof(PcdPoint) == 23);

}  // namespace

void write_kitti_bin(const RangeImage& image, const std::filesystem::path& path) {
  std::ofstream out = open_for_writing(path);
  std::vector<float> buffer;
  buffer.reserve(image.count_valid() * 4);
  for (std::size_t p = 0; p < image.range_m.size(); ++p) {
    if (!image.valid(p)) continue;
    buffer.insert(buffer.end(), {image.x_m[p], image.y_m[p], image.z_m[p], image.intensity[p]});
  }
  out.write(reinterpret_cast<const char*>(buffer.data()),
            static_cast<std::streamsize>(buffer.size() * sizeof(float)));
  finish(out, path);
}

void write_pcd(const RangeImage& image, const std::filesystem::path& path, bool organized) {
  const float nan = std::numeric_limits<float>::quiet_NaN();
  std::vector<PcdPoint> points;
  points.reserve(organized ? image.range_m.size() : image.count_valid());
  for (std::uint32_t layer = 0; layer < image.layers(); ++layer) {
    for (std::uint32_t row = 0; row < image.rows(); ++row) {
      for (std::uint32_t col = 0; col < image.cols(); ++col) {
        const std::size_t p = image.index(layer, row, col);
        const bool valid = image.valid(p);
        if (!valid && !organized) continue;
        PcdPoint point{};
        point.x = valid ? image.x_m[p] : nan;
        point.y = valid ? image.y_m[p] : nan;
        point.z = valid ? image.z_m[p] : nan;
        point.intensity = image.intensity[p];
        point.ring = static_cast<std::uint16_t>(row);
        point.return_type = static_cast<std::uint8_t>(image.return_type[p]);
        point.t = static_cast<float>(image.time_offset_ns[p] * 1e-9);
        points.push_back(point);
      }
    }
  }
  const std::size_t width = organized ? image.cols() : points.size();
  const std::size_t height = organized ? static_cast<std::size_t>(image.rows()) * image.layers()
                                       : 1;
  std::string header =
      "# .PCD v0.7 - Point Cloud Data file format\nVERSION 0.7\n"
      "FIELDS x y z intensity ring return_type t\nSIZE 4 4 4 4 2 1 4\nTYPE F F F F U U F\n"
      "COUNT 1 1 1 1 1 1 1\nWIDTH " +
      std::to_string(width) + "\nHEIGHT " + std::to_string(height) +
      "\nVIEWPOINT 0 0 0 1 0 0 0\nPOINTS " + std::to_string(points.size()) + "\nDATA binary\n";
  std::ofstream out = open_for_writing(path);
  out.write(header.data(), static_cast<std::streamsize>(header.size()));
  out.write(reinterpret_cast<const char*>(points.data()),
            static_cast<std::streamsize>(points.size() * sizeof(PcdPoint)));
  finish(out, path);
}

}  // namespace ldn::core
