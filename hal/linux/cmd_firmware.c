/* og-firmware - the machine controller: CANopen master of three CiA 402 drives in cyclic
 * synchronous torque over SocketCAN, running the computed-torque servo loop at the SYNC period.
 *
 *   og-firmware --can IFACE [--config F] [--path thesis-circle | --program PROG.ngc]
 *               [--mdi SOCKET] [--duration S] [--log FILE.csv] [--summary-json FILE]
 *               [--boot-timeout S] [--rt PRIORITY]
 *   og-firmware --check PROG.ngc [--config F]
 *
 * --check: the whole-program pre-check (docs/gcode.md), no CAN: duration, peaks, every violation
 * with its line; exit 0 when clean, 1 otherwise. Otherwise: boot (NMT reset communication,
 * boot-ups awaited), configuration of every drive by SDO, NMT start, CiA 402 enable, then the
 * motion: hold the current pose, a joint-space approach to the start of the path or program (a
 * program starts at the isotropic pose), hold, the path (held until --duration, 12 s) or the
 * program (then 0.5 s held, or held until --duration; cut short by it with a controlled stop along
 * the path), and a controlled stop (quick stop, drives disabled: the z axis is
 * held by its brake). --mdi serves a Unix socket (firmware/mdi.h: G-code lines, '?', '!', '~')
 * after the program, or from the start without one, until SIGINT/SIGTERM. Every cycle: SYNC ->
 * TPDO1 of the three drives -> servo cycle -> RPDO1 (torque) and RPDO2 (controlword, on change).
 * Faults (DESIGN.md §8) latch a quick stop of every drive; SIGINT/SIGTERM stop the same way.
 * Exit status: 0 when the run completed, 1 on a fault or an error, 2 on usage errors.
 */
#include <errno.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "firmware/canopen.h"
#include "firmware/cia402.h"
#include "firmware/drive.h"
#include "firmware/kinematics.h"
#include "firmware/mdi.h"
#include "firmware/motion.h"
#include "firmware/servo.h"
#include "firmware/trajectory.h"
#include "hal/linux/can_socket.h"
#include "hal/linux/mdi_socket.h"
#include "hal/linux/og_config.h"
#include "hal/linux/og_program.h"
#include "hal/linux/og_report.h"
#include "hal/linux/og_track.h"
#include "hal/linux/periodic.h"

#define N_AXES 3
#define HOLD_S 0.5         /* hold before and after the approach move */
#define SETTLE_S 0.05      /* error figures skip the first 50 ms of the path, as og-sim */
#define STOP_S 0.3         /* quick stop, then disable */
#define TPDO_WAIT_FRAC 0.85 /* wait for the TPDOs at most this fraction of a period */
#define APPROACH_SLOWDOWN 2.0 /* the approach takes this many times its minimum time */

#define START_TOL_M 1e-5 /* the approach ends where the path or program starts (float: MGD(MGI) 4e-6) */
#define IN_POSITION_M 10e-6      /* an MDI move answers "ok" once every joint is this close, */
#define IN_POSITION_M_S 1e-3     /* ... and slower than this, */
#define IN_POSITION_TIMEOUT_S 2.0 /* ... or "error: not in position" after this long */

static const char usage[] =
    "usage: og-firmware --can IFACE [--config F] [--path thesis-circle | --program PROG.ngc]\n"
    "                   [--mdi SOCKET] [--duration S] [--log FILE.csv] [--summary-json FILE]\n"
    "                   [--boot-timeout S] [--rt PRIO]\n"
    "       og-firmware --check PROG.ngc [--config F]\n";

/* PH_PATH runs the path, the program or the MDI session. */
enum phase { PH_HOLD0, PH_APPROACH, PH_HOLD1, PH_PATH, PH_STOP, PH_DONE };

static const char *const phase_name[] = {"enabling", "approach", "hold", "run", "stopping",
                                         "done"};

struct fw {
    og_config cfg;
    og_co_cfg co;
    og_co_master m;
    og_co_tx tx;
    og_cia402_cfg c4cfg;
    og_cia402 c4[N_AXES];
    uint16_t controlword[N_AXES];
    og_servo_config scfg;
    og_servo_state ss;
    hal_can can;
    hal_periodic clk;
    int tpdo1_slot;
    int tx_errors;
    const char *ifname;
};

/* Figures of the run (the og-sim summary keys plus the bus and timing ones). */
struct figures {
    long cycles;
    long late_cycles;
    long skipped_syncs;
    long path_cycles;
    og_track track;
    double peak_force;
    double compute_max_us, compute_sum_us;
    double boot_s;
    double bus_load;
};

static uint32_t now_us(void)
{
    return (uint32_t)(hal_periodic_now_ns() / 1000);
}

static int die(const char *fmt, const char *a)
{
    fprintf(stderr, "og-firmware: ");
    fprintf(stderr, fmt, a);
    fputc('\n', stderr);
    return 1;
}

/* Send every frame the master queued. */
static void flush_tx(struct fw *f)
{
    for (int i = 0; i < f->tx.n; i++) {
        if (hal_can_send(&f->can, &f->tx.frame[i]) < 0) {
            f->tx_errors++;
        }
    }
    og_co_tx_clear(&f->tx);
}

/* Receive and dispatch frames for up to timeout_us (0: only what is queued). Returns once
 * done() is true (when given) or the time is up. */
static void pump(struct fw *f, int timeout_us, bool (*done)(const struct fw *))
{
    const int64_t end_ns = hal_periodic_now_ns() + (int64_t)timeout_us * 1000;
    for (;;) {
        if (done != NULL && done(f)) {
            return;
        }
        int64_t left_ns = end_ns - hal_periodic_now_ns();
        og_co_frame fr;
        int r = hal_can_recv(&f->can, &fr, left_ns > 0 ? (int)(left_ns / 1000) : 0, NULL);
        if (r <= 0) {
            return;
        }
        if (fr.flags & OG_CO_FLAG_ERR) {
            continue; /* decoded into f->can.status by the HAL */
        }
        og_co_rx(&f->co, &f->m, &fr, now_us(), &f->tx);
        flush_tx(f);
    }
}

static bool all_tpdo1(const struct fw *f)
{
    for (int i = 0; i < N_AXES; i++) {
        if (!(f->m.node[i].sync_rx_mask & (1u << f->tpdo1_slot))) {
            return false;
        }
    }
    return true;
}

static bool all_booted(const struct fw *f)
{
    for (int i = 0; i < N_AXES; i++) {
        if (!f->m.node[i].hb.bootup_seen) {
            return false;
        }
    }
    return true;
}

static bool all_configured(const struct fw *f)
{
    for (int i = 0; i < N_AXES; i++) {
        if (f->m.node[i].script.status == OG_CO_SCRIPT_RUNNING) {
            return false;
        }
    }
    return true;
}

/* Names of the nodes for which pred is false, "1, 3". */
static const char *missing_nodes(const struct fw *f, bool (*ok)(const struct fw *, int), char *buf,
                                 size_t n)
{
    buf[0] = '\0';
    for (int i = 0; i < N_AXES; i++) {
        if (!ok(f, i)) {
            size_t len = strlen(buf);
            snprintf(buf + len, n - len, "%s%d (%c)", len ? ", " : "", f->co.node_id[i],
                     og_report_axis(i));
        }
    }
    return buf;
}

static bool booted(const struct fw *f, int i)
{
    return f->m.node[i].hb.bootup_seen;
}

/* Boot: NMT reset communication to all, boot-ups awaited; then every drive configured by SDO. */
static int boot_and_configure(struct fw *f, double boot_timeout_s)
{
    og_co_master_init(&f->co, &f->m, now_us());
    og_co_nmt(&f->co, &f->m, OG_CO_NMT_RESET_COMM, 0, &f->tx);
    flush_tx(f);
    pump(f, (int)(boot_timeout_s * 1e6), all_booted);
    if (!all_booted(f)) {
        char buf[64];
        return die("no boot-up from drive node %s: check the bus and the drive's power",
                   missing_nodes(f, booted, buf, sizeof(buf)));
    }
    for (int i = 0; i < N_AXES; i++) {
        if (og_co_configure(&f->co, &f->m, i, now_us(), &f->tx) != OG_OK) {
            return die("cannot start the configuration of drive %s", "");
        }
    }
    flush_tx(f);
    const int64_t end_ns = hal_periodic_now_ns() + 5000000000LL;
    while (!all_configured(f) && hal_periodic_now_ns() < end_ns && !hal_periodic_stop_requested()) {
        pump(f, 2000, all_configured);
        og_co_tick(&f->co, &f->m, now_us(), &f->tx);
        flush_tx(f);
    }
    for (int i = 0; i < N_AXES; i++) {
        if (f->m.node[i].script.status != OG_CO_SCRIPT_DONE) {
            char rep[160], msg[200];
            og_co_script_report(&f->m.node[i].script, rep, sizeof(rep));
            snprintf(msg, sizeof(msg), "drive node %d (%c): configuration %s", f->co.node_id[i],
                     og_report_axis(i), rep);
            return die("%s", msg);
        }
    }
    og_co_nmt(&f->co, &f->m, OG_CO_NMT_START, 0, &f->tx);
    flush_tx(f);
    return 0;
}

/* Faults the master and the drive state machines found, raised into the servo. */
static void supervise(struct fw *f, const og_cia402_out out[N_AXES], int skipped, og_real t)
{
    for (int i = 0; i < N_AXES; i++) {
        const og_co_node *n = &f->m.node[i];
        if (n->hb.lost || n->rebooted) {
            og_servo_raise(&f->ss, OG_SERVO_HEARTBEAT_LOST, i, 0, t);
        } else if (n->emcy.fault) {
            og_servo_raise(&f->ss, OG_SERVO_EMCY, i, (og_real)n->emcy.fault_emcy.code, t);
        } else if (n->tpdo_missing) {
            og_servo_raise(&f->ss, OG_SERVO_TPDO_MISSING, i, (og_real)n->tpdo_missed, t);
        } else if (out[i].events & (OG_CIA402_EV_LEFT_OE | OG_CIA402_EV_FAULT | OG_CIA402_EV_MODE)) {
            og_servo_raise(&f->ss, OG_SERVO_STATUSWORD, i, (og_real)n->statusword, t);
        }
    }
    if (skipped >= f->cfg.overrun_fault_periods) {
        og_servo_raise(&f->ss, OG_SERVO_OVERRUN, -1, (og_real)skipped, t);
    }
    if (f->can.status.state == HAL_CAN_BUS_OFF || f->can.status.state == HAL_CAN_ERROR_PASSIVE) {
        og_servo_raise(&f->ss, OG_SERVO_BUS, -1, (og_real)f->can.status.state, t);
    }
    if (hal_periodic_stop_requested()) {
        og_servo_raise(&f->ss, OG_SERVO_STOP_REQUEST, -1, (og_real)hal_periodic_stop_signal(), t);
    }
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
static void status_json(char *buf, size_t n, const char *phase, const og_mot *mo,
                        const og_servo_state *ss, const og_traj_sample *d,
                        const og_servo_command *c, const og_real p_meas[3],
                        const int32_t position_inc[3], long cycles)
{
    snprintf(buf, n,
             "{\"state\": \"%s\", \"phase\": \"%s\", \"line\": %d, "
             "\"p_m\": [%.9g, %.9g, %.9g], \"q_m\": [%.9g, %.9g, %.9g], "
             "\"position_inc\": [%ld, %ld, %ld], "
             "\"following_error_m\": [%.4e, %.4e, %.4e], \"fault\": \"%s\", \"cycles\": %ld}",
             og_mot_state_name(mo->state), phase, og_mot_line(mo), (double)p_meas[0],
             (double)p_meas[1], (double)p_meas[2], (double)c->q_m[0], (double)c->q_m[1],
             (double)c->q_m[2], (long)position_inc[0], (long)position_inc[1],
             (long)position_inc[2], (double)(d->q_m[0] - c->q_m[0]), (double)(d->q_m[1] - c->q_m[1]),
             (double)(d->q_m[2] - c->q_m[2]), ss->faulted ? og_servo_fault_name(ss->fault) : "",
             cycles);
}

/* The configuration and the bus budget: everything checked before anything is sent. */
static int load_config(struct fw *f, const char *config_path, struct figures *fig)
{
    og_config_defaults(&f->cfg);
    if (config_path != NULL) {
        char err[512];
        if (og_config_load(config_path, &f->cfg, err, sizeof(err)) != 0) {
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

/* Serve the MDI requests waiting on the socket (one cycle's worth). */
static void serve_mdi(hal_mdi *sock, og_mdi *md, og_mot *mo, const og_machine *m,
                      const char *not_ready, const char *status)
{
    hal_mdi_request r;
    char reply[OG_MDI_REPLY_MAX];
    for (int k = 0; k < 8 && hal_mdi_poll(sock, &r) == 1; k++) {
        if (og_mdi_is_status(r.text, r.len)) {
            hal_mdi_reply(sock, r.client, status);
        } else if (r.overlong) {
            hal_mdi_reply(sock, r.client, "error: request longer than 255 bytes");
        } else if (not_ready != NULL) {
            snprintf(reply, sizeof(reply), "error: %s", not_ready);
            hal_mdi_reply(sock, r.client, reply);
        } else if (og_mdi_request(md, mo, m, r.client, r.text, r.len, reply, sizeof(reply)) ==
                   OG_MDI_REPLIED) {
            hal_mdi_reply(sock, r.client, reply);
        }
    }
}

int main(int argc, char **argv)
{
    static struct fw f;
    static og_mot mo;
    static og_mdi md;
    static hal_mdi sock;
    static og_program prog;
    static og_plan_entry approach_st[2], path_st[2];
    static og_plan approach_plan, path_plan;
    struct figures fig;
    const char *config_path = NULL, *log_path = NULL, *summary_path = NULL;
    const char *path_name = NULL, *program_path = NULL, *check_path = NULL, *mdi_path = NULL;
    double duration_s = -1, boot_timeout_s = 5.0;
    int rt_prio = 0;

    memset(&fig, 0, sizeof(fig));
    og_track_init(&fig.track);
    for (int a = 1; a < argc; a++) {
        if (strcmp(argv[a], "--help") == 0 || strcmp(argv[a], "-h") == 0) {
            fputs(usage, stdout);
            return 0;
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
            config_path = val;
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
        if (load_config(&f, config_path, &fig) != 0) {
            return 1;
        }
        char err[512];
        int rc = og_program_load(&prog, check_path, &f.cfg.machine, fig.bus_load, err,
                                 sizeof(err));
        if (rc < 0 || (rc == 1 && prog.plan.count == 0)) {
            og_program_free(&prog);
            return die("%s", err);
        }
        og_program_print_check(stdout, &prog);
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
    if (load_config(&f, config_path, &fig) != 0) {
        return 1;
    }
    const og_machine *mach = &f.cfg.machine;
    const double period = (double)mach->servo_period_s;
    f.tpdo1_slot = -1;
    for (int k = 0; k < f.co.n_pdos; k++) {
        if (f.co.pdo[k] == &og_co_tpdo1_pos_vel) {
            f.tpdo1_slot = k;
        }
    }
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
        int rc = og_program_load(&prog, program_path, mach, fig.bus_load, err, sizeof(err));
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
            char msg[600];
            snprintf(msg, sizeof(msg), "%s: line %d: M0 waits for an operator to resume: run "
                     "with --mdi SOCKET (request '~'); nothing moved", program_path, line);
            og_program_free(&prog);
            return die("%s", msg);
        }
        run_plan = &prog.plan;
    }
    og_check_options mdi_opt;
    og_check_options_defaults(&mdi_opt);
    mdi_opt.bus_load = (og_real)fig.bus_load;
    og_mdi_init(&md, &mdi_opt);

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
    if (mdi_path != NULL && (rc = hal_mdi_open(&sock, mdi_path)) < 0) {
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
            hal_mdi_close(&sock);
        }
        og_program_free(&prog);
        char msg[128];
        snprintf(msg, sizeof(msg), "%s: %s", f.ifname, strerror(-rc));
        return die("cannot open the CAN interface %s", msg);
    }
    hal_periodic_catch_signals();
    hal_periodic_rt_info rt;
    hal_periodic_rt(rt_prio, rt_prio > 0, &rt);

    int exit_code = 0;
    const int64_t t_boot0 = hal_periodic_now_ns();
    if (boot_and_configure(&f, boot_timeout_s) != 0) {
        exit_code = 1;
        goto out;
    }

    /* The servo loop, from enable to the end of the stop. */
    og_servo_config_defaults(mach, f.cfg.omega_rad_s, f.cfg.sat_budget_s, &f.scfg);
    f.scfg.following_error_max_m = f.cfg.following_error_max_m;
    f.scfg.tpdo_missing_max = (unsigned)f.cfg.tpdo_missing_max;
    og_servo_init(&f.ss);
    og_cia402_cfg_defaults(&f.c4cfg);
    for (int i = 0; i < N_AXES; i++) {
        og_cia402_init(&f.c4[i], now_us());
    }
    hal_periodic_init(&f.clk, (int64_t)llround(period * 1e9));
    enum phase ph = PH_HOLD0;
    double t_phase = 0, t_enabled = -1, t_run_end = -1, settle_s = 0;
    bool have_hold = false, stop_asked = false, mdi_faulted = false;
    double qd_prev[3] = {0, 0, 0};
    og_servo_command cmd;
    memset(&cmd, 0, sizeof(cmd));
    og_real p_meas[3] = {0, 0, 0};
    og_traj_sample d;
    memset(&d, 0, sizeof(d));

    while (ph != PH_DONE) {
        /* Sleep to the master's next SYNC deadline. A late wake-up (host stall, overrun) sends
         * one SYNC and drops the periods that passed (og_co_tick): they are counted (overruns,
         * late_cycles) and a lag of overrun_fault_periods is a servo fault. */
        const uint32_t due_us = f.m.t_sync_us;
        const int64_t t_ns = hal_periodic_now_ns();
        f.clk.next_ns = t_ns + (int64_t)(int32_t)(due_us - (uint32_t)(t_ns / 1000)) * 1000 + 1000;
        if (hal_periodic_wait(&f.clk) == -EINTR) {
            continue;
        }
        const int32_t lag_us = (int32_t)(now_us() - due_us);
        const int skipped = lag_us > 0 ? (int)(lag_us / (int32_t)f.co.sync_period_us) : 0;
        const double late_us = lag_us > 0 ? (double)lag_us : 0.0;
        if (2 * (double)lag_us > period * 1e6) {
            fig.late_cycles++;
        }
        fig.skipped_syncs += skipped;
        /* SYNC, then the drives' TPDO1 (and whatever else arrives). One cycle per SYNC sent:
         * the lockstep drives advance one period per SYNC, so the motion's time must too (a
         * wake-up before the deadline sends none: sleep again). */
        /* Frames that came in since the last cycle (a TPDO later than the wait, after a host
         * stall) are taken now, before the SYNC: else the next cycle would take the previous
         * SYNC's TPDO as its own and run one period behind from then on. */
        pump(&f, 0, NULL);
        const uint32_t syncs = f.m.sync_count;
        og_co_tick(&f.co, &f.m, now_us(), &f.tx);
        flush_tx(&f);
        if (f.m.sync_count == syncs) {
            continue;
        }
        pump(&f, (int)(period * 1e6 * TPDO_WAIT_FRAC), all_tpdo1);
        const int64_t t_c1 = hal_periodic_now_ns();

        og_servo_feedback fb;
        bool all_ready = true;
        og_cia402_out c4out[N_AXES];
        for (int i = 0; i < N_AXES; i++) {
            const og_co_node *n = &f.m.node[i];
            fb.position_inc[i] = n->position_inc;
            fb.velocity_inc_s[i] = n->velocity_inc_s;
            fb.fresh[i] = (n->sync_rx_mask & (1u << f.tpdo1_slot)) != 0;
        }
        /* Where the machine is: the first feedback is the pose held, and the approach goes from
         * there to the start of the path or program. */
        if (!have_hold && fb.fresh[0] && fb.fresh[1] && fb.fresh[2]) {
            og_real hold_q[3];
            for (int i = 0; i < N_AXES; i++) {
                hold_q[i] = og_drive_inc_to_m(mach, fb.position_inc[i]);
            }
            have_hold = true;
            int aerr = og_mot_init(&mo, mach, hold_q);
            if (aerr == OG_OK && run_plan != NULL) {
                og_traj_sample s0;
                aerr = og_plan_sample_at(mach, run_plan, 0, &s0, NULL);
                if (aerr == OG_OK) {
                    aerr = og_mot_plan_joint_move(mach, hold_q, s0.q_m, APPROACH_SLOWDOWN,
                                                  &approach_plan, approach_st, 2, &viol);
                }
            }
            if (aerr != OG_OK) {
                char msg[256];
                die("the approach to the start is not legal: %s",
                    og_report_violation(msg, sizeof(msg), aerr, &viol));
                og_servo_raise(&f.ss, OG_SERVO_CONTROL, -1, (og_real)aerr, 0);
            }
        }

        /* Drive state machines: enable, or quick stop / disable once stopping. */
        enum og_cia402_request req = OG_CIA402_REQ_ENABLE;
        if (ph == PH_STOP) {
            req = t_phase < STOP_S ? OG_CIA402_REQ_QUICK_STOP : OG_CIA402_REQ_DISABLE;
        } else if (f.ss.faulted) {
            req = OG_CIA402_REQ_QUICK_STOP;
        }
        for (int i = 0; i < N_AXES; i++) {
            const og_co_node *n = &f.m.node[i];
            /* Before the first enable, a drive left in Fault or Quick stop active by an earlier
             * session is reset first (a rising edge of bit 7), then enabled. */
            enum og_cia402_request r = req;
            const enum og_cia402_state st4 = og_cia402_decode(n->statusword);
            if (req == OG_CIA402_REQ_ENABLE && t_enabled < 0 && n->status_seen &&
                (st4 == OG_CIA402_FAULT || st4 == OG_CIA402_FAULT_REACTION_ACTIVE ||
                 st4 == OG_CIA402_QUICK_STOP_ACTIVE || f.c4[i].latched)) {
                r = OG_CIA402_REQ_FAULT_RESET;
            }
            f.controlword[i] = og_cia402_step(&f.c4cfg, &f.c4[i], n->statusword,
                                              n->mode_display, r, now_us(), &c4out[i]);
            all_ready = all_ready && c4out[i].ready;
        }
        const og_real t_now = (og_real)((double)fig.cycles * period);
        if (ph != PH_STOP && t_enabled >= 0) {
            supervise(&f, c4out, skipped, t_now);
        }

        /* Desired state: the motion supervisor (holding, approach, path, program, MDI); while
         * stopping, where the motion was, at rest (the drives quick-stop anyway). */
        if (ph == PH_STOP) {
            for (int i = 0; i < N_AXES; i++) {
                d.qd_m_s[i] = d.qdd_m_s2[i] = 0;
                d.pd_m_s[i] = d.pdd_m_s2[i] = 0;
            }
        } else if (have_hold) {
            og_mot_step(&mo, mach, (og_real)period, &d);
        }

        /* The servo cycle. Its torque goes out from the start: a drive applies it only in
         * Operation enabled, so the z axis is held from the moment its brake opens. */
        if (have_hold) {
            og_servo_cycle(mach, &f.scfg, &f.ss, &d, &fb, t_now, (og_real)period, &cmd);
        }
        const int16_t *torque = cmd.torque_permille;
        if (!all_ready && ph != PH_STOP && !f.ss.faulted) {
            og_ctl_init(&f.ss.ctl); /* no integral wind-up while enabling */
        } else if (t_enabled < 0) {
            t_enabled = (double)(hal_periodic_now_ns() - t_boot0) * 1e-9;
            fig.boot_s = t_enabled;
        }
        og_co_send_rpdos(&f.co, &f.m, now_us(), torque, f.controlword, &f.tx);
        flush_tx(&f);
        const int64_t t_c2 = hal_periodic_now_ns();
        const double compute_us = (double)(t_c2 - t_c1) / 1e3;
        fig.compute_max_us = fmax(fig.compute_max_us, compute_us);
        fig.compute_sum_us += compute_us;

        /* MDI replies: moves that ended, or every waiting request once faulted. */
        if (mdi_path != NULL) {
            char reply[OG_MDI_REPLY_MAX];
            int who;
            if (f.ss.faulted && !mdi_faulted) {
                mdi_faulted = true;
                char why[96];
                snprintf(why, sizeof(why), "fault: %s", og_servo_fault_name(f.ss.fault));
                while (og_mdi_abort(&md, why, &who, reply, sizeof(reply))) {
                    hal_mdi_reply(&sock, who, reply);
                }
            }
            bool in_pos = true;
            double fe_max = 0;
            for (int i = 0; i < N_AXES; i++) {
                const double fe = fabs((double)(d.q_m[i] - cmd.q_m[i]));
                fe_max = fmax(fe_max, fe);
                in_pos = in_pos && fe <= IN_POSITION_M &&
                         fabs((double)cmd.qd_m_s[i]) <= IN_POSITION_M_S;
            }
            settle_s = og_mdi_settling(&md, &mo) ? settle_s + period : 0;
            if (settle_s > IN_POSITION_TIMEOUT_S) {
                char why[128];
                snprintf(why, sizeof(why), "not in position %.1f s after the move: following "
                         "error %.1f um", IN_POSITION_TIMEOUT_S, fe_max * 1e6);
                if (og_mdi_abort(&md, why, &who, reply, sizeof(reply))) {
                    hal_mdi_reply(&sock, who, reply);
                }
                settle_s = 0;
            }
            while (!f.ss.faulted && og_mdi_poll(&md, &mo, in_pos, &who, reply, sizeof(reply))) {
                hal_mdi_reply(&sock, who, reply);
            }
        }

        /* Figures and log. */
        og_kin_mgd(mach, cmd.q_m, p_meas);
        /* MDI requests, once the cycle's RPDOs are out: planning and pre-checking a line takes
         * a few 100 us (og-bench mdi_request_us) and must not delay the torque; a move accepted
         * now starts with the next cycle. */
        if (mdi_path != NULL && have_hold) {
            char status[512];
            status_json(status, sizeof(status), phase_name[ph], &mo, &f.ss, &d, &cmd, p_meas,
                        fb.position_inc, fig.cycles);
            const char *not_ready = NULL;
            if (f.ss.faulted) {
                not_ready = "fault latched: the drives are stopping";
            } else if (ph != PH_PATH) {
                not_ready = ph == PH_STOP ? "stopping" : "not ready: the machine is enabling";
            }
            serve_mdi(&sock, &md, &mo, mach, not_ready, status);
        }

        double qdd_meas[3];
        for (int i = 0; i < N_AXES; i++) {
            qdd_meas[i] = ((double)cmd.qd_m_s[i] - qd_prev[i]) / period;
            qd_prev[i] = (double)cmd.qd_m_s[i];
            fig.peak_force = fmax(fig.peak_force, fabs((double)cmd.ctl.force_n[i]));
        }
        if (ph == PH_PATH && t_phase >= SETTLE_S && !f.ss.faulted) {
            double q_d[3], q[3], p_d[3], p[3];
            for (int i = 0; i < N_AXES; i++) {
                q_d[i] = (double)d.q_m[i];
                q[i] = (double)cmd.q_m[i];
                p_d[i] = (double)d.p_m[i];
                p[i] = (double)p_meas[i];
            }
            og_track_add_line(&fig.track, og_mot_line(&mo), q_d, q, p_d, p);
        }
        if (log && all_ready) {
            log_row(log, ph == PH_PATH ? t_phase : -1.0, (int)ph, &d, p_meas, &cmd, qdd_meas,
                    compute_us, late_us, (int)f.ss.fault);
        }
        fig.cycles++;
        fig.path_cycles += ph == PH_PATH;

        /* Phase sequencing. */
        t_phase += period;
        if (f.ss.faulted && ph != PH_STOP) {
            ph = PH_STOP;
            t_phase = 0;
        } else if (ph == PH_HOLD0 && all_ready && have_hold && t_phase >= HOLD_S) {
            if (run_plan != NULL) {
                og_mot_start(&mo, mach, &approach_plan, (og_real)START_TOL_M);
                ph = PH_APPROACH;
            } else {
                ph = PH_PATH; /* MDI alone: from where the machine is */
            }
            t_phase = 0;
        } else if (ph == PH_APPROACH && mo.state == OG_MOT_IDLE) {
            ph = PH_HOLD1;
            t_phase = 0;
        } else if (ph == PH_HOLD1 && t_phase >= HOLD_S) {
            if (og_mot_start(&mo, mach, run_plan, (og_real)START_TOL_M) != OG_OK) {
                og_servo_raise(&f.ss, OG_SERVO_CONTROL, -1, (og_real)OG_EINVAL, t_now);
            }
            ph = PH_PATH;
            t_phase = 0;
        } else if (ph == PH_PATH) {
            /* The path runs for the duration; a program to its end (then held HOLD_S), cut
             * short by --duration with a controlled stop; MDI until a stop signal. */
            const bool over = duration_s > 0 && t_phase >= duration_s - 0.5 * period;
            if (thesis) {
                if (over) {
                    /* Cut short while moving: stop as on an operator's stop request. */
                    if (mo.state != OG_MOT_IDLE) {
                        og_servo_raise(&f.ss, OG_SERVO_STOP_REQUEST, -1, 0, t_now);
                    }
                    ph = PH_STOP;
                    t_phase = 0;
                }
            } else {
                if (over && mo.state != OG_MOT_IDLE && !stop_asked) {
                    og_mot_stop(&mo);
                    stop_asked = true;
                }
                /* With --duration the run lasts that long (a program that ended is held);
                 * without, a program ends HOLD_S after its END. */
                bool end_now = false;
                if (duration_s > 0) {
                    end_now = over && mo.state == OG_MOT_IDLE;
                } else if (run_plan != NULL && mdi_path == NULL && mo.state == OG_MOT_IDLE &&
                           mo.ended >= 2) {
                    if (t_run_end < 0) {
                        t_run_end = t_phase;
                    }
                    end_now = t_phase >= t_run_end + HOLD_S;
                }
                if (end_now) {
                    ph = PH_STOP;
                    t_phase = 0;
                }
            }
        } else if (ph == PH_STOP && t_phase >= 2 * STOP_S) {
            ph = PH_DONE;
        } else if (ph == PH_HOLD0 && !all_ready && t_phase > boot_timeout_s) {
            char buf[128] = "";
            for (int i = 0; i < N_AXES; i++) {
                if (!c4out[i].ready) {
                    size_t len = strlen(buf);
                    snprintf(buf + len, sizeof(buf) - len, "%snode %d: %s", len ? ", " : "",
                             f.co.node_id[i], og_cia402_state_name(c4out[i].state));
                }
            }
            die("drives not in Operation enabled: %s", buf);
            exit_code = 1;
            ph = PH_STOP;
            t_phase = 0;
        }
    }
    if (f.ss.faulted && f.ss.fault != OG_SERVO_STOP_REQUEST) {
        char msg[160];
        snprintf(msg, sizeof(msg), "%s (axis %c, value %g) at t = %.3f s",
                 og_servo_fault_name(f.ss.fault), og_report_axis(f.ss.fault_axis),
                 (double)f.ss.fault_value, (double)f.ss.fault_time_s);
        die("fault: %s; every drive quick-stopped, then disabled", msg);
        for (int i = 0; i < N_AXES; i++) {
            const og_co_node *n = &f.m.node[i];
            fprintf(stderr,
                    "og-firmware: node %d: TPDO1 %u received, %u missed in a row, statusword "
                    "0x%04x, NMT state 0x%02x, %u malformed frames\n",
                    f.co.node_id[i], (unsigned)n->tpdo_count[f.tpdo1_slot],
                    (unsigned)n->tpdo_missed, n->statusword, n->hb.state, (unsigned)n->rx_bad);
        }
        exit_code = 1;
    }

out:
    og_co_nmt(&f.co, &f.m, OG_CO_NMT_PREOP, 0, &f.tx);
    flush_tx(&f);
    hal_can_status st;
    hal_can_get_status(&f.can, &st);
    hal_can_close(&f.can);
    unsigned long lost = (unsigned long)(st.rx_dropped + st.tx_dropped) + f.ss.tpdo_lost +
                         (unsigned long)f.tx_errors;
    char lines[4096], json[6144];
    og_track_lines_json(&fig.track, lines, sizeof(lines));
    snprintf(json, sizeof(json),
             "{\"cycles\": %ld, \"path_cycles\": %ld, \"duration_s\": %.6g, "
             "\"max_joint_error_m\": %.6e, \"rms_joint_error_m\": %.6e, "
             "\"max_cartesian_error_m\": %.6e, \"peak_force_n\": %.6g, \"late_cycles\": %ld, "
             "\"skipped_syncs\": %ld, \"lost_frames\": %lu, \"tpdo_missing_cycles\": %lu, "
             "\"bus_load_worst\": %.4f, \"boot_to_enabled_s\": %.3f, "
             "\"cycle_compute_max_us\": %.1f, \"cycle_compute_mean_us\": %.2f, "
             "\"lateness_mean_us\": %.1f, \"lateness_max_us\": %.1f, \"fault\": \"%s\", "
             "\"sched_fifo\": %s, \"by_line\": %s}",
             fig.cycles, fig.path_cycles, (double)fig.path_cycles * period,
             fig.track.max_joint_error_m, og_track_rms_m(&fig.track),
             fig.track.max_cartesian_error_m, fig.peak_force,
             fig.late_cycles, fig.skipped_syncs, lost, f.ss.tpdo_lost,
             fig.bus_load, fig.boot_s, fig.compute_max_us,
             fig.cycles ? fig.compute_sum_us / (double)fig.cycles : 0.0,
             hal_periodic_mean_lateness_ns(&f.clk.stats) / 1e3,
             (double)f.clk.stats.lateness_max_ns / 1e3,
             f.ss.faulted ? og_servo_fault_name(f.ss.fault) : "", rt.fifo ? "true" : "false",
             lines);
    if (mdi_path != NULL) {
        hal_mdi_flush(&sock, 100);
        hal_mdi_close(&sock);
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
