// Counts heap allocations, to prove hot paths allocate nothing. Include in exactly one
// file of a test binary: it replaces the global operator new.
#pragma once

#include <atomic>
#include <cstdlib>
#include <new>

namespace regait::evolution::testing {
inline std::atomic<long> allocation_count{0};
}  // namespace regait::evolution::testing

// noinline: once inlined, GCC 12 pairs malloc/free with new/delete at call sites and
// reports a (false) -Wmismatched-new-delete.
[[gnu::noinline]] void* operator new(std::size_t size) {
  regait::evolution::testing::allocation_count.fetch_add(1, std::memory_order_relaxed);
  if (void* memory = std::malloc(size == 0 ? 1 : size)) return memory;
  throw std::bad_alloc();
}
[[gnu::noinline]] void operator delete(void* memory) noexcept { std::free(memory); }
[[gnu::noinline]] void operator delete(void* memory, std::size_t) noexcept { std::free(memory); }
