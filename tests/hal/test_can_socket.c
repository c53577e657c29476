/* test_can_socket.c - the SocketCAN HAL. Argument checks, error paths and error-frame decoding run
 * everywhere; the socket tests (loopback between two sockets, filters, timeouts, timestamps, the
 * receive drop counter, a full transmit queue, error frames through the kernel) need vcan0 and are
 * skipped without it. Run them with:  tools/vcan-run build/double-san/tests/hal/test_can_socket
 * Under tools/vcan-run (OG_VCAN set) a missing vcan0 is a failure, not a skip. */
#include "og_test.h"

#include <errno.h>
#include <fcntl.h>
#include <stdbool.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/socket.h>
#include <time.h>
#include <unistd.h>

#include <net/if.h>

#include <linux/can.h>
#include <linux/can/error.h>
#include <linux/can/raw.h>

#include "hal/linux/can_socket.h"
#include "hal/linux/periodic.h"

#define IFACE "vcan0"
#define MS 1000 /* microseconds */

/* ---- vcan0 available? ---------------------------------------------------------------------- */

static int vcan_rc = 1; /* 1: not probed yet; else hal_can_open's result on IFACE */

static void need_vcan(void)
{
    if (vcan_rc == 1) {
        hal_can c;
        vcan_rc = hal_can_open(&c, IFACE);
        hal_can_close(&c);
        if (vcan_rc != 0) {
            print_message("[ INFO     ] %s unavailable (%s): the socket tests are skipped; run "
                          "this program through tools/vcan-run\n",
                          IFACE, strerror(-vcan_rc));
        }
    }
    if (vcan_rc != 0) {
        if (getenv("OG_VCAN") != NULL) {
            print_error("OG_VCAN=%s (tools/vcan-run) but %s cannot be opened: %s\n",
                        getenv("OG_VCAN"), IFACE, strerror(-vcan_rc));
            fail();
        }
        skip();
    }
}

static void open2(hal_can *a, hal_can *b)
{
    assert_int_equal(hal_can_open(a, IFACE), 0);
    assert_int_equal(hal_can_open(b, IFACE), 0);
    /* Nothing left over from an earlier test or another program. */
    og_co_frame f;
    while (hal_can_recv(b, &f, 0, NULL) == 1) {
    }
    memset(&b->status, 0, sizeof(b->status));
}

static og_co_frame frame(uint32_t id, uint8_t len, uint8_t first)
{
    og_co_frame f;
    memset(&f, 0, sizeof(f));
    f.id = id;
    f.len = len;
    for (int i = 0; i < len && i < 8; i++) { /* len 9: an invalid frame, for the checks */
        f.data[i] = (uint8_t)(first + i);
    }
    return f;
}

static void assert_frame_equal(const og_co_frame *got, const og_co_frame *want)
{
    assert_int_equal(got->id, want->id);
    assert_int_equal(got->len, want->len);
    assert_int_equal(got->flags, want->flags);
    if (!(want->flags & OG_CO_FLAG_RTR)) {
        assert_memory_equal(got->data, want->data, want->len);
    }
}

/* Lowest free descriptor: equal before and after shows that nothing leaked. */
static int lowest_free_fd(void)
{
    int fd = dup(0 /* any open descriptor works; stdin may be closed */);
    if (fd < 0) {
        fd = open("/dev/null", O_RDONLY);
    }
    assert_true(fd >= 0);
    close(fd);
    return fd;
}

/* ---- everywhere ---------------------------------------------------------------------------- */

static void test_open_refuses_bad_arguments(void **state)
{
    (void)state;
    hal_can c;
    c.fd = 42;
    assert_int_equal(hal_can_open(NULL, IFACE), -EINVAL);
    assert_int_equal(hal_can_open(&c, NULL), -EINVAL);
    assert_int_equal(c.fd, -1);
    assert_int_equal(hal_can_open(&c, ""), -EINVAL);
    assert_int_equal(hal_can_open(&c, "a-name-too-long0"), -EINVAL); /* 16 chars: IFNAMSIZ */
    assert_int_equal(c.fd, -1);
}

static void test_open_of_a_missing_interface_is_enodev(void **state)
{
    (void)state;
    hal_can c;
    int before = lowest_free_fd();
    assert_int_equal(hal_can_open(&c, "og-nosuch0"), -ENODEV);
    assert_int_equal(c.fd, -1);
    assert_int_equal(lowest_free_fd(), before);
}

static void test_open_of_a_non_can_interface_fails_and_closes(void **state)
{
    (void)state;
    hal_can c;
    int before = lowest_free_fd();
    int rc = hal_can_open(&c, "lo");
    /* Without SocketCAN the socket fails; with it, bind refuses a non-CAN device. */
    if (rc != -EAFNOSUPPORT && rc != -ENODEV) {
        print_error("hal_can_open(lo) = %d (%s)\n", rc, strerror(-rc));
        fail();
    }
    assert_int_equal(c.fd, -1);
    assert_int_equal(lowest_free_fd(), before);
}

static void test_a_closed_handle_refuses_work_and_closes_twice(void **state)
{
    (void)state;
    hal_can c;
    hal_can_open(&c, "og-nosuch0");
    og_co_frame f = frame(0x181, 2, 1);
    hal_can_filter flt = {0x181, 0x7FF};
    hal_can_status s;
    assert_int_equal(hal_can_send(&c, &f), -EBADF);
    assert_int_equal(hal_can_recv(&c, &f, 0, NULL), -EBADF);
    assert_int_equal(hal_can_set_filters(&c, &flt, 1), -EBADF);
    assert_int_equal(hal_can_set_error_mask(&c, HAL_CAN_ERR_DEFAULT), -EBADF);
    assert_int_equal(hal_can_get_status(&c, &s), 0);
    assert_int_equal(hal_can_close(&c), 0);
    assert_int_equal(hal_can_close(&c), 0);
    assert_int_equal(hal_can_close(NULL), -EINVAL);
}

static void test_every_function_checks_its_arguments(void **state)
{
    (void)state;
    hal_can c;
    hal_can_open(&c, "og-nosuch0");
    og_co_frame f = frame(0x800, 1, 0);
    assert_int_equal(hal_can_send(&c, &f), -EINVAL); /* 12-bit id */
    f = frame(0x181, 9, 0);
    assert_int_equal(hal_can_send(&c, &f), -EINVAL); /* 9 bytes */
    f = frame(0x181, 1, 0);
    f.flags = OG_CO_FLAG_ERR;
    assert_int_equal(hal_can_send(&c, &f), -EINVAL); /* error frames are not sent */
    assert_int_equal(hal_can_send(&c, NULL), -EINVAL);
    assert_int_equal(hal_can_send(NULL, &f), -EINVAL);
    assert_int_equal(hal_can_recv(&c, NULL, 0, NULL), -EINVAL);
    assert_int_equal(hal_can_recv(NULL, &f, 0, NULL), -EINVAL);
    hal_can_filter bad_id = {0x800, 0x7FF}, bad_mask = {0x100, 0xFFF};
    hal_can_filter many[HAL_CAN_MAX_FILTERS + 1];
    memset(many, 0, sizeof(many));
    assert_int_equal(hal_can_set_filters(&c, NULL, 1), -EINVAL);
    assert_int_equal(hal_can_set_filters(&c, &bad_id, 1), -EINVAL);
    assert_int_equal(hal_can_set_filters(&c, &bad_mask, 1), -EINVAL);
    assert_int_equal(hal_can_set_filters(&c, many, HAL_CAN_MAX_FILTERS + 1), -EINVAL);
    assert_int_equal(hal_can_set_filters(NULL, many, 1), -EINVAL);
    assert_int_equal(hal_can_set_error_mask(&c, 0xFFFFFFFFu), -EINVAL);
    assert_int_equal(hal_can_set_tx_wait(&c, -1), -EINVAL);
    assert_int_equal(hal_can_set_tx_wait(&c, 0), 0);
    assert_int_equal(hal_can_set_tx_wait(NULL, 10), -EINVAL);
    hal_can_status s;
    assert_int_equal(hal_can_get_status(NULL, &s), -EINVAL);
    assert_int_equal(hal_can_get_status(&c, NULL), -EINVAL);
}

static og_co_frame err_frame(uint32_t classes, uint8_t crtl, uint8_t txc, uint8_t rxc)
{
    og_co_frame f;
    memset(&f, 0, sizeof(f));
    f.id = classes;
    f.len = 8;
    f.flags = OG_CO_FLAG_ERR;
    f.data[1] = crtl;
    f.data[6] = txc;
    f.data[7] = rxc;
    return f;
}

static void test_error_frames_drive_the_fault_confinement_state(void **state)
{
    (void)state;
    hal_can_status s;
    memset(&s, 0, sizeof(s));
    og_co_frame f = err_frame(CAN_ERR_CRTL | CAN_ERR_CNT, CAN_ERR_CRTL_RX_WARNING, 10, 97);
    assert_int_equal(hal_can_decode_error(&s, &f), 0);
    assert_int_equal(s.state, HAL_CAN_ERROR_WARNING);
    assert_int_equal(s.rx_error_counter, 97);
    assert_int_equal(s.tx_error_counter, 10);
    f = err_frame(CAN_ERR_CRTL | CAN_ERR_CNT, CAN_ERR_CRTL_TX_PASSIVE, 130, 97);
    hal_can_decode_error(&s, &f);
    assert_int_equal(s.state, HAL_CAN_ERROR_PASSIVE);
    assert_int_equal(s.tx_error_counter, 130);
    /* Back down to warning, then bus-off; controller messages do not leave bus-off... */
    f = err_frame(CAN_ERR_CRTL, CAN_ERR_CRTL_TX_WARNING, 120, 0);
    hal_can_decode_error(&s, &f);
    assert_int_equal(s.state, HAL_CAN_ERROR_WARNING);
    f = err_frame(CAN_ERR_BUSOFF, 0, 0, 0);
    hal_can_decode_error(&s, &f);
    hal_can_decode_error(&s, &f);
    assert_int_equal(s.state, HAL_CAN_BUS_OFF);
    assert_int_equal(s.bus_off_count, 1);
    f = err_frame(CAN_ERR_CRTL, CAN_ERR_CRTL_ACTIVE, 0, 0);
    hal_can_decode_error(&s, &f);
    assert_int_equal(s.state, HAL_CAN_BUS_OFF);
    /* ...a restart does. */
    f = err_frame(CAN_ERR_RESTARTED, 0, 0, 0);
    hal_can_decode_error(&s, &f);
    assert_int_equal(s.state, HAL_CAN_ERROR_ACTIVE);
    assert_int_equal(s.restarts, 1);
    f = err_frame(CAN_ERR_CRTL, CAN_ERR_CRTL_TX_PASSIVE, 128, 0);
    hal_can_decode_error(&s, &f);
    f = err_frame(CAN_ERR_CRTL, CAN_ERR_CRTL_ACTIVE, 0, 0);
    hal_can_decode_error(&s, &f);
    assert_int_equal(s.state, HAL_CAN_ERROR_ACTIVE);
    assert_int_equal(s.error_frames, 9);
    assert_int_equal(s.last_error, CAN_ERR_CRTL);
    assert_string_equal(hal_can_state_name(HAL_CAN_BUS_OFF), "bus-off");
    assert_string_equal(hal_can_state_name(HAL_CAN_ERROR_PASSIVE), "error-passive");
}

static void test_error_classes_are_counted(void **state)
{
    (void)state;
    hal_can_status s;
    memset(&s, 0, sizeof(s));
    og_co_frame f = err_frame(CAN_ERR_TX_TIMEOUT, 0, 0, 0);
    hal_can_decode_error(&s, &f);
    f = err_frame(CAN_ERR_ACK | CAN_ERR_BUSERROR, 0, 0, 0);
    hal_can_decode_error(&s, &f);
    f = err_frame(CAN_ERR_PROT | CAN_ERR_LOSTARB | CAN_ERR_TRX, 0, 0, 0);
    hal_can_decode_error(&s, &f);
    f = err_frame(CAN_ERR_CRTL, CAN_ERR_CRTL_RX_OVERFLOW, 0, 0);
    hal_can_decode_error(&s, &f);
    assert_int_equal(s.tx_timeouts, 1);
    assert_int_equal(s.no_ack, 1);
    assert_int_equal(s.bus_errors, 2);
    assert_int_equal(s.lost_arbitration, 1);
    assert_int_equal(s.transceiver, 1);
    assert_int_equal(s.ctrl_overflows, 1);
    assert_int_equal(s.state, HAL_CAN_ERROR_ACTIVE);
    assert_int_equal(s.error_frames, 4);
    f = frame(0x81, 8, 0); /* an EMCY data frame is not an error frame */
    assert_int_equal(hal_can_decode_error(&s, &f), -EINVAL);
    assert_int_equal(hal_can_decode_error(NULL, &f), -EINVAL);
    assert_int_equal(hal_can_decode_error(&s, NULL), -EINVAL);
    assert_int_equal(s.error_frames, 4);
}

/* ---- on vcan0 ------------------------------------------------------------------------------ */

static void test_frames_loop_back_between_two_sockets(void **state)
{
    (void)state;
    need_vcan();
    hal_can a, b;
    open2(&a, &b);
    og_co_frame tx[4] = {frame(0x181, 8, 0x10), frame(0x080, 0, 0), frame(0x7FF, 3, 0xFD),
                         frame(0x701, 1, 0)};
    tx[3].flags = OG_CO_FLAG_RTR; /* remote request for 1 byte */
    for (int i = 0; i < 4; i++) {
        int64_t before = hal_periodic_now_ns();
        assert_int_equal(hal_can_send(&a, &tx[i]), 0);
        og_co_frame rx;
        hal_can_rx_time t;
        assert_int_equal(hal_can_recv(&b, &rx, 1000 * MS, &t), 1);
        int64_t after = hal_periodic_now_ns();
        assert_frame_equal(&rx, &tx[i]);
        if (b.timestamping) {
            assert_true(t.kernel_ns > 0);
        }
        /* The receive time lies between the send and the return (5 ms slack: the conversion
         * from CLOCK_REALTIME reads two clocks). */
        assert_in_range(t.mono_ns, before - 5000000, after + 5000000);
    }
    og_co_frame rx;
    assert_int_equal(hal_can_recv(&a, &rx, 0, NULL), 0); /* own frames are not received */
    assert_int_equal(a.status.tx_frames, 4);
    assert_int_equal(b.status.rx_frames, 4);
    assert_int_equal(b.status.rx_dropped, 0);
    hal_can_close(&a);
    hal_can_close(&b);
}

static void test_receive_timestamps_never_go_back(void **state)
{
    (void)state;
    need_vcan();
    hal_can a, b;
    open2(&a, &b);
    if (!b.timestamping) {
        print_message("[ INFO     ] the kernel refused SO_TIMESTAMPING and SO_TIMESTAMPNS\n");
        skip();
    }
    int64_t prev = 0;
    for (int i = 0; i < 100; i++) {
        og_co_frame tx = frame(0x180 + (uint32_t)(i % 3), 4, (uint8_t)i), rx;
        hal_can_rx_time t;
        assert_int_equal(hal_can_send(&a, &tx), 0);
        if (i % 10 == 9) {
            /* Read in bursts: the stamps are the kernel's, not the reading's. */
            for (int k = 0; k < 10; k++) {
                assert_int_equal(hal_can_recv(&b, &rx, 1000 * MS, &t), 1);
                assert_true(t.kernel_ns >= prev);
                prev = t.kernel_ns;
            }
        }
    }
    assert_int_equal(b.status.rx_frames, 100);
    hal_can_close(&a);
    hal_can_close(&b);
}

static void test_kernel_filters_drop_unwanted_ids(void **state)
{
    (void)state;
    need_vcan();
    hal_can a, b;
    open2(&a, &b);
    hal_can_filter f[2] = {{0x181, 0x7FF}, {0x200, 0x780}}; /* 0x181; 0x200..0x27F */
    assert_int_equal(hal_can_set_filters(&b, f, 2), 0);
    const uint32_t ids[] = {0x181, 0x182, 0x205, 0x300, 0x080, 0x27F, 0x280, 0x581};
    for (size_t i = 0; i < sizeof(ids) / sizeof(ids[0]); i++) {
        og_co_frame tx = frame(ids[i], 2, (uint8_t)i);
        assert_int_equal(hal_can_send(&a, &tx), 0);
    }
    og_co_frame rx;
    const uint32_t want[] = {0x181, 0x205, 0x27F};
    for (size_t i = 0; i < 3; i++) {
        assert_int_equal(hal_can_recv(&b, &rx, 1000 * MS, NULL), 1);
        assert_int_equal(rx.id, want[i]);
    }
    assert_int_equal(hal_can_recv(&b, &rx, 20 * MS, NULL), 0);
    /* No filter: nothing; {0, 0}: everything. */
    assert_int_equal(hal_can_set_filters(&b, NULL, 0), 0);
    og_co_frame tx = frame(0x181, 1, 0);
    assert_int_equal(hal_can_send(&a, &tx), 0);
    assert_int_equal(hal_can_recv(&b, &rx, 20 * MS, NULL), 0);
    hal_can_filter all = {0, 0};
    assert_int_equal(hal_can_set_filters(&b, &all, 1), 0);
    tx = frame(0x555, 1, 0);
    assert_int_equal(hal_can_send(&a, &tx), 0);
    assert_int_equal(hal_can_recv(&b, &rx, 1000 * MS, NULL), 1);
    assert_int_equal(rx.id, 0x555);
    hal_can_close(&a);
    hal_can_close(&b);
}

/* A raw socket of the test's own on IFACE, for frames the HAL never sends. */
static int raw_socket(void)
{
    int fd = socket(PF_CAN, SOCK_RAW, CAN_RAW);
    assert_true(fd >= 0);
    struct sockaddr_can addr;
    memset(&addr, 0, sizeof(addr));
    addr.can_family = AF_CAN;
    addr.can_ifindex = (int)if_nametoindex(IFACE);
    assert_int_equal(bind(fd, (struct sockaddr *)&addr, sizeof(addr)), 0);
    return fd;
}

static void test_29_bit_frames_never_arrive(void **state)
{
    (void)state;
    need_vcan();
    hal_can a, b;
    open2(&a, &b);
    int fd = raw_socket();
    struct can_frame cf;
    memset(&cf, 0, sizeof(cf));
    cf.can_id = 0x181 | CAN_EFF_FLAG;
    cf.can_dlc = 1;
    assert_int_equal(write(fd, &cf, sizeof(cf)), (ssize_t)sizeof(cf));
    og_co_frame tx = frame(0x182, 1, 7), rx;
    assert_int_equal(hal_can_send(&a, &tx), 0);
    assert_int_equal(hal_can_recv(&b, &rx, 1000 * MS, NULL), 1);
    assert_int_equal(rx.id, 0x182);
    close(fd);
    hal_can_close(&a);
    hal_can_close(&b);
}

static void test_receive_times_out(void **state)
{
    (void)state;
    need_vcan();
    hal_can b;
    assert_int_equal(hal_can_open(&b, IFACE), 0);
    hal_can_set_filters(&b, NULL, 0);
    og_co_frame rx;
    int64_t t0 = hal_periodic_now_ns();
    assert_int_equal(hal_can_recv(&b, &rx, 30 * MS, NULL), 0);
    assert_true(hal_periodic_now_ns() - t0 >= 30000000);
    assert_int_equal(hal_can_recv(&b, &rx, 0, NULL), 0);
    hal_can_close(&b);
}

static void test_receive_queue_overflow_is_counted(void **state)
{
    (void)state;
    need_vcan();
    hal_can a, b;
    open2(&a, &b);
    int small = 1; /* the kernel raises it to its minimum: a few frames */
    assert_int_equal(setsockopt(b.fd, SOL_SOCKET, SO_RCVBUF, &small, sizeof(small)), 0);
    const int n = 300;
    for (int i = 0; i < n; i++) {
        og_co_frame tx = frame(0x181, 8, (uint8_t)i);
        assert_int_equal(hal_can_send(&a, &tx), 0);
    }
    og_co_frame rx;
    int got = 0;
    while (hal_can_recv(&b, &rx, 0, NULL) == 1) {
        got++;
    }
    /* The queued frames carry the drop count of their enqueueing; the next one tells the rest. */
    og_co_frame last = frame(0x181, 1, 0xAA);
    assert_int_equal(hal_can_send(&a, &last), 0);
    assert_int_equal(hal_can_recv(&b, &rx, 1000 * MS, NULL), 1);
    assert_int_equal(rx.data[0], 0xAA);
    got++;
    print_message("[ INFO     ] %d frames sent, %d received, %u dropped by the kernel\n", n + 1,
                  got, b.status.rx_dropped);
    assert_true(b.status.rx_dropped > 0);
    assert_int_equal((uint32_t)got + b.status.rx_dropped, (uint32_t)n + 1);
    hal_can_close(&a);
    hal_can_close(&b);
}

static bool plug_installed;

static int teardown_qdisc(void **state)
{
    (void)state;
    if (plug_installed && system("tc qdisc del dev " IFACE " root >/dev/null 2>&1") != 0) {
        print_message("[ INFO     ] tc qdisc del dev " IFACE " root failed\n");
    }
    plug_installed = false;
    return 0;
}

static void test_a_full_transmit_queue_is_waited_for_then_dropped(void **state)
{
    (void)state;
    need_vcan();
    const char *owned = getenv("OG_VCAN_OWNED");
    if (owned == NULL || strcmp(owned, "1") != 0 || geteuid() != 0) {
        print_message("[ INFO     ] the full-queue test needs root and a private %s "
                      "(OG_VCAN_OWNED=1, set by tools/vcan-run when it created it)\n",
                      IFACE);
        skip();
    }
    /* A plug qdisc that holds 48 bytes: three frames, then the queue is full (ENOBUFS). */
    if (system("tc qdisc replace dev " IFACE " root plug limit 48 >/dev/null 2>&1") != 0) {
        print_message("[ INFO     ] tc qdisc plug unavailable (iproute2, sch_plug): skipped\n");
        skip();
    }
    plug_installed = true;
    hal_can a, b;
    open2(&a, &b);
    assert_int_equal(hal_can_set_tx_wait(&a, 2 * MS), 0);
    for (int i = 0; i < 3; i++) {
        og_co_frame tx = frame(0x201, 2, (uint8_t)(10 * i));
        assert_int_equal(hal_can_send(&a, &tx), 0);
    }
    og_co_frame tx = frame(0x201, 2, 30), rx;
    int64_t t0 = hal_periodic_now_ns();
    assert_int_equal(hal_can_send(&a, &tx), -ENOBUFS);
    assert_true(hal_periodic_now_ns() - t0 >= 2000000);
    assert_int_equal(a.status.tx_full, 1);
    assert_int_equal(a.status.tx_dropped, 1);
    /* Room comes back while waiting: the frame goes. */
    assert_int_equal(hal_can_set_tx_wait(&a, 5000 * MS), 0);
    assert_int_equal(system("(sleep 0.2; tc qdisc change dev " IFACE
                            " root plug release_indefinite) >/dev/null 2>&1 &"),
                     0);
    t0 = hal_periodic_now_ns();
    tx = frame(0x201, 2, 40);
    assert_int_equal(hal_can_send(&a, &tx), 0);
    assert_true(hal_periodic_now_ns() - t0 >= 100000000);
    assert_int_equal(a.status.tx_full, 2);
    assert_int_equal(a.status.tx_dropped, 1);
    assert_int_equal(a.status.tx_frames, 4);
    /* vcan has no echo of its own: the CAN core loops a frame back to local sockets when the
     * queue took it, so the receiver saw the three queued ones at once, never the dropped one. */
    const uint8_t want[] = {0, 10, 20, 40};
    for (int i = 0; i < 4; i++) {
        assert_int_equal(hal_can_recv(&b, &rx, 1000 * MS, NULL), 1);
        assert_int_equal(rx.data[0], want[i]);
    }
    hal_can_close(&a);
    hal_can_close(&b);
}

static void send_err(int fd, uint32_t classes, uint8_t crtl, uint8_t txc, uint8_t rxc)
{
    struct can_frame cf;
    memset(&cf, 0, sizeof(cf));
    cf.can_id = CAN_ERR_FLAG | classes;
    cf.can_dlc = CAN_ERR_DLC;
    cf.data[1] = crtl;
    cf.data[6] = txc;
    cf.data[7] = rxc;
    if (write(fd, &cf, sizeof(cf)) != (ssize_t)sizeof(cf)) {
        print_message("[ INFO     ] the kernel refuses to send a synthetic error frame: %s\n",
                      strerror(errno));
        close(fd);
        skip();
    }
}

static void test_error_frames_from_the_kernel_are_decoded(void **state)
{
    (void)state;
    need_vcan();
    hal_can b;
    assert_int_equal(hal_can_open(&b, IFACE), 0);
    int fd = raw_socket();
    og_co_frame rx;
    send_err(fd, CAN_ERR_CRTL | CAN_ERR_CNT, CAN_ERR_CRTL_TX_PASSIVE, 135, 7);
    assert_int_equal(hal_can_recv(&b, &rx, 1000 * MS, NULL), 1);
    assert_int_equal(rx.flags, OG_CO_FLAG_ERR);
    assert_int_equal(rx.id, CAN_ERR_CRTL | CAN_ERR_CNT);
    assert_int_equal(rx.len, 8);
    assert_int_equal(rx.data[1], CAN_ERR_CRTL_TX_PASSIVE);
    assert_int_equal(b.status.state, HAL_CAN_ERROR_PASSIVE);
    assert_int_equal(b.status.tx_error_counter, 135);
    assert_int_equal(b.status.rx_error_counter, 7);
    send_err(fd, CAN_ERR_BUSOFF, 0, 0, 0);
    send_err(fd, CAN_ERR_TX_TIMEOUT, 0, 0, 0);
    for (int i = 0; i < 2; i++) {
        assert_int_equal(hal_can_recv(&b, &rx, 1000 * MS, NULL), 1);
    }
    assert_int_equal(b.status.state, HAL_CAN_BUS_OFF);
    assert_int_equal(b.status.tx_timeouts, 1);
    /* Missing ACKs are not in the default mask... */
    send_err(fd, CAN_ERR_ACK, 0, 0, 0);
    assert_int_equal(hal_can_recv(&b, &rx, 20 * MS, NULL), 0);
    /* ...until asked for. */
    assert_int_equal(hal_can_set_error_mask(&b, HAL_CAN_ERR_DEFAULT | CAN_ERR_ACK), 0);
    send_err(fd, CAN_ERR_ACK, 0, 0, 0);
    send_err(fd, CAN_ERR_RESTARTED, 0, 0, 0);
    for (int i = 0; i < 2; i++) {
        assert_int_equal(hal_can_recv(&b, &rx, 1000 * MS, NULL), 1);
    }
    assert_int_equal(b.status.no_ack, 1);
    assert_int_equal(b.status.state, HAL_CAN_ERROR_ACTIVE);
    assert_int_equal(b.status.restarts, 1);
    assert_int_equal(b.status.error_frames, 5);
    assert_int_equal(b.status.rx_frames, 0);
    close(fd);
    hal_can_close(&b);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_open_refuses_bad_arguments),
        cmocka_unit_test(test_open_of_a_missing_interface_is_enodev),
        cmocka_unit_test(test_open_of_a_non_can_interface_fails_and_closes),
        cmocka_unit_test(test_a_closed_handle_refuses_work_and_closes_twice),
        cmocka_unit_test(test_every_function_checks_its_arguments),
        cmocka_unit_test(test_error_frames_drive_the_fault_confinement_state),
        cmocka_unit_test(test_error_classes_are_counted),
        cmocka_unit_test(test_frames_loop_back_between_two_sockets),
        cmocka_unit_test(test_receive_timestamps_never_go_back),
        cmocka_unit_test(test_kernel_filters_drop_unwanted_ids),
        cmocka_unit_test(test_29_bit_frames_never_arrive),
        cmocka_unit_test(test_receive_times_out),
        cmocka_unit_test(test_receive_queue_overflow_is_counted),
        cmocka_unit_test_teardown(test_a_full_transmit_queue_is_waited_for_then_dropped,
                                  teardown_qdisc),
        cmocka_unit_test(test_error_frames_from_the_kernel_are_decoded),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
