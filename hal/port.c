/* port.c - the one loop of every port (hal.h): the controller stepped over a HAL table. */
#include "hal/hal.h"

#include <string.h>

/* The controller's time. Real time: now_us. Lockstep: frozen at the cycle's SYNC due time during
 * the cyclic phases (every frame of the cycle is stamped with it), advanced one period per cycle;
 * outside them now_us - offset_us, offset_us growing by what the lockstep lagged behind. */
typedef struct port_clock {
    bool lockstep;
    bool frozen;
    uint32_t t_us;      /* the controller's time while frozen */
    uint32_t offset_us; /* now_us - controller time while not frozen */
} port_clock;

static uint32_t clock_now(const og_hal *h, const port_clock *c)
{
    return c->frozen ? c->t_us : h->now_us(h->ctx) - c->offset_us;
}

/* Send every frame the controller queued: in one batch when the port can. */
static void flush(const og_hal *h, og_co_tx *tx, og_port_stats *st)
{
    if (tx->n > 0 && h->can_send_batch != NULL) {
        const int sent = h->can_send_batch(h->ctx, tx->frame, tx->n);
        st->tx_errors += (uint32_t)(tx->n - (sent > 0 ? sent : 0));
        og_co_tx_clear(tx);
        return;
    }
    for (int i = 0; i < tx->n; i++) {
        if (h->can_send(h->ctx, &tx->frame[i]) < 0) {
            st->tx_errors++;
        }
    }
    og_co_tx_clear(tx);
}

/* Hand received frames to the controller for up to timeout_us (0: only what is queued); stop
 * early once every TPDO1 of the cycle is in when feedback is true. The clock is read once when
 * a wait starts and again only when a wait must go on after frames came; frames are stamped
 * with the last reading (real time) or the cycle's time (lockstep). */
static void take(const og_hal *h, const port_clock *c, const og_app_params *p, og_app *a,
                 og_co_tx *tx, uint32_t timeout_us, bool feedback, og_port_stats *st)
{
    if (feedback && og_app_feedback_complete(p, a)) {
        return;
    }
    uint32_t t0_us = 0, now_us = c->t_us;
    bool have_now = c->frozen;
    if (timeout_us > 0) {
        t0_us = h->now_us(h->ctx);
        now_us = c->frozen ? c->t_us : t0_us - c->offset_us;
        have_now = true;
    }
    og_co_frame f;
    int r = h->can_recv(h->ctx, &f, timeout_us);
    for (;;) {
        if (r == 0 && timeout_us > 0) {
            /* Nothing queued: wait for what is left of the timeout. */
            const uint32_t wall_us = h->now_us(h->ctx);
            const uint32_t spent = wall_us - t0_us;
            if (!c->frozen) {
                now_us = wall_us - c->offset_us;
            }
            if (spent < timeout_us) {
                r = h->can_recv(h->ctx, &f, timeout_us - spent);
            }
        }
        if (r <= 0) {
            st->rx_errors += r < 0;
            st->feedback_timeouts += feedback && r == 0;
            return;
        }
        if (!have_now) {
            now_us = clock_now(h, c);
            have_now = true;
        }
        og_app_rx(p, a, &f, now_us, tx);
        flush(h, tx, st);
        if (feedback && og_app_feedback_complete(p, a)) {
            return;
        }
        r = h->can_recv(h->ctx, &f, 0);
    }
}

/* MDI: replies the controller queued, then the requests waiting (a cycle's worth). */
static void serve_mdi(const og_hal *h, const port_clock *c, const og_machine *m,
                      const og_app_params *p, og_app *a, og_co_tx *tx, og_port_stats *st)
{
    char text[OG_MDI_REPLY_MAX];
    int who;
    while (og_app_mdi_reply(a, &who, text, sizeof(text))) {
        h->mdi_reply(h->ctx, who, text);
    }
    char line[OG_MDI_LINE_MAX + 1];
    bool overlong = false;
    for (int k = 0; k < 8 && h->mdi_poll(h->ctx, &who, line, sizeof(line), &overlong) == 1; k++) {
        const size_t len = strlen(line);
        if (!overlong && og_mdi_is_status(line, len)) {
            h->mdi_status(h->ctx, who, a);
        } else if (overlong) {
            h->mdi_reply(h->ctx, who, "error: request longer than 255 bytes");
        } else {
            h->mdi_request(m, p, a, who, line, len, clock_now(h, c), tx);
            flush(h, tx, st);
        }
        while (og_app_mdi_reply(a, &who, text, sizeof(text))) {
            h->mdi_reply(h->ctx, who, text);
        }
    }
}

/* A stop asked from outside (signal, button) goes to the controller. */
static void poll_stop(const og_hal *h, og_app *a)
{
    int value = 0;
    if (h->stop_requested != NULL && h->stop_requested(h->ctx, &value)) {
        og_app_request_stop(a, value);
    }
}

/* The bus's error state (bus-off, error passive) as the HAL last saw it, for the controller. */
static void poll_bus(const og_hal *h, og_app *a)
{
    if (h->can_bus_fault != NULL) {
        int state = 0;
        const bool fault = h->can_bus_fault(h->ctx, &state);
        og_app_set_bus_fault(a, fault, state);
    }
}

/* Lockstep: the controller's time of this cycle, and the wait that keeps it from running ahead
 * of real time. Returns 0, or -EINTR when a signal cut the wait short. */
static int lockstep_wake(const og_hal *h, const og_app_params *p, const og_app *a, port_clock *c,
                         og_port_stats *st)
{
    if (!c->frozen) {
        c->t_us = h->now_us(h->ctx) - c->offset_us;
        c->frozen = true;
    }
    const uint32_t due_us = og_app_next_wake_us(p, a, c->t_us);
    if ((int32_t)(due_us - c->t_us) > 0) {
        c->t_us = due_us;
    }
    /* Never ahead of real time; behind it, the controller's time slips (nothing is skipped). */
    const uint32_t wall_us = h->now_us(h->ctx);
    const int32_t ahead_us = (int32_t)(c->t_us + c->offset_us - wall_us);
    if (ahead_us > 0) {
        return h->wait_until_us(h->ctx, c->t_us + c->offset_us);
    }
    c->offset_us = wall_us - c->t_us;
    st->lockstep_lag_us = c->offset_us;
    return 0;
}

int og_port_run(const og_hal *h, const og_machine *m, const og_app_params *p, og_app *a,
                og_port_stats *stats)
{
    og_port_stats local;
    og_port_stats *st = stats != NULL ? stats : &local;
    memset(st, 0, sizeof(*st));
    static og_co_tx tx;
    og_co_tx_clear(&tx);
    port_clock ck = {.lockstep = h->lockstep_wait_us > 0};
    const int rc = og_app_start(m, p, a, h->now_us(h->ctx), &tx);
    flush(h, &tx, st);
    if (rc != OG_OK) {
        return rc;
    }
    const bool mdi = h->mdi_poll != NULL && h->mdi_request != NULL;
    while (!og_app_done(a)) {
        poll_stop(h, a);
        if (!og_app_cyclic(a)) {
            /* Boot, configuration, halted: frames handled as they come, up to the next
             * wake-up. Leaving lockstep, the time goes on from where the cycles left it. */
            if (ck.frozen) {
                ck.offset_us = h->now_us(h->ctx) - ck.t_us;
                ck.frozen = false;
            }
            const uint32_t wake_us = og_app_next_wake_us(p, a, clock_now(h, &ck));
            const int32_t left_us = (int32_t)(wake_us - clock_now(h, &ck));
            take(h, &ck, p, a, &tx, left_us > 0 ? (uint32_t)left_us : 0u, false, st);
            og_app_tick(m, p, a, clock_now(h, &ck), &tx);
            flush(h, &tx, st);
            if (mdi) {
                serve_mdi(h, &ck, m, p, a, &tx, st);
            }
            continue;
        }
        if (ck.lockstep) {
            if (lockstep_wake(h, p, a, &ck, st) < 0) {
                continue; /* a signal: look at the stop request first */
            }
        } else {
            /* Sleep to the next SYNC deadline. A late wake-up (host stall, overrun) sends one
             * SYNC and drops the periods that passed: the controller counts them, and a lag of
             * overrun_fault_periods is a servo fault. */
            const uint32_t wake_us = og_app_next_wake_us(p, a, h->now_us(h->ctx));
            if (h->wait_until_us(h->ctx, wake_us) < 0) {
                continue; /* a signal: look at the stop request first */
            }
            const int32_t lag_us = (int32_t)(h->now_us(h->ctx) - wake_us);
            if (lag_us > 0 && 2u * (uint32_t)lag_us > p->co.sync_period_us) {
                st->late_cycles++;
            }
        }
        st->wakeups++;
        /* Frames that came in since the last cycle (a TPDO later than the wait, after a host
         * stall) are taken before the SYNC: else the next cycle would take the previous SYNC's
         * TPDO as its own and run one period behind from then on. */
        take(h, &ck, p, a, &tx, 0, false, st);
        poll_bus(h, a);
        const unsigned ticked = og_app_tick(m, p, a, clock_now(h, &ck), &tx);
        flush(h, &tx, st);
        if (!(ticked & OG_APP_SYNC_SENT)) {
            continue; /* one cycle per SYNC sent: lockstep drives advance one period per SYNC */
        }
        take(h, &ck, p, a, &tx, ck.lockstep ? h->lockstep_wait_us : h->tpdo_wait_us, true, st);
        /* A stop asked for, or a bus error frame taken, since the top of the loop (during the
         * sleep or the TPDO wait) is this cycle's: its quick stop goes out with this cycle's
         * RPDOs. */
        poll_stop(h, a);
        poll_bus(h, a);
        if (h->cycle_hook != NULL) {
            h->cycle_hook(h->ctx, a, OG_HAL_CYCLE_BEGIN);
        }
        og_app_cycle(m, p, a, clock_now(h, &ck), &tx);
        /* Lockstep: the RPDOs go out with the next SYNC, in one batch (the drives take them at
         * that SYNC either way); real time: now. */
        if (!ck.lockstep) {
            flush(h, &tx, st);
        }
        if (h->cycle_hook != NULL) {
            h->cycle_hook(h->ctx, a, OG_HAL_CYCLE_END);
        }
        /* Planning and MDI once the cycle's RPDOs are out: planning a line takes a few 100 us
         * (og-bench mdi_request_us) and must not delay the torque; a move accepted now starts
         * with the next cycle. */
        og_app_background(m, p, a);
        if (mdi) {
            serve_mdi(h, &ck, m, p, a, &tx, st);
        }
    }
    flush(h, &tx, st);
    if (mdi) {
        char text[OG_MDI_REPLY_MAX];
        int who;
        while (og_app_mdi_reply(a, &who, text, sizeof(text))) {
            h->mdi_reply(h->ctx, who, text);
        }
    }
    return a->exit_code;
}
