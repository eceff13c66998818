// A safetensors file through parse_safetensors(), the reader behind every weights file.
#include <cstddef>
#include <exception>

#include "ldn/core/nn/safetensors.hpp"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  try {
    (void)ldn::core::nn::parse_safetensors({reinterpret_cast<const std::byte*>(data), size},
                                           "fuzz.safetensors");
  } catch (const std::exception&) {
    // refused with a message
  }
  return 0;
}
