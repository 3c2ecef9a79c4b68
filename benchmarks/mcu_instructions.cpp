// Instructions per agent step on the Cortex-M4F (QEMU mps2-an386), built and
// run by benchmarks/mcu_instructions.py; the method is in docs/embedded.md.
//
// Five qcdos::Agent<float, 2, 2, 1, 4> agents on a ring where each is linked to
// the two nearest on either side (on five nodes that is the complete graph K5):
// every agent has 4 neighbours, MaxNeighbours, so the measured agent exercises
// the full slot loop. The model, DoS mask and packet format are the self-test's
// (examples/firmware/scenario_params.h); a few single packet losses outside
// the DoS start the loss-recovery protocol, so that refresh packets are sent
// and received. The scenario is run several times, each from start(): 4, or
// the last number on the semihosting command line.
//
// Agent 0's calls of each instant are bracketed by calls of
// qcdos_icount_stamp(), 8 per instant:
//   stamp 0, stamp 1                 an empty bracket: the stamps' own cost
//   measure, stamp 2, prepare, stamp 3, write_packet, stamp 4
//   (the other agents' work: not measured)
//   stamp 5, receive_packet × delivered packets, stamp 6, finish, stamp 7
// The stamp returns SysTick's current value; under `-icount shift=0` SysTick
// (processor clock, 25 MHz) advances once per 40 instructions. The same stamps'
// entries, counted in a one-instruction-per-block `-d exec` log, give exact
// counts. Each agent call sits in its own noinline function so that the
// compiler cannot move work across a stamp: a bracket holds the call, its
// argument set-up and nothing of the neighbouring calls.
//
// Output (semihosting, one line each):
//   CAL <ticks> <instructions>                 a loop of known length (SysTick's rate)
//   I <run> <k> <jammed> <own refresh> <refreshes received> <delivered> <outcome> <7 tick differences>
//   END <overflows> <refreshes sent> <refreshes received>
// Exit status: 0, or 3 when a call returned an error.
#include <cstddef>
#include <cstdint>
#include <cstring>

#include <Eigen/Core>

#include "qcdos/agent.hpp"
#include "qcdos/agent_model.hpp"
#include "qcdos/linear_plant.hpp"
#include "qcdos/packet.hpp"
#include "qcdos/status.hpp"

#include "scenario_params.h"
#include "semihost.h"

namespace {

using Model = qcdos::AgentModel<float, FW_N, FW_W, FW_V>;
using Agent = qcdos::Agent<float, FW_N, FW_W, FW_V, 4>;
using Plant = qcdos::LinearPlant<float, FW_N, FW_W, FW_V>;
using qcdos::Status;

constexpr int kAgents = 5;
constexpr int kDegree = 4;
constexpr int kMeasured = 0;
// Repetitions of the whole scenario, unless the command line (semihosting)
// gives another number: the exact count needs one (every run executes the
// same instructions), the SysTick reading gains from more, as the brackets
// fall on other phases of the 40-instruction tick.
constexpr std::uint32_t kDefaultRuns = 4;
constexpr int kStamps = 8;
// Laplacian eigenvalues 5·a = 2.5: between the star's 1 and 4, for
// which the self-test's K was designed, so the loop converges without
// quantizer overflow.
constexpr float kWeight = 0.5f;

constexpr qcdos::PacketFormat kFormat{FW_COMPACT_PROFILE ? qcdos::PacketProfile::compact : qcdos::PacketProfile::full,
                                      FW_CONFIG_ID};
constexpr std::size_t kPacketBytes = qcdos::packet_size(FW_N, FW_R, kFormat.profile);
constexpr std::size_t kRefreshBytes = qcdos::packet_size(FW_N, FW_R, kFormat.profile, true, sizeof(float));

// Lost packets (k, sender, receiver) outside the DoS: one to the measured
// agent, one from it, one between two others (the measured agent hears the
// others' request flags and sends a refresh).
constexpr std::uint32_t kDrops[][3] = {{12, 1, 0}, {41, 0, 2}, {57, 3, 4}, {85, 4, 0}};

bool jammed(std::uint32_t k) {
  static const std::uint32_t ranges[FW_DOS_RANGE_COUNT][2] = FW_DOS_RANGES;
  for (const auto& r : ranges)
    if (k >= r[0] && k <= r[1]) return true;
  return false;
}

bool dropped(std::uint32_t k, int sender, int receiver) {
  for (const auto& d : kDrops)
    if (d[0] == k && d[1] == static_cast<std::uint32_t>(sender) && d[2] == static_cast<std::uint32_t>(receiver))
      return true;
  return false;
}

// Neighbours of i: i±1, i±2 (mod 5), in that order.
void neighbours_of(int i, std::uint16_t* ids) {
  const int offsets[kDegree] = {1, kAgents - 1, 2, kAgents - 2};
  for (int a = 0; a < kDegree; ++a) ids[a] = static_cast<std::uint16_t>((i + offsets[a]) % kAgents);
}

// SysTick (Armv7-M system timer), counting down from its reload value.
volatile std::uint32_t& syst_csr = *reinterpret_cast<volatile std::uint32_t*>(0xE000E010u);
volatile std::uint32_t& syst_rvr = *reinterpret_cast<volatile std::uint32_t*>(0xE000E014u);
volatile std::uint32_t& syst_cvr = *reinterpret_cast<volatile std::uint32_t*>(0xE000E018u);
constexpr std::uint32_t kSysTickMask = 0xFFFFFFu;

// The last number on the semihosting command line (SYS_GET_CMDLINE, QEMU's
// -semihosting-config arg=…), or `fallback`. semihost.c has no such call and
// only this program needs one.
std::uint32_t cmdline_number(std::uint32_t fallback) {
  static char line[64];
  struct {
    char* buffer;
    std::uint32_t length;
  } block = {line, sizeof line};
  register std::uint32_t r0 __asm__("r0") = 0x15u;  // SYS_GET_CMDLINE
  register void* r1 __asm__("r1") = &block;
  __asm__ volatile("bkpt 0xab" : "+r"(r0) : "r"(r1) : "memory");
  if (r0 != 0) return fallback;
  std::uint32_t value = fallback, number = 0;
  bool digits_only = true;  // the current word so far
  for (std::uint32_t c = 0; c <= block.length && c < sizeof line; ++c) {
    const char ch = c < block.length ? line[c] : ' ';
    if (ch >= '0' && ch <= '9') {
      number = number * 10u + static_cast<std::uint32_t>(ch - '0');
    } else if (ch == ' ' || ch == '\0') {
      if (digits_only && c > 0 && line[c - 1] >= '0' && line[c - 1] <= '9') value = number;
      number = 0;
      digits_only = true;
      if (ch == '\0') break;
    } else {
      digits_only = false;
    }
  }
  return value;
}

std::uint32_t ticks_between(std::uint32_t earlier, std::uint32_t later) { return (earlier - later) & kSysTickMask; }

struct Inbox {
  const std::uint8_t* data[kDegree];
  std::size_t length[kDegree];
  int count;
};

}  // namespace

// extern "C" and kept: the script finds the stamp's address by this name.
extern "C" __attribute__((noinline, used)) std::uint32_t qcdos_icount_stamp() { return syst_cvr; }

// A loop of 2 × kCalLoops instructions (subs + bne per turn; the call and the
// counter's set-up add a handful): SysTick's rate in instructions, measured
// rather than assumed.
constexpr std::uint32_t kCalLoops = 100000;
extern "C" __attribute__((noinline, used)) void qcdos_icount_calibration_loop() {
  std::uint32_t n = kCalLoops;
  __asm__ volatile(
      "1: subs %0, %0, #1\n\t"
      "bne 1b"
      : "+r"(n)
      :
      : "cc");
}

// Sets the phase of the 40-instruction tick at which the next bracket starts:
// waits for SysTick's next edge (a poll loop of 3 instructions), then runs
// 3 × turns instructions. Successive instants are alike, and the instructions
// between them often close to a multiple of 40: without this, the brackets of
// many instants would start at the same phase and their ±1-tick errors would
// not average out. 3 is prime to 40, so 40 successive turn counts give the 40
// phases once each (to within the poll loop's 3 instructions). Outside every
// bracket.
extern "C" __attribute__((noinline, used)) void qcdos_icount_dither(std::uint32_t turns) {
  const std::uint32_t now = syst_cvr;
  while (syst_cvr == now) {
  }
  if (turns == 0) return;
  __asm__ volatile(
      "1: nop\n\t"
      "subs %0, %0, #1\n\t"
      "bne 1b"
      : "+r"(turns)
      :
      : "cc");
}

namespace {

__attribute__((noinline)) Status call_measure(Agent& a, const Agent::Output& y) { return a.measure(y); }
__attribute__((noinline)) Status call_prepare(Agent& a) { return a.prepare(); }
__attribute__((noinline)) Status call_write(const Agent& a, std::uint8_t* buffer, std::size_t capacity,
                                            std::size_t& written) {
  return a.write_packet(buffer, capacity, written);
}
// receive_packet for every delivered packet; returns false on a refusal.
__attribute__((noinline)) bool call_receive(Agent& a, const Inbox& in) {
  bool ok = true;
  for (int p = 0; p < in.count; ++p) ok = !qcdos::is_error(a.receive_packet(in.data[p], in.length[p])) && ok;
  return ok;
}
__attribute__((noinline)) Status call_finish(Agent& a, Agent::Input& u) { return a.finish(u); }

template <class M>
M row_major(const float* p) {
  M m;
  for (Eigen::Index r = 0; r < m.rows(); ++r)
    for (Eigen::Index c = 0; c < m.cols(); ++c) m(r, c) = p[r * m.cols() + c];
  return m;
}

Model model;
Agent agents[kAgents];
Plant plants[kAgents];
Agent::Input u[kAgents];
std::uint8_t channel[kAgents][kRefreshBytes];
std::size_t length[kAgents];

int fail(const char* what, std::uint32_t k, int agent, Status s) {
  fw_puts("FAIL ");
  fw_puts(what);
  fw_puts(" k=");
  fw_put_u32(k);
  fw_puts(" agent=");
  fw_put_u32(static_cast<std::uint32_t>(agent));
  fw_puts(": ");
  fw_puts(qcdos::to_string(s));
  fw_puts("\n");
  return 3;
}

void put_field(std::uint32_t v) {
  fw_puts(" ");
  fw_put_u32(v);
}

}  // namespace

int main() {
  // Processor clock, no interrupt: the counter only runs.
  syst_rvr = kSysTickMask;
  syst_cvr = 0;
  syst_csr = 0x5u;  // ENABLE | CLKSOURCE (processor clock)

  {
    const std::uint32_t t0 = qcdos_icount_stamp();
    const std::uint32_t t1 = qcdos_icount_stamp();
    qcdos_icount_calibration_loop();
    const std::uint32_t t2 = qcdos_icount_stamp();
    fw_puts("CAL");
    put_field(ticks_between(t1, t2) - ticks_between(t0, t1));
    put_field(2 * kCalLoops);
    fw_puts("\n");
  }

  const float A[] = FW_A_ROWMAJOR, B[] = FW_B_ROWMAJOR, C[] = FW_C_ROWMAJOR, F[] = FW_F_ROWMAJOR, K[] = FW_K_ROWMAJOR;
  Status s = model.configure(row_major<Model::StateMatrix>(A), row_major<Model::InputMatrix>(B),
                             row_major<Model::OutputMatrix>(C), row_major<Model::ObserverGain>(F),
                             row_major<Model::FeedbackGain>(K), qcdos::ObserverKind::luenberger, FW_GAMMA1, FW_GAMMA2,
                             FW_THETA0, FW_SIGMA, FW_R);
  if (s != Status::ok) return fail("model configure", 0, -1, s);
  // Zero-mean initial states, ‖x_i(0)‖∞ ≤ 1 as in the self-test.
  const float x0[kAgents][FW_N] = {{1.0f, -0.5f}, {-0.8f, 0.6f}, {0.3f, 0.9f}, {-0.5f, -1.0f}, {0.0f, 0.0f}};
  std::uint32_t overflows = 0;
  const std::uint32_t runs = cmdline_number(kDefaultRuns);

  for (std::uint32_t run = 0; run < runs; ++run) {
    for (int i = 0; i < kAgents; ++i) {
      std::uint16_t ids[kDegree];
      neighbours_of(i, ids);
      const float w[kDegree] = {kWeight, kWeight, kWeight, kWeight};
      s = plants[i].configure(model.A(), model.B(), model.C(), Plant::State(x0[i][0], x0[i][1]));
      if (s != Status::ok) return fail("plant configure", 0, i, s);
      s = agents[i].configure(&model, static_cast<std::uint16_t>(i), ids, w, kDegree, kFormat);
      if (s != Status::ok) return fail("agent configure", 0, i, s);
      s = agents[i].start(plants[i].output());
      if (s != Status::ok) return fail("start", 0, i, s);
      u[i].setZero();
    }

    for (std::uint32_t k = 1; k <= FW_STEPS; ++k) {
      const bool dos = jammed(k);
      std::uint32_t t[kStamps];
      bool own_refresh = false;
      // Agents 1..4 first, so that the measured agent's packets are all in
      // the channel when its receive phase starts; their order does not
      // change any agent's result (packets of instant k depend on k − 1 only).
      for (int i = kAgents - 1; i >= 0; --i) {
        plants[i].step(u[i]);
        const Plant::Output y = plants[i].output();
        Agent& a = agents[i];
        if (i == kMeasured) {
          // The same instant of successive runs gets phases 10 apart; the
          // instants of one run step through all 40.
          qcdos_icount_dither((7u * k + 10u * run) % 40u);
          // The statuses are checked after the last stamp of the send phase,
          // so that no check falls into the next call's bracket.
          t[0] = qcdos_icount_stamp();
          t[1] = qcdos_icount_stamp();
          const Status measured = call_measure(a, y);
          t[2] = qcdos_icount_stamp();
          const Status prepared = call_prepare(a);
          t[3] = qcdos_icount_stamp();
          const Status written = call_write(a, channel[i], sizeof channel[i], length[i]);
          t[4] = qcdos_icount_stamp();
          if (measured != Status::ok) return fail("measure", k, i, measured);
          if (qcdos::is_error(prepared)) return fail("prepare", k, i, prepared);
          if (prepared == Status::quantizer_overflow) ++overflows;
          if (written != Status::ok) return fail("write_packet", k, i, written);
          own_refresh = length[i] == kRefreshBytes;
        } else {
          if ((s = a.measure(y)) != Status::ok) return fail("measure", k, i, s);
          s = a.prepare();
          if (qcdos::is_error(s)) return fail("prepare", k, i, s);
          if (s == Status::quantizer_overflow) ++overflows;
          if ((s = a.write_packet(channel[i], sizeof channel[i], length[i])) != Status::ok)
            return fail("write_packet", k, i, s);
        }
      }
      // Channel: nothing during DoS, otherwise every packet but the lost ones.
      std::uint32_t refreshes_in = 0;
      Inbox inbox[kAgents];
      for (int i = 0; i < kAgents; ++i) {
        std::uint16_t ids[kDegree];
        neighbours_of(i, ids);
        inbox[i].count = 0;
        for (int a = 0; a < kDegree && !dos; ++a) {
          const int j = ids[a];
          if (dropped(k, j, i)) continue;
          Inbox& in = inbox[i];
          in.data[in.count] = channel[j];
          in.length[in.count] = length[j];
          ++in.count;
          if (i == kMeasured && length[j] == kRefreshBytes) ++refreshes_in;
        }
      }
      for (int i = kAgents - 1; i >= 1; --i)
        for (int p = 0; p < inbox[i].count; ++p) {
          s = agents[i].receive_packet(inbox[i].data[p], inbox[i].length[p]);
          if (qcdos::is_error(s)) return fail("receive_packet", k, i, s);
        }
      t[5] = qcdos_icount_stamp();
      const bool received = call_receive(agents[kMeasured], inbox[kMeasured]);
      t[6] = qcdos_icount_stamp();
      const Status outcome = call_finish(agents[kMeasured], u[kMeasured]);
      t[7] = qcdos_icount_stamp();
      if (!received) return fail("receive_packet", k, kMeasured, Status::invalid_argument);
      if (dos ? outcome != Status::jammed : qcdos::is_error(outcome)) return fail("finish", k, kMeasured, outcome);
      for (int i = 1; i < kAgents; ++i) {
        s = agents[i].finish(u[i]);
        if (dos ? s != Status::jammed : qcdos::is_error(s)) return fail("finish", k, i, s);
      }

      fw_puts("I");
      put_field(run);
      put_field(k);
      put_field(dos ? 1u : 0u);
      put_field(own_refresh ? 1u : 0u);
      put_field(refreshes_in);
      put_field(static_cast<std::uint32_t>(inbox[kMeasured].count));
      put_field(static_cast<std::uint32_t>(outcome));
      for (int b = 0; b + 1 < kStamps; ++b) put_field(ticks_between(t[b], t[b + 1]));
      fw_puts("\n");
    }
  }
  fw_puts("END");
  put_field(overflows);
  put_field(agents[kMeasured].refresh_sent_count());
  put_field(agents[kMeasured].refresh_received_count());
  fw_puts("\n");
  return 0;
}
