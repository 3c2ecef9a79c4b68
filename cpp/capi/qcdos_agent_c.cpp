// C API implementation: placement-new of qcdos::Agent<float,2,2,1,4> and
// qcdos::AgentModel<float,2,2,1> into caller-owned storage (no heap).
#include "qcdos_agent_c.h"

#include <cstring>
#include <new>
#include <type_traits>

#include <Eigen/Core>

#include "qcdos/agent.hpp"
#include "qcdos/agent_model.hpp"
#include "qcdos/packet.hpp"
#include "qcdos/status.hpp"

namespace {

using Model = qcdos::AgentModel<float, QCDOS_C_STATE_SIZE, QCDOS_C_INPUT_SIZE, QCDOS_C_OUTPUT_SIZE>;
using Agent = qcdos::Agent<float, QCDOS_C_STATE_SIZE, QCDOS_C_INPUT_SIZE, QCDOS_C_OUTPUT_SIZE, QCDOS_C_MAX_NEIGHBOURS>;

constexpr std::uint32_t kModelMagic = 0x4D444351u;  // "QCDM"
constexpr std::uint32_t kAgentMagic = 0x41444351u;  // "QCDA"
constexpr std::size_t kMarker = sizeof(std::uint32_t);

static_assert(sizeof(Model) + kMarker <= sizeof(qcdos_model::storage), "QCDOS_MODEL_STORAGE_BYTES too small");
static_assert(sizeof(Agent) + kMarker <= sizeof(qcdos_agent::storage), "QCDOS_AGENT_STORAGE_BYTES too small");
static_assert(alignof(Model) <= alignof(qcdos_model), "qcdos_model under-aligned");
static_assert(alignof(Agent) <= alignof(qcdos_agent), "qcdos_agent under-aligned");
// No destroy function exists, so the objects must not need one.
static_assert(std::is_trivially_destructible<Model>::value, "Model needs a destructor");
static_assert(std::is_trivially_destructible<Agent>::value, "Agent needs a destructor");
static_assert(static_cast<int>(qcdos::Status::buffer_too_small) == QCDOS_BUFFER_TOO_SMALL, "status enums diverged");
static_assert(static_cast<int>(qcdos::Status::packet_sync_mismatch) == QCDOS_PACKET_SYNC_MISMATCH, "status enums diverged");
static_assert(static_cast<int>(qcdos::Status::jammed) == QCDOS_JAMMED, "status enums diverged");
static_assert(qcdos::packet_size(QCDOS_C_STATE_SIZE, qcdos::kMaxQuantizerR) <= QCDOS_C_MAX_PACKET_BYTES,
              "QCDOS_C_MAX_PACKET_BYTES too small");

template <class Storage>
std::uint32_t marker(const Storage* s) noexcept {
  std::uint32_t m;
  std::memcpy(&m, s->storage + sizeof(s->storage) - kMarker, kMarker);
  return m;
}
template <class Storage>
void set_marker(Storage* s, std::uint32_t m) noexcept {
  std::memcpy(s->storage + sizeof(s->storage) - kMarker, &m, kMarker);
}

const Model* model_of(const qcdos_model* m) noexcept {
  if (m == nullptr || marker(m) != kModelMagic) return nullptr;
  return std::launder(reinterpret_cast<const Model*>(m->storage));
}
Agent* agent_of(qcdos_agent* a) noexcept {
  if (a == nullptr || marker(a) != kAgentMagic) return nullptr;
  return std::launder(reinterpret_cast<Agent*>(a->storage));
}
const Agent* agent_of(const qcdos_agent* a) noexcept {
  if (a == nullptr || marker(a) != kAgentMagic) return nullptr;
  return std::launder(reinterpret_cast<const Agent*>(a->storage));
}

qcdos_status c(qcdos::Status s) noexcept { return static_cast<qcdos_status>(s); }

// Row-major float array → fixed-size (column-major) Eigen matrix.
template <class M>
M from_row_major(const float* p) noexcept {
  M m;
  for (Eigen::Index r = 0; r < m.rows(); ++r)
    for (Eigen::Index col = 0; col < m.cols(); ++col) m(r, col) = p[r * m.cols() + col];
  return m;
}

}  // namespace

extern "C" {

const char* qcdos_status_string(qcdos_status s) { return qcdos::to_string(static_cast<qcdos::Status>(s)); }
int qcdos_status_is_error(qcdos_status s) { return qcdos::is_error(static_cast<qcdos::Status>(s)) ? 1 : 0; }

qcdos_status qcdos_model_configure(qcdos_model* model, const float* A, const float* B, const float* C,
                                   const float* F, const float* K, qcdos_observer_kind kind, float gamma1,
                                   float gamma2, float theta0, float sigma, int32_t R) {
  if (model == nullptr || A == nullptr || B == nullptr || C == nullptr || F == nullptr || K == nullptr)
    return QCDOS_INVALID_ARGUMENT;
  if (kind != QCDOS_OBSERVER_LUENBERGER && kind != QCDOS_OBSERVER_MEASURED_STATE) return QCDOS_INVALID_ARGUMENT;
  Model candidate;
  const qcdos::Status s = candidate.configure(
      from_row_major<Model::StateMatrix>(A), from_row_major<Model::InputMatrix>(B),
      from_row_major<Model::OutputMatrix>(C), from_row_major<Model::ObserverGain>(F),
      from_row_major<Model::FeedbackGain>(K),
      kind == QCDOS_OBSERVER_LUENBERGER ? qcdos::ObserverKind::luenberger : qcdos::ObserverKind::measured_state,
      gamma1, gamma2, theta0, sigma, R);
  if (s != qcdos::Status::ok) return c(s);
  // Overwrite in place: agents already bound keep pointing at the same address.
  new (model->storage) Model(candidate);
  set_marker(model, kModelMagic);
  return QCDOS_OK;
}

qcdos_status qcdos_agent_configure(qcdos_agent* agent, const qcdos_model* model, uint16_t id,
                                   const uint16_t* neighbour_ids, const float* weights, size_t count) {
  if (agent == nullptr) return QCDOS_INVALID_ARGUMENT;
  const Model* m = model_of(model);
  if (m == nullptr) return QCDOS_NOT_CONFIGURED;
  if (count > 0 && (neighbour_ids == nullptr || weights == nullptr)) return QCDOS_INVALID_ARGUMENT;
  Agent* a = agent_of(agent);
  if (a != nullptr) return c(a->configure(m, id, neighbour_ids, weights, count));  // keeps old config on error
  Agent* fresh = new (agent->storage) Agent();
  const qcdos::Status s = fresh->configure(m, id, neighbour_ids, weights, count);
  if (s == qcdos::Status::ok) set_marker(agent, kAgentMagic);
  return c(s);
}

qcdos_status qcdos_agent_start(qcdos_agent* agent, const float* y0) {
  Agent* a = agent_of(agent);
  if (a == nullptr) return QCDOS_NOT_CONFIGURED;
  if (y0 == nullptr) return QCDOS_INVALID_ARGUMENT;
  return c(a->start(Eigen::Map<const Agent::Output>(y0)));
}

qcdos_status qcdos_agent_measure(qcdos_agent* agent, const float* y) {
  Agent* a = agent_of(agent);
  if (a == nullptr) return QCDOS_NOT_CONFIGURED;
  if (y == nullptr) return QCDOS_INVALID_ARGUMENT;
  return c(a->measure(Eigen::Map<const Agent::Output>(y)));
}

qcdos_status qcdos_agent_prepare(qcdos_agent* agent) {
  Agent* a = agent_of(agent);
  return a == nullptr ? QCDOS_NOT_CONFIGURED : c(a->prepare());
}

qcdos_status qcdos_agent_write_packet(const qcdos_agent* agent, uint8_t* buffer, size_t capacity, size_t* written) {
  const Agent* a = agent_of(agent);
  if (a == nullptr) return QCDOS_NOT_CONFIGURED;
  if (buffer == nullptr || written == nullptr) return QCDOS_INVALID_ARGUMENT;
  std::size_t n = 0;
  const qcdos::Status s = a->write_packet(buffer, capacity, n);
  if (s == qcdos::Status::ok) *written = n;
  return c(s);
}

qcdos_status qcdos_agent_receive_packet(qcdos_agent* agent, const uint8_t* data, size_t length) {
  Agent* a = agent_of(agent);
  return a == nullptr ? QCDOS_NOT_CONFIGURED : c(a->receive_packet(data, length));
}

qcdos_status qcdos_agent_finish(qcdos_agent* agent, float* u_out) {
  Agent* a = agent_of(agent);
  if (a == nullptr) return QCDOS_NOT_CONFIGURED;
  if (u_out == nullptr) return QCDOS_INVALID_ARGUMENT;
  Agent::Input u;
  const qcdos::Status s = a->finish(u);
  if (s == qcdos::Status::ok || s == qcdos::Status::jammed || s == qcdos::Status::partial_delivery)
    for (Eigen::Index i = 0; i < u.size(); ++i) u_out[i] = u(i);
  return c(s);
}

float qcdos_agent_theta(const qcdos_agent* agent) {
  const Agent* a = agent_of(agent);
  return a == nullptr ? 0.0f : a->theta();
}
uint32_t qcdos_agent_step(const qcdos_agent* agent) {
  const Agent* a = agent_of(agent);
  return a == nullptr ? 0u : a->step();
}
void qcdos_agent_estimate(const qcdos_agent* agent, float* xhat_out) {
  const Agent* a = agent_of(agent);
  if (a == nullptr || xhat_out == nullptr) return;
  for (Eigen::Index i = 0; i < a->estimate().size(); ++i) xhat_out[i] = a->estimate()(i);
}
uint32_t qcdos_agent_overflow_count(const qcdos_agent* agent) {
  const Agent* a = agent_of(agent);
  return a == nullptr ? 0u : a->overflow_count();
}
uint32_t qcdos_agent_rejected_count(const qcdos_agent* agent) {
  const Agent* a = agent_of(agent);
  return a == nullptr ? 0u : a->rejected_count();
}
size_t qcdos_agent_packet_size(const qcdos_agent* agent) {
  const Agent* a = agent_of(agent);
  return a == nullptr ? 0u : qcdos::packet_size(QCDOS_C_STATE_SIZE, a->model().quantizer().R());
}

}  // extern "C"
