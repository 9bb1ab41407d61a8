/* The STM32G031K8 (64 KB flash, 8 KB SRAM): the image in the first 62 KB, the last 2 KB page is the
 * non-volatile store (hal_m0_actuator.c), never part of an image. */
MEMORY
{
    FLASH (rx) : ORIGIN = 0x08000000, LENGTH = 62K
    NV (r) : ORIGIN = 0x0800F800, LENGTH = 2K
    RAM (rwx) : ORIGIN = 0x20000000, LENGTH = 8K
}
_estack = ORIGIN(RAM) + LENGTH(RAM);
SECTIONS
{
    .text : { KEEP(*(.vectors)) *(.text*) *(.rodata*) . = ALIGN(4); } > FLASH
    _sidata = LOADADDR(.data);
    .data : { _sdata = .; *(.data*) . = ALIGN(4); _edata = .; } > RAM AT > FLASH
    .bss (NOLOAD) : { _sbss = .; *(.bss*) *(COMMON) . = ALIGN(4); _ebss = .; } > RAM
}
