// A Velodyne calibration file (YAML, db.xml or VeloView XML: load_calibration() tells them
// apart by content) through load_calibration() and validate_calibration() for every model.
#include <array>
#include <exception>

#include "fuzz_input.hpp"
#include "ldn/drivers/velodyne/calibration.hpp"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  namespace vd = ldn::drivers::velodyne;
  static ldn::fuzz::MemoryFile file("calibration");
  const auto& path = file.write({data, size});
  try {
    const vd::Calibration calibration = vd::load_calibration(path);
    (void)calibration.has_intensity_correction();
    for (const vd::Model model : {vd::Model::kVlp16, vd::Model::kVlp32c, vd::Model::kHdl32e,
                                  vd::Model::kHdl64eS3, vd::Model::kVls128}) {
      try {
        vd::validate_calibration(calibration, model);
      } catch (const std::exception&) {
        // not a table for this model
      }
    }
  } catch (const std::exception&) {
    // refused with a message
  }
  return 0;
}
