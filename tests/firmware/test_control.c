/* test_control.c - tests of firmware/control.c: gains, the computed-torque law, closed loops
 * against the core's own direct dynamics (RK4 inside the test, force held over each 1 ms servo
 * period), saturation with anti-windup, and the latched safe stop. */
#include "og_test.h"

#include <math.h>

#include "firmware/control.h"
#include "firmware/dynamics.h"
#include "firmware/kinematics.h"

#define DT OG_R(1e-3)  /* servo period */
#define SUBSTEPS 10    /* RK4 sub-steps of the plant per period */
#define OMEGA OG_R(50) /* triple-pole bandwidth */

/* Plant state in double, q (m) then qd (m/s), so that the float build's plant still moves by
 * steps far below the float resolution of q; q and qd are what the controller measures. */
typedef struct plant {
    double x[6];
    og_real q[3];
    og_real qd[3];
} plant;

static void plant_measure(plant *pl)
{
    for (int i = 0; i < 3; i++) {
        pl->q[i] = (og_real)pl->x[i];
        pl->qd[i] = (og_real)pl->x[3 + i];
    }
}

/* Advance the plant by one servo period under the constant force f (RK4 sub-steps). */
static void plant_advance(const og_machine *m, plant *pl, const og_real f[3])
{
    og_test_plant_advance(m, pl->x, f, (double)DT, SUBSTEPS);
    plant_measure(pl);
}

/* Default machine whose plant equals the model exactly: no Coulomb friction (the controller
 * compensates it with the desired velocity, the plant would apply it with the actual one). */
static void model_machine(og_machine *m)
{
    og_machine_defaults(m);
    for (int i = 0; i < 3; i++) {
        m->coulomb_n[i] = 0;
    }
}

static void joints_of(const og_machine *m, og_real px, og_real py, og_real pz, og_real q[3])
{
    const og_real p[3] = {px, py, pz};
    assert_int_equal(og_kin_mgi(m, p, q), OG_OK);
}

static void plant_at_rest(plant *pl, const og_real q[3])
{
    for (int i = 0; i < 3; i++) {
        pl->x[i] = (double)q[i];
        pl->x[3 + i] = 0;
    }
    plant_measure(pl);
}

/* The safe-stop force the controller must output, computed here from the hold law. */
static void expected_hold(const og_machine *m, const og_ctl_params *p, const og_real hold[3],
                          const og_real q[3], const og_real qd[3], og_real f[3])
{
    og_dyn_terms t;
    og_real w[3];
    const og_real wh = p->hold_omega_rad_s;
    assert_int_equal(og_dyn_terms_eval(m, q, qd, &t), OG_OK);
    for (int i = 0; i < 3; i++) {
        w[i] = wh * wh * (hold[i] - q[i]) - OG_R(2.0) * wh * qd[i];
    }
    for (int r = 0; r < 3; r++) {
        og_real raw = t.a[r][0] * w[0] + t.a[r][1] * w[1] + t.a[r][2] * w[2] + t.coriolis_n[r] +
                      t.gravity_n[r];
        f[r] = og_fmax(-p->force_limit_n[r], og_fmin(p->force_limit_n[r], raw));
    }
}

static void gravity_at(const og_machine *m, const og_real q[3], og_real g[3])
{
    const og_real zero[3] = {0, 0, 0};
    og_dyn_terms t;
    assert_int_equal(og_dyn_terms_eval(m, q, zero, &t), OG_OK);
    for (int i = 0; i < 3; i++) {
        g[i] = t.gravity_n[i];
    }
}

/* a. Triple pole at -50 rad/s: K_v = 150, K_p = 7500, K_i = 125000 exactly (both builds: the
 * values are exact in float); drive limit 4500 N per axis; hold bandwidth 25 rad/s. */
static void test_gains_from_omega_place_a_triple_pole(void **state)
{
    (void)state;
    og_machine m;
    og_ctl_params p;
    og_machine_defaults(&m);
    og_ctl_params_from_omega(&m, OMEGA, OG_R(0.1), &p);
    assert_true(p.kv_s == OG_R(150.0));
    assert_true(p.kp_s2 == OG_R(7500.0));
    assert_true(p.ki_s3 == OG_R(125000.0));
    for (int i = 0; i < 3; i++) {
        assert_true(p.force_limit_n[i] == OG_R(4500.0));
    }
    assert_true(p.sat_budget_s == OG_R(0.1));
    assert_true(p.hold_omega_rad_s == OG_R(25.0));
}

/* The force is A w + H + Fv qd + Fs tanh(qd_ff / scale) with w = qdd_ff + the PID on the
 * reference (q_d, qd_d) and the integral e dt after the first step: the feedforward (qd_ff,
 * qdd_ff, the lead sample) is independent of the reference, and Coulomb follows its velocity
 * even against the measured one and the reference's. 200 random states, relative 1e-12 (float
 * 1e-5) of max(|force|, 1 N). */
static void test_force_is_computed_torque_with_the_feedforward_and_its_coulomb(void **state)
{
    (void)state;
    og_machine m;
    og_ctl_params p;
    og_rng r;
    og_machine_defaults(&m);
    og_ctl_params_from_omega(&m, OMEGA, 0, &p);
    for (int i = 0; i < 3; i++) {
        p.force_limit_n[i] = OG_R(1e9);
    }
    og_rng_seed(&r, 21);

    for (int n = 0; n < 200; n++) {
        og_real pose[3], q[3], qd[3], qd_d[3], qd_ff[3], qdd_ff[3], q_d[3];
        og_ctl_state s;
        og_ctl_output out;
        og_dyn_terms t;
        og_test_random_pose(&r, &m, 0.01, pose);
        assert_int_equal(og_kin_mgi(&m, pose, q), OG_OK);
        for (int i = 0; i < 3; i++) {
            q_d[i] = q[i] + (og_real)og_rng_uniform(&r, -1e-3, 1e-3);
            qd[i] = (og_real)og_rng_uniform(&r, -0.5, 0.5);
            qd_d[i] = qd[i] + (og_real)og_rng_uniform(&r, -0.01, 0.01);
            qd_ff[i] = -qd[i] + (og_real)og_rng_uniform(&r, -0.01, 0.01);
            qdd_ff[i] = (og_real)og_rng_uniform(&r, -10.0, 10.0);
        }
        og_ctl_init(&s);
        assert_int_equal(og_ctl_step(&m, &p, &s, q_d, qd_d, qd_ff, qdd_ff, q, qd, DT, &out), OG_OK);
        assert_int_equal(og_dyn_terms_eval(&m, q, qd, &t), OG_OK);
        /* The measured pose it reports is the MGD of q. */
        assert_true(out.pose_ok);
        for (int i = 0; i < 3; i++) {
            assert_near(out.p_m[i], t.p_m[i], 0);
        }

        double w[3], f[3], scale = 1.0;
        for (int i = 0; i < 3; i++) {
            double e = (double)q_d[i] - (double)q[i];
            assert_near(s.integral_m_s[i], e * (double)DT, OG_TOL(1e-18, 1e-10));
            assert_near(out.error_m[i], e, OG_TOL(1e-15, 1e-7));
            w[i] = (double)qdd_ff[i] + 7500.0 * e + 150.0 * ((double)qd_d[i] - (double)qd[i]) +
                   125000.0 * e * (double)DT;
        }
        for (int i = 0; i < 3; i++) {
            f[i] = (double)t.a[i][0] * w[0] + (double)t.a[i][1] * w[1] + (double)t.a[i][2] * w[2] +
                   (double)t.coriolis_n[i] + (double)t.gravity_n[i] + 40.0 * (double)qd[i] +
                   30.0 * tanh((double)qd_ff[i] / (double)m.coulomb_smooth_m_s);
            scale = fmax(scale, fabs(f[i]));
        }
        for (int i = 0; i < 3; i++) {
            assert_near(out.force_raw_n[i], f[i], OG_TOL(1e-12, 1e-5) * scale);
            assert_true(out.force_n[i] == out.force_raw_n[i]);
            assert_false(out.saturated[i]);
        }
    }
}

/* Steps of the law on axis x with error e_m (others on target), moving (qd_d = 0.1 m/s) or at
 * rest (every desired derivative exactly zero, as a plan's rest samples). Returns the error the
 * law saw (e_m rounded at q's magnitude in the float build). */
static double steps_x(const og_machine *m, const og_ctl_params *p, og_ctl_state *s, int n,
                      bool moving, og_real e_m)
{
    og_real q[3], q_d[3], v[3] = {0, 0, 0}, zero[3] = {0, 0, 0};
    og_ctl_output out;
    joints_of(m, 0, 0, 0, q);
    for (int i = 0; i < 3; i++) {
        q_d[i] = q[i];
    }
    q_d[0] += e_m;
    v[0] = moving ? OG_R(0.1) : OG_R(0.0);
    for (int k = 0; k < n; k++) {
        assert_int_equal(og_ctl_step(m, p, s, q_d, v, v, zero, q, zero, DT, &out), OG_OK);
    }
    return (double)(q_d[0] - q[0]);
}

/* The integral across rests: the first motion runs on the integral it finds; when a motion
 * ends the integral is kept, the rest winds it further (here a constant 10 um error for 0.5 s),
 * and the next motion starts from the kept value (plus its own first step); the y and z axes,
 * which never moved, keep theirs. With restore_integral off, or after og_ctl_reset, the wound
 * integral stays. Exact arithmetic of e dt sums: 1e-15 (float 1e-9) m s. */
static void test_an_axis_starting_again_takes_back_the_integral_its_motion_ended_with(void **state)
{
    (void)state;
    og_machine m;
    og_ctl_params p;
    og_ctl_state s;
    og_machine_defaults(&m);
    og_ctl_params_from_omega(&m, OMEGA, 0, &p);
    const double tol = OG_TOL(1e-15, 1e-9);
    double e_move = 2e-6, e_rest = 1e-5;

    for (int variant = 0; variant < 3; variant++) {
        p.restore_integral = variant != 1;
        og_ctl_init(&s);
        e_rest = steps_x(&m, &p, &s, 100, false, (og_real)1e-5); /* held before the motion */
        const double before = (double)s.integral_m_s[0];
        e_move = steps_x(&m, &p, &s, 1, true, (og_real)2e-6);
        /* The first motion: no motion ended before it, nothing restored. */
        assert_near(s.integral_m_s[0], before + e_move * (double)DT, tol);
        steps_x(&m, &p, &s, 199, true, (og_real)2e-6);
        const double at_end = (double)s.integral_m_s[0] + e_rest * (double)DT;
        steps_x(&m, &p, &s, 500, false, (og_real)1e-5); /* the motion ended: at rest */
        assert_near(s.integral_m_s[0], at_end + 499 * e_rest * (double)DT, tol);
        const double wound = (double)s.integral_m_s[0];
        if (variant == 2) {
            og_ctl_reset(&s);
            steps_x(&m, &p, &s, 1, false, (og_real)1e-5);
        }
        const double base = (double)s.integral_m_s[0];
        steps_x(&m, &p, &s, 1, true, (og_real)2e-6);
        if (variant == 0) {
            assert_near(s.integral_m_s[0], at_end + e_move * (double)DT, tol);
            assert_int_equal((int)s.restores, 1);
        } else {
            assert_near(s.integral_m_s[0], base + e_move * (double)DT, tol);
            assert_int_equal((int)s.restores, 0);
            assert_true(variant == 2 || fabs(base - wound) <= tol);
        }
        assert_near(s.integral_m_s[1], 0, tol);
        assert_near(s.integral_m_s[2], 0, tol);
    }
}

/* e(t) = e0 (1 + w t - w^2 t^2) exp(-w t): the triple-pole response from e(0) = e0 at rest
 * (e'(0) = 0, e''(0) = -K_p e0, integral 0). */
static double triple_pole_error(double e0, double t)
{
    double wt = (double)OMEGA * t;
    return e0 * (1.0 + wt - wt * wt) * exp(-wt);
}

/* b. Plant = model, a constant desired pose and a start 1 mm off (0.5 mm on z), at rest: the
 * error follows the continuous triple-pole response within 4 % of e0 + 1e-9 m (float + 2e-7 m,
 * the rounding of q) at every servo step, never saturates, and is below 1e-8 m (float 5e-7 m)
 * after 0.4 s. The margin is the 1 kHz sampling (omega dt = 0.05, force held over the period):
 * a scalar model of the sampled loop deviates by 2.6 % of e0 and ends at 2.2e-9 m. */
static void test_error_decays_within_triple_pole_envelope(void **state)
{
    (void)state;
    og_machine m;
    og_ctl_params p;
    og_ctl_state s;
    og_ctl_output out;
    plant pl;
    model_machine(&m);
    og_ctl_params_from_omega(&m, OMEGA, OG_R(0.05), &p);
    og_ctl_init(&s);

    og_real q_d[3], q0[3];
    const og_real zero[3] = {0, 0, 0};
    const double e0[3] = {1e-3, -1e-3, 0.5e-3};
    joints_of(&m, OG_R(0.02), OG_R(-0.03), OG_R(0.01), q_d);
    for (int i = 0; i < 3; i++) {
        q0[i] = q_d[i] - (og_real)e0[i];
    }
    plant_at_rest(&pl, q0);

    double worst = 0;
    for (int k = 0; k <= 400; k++) {
        double t = (double)k * (double)DT;
        assert_int_equal(og_ctl_step(&m, &p, &s, q_d, zero, zero, zero, pl.q, pl.qd, DT, &out),
                         OG_OK);
        for (int i = 0; i < 3; i++) {
            assert_false(out.saturated[i]);
            double e = (double)q_d[i] - (double)pl.x[i];
            double dev = fabs(e - triple_pole_error(e0[i], t));
            worst = fmax(worst, dev / fabs(e0[i]));
            assert_true(dev <= 0.04 * fabs(e0[i]) + OG_TOL(1e-9, 2e-7));
            if (k == 400) {
                assert_true(fabs(e) < OG_TOL(1e-8, 5e-7));
            }
        }
        plant_advance(&m, &pl, out.force_n);
    }
    print_message("largest deviation from the triple-pole response: %.3g of e0\n", worst);
}

/* Quintic r(tau) and its first two derivatives. */
static void quintic(double tau, double r[3])
{
    if (tau <= 0) {
        tau = 0;
    }
    if (tau >= 1) {
        tau = 1;
    }
    double t2 = tau * tau, t3 = t2 * tau;
    r[0] = t3 * (10.0 - 15.0 * tau + 6.0 * t2);
    r[1] = 30.0 * t2 * (1.0 - 2.0 * tau + t2);
    r[2] = 60.0 * tau * (1.0 - 3.0 * tau + 2.0 * t2);
}

/* Track a joint-space quintic from q0 to q1 in t_f on machine m, plant m_plant; returns the
 * largest |e| over the move and 0.3 s after it. */
static double track_quintic(const og_machine *m, const og_machine *m_plant, const og_real q0[3],
                            const og_real q1[3], double t_f)
{
    og_ctl_params p;
    og_ctl_state s;
    og_ctl_output out;
    plant pl;
    og_ctl_params_from_omega(m, OMEGA, OG_R(0.05), &p);
    og_ctl_init(&s);
    plant_at_rest(&pl, q0);

    double worst = 0;
    int n = (int)((t_f + 0.3) / (double)DT);
    for (int k = 0; k <= n; k++) {
        double r[3];
        og_real q_d[3], qd_d[3], qdd_d[3];
        quintic((double)k * (double)DT / t_f, r);
        for (int i = 0; i < 3; i++) {
            double d = (double)q1[i] - (double)q0[i];
            q_d[i] = (og_real)((double)q0[i] + d * r[0]);
            qd_d[i] = (og_real)(d * r[1] / t_f);
            qdd_d[i] = (og_real)(d * r[2] / (t_f * t_f));
        }
        assert_int_equal(og_kin_check_joints(m, q_d, NULL), OG_OK);
        assert_int_equal(og_ctl_step(m, &p, &s, q_d, qd_d, qd_d, qdd_d, pl.q, pl.qd, DT, &out),
                         OG_OK);
        for (int i = 0; i < 3; i++) {
            assert_false(out.saturated[i]);
            worst = fmax(worst, fabs((double)out.error_m[i]));
        }
        plant_advance(m_plant, &pl, out.force_n);
    }
    return worst;
}

/* Joint ends of the tracking move: across the workspace, about 0.2 m per joint in 1 s. */
static void tracking_move(const og_machine *m, og_real q0[3], og_real q1[3])
{
    joints_of(m, OG_R(-0.12), OG_R(0.08), OG_R(-0.1), q0);
    joints_of(m, OG_R(0.1), OG_R(-0.15), OG_R(0.1), q1);
}

/* c. Plant = model, joint quintic of ~0.2 m in 1 s (peak 0.4 m/s, 1.2 m/s^2): the error stays
 * below 2 um (both builds; measured 0.65 um) during and after the move. */
static void test_quintic_move_is_tracked_within_microns(void **state)
{
    (void)state;
    og_machine m;
    og_real q0[3], q1[3];
    model_machine(&m);
    tracking_move(&m, q0, q1);
    double worst = track_quintic(&m, &m, q0, q1, 1.0);
    print_message("largest tracking error: %.3g m\n", worst);
    assert_true(worst < 2e-6);
}

/* c'. Same move, the plant with Coulomb friction (30 N, tanh law on its actual velocity), the
 * controller compensating with the desired velocity: error below 3 um (both builds; measured
 * 0.95 um). */
static void test_quintic_move_with_coulomb_is_tracked_within_3_microns(void **state)
{
    (void)state;
    og_machine m;
    og_real q0[3], q1[3];
    og_machine_defaults(&m);
    tracking_move(&m, q0, q1);
    double worst = track_quintic(&m, &m, q0, q1, 1.0);
    print_message("largest tracking error with Coulomb friction: %.3g m\n", worst);
    assert_true(worst < 3e-6);
}

/* Result of a step response run. */
typedef struct step_run {
    int saturated_steps;   /* steps with any axis saturated */
    double overshoot_m;    /* largest excursion past the target on x */
    double max_integral;   /* largest |integral| on x */
    double integral_desat; /* integral on x at the first unsaturated step after saturation */
    double plain_desat;    /* plain sum of e dt on x at that step */
    double final_error_m;  /* largest |e| at the end */
} step_run;

/* Step of step_m on x with the force limit lowered to 800 N, 1.5 s. plain_integral makes the
 * test overwrite the controller's integral with the plain sum of e dt after every step, i.e. a
 * PID without anti-windup, for comparison. Checks the clamping at every step. */
static step_run step_response(og_real step_m, bool plain_integral)
{
    og_machine m;
    og_ctl_params p;
    og_ctl_state s;
    og_ctl_output out;
    plant pl;
    step_run res = {0, 0, 0, 0, 0, 0};
    model_machine(&m);
    og_ctl_params_from_omega(&m, OMEGA, 0, &p);
    for (int i = 0; i < 3; i++) {
        p.force_limit_n[i] = OG_R(800.0);
    }
    og_ctl_init(&s);

    og_real q0[3], q_d[3];
    const og_real zero[3] = {0, 0, 0};
    joints_of(&m, OG_R(-0.05), OG_R(0.0), OG_R(0.0), q0);
    for (int i = 0; i < 3; i++) {
        q_d[i] = q0[i];
    }
    q_d[0] += step_m;
    plant_at_rest(&pl, q0);

    double plain = 0;
    bool desat = false;
    for (int k = 0; k < 1500; k++) {
        assert_int_equal(og_ctl_step(&m, &p, &s, q_d, zero, zero, zero, pl.q, pl.qd, DT, &out),
                         OG_OK);
        plain += (double)out.error_m[0] * (double)DT;
        if (plain_integral) {
            s.integral_m_s[0] = (og_real)plain;
        }
        bool any = false;
        for (int i = 0; i < 3; i++) {
            assert_true(og_fabs(out.force_n[i]) <= p.force_limit_n[i]);
            if (out.saturated[i]) {
                any = true;
                assert_true(out.force_n[i] == og_copysign(p.force_limit_n[i], out.force_raw_n[i]));
            } else {
                assert_true(out.force_n[i] == out.force_raw_n[i]);
            }
        }
        if (!any && res.saturated_steps > 0 && !desat) {
            desat = true;
            res.integral_desat = (double)s.integral_m_s[0];
            res.plain_desat = plain;
        }
        res.saturated_steps += any;
        res.overshoot_m = fmax(res.overshoot_m, -(double)out.error_m[0]);
        res.max_integral = fmax(res.max_integral, fabs((double)s.integral_m_s[0]));
        plant_advance(&m, &pl, out.force_n);
    }
    for (int i = 0; i < 3; i++) {
        res.final_error_m = fmax(res.final_error_m, fabs((double)q_d[i] - (double)pl.x[i]));
    }
    return res;
}

/* d. 50 mm step, 800 N limit (about 19 m/s^2 on x): saturates for over 50 ms with the output
 * exactly +-limit whenever saturated; when it first desaturates the integral is below 5 % of
 * the plain sum of e dt over the same motion; the overshoot, mostly that of the saturated PD
 * part, stays below 15 mm (a scalar model of the loop gives 11.4 mm, 9.5 mm without any
 * integral, 565 mm and unstable with a plain integral); the error is below 1 um (float 2 um)
 * after 1.5 s. */
static void test_saturated_step_clamps_force_and_integrator_does_not_wind_up(void **state)
{
    (void)state;
    step_run aw = step_response(OG_R(0.05), false);
    print_message("50 mm step: %d saturated steps, overshoot %.3g m, integral at desaturation "
                  "%.3g m s (plain %.3g m s), final error %.3g m\n",
                  aw.saturated_steps, aw.overshoot_m, aw.integral_desat, aw.plain_desat,
                  aw.final_error_m);
    assert_true(aw.saturated_steps > 50);
    assert_true(aw.plain_desat > 1e-3);
    assert_true(fabs(aw.integral_desat) < 0.05 * aw.plain_desat);
    assert_true(aw.overshoot_m < 15e-3);
    assert_true(aw.final_error_m < OG_TOL(1e-6, 2e-6));
}

/* d'. 20 mm step (a plain integral stays inside the workspace): with anti-windup the overshoot
 * is below 4 mm and below half that of the same loop with a plain integral, whose integral
 * peaks over twice as high; both converge below 1 um (float 2 um) in 1.5 s. */
static void test_anti_windup_overshoots_less_than_plain_integral(void **state)
{
    (void)state;
    step_run aw = step_response(OG_R(0.02), false);
    step_run plain = step_response(OG_R(0.02), true);
    print_message("20 mm step, anti-windup: overshoot %.3g m, max integral %.3g m s\n",
                  aw.overshoot_m, aw.max_integral);
    print_message("20 mm step, plain integral: overshoot %.3g m, max integral %.3g m s\n",
                  plain.overshoot_m, plain.max_integral);
    assert_true(aw.saturated_steps > 10);
    assert_true(aw.overshoot_m < 4e-3);
    assert_true(aw.overshoot_m < 0.5 * plain.overshoot_m);
    assert_true(plain.max_integral > 2.0 * aw.max_integral);
    assert_true(aw.final_error_m < OG_TOL(1e-6, 2e-6));
    assert_true(plain.final_error_m < OG_TOL(1e-6, 2e-6));
}

/* Conditional integration rule at single steps: an axis saturated with its error pushing into
 * the limit keeps its integral; saturated with the error the other way it integrates; the
 * saturation time grows while saturated and resets on the first unsaturated step. */
static void test_integrator_freezes_only_when_error_drives_into_saturation(void **state)
{
    (void)state;
    og_machine m;
    og_ctl_params p;
    og_ctl_state s;
    og_ctl_output out;
    model_machine(&m);
    og_ctl_params_from_omega(&m, OMEGA, 0, &p);
    og_ctl_init(&s);

    og_real q[3], q_d[3], qdd_d[3] = {0, 0, 0};
    const og_real zero[3] = {0, 0, 0};
    joints_of(&m, 0, 0, 0, q);

    /* x: 50 mm error, force far above 4500 N in the error's direction: frozen. y, z integrate. */
    for (int i = 0; i < 3; i++) {
        q_d[i] = q[i] + OG_R(1e-4);
    }
    q_d[0] = q[0] + OG_R(0.05);
    assert_int_equal(og_ctl_step(&m, &p, &s, q_d, zero, zero, qdd_d, q, zero, DT, &out), OG_OK);
    assert_true(out.saturated[0] && out.force_n[0] == p.force_limit_n[0]);
    assert_false(out.saturated[1] || out.saturated[2]);
    assert_true(s.integral_m_s[0] == 0);
    assert_near(s.integral_m_s[1], (q_d[1] - q[1]) * DT, OG_TOL(1e-18, 1e-12));
    assert_near(s.sat_time_s, 1e-3, OG_TOL(1e-18, 1e-9));

    /* The raw force is that of the kept integral (A w + gravity at rest), relative 1e-12
     * (float 1e-5). */
    og_dyn_terms t;
    og_real w[3];
    assert_int_equal(og_dyn_terms_eval(&m, q, zero, &t), OG_OK);
    for (int i = 0; i < 3; i++) {
        w[i] = p.kp_s2 * (q_d[i] - q[i]) + p.ki_s3 * s.integral_m_s[i];
    }
    for (int i = 0; i < 3; i++) {
        og_real raw = t.a[i][0] * w[0] + t.a[i][1] * w[1] + t.a[i][2] * w[2] + t.gravity_n[i];
        assert_rel(out.force_raw_n[i], raw, OG_TOL(1e-12, 1e-5), 1.0);
    }

    /* x: error -1 mm but feedforward 1000 m/s^2 keeps it saturated positive: it integrates. */
    q_d[0] = q[0] - OG_R(1e-3);
    qdd_d[0] = OG_R(1000.0);
    assert_int_equal(og_ctl_step(&m, &p, &s, q_d, zero, zero, qdd_d, q, zero, DT, &out), OG_OK);
    assert_true(out.saturated[0] && out.force_n[0] == p.force_limit_n[0]);
    assert_near(s.integral_m_s[0], (q_d[0] - q[0]) * DT, OG_TOL(1e-18, 1e-12));
    assert_near(s.sat_time_s, 2e-3, OG_TOL(1e-18, 1e-9));

    /* Same pushing the other way: -1000 m/s^2 with error -1 mm, saturated negative: frozen. */
    qdd_d[0] = OG_R(-1000.0);
    assert_int_equal(og_ctl_step(&m, &p, &s, q_d, zero, zero, qdd_d, q, zero, DT, &out), OG_OK);
    assert_true(out.saturated[0] && out.force_n[0] == -p.force_limit_n[0]);
    assert_near(s.integral_m_s[0], (q_d[0] - q[0]) * DT, OG_TOL(1e-18, 1e-12));

    /* Unsaturated: integrates, saturation time back to 0. */
    qdd_d[0] = 0;
    assert_int_equal(og_ctl_step(&m, &p, &s, q_d, zero, zero, qdd_d, q, zero, DT, &out), OG_OK);
    assert_false(out.saturated[0] || out.saturated[1] || out.saturated[2]);
    assert_near(s.integral_m_s[0], OG_R(2.0) * (q_d[0] - q[0]) * DT, OG_TOL(1e-18, 1e-12));
    assert_true(s.sat_time_s == 0);
    assert_true(s.steps == 4);
}

/* e. 50 mm step, 800 N limit, 20 ms budget: the fault OG_EFORCE latches on the step where the
 * saturation time passes 20 ms (steps 20 to 22); from then every step returns OG_EFAULT with the
 * hold law output (relative 1e-12, float 1e-5, of the limit), the machine comes to rest at the
 * held pose within 1 s (1 um, float 5 um; 10 um/s, float 50 um/s), at rest there the output is
 * the gravity force (z carries ~422 N), and og_ctl_reset clears it all. */
static void test_saturation_beyond_budget_latches_force_fault_and_holds(void **state)
{
    (void)state;
    og_machine m;
    og_ctl_params p;
    og_ctl_state s;
    og_ctl_output out;
    plant pl;
    model_machine(&m);
    og_ctl_params_from_omega(&m, OMEGA, OG_R(0.02), &p);
    for (int i = 0; i < 3; i++) {
        p.force_limit_n[i] = OG_R(800.0);
    }
    og_ctl_init(&s);

    og_real q0[3], q_d[3], f[3], hold[3];
    const og_real zero[3] = {0, 0, 0};
    joints_of(&m, OG_R(-0.05), OG_R(0.0), OG_R(0.0), q0);
    for (int i = 0; i < 3; i++) {
        q_d[i] = q0[i];
    }
    q_d[0] += OG_R(0.05);
    plant_at_rest(&pl, q0);

    int rc = OG_OK, k = 0;
    for (; k < 100 && rc == OG_OK; k++) {
        og_real q_meas[3] = {pl.q[0], pl.q[1], pl.q[2]};
        rc = og_ctl_step(&m, &p, &s, q_d, zero, zero, zero, pl.q, pl.qd, DT, &out);
        if (rc != OG_OK) {
            for (int i = 0; i < 3; i++) {
                hold[i] = q_meas[i];
            }
        }
        plant_advance(&m, &pl, out.force_n);
    }
    assert_int_equal(rc, OG_EFAULT);
    assert_true(k >= 20 && k <= 22);
    assert_true(s.faulted);
    assert_int_equal(s.fault_code, OG_EFORCE);
    assert_true(s.sat_time_s > p.sat_budget_s);
    for (int i = 0; i < 3; i++) {
        assert_true(s.hold_q_m[i] == hold[i]);
    }

    /* Latched: the hold law at every step, whatever is desired. */
    for (int n = 0; n < 1000; n++) {
        assert_int_equal(og_ctl_step(&m, &p, &s, q_d, zero, zero, zero, pl.q, pl.qd, DT, &out),
                         OG_EFAULT);
        expected_hold(&m, &p, hold, pl.q, pl.qd, f);
        for (int i = 0; i < 3; i++) {
            assert_near(out.force_n[i], f[i], OG_TOL(1e-12, 1e-5) * 800.0);
        }
        plant_advance(&m, &pl, out.force_n);
    }
    for (int i = 0; i < 3; i++) {
        assert_near(pl.x[i], hold[i], OG_TOL(1e-6, 5e-6));
        assert_near(pl.x[3 + i], 0.0, OG_TOL(1e-5, 5e-5));
    }
    assert_int_equal(s.fault_code, OG_EFORCE);

    /* At rest at the held pose: exactly the gravity force. */
    og_real g[3];
    gravity_at(&m, hold, g);
    assert_int_equal(og_ctl_step(&m, &p, &s, q_d, zero, zero, zero, hold, zero, DT, &out),
                     OG_EFAULT);
    for (int i = 0; i < 3; i++) {
        assert_near(out.force_n[i], g[i], OG_TOL(1e-9, 1e-3));
    }
    assert_true(out.force_n[2] > OG_R(400.0));

    og_ctl_reset(&s);
    assert_false(s.faulted);
    assert_int_equal(s.fault_code, OG_OK);
    assert_true(s.sat_time_s == 0);
    for (int i = 0; i < 3; i++) {
        assert_true(s.integral_m_s[i] == 0);
    }
    assert_int_equal(og_ctl_step(&m, &p, &s, hold, zero, zero, zero, hold, zero, DT, &out), OG_OK);
}

/* f. NaN in the measured q after good steps: OG_EFAULT with fault_code OG_EINVAL, a finite
 * output equal to the gravity force at the last good q (1e-9 N, float 1e-3 N), held there;
 * the next step with a good q gives the hold law. Without any good q ever, gravity at the
 * isotropic pose. */
static void test_nan_measured_q_latches_invalid_and_holds_gravity(void **state)
{
    (void)state;
    og_machine m;
    og_ctl_params p;
    og_ctl_state s;
    og_ctl_output out;
    og_machine_defaults(&m);
    og_ctl_params_from_omega(&m, OMEGA, OG_R(0.05), &p);
    og_ctl_init(&s);

    og_real q[3], g[3], f[3];
    const og_real zero[3] = {0, 0, 0};
    joints_of(&m, OG_R(0.05), OG_R(-0.1), OG_R(0.12), q);
    for (int n = 0; n < 5; n++) {
        assert_int_equal(og_ctl_step(&m, &p, &s, q, zero, zero, zero, q, zero, DT, &out), OG_OK);
    }
    og_real bad[3] = {q[0], (og_real)NAN, q[2]};
    assert_int_equal(og_ctl_step(&m, &p, &s, q, zero, zero, zero, bad, zero, DT, &out), OG_EFAULT);
    assert_true(s.faulted);
    assert_int_equal(s.fault_code, OG_EINVAL);
    gravity_at(&m, q, g);
    for (int i = 0; i < 3; i++) {
        assert_true(isfinite(out.force_n[i]) && isfinite(out.force_raw_n[i]));
        assert_near(out.force_n[i], g[i], OG_TOL(1e-9, 1e-3));
        assert_true(s.hold_q_m[i] == q[i]);
    }
    assert_true(out.force_n[2] > OG_R(400.0));

    /* A good measurement again, slightly off and moving: the hold law. */
    og_real q2[3] = {q[0] + OG_R(1e-3), q[1], q[2] - OG_R(2e-3)};
    og_real qd2[3] = {OG_R(0.01), OG_R(-0.02), OG_R(0.0)};
    assert_int_equal(og_ctl_step(&m, &p, &s, q, zero, zero, zero, q2, qd2, DT, &out), OG_EFAULT);
    expected_hold(&m, &p, q, q2, qd2, f);
    for (int i = 0; i < 3; i++) {
        assert_near(out.force_n[i], f[i], OG_TOL(1e-9, 1e-3));
        assert_near(out.error_m[i], q[i] - q2[i], OG_TOL(1e-15, 1e-7));
    }
    assert_int_equal(s.fault_code, OG_EINVAL);

    /* Infinite measured q on a fresh controller: gravity at the isotropic pose. */
    const og_real q_iso[3] = {m.leg_length_m, m.leg_length_m, m.leg_length_m};
    og_real inf[3] = {(og_real)INFINITY, q_iso[1], q_iso[2]};
    og_ctl_init(&s);
    assert_int_equal(og_ctl_step(&m, &p, &s, q_iso, zero, zero, zero, inf, zero, DT, &out),
                     OG_EFAULT);
    assert_int_equal(s.fault_code, OG_EINVAL);
    gravity_at(&m, q_iso, g);
    for (int i = 0; i < 3; i++) {
        assert_near(out.force_n[i], g[i], OG_TOL(1e-9, 1e-3));
    }
}

/* f'. The other invalid inputs: NaN desired position, velocity or acceleration, NaN measured
 * velocity, dt = 0, dt < 0, dt = inf give OG_EINVAL, each holding the (good) measured q with
 * gravity; a measured q with no MGD gives its kinematic code (OG_EUNREACHABLE) and the gravity
 * force at the last good q. Tolerance 1e-9 N (float 1e-3 N). */
static void test_invalid_inputs_latch_their_fault_codes(void **state)
{
    (void)state;
    og_machine m;
    og_ctl_params p;
    og_ctl_state s;
    og_ctl_output out;
    og_machine_defaults(&m);
    og_ctl_params_from_omega(&m, OMEGA, OG_R(0.05), &p);

    og_real q[3], g[3];
    const og_real zero[3] = {0, 0, 0};
    const og_real nanv[3] = {0, 0, (og_real)NAN};
    joints_of(&m, OG_R(-0.2), OG_R(0.1), OG_R(0.0), q);
    gravity_at(&m, q, g);

    for (int c = 0; c < 7; c++) {
        const og_real *q_d = (c == 0) ? nanv : q;
        const og_real *qd_d = (c == 1) ? nanv : zero;
        const og_real *qdd_d = (c == 2) ? nanv : zero;
        const og_real *qd = (c == 3) ? nanv : zero;
        const og_real dt = (c == 4) ? 0 : (c == 5) ? -DT : (c == 6) ? (og_real)INFINITY : DT;
        og_ctl_init(&s);
        assert_int_equal(og_ctl_step(&m, &p, &s, q_d, qd_d, qd_d, qdd_d, q, qd, dt, &out),
                         OG_EFAULT);
        assert_int_equal(s.fault_code, OG_EINVAL);
        for (int i = 0; i < 3; i++) {
            assert_true(s.hold_q_m[i] == q[i]);
            assert_near(out.force_n[i], g[i], OG_TOL(1e-9, 1e-3));
        }
    }

    const og_real far[3] = {2, 2, 2};
    og_ctl_init(&s);
    assert_int_equal(og_ctl_step(&m, &p, &s, q, zero, zero, zero, q, zero, DT, &out), OG_OK);
    assert_int_equal(og_ctl_step(&m, &p, &s, q, zero, zero, zero, far, zero, DT, &out), OG_EFAULT);
    assert_int_equal(s.fault_code, OG_EUNREACHABLE);
    for (int i = 0; i < 3; i++) {
        assert_near(out.force_n[i], g[i], OG_TOL(1e-9, 1e-3));
        assert_true(s.hold_q_m[i] == q[i]);
    }
}

/* g. og_ctl_fault from outside latches with its code, holds the last measured q (hold law,
 * 1e-9 N, float 1e-3 N), keeps the first reason when called again, and og_ctl_reset brings back
 * normal steps; OG_OK as a reason is recorded as OG_EFAULT. */
static void test_external_fault_latches_until_reset(void **state)
{
    (void)state;
    og_machine m;
    og_ctl_params p;
    og_ctl_state s;
    og_ctl_output out;
    og_machine_defaults(&m);
    og_ctl_params_from_omega(&m, OMEGA, OG_R(0.05), &p);
    og_ctl_init(&s);

    og_real q[3], q2[3], f[3];
    const og_real zero[3] = {0, 0, 0};
    joints_of(&m, OG_R(0.1), OG_R(0.1), OG_R(-0.25), q);
    joints_of(&m, OG_R(0.1), OG_R(0.1), OG_R(-0.249), q2);
    assert_int_equal(og_ctl_step(&m, &p, &s, q, zero, zero, zero, q, zero, DT, &out), OG_OK);

    og_ctl_fault(&s, OG_EJOINTRANGE);
    assert_true(s.faulted);
    og_ctl_fault(&s, OG_EFORCE);
    assert_int_equal(s.fault_code, OG_EJOINTRANGE);
    for (int n = 0; n < 3; n++) {
        assert_int_equal(og_ctl_step(&m, &p, &s, q2, zero, zero, zero, q2, zero, DT, &out),
                         OG_EFAULT);
        expected_hold(&m, &p, q, q2, zero, f);
        for (int i = 0; i < 3; i++) {
            assert_true(s.hold_q_m[i] == q[i]);
            assert_near(out.force_n[i], f[i], OG_TOL(1e-9, 1e-3));
        }
    }
    assert_int_equal(s.fault_code, OG_EJOINTRANGE);

    og_ctl_reset(&s);
    assert_int_equal(og_ctl_step(&m, &p, &s, q2, zero, zero, zero, q2, zero, DT, &out), OG_OK);
    assert_int_equal(s.fault_code, OG_OK);

    /* A fault without a reason still reads as a fault. */
    og_ctl_fault(&s, OG_OK);
    assert_int_equal(s.fault_code, OG_EFAULT);
    assert_int_equal(og_ctl_step(&m, &p, &s, q2, zero, zero, zero, q2, zero, DT, &out), OG_EFAULT);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_gains_from_omega_place_a_triple_pole),
        cmocka_unit_test(test_force_is_computed_torque_with_the_feedforward_and_its_coulomb),
        cmocka_unit_test(test_an_axis_starting_again_takes_back_the_integral_its_motion_ended_with),
        cmocka_unit_test(test_error_decays_within_triple_pole_envelope),
        cmocka_unit_test(test_quintic_move_is_tracked_within_microns),
        cmocka_unit_test(test_quintic_move_with_coulomb_is_tracked_within_3_microns),
        cmocka_unit_test(test_saturated_step_clamps_force_and_integrator_does_not_wind_up),
        cmocka_unit_test(test_anti_windup_overshoots_less_than_plain_integral),
        cmocka_unit_test(test_integrator_freezes_only_when_error_drives_into_saturation),
        cmocka_unit_test(test_saturation_beyond_budget_latches_force_fault_and_holds),
        cmocka_unit_test(test_nan_measured_q_latches_invalid_and_holds_gravity),
        cmocka_unit_test(test_invalid_inputs_latch_their_fault_codes),
        cmocka_unit_test(test_external_fault_latches_until_reset),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
