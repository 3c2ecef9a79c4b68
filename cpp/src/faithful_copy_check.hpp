// Faithful mode's check of the decoder copies: after every instant, each
// live copy a receiver holds (x̃_j and θ_j) against the sender's own, bit for
// bit (Trace.copy_mismatches). Included by faithful_mode.cpp only.
#pragma once

#include <cstdint>
#include <cstring>
#include <type_traits>

#include "qcdos/agent.hpp"
#include "recorder.hpp"
#include "simd_dispatch.hpp"

namespace qcdos::host::detail {

template <class Scalar>
bool same_bits(Scalar a, Scalar b) noexcept {
  return std::memcmp(&a, &b, sizeof(Scalar)) == 0;
}

/// Every LIVE decoder copy a receiver holds (x̃_j and θ_j) against the
/// sender's own (the recorded x̃ row of the same instant and theta_row), bit
/// for bit, after all agents closed the instant (open() and check() compare
/// θ with agent 0's beside it). Doubtful and stale copies are not compared:
/// they are out of the control law until verified or refreshed.
template <class Loop>
class CopyCheck {
  using Scalar = typename Loop::ScalarType;
  using AgentT = typename Loop::AgentType;
  static constexpr Eigen::Index kStateSize = Loop::kStateSize;

 public:
  CopyCheck(const Loop& loop, const Scalar* xtilde_row) noexcept : loop_(loop), row_(xtilde_row) {}
  /// Looks at receiver i's copies.
  QCDOS_ALWAYS_INLINE void links(std::int64_t i) noexcept {
#if QCDOS_QUANTIZER_SSE2
    if constexpr (kOneRegister) {
      // AND the byte-equality masks of all links; mismatches() counts per
      // link only if some copy differs or some slot is not live (which the
      // paper's global DoS never causes: only lost packets do).
      const AgentT& a = loop_.agents[i];
      if (a.not_live_count() != 0) {
        exact_ = false;
        return;
      }
      const std::int64_t* const end = loop_.indices + loop_.indptr[i + 1];
      std::size_t slot = 0;
      for (const std::int64_t* j = loop_.indices + loop_.indptr[i]; j != end; ++j, ++slot) {
        const auto& nb = a.neighbours_begin()[slot];
        const __m128i held = _mm_loadu_si128(reinterpret_cast<const __m128i*>(nb.decoder.value().data()));
        const __m128i own = _mm_loadu_si128(reinterpret_cast<const __m128i*>(row_ + *j * kStateSize));
        equal_ = _mm_and_si128(equal_, _mm_cmpeq_epi8(held, own));
        theta_differ_ |= bits(nb.theta) ^ bits(loop_.theta_row[*j]);
      }
      return;
    }
#endif
    (void)i;
  }
  /// The number of live links into [first, last) whose copies differ (links() saw them all).
  std::int64_t mismatches(std::int64_t first, std::int64_t last) const noexcept {
#if QCDOS_QUANTIZER_SSE2
    if constexpr (kOneRegister)
      if (exact_ && theta_differ_ == 0 && _mm_movemask_epi8(equal_) == 0xFFFF) return 0;
#endif
    const Eigen::Index sn = loop_.state_size();
    std::int64_t differ = 0;
    for (std::int64_t i = first; i < last; ++i) {
      const AgentT& a = loop_.agents[i];
      for (std::int64_t e = loop_.indptr[i]; e < loop_.indptr[i + 1]; ++e) {
        const auto& nb = a.neighbours_begin()[e - loop_.indptr[i]];
        if (nb.state != SlotState::live) continue;
        const std::int64_t j = loop_.indices[e];
        differ += bitwise_differ(nb.decoder.value(), row_ + j * sn) || !same_bits(nb.theta, loop_.theta_row[j]) ? 1 : 0;
      }
    }
    return differ;
  }

 private:
  using State = typename AgentT::State;
  // One 16-byte register per copy (two doubles, or four floats): compared bytewise.
  static constexpr bool kOneRegister = State::SizeAtCompileTime != Eigen::Dynamic && sizeof(State) == 16;
  const Loop& loop_;
  const Scalar* row_;
  bool exact_ = true;
  /// OR of the XORs of the θ copies' bits with the senders': 0 iff all equal.
  std::conditional_t<sizeof(Scalar) == 8, std::uint64_t, std::uint32_t> theta_differ_ = 0;
  static auto bits(Scalar v) noexcept {
    std::conditional_t<sizeof(Scalar) == 8, std::uint64_t, std::uint32_t> b;
    static_assert(sizeof b == sizeof v, "theta's bits in one integer");
    std::memcpy(&b, &v, sizeof b);
    return b;
  }
#if QCDOS_QUANTIZER_SSE2
  __m128i equal_ = _mm_set1_epi8(-1);
#endif
};

}  // namespace qcdos::host::detail
