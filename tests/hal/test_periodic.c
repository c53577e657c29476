/* test_periodic.c - the periodic clock: behaviour on whatever host runs it (no timing thresholds
 * that a loaded machine could miss: only lower bounds and bookkeeping), the statistics arithmetic,
 * the real-time request and the stop signals.
 *
 * Measurement mode (not a test; prints the lateness of a real loop):
 *   test_periodic --measure [CYCLES [PERIOD_US [FIFO_PRIORITY]]]     default 10000 1000 0
 * e.g. inside User-Mode Linux: tools/vcan-run build/double/tests/hal/test_periodic --measure */
#include "og_test.h"

#include <errno.h>
#include <sched.h>
#include <signal.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/mman.h>
#include <time.h>

#include "hal/linux/periodic.h"

#define MS_NS 1000000LL

static void sleep_ns(int64_t ns)
{
    struct timespec ts = {.tv_sec = (time_t)(ns / 1000000000LL),
                          .tv_nsec = (long)(ns % 1000000000LL)};
    while (nanosleep(&ts, &ts) != 0 && errno == EINTR) {
    }
}

static void test_init_and_wait_check_their_arguments(void **state)
{
    (void)state;
    hal_periodic p;
    assert_int_equal(hal_periodic_init(NULL, MS_NS), -EINVAL);
    assert_int_equal(hal_periodic_init(&p, 0), -EINVAL);
    assert_int_equal(hal_periodic_init(&p, -5), -EINVAL);
    assert_int_equal(hal_periodic_wait(NULL), -EINVAL);
    assert_int_equal(hal_periodic_init(&p, MS_NS), 0);
    assert_int_equal(p.next_ns, p.start_ns + MS_NS);
    assert_int_equal(p.stats.wakeups, 0);
}

/* N wake-ups at 1 ms take at least N ms, each returns at or after its deadline, and every
 * deadline on the grid is either waited for or counted as skipped. */
static void test_n_wakeups_take_at_least_n_periods(void **state)
{
    (void)state;
    const int n = 50;
    hal_periodic p;
    assert_int_equal(hal_periodic_init(&p, MS_NS), 0);
    int64_t skipped = 0;
    for (int i = 0; i < n; i++) {
        int64_t deadline = p.next_ns;
        int r = hal_periodic_wait(&p);
        assert_true(r >= 0);
        skipped += r;
        assert_true(hal_periodic_now_ns() >= deadline);
        assert_true(p.next_ns > deadline);
    }
    assert_true(hal_periodic_now_ns() - p.start_ns >= n * MS_NS);
    assert_int_equal(p.stats.wakeups, n);
    assert_int_equal(p.stats.overruns, (uint64_t)skipped);
    assert_int_equal(p.next_ns, p.start_ns + (int64_t)(n + skipped + 1) * MS_NS);
    assert_true(p.stats.lateness_max_ns >= 0);
    assert_true(hal_periodic_mean_lateness_ns(&p.stats) <= (double)p.stats.lateness_max_ns);
    if (skipped > 0 || p.stats.late_half > 0) {
        print_message("[ INFO     ] loaded host: %lld deadlines skipped, %llu late by > 0.5 ms\n",
                      (long long)skipped, (unsigned long long)p.stats.late_half);
    }
}

/* A cycle that works for three periods: the deadlines that passed are skipped and counted,
 * and the clock stays on its grid. */
static void test_an_overrun_skips_the_missed_deadlines(void **state)
{
    (void)state;
    const int64_t period = 10 * MS_NS;
    hal_periodic p;
    assert_int_equal(hal_periodic_init(&p, period), 0);
    assert_true(hal_periodic_wait(&p) >= 0);
    uint64_t before = p.stats.overruns;
    sleep_ns(3 * period);
    int r = hal_periodic_wait(&p);
    /* Woke >= 2 periods after the deadline it served: at least the two in between are gone. */
    assert_true(r >= 2);
    assert_int_equal(p.stats.overruns - before, (uint64_t)r);
    assert_true(p.stats.last_lateness_ns >= 2 * period);
    assert_true(p.stats.late_half >= 1);
    assert_true(p.next_ns > hal_periodic_now_ns() - period); /* not a burst of stale deadlines */
    assert_int_equal((p.next_ns - p.start_ns) % period, 0);
    /* The next wait serves the next grid deadline normally. */
    int64_t deadline = p.next_ns;
    assert_true(hal_periodic_wait(&p) >= 0);
    assert_true(hal_periodic_now_ns() >= deadline);
}

static void test_statistics_arithmetic(void **state)
{
    (void)state;
    hal_periodic_stats s;
    memset(&s, 0, sizeof(s));
    assert_true(hal_periodic_mean_lateness_ns(&s) == 0.0);
    assert_true(hal_periodic_mean_lateness_ns(NULL) == 0.0);
    const int64_t period = 1000;
    assert_int_equal(hal_periodic_stats_record(&s, period, 0), 0);
    assert_int_equal(hal_periodic_stats_record(&s, period, 100), 0);
    assert_int_equal(hal_periodic_stats_record(&s, period, 500), 0); /* exactly half: not late */
    assert_int_equal(hal_periodic_stats_record(&s, period, 600), 0);
    assert_int_equal(hal_periodic_stats_record(&s, period, 2500), 2);
    assert_int_equal(hal_periodic_stats_record(&s, period, -7), 0); /* clock noise: 0 */
    assert_int_equal(s.wakeups, 6);
    assert_int_equal(s.overruns, 2);
    assert_int_equal(s.late_half, 2);
    assert_int_equal(s.lateness_max_ns, 2500);
    assert_int_equal(s.lateness_sum_ns, 3700);
    assert_int_equal(s.last_lateness_ns, 0);
    assert_near(hal_periodic_mean_lateness_ns(&s), 3700.0 / 6.0, 1e-9);
    assert_int_equal(hal_periodic_stats_record(&s, period, 1000), 1); /* one full period */
    assert_int_equal(s.overruns, 3);
}

static void test_rt_request_never_fails_for_lack_of_privilege(void **state)
{
    (void)state;
    hal_periodic_rt_info info;
    assert_int_equal(hal_periodic_rt(-1, false, &info), -EINVAL);
    assert_int_equal(hal_periodic_rt(100, false, &info), -EINVAL);
    assert_int_equal(hal_periodic_rt(0, false, &info), 0);
    assert_false(info.fifo);
    assert_false(info.locked);
    assert_true(info.slack); /* PR_SET_TIMERSLACK needs no privilege */
    assert_int_equal(hal_periodic_rt(0, false, NULL), 0);
    int policy = sched_getscheduler(0);
    struct sched_param old;
    sched_getparam(0, &old);
    assert_int_equal(hal_periodic_rt(10, true, &info), 0);
    print_message("[ INFO     ] SCHED_FIFO 10: %s, mlockall: %s\n",
                  info.fifo ? "granted" : strerror(info.fifo_error),
                  info.locked ? "granted" : strerror(info.lock_error));
    assert_true(info.fifo || info.fifo_error != 0);
    assert_true(info.locked || info.lock_error != 0);
    if (info.fifo) {
        assert_int_equal(sched_getscheduler(0), SCHED_FIFO);
        sched_setscheduler(0, policy, &old);
    }
    if (info.locked) {
        munlockall();
    }
}

static void test_stop_signals_set_the_flag(void **state)
{
    (void)state;
    assert_int_equal(hal_periodic_catch_signals(), 0);
    hal_periodic_clear_stop();
    assert_false(hal_periodic_stop_requested());
    raise(SIGTERM);
    assert_true(hal_periodic_stop_requested());
    assert_int_equal(hal_periodic_stop_signal(), SIGTERM);
    hal_periodic_clear_stop();
    raise(SIGINT);
    assert_int_equal(hal_periodic_stop_signal(), SIGINT);
    hal_periodic_clear_stop();
    hal_periodic_request_stop();
    assert_true(hal_periodic_stop_requested());
    assert_int_equal(hal_periodic_stop_signal(), -1);
    hal_periodic_clear_stop();
    signal(SIGINT, SIG_DFL);
    signal(SIGTERM, SIG_DFL);
}

/* A SIGTERM during a long sleep ends the wait at once with -EINTR, keeping the deadline. */
static void test_a_stop_signal_interrupts_the_wait(void **state)
{
    (void)state;
    assert_int_equal(hal_periodic_catch_signals(), 0);
    hal_periodic_clear_stop();
    timer_t timer;
    struct sigevent sev;
    memset(&sev, 0, sizeof(sev));
    sev.sigev_notify = SIGEV_SIGNAL;
    sev.sigev_signo = SIGTERM;
    assert_int_equal(timer_create(CLOCK_MONOTONIC, &sev, &timer), 0);
    struct itimerspec its;
    memset(&its, 0, sizeof(its));
    its.it_value.tv_nsec = 20 * MS_NS;
    hal_periodic p;
    assert_int_equal(hal_periodic_init(&p, 60LL * 1000 * MS_NS), 0); /* one minute */
    int64_t deadline = p.next_ns;
    assert_int_equal(timer_settime(timer, 0, &its, NULL), 0);
    assert_int_equal(hal_periodic_wait(&p), -EINTR);
    assert_true(hal_periodic_stop_requested());
    assert_int_equal(hal_periodic_stop_signal(), SIGTERM);
    assert_int_equal(p.next_ns, deadline);
    assert_int_equal(p.stats.wakeups, 0);
    timer_delete(timer);
    hal_periodic_clear_stop();
    signal(SIGINT, SIG_DFL);
    signal(SIGTERM, SIG_DFL);
}

/* ---- measurement mode ---------------------------------------------------------------------- */

static int cmp_i64(const void *a, const void *b)
{
    int64_t x = *(const int64_t *)a, y = *(const int64_t *)b;
    return (x > y) - (x < y);
}

static int measure(int argc, char **argv)
{
    long cycles = argc > 2 ? strtol(argv[2], NULL, 10) : 10000;
    long period_us = argc > 3 ? strtol(argv[3], NULL, 10) : 1000;
    int prio = argc > 4 ? (int)strtol(argv[4], NULL, 10) : 0;
    if (cycles <= 0 || cycles > 10000000 || period_us <= 0) {
        fprintf(stderr, "usage: test_periodic --measure [CYCLES [PERIOD_US [FIFO_PRIORITY]]]\n");
        return 2;
    }
    hal_periodic_rt_info rt;
    if (hal_periodic_rt(prio, prio > 0, &rt) != 0) { /* timer slack 1 ns in any case */
        fprintf(stderr, "test_periodic: FIFO priority must be 0..99\n");
        return 2;
    }
    int64_t *late = malloc((size_t)cycles * sizeof(*late));
    if (late == NULL) {
        return 1;
    }
    hal_periodic_catch_signals();
    hal_periodic p;
    hal_periodic_init(&p, period_us * 1000);
    long n = 0;
    while (n < cycles && !hal_periodic_stop_requested()) {
        int r = hal_periodic_wait(&p);
        if (r == -EINTR) {
            continue;
        }
        late[n++] = p.stats.last_lateness_ns;
    }
    qsort(late, (size_t)n, sizeof(*late), cmp_i64);
    const hal_periodic_stats *s = &p.stats;
    printf("periodic: %ld wake-ups at %ld us (timer slack 1 ns %s, SCHED_FIFO %s, mlockall %s)\n",
           n, period_us, rt.slack ? "set" : "refused",
           prio == 0 ? "not asked" : rt.fifo ? "granted" : strerror(rt.fifo_error),
           prio == 0 ? "not asked" : rt.locked ? "granted" : strerror(rt.lock_error));
    if (n > 0) {
        printf("  lateness: mean %.1f us, median %.1f us, p99 %.1f us, p99.9 %.1f us, "
               "max %.1f us\n",
               hal_periodic_mean_lateness_ns(s) / 1e3, (double)late[n / 2] / 1e3,
               (double)late[(n * 99) / 100] / 1e3, (double)late[(n * 999) / 1000] / 1e3,
               (double)s->lateness_max_ns / 1e3);
        printf("  later than half a period: %llu (%.3f %%), deadlines skipped: %llu\n",
               (unsigned long long)s->late_half, 100.0 * (double)s->late_half / (double)n,
               (unsigned long long)s->overruns);
    }
    free(late);
    return 0;
}

int main(int argc, char **argv)
{
    if (argc > 1 && strcmp(argv[1], "--measure") == 0) {
        return measure(argc, argv);
    }
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_init_and_wait_check_their_arguments),
        cmocka_unit_test(test_n_wakeups_take_at_least_n_periods),
        cmocka_unit_test(test_an_overrun_skips_the_missed_deadlines),
        cmocka_unit_test(test_statistics_arithmetic),
        cmocka_unit_test(test_rt_request_never_fails_for_lack_of_privilege),
        cmocka_unit_test(test_stop_signals_set_the_flag),
        cmocka_unit_test(test_a_stop_signal_interrupts_the_wait),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
