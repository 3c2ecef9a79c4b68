// state_moments: per instant and state component, the max, min and mean of x
// over the agents (definitions in qcdos_host/simulator.hpp).
#include <algorithm>
#include <cstdint>
#include <limits>
#include <thread>
#include <vector>

#include "moments.hpp"
#include "qcdos_host/simulator.hpp"

namespace qcdos::host {
namespace detail {

/// Rows [begin, end) of state_moments. The sums are sequential over the agents
/// (the order is part of the definition), so each is a chain of dependent
/// additions: four rows are summed side by side to keep the adder busy, and
/// for NC > 0 (n == NC, a compile-time count) all components in one pass over
/// the rows; NC == 0 runs one pass per component for any n.
template <class Scalar, int NC>
void moments_rows(const Scalar* x, std::int64_t begin, std::int64_t end, std::int64_t N, int n, Scalar* hi, Scalar* lo,
                  Scalar* mean) {
  constexpr int kBlock = 4;
  constexpr int kLanes = NC > 0 ? NC : 1;  // components per pass
  const Scalar nan = std::numeric_limits<Scalar>::quiet_NaN();
  const int passes = NC > 0 ? 1 : n;
  const std::int64_t stride = NC > 0 ? NC : n;
  for (std::int64_t k0 = begin; k0 < end; k0 += kBlock) {
    const int rows = static_cast<int>(std::min<std::int64_t>(kBlock, end - k0));
    for (int pass = 0; pass < passes; ++pass) {
      const Scalar* row[kBlock];
      Scalar top[kBlock][kLanes], bottom[kBlock][kLanes], sum[kBlock][kLanes];
      bool any_nan[kBlock][kLanes];
      for (int r = 0; r < kBlock; ++r) {
        row[r] = x + (k0 + std::min(r, rows - 1)) * N * stride + pass;  // a short block repeats its last row
        for (int c = 0; c < kLanes; ++c) {
          // The sum starts at the first element, as np.cumsum does (0 + x would turn −0 into +0).
          top[r][c] = bottom[r][c] = sum[r][c] = row[r][c];
          any_nan[r][c] = row[r][c] != row[r][c];
        }
      }
      for (std::int64_t i = 1; i < N; ++i) {
        for (int r = 0; r < kBlock; ++r) {
          for (int c = 0; c < kLanes; ++c) {
            const Scalar v = row[r][i * stride + c];
            any_nan[r][c] |= v != v;
            top[r][c] = v > top[r][c] ? v : top[r][c];
            bottom[r][c] = v < bottom[r][c] ? v : bottom[r][c];
            sum[r][c] += v;
          }
        }
      }
      for (int r = 0; r < rows; ++r) {
        for (int c = 0; c < kLanes; ++c) {
          const std::int64_t at = (k0 + r) * n + pass + c;
          hi[at] = any_nan[r][c] ? nan : top[r][c];
          lo[at] = any_nan[r][c] ? nan : bottom[r][c];
          mean[at] = sum[r][c] / static_cast<Scalar>(N);
        }
      }
    }
  }
}

/// Rows [begin, end) of state_moments for a few agents: the same operations
/// as moments_rows, row by row. Below kSmallNetwork agents a block of four
/// rows costs more to set up and finish than the few additions it overlaps.
template <class Scalar>
void moments_rows_small(const Scalar* x, std::int64_t begin, std::int64_t end, std::int64_t N, int n, Scalar* hi,
                        Scalar* lo, Scalar* mean) {
  const Scalar nan = std::numeric_limits<Scalar>::quiet_NaN();
  for (std::int64_t k = begin; k < end; ++k) {
    const Scalar* row = x + k * N * n;
    for (int c = 0; c < n; ++c) {
      Scalar top = row[c], bottom = row[c], sum = row[c];  // from the first element, as np.cumsum
      bool any_nan = row[c] != row[c];
      for (std::int64_t i = 1; i < N; ++i) {
        const Scalar v = row[i * n + c];
        any_nan |= v != v;
        top = v > top ? v : top;
        bottom = v < bottom ? v : bottom;
        sum += v;
      }
      const std::int64_t at = k * n + c;
      hi[at] = any_nan ? nan : top;
      lo[at] = any_nan ? nan : bottom;
      mean[at] = sum / static_cast<Scalar>(N);
    }
  }
}

/// moments_rows_small with the component count NC = n known at compile time:
/// the same operations in the same order per component (so the same bits),
/// the NC components of a row side by side (shared mode's n = 1, 2 kernels
/// call this once per group of rows of every run of a batch).
template <class Scalar, int NC>
void moments_rows_small_fixed(const Scalar* x, std::int64_t begin, std::int64_t end, std::int64_t N, Scalar* hi,
                              Scalar* lo, Scalar* mean) {
  const Scalar nan = std::numeric_limits<Scalar>::quiet_NaN();
  const Scalar count = static_cast<Scalar>(N);
  for (std::int64_t k = begin; k < end; ++k) {
    const Scalar* row = x + k * N * NC;
    Scalar top[NC], bottom[NC], sum[NC];
    bool any_nan[NC];
    for (int c = 0; c < NC; ++c) {
      top[c] = bottom[c] = sum[c] = row[c];  // from the first element, as np.cumsum
      any_nan[c] = row[c] != row[c];
    }
    for (std::int64_t i = 1; i < N; ++i)
      for (int c = 0; c < NC; ++c) {
        const Scalar v = row[i * NC + c];
        any_nan[c] |= v != v;
        top[c] = v > top[c] ? v : top[c];
        bottom[c] = v < bottom[c] ? v : bottom[c];
        sum[c] += v;
      }
    for (int c = 0; c < NC; ++c) {
      const std::int64_t at = k * NC + c;
      hi[at] = any_nan[c] ? nan : top[c];
      lo[at] = any_nan[c] ? nan : bottom[c];
      mean[at] = sum[c] / count;
    }
  }
}

constexpr std::int64_t kSmallNetwork = 16;

template <class Scalar>
void moments_rows_any(const Scalar* x, std::int64_t begin, std::int64_t end, std::int64_t N, int n, Scalar* hi,
                      Scalar* lo, Scalar* mean) {
  if (N < kSmallNetwork && n == 2) moments_rows_small_fixed<Scalar, 2>(x, begin, end, N, hi, lo, mean);
  else if (N < kSmallNetwork && n == 1) moments_rows_small_fixed<Scalar, 1>(x, begin, end, N, hi, lo, mean);
  else if (N < kSmallNetwork) moments_rows_small<Scalar>(x, begin, end, N, n, hi, lo, mean);
  else if (n == 2) moments_rows<Scalar, 2>(x, begin, end, N, n, hi, lo, mean);
  else if (n == 1) moments_rows<Scalar, 1>(x, begin, end, N, n, hi, lo, mean);
  else moments_rows<Scalar, 0>(x, begin, end, N, n, hi, lo, mean);
}

template <class Scalar>
void moments_any(const Scalar* x, std::int64_t rows, std::int64_t N, int n, Scalar* hi, Scalar* lo, Scalar* mean,
                 int threads) {
  const std::int64_t team = std::max<std::int64_t>(1, std::min<std::int64_t>({threads, rows, rows * N / 65536 + 1}));
  std::vector<std::thread> workers;
  auto range = [&](std::int64_t t) { return rows * t / team; };
  try {
    for (std::int64_t t = 1; t < team; ++t)
      workers.emplace_back([=] { moments_rows_any(x, range(t), range(t + 1), N, n, hi, lo, mean); });
  } catch (...) {  // no more threads: this one does the rest
    moments_rows_any(x, range(static_cast<std::int64_t>(workers.size()) + 1), rows, N, n, hi, lo, mean);
  }
  moments_rows_any(x, 0, range(1), N, n, hi, lo, mean);
  for (auto& th : workers) th.join();
}

template void moments_rows_any(const double*, std::int64_t, std::int64_t, std::int64_t, int, double*, double*, double*);
template void moments_rows_any(const float*, std::int64_t, std::int64_t, std::int64_t, int, float*, float*, float*);

}  // namespace detail

void state_moments(const double* x, std::int64_t rows, std::int64_t N, int n, double* hi, double* lo, double* mean,
                   int threads) {
  detail::moments_any(x, rows, N, n, hi, lo, mean, threads);
}
void state_moments(const float* x, std::int64_t rows, std::int64_t N, int n, float* hi, float* lo, float* mean,
                   int threads) {
  detail::moments_any(x, rows, N, n, hi, lo, mean, threads);
}

}  // namespace qcdos::host
