// Writing the trace: bit copies of a vector into a trace row, the bitwise
// comparison of the copy check, the per-instant counters and the summary
// recording's tallies. (prefault, the first touch of fresh output memory, is
// in recorder.cpp.) Internal to cpp/src.
#pragma once

#include <algorithm>
#include <cstdint>
#include <cstring>
#include <initializer_list>
#include <type_traits>

#include <Eigen/Core>

#include "qcdos_host/simulator.hpp"

namespace qcdos::host::detail {

// A plain copy of the (contiguous) vector: for fixed sizes the compiler turns
// the constant-size memcpy into one or two vector moves (no per-component loop,
// no call).
template <class Scalar, class Derived>
inline void put(Scalar* dst, const Eigen::PlainObjectBase<Derived>& v) noexcept {
  static_assert(std::is_same<Scalar, typename Derived::Scalar>::value, "put copies bits: types must match");
  std::memcpy(dst, v.data(), sizeof(Scalar) * static_cast<std::size_t>(v.size()));
}

/// True when the n = a.size() scalars of `a` and those at `b` differ in any bit.
template <class A>
inline bool bitwise_differ(const A& a, const typename A::Scalar* b) noexcept {
  constexpr std::size_t bytes = sizeof(typename A::Scalar) * static_cast<std::size_t>(A::SizeAtCompileTime);
  if constexpr (A::SizeAtCompileTime != Eigen::Dynamic && bytes % 8 == 0 && bytes <= 64) {
    // Fixed size: OR of the XORed 64-bit words, straight-line (no call, no loop).
    const unsigned char* pa = reinterpret_cast<const unsigned char*>(a.data());
    const unsigned char* pb = reinterpret_cast<const unsigned char*>(b);
    std::uint64_t diff = 0;
    for (std::size_t o = 0; o < bytes; o += 8) {
      std::uint64_t wa, wb;
      std::memcpy(&wa, pa + o, 8);
      std::memcpy(&wb, pb + o, 8);
      diff |= wa ^ wb;
    }
    return diff != 0;
  } else {
    return std::memcmp(a.data(), b, sizeof(typename A::Scalar) * static_cast<std::size_t>(a.size())) != 0;
  }
}

/// Summary recording: what the overwritten rows held that a summary needs.
template <class Scalar>
void tally_latest(const SimOutputs<Scalar>& out, std::int64_t k, std::int64_t row, std::int64_t N, Eigen::Index n) {
  if (!out.latest_only) return;
  std::int64_t zmax = 0, overflows = 0;
  const std::int32_t* z = out.z + row * n;
  for (std::int64_t e = 0; e < N * n; ++e) zmax = std::max<std::int64_t>(zmax, z[e] < 0 ? -std::int64_t{z[e]} : z[e]);
  for (std::int64_t i = 0; i < N; ++i) overflows += out.overflow[row + i] ? 1 : 0;
  out.z_max_abs[k] = zmax;
  out.overflow_count[k] = overflows;
}

template <class Scalar>
void record_zero_counters(const SimOutputs<Scalar>& out, std::int64_t k) {
  out.partial_deliveries[k] = 0;
  out.sync_mismatches[k] = 0;
  out.copy_mismatches[k] = 0;
  // One test per counter, written out: a loop over an initializer_list of
  // the five pointers cost more than the stores (once per instant of every run).
  if (out.losses != nullptr) out.losses[k] = 0;
  if (out.stale_links != nullptr) out.stale_links[k] = 0;
  if (out.recoveries != nullptr) out.recoveries[k] = 0;
  if (out.refreshes != nullptr) out.refreshes[k] = 0;
  if (out.adoptions != nullptr) out.adoptions[k] = 0;
}

/// record_zero_counters for instants 0..count−1 at once (a mode that knows
/// before its loop that every count is zero: shared mode under global DoS).
template <class Scalar>
void zero_counters(const SimOutputs<Scalar>& out, std::int64_t count) {
  for (std::int64_t* counter : {out.partial_deliveries, out.sync_mismatches, out.copy_mismatches, out.losses,
                                out.stale_links, out.recoveries, out.refreshes, out.adoptions})
    if (counter != nullptr) std::fill_n(counter, count, std::int64_t{0});
}

}  // namespace qcdos::host::detail
