/* mcu.ld - memory map of QEMU 7.2's mps2-an385 (Cortex-M3) and mps2-an386 (Cortex-M4F), which
 * hw/arm/mps2.c maps alike: code in ZBT SSRAM1, 4 MB at 0x00000000 (the vector table at 0, VTOR's
 * reset value; QEMU loads the ELF there), RAM in ZBT SSRAM2&3, 4 MB at 0x20000000 (both mirrored
 * 4 MB higher, unused here; the 16 kB block RAM at 0x01000000 and the 16 MB PSRAM at 0x21000000
 * are unused too). The stacks sit at the bottom of RAM, servo stack first: an overflow of it runs
 * below 0x20000000, where there is no RAM (QEMU maps a reserved region there that reads as
 * zero), an overflow of the main stack into the servo stack (its high-water mark then shows
 * it); neither reaches .data or .bss. No heap: nothing provides _sbrk, so malloc cannot link. */
MEMORY
{
    CODE (rx) : ORIGIN = 0x00000000, LENGTH = 4M
    RAM (rwx) : ORIGIN = 0x20000000, LENGTH = 4M
}

ENTRY(og_mcu_reset)

OG_MCU_SERVO_STACK_BYTES = DEFINED(OG_MCU_SERVO_STACK_BYTES) ? OG_MCU_SERVO_STACK_BYTES : 4096;
OG_MCU_MAIN_STACK_BYTES = DEFINED(OG_MCU_MAIN_STACK_BYTES) ? OG_MCU_MAIN_STACK_BYTES : 16384;

SECTIONS
{
    .text : {
        KEEP(*(.vectors))
        *(.text .text.*)
        *(.rodata .rodata.*)
        . = ALIGN(4);
    } > CODE

    .ARM.exidx : {
        *(.ARM.exidx* .gnu.linkonce.armexidx.*)
    } > CODE
    og_mcu_text_end = .;

    .stack (NOLOAD) : {
        . = ALIGN(8);
        og_mcu_servo_stack_bottom = .;
        . += OG_MCU_SERVO_STACK_BYTES;
        og_mcu_servo_stack_top = .;
        og_mcu_main_stack_bottom = .;
        . += OG_MCU_MAIN_STACK_BYTES;
        og_mcu_main_stack_top = .;
    } > RAM

    .data : {
        . = ALIGN(4);
        og_mcu_data_start = .;
        *(.data .data.*)
        . = ALIGN(4);
        og_mcu_data_end = .;
    } > RAM AT > CODE
    og_mcu_data_load = LOADADDR(.data);

    .bss (NOLOAD) : {
        . = ALIGN(4);
        og_mcu_bss_start = .;
        *(.bss .bss.* COMMON)
        . = ALIGN(4);
        og_mcu_bss_end = .;
    } > RAM
}
