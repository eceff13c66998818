#pragma once
/// @file number_text.hpp
/// @brief A number as the configuration loaders quote it in error messages: up to 9 significant
/// digits, with an exponent when large ("1e+308", not 309 digits).

#include <cstdio>
#include <string>

namespace ldn::drivers {

[[nodiscard]] inline std::string number_text(double value) {
  char text[32];
  std::snprintf(text, sizeof text, "%.9g", value);
  return text;
}

}  // namespace ldn::drivers
