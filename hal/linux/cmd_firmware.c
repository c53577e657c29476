/* og-firmware - the machine controller: CANopen master of three CiA 402 drives in cyclic
 * synchronous torque over SocketCAN, running the computed-torque servo loop at the SYNC period.
 *
 *   og-firmware --can IFACE [--config F]... [--path thesis-circle | --program PROG.ngc]
 *               [--mdi SOCKET] [--duration S] [--log FILE.csv] [--summary-json FILE]
 *               [--boot-timeout S] [--rt PRIORITY] [--clock realtime|bus]
 *               [--bus-wait-ms MS]
 *   og-firmware --check PROG.ngc [--config F]...
 *
 * --config F (up to 8, in order): each file sets keys over the previous ones (an identified
 * [dynamics] fragment over the machine's config, docs/identification.md).
 * --check: the whole-program pre-check (docs/gcode.md), no CAN: duration, peaks, every violation
 * with its line; exit 0 when clean, 1 otherwise. Otherwise: boot (NMT reset communication,
 * boot-ups awaited), configuration of every drive by SDO, NMT start, CiA 402 enable, then the
 * motion: hold the current pose, a joint-space approach to the start of the path or program (a
 * program starts at the isotropic pose), hold, the path (held until --duration, 12 s) or the
 * program (then 0.5 s held, or held until --duration; cut short by it with a controlled stop along
 * the path), and a controlled stop (quick stop, drives disabled: the z axis is
 * held by its brake). --mdi serves a Unix socket (firmware/mdi.h: G-code lines, '?', '!', '~')
 * after the program, or from the start without one, until SIGINT/SIGTERM; after a fault it stays,
 * the drives disabled, and the request 'reset' starts again once the cause is gone
 * (--exit-on-fault: end instead). Every cycle: SYNC ->
 * TPDO1 of the three drives -> servo cycle -> RPDO1 (torque) and RPDO2 (controlword, on change).
 * Faults (DESIGN.md §8) latch a quick stop of every drive; SIGINT/SIGTERM stop the same way.
 * --clock bus (lockstep, for hardware-in-the-loop runs on a loaded host): the controller's time
 * advances one servo period per SYNC cycle, never faster than real time; each cycle waits for
 * every TPDO1 up to --bus-wait-ms of wall time (1000) so a dead drive is still found; every
 * supervision time counts in that clock (docs/hil.md). Default --clock realtime: the SYNC grid
 * of CLOCK_MONOTONIC, late wake-ups skip periods.
 * Exit status: 0 when the run completed, 1 on a fault or an error, 2 on usage errors.
 */
#include <errno.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "firmware/app.h"
#include "firmware/canopen.h"
#include "firmware/cia402.h"
#include "firmware/drive.h"
#include "firmware/kinematics.h"
#include "firmware/mdi.h"
#include "firmware/motion.h"
#include "firmware/servo.h"
#include "firmware/trajectory.h"
#include "hal/hal.h"
#include "hal/linux/can_socket.h"
#include "hal/linux/mdi_socket.h"
#include "hal/linux/og_config.h"
#include "hal/linux/og_program.h"
#include "hal/linux/og_report.h"
#include "hal/linux/og_track.h"
#include "hal/linux/periodic.h"

#define N_AXES 3
#define MAX_CONFIGS 8 /* --config files, loaded in order: later keys override earlier ones */
#define SETTLE_S 0.05       /* error figures skip the first 50 ms of the path, as og-sim */
#define TPDO_WAIT_FRAC 0.85 /* wait for the TPDOs at most this fraction of a period */

static const char usage[] =
    "usage: og-firmware --can IFACE [--config F]... [--path thesis-circle | --program PROG.ngc]\n"
    "                   [--mdi SOCKET] [--duration S] [--log FILE.csv] [--summary-json FILE]\n"
    "                   [--boot-timeout S] [--rt PRIO] [--exit-on-fault]\n"
    "                   [--clock realtime|bus] [--bus-wait-ms MS]\n"
    "       og-firmware --check PROG.ngc [--config F]...\n";

/* Figures of the run (the og-sim summary keys plus the bus and timing ones). */
struct figures {
    og_track track;
    double peak_force;
    double compute_max_us, compute_sum_us;
    double boot_s;
    double bus_load;
    /* the M0 pauses met: how many cycles each lasted (og-sim --pause-cycles replays them) */
    long pause_cycles[16];
    int pauses;
    bool paused;
};

/* The Linux port: the controller (firmware/app.h) and what it runs on (hal/hal.h). */
struct fw {
    og_config cfg;
    og_co_cfg co;
    og_app_params p;
    og_app app;
    hal_can can;
    hal_periodic clk;
    hal_mdi sock;
    const char *ifname;
    struct figures fig;
    FILE *log;
    og_gcode_aux aux_logged; /* the spindle, coolant, tool last printed */
    int64_t t_boot0_ns, t_cycle_ns;
    /* system calls of the port outside the CAN HAL: clock readings, sleeps, MDI polls */
    uint64_t clock_reads, sleeps, mdi_polls;
    bool was_enabled;
    double qd_prev[3];
};

static uint32_t now_us(void)
{
    return (uint32_t)(hal_periodic_now_ns() / 1000);
}

/* A count of the whole run (boot included) per servo cycle. */
static double per_cycle(double x, long cycles)
{
    return cycles > 0 ? x / (double)cycles : 0.0;
}

static int die(const char *fmt, const char *a)
{
    fprintf(stderr, "og-firmware: ");
    fprintf(stderr, fmt, a);
    fputc('\n', stderr);
    return 1;
}

static void log_header(FILE *log)
{
    fputs("t_s,phase,px_d_m,py_d_m,pz_d_m,px_m,py_m,pz_m,q1_d_m,q2_d_m,q3_d_m,q1_m,q2_m,q3_m,"
          "qd1_d_m_s,qd2_d_m_s,qd3_d_m_s,qd1_m_s,qd2_m_s,qd3_m_s,"
          "qdd1_d_m_s2,qdd2_d_m_s2,qdd3_d_m_s2,qdd1_m_s2,qdd2_m_s2,qdd3_m_s2,"
          "force1_n,force2_n,force3_n,cmd1_permille,cmd2_permille,cmd3_permille,"
          "fault,compute_us,lateness_us\n",
          log);
}

static void log_row(FILE *log, double t, int phase, const og_traj_sample *d, const og_real p[3],
                    const og_servo_command *c, const double qdd[3], double compute_us,
                    double late_us, int fault)
{
    fprintf(log, "%.6f,%d", t, phase);
    const og_real *v[] = {d->p_m, p, d->q_m, c->q_m, d->qd_m_s, c->qd_m_s, d->qdd_m_s2};
    for (size_t k = 0; k < sizeof(v) / sizeof(v[0]); k++) {
        fprintf(log, ",%.10g,%.10g,%.10g", (double)v[k][0], (double)v[k][1], (double)v[k][2]);
    }
    fprintf(log, ",%.8g,%.8g,%.8g", qdd[0], qdd[1], qdd[2]);
    fprintf(log, ",%.6g,%.6g,%.6g,%d,%d,%d,%d,%.2f,%.1f\n", (double)c->ctl.force_n[0],
            (double)c->ctl.force_n[1], (double)c->ctl.force_n[2], c->torque_permille[0],
            c->torque_permille[1], c->torque_permille[2], fault, compute_us, late_us);
}

/* One JSON line of status for the MDI '?' request. */
static const char *spindle_name(int spindle)
{
    return spindle == 3 ? "cw" : (spindle == 4 ? "ccw" : "off");
}

static const char *coolant_name(unsigned coolant)
{
    static const char *const names[4] = {"off", "mist", "flood", "mist+flood"};
    return names[coolant & 3u];
}

static void status_json(char *buf, size_t n, const og_app *app)
{
    og_app_status st;
    og_app_status_get(app, &st);
    snprintf(buf, n,
             "{\"state\": \"%s\", \"phase\": \"%s\", \"line\": %d, "
             "\"p_m\": [%.9g, %.9g, %.9g], \"q_m\": [%.9g, %.9g, %.9g], "
             "\"position_inc\": [%ld, %ld, %ld], "
             "\"following_error_m\": [%.4e, %.4e, %.4e], \"fault\": \"%s\", \"cycles\": %lu, "
             "\"spindle\": \"%s\", \"spindle_rpm\": %.6g, \"coolant\": \"%s\", \"tool\": %d}",
             st.state, st.phase, st.line, (double)st.p_m[0], (double)st.p_m[1], (double)st.p_m[2],
             (double)st.q_m[0], (double)st.q_m[1], (double)st.q_m[2], (long)st.position_inc[0],
             (long)st.position_inc[1], (long)st.position_inc[2], (double)st.following_error_m[0],
             (double)st.following_error_m[1], (double)st.following_error_m[2], st.fault,
             (unsigned long)st.cycles, spindle_name(st.aux->spindle),
             (double)st.aux->spindle_rpm, coolant_name(st.aux->coolant), st.aux->tool);
}

/* The configuration and the bus budget: everything checked before anything is sent. */
static int load_config(struct fw *f, const char *const *config_paths, int n_config,
                       struct figures *fig)
{
    og_config_defaults(&f->cfg);
    for (int k = 0; k < n_config; k++) {
        char err[512];
        if (og_config_load(config_paths[k], &f->cfg, err, sizeof(err)) != 0) {
            return die("%s", err);
        }
    }
    const og_machine *mach = &f->cfg.machine;
    og_co_cfg_defaults(&f->co);
    f->co.sync_period_us = (uint32_t)lround((double)mach->servo_period_s * 1e6);
    f->co.max_torque_permille = (uint16_t)mach->force_max_permille;
    f->co.tpdo_miss_max = (uint16_t)f->cfg.tpdo_missing_max;
    f->co.hb_consumer_ms = (uint16_t)f->cfg.heartbeat_timeout_ms;
    f->co.drive_hb_consumer_ms = (uint16_t)f->cfg.heartbeat_timeout_ms;
    if (og_co_cfg_validate(&f->co) != OG_OK) {
        return die("%s", "the CANopen configuration is invalid");
    }
    og_co_budget budget;
    int brc = og_co_budget_compute(&f->co, &budget);
    fig->bus_load = (double)budget.cyclic_load;
    if (brc == OG_CO_EBUSLOAD) {
        char msg[128];
        snprintf(msg, sizeof(msg), "%.1f %% of %u bit/s at a %u us period", 100 * fig->bus_load,
                 f->co.bit_rate, f->co.sync_period_us);
        return die("bus budget refused: cyclic traffic needs %s (> 100 %%)", msg);
    }
    if (budget.warn) {
        fprintf(stderr, "og-firmware: warning: cyclic bus load %.1f %% (> 80 %%)\n",
                100 * fig->bus_load);
    }
    return 0;
}

/* ---- the HAL table (hal/hal.h) over SocketCAN, the periodic clock and the MDI socket ---- */

static uint32_t lx_now_us(void *ctx)
{
    ((struct fw *)ctx)->clock_reads++;
    return now_us();
}

static int lx_wait_until_us(void *ctx, uint32_t t_us)
{
    struct fw *f = ctx;
    const int64_t t_ns = hal_periodic_now_ns();
    f->clk.next_ns = t_ns + (int64_t)(int32_t)(t_us - (uint32_t)(t_ns / 1000)) * 1000 + 1000;
    f->clock_reads += 2; /* this reading and the one after the sleep */
    f->sleeps++;
    return hal_periodic_wait(&f->clk);
}

static int lx_can_send(void *ctx, const og_co_frame *fr)
{
    return hal_can_send(&((struct fw *)ctx)->can, fr);
}

static int lx_can_send_batch(void *ctx, const og_co_frame *fr, int n)
{
    return hal_can_send_batch(&((struct fw *)ctx)->can, fr, (size_t)n);
}

static int lx_can_recv(void *ctx, og_co_frame *fr, uint32_t timeout_us)
{
    return hal_can_recv(&((struct fw *)ctx)->can, fr, (int)timeout_us, NULL);
}

static bool lx_can_bus_fault(void *ctx, int *state)
{
    const struct fw *f = ctx;
    *state = (int)f->can.status.state;
    return f->can.status.state == HAL_CAN_BUS_OFF || f->can.status.state == HAL_CAN_ERROR_PASSIVE;
}

static bool lx_stop_requested(void *ctx, int *value)
{
    (void)ctx;
    *value = hal_periodic_stop_signal();
    return hal_periodic_stop_requested();
}

static int lx_mdi_poll(void *ctx, int *client, char *line, size_t n, bool *overlong)
{
    struct fw *f = ctx;
    hal_mdi_request r;
    f->mdi_polls++;
    if (hal_mdi_poll(&f->sock, &r) != 1) {
        return 0;
    }
    const size_t len = r.len < n - 1 ? r.len : n - 1;
    memcpy(line, r.text, len);
    line[len] = '\0';
    *client = r.client;
    *overlong = r.overlong;
    return 1;
}

static void lx_mdi_reply(void *ctx, int client, const char *text)
{
    hal_mdi_reply(&((struct fw *)ctx)->sock, client, text);
}

static void lx_mdi_status(void *ctx, int client, const og_app *app)
{
    char status[512];
    status_json(status, sizeof(status), app);
    lx_mdi_reply(ctx, client, status);
}

/* Figures and the log row of each cycle. */
static void lx_cycle_hook(void *ctx, const og_app *app, enum og_hal_hook when)
{
    struct fw *f = ctx;
    struct figures *fig = &f->fig;
    const double period = (double)f->cfg.machine.servo_period_s;
    const int64_t t_ns = hal_periodic_now_ns();
    if (when == OG_HAL_CYCLE_BEGIN) {
        f->t_cycle_ns = t_ns;
        f->was_enabled = app->enabled;
        return;
    }
    const double compute_us = (double)(t_ns - f->t_cycle_ns) / 1e3;
    fig->compute_max_us = fmax(fig->compute_max_us, compute_us);
    fig->compute_sum_us += compute_us;
    if (!f->was_enabled && app->enabled) {
        fig->boot_s = (double)(t_ns - f->t_boot0_ns) * 1e-9;
    }
    /* The cycle's values with their og_real fields (the fixed build keeps Q formats only). */
    static og_traj_sample d_view;
    static og_servo_command cmd_view;
    og_real p_view[3];
    og_app_view(app, &d_view, &cmd_view, p_view);
    const og_servo_command *cmd = &cmd_view;
    double qdd_meas[3];
    for (int i = 0; i < N_AXES; i++) {
        qdd_meas[i] = ((double)cmd->qd_m_s[i] - f->qd_prev[i]) / period;
        f->qd_prev[i] = (double)cmd->qd_m_s[i];
        fig->peak_force = fmax(fig->peak_force, fabs((double)cmd->ctl.force_n[i]));
    }
    /* Spindle, coolant and tool for the operator or PLC who runs them ([spindle] external). */
    const og_gcode_aux *x = &app->aux;
    if (x->spindle != f->aux_logged.spindle || x->spindle_rpm != f->aux_logged.spindle_rpm ||
        x->coolant != f->aux_logged.coolant || x->tool != f->aux_logged.tool) {
        printf("og-firmware: line %d: spindle %s %.6g rpm, coolant %s, tool %d\n",
               og_mot_line(&app->mo), spindle_name(x->spindle), (double)x->spindle_rpm,
               coolant_name(x->coolant), x->tool);
        fflush(stdout);
        f->aux_logged = *x;
    }
    const bool paused = app->mo.state == OG_MOT_PAUSED;
    if (paused && !fig->paused && fig->pauses < 16) {
        fig->pause_cycles[fig->pauses++] = 0;
    }
    if (paused && fig->pauses > 0) {
        fig->pause_cycles[fig->pauses - 1]++;
    }
    fig->paused = paused;
    const bool in_run = app->cycle_phase == OG_APP_RUN;
    const double t_phase = (double)app->cycle_phase_cycles * period;
    if (in_run && t_phase >= SETTLE_S && !app->ss.faulted) {
        double q_d[3], q[3], p_d[3], p[3];
        for (int i = 0; i < N_AXES; i++) {
            q_d[i] = (double)d_view.q_m[i];
            q[i] = (double)cmd->q_m[i];
            p_d[i] = (double)d_view.p_m[i];
            p[i] = (double)p_view[i];
        }
        og_track_add_line(&fig->track, og_mot_line(&app->mo), q_d, q, p_d, p);
    }
    if (f->log && app->all_ready) {
        log_row(f->log, in_run ? t_phase : -1.0, (int)app->cycle_phase - OG_APP_ENABLE, &d_view,
                p_view, cmd, qdd_meas, compute_us, (double)app->lag_us, (int)app->ss.fault);
    }
}

int main(int argc, char **argv)
{
    static struct fw f;
    static og_program prog;
    static og_plan_entry path_st[2];
    static og_plan path_plan;
    const char *config_paths[MAX_CONFIGS];
    int n_config = 0;
    const char *log_path = NULL, *summary_path = NULL;
    const char *path_name = NULL, *program_path = NULL, *check_path = NULL, *mdi_path = NULL;
    double duration_s = -1, boot_timeout_s = 5.0;
    int rt_prio = 0;
    bool exit_on_fault = false, lockstep = false;
    long bus_wait_ms = 1000;

    memset(&f.fig, 0, sizeof(f.fig));
    og_track_init(&f.fig.track);
    for (int a = 1; a < argc; a++) {
        if (strcmp(argv[a], "--help") == 0 || strcmp(argv[a], "-h") == 0) {
            fputs(usage, stdout);
            return 0;
        }
        if (strcmp(argv[a], "--exit-on-fault") == 0) {
            exit_on_fault = true;
            continue;
        }
        if (a + 1 >= argc) {
            fprintf(stderr, "og-firmware: %s needs a value\n%s", argv[a], usage);
            return 2;
        }
        const char *opt = argv[a], *val = argv[++a];
        char *end = NULL;
        if (strcmp(opt, "--can") == 0) {
            f.ifname = val;
        } else if (strcmp(opt, "--config") == 0) {
            if (n_config == MAX_CONFIGS) {
                fprintf(stderr, "og-firmware: --config %s: more than %d config files\n", val,
                        MAX_CONFIGS);
                return 2;
            }
            config_paths[n_config++] = val;
        } else if (strcmp(opt, "--path") == 0) {
            path_name = val;
        } else if (strcmp(opt, "--program") == 0) {
            program_path = val;
        } else if (strcmp(opt, "--check") == 0) {
            check_path = val;
        } else if (strcmp(opt, "--mdi") == 0) {
            mdi_path = val;
        } else if (strcmp(opt, "--log") == 0) {
            log_path = val;
        } else if (strcmp(opt, "--summary-json") == 0) {
            summary_path = val;
        } else if (strcmp(opt, "--duration") == 0) {
            duration_s = strtod(val, &end);
            if (end == val || *end != '\0' || !(duration_s > 0 && duration_s <= 86400)) {
                return die("--duration '%s' must be a number in (0, 86400] s", val);
            }
        } else if (strcmp(opt, "--boot-timeout") == 0) {
            boot_timeout_s = strtod(val, &end);
            if (end == val || *end != '\0' || !(boot_timeout_s > 0 && boot_timeout_s <= 60)) {
                return die("--boot-timeout '%s' must be a number in (0, 60] s", val);
            }
        } else if (strcmp(opt, "--clock") == 0) {
            if (strcmp(val, "bus") == 0) {
                lockstep = true;
            } else if (strcmp(val, "realtime") == 0) {
                lockstep = false;
            } else {
                return die("--clock '%s' must be realtime or bus", val);
            }
        } else if (strcmp(opt, "--bus-wait-ms") == 0) {
            bus_wait_ms = strtol(val, &end, 10);
            if (end == val || *end != '\0' || bus_wait_ms < 1 || bus_wait_ms > 60000) {
                return die("--bus-wait-ms '%s' must be a count of ms in 1..60000", val);
            }
        } else if (strcmp(opt, "--rt") == 0) {
            rt_prio = (int)strtol(val, &end, 10);
            if (end == val || *end != '\0' || rt_prio < 0 || rt_prio > 99) {
                return die("--rt '%s' must be a priority 0..99", val);
            }
        } else {
            fprintf(stderr, "og-firmware: unknown option '%s'\n%s", opt, usage);
            return 2;
        }
    }
    if (path_name != NULL && program_path != NULL) {
        fprintf(stderr, "og-firmware: --path and --program exclude each other\n%s", usage);
        return 2;
    }
    if (check_path != NULL) {
        /* The pre-check alone: no CAN. */
        if (load_config(&f, config_paths, n_config, &f.fig) != 0) {
            return 1;
        }
        char err[512];
        og_gcode_setup gs;
        og_config_gcode_setup(&f.cfg, &gs);
        int rc = og_program_load(&prog, check_path, &f.cfg.machine, &gs, f.fig.bus_load,
                                 f.cfg.max_duration_s, err, sizeof(err));
        if (rc < 0 || (rc == 1 && prog.plan.count == 0)) {
            og_program_free(&prog);
            return die("%s", err);
        }
        og_program_print_check(stdout, &prog);
        if (rc == 1 && prog.rep.n_violations == 0) {
            printf("%s\n", err);
        }
        og_program_free(&prog);
        return rc == 0 ? 0 : 1;
    }
    if (f.ifname == NULL) {
        fprintf(stderr, "og-firmware: --can IFACE is required\n%s", usage);
        return 2;
    }
    if (path_name != NULL && strcmp(path_name, "thesis-circle") != 0) {
        return die("--path '%s': unknown path (known: thesis-circle)", path_name);
    }
    const bool thesis = program_path == NULL && (path_name != NULL || mdi_path == NULL);
    if (thesis && duration_s < 0) {
        duration_s = 12.0;
    }

    /* Configuration, the bus budget, the path or the program: all checked before anything is
     * sent. */
    if (load_config(&f, config_paths, n_config, &f.fig) != 0) {
        return 1;
    }
    const og_machine *mach = &f.cfg.machine;
    const double period = (double)mach->servo_period_s;
    og_violation viol;
    const og_plan *run_plan = NULL;
    if (thesis) {
        og_traj path;
        int terr = og_traj_thesis_circle(mach, &f.cfg.circle, &path, &viol);
        if (terr == OG_OK) {
            terr = og_mot_plan_single(mach, &path, &path_plan, path_st, 2);
        }
        if (terr != OG_OK) {
            char msg[256];
            return die("thesis-circle: %s", og_report_violation(msg, sizeof(msg), terr, &viol));
        }
        run_plan = &path_plan;
    } else if (program_path != NULL) {
        char err[512];
        og_gcode_setup gs;
        og_config_gcode_setup(&f.cfg, &gs);
        int rc = og_program_load(&prog, program_path, mach, &gs, f.fig.bus_load,
                                 f.cfg.max_duration_s, err, sizeof(err));
        if (rc != 0) {
            if (rc == 1 && prog.plan.count > 0) {
                og_program_print_check(stderr, &prog);
            }
            og_program_free(&prog);
            return die("%s; nothing moved", err);
        }
        if (prog.n_pauses > 0 && mdi_path == NULL) {
            int line = 0;
            for (size_t k = 0; k < prog.plan.count && line == 0; k++) {
                if (prog.plan.entries[k].kind == OG_PLAN_PAUSE) {
                    line = prog.plan.entries[k].line;
                }
            }
            const char *word = "M0";
            for (size_t k = 0; k < prog.n_blocks; k++) {
                if (prog.blocks[k].kind == OG_GCODE_PAUSE && prog.blocks[k].line == line) {
                    word = prog.blocks[k].word;
                    break;
                }
            }
            char msg[600];
            snprintf(msg, sizeof(msg), "%s: line %d: %s waits for an operator to resume%s: run "
                     "with --mdi SOCKET (request '~'); nothing moved", program_path, line, word,
                     strcmp(word, "M6") == 0 ? " (a tool change)" : "");
            og_program_free(&prog);
            return die("%s", msg);
        }
        run_plan = &prog.plan;
    }
    /* The controller's parameters: the configuration, the run asked for. */
    og_app_params *P = &f.p;
    og_app_params_defaults(mach, f.cfg.omega_rad_s, f.cfg.sat_budget_s, P);
    P->co = f.co;
    og_config_servo(&f.cfg, &P->servo);
    P->overrun_fault_periods = (uint16_t)f.cfg.overrun_fault_periods;
    P->plan = run_plan;
    P->path_mode = thesis;
    P->mdi = mdi_path != NULL;
    /* An MDI session stays after a fault, halted, until 'reset' or a stop signal. */
    P->halt_on_fault = mdi_path != NULL && !exit_on_fault;
    P->duration_cycles = duration_s > 0 ? (uint32_t)llround(duration_s / period) : 0;
    P->boot_timeout_us = (uint32_t)llround(boot_timeout_s * 1e6);
    P->enable_timeout_cycles = (uint32_t)llround(boot_timeout_s / period);
    P->mdi_check.bus_load = (og_real)f.fig.bus_load;
    og_config_gcode_setup(&f.cfg, &P->gcode);

    FILE *log = NULL, *sj = NULL;
    if (log_path != NULL && (log = fopen(log_path, "w")) == NULL) {
        og_program_free(&prog);
        return die("%s: cannot write the log", log_path);
    }
    if (summary_path != NULL && (sj = fopen(summary_path, "w")) == NULL) {
        if (log) {
            fclose(log);
        }
        og_program_free(&prog);
        return die("%s: cannot write the summary", summary_path);
    }
    if (log) {
        log_header(log);
    }
    int rc = 0;
    if (mdi_path != NULL && (rc = hal_mdi_open(&f.sock, mdi_path)) < 0) {
        if (log) {
            fclose(log);
        }
        if (sj) {
            fclose(sj);
        }
        og_program_free(&prog);
        char msg[200];
        snprintf(msg, sizeof(msg), "%s: %s", mdi_path, strerror(-rc));
        return die("cannot serve the MDI socket %s", msg);
    }

    rc = hal_can_open(&f.can, f.ifname);
    if (rc < 0) {
        if (log) {
            fclose(log);
        }
        if (sj) {
            fclose(sj);
        }
        if (mdi_path != NULL) {
            hal_mdi_close(&f.sock);
        }
        og_program_free(&prog);
        char msg[128];
        snprintf(msg, sizeof(msg), "%s: %s", f.ifname, strerror(-rc));
        return die("cannot open the CAN interface %s", msg);
    }
    hal_periodic_catch_signals();
    hal_periodic_rt_info rt;
    hal_periodic_rt(rt_prio, rt_prio > 0, &rt);

    /* The controller over the Linux HAL, from boot to the end of the stop. */
    const og_hal hal = {
        .ctx = &f,
        .now_us = lx_now_us,
        .wait_until_us = lx_wait_until_us,
        .can_send = lx_can_send,
        .can_send_batch = lx_can_send_batch,
        .can_recv = lx_can_recv,
        .can_bus_fault = lx_can_bus_fault,
        .stop_requested = lx_stop_requested,
        .mdi_poll = mdi_path != NULL ? lx_mdi_poll : NULL,
        .mdi_request = og_app_mdi,
        .mdi_reply = lx_mdi_reply,
        .mdi_status = lx_mdi_status,
        .cycle_hook = lx_cycle_hook,
        .tpdo_wait_us = (uint32_t)(period * 1e6 * TPDO_WAIT_FRAC),
        .lockstep_wait_us = lockstep ? (uint32_t)bus_wait_ms * 1000u : 0u,
    };
    f.log = log;
    hal_periodic_init(&f.clk, (int64_t)llround(period * 1e9));
    f.t_boot0_ns = hal_periodic_now_ns();
    og_port_stats pst;
    int exit_code = og_port_run(&hal, mach, P, &f.app, &pst);
    const double wall_s = (double)(hal_periodic_now_ns() - f.t_boot0_ns) * 1e-9;
    const double cpu_s = hal_periodic_cpu_s();
    const og_app *app = &f.app;
    if (exit_code < 0) {
        die("the controller refused its parameters: %s", og_app_refusal_name(app->refused));
        exit_code = 1;
    } else if (exit_code != 0) {
        exit_code = 1;
        die("%s", app->error);
        if (app->ss.faulted && app->ss.fault != OG_SERVO_STOP_REQUEST) {
            for (int i = 0; i < N_AXES; i++) {
                const og_co_node *n = &app->m.node[i];
                fprintf(stderr,
                        "og-firmware: node %d: TPDO1 %u received, %u missed in a row, statusword "
                        "0x%04x, NMT state 0x%02x, %u malformed frames\n",
                        f.co.node_id[i], (unsigned)n->tpdo_count[app->tpdo1_slot],
                        (unsigned)n->tpdo_missed, n->statusword, n->hb.state,
                        (unsigned)n->rx_bad);
            }
        }
    }

    hal_can_status st;
    hal_can_get_status(&f.can, &st);
    hal_can_close(&f.can);
    const og_app *app_end = app;
    const long cycles = (long)app_end->cycles, path_cycles = (long)app_end->run_cycles;
    unsigned long lost = (unsigned long)(st.rx_dropped + st.tx_dropped) + app_end->ss.tpdo_lost +
                         (unsigned long)pst.tx_errors;
    char lines[4096], json[6800], pauses[200] = "[";
    og_track_lines_json(&f.fig.track, lines, sizeof(lines));
    for (int k = 0; k < f.fig.pauses; k++) {
        const size_t used = strlen(pauses);
        snprintf(pauses + used, sizeof(pauses) - used, "%s%ld", k ? ", " : "",
                 f.fig.pause_cycles[k]);
    }
    strncat(pauses, "]", sizeof(pauses) - strlen(pauses) - 1);
    snprintf(json, sizeof(json),
             "{\"cycles\": %ld, \"path_cycles\": %ld, \"duration_s\": %.6g, "
             "\"max_joint_error_m\": %.6e, \"rms_joint_error_m\": %.6e, "
             "\"max_cartesian_error_m\": %.6e, \"peak_force_n\": %.6g, \"late_cycles\": %ld, "
             "\"skipped_syncs\": %ld, \"lost_frames\": %lu, \"tpdo_missing_cycles\": %lu, "
             "\"bus_load_worst\": %.4f, \"boot_to_enabled_s\": %.3f, "
             "\"cycle_compute_max_us\": %.1f, \"cycle_compute_mean_us\": %.2f, "
             "\"lateness_mean_us\": %.1f, \"lateness_max_us\": %.1f, \"fault\": \"%s\", "
             "\"sched_fifo\": %s, \"clock\": \"%s\", \"wall_s\": %.3f, \"cpu_s\": %.3f, "
             "\"cpu_us_per_cycle\": %.1f, \"feedback_timeouts\": %lu, "
             "\"lockstep_lag_s\": %.3f, \"can_syscalls_per_cycle\": %.2f, "
             "\"clock_reads_per_cycle\": %.2f, \"sleeps_per_cycle\": %.2f, "
             "\"mdi_polls_per_cycle\": %.2f, \"pause_cycles\": %s, \"by_line\": %s}",
             cycles, path_cycles, (double)path_cycles * period,
             f.fig.track.max_joint_error_m, og_track_rms_m(&f.fig.track),
             f.fig.track.max_cartesian_error_m, f.fig.peak_force,
             (long)pst.late_cycles, (long)app_end->skipped_syncs, lost, app_end->ss.tpdo_lost,
             f.fig.bus_load, f.fig.boot_s, f.fig.compute_max_us,
             cycles ? f.fig.compute_sum_us / (double)cycles : 0.0,
             hal_periodic_mean_lateness_ns(&f.clk.stats) / 1e3,
             (double)f.clk.stats.lateness_max_ns / 1e3,
             app_end->ss.faulted ? og_servo_fault_name(app_end->ss.fault) : "",
             rt.fifo ? "true" : "false", lockstep ? "bus" : "realtime", wall_s, cpu_s,
             per_cycle(cpu_s * 1e6, cycles), (unsigned long)pst.feedback_timeouts,
             (double)pst.lockstep_lag_us * 1e-6, per_cycle((double)st.syscalls, cycles),
             per_cycle((double)(st.clock_reads + f.clock_reads + 2 * (uint64_t)cycles), cycles),
             per_cycle((double)f.sleeps, cycles), per_cycle((double)f.mdi_polls, cycles), pauses,
             lines);
    if (mdi_path != NULL) {
        hal_mdi_flush(&f.sock, 100);
        hal_mdi_close(&f.sock);
    }
    og_program_free(&prog);
    printf("%s\n", json);
    if (sj) {
        fprintf(sj, "%s\n", json);
        fclose(sj);
    }
    if (log) {
        fclose(log);
    }
    return exit_code;
}
