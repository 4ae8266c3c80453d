// Counting a hot path's allocations: a test binary that links regait_test_allocation_count
// has the global operator new and delete replaced, and ODE's allocation handlers set
// before main (dSetAllocHandler), so that an allocation on the path, or a change of ODE's
// working memory, shows. Count while an AllocationCount lives.
#pragma once

#include <gtest/gtest.h>

namespace test_support {

struct AllocationCounts {
  long allocated = 0, freed = 0;          // operator new / delete
  long ode_allocated = 0, ode_freed = 0;  // ODE's dAlloc / dRealloc / dFree
};

class AllocationCount {
 public:
  enum class Threads { this_one, every };
  // Starts counting from zero: the constructing thread's allocations, or every thread's.
  explicit AllocationCount(Threads threads = Threads::this_one);
  ~AllocationCount();
  AllocationCount(const AllocationCount&) = delete;
  AllocationCount& operator=(const AllocationCount&) = delete;
  AllocationCounts counts() const;
};

// None of either kind (`what`: what was counted, for the failure message).
inline void expect_no_allocation(const AllocationCounts& c, const char* what) {
  EXPECT_EQ(c.allocated, 0) << what;
  EXPECT_EQ(c.freed, 0) << what;
  EXPECT_EQ(c.ode_allocated, 0) << what << " (ODE)";
  EXPECT_EQ(c.ode_freed, 0) << what << " (ODE)";
}

}  // namespace test_support
