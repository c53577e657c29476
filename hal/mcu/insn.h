/* insn.h - an instruction counter for the MCU port under QEMU: SysTick on the processor clock.
 *
 * With qemu-system-arm -icount shift=0 every instruction advances virtual time by exactly 1 ns,
 * and QEMU 7.2's mps2 boards (mps2-an385, Cortex-M3, and mps2-an386, Cortex-M4F, alike) clock
 * SysTick's processor source from the 25 MHz SYSCLK (hw/arm/mps2.c: cpuclk = SYSCLK_FRQ; the
 * 1 MHz refclk is the other source): one SysTick count is 40 instructions, so an interval is
 * measured to within 40 instructions. The counter is free running (24 bits, no interrupt):
 * intervals up to 2^24 counts (671 million instructions; the longest measured, the approach's
 * planning on the Cortex-M3 in soft float, is 223 million).
 * og_mcu_insn_calibrate_milli measures the ratio over a loop of known length, so a run without
 * -icount shift=0 is detected rather than misreported.
 */
#ifndef OG_MCU_INSN_H
#define OG_MCU_INSN_H

#include <stdint.h>

#ifdef __cplusplus
extern "C" {
#endif

#define OG_MCU_INSN_PER_TICK 40u /* 1 ns per instruction / (1 / 25 MHz) */
#define OG_MCU_SYST_CVR (*(volatile uint32_t *)0xE000E018u)

/* Start SysTick: reload 0xFFFFFF, processor clock, no interrupt. */
void og_mcu_insn_init(void);

/* The counter now (counts down). */
static inline uint32_t og_mcu_insn_stamp(void)
{
    return OG_MCU_SYST_CVR;
}

/* Instructions since stamp (a multiple of OG_MCU_INSN_PER_TICK). */
static inline uint32_t og_mcu_insn_since(uint32_t stamp)
{
    return ((stamp - OG_MCU_SYST_CVR) & 0xFFFFFFu) * OG_MCU_INSN_PER_TICK;
}

/* Instructions per SysTick count, times 1000, measured over a loop of 2 000 000 instructions:
 * 40000 under -icount shift=0 on mps2. */
uint32_t og_mcu_insn_calibrate_milli(void);

#ifdef __cplusplus
}
#endif

#endif
