/* mcu_port.c - the MCU port's og_hal: lockstep clock and in-image bus (mcu_port.h). */
#include "mcu_port.h"

#include <string.h>

#include "insn.h"

/* Frames received so far are dropped from the queue before the far end adds more. */
static void compact(og_mcu_port *p)
{
    if (p->rx_next == 0) {
        return;
    }
    const uint8_t left = (uint8_t)(p->rx.n - p->rx_next);
    memmove(&p->rx.frame[0], &p->rx.frame[p->rx_next], left * sizeof(p->rx.frame[0]));
    p->rx.n = left;
    p->rx_next = 0;
}

/* Time passes at the far end (its heartbeats, inhibited TPDOs). */
static void peer_tick(og_mcu_port *p)
{
    const uint32_t t0 = og_mcu_insn_stamp();
    compact(p);
    og_mcu_peer_tick(p->now_us, &p->rx);
    p->peer_insn += og_mcu_insn_since(t0);
}

/* Move the clock to t_us (never back). */
static void advance(og_mcu_port *p, uint32_t t_us)
{
    if ((int32_t)(t_us - p->now_us) > 0) {
        p->now_us = t_us;
    }
    peer_tick(p);
}

/* The lockstep clock. */
static uint32_t port_now_us(void *ctx)
{
    return ((og_mcu_port *)ctx)->now_us;
}

/* Sleeping to t_us is jumping to it. */
static int port_wait_until_us(void *ctx, uint32_t t_us)
{
    advance(ctx, t_us);
    return 0;
}

/* A frame onto the bus: the far end takes it at once; its answers wait in rx. */
static int port_can_send(void *ctx, const og_co_frame *f)
{
    og_mcu_port *p = ctx;
    const uint32_t t0 = og_mcu_insn_stamp();
    compact(p);
    og_mcu_peer_rx(f, p->now_us, &p->rx);
    p->peer_insn += og_mcu_insn_since(t0);
    return 0;
}

/* The next frame from the far end; when there is none, the wait passes and the far end ticks. */
static int port_can_recv(void *ctx, og_co_frame *f, uint32_t timeout_us)
{
    og_mcu_port *p = ctx;
    if (p->rx_next == p->rx.n && timeout_us > 0) {
        advance(p, p->now_us + timeout_us);
    }
    if (p->rx_next == p->rx.n) {
        return 0;
    }
    *f = p->rx.frame[p->rx_next++];
    return 1;
}

/* The bench's watchdog: a run still going after stop_after_us is asked to stop. */
static bool port_stop_requested(void *ctx, int *value)
{
    const og_mcu_port *p = ctx;
    *value = -1;
    return p->stop_after_us != 0 && (int32_t)(p->now_us - p->stop_after_us) > 0;
}

/* The table over port: what the board has (clock, bus, watchdog stop); the rest is NULL. */
void og_mcu_port_init(og_mcu_port *port, og_hal *h)
{
    memset(port, 0, sizeof(*port));
    memset(h, 0, sizeof(*h));
    h->ctx = port;
    h->now_us = port_now_us;
    h->wait_until_us = port_wait_until_us;
    h->can_send = port_can_send;
    h->can_recv = port_can_recv;
    h->stop_requested = port_stop_requested;
    h->tpdo_wait_us = 850;
}
