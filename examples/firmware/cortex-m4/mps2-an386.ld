/* Linker script for QEMU's mps2-an386 (Arm MPS2 with the AN386 FPGA image: Cortex-M4 with
 * FPU). QEMU maps, for AN385/AN386 (hw/arm/mps2.c):
 *   0x00000000 .. 0x003fffff  ZBT SSRAM1, 4 MiB (the low 16 KiB never remapped to block RAM:
 *                             QEMU behaves as if zbt_boot_ctrl = 0), mirrored at 0x00400000
 *   0x20000000 .. 0x203fffff  ZBT SSRAM2&3, 4 MiB, mirrored at 0x20400000
 *   0x21000000 .. 0x21ffffff  PSRAM, 16 MiB
 * The vector table is read from address 0 at reset (VTOR = 0). SSRAM1 plays the flash: code,
 * read-only data and the load image of .data; SSRAM2&3 is the RAM (.data, .bss, stack).
 * On a real drive only the two MEMORY lines change.
 */
MEMORY
{
  FLASH (rx)  : ORIGIN = 0x00000000, LENGTH = 4M
  RAM   (rwx) : ORIGIN = 0x20000000, LENGTH = 4M
}

ENTRY(Reset_Handler)

__stack_size = 16K;

SECTIONS
{
  .text :
  {
    KEEP(*(.vectors))
    *(.text .text.*)
    *(.rodata .rodata.*)
    . = ALIGN(4);
  } > FLASH

  /* Unwind tables: -fno-exceptions code only has EXIDX_CANTUNWIND entries, kept so that any
   * object that still carries them links; nothing ever reads them. */
  .ARM.extab : { *(.ARM.extab* .gnu.linkonce.armextab.*) } > FLASH
  .ARM.exidx :
  {
    __exidx_start = .;
    *(.ARM.exidx* .gnu.linkonce.armexidx.*)
    __exidx_end = .;
  } > FLASH

  .init_array :
  {
    . = ALIGN(4);
    __init_array_start = .;
    KEEP(*(SORT(.init_array.*)))
    KEEP(*(.init_array))
    __init_array_end = .;
  } > FLASH

  .data : ALIGN(4)
  {
    __data_start = .;
    *(.data .data.*)
    . = ALIGN(4);
    __data_end = .;
  } > RAM AT > FLASH
  __data_load = LOADADDR(.data);

  .bss (NOLOAD) : ALIGN(4)
  {
    __bss_start = .;
    *(.bss .bss.*)
    *(COMMON)
    . = ALIGN(4);
    __bss_end = .;
  } > RAM

  .stack (NOLOAD) : ALIGN(8)
  {
    __stack_bottom = .;
    . += __stack_size;
    __stack_top = .;
  } > RAM

  /DISCARD/ : { *(.fini_array*) *(.comment) }
}
