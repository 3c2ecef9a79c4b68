/* C API of the qcdos agent: plain C (C99 + C11 _Alignas, or C++), no heap.
 *
 * One instantiation of the C++ firmware is exported, the paper's general
 * example sizes:  n = 2 states, w = 2 inputs, v = 1 output, at most 4
 * neighbours, float32 scalars:  qcdos::Agent<float, 2, 2, 1, 4>.
 *
 * The caller owns the memory: `qcdos_model` and `qcdos_agent` are opaque,
 * fixed-size, suitably aligned byte buffers (static or on the stack). The C++
 * implementation (qcdos_agent_c.cpp) constructs the real objects inside them
 * with placement new and checks at compile time that they fit. Both objects are
 * trivially destructible, so there is no destroy call; the model must outlive
 * every agent configured with it and must not move after qcdos_agent_configure.
 *
 * Matrices are passed as float arrays in ROW-MAJOR order:
 *   A  n×n  = 4 floats  {a00, a01, a10, a11}
 *   B  n×w  = 4 floats  {b00, b01, b10, b11}
 *   C  v×n  = 2 floats  {c00, c01}
 *   F  n×v  = 2 floats  {f00, f10}
 *   K  w×n  = 4 floats  {k00, k01, k10, k11}
 *
 * One instant k is: measure → prepare → write_packet → receive_packet (0..N
 * times) → finish, exactly as qcdos::Agent (cpp/include/qcdos/agent.hpp).
 */
#ifndef QCDOS_AGENT_C_H
#define QCDOS_AGENT_C_H

#include <stddef.h>
#include <stdint.h>

#ifdef __cplusplus
extern "C" {
#define QCDOS_C_ALIGN(a) alignas(a)
#else
#define QCDOS_C_ALIGN(a) _Alignas(a)
#endif

#define QCDOS_C_STATE_SIZE 2
#define QCDOS_C_INPUT_SIZE 2
#define QCDOS_C_OUTPUT_SIZE 1
#define QCDOS_C_MAX_NEIGHBOURS 4

/* Storage sizes with headroom for host (x86_64, SSE) and Cortex-M layouts;
 * the C++ side static_asserts that the real objects fit. */
#define QCDOS_MODEL_STORAGE_BYTES 128
#define QCDOS_AGENT_STORAGE_BYTES 320
#define QCDOS_STORAGE_ALIGN 16

/* Largest packet for these sizes: packet_size(n, R) <= this for every R. */
#define QCDOS_C_MAX_PACKET_BYTES (8 + (QCDOS_C_STATE_SIZE * 24 + 7) / 8 + 2)

typedef struct qcdos_model {
  QCDOS_C_ALIGN(QCDOS_STORAGE_ALIGN) unsigned char storage[QCDOS_MODEL_STORAGE_BYTES];
} qcdos_model;

typedef struct qcdos_agent {
  QCDOS_C_ALIGN(QCDOS_STORAGE_ALIGN) unsigned char storage[QCDOS_AGENT_STORAGE_BYTES];
} qcdos_agent;

/* Same values and order as qcdos::Status (cpp/include/qcdos/status.hpp). */
typedef enum qcdos_status {
  QCDOS_OK = 0,
  QCDOS_JAMMED,
  QCDOS_PARTIAL_DELIVERY,
  QCDOS_QUANTIZER_OVERFLOW,
  QCDOS_ZOOM_GUARD,
  QCDOS_INVALID_ARGUMENT,
  QCDOS_DIMENSION_MISMATCH,
  QCDOS_TOO_MANY_NEIGHBOURS,
  QCDOS_NON_FINITE,
  QCDOS_WRONG_PHASE,
  QCDOS_NOT_CONFIGURED,
  QCDOS_PACKET_WRONG_LENGTH,
  QCDOS_PACKET_BAD_CRC,
  QCDOS_PACKET_UNKNOWN_VERSION,
  QCDOS_PACKET_INDEX_OUT_OF_RANGE,
  QCDOS_PACKET_BAD_PADDING,
  QCDOS_PACKET_UNKNOWN_SENDER,
  QCDOS_PACKET_STALE_STEP,
  QCDOS_PACKET_REPEATED,
  QCDOS_PACKET_SYNC_MISMATCH,
  QCDOS_BUFFER_TOO_SMALL
} qcdos_status;

/* Observer kind: Luenberger observer with gain F, or measured state (C = I, v = n). */
typedef enum qcdos_observer_kind { QCDOS_OBSERVER_LUENBERGER = 0, QCDOS_OBSERVER_MEASURED_STATE = 1 } qcdos_observer_kind;

/* Short name of a status ("ok", "jammed", …); never NULL. */
const char* qcdos_status_string(qcdos_status s);
/* Nonzero for the refusals (object unchanged), zero for ok and the informational outcomes. */
int qcdos_status_is_error(qcdos_status s);

/* Configures the shared model (all pointers non-NULL, row-major, see above).
 * On error the model is left unchanged. The last 4 bytes of the storage hold
 * a "configured" marker, so agents refuse (QCDOS_NOT_CONFIGURED) a model that
 * was never configured successfully (e.g. zero-initialised static storage). */
qcdos_status qcdos_model_configure(qcdos_model* model, const float* A, const float* B, const float* C,
                                   const float* F, const float* K, qcdos_observer_kind kind, float gamma1,
                                   float gamma2, float theta0, float sigma, int32_t R);

/* Constructs the agent in `agent` and binds it to `model` and its neighbours
 * (ids distinct, != id; weights a_ij > 0). Must be called first; calling it
 * again reconfigures. Every other agent call returns QCDOS_NOT_CONFIGURED (or
 * a neutral value) until it has succeeded once; as for the model, a marker in
 * the last 4 bytes of the storage records that. */
qcdos_status qcdos_agent_configure(qcdos_agent* agent, const qcdos_model* model, uint16_t id,
                                   const uint16_t* neighbour_ids, const float* weights, size_t count);
/* Instant 0 with y(0) (QCDOS_C_OUTPUT_SIZE floats). */
qcdos_status qcdos_agent_start(qcdos_agent* agent, const float* y0);
/* Reads y(k) (QCDOS_C_OUTPUT_SIZE floats). */
qcdos_status qcdos_agent_measure(qcdos_agent* agent, const float* y);
/* Observer + encoder for instant k. QCDOS_QUANTIZER_OVERFLOW still produces a packet. */
qcdos_status qcdos_agent_prepare(qcdos_agent* agent);
/* Serialises this instant's packet into buffer; *written receives its length. */
qcdos_status qcdos_agent_write_packet(const qcdos_agent* agent, uint8_t* buffer, size_t capacity, size_t* written);
/* Parses and admits one neighbour packet of this instant. */
qcdos_status qcdos_agent_receive_packet(qcdos_agent* agent, const uint8_t* data, size_t length);
/* Closes instant k: writes u(k) (QCDOS_C_INPUT_SIZE floats); returns ok / jammed / partial_delivery. */
qcdos_status qcdos_agent_finish(qcdos_agent* agent, float* u_out);

/* Observation. */
float qcdos_agent_theta(const qcdos_agent* agent);
uint32_t qcdos_agent_step(const qcdos_agent* agent);
/* Copies x̂(k) (QCDOS_C_STATE_SIZE floats). */
void qcdos_agent_estimate(const qcdos_agent* agent, float* xhat_out);
uint32_t qcdos_agent_overflow_count(const qcdos_agent* agent);
uint32_t qcdos_agent_rejected_count(const qcdos_agent* agent);
/* Packet length for this configuration (depends on R): 11 bytes for n = 2, R = 5. */
size_t qcdos_agent_packet_size(const qcdos_agent* agent);

#ifdef __cplusplus
}
#endif

#endif /* QCDOS_AGENT_C_H */
