/* co_master.c - the master's watch and drive of its nodes: heartbeat and EMCY consumers, the
 * configuration (defaults, checks), rx dispatch, the cycle tick, RPDOs, NMT, drive configuration;
 * it calls the codecs (co_codec.c) and the SDO client (co_sdo.c), and computes no budget. */
#include "co_master.h"

#include <string.h>

#include "co_internal.h"

/* ---- heartbeat and EMCY consumers -------------------------------------------------------- */

void og_co_hb_init(og_co_hb *h)
{
    memset(h, 0, sizeof(*h));
    h->state = OG_CO_STATE_UNKNOWN;
}

void og_co_hb_rx(og_co_hb *h, uint8_t state, uint32_t now_us)
{
    h->armed = true;
    h->state = state;
    h->last_us = now_us;
    h->count++;
    if (state == OG_CO_STATE_BOOTUP) {
        h->bootup_seen = true;
        h->bootups++;
    }
}

bool og_co_hb_check(og_co_hb *h, uint16_t consumer_ms, uint32_t now_us)
{
    if (h->armed && consumer_ms != 0 &&
        (uint32_t)(now_us - h->last_us) >= (uint32_t)consumer_ms * 1000u) {
        h->lost = true;
    }
    return h->lost;
}

void og_co_hb_clear(og_co_hb *h)
{
    h->lost = false;
    h->bootup_seen = false;
}

void og_co_emcy_rx_init(og_co_emcy_rx *e)
{
    memset(e, 0, sizeof(*e));
}

void og_co_emcy_rx_feed(og_co_emcy_rx *e, const og_co_emcy *msg)
{
    e->last = *msg;
    e->count++;
    if (msg->code != 0) {
        if (!e->fault) {
            e->fault_emcy = *msg;
        }
        e->fault = true;
    } else {
        e->fault = false;
    }
}

/* ---- the master -------------------------------------------------------------------------- */

void og_co_cfg_defaults(og_co_cfg *c)
{
    memset(c, 0, sizeof(*c));
    c->n_nodes = 3;
    c->node_id[0] = 1;
    c->node_id[1] = 2;
    c->node_id[2] = 3;
    c->master_id = 0x7F;
    c->bit_rate = 1000000;
    c->sync_period_us = 1000;
    c->sync_counter_max = 0;
    c->master_hb_ms = 100;
    c->drive_hb_ms = 100;
    c->hb_consumer_ms = 300;
    c->drive_hb_consumer_ms = 300;
    c->sdo_timeout_us = OG_CO_SDO_TIMEOUT_US;
    c->tpdo_miss_max = 3;
    c->abort_option = 3;
    c->op_mode = 10;
    c->max_torque_permille = 3000;
    c->n_pdos = 4;
    c->pdo[0] = &og_co_rpdo1_torque;
    c->pdo[1] = &og_co_rpdo2_controlword;
    c->pdo[2] = &og_co_tpdo1_pos_vel;
    c->pdo[3] = &og_co_tpdo2_status;
}

/* True when the master can produce object index:sub for an RPDO. */
static bool master_produces(uint16_t index, uint8_t sub)
{
    return sub == 0 && (index == 0x6071 || index == 0x6040);
}

/* Consumer time c watching producer time p (ms): off, or longer than a running producer. */
static bool consumer_ok(uint16_t c, uint16_t p)
{
    return c == 0 || (p != 0 && c > p);
}

int og_co_cfg_validate(const og_co_cfg *c)
{
    if (c->n_nodes < 1 || c->n_nodes > OG_CO_MAX_NODES || !node_ok(c->master_id) ||
        c->bit_rate == 0 || c->sync_period_us == 0 || c->sync_counter_max == 1 ||
        c->sync_counter_max > 240 || c->sdo_timeout_us == 0 || c->n_pdos > OG_CO_MAX_PDOS ||
        !consumer_ok(c->hb_consumer_ms, c->drive_hb_ms) ||
        !consumer_ok(c->drive_hb_consumer_ms, c->master_hb_ms)) {
        return OG_EINVAL;
    }
    for (int i = 0; i < c->n_nodes; i++) {
        if (!node_ok(c->node_id[i]) || c->node_id[i] == c->master_id) {
            return OG_EINVAL;
        }
        for (int j = 0; j < i; j++) {
            if (c->node_id[j] == c->node_id[i]) {
                return OG_EINVAL;
            }
        }
    }
    for (int i = 0; i < c->n_pdos; i++) {
        const og_co_pdo_map *p = c->pdo[i];
        if (og_co_pdo_check(p) != OG_OK) {
            return OG_EINVAL;
        }
        for (int j = 0; j < i; j++) {
            const og_co_pdo_map *q = c->pdo[j];
            if ((q->dir == p->dir && q->num == p->num) || q->cob_base == p->cob_base) {
                return OG_EINVAL;
            }
        }
        for (unsigned k = 0; p->dir == OG_CO_RPDO && k < p->n_entries; k++) {
            if (!master_produces(p->entry[k].index, p->entry[k].sub)) {
                return OG_EINVAL;
            }
        }
    }
    return OG_OK;
}

int og_co_node_index(const og_co_cfg *c, uint8_t node)
{
    for (int i = 0; i < c->n_nodes && i < OG_CO_MAX_NODES; i++) {
        if (c->node_id[i] == node) {
            return i;
        }
    }
    return OG_CO_ENODE;
}

void og_co_master_init(const og_co_cfg *cfg, og_co_master *m, uint32_t now_us)
{
    memset(m, 0, sizeof(*m));
    for (int i = 0; i < cfg->n_nodes && i < OG_CO_MAX_NODES; i++) {
        og_co_node *n = &m->node[i];
        og_co_hb_init(&n->hb);
        og_co_emcy_rx_init(&n->emcy);
        og_co_sdo_init(&n->sdo, cfg->node_id[i], cfg->sdo_timeout_us);
    }
    m->t_sync_us = now_us;
    m->t_hb_us = now_us;
}

/* Store the objects the master knows from a decoded TPDO. */
static void store_tpdo(og_co_node *n, const og_co_pdo_map *p, const int64_t *v)
{
    for (unsigned k = 0; k < p->n_entries; k++) {
        if (p->entry[k].sub != 0) {
            continue;
        }
        switch (p->entry[k].index) {
        case 0x6064:
            n->position_inc = (int32_t)v[k];
            break;
        case 0x606C:
            n->velocity_inc_s = (int32_t)v[k];
            break;
        case 0x6041:
            n->statusword = (uint16_t)v[k];
            n->status_seen = true;
            break;
        case 0x6061:
            n->mode_display = (int8_t)v[k];
            break;
        case 0x6077:
            n->torque_actual_permille = (int16_t)v[k];
            break;
        default:
            break;
        }
    }
}

/* Step node n's configuration script; the node is configured when the script completes (not
 * again on later steps: a drive that rebooted stays unconfigured until configured anew). */
static int script_advance(og_co_node *n, uint32_t now_us, og_co_tx *tx)
{
    const bool was_done = n->script.status == OG_CO_SCRIPT_DONE;
    const int rs = og_co_script_step(&n->script, &n->sdo, now_us, tx);
    if (!was_done && n->script.status == OG_CO_SCRIPT_DONE && n->script.n > 0) {
        n->configured = true;
    }
    return rs;
}

/* Bits of cfg->pdo slots that are TPDOs sent at every SYNC (monitored). */
static uint8_t every_sync_tpdo_mask(const og_co_cfg *cfg)
{
    uint8_t mask = 0;
    for (int s = 0; s < cfg->n_pdos; s++) {
        if (cfg->pdo[s]->dir == OG_CO_TPDO && cfg->pdo[s]->trans_type == 1) {
            mask = (uint8_t)(mask | (1u << s));
        }
    }
    return mask;
}

static int rx_sdo(og_co_node *n, const og_co_frame *f, uint32_t now_us, og_co_tx *tx)
{
    if (f->len != 8) {
        n->rx_bad++;
        return OG_CO_ELEN;
    }
    int rc = og_co_sdo_rx(&n->sdo, f, now_us, tx);
    int rs = script_advance(n, now_us, tx);
    return rc != OG_OK ? rc : rs;
}

static int rx_tpdo(const og_co_cfg *cfg, og_co_node *n, uint8_t node_id, const og_co_frame *f,
                   bool *matched)
{
    for (int s = 0; s < cfg->n_pdos; s++) {
        const og_co_pdo_map *p = cfg->pdo[s];
        if (p->dir != OG_CO_TPDO || f->id != (uint32_t)p->cob_base + node_id) {
            continue;
        }
        *matched = true;
        int64_t v[OG_CO_MAX_ENTRIES];
        int rc = og_co_pdo_decode_checked(p, node_id, f, v);
        if (rc != OG_OK) {
            n->rx_bad++;
            return rc;
        }
        store_tpdo(n, p, v);
        n->tpdo_count[s]++;
        if (p->trans_type == 1) {
            n->sync_rx_mask = (uint8_t)(n->sync_rx_mask | (1u << s));
            if (n->nmt_cmd == 0 || n->nmt_cmd == OG_CO_NMT_START) {
                n->tpdo_armed = true;
            }
        }
        return OG_OK;
    }
    return OG_OK;
}

int og_co_rx(const og_co_cfg *cfg, og_co_master *m, const og_co_frame *f, uint32_t now_us,
             og_co_tx *tx)
{
    if (f->flags & OG_CO_FLAG_ERR) {
        m->rx_error_frames++;
        return OG_OK;
    }
    if ((f->flags & OG_CO_FLAG_RTR) || f->id > OG_CO_ID_MAX) {
        m->rx_ignored++;
        return OG_OK;
    }
    uint8_t node_id = (uint8_t)(f->id & 0x7Fu);
    uint32_t fn = f->id & 0x780u;
    int idx = node_id == 0 ? OG_CO_ENODE : og_co_node_index(cfg, node_id);
    if (idx < 0) {
        m->rx_ignored++;
        return OG_OK;
    }
    og_co_node *n = &m->node[idx];
    int rc;
    if (fn == OG_CO_COB_HEARTBEAT) {
        uint8_t id, state;
        rc = og_co_heartbeat_decode(f, &id, &state);
        if (rc != OG_OK) {
            n->rx_bad++;
            return rc;
        }
        og_co_hb_rx(&n->hb, state, now_us);
        if (state == OG_CO_STATE_BOOTUP) {
            /* A reset drive has lost its PDO configuration and stops its PDOs. */
            n->tpdo_armed = false;
            n->tpdo_missed = 0;
            if (n->configured) {
                n->rebooted = true;
                n->configured = false;
            }
        }
        return OG_OK;
    }
    if (fn == OG_CO_COB_EMCY) {
        uint8_t id;
        og_co_emcy e;
        rc = og_co_emcy_decode(f, &id, &e);
        if (rc != OG_OK) {
            n->rx_bad++;
            return rc;
        }
        og_co_emcy_rx_feed(&n->emcy, &e);
        return OG_OK;
    }
    if (fn == OG_CO_COB_SDO_TX) {
        return rx_sdo(n, f, now_us, tx);
    }
    bool matched = false;
    rc = rx_tpdo(cfg, n, node_id, f, &matched);
    if (!matched) {
        m->rx_ignored++;
    }
    return rc;
}

/* Advance a due time on the period grid past now; returns how many grid points were skipped. */
static uint32_t advance_grid(uint32_t *due_us, uint32_t period_us, uint32_t now_us)
{
    uint32_t late = now_us - *due_us;
    uint32_t k = late / period_us;
    *due_us += (k + 1u) * period_us;
    return k;
}

static void check_tpdos_at_sync(const og_co_cfg *cfg, og_co_master *m)
{
    uint8_t mask = every_sync_tpdo_mask(cfg);
    for (int i = 0; i < cfg->n_nodes; i++) {
        og_co_node *n = &m->node[i];
        if (n->tpdo_armed && mask != 0) {
            if ((n->sync_rx_mask & mask) != mask) {
                if (n->tpdo_missed < UINT16_MAX) {
                    n->tpdo_missed++;
                }
                if (cfg->tpdo_miss_max != 0 && n->tpdo_missed >= cfg->tpdo_miss_max) {
                    n->tpdo_missing = true;
                }
            } else {
                n->tpdo_missed = 0;
            }
        }
        n->sync_rx_mask = 0;
    }
}

int og_co_tick(const og_co_cfg *cfg, og_co_master *m, uint32_t now_us, og_co_tx *tx)
{
    int first = OG_OK;
    og_co_frame f;

    /* SYNC on the grid, then the per-SYNC TPDO check of the period that just ended. */
    if (cfg->sync_period_us != 0 && time_reached(now_us, m->t_sync_us)) {
        m->sync_skipped += advance_grid(&m->t_sync_us, cfg->sync_period_us, now_us);
        check_tpdos_at_sync(cfg, m);
        uint8_t counter = 0;
        if (cfg->sync_counter_max != 0) {
            m->sync_counter = (uint8_t)(m->sync_counter % cfg->sync_counter_max + 1u);
            counter = m->sync_counter;
        }
        (void)og_co_sync_encode(counter, &f);
        int rc = og_co_tx_push(tx, &f);
        if (rc == OG_OK) {
            m->sync_count++;
        } else if (first == OG_OK) {
            first = rc;
        }
    }

    /* The master's own heartbeat (the drives consume it with 0x1016). */
    if (cfg->master_hb_ms != 0 && time_reached(now_us, m->t_hb_us)) {
        (void)advance_grid(&m->t_hb_us, (uint32_t)cfg->master_hb_ms * 1000u, now_us);
        (void)og_co_heartbeat_encode(cfg->master_id, OG_CO_STATE_OPERATIONAL, &f);
        int rc = og_co_tx_push(tx, &f);
        if (rc != OG_OK && first == OG_OK) {
            first = rc;
        }
    }

    /* Consumers, SDO timeouts and configuration scripts of every node. */
    for (int i = 0; i < cfg->n_nodes; i++) {
        og_co_node *n = &m->node[i];
        (void)og_co_hb_check(&n->hb, cfg->hb_consumer_ms, now_us);
        int rc = og_co_sdo_tick(&n->sdo, now_us, tx);
        int rs = script_advance(n, now_us, tx);
        if (first == OG_OK) {
            first = rc != OG_OK ? rc : rs;
        }
    }
    return first;
}

/* Value of the master-produced object index:sub for node i. */
static int64_t rpdo_value(uint16_t index, int i, const int16_t *torque, const uint16_t *cw)
{
    return index == 0x6071 ? (int64_t)torque[i] : (int64_t)cw[i];
}

int og_co_send_rpdos(const og_co_cfg *cfg, og_co_master *m, uint32_t now_us,
                     const int16_t *torque_permille, const uint16_t *controlword, og_co_tx *tx)
{
    int first = OG_OK;
    for (int s = 0; s < cfg->n_pdos; s++) {
        const og_co_pdo_map *p = cfg->pdo[s];
        if (p->dir != OG_CO_RPDO) {
            continue;
        }
        bool uses_torque = false, uses_cw = false;
        for (unsigned k = 0; k < p->n_entries; k++) {
            bool torque = p->entry[k].index == 0x6071;
            if ((torque && torque_permille == NULL) || (!torque && controlword == NULL)) {
                return OG_EINVAL;
            }
            uses_torque = uses_torque || torque;
            uses_cw = uses_cw || !torque;
        }
        const bool event = !og_co_pdo_is_sync(p);
        for (int i = 0; i < cfg->n_nodes; i++) {
            og_co_node *n = &m->node[i];
            /* An event RPDO whose values are those last sent: its data is too. */
            if (event && n->rpdo_sent[s] &&
                (!uses_torque || torque_permille[i] == n->rpdo_last_torque[s]) &&
                (!uses_cw || controlword[i] == n->rpdo_last_controlword[s])) {
                continue;
            }
            int64_t v[OG_CO_MAX_ENTRIES];
            for (unsigned k = 0; k < p->n_entries; k++) {
                v[k] = rpdo_value(p->entry[k].index, i, torque_permille, controlword);
            }
            og_co_frame f;
            int rc = og_co_pdo_encode_checked(p, cfg->node_id[i], v, &f);
            if (rc == OG_OK && event) {
                bool changed = !n->rpdo_sent[s] || memcmp(f.data, n->rpdo_last[s], f.len) != 0;
                bool allowed = !n->rpdo_sent[s] ||
                               (uint32_t)(now_us - n->rpdo_t_us[s]) >= p->inhibit_100us * 100u;
                if (!changed || !allowed) {
                    continue;
                }
            }
            if (rc == OG_OK) {
                rc = og_co_tx_push(tx, &f);
            }
            if (rc == OG_OK) {
                memcpy(n->rpdo_last[s], f.data, 8);
                n->rpdo_last_torque[s] = uses_torque ? torque_permille[i] : 0;
                n->rpdo_last_controlword[s] = uses_cw ? controlword[i] : 0;
                n->rpdo_sent[s] = true;
                n->rpdo_t_us[s] = now_us;
            } else if (first == OG_OK) {
                first = rc;
            }
        }
    }
    return first;
}

/* The master's view of node n after NMT command cmd. */
static void nmt_effect(og_co_node *n, uint8_t cmd)
{
    n->nmt_cmd = cmd;
    n->tpdo_armed = false;
    n->tpdo_missed = 0;
    n->sync_rx_mask = 0;
    if (cmd == OG_CO_NMT_RESET_NODE || cmd == OG_CO_NMT_RESET_COMM) {
        n->hb.armed = false;
    }
}

int og_co_nmt(const og_co_cfg *cfg, og_co_master *m, uint8_t cmd, uint8_t node, og_co_tx *tx)
{
    int idx = -1;
    if (node != 0) {
        idx = og_co_node_index(cfg, node);
        if (idx < 0) {
            return OG_CO_ENODE;
        }
    }
    og_co_frame f;
    int rc = og_co_nmt_encode(cmd, node, &f);
    if (rc != OG_OK) {
        return rc;
    }
    rc = og_co_tx_push(tx, &f);
    if (rc != OG_OK) {
        return rc;
    }
    for (int i = 0; i < cfg->n_nodes; i++) {
        if (idx < 0 || i == idx) {
            nmt_effect(&m->node[i], cmd);
        }
    }
    return OG_OK;
}

int og_co_drive_script(const og_co_cfg *cfg, uint8_t node, og_co_sdo_write *out, size_t cap,
                       size_t *n)
{
    if (!node_ok(node) || !node_ok(cfg->master_id)) {
        return OG_EINVAL;
    }
    size_t k = *n;
    bool ok = add_write(out, cap, &k, 0x1017, 0, 2, cfg->drive_hb_ms);
    ok = ok && add_write(out, cap, &k, 0x1016, 1, 4,
                         ((uint32_t)cfg->master_id << 16) | cfg->drive_hb_consumer_ms);
    for (int s = 0; ok && s < cfg->n_pdos; s++) {
        int rc = og_co_pdo_config_writes(cfg->pdo[s], node, out, cap, &k);
        if (rc == OG_EINVAL) {
            return rc;
        }
        ok = rc == OG_OK;
    }
    ok = ok && add_write(out, cap, &k, 0x6007, 0, 2, (uint16_t)cfg->abort_option);
    ok = ok && add_write(out, cap, &k, 0x6060, 0, 1, (uint8_t)cfg->op_mode);
    ok = ok && add_write(out, cap, &k, 0x6072, 0, 2, cfg->max_torque_permille);
    /* The cycle period: drives in cyclic synchronous modes time their SYNC watchdog with it
     * (and og-plant advances its physics by it per SYNC). */
    ok = ok && add_write(out, cap, &k, 0x1006, 0, 4, cfg->sync_period_us);
    if (!ok) {
        return OG_CO_ENOSPACE;
    }
    *n = k;
    return OG_OK;
}

int og_co_configure(const og_co_cfg *cfg, og_co_master *m, int idx, uint32_t now_us,
                    og_co_tx *tx)
{
    if (idx < 0 || idx >= cfg->n_nodes) {
        return OG_EINVAL;
    }
    og_co_node *n = &m->node[idx];
    if (og_co_sdo_busy(&n->sdo)) {
        return OG_CO_EBUSY;
    }
    size_t count = 0;
    int rc = og_co_drive_script(cfg, cfg->node_id[idx], n->script_w, OG_CO_SCRIPT_MAX, &count);
    if (rc != OG_OK) {
        return rc;
    }
    n->configured = false;
    return og_co_script_start(&n->script, &n->sdo, n->script_w, count, now_us, tx);
}

bool og_co_node_faulted(const og_co_master *m, int idx)
{
    const og_co_node *n = &m->node[idx];
    return n->hb.lost || n->rebooted || n->emcy.fault || n->tpdo_missing;
}

void og_co_node_clear(og_co_master *m, int idx)
{
    og_co_node *n = &m->node[idx];
    og_co_hb_clear(&n->hb);
    n->rebooted = false;
    n->tpdo_missing = false;
    n->tpdo_missed = 0;
}
