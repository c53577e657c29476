/* test_planner.c - blocks -> quintic segments: peaks within the limits under sampling 20x finer
 * than the planner's, the binding limit reached, F binding when tighter, I J K vs R arcs, full
 * circle, dwell and pause entries, sampling the plan; the pre-check catching each violation kind
 * at its line; the examples (thesis circle figures). */
#include "og_test.h"

#include "firmware/gcode.h"
#include "firmware/kinematics.h"
#include "firmware/planner.h"
#include "firmware/trajectory.h"

#include <math.h>
#include <stdio.h>
#include <string.h>

#define PI 3.14159265358979323846
#define MAX_BLOCKS 64

/* The planner finds each segment's peaks from OG_TRAJ_CHECK_SAMPLES samples (then refines
 * them); the tests sample 20 times finer. */
#define N_DENSE (20 * (OG_TRAJ_CHECK_SAMPLES - 1))
/* Planned peaks may pass the limits by rounding only (as in test_trajectory.c). */
#define PEAK_SLACK OG_TOL(1e-9, 2e-6)
/* The binding peak of a minimum-time segment reaches its limit within this. */
#define PEAK_REACH 1e-3
/* Peak path speed of a feed-bound segment against F, relative. */
#define FEED_REL OG_TOL(1e-12, 1e-6)
/* Positions sampled through trigonometry and square roots. */
#define POS_TOL OG_TOL(1e-12, 2e-6)

static og_machine machine(void)
{
    og_machine m;
    og_machine_defaults(&m);
    return m;
}

typedef struct program {
    og_gcode_block b[MAX_BLOCKS];
    size_t n;
    og_plan_entry storage[MAX_BLOCKS + 1];
    og_plan plan;
    og_check_report rep;
    int rc;
} program;

/* Parse text (must succeed) into p's blocks. */
static program *parse_into(const char *text)
{
    static program p;
    og_gcode_error e;
    memset(&p, 0, sizeof p);
    int rc = og_gcode_parse(text, strlen(text), NULL, NULL, p.b, MAX_BLOCKS, &p.n, &e);
    if (rc != OG_OK) {
        char msg[128];
        og_gcode_error_format(&e, msg, sizeof msg);
        print_error("parse error: %s\n", msg);
    }
    assert_int_equal(rc, OG_OK);
    og_plan_init(&p.plan, p.storage, MAX_BLOCKS + 1);
    og_check_report_init(&p.rep);
    return &p;
}

/* Parse and plan; rc = og_plan_build. */
static program *plan_text(const og_machine *m, const char *text)
{
    program *p = parse_into(text);
    p->rc = og_plan_build(m, p->b, p->n, &p->plan, &p->rep);
    return p;
}

/* Parse and pre-check; rc = og_program_check. */
static program *check_text(const og_machine *m, const char *text, og_real bus_load)
{
    program *p = parse_into(text);
    og_check_options o;
    og_check_options_defaults(&o);
    o.bus_load = bus_load;
    p->rc = og_program_check(m, p->b, p->n, &o, &p->plan, &p->rep);
    return p;
}

static int check_both_ways(const og_machine *m, const char *text);

typedef struct peaks {
    double qd[3], qdd[3], pd;
    double tau_pd;
} peaks;

/* Peaks of one motion entry over N_DENSE + 1 evenly spaced times. */
static peaks dense_peaks(const og_machine *m, const og_plan_entry *e)
{
    peaks pk;
    memset(&pk, 0, sizeof pk);
    for (int k = 0; k <= N_DENSE; k++) {
        og_traj_sample s;
        og_real ts = (og_real)((double)e->duration_s * k / N_DENSE);
        assert_int_equal(og_traj_sample_at(m, &e->traj, ts, &s), OG_OK);
        double pd2 = 0;
        for (int i = 0; i < 3; i++) {
            pk.qd[i] = fmax(pk.qd[i], fabs((double)s.qd_m_s[i]));
            pk.qdd[i] = fmax(pk.qdd[i], fabs((double)s.qdd_m_s2[i]));
            pd2 += (double)s.pd_m_s[i] * (double)s.pd_m_s[i];
        }
        if (sqrt(pd2) > pk.pd) {
            pk.pd = sqrt(pd2);
            pk.tau_pd = (double)k / N_DENSE;
        }
    }
    return pk;
}

/* Dense peaks within the limits; returns the largest peak / limit ratio. */
static double assert_within_limits(const og_machine *m, const peaks *pk)
{
    double best = 0;
    for (int i = 0; i < 3; i++) {
        assert_true(pk->qd[i] <= (double)m->qd_max_m_s[i] * (1 + PEAK_SLACK));
        assert_true(pk->qdd[i] <= (double)m->qdd_max_m_s2[i] * (1 + PEAK_SLACK));
        best = fmax(best, pk->qd[i] / (double)m->qd_max_m_s[i]);
        best = fmax(best, pk->qdd[i] / (double)m->qdd_max_m_s2[i]);
    }
    return best;
}

static size_t count_kind(const og_plan *plan, enum og_plan_kind kind)
{
    size_t c = 0;
    for (size_t k = 0; k < plan->count; k++) {
        c += plan->entries[k].kind == kind;
    }
    return c;
}

/* ----- a. segment timing ----- */

static void
test_rapid_segments_never_exceed_the_joint_limits_and_reach_the_binding_one(void **state)
{
    (void)state;
    og_machine m = machine();
    program *p = plan_text(&m, "G0 X150 Y-100 Z50\nG0 X-300 Y100 Z-200\nG0 Z-50\nG28\n");
    assert_int_equal(p->rc, OG_OK);
    assert_int_equal(count_kind(&p->plan, OG_PLAN_MOTION), 4);
    for (size_t k = 0; k < 4; k++) {
        const og_plan_entry *e = &p->plan.entries[k];
        assert_int_equal(e->kind, OG_PLAN_MOTION);
        assert_int_equal(e->traj.kind, OG_TRAJ_LINE);
        assert_int_equal(e->limit, OG_PLAN_LIMIT_JOINT);
        assert_true(e->t_feed_s == 0);
        assert_true(e->duration_s == e->t_joint_s);
        peaks pk = dense_peaks(&m, e);
        assert_near(assert_within_limits(&m, &pk), 1.0, PEAK_REACH);
    }
}

static void test_feed_binds_when_tighter_and_the_peak_path_speed_equals_f(void **state)
{
    (void)state;
    og_machine m = machine();
    /* 600 mm/min = 10 mm/s on a line, 3000 mm/min on an arc. */
    program *p = plan_text(&m, "G1 X100 Y50 F600\nG3 X0 Y150 I-100 J0 F3000\n");
    const double f[2] = {0.01, 0.05};
    assert_int_equal(p->rc, OG_OK);
    for (size_t k = 0; k < 2; k++) {
        const og_plan_entry *e = &p->plan.entries[k];
        assert_int_equal(e->limit, OG_PLAN_LIMIT_FEED);
        assert_true(e->t_feed_s > e->t_joint_s);
        assert_rel(e->duration_s, 15 * (double)e->length_m / (8 * f[k]), OG_TOL(1e-14, 1e-6), 0);
        peaks pk = dense_peaks(&m, e);
        assert_within_limits(&m, &pk);
        assert_rel(pk.pd, f[k], FEED_REL, 0);
        assert_near(pk.tau_pd, 0.5, 1e-3); /* the quintic's peak at mid-time */
    }
    assert_near(p->plan.entries[0].length_m, sqrt(0.1 * 0.1 + 0.05 * 0.05), OG_TOL(1e-15, 1e-7));
    assert_near(p->plan.entries[1].length_m, 0.1 * PI / 2, OG_TOL(1e-15, 1e-7));
}

static void test_joint_limits_bind_when_f_is_high_and_the_path_speed_stays_below_f(void **state)
{
    (void)state;
    og_machine m = machine();
    program *p = plan_text(&m, "G1 X150 F1000000\nG2 X-150 I-150 J0\nG18 G3 X-50 Z-100 R-100\n");
    assert_int_equal(p->rc, OG_OK);
    for (size_t k = 0; k < 3; k++) {
        const og_plan_entry *e = &p->plan.entries[k];
        assert_int_equal(e->limit, OG_PLAN_LIMIT_JOINT);
        assert_true(e->t_joint_s >= e->t_feed_s);
        peaks pk = dense_peaks(&m, e);
        assert_near(assert_within_limits(&m, &pk), 1.0, PEAK_REACH);
        assert_true(pk.pd < 1e6 / 60000.0);
    }
    assert_int_equal(p->plan.entries[1].traj.kind, OG_TRAJ_ARC);
}

static void test_short_segments_last_at_least_the_servo_minimum(void **state)
{
    (void)state;
    og_machine m = machine();
    /* 3 mm at the joint limits takes ~32 ms: 50 periods of 1 ms bind instead; a 4 ms period
     * makes it 0.2 s. Zero-length moves stay at 0. */
    program *p = plan_text(&m, "G0 X3\nG1 X3.5 F60000\nG0 X3.5\nG0 X150\n");
    assert_int_equal(p->rc, OG_OK);
    const og_plan_entry *e = p->plan.entries;
    assert_int_equal(e[0].limit, OG_PLAN_LIMIT_SERVO);
    assert_true(e[0].t_joint_s < 0.04);
    assert_rel(e[0].duration_s, OG_PLAN_MIN_SEGMENT_PERIODS * 1e-3, OG_TOL(1e-12, 1e-6), 0);
    assert_int_equal(e[1].limit, OG_PLAN_LIMIT_SERVO); /* F would give 15 ms */
    assert_rel(e[1].duration_s, og_plan_min_segment_s(&m), OG_TOL(1e-12, 1e-6), 0);
    assert_int_equal(e[2].limit, OG_PLAN_LIMIT_NONE);
    assert_near(e[2].duration_s, 0, 0);
    assert_int_equal(e[3].limit, OG_PLAN_LIMIT_JOINT);
    peaks pk = dense_peaks(&m, &e[0]);
    assert_within_limits(&m, &pk);
    m.servo_period_s = (og_real)4e-3;
    p = plan_text(&m, "G0 X3\n");
    assert_rel(p->plan.entries[0].duration_s, 0.2, 1e-6, 0);
}

static void test_arc_forms_ijk_and_r_give_the_same_segment_and_time(void **state)
{
    (void)state;
    og_machine m = machine();
    og_plan_entry a, b;
    a = plan_text(&m, "G0 X100\nG3 X0 Y100 I-100 F3000\n")->plan.entries[1];
    b = plan_text(&m, "G0 X100\nG3 X0 Y100 R100 F3000\n")->plan.entries[1];
    assert_int_equal(a.traj.kind, OG_TRAJ_ARC);
    assert_int_equal(b.traj.kind, OG_TRAJ_ARC);
    assert_rel(a.duration_s, b.duration_s, OG_TOL(1e-12, 1e-6), 0);
    assert_near(a.traj.radius_m, b.traj.radius_m, OG_TOL(1e-15, 1e-8));
    assert_near(a.traj.sweep_rad, PI / 2, OG_TOL(1e-12, 1e-6));
    assert_near(b.traj.sweep_rad, PI / 2, OG_TOL(1e-12, 1e-6));
    for (int k = 0; k <= 8; k++) {
        og_traj_sample sa, sb;
        assert_int_equal(og_traj_sample_at(&m, &a.traj, a.duration_s * (og_real)k / 8, &sa), OG_OK);
        assert_int_equal(og_traj_sample_at(&m, &b.traj, b.duration_s * (og_real)k / 8, &sb), OG_OK);
        for (int i = 0; i < 3; i++) {
            assert_near(sa.p_m[i], sb.p_m[i], POS_TOL);
            assert_near(sa.q_m[i], sb.q_m[i], POS_TOL);
        }
    }
}

static void test_full_circle_is_one_segment_sweeping_360_degrees(void **state)
{
    (void)state;
    og_machine m = machine();
    program *p = plan_text(&m, "G0 X50\nG2 I-50 F6000\n");
    const og_plan_entry *e = &p->plan.entries[1];
    og_traj_sample s;
    assert_int_equal(p->rc, OG_OK);
    assert_int_equal(e->traj.kind, OG_TRAJ_ARC);
    assert_near(e->traj.sweep_rad, -2 * PI, OG_TOL(1e-15, 1e-6));
    assert_near(e->length_m, 2 * PI * 0.05, OG_TOL(1e-15, 1e-7));
    /* r(1/2) = 1/2: half-way in time is half-way round, (-50, 0). */
    assert_int_equal(og_traj_sample_at(&m, &e->traj, e->duration_s / 2, &s), OG_OK);
    assert_near(s.p_m[0], -0.05, POS_TOL);
    assert_near(s.p_m[1], 0, POS_TOL);
    /* Clockwise: a quarter of the way round (r = 1/4) is at -y. */
    og_real tau_quarter = OG_R(0.3594361647896471); /* r(tau) = 1/4 */
    assert_int_equal(og_traj_sample_at(&m, &e->traj, e->duration_s * tau_quarter, &s), OG_OK);
    assert_near(s.p_m[0], 0, OG_TOL(1e-9, 5e-6));
    assert_near(s.p_m[1], -0.05, OG_TOL(1e-9, 5e-6));
    for (int i = 0; i < 3; i++) {
        assert_near(e->hold_m[i], i == 0 ? 0.05 : 0, POS_TOL); /* back at the start */
    }
    peaks pk = dense_peaks(&m, e);
    assert_within_limits(&m, &pk);
}

/* ----- b. the plan: entries, times, sampling ----- */

static void test_dwell_and_pause_entries_hold_position_and_durations_add_up(void **state)
{
    (void)state;
    og_machine m = machine();
    program *p = plan_text(&m, "G0 X50\nG4 P0.75\nM0\nG1 X0 F3000\nG4 P0.25\nM2\n");
    const og_plan *pl = &p->plan;
    const enum og_plan_kind kinds[] = {OG_PLAN_MOTION, OG_PLAN_DWELL, OG_PLAN_PAUSE,
                                       OG_PLAN_MOTION, OG_PLAN_DWELL, OG_PLAN_END};
    double t = 0;
    assert_int_equal(p->rc, OG_OK);
    assert_int_equal(pl->count, 6);
    for (size_t k = 0; k < 6; k++) {
        assert_int_equal(pl->entries[k].kind, kinds[k]);
        assert_int_equal(pl->entries[k].line, (int)k + 1);
        assert_near(pl->entries[k].start_s, t, OG_TOL(1e-15, 1e-6));
        t += (double)pl->entries[k].duration_s;
    }
    assert_near(pl->entries[1].duration_s, 0.75, 0);
    assert_true(pl->entries[2].duration_s == 0);
    assert_near(pl->entries[4].duration_s, 0.25, 0);
    assert_near(pl->duration_s, t, OG_TOL(1e-15, 1e-6));
    assert_near(pl->duration_s, (double)pl->entries[0].duration_s + 0.75 + 1.875 + 0.25,
                OG_TOL(1e-14, 1e-6));
    assert_near(pl->entries[3].duration_s, 15 * 0.05 / (8 * 0.05), OG_TOL(1e-15, 1e-6));

    /* In the dwell: at rest at (50, 0, 0). */
    og_traj_sample s;
    size_t idx = 99;
    og_real t_dwell = pl->entries[1].start_s + OG_R(0.4);
    assert_int_equal(og_plan_sample_at(&m, pl, t_dwell, &s, &idx), OG_OK);
    assert_int_equal(idx, 1);
    assert_near(s.p_m[0], 0.05, POS_TOL);
    for (int i = 0; i < 3; i++) {
        assert_true(s.qd_m_s[i] == 0 && s.qdd_m_s2[i] == 0 && s.pd_m_s[i] == 0);
    }
    /* Before 0 at the start, after the end at the end, in the END entry. */
    assert_int_equal(og_plan_sample_at(&m, pl, -1, &s, &idx), OG_OK);
    assert_int_equal(idx, 0);
    assert_near(s.p_m[0], 0, POS_TOL);
    assert_int_equal(og_plan_sample_at(&m, pl, pl->duration_s + 5, &s, &idx), OG_OK);
    assert_int_equal(idx, 5);
    assert_near(s.p_m[0], 0, POS_TOL);
    /* In the second motion, half-way. */
    assert_int_equal(
        og_plan_sample_at(&m, pl, pl->entries[3].start_s + pl->entries[3].duration_s / 2, &s, &idx),
        OG_OK);
    assert_int_equal(idx, 3);
    assert_near(s.p_m[0], 0.025, POS_TOL);
    assert_rel(s.pd_m_s[0], -0.05, OG_TOL(1e-12, 1e-6), 0); /* the peak speed is F */
    /* The pause starts where the dwell ends; the motion after it starts at the same time. */
    assert_near(pl->entries[2].start_s, pl->entries[3].start_s, 0);
    assert_int_equal(og_plan_entry_at(pl, pl->entries[2].start_s, &idx), OG_OK);
    assert_int_equal(idx, 3);
    assert_int_equal(og_plan_entry_at(pl, (og_real)NAN, &idx), OG_EINVAL);
}

static void test_the_plan_is_continuous_and_at_rest_at_every_entry_boundary(void **state)
{
    (void)state;
    og_machine m = machine();
    program *p =
        plan_text(&m, "G0 X50\nG17 G2 X0 Y-50 R50 F6000\nG3 X50 Y0 I0 J50\nG4 P0.1\n"
                      "G2 I-50\nG18 G3 X0 Z-50 I-50 K0\nG1 X20 Y20\nG19 G2 Y0 Z-90 R-40\nG28\n");
    const og_plan *pl = &p->plan;
    assert_int_equal(p->rc, OG_OK);
    for (size_t k = 0; k + 1 < pl->count; k++) {
        const og_plan_entry *e = &pl->entries[k];
        og_traj_sample end, next;
        if (e->kind == OG_PLAN_MOTION) {
            assert_int_equal(og_traj_sample_at(&m, &e->traj, e->duration_s, &end), OG_OK);
        } else {
            assert_int_equal(og_plan_sample_at(&m, pl, e->start_s, &end, NULL), OG_OK);
        }
        assert_int_equal(og_plan_sample_at(&m, pl, pl->entries[k + 1].start_s, &next, NULL), OG_OK);
        for (int i = 0; i < 3; i++) {
            assert_near(end.p_m[i], next.p_m[i], POS_TOL);
            assert_near(end.qd_m_s[i], 0, 1e-12);
            assert_near(next.qd_m_s[i], 0, 1e-12);
            assert_near(end.p_m[i], e->hold_m[i], POS_TOL);
        }
    }
}

static void test_entries_keep_their_source_lines_and_an_end_entry_is_appended(void **state)
{
    (void)state;
    og_machine m = machine();
    program *p = plan_text(&m, "\n\nG0 X10\n(c)\nG0 X20\n");
    assert_int_equal(p->plan.count, 3);
    assert_int_equal(p->plan.entries[0].line, 3);
    assert_int_equal(p->plan.entries[1].line, 5);
    assert_int_equal(p->plan.entries[2].kind, OG_PLAN_END);
    assert_int_equal(p->plan.entries[2].line, 5);
    assert_near(p->plan.entries[2].hold_m[0], 0.02, POS_TOL);
    /* Blocks after an END are not planned. */
    p = parse_into("G0 X10\nM2\n");
    p->b[2] = p->b[0];
    p->n = 3;
    assert_int_equal(og_plan_build(&m, p->b, p->n, &p->plan, NULL), OG_OK);
    assert_int_equal(p->plan.count, 2);
    /* An empty program is one END at p = 0. */
    p = plan_text(&m, "");
    assert_int_equal(p->rc, OG_OK);
    assert_int_equal(p->plan.count, 1);
    assert_int_equal(p->plan.entries[0].kind, OG_PLAN_END);
    assert_true(p->plan.duration_s == 0);
}

static void test_bad_arguments_are_refused(void **state)
{
    (void)state;
    og_machine m = machine();
    program *p = parse_into("G0 X10\nG0 X20\n");
    og_plan_entry few[2];
    og_plan small;
    og_traj_sample s;
    size_t idx;
    og_plan_init(&small, few, 2);
    assert_int_equal(og_plan_build(&m, p->b, p->n, &small, NULL), OG_EINVAL); /* needs 3 */
    assert_int_equal(og_plan_build(NULL, p->b, p->n, &p->plan, NULL), OG_EINVAL);
    assert_int_equal(og_plan_build(&m, NULL, 1, &p->plan, NULL), OG_EINVAL);
    p->b[1].end_m[0] = (og_real)NAN;
    assert_int_equal(og_plan_build(&m, p->b, p->n, &p->plan, NULL), OG_EINVAL);
    p->b[1].end_m[0] = OG_R(0.02);
    p->b[1].kind = (enum og_gcode_kind)42;
    assert_int_equal(og_plan_build(&m, p->b, p->n, &p->plan, NULL), OG_EINVAL);
    og_plan_init(&small, NULL, 0);
    assert_int_equal(og_plan_sample_at(&m, &small, 0, &s, &idx), OG_EINVAL); /* empty */
    /* Pre-check options. */
    p = parse_into("G0 X10\n");
    og_check_options o;
    og_check_options_defaults(&o);
    o.bus_load = (og_real)NAN;
    assert_int_equal(og_program_check(&m, p->b, p->n, &o, &p->plan, &p->rep), OG_EINVAL);
    assert_int_equal(p->rep.n_violations, 0);
    o.bus_load = -1;
    assert_int_equal(og_program_check(&m, p->b, p->n, &o, &p->plan, &p->rep), OG_EINVAL);
    o.bus_load = 0;
    o.sample_period_s = -1;
    assert_int_equal(og_program_check(&m, p->b, p->n, &o, &p->plan, &p->rep), OG_EINVAL);
    assert_int_equal(og_program_check(&m, p->b, p->n, NULL, &p->plan, NULL), OG_EINVAL);
    assert_int_equal(og_program_check(&m, p->b, p->n, NULL, &p->plan, &p->rep), OG_OK);
}

/* ----- c. pre-check ----- */

/* The violation of rep at index k: kind, line, err. */
static void assert_violation(const og_check_report *rep, int k, enum og_check_kind kind, int line,
                             int err)
{
    assert_true(k < rep->n_violations);
    const og_check_violation *cv = &rep->violations[k];
    if (cv->kind != kind || cv->line != line || cv->err != err) {
        char msg[160];
        og_check_violation_format(cv, msg, sizeof msg);
        print_error("violation %d: %s (kind %d, line %d, err %d), expected kind %d, line %d, "
                    "err %d\n",
                    k, msg, cv->kind, cv->line, cv->err, kind, line, err);
        fail();
    }
}

static void test_precheck_of_a_clean_program_passes_with_its_duration_and_peaks(void **state)
{
    (void)state;
    og_machine m = machine();
    program *p = check_text(&m, "G0 X100 Y-50\nG1 X-100 F12000\nG2 X100 R100\nG4 P0.2\nG28\n", 0);
    const og_check_report *r = &p->rep;
    assert_int_equal(p->rc, OG_OK);
    assert_int_equal(r->n_violations, 0);
    assert_int_equal(r->n_dropped, 0);
    assert_near(r->duration_s, p->plan.duration_s, 0);
    /* The dense reference: one sample per servo period along the motions, one for each entry
     * at rest; the default samples the motions its bounds prove coarsely, the same verdict. */
    assert_int_equal(check_both_ways(&m, "G0 X100 Y-50\nG1 X-100 F12000\nG2 X100 R100\nG4 P0.2\n"
                                         "G28\n"),
                     OG_OK);
    {
        og_check_options o;
        static og_check_report dense;
        og_check_options_defaults(&o);
        o.dense = 1;
        og_plan_init(&p->plan, p->storage, MAX_BLOCKS + 1);
        assert_int_equal(og_program_check(&m, p->b, p->n, &o, &p->plan, &dense), OG_OK);
        assert_true(dense.n_samples >= (long)((dense.duration_s - 0.2) / m.servo_period_s));
        p = check_text(&m, "G0 X100 Y-50\nG1 X-100 F12000\nG2 X100 R100\nG4 P0.2\nG28\n", 0);
        assert_true(r->n_samples < dense.n_samples);
    }
    assert_near(r->force_limit_n, 4500, 0);
    for (int i = 0; i < 3; i++) {
        assert_true(r->qd_m_s[i].value <= m.qd_max_m_s[i] * (1 + PEAK_SLACK));
        assert_true(r->qdd_m_s2[i].value <= m.qdd_max_m_s2[i] * (1 + PEAK_SLACK));
        assert_true(r->force_n[i].value > 0 && r->force_n[i].value <= r->force_limit_n);
        assert_true(r->qd_m_s[i].t_s >= 0 && r->qd_m_s[i].t_s <= r->duration_s);
    }
    /* The z drive carries at least the weight, (15 + 2 + 20 + 6) kg g = 421.8 N. */
    assert_true(r->force_n[2].value >= 421.8);
    /* Rapids are bound by the joint limits: the acceleration peaks reach 17 m/s^2 on a rapid
     * line (1, 5), within the servo-period sampling. */
    double best = 0;
    int line = 0;
    for (int i = 0; i < 3; i++) {
        if (r->qdd_m_s2[i].value > best) {
            best = r->qdd_m_s2[i].value;
            line = r->qdd_m_s2[i].line;
        }
    }
    assert_near(best, 17, 17 * 1e-3);
    assert_true(line == 1 || line == 5);
    /* The reported peaks are those of dense sampling, within the servo sampling's error. */
    for (size_t k = 0; k < p->plan.count; k++) {
        const og_plan_entry *e = &p->plan.entries[k];
        if (e->kind != OG_PLAN_MOTION) {
            continue;
        }
        peaks pk = dense_peaks(&m, e);
        for (int i = 0; i < 3; i++) {
            assert_true(r->qd_m_s[i].value >= pk.qd[i] * (1 - 1e-3));
        }
    }
}

static void test_precheck_reports_each_line_leaving_the_workspace_at_that_line(void **state)
{
    (void)state;
    og_machine m = machine();
    /* Line 3 comes back from outside: a consequence of line 2, not reported. */
    program *p = check_text(&m, "G0 X100\nG0 X200\nG0 X0\nG0 Y-330\nG0 Y0\nG1 X150 F600\n", 0);
    const og_check_report *r = &p->rep;
    assert_int_equal(p->rc, OG_EWORKSPACE);
    assert_int_equal(r->n_violations, 2);
    assert_violation(r, 0, OG_CHECK_PATH, 2, OG_EWORKSPACE);
    assert_int_equal(r->violations[0].v.constraint, OG_CONSTRAINT_WORKSPACE_MAX);
    assert_int_equal(r->violations[0].v.axis, 0);
    assert_true(r->violations[0].v.value > m.workspace_max_m[0]);
    /* At program time, within line 2's segment (which starts when line 1 ends). */
    assert_true(r->violations[0].v.t_s > p->plan.entries[1].start_s);
    assert_violation(r, 1, OG_CHECK_PATH, 4, OG_EWORKSPACE);
    assert_int_equal(r->violations[1].v.constraint, OG_CONSTRAINT_WORKSPACE_MIN);
    assert_int_equal(r->violations[1].v.axis, 1);
    /* The failing entries cannot run. */
    assert_int_equal(p->plan.err, OG_EWORKSPACE);
    assert_int_equal(p->plan.entries[1].err, OG_EWORKSPACE);
    assert_int_equal(p->plan.entries[2].err, OG_EWORKSPACE);
    assert_int_equal(p->plan.entries[5].err, OG_OK);
    og_traj_sample s;
    assert_int_equal(og_plan_sample_at(&m, &p->plan, p->plan.entries[1].start_s, &s, NULL),
                     OG_EWORKSPACE);
    assert_int_equal(og_plan_sample_at(&m, &p->plan, 0, &s, NULL), OG_EWORKSPACE);
}

static void test_precheck_reports_the_joint_range_with_a_narrower_range_config(void **state)
{
    (void)state;
    og_machine m = machine();
    m.q_max_m[0] = OG_R(0.9); /* x = 150 mm needs q_x = 0.925 m, inside the cube */
    program *p = check_text(&m, "G0 X100\nG1 X150 F6000\nG0 X0\nG0 Y150\n", 0);
    const og_check_report *r = &p->rep;
    assert_int_equal(p->rc, OG_EJOINTRANGE);
    assert_int_equal(r->n_violations, 1);
    assert_violation(r, 0, OG_CHECK_PATH, 2, OG_EJOINTRANGE);
    assert_int_equal(r->violations[0].v.constraint, OG_CONSTRAINT_JOINT_MAX);
    assert_int_equal(r->violations[0].v.axis, 0);
    assert_true(r->violations[0].v.limit == m.q_max_m[0]);
    /* The default machine takes it. */
    og_machine d = machine();
    assert_int_equal(check_text(&d, "G0 X100\nG1 X150 F6000\nG0 X0\nG0 Y150\n", 0)->rc, OG_OK);
}

static void test_precheck_reports_transmission_with_a_narrower_transmission_config(void **state)
{
    (void)state;
    og_machine m = machine();
    m.transmission_min = OG_R(0.8);
    m.transmission_max = OG_R(1.25);
    program *p = check_text(&m, "G0 X100\nG0 X150 Y150 Z150\n", 0);
    const og_check_report *r = &p->rep;
    assert_int_equal(p->rc, OG_ETRANSMISSION);
    assert_int_equal(r->n_violations, 1);
    assert_violation(r, 0, OG_CHECK_PATH, 2, OG_ETRANSMISSION);
    assert_true(r->violations[0].v.constraint == OG_CONSTRAINT_TRANSMISSION_MAX ||
                r->violations[0].v.constraint == OG_CONSTRAINT_TRANSMISSION_MIN);
}

static void test_precheck_reports_the_drive_force_over_a_low_limit_at_its_line(void **state)
{
    (void)state;
    og_machine m = machine();
    m.force_max_permille = OG_R(400.0); /* 600 N: slow moves pass, a rapid at 17 m/s^2 not */
    program *p = check_text(&m, "G1 X50 F600\nG0 X150\nG1 X100 F600\n", 0);
    const og_check_report *r = &p->rep;
    int found_x = 0;
    assert_int_equal(p->rc, OG_EFORCE);
    assert_near(r->force_limit_n, 600, 1e-9);
    assert_true(r->n_violations >= 1);
    for (int k = 0; k < r->n_violations; k++) {
        assert_violation(r, k, OG_CHECK_DRIVE_FORCE, 2, OG_EFORCE);
        assert_true(r->violations[k].v.value > 600);
        assert_near(r->violations[k].v.limit, 600, 1e-9);
        assert_true(r->violations[k].v.t_s >= p->plan.entries[1].start_s &&
                    r->violations[k].v.t_s <= p->plan.entries[2].start_s);
        found_x |= r->violations[k].v.axis == 0;
    }
    assert_true(found_x);
    assert_int_equal(r->force_n[0].line, 2);
    assert_true(r->force_n[0].value > 600);
    /* The plan itself is fine: only the drives cannot follow it. */
    assert_int_equal(p->plan.err, OG_OK);
}

static void test_precheck_checks_the_holding_force_at_rest(void **state)
{
    (void)state;
    og_machine m = machine();
    m.force_max_permille = OG_R(200.0); /* 300 N: below the weight on z */
    program *p = check_text(&m, "G4 P1\n", 0);
    const og_check_report *r = &p->rep;
    assert_int_equal(p->rc, OG_EFORCE);
    assert_true(r->n_violations >= 1);
    assert_violation(r, 0, OG_CHECK_DRIVE_FORCE, 1, OG_EFORCE);
    assert_int_equal(r->violations[0].v.axis, 2);
    assert_near(r->violations[0].v.value, (15 + 2 + 20 + 6) * 9.81, OG_TOL(1e-9, 1e-3));
}

static void test_precheck_refuses_an_illegal_start_position_without_motion(void **state)
{
    (void)state;
    og_machine m = machine();
    const og_real start[3] = {OG_R(0.25), 0, 0}; /* x > 182.7 mm */
    og_gcode_block b[4];
    og_gcode_error e;
    size_t n;
    og_plan_entry storage[5];
    og_plan plan;
    og_check_report rep;
    assert_int_equal(og_gcode_parse("G4 P1\n", 6, start, NULL, b, 4, &n, &e), OG_OK);
    og_plan_init(&plan, storage, 5);
    assert_int_equal(og_program_check(&m, b, n, NULL, &plan, &rep), OG_EWORKSPACE);
    assert_int_equal(rep.n_violations, 1);
    assert_violation(&rep, 0, OG_CHECK_PATH, 1, OG_EWORKSPACE);
    assert_int_equal(rep.violations[0].v.constraint, OG_CONSTRAINT_WORKSPACE_MAX);
}

static void test_precheck_catches_a_segment_timed_too_short_for_the_joint_limits(void **state)
{
    (void)state;
    og_machine m = machine();
    /* A planner bug simulated: the rapid's duration halved after planning (x4 acceleration,
     * x2 speed). The pre-check's own sampling finds it. */
    program *p = plan_text(&m, "G0 X150\nG0 X-150\n");
    og_check_report rep;
    assert_int_equal(p->rc, OG_OK);
    og_plan_entry *e = &p->plan.entries[1];
    e->traj.t_f_s /= 2;
    e->duration_s /= 2;
    og_check_report_init(&rep);
    int rc = og_plan_check(&m, &p->plan, NULL, &rep);
    assert_true(rc == OG_EJOINTSPEED || rc == OG_EJOINTACCEL);
    /* The binding limit is now exceeded 2x (speed) or 4x (acceleration). */
    double worst = 0;
    assert_true(rep.n_violations >= 1);
    for (int k = 0; k < rep.n_violations; k++) {
        const og_check_violation *cv = &rep.violations[k];
        assert_int_equal(cv->line, 2);
        assert_true(cv->kind == OG_CHECK_JOINT_SPEED || cv->kind == OG_CHECK_JOINT_ACCEL);
        assert_true(cv->v.limit == (cv->kind == OG_CHECK_JOINT_SPEED ? m.qd_max_m_s[cv->v.axis]
                                                                     : m.qdd_max_m_s2[cv->v.axis]));
        worst = fmax(worst, (double)(cv->v.value / cv->v.limit) /
                                (cv->kind == OG_CHECK_JOINT_SPEED ? 2 : 4));
    }
    assert_near(worst, 1, 2e-3);
}

static void test_precheck_refuses_a_bus_load_above_one(void **state)
{
    (void)state;
    og_machine m = machine();
    program *p = check_text(&m, "G0 X10\n", OG_R(1.2));
    const og_check_report *r = &p->rep;
    assert_int_equal(p->rc, OG_EINVAL);
    assert_int_equal(r->n_violations, 1);
    assert_violation(r, 0, OG_CHECK_BUS_LOAD, 0, OG_EINVAL);
    assert_near(r->violations[0].v.value, 1.2, OG_TOL(1e-15, 1e-7));
    assert_near(r->violations[0].v.limit, 1, 0);
    assert_int_equal(check_text(&m, "G0 X10\n", OG_R(1.0))->rc, OG_OK);
    assert_int_equal(check_text(&m, "G0 X10\n", OG_R(0.69))->rc, OG_OK);
}

static void test_precheck_collects_violations_sorted_by_line_up_to_the_maximum(void **state)
{
    (void)state;
    og_machine m = machine();
    /* Each full circle about x = 150 mm reaches x = 300 mm and comes back to the start: 40
     * independent violations. */
    char text[40 * 20 + 1];
    size_t len = 0;
    for (int k = 0; k < 40; k++) {
        len += (size_t)snprintf(text + len, sizeof text - len, "G2 I150 F60000\n");
    }
    program *p = check_text(&m, text, 0);
    const og_check_report *r = &p->rep;
    assert_int_equal(p->rc, OG_EWORKSPACE);
    assert_int_equal(r->n_violations, OG_CHECK_MAX_VIOLATIONS);
    assert_int_equal(r->n_dropped, 40 - OG_CHECK_MAX_VIOLATIONS);
    for (int k = 0; k < r->n_violations; k++) {
        assert_violation(r, k, OG_CHECK_PATH, k + 1, OG_EWORKSPACE);
    }
    /* Different kinds together: the bus first, then by line. */
    m.force_max_permille = OG_R(400.0);
    p = check_text(&m, "G1 X50 F600\nG0 X150\nG0 X250\nG1 X0 F600\n", 2);
    r = &p->rep;
    assert_violation(r, 0, OG_CHECK_BUS_LOAD, 0, OG_EINVAL);
    assert_violation(r, r->n_violations - 1, OG_CHECK_PATH, 3, OG_EWORKSPACE);
    assert_true(r->n_violations >= 3);
    for (int k = 1; k < r->n_violations - 1; k++) {
        assert_violation(r, k, OG_CHECK_DRIVE_FORCE, 2, OG_EFORCE);
    }
    assert_int_equal(p->rc, OG_EINVAL); /* the first violation's code */
}

static void test_violation_format_names_line_constraint_axis_value_and_time(void **state)
{
    (void)state;
    char buf[160];
    og_check_violation cv;
    memset(&cv, 0, sizeof cv);
    cv.kind = OG_CHECK_DRIVE_FORCE;
    cv.err = OG_EFORCE;
    cv.line = 3;
    og_violation_set(&cv.v, OG_EFORCE, OG_CONSTRAINT_NONE, 2, OG_R(812.25), OG_R(600.0));
    cv.v.t_s = OG_R(1.5);
    og_check_violation_format(&cv, buf, sizeof buf);
    assert_string_equal(buf, "line 3: drive force, axis z: 812.25 N > 600 N at t = 1.5 s");
    cv.kind = OG_CHECK_PATH;
    cv.err = OG_EWORKSPACE;
    cv.line = 12;
    og_violation_set(&cv.v, OG_EWORKSPACE, OG_CONSTRAINT_WORKSPACE_MAX, 0, OG_R(0.2),
                     OG_R(0.18267));
    cv.v.t_s = OG_R(0.25);
    og_check_violation_format(&cv, buf, sizeof buf);
    assert_string_equal(buf, "line 12: workspace max, axis x: 0.2 m > 0.18267 m at t = 0.25 s");
    cv.kind = OG_CHECK_BUS_LOAD;
    cv.err = OG_EINVAL;
    cv.line = 0;
    og_violation_set(&cv.v, OG_EINVAL, OG_CONSTRAINT_NONE, -1, OG_R(1.25), 1);
    assert_int_equal(og_check_violation_format(&cv, buf, 6), strlen("bus load 1.25 > 1"));
    assert_string_equal(buf, "bus l");
    og_check_violation_format(&cv, buf, sizeof buf);
    assert_string_equal(buf, "bus load 1.25 > 1");
    assert_string_equal(og_check_kind_name(OG_CHECK_JOINT_ACCEL), "joint acceleration");
    assert_string_equal(og_check_kind_name((enum og_check_kind)0), "unknown check");
}

/* ----- d. the examples ----- */

static char file_text[1 << 16];

/* Read examples/NAME (the tests run from the repository root, as make check does). */
static size_t read_example(const char *name)
{
    char path[256];
    snprintf(path, sizeof path, "examples/%s", name);
    FILE *f = fopen(path, "rb");
    if (f == NULL) {
        print_error("cannot open %s (run the tests from the repository root)\n", path);
        fail();
    }
    size_t n = fread(file_text, 1, sizeof file_text - 1, f);
    fclose(f);
    file_text[n] = '\0';
    return n;
}

static void test_thesis_circle_example_is_the_thesis_path_in_1_5_s(void **state)
{
    (void)state;
    og_machine m = machine();
    read_example("thesis_circle.ngc");
    program *p = check_text(&m, file_text, 0);
    const og_plan *pl = &p->plan;
    assert_int_equal(p->rc, OG_OK);
    assert_int_equal(pl->count, 4);
    /* A rapid from the isotropic pose to centre + (R, 0, 0), 0.5 s of dwell (the thesis run's
     * hold before the path), the arc, M30. */
    const og_plan_entry *g0 = &pl->entries[0], *arc = &pl->entries[2];
    assert_int_equal(g0->source, OG_GCODE_RAPID);
    assert_int_equal(pl->entries[1].kind, OG_PLAN_DWELL);
    assert_rel(pl->entries[1].duration_s, 0.5, 1e-12, 0);
    assert_int_equal(arc->source, OG_GCODE_ARC);
    assert_int_equal(pl->entries[3].kind, OG_PLAN_END);
    og_thesis_circle c;
    og_thesis_circle_defaults(&c);
    for (int i = 0; i < 3; i++) {
        assert_near(arc->traj.centre_m[i], c.centre_m[i], OG_TOL(1e-15, 1e-7));
        assert_near(g0->hold_m[i], c.centre_m[i] + (i == 0 ? c.radius_m : 0), OG_TOL(1e-15, 1e-7));
    }
    assert_near(arc->traj.radius_m, c.radius_m, OG_TOL(1e-15, 1e-7));
    assert_near(arc->traj.sweep_rad, c.sweep_rad, OG_TOL(1e-12, 1e-6));
    /* One quintic over the arc, timed by F at 1.5 s; the joint limits alone would allow less. */
    assert_int_equal(arc->limit, OG_PLAN_LIMIT_FEED);
    assert_rel(arc->duration_s, 1.5, 1e-6, 0);
    assert_true(arc->t_joint_s < arc->duration_s);
    /* The same path as the core's thesis circle, at the same fraction of its time. */
    og_traj thesis;
    assert_int_equal(og_traj_thesis_circle(&m, &c, &thesis, NULL), OG_OK);
    for (int k = 0; k <= 100; k++) {
        og_traj_sample a, b;
        og_real tau = (og_real)k / 100;
        assert_int_equal(og_plan_sample_at(&m, pl, arc->start_s + tau * arc->duration_s, &a, NULL),
                         OG_OK);
        assert_int_equal(og_traj_sample_at(&m, &thesis, tau * thesis.t_f_s, &b), OG_OK);
        for (int i = 0; i < 3; i++) {
            assert_near(a.p_m[i], b.p_m[i], OG_TOL(1e-12, 5e-6));
            assert_near(a.qd_m_s[i], b.qd_m_s[i], OG_TOL(1e-6, 1e-4));
        }
    }
    peaks pk = dense_peaks(&m, arc);
    assert_within_limits(&m, &pk);
    assert_rel(pk.pd, 53014.376 / 60000, FEED_REL, 0);
    print_message("thesis_circle.ngc: duration %.6f s (G0 %.6f s, arc %.6f s, joint minimum "
                  "%.6f s); arc peaks |qd| %.4f %.4f %.4f m/s, |qdd| %.4f %.4f %.4f m/s^2, "
                  "|pd| %.4f m/s; program peaks |F| %.1f %.1f %.1f N\n",
                  (double)pl->duration_s, (double)g0->duration_s, (double)arc->duration_s,
                  (double)arc->t_joint_s, pk.qd[0], pk.qd[1], pk.qd[2], pk.qdd[0], pk.qdd[1],
                  pk.qdd[2], pk.pd, (double)p->rep.force_n[0].value,
                  (double)p->rep.force_n[1].value, (double)p->rep.force_n[2].value);
}

static void test_examples_parse_and_pass_the_precheck_but_out_of_workspace(void **state)
{
    (void)state;
    og_machine m = machine();
    const char *good[] = {"thesis_circle.ngc", "square_dwell.ngc", "planes_arcs.ngc",
                          "inch_pause.ngc"};
    for (size_t k = 0; k < sizeof good / sizeof good[0]; k++) {
        read_example(good[k]);
        program *p = check_text(&m, file_text, OG_R(0.69));
        if (p->rc != OG_OK) {
            print_error("%s: pre-check %d\n", good[k], p->rc);
        }
        assert_int_equal(p->rc, OG_OK);
        assert_true(p->plan.duration_s > 0);
    }
    read_example("out_of_workspace.ngc");
    program *p = check_text(&m, file_text, OG_R(0.69));
    assert_int_equal(p->rc, OG_EWORKSPACE);
    assert_int_equal(p->rep.n_violations, 2);
    assert_violation(&p->rep, 0, OG_CHECK_PATH, 5, OG_EWORKSPACE);
    assert_violation(&p->rep, 1, OG_CHECK_PATH, 7, OG_EWORKSPACE);
}

/* ----- the pre-check's speed: the bounds against the dense reference ----- */

/* Peaks of the default pre-check against the dense one (every motion sampled each period):
 * the coarse samples of proven entries give them within this, relative. */
#define COARSE_PEAK_REL 2e-3

/* Check text on m both ways; the verdict and violations must be the same, the peaks within
 * COARSE_PEAK_REL. Returns the default run's code. */
static int check_both_ways(const og_machine *m, const char *text)
{
    static og_check_report dense;
    static program q;
    og_check_options o;
    program *p = parse_into(text);
    og_check_options_defaults(&o);
    o.dense = 1;
    q = *p;
    og_plan_init(&q.plan, q.storage, MAX_BLOCKS + 1);
    int rc_dense = og_program_check(m, q.b, q.n, &o, &q.plan, &dense);
    o.dense = 0;
    p->rc = og_program_check(m, p->b, p->n, &o, &p->plan, &p->rep);
    const og_check_report *r = &p->rep;
    assert_int_equal(p->rc, rc_dense);
    assert_int_equal(r->n_violations, dense.n_violations);
    assert_int_equal(r->n_dropped, dense.n_dropped);
    for (int k = 0; k < r->n_violations; k++) {
        const og_check_violation *a = &r->violations[k], *b = &dense.violations[k];
        assert_int_equal(a->kind, b->kind);
        assert_int_equal(a->line, b->line);
        assert_int_equal(a->err, b->err);
        assert_int_equal(a->v.axis, b->v.axis);
        assert_int_equal(a->v.constraint, b->v.constraint);
        assert_true(a->v.value == b->v.value && a->v.t_s == b->v.t_s);
    }
    assert_true(r->n_samples <= dense.n_samples);
    for (int i = 0; i < 3; i++) {
        assert_rel(r->qd_m_s[i].value, dense.qd_m_s[i].value, COARSE_PEAK_REL, 1e-9);
        assert_rel(r->qdd_m_s2[i].value, dense.qdd_m_s2[i].value, COARSE_PEAK_REL, 1e-9);
        assert_rel(r->force_n[i].value, dense.force_n[i].value, COARSE_PEAK_REL, 1e-9);
    }
    assert_rel(r->path_speed_m_s.value, dense.path_speed_m_s.value, COARSE_PEAK_REL, 1e-9);
    return p->rc;
}

/* Largest and smallest singular value of J at p. */
static void transmission_at(const og_machine *m, const og_real p[3], og_real *hi, og_real *lo)
{
    og_real q[3], j[3][3], sg[3];
    assert_int_equal(og_kin_mgi(m, p, q), OG_OK);
    assert_int_equal(og_kin_jac(m, p, q, j), OG_OK);
    assert_int_equal(og_kin_singular_values(j, sg), OG_OK);
    *hi = sg[0];
    *lo = sg[2];
}

static void test_fast_precheck_gives_the_dense_verdicts_near_every_limit(void **state)
{
    (void)state;
    og_machine m = machine();
    char text[512];
    /* The face x = max, less half a micrometre (the text's rounding, float's too). */
    const double face_mm = 1000 * (double)m.workspace_max_m[0] - 0.0005;
    /* The examples. */
    const char *ex[] = {"thesis_circle.ngc", "square_dwell.ngc", "planes_arcs.ngc",
                        "inch_pause.ngc", "out_of_workspace.ngc"};
    for (size_t k = 0; k < sizeof ex / sizeof ex[0]; k++) {
        read_example(ex[k]);
        check_both_ways(&m, file_text);
    }
    /* A line along the face x = max: accepted; 1.5 um beyond: refused at that line. */
    snprintf(text, sizeof text, "G0 X%.6f Y-100\nG1 Y50 F3000\nG1 X%.6f Y60\nG1 X0\n", face_mm,
             face_mm + 0.001);
    assert_int_equal(check_both_ways(&m, text), OG_EWORKSPACE);
    assert_int_equal(parse_into(text)->n, 4);
    program *p = check_text(&m, text, 0);
    assert_int_equal(p->rep.n_violations, 1);
    assert_violation(&p->rep, 0, OG_CHECK_PATH, 3, OG_EWORKSPACE);
    snprintf(text, sizeof text, "G0 X%.6f Y-100\nG1 Y50 F3000\nG1 X0\n", face_mm);
    assert_int_equal(check_both_ways(&m, text), OG_OK);
    /* An arc towards the lower corner whose transmission factors pass a bound in its middle
     * only: the bound set between the ends' and the middle's value refuses it, at its line. */
    const og_real ends[2][3] = {{OG_R(-0.2), OG_R(-0.3), OG_R(-0.3)},
                                {OG_R(-0.3), OG_R(-0.2), OG_R(-0.3)}};
    const og_real mid[3] = {OG_R(-0.2 - 0.1 / sqrt(2.0)), OG_R(-0.2 - 0.1 / sqrt(2.0)),
                            OG_R(-0.3)};
    og_real e_hi[2], e_lo[2], m_hi, m_lo;
    transmission_at(&m, ends[0], &e_hi[0], &e_lo[0]);
    transmission_at(&m, ends[1], &e_hi[1], &e_lo[1]);
    transmission_at(&m, mid, &m_hi, &m_lo);
    og_machine mt = m;
    if (m_hi > og_fmax(e_hi[0], e_hi[1])) {
        mt.transmission_max = (m_hi + og_fmax(e_hi[0], e_hi[1])) / 2;
    } else {
        assert_true(m_lo < og_fmin(e_lo[0], e_lo[1]));
        mt.transmission_min = (m_lo + og_fmin(e_lo[0], e_lo[1])) / 2;
    }
    const char *arc = "G0 X-200 Y-300 Z-300\nG2 X-300 Y-200 I0 J100 F2000\nG0 X0 Y0 Z0\n";
    assert_int_equal(check_both_ways(&mt, arc), OG_ETRANSMISSION);
    p = check_text(&mt, arc, 0);
    assert_violation(&p->rep, 0, OG_CHECK_PATH, 2, OG_ETRANSMISSION);
    assert_int_equal(check_both_ways(&m, arc), OG_OK);
    /* Long fast moves: the joint limits bind (searched and sampled densely), and a drive limit
     * they pass is found at its line. */
    const char *fast = "G0 X-300 Y-300 Z-300\nG0 X180 Y180 Z180\nG1 X0 Y0 Z0 F100000\n";
    assert_int_equal(check_both_ways(&m, fast), OG_OK);
    og_machine mf = m;
    mf.force_max_permille = OG_R(400.0);
    assert_int_equal(check_both_ways(&mf, fast), OG_EFORCE);
    /* A short CAM-like run of G1 and small arcs at the feed, far from every limit. */
    assert_int_equal(check_both_ways(&m, "G0 X-100 Y-100 Z-50\nG1 X-99.5 F800\nG1 X-97 F2500\n"
                                         "G2 X-95 R2 F1500\nG1 X-94.9 F5000\nG3 X-94 Y-99 R1\n"
                                         "G1 X-90 F600\nG0 Z0\n"),
                     OG_OK);
}

/* A helix block as the interpreter will give it: p(a) = centre + r (cos a u + sin a v) +
 * (a / sweep) helix n, from start. */
static og_gcode_block helix_block(int line, const og_real c[3], og_real r, og_real sweep,
                                  og_real helix, og_real feed_m_s)
{
    og_gcode_block b;
    memset(&b, 0, sizeof b);
    b.kind = OG_GCODE_ARC;
    b.line = line;
    b.plane = 17;
    b.n_word = -1;
    b.u[0] = 1;
    b.v[1] = 1;
    b.radius_m = r;
    b.sweep_rad = sweep;
    b.helix_m = helix;
    b.feed_m_s = feed_m_s;
    for (int i = 0; i < 3; i++) {
        b.centre_m[i] = c[i];
        b.start_m[i] = c[i] + r * b.u[i];
    }
    b.end_m[0] = c[0] + r * og_cos(sweep);
    b.end_m[1] = c[1] + r * og_sin(sweep);
    b.end_m[2] = c[2] + helix;
    b.aux.spindle = 3;
    b.aux.spindle_rpm = 12000;
    b.aux.tool = 2;
    b.aux.coolant = OG_GCODE_FLOOD;
    b.aux.path_mode = 64;
    return b;
}

static void test_multi_turn_helix_is_planned_and_checked_with_its_block_aux(void **state)
{
    (void)state;
    og_machine m = machine();
    static og_gcode_block b[3];
    static og_plan_entry st[4];
    static og_check_report rep;
    og_plan plan;
    const og_real c[3] = {OG_R(-0.05), OG_R(-0.05), OG_R(-0.2)};
    /* Three turns of 20 mm radius, 30 mm up, at F 3000 mm/min; then a fast one at F 60 m/min
     * the joint limits bind; then M30. */
    b[0] = helix_block(1, c, OG_R(0.02), OG_R(6.0) * (og_real)PI, OG_R(0.03), OG_R(0.05));
    b[1] = helix_block(2, c, OG_R(0.02), OG_R(-6.0) * (og_real)PI, OG_R(0.03), OG_R(1.0));
    b[1].start_m[2] = b[0].end_m[2];
    b[1].centre_m[2] = b[0].end_m[2];
    b[1].end_m[2] = b[0].end_m[2] + OG_R(0.03);
    b[1].aux.tool = 5;
    memset(&b[2], 0, sizeof b[2]);
    b[2].kind = OG_GCODE_END;
    b[2].line = 3;
    for (int i = 0; i < 3; i++) {
        b[2].start_m[i] = b[2].end_m[i] = b[1].end_m[i];
    }
    b[2].aux = b[1].aux;
    og_plan_init(&plan, st, 4);
    og_check_options o;
    og_check_options_defaults(&o);
    assert_int_equal(og_program_check(&m, b, 3, &o, &plan, &rep), OG_OK);
    assert_int_equal(plan.count, 3);
    const og_plan_entry *e = &plan.entries[0];
    double len = sqrt(pow(0.02 * 6 * PI, 2) + 0.03 * 0.03);
    assert_rel(e->length_m, len, OG_TOL(1e-14, 1e-6), 0);
    assert_int_equal(e->limit, OG_PLAN_LIMIT_FEED);
    assert_rel(e->duration_s, 15 * len / (8 * 0.05), OG_TOL(1e-14, 1e-6), 0);
    /* The feed applies along the helix: peak path speed = F. */
    peaks pk = dense_peaks(&m, e);
    assert_rel(pk.pd, 0.05, FEED_REL, 0);
    assert_within_limits(&m, &pk);
    /* The fast one is joint-bound: the binding peak reaches its limit. */
    e = &plan.entries[1];
    assert_int_equal(e->limit, OG_PLAN_LIMIT_JOINT);
    pk = dense_peaks(&m, e);
    assert_near(assert_within_limits(&m, &pk), 1.0, PEAK_REACH);
    /* Each entry ends where its block does (the axial travel included). */
    for (int k = 0; k < 2; k++) {
        for (int i = 0; i < 3; i++) {
            assert_near(plan.entries[k].hold_m[i], b[k].end_m[i], POS_TOL);
        }
    }
    /* Every entry carries its block's aux. */
    assert_int_equal(plan.entries[0].aux.tool, 2);
    assert_int_equal(plan.entries[1].aux.tool, 5);
    assert_int_equal(plan.entries[2].aux.tool, 5);
    assert_int_equal(plan.entries[0].aux.spindle, 3);
    assert_near(plan.entries[0].aux.spindle_rpm, 12000, 0);
    assert_int_equal(plan.entries[0].aux.coolant, OG_GCODE_FLOOD);
    assert_int_equal(plan.entries[0].aux.path_mode, 64);
    /* A helix climbing out of the cube is refused at its line. */
    b[0].helix_m = OG_R(0.45);
    b[0].end_m[2] = c[2] + b[0].helix_m;
    b[1] = b[2];
    og_plan_init(&plan, st, 4);
    assert_int_equal(og_program_check(&m, b, 2, &o, &plan, &rep), OG_EWORKSPACE);
    assert_int_equal(rep.violations[0].line, 1);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(
            test_rapid_segments_never_exceed_the_joint_limits_and_reach_the_binding_one),
        cmocka_unit_test(test_feed_binds_when_tighter_and_the_peak_path_speed_equals_f),
        cmocka_unit_test(test_joint_limits_bind_when_f_is_high_and_the_path_speed_stays_below_f),
        cmocka_unit_test(test_short_segments_last_at_least_the_servo_minimum),
        cmocka_unit_test(test_arc_forms_ijk_and_r_give_the_same_segment_and_time),
        cmocka_unit_test(test_full_circle_is_one_segment_sweeping_360_degrees),
        cmocka_unit_test(test_dwell_and_pause_entries_hold_position_and_durations_add_up),
        cmocka_unit_test(test_the_plan_is_continuous_and_at_rest_at_every_entry_boundary),
        cmocka_unit_test(test_entries_keep_their_source_lines_and_an_end_entry_is_appended),
        cmocka_unit_test(test_bad_arguments_are_refused),
        cmocka_unit_test(test_precheck_of_a_clean_program_passes_with_its_duration_and_peaks),
        cmocka_unit_test(test_precheck_reports_each_line_leaving_the_workspace_at_that_line),
        cmocka_unit_test(test_precheck_reports_the_joint_range_with_a_narrower_range_config),
        cmocka_unit_test(test_precheck_reports_transmission_with_a_narrower_transmission_config),
        cmocka_unit_test(test_precheck_reports_the_drive_force_over_a_low_limit_at_its_line),
        cmocka_unit_test(test_precheck_checks_the_holding_force_at_rest),
        cmocka_unit_test(test_precheck_refuses_an_illegal_start_position_without_motion),
        cmocka_unit_test(test_precheck_catches_a_segment_timed_too_short_for_the_joint_limits),
        cmocka_unit_test(test_precheck_refuses_a_bus_load_above_one),
        cmocka_unit_test(test_precheck_collects_violations_sorted_by_line_up_to_the_maximum),
        cmocka_unit_test(test_violation_format_names_line_constraint_axis_value_and_time),
        cmocka_unit_test(test_thesis_circle_example_is_the_thesis_path_in_1_5_s),
        cmocka_unit_test(test_examples_parse_and_pass_the_precheck_but_out_of_workspace),
        cmocka_unit_test(test_fast_precheck_gives_the_dense_verdicts_near_every_limit),
        cmocka_unit_test(test_multi_turn_helix_is_planned_and_checked_with_its_block_aux),
    };
    return cmocka_run_group_tests_name("planner", tests, NULL, NULL);
}
