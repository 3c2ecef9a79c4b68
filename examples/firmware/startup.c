/* Start-up code for the Cortex-M4F on QEMU's mps2-an386 (see mps2_an386.ld).
 *
 * Reset_Handler: FPU on (CPACR) → .data copy → .bss zero → static
 * constructors (__libc_init_array: .preinit_array, _init, .init_array) →
 * main() → semihosting exit with main's return value.
 * Porting to a real board: see docs/embedded.md. */
#include <errno.h>
#include <stddef.h>
#include <stdint.h>

#include "semihost.h"

extern uint32_t _sidata, _sdata, _edata, _sbss, _ebss, _estack;
extern int main(void);
extern void __libc_init_array(void);

/* Exit codes of faults (distinct from the self-test's 0..4). */
enum { FW_EXIT_FAULT = 100, FW_EXIT_ASSERT = 101, FW_EXIT_ABORT = 102 };

#define SCB_CPACR (*(volatile uint32_t*)0xE000ED88u)
#define SCB_HFSR (*(volatile uint32_t*)0xE000ED2Cu)
#define SCB_CFSR (*(volatile uint32_t*)0xE000ED28u)

/* Keep GCC from turning the copy loops into memcpy/memset calls (harmless
 * here, but the start-up code should not depend on the C library). */
__attribute__((noreturn, optimize("no-tree-loop-distribute-patterns"))) void Reset_Handler(void) {
  /* CP10 and CP11 full access: without it the first VFP instruction faults.
   * Nothing before this point may touch the FPU. */
  SCB_CPACR |= (0xFu << 20);
  __asm__ volatile("dsb\n\tisb" ::: "memory");

  const uint32_t* src = &_sidata;
  for (uint32_t* dst = &_sdata; dst < &_edata;) *dst++ = *src++;
  for (uint32_t* dst = &_sbss; dst < &_ebss;) *dst++ = 0u;

  __libc_init_array();
  fw_exit(main());
}

/* __libc_init_array calls _init; with -nostartfiles there is no crti.o. */
void _init(void) {}
void _fini(void) {}

static void fault(const char* what) {
  fw_puts("\nFAULT: ");
  fw_puts(what);
  fw_puts(" HFSR=0x");
  fw_put_hex32(SCB_HFSR);
  fw_puts(" CFSR=0x");
  fw_put_hex32(SCB_CFSR);
  fw_puts("\n");
  fw_exit(FW_EXIT_FAULT);
}

void NMI_Handler(void) { fault("NMI"); }
void HardFault_Handler(void) { fault("HardFault"); }
void MemManage_Handler(void) { fault("MemManage"); }
void BusFault_Handler(void) { fault("BusFault"); }
void UsageFault_Handler(void) { fault("UsageFault"); }
void Default_Handler(void) { fault("unexpected interrupt"); }

/* Eigen's asserts (kept on: EIGEN_NO_MALLOC reports through them) end here
 * instead of newlib's fprintf-based __assert_func. */
void __assert_func(const char* file, int line, const char* func, const char* expr) {
  fw_puts("\nASSERT: ");
  fw_puts(expr);
  fw_puts(" in ");
  fw_puts(func);
  fw_puts(" at ");
  fw_puts(file);
  fw_puts(":");
  fw_put_u32((uint32_t)line);
  fw_puts("\n");
  fw_exit(FW_EXIT_ASSERT);
}

/* No heap: any allocation attempt fails. The build also checks the ELF for
 * malloc (check_no_heap.cmake), so this is a second line of defence. */
void* _sbrk(ptrdiff_t increment) {
  (void)increment;
  errno = ENOMEM;
  return (void*)-1;
}
void abort(void) {
  fw_puts("\nabort()\n");
  fw_exit(FW_EXIT_ABORT);
}

typedef void (*vector_t)(void);

/* The 16 Cortex-M4 system exception vectors. External IRQs stay disabled
 * (NVIC reset state), so the table stops here; a real application appends
 * its device's IRQ vectors. */
__attribute__((section(".isr_vector"), used)) const vector_t fw_vector_table[16] = {
    (vector_t)(uintptr_t)&_estack, /* initial MSP */
    Reset_Handler,
    NMI_Handler,
    HardFault_Handler,
    MemManage_Handler,
    BusFault_Handler,
    UsageFault_Handler,
    0, 0, 0, 0,      /* reserved */
    Default_Handler, /* SVCall */
    Default_Handler, /* DebugMonitor */
    0,               /* reserved */
    Default_Handler, /* PendSV */
    Default_Handler, /* SysTick */
};
