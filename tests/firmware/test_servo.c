/* test_servo.c - the servo cycle's supervision: missing feedback, following error, faults raised
 * from outside, the latched quick stop and the reset; torque in drive units. */
#include "og_test.h"

#include "firmware/drive.h"
#include "firmware/kinematics.h"
#include "firmware/servo.h"

#include <string.h>

static og_machine m;
static og_servo_config cfg;

static void setup_machine(void)
{
    og_machine_defaults(&m);
    og_servo_config_defaults(&m, OG_R(50.0), OG_R(0.2), &cfg);
}

/* Desired state at rest at the isotropic pose. */
static og_traj_sample rest(void)
{
    og_traj_sample d = {0};
    og_real p[3] = {0, 0, 0};
    og_kin_mgi(&m, p, d.q_m);
    return d;
}

/* Feedback at joint positions q (m), at rest, all fresh. */
static og_servo_feedback feedback(const og_real q[3])
{
    og_servo_feedback fb;
    for (int i = 0; i < 3; i++) {
        fb.position_inc[i] = og_drive_m_to_inc(&m, q[i], NULL);
        fb.velocity_inc_s[i] = 0;
        fb.fresh[i] = true;
    }
    return fb;
}

static void test_cycle_at_rest_commands_the_weight_in_permille(void **state)
{
    (void)state;
    setup_machine();
    og_servo_state s;
    og_servo_command cmd;
    og_servo_init(&s);
    og_traj_sample d = rest();
    og_servo_feedback fb = feedback(d.q_m);
    assert_int_equal(og_servo_cycle(&m, &cfg, &s, &d, NULL, &fb, 0, m.servo_period_s, &cmd), OG_OK);
    assert_false(cmd.quick_stop);
    /* 421.83 N on z (43 kg x 9.81) is 281 permille of 1500 N. */
    assert_int_equal(cmd.torque_permille[2], 281);
    assert_int_equal(cmd.torque_permille[0], 0);
    for (int i = 0; i < 3; i++) {
        assert_int_equal(cmd.torque_permille[i],
                         og_drive_force_to_permille(&m, cmd.ctl.force_n[i], NULL));
    }
}

static void test_feedback_missing_for_three_cycles_latches_a_quick_stop(void **state)
{
    (void)state;
    setup_machine();
    og_servo_state s;
    og_servo_command cmd;
    og_servo_init(&s);
    og_traj_sample d = rest();
    og_servo_feedback fb = feedback(d.q_m);
    assert_int_equal(og_servo_cycle(&m, &cfg, &s, &d, NULL, &fb, 0, m.servo_period_s, &cmd), OG_OK);
    /* Two missing cycles then fresh again: no fault, the count restarts. */
    fb.fresh[1] = false;
    for (int k = 0; k < 2; k++) {
        assert_int_equal(og_servo_cycle(&m, &cfg, &s, &d, NULL, &fb, 0, m.servo_period_s, &cmd),
                         OG_OK);
    }
    fb.fresh[1] = true;
    assert_int_equal(og_servo_cycle(&m, &cfg, &s, &d, NULL, &fb, 0, m.servo_period_s, &cmd), OG_OK);
    /* Three in a row: the third latches, on axis y. */
    fb.fresh[1] = false;
    assert_int_equal(og_servo_cycle(&m, &cfg, &s, &d, NULL, &fb, 0.010, m.servo_period_s, &cmd),
                     OG_OK);
    assert_int_equal(og_servo_cycle(&m, &cfg, &s, &d, NULL, &fb, 0.011, m.servo_period_s, &cmd),
                     OG_OK);
    assert_int_equal(og_servo_cycle(&m, &cfg, &s, &d, NULL, &fb, 0.012, m.servo_period_s, &cmd),
                     OG_EFAULT);
    assert_true(cmd.quick_stop);
    assert_int_equal(s.fault, OG_SERVO_TPDO_MISSING);
    assert_int_equal(s.fault_axis, 1);
    assert_near(s.fault_time_s, 0.012, OG_TOL(1e-15, 1e-7));
    assert_int_equal(s.tpdo_lost, 5);
}

static void test_no_feedback_before_the_first_cycle_is_a_fault_at_once(void **state)
{
    (void)state;
    setup_machine();
    og_servo_state s;
    og_servo_command cmd;
    og_servo_init(&s);
    og_traj_sample d = rest();
    og_servo_feedback fb = feedback(d.q_m);
    fb.fresh[2] = false;
    assert_int_equal(og_servo_cycle(&m, &cfg, &s, &d, NULL, &fb, 0, m.servo_period_s, &cmd),
                     OG_EFAULT);
    assert_int_equal(s.fault, OG_SERVO_TPDO_MISSING);
    assert_int_equal(s.fault_axis, 2);
}

static void test_following_error_over_the_limit_latches_naming_axis_and_value(void **state)
{
    (void)state;
    setup_machine();
    og_servo_state s;
    og_servo_command cmd;
    og_servo_init(&s);
    og_traj_sample d = rest();
    og_real q[3] = {d.q_m[0], d.q_m[1], d.q_m[2] - OG_R(0.9e-3)};
    og_servo_feedback fb = feedback(q);
    assert_int_equal(og_servo_cycle(&m, &cfg, &s, &d, NULL, &fb, 0, m.servo_period_s, &cmd), OG_OK);
    q[2] = d.q_m[2] - OG_R(1.5e-3);
    fb = feedback(q);
    assert_int_equal(og_servo_cycle(&m, &cfg, &s, &d, NULL, &fb, 0.001, m.servo_period_s, &cmd),
                     OG_EFAULT);
    assert_int_equal(s.fault, OG_SERVO_FOLLOWING_ERROR);
    assert_int_equal(s.fault_axis, 2);
    /* Quantized to the 1.04 um increment. */
    assert_near(s.fault_value, 1.5e-3, 1.1e-6);
    assert_near(og_servo_max_following_error_m(&s), 1.5e-3, 1.1e-6);
}

static void test_fault_raised_outside_keeps_the_first_and_reset_clears_it(void **state)
{
    (void)state;
    setup_machine();
    og_servo_state s;
    og_servo_command cmd;
    og_servo_init(&s);
    og_traj_sample d = rest();
    og_servo_feedback fb = feedback(d.q_m);
    og_servo_raise(&s, OG_SERVO_HEARTBEAT_LOST, 0, 0, 1.0);
    og_servo_raise(&s, OG_SERVO_EMCY, 1, 0, 2.0);
    assert_int_equal(og_servo_cycle(&m, &cfg, &s, &d, NULL, &fb, 3.0, m.servo_period_s, &cmd),
                     OG_EFAULT);
    assert_true(cmd.quick_stop);
    assert_int_equal(s.fault, OG_SERVO_HEARTBEAT_LOST);
    assert_int_equal(s.fault_axis, 0);
    assert_near(s.fault_time_s, 1.0, 0);
    /* The safe stop still carries the weight of the z axis. */
    assert_true(cmd.torque_permille[2] > 250);
    assert_string_equal(og_servo_fault_name(s.fault), "drive heartbeat lost");
    og_servo_reset(&s);
    assert_int_equal(og_servo_cycle(&m, &cfg, &s, &d, NULL, &fb, 3.001, m.servo_period_s, &cmd),
                     OG_OK);
    assert_false(cmd.quick_stop);
}

static void test_saturation_beyond_its_budget_latches_a_force_fault(void **state)
{
    (void)state;
    setup_machine();
    og_servo_config tight = cfg;
    tight.following_error_max_m = 1; /* let the error grow: the force check must trip */
    for (int i = 0; i < 3; i++) {
        tight.ctl.force_limit_n[i] = 100; /* below the weight on z */
    }
    tight.ctl.sat_budget_s = OG_R(0.005);
    assert_int_equal(og_servo_config_prepare(&m, &tight, NULL), OG_OK);
    og_servo_state s;
    og_servo_command cmd;
    og_servo_init(&s);
    og_traj_sample d = rest();
    og_servo_feedback fb = feedback(d.q_m);
    int rc = OG_OK, k = 0;
    for (; k < 20 && rc == OG_OK; k++) {
        rc = og_servo_cycle(&m, &tight, &s, &d, NULL, &fb, (og_real)k * m.servo_period_s,
                            m.servo_period_s, &cmd);
    }
    assert_int_equal(rc, OG_EFAULT);
    assert_int_equal(s.fault, OG_SERVO_FORCE);
    assert_true(k >= 5 && k <= 7);
}

/* A move in progress: desired velocity 0.2 m/s on x, the machine following it. */
static void moving(og_traj_sample *d, og_servo_feedback *fb, og_real v_m_s)
{
    *d = rest();
    d->qd_m_s[0] = v_m_s;
    *fb = feedback(d->q_m);
    fb->velocity_inc_s[0] = og_drive_m_s_to_inc_s(&m, v_m_s, NULL);
}

static void test_missing_feedback_holds_the_last_command_unchanged(void **state)
{
    (void)state;
    setup_machine();
    og_servo_state s;
    og_servo_command cmd;
    og_servo_init(&s);
    og_traj_sample d;
    og_servo_feedback fb;
    moving(&d, &fb, OG_R(0.2));
    for (int k = 0; k < 5; k++) {
        assert_int_equal(og_servo_cycle(&m, &cfg, &s, &d, NULL, &fb, 0, m.servo_period_s, &cmd),
                         OG_OK);
    }
    int16_t before[3];
    for (int i = 0; i < 3; i++) {
        before[i] = cmd.torque_permille[i];
    }
    /* Two cycles without x's TPDO (and the desired state moving on): the same command. */
    fb.fresh[0] = false;
    d.qdd_m_s2[0] = OG_R(5.0);
    for (int k = 0; k < 2; k++) {
        assert_int_equal(og_servo_cycle(&m, &cfg, &s, &d, NULL, &fb, 0, m.servo_period_s, &cmd),
                         OG_OK);
        for (int i = 0; i < 3; i++) {
            assert_int_equal(cmd.torque_permille[i], before[i]);
        }
    }
}

static void test_safe_stop_does_not_grow_when_the_feedback_is_dead(void **state)
{
    (void)state;
    setup_machine();
    og_servo_state s;
    og_servo_command cmd;
    og_servo_init(&s);
    og_traj_sample d;
    og_servo_feedback fb;
    moving(&d, &fb, OG_R(0.3));
    for (int k = 0; k < 5; k++) {
        og_servo_cycle(&m, &cfg, &s, &d, NULL, &fb, 0, m.servo_period_s, &cmd);
    }
    /* The plant dies: no TPDO from now on; the fault latches on the third cycle. From then on
     * the command is the gravity hold at the pose of the last feedback, every cycle the same,
     * within the bound (600 N, 400 permille). */
    for (int i = 0; i < 3; i++) {
        fb.fresh[i] = false;
    }
    int16_t first[3] = {0, 0, 0};
    bool have = false;
    for (int k = 0; k < 2000; k++) {
        og_servo_cycle(&m, &cfg, &s, &d, NULL, &fb, 0, m.servo_period_s, &cmd);
        if (!s.faulted) {
            continue;
        }
        for (int i = 0; i < 3; i++) {
            assert_true(cmd.torque_permille[i] <= 400 && cmd.torque_permille[i] >= -400);
            if (!have) {
                first[i] = cmd.torque_permille[i];
            }
            assert_int_equal(cmd.torque_permille[i], first[i]);
        }
        have = true;
    }
    assert_true(have);
    assert_int_equal(s.fault, OG_SERVO_TPDO_MISSING);
    /* At the isotropic pose gravity is on z only: 421.83 N, 281 permille. */
    assert_int_equal(first[0], 0);
    assert_int_equal(first[2], 281);
}

static void test_safe_stop_damps_the_measured_velocity_within_its_bound(void **state)
{
    (void)state;
    setup_machine();
    og_servo_state s;
    og_servo_command cmd;
    og_servo_init(&s);
    og_traj_sample d;
    og_servo_feedback fb;
    moving(&d, &fb, OG_R(0.1));
    og_servo_cycle(&m, &cfg, &s, &d, NULL, &fb, 0, m.servo_period_s, &cmd);
    og_servo_raise(&s, OG_SERVO_STOP_REQUEST, -1, 0, 0);
    assert_int_equal(og_servo_cycle(&m, &cfg, &s, &d, NULL, &fb, 0, m.servo_period_s, &cmd),
                     OG_EFAULT);
    /* x moves at +0.1 m/s: pushed back by D v = 2 omega_h A_xx v (omega_h 25 rad/s). */
    assert_true(cmd.ctl.force_n[0] < 0);
    assert_near(cmd.ctl.force_n[0], -s.stop_damping_n_s_m[0] * 0.1, OG_TOL(1e-6, 1e-2));
    assert_true(s.stop_damping_n_s_m[0] > 0);
    /* Fast: the bound holds. */
    fb.velocity_inc_s[0] = og_drive_m_s_to_inc_s(&m, OG_R(2.0), NULL);
    og_servo_cycle(&m, &cfg, &s, &d, NULL, &fb, 0, m.servo_period_s, &cmd);
    assert_near(cmd.ctl.force_n[0], -cfg.stop_force_max_n[0], OG_TOL(1e-9, 1e-3));
    assert_int_equal(cmd.torque_permille[0], -400);
    assert_true(cmd.ctl.saturated[0]);
}

static void test_safe_stop_zero_torque_axis_commands_zero(void **state)
{
    (void)state;
    setup_machine();
    cfg.stop_zero[2] = true;
    og_servo_state s;
    og_servo_command cmd;
    og_servo_init(&s);
    og_traj_sample d = rest();
    og_servo_feedback fb = feedback(d.q_m);
    og_servo_cycle(&m, &cfg, &s, &d, NULL, &fb, 0, m.servo_period_s, &cmd);
    assert_int_equal(cmd.torque_permille[2], 281);
    og_servo_raise(&s, OG_SERVO_EMCY, 2, 0x2310, 0);
    og_servo_cycle(&m, &cfg, &s, &d, NULL, &fb, 0, m.servo_period_s, &cmd);
    assert_int_equal(cmd.torque_permille[2], 0);
    assert_true(cmd.quick_stop);
}

#ifdef OG_REAL_FIXED
/* Fixed build: og_servo_cycle_fx takes the fixed-point samples as they are: equal to the
 * og_real ones converted, the same command; a reference that differs from d's og_real fields
 * is the one the law follows (its error), and ff_fx is the feedforward taken. */
static void test_cycle_fx_takes_the_fixed_samples_as_they_are(void **state)
{
    (void)state;
    setup_machine();
    og_traj_sample d = rest();
    d.qd_m_s[0] = OG_R(0.05);
    d.qdd_m_s2[1] = OG_R(2.0);
    og_fx_sample fx;
    memset(&fx, 0, sizeof fx);
    for (int i = 0; i < 3; i++) {
        fx.q[i] = og_fx_from_real(d.q_m[i], OG_FX_LEN_FRAC, NULL);
        fx.qd[i] = og_fx_from_real(d.qd_m_s[i], OG_FX_VEL_FRAC, NULL);
        fx.qdd[i] = og_fx_from_real(d.qdd_m_s2[i], OG_FX_ACC_FRAC, NULL);
    }
    og_real q_fb[3] = {d.q_m[0] + OG_R(2e-6), d.q_m[1], d.q_m[2] - OG_R(1e-6)};
    og_servo_feedback fb = feedback(q_fb);
    og_servo_state s1, s2;
    og_servo_command c1, c2;
    og_servo_init(&s1);
    og_servo_init(&s2);
    assert_int_equal(og_servo_cycle(&m, &cfg, &s1, &d, NULL, &fb, 0, m.servo_period_s, &c1), OG_OK);
    assert_int_equal(og_servo_cycle_fx(&m, &cfg, &s2, &d, &d, &fx, &fx, &fb, 0,
                                       og_servo_period_us(m.servo_period_s), &c2),
                     OG_OK);
    /* The fixed values only, until asked for og_real. */
    assert_false(c2.real_ok);
    og_servo_command_fill_real(&c2);
    assert_true(c2.real_ok);
    for (int i = 0; i < 3; i++) {
        assert_true(c2.q_m[i] == c1.q_m[i] && c2.qd_m_s[i] == c1.qd_m_s[i]);
        assert_int_equal(c1.torque_permille[i], c2.torque_permille[i]);
        assert_true(c1.ctl.force_n[i] == c2.ctl.force_n[i]);
        assert_true(c1.ctl.error_m[i] == c2.ctl.error_m[i]);
    }
    /* 10 um more on x in the fixed reference only: the law's error is 10 um larger there; a
     * feedforward of 5 m/s^2 on x in ff_fx only pushes x harder. */
    og_fx_sample moved = fx, pushed = fx;
    moved.q[0] += og_fx_from_real(OG_R(10e-6), OG_FX_LEN_FRAC, NULL);
    pushed.qdd[0] = og_fx_from_real(OG_R(5.0), OG_FX_ACC_FRAC, NULL);
    og_servo_state s3, s4;
    og_servo_command c3, c4;
    og_servo_init(&s3);
    og_servo_init(&s4);
    assert_int_equal(og_servo_cycle_fx(&m, &cfg, &s3, &d, &d, &moved, &fx, &fb, 0,
                                       og_servo_period_us(m.servo_period_s), &c3),
                     OG_OK);
    og_servo_command_fill_real(&c3);
    assert_near(c3.ctl.error_m[0] - c1.ctl.error_m[0], 10e-6, 1e-8);
    assert_true(c3.ctl.error_m[1] == c1.ctl.error_m[1]);
    assert_int_equal(og_servo_cycle_fx(&m, &cfg, &s4, &d, &d, &fx, &pushed, &fb, 0,
                                       og_servo_period_us(m.servo_period_s), &c4),
                     OG_OK);
    og_servo_command_fill_real(&c4);
    assert_true(c4.ctl.force_n[0] > c1.ctl.force_n[0] + OG_R(50.0));
    assert_true(c4.ctl.error_m[0] == c1.ctl.error_m[0]);
}
#endif

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_cycle_at_rest_commands_the_weight_in_permille),
        cmocka_unit_test(test_feedback_missing_for_three_cycles_latches_a_quick_stop),
        cmocka_unit_test(test_no_feedback_before_the_first_cycle_is_a_fault_at_once),
        cmocka_unit_test(test_following_error_over_the_limit_latches_naming_axis_and_value),
        cmocka_unit_test(test_fault_raised_outside_keeps_the_first_and_reset_clears_it),
        cmocka_unit_test(test_saturation_beyond_its_budget_latches_a_force_fault),
        cmocka_unit_test(test_missing_feedback_holds_the_last_command_unchanged),
        cmocka_unit_test(test_safe_stop_does_not_grow_when_the_feedback_is_dead),
        cmocka_unit_test(test_safe_stop_damps_the_measured_velocity_within_its_bound),
        cmocka_unit_test(test_safe_stop_zero_torque_axis_commands_zero),
#ifdef OG_REAL_FIXED
        cmocka_unit_test(test_cycle_fx_takes_the_fixed_samples_as_they_are),
#endif
    };
    return cmocka_run_group_tests_name("servo", tests, NULL, NULL);
}
