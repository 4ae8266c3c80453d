#include "tests/common/allocation_count.hpp"

#include <ode/ode.h>

#include <atomic>
#include <cstdlib>
#include <new>

namespace {

thread_local bool this_thread_counts = false;
std::atomic<bool> every_thread_counts{false};
std::atomic<long> allocations{0}, frees{0}, ode_allocations{0}, ode_frees{0};

bool counting() noexcept { return this_thread_counts || every_thread_counts.load(std::memory_order_relaxed); }

void* allocate(std::size_t n) {
  if (counting()) allocations.fetch_add(1, std::memory_order_relaxed);
  if (void* p = std::malloc(n ? n : 1)) return p;
  throw std::bad_alloc();
}
void* allocate(std::size_t n, std::align_val_t a) {
  if (counting()) allocations.fetch_add(1, std::memory_order_relaxed);
  const auto align = static_cast<std::size_t>(a);
  if (void* p = std::aligned_alloc(align, (n + align - 1) / align * align)) return p;
  throw std::bad_alloc();
}
void release(void* p) noexcept {
  if (p && counting()) frees.fetch_add(1, std::memory_order_relaxed);
  std::free(p);
}

void* ode_alloc(dsizeint n) {
  if (counting()) ode_allocations.fetch_add(1, std::memory_order_relaxed);
  return std::malloc(n);
}
void* ode_realloc(void* p, dsizeint, dsizeint n) {
  if (counting()) ode_allocations.fetch_add(1, std::memory_order_relaxed);
  return std::realloc(p, n);
}
void ode_free(void* p, dsizeint) {
  if (p && counting()) ode_frees.fetch_add(1, std::memory_order_relaxed);
  std::free(p);
}
// Before main, so before ODE allocates anything (its default handlers are malloc and free
// too, so a block of either kind may be freed by either).
const bool ode_counted = [] {
  dSetAllocHandler(ode_alloc);
  dSetReallocHandler(ode_realloc);
  dSetFreeHandler(ode_free);
  return true;
}();

}  // namespace

namespace test_support {

AllocationCount::AllocationCount(Threads threads) {
  allocations = frees = ode_allocations = ode_frees = 0;
  if (threads == Threads::every) every_thread_counts = true;
  else this_thread_counts = true;
}
AllocationCount::~AllocationCount() {
  every_thread_counts = false;
  this_thread_counts = false;
}
AllocationCounts AllocationCount::counts() const {
  return {allocations.load(), frees.load(), ode_allocations.load(), ode_frees.load()};
}

}  // namespace test_support

void* operator new(std::size_t n) { return allocate(n); }
void* operator new[](std::size_t n) { return allocate(n); }
void* operator new(std::size_t n, std::align_val_t a) { return allocate(n, a); }
void* operator new[](std::size_t n, std::align_val_t a) { return allocate(n, a); }
void* operator new(std::size_t n, const std::nothrow_t&) noexcept {
  try {
    return allocate(n);
  } catch (...) {
    return nullptr;
  }
}
void* operator new[](std::size_t n, const std::nothrow_t& t) noexcept { return operator new(n, t); }
void operator delete(void* p) noexcept { release(p); }
void operator delete[](void* p) noexcept { release(p); }
void operator delete(void* p, std::size_t) noexcept { release(p); }
void operator delete[](void* p, std::size_t) noexcept { release(p); }
void operator delete(void* p, std::align_val_t) noexcept { release(p); }
void operator delete[](void* p, std::align_val_t) noexcept { release(p); }
void operator delete(void* p, std::size_t, std::align_val_t) noexcept { release(p); }
void operator delete[](void* p, std::size_t, std::align_val_t) noexcept { release(p); }
