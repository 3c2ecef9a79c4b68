// Quantizer and zoom-parameter boundary behaviour in float and double.
#include <cmath>
#include <cstdint>
#include <cstring>
#include <limits>
#include <random>
#include <type_traits>
#include <vector>

#include <Eigen/Core>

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
  QCDOS_CHECK(q.configure(3, std::numeric_limits<S>::denorm_min()) == Status::invalid_argument);  // normal σ only
  QCDOS_CHECK(q.configure(3, std::numeric_limits<S>::min() / S(2)) == Status::invalid_argument);
  QCDOS_CHECK(q.configure(3, std::numeric_limits<S>::min()) == Status::ok);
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

// The vector Q_R (two components: SSE2 on x86-64 hosts, see
// QCDOS_QUANTIZER_SSE2) must give exactly the per-component scalar index() and
// the same overflow flag, on interval boundaries and their neighbours, random
// magnitudes over many decades, ±0, subnormals, ±Inf and NaN of either sign.
template <class S>
void vector_matches_scalar() {
  std::mt19937_64 rng(7);
  const S inf = std::numeric_limits<S>::infinity(), nan = std::numeric_limits<S>::quiet_NaN();
  long checked = 0;
  for (std::int32_t R : {1, 2, 5, 19, 1000, 1 << 20, qcdos::kMaxQuantizerR}) {
    for (S sigma : {S(0.5), S(0.1), S(3e-7), S(7.25), std::numeric_limits<S>::min(), std::numeric_limits<S>::min() * S(3)}) {
      qcdos::UniformQuantizer<S> q;
      if (q.configure(R, sigma) != Status::ok) continue;
      std::vector<S> values = {S(0), -S(0), inf, -inf, nan, -nan, std::numeric_limits<S>::max(),
                               std::numeric_limits<S>::denorm_min(), q.range(), -q.range()};
      std::uniform_int_distribution<std::int32_t> level(0, R);
      for (int k = 0; k < 200; ++k) {
        const std::int32_t m = k < 4 ? (k < 2 ? k : R - (k - 2)) : level(rng);
        for (S b : {S(2 * m - 1) * q.sigma(), S(2 * m + 1) * q.sigma()}) {
          values.push_back(b);
          values.push_back(std::nextafter(b, S(0)));
          values.push_back(std::nextafter(b, inf));
        }
      }
      std::uniform_real_distribution<double> decade(-12.0, 8.0);
      for (int k = 0; k < 400; ++k) values.push_back(S(std::pow(10.0, decade(rng))) * q.range() * S(1e-3));
      for (std::size_t a = 0; a < values.size(); ++a) {
        const S c0 = (a & 1) ? -values[a] : values[a];
        const S c1 = values[(a * 7 + 3) % values.size()];
        Eigen::Matrix<S, 2, 1> chi(c0, c1);
        Eigen::Matrix<std::int32_t, 2, 1> z;
        const bool vector_overflow = q.index(chi, z);
        bool o0 = false, o1 = false;
        const std::int32_t s0 = q.index(c0, o0), s1 = q.index(c1, o1);
        QCDOS_CHECK_EQ(z(0), s0);
        QCDOS_CHECK_EQ(z(1), s1);
        QCDOS_CHECK(vector_overflow == (o0 || o1));
#if QCDOS_QUANTIZER_SSE2
        if constexpr (std::is_same<S, double>::value) {
          // The lane form itself: indices in dwords 0, 1 and one overflow bit per lane.
          __m128i m;
          const int bits = q.index_lanes(_mm_set_pd(c1, c0), m);
          alignas(16) std::int32_t lanes[4];
          _mm_store_si128(reinterpret_cast<__m128i*>(lanes), m);
          QCDOS_CHECK_EQ(lanes[0], s0);
          QCDOS_CHECK_EQ(lanes[1], s1);
          QCDOS_CHECK_EQ(bits, (o0 ? 1 : 0) | (o1 ? 2 : 0));
        }
#endif
        ++checked;
      }
    }
  }
  QCDOS_CHECK(checked > 10000);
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
  Status last = Status::ok;
  for (int k = 0; k < 2200; ++k) last = z.update(false);
  QCDOS_CHECK(last == Status::zoom_guard);  // the clamp engaged and reports it
  QCDOS_CHECK(std::isfinite(z.theta()));
  QCDOS_CHECK(z.theta() == qcdos::ZoomParameter<S>::max_theta());
  QCDOS_CHECK_EQ(z.successes(), 0u);
}

int main() {
  quantizer_cases<float>();
  quantizer_cases<double>();
  vector_matches_scalar<float>();
  vector_matches_scalar<double>();
  zoom_cases<float>();
  zoom_cases<double>();
  QCDOS_TEST_MAIN_END();
}
