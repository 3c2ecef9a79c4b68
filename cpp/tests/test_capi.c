/* The C API (generated qcdos_agent_c.h, cpp/capi/qcdos_c_api.h.in), from C:
 * storage that was never initialised (zeroed static objects, garbage, a byte
 * copy at another address) answers QCDOS_NOT_CONFIGURED on every call that
 * returns a status and neutral values from the getters; init with a wrong size
 * is refused; an initialised but unconfigured agent refuses too; a failed model
 * configuration keeps the previous one; a configured agent runs an instant. */
#include <stdint.h>
#include <stdio.h>
#include <string.h>

#include "qcdos_agent_c.h"

static int failures = 0;
#define CHECK(cond)                                                     \
  do {                                                                  \
    if (!(cond)) {                                                      \
      fprintf(stderr, "%s:%d: CHECK failed: %s\n", __FILE__, __LINE__, #cond); \
      ++failures;                                                       \
    }                                                                   \
  } while (0)

static qcdos_model model;  /* static: zero-initialised, never configured */
static qcdos_agent agent;

/* The paper's general example (row-major), float. */
static const float A[4] = {1.1162f, 0.1109f, 0.2218f, 1.1162f}, B[4] = {0.1052f, 0.0053f, 0.0f, 0.1052f};
static const float C[2] = {1.0f, 2.0f}, F[2] = {0.2757f, 0.2134f}, K[4] = {4.2f, 0.0f, 0.0f, 4.2f};

/* Two agents in the compact profile (configuration id 3): the packet b -> a of
 * instant 2 is lost. Detected at instant 3 (both copies fail verification,
 * each makes its own refresh due), requests and refreshes at 4 (22 bytes:
 * float body), b adopts a's larger θ at 4 (a was jammed at 2) and announces it
 * with a refresh at 5; the requests heard at 4 ask for nothing more (both
 * packets of 4 were refreshes). From 5 on both slots are live, every copy
 * equal and both θ equal. */
static void recovery(void) {
  static qcdos_model m;
  static qcdos_agent ab[2];
  const uint16_t nb[2][1] = {{1}, {0}};
  const float one[1] = {1.0f};
  float yv[2][1] = {{0.5f}, {-0.5f}}, uv[2][QCDOS_C_INPUT_SIZE];
  uint8_t bytes[2][QCDOS_C_MAX_PACKET_BYTES];
  size_t len[2] = {0, 0};
  CHECK(qcdos_model_init(&m, sizeof m) == QCDOS_OK);
  CHECK(qcdos_model_configure(&m, A, B, C, F, K, QCDOS_OBSERVER_LUENBERGER, 0.85f, 1.4f, 2.0f, 0.5f, 5) == QCDOS_OK);
  for (int i = 0; i < 2; ++i) {
    CHECK(qcdos_agent_init(&ab[i], sizeof ab[i]) == QCDOS_OK);
    CHECK(qcdos_agent_configure_format(&ab[i], &m, (uint16_t)i, nb[i], one, 1, QCDOS_PROFILE_COMPACT, 16) ==
          QCDOS_INVALID_ARGUMENT); /* a 4-bit configuration id */
    CHECK(qcdos_agent_configure_format(&ab[i], &m, (uint16_t)i, nb[i], one, 1, QCDOS_PROFILE_COMPACT, 3) == QCDOS_OK);
    CHECK(qcdos_agent_packet_size(&ab[i]) == 8u);
    CHECK(qcdos_agent_start(&ab[i], yv[i]) == QCDOS_OK);
  }
  for (uint32_t k = 1; k <= 12; ++k) {
    qcdos_status r[2];
    for (int i = 0; i < 2; ++i) {
      CHECK(qcdos_agent_measure(&ab[i], yv[i]) == QCDOS_OK);
      CHECK(!qcdos_status_is_error(qcdos_agent_prepare(&ab[i])));
      CHECK(qcdos_agent_write_packet(&ab[i], bytes[i], sizeof bytes[i], &len[i]) == QCDOS_OK);
      CHECK(len[i] == qcdos_agent_packet_size(&ab[i]));
    }
    /* refreshes after the failed verifications of 3 and b's adoption at 4 */
    CHECK(qcdos_agent_sending_refresh(&ab[0]) == (k == 4) && qcdos_agent_sending_refresh(&ab[1]) == (k == 4 || k == 5));
    CHECK(qcdos_agent_request(&ab[0]) == (k == 4) && qcdos_agent_request(&ab[1]) == (k == 4));
    if (k == 4) CHECK(len[0] == 22u && len[1] == 22u);
    r[0] = k == 2 ? QCDOS_OK : qcdos_agent_receive_packet(&ab[0], bytes[1], len[1]);
    r[1] = qcdos_agent_receive_packet(&ab[1], bytes[0], len[0]);
    if (k == 3) CHECK(r[0] == QCDOS_PACKET_SYNC_MISMATCH && r[1] == QCDOS_PACKET_SYNC_MISMATCH);
    else CHECK(r[0] == QCDOS_OK && r[1] == QCDOS_OK);
    for (int i = 0; i < 2; ++i) {
      const qcdos_status f = qcdos_agent_finish(&ab[i], uv[i]);
      if (k == 2) CHECK(f == (i == 0 ? QCDOS_JAMMED : QCDOS_OK));
      else if (k == 3) CHECK(f == QCDOS_PARTIAL_DELIVERY && qcdos_agent_slot_state(&ab[i], 0) == QCDOS_SLOT_IS_STALE);
      else CHECK(f == QCDOS_OK && qcdos_agent_slot_state(&ab[i], 0) == QCDOS_SLOT_LIVE);
    }
    if (k >= 4) CHECK(qcdos_agent_theta(&ab[0]) == qcdos_agent_theta(&ab[1]));
  }
  CHECK(qcdos_agent_epoch(&ab[0]) == 0u && qcdos_agent_epoch(&ab[1]) == 1u && qcdos_agent_adoption_count(&ab[1]) == 1u);
  CHECK(qcdos_agent_refresh_sent_count(&ab[0]) == 1u && qcdos_agent_refresh_sent_count(&ab[1]) == 2u);
  CHECK(qcdos_agent_refresh_received_count(&ab[0]) == 2u && qcdos_agent_refresh_received_count(&ab[1]) == 1u);
  CHECK(qcdos_agent_sync_mismatch_count(&ab[0]) == 1u && qcdos_agent_last_success(&ab[0]) == 12u);
  CHECK(qcdos_agent_not_live_count(&ab[0]) == 0u && qcdos_agent_slot_state(&ab[0], 5) == QCDOS_SLOT_IS_STALE);
}

int main(void) {
  float y[QCDOS_C_OUTPUT_SIZE] = {0.5f};
  float u[QCDOS_C_INPUT_SIZE] = {7.0f, 7.0f};
  float xhat[QCDOS_C_STATE_SIZE] = {7.0f, 7.0f};
  uint8_t packet[QCDOS_C_MAX_PACKET_BYTES];
  size_t written = 99;
  const uint16_t neighbours[1] = {1};
  const float weights[1] = {1.0f};

  /* Never configured: every status call refuses, the getters are neutral. */
  CHECK(qcdos_agent_start(&agent, y) == QCDOS_NOT_CONFIGURED);
  CHECK(qcdos_agent_measure(&agent, y) == QCDOS_NOT_CONFIGURED);
  CHECK(qcdos_agent_prepare(&agent) == QCDOS_NOT_CONFIGURED);
  CHECK(qcdos_agent_write_packet(&agent, packet, sizeof packet, &written) == QCDOS_NOT_CONFIGURED);
  CHECK(written == 99);
  CHECK(qcdos_agent_receive_packet(&agent, packet, 11) == QCDOS_NOT_CONFIGURED);
  CHECK(qcdos_agent_finish(&agent, u) == QCDOS_NOT_CONFIGURED);
  CHECK(u[0] == 7.0f && u[1] == 7.0f);
  CHECK(qcdos_agent_theta(&agent) == 0.0f && qcdos_agent_step(&agent) == 0u);
  CHECK(qcdos_agent_overflow_count(&agent) == 0u && qcdos_agent_rejected_count(&agent) == 0u);
  CHECK(qcdos_agent_packet_size(&agent) == 0u);
  qcdos_agent_estimate(&agent, xhat);
  CHECK(xhat[0] == 7.0f && xhat[1] == 7.0f);

  /* Neither zeroed nor never-initialised storage is taken for a live object. */
  CHECK(qcdos_model_configure(&model, A, B, C, F, K, QCDOS_OBSERVER_LUENBERGER, 0.85f, 1.4f, 2.0f, 0.5f, 5) ==
        QCDOS_NOT_CONFIGURED);
  CHECK(qcdos_agent_configure(&agent, &model, 0, neighbours, weights, 1) == QCDOS_NOT_CONFIGURED);
  /* Garbage (seeded xorshift bytes, 2000 patterns, and every constant byte):
   * no call accepts it. */
  {
    uint32_t x = 20261217u;
    int pattern;
    for (pattern = 0; pattern < 2000 + 256; ++pattern) {
      size_t i;
      qcdos_agent junk;
      for (i = 0; i < sizeof junk.storage; ++i) {
        x ^= x << 13;
        x ^= x >> 17;
        x ^= x << 5;
        junk.storage[i] = pattern < 2000 ? (unsigned char)(x & 0xFFu) : (unsigned char)(pattern - 2000);
      }
      CHECK(qcdos_agent_start(&junk, y) == QCDOS_NOT_CONFIGURED);
      CHECK(qcdos_agent_prepare(&junk) == QCDOS_NOT_CONFIGURED);
      CHECK(qcdos_agent_receive_packet(&junk, packet, 11) == QCDOS_NOT_CONFIGURED);
      CHECK(qcdos_agent_step(&junk) == 0u);
    }
  }

  /* init: NULL and a size from another header are refused. */
  CHECK(qcdos_model_init(NULL, sizeof model) == QCDOS_INVALID_ARGUMENT);
  CHECK(qcdos_model_init(&model, sizeof model - 1) == QCDOS_DIMENSION_MISMATCH);
  CHECK(qcdos_agent_init(&agent, sizeof agent + 16) == QCDOS_DIMENSION_MISMATCH);
  CHECK(qcdos_agent_start(&agent, y) == QCDOS_NOT_CONFIGURED);
  CHECK(qcdos_model_init(&model, sizeof model) == QCDOS_OK);
  CHECK(qcdos_agent_init(&agent, sizeof agent) == QCDOS_OK);
  /* Initialised but not configured: still refused, getters still neutral. */
  CHECK(qcdos_agent_start(&agent, y) == QCDOS_NOT_CONFIGURED);
  CHECK(qcdos_agent_prepare(&agent) == QCDOS_NOT_CONFIGURED);
  CHECK(qcdos_agent_finish(&agent, u) == QCDOS_NOT_CONFIGURED);
  CHECK(u[0] == 7.0f && u[1] == 7.0f);
  CHECK(qcdos_agent_packet_size(&agent) == 0u && qcdos_agent_theta(&agent) == 0.0f);
  /* A model initialised but never configured is refused, and the agent stays unconfigured. */
  CHECK(qcdos_agent_configure(&agent, &model, 0, neighbours, weights, 1) == QCDOS_NOT_CONFIGURED);
  CHECK(qcdos_agent_start(&agent, y) == QCDOS_NOT_CONFIGURED);

  /* A refused model configuration (gamma1 >= 1) leaves it unconfigured too… */
  CHECK(qcdos_model_configure(&model, A, B, C, F, K, QCDOS_OBSERVER_LUENBERGER, 1.5f, 1.4f, 2.0f, 0.5f, 5) ==
        QCDOS_INVALID_ARGUMENT);
  CHECK(qcdos_agent_configure(&agent, &model, 0, neighbours, weights, 1) == QCDOS_NOT_CONFIGURED);
  /* …and, once configured, keeps the configuration it had when a new one is
   * refused (here with other θ0 and γ as well as a bad γ1 or R, so that a
   * partial overwrite would show in θ below). */
  CHECK(qcdos_model_configure(&model, A, B, C, F, K, QCDOS_OBSERVER_LUENBERGER, 0.85f, 1.4f, 2.0f, 0.5f, 5) ==
        QCDOS_OK);
  CHECK(qcdos_model_configure(&model, A, B, C, F, K, QCDOS_OBSERVER_LUENBERGER, 0.5f, 3.0f, 9.0f, 0.25f, 0) ==
        QCDOS_INVALID_ARGUMENT);
  CHECK(qcdos_model_configure(&model, A, B, C, F, K, QCDOS_OBSERVER_LUENBERGER, 1.5f, 3.0f, 9.0f, 0.25f, 7) ==
        QCDOS_INVALID_ARGUMENT);

  /* Configured: one instant. θ(0) = θ0 = 2; the packet for n = 2, R = 5 is 18 bytes (full profile). */
  CHECK(qcdos_agent_configure(&agent, &model, 0, neighbours, weights, 1) == QCDOS_OK);
  CHECK(qcdos_agent_packet_size(&agent) == 18u);
  CHECK(qcdos_agent_start(&agent, y) == QCDOS_OK);
  CHECK(qcdos_agent_theta(&agent) == 2.0f);
  CHECK(qcdos_agent_measure(&agent, y) == QCDOS_OK);
  CHECK(!qcdos_status_is_error(qcdos_agent_prepare(&agent)));
  CHECK(qcdos_agent_step(&agent) == 1u);
  CHECK(qcdos_agent_write_packet(&agent, packet, sizeof packet, &written) == QCDOS_OK);
  CHECK(written == 18u);
  /* No packet from the neighbour: a jammed instant, u = 0, θ zooms out by γ2. */
  CHECK(qcdos_agent_finish(&agent, u) == QCDOS_JAMMED);
  CHECK(u[0] == 0.0f && u[1] == 0.0f);
  CHECK(qcdos_agent_theta(&agent) == 2.0f * 1.4f);
  /* Its own packet is not from a neighbour: refused and counted. */
  CHECK(qcdos_agent_measure(&agent, y) == QCDOS_OK);
  CHECK(!qcdos_status_is_error(qcdos_agent_prepare(&agent)));
  CHECK(qcdos_agent_write_packet(&agent, packet, sizeof packet, &written) == QCDOS_OK);
  CHECK(qcdos_agent_receive_packet(&agent, packet, written) == QCDOS_PACKET_UNKNOWN_SENDER);
  CHECK(qcdos_agent_rejected_count(&agent) == 1u);

  /* A byte copy of the live agent at another address is not live (the tag
   * depends on the address): objects must stay where init put them. */
  {
    qcdos_agent moved;
    memcpy(&moved, &agent, sizeof moved);
    CHECK(qcdos_agent_step(&moved) == 0u);
    CHECK(qcdos_agent_finish(&moved, u) == QCDOS_NOT_CONFIGURED);
  }
  /* Re-init resets the agent to unconfigured. */
  CHECK(qcdos_agent_init(&agent, sizeof agent) == QCDOS_OK);
  CHECK(qcdos_agent_step(&agent) == 0u && qcdos_agent_rejected_count(&agent) == 0u);
  CHECK(qcdos_agent_prepare(&agent) == QCDOS_NOT_CONFIGURED);
  CHECK(strcmp(qcdos_status_string(QCDOS_NOT_CONFIGURED), "not_configured") == 0);
  CHECK(strcmp(qcdos_status_string(QCDOS_PACKET_CONFIG_MISMATCH), "packet_config_mismatch") == 0);
  CHECK(strcmp(qcdos_status_string(QCDOS_SLOT_STALE), "slot_stale") == 0);
  CHECK(!qcdos_status_is_error(QCDOS_SLOT_STALE) && !qcdos_status_is_error(QCDOS_PACKET_SYNC_MISMATCH));
  CHECK(qcdos_status_is_error(QCDOS_PACKET_RANGE_MISMATCH));

  recovery();
  if (failures == 0) printf("all checks passed\n");
  return failures == 0 ? 0 : 1;
}
