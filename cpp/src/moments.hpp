// The per-instant max, min and mean of the plant states over the agents
// (state_moments, declared in qcdos_host/simulator.hpp). Shared mode computes
// them for groups of rows inside its instant loop with moments_rows_any.
#pragma once

#include <cstdint>

namespace qcdos::host::detail {

/// Rows [begin, end) of state_moments: the same function on the same rows, so the same bits.
template <class Scalar>
void moments_rows_any(const Scalar* x, std::int64_t begin, std::int64_t end, std::int64_t N, int n, Scalar* hi,
                      Scalar* lo, Scalar* mean);

}  // namespace qcdos::host::detail
