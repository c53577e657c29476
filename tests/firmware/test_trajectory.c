/* test_trajectory.c - the quintic law, the eq. 5.4 minimum time, Cartesian minimum time against
 * dense sampling, derivative consistency by finite differences, the thesis circle, rejections;
 * helices (finite differences, zero pitch = the arc, three turns); the box bounds against the
 * dense pose checks near every limit and against the dense-sampled rates. */
#include "og_test.h"

#include "firmware/kinematics.h"
#include "firmware/trajectory.h"

#include <math.h>
#include <stdio.h>
#include <string.h>

#define PI 3.14159265358979323846

/* Dense sampling used to check the planned peaks (the planner uses OG_TRAJ_CHECK_SAMPLES). */
#define N_DENSE 100000
/* Planned peaks may pass the limits by rounding only: 1e-9 relative in double; in float the
 * planner's 1e-5 margin covers its own rounding, this slack the test's evaluation noise. */
#define PEAK_SLACK OG_TOL(1e-9, 2e-6)
/* The binding peak of a minimum-time Cartesian motion reaches its limit within this. */
#define PEAK_REACH 1e-3
/* Closed-form peaks of a joint move against the limit: exact up to rounding. */
#define JOINT_PEAK_REL OG_TOL(1e-9, 2e-6)

static og_machine machine(void)
{
    og_machine m;
    og_machine_defaults(&m);
    return m;
}

/* Peak |qd_i|, |qdd_i| and |pd|, |pdd| over n + 1 evenly spaced times in [0, t_f]. */
typedef struct peaks {
    double qd[3], qdd[3], pd, pdd;
} peaks;

static peaks dense_peaks(const og_machine *m, const og_traj *t, int n)
{
    peaks pk;
    memset(&pk, 0, sizeof pk);
    for (int k = 0; k <= n; k++) {
        og_traj_sample s;
        og_real ts = (og_real)((double)t->t_f_s * k / n);
        assert_int_equal(og_traj_sample_at(m, t, ts, &s), OG_OK);
        double pd2 = 0, pdd2 = 0;
        for (int i = 0; i < 3; i++) {
            pk.qd[i] = fmax(pk.qd[i], fabs((double)s.qd_m_s[i]));
            pk.qdd[i] = fmax(pk.qdd[i], fabs((double)s.qdd_m_s2[i]));
            pd2 += (double)s.pd_m_s[i] * (double)s.pd_m_s[i];
            pdd2 += (double)s.pdd_m_s2[i] * (double)s.pdd_m_s2[i];
        }
        pk.pd = fmax(pk.pd, sqrt(pd2));
        pk.pdd = fmax(pk.pdd, sqrt(pdd2));
    }
    return pk;
}

/* Largest ratio peak / limit over the joints, speed and acceleration; *axis and *accel name it. */
static double binding_ratio(const og_machine *m, const peaks *pk, int *axis, int *accel)
{
    double best = 0;
    for (int i = 0; i < 3; i++) {
        double rv = pk->qd[i] / (double)m->qd_max_m_s[i];
        double ra = pk->qdd[i] / (double)m->qdd_max_m_s2[i];
        if (rv > best) {
            best = rv;
            *axis = i;
            *accel = 0;
        }
        if (ra > best) {
            best = ra;
            *axis = i;
            *accel = 1;
        }
    }
    return best;
}

/* Dense peaks within the limits (up to PEAK_SLACK) and the binding one at its limit. */
static void assert_min_time_peaks(const og_machine *m, const og_traj *t)
{
    peaks pk = dense_peaks(m, t, N_DENSE);
    int axis = -1, accel = -1;
    for (int i = 0; i < 3; i++) {
        assert_true(pk.qd[i] <= (double)m->qd_max_m_s[i] * (1 + PEAK_SLACK));
        assert_true(pk.qdd[i] <= (double)m->qdd_max_m_s2[i] * (1 + PEAK_SLACK));
    }
    assert_near(binding_ratio(m, &pk, &axis, &accel), 1.0, PEAK_REACH);
}

/* r^-1(s) by bisection (r is increasing on [0, 1]). */
static double quintic_inverse(double s)
{
    double lo = 0, hi = 1;
    for (int it = 0; it < 100; it++) {
        double mid = 0.5 * (lo + hi);
        double r = mid * mid * mid * (10 - 15 * mid + 6 * mid * mid);
        if (r < s) {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    return 0.5 * (lo + hi);
}

/* ----- a. quintic law ----- */

static void test_quintic_boundary_conditions_are_zero_velocity_and_acceleration(void **state)
{
    (void)state;
    og_real r, dr, ddr;
    og_traj_quintic(0, &r, &dr, &ddr);
    assert_true(r == 0 && dr == 0 && ddr == 0);
    og_traj_quintic(1, &r, &dr, &ddr);
    assert_true(r == 1 && dr == 0 && ddr == 0);
    /* Clamped outside [0, 1]: at rest at the start before, at the end after. */
    og_traj_quintic(OG_R(-0.5), &r, &dr, &ddr);
    assert_true(r == 0 && dr == 0 && ddr == 0);
    og_traj_quintic(OG_R(3.0), &r, &dr, &ddr);
    assert_true(r == 1 && dr == 0 && ddr == 0);
    /* Each output may be NULL. */
    og_traj_quintic(OG_R(0.5), NULL, &dr, NULL);
    assert_near(dr, 15.0 / 8.0, OG_TOL(1e-15, 1e-6));
    og_traj_quintic(OG_R(0.5), &r, NULL, NULL);
    assert_near(r, 0.5, OG_TOL(1e-15, 1e-7));
}

static void test_quintic_is_symmetric_about_half(void **state)
{
    (void)state;
    /* r(1 - tau) = 1 - r(tau), r' even and r'' odd about 1/2; rounding only. */
    const double tol = OG_TOL(1e-14, 2e-6);
    for (int k = 0; k <= 1000; k++) {
        og_real tau = (og_real)(k / 1000.0);
        og_real r, dr, ddr, rm, drm, ddrm;
        og_traj_quintic(tau, &r, &dr, &ddr);
        og_traj_quintic(1 - tau, &rm, &drm, &ddrm);
        assert_near(rm, 1 - (double)r, tol);
        assert_near(drm, dr, tol);
        assert_near(ddrm, -(double)ddr, OG_TOL(1e-13, 1e-5));
    }
}

static void test_quintic_derivatives_match_central_finite_differences(void **state)
{
    (void)state;
    /* h = 1e-5 (double), 1e-2 (float): truncation h^2 r'''/6 < 1e-9 / 2e-3, rounding below. */
    const double h = OG_TOL(1e-5, 1e-2);
    const double tol = OG_TOL(1e-8, 5e-3);
    for (int k = 1; k < 100; k++) {
        double tau = k / 100.0;
        og_real rp, rm, drp, drm, r, dr, ddr;
        og_traj_quintic((og_real)tau, &r, &dr, &ddr);
        og_traj_quintic((og_real)(tau + h), &rp, &drp, NULL);
        og_traj_quintic((og_real)(tau - h), &rm, &drm, NULL);
        assert_near(((double)rp - (double)rm) / (2 * h), dr, tol);
        assert_near(((double)drp - (double)drm) / (2 * h), ddr, 10 * tol);
    }
}

/* ----- b. peaks of the quintic law ----- */

static void test_quintic_peak_speed_is_15_over_8_at_half(void **state)
{
    (void)state;
    double best = 0, at = -1;
    for (int k = 0; k <= N_DENSE; k++) {
        og_real dr;
        double tau = (double)k / N_DENSE;
        og_traj_quintic((og_real)tau, NULL, &dr, NULL);
        if (dr > best) {
            best = dr;
            at = tau;
        }
    }
    og_real dr_half;
    og_traj_quintic(OG_R(0.5), NULL, &dr_half, NULL);
    assert_near(dr_half, 15.0 / 8.0, OG_TOL(1e-15, 1e-6));
    assert_near(best, 15.0 / 8.0, OG_TOL(1e-14, 1e-6));
    assert_near(at, 0.5, OG_TOL(1e-5, 1e-3)); /* float: r' is flat to 1e-7 over 1e-4 */
}

static void test_quintic_peak_acceleration_is_10_over_sqrt3_at_half_minus_sqrt3_over_6(void **state)
{
    (void)state;
    const double tau_peak = 0.5 - sqrt(3.0) / 6.0;
    double best = 0, at = -1, worst = 0, at_worst = -1;
    for (int k = 0; k <= N_DENSE; k++) {
        og_real ddr;
        double tau = (double)k / N_DENSE;
        og_traj_quintic((og_real)tau, NULL, NULL, &ddr);
        if (ddr > best) {
            best = ddr;
            at = tau;
        }
        if (ddr < worst) {
            worst = ddr;
            at_worst = tau;
        }
    }
    og_real ddr_peak;
    og_traj_quintic((og_real)tau_peak, NULL, NULL, &ddr_peak);
    assert_near(ddr_peak, 10.0 / sqrt(3.0), OG_TOL(1e-13, 1e-5));
    assert_near(best, 10.0 / sqrt(3.0), OG_TOL(1e-8, 1e-5));
    assert_near(at, tau_peak, OG_TOL(1e-5, 2e-3));
    /* The deceleration peak mirrors it. */
    assert_near(worst, -10.0 / sqrt(3.0), OG_TOL(1e-8, 1e-5));
    assert_near(at_worst, 1 - tau_peak, OG_TOL(1e-5, 2e-3));
}

static void test_joint_move_peaks_are_15d_over_8tf_and_10d_over_sqrt3_tf2(void **state)
{
    (void)state;
    og_machine m = machine();
    const og_real l = m.leg_length_m;
    const og_real q0[3] = {l, l, l};
    const og_real q1[3] = {l + OG_R(0.1), l - OG_R(0.05), l + OG_R(0.02)};
    const double t_f = 1.0;
    og_traj t;
    og_traj_sample s;
    assert_int_equal(og_traj_joint_init(&m, q0, q1, (og_real)t_f, &t, NULL), OG_OK);
    peaks pk = dense_peaks(&m, &t, N_DENSE);
    assert_int_equal(og_traj_sample_at(&m, &t, (og_real)(0.5 * t_f), &s), OG_OK);
    for (int i = 0; i < 3; i++) {
        double d = fabs((double)q1[i] - (double)q0[i]);
        assert_rel(fabs((double)s.qd_m_s[i]), 15 * d / (8 * t_f), OG_TOL(1e-12, 1e-5), 1e-12);
        assert_rel(pk.qd[i], 15 * d / (8 * t_f), OG_TOL(1e-12, 1e-5), 1e-12);
        assert_rel(pk.qdd[i], 10 * d / (sqrt(3.0) * t_f * t_f), OG_TOL(1e-8, 1e-5), 1e-12);
    }
}

/* ----- c. the eq. 5.4 law ----- */

/* Eq. 5.4 in double for one joint. */
static double eq54(double d, double kv, double ka)
{
    return fmax(15 * fabs(d) / (8 * kv), sqrt(10 * fabs(d) / (sqrt(3.0) * ka)));
}

/* Plan q0 -> q0 + d at minimum time; check t_f and that joint axis's speed (or acceleration)
 * reaches the limit while every other peak stays below. */
static void check_min_time_joint_move(const og_real d[3], int axis, int accel)
{
    og_machine m = machine();
    const og_real l = m.leg_length_m;
    const og_real q0[3] = {l, l, l};
    og_real q1[3];
    double expect = 0;
    og_traj t;
    for (int i = 0; i < 3; i++) {
        q1[i] = q0[i] + d[i];
        expect = fmax(expect, eq54((double)d[i], (double)m.qd_max_m_s[i],
                                   (double)m.qdd_max_m_s2[i]));
    }
    assert_rel(og_traj_min_time_s(&m, d), expect, OG_TOL(1e-14, 1e-6), 0);
    assert_int_equal(og_traj_joint_init(&m, q0, q1, 0, &t, NULL), OG_OK);
    assert_rel(t.t_f_s, expect, OG_TOL(1e-14, 1e-6), 0);

    /* Closed-form peak instants. */
    og_traj_sample s;
    const double tf = (double)t.t_f_s;
    assert_int_equal(og_traj_sample_at(&m, &t, (og_real)(0.5 * tf), &s), OG_OK);
    double v_peak = fabs((double)s.qd_m_s[axis]);
    assert_int_equal(og_traj_sample_at(&m, &t, (og_real)((0.5 - sqrt(3.0) / 6) * tf), &s), OG_OK);
    double a_peak = fabs((double)s.qdd_m_s2[axis]);
    if (accel) {
        assert_rel(a_peak, m.qdd_max_m_s2[axis], JOINT_PEAK_REL, 0);
    } else {
        assert_rel(v_peak, m.qd_max_m_s[axis], JOINT_PEAK_REL, 0);
    }

    /* Dense sampling: nothing above the limits, the non-binding quantities below. */
    peaks pk = dense_peaks(&m, &t, N_DENSE);
    for (int i = 0; i < 3; i++) {
        assert_true(pk.qd[i] <= (double)m.qd_max_m_s[i] * (1 + JOINT_PEAK_REL));
        assert_true(pk.qdd[i] <= (double)m.qdd_max_m_s2[i] * (1 + JOINT_PEAK_REL));
        if (i != axis) {
            assert_true(pk.qd[i] < (double)m.qd_max_m_s[i] * 0.999);
            assert_true(pk.qdd[i] < (double)m.qdd_max_m_s2[i] * 0.999);
        }
    }
}

static void test_long_joint_move_is_timed_by_the_speed_limit(void **state)
{
    (void)state;
    /* 0.15 m > the crossover 0.139 m: 15 D / (8 K_v) = 0.234 s > sqrt(10 D / (sqrt 3 K_a)). */
    const og_real d[3] = {OG_R(0.03), OG_R(0.15), OG_R(-0.05)};
    check_min_time_joint_move(d, 1, 0);
    og_machine m = machine();
    assert_rel(og_traj_min_time_s(&m, d), 15 * 0.15 / (8 * 1.2), OG_TOL(1e-14, 1e-6), 0);
}

static void test_short_joint_move_is_timed_by_the_acceleration_limit(void **state)
{
    (void)state;
    const og_real d[3] = {OG_R(0.01), OG_R(-0.02), OG_R(-0.05)};
    check_min_time_joint_move(d, 2, 1);
    og_machine m = machine();
    assert_rel(og_traj_min_time_s(&m, d), sqrt(10 * 0.05 / (sqrt(3.0) * 17)), OG_TOL(1e-14, 1e-6),
               0);
}

static void test_joint_move_at_the_crossover_reaches_both_limits(void **state)
{
    (void)state;
    og_machine m = machine();
    /* 15 D / (8 K_v) = sqrt(10 D / (sqrt 3 K_a))  <=>  D = (8 K_v / 15)^2 10 / (sqrt 3 K_a). */
    const double kv = (double)m.qd_max_m_s[0], ka = (double)m.qdd_max_m_s2[0];
    const double dc = (8 * kv / 15) * (8 * kv / 15) * 10 / (sqrt(3.0) * ka);
    const og_real d[3] = {(og_real)dc, 0, 0};
    const og_real l = m.leg_length_m;
    const og_real q0[3] = {l, l, l};
    const og_real q1[3] = {l + (og_real)dc, l, l};
    og_traj t;
    og_traj_sample s;
    assert_near(dc, 0.13911, 1e-5);
    assert_rel(og_traj_min_time_s(&m, d), 15 * dc / (8 * kv), OG_TOL(1e-12, 1e-6), 0);
    assert_rel(og_traj_min_time_s(&m, d), sqrt(10 * dc / (sqrt(3.0) * ka)), OG_TOL(1e-12, 1e-6),
               0);
    assert_int_equal(og_traj_joint_init(&m, q0, q1, 0, &t, NULL), OG_OK);
    assert_int_equal(og_traj_sample_at(&m, &t, t.t_f_s / 2, &s), OG_OK);
    assert_rel(s.qd_m_s[0], kv, JOINT_PEAK_REL, 0);
    assert_int_equal(
        og_traj_sample_at(&m, &t, (og_real)((0.5 - sqrt(3.0) / 6) * (double)t.t_f_s), &s), OG_OK);
    assert_rel(s.qdd_m_s2[0], ka, JOINT_PEAK_REL, 0);
}

static void test_min_time_is_coordinated_on_the_slowest_joint_and_zero_for_no_move(void **state)
{
    (void)state;
    og_machine m = machine();
    /* Give each joint its own limits; the slowest one sets the time. */
    m.qd_max_m_s[0] = OG_R(0.5);
    m.qdd_max_m_s2[1] = OG_R(2.0);
    const og_real d[3] = {OG_R(0.1), OG_R(0.1), OG_R(-0.1)};
    double expect = 0;
    for (int i = 0; i < 3; i++) {
        expect = fmax(expect, eq54((double)d[i], (double)m.qd_max_m_s[i],
                                   (double)m.qdd_max_m_s2[i]));
    }
    assert_rel(og_traj_min_time_s(&m, d), expect, OG_TOL(1e-14, 1e-6), 0);
    assert_rel(expect, sqrt(10 * 0.1 / (sqrt(3.0) * 2.0)), OG_TOL(1e-15, 1e-7), 0); /* joint y */
    const og_real zero[3] = {0, 0, 0};
    assert_true(og_traj_min_time_s(&m, zero) == 0);
    const og_real bad[3] = {0, (og_real)NAN, 0};
    assert_true(isnan(og_traj_min_time_s(&m, bad)));
}

/* ----- d. derivative consistency ----- */

/* Worst |finite difference - analytic| over interior times, relative to each quantity's peak.
 * Checked: pd, qd against central differences of p, q; pdd, qdd against those of pd, qd. */
static void check_derivatives(const og_machine *m, const og_traj *t, double h, double rel)
{
    const peaks pk = dense_peaks(m, t, 1000);
    double qd_scale = 0, qdd_scale = 0;
    for (int i = 0; i < 3; i++) {
        qd_scale = fmax(qd_scale, pk.qd[i]);
        qdd_scale = fmax(qdd_scale, pk.qdd[i]);
    }
    const double tf = (double)t->t_f_s;
    for (int k = 1; k < 200; k++) {
        double ts = tf * k / 200.0;
        og_traj_sample s, sp, sm;
        assert_int_equal(og_traj_sample_at(m, t, (og_real)ts, &s), OG_OK);
        assert_int_equal(og_traj_sample_at(m, t, (og_real)(ts + h), &sp), OG_OK);
        assert_int_equal(og_traj_sample_at(m, t, (og_real)(ts - h), &sm), OG_OK);
        /* The evaluated times are the rounded ones. */
        double dt = (double)(og_real)(ts + h) - (double)(og_real)(ts - h);
        for (int i = 0; i < 3; i++) {
            assert_near(((double)sp.p_m[i] - (double)sm.p_m[i]) / dt, s.pd_m_s[i], rel * pk.pd);
            assert_near(((double)sp.pd_m_s[i] - (double)sm.pd_m_s[i]) / dt, s.pdd_m_s2[i],
                        rel * pk.pdd);
            assert_near(((double)sp.q_m[i] - (double)sm.q_m[i]) / dt, s.qd_m_s[i],
                        rel * qd_scale);
            assert_near(((double)sp.qd_m_s[i] - (double)sm.qd_m_s[i]) / dt, s.qdd_m_s2[i],
                        rel * qdd_scale);
        }
    }
}

/* Relative to each quantity's peak. Double: step 1e-5 s, truncation ~h^2 jerk / 6 and rounding
 * ~1e-16 m / h; measured worst 1.6e-9, tolerance 2e-8. Float: step 2e-3 s, rounding
 * ~6e-8 m / 2e-3 s; measured worst 1.8e-4, tolerance 1e-3. */
#define FD_STEP_S OG_TOL(1e-5, 2e-3)
#define FD_REL OG_TOL(2e-8, 1e-3)

static void test_line_derivatives_match_finite_differences_in_time(void **state)
{
    (void)state;
    og_machine m = machine();
    const og_real p0[3] = {OG_R(-0.2), OG_R(0.1), OG_R(-0.05)};
    const og_real p1[3] = {OG_R(0.1), OG_R(-0.25), OG_R(0.12)};
    og_traj t;
    assert_int_equal(og_traj_line_init(&m, p0, p1, OG_R(0.9), &t, NULL), OG_OK);
    check_derivatives(&m, &t, FD_STEP_S, FD_REL);
}

static void test_arc_derivatives_match_finite_differences_in_time(void **state)
{
    (void)state;
    og_machine m = machine();
    /* A tilted plane, non-unit vectors, negative sweep. */
    const og_real c[3] = {OG_R(-0.05), OG_R(-0.05), OG_R(-0.05)};
    const og_real u[3] = {1, 1, 0};
    const og_real v[3] = {-2, 2, 2};
    og_traj t;
    assert_int_equal(
        og_traj_arc_init(&m, c, u, v, OG_R(0.12), OG_R(0.3), OG_R(-2.5), OG_R(1.2), &t, NULL),
        OG_OK);
    check_derivatives(&m, &t, FD_STEP_S, FD_REL);
}

static void test_joint_move_derivatives_match_finite_differences_in_time(void **state)
{
    (void)state;
    og_machine m = machine();
    const og_real l = m.leg_length_m;
    const og_real q0[3] = {l - OG_R(0.2), l + OG_R(0.1), l};
    const og_real q1[3] = {l + OG_R(0.12), l - OG_R(0.15), l - OG_R(0.1)};
    og_traj t;
    assert_int_equal(og_traj_joint_init(&m, q0, q1, OG_R(0.8), &t, NULL), OG_OK);
    check_derivatives(&m, &t, FD_STEP_S, FD_REL);
}

/* ----- e. Cartesian minimum time ----- */

static void test_cartesian_min_time_line_peaks_never_exceed_limits_and_binding_one_reaches_it(
    void **state)
{
    (void)state;
    og_machine m = machine();
    og_rng rng;
    og_rng_seed(&rng, 7);
    for (int n = 0; n < 6; n++) {
        og_real p0[3], p1[3];
        og_traj t;
        og_test_random_pose(&rng, &m, 0.01, p0);
        og_test_random_pose(&rng, &m, 0.01, p1);
        if (n == 0) { /* a short one: acceleration binds */
            for (int i = 0; i < 3; i++) {
                p1[i] = p0[i] + OG_R(0.005) * (og_real)(i + 1);
            }
        }
        assert_int_equal(og_traj_line_init(&m, p0, p1, 0, &t, NULL), OG_OK);
        assert_true(t.t_f_s > 0);
        assert_min_time_peaks(&m, &t);
    }
}

static void test_cartesian_min_time_arc_peaks_never_exceed_limits_and_binding_one_reaches_it(
    void **state)
{
    (void)state;
    og_machine m = machine();
    og_thesis_circle c;
    og_traj t;
    og_thesis_circle_defaults(&c);
    c.t_f_s = 0;
    assert_int_equal(og_traj_thesis_circle(&m, &c, &t, NULL), OG_OK);
    assert_true(t.t_f_s > 0 && t.t_f_s < OG_R(1.5)); /* the thesis's 1.5 s is feasible */
    assert_min_time_peaks(&m, &t);

    const og_real cc[3] = {OG_R(-0.05), OG_R(-0.05), OG_R(-0.05)};
    const og_real u[3] = {1, 1, 0};
    const og_real v[3] = {-1, 1, 1};
    assert_int_equal(og_traj_arc_init(&m, cc, u, v, OG_R(0.12), OG_R(0.3), OG_R(-2.5), 0, &t, NULL),
                     OG_OK);
    assert_min_time_peaks(&m, &t);
}

static void test_cartesian_min_time_is_accepted_and_just_below_it_is_refused(void **state)
{
    (void)state;
    og_machine m = machine();
    const og_real p0[3] = {OG_R(-0.25), OG_R(-0.1), OG_R(0.05)};
    const og_real p1[3] = {OG_R(0.15), OG_R(0.1), OG_R(-0.1)};
    og_traj t, t2;
    og_violation v;
    assert_int_equal(og_traj_line_init(&m, p0, p1, 0, &t, NULL), OG_OK);
    assert_int_equal(og_traj_line_init(&m, p0, p1, t.t_f_s, &t2, NULL), OG_OK);
    assert_true(t2.t_f_s == t.t_f_s);
    int err = og_traj_line_init(&m, p0, p1, t.t_f_s * OG_R(0.999), &t2, &v);
    assert_true(err == OG_EJOINTSPEED || err == OG_EJOINTACCEL);
}

/* ----- f. the thesis circle ----- */

static void test_thesis_circle_defaults_are_the_cube_centre_r015_three_quarters_in_1_5s(
    void **state)
{
    (void)state;
    og_machine m = machine();
    og_thesis_circle c;
    og_thesis_circle_defaults(&c);
    for (int i = 0; i < 3; i++) {
        assert_near(c.centre_m[i], -0.0669, OG_TOL(1e-15, 1e-8));
        /* The cube centre, rounded to 0.1 mm. */
        assert_near(c.centre_m[i], 0.5 * ((double)m.workspace_min_m[i] + m.workspace_max_m[i]),
                    1e-4);
    }
    assert_near(c.radius_m, 0.15, OG_TOL(1e-15, 1e-8));
    assert_true(c.angle0_rad == 0);
    assert_near(c.sweep_rad, 1.5 * PI, OG_TOL(1e-15, 1e-6));
    assert_near(c.t_f_s, 1.5, 0);
}

static void test_thesis_circle_runs_from_angle_0_to_3pi_over_2_at_constant_radius_and_z(
    void **state)
{
    (void)state;
    og_machine m = machine();
    og_thesis_circle c;
    og_traj t;
    og_traj_sample s;
    const double tol_p = OG_TOL(1e-12, 1e-6);
    og_thesis_circle_defaults(&c);
    assert_int_equal(og_traj_thesis_circle(&m, &c, &t, NULL), OG_OK);
    assert_int_equal(t.kind, OG_TRAJ_ARC);
    assert_near(t.t_f_s, 1.5, 0);

    assert_int_equal(og_traj_sample_at(&m, &t, 0, &s), OG_OK);
    assert_near(s.p_m[0], (double)c.centre_m[0] + 0.15, tol_p);
    assert_near(s.p_m[1], c.centre_m[1], tol_p);
    assert_int_equal(og_traj_sample_at(&m, &t, OG_R(1.5), &s), OG_OK);
    assert_near(s.p_m[0], (double)c.centre_m[0] + 0.15 * cos(1.5 * PI), tol_p);
    assert_near(s.p_m[1], (double)c.centre_m[1] + 0.15 * sin(1.5 * PI), tol_p);

    for (int k = 0; k <= 3000; k++) {
        assert_int_equal(og_traj_sample_at(&m, &t, (og_real)(1.5 * k / 3000.0), &s), OG_OK);
        double dx = (double)s.p_m[0] - (double)c.centre_m[0];
        double dy = (double)s.p_m[1] - (double)c.centre_m[1];
        assert_near(sqrt(dx * dx + dy * dy), 0.15, tol_p);
        assert_true(s.p_m[2] == c.centre_m[2]); /* u_z = v_z = 0: exact */
        assert_true(s.pd_m_s[2] == 0 && s.pdd_m_s2[2] == 0);
    }
    /* The thesis's 1.5 s stays within the joint limits. */
    peaks pk = dense_peaks(&m, &t, 20000);
    for (int i = 0; i < 3; i++) {
        assert_true(pk.qd[i] < (double)m.qd_max_m_s[i]);
        assert_true(pk.qdd[i] < (double)m.qdd_max_m_s2[i]);
    }
}

static void test_thesis_circle_holds_its_end_after_t_f_and_its_start_before_0(void **state)
{
    (void)state;
    og_machine m = machine();
    og_thesis_circle c;
    og_traj t;
    og_traj_sample end, s;
    og_thesis_circle_defaults(&c);
    assert_int_equal(og_traj_thesis_circle(&m, &c, &t, NULL), OG_OK);
    assert_int_equal(og_traj_sample_at(&m, &t, t.t_f_s, &end), OG_OK);
    const og_real later[] = {OG_R(1.5000001), OG_R(2.0), OG_R(12.0), OG_R(1e30)};
    for (size_t n = 0; n < sizeof later / sizeof later[0]; n++) {
        assert_int_equal(og_traj_sample_at(&m, &t, later[n], &s), OG_OK);
        assert_memory_equal(&s, &end, sizeof s);
    }
    for (int i = 0; i < 3; i++) {
        assert_true(end.pd_m_s[i] == 0 && end.pdd_m_s2[i] == 0);
        assert_true(end.qd_m_s[i] == 0 && end.qdd_m_s2[i] == 0);
    }
    og_traj_sample start;
    assert_int_equal(og_traj_sample_at(&m, &t, 0, &start), OG_OK);
    assert_int_equal(og_traj_sample_at(&m, &t, OG_R(-3.0), &s), OG_OK);
    assert_memory_equal(&s, &start, sizeof s);
}

/* ----- g. rejections ----- */

static void test_line_leaving_the_cube_is_refused_with_axis_and_time_of_the_crossing(void **state)
{
    (void)state;
    og_machine m = machine();
    const og_real p0[3] = {0, OG_R(0.05), 0};
    const og_real p1[3] = {OG_R(0.3), OG_R(0.05), 0};
    const og_real t_f = OG_R(2.0);
    og_traj t;
    og_violation v;
    memset(&t, 0x5a, sizeof t);
    og_traj before = t;
    assert_int_equal(og_traj_line_init(&m, p0, p1, t_f, &t, &v), OG_EWORKSPACE);
    assert_memory_equal(&t, &before, sizeof t); /* untouched on failure */
    assert_int_equal(v.constraint, OG_CONSTRAINT_WORKSPACE_MAX);
    assert_int_equal(v.axis, 0);
    assert_true(v.value > v.limit);
    assert_near(v.limit, m.workspace_max_m[0], 0);
    assert_near(v.excess, (double)v.value - (double)v.limit, OG_TOL(1e-15, 1e-7));
    /* First failing sample: within one sample interval after the crossing time. */
    double s_cross = (double)m.workspace_max_m[0] / 0.3;
    double t_cross = quintic_inverse(s_cross) * (double)t_f;
    double dt = (double)t_f / (OG_TRAJ_CHECK_SAMPLES - 1);
    assert_true(v.t_s >= t_cross - OG_TOL(1e-12, 1e-5));
    assert_true(v.t_s <= t_cross + dt + OG_TOL(1e-12, 1e-5));

    /* Leaving through a lower face, minimum time asked: y axis, time inside the motion. */
    const og_real p2[3] = {OG_R(0.05), OG_R(-0.4), OG_R(0.02)};
    assert_int_equal(og_traj_line_init(&m, p0, p2, 0, &t, &v), OG_EWORKSPACE);
    assert_int_equal(v.constraint, OG_CONSTRAINT_WORKSPACE_MIN);
    assert_int_equal(v.axis, 1);
    assert_true(v.t_s > 0);
}

static void test_joint_move_too_fast_is_refused_naming_speed_or_acceleration_and_axis(
    void **state)
{
    (void)state;
    og_machine m = machine();
    const og_real l = m.leg_length_m;
    const og_real q0[3] = {l, l, l};
    og_traj t;
    og_violation v;

    /* Long move on y (speed binds), 0.2 s < 0.234 s: peak 15 D / (8 t_f) at t_f / 2. */
    const og_real q1[3] = {l, l + OG_R(0.15), l};
    assert_int_equal(og_traj_joint_init(&m, q0, q1, OG_R(0.2), &t, &v), OG_EJOINTSPEED);
    assert_int_equal(v.constraint, OG_CONSTRAINT_JOINT_SPEED);
    assert_int_equal(v.axis, 1);
    assert_rel(v.value, 15 * 0.15 / (8 * 0.2), OG_TOL(1e-12, 1e-5), 0);
    assert_near(v.limit, 1.2, OG_TOL(1e-15, 1e-7));
    assert_rel(v.excess, 15 * 0.15 / (8 * 0.2) - 1.2, OG_TOL(1e-10, 1e-4), 0);
    assert_near(v.t_s, 0.1, OG_TOL(1e-15, 1e-7));

    /* Short move on z (acceleration binds), 0.1 s < 0.130 s: peak at (1/2 - sqrt 3 / 6) t_f. */
    const og_real q2[3] = {l, l, l - OG_R(0.05)};
    assert_int_equal(og_traj_joint_init(&m, q0, q2, OG_R(0.1), &t, &v), OG_EJOINTACCEL);
    assert_int_equal(v.constraint, OG_CONSTRAINT_JOINT_ACCEL);
    assert_int_equal(v.axis, 2);
    assert_rel(v.value, 10 * 0.05 / (sqrt(3.0) * 0.01), OG_TOL(1e-12, 1e-5), 0);
    assert_near(v.limit, 17, OG_TOL(1e-15, 1e-6));
    assert_near(v.t_s, (0.5 - sqrt(3.0) / 6) * 0.1, OG_TOL(1e-15, 1e-7));
}

static void test_cartesian_move_too_fast_is_refused_naming_the_binding_joint(void **state)
{
    (void)state;
    og_machine m = machine();
    /* A long asymmetric line (speed binds) and a short one (acceleration binds). */
    const og_real p0[3] = {OG_R(-0.25), OG_R(-0.1), OG_R(0.05)};
    const og_real p1[3] = {OG_R(0.15), OG_R(0.1), OG_R(-0.1)};
    const og_real p2[3] = {OG_R(-0.24), OG_R(-0.105), OG_R(0.05)};
    const og_real *ends[2] = {p1, p2};
    const int codes[2] = {OG_EJOINTSPEED, OG_EJOINTACCEL};
    for (int n = 0; n < 2; n++) {
        og_traj t, t2;
        og_violation v;
        assert_int_equal(og_traj_line_init(&m, p0, ends[n], 0, &t, NULL), OG_OK);
        peaks pk = dense_peaks(&m, &t, N_DENSE);
        int axis = -1, accel = -1;
        binding_ratio(&m, &pk, &axis, &accel);
        assert_int_equal(accel, n);
        og_real t_f = t.t_f_s * OG_R(0.8);
        assert_int_equal(og_traj_line_init(&m, p0, ends[n], t_f, &t2, &v), codes[n]);
        assert_int_equal(v.axis, axis);
        /* The peak at t_f: speed scales as 1/t_f, acceleration as 1/t_f^2. */
        double expect = accel ? pk.qdd[axis] / 0.64 : pk.qd[axis] / 0.8;
        assert_rel(v.value, expect, 1e-3, 0);
        assert_true(v.value > v.limit);
        assert_true(v.t_s > 0 && v.t_s < t_f);
    }
}

static void test_negative_or_non_finite_time_or_point_is_invalid(void **state)
{
    (void)state;
    og_machine m = machine();
    const og_real l = m.leg_length_m;
    const og_real q0[3] = {l, l, l};
    const og_real q1[3] = {l + OG_R(0.05), l, l};
    const og_real p0[3] = {0, 0, 0};
    const og_real p1[3] = {OG_R(0.05), 0, 0};
    const og_real c[3] = {OG_R(-0.05), OG_R(-0.05), OG_R(-0.05)};
    const og_real ux[3] = {1, 0, 0}, uy[3] = {0, 1, 0};
    const og_real bad_t[] = {OG_R(-1.0), (og_real)NAN, (og_real)INFINITY, (og_real)-INFINITY};
    og_traj t;
    og_violation v;
    for (size_t n = 0; n < sizeof bad_t / sizeof bad_t[0]; n++) {
        assert_int_equal(og_traj_joint_init(&m, q0, q1, bad_t[n], &t, &v), OG_EINVAL);
        assert_int_equal(og_traj_line_init(&m, p0, p1, bad_t[n], &t, &v), OG_EINVAL);
        assert_int_equal(og_traj_arc_init(&m, c, ux, uy, OG_R(0.1), 0, 1, bad_t[n], &t, &v),
                         OG_EINVAL);
        og_thesis_circle tc;
        og_thesis_circle_defaults(&tc);
        tc.t_f_s = bad_t[n];
        assert_int_equal(og_traj_thesis_circle(&m, &tc, &t, &v), OG_EINVAL);
    }
    const og_real nan_p[3] = {0, (og_real)NAN, 0};
    assert_int_equal(og_traj_line_init(&m, p0, nan_p, 1, &t, &v), OG_EINVAL);
    assert_int_equal(v.constraint, OG_CONSTRAINT_FINITE);
    assert_int_equal(v.axis, 1);
    assert_int_equal(og_traj_joint_init(&m, nan_p, q1, 1, &t, NULL), OG_EINVAL);

    og_traj_sample s;
    assert_int_equal(og_traj_line_init(&m, p0, p1, 1, &t, NULL), OG_OK);
    assert_int_equal(og_traj_sample_at(&m, &t, (og_real)NAN, &s), OG_EINVAL);
    assert_int_equal(og_traj_sample_at(&m, &t, (og_real)INFINITY, &s), OG_EINVAL);
}

static void test_arc_with_non_orthogonal_or_zero_vectors_or_no_radius_or_sweep_is_invalid(
    void **state)
{
    (void)state;
    og_machine m = machine();
    const og_real c[3] = {OG_R(-0.05), OG_R(-0.05), OG_R(-0.05)};
    const og_real ux[3] = {2, 0, 0}, uy[3] = {0, OG_R(0.5), 0};
    const og_real skew[3] = {OG_R(0.01), 1, 0};    /* u.v = 0.01 */
    const og_real nearly[3] = {OG_R(1e-7), 1, 0}; /* u.v = 1e-7: accepted in both builds */
    const og_real zero[3] = {0, 0, 0};
    og_traj t;
    og_violation v;
    assert_int_equal(og_traj_arc_init(&m, c, ux, skew, OG_R(0.1), 0, 1, 1, &t, &v), OG_EINVAL);
    assert_int_equal(og_traj_arc_init(&m, c, ux, zero, OG_R(0.1), 0, 1, 1, &t, &v), OG_EINVAL);
    assert_int_equal(og_traj_arc_init(&m, c, zero, uy, OG_R(0.1), 0, 1, 1, &t, &v), OG_EINVAL);
    assert_int_equal(og_traj_arc_init(&m, c, ux, uy, 0, 0, 1, 1, &t, &v), OG_EINVAL);
    assert_int_equal(og_traj_arc_init(&m, c, ux, uy, OG_R(-0.1), 0, 1, 1, &t, &v), OG_EINVAL);
    assert_int_equal(og_traj_arc_init(&m, c, ux, uy, OG_R(0.1), 0, 0, 1, &t, &v), OG_EINVAL);
    assert_int_equal(og_traj_arc_init(&m, c, ux, uy, (og_real)NAN, 0, 1, 1, &t, &v), OG_EINVAL);

    /* Accepted: stored normalised and exactly orthogonal. */
    assert_int_equal(og_traj_arc_init(&m, c, ux, nearly, OG_R(0.1), 0, 1, 1, &t, &v), OG_OK);
    double dot = 0, nu = 0, nv = 0;
    for (int i = 0; i < 3; i++) {
        dot += (double)t.u[i] * (double)t.v[i];
        nu += (double)t.u[i] * (double)t.u[i];
        nv += (double)t.v[i] * (double)t.v[i];
    }
    assert_near(dot, 0, OG_TOL(1e-15, 1e-7));
    assert_near(nu, 1, OG_TOL(1e-15, 1e-6));
    assert_near(nv, 1, OG_TOL(1e-15, 1e-6));
}

static void test_joint_move_outside_the_joint_range_is_refused_at_start_or_end(void **state)
{
    (void)state;
    og_machine m = machine();
    const og_real l = m.leg_length_m;
    const og_real iso[3] = {l, l, l};
    const og_real low[3] = {OG_R(0.30), l, l};
    const og_real high[3] = {l, OG_R(0.98), l};
    og_traj t;
    og_violation v;
    assert_int_equal(og_traj_joint_init(&m, iso, low, OG_R(2.0), &t, &v), OG_EJOINTRANGE);
    assert_int_equal(v.constraint, OG_CONSTRAINT_JOINT_MIN);
    assert_int_equal(v.axis, 0);
    assert_near(v.value, 0.30, OG_TOL(1e-15, 1e-7));
    assert_near(v.t_s, 2.0, 0); /* the end */
    assert_int_equal(og_traj_joint_init(&m, high, iso, 0, &t, &v), OG_EJOINTRANGE);
    assert_int_equal(v.constraint, OG_CONSTRAINT_JOINT_MAX);
    assert_int_equal(v.axis, 1);
    assert_near(v.t_s, 0, 0); /* the start */
}

static void test_zero_length_moves_take_no_time_and_hold_their_point(void **state)
{
    (void)state;
    og_machine m = machine();
    const og_real p[3] = {OG_R(0.02), OG_R(-0.1), OG_R(0.05)};
    og_traj t;
    og_traj_sample s;
    assert_int_equal(og_traj_line_init(&m, p, p, 0, &t, NULL), OG_OK);
    assert_true(t.t_f_s == 0);
    assert_int_equal(og_traj_sample_at(&m, &t, OG_R(0.5), &s), OG_OK);
    for (int i = 0; i < 3; i++) {
        assert_true(s.p_m[i] == p[i] && s.pd_m_s[i] == 0 && s.qd_m_s[i] == 0);
    }
    og_real q[3];
    assert_int_equal(og_kin_mgi(&m, p, q), OG_OK);
    assert_int_equal(og_traj_joint_init(&m, q, q, 0, &t, NULL), OG_OK);
    assert_true(t.t_f_s == 0);
    assert_int_equal(og_traj_sample_at(&m, &t, 1, &s), OG_OK);
    for (int i = 0; i < 3; i++) {
        assert_near(s.p_m[i], p[i], OG_TOL(1e-12, 2e-6));
        assert_true(s.qd_m_s[i] == 0 && s.pdd_m_s2[i] == 0);
    }
}

/* ----- helices ----- */

/* A helix of radius 40 mm about (-0.05, -0.05, -0.1) m in a tilted plane, pitch helix_m over
 * sweep (angle0 0.3 rad), at its minimum time; must be legal. */
static og_traj tilted_helix(const og_machine *m, og_real sweep, og_real helix_m)
{
    const og_real c[3] = {OG_R(-0.05), OG_R(-0.05), OG_R(-0.1)};
    const og_real u[3] = {OG_R(0.6), OG_R(0.8), 0};
    const og_real v[3] = {OG_R(-0.48), OG_R(0.36), OG_R(0.8)};
    og_traj t;
    og_violation viol;
    int rc = og_traj_helix_init(m, c, u, v, OG_R(0.04), OG_R(0.3), sweep, helix_m, 0, &t, &viol);
    assert_int_equal(rc, OG_OK);
    return t;
}

static void test_helix_rates_match_finite_differences_of_p_and_q(void **state)
{
    (void)state;
    og_machine m = machine();
    og_traj t = tilted_helix(&m, OG_R(2.5) * (og_real)PI, OG_R(0.03));
    /* Central differences at h = 1e-5 t_f (double; 1e-3 t_f in float): O(h^2) truncation. */
    const double h = (double)t.t_f_s * OG_TOL(1e-5, 1e-3);
    const double tol = OG_TOL(1e-6, 3e-2);
    for (int k = 1; k < 20; k++) {
        og_traj_sample a, b, c;
        double ts = (double)t.t_f_s * k / 20;
        assert_int_equal(og_traj_sample_at(&m, &t, (og_real)(ts - h), &a), OG_OK);
        assert_int_equal(og_traj_sample_at(&m, &t, (og_real)ts, &b), OG_OK);
        assert_int_equal(og_traj_sample_at(&m, &t, (og_real)(ts + h), &c), OG_OK);
        for (int i = 0; i < 3; i++) {
            double pd = ((double)c.p_m[i] - (double)a.p_m[i]) / (2 * h);
            double pdd = ((double)c.pd_m_s[i] - (double)a.pd_m_s[i]) / (2 * h);
            double qd = ((double)c.q_m[i] - (double)a.q_m[i]) / (2 * h);
            double qdd = ((double)c.qd_m_s[i] - (double)a.qd_m_s[i]) / (2 * h);
            assert_rel(b.pd_m_s[i], pd, tol, tol);
            assert_rel(b.pdd_m_s2[i], pdd, tol, tol);
            assert_rel(b.qd_m_s[i], qd, tol, tol);
            assert_rel(b.qdd_m_s2[i], qdd, tol, tol);
        }
    }
    /* The axial displacement: the end is the start turned by the sweep plus helix_m n. */
    og_traj_sample s0, s1;
    assert_int_equal(og_traj_sample_at(&m, &t, 0, &s0), OG_OK);
    assert_int_equal(og_traj_sample_at(&m, &t, t.t_f_s, &s1), OG_OK);
    double ax0 = 0, ax1 = 0;
    for (int i = 0; i < 3; i++) {
        ax0 += ((double)s0.p_m[i] - (double)t.centre_m[i]) * (double)t.n[i];
        ax1 += ((double)s1.p_m[i] - (double)t.centre_m[i]) * (double)t.n[i];
    }
    assert_near(ax0, 0, OG_TOL(1e-15, 1e-7));
    assert_near(ax1, 0.03, OG_TOL(1e-15, 1e-7));
}

static void test_helix_of_zero_pitch_is_the_planar_arc(void **state)
{
    (void)state;
    og_machine m = machine();
    const og_real c[3] = {OG_R(-0.05), OG_R(-0.05), OG_R(-0.1)};
    const og_real u[3] = {OG_R(0.6), OG_R(0.8), 0};
    const og_real v[3] = {OG_R(-0.48), OG_R(0.36), OG_R(0.8)};
    og_traj arc, hel;
    assert_int_equal(og_traj_arc_init(&m, c, u, v, OG_R(0.04), OG_R(0.3), OG_R(2.0), 0, &arc, NULL),
                     OG_OK);
    hel = tilted_helix(&m, OG_R(2.0), 0);
    assert_true(arc.t_f_s == hel.t_f_s);
    for (int k = 0; k <= 50; k++) {
        og_traj_sample a, b;
        og_real ts = arc.t_f_s * (og_real)k / 50;
        assert_int_equal(og_traj_sample_at(&m, &arc, ts, &a), OG_OK);
        assert_int_equal(og_traj_sample_at(&m, &hel, ts, &b), OG_OK);
        assert_memory_equal(&a, &b, sizeof a);
    }
}

static void test_multi_turn_helix_keeps_its_peaks_within_the_limits(void **state)
{
    (void)state;
    og_machine m = machine();
    /* Three turns (6 pi), 60 mm up the axis, at the minimum time: the binding peak reaches its
     * limit, none passes it (dense sampling, as for the arcs). */
    og_traj t = tilted_helix(&m, OG_R(6.0) * (og_real)PI, OG_R(0.06));
    peaks pk = dense_peaks(&m, &t, N_DENSE);
    int axis, accel;
    double r = binding_ratio(&m, &pk, &axis, &accel);
    assert_true(r <= 1 + PEAK_SLACK);
    assert_true(r >= 1 - PEAK_REACH);
    /* And a helix whose axial travel leaves the cube is refused on the workspace. */
    og_violation v;
    const og_real c[3] = {0, 0, OG_R(0.1)};
    const og_real ux[3] = {1, 0, 0}, uy[3] = {0, 1, 0};
    assert_int_equal(og_traj_helix_init(&m, c, ux, uy, OG_R(0.02), 0, OG_R(6.0) * (og_real)PI,
                                        OG_R(0.1), 0, &t, &v),
                     OG_EWORKSPACE);
    assert_int_equal(v.constraint, OG_CONSTRAINT_WORKSPACE_MAX);
    assert_int_equal(v.axis, 2);
}

/* ----- box bounds against the dense pose checks ----- */

static double rnd(unsigned long *s)
{
    *s = *s * 6364136223846793005UL + 1442695040888963407UL;
    return (double)((*s >> 11) & ((1UL << 53) - 1)) / (double)(1UL << 53);
}

/* The dense reference (the check before the box bounds): og_kin_check_pose at
 * OG_TRAJ_CHECK_SAMPLES evenly spaced tau. */
static int dense_pose_check(const og_machine *m, const og_traj *t)
{
    og_traj w = *t;
    w.t_f_s = 1;
    for (int k = 0; k < OG_TRAJ_CHECK_SAMPLES; k++) {
        og_traj_sample s;
        og_real ts = (og_real)k / (og_real)(OG_TRAJ_CHECK_SAMPLES - 1);
        (void)og_traj_sample_at(m, &w, ts, &s); /* p is set even where q fails */
        int err = og_kin_check_pose(m, s.p_m, NULL);
        if (err != OG_OK) {
            return err;
        }
    }
    return OG_OK;
}

static void test_box_bounds_give_the_dense_verdict_on_segments_near_every_limit(void **state)
{
    (void)state;
    og_machine m = machine();
    /* Narrower joint range and transmission range than the cube's, so every limit binds
     * somewhere inside it. */
    for (int i = 0; i < 3; i++) {
        m.q_min_m[i] = OG_R(0.36);
        m.q_max_m[i] = OG_R(0.93);
    }
    m.transmission_min = OG_R(0.6);
    m.transmission_max = OG_R(1.7);
    unsigned long seed = 7;
    int n_ok = 0, n_bad = 0, n_proven = 0;
    for (int k = 0; k < 600; k++) {
        og_real a[3], b[3];
        for (int i = 0; i < 3; i++) {
            double lo = (double)m.workspace_min_m[i], hi = (double)m.workspace_max_m[i];
            a[i] = (og_real)(lo - 0.01 + (hi - lo + 0.02) * rnd(&seed));
            b[i] = (og_real)((double)a[i] + 0.02 * (rnd(&seed) - 0.5));
        }
        og_traj t;
        og_violation v;
        int rc;
        if (k % 2 == 0) {
            rc = og_traj_line_init(&m, a, b, 10, &t, &v);
            memset(&t, 0, sizeof t);
            t.kind = OG_TRAJ_LINE;
            for (int i = 0; i < 3; i++) {
                t.p0_m[i] = a[i];
                t.p1_m[i] = b[i];
            }
        } else {
            const og_real u[3] = {1, 0, 0}, w[3] = {0, OG_R(0.6), OG_R(0.8)};
            og_real sw = (og_real)(4 * (rnd(&seed) - 0.5));
            og_real r = (og_real)(0.002 + 0.02 * rnd(&seed));
            og_real h = (og_real)(0.01 * (rnd(&seed) - 0.5));
            rc = og_traj_helix_init(&m, a, u, w, r, 0, sw, h, 10, &t, &v);
            memset(&t, 0, sizeof t);
            t.kind = OG_TRAJ_ARC;
            t.radius_m = r;
            t.sweep_rad = sw;
            t.helix_m = h;
            for (int i = 0; i < 3; i++) {
                t.centre_m[i] = a[i];
                t.u[i] = u[i];
                t.v[i] = w[i];
            }
            t.n[0] = 0;
            t.n[1] = -w[2];
            t.n[2] = w[1];
        }
        int ref = dense_pose_check(&m, &t);
        if (ref != OG_OK) {
            assert_int_equal(rc, ref);
            n_bad++;
        } else {
            assert_int_equal(rc, OG_OK);
            n_ok++;
        }
        /* The rate bounds a proven path carries bound its dense-sampled rates. */
        og_traj tp;
        if (rc == OG_OK &&
            (k % 2 == 0 ? og_traj_line_init(&m, a, b, 10, &tp, NULL)
                        : og_traj_helix_init(&m, t.centre_m, t.u, t.v, t.radius_m, 0,
                                             t.sweep_rad, t.helix_m, 10, &tp, NULL)) == OG_OK &&
            tp.bounds.valid) {
            peaks pk = dense_peaks(&m, &tp, 2000);
            double tf = (double)tp.t_f_s;
            for (int i = 0; i < 3; i++) {
                assert_true(pk.qd[i] * tf <= (double)tp.bounds.qd_m[i] * (1 + PEAK_SLACK));
                assert_true(pk.qdd[i] * tf * tf <= (double)tp.bounds.qdd_m[i] * (1 + PEAK_SLACK));
            }
            assert_true(pk.pd * tf <= (double)tp.bounds.pd_m * (1 + PEAK_SLACK));
            n_proven++;
        }
    }
    print_message("box bounds vs dense: %d legal (%d proven by boxes), %d refused\n", n_ok,
                  n_proven, n_bad);
    assert_true(n_ok > 100 && n_bad > 100 && n_proven > 100);
}

static void test_given_durations_are_refused_exactly_below_the_searched_minimum_time(void **state)
{
    (void)state;
    og_machine m = machine();
    /* A long fast move across the cube: its minimum time is the joint limit's. */
    const og_real a[3] = {OG_R(-0.3), OG_R(-0.25), OG_R(-0.2)};
    const og_real b[3] = {OG_R(0.17), OG_R(0.1), OG_R(0.15)};
    og_traj t;
    og_violation v;
    og_real t_joint;
    assert_int_equal(og_traj_line_init(&m, a, b, 0, &t, NULL), OG_OK);
    og_real t_min = t.t_f_s;
    assert_int_equal(og_traj_line_init(&m, a, b, t_min, &t, NULL), OG_OK);
    int rc = og_traj_line_init(&m, a, b, t_min * (1 - OG_TOL(1e-7, 1e-4)), &t, &v);
    assert_true(rc == OG_EJOINTSPEED || rc == OG_EJOINTACCEL);
    /* The planner's form finds the same minimum time above its floor, the floor above it. */
    assert_int_equal(og_traj_line_plan(&m, a, b, t_min / 2, &t, &t_joint, NULL), OG_OK);
    assert_true(t_joint == t_min && t.t_f_s == t_min);
    assert_int_equal(og_traj_line_plan(&m, a, b, 2 * t_min, &t, &t_joint, NULL), OG_OK);
    assert_true(t.t_f_s == 2 * t_min && t_joint >= t_min && t_joint < 2 * t_min);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_quintic_boundary_conditions_are_zero_velocity_and_acceleration),
        cmocka_unit_test(test_quintic_is_symmetric_about_half),
        cmocka_unit_test(test_quintic_derivatives_match_central_finite_differences),
        cmocka_unit_test(test_quintic_peak_speed_is_15_over_8_at_half),
        cmocka_unit_test(
            test_quintic_peak_acceleration_is_10_over_sqrt3_at_half_minus_sqrt3_over_6),
        cmocka_unit_test(test_joint_move_peaks_are_15d_over_8tf_and_10d_over_sqrt3_tf2),
        cmocka_unit_test(test_long_joint_move_is_timed_by_the_speed_limit),
        cmocka_unit_test(test_short_joint_move_is_timed_by_the_acceleration_limit),
        cmocka_unit_test(test_joint_move_at_the_crossover_reaches_both_limits),
        cmocka_unit_test(test_min_time_is_coordinated_on_the_slowest_joint_and_zero_for_no_move),
        cmocka_unit_test(test_line_derivatives_match_finite_differences_in_time),
        cmocka_unit_test(test_arc_derivatives_match_finite_differences_in_time),
        cmocka_unit_test(test_joint_move_derivatives_match_finite_differences_in_time),
        cmocka_unit_test(
            test_cartesian_min_time_line_peaks_never_exceed_limits_and_binding_one_reaches_it),
        cmocka_unit_test(
            test_cartesian_min_time_arc_peaks_never_exceed_limits_and_binding_one_reaches_it),
        cmocka_unit_test(test_cartesian_min_time_is_accepted_and_just_below_it_is_refused),
        cmocka_unit_test(
            test_thesis_circle_defaults_are_the_cube_centre_r015_three_quarters_in_1_5s),
        cmocka_unit_test(
            test_thesis_circle_runs_from_angle_0_to_3pi_over_2_at_constant_radius_and_z),
        cmocka_unit_test(test_thesis_circle_holds_its_end_after_t_f_and_its_start_before_0),
        cmocka_unit_test(test_line_leaving_the_cube_is_refused_with_axis_and_time_of_the_crossing),
        cmocka_unit_test(
            test_joint_move_too_fast_is_refused_naming_speed_or_acceleration_and_axis),
        cmocka_unit_test(test_cartesian_move_too_fast_is_refused_naming_the_binding_joint),
        cmocka_unit_test(test_negative_or_non_finite_time_or_point_is_invalid),
        cmocka_unit_test(
            test_arc_with_non_orthogonal_or_zero_vectors_or_no_radius_or_sweep_is_invalid),
        cmocka_unit_test(test_joint_move_outside_the_joint_range_is_refused_at_start_or_end),
        cmocka_unit_test(test_zero_length_moves_take_no_time_and_hold_their_point),
        cmocka_unit_test(test_helix_rates_match_finite_differences_of_p_and_q),
        cmocka_unit_test(test_helix_of_zero_pitch_is_the_planar_arc),
        cmocka_unit_test(test_multi_turn_helix_keeps_its_peaks_within_the_limits),
        cmocka_unit_test(test_box_bounds_give_the_dense_verdict_on_segments_near_every_limit),
        cmocka_unit_test(test_given_durations_are_refused_exactly_below_the_searched_minimum_time),
    };
    return cmocka_run_group_tests_name("trajectory", tests, NULL, NULL);
}
