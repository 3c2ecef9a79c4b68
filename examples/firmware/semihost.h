/* Minimal Arm semihosting (bkpt 0xAB on M-profile): console output and exit
 * with a status. Only works under a debugger or QEMU with
 * -semihosting-config enable=on; on a real board without a probe, replace
 * these with a UART driver (docs/embedded.md). */
#ifndef QCDOS_FW_SEMIHOST_H
#define QCDOS_FW_SEMIHOST_H

#include <stdint.h>

#ifdef __cplusplus
extern "C" {
#endif

/* Writes a NUL-terminated string to the host console (SYS_WRITE0). */
void fw_puts(const char* s);
void fw_put_u32(uint32_t v);        /* decimal */
void fw_put_hex8(uint8_t v);        /* two hex digits */
void fw_put_hex32(uint32_t v);      /* eight hex digits */
void fw_put_float(float f);         /* sign, integer part and 6 decimals (or "inf"/"nan") */
/* SYS_EXIT_EXTENDED (0x20) with ADP_Stopped_ApplicationExit: the host
 * process (QEMU) exits with `code`. Never returns. */
void fw_exit(int code) __attribute__((noreturn));

#ifdef __cplusplus
}
#endif

#endif
