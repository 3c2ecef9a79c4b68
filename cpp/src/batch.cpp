// Batch runs of the host simulator: see qcdos_host/batch.hpp.
#include "qcdos_host/batch.hpp"

#include <algorithm>
#include <atomic>
#include <cmath>
#include <cstdlib>
#include <limits>
#include <memory>
#include <thread>

namespace qcdos::host {

namespace {

template <class Scalar>
double disagreement_at(const SimProblem& p, const Scalar* x, std::int64_t k) {
  const std::int64_t N = p.N, n = p.n;
  const Scalar* row = x + k * N * n;
  double worst = 0.0;
  for (std::int64_t c = 0; c < n; ++c) {
    Scalar sum = 0;  // left-to-right, as np.cumsum(x, axis=1)[:, -1] in the working dtype
    for (std::int64_t i = 0; i < N; ++i) sum += row[i * n + c];
    const Scalar mean = sum / static_cast<Scalar>(N);
    for (std::int64_t i = 0; i < N; ++i) {
      const Scalar d = std::abs(row[i * n + c] - mean);
      if (d > worst || std::isnan(static_cast<double>(d))) worst = std::isnan(worst) ? worst : static_cast<double>(d);
    }
  }
  return worst;
}

/// Scratch trace buffers owned by one worker.
template <class Scalar>
struct Scratch {
  std::vector<Scalar> x, xhat, xtilde, u, theta;
  std::vector<std::int32_t> z;
  std::unique_ptr<bool[]> jammed, overflow;
  std::size_t jammed_cap = 0, overflow_cap = 0;
  std::vector<std::int64_t> partial, sync, copies;

  std::vector<std::int64_t> z_max_abs, overflow_count;

  /// Summary recording: two rows of per-agent data (instant 0 and the latest),
  /// per-instant arrays of steps + 1 entries. Memory is independent of steps × N.
  SimOutputs<Scalar> bind(const SimProblem& p) {
    const std::size_t S = static_cast<std::size_t>(p.steps + 1), N = static_cast<std::size_t>(p.N);
    const std::size_t rows = std::min<std::size_t>(S, 2);
    x.resize(rows * N * p.n);
    xhat.resize(rows * N * p.n);
    xtilde.resize(rows * N * p.n);
    z.resize(rows * N * p.n);
    u.resize(rows * N * p.w);
    theta.resize(S);
    partial.resize(S);
    sync.resize(S);
    copies.resize(S);
    z_max_abs.resize(S);
    overflow_count.resize(S);
    if (jammed_cap < S) jammed.reset(new bool[jammed_cap = S]);
    if (overflow_cap < rows * N) overflow.reset(new bool[overflow_cap = rows * N]);
    SimOutputs<Scalar> o;
    o.x = x.data();
    o.xhat = xhat.data();
    o.xtilde = xtilde.data();
    o.u = u.data();
    o.theta = theta.data();
    o.z = z.data();
    o.jammed = jammed.get();
    o.overflow = overflow.get();
    o.partial_deliveries = partial.data();
    o.sync_mismatches = sync.data();
    o.copy_mismatches = copies.data();
    o.latest_only = true;
    o.z_max_abs = z_max_abs.data();
    o.overflow_count = overflow_count.data();
    return o;
  }
};

template <class Scalar>
void batch(const std::vector<SimProblem>& problems, const std::vector<SimOutputs<Scalar>>& outputs,
           std::vector<SimReport>& reports, std::vector<RunSummary>& summaries, unsigned threads, double threshold) {
  const std::size_t runs = problems.size();
  reports.assign(runs, SimReport{});
  summaries.assign(runs, RunSummary{});
  if (runs == 0) return;
  const bool own = outputs.empty();
  if (!own && outputs.size() != runs) {
    for (auto& r : reports) {
      r.status = SimStatus::invalid_argument;
      r.message = "outputs must be empty or have one entry per problem";
    }
    return;
  }
  if (threads == 0) threads = std::max(1u, std::thread::hardware_concurrency());
  threads = static_cast<unsigned>(std::min<std::size_t>(threads, runs));
  std::atomic<std::size_t> next{0};
  auto worker = [&]() {
    Scratch<Scalar> scratch;
    for (;;) {
      const std::size_t r = next.fetch_add(1, std::memory_order_relaxed);
      if (r >= runs) return;
      const SimProblem& p = problems[r];
      if (own) {
        // bind() sizes the scratch rows from steps and N: check them first.
        SimReport checked = check_problem(p);
        if (checked.status != SimStatus::ok) {
          reports[r] = std::move(checked);
          continue;
        }
      }
      SimOutputs<Scalar> out = own ? scratch.bind(p) : outputs[r];
      reports[r] = run_network(p, out);
      if (reports[r].status == SimStatus::ok) summaries[r] = summarize(p, out, threshold);
    }
  };
  if (threads == 1) {
    worker();
    return;
  }
  std::vector<std::thread> pool;
  pool.reserve(threads);
  for (unsigned t = 0; t < threads; ++t) pool.emplace_back(worker);
  for (auto& t : pool) t.join();
}

}  // namespace

template <class Scalar>
RunSummary summarize(const SimProblem& p, const SimOutputs<Scalar>& out, double threshold) {
  RunSummary s;
  const std::int64_t S = p.steps + 1, N = p.N, n = p.n;
  s.disagreement0 = disagreement_at(p, out.x, 0);
  s.disagreement_final = disagreement_at(p, out.x, out.row_of(p.steps, N) / N);
  if (s.disagreement0 == 0.0) s.ratio = s.disagreement_final == 0.0 ? 0.0 : std::numeric_limits<double>::infinity();
  else s.ratio = s.disagreement_final / s.disagreement0;
  std::int64_t mx = 0, ov = 0;
  if (out.latest_only) {  // the simulator tallied each instant before its row was reused
    for (std::int64_t k = 0; k < S; ++k) {
      mx = std::max(mx, out.z_max_abs[k]);
      ov += out.overflow_count[k];
    }
  } else if (!out.keep_z) {  // z not recorded (simulate_many(summary=False, record=...) reads no summary)
    mx = -1;
    for (std::int64_t e = 0; e < S * N; ++e) ov += out.overflow[e] ? 1 : 0;
  } else {
    const std::int64_t nz = S * N * n;
    for (std::int64_t e = 0; e < nz; ++e) mx = std::max<std::int64_t>(mx, std::llabs(static_cast<long long>(out.z[e])));
    for (std::int64_t e = 0; e < S * N; ++e) ov += out.overflow[e] ? 1 : 0;
  }
  s.max_index = mx;
  s.overflow_count = ov;
  double lo = static_cast<double>(out.theta[0]), hi = lo;
  for (std::int64_t k = 1; k < S; ++k) {
    lo = std::min(lo, static_cast<double>(out.theta[k]));
    hi = std::max(hi, static_cast<double>(out.theta[k]));
  }
  s.theta_min = lo;
  s.theta_max = hi;
  s.consensus = s.ratio < threshold && ov == 0;
  return s;
}

template RunSummary summarize<double>(const SimProblem&, const SimOutputs<double>&, double);
template RunSummary summarize<float>(const SimProblem&, const SimOutputs<float>&, double);

void run_batch(const std::vector<SimProblem>& problems, const std::vector<SimOutputs<double>>& outputs,
               std::vector<SimReport>& reports, std::vector<RunSummary>& summaries, unsigned threads,
               double threshold) {
  batch<double>(problems, outputs, reports, summaries, threads, threshold);
}
void run_batch(const std::vector<SimProblem>& problems, const std::vector<SimOutputs<float>>& outputs,
               std::vector<SimReport>& reports, std::vector<RunSummary>& summaries, unsigned threads,
               double threshold) {
  batch<float>(problems, outputs, reports, summaries, threads, threshold);
}

}  // namespace qcdos::host
