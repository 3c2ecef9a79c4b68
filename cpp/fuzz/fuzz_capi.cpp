// Fuzz target: the default C API (qcdos_agent_c.h, Agent<float, 2, 2, 1, 4>)
// driven by a sequence of calls decoded from the input, each compared with the
// same call made directly on a C++ model and agent: the C wrapper (row-major
// matrices, init tags, NULL and size checks, outputs written only on success)
// must give the C++ class's statuses and observable state, refusals must
// change nothing but the rejection counter, and the storage may start as any
// garbage (init makes it a fresh object whatever it held).
//
// Input: a list of operations, each an opcode byte followed by its arguments
// (see the switch below); arguments past the end of the input read as zero.
#include <cmath>
#include <cstddef>
#include <cstdint>
#include <cstring>
#include <new>
#include <vector>

#include <Eigen/Core>

#include "fuzz_check.hpp"
#include "packet_oracle.hpp"
#include "qcdos/qcdos.hpp"
#include "qcdos_agent_c.h"

namespace {

using Model = qcdos::AgentModel<float, 2, 2, 1>;
using AgentT = qcdos::Agent<float, 2, 2, 1, 4>;

float bits_to_float(std::uint32_t b) {
  float f;
  std::memcpy(&f, &b, sizeof f);
  return f;
}
bool same_bits(float a, float b) { return std::memcmp(&a, &b, sizeof a) == 0; }

// A float from the input: mostly a sensible value, sometimes raw bits (NaN, Inf, subnormals).
float value(qcdos_fuzz::Input& in) {
  const unsigned kind = in.byte();
  if (kind & 0x80u) return bits_to_float(in.u32());
  return static_cast<float>(static_cast<std::int8_t>(in.byte())) / 16.0f;
}

// The C++ side: what the C API must behave like.
struct Oracle {
  Model model;
  bool model_live = false;
  AgentT agent;
  bool agent_live = false;
  std::int32_t R = 0;  ///< the R of the model the agent was configured with
  std::int32_t model_R = 0;
};

// Observable state through the C getters.
struct View {
  float theta;
  std::uint32_t step, overflows, rejected;
  float xhat[2];
  std::size_t packet_size;
};
View view(const qcdos_agent* a) {
  View v{};
  v.xhat[0] = v.xhat[1] = 7.0f;
  v.theta = qcdos_agent_theta(a);
  v.step = qcdos_agent_step(a);
  v.overflows = qcdos_agent_overflow_count(a);
  v.rejected = qcdos_agent_rejected_count(a);
  qcdos_agent_estimate(a, v.xhat);
  v.packet_size = qcdos_agent_packet_size(a);
  return v;
}
View view(const Oracle& o) {
  View v{};
  v.xhat[0] = v.xhat[1] = 7.0f;
  const bool configured = o.agent_live && o.agent.phase() != AgentT::Phase::unconfigured;
  if (!configured) return v;
  v.theta = o.agent.theta();
  v.step = o.agent.step();
  v.overflows = o.agent.overflow_count();
  v.rejected = o.agent.rejected_count();
  v.xhat[0] = o.agent.estimate()(0);
  v.xhat[1] = o.agent.estimate()(1);
  v.packet_size = o.agent.packet_bytes();
  return v;
}
bool operator==(const View& a, const View& b) {
  return same_bits(a.theta, b.theta) && a.step == b.step && a.overflows == b.overflows && a.rejected == b.rejected &&
         same_bits(a.xhat[0], b.xhat[0]) && same_bits(a.xhat[1], b.xhat[1]) && a.packet_size == b.packet_size;
}

qcdos_status c(qcdos::Status s) { return static_cast<qcdos_status>(s); }

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  qcdos_fuzz::Input in(data, size);
  // The storage starts as garbage: pseudo-random bytes seeded by the input, as
  // stack garbage is (arbitrary but not crafted). Raw input bytes would let
  // the fuzzer's comparison tracing copy the expected init tag into the
  // storage, which is the residual risk the header documents (memory that
  // already holds a valid tag), not a wrapper bug.
  static qcdos_model model;
  static qcdos_agent agent;
  std::uint64_t seed = in.u32();
  seed = seed << 32 | in.u32();
  auto garbage = [&seed]() {  // splitmix64
    std::uint64_t z = (seed += 0x9e3779b97f4a7c15ull);
    z = (z ^ (z >> 30)) * 0xbf58476d1ce4e5b9ull;
    z = (z ^ (z >> 27)) * 0x94d049bb133111ebull;
    return static_cast<unsigned char>((z ^ (z >> 31)) & 0xFFu);
  };
  for (auto& b : model.storage) b = garbage();
  for (auto& b : agent.storage) b = garbage();
  Oracle o;

  // The paper's general example, row-major, as the base of every configuration.
  float A[4] = {1.1162f, 0.1109f, 0.2218f, 1.1162f}, B[4] = {0.1052f, 0.0053f, 0.0f, 0.1052f};
  float C[2] = {1.0f, 2.0f}, F[2] = {0.2757f, 0.2134f}, K[4] = {4.2f, 0.0f, 0.0f, 4.2f};

  for (int ops = 0; !in.empty() && ops < 32; ++ops) {  // longer inputs add run time, not states
    const View before = view(&agent);
    qcdos_status got = QCDOS_OK, want = QCDOS_OK;
    bool may_change = true;  // false: a refusal, only the rejection counter may move
    switch (in.byte() % 10) {
      case 0: {  // model_init (after garbage, or again)
        got = qcdos_model_init(&model, sizeof model);
        new (&o.model) Model();  // as model_init does (a copy would read the unset matrices)
        o.model_live = true;
        o.model_R = 0;
        want = QCDOS_OK;
        // Agents bound to the model see an unconfigured model from now on;
        // keep the test to a model that is re-initialised before any agent uses it.
        if (o.agent_live && o.agent.phase() != AgentT::Phase::unconfigured) {
          QCDOS_FUZZ_CHECK(qcdos_agent_init(&agent, sizeof agent) == QCDOS_OK);
          new (&o.agent) AgentT();
          o.R = 0;
        }
        break;
      }
      case 1: {  // model_configure with one parameter perturbed
        float gamma1 = 0.85f, gamma2 = 1.4f, theta0 = 2.0f, sigma = 0.5f;
        std::int32_t R = 5;
        const unsigned which = in.byte();
        float* matrices[5] = {A, B, C, F, K};
        const int lengths[5] = {4, 4, 2, 2, 4};
        if (which < 5) matrices[which][in.byte() % lengths[which]] = value(in);
        else if (which == 5) gamma1 = value(in);
        else if (which == 6) gamma2 = value(in);
        else if (which == 7) theta0 = value(in);
        else if (which == 8) sigma = value(in);
        else if (which == 9) R = static_cast<std::int32_t>(in.u32());
        else if (which == 10) R = in.byte();
        const qcdos_observer_kind kind = (in.byte() & 1u) ? QCDOS_OBSERVER_MEASURED_STATE : QCDOS_OBSERVER_LUENBERGER;
        got = qcdos_model_configure(&model, A, B, C, F, K, kind, gamma1, gamma2, theta0, sigma, R);
        if (!o.model_live) {
          want = QCDOS_NOT_CONFIGURED;
        } else {
          const Model::StateMatrix a = Eigen::Map<const Eigen::Matrix<float, 2, 2, Eigen::RowMajor>>(A);
          const Model::InputMatrix b = Eigen::Map<const Eigen::Matrix<float, 2, 2, Eigen::RowMajor>>(B);
          const Model::OutputMatrix cm = Eigen::Map<const Eigen::Matrix<float, 1, 2, Eigen::RowMajor>>(C);
          const Model::ObserverGain fm = Eigen::Map<const Eigen::Matrix<float, 2, 1>>(F);
          const Model::FeedbackGain k = Eigen::Map<const Eigen::Matrix<float, 2, 2, Eigen::RowMajor>>(K);
          want = c(o.model.configure(a, b, cm, fm, k,
                                     kind == QCDOS_OBSERVER_LUENBERGER ? qcdos::ObserverKind::luenberger
                                                                       : qcdos::ObserverKind::measured_state,
                                     gamma1, gamma2, theta0, sigma, R));
          if (want == QCDOS_OK) o.model_R = R;
        }
        // A model in use is reconfigured in place; the agent's packet size keeps the R it was configured with.
        break;
      }
      case 2: {  // agent_init
        got = qcdos_agent_init(&agent, sizeof agent);
        new (&o.agent) AgentT();
        o.agent_live = true;
        o.R = 0;
        want = QCDOS_OK;
        break;
      }
      case 3: {  // agent_configure
        const std::uint16_t id = in.byte() % 8;
        const std::size_t count = in.byte() % 6;  // 5 > the maximum of 4
        std::uint16_t ids[5];
        float weights[5];
        for (std::size_t i = 0; i < count; ++i) {
          ids[i] = in.byte() % 8;
          weights[i] = (in.byte() & 1u) ? value(in) : 1.0f;
        }
        got = qcdos_agent_configure(&agent, &model, id, ids, weights, count);
        if (!o.agent_live || !o.model_live) want = QCDOS_NOT_CONFIGURED;
        else want = c(o.agent.configure(&o.model, id, ids, weights, count));
        if (want == QCDOS_OK) o.R = o.model_R;
        break;
      }
      case 4: {  // start
        const float y0 = value(in);
        got = qcdos_agent_start(&agent, &y0);
        const bool configured = o.agent_live && o.agent.phase() != AgentT::Phase::unconfigured;
        want = configured ? c(o.agent.start(AgentT::Output::Constant(y0))) : QCDOS_NOT_CONFIGURED;
        break;
      }
      case 5: {  // measure (or a NULL pointer)
        const float y = value(in);
        const bool null = in.byte() == 0xFFu;
        got = qcdos_agent_measure(&agent, null ? nullptr : &y);
        const bool configured = o.agent_live && o.agent.phase() != AgentT::Phase::unconfigured;
        want = !configured ? QCDOS_NOT_CONFIGURED
               : null      ? QCDOS_INVALID_ARGUMENT
                           : c(o.agent.measure(AgentT::Output::Constant(y)));
        break;
      }
      case 6: {  // prepare
        got = qcdos_agent_prepare(&agent);
        want = o.agent_live ? c(o.agent.prepare()) : QCDOS_NOT_CONFIGURED;
        break;
      }
      case 7: {  // write_packet into a buffer of fuzzed capacity; the bytes must match
        const std::size_t capacity = in.byte() % 48;  // a float refresh packet is 32 bytes
        std::uint8_t buf[48], ref[48];
        std::memset(buf, 0xA5, sizeof buf);
        std::memset(ref, 0xA5, sizeof ref);
        std::size_t written = 99, ref_written = 99;
        got = qcdos_agent_write_packet(&agent, buf, capacity, &written);
        const bool configured = o.agent_live && o.agent.phase() != AgentT::Phase::unconfigured;
        want = configured ? c(o.agent.write_packet(ref, capacity, ref_written)) : QCDOS_NOT_CONFIGURED;
        QCDOS_FUZZ_CHECK(written == ref_written && std::memcmp(buf, ref, sizeof buf) == 0);
        break;
      }
      case 8: {  // receive_packet: raw bytes, or a packet built from fuzzed fields with a valid CRC
        std::vector<std::uint8_t> packet;
        if (in.byte() & 1u) {
          std::size_t n = in.byte() % 40;
          const unsigned char* p = in.take(n);
          packet.assign(p, p + n);
        } else {
          qcdos::PacketHeader h;
          h.sender = static_cast<std::uint16_t>(in.byte() % 8);
          h.step = in.byte() % 8u;
          const unsigned fields = in.byte();
          h.age = static_cast<std::uint8_t>(fields & 7u);  // small ages and epochs: some verify
          h.epoch = static_cast<std::uint8_t>((fields >> 3) & 1u);
          h.request = (fields & 0x10u) != 0;
          const bool refresh = (fields & 0x20u) != 0;
          const std::int32_t R = o.R > 0 && o.R <= qcdos::kFullMaxR ? o.R : 5;
          std::int32_t z[2] = {static_cast<std::int8_t>(in.byte()) % (R + 1), static_cast<std::int8_t>(in.byte()) % (R + 1)};
          const float x[2] = {value(in), value(in)};
          const qcdos::RefreshView<float> body{x, 0.5f + value(in) * value(in), (fields & 0x40u) != 0};
          packet.assign(qcdos::packet_size(2, R, qcdos::PacketProfile::full, refresh, 4), 0);
          std::size_t written = 0;
          QCDOS_FUZZ_CHECK(qcdos::encode_packet<float>(qcdos::PacketFormat{}, h, z, 2, R, refresh ? &body : nullptr,
                                                       packet.data(), packet.size(), written) == qcdos::Status::ok);
        }
        got = qcdos_agent_receive_packet(&agent, packet.empty() ? nullptr : packet.data(), packet.size());
        want = o.agent_live ? c(o.agent.receive_packet(packet.empty() ? nullptr : packet.data(), packet.size()))
                            : QCDOS_NOT_CONFIGURED;
        break;
      }
      case 9: {  // finish: u written only for ok / jammed / partial_delivery
        float u[2] = {7.0f, 7.0f};
        got = qcdos_agent_finish(&agent, u);
        const bool configured = o.agent_live && o.agent.phase() != AgentT::Phase::unconfigured;
        AgentT::Input ref = AgentT::Input::Constant(7.0f);
        want = configured ? c(o.agent.finish(ref)) : QCDOS_NOT_CONFIGURED;
        QCDOS_FUZZ_CHECK(same_bits(u[0], ref(0)) && same_bits(u[1], ref(1)));
        break;
      }
    }
    if (got != want)
      std::fprintf(stderr, "C API %s, C++ %s\n", qcdos_status_string(got), qcdos_status_string(want));
    QCDOS_FUZZ_CHECK(got == want);
    may_change = !qcdos_status_is_error(got);
    const View after = view(&agent);
    QCDOS_FUZZ_CHECK(after == view(o));  // the C getters show the C++ object's state
    if (!may_change) {
      View allowed = before;
      allowed.rejected = after.rejected;  // a refused packet is counted
      QCDOS_FUZZ_CHECK(after == allowed);
      QCDOS_FUZZ_CHECK(after.rejected == before.rejected || after.rejected == before.rejected + 1);
    }
  }
  return 0;
}
