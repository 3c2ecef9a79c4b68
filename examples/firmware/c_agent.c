/* Agent 3 of the self-test, written in C against the C API (qcdos_agent_c.h,
 * generated from cpp/capi/qcdos_c_api.h.in by cmake/QcdosCApi.cmake).
 * Compiled as C11 (arm-none-eabi-gcc for the MCU, cc for the host golden run).
 * The storage is static: no heap, no constructors. */
#include "c_agent.h"

#include "qcdos_agent_c.h"
#include "scenario_params.h"

static qcdos_model g_model;
static qcdos_agent g_agent;

qcdos_status fw_c_agent_init(uint16_t id, const uint16_t* neighbour_ids, const float* weights, size_t count,
                             const float* y0) {
  static const float A[FW_N * FW_N] = FW_A_ROWMAJOR;
  static const float B[FW_N * FW_W] = FW_B_ROWMAJOR;
  static const float C[FW_V * FW_N] = FW_C_ROWMAJOR;
  static const float F[FW_N * FW_V] = FW_F_ROWMAJOR;
  static const float K[FW_W * FW_N] = FW_K_ROWMAJOR;
  /* Once, before anything else: constructs both objects in their storage. */
  qcdos_status s = qcdos_model_init(&g_model, sizeof g_model);
  if (s != QCDOS_OK) return s;
  s = qcdos_agent_init(&g_agent, sizeof g_agent);
  if (s != QCDOS_OK) return s;
  s = qcdos_model_configure(&g_model, A, B, C, F, K, QCDOS_OBSERVER_LUENBERGER, FW_GAMMA1, FW_GAMMA2, FW_THETA0,
                            FW_SIGMA, FW_R);
  if (s != QCDOS_OK) return s;
  s = qcdos_agent_configure_format(&g_agent, &g_model, id, neighbour_ids, weights, count,
                                   FW_COMPACT_PROFILE ? QCDOS_PROFILE_COMPACT : QCDOS_PROFILE_FULL, FW_CONFIG_ID);
  if (s != QCDOS_OK) return s;
  return qcdos_agent_start(&g_agent, y0);
}

qcdos_status fw_c_agent_send(const float* y, uint8_t* packet, size_t capacity, size_t* written,
                             qcdos_status* prepare_status) {
  qcdos_status s = qcdos_agent_measure(&g_agent, y);
  if (s != QCDOS_OK) return s;
  *prepare_status = qcdos_agent_prepare(&g_agent);
  if (qcdos_status_is_error(*prepare_status)) return *prepare_status;
  return qcdos_agent_write_packet(&g_agent, packet, capacity, written);
}

qcdos_status fw_c_agent_receive(const uint8_t* packet, size_t length) {
  return qcdos_agent_receive_packet(&g_agent, packet, length);
}

qcdos_status fw_c_agent_finish(float* u) { return qcdos_agent_finish(&g_agent, u); }

float fw_c_agent_theta(void) { return qcdos_agent_theta(&g_agent); }

void fw_c_agent_estimate(float* xhat) { qcdos_agent_estimate(&g_agent, xhat); }

uint32_t fw_c_agent_overflow_count(void) { return qcdos_agent_overflow_count(&g_agent); }
