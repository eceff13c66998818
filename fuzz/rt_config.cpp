// A pipeline configuration (config/*.yaml) through rt::parse_config().
#include <exception>
#include <string>

#include "ldn/rt/config.hpp"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const std::string yaml(reinterpret_cast<const char*>(data), size);
  try {
    (void)ldn::rt::parse_config(yaml, "fuzz.yaml", LDN_SOURCE_DIR "/config");
  } catch (const std::exception&) {
    // refused with a message
  }
  return 0;
}
