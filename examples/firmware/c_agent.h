/* The C-written agent of the self-test (c_agent.c), callable from C++. */
#ifndef QCDOS_FW_C_AGENT_H
#define QCDOS_FW_C_AGENT_H

#include <stddef.h>
#include <stdint.h>

#include "qcdos_agent_c.h"

#ifdef __cplusplus
extern "C" {
#endif

/* Configures the model and the agent from scenario_params.h and starts it with y(0). */
qcdos_status fw_c_agent_init(uint16_t id, const uint16_t* neighbour_ids, const float* weights, size_t count,
                             const float* y0);
/* measure(y) → prepare → write_packet; *prepare_status gets prepare's outcome (ok / quantizer_overflow). */
qcdos_status fw_c_agent_send(const float* y, uint8_t* packet, size_t capacity, size_t* written,
                             qcdos_status* prepare_status);
qcdos_status fw_c_agent_receive(const uint8_t* packet, size_t length);
qcdos_status fw_c_agent_finish(float* u);
float fw_c_agent_theta(void);
void fw_c_agent_estimate(float* xhat);
uint32_t fw_c_agent_overflow_count(void);

#ifdef __cplusplus
}
#endif

#endif
