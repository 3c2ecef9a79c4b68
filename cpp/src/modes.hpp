// The two simulator modes, one translation unit each (faithful_mode.cpp,
// shared_mode.cpp), and the list of instantiations the dispatch in
// simulator.cpp may call: fixed sizes (double) for the paper's examples and the
// benchmarks, run-time sizes for everything else.
#pragma once

#include <cstdint>
#include <memory>

#include <Eigen/Core>

#include "instant_plan.hpp"
#include "qcdos/fixed_vector.hpp"  // kDynamic
#include "qcdos_host/simulator.hpp"

namespace qcdos::host::detail {

/// Faithful mode for agents of sizes (N_, W_, V_) with at most MaxNb neighbours.
template <class Scalar, int N_, int W_, int V_, int MaxNb>
SimReport run_faithful(const SimProblem& p, const SimOutputs<Scalar>& out, const InstantPlan& plan, SimReport rep);

/// Shared mode for agents of sizes (N_, W_, V_).
template <class Scalar, int N_, int W_, int V_>
SimReport run_shared(const SimProblem& p, const SimOutputs<Scalar>& out, const InstantPlan& plan, SimReport rep);

/// A mode's setup for one problem, kept for many runs of it that differ only
/// in their DoS (mask, intervals) and seed: what NetworkRunner reuses.
template <class Scalar>
class PreparedRun {
 public:
  virtual ~PreparedRun() = default;
  /// One run under `plan` into `out`; fills the run's fields of `rep` (which
  /// holds the setup's: kernel, status ok).
  virtual void run(const SimProblem& p, const SimOutputs<Scalar>& out, const InstantPlan& plan, SimReport& rep) = 0;
};

/// Shared mode's setup (shared_mode.cpp), or nullptr when the model is refused.
template <class Scalar, int N_, int W_, int V_>
std::unique_ptr<PreparedRun<Scalar>> prepare_shared(const SimProblem& p);

/// Unquantized mode (unquantized_mode.cpp): exact communication, the same
/// instantiations as shared mode (QCDOS_HOST_SHARED_KERNELS).
template <class Scalar, int N_, int W_, int V_>
SimReport run_unquantized(const SimProblem& p, const SimOutputs<Scalar>& out, const InstantPlan& plan, SimReport rep);

// X(Scalar, n, w, v): the compiled fixed sizes (double); simulator.cpp's dispatch picks them.
#define QCDOS_HOST_FIXED_SIZES(X) \
  X(double, 1, 1, 1)              \
  X(double, 2, 2, 1)              \
  X(double, 2, 1, 1)

// Every faithful-mode kernel: the fixed sizes with 4, 16 or any number of
// neighbour slots, and run-time sizes in both precisions (QCDOS_HOST_FIXED_SIZES
// must list the same sizes).
#define QCDOS_HOST_FAITHFUL_KERNELS(F)                                       \
  F(double, 1, 1, 1, 4) F(double, 1, 1, 1, 16) F(double, 1, 1, 1, kDynamic) \
  F(double, 2, 2, 1, 4) F(double, 2, 2, 1, 16) F(double, 2, 2, 1, kDynamic) \
  F(double, 2, 1, 1, 4) F(double, 2, 1, 1, 16) F(double, 2, 1, 1, kDynamic) \
  F(double, Eigen::Dynamic, Eigen::Dynamic, Eigen::Dynamic, kDynamic)      \
  F(float, Eigen::Dynamic, Eigen::Dynamic, Eigen::Dynamic, kDynamic)

// Every shared-mode kernel: the fixed sizes and run-time sizes in both precisions.
#define QCDOS_HOST_SHARED_KERNELS(S)                         \
  QCDOS_HOST_FIXED_SIZES(S)                                  \
  S(double, Eigen::Dynamic, Eigen::Dynamic, Eigen::Dynamic)  \
  S(float, Eigen::Dynamic, Eigen::Dynamic, Eigen::Dynamic)

}  // namespace qcdos::host::detail
