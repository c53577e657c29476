/* board.h - the MCU port's board: QEMU's mps2-an386 (Cortex-M4F, FPv4-SP), memory map in
 * hal/mcu/mcu.ld. Two stacks: the servo context runs in handler mode on the main stack (MSP),
 * everything else in thread mode on the process stack (PSP); both are painted at reset so their
 * high-water marks can be read. The servo context is one software-triggered interrupt: the
 * application defines og_mcu_servo_isr and runs it with og_mcu_servo_run (on a board with a CAN
 * controller, the SYNC timer and the CAN receive interrupt would run the same code). No heap. */
#ifndef OG_MCU_BOARD_H
#define OG_MCU_BOARD_H

#include <stdint.h>

#ifdef __cplusplus
extern "C" {
#endif

/* The external interrupt of the servo context (AN386 has 32; 31 is wired to no device). */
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

/* The application, called in thread mode on the process stack; its return value is the exit
 * status passed to the host. */
int main(void);

#ifdef __cplusplus
}
#endif

#endif
