// A counting replacement of the global operator new, for the no-heap tests.
// Include it in exactly one translation unit of a test program (replacement
// allocation functions must not be inline); it takes precedence over the
// sanitizer's own. The nothrow forms are replaced too (std::stable_sort's
// temporary buffer uses them), so that every allocation is counted and paired
// with free, as AddressSanitizer checks.
#pragma once

#include <atomic>
#include <cstdlib>
#include <new>

namespace qcdos_test {
inline std::atomic<long> allocations{0};
}

void* operator new(std::size_t size) {
  ++qcdos_test::allocations;
  if (void* p = std::malloc(size ? size : 1)) return p;
  throw std::bad_alloc();
}
void* operator new[](std::size_t size) { return operator new(size); }
void* operator new(std::size_t size, const std::nothrow_t&) noexcept {
  ++qcdos_test::allocations;
  return std::malloc(size ? size : 1);
}
void* operator new[](std::size_t size, const std::nothrow_t& tag) noexcept { return operator new(size, tag); }
void operator delete(void* p) noexcept { std::free(p); }
void operator delete[](void* p) noexcept { std::free(p); }
void operator delete(void* p, std::size_t) noexcept { std::free(p); }
void operator delete[](void* p, std::size_t) noexcept { std::free(p); }
void operator delete(void* p, const std::nothrow_t&) noexcept { std::free(p); }
void operator delete[](void* p, const std::nothrow_t&) noexcept { std::free(p); }
