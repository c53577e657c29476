/* cia402.c - CiA 402 drive state machine, master side: statusword decoding, controlword toward
 * the requested state, fault events and their latch, fault reset as a rising edge of bit 7. */
#include "cia402.h"

void og_cia402_cfg_defaults(og_cia402_cfg *c)
{
    c->mode = OG_CIA402_MODE_CST;
    c->timeout_us = 500000;
    c->reset_retry_us = 100000;
}

void og_cia402_init(og_cia402 *s, uint32_t now_us)
{
    s->started = false;
    s->state = OG_CIA402_UNKNOWN;
    s->controlword = OG_CIA402_CW_DISABLE_VOLTAGE;
    s->req = OG_CIA402_REQ_DISABLE;
    s->eff = OG_CIA402_REQ_DISABLE;
    s->ready = false;
    s->latched = false;
    s->latched_events = 0;
    s->t_progress_us = now_us;
    s->timeout_reported = false;
    s->reset_pulsed = false;
    s->t_reset_us = now_us;
}

enum og_cia402_state og_cia402_decode(uint16_t statusword)
{
    switch (statusword & 0x4Fu) {
    case 0x00:
        return OG_CIA402_NOT_READY_TO_SWITCH_ON;
    case 0x40:
        return OG_CIA402_SWITCH_ON_DISABLED;
    case 0x0F:
        return OG_CIA402_FAULT_REACTION_ACTIVE;
    case 0x08:
        return OG_CIA402_FAULT;
    default:
        break;
    }
    switch (statusword & 0x6Fu) {
    case 0x21:
        return OG_CIA402_READY_TO_SWITCH_ON;
    case 0x23:
        return OG_CIA402_SWITCHED_ON;
    case 0x27:
        return OG_CIA402_OPERATION_ENABLED;
    case 0x07:
        return OG_CIA402_QUICK_STOP_ACTIVE;
    default:
        return OG_CIA402_UNKNOWN;
    }
}

const char *og_cia402_state_name(enum og_cia402_state st)
{
    switch (st) {
    case OG_CIA402_NOT_READY_TO_SWITCH_ON:
        return "not ready to switch on";
    case OG_CIA402_SWITCH_ON_DISABLED:
        return "switch on disabled";
    case OG_CIA402_READY_TO_SWITCH_ON:
        return "ready to switch on";
    case OG_CIA402_SWITCHED_ON:
        return "switched on";
    case OG_CIA402_OPERATION_ENABLED:
        return "operation enabled";
    case OG_CIA402_QUICK_STOP_ACTIVE:
        return "quick stop active";
    case OG_CIA402_FAULT_REACTION_ACTIVE:
        return "fault reaction active";
    case OG_CIA402_FAULT:
        return "fault";
    default:
        return "unknown";
    }
}

bool og_cia402_remote(uint16_t statusword)
{
    return (statusword & OG_CIA402_SW_REMOTE) != 0;
}

static bool is_fault(enum og_cia402_state st)
{
    return st == OG_CIA402_FAULT || st == OG_CIA402_FAULT_REACTION_ACTIVE;
}

/* Controlword of the disable path: disable operation from Operation enabled (the drive stops as
 * its 0x605C says), disable voltage everywhere else (toward Switch on disabled). */
static uint16_t disable_cw(enum og_cia402_state st)
{
    return st == OG_CIA402_OPERATION_ENABLED ? OG_CIA402_CW_DISABLE_OPERATION
                                             : OG_CIA402_CW_DISABLE_VOLTAGE;
}

/* Controlword of the enable path (not latched). */
static uint16_t enable_cw(enum og_cia402_state st, bool mode_ok)
{
    switch (st) {
    case OG_CIA402_SWITCH_ON_DISABLED:
        return OG_CIA402_CW_SHUTDOWN;
    case OG_CIA402_READY_TO_SWITCH_ON:
        return OG_CIA402_CW_SWITCH_ON;
    case OG_CIA402_SWITCHED_ON:
        return mode_ok ? OG_CIA402_CW_ENABLE_OPERATION : OG_CIA402_CW_SWITCH_ON;
    case OG_CIA402_OPERATION_ENABLED:
        return OG_CIA402_CW_ENABLE_OPERATION;
    case OG_CIA402_NOT_READY_TO_SWITCH_ON:
    case OG_CIA402_QUICK_STOP_ACTIVE:
        return OG_CIA402_CW_DISABLE_VOLTAGE;
    default:
        return OG_CIA402_CW_QUICK_STOP;
    }
}

/* Fault reset in Fault: bit 7 low for at least one step, one step high, low again; the edge is
 * repeated every reset_retry_us while the drive stays in Fault. */
static uint16_t reset_cw(const og_cia402_cfg *cfg, og_cia402 *s, uint32_t now_us)
{
    bool low_before = s->started && (s->controlword & OG_CIA402_CW_FAULT_RESET) == 0;
    bool due = !s->reset_pulsed || (uint32_t)(now_us - s->t_reset_us) >= cfg->reset_retry_us;
    if (low_before && due) {
        s->reset_pulsed = true;
        s->t_reset_us = now_us;
        return OG_CIA402_CW_FAULT_RESET;
    }
    return OG_CIA402_CW_DISABLE_VOLTAGE;
}

/* True when the effective request has been reached in state st. */
static bool reached(enum og_cia402_request eff, enum og_cia402_state st, bool ready)
{
    switch (eff) {
    case OG_CIA402_REQ_ENABLE:
        return ready;
    case OG_CIA402_REQ_QUICK_STOP:
        return st != OG_CIA402_OPERATION_ENABLED && st != OG_CIA402_UNKNOWN;
    default:
        return st == OG_CIA402_SWITCH_ON_DISABLED;
    }
}

uint16_t og_cia402_step(const og_cia402_cfg *cfg, og_cia402 *s, uint16_t statusword,
                        int8_t mode_display, enum og_cia402_request req, uint32_t now_us,
                        og_cia402_out *out)
{
    enum og_cia402_state st = og_cia402_decode(statusword);
    bool mode_ok = mode_display == cfg->mode;
    uint32_t ev = 0;

    /* Fault events, each raised once per latch. */
    if (is_fault(st)) {
        ev |= OG_CIA402_EV_FAULT;
    }
    if (st == OG_CIA402_UNKNOWN) {
        ev |= OG_CIA402_EV_INVALID;
    }
    if (s->started && s->state == OG_CIA402_OPERATION_ENABLED &&
        st != OG_CIA402_OPERATION_ENABLED &&
        s->controlword == OG_CIA402_CW_ENABLE_OPERATION) {
        ev |= OG_CIA402_EV_LEFT_OE;
    }
    if (st == OG_CIA402_OPERATION_ENABLED && !mode_ok && req == OG_CIA402_REQ_ENABLE) {
        ev |= OG_CIA402_EV_MODE;
    }
    ev &= ~s->latched_events;
    if (ev & OG_CIA402_EV_LATCHING) {
        s->latched = true;
        s->latched_events |= ev & OG_CIA402_EV_LATCHING;
    }

    /* A new fault-reset request gets a fresh edge. */
    if (req == OG_CIA402_REQ_FAULT_RESET && s->req != OG_CIA402_REQ_FAULT_RESET) {
        s->reset_pulsed = false;
    }
    enum og_cia402_request eff = req;
    if (s->latched && req == OG_CIA402_REQ_ENABLE) {
        eff = OG_CIA402_REQ_QUICK_STOP;
    }

    uint16_t cw;
    switch (eff) {
    case OG_CIA402_REQ_ENABLE:
        cw = enable_cw(st, mode_ok);
        break;
    case OG_CIA402_REQ_QUICK_STOP:
        cw = OG_CIA402_CW_QUICK_STOP;
        break;
    case OG_CIA402_REQ_FAULT_RESET:
        if (st == OG_CIA402_FAULT) {
            cw = reset_cw(cfg, s, now_us);
        } else {
            cw = disable_cw(st);
            if (st == OG_CIA402_SWITCH_ON_DISABLED && s->latched) {
                s->latched = false;
                s->latched_events = 0;
                ev |= OG_CIA402_EV_RESET;
            }
        }
        break;
    default:
        cw = disable_cw(st);
        break;
    }

    bool ready = eff == OG_CIA402_REQ_ENABLE && st == OG_CIA402_OPERATION_ENABLED && mode_ok &&
                 !s->latched;
    if (ready && !s->ready) {
        ev |= OG_CIA402_EV_READY;
    }

    /* Progress: a change of state or of effective request restarts the timeout. */
    if (!s->started || st != s->state || eff != s->eff) {
        s->t_progress_us = now_us;
        s->timeout_reported = false;
    }
    if (cfg->timeout_us != 0 && !reached(eff, st, ready) && !s->timeout_reported &&
        (uint32_t)(now_us - s->t_progress_us) >= cfg->timeout_us) {
        s->timeout_reported = true;
        ev |= OG_CIA402_EV_TIMEOUT;
    }

    out->controlword = cw;
    out->changed = !s->started || cw != s->controlword;
    out->state = st;
    out->ready = ready;
    out->mode_ok = mode_ok;
    out->latched = s->latched;
    out->events = ev;

    s->started = true;
    s->state = st;
    s->controlword = cw;
    s->req = req;
    s->eff = eff;
    s->ready = ready;
    return cw;
}
