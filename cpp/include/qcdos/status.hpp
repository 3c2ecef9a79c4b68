// Status values returned by every firmware operation.
//
// Firmware never throws: each operation that can fail returns a Status, and
// the object it was called on is left exactly as it was before the call
// unless the status says otherwise (informational values such as `jammed`).
#pragma once

#include <cstdint>

// For per-instant functions with a single call site in the firmware: inlining
// them costs no flash, but GCC's size heuristics at -O2 can leave them out of line.
#ifndef QCDOS_ALWAYS_INLINE
#if defined(__GNUC__)
#define QCDOS_ALWAYS_INLINE inline __attribute__((always_inline))
#else
#define QCDOS_ALWAYS_INLINE inline
#endif
#endif

// For rarely taken paths kept out of the per-packet code (the recovery protocol's
// slow admission): out of line, so that the common path stays small and inlined.
#ifndef QCDOS_COLD
#if defined(__GNUC__)
#define QCDOS_COLD __attribute__((noinline, cold))
#else
#define QCDOS_COLD
#endif
#endif

namespace qcdos {

// [[nodiscard]] on the type: every function returning a Status warns when its
// caller drops the value (a refused configure or packet must not go unnoticed).
// Cast to void where a status is deliberately ignored, and say why.
enum class [[nodiscard]] Status : std::uint8_t {
  ok = 0,
  // Informational outcomes of an instant (not errors).
  jammed,             ///< no neighbour packet arrived: the instant is a DoS instant
  partial_delivery,   ///< some but not all neighbour packets arrived (outside the paper's model)
  quantizer_overflow, ///< a component exceeded (2R+1)σ and was saturated
  zoom_guard,         ///< θ hit a guard (underflow/overflow) and was clamped
  // Configuration errors.
  invalid_argument,    ///< a parameter is out of its domain (γ, θ0, σ, R, weights…)
  dimension_mismatch,  ///< a runtime size does not match the configured one
  too_many_neighbours, ///< more neighbours than the compile-time maximum
  non_finite,          ///< a NaN or Inf where a finite number is required
  // Call-order errors.
  wrong_phase,  ///< an instant's calls were made out of order (measure → prepare → receive → finish)
  not_configured,
  // Packet errors (wire format and admission).
  packet_wrong_length,
  packet_bad_crc,
  packet_unknown_version,
  packet_index_out_of_range,
  packet_bad_padding,
  packet_unknown_sender,
  packet_stale_step,
  packet_repeated,
  packet_sync_mismatch,  ///< heard, but the copy failed verification: the slot is now stale (informational)
  buffer_too_small,
  // Packet format version 2: a packet of another configuration, and recovery.
  packet_profile_mismatch,     ///< a full-profile packet at a compact receiver or the reverse
  packet_config_mismatch,      ///< another network configuration id
  packet_state_size_mismatch,  ///< another n
  packet_range_mismatch,       ///< another R (full profile) or index width (compact)
  packet_scalar_mismatch,      ///< a refresh body whose scalar width is not the receiver's
  packet_bad_refresh,          ///< a refresh body with a non-finite x̃, a θ outside the clamp, or a guard byte not 0/1
  slot_stale,                  ///< heard, but the slot awaits a refresh: z not used (informational)
};

/// True for the values that leave the object unchanged because the call was refused.
/// packet_sync_mismatch and slot_stale are outcomes of an admitted packet (it
/// counts as heard; docs/recovery.md), so they are not errors.
constexpr bool is_error(Status s) noexcept {
  // One bit test instead of a chain of comparisons (it runs once per agent and instant).
  constexpr std::uint64_t kNotErrors =
      (std::uint64_t{1} << static_cast<unsigned>(Status::ok)) |
      (std::uint64_t{1} << static_cast<unsigned>(Status::jammed)) |
      (std::uint64_t{1} << static_cast<unsigned>(Status::partial_delivery)) |
      (std::uint64_t{1} << static_cast<unsigned>(Status::quantizer_overflow)) |
      (std::uint64_t{1} << static_cast<unsigned>(Status::zoom_guard)) |
      (std::uint64_t{1} << static_cast<unsigned>(Status::packet_sync_mismatch)) |
      (std::uint64_t{1} << static_cast<unsigned>(Status::slot_stale));
  static_assert(static_cast<unsigned>(Status::slot_stale) < 64, "every Status value is a bit of kNotErrors");
  const unsigned v = static_cast<unsigned>(s);
  return v >= 64 || ((kNotErrors >> v) & 1u) == 0;
}

constexpr const char* to_string(Status s) noexcept {
  switch (s) {
    case Status::ok: return "ok";
    case Status::jammed: return "jammed";
    case Status::partial_delivery: return "partial_delivery";
    case Status::quantizer_overflow: return "quantizer_overflow";
    case Status::zoom_guard: return "zoom_guard";
    case Status::invalid_argument: return "invalid_argument";
    case Status::dimension_mismatch: return "dimension_mismatch";
    case Status::too_many_neighbours: return "too_many_neighbours";
    case Status::non_finite: return "non_finite";
    case Status::wrong_phase: return "wrong_phase";
    case Status::not_configured: return "not_configured";
    case Status::packet_wrong_length: return "packet_wrong_length";
    case Status::packet_bad_crc: return "packet_bad_crc";
    case Status::packet_unknown_version: return "packet_unknown_version";
    case Status::packet_index_out_of_range: return "packet_index_out_of_range";
    case Status::packet_bad_padding: return "packet_bad_padding";
    case Status::packet_unknown_sender: return "packet_unknown_sender";
    case Status::packet_stale_step: return "packet_stale_step";
    case Status::packet_repeated: return "packet_repeated";
    case Status::packet_sync_mismatch: return "packet_sync_mismatch";
    case Status::buffer_too_small: return "buffer_too_small";
    case Status::packet_profile_mismatch: return "packet_profile_mismatch";
    case Status::packet_config_mismatch: return "packet_config_mismatch";
    case Status::packet_state_size_mismatch: return "packet_state_size_mismatch";
    case Status::packet_range_mismatch: return "packet_range_mismatch";
    case Status::packet_scalar_mismatch: return "packet_scalar_mismatch";
    case Status::packet_bad_refresh: return "packet_bad_refresh";
    case Status::slot_stale: return "slot_stale";
  }
  return "unknown";
}

}  // namespace qcdos
