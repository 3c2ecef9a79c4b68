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

// Out of line: once GCC inlines these into a caller at -O2 (with the
// sanitizers), it sees a pointer from operator new reach free() and reports
// -Wmismatched-new-delete, although the pairing is right (every replaced new
// mallocs, every replaced delete frees).
#if defined(__GNUC__)
#define QCDOS_TEST_OUT_OF_LINE __attribute__((noinline))
#else
#define QCDOS_TEST_OUT_OF_LINE
#endif

QCDOS_TEST_OUT_OF_LINE void* operator new(std::size_t size) {
  ++qcdos_test::allocations;
  if (void* p = std::malloc(size ? size : 1)) return p;
  throw std::bad_alloc();
}
QCDOS_TEST_OUT_OF_LINE void* operator new[](std::size_t size) { return operator new(size); }
QCDOS_TEST_OUT_OF_LINE void* operator new(std::size_t size, const std::nothrow_t&) noexcept {
  ++qcdos_test::allocations;
  return std::malloc(size ? size : 1);
}
QCDOS_TEST_OUT_OF_LINE void* operator new[](std::size_t size, const std::nothrow_t& tag) noexcept { return operator new(size, tag); }
QCDOS_TEST_OUT_OF_LINE void operator delete(void* p) noexcept { std::free(p); }
QCDOS_TEST_OUT_OF_LINE void operator delete[](void* p) noexcept { std::free(p); }
QCDOS_TEST_OUT_OF_LINE void operator delete(void* p, std::size_t) noexcept { std::free(p); }
QCDOS_TEST_OUT_OF_LINE void operator delete[](void* p, std::size_t) noexcept { std::free(p); }
QCDOS_TEST_OUT_OF_LINE void operator delete(void* p, const std::nothrow_t&) noexcept { std::free(p); }
QCDOS_TEST_OUT_OF_LINE void operator delete[](void* p, const std::nothrow_t&) noexcept { std::free(p); }
