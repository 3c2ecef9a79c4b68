// Minimal assertion helpers for the C++ tests: print the failing expression
// and count failures; main returns the count (CTest: non-zero = failed).
#pragma once

#include <cstdio>

namespace qcdos_test {
inline int failures = 0;
}

#define QCDOS_CHECK(expr)                                                              \
  do {                                                                                 \
    if (!(expr)) {                                                                     \
      std::printf("%s:%d: CHECK failed: %s\n", __FILE__, __LINE__, #expr);             \
      ++qcdos_test::failures;                                                          \
    }                                                                                  \
  } while (0)

#define QCDOS_CHECK_EQ(a, b)                                                           \
  do {                                                                                 \
    const auto qcdos_a_ = (a);                                                         \
    const auto qcdos_b_ = (b);                                                         \
    if (!(qcdos_a_ == qcdos_b_)) {                                                     \
      std::printf("%s:%d: CHECK_EQ failed: %s == %s (%lld vs %lld)\n", __FILE__, __LINE__, #a, #b, \
                  static_cast<long long>(qcdos_a_), static_cast<long long>(qcdos_b_)); \
      ++qcdos_test::failures;                                                          \
    }                                                                                  \
  } while (0)

#define QCDOS_TEST_MAIN_END()                                                          \
  do {                                                                                 \
    if (qcdos_test::failures == 0) std::printf("all checks passed\n");                 \
    return qcdos_test::failures == 0 ? 0 : 1;                                          \
  } while (0)
