// Quantizer and zoom-parameter boundary behaviour in float and double.
#include <cmath>
#include <limits>

#include "check.hpp"
#include "qcdos/uniform_quantizer.hpp"
#include "qcdos/zoom_parameter.hpp"

using qcdos::Status;

template <class S>
void quantizer_cases() {
  qcdos::UniformQuantizer<S> q;
  QCDOS_CHECK(q.configure(0, S(1)) == Status::invalid_argument);
  QCDOS_CHECK(q.configure(3, S(0)) == Status::invalid_argument);
  QCDOS_CHECK(q.configure(3, std::numeric_limits<S>::quiet_NaN()) == Status::invalid_argument);
  QCDOS_CHECK(q.configure(3, S(0.1)) == Status::ok);
  const S sigma = q.sigma();
  bool o = true;
  QCDOS_CHECK_EQ(q.index(S(0), o), 0);
  QCDOS_CHECK(!o);
  QCDOS_CHECK_EQ(q.index(std::nextafter(sigma, S(0))), 0);
  QCDOS_CHECK_EQ(q.index(sigma), 1);
  QCDOS_CHECK_EQ(q.index(-sigma), -1);
  for (int m = 1; m <= 3; ++m) {
    const S lo = S(2 * m - 1) * sigma;
    QCDOS_CHECK_EQ(q.index(lo), m);
    QCDOS_CHECK_EQ(q.index(-lo), -m);
    QCDOS_CHECK_EQ(q.index(std::nextafter(lo, S(0))), m - 1);
  }
  const S top = S(7) * sigma;  // (2R+1)σ
  QCDOS_CHECK_EQ(q.index(top, o), 3);
  QCDOS_CHECK(!o);  // equality is still unsaturated (paper: |χ| ≤ (2R+1)σ)
  QCDOS_CHECK_EQ(q.index(std::nextafter(top, S(1e9)), o), 3);
  QCDOS_CHECK(o);
  QCDOS_CHECK_EQ(q.index(std::numeric_limits<S>::infinity(), o), 3);
  QCDOS_CHECK(o);
  QCDOS_CHECK_EQ(q.index(-std::numeric_limits<S>::infinity(), o), -3);
  QCDOS_CHECK(o);
  QCDOS_CHECK_EQ(q.index(std::numeric_limits<S>::quiet_NaN(), o), 3);
  QCDOS_CHECK(o);
  QCDOS_CHECK_EQ(q.index(-std::numeric_limits<S>::quiet_NaN(), o), -3);
  QCDOS_CHECK_EQ(q.index(std::numeric_limits<S>::max(), o), 3);
  QCDOS_CHECK_EQ(q.index(-std::numeric_limits<S>::max(), o), -3);
  QCDOS_CHECK_EQ(q.index(std::numeric_limits<S>::denorm_min(), o), 0);
  QCDOS_CHECK_EQ(qcdos::index_bits(1), 2);
  QCDOS_CHECK_EQ(qcdos::index_bits(5), 4);
  QCDOS_CHECK_EQ(qcdos::index_bits(1 << 20), 22);
}

template <class S>
void zoom_cases() {
  qcdos::ZoomParameter<S> z;
  QCDOS_CHECK(z.configure(S(1), S(1), S(2)) == Status::invalid_argument);
  QCDOS_CHECK(z.configure(S(0), S(0.5), S(2)) == Status::invalid_argument);
  QCDOS_CHECK(z.configure(S(1), S(0.5), std::numeric_limits<S>::infinity()) == Status::non_finite);
  QCDOS_CHECK(z.configure(S(1), S(0.5), S(2)) == Status::ok);
  int guard_at = -1;
  for (int k = 0; k < 2200; ++k)
    if (z.update(true) == Status::zoom_guard && guard_at < 0) guard_at = k;
  QCDOS_CHECK(guard_at > 0);
  QCDOS_CHECK(z.theta() == qcdos::ZoomParameter<S>::min_theta());
  QCDOS_CHECK(std::isnormal(z.theta()));
  QCDOS_CHECK(z.guard_engaged());
  z.reset();
  for (int k = 0; k < 2200; ++k) z.update(false);
  QCDOS_CHECK(std::isfinite(z.theta()));
  QCDOS_CHECK(z.theta() == qcdos::ZoomParameter<S>::max_theta());
  QCDOS_CHECK_EQ(z.successes(), 0u);
}

int main() {
  quantizer_cases<float>();
  quantizer_cases<double>();
  zoom_cases<float>();
  zoom_cases<double>();
  QCDOS_TEST_MAIN_END();
}
