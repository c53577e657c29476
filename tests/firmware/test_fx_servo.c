/* test_fx_servo.c - the fixed-point servo path end to end against the og_real one along the
 * thesis path (issue 17's acceptance): the desired joints of the fixed trajectory within one
 * encoder increment of og_traj_sample_at, the feedforward force of the fixed inverse dynamics
 * within 1 permille of the rated force (1.5 N) of og_dyn_inverse, and the fixed control law fed
 * the same encoder feedback as og_ctl_step, period by period, within 1.5 N of it in closed loop.
 * In the float build the reference is float (its own errors: test_fx_traj.c), so there the
 * tolerances are looser (OG_TOL). */
#include "og_test.h"

#include "firmware/control.h"
#include "firmware/drive.h"
#include "firmware/dynamics.h"
#include "firmware/fx_ctl.h"
#include "firmware/fx_traj.h"
#include "firmware/kinematics.h"
#include "firmware/trajectory.h"

#include <math.h>
#include <stdlib.h>

#define INC_M (1.0 / 960000.0)
#define POS_TOL OG_TOL(1.0 * INC_M, 2.0 * INC_M)
#define FORCE_TOL_N 1.5 /* 1 permille of the 1500 N rated force */
#define OMEGA OG_R(50.0)

typedef struct fx_models {
    og_fx_kin_model kin;
    og_fx_dyn_model dyn;
    og_fx_ctl_params ctl;
} fx_models;

static void models(const og_machine *m, const og_ctl_params *p, fx_models *f)
{
    assert_int_equal(og_fx_kin_model_init(m, &f->kin), OG_OK);
    assert_int_equal(og_fx_dyn_model_init(m, &f->dyn), OG_OK);
    assert_int_equal(og_fx_ctl_params_init(m, p, m->servo_period_s, &f->ctl), OG_OK);
}

static double to_d(int32_t raw, int frac)
{
    return (double)og_fx_to_real(raw, frac);
}

/* The thesis circle, compiled; its samples every servo period. */
static void thesis(const og_machine *m, og_traj *t, og_fx_traj *f, og_fx_traj_knot *knots,
                   size_t cap)
{
    og_thesis_circle c;
    og_violation v;
    og_thesis_circle_defaults(&c);
    assert_int_equal(og_traj_thesis_circle(m, &c, t, &v), OG_OK);
    assert_int_equal(og_fx_traj_compile(t, f, knots, cap), OG_OK);
}

/* 1. Every period of the thesis path (1.5 s): fixed q within 1 increment of og_traj_sample_at,
 * the fixed inverse dynamics at the fixed sample within 1.5 N of og_dyn_inverse at the og_real
 * one. */
static void
test_fx_thesis_path_joints_within_an_increment_and_forces_within_a_permille(void **state)
{
    (void)state;
    og_machine m;
    og_ctl_params p;
    og_machine_defaults(&m);
    og_ctl_params_from_omega(&m, OMEGA, 0, &p);
    fx_models f;
    models(&m, &p, &f);
    og_traj t;
    og_fx_traj ft;
    og_fx_traj_knot knots[16];
    thesis(&m, &t, &ft, knots, 16);

    double worst_q = 0, worst_f = 0;
    const long n = lround((double)t.t_f_s / (double)m.servo_period_s);
    for (long k = 0; k <= n; k++) {
        const og_real t_s = (og_real)k * m.servo_period_s;
        og_traj_sample ref;
        og_fx_sample s;
        og_fx_time tt;
        og_real f_ref[3];
        og_fx_force f_fx[3];
        assert_int_equal(og_traj_sample_at(&m, &t, t_s, &ref), OG_OK);
        assert_int_equal(og_fx_traj_time_from_s(t_s, &tt), OG_OK);
        assert_int_equal(og_fx_traj_sample(&f.kin, &ft, tt, &s), OG_OK);
        assert_int_equal(og_dyn_inverse(&m, ref.q_m, ref.qd_m_s, ref.qdd_m_s2, f_ref), OG_OK);
        assert_int_equal(og_fx_dyn_inverse(&f.kin, &f.dyn, s.q, s.qd, s.qdd, f_fx), OG_OK);
        for (int i = 0; i < 3; i++) {
            worst_q = fmax(worst_q, fabs(to_d(s.q[i], OG_FX_LEN_FRAC) - (double)ref.q_m[i]));
            worst_f = fmax(worst_f, fabs(to_d(f_fx[i], OG_FX_FORCE_FRAC) - (double)f_ref[i]));
        }
    }
    print_message("thesis path, %ld periods: q within %.4f increment, feedforward force within "
                  "%.4f N\n",
                  n + 1, worst_q / INC_M, worst_f);
    assert_true(worst_q <= POS_TOL);
    assert_true(worst_f <= OG_TOL(FORCE_TOL_N, 2 * FORCE_TOL_N));
}

/* 2. Closed loop on the thesis path, the plant driven by og_ctl_step: at every period both laws
 * get the same desired state (the og_real one, converted) and the same encoder feedback
 * (increments, increments/s); the fixed force is within 1.5 N of og_ctl_step's, and its torque
 * command within 1 permille. The integrals see the same errors: they stay together. */
static void
test_fx_law_in_closed_loop_on_the_thesis_path_is_within_a_permille_of_og_ctl_step(void **state)
{
    (void)state;
    og_machine m;
    og_ctl_params p;
    og_machine_defaults(&m);
    og_ctl_params_from_omega(&m, OMEGA, OG_R(0.2), &p);
    fx_models f;
    models(&m, &p, &f);
    og_traj t;
    og_fx_traj ft;
    og_fx_traj_knot knots[16];
    thesis(&m, &t, &ft, knots, 16);

    og_ctl_state cs;
    og_fx_ctl_state fs;
    og_ctl_init(&cs);
    og_fx_ctl_init(&fs);
    og_traj_sample d0;
    assert_int_equal(og_traj_sample_at(&m, &t, 0, &d0), OG_OK);
    double x[6] = {0, 0, 0, 0, 0, 0}; /* the plant's q, qd */
    for (int i = 0; i < 3; i++) {
        x[i] = (double)d0.q_m[i] + 3e-6; /* start off the path: the integral has work to do */
    }
    double worst_f = 0, worst_e = 0;
    int worst_t = 0;
    const uint32_t period_us = f.ctl.period_us;
    const long n = lround((double)t.t_f_s / (double)m.servo_period_s) + 500;
    for (long k = 0; k <= n; k++) {
        const og_real t_s = (og_real)k * m.servo_period_s;
        og_traj_sample d;
        assert_int_equal(og_traj_sample_at(&m, &t, t_s, &d), OG_OK);
        /* The feedback as the drives send it. */
        og_real q_meas[3], qd_meas[3];
        og_fx_len fq[3], q_d[3];
        og_fx_vel fqd[3], qd_d[3];
        og_fx_acc qdd_d[3];
        bool ok = true;
        for (int i = 0; i < 3; i++) {
            const int32_t inc = og_drive_m_to_inc(&m, (og_real)x[i], NULL);
            const int32_t inc_s = og_drive_m_s_to_inc_s(&m, (og_real)x[3 + i], NULL);
            q_meas[i] = og_drive_inc_to_m(&m, inc);
            qd_meas[i] = og_drive_inc_s_to_m_s(&m, inc_s);
            fq[i] = og_fx_drive_inc_to_len(&f.ctl.drive, inc);
            fqd[i] = og_fx_drive_inc_s_to_vel(&f.ctl.drive, inc_s);
            q_d[i] = og_fx_from_real(d.q_m[i], OG_FX_LEN_FRAC, &ok);
            qd_d[i] = og_fx_from_real(d.qd_m_s[i], OG_FX_VEL_FRAC, &ok);
            qdd_d[i] = og_fx_from_real(d.qdd_m_s2[i], OG_FX_ACC_FRAC, &ok);
        }
        assert_true(ok);
        og_ctl_output out;
        og_fx_ctl_output fo;
        assert_int_equal(og_ctl_step(&m, &p, &cs, d.q_m, d.qd_m_s, d.qd_m_s, d.qdd_m_s2, q_meas,
                                     qd_meas, m.servo_period_s, &out),
                         OG_OK);
        assert_int_equal(og_fx_ctl_step(&f.kin, &f.dyn, &f.ctl, &fs, q_d, qd_d, qd_d, qdd_d, fq,
                                        fqd, period_us, &fo),
                         OG_OK);
        for (int i = 0; i < 3; i++) {
            const double df = fabs(to_d(fo.force[i], OG_FX_FORCE_FRAC) - (double)out.force_n[i]);
            if (df > worst_f) {
                worst_f = df;
                worst_t = (int)k;
            }
            worst_e = fmax(worst_e, fabs((double)out.error_m[i]));
            const int16_t tq = og_drive_force_to_permille(&m, out.force_n[i], NULL);
            assert_true(abs(fo.torque_permille[i] - tq) <= 1);
        }
        og_test_plant_advance(&m, x, out.force_n, (double)m.servo_period_s, 10);
    }
    print_message("closed loop, %ld periods (tracking error up to %.2f um): fixed force within "
                  "%.4f N of og_ctl_step (worst at period %d)\n",
                  n + 1, worst_e * 1e6, worst_f, worst_t);
    assert_true(worst_f <= OG_TOL(FORCE_TOL_N, 2 * FORCE_TOL_N));
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(
            test_fx_thesis_path_joints_within_an_increment_and_forces_within_a_permille),
        cmocka_unit_test(
            test_fx_law_in_closed_loop_on_the_thesis_path_is_within_a_permille_of_og_ctl_step),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
