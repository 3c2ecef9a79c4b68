// Limits found in review, each a regression test:
//  * θ's upper clamp keeps the decoder step θ·2σ·z finite: with the clamp at
//    1/min_normal alone, σ = 4 and a long DoS gave θ·2σ = Inf and, with the
//    first zero index, NaN decoders (Inf·0);
//  * index_bits / packet_size for R outside [1, kMaxQuantizerR]: no shift by
//    32 (undefined behaviour) and no endless loop, 0 instead;
//  * run_batch with an invalid problem reports invalid_argument instead of
//    sizing its scratch rows from a negative step count (std::terminate).
#include <cmath>
#include <cstdint>
#include <limits>
#include <string>
#include <vector>

#include "check.hpp"
#include "qcdos/qcdos.hpp"
#include "qcdos_host/batch.hpp"

using qcdos::Status;

template <class S>
void zoom_upper_clamp() {
  using Z = qcdos::ZoomParameter<S>;
  const S sigma = S(4);
  const std::int32_t R = 19;
  const S upper = Z::upper_clamp_for(R, sigma);
  QCDOS_CHECK(upper < Z::max_theta());
  QCDOS_CHECK(upper == std::numeric_limits<S>::max() / S(2 * R + 1) / (S(2) * sigma));
  QCDOS_CHECK(std::isfinite(upper * (S(2) * sigma) * S(R)));  // the largest decoder step times the largest index
  QCDOS_CHECK(Z::upper_clamp_for(1, S(0.5)) == Z::max_theta());  // a small range keeps the type's bound
  // R beyond what a quantizer accepts: 2R+1 is formed in 64 bits (in int32 it
  // overflowed for R = INT32_MAX, undefined behaviour that UBSan reports); the
  // bound is then tiny but finite, and a negative R gives a negative bound that
  // configure refuses.
  const S huge_r_bound = Z::upper_clamp_for(std::numeric_limits<std::int32_t>::max(), S(1));
  QCDOS_CHECK(std::isfinite(huge_r_bound) && huge_r_bound > S(0));
  QCDOS_CHECK(huge_r_bound <= std::numeric_limits<S>::max() / S(4294967295.0) / S(2) * S(1.001));
  QCDOS_CHECK(Z::upper_clamp_for(std::numeric_limits<std::int32_t>::min(), S(1)) < S(0));
  QCDOS_CHECK(Z().configure(S(1), S(0.5), S(2), Z::upper_clamp_for(std::numeric_limits<std::int32_t>::min(), S(1))) ==
              Status::invalid_argument);
  Z z;
  QCDOS_CHECK(z.configure(S(1), S(0.5), S(2), upper) == Status::ok);
  QCDOS_CHECK(z.upper_clamp() == upper);
  Status last = Status::ok;
  for (int k = 0; k < 2200; ++k) last = z.update(false);
  QCDOS_CHECK(last == Status::zoom_guard);
  QCDOS_CHECK(z.theta() == upper);
  QCDOS_CHECK(z.guard_engaged());
  // θ0 above the clamp, and clamps outside [min normal, 1/min normal], are refused; nothing changes.
  QCDOS_CHECK(z.configure(upper * S(2), S(0.5), S(2), upper) == Status::invalid_argument);
  QCDOS_CHECK(z.configure(S(1), S(0.5), S(2), Z::min_theta() / S(2)) == Status::invalid_argument);
  QCDOS_CHECK(z.configure(S(1), S(0.5), S(2), std::numeric_limits<S>::infinity()) == Status::non_finite);
  QCDOS_CHECK(z.theta() == upper && z.upper_clamp() == upper);
}

// Two scalar agents (measured state), σ = 4, R = 19: jammed long enough for θ
// to reach the clamp, then successful instants. Every decoder and input stays
// finite, and both agents' copies agree.
template <class S>
void long_dos_stays_finite(int jammed_instants) {
  using Model = qcdos::AgentModel<S, 1, 1, 1>;
  using AgentT = qcdos::Agent<S, 1, 1, 1, 4>;
  using Plant = qcdos::LinearPlant<S, 1, 1, 1>;
  Model m;
  typename Model::StateMatrix A;
  A << S(1.1);
  typename Model::InputMatrix B;
  B << S(1);
  typename Model::OutputMatrix C;
  C << S(1);
  typename Model::ObserverGain F;
  F << S(0);
  typename Model::FeedbackGain K;
  K << S(0.44);
  QCDOS_CHECK(m.configure(A, B, C, F, K, qcdos::ObserverKind::measured_state, S(0.67), S(1.4), S(1), S(4), 19) ==
              Status::ok);
  QCDOS_CHECK(m.zoom().upper_clamp() == qcdos::ZoomParameter<S>::upper_clamp_for(19, S(4)));
  // The derived values follow every successful configure() (the members are
  // private: no assignment can leave them stale), and a refused one changes nothing.
  QCDOS_CHECK(m.two_sigma() == S(8) && m.quantizer().range() == S(39) * S(4) && m.configured());
  {
    Model other = m;
    QCDOS_CHECK(other.configure(A, B, C, F, K, qcdos::ObserverKind::measured_state, S(0.67), S(1.4), S(1), S(0.5),
                                7) == Status::ok);
    QCDOS_CHECK(other.two_sigma() == S(1) && other.quantizer().R() == 7 &&
                other.zoom().upper_clamp() == qcdos::ZoomParameter<S>::upper_clamp_for(7, S(0.5)));
    QCDOS_CHECK(other.configure(A, B, C, F, K, qcdos::ObserverKind::measured_state, S(0.67), S(1.4), S(1), S(-1),
                                7) == Status::invalid_argument);
    QCDOS_CHECK(other.two_sigma() == S(1) && other.quantizer().sigma() == S(0.5));
  }
  // θ0 above the clamp is refused by the model (the reviewer's θ0 = 4e307 for double).
  Model refused;
  QCDOS_CHECK(refused.configure(A, B, C, F, K, qcdos::ObserverKind::measured_state, S(0.67), S(1.4),
                                m.zoom().upper_clamp() * S(1.5), S(4), 19) == Status::invalid_argument);
  AgentT agents[2];
  Plant plants[2];
  const std::uint16_t nb0[1] = {1}, nb1[1] = {0};
  const S w[1] = {S(1)};
  QCDOS_CHECK(agents[0].configure(&m, 0, nb0, w, 1) == Status::ok);
  QCDOS_CHECK(agents[1].configure(&m, 1, nb1, w, 1) == Status::ok);
  for (int i = 0; i < 2; ++i) {
    typename Plant::State x0;
    x0 << S(i == 0 ? 1e-3 : -1e-3);
    QCDOS_CHECK(plants[i].configure(A, B, C, x0) == Status::ok);
    QCDOS_CHECK(agents[i].start(plants[i].output()) == Status::ok);
  }
  bool finite = true, clamped = false;
  for (int k = 1; k <= jammed_instants + 20; ++k) {
    const bool jammed = k <= jammed_instants;
    typename AgentT::Input u[2];
    for (int i = 0; i < 2; ++i) {
      plants[i].step(agents[i].input());
      QCDOS_CHECK(agents[i].measure(plants[i].output()) == Status::ok);
      QCDOS_CHECK(!qcdos::is_error(agents[i].prepare()));  // ok or quantizer_overflow (a saturated index)
    }
    // A DoS run longer than the verification window (W = 256) leaves copies the
    // packets cannot verify: the first packets after it make the slots stale,
    // each agent then refreshes its own state (and requests one) at the second
    // instant, which is a normal one again; the requests heard there ask for
    // nothing more, the own packets of that instant were refreshes
    // (docs/recovery.md). Shorter runs are the paper's scheme throughout.
    const int after = k - jammed_instants;  // 1, 2, … once the DoS is over
    const bool recovering = jammed_instants >= 255 && after == 1;
    if (!jammed)
      for (int i = 0; i < 2; ++i) {
        const qcdos::PacketHeader h = agents[1 - i].outgoing_header();
        const qcdos::RefreshView<S> body = agents[1 - i].outgoing_refresh();
        const Status r = agents[i].receive(h, agents[1 - i].outgoing_indices().data(), h.refresh ? &body : nullptr);
        QCDOS_CHECK(r == (!recovering ? Status::ok : Status::packet_sync_mismatch));
        QCDOS_CHECK(h.refresh == (jammed_instants >= 255 && after == 2));  // the mismatch of 1
      }
    for (int i = 0; i < 2; ++i)
      QCDOS_CHECK(agents[i].finish(u[i]) ==
                  (jammed ? Status::jammed : recovering ? Status::partial_delivery : Status::ok));
    if (recovering) continue;  // the stale copies are frozen until the refresh
    clamped = clamped || agents[0].zoom().guard_engaged();
    for (int i = 0; i < 2; ++i)
      finite = finite && std::isfinite(agents[i].own_decoded()(0)) && std::isfinite(agents[i].input()(0)) &&
               std::isfinite(agents[i].neighbour(0)->decoder.value()(0));
    QCDOS_CHECK(agents[0].neighbour(0)->decoder.value()(0) == agents[1].own_decoded()(0));
  }
  QCDOS_CHECK(clamped);
  QCDOS_CHECK(agents[0].theta() < m.zoom().upper_clamp());  // zoomed back in after the DoS
  QCDOS_CHECK(finite);
}

// An AgentModel that was never configured holds indeterminate matrices: refused.
void unconfigured_model_refused() {
  qcdos::AgentModel<double, 2, 2, 1> model;
  qcdos::Agent<double, 2, 2, 1, 4> agent;
  const std::uint16_t nb[1] = {1};
  const double w[1] = {1.0};
  QCDOS_CHECK(agent.configure(&model, 0, nb, w, 1) == Status::not_configured);
  using AgentT = qcdos::Agent<double, 2, 2, 1, 4>;
  QCDOS_CHECK(agent.phase() == AgentT::Phase::unconfigured);
}

void index_bits_out_of_range() {
  QCDOS_CHECK_EQ(qcdos::index_bits(1), 2);
  QCDOS_CHECK_EQ(qcdos::index_bits(qcdos::kMaxQuantizerR), 24);
  volatile std::int32_t huge = std::int32_t{1} << 30;  // volatile: evaluated at run time (UBSan sees it)
  volatile std::int32_t negative = -5;
  QCDOS_CHECK_EQ(qcdos::index_bits(huge), 0);
  QCDOS_CHECK_EQ(qcdos::index_bits(negative), 0);
  QCDOS_CHECK_EQ(qcdos::index_bits(0), 0);
  QCDOS_CHECK_EQ(qcdos::packet_size(2, huge), 0u);
  QCDOS_CHECK_EQ(qcdos::packet_size(2, negative), 0u);
  QCDOS_CHECK_EQ(qcdos::packet_size(2, 5), 18u);  // full profile: 15 header + 1 (2 x 4 bits) + 2 CRC
  QCDOS_CHECK_EQ(qcdos::packet_size(2, 5, qcdos::PacketProfile::compact), 8u);
  QCDOS_CHECK_EQ(qcdos::packet_size(2, 65536), 0u);  // the full profile's R is two bytes
}

// A valid two-agent scalar problem (the paper's scalar example, one link each way).
qcdos::host::SimProblem two_agent_problem() {
  static const double A[1] = {1.1}, B[1] = {1.0}, C[1] = {1.0}, K[1] = {0.44}, x0[2] = {1.0, -1.0};
  static const std::int64_t indptr[3] = {0, 1, 2}, indices[2] = {1, 0};
  static const double weights[2] = {1.0, 1.0};
  static const bool jammed[5] = {false, false, true, false, false};
  static const double intervals[2] = {0.15, 0.1};
  qcdos::host::SimProblem p;
  p.n = p.w = p.v = 1;
  p.N = 2;
  p.A = A; p.B = B; p.C = C; p.K = K;
  p.gamma1 = 0.67; p.gamma2 = 1.0962; p.theta0 = 1.0; p.sigma = 0.5; p.R = 19;
  p.indptr = indptr; p.indices = indices; p.weights = weights; p.x0 = x0;
  p.steps = 4; p.delta_t = 0.1; p.jammed = jammed; p.intervals = intervals; p.n_intervals = 1;
  return p;
}

// run_batch checks every problem before it sizes buffers from it: a negative
// step count or agent count is refused with a reason naming it (and no abort),
// while the valid problems of the same batch still run.
void batch_refuses_invalid_problems() {
  std::vector<qcdos::host::SimProblem> problems(3, two_agent_problem());
  problems[0].steps = -3;
  problems[1].N = -1;
  QCDOS_CHECK(qcdos::host::check_problem(problems[2]).status == qcdos::host::SimStatus::ok);
  std::vector<qcdos::host::SimReport> reports;
  std::vector<qcdos::host::RunSummary> summaries;
  qcdos::host::run_batch(problems, std::vector<qcdos::host::SimOutputs<double>>{}, reports, summaries, 2, 0.1);
  QCDOS_CHECK_EQ(reports.size(), 3u);
  QCDOS_CHECK(reports[0].status == qcdos::host::SimStatus::invalid_argument);
  QCDOS_CHECK(reports[0].message.find("steps must be") != std::string::npos);
  QCDOS_CHECK(reports[1].status == qcdos::host::SimStatus::invalid_argument);
  QCDOS_CHECK(reports[1].message.find("N must be") != std::string::npos);
  QCDOS_CHECK(reports[2].status == qcdos::host::SimStatus::ok);
  // Instants 1, 3, 4 succeed, 2 is jammed: θ falls to θ(4) = ((θ0 γ1) γ2) γ1 γ1, its minimum.
  const double theta4 = (((1.0 * 0.67) * 1.0962) * 0.67) * 0.67;
  QCDOS_CHECK_EQ(summaries[2].theta_min, theta4);
  QCDOS_CHECK_EQ(summaries[2].theta_max, 1.0);
  QCDOS_CHECK(qcdos::host::check_problem(problems[0]).message == reports[0].message);
}

int main() {
  zoom_upper_clamp<float>();
  zoom_upper_clamp<double>();
  long_dos_stays_finite<double>(2200);  // 1.4^2200 > 1e321: the clamp engages
  long_dos_stays_finite<float>(300);    // 1.4^300 > 1e43
  index_bits_out_of_range();
  unconfigured_model_refused();
  batch_refuses_invalid_problems();
  QCDOS_TEST_MAIN_END();
}
