/* og-bench - benchmarks of the core: median nanoseconds per call, one JSON object on stdout.
 *
 * Each figure is the median over BATCHES batches of the mean time of one call in a batch of
 * CALLS calls, with inputs cycling through POINTS poses of the thesis path so no call can be
 * folded away. control_step_ns is one servo step: trajectory sample (MGI, J^-1, bias) + computed
 * torque (MGD, J, A, H, PID) for the three axes. sim_realtime_factor is og-sim's: simulated time
 * over wall time of the 12 s thesis run (plant with its default integration, no log), median of
 * SIM_RUNS runs. motion_step_ns is one period of the motion supervisor on the thesis path (plan
 * entry walk + quintic sample), motion_step_lead_ns the same with the feedforward's lead sample
 * (og_mot_lead, a second quintic sample); mdi_request_us one MDI line interpreted, planned and
 * pre-checked as a program (a 150 mm rapid from the isotropic pose, the calibration's longest
 * move), median of MDI_RUNS: og-firmware does it at the end of a cycle, so it delays the next
 * wake-up. check_blocks_per_s is the whole pre-check (parse + og_program_check, as og-firmware
 * --check) on a generated CAM-like pocket of CAM_MOVES motion blocks, in motion blocks per second
 * of wall time, median of CAM_RUNS (--cam-program N PATH writes that program of N moves). */
#include <errno.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>

#include "firmware/control.h"
#include "firmware/dynamics.h"
#include "firmware/gcode.h"
#include "firmware/kinematics.h"
#include "firmware/mdi.h"
#include "firmware/motion.h"
#include "firmware/planner.h"
#include "firmware/trajectory.h"
#include "hal/linux/og_config.h"
#include "sim_plant/og_sim_c.h"

#define POINTS 256
#define CALLS 2000
#define BATCHES 101
#define SIM_RUNS 5
#define SIM_DURATION_S 12.0
#define MDI_RUNS 51

static volatile double sink;

static double now_ns(void)
{
    struct timespec ts;
    clock_gettime(CLOCK_MONOTONIC, &ts);
    return (double)ts.tv_sec * 1e9 + (double)ts.tv_nsec;
}

static int cmp_double(const void *a, const void *b)
{
    double x = *(const double *)a, y = *(const double *)b;
    return (x > y) - (x < y);
}

struct bench_data {
    const og_config *cfg;
    const og_traj *traj;
    og_ctl_params ctl;
    og_traj_sample s[POINTS];
    og_real force[POINTS][3];
};

typedef double (*bench_fn)(struct bench_data *d, int k);

static double run_mgi(struct bench_data *d, int k)
{
    og_real q[3];
    og_kin_mgi(&d->cfg->machine, d->s[k].p_m, q);
    return (double)q[0];
}

static double run_mgd(struct bench_data *d, int k)
{
    og_real p[3];
    og_kin_mgd(&d->cfg->machine, d->s[k].q_m, p);
    return (double)p[0];
}

static double run_inverse_dynamics(struct bench_data *d, int k)
{
    og_real f[3];
    og_dyn_inverse(&d->cfg->machine, d->s[k].q_m, d->s[k].qd_m_s, d->s[k].qdd_m_s2, f);
    return (double)f[0];
}

static double run_control_step(struct bench_data *d, int k)
{
    static og_ctl_state st;
    static int init;
    const og_machine *m = &d->cfg->machine;
    og_traj_sample des;
    og_ctl_output out;
    if (!init) {
        og_ctl_init(&st);
        init = 1;
    }
    og_real t = (og_real)k * d->traj->t_f_s / POINTS;
    og_traj_sample_at(m, d->traj, t, &des);
    /* Measured state: the desired one 5 um off, as in tracking. */
    og_real q[3] = {des.q_m[0] + OG_R(5e-6), des.q_m[1] - OG_R(5e-6), des.q_m[2]};
    if (og_ctl_step(m, &d->ctl, &st, des.q_m, des.qd_m_s, des.qd_m_s, des.qdd_m_s2, q, des.qd_m_s,
                    m->servo_period_s, &out) != OG_OK) {
        og_ctl_reset(&st);
    }
    return (double)out.force_n[0];
}

static og_mot bench_mot;
static og_plan bench_plan;
static og_plan_entry bench_plan_st[2];

static double run_motion_step(struct bench_data *d, int k)
{
    (void)k;
    og_traj_sample s;
    if (bench_mot.state == OG_MOT_IDLE) {
        og_traj_sample s0;
        og_plan_sample_at(&d->cfg->machine, &bench_plan, 0, &s0, NULL);
        og_mot_init(&bench_mot, &d->cfg->machine, s0.q_m);
        og_mot_start(&bench_mot, &d->cfg->machine, &bench_plan, (og_real)1e-5);
    }
    og_mot_step(&bench_mot, &d->cfg->machine, d->cfg->machine.servo_period_s, &s);
    return (double)s.q_m[0];
}

/* The same period with the feedforward's lead sample (1.5 periods ahead), as the cycle does. */
static double run_motion_step_lead(struct bench_data *d, int k)
{
    og_traj_sample ff;
    double q = run_motion_step(d, k);
    og_mot_lead(&bench_mot, &d->cfg->machine, OG_R(1.5) * d->cfg->machine.servo_period_s, &ff);
    return q + (double)ff.qdd_m_s2[0];
}

/* Median wall time (us) of one MDI request planned and checked from the isotropic pose. */
static double mdi_request_us(const og_machine *m)
{
    static og_mot mo;
    static og_mdi md;
    double us[MDI_RUNS];
    const og_real p0[3] = {0, 0, 0};
    og_real q0[3];
    og_kin_mgi(m, p0, q0);
    for (int r = 0; r < MDI_RUNS; r++) {
        char reply[OG_MDI_REPLY_MAX];
        og_mot_init(&mo, m, q0);
        og_mdi_init(&md, NULL, NULL);
        double t0 = now_ns();
        og_mdi_request(&md, &mo, m, 0, "G0 X150", 7, reply, sizeof(reply));
        us[r] = (now_ns() - t0) * 1e-3;
        sink = (double)mo.state;
    }
    qsort(us, MDI_RUNS, sizeof(us[0]), cmp_double);
    return us[MDI_RUNS / 2];
}

/* ----- the pre-check's speed on a CAM-like program ----- */

/* Motion blocks of the generated program for check_blocks_per_s. */
#define CAM_MOVES 60000
/* Runs of the whole pre-check on it (the median is reported). */
#define CAM_RUNS 3

/* Next value of a fixed linear congruential sequence, uniform in [0, 1). */
static double cam_rand(unsigned long *s)
{
    *s = *s * 6364136223846793005UL + 1442695040888963407UL;
    return (double)((*s >> 11) & ((1UL << 53) - 1)) / (double)(1UL << 53);
}

/* A CAM-like pocket of n_moves motion blocks in mm into buf (cap bytes): layers of zig-zag rows
 * along x in [-200, 100] mm, y in [-200, 100] mm, z from -21 mm down by 1 mm a layer, rows made of
 * G1 segments of 0.1 to 5 mm at F 500 to 5000 mm/min, every 8th a G2/G3 arc of 60 degrees over
 * the same chord, rows joined by 1 mm semicircles; inside the cube [-316, 182]^3 mm. Returns the
 * text's length (0 when cap is too small). */
static size_t cam_program(char *buf, size_t cap, int n_moves)
{
    unsigned long seed = 12345;
    size_t len = 0;
    int moves = 0, dir = 1, k = 0;
    double x = -200, y = -200, z = -21;
#define CAM_PUT(...)                                                                               \
    do {                                                                                           \
        int w_ = snprintf(buf + len, cap - len, __VA_ARGS__);                                      \
        if (w_ < 0 || (size_t)w_ >= cap - len) {                                                   \
            return 0;                                                                              \
        }                                                                                          \
        len += (size_t)w_;                                                                         \
    } while (0)
    CAM_PUT("(og-bench CAM-like pocket, %d moves)\nG21 G90 G17\n", n_moves);
    CAM_PUT("G0 X%.3f Y%.3f Z%.3f\n", x, y, z + 5);
    CAM_PUT("G1 Z%.3f F1000\n", z);
    moves = 2;
    while (moves < n_moves - 1) {
        double d = 0.1 + 4.9 * cam_rand(&seed);
        double f = 500 + 4500 * cam_rand(&seed);
        if ((dir > 0 && x + d > 100) || (dir < 0 && x - d < -200)) {
            if (y + 2 > 100) {
                /* Next layer: lift, rapid back to the corner, plunge 1 mm deeper. */
                y = -200;
                x = -200;
                z -= 1;
                dir = 1;
                CAM_PUT("G0 Z%.3f\nG0 X%.3f Y%.3f\nG1 Z%.3f F1000\n", z + 5, x, y, z);
                moves += 3;
                continue;
            }
            /* Row end: a semicircle of 1 mm radius to the next row, 2 mm further in y. */
            y += 2;
            CAM_PUT("%s X%.3f Y%.3f R1 F%.0f\n", dir > 0 ? "G3" : "G2", x, y, f);
            dir = -dir;
            moves++;
            continue;
        }
        x += dir * d;
        if (++k % 8 == 0) {
            CAM_PUT("%s X%.3f R%.3f F%.0f\n", (k / 8) % 2 ? "G2" : "G3", x, d, f);
        } else {
            CAM_PUT("G1 X%.3f F%.0f\n", x, f);
        }
        moves++;
    }
    CAM_PUT("G0 Z%.3f\nM30\n", z + 5);
#undef CAM_PUT
    return len;
}

/* Motion blocks per second of the whole pre-check (parse + og_program_check, as og-firmware
 * --check does) on the generated program; median of CAM_RUNS. 0 when it fails. */
static double check_blocks_per_s(const og_machine *m)
{
    const size_t cap = (size_t)CAM_MOVES * 48 + 256;
    char *text = malloc(cap);
    size_t len = text != NULL ? cam_program(text, cap, CAM_MOVES) : 0;
    size_t max_blocks = (size_t)CAM_MOVES + 64;
    og_gcode_block *blocks = calloc(max_blocks, sizeof(*blocks));
    og_plan_entry *entries = calloc(max_blocks + 1, sizeof(*entries));
    static og_check_report rep;
    double rate[CAM_RUNS], result = 0;
    if (len == 0 || blocks == NULL || entries == NULL) {
        goto out;
    }
    for (int r = 0; r < CAM_RUNS; r++) {
        size_t n = 0, motions = 0;
        og_gcode_error ge;
        og_plan plan;
        og_check_options o;
        double t0 = now_ns();
        if (og_gcode_parse(text, len, NULL, NULL, blocks, max_blocks, &n, &ge) != OG_OK) {
            fprintf(stderr, "og-bench: the CAM program: line %d: %s\n", ge.line, ge.detail);
            goto out;
        }
        og_plan_init(&plan, entries, max_blocks + 1);
        og_check_options_defaults(&o);
        int rc = og_program_check(m, blocks, n, &o, &plan, &rep);
        double t1 = now_ns();
        if (rc != OG_OK) {
            fprintf(stderr, "og-bench: the CAM program is refused (%d violations)\n",
                    rep.n_violations);
            goto out;
        }
        for (size_t k = 0; k < plan.count; k++) {
            motions += plan.entries[k].kind == OG_PLAN_MOTION;
        }
        rate[r] = (double)motions / ((t1 - t0) * 1e-9);
    }
    qsort(rate, CAM_RUNS, sizeof(rate[0]), cmp_double);
    result = rate[CAM_RUNS / 2];
out:
    free(text);
    free(blocks);
    free(entries);
    return result;
}

/* Write the generated program of n_moves moves to path (og-bench --cam-program N PATH). */
static int write_cam_program(const char *n_text, const char *path)
{
    char *end;
    long n = strtol(n_text, &end, 10);
    if (end == n_text || *end != '\0' || n < 8 || n > 1000000) {
        fprintf(stderr, "og-bench: --cam-program N: 8 to 1000000 moves\n");
        return 2;
    }
    size_t cap = (size_t)n * 48 + 256;
    char *text = malloc(cap);
    size_t len = text != NULL ? cam_program(text, cap, (int)n) : 0;
    FILE *f = len > 0 ? fopen(path, "w") : NULL;
    int ok = f != NULL && fwrite(text, 1, len, f) == len;
    if (f != NULL && fclose(f) != 0) {
        ok = 0;
    }
    free(text);
    if (!ok) {
        fprintf(stderr, "og-bench: cannot write %s: %s\n", path, strerror(errno));
        return 1;
    }
    return 0;
}

static double median_ns(struct bench_data *d, bench_fn fn)
{
    double per_call[BATCHES];
    for (int b = 0; b < BATCHES; b++) {
        double acc = 0;
        double t0 = now_ns();
        for (int c = 0; c < CALLS; c++) {
            acc += fn(d, c % POINTS);
        }
        double t1 = now_ns();
        sink = acc;
        per_call[b] = (t1 - t0) / CALLS;
    }
    qsort(per_call, BATCHES, sizeof(per_call[0]), cmp_double);
    return per_call[BATCHES / 2];
}

int main(int argc, char **argv)
{
    og_config cfg;
    og_config_defaults(&cfg);
    if (argc == 3 && strcmp(argv[1], "--config") == 0) {
        char err[512];
        if (og_config_load(argv[2], &cfg, err, sizeof(err)) != 0) {
            fprintf(stderr, "og-bench: %s\n", err);
            return 1;
        }
    } else if (argc == 4 && strcmp(argv[1], "--cam-program") == 0) {
        return write_cam_program(argv[2], argv[3]);
    } else if (argc != 1) {
        fprintf(stderr, "usage: og-bench [--config FILE] | og-bench --cam-program N PATH\n");
        return 2;
    }

    static struct bench_data d;
    og_traj traj;
    og_violation v;
    d.cfg = &cfg;
    if (og_traj_thesis_circle(&cfg.machine, &cfg.circle, &traj, &v) != OG_OK) {
        fprintf(stderr, "og-bench: the thesis path is not legal on this machine\n");
        return 1;
    }
    d.traj = &traj;
    og_ctl_params_from_omega(&cfg.machine, cfg.omega_rad_s, cfg.sat_budget_s, &d.ctl);
    for (int k = 0; k < POINTS; k++) {
        og_real t = (og_real)k * traj.t_f_s / POINTS;
        if (og_traj_sample_at(&cfg.machine, &traj, t, &d.s[k]) != OG_OK) {
            fprintf(stderr, "og-bench: sampling the thesis path failed at t = %g s\n", (double)t);
            return 1;
        }
    }

    /* Warm up caches and the branch predictor. */
    median_ns(&d, run_control_step);

    double mgi = median_ns(&d, run_mgi);
    double mgd = median_ns(&d, run_mgd);
    double dyn = median_ns(&d, run_inverse_dynamics);
    double ctl = median_ns(&d, run_control_step);
    if (og_mot_plan_single(&cfg.machine, &traj, &bench_plan, bench_plan_st, 2) != OG_OK) {
        fprintf(stderr, "og-bench: the thesis path cannot be planned\n");
        return 1;
    }
    double mot = median_ns(&d, run_motion_step);
    double mot_lead = median_ns(&d, run_motion_step_lead);
    double mdi = mdi_request_us(&cfg.machine);
    double period_ns = (double)cfg.machine.servo_period_s * 1e9;
    double check_bps = check_blocks_per_s(&cfg.machine);

    double sim_wall[SIM_RUNS], sim_err = 0;
    for (int r = 0; r < SIM_RUNS; r++) {
        char err[256];
        double t0 = now_ns();
        if (og_sim_thesis_run(&cfg, SIM_DURATION_S, &sim_err, err, sizeof(err)) != 0) {
            fprintf(stderr, "og-bench: og-sim run failed: %s\n", err);
            return 1;
        }
        sim_wall[r] = (now_ns() - t0) * 1e-9;
    }
    qsort(sim_wall, SIM_RUNS, sizeof(sim_wall[0]), cmp_double);
    double sim_rt = SIM_DURATION_S / sim_wall[SIM_RUNS / 2];

    printf("{\"real\": \"%s\", \"batches\": %d, \"calls_per_batch\": %d, "
           "\"mgi_ns\": %.1f, \"mgd_ns\": %.1f, \"inverse_dynamics_ns\": %.1f, "
           "\"control_step_ns\": %.1f, \"servo_period_ns\": %.0f, "
           "\"control_step_fraction_of_period\": %.6f, \"sim_realtime_factor\": %.1f, "
           "\"sim_duration_s\": %.1f, \"sim_max_joint_error_m\": %.3e, "
           "\"motion_step_ns\": %.1f, \"motion_step_lead_ns\": %.1f, \"mdi_request_us\": %.1f, "
           "\"check_blocks_per_s\": %.0f, \"check_moves\": %d}\n",
           OG_REAL_NAME, BATCHES, CALLS, mgi, mgd, dyn, ctl, period_ns, ctl / period_ns, sim_rt,
           SIM_DURATION_S, sim_err, mot, mot_lead, mdi, check_bps, CAM_MOVES);
    return 0;
}
