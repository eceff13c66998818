#pragma once
/// @file sha256.hpp
/// @brief SHA-256 (OpenSSL's) used to verify the tensor data of a weight file.
///
/// Only used at start-up. Thread-safe (no shared state).

#include <array>
#include <cstddef>
#include <cstdint>
#include <span>
#include <string>

namespace ldn::core::nn {

/// SHA-256 digest of `bytes`. @throw std::runtime_error if OpenSSL fails (out of memory).
[[nodiscard]] std::array<std::uint8_t, 32> sha256(std::span<const std::byte> bytes);

/// SHA-256 digest of `bytes` as 64 lowercase hex characters.
[[nodiscard]] std::string sha256_hex(std::span<const std::byte> bytes);

}  // namespace ldn::core::nn
