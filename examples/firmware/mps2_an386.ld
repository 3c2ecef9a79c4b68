/* Linker script for QEMU's mps2-an386 (Arm AN386: Cortex-M4F on MPS2).
 * Memory map (AN386 / QEMU hw/arm/mps2.c, same as AN385):
 *   0x00000000  4 MB  ZBT SSRAM1 — code; the vector table must be at 0 (VTOR reset value)
 *   0x20000000  4 MB  ZBT SSRAM2/3 — data, bss, stack
 * On the emulator both are RAM and QEMU's ELF loader writes .data's load
 * image (LMA in "FLASH") directly; the start-up code still copies it to its
 * VMA, as on a board with real flash. */
ENTRY(Reset_Handler)

MEMORY
{
  FLASH (rx)  : ORIGIN = 0x00000000, LENGTH = 4M
  RAM   (rwx) : ORIGIN = 0x20000000, LENGTH = 4M
}

_stack_size = 0x4000;   /* 16 KB main stack */
_estack = ORIGIN(RAM) + LENGTH(RAM);

SECTIONS
{
  .isr_vector : { KEEP(*(.isr_vector)) } > FLASH

  .text :
  {
    *(.text .text.*)
    *(.rodata .rodata.*)
    KEEP(*(.init))
    KEEP(*(.fini))
    . = ALIGN(4);
  } > FLASH

  /* Unwind tables from libgcc / newlib (even with -fno-exceptions). */
  .ARM.extab : { *(.ARM.extab* .gnu.linkonce.armextab.*) } > FLASH
  .ARM.exidx : { __exidx_start = .; *(.ARM.exidx* .gnu.linkonce.armexidx.*) __exidx_end = .; } > FLASH

  .preinit_array : {
    PROVIDE_HIDDEN(__preinit_array_start = .);
    KEEP(*(.preinit_array*))
    PROVIDE_HIDDEN(__preinit_array_end = .);
  } > FLASH
  .init_array : {
    PROVIDE_HIDDEN(__init_array_start = .);
    KEEP(*(SORT(.init_array.*)))
    KEEP(*(.init_array*))
    PROVIDE_HIDDEN(__init_array_end = .);
  } > FLASH
  .fini_array : {
    PROVIDE_HIDDEN(__fini_array_start = .);
    KEEP(*(SORT(.fini_array.*)))
    KEEP(*(.fini_array*))
    PROVIDE_HIDDEN(__fini_array_end = .);
  } > FLASH

  _sidata = LOADADDR(.data);
  .data : ALIGN(4)
  {
    _sdata = .;
    *(.data .data.*)
    . = ALIGN(4);
    _edata = .;
  } > RAM AT> FLASH

  .bss (NOLOAD) : ALIGN(4)
  {
    _sbss = .;
    *(.bss .bss.*)
    *(COMMON)
    . = ALIGN(4);
    _ebss = .;
  } > RAM

  /* No heap region: _sbrk always fails (startup.c). */
  PROVIDE(end = _ebss);
  ASSERT(_ebss + _stack_size <= _estack, "RAM overflow: .data + .bss + stack do not fit")

  /DISCARD/ : { *(.note.GNU-stack) }
}
