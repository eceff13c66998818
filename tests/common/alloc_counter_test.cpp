// Linked into every binary that counts allocations (ldn_add_gtest ALLOC_COUNTER): its
// zero-allocation tests mean something only if the counter sees allocations in this binary,
// with or without AddressSanitizer.
#include <gtest/gtest.h>

#include <cstdlib>
#include <vector>

#include "common/alloc_counter.hpp"

TEST(AllocationCounter, CountsNewMallocAndContainers) {
  const auto before = ldn::test::allocation_count();
  auto* p = new int(3);
  void* q = std::malloc(10);
  // Keep the compiler from eliding the pair (it may drop an unused new/delete or malloc/free).
  asm volatile("" : : "r"(p), "r"(q) : "memory");
  std::free(q);
  delete p;
  std::vector<float> v(100);
  asm volatile("" : : "r"(v.data()) : "memory");
  EXPECT_EQ(ldn::test::allocation_count() - before, 3u);
}
