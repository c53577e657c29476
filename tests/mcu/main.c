/* main.c - the controller (firmware/app.h) on the MCU port (hal/mcu), against three simulated
 * drives (sim402.h) on a simulated bus, on the thesis path: boot, configure, enable, approach,
 * path, stop. Prints one JSON line over semihosting: instructions per servo period (the servo
 * context: og_app_tick, og_app_rx, og_app_cycle), the servo stack's high-water mark, the image
 * layout, cycles, the path's following error and the fault. Exit status 0 only when the run
 * reached the end of the path without a fault.
 *
 * It lives in tests/mcu, not hal/mcu: it is a test bench (the drives and the bus are simulated
 * inside the image); a board's main would wire the same loop to its CAN controller and timer.
 *
 * The loop is lockstep: time jumps to og_app_next_wake_us, frames go across at once (the drives
 * answer SYNC with TPDO1 before the cycle runs). The servo context runs as one software
 * interrupt on its own stack (hal/mcu/board.h): the receive, tick and cycle jobs.
 */
#include <stdbool.h>
#include <stdint.h>
#include <string.h>

#include "firmware/app.h"
#include "firmware/og_text.h"
#include "hal/mcu/board.h"
#include "hal/mcu/insn.h"
#include "hal/mcu/semihost.h"
#include "tests/mcu/sim402.h"
#ifdef OG_MCU_SPLIT
#include "tests/mcu/profile.h"
#endif

#ifndef OG_MCU_HOLD_AFTER_PATH_S
#define OG_MCU_HOLD_AFTER_PATH_S 0.5f /* the path, then held this long before the stop */
#endif
#define SIM_LIMIT_US 60000000u       /* a run that has not ended after 60 s simulated fails */
#define EXCHANGE_ROUNDS 64           /* frame round trips in one wake-up, at most */
#define N_PHASES (OG_APP_DONE + 1)

enum job { JOB_RX, JOB_TICK, JOB_CYCLE };

/* Instructions of the servo context, per servo period (SYNC to SYNC). */
struct insn_stats {
    uint64_t sum;
    uint32_t max;
    uint32_t n;
};

static og_machine mach;
static og_app_params prm;
static og_app app;
static og_sim402 drives;
static og_co_tx tx;  /* controller -> bus */
static og_co_tx rxq; /* bus -> controller */
static og_plan path_plan;
static og_plan_entry path_st[2];

static volatile enum job job;
static uint32_t now_us;
static unsigned tick_flags;
static uint32_t period_insn, period_tick, period_rx, period_cycle;

static struct insn_stats by_phase[N_PHASES], total, part_tick, part_rx, part_cycle;
#ifdef OG_MCU_SPLIT
static struct insn_stats part[OG_PROF_PARTS], part_other;
#endif
static uint32_t max_at_cycle;
static enum og_app_phase max_phase;
static float fe_run_max_m;
static bool path_end_reached;
static uint32_t path_end_cycle;

/* The servo context: one job, in handler mode on the servo stack. */
void og_mcu_servo_isr(void)
{
    const uint32_t t0 = og_mcu_insn_stamp();
    switch (job) {
    case JOB_RX:
        for (int i = 0; i < rxq.n; i++) {
            og_app_rx(&prm, &app, &rxq.frame[i], now_us, &tx);
        }
        og_co_tx_clear(&rxq);
        period_rx += og_mcu_insn_since(t0);
        break;
    case JOB_TICK:
        tick_flags = og_app_tick(&mach, &prm, &app, now_us, &tx);
        period_tick += og_mcu_insn_since(t0);
        break;
    case JOB_CYCLE:
        og_app_cycle(&mach, &prm, &app, now_us, &tx);
        period_cycle += og_mcu_insn_since(t0);
        break;
    }
}

/* Run one job of the servo context. */
static void servo(enum job j)
{
    job = j;
    og_mcu_servo_run();
}

/* The bus: frames out to the drives, their answers in to the controller, until both are quiet. */
static void exchange(void)
{
    for (int round = 0; round < EXCHANGE_ROUNDS && (tx.n > 0 || rxq.n > 0); round++) {
        for (int i = 0; i < tx.n; i++) {
            og_sim402_rx(&drives, &tx.frame[i], now_us, &rxq);
        }
        og_co_tx_clear(&tx);
        if (rxq.n > 0) {
            servo(JOB_RX);
        }
    }
}

static void stats_add(struct insn_stats *s, uint32_t v)
{
    s->sum += v;
    s->max = v > s->max ? v : s->max;
    s->n++;
}

static uint32_t stats_mean(const struct insn_stats *s)
{
    return s->n ? (uint32_t)((s->sum + s->n / 2) / s->n) : 0;
}

/* The figures of one servo period that ended with a cycle run in phase ph. */
static void period_done(enum og_app_phase ph)
{
    stats_add(&total, period_insn);
    stats_add(&by_phase[ph], period_insn);
    if (period_insn == total.max) {
        max_at_cycle = app.cycles;
        max_phase = ph;
    }
    stats_add(&part_tick, period_tick);
    stats_add(&part_rx, period_rx);
    stats_add(&part_cycle, period_cycle);
#ifdef OG_MCU_SPLIT
    uint32_t rest = period_cycle; /* supervision, feedback, sequencing, the wrappers */
    for (int k = 0; k < OG_PROF_PARTS; k++) {
        stats_add(&part[k], og_prof_insn[k]);
        rest -= og_prof_insn[k] < rest ? og_prof_insn[k] : rest;
    }
    stats_add(&part_other, rest);
#endif
}

static void clear_period(void)
{
    period_insn = period_tick = period_rx = period_cycle = 0;
#ifdef OG_MCU_SPLIT
    memset(og_prof_insn, 0, sizeof(og_prof_insn));
#endif
}

/* Following error and the end of the path, after a cycle run in phase ph. */
static void track(enum og_app_phase ph)
{
    if (ph != OG_APP_RUN || app.ss.faulted) {
        return;
    }
    for (int i = 0; i < 3; i++) {
        float e = (float)(app.d.q_m[i] - app.cmd.q_m[i]);
        e = e < 0.0f ? -e : e;
        fe_run_max_m = e > fe_run_max_m ? e : fe_run_max_m;
    }
    if (!path_end_reached && app.mo.state == OG_MOT_IDLE && app.mo.last_end == OG_MOT_END_DONE &&
        app.mo.ended >= 2) {
        path_end_reached = true;
        path_end_cycle = app.cycles;
    }
}

/* One wake-up: due heartbeats and TPDOs, the tick (SYNC when due), the drives' answers, the
 * cycle. */
static void wake(void)
{
    og_sim402_tick(&drives, now_us, &rxq);
    exchange();
    servo(JOB_TICK);
    exchange();
    if (tick_flags & OG_APP_SYNC_SENT) {
        const enum og_app_phase ph = app.phase;
        servo(JOB_CYCLE);
        period_insn = period_tick + period_rx + period_cycle;
        period_done(ph);
        track(ph);
        clear_period();
        exchange(); /* RPDOs out */
    }
}

/* Append "key": (after a comma unless the object just opened). */
static void put_key(og_sbuf *b, const char *key)
{
    const char last = b->len > 0 && b->len < b->n ? b->p[b->len - 1] : '{';
    og_sb_puts(b, last == '{' ? "\"" : ", \"");
    og_sb_puts(b, key);
    og_sb_puts(b, "\": ");
}

static void put_u(og_sbuf *b, const char *key, uint32_t v)
{
    put_key(b, key);
    og_sb_putu(b, v);
}

static void put_s(og_sbuf *b, const char *key, const char *s)
{
    put_key(b, key);
    og_sb_putc(b, '"');
    for (; *s; s++) {
        if (*s == '"' || *s == '\\') {
            og_sb_putc(b, '\\');
        }
        og_sb_putc(b, *s);
    }
    og_sb_putc(b, '"');
}

static void put_stats(og_sbuf *b, const char *key, const struct insn_stats *s)
{
    put_key(b, key);
    og_sb_puts(b, "{\"mean\": ");
    og_sb_putu(b, stats_mean(s));
    og_sb_puts(b, ", \"max\": ");
    og_sb_putu(b, s->max);
    og_sb_putc(b, '}');
}

/* The JSON line of the run. */
static void report(uint32_t insn_per_tick_milli, const char *error, bool ok)
{
    extern uint32_t og_mcu_text_end[], og_mcu_data_start[], og_mcu_data_end[];
    extern uint32_t og_mcu_bss_start[], og_mcu_bss_end[], og_mcu_servo_stack_bottom[];
    static char line[2048];
    og_sbuf b;
    og_sb_init(&b, line, sizeof(line));
    og_sb_putc(&b, '{');
    put_s(&b, "board", "mps2-an386");
    put_s(&b, "real", OG_REAL_NAME);
    put_u(&b, "insn_per_tick_milli", insn_per_tick_milli);
    put_u(&b, "insn_quantum", OG_MCU_INSN_PER_TICK);
    put_u(&b, "cycles", app.cycles);
    put_u(&b, "run_cycles", app.run_cycles);
    put_u(&b, "insn_per_cycle_mean", stats_mean(&total));
    put_u(&b, "insn_per_cycle_max", total.max);
    put_s(&b, "insn_per_cycle_max_phase", og_app_phase_name(max_phase));
    put_u(&b, "insn_per_cycle_max_at_cycle", max_at_cycle);
    put_u(&b, "insn_run_mean", stats_mean(&by_phase[OG_APP_RUN]));
    put_u(&b, "insn_run_max", by_phase[OG_APP_RUN].max);
    put_key(&b, "insn_by_phase");
    og_sb_putc(&b, '{');
    for (int ph = OG_APP_ENABLE; ph < OG_APP_DONE; ph++) {
        if (by_phase[ph].n > 0) {
            put_key(&b, og_app_phase_name((enum og_app_phase)ph));
            og_sb_puts(&b, "{\"cycles\": ");
            og_sb_putu(&b, by_phase[ph].n);
            og_sb_puts(&b, ", \"mean\": ");
            og_sb_putu(&b, stats_mean(&by_phase[ph]));
            og_sb_puts(&b, ", \"max\": ");
            og_sb_putu(&b, by_phase[ph].max);
            og_sb_putc(&b, '}');
        }
    }
    og_sb_putc(&b, '}');
    put_key(&b, "insn_split");
    og_sb_putc(&b, '{');
    put_stats(&b, "tick", &part_tick);
    put_stats(&b, "rx", &part_rx);
    put_stats(&b, "cycle", &part_cycle);
#ifdef OG_MCU_SPLIT
    for (int k = 0; k < OG_PROF_PARTS; k++) {
        put_stats(&b, og_prof_part_name((enum og_prof_part)k), &part[k]);
    }
    put_stats(&b, "other", &part_other);
#endif
    og_sb_putc(&b, '}');
    put_u(&b, "stack_servo_bytes", og_mcu_stack_high_water_bytes(OG_MCU_STACK_SERVO));
    put_u(&b, "stack_servo_size_bytes", og_mcu_stack_size_bytes(OG_MCU_STACK_SERVO));
    put_u(&b, "stack_main_bytes", og_mcu_stack_high_water_bytes(OG_MCU_STACK_MAIN));
    put_u(&b, "text_bytes", (uint32_t)(uintptr_t)og_mcu_text_end);
    put_u(&b, "data_bytes", (uint32_t)((og_mcu_data_end - og_mcu_data_start) * 4));
    put_u(&b, "bss_bytes", (uint32_t)((og_mcu_bss_end - og_mcu_bss_start) * 4 +
                                      (og_mcu_data_start - og_mcu_servo_stack_bottom) * 4));
    put_key(&b, "max_following_error_um");
    og_sb_putr(&b, (og_real)fe_run_max_m * OG_R(1e6));
    put_key(&b, "max_following_error_all_um");
    og_sb_putr(&b, app.ss.max_following_error_m * OG_R(1e6));
    put_key(&b, "path_end_reached");
    og_sb_puts(&b, path_end_reached ? "true" : "false");
    put_u(&b, "path_end_cycle", path_end_cycle);
    put_s(&b, "phase", og_app_phase_name(app.phase));
    put_s(&b, "fault", app.ss.faulted ? og_servo_fault_name(app.ss.fault) : "");
    put_s(&b, "error", error[0] ? error : app.error);
    put_u(&b, "sdo_aborts", drives.sdo_aborts);
    put_u(&b, "exit_code", ok ? 0u : 1u);
    og_sb_puts(&b, "}\n");
    og_mcu_sh_write0(line);
}

/* The run's parameters: the machine's defaults, the thesis path held OG_MCU_HOLD_AFTER_PATH_S
 * after its end. Returns "" or what failed. */
static const char *setup(void)
{
    og_machine_defaults(&mach);
    og_app_params_defaults(&mach, OG_R(50.0), OG_R(0.2), &prm);
    og_thesis_circle c;
    og_thesis_circle_defaults(&c);
    og_traj path;
    og_violation viol;
    if (og_traj_thesis_circle(&mach, &c, &path, &viol) != OG_OK ||
        og_mot_plan_single(&mach, &path, &path_plan, path_st, 2) != OG_OK) {
        return "the thesis path cannot be planned";
    }
    prm.plan = &path_plan;
    prm.path_mode = true;
    const og_real run_s = path.t_f_s + (og_real)OG_MCU_HOLD_AFTER_PATH_S;
    prm.duration_cycles = (uint32_t)(run_s / mach.servo_period_s + OG_R(0.5));
    return "";
}

int main(void)
{
    og_mcu_insn_init();
    const uint32_t cal = og_mcu_insn_calibrate_milli();
    const char *error = "";
    if (cal < OG_MCU_INSN_PER_TICK * 1000u - 100u || cal > OG_MCU_INSN_PER_TICK * 1000u + 100u) {
        error = "instruction counter not at 40 instructions per SysTick count: run under "
                "qemu-system-arm -icount shift=0";
    }
    const char *serr = setup();
    if (serr[0] != '\0') {
        error = serr;
    }
    og_sim402_init(&drives, &mach);
    now_us = 0;
    if (error[0] == '\0' && og_app_start(&mach, &prm, &app, now_us, &tx) != OG_OK) {
        error = "og_app_start refused the parameters";
    }
    if (error[0] == '\0') {
        exchange();
        while (!og_app_done(&app) && now_us < SIM_LIMIT_US) {
            now_us = og_app_next_wake_us(&prm, &app, now_us);
            wake();
        }
        if (!og_app_done(&app)) {
            error = "the run did not end within 60 s of simulated time";
        }
    }
    const bool ok = error[0] == '\0' && app.exit_code == 0 && !app.ss.faulted && path_end_reached;
    report(cal, error, ok);
    return ok ? 0 : 1;
}
