/* mcu_port.h - the MCU port's og_hal table (hal/hal.h) on QEMU's mps2-an386.
 *
 * The board has no CAN controller: the bus is in the image, and its far end is the application's
 * (og_mcu_peer_rx, og_mcu_peer_tick: the simulated drives of tests/mcu; on a board, the CAN
 * controller's driver takes their place). The clock is lockstep: time is what the loop waited
 * for (wait_until_us jumps to the deadline, a receive that finds nothing jumps by its timeout),
 * so a run does not depend on how fast QEMU is, and frames cross the bus at once (the drives
 * answer a SYNC before the controller waits for the TPDOs). The application compiles the
 * machine's parameters in (og_machine_defaults) and adds its cycle hook and MDI channel.
 */
#ifndef OG_MCU_PORT_H
#define OG_MCU_PORT_H

#include <stdint.h>

#include "firmware/canopen.h"
#include "hal/hal.h"

#ifdef __cplusplus
extern "C" {
#endif

typedef struct og_mcu_port {
    uint32_t now_us;        /* the lockstep clock */
    og_co_tx rx;            /* frames from the far end, not yet received */
    uint8_t rx_next;        /* the next one to receive */
    uint32_t peer_insn;     /* instructions spent at the far end (not the port's, not the
                               controller's) */
    uint32_t stop_after_us; /* a stop request once the clock passes this (0: never) */
} og_mcu_port;

/* Reset port (time 0, bus empty) and fill h with the functions over it: no bus fault input, no
 * MDI, no cycle hook (the application sets those), TPDO wait 850 us. */
void og_mcu_port_init(og_mcu_port *port, og_hal *h);

/* The far end of the bus, provided by the application: a frame from the controller at now_us
 * (answers appended to out), and the passing of time (frames it sends by itself to out). */
void og_mcu_peer_rx(const og_co_frame *f, uint32_t now_us, og_co_tx *out);
void og_mcu_peer_tick(uint32_t now_us, og_co_tx *out);

#ifdef __cplusplus
}
#endif

#endif
