#include "ldn/drivers/vendor_registry.hpp"

#include <stdexcept>

#include "ldn/drivers/ouster/vendor.hpp"
#include "ldn/drivers/velodyne/vendor.hpp"

namespace ldn::drivers {
namespace {

std::vector<VendorDescription>& registry() {
  static std::vector<VendorDescription> all = {
      velodyne::vendor(),
      ouster::vendor(),
  };
  return all;
}

}  // namespace

const char* side_file_key(SideFile file) noexcept {
  switch (file) {
    case SideFile::kNone: return "";
    case SideFile::kCalibration: return "calibration";
    case SideFile::kMetadata: return "metadata";
  }
  return "";
}

const std::vector<VendorDescription>& vendors() noexcept { return registry(); }

void register_vendor(const VendorDescription& vendor) {
  if (vendor.name.empty() || vendor.models.empty() || vendor.accepts_model == nullptr ||
      vendor.side_file_required == nullptr || vendor.make_streams == nullptr ||
      vendor.expected_geometry == nullptr) {
    throw std::invalid_argument(
        "register_vendor: a vendor needs a name, models and every function");
  }
  for (const auto& known : registry()) {
    if (known.name == vendor.name) {
      throw std::invalid_argument("register_vendor: vendor '" + std::string(vendor.name) +
                                  "' is registered already");
    }
  }
  for (const auto model : vendor.models) {
    if (vendor_accepting(model) != nullptr) {
      throw std::invalid_argument("register_vendor: model '" + std::string(model) +
                                  "' belongs to another vendor");
    }
  }
  registry().push_back(vendor);
}

const VendorDescription* vendor_of_model(std::string_view model) noexcept {
  for (const auto& vendor : registry()) {
    for (const auto name : vendor.models) {
      if (name == model) return &vendor;
    }
  }
  return nullptr;
}

const VendorDescription* vendor_accepting(std::string_view model) noexcept {
  for (const auto& vendor : registry()) {
    if (vendor.accepts_model(model)) return &vendor;
  }
  return nullptr;
}

std::string model_names() {
  std::string names;
  for (const auto& vendor : registry()) {
    for (const auto name : vendor.models) {
      if (!names.empty()) names += ", ";
      names += name;
    }
  }
  return names;
}

}  // namespace ldn::drivers
