/* fake_drives.c - three scripted CiA 402 drives and the machine behind them (fake_drives.h). */
#include "tests/firmware/fake_drives.h"

#include <string.h>

#include "firmware/cia402.h"
#include "firmware/drive.h"
#include "firmware/dynamics.h"

#define SW_REMOTE 0x0200u

static void queue(fake_bus *b, uint32_t id, const uint8_t *data, uint8_t len)
{
    if (b->n == FAKE_QUEUE) {
        b->dropped++;
        return;
    }
    og_co_frame *f = &b->q[(b->head + b->n++) % FAKE_QUEUE];
    memset(f, 0, sizeof(*f));
    f->id = id;
    f->len = len;
    if (len > 0) {
        memcpy(f->data, data, len);
    }
}

static void queue_frame(fake_bus *b, const og_co_frame *f)
{
    queue(b, f->id, f->data, f->len);
}

static uint16_t statusword(const fake_drive *d)
{
    static const uint16_t sw[] = {
        [OG_CIA402_NOT_READY_TO_SWITCH_ON] = 0x0000, [OG_CIA402_SWITCH_ON_DISABLED] = 0x0050,
        [OG_CIA402_READY_TO_SWITCH_ON] = 0x0031,     [OG_CIA402_SWITCHED_ON] = 0x0033,
        [OG_CIA402_OPERATION_ENABLED] = 0x0037,      [OG_CIA402_QUICK_STOP_ACTIVE] = 0x0017,
        [OG_CIA402_FAULT_REACTION_ACTIVE] = 0x001F,  [OG_CIA402_FAULT] = 0x0018,
    };
    return (uint16_t)(sw[d->ds] | SW_REMOTE);
}

/* TPDO2 when the statusword changed (or was never sent) and the drive is operational. */
static void send_status(fake_bus *b, fake_drive *d)
{
    const uint16_t sw = statusword(d);
    if (d->nmt != 0x05 || (d->status_sent && sw == d->statusword_sent)) {
        return;
    }
    const int64_t v[2] = {sw, d->mode};
    og_co_frame f;
    og_co_pdo_encode(&og_co_tpdo2_status, d->node, v, &f);
    queue_frame(b, &f);
    d->statusword_sent = sw;
    d->status_sent = true;
}

/* The CiA 402 state machine: one controlword. */
static void controlword(fake_drive *d, uint16_t cw)
{
    const bool reset_edge = (cw & 0x80u) && !(d->controlword & 0x80u);
    d->controlword = cw;
    const bool disable_voltage = (cw & 0x82u) == 0x00u;
    const bool quick_stop = (cw & 0x86u) == 0x02u;
    const bool shutdown = (cw & 0x87u) == 0x06u;
    const bool switch_on = (cw & 0x8Fu) == 0x07u;
    const bool enable = (cw & 0x8Fu) == 0x0Fu;
    switch (d->ds) {
    case OG_CIA402_SWITCH_ON_DISABLED:
        if (shutdown) {
            d->ds = OG_CIA402_READY_TO_SWITCH_ON;
        }
        break;
    case OG_CIA402_READY_TO_SWITCH_ON:
        if (disable_voltage || quick_stop) {
            d->ds = OG_CIA402_SWITCH_ON_DISABLED;
        } else if (switch_on) {
            d->ds = OG_CIA402_SWITCHED_ON;
        } else if (enable) {
            d->ds = OG_CIA402_OPERATION_ENABLED;
        }
        break;
    case OG_CIA402_SWITCHED_ON:
        if (disable_voltage || quick_stop) {
            d->ds = OG_CIA402_SWITCH_ON_DISABLED;
        } else if (shutdown) {
            d->ds = OG_CIA402_READY_TO_SWITCH_ON;
        } else if (enable) {
            d->ds = OG_CIA402_OPERATION_ENABLED;
        }
        break;
    case OG_CIA402_OPERATION_ENABLED:
        if (disable_voltage) {
            d->ds = OG_CIA402_SWITCH_ON_DISABLED;
        } else if (quick_stop) {
            d->ds = OG_CIA402_QUICK_STOP_ACTIVE;
        } else if (shutdown) {
            d->ds = OG_CIA402_READY_TO_SWITCH_ON;
        } else if (switch_on) {
            d->ds = OG_CIA402_SWITCHED_ON;
        }
        break;
    case OG_CIA402_QUICK_STOP_ACTIVE:
        if (disable_voltage) {
            d->ds = OG_CIA402_SWITCH_ON_DISABLED;
        }
        break;
    case OG_CIA402_FAULT_REACTION_ACTIVE:
    case OG_CIA402_FAULT:
        if (reset_edge && !d->fault_sticky) {
            d->ds = OG_CIA402_SWITCH_ON_DISABLED;
        }
        break;
    default:
        break;
    }
}

/* The SDO server: expedited downloads kept, uploads of what was kept; aborts when asked. */
static void sdo(fake_bus *b, fake_drive *d, const og_co_frame *f)
{
    if (f->len != 8) {
        return;
    }
    const uint8_t cmd = f->data[0];
    const uint16_t index = (uint16_t)(f->data[1] | (f->data[2] << 8));
    const uint8_t sub = f->data[3];
    const uint32_t value = (uint32_t)f->data[4] | ((uint32_t)f->data[5] << 8) |
                           ((uint32_t)f->data[6] << 16) | ((uint32_t)f->data[7] << 24);
    uint8_t r[8] = {0, f->data[1], f->data[2], sub, 0, 0, 0, 0};
    if ((cmd & 0xE0u) == 0x20u && (cmd & 0x02u)) {
        if (index == d->sdo_abort_index) {
            const uint32_t code = 0x06090030u; /* value range of parameter exceeded */
            r[0] = 0x80;
            for (int k = 0; k < 4; k++) {
                r[4 + k] = (uint8_t)(code >> (8 * k));
            }
        } else {
            r[0] = 0x60;
            d->sdo_writes++;
            if (index == 0x1017) {
                d->hb_ms = (uint16_t)value;
                d->t_hb_us = b->now_us + 1000u * d->hb_ms;
            } else if (index == 0x1006) {
                d->period_us = value;
            } else if (index == 0x6060) {
                d->mode = (int8_t)value;
            }
        }
    } else if ((cmd & 0xE0u) == 0x40u) {
        uint32_t v = 0;
        r[0] = 0x43;
        if (index == 0x1006) {
            v = d->period_us;
        } else if (index == 0x1017) {
            v = d->hb_ms;
        } else if (index == 0x6041) {
            v = statusword(d);
        } else {
            r[0] = 0x80;
            v = 0x06020000u; /* object does not exist */
        }
        for (int k = 0; k < 4; k++) {
            r[4 + k] = (uint8_t)(v >> (8 * k));
        }
    } else {
        return;
    }
    queue(b, 0x580u + d->node, r, 8);
}

static void boot(fake_bus *b, fake_drive *d)
{
    const uint8_t state = 0x00;
    d->nmt = 0x7F;
    d->hb_ms = 0;
    d->status_sent = false;
    d->torque_rx = d->torque_active = 0;
    /* A communication reset leaves a drive fault in place (only the fault-reset edge clears it)
     * and disables a drive that was enabled. */
    if (d->ds == OG_CIA402_NOT_READY_TO_SWITCH_ON) {
        d->ds = d->start_in_fault ? OG_CIA402_FAULT : OG_CIA402_SWITCH_ON_DISABLED;
    } else if (d->ds != OG_CIA402_FAULT && d->ds != OG_CIA402_FAULT_REACTION_ACTIVE) {
        d->ds = OG_CIA402_SWITCH_ON_DISABLED;
    }
    queue(b, 0x700u + d->node, &state, 1);
}

static void nmt(fake_bus *b, fake_drive *d, uint8_t cmd)
{
    switch (cmd) {
    case 0x01:
        d->nmt = 0x05;
        send_status(b, d);
        break;
    case 0x02:
        d->nmt = 0x04;
        break;
    case 0x80:
        d->nmt = 0x7F;
        b->preop_cmds++;
        break;
    case 0x81:
    case 0x82:
        boot(b, d);
        break;
    default:
        break;
    }
}

/* One SYNC period of the machine, with the torques active since the last SYNC. */
static void advance_machine(fake_bus *b, uint32_t period_us)
{
    bool moving = true;
    for (int i = 0; i < 3; i++) {
        moving = moving && b->d[i].ds == OG_CIA402_OPERATION_ENABLED;
    }
    if (!moving) {
        for (int i = 0; i < 3; i++) {
            b->qd_m_s[i] = 0;
        }
        return;
    }
    og_real force_n[3];
    for (int i = 0; i < 3; i++) {
        force_n[i] = og_drive_permille_to_force_n(b->m, b->d[i].torque_active);
    }
    const double h = (double)period_us * 1e-6 / 4;
    for (int k = 0; k < 4; k++) {
        og_real q[3], qd[3], qdd[3] = {0, 0, 0};
        for (int i = 0; i < 3; i++) {
            q[i] = (og_real)b->q_m[i];
            qd[i] = (og_real)b->qd_m_s[i];
        }
        og_dyn_direct(b->m, q, qd, force_n, qdd);
        for (int i = 0; i < 3; i++) {
            if (b->d[i].stuck) {
                b->qd_m_s[i] = 0;
                continue;
            }
            b->qd_m_s[i] += (double)qdd[i] * h;
            b->q_m[i] += b->qd_m_s[i] * h;
        }
    }
}

static void sync(fake_bus *b)
{
    b->syncs++;
    uint32_t period_us = b->d[0].period_us ? b->d[0].period_us : 1000u;
    advance_machine(b, period_us);
    for (int i = 0; i < 3; i++) {
        fake_drive *d = &b->d[i];
        if (d->off || d->nmt != 0x05) {
            continue;
        }
        if (!d->no_tpdo1) {
            const int32_t dither = (b->syncs & 1u) ? d->dither_inc : -d->dither_inc;
            const int64_t v[2] = {og_drive_m_to_inc(b->m, (og_real)b->q_m[i], NULL) + dither +
                                      d->jump_inc_once,
                                  og_drive_m_s_to_inc_s(b->m, (og_real)b->qd_m_s[i], NULL)};
            og_co_frame f;
            og_co_pdo_encode(&og_co_tpdo1_pos_vel, d->node, v, &f);
            queue_frame(b, &f);
            d->jump_inc_once = 0;
        }
        d->torque_active = d->torque_rx;
    }
}

void fake_bus_init(fake_bus *b, const og_machine *m, const og_real q0_m[3])
{
    memset(b, 0, sizeof(*b));
    b->m = m;
    for (int i = 0; i < 3; i++) {
        b->d[i].node = (uint8_t)(i + 1);
        b->d[i].ds = OG_CIA402_NOT_READY_TO_SWITCH_ON;
        b->q_m[i] = (double)q0_m[i];
    }
}

void fake_bus_send(fake_bus *b, const og_co_frame *f)
{
    if (f->id == 0x000 && f->len == 2) {
        for (int i = 0; i < 3; i++) {
            if (!b->d[i].off && (f->data[1] == 0 || f->data[1] == b->d[i].node)) {
                nmt(b, &b->d[i], f->data[0]);
            }
        }
        return;
    }
    if (f->id == 0x080) {
        if (!b->sync_lost) {
            sync(b);
        }
        return;
    }
    for (int i = 0; i < 3; i++) {
        fake_drive *d = &b->d[i];
        if (d->off) {
            continue;
        }
        int64_t v[2];
        if (f->id == 0x600u + d->node) {
            sdo(b, d, f);
        } else if (d->nmt == 0x05 && f->id == 0x200u + d->node &&
                   og_co_pdo_decode(&og_co_rpdo1_torque, d->node, f, v) == OG_OK) {
            d->torque_rx = (int16_t)v[0];
        } else if (d->nmt == 0x05 && f->id == 0x300u + d->node &&
                   og_co_pdo_decode(&og_co_rpdo2_controlword, d->node, f, v) == OG_OK) {
            controlword(d, (uint16_t)v[0]);
            send_status(b, d);
        }
    }
}

int fake_bus_recv(fake_bus *b, og_co_frame *f)
{
    if (b->n == 0) {
        return 0;
    }
    *f = b->q[b->head];
    b->head = (b->head + 1) % FAKE_QUEUE;
    b->n--;
    return 1;
}

void fake_bus_advance(fake_bus *b, uint32_t now_us)
{
    b->now_us = now_us;
    for (int i = 0; i < 3; i++) {
        fake_drive *d = &b->d[i];
        if (d->off || d->no_heartbeat || d->nmt == 0 || d->hb_ms == 0) {
            continue;
        }
        while ((int32_t)(now_us - d->t_hb_us) >= 0) {
            queue(b, 0x700u + d->node, &d->nmt, 1);
            d->t_hb_us += 1000u * d->hb_ms;
        }
    }
}

void fake_bus_fault(fake_bus *b, int i, uint16_t code)
{
    fake_drive *d = &b->d[i];
    const uint8_t e[8] = {(uint8_t)code, (uint8_t)(code >> 8), 0x01, 0, 0, 0, 0, 0};
    queue(b, 0x080u + d->node, e, 8);
    d->ds = OG_CIA402_FAULT;
    send_status(b, d);
}

void fake_bus_set_state(fake_bus *b, int i, int ds)
{
    b->d[i].ds = (uint8_t)ds;
    send_status(b, &b->d[i]);
}
