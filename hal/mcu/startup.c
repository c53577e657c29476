/* startup.c - reset, vector table, stacks and faults of the MCU port (board.h). Reset runs on the
 * servo stack (the vector table's initial MSP): .data copied from its load address, .bss zeroed,
 * the FPU enabled when the image uses one (__ARM_FP: the Cortex-M4F; the Cortex-M3 has no FPU
 * and no CPACR), then thread mode moves to the process stack, both stacks are painted and main
 * runs. A fault prints its registers over semihosting and exits with status 3. */
#include "board.h"

#include <stddef.h>

#include "semihost.h"

/* From mcu.ld. */
extern uint32_t og_mcu_data_load[], og_mcu_data_start[], og_mcu_data_end[];
extern uint32_t og_mcu_bss_start[], og_mcu_bss_end[];
extern uint32_t og_mcu_servo_stack_bottom[], og_mcu_servo_stack_top[];
extern uint32_t og_mcu_main_stack_bottom[], og_mcu_main_stack_top[];

/* System control registers (ARMv7-M ARM, B3.2). */
#define REG(addr) (*(volatile uint32_t *)(addr))
#define SCB_CPUID REG(0xE000ED00u)
#define SCB_CPACR REG(0xE000ED88u)
#define SCB_CFSR REG(0xE000ED28u)
#define SCB_HFSR REG(0xE000ED2Cu)
#define SCB_MMFAR REG(0xE000ED34u)
#define SCB_BFAR REG(0xE000ED38u)
#define NVIC_ISER0 REG(0xE000E100u)
#define NVIC_ISPR0 REG(0xE000E200u)
#define NVIC_IPR_BYTE(irq) (*(volatile uint8_t *)(0xE000E400u + (irq)))

#define EXIT_FAULT 3
#define EXIT_UNEXPECTED 4

typedef void (*og_mcu_vector)(void);

void og_mcu_reset(void) __attribute__((noreturn));
void og_mcu_fault(void) __attribute__((naked));
void og_mcu_fault_report(const uint32_t *frame, uint32_t exc_return) __attribute__((noreturn));
void og_mcu_unexpected(void) __attribute__((noreturn));
static void start(void) __attribute__((noreturn, noinline));

#define U og_mcu_unexpected
#define U8 U, U, U, U, U, U, U, U

/* Initial MSP, reset and the 14 system exceptions, then the 32 external interrupts of AN385 and
 * AN386. */
/* clang-format off */
__attribute__((section(".vectors"), used)) static const og_mcu_vector vectors[16 + 32] = {
    (og_mcu_vector)og_mcu_servo_stack_top,
    og_mcu_reset,
    U,            /* NMI */
    og_mcu_fault, /* HardFault */
    og_mcu_fault, /* MemManage */
    og_mcu_fault, /* BusFault */
    og_mcu_fault, /* UsageFault */
    0, 0, 0, 0,   /* reserved */
    U,            /* SVCall */
    U,            /* DebugMonitor */
    0,            /* reserved */
    U,            /* PendSV */
    U,            /* SysTick: counts, never interrupts (insn.h) */
    U8, U8, U8, U, U, U, U, U, U, U, /* IRQ 0..30 */
    og_mcu_servo_isr,                 /* IRQ 31 = OG_MCU_SERVO_IRQ */
};
/* clang-format on */

/* Write the paint over [lo, hi). */
static void paint(uint32_t *lo, const uint32_t *hi)
{
    for (uint32_t *w = lo; w < hi; w++) {
        *w = OG_MCU_STACK_PAINT;
    }
}

/* Reset: memory, FPU (if any), process stack for thread mode; never returns. No stack slot of
 * this function is used after the switch (it has no locals and ends in a call that never
 * returns). */
void og_mcu_reset(void)
{
    const uint32_t *src = og_mcu_data_load;
    for (uint32_t *dst = og_mcu_data_start; dst < og_mcu_data_end; dst++) {
        *dst = *src++;
    }
    for (uint32_t *dst = og_mcu_bss_start; dst < og_mcu_bss_end; dst++) {
        *dst = 0;
    }
#ifdef __ARM_FP
    /* CP10 and CP11 full access: the FPU, before any floating-point instruction. Without an FPU
     * (Cortex-M3, soft float) CPACR is not there and is left alone. */
    SCB_CPACR |= 0xFu << 20;
    __asm__ volatile("dsb\n\tisb" ::: "memory");
#endif
    /* Thread mode on the process stack (CONTROL.SPSEL = 1); handler mode keeps the MSP. */
    __asm__ volatile("msr psp, %0\n\tmsr control, %1\n\tisb"
                     :
                     : "r"(og_mcu_main_stack_top), "r"(2u)
                     : "memory");
    start();
}

/* Thread mode on the process stack: paint both stacks, enable the servo interrupt, run main and
 * pass its status to the host. */
static void start(void)
{
    uint32_t *sp;
    __asm__ volatile("mov %0, sp" : "=r"(sp));
    paint(og_mcu_servo_stack_bottom, og_mcu_servo_stack_top); /* not used since the switch */
    paint(og_mcu_main_stack_bottom, sp - 16);                 /* below this frame, with margin */
    NVIC_IPR_BYTE(OG_MCU_SERVO_IRQ) = 0x00u;
    NVIC_ISER0 = 1u << OG_MCU_SERVO_IRQ;
    __asm__ volatile("cpsie i" ::: "memory");
    og_mcu_sh_exit(main());
}

/* Pend the servo interrupt: from thread mode it preempts at once (priority 0 above thread). */
void og_mcu_servo_run(void)
{
    NVIC_ISPR0 = 1u << OG_MCU_SERVO_IRQ;
    __asm__ volatile("dsb\n\tisb" ::: "memory"); /* taken here, before the next instruction */
    if (NVIC_ISPR0 & (1u << OG_MCU_SERVO_IRQ)) {
        og_mcu_sh_write0("og-mcu: the servo interrupt was not taken (masked, or called from "
                         "an interrupt)\n");
        og_mcu_sh_exit(EXIT_UNEXPECTED);
    }
}

/* The core the image runs on: CPUID's part number (ARMv7-M ARM, B3.2.3). */
uint32_t og_mcu_cpu_partno(void)
{
    return (SCB_CPUID >> 4) & 0xFFFu;
}

/* Default servo context: an application without one has an interrupt it did not expect. */
__attribute__((weak)) void og_mcu_servo_isr(void)
{
    og_mcu_unexpected();
}

/* Size of a stack from the linker script. */
uint32_t og_mcu_stack_size_bytes(enum og_mcu_stack s)
{
    if (s == OG_MCU_STACK_SERVO) {
        return (uint32_t)((og_mcu_servo_stack_top - og_mcu_servo_stack_bottom) * 4);
    }
    return (uint32_t)((og_mcu_main_stack_top - og_mcu_main_stack_bottom) * 4);
}

/* Deepest use: the paint still intact from the bottom up, the rest was written. */
uint32_t og_mcu_stack_high_water_bytes(enum og_mcu_stack s)
{
    const uint32_t *lo =
        s == OG_MCU_STACK_SERVO ? og_mcu_servo_stack_bottom : og_mcu_main_stack_bottom;
    const uint32_t *hi = s == OG_MCU_STACK_SERVO ? og_mcu_servo_stack_top : og_mcu_main_stack_top;
    const uint32_t *w = lo;
    while (w < hi && *w == OG_MCU_STACK_PAINT) {
        w++;
    }
    return (uint32_t)((hi - w) * 4);
}

/* "0x0000beef" into out (11 bytes). */
static const char *hex32(uint32_t v, char out[11])
{
    out[0] = '0';
    out[1] = 'x';
    for (int i = 0; i < 8; i++) {
        out[2 + i] = "0123456789abcdef"[(v >> (28 - 4 * i)) & 0xFu];
    }
    out[10] = '\0';
    return out;
}

/* Print "name value" over semihosting. */
static void put_reg(const char *name, uint32_t v)
{
    char buf[11];
    og_mcu_sh_write0(name);
    og_mcu_sh_write0(hex32(v, buf));
}

/* Fault entry: the stacked frame is on the MSP or the PSP (EXC_RETURN bit 2). */
void og_mcu_fault(void)
{
    __asm__ volatile("tst lr, #4\n\t"
                     "ite eq\n\t"
                     "mrseq r0, msp\n\t"
                     "mrsne r0, psp\n\t"
                     "mov r1, lr\n\t"
                     "b og_mcu_fault_report");
}

/* Report the faulting pc, lr and the fault status registers, then exit non-zero. */
void og_mcu_fault_report(const uint32_t *frame, uint32_t exc_return)
{
    uint32_t ipsr;
    __asm__ volatile("mrs %0, ipsr" : "=r"(ipsr));
    put_reg("og-mcu: fault: exception ", ipsr & 0x1FFu);
    put_reg(" pc ", frame[6]);
    put_reg(" lr ", frame[5]);
    put_reg(" exc_return ", exc_return);
    put_reg(" cfsr ", SCB_CFSR);
    put_reg(" hfsr ", SCB_HFSR);
    put_reg(" mmfar ", SCB_MMFAR);
    put_reg(" bfar ", SCB_BFAR);
    og_mcu_sh_write0("\n");
    og_mcu_sh_exit(EXIT_FAULT);
}

/* Any exception nobody handles. */
void og_mcu_unexpected(void)
{
    uint32_t ipsr;
    __asm__ volatile("mrs %0, ipsr" : "=r"(ipsr));
    put_reg("og-mcu: unexpected exception ", ipsr & 0x1FFu);
    og_mcu_sh_write0("\n");
    og_mcu_sh_exit(EXIT_UNEXPECTED);
}
