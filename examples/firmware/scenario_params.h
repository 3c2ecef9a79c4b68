/* The self-test scenario: the paper's general example (Section IV) on one chip.
 * Plain C so that the C agent (c_agent.c) and the C++ driver read the same
 * numbers. Matrices are row-major (the C API's convention).
 *
 * Values not printed in the paper are chosen here and documented in
 * docs/embedded.md: θ0 = 2, σ = 0.5, R = 5 (the paper's range [−5, 5]), the
 * star graph (centre 0, weights 1), the initial states, the DoS mask and the
 * lost packets.
 */
#ifndef QCDOS_FW_SCENARIO_PARAMS_H
#define QCDOS_FW_SCENARIO_PARAMS_H

#define FW_AGENTS 4
#define FW_STEPS 100
#define FW_N 2
#define FW_W 2
#define FW_V 1

#define FW_A_ROWMAJOR { 1.1162f, 0.1109f, 0.2218f, 1.1162f }
#define FW_B_ROWMAJOR { 0.1052f, 0.0053f, 0.0f, 0.1052f }
#define FW_C_ROWMAJOR { 1.0f, 2.0f }
#define FW_F_ROWMAJOR { 0.2757f, 0.2134f }

/* QCDOS_FIRMWARE_PERTURB=1 changes one coefficient, K(0,0) = 4.2 → 4.21, on
 * the build that defines it (the MCU side of the mismatch test); the golden
 * vectors are always generated without it. */
#if defined(QCDOS_FIRMWARE_PERTURB) && QCDOS_FIRMWARE_PERTURB
#define FW_K00 4.21f
#else
#define FW_K00 4.2f
#endif
#define FW_K_ROWMAJOR { FW_K00, 0.0f, 0.0f, 4.2f }

#define FW_GAMMA1 0.85f
#define FW_GAMMA2 1.4f
#define FW_THETA0 2.0f
#define FW_SIGMA 0.5f
#define FW_R 5

/* Initial plant states x_i(0) (‖x_i(0)‖∞ ≤ C_x0 = 1), zero mean. */
#define FW_X0 { { 1.0f, -0.5f }, { -0.8f, 0.6f }, { 0.3f, 0.9f }, { -0.5f, -1.0f } }

/* DoS: the jammed instants k ∈ H (inclusive ranges), 19 of 100 instants,
 * i.e. |Ξ| = 1.9 s at Δ = 0.1 s as in the paper's example. */
#define FW_DOS_RANGES { { 5, 8 }, { 20, 22 }, { 33, 34 }, { 47, 50 }, { 62, 64 }, { 78, 80 } }
#define FW_DOS_RANGE_COUNT 6

/* Packet format version 2 (docs/recovery.md): the compact profile (8-byte
 * normal packets for n = 2, R = 5) with network configuration id 5. */
#define FW_COMPACT_PROFILE 1
#define FW_CONFIG_ID 5

/* Single lost packets outside the DoS, (k, sender, receiver): the recovery
 * protocol detects each at the next packet, refreshes and re-aligns θ; the
 * golden vectors carry the refresh packets byte for byte. Agent 3 is the C
 * agent: it loses one packet and one of its packets is lost. */
#define FW_DROPS { { 12, 1, 0 }, { 26, 0, 3 }, { 41, 3, 0 }, { 57, 0, 2 } }
#define FW_DROP_COUNT 4

#endif
