#include "ldn/drivers/velodyne/model.hpp"

#include <array>
#include <cstddef>

namespace ldn::drivers::velodyne {

const char* model_name(Model model) noexcept {
  switch (model) {
    case Model::kVlp16: return "VLP-16";
    case Model::kVlp16HiRes: return "VLP-16-HiRes";
    case Model::kVlp32c: return "VLP-32C";
    case Model::kHdl32e: return "HDL-32E";
    case Model::kHdl64eS2: return "HDL-64E-S2";
    case Model::kHdl64eS3: return "HDL-64E-S3";
    case Model::kVls128: return "VLS-128";
  }
  return "unknown";
}

std::optional<Model> model_from_name(std::string_view name) noexcept {
  // Normalise to lower-case alphanumerics so that every common spelling compares equal.
  std::array<char, 32> buf{};
  std::size_t n = 0;
  for (char ch : name) {
    if (ch == '-' || ch == '_' || ch == ' ' || ch == '.') continue;
    if (n == buf.size()) return std::nullopt;
    if (ch >= 'A' && ch <= 'Z') ch = static_cast<char>(ch - 'A' + 'a');
    buf[n++] = ch;
  }
  const std::string_view s(buf.data(), n);
  struct Alias {
    std::string_view name;
    Model model;
  };
  static constexpr Alias kAliases[] = {
      {"vlp16", Model::kVlp16},           {"puck", Model::kVlp16},
      {"pucklite", Model::kVlp16},        {"vlp16lite", Model::kVlp16},
      {"vlp16hires", Model::kVlp16HiRes}, {"vlp16hr", Model::kVlp16HiRes},
      {"puckhires", Model::kVlp16HiRes},  {"hires", Model::kVlp16HiRes},
      {"vlp32c", Model::kVlp32c},         {"vlp32", Model::kVlp32c},
      {"ultrapuck", Model::kVlp32c},      {"hdl32e", Model::kHdl32e},
      {"hdl32", Model::kHdl32e},          {"hdl64es2", Model::kHdl64eS2},
      {"hdl64es21", Model::kHdl64eS2},    {"hdl64s2", Model::kHdl64eS2},
      {"hdl64es3", Model::kHdl64eS3},     {"hdl64s3", Model::kHdl64eS3},
      {"vls128", Model::kVls128},         {"alphaprime", Model::kVls128},
      {"vlp128", Model::kVls128},
  };
  for (const Alias& a : kAliases) {
    if (a.name == s) return a.model;
  }
  return std::nullopt;
}

const char* return_mode_name(ReturnMode mode) noexcept {
  switch (mode) {
    case ReturnMode::kStrongest: return "strongest";
    case ReturnMode::kLast: return "last";
    case ReturnMode::kDual: return "dual";
  }
  return "unknown";
}

std::uint32_t laser_count(Model model) noexcept {
  switch (model) {
    case Model::kVlp16:
    case Model::kVlp16HiRes: return 16;
    case Model::kVlp32c:
    case Model::kHdl32e: return 32;
    case Model::kHdl64eS2:
    case Model::kHdl64eS3: return 64;
    case Model::kVls128: return 128;
  }
  return 0;
}

double distance_resolution_m(Model model) noexcept {
  switch (model) {
    case Model::kVlp32c:
    case Model::kVls128: return 0.004;
    default: return 0.002;
  }
}

std::uint8_t product_id(Model model) noexcept {
  switch (model) {
    case Model::kVlp16: return 0x22;
    case Model::kVlp16HiRes: return 0x24;
    case Model::kVlp32c: return 0x28;
    case Model::kHdl32e: return 0x21;
    case Model::kVls128: return 0xA1;
    case Model::kHdl64eS2:
    case Model::kHdl64eS3: return 0;
  }
  return 0;
}

bool requires_calibration(Model model) noexcept {
  return model == Model::kHdl64eS2 || model == Model::kHdl64eS3;
}

double firing_cycle_us(Model model) noexcept {
  // lidar-drivers.md 1.5: one column = one firing sequence of every laser.
  switch (model) {
    case Model::kVlp16:
    case Model::kVlp16HiRes:
    case Model::kVlp32c: return 55.296;
    case Model::kHdl32e: return 46.08;
    case Model::kHdl64eS2: return 48.0;
    case Model::kHdl64eS3: return 57.6;
    case Model::kVls128: return 53.3;
  }
  return 0.0;
}

std::uint32_t cycles_per_packet(Model model, ReturnMode mode) noexcept {
  const bool dual = mode == ReturnMode::kDual;
  switch (model) {
    case Model::kVlp16:
    case Model::kVlp16HiRes: return dual ? 12 : 24;  // two firing sequences per block
    case Model::kVlp32c:
    case Model::kHdl32e: return dual ? 6 : 12;
    case Model::kHdl64eS2:
    case Model::kHdl64eS3: return dual ? 3 : 6;  // upper + lower block per column
    case Model::kVls128: return dual ? 1 : 3;    // four banks per column
  }
  return 0;
}

std::uint8_t return_mode_byte(ReturnMode mode) noexcept {
  switch (mode) {
    case ReturnMode::kStrongest: return 0x37;
    case ReturnMode::kLast: return 0x38;
    case ReturnMode::kDual: return 0x39;
  }
  return 0;
}

}  // namespace ldn::drivers::velodyne
