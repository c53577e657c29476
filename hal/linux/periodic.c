/* periodic.c - the periodic clock of the control loop (see periodic.h). */
#include "hal/linux/periodic.h"

#include <errno.h>
#include <sched.h>
#include <signal.h>
#include <string.h>
#include <sys/mman.h>
#include <sys/prctl.h>
#include <sys/resource.h>
#include <time.h>

#define NS_PER_S 1000000000LL

#if defined(__SANITIZE_ADDRESS__)
#define HAL_ASAN 1
#elif defined(__has_feature)
#if __has_feature(address_sanitizer)
#define HAL_ASAN 1
#endif
#endif

int64_t hal_periodic_now_ns(void)
{
    struct timespec ts;
    clock_gettime(CLOCK_MONOTONIC, &ts);
    return (int64_t)ts.tv_sec * NS_PER_S + ts.tv_nsec;
}

double hal_periodic_cpu_s(void)
{
    struct rusage ru;
    memset(&ru, 0, sizeof(ru));
    getrusage(RUSAGE_SELF, &ru);
    return (double)(ru.ru_utime.tv_sec + ru.ru_stime.tv_sec) +
           (double)(ru.ru_utime.tv_usec + ru.ru_stime.tv_usec) * 1e-6;
}

int hal_periodic_init(hal_periodic *p, int64_t period_ns)
{
    if (p == NULL || period_ns <= 0) {
        return -EINVAL;
    }
    memset(p, 0, sizeof(*p));
    p->period_ns = period_ns;
    p->start_ns = hal_periodic_now_ns();
    p->next_ns = p->start_ns + period_ns;
    return 0;
}

int64_t hal_periodic_stats_record(hal_periodic_stats *s, int64_t period_ns, int64_t lateness_ns)
{
    if (lateness_ns < 0) {
        lateness_ns = 0;
    }
    int64_t skipped = period_ns > 0 ? lateness_ns / period_ns : 0;
    s->wakeups++;
    s->overruns += (uint64_t)skipped;
    s->lateness_sum_ns += lateness_ns;
    s->last_lateness_ns = lateness_ns;
    if (lateness_ns > s->lateness_max_ns) {
        s->lateness_max_ns = lateness_ns;
    }
    if (2 * lateness_ns > period_ns) {
        s->late_half++;
    }
    return skipped;
}

double hal_periodic_mean_lateness_ns(const hal_periodic_stats *s)
{
    if (s == NULL || s->wakeups == 0) {
        return 0.0;
    }
    return (double)s->lateness_sum_ns / (double)s->wakeups;
}

int hal_periodic_wait(hal_periodic *p)
{
    if (p == NULL || p->period_ns <= 0) {
        return -EINVAL;
    }
    struct timespec dl = {.tv_sec = (time_t)(p->next_ns / NS_PER_S),
                          .tv_nsec = (long)(p->next_ns % NS_PER_S)};
    int rc = clock_nanosleep(CLOCK_MONOTONIC, TIMER_ABSTIME, &dl, NULL);
    if (rc != 0) {
        return -rc; /* EINTR: the deadline stays, the caller looks at its stop flag */
    }
    int64_t late = hal_periodic_now_ns() - p->next_ns;
    int64_t skipped = hal_periodic_stats_record(&p->stats, p->period_ns, late);
    p->next_ns += (skipped + 1) * p->period_ns;
    return skipped > 0x7fffffff ? 0x7fffffff : (int)skipped;
}

int hal_periodic_rt(int fifo_priority, bool lock_memory, hal_periodic_rt_info *info)
{
    hal_periodic_rt_info r = {false, false, false, 0, 0};
    if (fifo_priority < 0 || fifo_priority > 99) {
        return -EINVAL;
    }
    r.slack = prctl(PR_SET_TIMERSLACK, 1UL, 0UL, 0UL, 0UL) == 0;
    if (fifo_priority > 0) {
        struct sched_param sp;
        memset(&sp, 0, sizeof(sp));
        sp.sched_priority = fifo_priority;
        int lo = sched_get_priority_min(SCHED_FIFO), hi = sched_get_priority_max(SCHED_FIFO);
        if (fifo_priority < lo || fifo_priority > hi) {
            r.fifo_error = EINVAL;
        } else if (sched_setscheduler(0, SCHED_FIFO, &sp) == 0) {
            r.fifo = true;
        } else {
            r.fifo_error = errno;
        }
    }
    if (lock_memory) {
#ifdef HAL_ASAN
        r.lock_error = ENOTSUP;
#else
        if (mlockall(MCL_CURRENT | MCL_FUTURE) == 0) {
            r.locked = true;
        } else {
            r.lock_error = errno;
        }
#endif
    }
    if (info != NULL) {
        *info = r;
    }
    return 0;
}

static volatile sig_atomic_t stop_signal;

static void on_stop_signal(int sig)
{
    stop_signal = sig;
}

int hal_periodic_catch_signals(void)
{
    struct sigaction sa;
    memset(&sa, 0, sizeof(sa));
    sa.sa_handler = on_stop_signal;
    sigemptyset(&sa.sa_mask);
    sa.sa_flags = 0; /* no SA_RESTART: a blocked read or sleep returns EINTR at once */
    if (sigaction(SIGINT, &sa, NULL) != 0 || sigaction(SIGTERM, &sa, NULL) != 0) {
        return -errno;
    }
    return 0;
}

bool hal_periodic_stop_requested(void)
{
    return stop_signal != 0;
}

int hal_periodic_stop_signal(void)
{
    return stop_signal;
}

void hal_periodic_request_stop(void)
{
    stop_signal = -1;
}

void hal_periodic_clear_stop(void)
{
    stop_signal = 0;
}
