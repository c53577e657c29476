/* test_motion.c - the motion supervisor: a plan stepped at the servo period gives the plan's own
 * samples; M0 holds until resumed; a controlled stop stays on the path, within the joint
 * acceleration limits (checked against finite differences of the desired velocity) and ends at
 * rest within its time bound; stops during a dwell or a pause end at once; the joint approach
 * plan; bad calls refused. */
#include "og_test.h"

#include "firmware/blend.h"
#include "firmware/fx_traj.h"
#include "firmware/gcode.h"
#include "firmware/kinematics.h"
#include "firmware/motion.h"
#include "firmware/planner.h"

#include <math.h>
#include <stdio.h>
#include <string.h>

#define MAX_BLOCKS 32
#define DT 1e-3
/* Samples of the supervisor against the planner's: the same arithmetic up to the clock sum. */
#define SAMPLE_TOL OG_TOL(1e-9, 2e-5)
/* The stop's desired path against the programmed circle (m). */
#define PATH_TOL OG_TOL(1e-9, 5e-6)

static const char thesis_program[] = "G17 G21 G90\n"
                                     "G0 X83.1 Y-66.9 Z-66.9\n"
                                     "G3 X-66.9 Y-216.9 I-150 J0 F53014.376\n"
                                     "M30\n";

typedef struct program {
    og_gcode_block b[MAX_BLOCKS];
    size_t n;
    og_plan_entry storage[MAX_BLOCKS + 1];
    og_plan plan;
} program;

static og_machine machine(void)
{
    og_machine m;
    og_machine_defaults(&m);
    return m;
}

static void plan_text(const og_machine *m, program *p, const char *text)
{
    og_gcode_error e;
    memset(p, 0, sizeof(*p));
    assert_int_equal(og_gcode_parse(text, strlen(text), NULL, NULL, p->b, MAX_BLOCKS, &p->n, &e),
                     OG_OK);
    og_plan_init(&p->plan, p->storage, MAX_BLOCKS + 1);
    assert_int_equal(og_plan_build(m, p->b, p->n, &p->plan, NULL), OG_OK);
}

/* Idle at the isotropic pose (q of p = 0). */
static void idle_at_iso(const og_machine *m, og_mot *mo)
{
    const og_real p0[3] = {0, 0, 0};
    og_real q0[3];
    assert_int_equal(og_kin_mgi(m, p0, q0), OG_OK);
    assert_int_equal(og_mot_init(mo, m, q0), OG_OK);
}

static void test_a_plan_stepped_gives_the_planner_samples_and_ends_idle_at_its_end(void **st)
{
    (void)st;
    og_machine m = machine();
    static program p;
    plan_text(&m, &p, thesis_program);
    og_mot mo;
    idle_at_iso(&m, &mo);
    assert_int_equal(og_mot_start(&mo, &m, &p.plan, 1e-6), OG_OK);
    assert_int_equal(mo.state, OG_MOT_RUNNING);

    long k = 0;
    double worst = 0;
    while (mo.state != OG_MOT_IDLE) {
        og_traj_sample d, ref;
        assert_int_equal(og_mot_step(&mo, &m, DT, &d), OG_OK);
        if (mo.state == OG_MOT_IDLE) {
            break; /* the END was reached in this step: d is the end pose */
        }
        assert_int_equal(og_plan_sample_at(&m, &p.plan, (og_real)(k * DT), &ref, NULL), OG_OK);
        for (int i = 0; i < 3; i++) {
            worst = fmax(worst, fabs((double)(d.q_m[i] - ref.q_m[i])));
            worst = fmax(worst, fabs((double)(d.qd_m_s[i] - ref.qd_m_s[i])) * DT);
            worst = fmax(worst, fabs((double)(d.qdd_m_s2[i] - ref.qdd_m_s2[i])) * DT * DT);
        }
        k++;
        assert_true(k < 100000);
    }
    assert_true(worst <= SAMPLE_TOL);
    /* One step per period over the plan's duration, then idle at the arc's end. */
    assert_true(fabs((double)k * DT - (double)p.plan.duration_s) <= 1.5 * DT);
    assert_int_equal(mo.last_end, OG_MOT_END_DONE);
    assert_int_equal((int)mo.ended, 1);
    assert_near(mo.hold_p_m[0], -0.0669, OG_TOL(1e-12, 1e-6));
    assert_near(mo.hold_p_m[1], -0.2169, OG_TOL(1e-12, 1e-6));
    assert_int_equal(og_mot_line(&mo), 0);
}

static void test_m0_holds_at_rest_until_resumed_then_the_program_goes_on(void **st)
{
    (void)st;
    og_machine m = machine();
    static program p;
    plan_text(&m, &p, "G0 X10\nM0\nG0 X20\nM2\n");
    og_mot mo;
    idle_at_iso(&m, &mo);
    assert_int_equal(og_mot_start(&mo, &m, &p.plan, 1e-6), OG_OK);
    og_traj_sample d;
    int guard = 0;
    while (mo.state == OG_MOT_RUNNING && guard++ < 100000) {
        assert_int_equal(og_mot_step(&mo, &m, DT, &d), OG_OK);
    }
    assert_int_equal(mo.state, OG_MOT_PAUSED);
    assert_int_equal(og_mot_line(&mo), 2);
    for (int k = 0; k < 500; k++) {
        assert_int_equal(og_mot_step(&mo, &m, DT, &d), OG_OK);
        assert_near(d.p_m[0], 0.010, OG_TOL(1e-12, 1e-6));
        assert_near(d.qd_m_s[0], 0, 0);
        assert_int_equal(mo.state, OG_MOT_PAUSED);
    }
    assert_int_equal(og_mot_resume(&mo), OG_OK);
    while (mo.state != OG_MOT_IDLE && guard++ < 100000) {
        assert_int_equal(og_mot_step(&mo, &m, DT, &d), OG_OK);
    }
    assert_int_equal(mo.last_end, OG_MOT_END_DONE);
    assert_near(mo.hold_p_m[0], 0.020, OG_TOL(1e-12, 1e-6));
    assert_int_equal(og_mot_resume(&mo), OG_EFAULT);
}

/* Distance of p from the thesis circle (centre, radius 0.15, xy-plane). */
static double off_circle(const og_real p[3])
{
    const double c = -0.0669;
    double dx = (double)p[0] - c, dy = (double)p[1] - c;
    return fmax(fabs(sqrt(dx * dx + dy * dy) - 0.150), fabs((double)p[2] - c));
}

static void test_a_stop_decelerates_on_the_path_within_the_joint_limits_and_ends_at_rest(void **st)
{
    (void)st;
    og_machine m = machine();
    static program p;
    plan_text(&m, &p, thesis_program);
    const double arc_start = (double)p.plan.entries[1].start_s;
    const double arc_t = (double)p.plan.entries[1].duration_s;
    /* Stops at several points of the arc: accelerating, near the peak speed, braking. */
    for (int c = 1; c <= 9; c++) {
        og_mot mo;
        idle_at_iso(&m, &mo);
        assert_int_equal(og_mot_start(&mo, &m, &p.plan, 1e-6), OG_OK);
        og_traj_sample d, prev;
        const long k_stop = lround((arc_start + arc_t * c / 10.0) / DT);
        for (long k = 0; k < k_stop; k++) {
            assert_int_equal(og_mot_step(&mo, &m, DT, &d), OG_OK);
        }
        prev = d;
        assert_int_equal(og_mot_stop(&mo), OG_OK);
        assert_int_equal(mo.state, OG_MOT_STOPPING);
        long n = 0;
        double excess = 0, fd_err = 0, speed_ratio = 0;
        while (mo.state != OG_MOT_IDLE) {
            assert_int_equal(og_mot_step(&mo, &m, DT, &d), OG_OK);
            n++;
            assert_true(n <= lround(1.0 / OG_MOT_STOP_RATE_MIN_1_S / DT) + 2);
            assert_true(off_circle(d.p_m) <= PATH_TOL);
            for (int i = 0; i < 3; i++) {
                /* Within the acceleration limit, up to the floor's allowance. */
                double allow = (double)m.qdd_max_m_s2[i] +
                               OG_MOT_STOP_RATE_MIN_1_S * fabs((double)prev.qd_m_s[i]) + 1e-9;
                excess = fmax(excess, fabs((double)d.qdd_m_s2[i]) - allow);
                /* The velocity the stop gives is the derivative of its position: trapezoid
                 * rule over one period, error O(dt^3 jerk) ~ 1e-8 m here. */
                double dq = (double)(d.q_m[i] - prev.q_m[i]);
                double dq_trap = 0.5 * DT * (double)(d.qd_m_s[i] + prev.qd_m_s[i]);
                fd_err = fmax(fd_err, fabs(dq - dq_trap));
                speed_ratio =
                    fmax(speed_ratio, fabs((double)d.qd_m_s[i]) - (double)m.qd_max_m_s[i]);
            }
            prev = d;
        }
        assert_true(excess <= 0);
        assert_true(fd_err <= OG_TOL(5e-8, 5e-6));
        assert_true(speed_ratio <= 0);
        /* Idle at rest on the circle, where the desired pose stopped. */
        assert_int_equal(mo.last_end, OG_MOT_END_STOPPED);
        for (int i = 0; i < 3; i++) {
            assert_near(d.qd_m_s[i], 0, 0);
            assert_near(mo.hold_p_m[i], prev.p_m[i], OG_TOL(1e-9, 1e-5));
        }
        assert_true(off_circle(mo.hold_p_m) <= PATH_TOL);
        /* Stopping takes time: it does not jump (at least ~1 cm/s of speed was there). */
        assert_true(n >= 3);
    }
}

/* og_mot_lead while running: the plan's own sample lead_s after the last one (the planner's
 * og_plan_sample_at at t + lead), across entries: the rapid into the dwell, the dwell into the
 * next rapid, the last rapid into the END. */
static void test_the_lead_sample_is_the_plan_ahead_across_entries(void **st)
{
    (void)st;
    og_machine m = machine();
    static program p;
    plan_text(&m, &p, "G0 X10\nG4 P0.1\nG0 X-20 Y15\nM2\n");
    og_mot mo;
    idle_at_iso(&m, &mo);
    assert_int_equal(og_mot_start(&mo, &m, &p.plan, 1e-6), OG_OK);
    const og_real lead = (og_real)(1.5 * DT);
    long k = 0, crossings = 0;
    double worst = 0;
    size_t last_index = 0;
    while (mo.state != OG_MOT_IDLE) {
        og_traj_sample d, ff, ref;
        assert_int_equal(og_mot_step(&mo, &m, DT, &d), OG_OK);
        assert_int_equal(og_mot_lead(&mo, &m, lead, &ff), OG_OK);
        if (mo.state == OG_MOT_IDLE) {
            break;
        }
        const og_real t = (og_real)(k * DT) + lead;
        size_t index = 0;
        if (t < p.plan.duration_s) {
            assert_int_equal(og_plan_sample_at(&m, &p.plan, t, &ref, &index), OG_OK);
        } else {
            assert_int_equal(og_plan_rest_sample(&m, p.plan.entries[p.plan.count - 1].hold_m, &ref),
                             OG_OK);
            index = p.plan.count - 1;
        }
        crossings += index != mo.entry && index != last_index ? 1 : 0;
        last_index = index;
        for (int i = 0; i < 3; i++) {
            worst = fmax(worst, fabs((double)(ff.q_m[i] - ref.q_m[i])));
            worst = fmax(worst, fabs((double)(ff.qd_m_s[i] - ref.qd_m_s[i])) * DT);
            worst = fmax(worst, fabs((double)(ff.qdd_m_s2[i] - ref.qdd_m_s2[i])) * DT * DT);
        }
        k++;
        assert_true(k < 100000);
    }
    assert_true(worst <= SAMPLE_TOL);
    /* The lead saw the dwell, the second rapid and the END before the supervisor did. */
    assert_true(crossings >= 3);
}

/* At rest the lead is the rest: idle, at an M0 (the motion after it waits for the operator),
 * lead 0 is the sample itself, a negative or non-finite lead is refused. */
static void test_the_lead_sample_rests_when_idle_paused_or_at_zero_lead(void **st)
{
    (void)st;
    og_machine m = machine();
    static program p;
    plan_text(&m, &p, "G0 X10\nM0\nG0 X20\nM2\n");
    og_mot mo;
    idle_at_iso(&m, &mo);
    og_traj_sample d, ff;
    assert_int_equal(og_mot_step(&mo, &m, DT, &d), OG_OK);
    assert_int_equal(og_mot_lead(&mo, &m, (og_real)0.5, &ff), OG_OK);
    assert_memory_equal(&d, &ff, sizeof(d));
    assert_int_equal(og_mot_start(&mo, &m, &p.plan, 1e-6), OG_OK);
    int guard = 0, ahead_rest = 0;
    while (mo.state == OG_MOT_RUNNING && guard++ < 100000) {
        assert_int_equal(og_mot_step(&mo, &m, DT, &d), OG_OK);
        assert_int_equal(og_mot_lead(&mo, &m, 0, &ff), OG_OK);
        assert_memory_equal(&d, &ff, sizeof(d));
        assert_int_equal(og_mot_lead(&mo, &m, (og_real)(20 * DT), &ff), OG_OK);
        if (d.qd_m_s[0] != 0 && ff.qd_m_s[0] == 0) {
            /* The first rapid's last 20 ms: the lead holds at the M0's pose, at rest. */
            ahead_rest++;
            assert_near(ff.p_m[0], 0.010, OG_TOL(1e-12, 1e-6));
            assert_near(ff.qdd_m_s2[0], 0, 0);
        }
    }
    assert_true(ahead_rest >= 15);
    assert_int_equal(mo.state, OG_MOT_PAUSED);
    for (int k = 0; k < 10; k++) {
        assert_int_equal(og_mot_step(&mo, &m, DT, &d), OG_OK);
        assert_int_equal(og_mot_lead(&mo, &m, (og_real)(1.5 * DT), &ff), OG_OK);
        assert_memory_equal(&d, &ff, sizeof(d));
    }
    assert_int_equal(og_mot_lead(&mo, &m, (og_real)-1e-3, &ff), OG_EINVAL);
    assert_int_equal(og_mot_lead(&mo, &m, (og_real)NAN, &ff), OG_EINVAL);
    assert_int_equal(og_mot_lead(NULL, &m, 0, &ff), OG_EINVAL);
    assert_int_equal(og_mot_lead(&mo, &m, 0, NULL), OG_EINVAL);
}

/* During a controlled stop the lead follows the clock rate's fall: one period ahead it is the
 * next step's position and velocity (the rate changes linearly over a period), and it never
 * passes the running motion's end nor goes past rest. */
static void test_the_lead_sample_during_a_stop_is_the_next_step(void **st)
{
    (void)st;
    og_machine m = machine();
    static program p;
    plan_text(&m, &p, thesis_program);
    const double arc_start = (double)p.plan.entries[1].start_s;
    const double arc_t = (double)p.plan.entries[1].duration_s;
    for (int c = 2; c <= 8; c += 3) {
        og_mot mo;
        idle_at_iso(&m, &mo);
        assert_int_equal(og_mot_start(&mo, &m, &p.plan, 1e-6), OG_OK);
        og_traj_sample d, ff, far;
        const long k_stop = lround((arc_start + arc_t * c / 10.0) / DT);
        for (long k = 0; k < k_stop; k++) {
            assert_int_equal(og_mot_step(&mo, &m, DT, &d), OG_OK);
        }
        assert_int_equal(og_mot_stop(&mo), OG_OK);
        assert_int_equal(og_mot_step(&mo, &m, DT, &d), OG_OK);
        double worst = 0;
        long n = 0;
        while (mo.state == OG_MOT_STOPPING) {
            assert_int_equal(og_mot_lead(&mo, &m, (og_real)DT, &ff), OG_OK);
            /* Far ahead: at rest on the circle, the stop's clock floored at 0. */
            assert_int_equal(og_mot_lead(&mo, &m, (og_real)10.0, &far), OG_OK);
            assert_true(off_circle(far.p_m) <= PATH_TOL);
            for (int i = 0; i < 3; i++) {
                assert_near(far.qd_m_s[i], 0, 0);
                assert_near(far.qdd_m_s2[i], 0, 0);
            }
            assert_int_equal(og_mot_step(&mo, &m, DT, &d), OG_OK);
            for (int i = 0; i < 3; i++) {
                worst = fmax(worst, fabs((double)(ff.q_m[i] - d.q_m[i])));
                worst = fmax(worst, fabs((double)(ff.qd_m_s[i] - d.qd_m_s[i])) * DT);
            }
            n++;
            assert_true(n < 100000);
        }
        assert_true(n >= 3);
        assert_true(worst <= SAMPLE_TOL);
    }
}

/* The supervisor's clock is the time into the running entry: after a 10 h dwell the float
 * build still advances by the period (an absolute program time in float stops moving at
 * 4.7 h: 1 ms is below half its ulp), and the move after it is sampled as the planner has it. */
static void test_the_clock_keeps_the_period_after_a_ten_hour_dwell(void **st)
{
    (void)st;
    og_machine m = machine();
    static program p;
    plan_text(&m, &p, "G4 P36000\nG0 X10\nM2\n");
    og_mot mo;
    idle_at_iso(&m, &mo);
    assert_int_equal(og_mot_start(&mo, &m, &p.plan, 1e-6), OG_OK);
    og_traj_sample d, ref;
    long k = 0;
    const long n_dwell = 36000L * 1000L;
    while (k < n_dwell) {
        assert_int_equal(og_mot_step(&mo, &m, DT, &d), OG_OK);
        k++;
    }
    /* The move: about 20 periods into it (the sum of 36 million periods rounds by a period
     * at most), each step one period further, sampled as the planner has its entry. */
    for (int j = 0; j < 20; j++) {
        assert_int_equal(og_mot_step(&mo, &m, DT, &d), OG_OK);
    }
    assert_int_equal(mo.state, OG_MOT_RUNNING);
    assert_int_equal(og_mot_line(&mo), 2);
    const double t0 = (double)og_mot_last_tau_s(&mo);
    assert_true(t0 >= 18 * DT && t0 <= 21 * DT);
    assert_int_equal(og_mot_step(&mo, &m, DT, &d), OG_OK);
    assert_near((double)og_mot_last_tau_s(&mo) - t0, DT, OG_TOL(1e-12, 1e-7));
    assert_int_equal(og_traj_sample_at(&m, &p.plan.entries[1].traj, og_mot_last_tau_s(&mo), &ref), OG_OK);
    for (int i = 0; i < 3; i++) {
        assert_near(d.q_m[i], ref.q_m[i], SAMPLE_TOL);
    }
    int guard = 0;
    while (mo.state != OG_MOT_IDLE && guard++ < 100000) {
        assert_int_equal(og_mot_step(&mo, &m, DT, &d), OG_OK);
    }
    assert_int_equal(mo.last_end, OG_MOT_END_DONE);
    assert_near(mo.hold_p_m[0], 0.010, OG_TOL(1e-12, 1e-6));
}

static void test_a_stop_during_a_dwell_or_a_pause_ends_at_once_at_rest(void **st)
{
    (void)st;
    og_machine m = machine();
    static program p;
    plan_text(&m, &p, "G0 X10\nG4 P2\nM0\nG0 X0\n");
    og_mot mo;
    og_traj_sample d;
    idle_at_iso(&m, &mo);
    assert_int_equal(og_mot_start(&mo, &m, &p.plan, 1e-6), OG_OK);
    const long k_dwell = lround(((double)p.plan.entries[1].start_s + 1.0) / DT);
    for (long k = 0; k < k_dwell; k++) {
        assert_int_equal(og_mot_step(&mo, &m, DT, &d), OG_OK);
    }
    assert_int_equal(og_mot_line(&mo), 2);
    og_mot_stop(&mo);
    assert_int_equal(og_mot_step(&mo, &m, DT, &d), OG_OK);
    assert_int_equal(mo.state, OG_MOT_IDLE);
    assert_int_equal(mo.last_end, OG_MOT_END_STOPPED);
    assert_near(mo.hold_p_m[0], 0.010, OG_TOL(1e-12, 1e-6));

    /* At the pause. */
    idle_at_iso(&m, &mo);
    assert_int_equal(og_mot_start(&mo, &m, &p.plan, 1e-6), OG_OK);
    int guard = 0;
    while (mo.state == OG_MOT_RUNNING && guard++ < 100000) {
        og_mot_step(&mo, &m, DT, &d);
    }
    assert_int_equal(mo.state, OG_MOT_PAUSED);
    og_mot_stop(&mo);
    assert_int_equal(og_mot_step(&mo, &m, DT, &d), OG_OK);
    assert_int_equal(mo.state, OG_MOT_IDLE);
    assert_int_equal(mo.last_end, OG_MOT_END_STOPPED);
    assert_near(mo.hold_p_m[0], 0.010, OG_TOL(1e-12, 1e-6));
    /* Idle: a stop does nothing. */
    assert_int_equal(og_mot_stop(&mo), OG_OK);
    assert_int_equal(mo.state, OG_MOT_IDLE);
}

static void
test_the_joint_approach_takes_slowdown_times_its_minimum_and_ends_at_the_target(void **st)
{
    (void)st;
    og_machine m = machine();
    const og_real p0[3] = {0.02, -0.03, 0.01}, p1[3] = {0.0831, -0.0669, -0.0669};
    og_real q0[3], q1[3];
    assert_int_equal(og_kin_mgi(&m, p0, q0), OG_OK);
    assert_int_equal(og_kin_mgi(&m, p1, q1), OG_OK);
    og_plan_entry st1[2], st2[2];
    og_plan fast, slow;
    assert_int_equal(og_mot_plan_joint_move(&m, q0, q1, 1, &fast, st1, 2, NULL), OG_OK);
    assert_int_equal(og_mot_plan_joint_move(&m, q0, q1, 2, &slow, st2, 2, NULL), OG_OK);
    assert_rel(slow.duration_s, 2 * fast.duration_s, 1e-9, 1e-9);
    assert_int_equal(slow.count, 2);
    assert_int_equal(slow.entries[1].kind, OG_PLAN_END);
    og_mot mo;
    assert_int_equal(og_mot_init(&mo, &m, q0), OG_OK);
    /* The start is the MGD of q0 in both (the fixed build's own MGD: within 0.1 increment). */
    assert_int_equal(og_mot_start(&mo, &m, &slow, OG_TOL(1e-9, 1e-6)), OG_OK);
    og_traj_sample d;
    double qdd_peak = 0;
    int guard = 0;
    while (mo.state != OG_MOT_IDLE && guard++ < 100000) {
        og_mot_step(&mo, &m, DT, &d);
        for (int i = 0; i < 3; i++) {
            qdd_peak = fmax(qdd_peak, fabs((double)d.qdd_m_s2[i]) / (double)m.qdd_max_m_s2[i]);
        }
    }
    for (int i = 0; i < 3; i++) {
        assert_near(mo.hold_p_m[i], p1[i], OG_TOL(1e-12, 2e-6));
        assert_near(mo.hold_q_m[i], q1[i], OG_TOL(1e-12, 2e-6));
    }
    /* Twice the time: a quarter of the acceleration of the limit-bound move, at most. */
    assert_true(qdd_peak <= 0.25 + 1e-6);
    og_violation v;
    assert_int_equal(og_mot_plan_joint_move(&m, q0, q1, 0.5, &slow, st2, 2, &v), OG_EINVAL);
    assert_int_equal(og_mot_plan_joint_move(&m, q0, q1, 2, &slow, st2, 1, &v), OG_EINVAL);
}

static void test_bad_calls_are_refused_and_change_nothing(void **st)
{
    (void)st;
    og_machine m = machine();
    static program p;
    plan_text(&m, &p, "G0 X10\nM2\n");
    og_mot mo;
    idle_at_iso(&m, &mo);
    og_traj_sample d;
    assert_int_equal(og_mot_step(&mo, &m, 0, &d), OG_EINVAL);
    assert_int_equal(og_mot_step(&mo, &m, (og_real)NAN, &d), OG_EINVAL);
    assert_int_equal(og_mot_step(NULL, &m, DT, &d), OG_EINVAL);
    assert_int_equal(og_mot_start(&mo, &m, NULL, 1e-6), OG_EINVAL);
    assert_int_equal(og_mot_start(&mo, &m, &p.plan, 0), OG_EINVAL);
    assert_int_equal(og_mot_resume(&mo), OG_EFAULT);
    const og_real bad_q[3] = {(og_real)NAN, 0, 0};
    assert_int_equal(og_mot_init(&mo, &m, bad_q), OG_EINVAL);

    /* A plan that does not start at the held pose. */
    static program q;
    plan_text(&m, &q, "G0 X10\nM2\n");
    const og_real p_off[3] = {0.005, 0, 0};
    og_real q_off[3];
    assert_int_equal(og_kin_mgi(&m, p_off, q_off), OG_OK);
    assert_int_equal(og_mot_init(&mo, &m, q_off), OG_OK);
    assert_int_equal(og_mot_start(&mo, &m, &q.plan, 1e-3), OG_EINVAL);
    assert_int_equal(mo.state, OG_MOT_IDLE);
    /* Busy. */
    idle_at_iso(&m, &mo);
    assert_int_equal(og_mot_start(&mo, &m, &p.plan, 1e-6), OG_OK);
    assert_int_equal(og_mot_start(&mo, &m, &q.plan, 1e-6), OG_EFAULT);
    assert_ptr_equal(mo.plan, &p.plan);
    /* A plan with a failed segment never runs. */
    static program bad;
    plan_text(&m, &bad, "G0 X10\nM2\n");
    bad.plan.err = OG_EWORKSPACE;
    idle_at_iso(&m, &mo);
    assert_int_equal(og_mot_start(&mo, &m, &bad.plan, 1e-6), OG_EINVAL);
    assert_string_equal(og_mot_state_name(OG_MOT_STOPPING), "stopping");
}

#ifdef OG_REAL_FIXED
/* The og_real fields of a carried sample are its fx values, converted. */
static void assert_real_is_fx(const og_traj_sample *d)
{
    for (int i = 0; i < 3; i++) {
        assert_true(d->q_m[i] == og_fx_to_real(d->fx.q[i], OG_FX_LEN_FRAC));
        assert_true(d->qd_m_s[i] == og_fx_to_real(d->fx.qd[i], OG_FX_VEL_FRAC));
        assert_true(d->qdd_m_s2[i] == og_fx_to_real(d->fx.qdd[i], OG_FX_ACC_FRAC));
        assert_true(d->p_m[i] == og_fx_to_real(d->fx.p[i], OG_FX_LEN_FRAC));
    }
}

/* Fixed build: the supervisor's samples carry the fixed-point trajectory's own values (the
 * entry compiled at plan time, sampled at the integer clock), the lead's too; at rest the held
 * pose; while a stop scales the clock, the plan's rates times the rate. */
static void test_fx_samples_are_carried_as_the_compiled_entry_gives_them(void **st)
{
    (void)st;
    og_machine m = machine();
    static program p;
    plan_text(&m, &p, thesis_program);
    og_fx_kin_model k;
    assert_int_equal(og_fx_kin_model_init(&m, &k), OG_OK);
    og_mot mo;
    idle_at_iso(&m, &mo);
    og_traj_sample d, ff;
    assert_int_equal(og_mot_step(&mo, &m, DT, &d), OG_OK);
    assert_true(d.fx_ok);
    assert_true(d.fx.q[0] == og_fx_from_real(mo.hold_q_m[0], OG_FX_LEN_FRAC, NULL));
    assert_true(d.fx.qd[0] == 0 && d.fx.qdd[2] == 0);
    assert_int_equal(og_mot_start(&mo, &m, &p.plan, 1e-6), OG_OK);
    int carried = 0;
    for (int n = 0; n < 400; n++) {
        assert_int_equal(og_mot_step(&mo, &m, DT, &d), OG_OK);
        assert_int_equal(og_mot_lead(&mo, &m, 1.5 * DT, &ff), OG_OK);
        assert_true(d.fx_ok && ff.fx_ok);
        assert_real_is_fx(&d);
        assert_real_is_fx(&ff);
        const og_plan_entry *e = &p.plan.entries[mo.last_entry];
        assert_true(e->fx_ok);
        og_fx_sample ref;
        assert_int_equal(og_fx_traj_sample(&k, &e->fx, mo.last_tau, &ref), OG_OK);
        assert_memory_equal(&d.fx, &ref, sizeof ref);
        carried++;
    }
    /* A controlled stop: the plan's rates scaled by the integer clock's rate (Q1.30), within a
     * unit of the formats and rounding of the og_real product. */
    assert_int_equal(og_mot_stop(&mo), OG_OK);
    assert_int_equal(og_mot_step(&mo, &m, DT, &d), OG_OK);
    int guard = 0, scaled = 0;
    while (mo.state == OG_MOT_STOPPING && guard++ < 100000) {
        assert_int_equal(og_mot_step(&mo, &m, DT, &d), OG_OK);
        if (mo.state != OG_MOT_STOPPING) {
            break;
        }
        assert_true(d.fx_ok);
        assert_real_is_fx(&d);
        const og_plan_entry *e = &p.plan.entries[mo.last_entry];
        og_fx_sample plan_s;
        assert_int_equal(og_fx_traj_sample(&k, &e->fx, mo.last_tau, &plan_s), OG_OK);
        const double r = (double)mo.last_rate / 1073741824.0;
        assert_true(r > 0 && r < 1);
        for (int i = 0; i < 3; i++) {
            assert_near((double)d.fx.qd[i], (double)plan_s.qd[i] * r, 1.0);
            assert_true(d.fx.q[i] == plan_s.q[i]);
        }
        scaled++;
    }
    assert_true(scaled > 10);
    while (mo.state != OG_MOT_IDLE && guard++ < 100000) {
        assert_int_equal(og_mot_step(&mo, &m, DT, &d), OG_OK);
    }
    /* Idle again: the pose reached, carried. */
    assert_int_equal(og_mot_step(&mo, &m, DT, &d), OG_OK);
    assert_true(d.fx_ok);
    assert_real_is_fx(&d);
    assert_int_equal(carried, 400);
}

/* Two supervisors on one program, one stepped by og_mot_step_fx + og_mot_lead_fx, the other by
 * og_mot_step_ff_fx, both resumed at its M0, then stopped in its second rapid, then run on a
 * joint move back to the start (a new plan at entry 0, time 0 again: nothing kept may be taken
 * for it). d is the same bit for bit every period; ff too where the clock does not run at rate
 * 1, where the nodes are not in one motion between two knots of its profile, and at a lead of
 * 1, 2 or 3 periods everywhere (the lead's node is its own sample). On the joint move the nodes'
 * MGD and J start from the node a period before (og_fx_traj_sample_after): there the joint
 * state is the same bit for bit, the Cartesian one within a unit of Q2.29 (p), JOINT_PD_TOL and
 * JOINT_PDD_TOL of the closed form's. Elsewhere, at 1.5 periods,
 * the interpolation's joint state against the exact one (its error is about T^3 |x'''| / 16: on
 * the 10 mm rapid of 58 ms, measured q 1.7e-7 m, qd 1.9e-5 m/s, qdd 6.8e-4 m/s^2) within q
 * 4e-7 m, qd 4e-5 m/s, qdd 2e-3 m/s^2 (0.03 N on the heaviest axis). Each period at rate 1
 * samples one new node, the first of a run too: og_mot_start and og_mot_resume keep the run's
 * first k (the start's own sample among them). */
/* A program planned with G64 runs blended (as tests/firmware/test_blend.c builds them). */
#define BLEND_KNOTS (2 * MAX_BLOCKS * (OG_BLEND_KNOTS + 1) + 2)
/* A joint move's Cartesian rates from J of a pose within half an increment: 7.5e-8 m/s and
 * 3.8e-6 m/s^2 measured (5 and 4 units of their formats). */
#define JOINT_PD_TOL 3e-7  /* m/s */
#define JOINT_PDD_TOL 2e-5 /* m/s^2 */
typedef struct blended {
    program p;
    og_traj_knot knots[BLEND_KNOTS];
    og_real qp[BLEND_KNOTS][3], qpp[BLEND_KNOTS][3], vlim[BLEND_KNOTS];
    og_blend_piece pieces[2 * MAX_BLOCKS + 2];
    og_fx_traj_knot fx_knots[BLEND_KNOTS];
} blended;

static void plan_blended(const og_machine *m, blended *bp, const char *text)
{
    og_gcode_error e;
    program *p = &bp->p;
    memset(p, 0, sizeof(*p));
    assert_int_equal(og_gcode_parse(text, strlen(text), NULL, NULL, p->b, MAX_BLOCKS, &p->n, &e),
                     OG_OK);
    og_plan_init(&p->plan, p->storage, MAX_BLOCKS + 1);
    og_blend_work w = {bp->qp, bp->qpp, bp->vlim, BLEND_KNOTS};
    og_plan_set_blend(&p->plan, bp->knots, BLEND_KNOTS, &w, bp->pieces, 2 * MAX_BLOCKS + 2);
    og_plan_set_fx_knots(&p->plan, bp->fx_knots, BLEND_KNOTS);
    assert_int_equal(og_plan_build(m, p->b, p->n, &p->plan, NULL), OG_OK);
    assert_true(p->plan.fx_ok);
}

/* a and b: the same joint state bit for bit; the Cartesian one within one unit of Q2.29 (p),
 * JOINT_PD_TOL and JOINT_PDD_TOL (J of a pose within half an encoder increment), the largest
 * differences into worst (m, m/s, m/s^2). */
static void joint_state_equal_pose_near(const og_fx_sample *a, const og_fx_sample *b,
                                        double worst[3])
{
    assert_memory_equal(a->q, b->q, sizeof a->q);
    assert_memory_equal(a->qd, b->qd, sizeof a->qd);
    assert_memory_equal(a->qdd, b->qdd, sizeof a->qdd);
    for (int i = 0; i < 3; i++) {
        const double e[3] = {fabs(og_fx_to_real(a->p[i] - b->p[i], OG_FX_LEN_FRAC)),
                             fabs(og_fx_to_real(a->pd[i] - b->pd[i], OG_FX_VEL_FRAC)),
                             fabs(og_fx_to_real(a->pdd[i] - b->pdd[i], OG_FX_ACC_FRAC))};
        const double tol[3] = {ldexp(1.0, -OG_FX_LEN_FRAC), JOINT_PD_TOL, JOINT_PDD_TOL};
        for (int v = 0; v < 3; v++) {
            assert_true(e[v] <= tol[v]);
            worst[v] = fmax(worst[v], e[v]);
        }
    }
}

static void run_step_ff_against_step_and_lead(const og_machine *m, double lead_periods,
                                              bool exact)
{
    static blended bp;
    const og_plan *plan = &bp.p.plan;
    plan_blended(m, &bp,
              "G0 X10\nG4 P0.05\nG64 G1 X-20 Y15 F3000\nG1 X-10 Y-20\nM0\nG0 X20 Y10\n"
              "G1 X-20 Z-15 F2000\nM2\n");
    og_mot a, b;
    idle_at_iso(m, &a);
    idle_at_iso(m, &b);
    const og_fx_time T = (og_fx_time)1000 << OG_FX_TIME_FRAC;
    const og_fx_time lead = (og_fx_time)(lead_periods * (double)T + 0.5);
    og_plan_entry back_storage[2];
    og_plan back;
    int phase = 0; /* 0 the program, 1 stopping, 2 the joint move back, 3 done */
    long running = 0, one_sample = 0, fills = 0, guard = 0;
    double worst[3] = {0, 0, 0}; /* q, qd, qdd */
    long exact_periods = 0, profile_periods = 0, joint_move_periods = 0;
    double cart_worst[3] = {0, 0, 0}; /* the joint move's p, pd, pdd: the ring's - the exact */
    /* One idle period first (as the controller holds before a program): b knows the lead when
     * the plan starts, and og_mot_start keeps its first nodes. */
    og_traj_sample d0, f0;
    assert_int_equal(og_mot_step_fx(&a, T, &d0), OG_OK);
    assert_int_equal(og_mot_step_ff_fx(&b, T, lead, &d0, &f0), OG_OK);
    assert_int_equal(og_mot_start(&a, m, plan, 1e-6), OG_OK);
    assert_int_equal(og_mot_start(&b, m, plan, 1e-6), OG_OK);
    assert_int_equal(b.ff_count, (unsigned)b.ff_k);
    while (phase < 3 && guard++ < 200000) {
        og_traj_sample da, fa, db, fb;
        if (a.state == OG_MOT_PAUSED) {
            assert_int_equal(og_mot_resume(&a), OG_OK);
            assert_int_equal(og_mot_resume(&b), OG_OK);
        }
        if (phase == 0 && a.entry == 6 && a.tau > 20 * T) {
            assert_int_equal(og_mot_stop(&a), OG_OK);
            assert_int_equal(og_mot_stop(&b), OG_OK);
            phase = 1;
        }
        assert_int_equal(og_mot_step_fx(&a, T, &da), OG_OK);
        assert_int_equal(og_mot_lead_fx(&a, lead, &fa), OG_OK);
        assert_int_equal(og_mot_step_ff_fx(&b, T, lead, &db, &fb), OG_OK);
        assert_int_equal(a.state, b.state);
        assert_true(da.fx_ok == db.fx_ok && fa.fx_ok == fb.fx_ok);
        if (phase == 2 && b.state == OG_MOT_RUNNING) {
            /* The joint move: its nodes' MGD and J start from the node a period before
             * (og_fx_traj_sample_after), the exact sample's by the closed form. */
            joint_move_periods++;
            joint_state_equal_pose_near(&da.fx, &db.fx, cart_worst);
        } else {
            assert_memory_equal(&da.fx, &db.fx, sizeof da.fx);
        }
        const bool interp = b.state == OG_MOT_RUNNING;
        bool smooth = false; /* the three nodes in one motion, between two of its knots */
        if (interp) {
            const og_mot_node *n0 = &b.ff_node[(b.ff_base + (unsigned)b.ff_k - 2u) % OG_MOT_FF_NODES];
            const og_mot_node *n2 = &b.ff_node[(b.ff_base + (unsigned)b.ff_k) % OG_MOT_FF_NODES];
            const og_plan_entry *e = &b.plan->entries[n0->entry];
            smooth = n0->entry == n2->entry && n0->kind == 0 && n2->kind == 0 &&
                     e->kind == OG_PLAN_MOTION &&
                     !og_fx_traj_knot_between(&e->fx, n0->tau, n2->tau);
            profile_periods += smooth && e->fx.knots != NULL;
        }
        if (exact || !smooth) {
            if (phase == 2 && interp) {
                joint_state_equal_pose_near(&fa.fx, &fb.fx, cart_worst); /* a node's, as d */
            } else {
                assert_memory_equal(&fa.fx, &fb.fx, sizeof fa.fx);
            }
            exact_periods += interp;
        } else {
            for (int i = 0; i < 3; i++) {
                const int32_t got[3] = {fb.fx.q[i], fb.fx.qd[i], fb.fx.qdd[i]};
                const int32_t want[3] = {fa.fx.q[i], fa.fx.qd[i], fa.fx.qdd[i]};
                const int frac[3] = {OG_FX_LEN_FRAC, OG_FX_VEL_FRAC, OG_FX_ACC_FRAC};
                const double tol[3] = {4e-7, 4e-5, 2e-3};
                for (int v = 0; v < 3; v++) {
                    const double err = fabs(og_fx_to_real(got[v] - want[v], frac[v]));
                    assert_true(err <= tol[v]);
                    worst[v] = fmax(worst[v], err);
                }
            }
        }
        if (interp) {
            running++;
            one_sample += b.ff_taken == 1;
            fills += b.ff_taken == (unsigned)b.ff_k + 1u;
            assert_true(b.ff_taken >= 1 && b.ff_taken <= (unsigned)b.ff_k + 1u);
        }
        if (a.state == OG_MOT_IDLE && phase == 1) {
            og_real q_end[3];
            for (int i = 0; i < 3; i++) {
                q_end[i] = og_fx_to_real(plan->entries[0].fx_hold_q[i], OG_FX_LEN_FRAC);
            }
            assert_int_equal(og_mot_plan_joint_move(m, a.hold_q_m, q_end, 1, &back, back_storage,
                                                    2, NULL),
                             OG_OK);
            assert_int_equal(og_mot_start(&a, m, &back, 1e-6), OG_OK);
            assert_int_equal(og_mot_start(&b, m, &back, 1e-6), OG_OK);
            phase = 2;
        } else if (a.state == OG_MOT_IDLE && phase == 2) {
            phase = 3;
        }
    }
    assert_int_equal(phase, 3);
    printf("  lead %.1f periods: %ld periods at rate 1, %ld with one new sample, %ld fills, "
           "%ld exact across an entry's start or end or a knot; interpolated (%ld periods in "
           "profiles) - exact: q %.3g m, qd %.3g m/s, qdd %.3g m/s^2\n",
           lead_periods, running, one_sample, fills, exact_periods, profile_periods, worst[0],
           worst[1], worst[2]);
    printf("  the joint move back, %ld periods: the same joint state; p within %.3g m, pd %.3g "
           "m/s, pdd %.3g m/s^2 of the closed form's\n",
           joint_move_periods, cart_worst[0], cart_worst[1], cart_worst[2]);
    assert_true(joint_move_periods >= 40);
    /* The nodes start from the last: their rates (J at the start) differ somewhere. */
    assert_true(cart_worst[1] > 0 || cart_worst[2] > 0);
    assert_true(exact || profile_periods > 100);
    /* The starts and the resume kept their first nodes: no period takes more than one. */
    assert_int_equal(fills, 0);
    assert_true(one_sample == running);
}

/* A plan started before og_mot_step_ff_fx ever ran (the lead unknown to og_mot_start): its
 * first period takes all k + 1 nodes, then one per period, d bit for bit as og_mot_step_fx's
 * and ff as og_mot_lead_fx's at a lead of 2 periods. */
static void run_step_ff_started_cold(const og_machine *m)
{
    static program p;
    plan_text(m, &p, thesis_program);
    og_mot a, b;
    idle_at_iso(m, &a);
    idle_at_iso(m, &b);
    const og_fx_time T = (og_fx_time)1000 << OG_FX_TIME_FRAC;
    assert_int_equal(og_mot_start(&a, m, &p.plan, 1e-6), OG_OK);
    assert_int_equal(og_mot_start(&b, m, &p.plan, 1e-6), OG_OK);
    assert_int_equal(b.ff_count, 0);
    for (int n = 0; n < 200; n++) {
        og_traj_sample da, fa, db, fb;
        assert_int_equal(og_mot_step_fx(&a, T, &da), OG_OK);
        assert_int_equal(og_mot_lead_fx(&a, 2 * T, &fa), OG_OK);
        assert_int_equal(og_mot_step_ff_fx(&b, T, 2 * T, &db, &fb), OG_OK);
        assert_memory_equal(&da.fx, &db.fx, sizeof da.fx);
        assert_memory_equal(&fa.fx, &fb.fx, sizeof fa.fx);
        assert_int_equal(b.ff_taken, n == 0 ? 3u : 1u);
    }
}

static void test_fx_step_ff_gives_the_step_bit_for_bit_and_the_lead_within_interpolation(void **st)
{
    (void)st;
    og_machine m = machine();
    run_step_ff_started_cold(&m);
    run_step_ff_against_step_and_lead(&m, 1.5, false);
    run_step_ff_against_step_and_lead(&m, 1.0, true);
    run_step_ff_against_step_and_lead(&m, 2.0, true);
    run_step_ff_against_step_and_lead(&m, 3.0, true);
}
#endif

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_a_plan_stepped_gives_the_planner_samples_and_ends_idle_at_its_end),
        cmocka_unit_test(test_m0_holds_at_rest_until_resumed_then_the_program_goes_on),
        cmocka_unit_test(
            test_a_stop_decelerates_on_the_path_within_the_joint_limits_and_ends_at_rest),
        cmocka_unit_test(test_a_stop_during_a_dwell_or_a_pause_ends_at_once_at_rest),
        cmocka_unit_test(test_the_lead_sample_is_the_plan_ahead_across_entries),
        cmocka_unit_test(test_the_lead_sample_rests_when_idle_paused_or_at_zero_lead),
        cmocka_unit_test(test_the_lead_sample_during_a_stop_is_the_next_step),
        cmocka_unit_test(test_the_clock_keeps_the_period_after_a_ten_hour_dwell),
        cmocka_unit_test(
            test_the_joint_approach_takes_slowdown_times_its_minimum_and_ends_at_the_target),
        cmocka_unit_test(test_bad_calls_are_refused_and_change_nothing),
#ifdef OG_REAL_FIXED
        cmocka_unit_test(test_fx_samples_are_carried_as_the_compiled_entry_gives_them),
        cmocka_unit_test(test_fx_step_ff_gives_the_step_bit_for_bit_and_the_lead_within_interpolation),
#endif
    };
    return cmocka_run_group_tests_name("motion", tests, NULL, NULL);
}
