/* co_budget.h - the bus-load budget of a master configuration (part of canopen.h): worst-case
 * frame lengths in bits and the load of the configured PDO set, heartbeats and SYNC.
 */
#ifndef OG_CO_BUDGET_H
#define OG_CO_BUDGET_H

#include <stdbool.h>
#include <stdint.h>

#include "co_master.h"
#include "og_real.h"

#ifdef __cplusplus
extern "C" {
#endif

/* ---- bus-load budget ------------------------------------------------------------------------- */

/* Worst-case length in bits of a CAN 2.0A data frame with n (0..8) data bytes including the
 * worst-case stuff bits and the 3-bit interframe space: 44 + 8n + floor((34 + 8n - 1) / 4) + 3,
 * which equals 55 + 10n for every n in 0..8 (DESIGN §5's rule is exact). */
uint32_t og_co_frame_bits(uint8_t n);

/* The same frame without stuff bits: 47 + 8n. */
uint32_t og_co_frame_bits_nostuff(uint8_t n);

/* Bus load of a configuration. Loads are fractions of the bit rate (0.685 = 68.5 %). */
typedef struct og_co_budget {
    uint32_t cyclic_bits;         /* per SYNC period: SYNC + every synchronous PDO of every node */
    uint32_t cyclic_bits_nostuff;
    og_real cyclic_load;          /* cyclic_bits / (period * bit rate): the verdict's figure */
    og_real cyclic_load_nostuff;
    uint32_t worst_cycle_bits;    /* cyclic_bits + one blocking 8-byte frame (135) */
    uint32_t event_bits_s;        /* event-driven PDOs, each at its worst rate */
    og_real event_load;
    uint32_t heartbeat_bits_s;    /* drives' and master's heartbeats */
    og_real heartbeat_load;
    og_real total_load;           /* cyclic + event + heartbeat, bits per second / bit rate */
    bool warn;                    /* cyclic_load above 80 % */
} og_co_budget;

/* Compute the budget of cfg (valid PDO maps, bit rate and period > 0). Worst rate of an
 * event-driven PDO: one per max(inhibit time, SYNC period). Returns OG_OK (b->warn set above
 * 80 %), OG_CO_EBUSLOAD (cyclic load above 100 %: refuse the configuration; b filled) or
 * OG_EINVAL. */
int og_co_budget_compute(const og_co_cfg *cfg, og_co_budget *b);

#ifdef __cplusplus
}
#endif

#endif
