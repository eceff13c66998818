// A KITTI scan (.bin points and .label labels) through read_scan() and project_scan() onto a
// 64 × 2048 image. Option byte: SnowyKITTI layout (bit 0), labels present (bit 1). Then one
// record holds the .bin bytes and the rest of the input is the .label file.
#include <cstdint>
#include <exception>
#include <vector>

#include "fuzz_input.hpp"
#include "ldn/core/dataset/kitti.hpp"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  namespace ds = ldn::core::dataset;
  static ldn::fuzz::MemoryFile points_file("points");
  static ldn::fuzz::MemoryFile labels_file("labels");
  ldn::fuzz::FuzzInput input(data, size);
  const std::uint8_t options = input.take_byte();
  const auto points = input.next_record();
  if (!points) return 0;
  const auto& points_path = points_file.write(*points);
  std::optional<std::filesystem::path> labels_path;
  if ((options & 2u) != 0) labels_path = labels_file.write(input.rest());
  try {
    const ds::Scan scan =
        ds::read_scan(points_path, labels_path,
                      (options & 1u) != 0 ? ds::Layout::kSnowyKitti : ds::Layout::kSemanticKitti);
    ldn::core::nn::SphericalProjector projector({}, scan.points.size());
    // One image for every input (project() clears it): allocating 64 x 2048 pixels per input
    // took most of each execution.
    static ldn::core::RangeImage image(ldn::core::RangeImageGeometry{64, 2048, 1});
    std::vector<std::int32_t> pixel_of_point(scan.points.size());
    (void)ds::project_scan(projector, scan.points, image, pixel_of_point);
  } catch (const std::exception&) {
    // refused with a message
  }
  return 0;
}
