#pragma once
// Counts heap allocations made by any thread of the test binary (replaced global operator new
// and glibc malloc/calloc/realloc/aligned allocators; under AddressSanitizer, which owns those,
// its allocation hook). Counting is always on; tests read the difference over the region they
// care about.

#include <cstdint>

namespace ldn::test {

/// Allocations (new, new[], malloc, calloc, realloc, aligned_alloc, posix_memalign) so far.
std::uint64_t allocation_count() noexcept;

}  // namespace ldn::test
