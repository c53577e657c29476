/* main.c - the controller on the MCU port, against three simulated drives, on the thesis path:
 * boot, configure, enable, approach, path, stop. og_port_run (hal/port.c) runs the controller
 * (firmware/app.h) over the MCU port's table (hal/mcu/mcu_port.h), whose far end is og_sim402
 * (sim402.h). Prints one JSON line over semihosting: the board, core and floating point the
 * image is built for (hal/mcu/board.h; the core is checked against CPUID), instructions per servo
 * period, the servo stack's high-water mark, the image layout, cycles, the path's following error
 * and the fault, then the figures of the fixed-point servo path timed on its own after the run
 * ("fx_servo_path", fx_bench.h); exit status 0 only when the run reached the end of the path
 * without a fault and the fixed path's bench ran.
 *
 * The servo context: og_app_rx, og_app_tick and og_app_cycle are wrapped at link time
 * (-Wl,--wrap, mk/mcu.mk) so that each call og_port_run makes runs in the servo interrupt, in
 * handler mode on the servo stack (hal/mcu/board.h), and is counted there (hal/mcu/insn.h). The
 * rest (the loop, the bus, the drives) runs in thread mode on the main stack.
 *
 * It lives in tests/mcu, not hal/mcu: it is a test bench (simulated drives, figures); a board's
 * main fills the same table with its CAN controller and timer.
 */
#include <stdbool.h>
#include <stdint.h>
#include <string.h>

#include "firmware/app.h"
#include "firmware/og_text.h"
#include "hal/hal.h"
#include "hal/mcu/board.h"
#include "hal/mcu/insn.h"
#include "hal/mcu/mcu_port.h"
#include "hal/mcu/semihost.h"
#include "tests/mcu/fx_bench.h"
#include "tests/mcu/sim402.h"
#ifdef OG_MCU_SPLIT
#include "tests/mcu/profile.h"
#endif

#ifndef OG_MCU_HOLD_AFTER_PATH_S
#define OG_MCU_HOLD_AFTER_PATH_S 0.5f /* the path, then held this long before the stop */
#endif
#define SIM_LIMIT_US 60000000u /* a run still going after 60 s of simulated time is stopped */
#define N_PHASES (OG_APP_DONE + 1)

/* The servo context's entries, as the linker names them with --wrap. */
void __real_og_app_rx(const og_app_params *p, og_app *a, const og_co_frame *f, uint32_t now_us,
                      og_co_tx *tx);
unsigned __real_og_app_tick(const og_machine *m, const og_app_params *p, og_app *a, uint32_t now_us,
                            og_co_tx *tx);
void __real_og_app_cycle(const og_machine *m, const og_app_params *p, og_app *a, uint32_t now_us,
                         og_co_tx *tx);
void __wrap_og_app_rx(const og_app_params *p, og_app *a, const og_co_frame *f, uint32_t now_us,
                      og_co_tx *tx);
unsigned __wrap_og_app_tick(const og_machine *m, const og_app_params *p, og_app *a, uint32_t now_us,
                            og_co_tx *tx);
void __wrap_og_app_cycle(const og_machine *m, const og_app_params *p, og_app *a, uint32_t now_us,
                         og_co_tx *tx);

enum job { JOB_RX, JOB_TICK, JOB_CYCLE };

/* One call of the servo context, handed to the interrupt. */
static struct {
    enum job job;
    const og_machine *m;
    const og_app_params *p;
    og_app *a;
    const og_co_frame *f;
    uint32_t now_us;
    og_co_tx *tx;
    unsigned flags;
} call;

/* Instructions per servo period (from the end of one cycle to the end of the next). */
struct insn_stats {
    uint64_t sum;
    uint32_t max;
    uint32_t n;
};

static og_machine mach;
static og_app_params prm;
static og_app app;
static og_sim402 drives;
static og_mcu_port port;
static og_hal hal;
static og_plan path_plan;
static og_plan_entry path_st[2];

static uint32_t period_tick, period_rx, period_cycle; /* this period's servo context */
static uint32_t period_stamp, period_peer, hook_insn; /* for the loop's own share */
static bool period_started;
static uint32_t boot_insn; /* BOOT and CONFIGURE: no servo period yet, not in the figures */
static enum og_app_phase cycle_phase;

static struct insn_stats by_phase[N_PHASES], total, loop_insn, part_tick, part_rx, part_cycle;
#ifdef OG_MCU_SPLIT
static struct insn_stats part[OG_PROF_PARTS], part_other;
#endif
static uint32_t max_at_cycle;
static enum og_app_phase max_phase;
static float fe_run_max_m;
static bool path_end_reached;
static uint32_t path_end_cycle;
#ifdef OG_MCU_MDI
static bool mdi_sent;
static char mdi_reply[OG_MDI_REPLY_MAX]; /* the MDI front end linked in: one request's answer */
#endif

/* The far end of the bus: the simulated drives. */
void og_mcu_peer_rx(const og_co_frame *f, uint32_t now_us, og_co_tx *out)
{
    og_sim402_rx(&drives, f, now_us, out);
}

/* Time passing for the drives. */
void og_mcu_peer_tick(uint32_t now_us, og_co_tx *out)
{
    og_sim402_tick(&drives, now_us, out);
}

/* The servo context: the call handed over, in handler mode on the servo stack. */
void og_mcu_servo_isr(void)
{
    const uint32_t t0 = og_mcu_insn_stamp();
    /* Before the first servo period (boot, SDO configuration) the work is counted apart. */
    const bool cyclic = og_app_cyclic(call.a);
    switch (call.job) {
    case JOB_RX:
        __real_og_app_rx(call.p, call.a, call.f, call.now_us, call.tx);
        *(cyclic ? &period_rx : &boot_insn) += og_mcu_insn_since(t0);
        break;
    case JOB_TICK:
        call.flags = __real_og_app_tick(call.m, call.p, call.a, call.now_us, call.tx);
        *(cyclic ? &period_tick : &boot_insn) += og_mcu_insn_since(t0);
        break;
    case JOB_CYCLE:
        __real_og_app_cycle(call.m, call.p, call.a, call.now_us, call.tx);
        period_cycle += og_mcu_insn_since(t0);
        break;
    }
}

/* og_port_run's og_app_rx: one frame, in the servo interrupt. */
void __wrap_og_app_rx(const og_app_params *p, og_app *a, const og_co_frame *f, uint32_t now_us,
                      og_co_tx *tx)
{
    call.job = JOB_RX;
    call.p = p;
    call.a = a;
    call.f = f;
    call.now_us = now_us;
    call.tx = tx;
    og_mcu_servo_run();
}

/* og_port_run's og_app_tick, in the servo interrupt; its flags come back. */
unsigned __wrap_og_app_tick(const og_machine *m, const og_app_params *p, og_app *a, uint32_t now_us,
                            og_co_tx *tx)
{
    call.job = JOB_TICK;
    call.m = m;
    call.p = p;
    call.a = a;
    call.now_us = now_us;
    call.tx = tx;
    og_mcu_servo_run();
    return call.flags;
}

/* og_port_run's og_app_cycle, in the servo interrupt. */
void __wrap_og_app_cycle(const og_machine *m, const og_app_params *p, og_app *a, uint32_t now_us,
                         og_co_tx *tx)
{
    call.job = JOB_CYCLE;
    call.m = m;
    call.p = p;
    call.a = a;
    call.now_us = now_us;
    call.tx = tx;
    og_mcu_servo_run();
}

/* One period into s. */
static void stats_add(struct insn_stats *s, uint32_t v)
{
    s->sum += v;
    s->max = v > s->max ? v : s->max;
    s->n++;
}

/* Rounded mean, 0 without periods. */
static uint32_t stats_mean(const struct insn_stats *s)
{
    return s->n ? (uint32_t)((s->sum + s->n / 2) / s->n) : 0;
}

/* The figures of one servo period whose cycle ran in phase ph. */
static void period_done(enum og_app_phase ph)
{
    const uint32_t insn = period_tick + period_rx + period_cycle;
    stats_add(&total, insn);
    stats_add(&by_phase[ph], insn);
    if (insn == total.max) {
        max_at_cycle = app.cycles;
        max_phase = ph;
    }
    if (ph != OG_APP_RUN) {
        return; /* the split is of the path's periods */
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

/* Following error and the end of the path, after a cycle run in phase ph. */
static void track(enum og_app_phase ph)
{
    if (ph != OG_APP_RUN || app.ss.faulted) {
        return;
    }
    static og_traj_sample d;
    static og_servo_command cmd;
    og_app_view(&app, &d, &cmd, NULL); /* og_real (the fixed build's cycle keeps Q formats) */
    for (int i = 0; i < 3; i++) {
        float e = (float)(d.q_m[i] - cmd.q_m[i]);
        e = e < 0.0f ? -e : e;
        fe_run_max_m = e > fe_run_max_m ? e : fe_run_max_m;
    }
    if (!path_end_reached && app.mo.state == OG_MOT_IDLE && app.mo.last_end == OG_MOT_END_DONE &&
        app.mo.ended >= 2) {
        path_end_reached = true;
        path_end_cycle = app.cycles;
    }
}

/* Around each cycle: the phase it runs in; after it, the period's figures. The loop's own
 * share of a period is what is left of it without the servo context, the drives and this hook. */
static void cycle_hook(void *ctx, const og_app *a, enum og_hal_hook when)
{
    (void)ctx;
    const uint32_t t0 = og_mcu_insn_stamp();
    if (when == OG_HAL_CYCLE_BEGIN) {
        cycle_phase = a->phase;
        hook_insn += og_mcu_insn_since(t0);
        return;
    }
    const uint32_t wall = og_mcu_insn_since(period_stamp);
    const uint32_t other =
        period_tick + period_rx + period_cycle + hook_insn + (port.peer_insn - period_peer);
    if (period_started && wall > other) {
        stats_add(&loop_insn, wall - other);
    }
    period_done(cycle_phase);
    track(cycle_phase);
    period_tick = period_rx = period_cycle = hook_insn = 0;
#ifdef OG_MCU_SPLIT
    memset(og_prof_insn, 0, sizeof(og_prof_insn));
#endif
    period_peer = port.peer_insn;
    period_started = true;
    period_stamp = og_mcu_insn_stamp();
}

#ifdef OG_MCU_MDI
/* One MDI line once the run is in RUN: links the G-code interpreter and planner (mk/mcu.mk's
 * mcu-mdi image measures their size); refused, MDI is not served on the path. */
static int mdi_poll(void *ctx, int *client, char *line, size_t n, bool *overlong)
{
    static const char text[] = "G1 X0 Y0 Z0 F600";
    (void)ctx;
    if (mdi_sent || app.phase != OG_APP_RUN || n < sizeof(text)) {
        return 0;
    }
    mdi_sent = true;
    memcpy(line, text, sizeof(text));
    *client = 1;
    *overlong = false;
    return 1;
}

/* The reply, kept for the JSON line. */
static void mdi_reply_line(void *ctx, int client, const char *text)
{
    (void)ctx;
    (void)client;
    og_sbuf b;
    og_sb_init(&b, mdi_reply, sizeof(mdi_reply));
    og_sb_puts(&b, text);
}

/* '?' is never sent here; the table needs an answer. */
static void mdi_status(void *ctx, int client, const og_app *a)
{
    (void)a;
    mdi_reply_line(ctx, client, "{}");
}
#endif

/* Append "key": (after a comma unless the object just opened). */
static void put_key(og_sbuf *b, const char *key)
{
    const char last = b->len > 0 && b->len < b->n ? b->p[b->len - 1] : '{';
    og_sb_puts(b, last == '{' ? "\"" : ", \"");
    og_sb_puts(b, key);
    og_sb_puts(b, "\": ");
}

/* "key": unsigned. */
static void put_u(og_sbuf *b, const char *key, uint32_t v)
{
    put_key(b, key);
    og_sb_putu(b, v);
}

/* "key": "string" (quotes and backslashes escaped). */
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

/* "key": {"mean": ..., "max": ...}. */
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
    static char line[3072];
    og_sbuf b;
    og_sb_init(&b, line, sizeof(line));
    og_sb_putc(&b, '{');
    put_s(&b, "board", OG_MCU_BOARD_NAME);
    put_s(&b, "cpu", OG_MCU_CPU_NAME);
    put_s(&b, "float", OG_MCU_FLOAT_NAME);
    put_s(&b, "real", OG_REAL_NAME);
    put_u(&b, "insn_per_tick_milli", insn_per_tick_milli);
    put_u(&b, "insn_quantum", OG_MCU_INSN_PER_TICK);
    put_u(&b, "insn_boot_configure_total", boot_insn);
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
    put_key(&b, "insn_run_split");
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
    put_stats(&b, "insn_port_loop", &loop_insn);
    put_u(&b, "stack_servo_bytes", og_mcu_stack_high_water_bytes(OG_MCU_STACK_SERVO));
    put_u(&b, "stack_servo_size_bytes", og_mcu_stack_size_bytes(OG_MCU_STACK_SERVO));
    put_u(&b, "stack_main_bytes", og_mcu_stack_high_water_bytes(OG_MCU_STACK_MAIN));
    put_u(&b, "text_bytes", (uint32_t)(uintptr_t)og_mcu_text_end);
    put_u(&b, "data_bytes", (uint32_t)((og_mcu_data_end - og_mcu_data_start) * 4));
    put_u(&b, "bss_bytes",
          (uint32_t)((og_mcu_bss_end - og_mcu_bss_start) * 4 +
                     (og_mcu_data_start - og_mcu_servo_stack_bottom) * 4));
    put_key(&b, "max_following_error_um");
    og_sb_putr(&b, (og_real)fe_run_max_m * OG_R(1e6));
    put_key(&b, "max_following_error_all_um");
    og_sb_putr(&b, og_servo_max_following_error_m(&app.ss) * OG_R(1e6));
    put_key(&b, "path_end_reached");
    og_sb_puts(&b, path_end_reached ? "true" : "false");
    put_u(&b, "path_end_cycle", path_end_cycle);
    put_s(&b, "phase", og_app_phase_name(app.phase));
    put_s(&b, "fault", app.ss.faulted ? og_servo_fault_name(app.ss.fault) : "");
    put_s(&b, "error", error[0] ? error : app.error);
    put_u(&b, "sdo_aborts", drives.sdo_aborts);
    put_key(&b, "fx_servo_path");
    og_mcu_fx_bench_json(&b);
#ifdef OG_MCU_MDI
    put_s(&b, "mdi_reply", mdi_reply);
#endif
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

/* Check the core and the counter, plan the path, run the controller to DONE, report. */
int main(void)
{
    og_mcu_insn_init();
    const uint32_t cal = og_mcu_insn_calibrate_milli();
    const char *error = "";
    if (og_mcu_cpu_partno() != OG_MCU_CPU_PARTNO) {
        error = "the image is built for " OG_MCU_CPU_NAME " (qemu-system-arm -M " OG_MCU_BOARD_NAME
                ") and runs on another core";
    } else if (cal < OG_MCU_INSN_PER_TICK * 1000u - 100u ||
               cal > OG_MCU_INSN_PER_TICK * 1000u + 100u) {
        error = "instruction counter not at 40 instructions per SysTick count: run under "
                "qemu-system-arm -icount shift=0";
    }
    const char *serr = setup();
    if (serr[0] != '\0') {
        error = serr;
    }
    og_sim402_init(&drives, &mach);
    og_mcu_port_init(&port, &hal);
    port.stop_after_us = SIM_LIMIT_US;
    hal.cycle_hook = cycle_hook;
#ifdef OG_MCU_MDI
    hal.mdi_request = og_app_mdi; /* without it, the G-code front end is not linked in */
    hal.mdi_poll = mdi_poll;
    hal.mdi_reply = mdi_reply_line;
    hal.mdi_status = mdi_status;
#endif
    const bool can_run = error[0] == '\0';
    if (can_run) {
        const int rc = og_port_run(&hal, &mach, &prm, &app, NULL);
        if (rc < 0) {
            error = "og_app_start refused the parameters";
        } else if (app.stop_requested) {
            error = "stopped: the run did not end within 60 s of simulated time";
        }
    }
    /* The fixed-point servo path on its own (fx_bench.h), after the controller (whose figures
     * it then cannot move, not even by the counter's phase): its own state, in thread mode. */
    if (can_run) {
        const char *fx_error = og_mcu_fx_bench_run(&mach, &prm.servo);
        if (error[0] == '\0') {
            error = fx_error;
        }
    }
    const bool ok = error[0] == '\0' && app.exit_code == 0 && !app.ss.faulted && path_end_reached;
    report(cal, error, ok);
    return ok ? 0 : 1;
}
