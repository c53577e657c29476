/* can_socket.c - Linux SocketCAN HAL (see can_socket.h). */
#define _GNU_SOURCE /* ppoll, recvmmsg, sendmmsg, syscall */
#include "hal/linux/can_socket.h"

#include <errno.h>
#include <fcntl.h>
#include <limits.h>
#include <poll.h>
#include <string.h>
#include <sys/socket.h>
#include <sys/syscall.h>
#include <sys/uio.h>
#include <time.h>
#include <unistd.h>

#include <net/if.h>

#include <linux/can.h>
#include <linux/can/error.h>
#include <linux/can/raw.h>
#include <linux/errqueue.h>
#include <linux/net_tstamp.h>

#ifndef CAN_ERR_CNT
#define CAN_ERR_CNT 0x00000200U /* kernels before 6.0: counters come with CAN_ERR_CRTL */
#endif

#define NS_PER_S 1000000000LL

static int64_t clock_ns(clockid_t id)
{
    struct timespec ts;
    clock_gettime(id, &ts);
    return (int64_t)ts.tv_sec * NS_PER_S + ts.tv_nsec;
}

/* A clock reading the HAL makes, counted in status.clock_reads. */
static int64_t clock_read(hal_can *c, clockid_t id)
{
    c->status.clock_reads++;
    return clock_ns(id);
}

static struct timespec ns_to_timespec(int64_t ns)
{
    struct timespec ts = {.tv_sec = (time_t)(ns / NS_PER_S), .tv_nsec = (long)(ns % NS_PER_S)};
    return ts;
}

static int set_int_opt(int fd, int level, int name, int value)
{
    return setsockopt(fd, level, name, &value, sizeof(value)) == 0 ? 0 : -errno;
}

/* Kernel filters passing the 11-bit frames of f (RTR or not), never a 29-bit one. */
static int apply_filters(int fd, const hal_can_filter *f, size_t n)
{
    struct can_filter k[HAL_CAN_MAX_FILTERS];
    for (size_t i = 0; i < n; i++) {
        k[i].can_id = f[i].id & CAN_SFF_MASK;
        k[i].can_mask = (f[i].mask & CAN_SFF_MASK) | CAN_EFF_FLAG;
    }
    if (setsockopt(fd, SOL_CAN_RAW, CAN_RAW_FILTER, n > 0 ? k : NULL,
                   (socklen_t)(n * sizeof(k[0]))) != 0) {
        return -errno;
    }
    return 0;
}

int hal_can_open(hal_can *c, const char *ifname)
{
    if (c == NULL) {
        return -EINVAL;
    }
    memset(c, 0, sizeof(*c));
    c->fd = -1;
    c->tx_wait_us = HAL_CAN_TX_WAIT_DEFAULT_US;
    if (ifname == NULL || ifname[0] == '\0' || strlen(ifname) >= IF_NAMESIZE) {
        return -EINVAL;
    }
    /* Look the name up first: a missing interface is -ENODEV even where PF_CAN is missing. */
    unsigned idx = if_nametoindex(ifname);
    if (idx == 0) {
        return errno == ENXIO || errno == 0 ? -ENODEV : -errno;
    }
    int fd = socket(PF_CAN, SOCK_RAW | SOCK_NONBLOCK | SOCK_CLOEXEC, CAN_RAW);
    if (fd < 0) {
        return -errno;
    }
    int rc;
    hal_can_filter all = {0, 0};
    can_err_mask_t err_mask = HAL_CAN_ERR_DEFAULT;
    if ((rc = apply_filters(fd, &all, 1)) != 0) {
        goto fail;
    }
    if (setsockopt(fd, SOL_CAN_RAW, CAN_RAW_ERR_FILTER, &err_mask, sizeof(err_mask)) != 0) {
        rc = -errno;
        goto fail;
    }
    if ((rc = set_int_opt(fd, SOL_SOCKET, SO_RXQ_OVFL, 1)) != 0) {
        goto fail;
    }
    int ts_flags = SOF_TIMESTAMPING_RX_SOFTWARE | SOF_TIMESTAMPING_SOFTWARE |
                   SOF_TIMESTAMPING_RX_HARDWARE | SOF_TIMESTAMPING_RAW_HARDWARE;
    if (set_int_opt(fd, SOL_SOCKET, SO_TIMESTAMPING, ts_flags) == 0) {
        c->timestamping = 2;
    } else if (set_int_opt(fd, SOL_SOCKET, SO_TIMESTAMPNS, 1) == 0) {
        c->timestamping = 1;
    }
    struct sockaddr_can addr;
    memset(&addr, 0, sizeof(addr));
    addr.can_family = AF_CAN;
    addr.can_ifindex = (int)idx;
    if (bind(fd, (struct sockaddr *)&addr, sizeof(addr)) != 0) {
        rc = -errno;
        goto fail;
    }
    c->fd = fd;
    c->ifindex = (int)idx;
    return 0;
fail:
    close(fd);
    return rc;
}

int hal_can_close(hal_can *c)
{
    if (c == NULL) {
        return -EINVAL;
    }
    if (c->fd < 0) {
        return 0;
    }
    int fd = c->fd;
    c->fd = -1;
    c->rx_head = 0;
    c->rx_count = 0;
    /* Linux frees the descriptor even when close reports an error: never retry it. */
    if (close(fd) != 0 && errno != EINTR) {
        return -errno;
    }
    return 0;
}

int hal_can_set_filters(hal_can *c, const hal_can_filter *f, size_t n)
{
    if (c == NULL || (f == NULL && n > 0) || n > HAL_CAN_MAX_FILTERS) {
        return -EINVAL;
    }
    for (size_t i = 0; i < n; i++) {
        if (f[i].id > OG_CO_ID_MAX || f[i].mask > OG_CO_ID_MAX) {
            return -EINVAL;
        }
    }
    if (c->fd < 0) {
        return -EBADF;
    }
    return apply_filters(c->fd, f, n);
}

int hal_can_set_error_mask(hal_can *c, uint32_t classes)
{
    if (c == NULL || (classes & ~CAN_ERR_MASK) != 0) {
        return -EINVAL;
    }
    if (c->fd < 0) {
        return -EBADF;
    }
    can_err_mask_t m = classes;
    if (setsockopt(c->fd, SOL_CAN_RAW, CAN_RAW_ERR_FILTER, &m, sizeof(m)) != 0) {
        return -errno;
    }
    return 0;
}

int hal_can_set_tx_wait(hal_can *c, int us)
{
    if (c == NULL || us < 0) {
        return -EINVAL;
    }
    c->tx_wait_us = us;
    return 0;
}

int hal_can_get_status(const hal_can *c, hal_can_status *s)
{
    if (c == NULL || s == NULL) {
        return -EINVAL;
    }
    *s = c->status;
    return 0;
}

const char *hal_can_state_name(hal_can_state st)
{
    switch (st) {
    case HAL_CAN_ERROR_ACTIVE:
        return "error-active";
    case HAL_CAN_ERROR_WARNING:
        return "error-warning";
    case HAL_CAN_ERROR_PASSIVE:
        return "error-passive";
    case HAL_CAN_BUS_OFF:
        return "bus-off";
    }
    return "?";
}

int hal_can_decode_error(hal_can_status *s, const og_co_frame *f)
{
    if (s == NULL || f == NULL || (f->flags & OG_CO_FLAG_ERR) == 0) {
        return -EINVAL;
    }
    uint32_t cls = f->id & CAN_ERR_MASK;
    const uint8_t *d = f->data;
    s->error_frames++;
    s->last_error = cls;
    if (cls & CAN_ERR_TX_TIMEOUT) {
        s->tx_timeouts++;
    }
    if (cls & CAN_ERR_LOSTARB) {
        s->lost_arbitration++;
    }
    if (cls & CAN_ERR_CRTL) {
        uint8_t crtl = d[1];
        if (crtl & (CAN_ERR_CRTL_RX_OVERFLOW | CAN_ERR_CRTL_TX_OVERFLOW)) {
            s->ctrl_overflows++;
        }
        /* The driver reports the new state: passive and warning bits (tx or rx), or active.
         * Bus-off is left only by a restart. */
        if (s->state != HAL_CAN_BUS_OFF) {
            if (crtl & (CAN_ERR_CRTL_RX_PASSIVE | CAN_ERR_CRTL_TX_PASSIVE)) {
                s->state = HAL_CAN_ERROR_PASSIVE;
            } else if (crtl & (CAN_ERR_CRTL_RX_WARNING | CAN_ERR_CRTL_TX_WARNING)) {
                s->state = HAL_CAN_ERROR_WARNING;
            } else if (crtl & CAN_ERR_CRTL_ACTIVE) {
                s->state = HAL_CAN_ERROR_ACTIVE;
            }
        }
    }
    if (cls & (CAN_ERR_PROT | CAN_ERR_BUSERROR)) {
        s->bus_errors++;
    }
    if (cls & CAN_ERR_TRX) {
        s->transceiver++;
    }
    if (cls & CAN_ERR_ACK) {
        s->no_ack++;
    }
    if (cls & CAN_ERR_RESTARTED) {
        s->restarts++;
        s->state = HAL_CAN_ERROR_ACTIVE;
    }
    if (cls & CAN_ERR_BUSOFF) {
        if (s->state != HAL_CAN_BUS_OFF) {
            s->bus_off_count++;
        }
        s->state = HAL_CAN_BUS_OFF;
    }
    if (cls & (CAN_ERR_CNT | CAN_ERR_CRTL)) {
        s->tx_error_counter = d[6];
        s->rx_error_counter = d[7];
    }
    return 0;
}

/* Read the ancillary data of one received message into slot s: timestamp and drop counter. */
static void read_cmsgs(struct msghdr *msg, hal_can_rx_slot *s)
{
    for (struct cmsghdr *cm = CMSG_FIRSTHDR(msg); cm != NULL; cm = CMSG_NXTHDR(msg, cm)) {
        if (cm->cmsg_level != SOL_SOCKET) {
            continue;
        }
        if (cm->cmsg_type == SO_RXQ_OVFL && cm->cmsg_len >= CMSG_LEN(sizeof(uint32_t))) {
            memcpy(&s->drops, CMSG_DATA(cm), sizeof(s->drops));
            s->has_drops = true;
        } else if (cm->cmsg_type == SO_TIMESTAMPING &&
                   cm->cmsg_len >= CMSG_LEN(sizeof(struct scm_timestamping))) {
            struct scm_timestamping ts;
            memcpy(&ts, CMSG_DATA(cm), sizeof(ts));
            /* ts[0]: software, ts[2]: raw hardware. */
            if (ts.ts[2].tv_sec != 0 || ts.ts[2].tv_nsec != 0) {
                s->time.kernel_ns = (int64_t)ts.ts[2].tv_sec * NS_PER_S + ts.ts[2].tv_nsec;
                s->time.hardware = true;
            } else if (ts.ts[0].tv_sec != 0 || ts.ts[0].tv_nsec != 0) {
                s->time.kernel_ns = (int64_t)ts.ts[0].tv_sec * NS_PER_S + ts.ts[0].tv_nsec;
            }
        } else if (cm->cmsg_type == SO_TIMESTAMPNS &&
                   cm->cmsg_len >= CMSG_LEN(sizeof(struct timespec))) {
            struct timespec ts;
            memcpy(&ts, CMSG_DATA(cm), sizeof(ts));
            s->time.kernel_ns = (int64_t)ts.tv_sec * NS_PER_S + ts.tv_nsec;
        }
    }
    /* Hardware clocks are not CLOCK_REALTIME: only software stamps are converted. */
    s->convert = s->time.kernel_ns != 0 && !s->time.hardware;
}

/* Copy one received kernel frame of len bytes (msg_flags of its message) into slot s. */
static void read_frame(const struct can_frame *cf, unsigned len, int msg_flags, hal_can_rx_slot *s)
{
    if (len != sizeof(*cf) || (msg_flags & MSG_TRUNC) ||
        ((cf->can_id & CAN_EFF_FLAG) && !(cf->can_id & CAN_ERR_FLAG))) {
        s->ignored = true;
        return;
    }
    og_co_frame *f = &s->frame;
    if (cf->can_id & CAN_ERR_FLAG) {
        f->id = cf->can_id & CAN_ERR_MASK;
        f->len = CAN_ERR_DLC;
        f->flags = OG_CO_FLAG_ERR;
        memcpy(f->data, cf->data, sizeof(f->data));
        return;
    }
    f->id = cf->can_id & CAN_SFF_MASK;
    f->len = cf->can_dlc > CAN_MAX_DLEN ? CAN_MAX_DLEN : cf->can_dlc;
    if (cf->can_id & CAN_RTR_FLAG) {
        f->flags = OG_CO_FLAG_RTR;
    } else {
        memcpy(f->data, cf->data, f->len);
    }
}

/* Take what the socket holds, up to HAL_CAN_RX_BATCH frames, into the empty ring with one
 * recvmmsg (MSG_DONTWAIT). Frames without a software timestamp get CLOCK_MONOTONIC read now (once
 * for the batch); the others are converted when returned. Returns the frames taken (0: none
 * queued) or -errno. */
static int rx_fill(hal_can *c)
{
    struct {
        struct can_frame cf;
        union {
            struct cmsghdr align;
            char buf[CMSG_SPACE(sizeof(struct scm_timestamping)) + CMSG_SPACE(sizeof(uint32_t)) +
                     CMSG_SPACE(sizeof(struct timespec))];
        } ctl;
    } raw[HAL_CAN_RX_BATCH];
    struct iovec iov[HAL_CAN_RX_BATCH];
    struct mmsghdr mm[HAL_CAN_RX_BATCH];
    memset(mm, 0, sizeof(mm));
    for (int i = 0; i < HAL_CAN_RX_BATCH; i++) {
        iov[i].iov_base = &raw[i].cf;
        iov[i].iov_len = sizeof(raw[i].cf);
        mm[i].msg_hdr.msg_iov = &iov[i];
        mm[i].msg_hdr.msg_iovlen = 1;
        mm[i].msg_hdr.msg_control = raw[i].ctl.buf;
        mm[i].msg_hdr.msg_controllen = sizeof(raw[i].ctl.buf);
    }
    c->status.syscalls++;
    int n = recvmmsg(c->fd, mm, HAL_CAN_RX_BATCH, MSG_DONTWAIT, NULL);
    if (n < 0) {
        return errno == EAGAIN || errno == EWOULDBLOCK ? 0 : -errno;
    }
    memset(c->rx, 0, (size_t)n * sizeof(c->rx[0]));
    c->rx_head = 0;
    c->rx_count = n;
    c->rx_mono_ns = 0;
    c->rx_real_ns = 0;
    int64_t now = 0;
    for (int i = 0; i < n; i++) {
        hal_can_rx_slot *s = &c->rx[i];
        read_cmsgs(&mm[i].msg_hdr, s);
        read_frame(&raw[i].cf, mm[i].msg_len, mm[i].msg_hdr.msg_flags, s);
        if (!s->convert && !s->ignored) {
            if (now == 0) {
                now = clock_read(c, CLOCK_MONOTONIC);
            }
            s->time.mono_ns = now;
        }
    }
    return n;
}

/* Widest bracket of two CLOCK_MONOTONIC readings around CLOCK_REALTIME taken as one instant
 * (two system calls: ~25 µs inside User-Mode Linux, ~50 ns natively); wider means the process
 * was preempted between them. */
#define RX_CLOCK_BRACKET_NS 100000

/* The batch's clock pair: CLOCK_REALTIME read between two CLOCK_MONOTONIC readings, paired with
 * their midpoint (reading one clock after the other would be early by a system call, and by any
 * preemption between them). A bracket wider than RX_CLOCK_BRACKET_NS is read again, at most
 * three times, the tightest kept: normally three readings, one more pair per retry. */
static void rx_read_clocks(hal_can *c)
{
    int64_t m1 = clock_read(c, CLOCK_MONOTONIC), best = -1;
    for (int k = 0; k < 3 && (best < 0 || best > RX_CLOCK_BRACKET_NS); k++) {
        int64_t r = clock_read(c, CLOCK_REALTIME);
        int64_t m2 = clock_read(c, CLOCK_MONOTONIC);
        if (best < 0 || m2 - m1 < best) {
            best = m2 - m1;
            c->rx_mono_ns = m1 + best / 2;
            c->rx_real_ns = r;
        }
        m1 = m2;
    }
}

/* CLOCK_MONOTONIC time of the CLOCK_REALTIME stamp kernel_ns of the current batch: the clocks
 * are read once per batch, at the first conversion, and the stamp's age subtracted. */
static int64_t rx_to_mono(hal_can *c, int64_t kernel_ns)
{
    if (c->rx_real_ns == 0) {
        rx_read_clocks(c);
    }
    int64_t age = c->rx_real_ns - kernel_ns;
    return c->rx_mono_ns - (age > 0 ? age : 0);
}

/* Wait until fd has events or *left runs out (left NULL: no bound); *left becomes the time still
 * left. The kernel's ppoll writes that back itself (glibc's wrapper hides it), so a wait reads no
 * clock; where the system call's timespec may differ from the C library's (32-bit long), the
 * library's ppoll and two clock readings do the same. Returns 1 ready, 0 timed out, -errno. */
static int wait_fd(hal_can *c, short events, struct timespec *left)
{
    struct pollfd p = {.fd = c->fd, .events = events};
    c->status.syscalls++;
#if defined(SYS_ppoll) && LONG_MAX > 0x7FFFFFFFL
    long r = syscall(SYS_ppoll, &p, 1UL, left, NULL, 0UL);
#else
    int64_t t0 = left != NULL ? clock_read(c, CLOCK_MONOTONIC) : 0;
    int r = ppoll(&p, 1, left, NULL);
    int e = errno;
    if (left != NULL) {
        int64_t rest = (int64_t)left->tv_sec * NS_PER_S + left->tv_nsec -
                       (clock_read(c, CLOCK_MONOTONIC) - t0);
        *left = ns_to_timespec(rest > 0 ? rest : 0);
    }
    errno = e;
#endif
    if (r < 0) {
        return -errno;
    }
    if (r > 0 && (p.revents & POLLNVAL)) {
        return -EBADF;
    }
    return r > 0 ? 1 : 0;
}

int hal_can_recv(hal_can *c, og_co_frame *f, int timeout_us, hal_can_rx_time *t)
{
    if (c == NULL || f == NULL) {
        return -EINVAL;
    }
    if (c->fd < 0) {
        return -EBADF;
    }
    struct timespec left = ns_to_timespec(timeout_us > 0 ? (int64_t)timeout_us * 1000 : 0);
    for (int pass = 0;; pass++) {
        /* From the ring, accounted for as if received now. */
        while (c->rx_count > 0) {
            const hal_can_rx_slot *s = &c->rx[c->rx_head++];
            c->rx_count--;
            if (s->has_drops) {
                c->status.rx_dropped = s->drops;
            }
            if (s->ignored) {
                c->status.rx_ignored++;
                continue;
            }
            *f = s->frame;
            if (t != NULL) {
                *t = s->time;
                if (s->convert) {
                    t->mono_ns = rx_to_mono(c, s->time.kernel_ns);
                }
            }
            if (f->flags & OG_CO_FLAG_ERR) {
                hal_can_decode_error(&c->status, f);
            } else {
                c->status.rx_frames++;
            }
            return 1;
        }
        /* The ring is empty. With a timeout, ppoll first (it returns at once when frames are
         * queued), then one recvmmsg: two system calls, not a recvmmsg that finds nothing, a
         * ppoll and another recvmmsg. A ppoll that said readable is not repeated before the
         * recvmmsg it announced. */
        if (timeout_us != 0 && pass == 0) {
            int w = wait_fd(c, POLLIN, timeout_us < 0 ? NULL : &left);
            if (w <= 0) {
                return w;
            }
        }
        int n = rx_fill(c);
        if (n < 0) {
            return n;
        }
        if (n > 0) {
            continue;
        }
        /* Nothing after all (or no timeout): wait for the socket, if there is time left. */
        if (timeout_us == 0 || (timeout_us > 0 && left.tv_sec == 0 && left.tv_nsec == 0)) {
            return 0;
        }
        int w = wait_fd(c, POLLIN, timeout_us < 0 ? NULL : &left);
        if (w <= 0) {
            return w;
        }
    }
}

int hal_can_recv_pending(const hal_can *c)
{
    if (c == NULL) {
        return -EINVAL;
    }
    int n = 0;
    for (int i = c->rx_head; i < c->rx_head + c->rx_count; i++) {
        n += !c->rx[i].ignored;
    }
    return n;
}

static bool frame_sendable(const og_co_frame *f)
{
    return f->id <= OG_CO_ID_MAX && f->len <= CAN_MAX_DLEN && (f->flags & ~OG_CO_FLAG_RTR) == 0;
}

int hal_can_send(hal_can *c, const og_co_frame *f)
{
    if (f == NULL) {
        return -EINVAL;
    }
    int r = hal_can_send_batch(c, f, 1);
    return r < 0 ? r : 0;
}

int hal_can_send_batch(hal_can *c, const og_co_frame *f, size_t n)
{
    if (c == NULL || (f == NULL && n > 0) || n > INT_MAX) {
        return -EINVAL;
    }
    for (size_t i = 0; i < n; i++) {
        if (!frame_sendable(&f[i])) {
            return -EINVAL;
        }
    }
    if (n == 0) {
        return 0;
    }
    if (c->fd < 0) {
        return -EBADF;
    }
    struct can_frame cf[HAL_CAN_TX_BATCH];
    struct iovec iov[HAL_CAN_TX_BATCH];
    struct mmsghdr mm[HAL_CAN_TX_BATCH];
    size_t sent = 0;
    int64_t deadline = -1;
    int64_t backoff_ns = 20000;
    while (sent < n) {
        /* The frames from the first one not sent on, in the kernel's format. */
        size_t k = n - sent < HAL_CAN_TX_BATCH ? n - sent : HAL_CAN_TX_BATCH;
        memset(cf, 0, k * sizeof(cf[0]));
        memset(mm, 0, k * sizeof(mm[0]));
        for (size_t i = 0; i < k; i++) {
            const og_co_frame *fi = &f[sent + i];
            cf[i].can_id = fi->id;
            cf[i].can_dlc = fi->len;
            if (fi->flags & OG_CO_FLAG_RTR) {
                cf[i].can_id |= CAN_RTR_FLAG;
            } else {
                memcpy(cf[i].data, fi->data, fi->len);
            }
            iov[i].iov_base = &cf[i];
            iov[i].iov_len = sizeof(cf[i]);
            mm[i].msg_hdr.msg_iov = &iov[i];
            mm[i].msg_hdr.msg_iovlen = 1;
        }
        c->status.syscalls++;
        int r = sendmmsg(c->fd, mm, (unsigned)k, MSG_DONTWAIT);
        if (r > 0) {
            sent += (size_t)r;
            c->status.tx_frames += (uint64_t)r;
            continue;
        }
        int e = r < 0 ? errno : EIO; /* sendmmsg sends at least one message or fails */
        if (e == EINTR) {
            continue;
        }
        if (e != ENOBUFS && e != EAGAIN && e != EWOULDBLOCK) {
            return sent > 0 ? (int)sent : -e;
        }
        int64_t now = clock_read(c, CLOCK_MONOTONIC);
        if (deadline < 0) {
            c->status.tx_full++;
            deadline = now + (int64_t)c->tx_wait_us * 1000;
        }
        if (now >= deadline) {
            c->status.tx_dropped += n - sent;
            return sent > 0 ? (int)sent : -ENOBUFS;
        }
        /* EAGAIN: the socket's send buffer is full and POLLOUT says when it drains. ENOBUFS:
         * the interface queue is full, which poll does not report (the socket stays writable),
         * so sleep a little, doubling up to 1 ms, and try again. */
        if (e == ENOBUFS) {
            int64_t step = deadline - now < backoff_ns ? deadline - now : backoff_ns;
            struct timespec ts = ns_to_timespec(step);
            c->status.syscalls++;
            nanosleep(&ts, NULL);
            backoff_ns = backoff_ns * 2 > 1000000 ? 1000000 : backoff_ns * 2;
        } else {
            struct timespec ts = ns_to_timespec(deadline - now);
            int w = wait_fd(c, POLLOUT, &ts);
            if (w < 0 && w != -EINTR) {
                return sent > 0 ? (int)sent : w;
            }
        }
    }
    return (int)sent;
}
