/* board.h - the MCU port's boards: QEMU's mps2-an386 (Cortex-M4F, FPv4-SP) and mps2-an385
 * (Cortex-M3, no FPU), one memory map for both in hal/mcu/mcu.ld (QEMU 7.2 maps their RAMs
 * alike, hw/arm/mps2.c). Two stacks: the servo context runs in handler mode on the main stack
 * (MSP), everything else in thread mode on the process stack (PSP); both are painted at reset so
 * their high-water marks can be read. The servo context is one software-triggered interrupt: the
 * application defines og_mcu_servo_isr and runs it with og_mcu_servo_run (on a board with a CAN
 * controller, the SYNC timer and the CAN receive interrupt would run the same code). No heap. */
#ifndef OG_MCU_BOARD_H
#define OG_MCU_BOARD_H

#include <stdint.h>

#ifdef __cplusplus
extern "C" {
#endif

/* The board the image is built for, and the CPUID part number of its core (the image checks it
 * at start: an image run on the other board's core would misreport its figures). */
#if defined(__ARM_ARCH_7EM__)
#define OG_MCU_BOARD_NAME "mps2-an386"
#define OG_MCU_CPU_NAME "cortex-m4"
#define OG_MCU_CPU_PARTNO 0xC24u
#elif defined(__ARM_ARCH_7M__)
#define OG_MCU_BOARD_NAME "mps2-an385"
#define OG_MCU_CPU_NAME "cortex-m3"
#define OG_MCU_CPU_PARTNO 0xC23u
#else
#error "hal/mcu: an ARMv7-M (Cortex-M3) or ARMv7E-M (Cortex-M4) target"
#endif

/* Floating point of the image: the FPU's instructions ("fpu": __ARM_FP) or libgcc's routines
 * ("soft"). */
#ifdef __ARM_FP
#define OG_MCU_FLOAT_NAME "fpu"
#else
#define OG_MCU_FLOAT_NAME "soft"
#endif

/* The external interrupt of the servo context (AN385 and AN386 have 32; 31 is wired to no
 * device). */
#define OG_MCU_SERVO_IRQ 31

/* Word written over both stacks at reset. */
#define OG_MCU_STACK_PAINT 0xA5A5A5A5u

enum og_mcu_stack {
    OG_MCU_STACK_SERVO = 0, /* MSP: handler mode, the servo context */
    OG_MCU_STACK_MAIN = 1,  /* PSP: thread mode, main and the simulated bus */
};

/* The application's servo context: runs in handler mode on the servo stack. */
void og_mcu_servo_isr(void);

/* Pend the servo interrupt; returns once og_mcu_servo_isr has run (thread mode only). */
void og_mcu_servo_run(void);

/* Size of a stack and its high-water mark (bytes from the top down to the deepest word that is
 * no longer the paint). */
uint32_t og_mcu_stack_size_bytes(enum og_mcu_stack s);
uint32_t og_mcu_stack_high_water_bytes(enum og_mcu_stack s);

/* CPUID's part number of the core running the image (0xC23 Cortex-M3, 0xC24 Cortex-M4). */
uint32_t og_mcu_cpu_partno(void);

/* The application, called in thread mode on the process stack; its return value is the exit
 * status passed to the host. */
int main(void);

#ifdef __cplusplus
}
#endif

#endif
