// Bare-metal self-test for the Cortex-M4F (QEMU mps2-an386): runs the paper's
// general example network (scenario.hpp, agent 3 through the C API from C)
// and checks every packet byte and every per-instant state digest against the
// host-generated golden vectors (golden_packets.h, built by host/gen_golden).
//
// Exit status (through semihosting, becomes QEMU's exit status):
//   0  all 4 agents × FW_STEPS packets byte-identical, digests identical
//   1  a packet byte differs from the host's (first mismatch printed)
//   2  packets identical but a state digest differs
//   3  the firmware refused a call (configure/prepare/receive/finish)
//   4  static constructors did not run (start-up code broken)
//   100+ fault / assert / abort (startup.c)
#include <cstdint>

#include "golden_packets.h"
#include "scenario.hpp"
#include "semihost.h"

static_assert(FW_GOLDEN_STEPS == FW_STEPS && FW_GOLDEN_AGENTS == FW_AGENTS &&
                  FW_GOLDEN_PACKET_BYTES == fw::kMaxPacketBytes,
              "golden_packets.h was generated for another scenario");

namespace {

enum Exit : int { kPass = 0, kPacketMismatch = 1, kDigestMismatch = 2, kFirmwareError = 3, kNoCtors = 4 };

// A global with a dynamic initialiser: proves __libc_init_array ran.
struct CtorProbe {
  volatile std::uint32_t value;
  CtorProbe() : value(0xC0FFEEu) {}
};
CtorProbe ctor_probe;

fw::Network net;  // ~2 KB of .bss (agents, plants, channel)

struct Checker {
  std::uint32_t first_digest_mismatch = 0;
  bool packet_mismatch = false;

  bool operator()(std::uint32_t k, const fw::InstantRecord& r) {
    for (int i = 0; i < FW_AGENTS; ++i)
      for (std::size_t b = 0; b < fw::kMaxPacketBytes; ++b)
        if (r.packets[i][b] != fw_golden_packets[k - 1][i][b] || r.length[i] != fw_golden_length[k - 1][i]) {
          report_packet(k, i, b, r.packets[i]);
          packet_mismatch = true;
          return false;  // stop at the first mismatch
        }
    for (int i = 0; i < FW_AGENTS; ++i)
      if (r.outcome[i] != fw_golden_outcome[k - 1][i]) {
        fw_puts("MISMATCH outcome k=");
        fw_put_u32(k);
        fw_puts("\n");
        packet_mismatch = true;
        return false;
      }
    if (r.digest != fw_golden_digest[k - 1] && first_digest_mismatch == 0) {
      first_digest_mismatch = k;
      fw_puts("MISMATCH state digest at k=");
      fw_put_u32(k);
      fw_puts(": mcu 0x");
      fw_put_hex32(r.digest);
      fw_puts(" host 0x");
      fw_put_hex32(fw_golden_digest[k - 1]);
      fw_puts("\n");
    }
    if (k % 10 == 0 || fw::jammed(k) != fw::jammed(k + 1)) {
      fw_puts("k=");
      fw_put_u32(k);
      fw_puts(fw::jammed(k) ? " jammed " : " ok     ");
      fw_puts("packets match\n");
    }
    return true;
  }

  static void report_packet(std::uint32_t k, int agent, std::size_t byte, const std::uint8_t* got) {
    fw_puts("MISMATCH packet k=");
    fw_put_u32(k);
    fw_puts(" agent=");
    fw_put_u32(static_cast<std::uint32_t>(agent));
    fw_puts(" byte=");
    fw_put_u32(static_cast<std::uint32_t>(byte));
    fw_puts("\n  mcu :");
    for (std::size_t b = 0; b < fw::kMaxPacketBytes; ++b) {
      fw_puts(" ");
      fw_put_hex8(got[b]);
    }
    fw_puts("\n  host:");
    for (std::size_t b = 0; b < fw::kMaxPacketBytes; ++b) {
      fw_puts(" ");
      fw_put_hex8(fw_golden_packets[k - 1][agent][b]);
    }
    fw_puts("\n");
  }
};

}  // namespace

int main() {
  fw_puts("qcdos firmware self-test: N=4 star, float32, ");
  fw_put_u32(FW_STEPS);
  fw_puts(" instants, packet ");
  fw_put_u32(static_cast<std::uint32_t>(fw::kPacketBytes));
  fw_puts(" bytes (refresh ");
  fw_put_u32(static_cast<std::uint32_t>(fw::kMaxPacketBytes));
  fw_puts("), ");
  fw_put_u32(FW_DROP_COUNT);
  fw_puts(" lost packets");
#if defined(QCDOS_FIRMWARE_PERTURB) && QCDOS_FIRMWARE_PERTURB
  fw_puts(", PERTURBED K(0,0)=4.21");
#endif
  fw_puts("\n");
  if (ctor_probe.value != 0xC0FFEEu) {
    fw_puts("FAIL: static constructors did not run\n");
    return kNoCtors;
  }
  Checker check;
  const fw::RunResult r = fw::run(net, /*c_agent3=*/true, check);
  if (check.packet_mismatch) {
    fw_puts("FAIL: packet stream differs from the host golden vectors\n");
    return kPacketMismatch;
  }
  if (r.error != fw::RunError::none) {
    fw_puts("FAIL: firmware error ");
    fw_put_u32(static_cast<std::uint32_t>(r.error));
    fw_puts(" at k=");
    fw_put_u32(r.step);
    fw_puts(" agent ");
    fw_put_u32(r.agent);
    fw_puts(": ");
    fw_puts(qcdos::to_string(r.status));
    fw_puts("\n");
    return kFirmwareError;
  }
  fw_puts("theta(end)=");
  fw_put_float(r.theta);
  fw_puts(" max|x_i-mean|=");
  fw_put_float(r.max_disagreement);
  fw_puts(" overflows=");
  fw_put_u32(r.overflows);
  fw_puts(" (host ");
  fw_put_u32(FW_GOLDEN_OVERFLOWS);
  fw_puts(")\n");
  if (check.first_digest_mismatch != 0) {
    fw_puts("FAIL: state digests differ (packets identical)\n");
    return kDigestMismatch;
  }
  fw_puts("PASS: ");
  fw_put_u32(FW_STEPS * FW_AGENTS);
  fw_puts(" packets (");
  fw_put_u32(FW_GOLDEN_TOTAL_BYTES);
  fw_puts(" bytes, ");
  fw_put_u32(FW_GOLDEN_REFRESHES);
  fw_puts(" refresh packets) and ");
  fw_put_u32(FW_STEPS);
  fw_puts(" state digests identical to the host\n");
  return kPass;
}
