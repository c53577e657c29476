/* insn.c - SysTick as an instruction counter (insn.h). */
#include "insn.h"

#define SYST_CSR (*(volatile uint32_t *)0xE000E010u)
#define SYST_RVR (*(volatile uint32_t *)0xE000E014u)
#define SYST_CSR_ENABLE 0x1u
#define SYST_CSR_CLKSOURCE_CPU 0x4u

#define CAL_LOOPS 1000000u /* two instructions each: subs, bne */

/* Free-running SysTick on the processor clock, no interrupt: a counter, not a tick. */
void og_mcu_insn_init(void)
{
    SYST_RVR = 0xFFFFFFu;
    OG_MCU_SYST_CVR = 0; /* any write clears it: reloads at the next count */
    SYST_CSR = SYST_CSR_ENABLE | SYST_CSR_CLKSOURCE_CPU;
}

/* The ratio over a loop of known length: subs + bne, CAL_LOOPS times. */
uint32_t og_mcu_insn_calibrate_milli(void)
{
    uint32_t n = CAL_LOOPS;
    const uint32_t t0 = og_mcu_insn_stamp();
    __asm__ volatile("1:\n\tsubs %0, %0, #1\n\tbne 1b" : "+r"(n) : : "cc");
    const uint32_t ticks = (t0 - og_mcu_insn_stamp()) & 0xFFFFFFu;
    if (ticks == 0) {
        return 0;
    }
    return (2u * CAL_LOOPS * 1000u + ticks / 2) / ticks;
}
