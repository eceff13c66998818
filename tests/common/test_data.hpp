#pragma once
// Locating the shared real data from tests; a test skips (never fails) when it is absent.

#include <gtest/gtest.h>

#include <filesystem>
#include <string>

namespace ldn::test {

inline std::filesystem::path shared_data_dir() { return LDN_SHARED_DATA_DIR; }

/// Path of a file below the shared data directory.
inline std::filesystem::path shared_data(const std::string& relative) {
  return shared_data_dir() / relative;
}

/// Path of a file below the repository root (bundled captures, golden tensors).
inline std::filesystem::path source_file(const std::string& relative) {
  return std::filesystem::path(LDN_SOURCE_DIR) / relative;
}

}  // namespace ldn::test

/// Skips the current test with a clear message when a shared data file is missing.
#define LDN_REQUIRE_SHARED_DATA(path)                                       \
  do {                                                                      \
    if (!std::filesystem::exists(path)) {                                   \
      GTEST_SKIP() << "shared data not found: " << (path).string()          \
                   << " (tests read ../shared/data in place; absent here)"; \
    }                                                                       \
  } while (0)
