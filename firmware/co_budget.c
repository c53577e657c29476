/* co_budget.c - the bus-load budget alone: frame lengths in bits and the load of a
 * configuration; arithmetic on og_co_cfg, no frame is built and no state kept. */
#include "co_budget.h"

#include <string.h>

/* ---- bus-load budget --------------------------------------------------------------------- */

uint32_t og_co_frame_bits(uint8_t n)
{
    uint32_t b = n > 8 ? 8u : n;
    return 44u + 8u * b + (34u + 8u * b - 1u) / 4u + 3u;
}

uint32_t og_co_frame_bits_nostuff(uint8_t n)
{
    uint32_t b = n > 8 ? 8u : n;
    return 47u + 8u * b;
}

int og_co_budget_compute(const og_co_cfg *cfg, og_co_budget *b)
{
    memset(b, 0, sizeof(*b));
    if (cfg->bit_rate == 0 || cfg->sync_period_us == 0 || cfg->n_pdos > OG_CO_MAX_PDOS ||
        cfg->n_nodes > OG_CO_MAX_NODES) {
        return OG_EINVAL;
    }
    uint8_t sync_len = cfg->sync_counter_max != 0 ? 1 : 0;
    uint64_t cyc = og_co_frame_bits(sync_len);
    uint64_t cyc_ns = og_co_frame_bits_nostuff(sync_len);
    uint64_t event_s = 0;
    for (int s = 0; s < cfg->n_pdos; s++) {
        const og_co_pdo_map *p = cfg->pdo[s];
        if (og_co_pdo_check(p) != OG_OK) {
            return OG_EINVAL;
        }
        uint8_t len = og_co_pdo_len(p);
        if (og_co_pdo_is_sync(p)) {
            cyc += (uint64_t)cfg->n_nodes * og_co_frame_bits(len);
            cyc_ns += (uint64_t)cfg->n_nodes * og_co_frame_bits_nostuff(len);
        } else {
            uint64_t interval_us = (uint64_t)p->inhibit_100us * 100u;
            if (interval_us < cfg->sync_period_us) {
                interval_us = cfg->sync_period_us;
            }
            event_s += (uint64_t)cfg->n_nodes * og_co_frame_bits(len) * 1000000u / interval_us;
        }
    }
    uint64_t hb_s = 0;
    if (cfg->drive_hb_ms != 0) {
        hb_s += (uint64_t)cfg->n_nodes * og_co_frame_bits(1) * 1000u / cfg->drive_hb_ms;
    }
    if (cfg->master_hb_ms != 0) {
        hb_s += (uint64_t)og_co_frame_bits(1) * 1000u / cfg->master_hb_ms;
    }

    /* Bits available in one period: period_us * bit_rate / 1e6, compared without division. */
    uint64_t capacity_x1e6 = (uint64_t)cfg->sync_period_us * cfg->bit_rate;
    og_real capacity = (og_real)cfg->sync_period_us * ((og_real)cfg->bit_rate / OG_R(1e6));
    og_real rate = (og_real)cfg->bit_rate;
    b->cyclic_bits = (uint32_t)cyc;
    b->cyclic_bits_nostuff = (uint32_t)cyc_ns;
    b->cyclic_load = (og_real)cyc / capacity;
    b->cyclic_load_nostuff = (og_real)cyc_ns / capacity;
    b->worst_cycle_bits = (uint32_t)cyc + og_co_frame_bits(8);
    b->event_bits_s = (uint32_t)event_s;
    b->event_load = (og_real)event_s / rate;
    b->heartbeat_bits_s = (uint32_t)hb_s;
    b->heartbeat_load = (og_real)hb_s / rate;
    b->total_load = b->cyclic_load + b->event_load + b->heartbeat_load;
    b->warn = cyc * 1000000u * 5u > capacity_x1e6 * 4u;
    return cyc * 1000000u > capacity_x1e6 ? OG_CO_EBUSLOAD : OG_OK;
}
