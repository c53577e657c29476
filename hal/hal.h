/* hal.h - what a port of the controller provides, and the one loop every port runs.
 *
 * The controller (firmware/app.h) decides everything and touches nothing; a port gives it a CAN
 * bus, a clock, a periodic wake-up, an MDI line channel and its configuration, in the shape of
 * grblHAL's driver struct or CANopenNode's CO_driver_target.h: a small table of functions over
 * the port's own context. og_port_run is the loop {wait, receive, tick, receive feedback, cycle,
 * send, MDI} over that table; hal/linux (SocketCAN, CLOCK_MONOTONIC, a Unix socket, an inih file)
 * and hal/mcu (an in-image bus, SysTick, compiled-in og_machine_defaults) only fill it.
 * Where the configuration comes from is the port's: it builds the og_machine and og_app_params
 * before calling og_port_run (Linux: og_config_load; MCU: og_machine_defaults).
 * This file includes no OS header.
 */
#ifndef OG_HAL_H
#define OG_HAL_H

#include <stdbool.h>
#include <stddef.h>
#include <stdint.h>

#include "firmware/app.h"
#include "firmware/canopen.h"

#ifdef __cplusplus
extern "C" {
#endif

/* When og_hal.cycle_hook is called. */
enum og_hal_hook {
    OG_HAL_CYCLE_BEGIN = 0, /* the cycle's feedback is in; og_app_cycle runs next */
    OG_HAL_CYCLE_END,       /* og_app_cycle ran and its RPDOs are sent (lockstep: queued, to
                               go out with the next SYNC in one batch); MDI is served next */
};

typedef struct og_hal {
    void *ctx; /* the port's own state, passed to every function */
    /* Monotonic time in microseconds (wraps at 2^32). */
    uint32_t (*now_us)(void *ctx);
    /* Sleep until t_us (the next SYNC): 0, or -EINTR when a signal cut it short. */
    int (*wait_until_us)(void *ctx, uint32_t t_us);
    /* Send one frame: 0, or -errno (counted by the port, the loop goes on). */
    int (*can_send)(void *ctx, const og_co_frame *f);
    /* Send n frames in order with as few system calls as the port can (NULL: can_send one by
     * one): the count sent, or -errno when none was (the unsent are counted as errors). */
    int (*can_send_batch)(void *ctx, const og_co_frame *f, int n);
    /* Receive one frame within timeout_us (0: only one already queued): 1, 0 none, -errno.
     * The loop asks with timeout 0 first and reads the clock only when it has to wait. */
    int (*can_recv)(void *ctx, og_co_frame *f, uint32_t timeout_us);
    /* The CAN controller's state: true when error passive or bus-off (*state: the port's code). */
    bool (*can_bus_fault)(void *ctx, int *state);
    /* True once a stop was asked from outside (signal, button); *value for the record. */
    bool (*stop_requested)(void *ctx, int *value);
    /* The next MDI request line, if any: 1 with *client, line (NUL-terminated, '\n' removed,
     * at most n - 1 bytes) and *overlong (the request was longer than OG_MDI_LINE_MAX), 0 none.
     * NULL: the port serves no MDI. */
    int (*mdi_poll)(void *ctx, int *client, char *line, size_t n, bool *overlong);
    /* Send one reply line to client. */
    void (*mdi_reply)(void *ctx, int client, const char *text);
    /* The MDI request handler: og_app_mdi, or NULL for a port without MDI (then the G-code
     * interpreter and planner are not linked in). */
    void (*mdi_request)(const og_machine *m, const og_app_params *p, og_app *a, int client,
                        const char *line, size_t len, uint32_t now_us, og_co_tx *tx);
    /* Answer the status request '?' from client with the controller's status (the port
     * formats it: og_app_status_get). */
    void (*mdi_status)(void *ctx, int client, const og_app *a);
    /* Figures and logs of the port, around each cycle; NULL: none. */
    void (*cycle_hook)(void *ctx, const og_app *a, enum og_hal_hook when);
    /* How long to wait for the cycle's TPDOs after the SYNC (us). */
    uint32_t tpdo_wait_us;
    /* The controller's clock in the cyclic phases. 0: real time (the default): the SYNC grid
     * of now_us, a late wake-up skips periods. Otherwise lockstep (bus clock): the controller's
     * time advances one period per SYNC cycle whatever the wall clock, never faster than real
     * time; each cycle waits for every TPDO1 up to this wall-clock bound (us) before it runs
     * without them (a dead drive is still found: TPDO missing, counted in cycles). Before the
     * cyclic phases (boot, configuration, halted) the time is now_us, shifted by what the
     * lockstep lagged behind. */
    uint32_t lockstep_wait_us;
} og_hal;

/* Figures of the loop itself. */
typedef struct og_port_stats {
    uint32_t wakeups;     /* wake-ups in the cyclic phases */
    uint32_t late_cycles; /* wake-ups more than half a period after the SYNC's due time */
    uint32_t tx_errors;   /* frames the HAL refused to send */
    uint32_t rx_errors;   /* receive errors (-errno from can_recv) */
    uint32_t feedback_timeouts; /* cycles run before every TPDO1 was in (after the wait) */
    uint32_t lockstep_lag_us;   /* lockstep: how far the controller's time is behind now_us */
} og_port_stats;

/* Run the controller a from og_app_start to DONE over the port h: every frame in through
 * og_app_rx, og_app_tick at every wake-up, og_app_cycle after each SYNC once the feedback is
 * in or h->tpdo_wait_us has passed, frames out as queued, MDI requests after the cycle's RPDOs.
 * Returns a->exit_code (0 completed, 1 fault or error: a->error says why), or the og_app_start
 * error (< 0). stats (may be NULL) gets the loop's figures. */
int og_port_run(const og_hal *h, const og_machine *m, const og_app_params *p, og_app *a,
                og_port_stats *stats);

#ifdef __cplusplus
}
#endif

#endif
