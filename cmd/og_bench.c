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
 * wake-up. */
#include <errno.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>

#include "firmware/control.h"
#include "firmware/dynamics.h"
#include "firmware/kinematics.h"
#include "firmware/mdi.h"
#include "firmware/motion.h"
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
    } else if (argc != 1) {
        fprintf(stderr, "usage: og-bench [--config FILE]\n");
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
           "\"motion_step_ns\": %.1f, \"motion_step_lead_ns\": %.1f, \"mdi_request_us\": %.1f}\n",
           OG_REAL_NAME, BATCHES, CALLS, mgi, mgd, dyn, ctl, period_ns, ctl / period_ns, sim_rt,
           SIM_DURATION_S, sim_err, mot, mot_lead, mdi);
    return 0;
}
