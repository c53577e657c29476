/* test_fx_ctl.c - the fixed-point computed-torque law (firmware/fx_ctl.c) and the drive
 * conversions (firmware/fx_drive.c) against their og_real references, firmware/control.c and
 * firmware/drive.c.
 *
 * The control scenarios are those of tests/firmware/test_control.c. In each, the fixed-point
 * controller drives the plant (RK4 in double on the core's direct dynamics, the force held over
 * each 1 ms period) and og_ctl_step runs beside it on the very same inputs (the Q-format values
 * converted back to og_real, exactly in double): every step must give the same return code, fault
 * code, restores and saturated flags, and a force within 1.5 N (the hard limit, one
 * permille of the rated force) of og_ctl_step's; the worst difference is printed. */
#include "og_test.h"

#include <math.h>
#include <stdlib.h>

#include "firmware/control.h"
#include "firmware/drive.h"
#include "firmware/dynamics.h"
#include "firmware/fx.h"
#include "firmware/fx_ctl.h"
#include "firmware/fx_drive.h"
#include "firmware/fx_dyn.h"
#include "firmware/fx_kin.h"
#include "firmware/kinematics.h"

#define DT OG_R(1e-3)  /* servo period */
#define PERIOD_US 1000 /* the same in microseconds */
#define SUBSTEPS 10    /* RK4 sub-steps of the plant per period */
#define OMEGA OG_R(50) /* triple-pole bandwidth */
#define TOL_FORCE_N 1.5
/* A reference raw force this close to the limit may saturate on one side and not the other:
 * the flags are compared beyond it. */
#define SAT_MARGIN_N 0.01

/* ---- Q formats in the test: double in, rounded to nearest, ties away from zero ---- */

static int32_t qfx(double x, int frac)
{
    const double s = ldexp(x, frac);
    assert_true(s > -2147483648.5 && s < 2147483647.5);
    return (int32_t)llround(s);
}

static double dfx(int64_t raw, int frac)
{
    return ldexp((double)raw, -frac);
}

static og_real rfx(int32_t raw, int frac)
{
    return og_fx_to_real(raw, frac);
}

/* ---- the plant, as test_control.c ---- */

typedef struct plant {
    double x[6]; /* q (m) then qd (m/s) */
} plant;

/* Advance the plant by one servo period under the constant force f_raw (og_fx_force). */
static void plant_advance(const og_machine *m, plant *pl, const og_fx_force f_raw[3])
{
    og_real f[3];
    for (int i = 0; i < 3; i++) {
        f[i] = rfx(f_raw[i], OG_FX_FORCE_FRAC);
    }
    og_test_plant_advance(m, pl->x, f, (double)DT, SUBSTEPS);
}

static void plant_at_rest(plant *pl, const double q[3])
{
    for (int i = 0; i < 3; i++) {
        pl->x[i] = q[i];
        pl->x[3 + i] = 0;
    }
}

/* Default machine whose plant equals the model exactly: no Coulomb friction. */
static void model_machine(og_machine *m)
{
    og_machine_defaults(m);
    for (int i = 0; i < 3; i++) {
        m->coulomb_n[i] = 0;
    }
}

static void joints_of(const og_machine *m, double px, double py, double pz, double q[3])
{
    const og_real p[3] = {(og_real)px, (og_real)py, (og_real)pz};
    og_real qr[3];
    assert_int_equal(og_kin_mgi(m, p, qr), OG_OK);
    for (int i = 0; i < 3; i++) {
        q[i] = (double)qr[i];
    }
}

/* ---- the two controllers side by side ---- */

typedef struct pair {
    og_machine m;
    og_ctl_params p;
    og_ctl_state s;
    og_ctl_output out;
    og_fx_kin_model kin;
    og_fx_dyn_model dyn;
    og_fx_ctl_params fp;
    og_fx_ctl_state fs;
    og_fx_ctl_output fout;
    int rc, frc;
    double worst_force_n; /* largest |force_fx - force_ref| */
    double worst_error_m; /* largest |error_fx - error_ref| */
    long sat_near_limit;  /* steps whose flags were not compared (raw within SAT_MARGIN_N) */
} pair;

/* (Re)build the fixed parameters from pr->p (after a change of the og_real ones). */
static void pair_commit(pair *pr)
{
    assert_int_equal(og_fx_ctl_params_init(&pr->m, &pr->p, DT, &pr->fp), OG_OK);
}

static void pair_init(pair *pr, const og_machine *m, og_real sat_budget_s)
{
    pr->m = *m;
    og_ctl_params_from_omega(m, OMEGA, sat_budget_s, &pr->p);
    assert_int_equal(og_fx_kin_model_init(m, &pr->kin), OG_OK);
    assert_int_equal(og_fx_dyn_model_init(m, &pr->dyn), OG_OK);
    pair_commit(pr);
    og_ctl_init(&pr->s);
    og_fx_ctl_init(&pr->fs);
    pr->worst_force_n = 0;
    pr->worst_error_m = 0;
    pr->sat_near_limit = 0;
}

/* One step of both on the same inputs (raw Q values; og_real ones for og_ctl_step), dt and
 * period_us each its own (a wrong period for both is dt = 0, period_us = 0); compares. */
static void pair_step_raw(pair *pr, const og_fx_len q_d[3], const og_fx_vel qd_d[3],
                          const og_fx_vel qd_ff[3], const og_fx_acc qdd_ff[3], const og_fx_len q[3],
                          const og_fx_vel qd[3], og_real dt, uint32_t period_us)
{
    og_real rq_d[3], rqd_d[3], rqd_ff[3], rqdd_ff[3], rq[3], rqd[3];
    for (int i = 0; i < 3; i++) {
        rq_d[i] = rfx(q_d[i], OG_FX_LEN_FRAC);
        rqd_d[i] = rfx(qd_d[i], OG_FX_VEL_FRAC);
        rqd_ff[i] = rfx(qd_ff[i], OG_FX_VEL_FRAC);
        rqdd_ff[i] = rfx(qdd_ff[i], OG_FX_ACC_FRAC);
        rq[i] = rfx(q[i], OG_FX_LEN_FRAC);
        rqd[i] = rfx(qd[i], OG_FX_VEL_FRAC);
    }
    pr->rc =
        og_ctl_step(&pr->m, &pr->p, &pr->s, rq_d, rqd_d, rqd_ff, rqdd_ff, rq, rqd, dt, &pr->out);
    pr->frc = og_fx_ctl_step(&pr->kin, &pr->dyn, &pr->fp, &pr->fs, q_d, qd_d, qd_ff, qdd_ff, q, qd,
                             period_us, &pr->fout);
    assert_int_equal(pr->frc, pr->rc);
    assert_int_equal(pr->fs.fault_code, pr->s.fault_code);
    assert_true(pr->fs.faulted == pr->s.faulted);
    assert_int_equal((long)pr->fs.restores, (long)pr->s.restores);
    for (int i = 0; i < 3; i++) {
        const double f = dfx(pr->fout.force[i], OG_FX_FORCE_FRAC);
        const double raw = (double)pr->out.force_raw_n[i];
        const double lim = (double)pr->p.force_limit_n[i];
        pr->worst_force_n = fmax(pr->worst_force_n, fabs(f - (double)pr->out.force_n[i]));
        pr->worst_error_m = fmax(pr->worst_error_m, fabs(dfx(pr->fout.error[i], OG_FX_LEN_FRAC) -
                                                         (double)pr->out.error_m[i]));
        if (fabs(fabs(raw) - lim) > SAT_MARGIN_N) {
            assert_true(pr->fout.saturated[i] == pr->out.saturated[i]);
        } else {
            pr->sat_near_limit++;
        }
        /* The torque on the wire is the force's, through the drive conversion. */
        assert_int_equal(pr->fout.torque_permille[i],
                         og_fx_drive_force_to_permille(&pr->fp.drive, pr->fout.force[i], NULL));
    }
    assert_true(pr->worst_force_n <= TOL_FORCE_N);
}

/* As pair_step_raw from double values, rounded to the Q formats, at the parameters' period. */
static void pair_step(pair *pr, const double q_d[3], const double qd_d[3], const double qd_ff[3],
                      const double qdd_ff[3], const double q[3], const double qd[3])
{
    og_fx_len fq_d[3], fq[3];
    og_fx_vel fqd_d[3], fqd_ff[3], fqd[3];
    og_fx_acc fqdd_ff[3];
    for (int i = 0; i < 3; i++) {
        fq_d[i] = qfx(q_d[i], OG_FX_LEN_FRAC);
        fqd_d[i] = qfx(qd_d[i], OG_FX_VEL_FRAC);
        fqd_ff[i] = qfx(qd_ff[i], OG_FX_VEL_FRAC);
        fqdd_ff[i] = qfx(qdd_ff[i], OG_FX_ACC_FRAC);
        fq[i] = qfx(q[i], OG_FX_LEN_FRAC);
        fqd[i] = qfx(qd[i], OG_FX_VEL_FRAC);
    }
    pair_step_raw(pr, fq_d, fqd_d, fqd_ff, fqdd_ff, fq, fqd, DT, PERIOD_US);
}

/* A step of both with the plant's state as the measurement. */
static void pair_step_plant(pair *pr, const plant *pl, const double q_d[3], const double qd_d[3],
                            const double qd_ff[3], const double qdd_ff[3])
{
    pair_step(pr, q_d, qd_d, qd_ff, qdd_ff, pl->x, pl->x + 3);
}

static double force_of(const og_fx_ctl_output *o, int i)
{
    return dfx(o->force[i], OG_FX_FORCE_FRAC);
}

static const double zero3[3] = {0, 0, 0};

/* ---- parameters ---- */

/* a. The triple pole at -50 rad/s in Q formats: K_p = 7500, K_v = 150, K_i T = 125 exactly in
 * both builds (T the whole 1000 us, so that no og_real rounding of 1e-3 s enters), hold omega_h^2 =
 * 625 and 2 omega_h = 50, limits 4500 N, the 0.1 s budget as 100 periods, 1000 us; a budget of 0 is
 * none. OG_EINVAL for a period that is not positive, a gain at or above 2^30, a limit beyond the
 * og_fx_force range. */
static void test_fx_gains_from_omega_are_the_triple_pole_exactly(void **state)
{
    (void)state;
    og_machine m;
    og_ctl_params p;
    og_fx_ctl_params fp;
    og_machine_defaults(&m);
    og_ctl_params_from_omega(&m, OMEGA, OG_R(0.1), &p);
    assert_int_equal(og_fx_ctl_params_init(&m, &p, DT, &fp), OG_OK);
    /* g raw / 2^f with f = shift + 20 - (format of what it multiplies). */
    assert_true(dfx(fp.kp.raw, fp.kp.shift + 20 - 29) == 7500.0);
    assert_true(dfx(fp.kv.raw, fp.kv.shift + 20 - 26) == 150.0);
    assert_true(dfx(fp.ki.raw, fp.ki.shift + 20 - 29) == 125.0);
    assert_true(dfx(fp.hold_kp.raw, fp.hold_kp.shift + 20 - 29) == 625.0);
    assert_true(dfx(fp.hold_kv.raw, fp.hold_kv.shift + 20 - 26) == 50.0);
    for (int i = 0; i < 3; i++) {
        assert_int_equal(fp.force_limit[i], 4500 * 65536);
    }
    assert_int_equal(fp.sat_budget_periods, 100);
    assert_int_equal(fp.period_us, 1000);
    assert_true(fp.restore_integral);

    og_ctl_params q = p;
    q.sat_budget_s = 0;
    assert_int_equal(og_fx_ctl_params_init(&m, &q, DT, &fp), OG_OK);
    assert_true(fp.sat_budget_periods == OG_FX_CTL_NO_BUDGET);
    assert_int_equal(og_fx_ctl_params_init(&m, &p, 0, &fp), OG_EINVAL);
    assert_int_equal(og_fx_ctl_params_init(&m, &p, (og_real)NAN, &fp), OG_EINVAL);
    q = p;
    q.kp_s2 = OG_R(2e9);
    assert_int_equal(og_fx_ctl_params_init(&m, &q, DT, &fp), OG_EINVAL);
    q = p;
    q.force_limit_n[1] = OG_R(1e9);
    assert_int_equal(og_fx_ctl_params_init(&m, &q, DT, &fp), OG_EINVAL);
    q = p;
    q.kv_s = (og_real)NAN;
    assert_int_equal(og_fx_ctl_params_init(&m, &q, DT, &fp), OG_EINVAL);
}

/* ---- the law ---- */

/* The computed-torque force of one step, 200 random states as test_control.c's (errors up to
 * 1 mm, velocities 0.5 m/s, the feedforward velocity against the measured one, accelerations
 * 10 m/s^2), limit 30 000 N (no saturation): the same force as og_ctl_step within 1.5 N, the
 * integral one error, error within 1e-9 m (float: the reference's own 1e-7 m). */
static void test_fx_force_is_og_ctl_step_computed_torque_within_1_5_n(void **state)
{
    (void)state;
    og_machine m;
    og_rng r;
    pair pr;
    double worst = 0;
    og_machine_defaults(&m);
    og_rng_seed(&r, 21);

    for (int n = 0; n < 200; n++) {
        og_real pose[3], qr[3];
        double q[3], qd[3], qd_d[3], qd_ff[3], qdd_ff[3], q_d[3];
        pair_init(&pr, &m, 0);
        for (int i = 0; i < 3; i++) {
            pr.p.force_limit_n[i] = OG_R(30000.0);
        }
        pair_commit(&pr);
        og_test_random_pose(&r, &m, 0.01, pose);
        assert_int_equal(og_kin_mgi(&m, pose, qr), OG_OK);
        for (int i = 0; i < 3; i++) {
            q[i] = (double)qr[i];
            q_d[i] = q[i] + og_rng_uniform(&r, -1e-3, 1e-3);
            qd[i] = og_rng_uniform(&r, -0.5, 0.5);
            qd_d[i] = qd[i] + og_rng_uniform(&r, -0.01, 0.01);
            qd_ff[i] = -qd[i] + og_rng_uniform(&r, -0.01, 0.01);
            qdd_ff[i] = og_rng_uniform(&r, -10.0, 10.0);
        }
        pair_step(&pr, q_d, qd_d, qd_ff, qdd_ff, q, qd);
        assert_int_equal(pr.frc, OG_OK);
        /* The measured pose both report: the reference's MGD, the fixed one within 0.01
         * increment of it (fx_kin's MGD). */
        assert_true(pr.out.pose_ok && pr.fout.pose_ok);
        for (int i = 0; i < 3; i++) {
            assert_near(rfx(pr.fout.pose[i], OG_FX_LEN_FRAC), pr.out.p_m[i],
                        OG_TOL(0.01 / 960000.0, 2e-7));
        }
        for (int i = 0; i < 3; i++) {
            assert_true(pr.fs.integral[i] == (int64_t)qfx(q_d[i], 29) - qfx(q[i], 29));
            assert_false(pr.fout.saturated[i]);
            assert_true(pr.fout.force[i] == pr.fout.force_raw[i]);
        }
        assert_true(pr.worst_error_m <= OG_TOL(1e-9, 1e-7));
        worst = fmax(worst, pr.worst_force_n);
    }
    print_message("computed torque: within %.3g N of og_ctl_step\n", worst);
}

/* Steps of both on axis x with error e_m (others on target), moving (qd_d = 0.1 m/s) or at rest
 * (every desired derivative exactly zero). */
static void steps_x(pair *pr, int n, bool moving, double e_m)
{
    double q[3], q_d[3], v[3] = {0, 0, 0};
    joints_of(&pr->m, 0, 0, 0, q);
    for (int i = 0; i < 3; i++) {
        q_d[i] = q[i];
    }
    q_d[0] += e_m;
    v[0] = moving ? 0.1 : 0.0;
    for (int k = 0; k < n; k++) {
        pair_step(pr, q_d, v, v, zero3, q, zero3);
        assert_int_equal(pr->frc, OG_OK);
    }
}

/* The integral across rests, test_control.c's scenario: the integral is the exact sum of the
 * og_fx_len errors (e_rest = 10 um and e_move = 2 um in Q29: the counts are checked to the unit),
 * it is kept when the motion ends and restored when the next one starts, not with
 * restore_integral off or after og_fx_ctl_reset; y and z keep 0. The reference's integral is the
 * same times T within 1e-15 m s (float 1e-9). */
static void test_fx_axis_starting_again_takes_back_the_integral_its_motion_ended_with(void **state)
{
    (void)state;
    og_machine m;
    pair pr;
    og_machine_defaults(&m);
    double q0[3];
    joints_of(&m, 0, 0, 0, q0);
    const int64_t e_rest = (int64_t)qfx(q0[0] + 1e-5, 29) - qfx(q0[0], 29);
    const int64_t e_move = (int64_t)qfx(q0[0] + 2e-6, 29) - qfx(q0[0], 29);
    const double tol = OG_TOL(1e-15, 1e-7);

    for (int variant = 0; variant < 3; variant++) {
        pair_init(&pr, &m, 0);
        pr.p.restore_integral = variant != 1;
        pair_commit(&pr);
        steps_x(&pr, 100, false, 1e-5); /* held before the motion */
        assert_true(pr.fs.integral[0] == 100 * e_rest);
        steps_x(&pr, 1, true, 2e-6); /* the first motion: nothing restored */
        assert_true(pr.fs.integral[0] == 100 * e_rest + e_move);
        steps_x(&pr, 199, true, 2e-6);
        const int64_t at_end = 100 * e_rest + 200 * e_move + e_rest;
        steps_x(&pr, 500, false, 1e-5); /* the motion ended: at rest */
        assert_true(pr.fs.integral[0] == at_end + 499 * e_rest);
        assert_true(pr.fs.motion_end_integral[0] == at_end);
        if (variant == 2) {
            og_ctl_reset(&pr.s);
            og_fx_ctl_reset(&pr.fs);
            steps_x(&pr, 1, false, 1e-5);
        }
        const int64_t base = pr.fs.integral[0];
        steps_x(&pr, 1, true, 2e-6);
        if (variant == 0) {
            assert_true(pr.fs.integral[0] == at_end + e_move);
            assert_int_equal((int)pr.fs.restores, 1);
        } else {
            assert_true(pr.fs.integral[0] == base + e_move);
            assert_int_equal((int)pr.fs.restores, 0);
        }
        assert_near(pr.s.integral_m_s[0], dfx(pr.fs.integral[0], 29) * (double)DT, tol);
        assert_true(pr.fs.integral[1] == 0 && pr.fs.integral[2] == 0);
    }
}

/* e(t) = e0 (1 + w t - w^2 t^2) exp(-w t): the triple-pole response from e(0) = e0 at rest. */
static double triple_pole_error(double e0, double t)
{
    double wt = (double)OMEGA * t;
    return e0 * (1.0 + wt - wt * wt) * exp(-wt);
}

/* b. Plant = model, start 1 mm off (0.5 mm on z) at rest, the fixed controller in the loop: the
 * error follows the triple-pole response within 4 % of e0 + 1e-9 m (float + 2e-7 m) as
 * og_ctl_step's does, never saturates, is below 1e-8 m (float 5e-7 m) after 0.4 s. */
static void test_fx_error_decays_within_triple_pole_envelope(void **state)
{
    (void)state;
    og_machine m;
    pair pr;
    plant pl;
    model_machine(&m);
    pair_init(&pr, &m, OG_R(0.05));

    double q_d[3], q0[3];
    const double e0[3] = {1e-3, -1e-3, 0.5e-3};
    joints_of(&m, 0.02, -0.03, 0.01, q_d);
    for (int i = 0; i < 3; i++) {
        q0[i] = q_d[i] - e0[i];
    }
    plant_at_rest(&pl, q0);

    double worst = 0;
    for (int k = 0; k <= 400; k++) {
        double t = (double)k * (double)DT;
        pair_step_plant(&pr, &pl, q_d, zero3, zero3, zero3);
        assert_int_equal(pr.frc, OG_OK);
        for (int i = 0; i < 3; i++) {
            assert_false(pr.fout.saturated[i]);
            double e = q_d[i] - pl.x[i];
            double dev = fabs(e - triple_pole_error(e0[i], t));
            worst = fmax(worst, dev / fabs(e0[i]));
            assert_true(dev <= 0.04 * fabs(e0[i]) + OG_TOL(1e-9, 2e-7));
            if (k == 400) {
                assert_true(fabs(e) < OG_TOL(1e-8, 5e-7));
            }
        }
        plant_advance(&m, &pl, pr.fout.force);
    }
    print_message("fixed: largest deviation from the triple-pole response %.3g of e0; force "
                  "within %.3g N of og_ctl_step\n",
                  worst, pr.worst_force_n);
}

/* Quintic r(tau) and its first two derivatives. */
static void quintic(double tau, double r[3])
{
    tau = tau <= 0 ? 0 : (tau >= 1 ? 1 : tau);
    double t2 = tau * tau, t3 = t2 * tau;
    r[0] = t3 * (10.0 - 15.0 * tau + 6.0 * t2);
    r[1] = 30.0 * t2 * (1.0 - 2.0 * tau + t2);
    r[2] = 60.0 * tau * (1.0 - 3.0 * tau + 2.0 * t2);
}

/* Track the joint quintic of test_control.c (about 0.2 m per joint in 1 s, across the
 * workspace) with the fixed controller on plant = m; returns the largest |e| over the move and
 * 0.3 s after it, *worst_force_n the largest force difference to og_ctl_step,
 * *worst_pose_units the largest difference of its measured pose to og_fx_kin_mgd's (units of
 * Q2.29, at most 1 asserted). */
static double track_quintic(const og_machine *m, double *worst_force_n,
                            double *worst_pose_units)
{
    pair pr;
    plant pl;
    double q0[3], q1[3];
    const double t_f = 1.0;
    joints_of(m, -0.12, 0.08, -0.1, q0);
    joints_of(m, 0.1, -0.15, 0.1, q1);
    pair_init(&pr, m, OG_R(0.05));
    plant_at_rest(&pl, q0);

    double worst = 0;
    int n = (int)((t_f + 0.3) / (double)DT);
    for (int k = 0; k <= n; k++) {
        double r[3], q_d[3], qd_d[3], qdd_d[3];
        quintic((double)k * (double)DT / t_f, r);
        for (int i = 0; i < 3; i++) {
            double d = q1[i] - q0[i];
            q_d[i] = q0[i] + d * r[0];
            qd_d[i] = d * r[1] / t_f;
            qdd_d[i] = d * r[2] / (t_f * t_f);
        }
        pair_step_plant(&pr, &pl, q_d, qd_d, qd_d, qdd_d);
        assert_int_equal(pr.frc, OG_OK);
        /* The measured pose (from the last one carried forward, og_fx_kin_mgd_near) is the
         * closed form's to the unit of Q2.29. */
        og_fx_len fq[3], closed[3];
        for (int i = 0; i < 3; i++) {
            fq[i] = qfx(pl.x[i], OG_FX_LEN_FRAC);
        }
        assert_int_equal(og_fx_kin_mgd(&pr.kin, fq, closed), OG_OK);
        assert_true(pr.fout.pose_ok);
        for (int i = 0; i < 3; i++) {
            const int64_t d = (int64_t)pr.fout.pose[i] - closed[i];
            *worst_pose_units = fmax(*worst_pose_units, (double)(d < 0 ? -d : d));
        }
        for (int i = 0; i < 3; i++) {
            assert_false(pr.fout.saturated[i]);
            worst = fmax(worst, fabs(dfx(pr.fout.error[i], 29)));
        }
        plant_advance(m, &pl, pr.fout.force);
    }
    *worst_force_n = pr.worst_force_n;
    assert_true(*worst_pose_units <= 1);
    return worst;
}

/* c. Plant = model, the quintic move: the fixed controller tracks it within 2 um (og_ctl_step:
 * 0.65 um), its force within 1.5 N of og_ctl_step's at every step. */
static void test_fx_quintic_move_is_tracked_within_microns(void **state)
{
    (void)state;
    og_machine m;
    double df;
    model_machine(&m);
    double pose_units = 0;
    double worst = track_quintic(&m, &df, &pose_units);
    print_message("fixed: largest tracking error %.3g m, force within %.3g N of og_ctl_step, "
                  "measured pose within %.0f unit of the closed form\n",
                  worst, df, pose_units);
    assert_true(worst < 2e-6);
}

/* c'. Same move, Coulomb friction in the plant and compensated on the feedforward velocity:
 * within 3 um (og_ctl_step: 0.95 um). */
static void test_fx_quintic_move_with_coulomb_is_tracked_within_3_microns(void **state)
{
    (void)state;
    og_machine m;
    double df;
    og_machine_defaults(&m);
    double pose_units = 0;
    double worst = track_quintic(&m, &df, &pose_units);
    print_message("fixed, Coulomb: largest tracking error %.3g m, force within %.3g N of "
                  "og_ctl_step\n",
                  worst, df);
    assert_true(worst < 3e-6);
}

/* d. 50 mm step on x, 800 N limit, 1.5 s, the fixed controller in the loop: saturated for over
 * 50 ms with the output exactly +-limit whenever saturated (flags as og_ctl_step's), the integral
 * at the first unsaturated step below 5 % of the plain sum of the errors, overshoot below 15 mm,
 * final error below 1 um (float 2 um). */
static void test_fx_saturated_step_clamps_force_and_integrator_does_not_wind_up(void **state)
{
    (void)state;
    og_machine m;
    pair pr;
    plant pl;
    model_machine(&m);
    pair_init(&pr, &m, 0);
    for (int i = 0; i < 3; i++) {
        pr.p.force_limit_n[i] = OG_R(800.0);
    }
    pair_commit(&pr);

    double q0[3], q_d[3];
    joints_of(&m, -0.05, 0.0, 0.0, q0);
    for (int i = 0; i < 3; i++) {
        q_d[i] = q0[i];
    }
    q_d[0] += 0.05;
    plant_at_rest(&pl, q0);

    int64_t plain = 0;
    double integral_desat = 0, plain_desat = 0, overshoot = 0, final_error = 0;
    int saturated_steps = 0;
    bool desat = false;
    for (int k = 0; k < 1500; k++) {
        pair_step_plant(&pr, &pl, q_d, zero3, zero3, zero3);
        assert_int_equal(pr.frc, OG_OK);
        plain += pr.fout.error[0];
        bool any = false;
        for (int i = 0; i < 3; i++) {
            const og_fx_force lim = pr.fp.force_limit[i];
            assert_true(pr.fout.force[i] <= lim && pr.fout.force[i] >= -lim);
            if (pr.fout.saturated[i]) {
                any = true;
                assert_true(pr.fout.force[i] == (pr.fout.force_raw[i] > 0 ? lim : -lim));
            } else {
                assert_true(pr.fout.force[i] == pr.fout.force_raw[i]);
            }
        }
        if (!any && saturated_steps > 0 && !desat) {
            desat = true;
            integral_desat = dfx(pr.fs.integral[0], 29) * (double)DT;
            plain_desat = dfx(plain, 29) * (double)DT;
        }
        saturated_steps += any;
        overshoot = fmax(overshoot, -dfx(pr.fout.error[0], 29));
        plant_advance(&m, &pl, pr.fout.force);
    }
    for (int i = 0; i < 3; i++) {
        final_error = fmax(final_error, fabs(q_d[i] - pl.x[i]));
    }
    print_message("fixed, 50 mm step: %d saturated steps, overshoot %.3g m, integral at "
                  "desaturation %.3g m s (plain %.3g m s), final error %.3g m; force within %.3g "
                  "N of og_ctl_step (%ld flags near the limit not compared)\n",
                  saturated_steps, overshoot, integral_desat, plain_desat, final_error,
                  pr.worst_force_n, pr.sat_near_limit);
    assert_true(saturated_steps > 50);
    assert_true(plain_desat > 1e-3);
    assert_true(fabs(integral_desat) < 0.05 * plain_desat);
    assert_true(overshoot < 15e-3);
    assert_true(final_error < OG_TOL(1e-6, 2e-6));
}

/* d''. The conditional integration rule at single steps, test_control.c's: x saturated with its
 * error pushing into the limit keeps its integral (0) while y and z integrate; the raw force is
 * that of the kept integral; saturated with the error the other way it integrates; the count of
 * saturated periods grows, and resets on the first unsaturated step. */
static void test_fx_integrator_freezes_only_when_error_drives_into_saturation(void **state)
{
    (void)state;
    og_machine m;
    pair pr;
    model_machine(&m);
    pair_init(&pr, &m, 0);

    double q[3], q_d[3], qdd_d[3] = {0, 0, 0};
    joints_of(&m, 0, 0, 0, q);
    for (int i = 0; i < 3; i++) {
        q_d[i] = q[i] + 1e-4;
    }
    q_d[0] = q[0] + 0.05;
    pair_step(&pr, q_d, zero3, zero3, qdd_d, q, zero3);
    assert_true(pr.fout.saturated[0] && pr.fout.force[0] == pr.fp.force_limit[0]);
    assert_false(pr.fout.saturated[1] || pr.fout.saturated[2]);
    assert_true(pr.fs.integral[0] == 0);
    assert_true(pr.fs.integral[1] == (int64_t)qfx(q_d[1], 29) - qfx(q[1], 29));
    assert_int_equal(pr.fs.sat_periods, 1);
    for (int i = 0; i < 3; i++) {
        assert_near(dfx(pr.fout.force_raw[i], 16), pr.out.force_raw_n[i], TOL_FORCE_N);
    }

    q_d[0] = q[0] - 1e-3;
    qdd_d[0] = 1000.0;
    pair_step(&pr, q_d, zero3, zero3, qdd_d, q, zero3);
    assert_true(pr.fout.saturated[0] && pr.fout.force[0] == pr.fp.force_limit[0]);
    const int64_t e0 = (int64_t)qfx(q_d[0], 29) - qfx(q[0], 29);
    assert_true(pr.fs.integral[0] == e0);
    assert_int_equal(pr.fs.sat_periods, 2);

    qdd_d[0] = -1000.0;
    pair_step(&pr, q_d, zero3, zero3, qdd_d, q, zero3);
    assert_true(pr.fout.saturated[0] && pr.fout.force[0] == -pr.fp.force_limit[0]);
    assert_true(pr.fs.integral[0] == e0);

    qdd_d[0] = 0;
    pair_step(&pr, q_d, zero3, zero3, qdd_d, q, zero3);
    assert_false(pr.fout.saturated[0] || pr.fout.saturated[1] || pr.fout.saturated[2]);
    assert_true(pr.fs.integral[0] == 2 * e0);
    assert_int_equal(pr.fs.sat_periods, 0);
    assert_int_equal(pr.fs.steps, 4);
}

/* e. 50 mm step, 800 N limit, a 20.5 ms budget: both latch OG_EFORCE on the same step, the
 * 21st saturated period; from then on both return OG_EFAULT with the hold law (forces within
 * 1.5 N), the machine comes to rest at the held pose within 1 um (float 5 um) and 10 um/s
 * (float 50 um/s), at rest there the output is the gravity force, og_fx_ctl_reset clears it.
 * With the budget an exact 20 periods the fixed count latches on the 21st too (more than 20
 * periods; og_ctl_step's sum of dt in og_real passes 0.02 s one period early). */
static void test_fx_saturation_beyond_budget_latches_force_fault_and_holds(void **state)
{
    (void)state;
    og_machine m;
    pair pr;
    plant pl;
    model_machine(&m);
    pair_init(&pr, &m, OG_R(0.0205));
    for (int i = 0; i < 3; i++) {
        pr.p.force_limit_n[i] = OG_R(800.0);
    }
    pair_commit(&pr);
    assert_int_equal(pr.fp.sat_budget_periods, 20);

    double q0[3], q_d[3], hold[3];
    joints_of(&m, -0.05, 0.0, 0.0, q0);
    for (int i = 0; i < 3; i++) {
        q_d[i] = q0[i];
    }
    q_d[0] += 0.05;
    plant_at_rest(&pl, q0);

    int k = 0;
    for (; k < 100; k++) {
        for (int i = 0; i < 3; i++) {
            hold[i] = pl.x[i];
        }
        pair_step_plant(&pr, &pl, q_d, zero3, zero3, zero3);
        plant_advance(&m, &pl, pr.fout.force);
        if (pr.frc != OG_OK) {
            break;
        }
    }
    assert_int_equal(pr.frc, OG_EFAULT);
    assert_int_equal(k + 1, 21);
    assert_int_equal(pr.fs.fault_code, OG_EFORCE);
    assert_int_equal(pr.fs.sat_periods, 21);
    for (int i = 0; i < 3; i++) {
        assert_true(pr.fs.have_hold && pr.fs.hold_q[i] == qfx(hold[i], 29));
    }

    for (int n = 0; n < 1000; n++) {
        pair_step_plant(&pr, &pl, q_d, zero3, zero3, zero3);
        assert_int_equal(pr.frc, OG_EFAULT);
        plant_advance(&m, &pl, pr.fout.force);
    }
    for (int i = 0; i < 3; i++) {
        assert_near(pl.x[i], hold[i], OG_TOL(1e-6, 5e-6));
        assert_near(pl.x[3 + i], 0.0, OG_TOL(1e-5, 5e-5));
    }
    print_message("fixed, budget fault and hold: force within %.3g N of og_ctl_step\n",
                  pr.worst_force_n);

    /* At rest at the held pose: the gravity force (z carries ~422 N). */
    double held[3];
    for (int i = 0; i < 3; i++) {
        held[i] = dfx(pr.fs.hold_q[i], 29);
    }
    pair_step(&pr, q_d, zero3, zero3, zero3, held, zero3);
    assert_int_equal(pr.frc, OG_EFAULT);
    assert_true(force_of(&pr.fout, 2) > 400.0);

    og_ctl_reset(&pr.s);
    og_fx_ctl_reset(&pr.fs);
    assert_false(pr.fs.faulted);
    assert_int_equal(pr.fs.fault_code, OG_OK);
    assert_int_equal(pr.fs.sat_periods, 0);
    for (int i = 0; i < 3; i++) {
        assert_true(pr.fs.integral[i] == 0);
    }
    pair_step(&pr, held, zero3, zero3, zero3, held, zero3);
    assert_int_equal(pr.frc, OG_OK);

    /* The exact 20-period budget: the fixed controller alone. */
    pr.p.sat_budget_s = OG_R(0.02);
    pair_commit(&pr);
    assert_int_equal(pr.fp.sat_budget_periods, 20);
    og_fx_ctl_init(&pr.fs);
    plant_at_rest(&pl, q0);
    int rc = OG_OK;
    for (k = 0; k < 100 && rc == OG_OK; k++) {
        og_fx_len fq_d[3], fq[3];
        og_fx_vel fqd[3];
        const og_fx_vel z[3] = {0, 0, 0};
        const og_fx_acc za[3] = {0, 0, 0};
        for (int i = 0; i < 3; i++) {
            fq_d[i] = qfx(q_d[i], 29);
            fq[i] = qfx(pl.x[i], 29);
            fqd[i] = qfx(pl.x[3 + i], 26);
        }
        rc = og_fx_ctl_step(&pr.kin, &pr.dyn, &pr.fp, &pr.fs, fq_d, z, z, za, fq, fqd, PERIOD_US,
                            &pr.fout);
        plant_advance(&m, &pl, pr.fout.force);
    }
    assert_int_equal(rc, OG_EFAULT);
    assert_int_equal(k, 21);
}

/* f. Unusable measurements, test_control.c's NaN case in integers: after good steps a q with a
 * joint at 0 (no MGD: OG_EINVAL in both) latches OG_EINVAL and outputs the gravity force at the
 * last good q, held there; the next good q, slightly off and moving, gets the hold law. A fresh
 * controller whose first q is unusable outputs the gravity force at the isotropic pose. Both as
 * og_ctl_step within 1.5 N. */
static void test_fx_unusable_measured_q_latches_invalid_and_holds_gravity(void **state)
{
    (void)state;
    og_machine m;
    pair pr;
    og_machine_defaults(&m);
    pair_init(&pr, &m, OG_R(0.05));

    double q[3];
    joints_of(&m, 0.05, -0.1, 0.12, q);
    for (int n = 0; n < 5; n++) {
        pair_step(&pr, q, zero3, zero3, zero3, q, zero3);
        assert_int_equal(pr.frc, OG_OK);
    }
    const double bad[3] = {q[0], 0.0, q[2]};
    pair_step(&pr, q, zero3, zero3, zero3, bad, zero3);
    assert_int_equal(pr.frc, OG_EFAULT);
    assert_int_equal(pr.fs.fault_code, OG_EINVAL);
    for (int i = 0; i < 3; i++) {
        assert_true(pr.fs.hold_q[i] == qfx(q[i], 29));
        assert_true(pr.fout.error[i] == 0);
    }
    assert_true(force_of(&pr.fout, 2) > 400.0);

    const double q2[3] = {q[0] + 1e-3, q[1], q[2] - 2e-3};
    const double qd2[3] = {0.01, -0.02, 0.0};
    pair_step(&pr, q, zero3, zero3, zero3, q2, qd2);
    assert_int_equal(pr.frc, OG_EFAULT);
    for (int i = 0; i < 3; i++) {
        assert_true(pr.fout.error[i] == qfx(q[i], 29) - qfx(q2[i], 29));
    }
    assert_int_equal(pr.fs.fault_code, OG_EINVAL);

    const double iso[3] = {(double)m.leg_length_m, (double)m.leg_length_m, (double)m.leg_length_m};
    const double neg[3] = {-0.5, iso[1], iso[2]};
    const double worst = pr.worst_force_n;
    pair_init(&pr, &m, OG_R(0.05));
    pair_step(&pr, iso, zero3, zero3, zero3, neg, zero3);
    assert_int_equal(pr.frc, OG_EFAULT);
    assert_int_equal(pr.fs.fault_code, OG_EINVAL);
    assert_false(pr.fs.have_hold);
    assert_true(force_of(&pr.fout, 2) > 400.0);
    print_message("fixed, unusable q: force within %.3g N of og_ctl_step (%.3g N at the "
                  "isotropic pose)\n",
                  worst, pr.worst_force_n);
}

/* f'. The other invalid inputs: a period of 0 (dt = 0 for og_ctl_step) is OG_EINVAL holding the
 * (good) measured q with gravity; a period other than the parameters' (2000 us) is OG_EINVAL
 * too (the fixed controller alone: og_ctl_step would run at 2 ms); a measured q with no MGD gives
 * OG_EUNREACHABLE and the gravity force at the last good q. */
static void test_fx_invalid_inputs_latch_their_fault_codes(void **state)
{
    (void)state;
    og_machine m;
    pair pr;
    og_machine_defaults(&m);
    double q[3];
    og_fx_len fq[3];
    const og_fx_vel z[3] = {0, 0, 0};
    const og_fx_acc za[3] = {0, 0, 0};
    joints_of(&m, -0.2, 0.1, 0.0, q);
    for (int i = 0; i < 3; i++) {
        fq[i] = qfx(q[i], 29);
    }

    pair_init(&pr, &m, OG_R(0.05));
    pair_step_raw(&pr, fq, z, z, za, fq, z, 0, 0);
    assert_int_equal(pr.frc, OG_EFAULT);
    assert_int_equal(pr.fs.fault_code, OG_EINVAL);
    for (int i = 0; i < 3; i++) {
        assert_true(pr.fs.hold_q[i] == fq[i]);
    }
    og_fx_force gravity[3];
    for (int i = 0; i < 3; i++) {
        gravity[i] = pr.fout.force[i];
    }

    og_fx_ctl_init(&pr.fs);
    assert_int_equal(
        og_fx_ctl_step(&pr.kin, &pr.dyn, &pr.fp, &pr.fs, fq, z, z, za, fq, z, 2000, &pr.fout),
        OG_EFAULT);
    assert_int_equal(pr.fs.fault_code, OG_EINVAL);
    for (int i = 0; i < 3; i++) {
        assert_true(pr.fout.force[i] == gravity[i]);
    }

    const double far[3] = {2, 2, 2};
    pair_init(&pr, &m, OG_R(0.05));
    pair_step(&pr, q, zero3, zero3, zero3, q, zero3);
    assert_int_equal(pr.frc, OG_OK);
    pair_step(&pr, q, zero3, zero3, zero3, far, zero3);
    assert_int_equal(pr.frc, OG_EFAULT);
    assert_int_equal(pr.fs.fault_code, OG_EUNREACHABLE);
    for (int i = 0; i < 3; i++) {
        assert_true(pr.fout.force[i] == gravity[i]);
        assert_true(pr.fs.hold_q[i] == fq[i]);
    }
}

/* g. og_fx_ctl_fault from outside latches with its code, holds the last measured q (the hold
 * law, as og_ctl_fault's), keeps the first reason, og_fx_ctl_reset brings back normal steps;
 * OG_OK as a reason is recorded as OG_EFAULT. */
static void test_fx_external_fault_latches_until_reset(void **state)
{
    (void)state;
    og_machine m;
    pair pr;
    og_machine_defaults(&m);
    pair_init(&pr, &m, OG_R(0.05));

    double q[3], q2[3];
    joints_of(&m, 0.1, 0.1, -0.25, q);
    joints_of(&m, 0.1, 0.1, -0.249, q2);
    pair_step(&pr, q, zero3, zero3, zero3, q, zero3);
    assert_int_equal(pr.frc, OG_OK);

    og_ctl_fault(&pr.s, OG_EJOINTRANGE);
    og_fx_ctl_fault(&pr.fs, OG_EJOINTRANGE);
    assert_true(pr.fs.faulted);
    og_ctl_fault(&pr.s, OG_EFORCE);
    og_fx_ctl_fault(&pr.fs, OG_EFORCE);
    assert_int_equal(pr.fs.fault_code, OG_EJOINTRANGE);
    for (int n = 0; n < 3; n++) {
        pair_step(&pr, q2, zero3, zero3, zero3, q2, zero3);
        assert_int_equal(pr.frc, OG_EFAULT);
        for (int i = 0; i < 3; i++) {
            assert_true(pr.fs.hold_q[i] == qfx(q[i], 29));
        }
    }
    assert_true(fabs(force_of(&pr.fout, 2)) > 1.0);

    og_ctl_reset(&pr.s);
    og_fx_ctl_reset(&pr.fs);
    pair_step(&pr, q2, zero3, zero3, zero3, q2, zero3);
    assert_int_equal(pr.frc, OG_OK);
    assert_int_equal(pr.fs.fault_code, OG_OK);

    og_ctl_fault(&pr.s, OG_OK);
    og_fx_ctl_fault(&pr.fs, OG_OK);
    assert_int_equal(pr.fs.fault_code, OG_EFAULT);
    pair_step(&pr, q2, zero3, zero3, zero3, q2, zero3);
    assert_int_equal(pr.frc, OG_EFAULT);
    print_message("fixed, external fault: force within %.3g N of og_ctl_step\n", pr.worst_force_n);
}

/* ---- overflow ---- */

/* Huge errors: 0.5 m position errors, 30 m/s velocity errors, 2000 m/s^2 feedforward, their
 * signs in every combination over x, y, z, then the ends of the formats (errors of 3.7 m and
 * 64 m/s that do not fit int32_t, a wound integral of 2^62): the raw force is og_ctl_step's where
 * that fits og_fx_force, otherwise saturated at +-32768 N with og_ctl_step's sign, the output
 * saturated at +-4500 N with that sign; never a wrapped value. */
static void test_fx_huge_errors_saturate_with_the_right_sign_never_wrap(void **state)
{
    (void)state;
    og_machine m;
    pair pr;
    og_machine_defaults(&m);
    double q[3];
    joints_of(&m, -0.1, 0.05, 0.0, q);
    long checked = 0;

    for (int kind = 0; kind < 4; kind++) {
        for (int signs = 0; signs < 8; signs++) {
            double q_d[3], qd_d[3], qdd[3], qd[3];
            for (int i = 0; i < 3; i++) {
                const double sg = (signs >> i) & 1 ? 1.0 : -1.0;
                q_d[i] = q[i] + (kind == 0 || kind == 3 ? 0.5 * sg : 0.0);
                qd_d[i] = kind == 1 || kind == 3 ? 15.0 * sg : 0.0;
                qd[i] = kind == 1 || kind == 3 ? -15.0 * sg : 0.0;
                qdd[i] = kind == 2 ? 2000.0 * sg : 0.0;
            }
            pair_init(&pr, &m, 0);
            pair_step(&pr, q_d, qd_d, qd_d, qdd, q, qd);
            assert_int_equal(pr.frc, OG_OK);
            for (int i = 0; i < 3; i++) {
                const double ref = (double)pr.out.force_raw_n[i];
                const double raw = dfx(pr.fout.force_raw[i], 16);
                if (fabs(ref) < 32767.0) {
                    assert_near(raw, ref, TOL_FORCE_N);
                } else {
                    assert_true(raw * ref > 0 && fabs(raw) >= 32767.99);
                }
                assert_true(pr.fout.saturated[i]);
                assert_true(force_of(&pr.fout, i) * ref > 0 && fabs(force_of(&pr.fout, i)) == 4500);
                assert_int_equal(abs(pr.fout.torque_permille[i]), 3000);
                checked++;
            }
        }
    }

    /* The ends of the formats: e = q_d - q and qd_d - qd beyond int32_t. */
    const og_fx_len top[3] = {INT32_MAX, INT32_MIN, INT32_MAX};
    const og_fx_vel vtop[3] = {INT32_MAX, INT32_MIN, INT32_MIN};
    const og_fx_vel vlow[3] = {INT32_MIN, INT32_MAX, INT32_MAX};
    const og_fx_acc a0[3] = {INT32_MIN, INT32_MAX, 0};
    og_fx_len fq[3];
    og_fx_vel fz[3] = {0, 0, 0};
    for (int i = 0; i < 3; i++) {
        fq[i] = qfx(q[i], 29);
    }
    for (int c = 0; c < 3; c++) {
        pair_init(&pr, &m, 0);
        if (c == 2) {
            /* A wound integral at its bound: 2^62 Q29 periods (2^33 m periods). */
            pr.fs.integral[0] = INT64_MAX;
            pr.fs.integral[1] = INT64_MIN;
            pr.fs.integral[2] = INT64_MAX;
            pr.s.integral_m_s[0] = (og_real)(8589934592.0 * 1e-3);
            pr.s.integral_m_s[1] = -(og_real)(8589934592.0 * 1e-3);
            pr.s.integral_m_s[2] = (og_real)(8589934592.0 * 1e-3);
        }
        pair_step_raw(&pr, c == 0 ? top : fq, c == 1 ? vtop : fz, fz, c == 1 ? a0 : fz, fq,
                      c == 1 ? vlow : fz, DT, PERIOD_US);
        for (int i = 0; i < 3; i++) {
            const double ref = (double)pr.out.force_raw_n[i];
            const double raw = dfx(pr.fout.force_raw[i], 16);
            assert_true(fabs(ref) > 32768.0);
            assert_true(raw * ref > 0 && fabs(raw) >= 32767.99);
            assert_true(force_of(&pr.fout, i) * ref > 0 && fabs(force_of(&pr.fout, i)) == 4500);
            checked++;
        }
        assert_true(pr.fs.integral[0] >= -((int64_t)1 << 62) &&
                    pr.fs.integral[0] <= ((int64_t)1 << 62));
    }
    print_message("huge errors: %ld axis forces saturated with og_ctl_step's sign\n", checked);
}

/* ---- drive conversions ---- */

/* round(n / d) for d > 0, ties away from zero, exact in int64_t. */
static int64_t div_round(int64_t n, int64_t d)
{
    return n >= 0 ? (n + d / 2) / d : -((-n + d / 2) / d);
}

static int64_t sat32(int64_t x)
{
    return x > INT32_MAX ? INT32_MAX : (x < INT32_MIN ? INT32_MIN : x);
}

/* og_fx_drive_scale_apply is round(x mul / 2^shift) ties away from zero, saturated, for any
 * scale: against og_fx_drive_mulshift's 96-bit sum (an independent construction: the 128-bit
 * pair, its carry and its shift) on 200 000 random scales (mul in (2^60, 2^62], every shift
 * 1..126) and x (random, 0, +-1, the int32_t ends), the shifts 33..95 of its two-product path
 * and the others of the 96-bit one alike. */
static void test_fx_drive_scale_is_the_exact_rounding_for_every_shift(void **state)
{
    (void)state;
    uint64_t z = 0x9e3779b97f4a7c15u;
    long fast = 0;
    for (int n = 0; n < 200000; n++) {
        /* splitmix64 */
        z += 0x9e3779b97f4a7c15u;
        uint64_t r = z;
        r = (r ^ (r >> 30)) * 0xbf58476d1ce4e5b9u;
        r = (r ^ (r >> 27)) * 0x94d049bb133111ebu;
        r ^= r >> 31;
        og_fx_drive_scale sc;
        sc.mul = ((uint64_t)1 << 60) + 1 + (r >> 3) % (((uint64_t)3 << 60) - 1);
        sc.shift = 1 + (int)((r >> 56) % 126);
        static const int32_t ends[] = {0, 1, -1, INT32_MAX, INT32_MIN, INT32_MIN + 1};
        const int32_t x = n % 8 < 6 ? ends[n % 8] : (int32_t)(uint32_t)(r * 0x2545f4914f6cdd1du);
        const uint32_t ax = x < 0 ? (uint32_t)0 - (uint32_t)x : (uint32_t)x;
        const uint64_t y = og_fx_drive_mulshift(sc.mul, ax, sc.shift);
        const int32_t want = x < 0 ? (y >= (uint64_t)1 << 31 ? INT32_MIN : -(int32_t)y)
                                   : (y > (uint64_t)INT32_MAX ? INT32_MAX : (int32_t)y);
        const int32_t got = og_fx_drive_scale_apply(&sc, x);
        if (got != want) {
            fail_msg("mul %llu shift %d x %d: %d, want %d", (unsigned long long)sc.mul, sc.shift,
                     x, got, want);
        }
        fast += sc.shift >= 33 && sc.shift <= 95;
    }
    print_message("scale: 200000 random scales exact, %ld of them by the two-product path\n", fast);
    assert_true(fast > 50000 && fast < 150000);
}

/* The default drive (960 increments per mm, 1500 N rated, 3000 permille): every increment count
 * of the +-4 m format (4 m itself saturates), and velocities up to 32 m/s by a prime stride,
 * convert exactly to the correctly rounded og_fx_len / og_fx_vel (integer arithmetic in the test),
 * equal to drive.c's og_drive_inc_to_m rounded to the format (double; float within its own 1e-7
 * relative); beyond the formats they saturate. */
static void test_fx_drive_increments_convert_exactly_to_the_rounding(void **state)
{
    (void)state;
    og_machine m;
    og_fx_drive d;
    og_machine_defaults(&m);
    assert_int_equal(og_fx_drive_init(&m, &d), OG_OK);
    long mismatch_ref = 0;
    double worst_ref = 0;
    for (int32_t inc = -3840000; inc <= 3840000; inc++) {
        const og_fx_len q = og_fx_drive_inc_to_len(&d, inc);
        const int64_t exact = sat32(div_round((int64_t)inc * 536870912, 960000));
        if (q != exact) {
            fail_msg("increments %d: %d, exact %lld", inc, q, (long long)exact);
        }
        if ((inc & 63) == 0 && inc < 3840000) {
            const og_real ref = og_drive_inc_to_m(&m, inc);
            mismatch_ref += og_fx_from_real(ref, 29, NULL) != q;
            worst_ref = fmax(worst_ref, fabs(dfx(q, 29) - (double)ref));
        }
    }
    for (int64_t v = -2147483648LL; v <= 2147483647LL; v += 7919) {
        const og_fx_vel qd = og_fx_drive_inc_s_to_vel(&d, (int32_t)v);
        assert_true(qd == sat32(div_round(v * 67108864, 960000)));
    }
    assert_int_equal(og_fx_drive_inc_to_len(&d, INT32_MAX), INT32_MAX);
    assert_int_equal(og_fx_drive_inc_to_len(&d, INT32_MIN), INT32_MIN);
    assert_int_equal(og_fx_drive_inc_to_len(&d, 960), qfx(1e-3, 29));
    print_message("increments: exact over +-4 m; against drive.c: %ld differ, within %.3g m\n",
                  mismatch_ref, worst_ref);
    /* Float: drive.c's own rounding, 3e-8 relative (1.2e-7 m at 4 m). */
    assert_true(OG_TOL(mismatch_ref == 0, worst_ref <= 2.5e-7));
}

/* Torque: every permille converts to exactly permille x 98304 (1.5 N in Q16; saturated beyond
 * the og_fx_force range, 21845 permille); forces by a prime
 * stride over the whole og_fx_force range and around every tie of the first 4000 permille
 * (odd multiples of 0.75 N: away from zero, as drive.c) round exactly; the drive limit 4500 N is
 * reached without saturating, one unit more saturates, and so does anything beyond with its
 * sign; og_drive_force_to_permille agrees (double: everywhere; float: at the ties and 1e-3 permille
 * away from them). */
static void test_fx_drive_torque_rounds_exactly_and_saturates_at_the_drive_limit(void **state)
{
    (void)state;
    og_machine m;
    og_fx_drive d;
    bool sat = false;
    og_machine_defaults(&m);
    assert_int_equal(og_fx_drive_init(&m, &d), OG_OK);
    assert_int_equal(d.permille_max, 3000);
    assert_int_equal(d.force_max, 4500 * 65536);
    for (int pm = INT16_MIN; pm <= INT16_MAX; pm++) {
        assert_int_equal(og_fx_drive_permille_to_force(&d, (int16_t)pm),
                         sat32((int64_t)pm * 98304));
    }
    long ref_checked = 0;
    for (int64_t f = -2147483648LL; f <= 2147483647LL; f += 104729) {
        const int16_t pm = og_fx_drive_force_to_permille(&d, (int32_t)f, &sat);
        const int64_t exact = div_round(f * 1000, 98304000);
        const bool over = f > 294912000 || f < -294912000;
        assert_true(sat == over);
        assert_int_equal(pm, over ? (f > 0 ? 3000 : -3000) : exact);
        const og_real fr = og_fx_to_real(f, 16);
        bool rsat = false;
        if (OG_TOL(true, fabs(fmod(fabs((double)f) / 98304.0, 1.0) - 0.5) > 1e-3)) {
            assert_int_equal(og_drive_force_to_permille(&m, fr, &rsat), pm);
            assert_true(rsat == sat);
            ref_checked++;
        }
    }
    for (int k = -4000; k < 4000; k++) {
        const int64_t tie = 49152 * (2 * (int64_t)k + 1);
        for (int64_t f = tie - 1; f <= tie + 1; f++) {
            const int16_t pm = og_fx_drive_force_to_permille(&d, (int32_t)f, &sat);
            const int64_t exact = div_round(f * 1000, 98304000);
            const bool over = f > 294912000 || f < -294912000;
            assert_int_equal(pm, over ? (f > 0 ? 3000 : -3000) : exact);
            /* Float: the ties are exact there (0.75 N times an odd number), their neighbours
             * 1e-5 permille away are not (float's rounding there reaches 2.4e-4). */
            if (OG_TOL(true, f == tie)) {
                assert_int_equal(og_drive_force_to_permille(&m, og_fx_to_real(f, 16), NULL), pm);
            }
        }
    }
    assert_int_equal(og_fx_drive_force_to_permille(&d, 4500 * 65536, &sat), 3000);
    assert_false(sat);
    assert_int_equal(og_fx_drive_force_to_permille(&d, -4500 * 65536, &sat), -3000);
    assert_false(sat);
    assert_int_equal(og_fx_drive_force_to_permille(&d, 4500 * 65536 + 1, &sat), 3000);
    assert_true(sat);
    assert_int_equal(og_fx_drive_force_to_permille(&d, INT32_MIN, &sat), -3000);
    assert_true(sat);
    assert_int_equal(og_fx_drive_force_to_permille(&d, 49152, NULL), 1);   /* 0.75 N: 0.5 */
    assert_int_equal(og_fx_drive_force_to_permille(&d, -49152, NULL), -1); /* away from 0 */
    assert_int_equal(og_fx_drive_force_to_permille(&d, 49151, NULL), 0);
    print_message("torque: exact; %ld forces checked against drive.c\n", ref_checked);
}

/* Another drive (1e6 / 1.0416667 increments per m, not an integer; 1234.5 N rated, 2500.7
 * permille, truncated to 2500 as drive.c does): the conversions agree with drive.c's rounded to
 * the formats (double: all but values within 1e-6 of a tie; float: within float accuracy), and
 * scales are rejected where they do not fit (no encoder resolution, a non-finite rated force). */
static void test_fx_drive_other_constants_follow_drive_c(void **state)
{
    (void)state;
    og_machine m;
    og_fx_drive d;
    og_rng r;
    og_machine_defaults(&m);
    m.encoder_inc_per_m = OG_R(1e6) / OG_R(1.0416667);
    m.rated_force_n = OG_R(1234.5);
    m.force_max_permille = OG_R(2500.7);
    assert_int_equal(og_fx_drive_init(&m, &d), OG_OK);
    assert_int_equal(d.permille_max, 2500);
    og_rng_seed(&r, 77);
    double worst_q = 0, worst_f = 0;
    long differ = 0;
    for (int n = 0; n < 200000; n++) {
        const int32_t inc = (int32_t)og_rng_uniform(&r, -4.1e6, 4.1e6);
        const og_real ref = og_drive_inc_to_m(&m, inc);
        const og_fx_len q = og_fx_drive_inc_to_len(&d, inc);
        const double s = ldexp((double)ref, 29);
        if (fabs(s) < 2147483647.0 && fabs(fabs(s - trunc(s)) - 0.5) > 1e-6) {
            differ += OG_TOL(q != qfx((double)ref, 29), 0);
        }
        if (fabs(s) < 2147483647.0) {
            worst_q = fmax(worst_q, fabs(dfx(q, 29) - (double)ref));
        }
        const int16_t pm = (int16_t)og_rng_uniform(&r, -26000, 26000); /* within 32768 N */
        const og_fx_force f = og_fx_drive_permille_to_force(&d, pm);
        const og_real fref = og_drive_permille_to_force_n(&m, pm);
        worst_f = fmax(worst_f, fabs(dfx(f, 16) - (double)fref));
        const int32_t fr = (int32_t)og_rng_uniform(&r, -2147483648.0, 2147483647.0);
        bool s1 = false, s2 = false;
        const int16_t p1 = og_fx_drive_force_to_permille(&d, fr, &s1);
        const double x = dfx(fr, 16) * 1000.0 / 1234.5;
        const int16_t p2 = og_drive_force_to_permille(&m, og_fx_to_real(fr, 16), &s2);
        if (fabs(fabs(x - trunc(x)) - 0.5) > OG_TOL(1e-6, 1e-3) && fabs(fabs(x) - 2500) > 1e-3) {
            assert_int_equal(p1, p2);
            assert_true(s1 == s2);
        }
    }
    print_message("other drive: position within %.3g m (%ld not the rounded reference), force "
                  "within %.3g N of drive.c\n",
                  worst_q, differ, worst_f);
    assert_int_equal(differ, 0);
    assert_true(worst_q <= OG_TOL(0.5 / 536870912.0 + 1e-15, 2e-7));
    assert_true(worst_f <= OG_TOL(0.5 / 65536.0 + 1e-12, 2e-3));

    og_machine bad = m;
    bad.encoder_inc_per_m = 0;
    assert_int_equal(og_fx_drive_init(&bad, &d), OG_EINVAL);
    bad = m;
    bad.rated_force_n = (og_real)INFINITY;
    assert_int_equal(og_fx_drive_init(&bad, &d), OG_EINVAL);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_fx_gains_from_omega_are_the_triple_pole_exactly),
        cmocka_unit_test(test_fx_force_is_og_ctl_step_computed_torque_within_1_5_n),
        cmocka_unit_test(test_fx_axis_starting_again_takes_back_the_integral_its_motion_ended_with),
        cmocka_unit_test(test_fx_error_decays_within_triple_pole_envelope),
        cmocka_unit_test(test_fx_quintic_move_is_tracked_within_microns),
        cmocka_unit_test(test_fx_quintic_move_with_coulomb_is_tracked_within_3_microns),
        cmocka_unit_test(test_fx_saturated_step_clamps_force_and_integrator_does_not_wind_up),
        cmocka_unit_test(test_fx_integrator_freezes_only_when_error_drives_into_saturation),
        cmocka_unit_test(test_fx_saturation_beyond_budget_latches_force_fault_and_holds),
        cmocka_unit_test(test_fx_unusable_measured_q_latches_invalid_and_holds_gravity),
        cmocka_unit_test(test_fx_invalid_inputs_latch_their_fault_codes),
        cmocka_unit_test(test_fx_external_fault_latches_until_reset),
        cmocka_unit_test(test_fx_huge_errors_saturate_with_the_right_sign_never_wrap),
        cmocka_unit_test(test_fx_drive_scale_is_the_exact_rounding_for_every_shift),
        cmocka_unit_test(test_fx_drive_increments_convert_exactly_to_the_rounding),
        cmocka_unit_test(test_fx_drive_torque_rounds_exactly_and_saturates_at_the_drive_limit),
        cmocka_unit_test(test_fx_drive_other_constants_follow_drive_c),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
