/* can_socket.c - Linux SocketCAN HAL (see can_socket.h). */
#define _GNU_SOURCE /* ppoll: waits with microsecond timeouts */
#include "hal/linux/can_socket.h"

#include <errno.h>
#include <fcntl.h>
#include <poll.h>
#include <string.h>
#include <sys/socket.h>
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

/* Read the ancillary data of one received message into *t and the drop counter. */
static void read_cmsgs(hal_can *c, struct msghdr *msg, hal_can_rx_time *t)
{
    t->kernel_ns = 0;
    t->hardware = false;
    for (struct cmsghdr *cm = CMSG_FIRSTHDR(msg); cm != NULL; cm = CMSG_NXTHDR(msg, cm)) {
        if (cm->cmsg_level != SOL_SOCKET) {
            continue;
        }
        if (cm->cmsg_type == SO_RXQ_OVFL && cm->cmsg_len >= CMSG_LEN(sizeof(uint32_t))) {
            uint32_t drops;
            memcpy(&drops, CMSG_DATA(cm), sizeof(drops));
            c->status.rx_dropped = drops;
        } else if (cm->cmsg_type == SO_TIMESTAMPING &&
                   cm->cmsg_len >= CMSG_LEN(sizeof(struct scm_timestamping))) {
            struct scm_timestamping ts;
            memcpy(&ts, CMSG_DATA(cm), sizeof(ts));
            /* ts[0]: software, ts[2]: raw hardware. */
            if (ts.ts[2].tv_sec != 0 || ts.ts[2].tv_nsec != 0) {
                t->kernel_ns = (int64_t)ts.ts[2].tv_sec * NS_PER_S + ts.ts[2].tv_nsec;
                t->hardware = true;
            } else if (ts.ts[0].tv_sec != 0 || ts.ts[0].tv_nsec != 0) {
                t->kernel_ns = (int64_t)ts.ts[0].tv_sec * NS_PER_S + ts.ts[0].tv_nsec;
            }
        } else if (cm->cmsg_type == SO_TIMESTAMPNS &&
                   cm->cmsg_len >= CMSG_LEN(sizeof(struct timespec))) {
            struct timespec ts;
            memcpy(&ts, CMSG_DATA(cm), sizeof(ts));
            t->kernel_ns = (int64_t)ts.tv_sec * NS_PER_S + ts.tv_nsec;
        }
    }
    int64_t mono = clock_ns(CLOCK_MONOTONIC);
    if (t->kernel_ns != 0 && !t->hardware) {
        /* Same instant on the monotonic clock: subtract the age of the timestamp. */
        int64_t age = clock_ns(CLOCK_REALTIME) - t->kernel_ns;
        t->mono_ns = mono - (age > 0 ? age : 0);
    } else {
        t->mono_ns = mono; /* hardware clocks are not CLOCK_REALTIME: no conversion */
    }
}

/* Wait until fd has events or the deadline (CLOCK_MONOTONIC ns; < 0: none) passes. Returns 1
 * ready, 0 timed out, -errno. */
static int wait_fd(int fd, short events, int64_t deadline_ns)
{
    struct pollfd p = {.fd = fd, .events = events};
    struct timespec ts, *tp = NULL;
    if (deadline_ns >= 0) {
        int64_t left = deadline_ns - clock_ns(CLOCK_MONOTONIC);
        ts = ns_to_timespec(left > 0 ? left : 0);
        tp = &ts;
    }
    int r = ppoll(&p, 1, tp, NULL);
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
    int64_t deadline = timeout_us < 0 ? -1
                                      : clock_ns(CLOCK_MONOTONIC) + (int64_t)timeout_us * 1000;
    for (;;) {
        struct can_frame cf;
        struct iovec iov = {.iov_base = &cf, .iov_len = sizeof(cf)};
        union {
            struct cmsghdr align;
            char buf[CMSG_SPACE(sizeof(struct scm_timestamping)) + CMSG_SPACE(sizeof(uint32_t)) +
                     CMSG_SPACE(sizeof(struct timespec))];
        } ctl;
        struct msghdr msg;
        memset(&msg, 0, sizeof(msg));
        msg.msg_iov = &iov;
        msg.msg_iovlen = 1;
        msg.msg_control = ctl.buf;
        msg.msg_controllen = sizeof(ctl.buf);
        ssize_t n = recvmsg(c->fd, &msg, MSG_DONTWAIT);
        if (n < 0) {
            if (errno != EAGAIN && errno != EWOULDBLOCK && errno != EINTR) {
                return -errno;
            }
            if (errno == EINTR) {
                return -EINTR;
            }
            if (deadline >= 0 && clock_ns(CLOCK_MONOTONIC) >= deadline) {
                return 0;
            }
            int w = wait_fd(c->fd, POLLIN, deadline);
            if (w < 0) {
                return w;
            }
            if (w == 0) {
                return 0;
            }
            continue;
        }
        hal_can_rx_time tmp;
        read_cmsgs(c, &msg, t != NULL ? t : &tmp);
        if ((size_t)n != sizeof(cf) || (msg.msg_flags & MSG_TRUNC) ||
            ((cf.can_id & CAN_EFF_FLAG) && !(cf.can_id & CAN_ERR_FLAG))) {
            c->status.rx_ignored++;
            continue;
        }
        memset(f, 0, sizeof(*f));
        if (cf.can_id & CAN_ERR_FLAG) {
            f->id = cf.can_id & CAN_ERR_MASK;
            f->len = CAN_ERR_DLC;
            f->flags = OG_CO_FLAG_ERR;
            memcpy(f->data, cf.data, sizeof(f->data));
            hal_can_decode_error(&c->status, f);
            return 1;
        }
        f->id = cf.can_id & CAN_SFF_MASK;
        f->len = cf.can_dlc > CAN_MAX_DLEN ? CAN_MAX_DLEN : cf.can_dlc;
        if (cf.can_id & CAN_RTR_FLAG) {
            f->flags = OG_CO_FLAG_RTR;
        } else {
            memcpy(f->data, cf.data, f->len);
        }
        c->status.rx_frames++;
        return 1;
    }
}

int hal_can_send(hal_can *c, const og_co_frame *f)
{
    if (c == NULL || f == NULL || f->id > OG_CO_ID_MAX || f->len > CAN_MAX_DLEN ||
        (f->flags & ~OG_CO_FLAG_RTR) != 0) {
        return -EINVAL;
    }
    if (c->fd < 0) {
        return -EBADF;
    }
    struct can_frame cf;
    memset(&cf, 0, sizeof(cf));
    cf.can_id = f->id;
    cf.can_dlc = f->len;
    if (f->flags & OG_CO_FLAG_RTR) {
        cf.can_id |= CAN_RTR_FLAG;
    } else {
        memcpy(cf.data, f->data, f->len);
    }
    int64_t deadline = -1;
    int64_t backoff_ns = 20000;
    for (;;) {
        ssize_t n = write(c->fd, &cf, sizeof(cf));
        if (n == (ssize_t)sizeof(cf)) {
            c->status.tx_frames++;
            return 0;
        }
        if (n >= 0) {
            return -EIO; /* a raw CAN socket never writes part of a frame */
        }
        int e = errno;
        if (e == EINTR) {
            continue;
        }
        if (e != ENOBUFS && e != EAGAIN && e != EWOULDBLOCK) {
            return -e;
        }
        int64_t now = clock_ns(CLOCK_MONOTONIC);
        if (deadline < 0) {
            c->status.tx_full++;
            deadline = now + (int64_t)c->tx_wait_us * 1000;
        }
        if (now >= deadline) {
            c->status.tx_dropped++;
            return -ENOBUFS;
        }
        /* EAGAIN: the socket's send buffer is full and POLLOUT says when it drains. ENOBUFS:
         * the interface queue is full, which poll does not report (the socket stays writable),
         * so sleep a little, doubling up to 1 ms, and try again. */
        if (e == ENOBUFS) {
            int64_t step = deadline - now < backoff_ns ? deadline - now : backoff_ns;
            struct timespec ts = ns_to_timespec(step);
            nanosleep(&ts, NULL);
            backoff_ns = backoff_ns * 2 > 1000000 ? 1000000 : backoff_ns * 2;
        } else {
            int w = wait_fd(c->fd, POLLOUT, deadline);
            if (w < 0 && w != -EINTR) {
                return w;
            }
        }
    }
}
