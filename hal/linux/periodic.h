/* periodic.h - the periodic clock of the control loop (Linux): absolute deadlines on
 * CLOCK_MONOTONIC, clock_nanosleep(TIMER_ABSTIME) to each, overruns counted, lateness statistics;
 * optional real-time scheduling and locked memory; a stop flag set by SIGINT/SIGTERM.
 *
 *     hal_periodic p;
 *     hal_periodic_catch_signals();
 *     hal_periodic_init(&p, 1000000);               // 1 ms
 *     while (!hal_periodic_stop_requested()) {
 *         int r = hal_periodic_wait(&p);           // >= 0: deadlines skipped
 *         if (r == -EINTR) continue;               // a signal: look at the flag again
 *         ...one cycle of work...
 *     }
 *
 * Lateness of a wake-up = the time it returned minus its deadline (>= 0). When a wake-up comes one
 * period or more after its deadline (the previous cycle overran, or the host stalled), the
 * deadlines that passed meanwhile are skipped, not served in a burst: the next deadline stays on
 * the grid start + k * period and is after now. Functions return 0 / a count, or a negative errno.
 */
#ifndef HAL_PERIODIC_H
#define HAL_PERIODIC_H

#include <stdbool.h>
#include <stdint.h>

#ifdef __cplusplus
extern "C" {
#endif

/* Wake-up statistics. */
typedef struct hal_periodic_stats {
    uint64_t wakeups;        /* returns of hal_periodic_wait */
    uint64_t overruns;       /* deadlines skipped (never waited for) */
    uint64_t late_half;      /* wake-ups later than half a period */
    int64_t lateness_max_ns;
    int64_t lateness_sum_ns; /* mean = sum / wakeups: hal_periodic_mean_lateness_ns */
    int64_t last_lateness_ns;
} hal_periodic_stats;

typedef struct hal_periodic {
    int64_t period_ns;
    int64_t start_ns; /* CLOCK_MONOTONIC at hal_periodic_init; deadlines are start + k period */
    int64_t next_ns;  /* the next deadline */
    hal_periodic_stats stats;
} hal_periodic;

/* Start a clock of period period_ns (> 0); the first deadline is one period from now.
 * -EINVAL: p NULL or period_ns <= 0. */
int hal_periodic_init(hal_periodic *p, int64_t period_ns);

/* Sleep until the next deadline (at once if it has passed), then advance it, skipping the
 * deadlines already passed by the wake-up. Returns the number skipped (>= 0), -EINTR when a signal
 * interrupted the sleep (the deadline is kept: call again), -EINVAL for NULL, or -errno. */
int hal_periodic_wait(hal_periodic *p);

/* Account one wake-up late by lateness_ns for a clock of period period_ns (what hal_periodic_wait
 * does after sleeping). Returns the deadlines to skip: lateness_ns / period_ns (0 when on time).
 * Exposed for tests; negative lateness counts as 0. */
int64_t hal_periodic_stats_record(hal_periodic_stats *s, int64_t period_ns, int64_t lateness_ns);

/* Mean lateness in ns (0 before the first wake-up). */
double hal_periodic_mean_lateness_ns(const hal_periodic_stats *s);

/* CLOCK_MONOTONIC now, ns. */
int64_t hal_periodic_now_ns(void);

/* CPU time this process has used so far (user + system, s; getrusage), for the figures of a
 * run. */
double hal_periodic_cpu_s(void);

/* What hal_periodic_rt obtained. */
typedef struct hal_periodic_rt_info {
    bool slack;         /* timer slack of the thread set to 1 ns (PR_SET_TIMERSLACK; Linux's
                           default 50 us delays every wake-up of a SCHED_OTHER thread) */
    bool fifo;          /* SCHED_FIFO at the asked priority is in force */
    bool locked;        /* mlockall(MCL_CURRENT | MCL_FUTURE) succeeded */
    int fifo_error;     /* errno of sched_setscheduler when refused (EPERM without privilege) */
    int lock_error;     /* errno of mlockall when refused; ENOTSUP in AddressSanitizer builds,
                           whose terabytes of shadow memory must not be locked */
} hal_periodic_rt_info;

/* Ask for real-time operation of the calling thread: timer slack 1 ns (always), SCHED_FIFO at
 * fifo_priority (1..99; 0 leaves the policy alone) and, when lock_memory, all the process's memory
 * locked. Never fails because the system refuses (see *info, which may be NULL); -EINVAL only for
 * a priority outside 0..99. */
int hal_periodic_rt(int fifo_priority, bool lock_memory, hal_periodic_rt_info *info);

/* Install handlers for SIGINT and SIGTERM (sigaction, no SA_RESTART, so blocking calls return
 * EINTR) that only record the signal. Returns 0 or -errno. */
int hal_periodic_catch_signals(void);

/* True once SIGINT or SIGTERM arrived (or hal_periodic_request_stop was called). */
bool hal_periodic_stop_requested(void);

/* The signal that asked to stop (SIGINT, SIGTERM), -1 for hal_periodic_request_stop, 0 for none. */
int hal_periodic_stop_signal(void);

/* Ask the loop to stop / forget a stop request. */
void hal_periodic_request_stop(void);
void hal_periodic_clear_stop(void);

#ifdef __cplusplus
}
#endif

#endif
