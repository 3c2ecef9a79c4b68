#include "semihost.h"

enum {
  SYS_WRITE0 = 0x04,
  SYS_EXIT_EXTENDED = 0x20,
  ADP_Stopped_ApplicationExit = 0x20026
};

static inline uint32_t semihost_call(uint32_t op, const void* arg) {
  register uint32_t r0 __asm__("r0") = op;
  register const void* r1 __asm__("r1") = arg;
  __asm__ volatile("bkpt 0xab" : "+r"(r0) : "r"(r1) : "memory");
  return r0;
}

void fw_puts(const char* s) { (void)semihost_call(SYS_WRITE0, s); }

void fw_put_u32(uint32_t v) {
  char buf[11];
  int i = 10;
  buf[i] = '\0';
  do {
    buf[--i] = (char)('0' + v % 10u);
    v /= 10u;
  } while (v != 0u);
  fw_puts(buf + i);
}

static const char kHex[] = "0123456789abcdef";

void fw_put_hex8(uint8_t v) {
  char buf[3] = {kHex[v >> 4], kHex[v & 0xFu], '\0'};
  fw_puts(buf);
}

void fw_put_hex32(uint32_t v) {
  char buf[9];
  for (int i = 0; i < 8; ++i) buf[i] = kHex[(v >> (28 - 4 * i)) & 0xFu];
  buf[8] = '\0';
  fw_puts(buf);
}

void fw_put_float(float f) {
  if (f != f) {
    fw_puts("nan");
    return;
  }
  if (f < 0.0f) {
    fw_puts("-");
    f = -f;
  }
  if (f > 4.0e9f) {
    fw_puts("inf");
    return;
  }
  uint32_t ip = (uint32_t)f;
  uint32_t frac = (uint32_t)((f - (float)ip) * 1000000.0f + 0.5f);
  if (frac >= 1000000u) {
    ++ip;
    frac -= 1000000u;
  }
  fw_put_u32(ip);
  char buf[8];
  buf[0] = '.';
  for (int i = 6; i >= 1; --i) {
    buf[i] = (char)('0' + frac % 10u);
    frac /= 10u;
  }
  buf[7] = '\0';
  fw_puts(buf);
}

void fw_exit(int code) {
  const uint32_t block[2] = {ADP_Stopped_ApplicationExit, (uint32_t)code};
  (void)semihost_call(SYS_EXIT_EXTENDED, block);
  for (;;) __asm__ volatile("wfi");
}
