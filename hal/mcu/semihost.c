/* semihost.c - ARM semihosting calls: r0 the operation, r1 its argument, bkpt 0xAB (Thumb). */
#include "semihost.h"

#include <stdint.h>

#define SH_SYS_WRITEC 0x03
#define SH_SYS_WRITE0 0x04
#define SH_SYS_EXIT 0x18
#define SH_SYS_EXIT_EXTENDED 0x20
#define SH_ADP_STOPPED_APPLICATION_EXIT 0x20026u
#define SH_ADP_STOPPED_RUNTIME_ERROR 0x20023u

/* One semihosting call: the debugger (QEMU) services the breakpoint and returns r0. */
static uint32_t sh_call(uint32_t op, const void *arg)
{
    register uint32_t r0 __asm__("r0") = op;
    register const void *r1 __asm__("r1") = arg;
    __asm__ volatile("bkpt 0xab" : "+r"(r0) : "r"(r1) : "memory");
    return r0;
}

/* The host prints s up to its NUL. */
void og_mcu_sh_write0(const char *s)
{
    sh_call(SH_SYS_WRITE0, s);
}

/* The host prints the character at the address passed. */
void og_mcu_sh_writec(char c)
{
    sh_call(SH_SYS_WRITEC, &c);
}

/* Stop the simulation; QEMU exits with status. */
void og_mcu_sh_exit(int status)
{
    /* The extended call carries the status; the parameter block is {reason, subcode}. */
    const uint32_t block[2] = {SH_ADP_STOPPED_APPLICATION_EXIT, (uint32_t)status};
    sh_call(SH_SYS_EXIT_EXTENDED, block);
    /* Still here: a host without SYS_EXIT_EXTENDED; the 32-bit call passes the reason only. */
    sh_call(SH_SYS_EXIT, (const void *)(uintptr_t)(status == 0 ? SH_ADP_STOPPED_APPLICATION_EXIT
                                                               : SH_ADP_STOPPED_RUNTIME_ERROR));
    for (;;) {
    }
}
