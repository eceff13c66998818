#pragma once
/// @file vendor_registry.hpp
/// @brief Every vendor the product decodes: the built-in ones (one line each in
/// drivers/src/vendor_registry.cpp) and any registered at run time.

#include <string>
#include <string_view>
#include <vector>

#include "ldn/drivers/vendor.hpp"

namespace ldn::drivers {

/// The vendors, built-in ones first, then in order of registration. The router tries them in
/// this order.
[[nodiscard]] const std::vector<VendorDescription>& vendors() noexcept;

/// Adds a vendor that lives outside drivers/. Not thread-safe: register before the first
/// router or configuration is made.
/// @throw std::invalid_argument for a vendor without a name, models or functions, or one whose
///        name or a model name is taken.
void register_vendor(const VendorDescription& vendor);

/// The vendor one of whose listed model names is exactly `model`, or null.
[[nodiscard]] const VendorDescription* vendor_of_model(std::string_view model) noexcept;

/// The vendor that accepts `model` in any of its spellings, or null.
[[nodiscard]] const VendorDescription* vendor_accepting(std::string_view model) noexcept;

/// Every listed model name of every vendor, joined by ", ": for messages and --help.
[[nodiscard]] std::string model_names();

}  // namespace ldn::drivers
