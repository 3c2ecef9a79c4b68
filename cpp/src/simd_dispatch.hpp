// Which copy of the shared-mode loops runs, and the attributes that make the
// copies. On x86-64 hosts (GCC, Clang) those loops are compiled twice, for the
// baseline (SSE2) and for AVX2, and the AVX2 copy runs where the CPU has it.
// Same source, same IEEE operations (128-bit, VEX-encoded: three-operand forms
// need fewer register copies; no FMA: target("avx2") does not enable it and
// -ffp-contract=off forbids contraction), so the same bits — tested by running
// both (SimProblem::simd_baseline, set from QCDOS_SIMD=baseline by the
// bindings, forces the SSE2 copy).
#pragma once

#include "qcdos/uniform_quantizer.hpp"  // QCDOS_QUANTIZER_SSE2

#if defined(__GNUC__)
#define QCDOS_HOST_NOINLINE __attribute__((noinline))
#else
#define QCDOS_HOST_NOINLINE
#endif
// Also no constant-propagated clone: GCC's clone of a phase with one argument
// fixed can allocate its registers worse than the original (faithful close()).
#if defined(__GNUC__) && !defined(__clang__)
#define QCDOS_HOST_NOINLINE_NOCLONE __attribute__((noinline, noclone))
#else
#define QCDOS_HOST_NOINLINE_NOCLONE QCDOS_HOST_NOINLINE
#endif

#if QCDOS_QUANTIZER_SSE2 && defined(__x86_64__) && defined(__GNUC__)
#define QCDOS_HOST_AVX2_CLONES 1
#define QCDOS_TARGET_AVX2 __attribute__((target("avx2")))
#else
#define QCDOS_HOST_AVX2_CLONES 0
#define QCDOS_TARGET_AVX2
#endif

namespace qcdos::host::detail {

/// Which copy of the shared-mode loops runs: "avx2", "sse2" (the baseline) or
/// "scalar" (no SIMD kernels in this build).
inline const char* shared_simd_level(bool force_baseline) noexcept {
#if QCDOS_HOST_AVX2_CLONES
  if (force_baseline) return "sse2";
  return __builtin_cpu_supports("avx2") ? "avx2" : "sse2";
#elif QCDOS_QUANTIZER_SSE2
  (void)force_baseline;
  return "sse2";
#else
  (void)force_baseline;
  return "scalar";
#endif
}

/// shared_simd_level(force_baseline) == "avx2", without the string: the test
/// the summary's scans (row_scans.hpp) make once per run.
inline bool avx2_copy_runs(bool force_baseline) noexcept {
#if QCDOS_HOST_AVX2_CLONES
  return !force_baseline && __builtin_cpu_supports("avx2");
#else
  (void)force_baseline;
  return false;
#endif
}

}  // namespace qcdos::host::detail
