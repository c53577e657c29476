/* can_socket.h - Linux SocketCAN HAL: one raw CAN socket (PF_CAN, SOCK_RAW, CAN_RAW) bound to an
 * interface (can0 on the machine, vcan0 in hardware-in-the-loop runs: docs/hil.md).
 *
 * Frames are og_co_frame (firmware/co_frame.h): classic CAN, 11-bit identifiers only. 29-bit and
 * CAN FD frames are never delivered. The socket is non-blocking: hal_can_recv waits with poll and a
 * timeout, hal_can_send and hal_can_send_batch retry a full transmit queue for a bounded time
 * (hal_can_set_tx_wait).
 *
 * System calls are what a frame costs (inside User-Mode Linux tens of µs each: docs/hil.md), so
 * the HAL makes few: hal_can_send_batch sends n frames with one sendmmsg; hal_can_recv takes every
 * queued frame (up to HAL_CAN_RX_BATCH) with one recvmmsg into a ring in hal_can and returns the
 * next ones from there without a system call, polls only when nothing is queued, reads the clocks
 * for the timestamp conversion once per batch (and only when the caller asks for times), and never
 * reads a clock to time its wait. hal_can_status counts the system calls and clock readings.
 *
 * Error frames of the controller (CAN_RAW_ERR_FILTER; default mask HAL_CAN_ERR_DEFAULT) are decoded
 * into hal_can_status and also returned by hal_can_recv with OG_CO_FLAG_ERR set: then id holds the
 * error classes (CAN_ERR_* of <linux/can/error.h>, without CAN_ERR_FLAG), len = 8 and data the
 * kernel's error payload (data[1] controller state, data[6]/data[7] tx/rx error counters).
 *
 * Every function returns 0 (or a count) on success and a negative errno on failure. None blocks
 * longer than its timeout; none allocates. One hal_can is used by one thread at a time.
 */
#ifndef HAL_CAN_SOCKET_H
#define HAL_CAN_SOCKET_H

#include <stdbool.h>
#include <stddef.h>
#include <stdint.h>

#include "firmware/co_frame.h"

#ifdef __cplusplus
extern "C" {
#endif

/* Error classes enabled by hal_can_open (values of CAN_ERR_* in <linux/can/error.h>): TX timeout
 * 0x001, controller problems (warning / passive / overflow) 0x004, bus-off 0x040, restarted 0x100.
 * Bus errors (0x008, 0x080) and missing ACKs (0x020) can flood and are off unless asked for. */
#define HAL_CAN_ERR_DEFAULT 0x145u

/* Most kernel filters one socket takes (the kernel's CAN_RAW_FILTER_MAX). */
#define HAL_CAN_MAX_FILTERS 512

/* Default bound on the wait for room in a full transmit queue, microseconds. */
#define HAL_CAN_TX_WAIT_DEFAULT_US 1000

/* Most frames one recvmmsg takes into the receive ring of a hal_can. */
#define HAL_CAN_RX_BATCH 16

/* Most frames one sendmmsg of hal_can_send_batch carries (a longer batch takes more calls). */
#define HAL_CAN_TX_BATCH 32

/* One kernel filter: a frame with identifier rx_id passes when (rx_id & mask) == (id & mask).
 * Both are 11-bit (<= OG_CO_ID_MAX); mask 0x7FF selects one id, {0, 0} passes every frame. */
typedef struct hal_can_filter {
    uint32_t id;
    uint32_t mask;
} hal_can_filter;

/* Fault confinement state of the controller, as the error frames report it (ISO 11898-1). */
typedef enum hal_can_state {
    HAL_CAN_ERROR_ACTIVE = 0, /* error counters < 96 (or recovered) */
    HAL_CAN_ERROR_WARNING,    /* a counter reached 96 */
    HAL_CAN_ERROR_PASSIVE,    /* a counter reached 128: no active error flags */
    HAL_CAN_BUS_OFF,          /* tx counter > 255: the controller left the bus */
} hal_can_state;

/* Counters since hal_can_open, and the controller state from the error frames received. */
typedef struct hal_can_status {
    uint64_t rx_frames;    /* data and RTR frames returned by hal_can_recv */
    uint64_t rx_ignored;   /* frames received but not representable (29-bit id, bad length) */
    uint32_t rx_dropped;   /* frames the kernel dropped because this socket's receive queue was
                              full (SO_RXQ_OVFL; known when the next frame arrives) */
    uint64_t tx_frames;    /* frames hal_can_send and hal_can_send_batch queued */
    uint64_t tx_full;      /* send calls that met a full queue and waited */
    uint64_t tx_dropped;   /* frames given up after the wait (-ENOBUFS, or a short batch) */
    uint64_t error_frames; /* error frames received (all classes) */
    uint64_t syscalls;     /* system calls of sending and receiving: sendmmsg, recvmmsg, ppoll,
                              nanosleep (not those of open, close and the settings) */
    uint64_t clock_reads;  /* clock_gettime calls (timestamp conversion, the full-queue wait) */
    hal_can_state state;
    uint32_t last_error;     /* error classes of the last error frame */
    uint32_t tx_timeouts;    /* CAN_ERR_TX_TIMEOUT */
    uint32_t lost_arbitration;
    uint32_t ctrl_overflows; /* controller rx or tx buffer overflow */
    uint32_t bus_errors;     /* protocol violations or bus errors */
    uint32_t transceiver;    /* transceiver status reports */
    uint32_t no_ack;         /* transmissions nobody acknowledged */
    uint32_t bus_off_count;  /* times bus-off was entered */
    uint32_t restarts;       /* controller restarts (back to error active) */
    uint8_t tx_error_counter; /* from the last error frame that carried them */
    uint8_t rx_error_counter;
} hal_can_status;

/* Receive time of one frame. */
typedef struct hal_can_rx_time {
    int64_t kernel_ns; /* the kernel's receive timestamp, CLOCK_REALTIME ns (SO_TIMESTAMPING;
                          the hardware one when the driver gives it); 0 when there is none */
    int64_t mono_ns;   /* the same instant on CLOCK_MONOTONIC (converted with the clocks read
                          once per batch: CLOCK_REALTIME between two CLOCK_MONOTONIC readings;
                          without a software timestamp, the reading of CLOCK_MONOTONIC when the
                          batch was received) */
    bool hardware;     /* kernel_ns is the controller's hardware timestamp */
} hal_can_rx_time;

/* One frame in the receive ring, as received: hal_can_recv accounts for it (status counters,
 * error decoding, drop counter) when it returns it, as if it had been received then. */
typedef struct hal_can_rx_slot {
    og_co_frame frame;
    hal_can_rx_time time; /* mono_ns is filled when the frame is returned if convert is set */
    uint32_t drops;       /* the kernel's drop counter, when has_drops (SO_RXQ_OVFL) */
    bool has_drops;
    bool convert; /* kernel_ns is a CLOCK_REALTIME stamp still to convert */
    bool ignored; /* not representable: counted in rx_ignored, never returned */
} hal_can_rx_slot;

/* One open socket. Fields are read-only for the user; fd is -1 when closed. */
typedef struct hal_can {
    int fd;
    int ifindex;
    int tx_wait_us;
    int timestamping; /* 2: SO_TIMESTAMPING, 1: SO_TIMESTAMPNS, 0: none (kernel refused both) */
    hal_can_status status;
    /* The last batch of recvmmsg: rx_count frames from rx[rx_head] on still to return. */
    hal_can_rx_slot rx[HAL_CAN_RX_BATCH];
    int rx_head;
    int rx_count;
    /* CLOCK_MONOTONIC (midpoint) and CLOCK_REALTIME read together for this batch (0: not yet). */
    int64_t rx_mono_ns;
    int64_t rx_real_ns;
} hal_can;

/* Open a raw CAN socket on interface ifname, bound to it, non-blocking, receiving every 11-bit
 * frame (no 29-bit ones), error classes HAL_CAN_ERR_DEFAULT, drop counter and timestamps on, own
 * frames not looped back to this socket. c is cleared first (c->fd = -1 on failure; nothing stays
 * open). Errors: -EINVAL (c or ifname NULL, ifname empty or longer than IFNAMSIZ - 1), -ENODEV
 * (no such interface, or it is not a CAN interface), -EAFNOSUPPORT (this kernel has no SocketCAN),
 * or what socket/setsockopt/bind returned. */
int hal_can_open(hal_can *c, const char *ifname);

/* Close the socket (idempotent: 0 when already closed), dropping the frames still in the receive
 * ring. c->fd = -1 afterwards. -EINVAL for NULL. */
int hal_can_close(hal_can *c);

/* Replace the kernel filters by the n filters f (n <= HAL_CAN_MAX_FILTERS). n == 0 drops every
 * data frame (error frames still come). -EINVAL: c NULL, f NULL with n > 0, too many filters, id or
 * mask above OG_CO_ID_MAX; -EBADF: closed. */
int hal_can_set_filters(hal_can *c, const hal_can_filter *f, size_t n);

/* Set the error classes received (CAN_ERR_* bits, 0 = none; HAL_CAN_ERR_DEFAULT at open).
 * -EINVAL: c NULL or bits outside CAN_ERR_MASK; -EBADF: closed. */
int hal_can_set_error_mask(hal_can *c, uint32_t classes);

/* Bound the wait of hal_can_send and hal_can_send_batch for room in a full queue to us
 * microseconds (0: no wait). -EINVAL: c NULL or us < 0. */
int hal_can_set_tx_wait(hal_can *c, int us);

/* Receive one frame, waiting up to timeout_us microseconds (0: do not wait, < 0: forever).
 * Returns 1 with *f (and *t when t is not NULL) filled, 0 on timeout, -errno on failure
 * (-EINVAL: c or f NULL; -EBADF: closed; -EINTR: a signal arrived, e.g. hal_periodic's stop;
 * other -errno of recvmmsg or ppoll). Error frames come with OG_CO_FLAG_ERR (see the top of this
 * file) after updating c->status; SO_RXQ_OVFL updates c->status.rx_dropped.
 * A frame from the receive ring costs no system call; an empty ring one recvmmsg (MSG_DONTWAIT)
 * taking up to HAL_CAN_RX_BATCH frames, and only when that finds none a ppoll, then recvmmsg. */
int hal_can_recv(hal_can *c, og_co_frame *f, int timeout_us, hal_can_rx_time *t);

/* Frames already received into the ring, which the next hal_can_recv calls return without a
 * system call (the kernel may hold more). 0 when closed; -EINVAL for NULL. */
int hal_can_recv_pending(const hal_can *c);

/* Send one frame (data, or remote with OG_CO_FLAG_RTR): hal_can_send_batch of one frame.
 * Returns 0 when it was queued, -ENOBUFS when the queue stayed full for the tx wait (the frame
 * counted in status.tx_dropped), -EINVAL: c or f NULL, id > OG_CO_ID_MAX, len > 8, flags other
 * than OG_CO_FLAG_RTR; -EBADF: closed; -ENETDOWN: interface down; other -errno of sendmmsg. */
int hal_can_send(hal_can *c, const og_co_frame *f);

/* Send the n frames f[0..n-1] in order (data, or remote with OG_CO_FLAG_RTR) with one system
 * call instead of n: a cycle's frames for the cost of one. One sendmmsg per HAL_CAN_TX_BATCH
 * frames; more calls only when the kernel takes part of them. When the queue is full (ENOBUFS:
 * the interface's transmit queue; EAGAIN: the socket's send buffer) it waits with poll(POLLOUT)
 * and short sleeps, up to the tx wait (hal_can_set_tx_wait) for the whole batch, and retries
 * from the first frame not sent.
 * Every frame is checked before anything is sent: one invalid frame and none goes out.
 * Returns n when every frame was queued (0 for n == 0, at once, even on a closed handle);
 * fewer than n (but > 0) when the frames after those could not be sent: the queue stayed full for
 * the tx wait (the rest counted in status.tx_dropped) or another error, which the next call meets;
 * -ENOBUFS when the queue stayed full for the tx wait before the first frame (all n counted in
 * status.tx_dropped); -EINVAL: c NULL, f NULL with n > 0, n > INT_MAX, a frame with id >
 * OG_CO_ID_MAX, len > 8 or flags other than OG_CO_FLAG_RTR (nothing sent); -EBADF: closed;
 * -ENETDOWN: interface down; other -errno of sendmmsg (nothing sent). */
int hal_can_send_batch(hal_can *c, const og_co_frame *f, size_t n);

/* Copy the status of c into *s. -EINVAL for NULL. */
int hal_can_get_status(const hal_can *c, hal_can_status *s);

/* Decode one error frame (f->flags has OG_CO_FLAG_ERR, f->id the classes, f->data the payload as
 * hal_can_recv returns them) into *s: counts the classes, follows the state (controller warning /
 * passive bits, bus-off, restarted, back to active), takes the error counters when the frame
 * carries them. -EINVAL: NULL, or not an error frame. hal_can_recv calls it; exposed for tests. */
int hal_can_decode_error(hal_can_status *s, const og_co_frame *f);

/* Name of a state ("error-active", "error-warning", "error-passive", "bus-off", "?"). */
const char *hal_can_state_name(hal_can_state st);

#ifdef __cplusplus
}
#endif

#endif
