/* sim402.c - three simulated CiA 402 drives with a rigid-body joint each (sim402.h). */
#include "sim402.h"

#include <math.h>
#include <string.h>

#define SUBSTEPS 10
#define SDO_CCS_DOWNLOAD 1u
#define SDO_CCS_UPLOAD 2u
#define SDO_CCS_ABORT 4u

/* Nearest integer, ties away from zero (|x| well inside int32). */
static int32_t round_i32(float x)
{
    return (int32_t)(x < 0.0f ? x - 0.5f : x + 0.5f);
}

/* n bytes of v, little-endian (CANopen byte order). */
static void put_le(uint8_t *p, uint32_t v, int n)
{
    for (int i = 0; i < n; i++) {
        p[i] = (uint8_t)(v >> (8 * i));
    }
}

/* n little-endian bytes. */
static uint32_t get_le(const uint8_t *p, int n)
{
    uint32_t v = 0;
    for (int i = 0; i < n; i++) {
        v |= (uint32_t)p[i] << (8 * i);
    }
    return v;
}

/* Queue a frame of len bytes on cob. */
static void send(og_co_tx *out, uint32_t cob, uint8_t len, const uint8_t *data)
{
    og_co_frame f;
    memset(&f, 0, sizeof(f));
    f.id = cob;
    f.len = len;
    memcpy(f.data, data, len);
    og_co_tx_push(out, &f);
}

/* The CiA 402 bit patterns, with voltage enabled and quick stop clear where they apply. */
uint16_t og_sim402_statusword(enum og_cia402_state ds)
{
    const uint16_t remote = OG_CIA402_SW_REMOTE;
    switch (ds) {
    case OG_CIA402_SWITCH_ON_DISABLED:
        return remote | 0x0040u;
    case OG_CIA402_READY_TO_SWITCH_ON:
        return remote | 0x0031u;
    case OG_CIA402_SWITCHED_ON:
        return remote | 0x0033u;
    case OG_CIA402_OPERATION_ENABLED:
        return remote | 0x0037u;
    case OG_CIA402_QUICK_STOP_ACTIVE:
        return remote | 0x0017u;
    case OG_CIA402_FAULT:
        return remote | 0x0008u;
    default:
        return 0x0000u;
    }
}

/* Joint constants from the machine model at the isotropic pose (sim402.h). */
void og_sim402_init(og_sim402 *s, const og_machine *m)
{
    memset(s, 0, sizeof(*s));
    s->rated_force_n = (float)m->rated_force_n;
    s->inc_per_m = (int32_t)m->encoder_inc_per_m;
    for (int i = 0; i < OG_SIM402_AXES; i++) {
        og_sim402_axis *a = &s->ax[i];
        a->node = (uint8_t)(i + 1);
        a->ds = OG_CIA402_SWITCH_ON_DISABLED;
        a->period_us = 1000;
        a->max_torque_permille = 32767;
        const float mc = (float)m->carriage_mass_kg[i], ml = (float)m->leg_mass_kg[i];
        const float mp = (float)m->platform_mass_kg;
        a->mass_kg = mc + mp + 5.0f / 3.0f * ml;
        a->gravity_n = (mc + mp + 2.0f * ml) * (float)m->gravity_m_s2[i];
        a->viscous_n_s_m = (float)m->viscous_n_s_m[i];
        a->coulomb_n = (float)m->coulomb_n[i];
        a->coulomb_smooth_m_s = (float)m->coulomb_smooth_m_s;
        a->q_nm = round_i32((float)m->leg_length_m * 1e9f);
    }
}

/* Encoder increments of the joint (rounded). */
static int32_t position_inc(const og_sim402 *s, const og_sim402_axis *a)
{
    const int64_t x = (int64_t)a->q_nm * s->inc_per_m;
    return (int32_t)((x + (x >= 0 ? 500000000 : -500000000)) / 1000000000);
}

/* TPDO2 (statusword, mode display) when it changed and its inhibit time has passed. */
static void service_tpdo2(og_sim402_axis *a, uint32_t now_us, og_co_tx *out)
{
    if (a->nmt != OG_CO_STATE_OPERATIONAL) {
        return;
    }
    const uint16_t sw = og_sim402_statusword(a->ds);
    const bool changed = !a->tpdo2_sent || sw != a->tpdo2_statusword || a->mode != a->tpdo2_mode;
    const bool inhibited =
        a->tpdo2_sent && now_us - a->t_tpdo2_us < (uint32_t)a->tpdo2_inhibit_100us * 100u;
    if (!changed || inhibited) {
        return;
    }
    uint8_t d[3];
    put_le(d, sw, 2);
    d[2] = (uint8_t)a->mode;
    send(out, 0x280u + a->node, 3, d);
    a->tpdo2_sent = true;
    a->tpdo2_statusword = sw;
    a->tpdo2_mode = a->mode;
    a->t_tpdo2_us = now_us;
}

/* The CiA 402 state machine, one controlword (CiA 402 command coding; fault reset on the
 * rising edge of bit 7). */
static void controlword(og_sim402_axis *a, uint16_t cw)
{
    const bool reset_edge = (cw & 0x80u) && !(a->controlword & 0x80u);
    a->controlword = cw;
    const enum og_cia402_state st = a->ds;
    if (st == OG_CIA402_FAULT) {
        if (reset_edge) {
            a->ds = OG_CIA402_SWITCH_ON_DISABLED;
        }
        return;
    }
    if (cw & 0x80u) {
        return; /* fault reset outside Fault: no transition */
    }
    if ((cw & 0x02u) == 0) { /* disable voltage */
        a->ds = OG_CIA402_SWITCH_ON_DISABLED;
    } else if ((cw & 0x06u) == 0x02u) { /* quick stop */
        if (st == OG_CIA402_OPERATION_ENABLED) {
            a->ds = OG_CIA402_QUICK_STOP_ACTIVE;
        } else if (st != OG_CIA402_QUICK_STOP_ACTIVE) {
            a->ds = OG_CIA402_SWITCH_ON_DISABLED;
        }
    } else if ((cw & 0x0Fu) == 0x06u) { /* shutdown */
        if (st != OG_CIA402_QUICK_STOP_ACTIVE) {
            a->ds = OG_CIA402_READY_TO_SWITCH_ON;
        }
    } else if ((cw & 0x0Fu) == 0x07u) { /* switch on, or disable operation */
        if (st == OG_CIA402_READY_TO_SWITCH_ON || st == OG_CIA402_OPERATION_ENABLED) {
            a->ds = OG_CIA402_SWITCHED_ON;
        }
    } else if ((cw & 0x0Fu) == 0x0Fu) { /* enable operation */
        if (st == OG_CIA402_READY_TO_SWITCH_ON) {
            a->ds = OG_CIA402_SWITCHED_ON;
        } else if (st == OG_CIA402_SWITCHED_ON || st == OG_CIA402_QUICK_STOP_ACTIVE) {
            a->ds = OG_CIA402_OPERATION_ENABLED;
        }
    }
}

/* The object written at index:sub, or NULL. */
static og_sim402_object *find_object(og_sim402_axis *a, uint16_t index, uint8_t sub)
{
    for (int k = 0; k < a->n_od; k++) {
        if (a->od[k].index == index && a->od[k].sub == sub) {
            return &a->od[k];
        }
    }
    return NULL;
}

/* An SDO write: the objects that act, then the table. Returns 0 or an abort code. */
static uint32_t write_object(og_sim402_axis *a, uint16_t index, uint8_t sub, uint8_t size,
                             uint32_t value)
{
    if (index == 0x6041 || index == 0x6061 || index == 0x6064 || index == 0x606C ||
        index == 0x1000) {
        return OG_CO_ABORT_READ_ONLY;
    }
    og_sim402_object *o = find_object(a, index, sub);
    if (o == NULL) {
        if (a->n_od == OG_SIM402_OBJECTS) {
            return OG_CO_ABORT_NO_MEMORY;
        }
        o = &a->od[a->n_od++];
        o->index = index;
        o->sub = sub;
    }
    o->size = size;
    o->value = value;
    if (index == 0x1006 && value > 0) {
        a->period_us = value;
    } else if (index == 0x1017) {
        a->hb_ms = (uint16_t)value;
    } else if (index == 0x1801 && sub == 3) {
        a->tpdo2_inhibit_100us = (uint16_t)value;
    } else if (index == 0x6040) {
        controlword(a, (uint16_t)value);
    } else if (index == 0x6060) {
        a->mode = (int8_t)value;
    } else if (index == 0x6072) {
        a->max_torque_permille = (uint16_t)value;
    }
    return 0;
}

/* An SDO read of index:sub into *value / *size. Returns 0 or an abort code. */
static uint32_t read_object(const og_sim402 *s, og_sim402_axis *a, uint16_t index, uint8_t sub,
                            uint32_t *value, uint8_t *size)
{
    *size = 4;
    if (index == 0x1000 && sub == 0) {
        *value = 0x00020192u; /* CiA 402 servo drive */
    } else if (index == 0x6041 && sub == 0) {
        *value = og_sim402_statusword(a->ds);
        *size = 2;
    } else if (index == 0x6061 && sub == 0) {
        *value = (uint8_t)a->mode;
        *size = 1;
    } else if (index == 0x6064 && sub == 0) {
        *value = (uint32_t)position_inc(s, a);
    } else if (index == 0x606C && sub == 0) {
        *value = (uint32_t)round_i32(a->qd_m_s * (float)s->inc_per_m);
    } else {
        const og_sim402_object *o = find_object(a, index, sub);
        if (o == NULL) {
            return OG_CO_ABORT_NO_OBJECT;
        }
        *value = o->value;
        *size = o->size;
    }
    return 0;
}

/* The SDO server: expedited transfers only (segmented requests are aborted). */
static void sdo_request(og_sim402 *s, og_sim402_axis *a, const og_co_frame *f, og_co_tx *out)
{
    if (f->len != 8) {
        return;
    }
    const uint8_t cmd = f->data[0];
    const uint16_t index = (uint16_t)get_le(&f->data[1], 2);
    const uint8_t sub = f->data[3];
    uint8_t d[8];
    memcpy(d, f->data, 8);
    memset(&d[4], 0, 4);
    uint32_t abort = 0;
    if (cmd >> 5 == SDO_CCS_DOWNLOAD && (cmd & 0x02u)) {
        const uint8_t size = (cmd & 0x01u) ? (uint8_t)(4 - ((cmd >> 2) & 0x3u)) : 4;
        abort = write_object(a, index, sub, size, get_le(&f->data[4], size));
        d[0] = 0x60;
    } else if (cmd >> 5 == SDO_CCS_UPLOAD) {
        uint32_t value = 0;
        uint8_t size = 4;
        abort = read_object(s, a, index, sub, &value, &size);
        d[0] = (uint8_t)(0x43u | ((4u - size) << 2));
        put_le(&d[4], value, size);
    } else if (cmd >> 5 == SDO_CCS_ABORT) {
        return;
    } else {
        abort = OG_CO_ABORT_COMMAND;
    }
    if (abort != 0) {
        d[0] = 0x80;
        put_le(&d[4], abort, 4);
        s->sdo_aborts++;
    }
    send(out, 0x580u + a->node, 8, d);
}

/* NMT command cmd for this drive. */
static void nmt(og_sim402_axis *a, uint8_t cmd, uint32_t now_us, og_co_tx *out)
{
    if (cmd == OG_CO_NMT_RESET_COMM || cmd == OG_CO_NMT_RESET_NODE) {
        if (cmd == OG_CO_NMT_RESET_NODE) {
            a->ds = OG_CIA402_SWITCH_ON_DISABLED;
            a->n_od = 0;
        }
        a->hb_ms = 0;
        a->tpdo2_sent = false;
        a->powered_up = true;
        a->nmt = OG_CO_STATE_PREOP;
        a->t_hb_us = now_us;
        const uint8_t boot = OG_CO_STATE_BOOTUP;
        send(out, OG_CO_COB_HEARTBEAT + a->node, 1, &boot);
    } else if (!a->powered_up) {
        return;
    } else if (cmd == OG_CO_NMT_START) {
        a->nmt = OG_CO_STATE_OPERATIONAL;
        a->tpdo2_sent = false; /* sent once on entering operational */
        service_tpdo2(a, now_us, out);
    } else if (cmd == OG_CO_NMT_STOP) {
        a->nmt = OG_CO_STATE_STOPPED;
    } else if (cmd == OG_CO_NMT_PREOP) {
        a->nmt = OG_CO_STATE_PREOP;
    }
}

/* The joint over dt_s under the force applied: brake held outside Operation enabled. Friction
 * is taken implicitly (linearised at the sub-step's start: the smooth Coulomb term is stiff near
 * zero speed, Fs / scale = 3e5 N s/m), so the step is stable whatever the mass. */
static void advance(og_sim402_axis *a, float dt_s)
{
    if (a->ds != OG_CIA402_OPERATION_ENABLED) {
        a->qd_m_s = 0.0f;
        return;
    }
    const float h = dt_s / (float)SUBSTEPS;
    const float k = h / a->mass_kg;
    for (int n = 0; n < SUBSTEPS; n++) {
        const float v = a->qd_m_s;
        const float th = tanhf(v / a->coulomb_smooth_m_s);
        const float c = a->coulomb_n * th;                                        /* Coulomb */
        const float dc = a->coulomb_n * (1.0f - th * th) / a->coulomb_smooth_m_s; /* dc/dv */
        a->qd_m_s = (v + k * (a->force_n + a->gravity_n - c + dc * v)) /
                    (1.0f + k * (a->viscous_n_s_m + dc));
        const float dx_nm = a->qd_m_s * h * 1e9f + a->q_frac_nm;
        const int32_t whole = round_i32(dx_nm);
        a->q_nm += whole;
        a->q_frac_nm = dx_nm - (float)whole;
    }
}

/* SYNC: the last period integrated, the torque received since the last SYNC applied from now,
 * then TPDO1 with the position and velocity latched now. */
static void sync(og_sim402 *s, og_sim402_axis *a, og_co_tx *out)
{
    if (a->nmt != OG_CO_STATE_OPERATIONAL) {
        return;
    }
    a->syncs++;
    advance(a, (float)a->period_us * 1e-6f);
    int32_t t = a->torque_rx_permille;
    const int32_t lim = a->max_torque_permille;
    t = t > lim ? lim : (t < -lim ? -lim : t);
    a->force_n = (float)t * s->rated_force_n / 1000.0f;
    uint8_t d[8];
    put_le(d, (uint32_t)position_inc(s, a), 4);
    put_le(&d[4], (uint32_t)round_i32(a->qd_m_s * (float)s->inc_per_m), 4);
    send(out, 0x180u + a->node, 8, d);
}

/* Dispatch by COB-ID: NMT, SYNC, then per drive SDO, RPDO1, RPDO2. */
void og_sim402_rx(og_sim402 *s, const og_co_frame *f, uint32_t now_us, og_co_tx *out)
{
    if (f->flags & (OG_CO_FLAG_RTR | OG_CO_FLAG_ERR)) {
        return;
    }
    if (f->id == OG_CO_COB_NMT && f->len == 2) {
        for (int i = 0; i < OG_SIM402_AXES; i++) {
            if (f->data[1] == 0 || f->data[1] == s->ax[i].node) {
                nmt(&s->ax[i], f->data[0], now_us, out);
            }
        }
        return;
    }
    if (f->id == OG_CO_COB_SYNC) {
        for (int i = 0; i < OG_SIM402_AXES; i++) {
            sync(s, &s->ax[i], out);
        }
        return;
    }
    for (int i = 0; i < OG_SIM402_AXES; i++) {
        og_sim402_axis *a = &s->ax[i];
        const bool op = a->nmt == OG_CO_STATE_OPERATIONAL;
        if (f->id == OG_CO_COB_SDO_RX + a->node && a->powered_up && a->nmt != OG_CO_STATE_STOPPED) {
            sdo_request(s, a, f, out);
        } else if (f->id == 0x200u + a->node && op && f->len == 2) {
            a->torque_rx_permille = (int16_t)get_le(f->data, 2);
        } else if (f->id == 0x300u + a->node && op && f->len == 2) {
            controlword(a, (uint16_t)get_le(f->data, 2));
            service_tpdo2(a, now_us, out);
        }
    }
}

/* Heartbeats when due, TPDO2 once its inhibit time is over. */
void og_sim402_tick(og_sim402 *s, uint32_t now_us, og_co_tx *out)
{
    for (int i = 0; i < OG_SIM402_AXES; i++) {
        og_sim402_axis *a = &s->ax[i];
        if (!a->powered_up) {
            continue;
        }
        if (a->hb_ms > 0 && now_us - a->t_hb_us >= (uint32_t)a->hb_ms * 1000u) {
            send(out, OG_CO_COB_HEARTBEAT + a->node, 1, &a->nmt);
            a->t_hb_us = now_us;
        }
        service_tpdo2(a, now_us, out);
    }
}
