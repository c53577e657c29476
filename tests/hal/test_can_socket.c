/* test_can_socket.c - the SocketCAN HAL. Argument checks, error paths and error-frame decoding run
 * everywhere; the socket tests (loopback between two sockets, batches sent and received, system
 * calls counted, filters, timeouts, timestamps, the receive drop counter, a full transmit queue,
 * error frames through the kernel) need vcan0 and are skipped without it. Run them with:
 *   tools/vcan-run build/double-ubsan/tests/hal/test_can_socket
 * Under tools/vcan-run (OG_VCAN set) a missing vcan0 is a failure, not a skip.
 *
 * Measurement mode (vcan0 needed; JSON on stdout): system calls, clock readings and µs of sending
 * 4 frames one by one and as a batch, of receiving 16 queued frames, of an empty receive:
 *   test_can_socket --measure [ROUNDS]                                    default 2000
 * e.g. inside User-Mode Linux: tools/vcan-run build/double/tests/hal/test_can_socket --measure */
#include "og_test.h"

#include <errno.h>
#include <fcntl.h>
#include <limits.h>
#include <stdbool.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/socket.h>
#include <sys/wait.h>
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
    assert_int_equal(hal_can_send_batch(&c, &f, 1), -EBADF);
    assert_int_equal(hal_can_recv(&c, &f, 0, NULL), -EBADF);
    assert_int_equal(hal_can_recv_pending(&c), 0);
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

static void test_batch_send_checks_every_frame_and_its_arguments(void **state)
{
    (void)state;
    hal_can c;
    hal_can_open(&c, "og-nosuch0");
    og_co_frame f[3] = {frame(0x181, 2, 1), frame(0x182, 2, 1), frame(0x183, 2, 1)};
    assert_int_equal(hal_can_send_batch(NULL, f, 3), -EINVAL);
    assert_int_equal(hal_can_send_batch(&c, NULL, 1), -EINVAL);
    assert_int_equal(hal_can_send_batch(&c, f, (size_t)INT_MAX + 1), -EINVAL);
    /* n == 0 sends nothing and succeeds, even with f NULL or a closed handle. */
    assert_int_equal(hal_can_send_batch(&c, NULL, 0), 0);
    assert_int_equal(hal_can_send_batch(&c, f, 0), 0);
    /* An invalid frame anywhere in the batch: -EINVAL before the handle is even looked at. */
    f[2] = frame(0x800, 1, 0);
    assert_int_equal(hal_can_send_batch(&c, f, 3), -EINVAL);
    f[2] = frame(0x183, 9, 0);
    assert_int_equal(hal_can_send_batch(&c, f, 3), -EINVAL);
    f[2] = frame(0x183, 1, 0);
    f[2].flags = OG_CO_FLAG_ERR;
    assert_int_equal(hal_can_send_batch(&c, f, 3), -EINVAL);
    f[2].flags = OG_CO_FLAG_RTR;
    assert_int_equal(hal_can_send_batch(&c, f, 3), -EBADF); /* valid: now the closed handle */
    assert_int_equal(hal_can_recv_pending(NULL), -EINVAL);
    assert_int_equal(c.status.syscalls, 0);
    assert_int_equal(c.status.tx_frames, 0);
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
         * from CLOCK_REALTIME reads the clocks one after the other). */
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

static void sleep_ms(int ms)
{
    struct timespec ts = {.tv_sec = ms / 1000, .tv_nsec = (long)(ms % 1000) * 1000000L};
    while (nanosleep(&ts, &ts) != 0 && errno == EINTR) {
    }
}

static void test_a_batch_sent_in_one_call_arrives_in_order(void **state)
{
    (void)state;
    need_vcan();
    hal_can a, b;
    open2(&a, &b);
    enum { N = 12 };
    og_co_frame tx[N];
    for (int i = 0; i < N; i++) {
        tx[i] = frame(0x180 + (uint32_t)i, (uint8_t)(i % 9), (uint8_t)(16 * i));
    }
    tx[5].flags = OG_CO_FLAG_RTR;
    assert_int_equal(hal_can_send_batch(&a, tx, N), N);
    assert_int_equal(a.status.syscalls, 1); /* one sendmmsg */
    assert_int_equal(a.status.tx_frames, N);
    assert_int_equal(a.status.tx_full, 0);
    for (int i = 0; i < N; i++) {
        og_co_frame rx;
        assert_int_equal(hal_can_recv(&b, &rx, 1000 * MS, NULL), 1);
        assert_frame_equal(&rx, &tx[i]);
    }
    og_co_frame rx;
    assert_int_equal(hal_can_recv(&b, &rx, 20 * MS, NULL), 0);
    assert_int_equal(b.status.rx_frames, N);
    /* A batch of one is hal_can_send: one system call as well. */
    uint64_t before = a.status.syscalls;
    assert_int_equal(hal_can_send(&a, &tx[0]), 0);
    assert_int_equal(a.status.syscalls, before + 1);
    hal_can_close(&a);
    hal_can_close(&b);
}

static void test_an_invalid_frame_in_a_batch_sends_nothing(void **state)
{
    (void)state;
    need_vcan();
    hal_can a, b;
    open2(&a, &b);
    og_co_frame tx[4] = {frame(0x181, 1, 1), frame(0x182, 1, 2), frame(0x183, 9, 3),
                         frame(0x184, 1, 4)};
    assert_int_equal(hal_can_send_batch(&a, tx, 4), -EINVAL);
    tx[2] = frame(0x183, 1, 3);
    tx[3].id = 0x800;
    assert_int_equal(hal_can_send_batch(&a, tx, 4), -EINVAL);
    assert_int_equal(a.status.syscalls, 0);
    assert_int_equal(a.status.tx_frames, 0);
    og_co_frame rx;
    assert_int_equal(hal_can_recv(&b, &rx, 20 * MS, NULL), 0);
    hal_can_close(&a);
    hal_can_close(&b);
}

static void test_eight_queued_frames_cost_at_most_two_receive_calls(void **state)
{
    (void)state;
    need_vcan();
    hal_can a, b;
    open2(&a, &b);
    og_co_frame tx[8];
    for (int i = 0; i < 8; i++) {
        tx[i] = frame(0x281 + (uint32_t)(i % 3), 8, (uint8_t)(10 * i));
    }
    assert_int_equal(hal_can_send_batch(&a, tx, 8), 8);
    sleep_ms(20); /* all eight in b's socket queue */
    assert_int_equal(hal_can_recv_pending(&b), 0);
    hal_can_status s0 = b.status;
    int pending_after_first = -1;
    for (int i = 0; i < 8; i++) {
        og_co_frame rx;
        assert_int_equal(hal_can_recv(&b, &rx, 1000 * MS, NULL), 1);
        assert_frame_equal(&rx, &tx[i]);
        if (i == 0) {
            pending_after_first = hal_can_recv_pending(&b);
        }
    }
    uint64_t calls = b.status.syscalls - s0.syscalls;
    print_message("[ INFO     ] 8 frames received with %llu system call(s), %d pending after the "
                  "first, %llu clock reading(s)\n",
                  (unsigned long long)calls, pending_after_first,
                  (unsigned long long)(b.status.clock_reads - s0.clock_reads));
    assert_in_range(calls, 1, 2);
    assert_in_range(pending_after_first, 0, 7);
    assert_int_equal(hal_can_recv_pending(&b), 0);
    /* Kernel stamps and no times asked for: nothing to convert, no clock read. */
    if (b.timestamping) {
        assert_int_equal(b.status.clock_reads, s0.clock_reads);
    }
    /* Nothing queued and no time to wait: one recvmmsg, no ppoll. */
    og_co_frame rx;
    uint64_t before = b.status.syscalls;
    assert_int_equal(hal_can_recv(&b, &rx, 0, NULL), 0);
    assert_int_equal(b.status.syscalls, before + 1);
    assert_int_equal(b.status.rx_frames, 8);
    hal_can_close(&a);
    hal_can_close(&b);
}

static void test_timestamps_of_a_batch_never_go_back_and_lie_in_the_window(void **state)
{
    (void)state;
    need_vcan();
    hal_can a, b;
    open2(&a, &b);
    if (!b.timestamping) {
        print_message("[ INFO     ] the kernel refused SO_TIMESTAMPING and SO_TIMESTAMPNS\n");
        skip();
    }
    /* More than one ring: two batches, the order kept across them. */
    enum { N = HAL_CAN_RX_BATCH + 4 };
    og_co_frame tx[N];
    for (int i = 0; i < N; i++) {
        tx[i] = frame(0x381, 2, (uint8_t)i);
    }
    int64_t before = hal_periodic_now_ns();
    assert_int_equal(hal_can_send_batch(&a, tx, N), N);
    sleep_ms(5);
    int64_t prev_kernel = 0, prev_mono = 0;
    hal_can_rx_time t[N];
    for (int i = 0; i < N; i++) {
        uint64_t calls = b.status.syscalls;
        og_co_frame rx;
        assert_int_equal(hal_can_recv(&b, &rx, 1000 * MS, &t[i]), 1);
        assert_int_equal(rx.data[0], i);
        assert_true(t[i].kernel_ns >= prev_kernel);
        /* Within a batch one conversion: never back (a new batch converts anew). */
        if (b.status.syscalls == calls) {
            assert_true(t[i].mono_ns >= prev_mono);
        }
        prev_kernel = t[i].kernel_ns;
        prev_mono = t[i].mono_ns;
    }
    int64_t after = hal_periodic_now_ns();
    for (int i = 0; i < N; i++) {
        /* 5 ms slack, as in the loopback test: the conversion reads the clocks one after the
         * other. */
        assert_in_range(t[i].mono_ns, before - 5000000, after + 5000000);
    }
    /* Three readings per batch (CLOCK_REALTIME between two CLOCK_MONOTONIC), two more for each
     * retry after a preemption between them; not per frame. */
    print_message("[ INFO     ] %d frames: %llu receive call(s), %llu clock readings\n", N,
                  (unsigned long long)b.status.syscalls, (unsigned long long)b.status.clock_reads);
    assert_true(b.status.clock_reads <= 7 * b.status.syscalls);
    assert_true(b.status.clock_reads < N);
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

/* A child that sends one frame (id 0x123, 1 byte) on IFACE after delay_ms. */
static pid_t send_later(int delay_ms)
{
    pid_t pid = fork();
    assert_true(pid >= 0);
    if (pid == 0) {
        sleep_ms(delay_ms);
        int fd = socket(PF_CAN, SOCK_RAW, CAN_RAW);
        struct sockaddr_can addr;
        memset(&addr, 0, sizeof(addr));
        addr.can_family = AF_CAN;
        addr.can_ifindex = (int)if_nametoindex(IFACE);
        struct can_frame cf;
        memset(&cf, 0, sizeof(cf));
        cf.can_id = 0x123;
        cf.can_dlc = 1;
        cf.data[0] = 0x5A;
        bool ok = fd >= 0 && bind(fd, (struct sockaddr *)&addr, sizeof(addr)) == 0 &&
                  write(fd, &cf, sizeof(cf)) == (ssize_t)sizeof(cf);
        _exit(ok ? 0 : 1);
    }
    return pid;
}

static void test_a_frame_arriving_during_the_wait_needs_no_clock_for_the_wait(void **state)
{
    (void)state;
    need_vcan();
    hal_can b;
    assert_int_equal(hal_can_open(&b, IFACE), 0);
    pid_t pid = send_later(100);
    og_co_frame rx;
    hal_can_rx_time t;
    int64_t t0 = hal_periodic_now_ns();
    assert_int_equal(hal_can_recv(&b, &rx, 5000 * MS, &t), 1);
    int64_t t1 = hal_periodic_now_ns();
    int st = -1;
    assert_int_equal(waitpid(pid, &st, 0), pid);
    assert_true(WIFEXITED(st) && WEXITSTATUS(st) == 0);
    assert_int_equal(rx.id, 0x123);
    assert_int_equal(rx.data[0], 0x5A);
    assert_true(t1 - t0 < 5000000000LL);
    assert_in_range(t.mono_ns, t0 - 5000000, t1 + 5000000);
    /* ppoll (the ring is empty and there is a timeout), then recvmmsg: two system calls,
     * whether the frame came during the wait or was already there; the clocks read only to
     * convert the stamp. */
    assert_int_equal(b.status.syscalls, 2);
    if (b.timestamping) {
        assert_in_range(b.status.clock_reads, 3, 7); /* 3, or 5 or 7 after a preemption */
    } else {
        assert_int_equal(b.status.clock_reads, 1);
    }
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
    /* The loopback runs in the receive softirq, which can hand a long burst to ksoftirqd: let
     * it finish, or a late frame lands after the drain below. */
    sleep_ms(20);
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

/* A plug qdisc on IFACE that holds 48 bytes: three frames, then the queue is full (ENOBUFS).
 * Skips without root, a private IFACE or sch_plug; teardown_qdisc removes it. */
static void plug_three_frames_or_skip(void)
{
    need_vcan();
    const char *owned = getenv("OG_VCAN_OWNED");
    if (owned == NULL || strcmp(owned, "1") != 0 || geteuid() != 0) {
        print_message("[ INFO     ] the full-queue tests need root and a private %s "
                      "(OG_VCAN_OWNED=1, set by tools/vcan-run when it created it)\n",
                      IFACE);
        skip();
    }
    if (system("tc qdisc replace dev " IFACE " root plug limit 48 >/dev/null 2>&1") != 0) {
        print_message("[ INFO     ] tc qdisc plug unavailable (iproute2, sch_plug): skipped\n");
        skip();
    }
    plug_installed = true;
}

/* Release the plug after 0.2 s, in the background. */
static void release_plug_soon(void)
{
    assert_int_equal(system("(sleep 0.2; tc qdisc change dev " IFACE
                            " root plug release_indefinite) >/dev/null 2>&1 &"),
                     0);
}

static void test_a_full_transmit_queue_is_waited_for_then_dropped(void **state)
{
    (void)state;
    plug_three_frames_or_skip();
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
    release_plug_soon();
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

static void test_a_batch_against_a_full_queue_sends_part_then_enobufs(void **state)
{
    (void)state;
    plug_three_frames_or_skip();
    hal_can a, b;
    open2(&a, &b);
    assert_int_equal(hal_can_set_tx_wait(&a, 2 * MS), 0);
    og_co_frame tx[5];
    for (int i = 0; i < 5; i++) {
        tx[i] = frame(0x202, 2, (uint8_t)(10 * i));
    }
    /* Room for three: the kernel takes them, the other two wait, then are dropped. */
    int64_t t0 = hal_periodic_now_ns();
    assert_int_equal(hal_can_send_batch(&a, tx, 5), 3);
    assert_true(hal_periodic_now_ns() - t0 >= 2000000);
    assert_int_equal(a.status.tx_frames, 3);
    assert_int_equal(a.status.tx_full, 1);
    assert_int_equal(a.status.tx_dropped, 2);
    /* Full from the first frame on: -ENOBUFS, the whole batch dropped. */
    assert_int_equal(hal_can_send_batch(&a, &tx[3], 2), -ENOBUFS);
    assert_int_equal(a.status.tx_full, 2);
    assert_int_equal(a.status.tx_dropped, 4);
    assert_int_equal(a.status.tx_frames, 3);
    /* Room comes back while waiting: the whole batch goes, in order. */
    assert_int_equal(hal_can_set_tx_wait(&a, 5000 * MS), 0);
    release_plug_soon();
    og_co_frame more[3] = {frame(0x202, 2, 50), frame(0x202, 2, 60), frame(0x202, 2, 70)};
    t0 = hal_periodic_now_ns();
    assert_int_equal(hal_can_send_batch(&a, more, 3), 3);
    assert_true(hal_periodic_now_ns() - t0 >= 100000000);
    assert_int_equal(a.status.tx_full, 3);
    assert_int_equal(a.status.tx_dropped, 4);
    assert_int_equal(a.status.tx_frames, 6);
    const uint8_t want[] = {0, 10, 20, 50, 60, 70};
    for (int i = 0; i < 6; i++) {
        og_co_frame rx;
        assert_int_equal(hal_can_recv(&b, &rx, 1000 * MS, NULL), 1);
        assert_int_equal(rx.data[0], want[i]);
    }
    og_co_frame rx;
    assert_int_equal(hal_can_recv(&b, &rx, 20 * MS, NULL), 0);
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

/* ---- measurement mode ---------------------------------------------------------------------- */

static int cmp_i64(const void *x, const void *y)
{
    int64_t p = *(const int64_t *)x, q = *(const int64_t *)y;
    return (p > q) - (p < q);
}

/* Figures of one measured operation over the rounds (times include timing_overhead). */
typedef struct figure {
    int64_t *ns; /* time of each round */
    long rounds;
    uint64_t syscalls; /* the HAL's counters over every round */
    uint64_t clock_reads;
} figure;

static void print_figure(const char *name, figure *fg, const char *sep)
{
    qsort(fg->ns, (size_t)fg->rounds, sizeof(*fg->ns), cmp_i64);
    double sum = 0;
    for (long i = 0; i < fg->rounds; i++) {
        sum += (double)fg->ns[i];
    }
    printf("  \"%s\": {\"median_us\": %.2f, \"mean_us\": %.2f, \"p90_us\": %.2f, "
           "\"syscalls\": %.2f, \"clock_reads\": %.2f}%s\n",
           name, (double)fg->ns[fg->rounds / 2] / 1e3, sum / (double)fg->rounds / 1e3,
           (double)fg->ns[(fg->rounds * 9) / 10] / 1e3, (double)fg->syscalls / (double)fg->rounds,
           (double)fg->clock_reads / (double)fg->rounds, sep);
}

/* Receive the 16 frames a sends, r times: with times asked for or not. */
static int measure_recv(hal_can *a, hal_can *b, figure *fg, bool times)
{
    og_co_frame tx[16];
    for (int i = 0; i < 16; i++) {
        tx[i] = frame(0x181 + (uint32_t)(i % 3), 8, (uint8_t)i);
    }
    for (long r = 0; r < fg->rounds; r++) {
        if (hal_can_send_batch(a, tx, 16) != 16) {
            return -1;
        }
        sleep_ms(1);
        hal_can_status s0 = b->status;
        int64_t t0 = hal_periodic_now_ns();
        for (int i = 0; i < 16; i++) {
            og_co_frame rx;
            hal_can_rx_time t;
            if (hal_can_recv(b, &rx, 1000 * MS, times ? &t : NULL) != 1) {
                return -1;
            }
        }
        fg->ns[r] = hal_periodic_now_ns() - t0;
        fg->syscalls += b->status.syscalls - s0.syscalls;
        fg->clock_reads += b->status.clock_reads - s0.clock_reads;
    }
    return 0;
}

static int measure(int argc, char **argv)
{
    long rounds = argc > 2 ? strtol(argv[2], NULL, 10) : 2000;
    if (rounds <= 0 || rounds > 1000000) {
        fprintf(stderr, "usage: test_can_socket --measure [ROUNDS]\n");
        return 2;
    }
    hal_can a, b;
    int rc = hal_can_open(&a, IFACE);
    if (rc != 0 || (rc = hal_can_open(&b, IFACE)) != 0) {
        fprintf(stderr, "test_can_socket: %s: %s (run through tools/vcan-run)\n", IFACE,
                strerror(-rc));
        hal_can_close(&a);
        return 1;
    }
    enum { N_FIG = 7 };
    figure fg[N_FIG];
    memset(fg, 0, sizeof(fg));
    for (int k = 0; k < N_FIG; k++) {
        fg[k].rounds = rounds;
        fg[k].ns = malloc((size_t)rounds * sizeof(int64_t));
        if (fg[k].ns == NULL) {
            rc = -ENOMEM;
        }
    }
    og_co_frame tx[4] = {frame(0x080, 0, 0), frame(0x201, 2, 1), frame(0x202, 2, 2),
                         frame(0x203, 2, 3)};
    /* The timing itself (two readings back to back: every figure includes it), and one clock
     * reading more, as the HAL makes it (no vDSO inside User-Mode Linux). */
    for (long r = 0; rc == 0 && r < rounds; r++) {
        int64_t t0 = hal_periodic_now_ns();
        fg[6].ns[r] = hal_periodic_now_ns() - t0;
        struct timespec ts;
        t0 = hal_periodic_now_ns();
        clock_gettime(CLOCK_REALTIME, &ts);
        fg[0].ns[r] = hal_periodic_now_ns() - t0;
    }
    /* Sending: b takes no data frame, so nothing piles up. */
    hal_can_set_filters(&b, NULL, 0);
    for (long r = 0; rc == 0 && r < rounds; r++) {
        hal_can_status s0 = a.status;
        int64_t t0 = hal_periodic_now_ns();
        for (int i = 0; i < 4 && rc == 0; i++) {
            rc = hal_can_send(&a, &tx[i]);
        }
        fg[1].ns[r] = hal_periodic_now_ns() - t0;
        fg[1].syscalls += a.status.syscalls - s0.syscalls;
        fg[1].clock_reads += a.status.clock_reads - s0.clock_reads;
    }
    for (long r = 0; rc == 0 && r < rounds; r++) {
        hal_can_status s0 = a.status;
        int64_t t0 = hal_periodic_now_ns();
        rc = hal_can_send_batch(&a, tx, 4) == 4 ? 0 : -EIO;
        fg[2].ns[r] = hal_periodic_now_ns() - t0;
        fg[2].syscalls += a.status.syscalls - s0.syscalls;
        fg[2].clock_reads += a.status.clock_reads - s0.clock_reads;
    }
    /* Receiving 16 queued frames, then an empty receive (timeout 0). */
    hal_can_filter all = {0, 0};
    hal_can_set_filters(&b, &all, 1);
    if (rc == 0 &&
        (measure_recv(&a, &b, &fg[3], false) != 0 || measure_recv(&a, &b, &fg[4], true) != 0)) {
        rc = -EIO;
    }
    for (long r = 0; rc == 0 && r < rounds; r++) {
        hal_can_status s0 = b.status;
        og_co_frame rx;
        int64_t t0 = hal_periodic_now_ns();
        rc = hal_can_recv(&b, &rx, 0, NULL) == 0 ? 0 : -EIO;
        fg[5].ns[r] = hal_periodic_now_ns() - t0;
        fg[5].syscalls += b.status.syscalls - s0.syscalls;
        fg[5].clock_reads += b.status.clock_reads - s0.clock_reads;
    }
    if (rc == 0) {
        const char *where = getenv("OG_VCAN");
        printf("{\n  \"iface\": \"%s\", \"vcan\": \"%s\", \"rounds\": %ld, \"timestamping\": %d,\n",
               IFACE, where != NULL ? where : "", rounds, b.timestamping);
        print_figure("timing_overhead", &fg[6], ",");
        print_figure("clock_gettime", &fg[0], ",");
        print_figure("send_4_one_by_one", &fg[1], ",");
        print_figure("send_4_batch", &fg[2], ",");
        print_figure("recv_16", &fg[3], ",");
        print_figure("recv_16_with_times", &fg[4], ",");
        print_figure("recv_empty", &fg[5], "");
        printf("}\n");
    } else {
        fprintf(stderr, "test_can_socket: measurement failed: %s\n", strerror(-rc));
    }
    for (int k = 0; k < N_FIG; k++) {
        free(fg[k].ns);
    }
    hal_can_close(&a);
    hal_can_close(&b);
    return rc == 0 ? 0 : 1;
}

int main(int argc, char **argv)
{
    if (argc > 1 && strcmp(argv[1], "--measure") == 0) {
        return measure(argc, argv);
    }
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_open_refuses_bad_arguments),
        cmocka_unit_test(test_open_of_a_missing_interface_is_enodev),
        cmocka_unit_test(test_open_of_a_non_can_interface_fails_and_closes),
        cmocka_unit_test(test_a_closed_handle_refuses_work_and_closes_twice),
        cmocka_unit_test(test_every_function_checks_its_arguments),
        cmocka_unit_test(test_batch_send_checks_every_frame_and_its_arguments),
        cmocka_unit_test(test_error_frames_drive_the_fault_confinement_state),
        cmocka_unit_test(test_error_classes_are_counted),
        cmocka_unit_test(test_frames_loop_back_between_two_sockets),
        cmocka_unit_test(test_receive_timestamps_never_go_back),
        cmocka_unit_test(test_a_batch_sent_in_one_call_arrives_in_order),
        cmocka_unit_test(test_an_invalid_frame_in_a_batch_sends_nothing),
        cmocka_unit_test(test_eight_queued_frames_cost_at_most_two_receive_calls),
        cmocka_unit_test(test_timestamps_of_a_batch_never_go_back_and_lie_in_the_window),
        cmocka_unit_test(test_kernel_filters_drop_unwanted_ids),
        cmocka_unit_test(test_29_bit_frames_never_arrive),
        cmocka_unit_test(test_receive_times_out),
        cmocka_unit_test(test_a_frame_arriving_during_the_wait_needs_no_clock_for_the_wait),
        cmocka_unit_test(test_receive_queue_overflow_is_counted),
        cmocka_unit_test_teardown(test_a_full_transmit_queue_is_waited_for_then_dropped,
                                  teardown_qdisc),
        cmocka_unit_test_teardown(test_a_batch_against_a_full_queue_sends_part_then_enobufs,
                                  teardown_qdisc),
        cmocka_unit_test(test_error_frames_from_the_kernel_are_decoded),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
