/* semihost.h - ARM semihosting (bkpt 0xAB) for the MCU port under QEMU: text to the host's
 * stdout and the exit status back to the host (qemu-system-arm -semihosting-config
 * enable=on,target=native). Nothing else of the host is used: no files, no clock. */
#ifndef OG_MCU_SEMIHOST_H
#define OG_MCU_SEMIHOST_H

#ifdef __cplusplus
extern "C" {
#endif

/* Write a NUL-terminated string (SYS_WRITE0). */
void og_mcu_sh_write0(const char *s);

/* Write one character (SYS_WRITEC). */
void og_mcu_sh_writec(char c);

/* End the program with status (0..255 on the host): SYS_EXIT_EXTENDED with
 * ADP_Stopped_ApplicationExit; a host without it gets angel SYS_EXIT (status 0, or 1 for any
 * other status). Never returns. */
void og_mcu_sh_exit(int status) __attribute__((noreturn));

#ifdef __cplusplus
}
#endif

#endif
