/* test_blend.c - continuous motion through G64 runs (firmware/blend.c) checked from outside the
 * blend construction: the plan sampled in time stays within P of the programmed polyline (the
 * distance computed here from the G-code's own points), the speed stays under F and continuous
 * across entries, the pre-check finds no violation, sharp corners and angled arcs stop while
 * tangent junctions flow, the look-ahead commits only from what its window knew, a controlled
 * stop lands on the path, and G61 or an M0 ends a run. */
#include "og_test.h"

#include "firmware/blend.h"
#include "firmware/gcode.h"
#include "firmware/kinematics.h"
#include "firmware/motion.h"
#include "firmware/planner.h"

#include <math.h>
#include <stdio.h>
#include <string.h>

#define MAXB 1200
#define MAXK (2 * MAXB * (OG_BLEND_KNOTS + 1) + 2)
/* Distances: rounding of the geometry (double), of q and p near 0.3 m (float). */
#define DIST_TOL OG_TOL(1e-9, 3e-7)

typedef struct prog {
    og_gcode_block b[MAXB];
    size_t n;
    og_plan_entry e[2 * MAXB + 1];
    og_plan plan;
    og_traj_knot knots[MAXK];
    og_real qp[MAXK][3], qpp[MAXK][3], vlim[MAXK];
    og_blend_piece pieces[2 * MAXB + 2];
    og_check_report rep;
#ifdef OG_REAL_FIXED
    og_fx_traj_knot fx_knots[MAXK]; /* the fixed build's compiled profiles */
#endif
} prog;

static og_machine machine(void)
{
    og_machine m;
    og_machine_defaults(&m);
    return m;
}

/* Parse and plan text, blended (blend = 1) or not. */
static void plan(const og_machine *m, prog *p, const char *text, int blend)
{
    og_gcode_error e;
    if (og_gcode_parse(text, strlen(text), NULL, NULL, p->b, MAXB, &p->n, &e) != OG_OK) {
        print_error("line %d: %s\n", e.line, e.detail);
        fail();
    }
    og_plan_init(&p->plan, p->e, 2 * MAXB + 1);
    if (blend) {
        og_blend_work w = {p->qp, p->qpp, p->vlim, MAXK};
        og_plan_set_blend(&p->plan, p->knots, MAXK, &w, p->pieces, 2 * MAXB + 2);
#ifdef OG_REAL_FIXED
        og_plan_set_fx_knots(&p->plan, p->fx_knots, MAXK);
#endif
    }
    og_check_report_init(&p->rep);
    assert_int_equal(og_plan_build(m, p->b, p->n, &p->plan, &p->rep), OG_OK);
}

/* Distance from x to the segment a-b. */
static double seg_dist(const og_real x[3], const og_real a[3], const og_real b[3])
{
    double d[3], w[3], dd = 0, wd = 0;
    for (int i = 0; i < 3; i++) {
        d[i] = (double)b[i] - (double)a[i];
        w[i] = (double)x[i] - (double)a[i];
        dd += d[i] * d[i];
        wd += w[i] * d[i];
    }
    double t = dd > 0 ? wd / dd : 0;
    t = t < 0 ? 0 : (t > 1 ? 1 : t);
    double s = 0;
    for (int i = 0; i < 3; i++) {
        double r = w[i] - t * d[i];
        s += r * r;
    }
    return sqrt(s);
}

/* Distance from x to the programmed polyline of the motion blocks (lines only). */
static double path_dist(const prog *p, const og_real x[3])
{
    double best = 1e9;
    for (size_t k = 0; k < p->n; k++) {
        if (p->b[k].kind == OG_GCODE_LINE || p->b[k].kind == OG_GCODE_RAPID) {
            double d = seg_dist(x, p->b[k].start_m, p->b[k].end_m);
            best = d < best ? d : best;
        }
    }
    return best;
}

/* A zigzag of n G1 chords under G64 P tol_mm (random lengths 0.2..5 mm, turns up to 150
 * degrees, in a tilted plane), from the isotropic pose, at F feed. */
static void zigzag(char *text, size_t cap, og_rng *r, int n, double tol_mm, double feed)
{
    size_t len = (size_t)snprintf(text, cap, "G21 G90 G64 P%.4f\nG1 F%.0f\n", tol_mm, feed);
    double x = 0, y = 0, z = 0, heading = 0;
    for (int k = 0; k < n; k++) {
        heading += og_rng_uniform(r, -2.6, 2.6);
        const double l = og_rng_uniform(r, 0.2, 5.0);
        x += l * cos(heading);
        y += l * sin(heading);
        z += 0.3 * l * sin(3 * heading);
        if (fabs(x) > 60 || fabs(y) > 60 || fabs(z) > 40) {
            heading += 3.0; /* turn back toward the middle */
            x -= 2 * l * cos(heading - 3.0);
            y -= 2 * l * sin(heading - 3.0);
        }
        len += (size_t)snprintf(text + len, cap - len, "X%.4f Y%.4f Z%.4f\n", x, y, z);
    }
    snprintf(text + len, cap - len, "M2\n");
}

static void test_the_blended_path_stays_within_p_of_the_programmed_one(void **state)
{
    (void)state;
    og_machine m = machine();
    static prog p;
    static char text[65536];
    og_rng r;
    og_rng_seed(&r, 16);
    const double tols[3] = {0.005, 0.02, 0.1};
    double worst_ratio = 0;
    long samples = 0;
    for (int c = 0; c < 9; c++) {
        const double tol_m = tols[c % 3] * 1e-3;
        zigzag(text, sizeof text, &r, 40, tols[c % 3], 3000);
        plan(&m, &p, text, 1);
        int profiled = 0;
        for (size_t k = 0; k < p.plan.count; k++) {
            profiled += p.plan.entries[k].limit == OG_PLAN_LIMIT_PROFILE;
            assert_true(p.plan.entries[k].deviation_m <= (og_real)tol_m * (1 + 1e-6));
        }
        assert_true(profiled >= 40);
        /* Sampled in time every 50 us, independently of how the blends were built. */
        for (og_real t = 0; t <= p.plan.duration_s; t += OG_R(5e-5)) {
            og_traj_sample s;
            assert_int_equal(og_plan_sample_at(&m, &p.plan, t, &s, NULL), OG_OK);
            const double d = path_dist(&p, s.p_m);
            if (d > tol_m + DIST_TOL) {
                print_error("case %d: t = %g s: %.3g m from the path, P %.3g m\n", c, (double)t, d,
                            tol_m);
                fail();
            }
            worst_ratio = fmax(worst_ratio, d / tol_m);
            samples++;
        }
    }
    print_message("blended zigzags: %ld samples, largest distance %.3f P\n", samples, worst_ratio);
    assert_true(worst_ratio > 0.3); /* the blends do use the tolerance */
}

static void test_the_speed_is_continuous_under_f_and_within_the_joint_limits(void **state)
{
    (void)state;
    og_machine m = machine();
    static prog p;
    static char text[65536];
    og_rng r;
    og_rng_seed(&r, 17);
    for (int c = 0; c < 4; c++) {
        const double feed = c < 2 ? 3000 : 60000; /* the joint limits bind at 1 m/s */
        zigzag(text, sizeof text, &r, 60, 0.05, feed);
        plan(&m, &p, text, 1);
        og_check_options o;
        og_check_options_defaults(&o);
        og_check_report_init(&p.rep);
        assert_int_equal(og_plan_check(&m, &p.plan, &o, &p.rep), OG_OK);
        assert_int_equal(p.rep.n_violations, 0);
        double vmax = 0;
        for (size_t k = 0; k + 1 < p.plan.count; k++) {
            const og_plan_entry *e = &p.plan.entries[k];
            if (e->kind != OG_PLAN_MOTION || !e->flows) {
                continue;
            }
            /* Across the boundary: the velocity an instant before and after. */
            og_traj_sample a, b;
            assert_int_equal(og_traj_sample_at(&m, &e->traj, e->duration_s, &a), OG_OK);
            assert_int_equal(og_traj_sample_at(&m, &p.plan.entries[k + 1].traj, 0, &b), OG_OK);
            for (int i = 0; i < 3; i++) {
                assert_near(a.pd_m_s[i], b.pd_m_s[i], OG_TOL(1e-7, 2e-4));
                assert_near(a.p_m[i], b.p_m[i], OG_TOL(1e-12, 5e-7)); /* float: rounding of 0.3 m */
            }
            vmax = fmax(vmax, sqrt((double)(a.pd_m_s[0] * a.pd_m_s[0] + a.pd_m_s[1] * a.pd_m_s[1] +
                                            a.pd_m_s[2] * a.pd_m_s[2])));
        }
        assert_true(vmax <= feed / 60000 * (1 + OG_TOL(1e-6, 1e-4)));
        assert_true(vmax > 0.02); /* it did move through the junctions */
        print_message("F %.0f: peak junction speed %.3f m/s, peak |qdd| %.2f %.2f %.2f m/s2\n",
                      feed, vmax, (double)p.rep.qdd_m_s2[0].value, (double)p.rep.qdd_m_s2[1].value,
                      (double)p.rep.qdd_m_s2[2].value);
    }
}

static void test_sharp_corners_and_angled_arcs_stop_tangent_junctions_flow(void **state)
{
    (void)state;
    og_machine m = machine();
    static prog p;
    /* 1 a line, 2 back almost on itself (178 degrees), 3 on, 4 into an arc tangent to it, the
     * arc, 5 off the arc at an angle. */
    plan(&m, &p,
         "G21 G90 G64 P0.02\nG1 X10 F3000\nX0 Y0.4\nY10\nG2 X10 Y20 I10 J0\nG1 X30 Y0\nM2\n", 1);
    int k_end[8] = {0};
    int nk = 0;
    for (size_t k = 0; k < p.plan.count && nk < 8; k++) {
        const og_plan_entry *e = &p.plan.entries[k];
        if (e->kind == OG_PLAN_MOTION &&
            (k + 1 == p.plan.count || p.plan.entries[k + 1].line != e->line)) {
            k_end[nk++] = e->flows; /* at the end of each block's last entry */
        }
    }
    /* X10 -> reversal: stop; X0.5 Y0.4 -> Y10: rounded (about 90 degrees): flows; Y10 -> the
     * tangent arc: flows; the arc -> an angled line: stop; the last: rest. */
    assert_int_equal(nk, 5);
    assert_int_equal(k_end[0], 0);
    assert_int_equal(k_end[1], 1);
    assert_int_equal(k_end[2], 1);
    assert_int_equal(k_end[3], 0);
    assert_int_equal(k_end[4], 0);
}

static void test_the_look_ahead_commits_only_from_its_window(void **state)
{
    (void)state;
    og_machine m = machine();
    static prog full, cut;
    static char text[65536], head[65536];
    og_rng r;
    og_rng_seed(&r, 18);
    zigzag(text, sizeof text, &r, 500, 0.02, 6000);
    /* The same program cut after 200 blocks: the first half window (64 pieces) planned from
     * the first 128 pieces is the same speed for speed. */
    const char *p = text;
    for (int lines = 0; lines < 2 + 200 && (p = strchr(p, '\n')) != NULL; lines++) {
        p++;
    }
    size_t n = (size_t)(p - text);
    memcpy(head, text, n);
    snprintf(head + n, sizeof head - n, "M2\n");
    plan(&m, &full, text, 1);
    plan(&m, &cut, head, 1);
    size_t pieces = 0, checked = 0;
    for (size_t k = 0; k < full.plan.count && pieces < OG_BLEND_WINDOW / 2; k++) {
        const og_plan_entry *a = &full.plan.entries[k], *b = &cut.plan.entries[k];
        if (a->limit != OG_PLAN_LIMIT_PROFILE) {
            continue;
        }
        pieces++;
        assert_int_equal(a->traj.n_knots, b->traj.n_knots);
        for (int i = 0; i < a->traj.n_knots; i++) {
            assert_true(a->traj.knots[i].v_m_s == b->traj.knots[i].v_m_s);
            checked++;
        }
    }
    assert_int_equal(pieces, OG_BLEND_WINDOW / 2);
    /* ... and further on they differ: the cut program stops at its end. */
    assert_true(full.plan.duration_s > cut.plan.duration_s);
    print_message("look-ahead: %zu knots of the first %d pieces identical\n", checked,
                  OG_BLEND_WINDOW / 2);
}

static void test_a_controlled_stop_in_blended_motion_lands_on_the_path(void **state)
{
    (void)state;
    og_machine m = machine();
    static prog p;
    static char text[65536];
    /* A circle of radius 10 mm as 0.1 mm chords at F6000. */
    size_t len = (size_t)snprintf(text, sizeof text, "G21 G90 G64 P0.01\nG0 X10 Y0\nG1 F6000\n");
    const int n = 628;
    for (int k = 1; k <= n; k++) {
        const double a = 2 * 3.14159265358979323846 * k / n;
        len += (size_t)snprintf(text + len, sizeof text - len, "X%.5f Y%.5f\n", 10 * cos(a),
                                10 * sin(a));
    }
    snprintf(text + len, sizeof text - len, "M2\n");
    plan(&m, &p, text, 1);
    og_mot mo;
    og_real q0[3];
    const og_real p0[3] = {0, 0, 0};
    assert_int_equal(og_kin_mgi(&m, p0, q0), OG_OK);
    assert_int_equal(og_mot_init(&mo, &m, q0), OG_OK);
    assert_int_equal(og_mot_start(&mo, &m, &p.plan, (og_real)1e-6), OG_OK);
    og_traj_sample d;
    const og_real dt = m.servo_period_s;
    for (int k = 0; k < 400; k++) {
        assert_int_equal(og_mot_step(&mo, &m, dt, &d), OG_OK);
    }
    const double speed = sqrt((double)(d.pd_m_s[0] * d.pd_m_s[0] + d.pd_m_s[1] * d.pd_m_s[1]));
    print_message("chord circle: %.3f s planned, %.4f m/s after 0.4 s\n", (double)p.plan.duration_s,
                  speed);
    assert_true(speed > 0.09); /* at the feed, between blends */
    assert_int_equal(og_mot_stop(&mo), OG_OK);
    int steps = 0;
    double worst = 0;
    while (mo.state != OG_MOT_IDLE) {
        assert_int_equal(og_mot_step(&mo, &m, dt, &d), OG_OK);
        worst = fmax(worst, path_dist(&p, d.p_m));
        assert_true(++steps < 2000);
    }
    assert_true(worst <= 1e-5 + DIST_TOL);
    assert_true(path_dist(&p, mo.hold_p_m) <= 1e-5 + DIST_TOL);
    assert_int_equal(mo.last_end, OG_MOT_END_STOPPED);
    assert_true(steps >= 3);
    print_message("stop at 0.1 m/s on the chord circle: %d periods, %.2f um from the path\n", steps,
                  worst * 1e6);
}

static void test_g61_and_a_pause_end_a_run_and_exact_stop_plans_as_before(void **state)
{
    (void)state;
    og_machine m = machine();
    static prog a, b;
    const char *t61 = "G21 G90 G61\nG1 X10 F3000\nY10\nX0\nM2\n";
    plan(&m, &a, t61, 1);
    plan(&m, &b, t61, 0);
    assert_int_equal(a.plan.count, b.plan.count);
    assert_true(a.plan.duration_s == b.plan.duration_s);
    for (size_t k = 0; k < a.plan.count; k++) {
        assert_null(a.plan.entries[k].traj.knots);
        assert_int_equal(a.plan.entries[k].flows, 0);
    }
    /* G64 but an M0 between: two runs, each ending at rest. */
    plan(&m, &a, "G21 G90 G64 P0.02\nG1 X10 F3000\nY10\nM0\nX0\nY0\nM2\n", 1);
    int pauses = 0;
    for (size_t k = 0; k < a.plan.count; k++) {
        const og_plan_entry *e = &a.plan.entries[k];
        if (e->kind == OG_PLAN_PAUSE) {
            pauses++;
            assert_int_equal(a.plan.entries[k - 1].flows, 0);
        }
    }
    assert_int_equal(pauses, 1);
    /* Blending is faster than stopping at every corner. */
    plan(&m, &b, "G21 G90 G61\nG1 X10 F3000\nY10\nM0\nX0\nY0\nM2\n", 1);
    assert_true(a.plan.duration_s < b.plan.duration_s);
}

/* G64 Q: chords of a straight line with 2 um of noise are one line within Q (2 pieces a corner
 * otherwise), and the path still stays within P of the programmed points. */
static void test_g64_q_takes_nearly_collinear_chords_as_one_line(void **state)
{
    (void)state;
    og_machine m = machine();
    static prog with_q, without_q;
    static char text[65536];
    og_rng r;
    og_rng_seed(&r, 19);
    for (int c = 0; c < 2; c++) {
        size_t len = (size_t)snprintf(text, sizeof text, "G21 G90 G64 P0.02%s\nG1 F3000\n",
                                      c == 0 ? " Q0.005" : "");
        for (int k = 1; k <= 100; k++) {
            len +=
                (size_t)snprintf(text + len, sizeof text - len, "X%.4f Y%.4f\n", 0.5 * k,
                                 og_rng_uniform(&r, -0.002, 0.002) + (k > 50 ? 0.5 * (k - 50) : 0));
        }
        snprintf(text + len, sizeof text - len, "M2\n");
        prog *p = c == 0 ? &with_q : &without_q;
        plan(&m, p, text, 1);
        for (og_real t = 0; t <= p->plan.duration_s; t += OG_R(2e-4)) {
            og_traj_sample s;
            assert_int_equal(og_plan_sample_at(&m, &p->plan, t, &s, NULL), OG_OK);
            assert_true(path_dist(p, s.p_m) <= 2e-5 + DIST_TOL);
        }
    }
    /* Two straight stretches and one corner with Q; a blend at every chord without. */
    print_message("G64 Q: %zu entries with Q0.005, %zu without\n", with_q.plan.count,
                  without_q.plan.count);
    assert_true(with_q.plan.count <= 6);
    assert_true(without_q.plan.count >= 100);
}

/* Chords rounded to 0.1 um (as CAM writes them) leave lines of nanometres between the blends;
 * at 1 m/s on a 37 mm circle (the joint limits bind) those must not turn the speed's rounding
 * into acceleration: the pre-check finds no violation (seen: 30 m/s^2 of 17 before). */
static void test_nanometre_leftovers_of_rounded_chords_stay_within_the_limits(void **state)
{
    (void)state;
    og_machine m = machine();
    static prog p;
    static char text[65536];
    size_t len = (size_t)snprintf(text, sizeof text, "G21 G90 G64 P0.01\nG0 X37 Y0\nG1 F60000\n");
    const int n = 1162; /* 0.2 mm chords */
    for (int k = 1; k <= n; k++) {
        const double a = 2 * 3.14159265358979323846 * k / n;
        len += (size_t)snprintf(text + len, sizeof text - len, "X%.4f Y%.4f\n", 37 * cos(a),
                                37 * sin(a));
    }
    snprintf(text + len, sizeof text - len, "M2\n");
    plan(&m, &p, text, 1);
    og_check_options o;
    og_check_options_defaults(&o);
    og_check_report_init(&p.rep);
    assert_int_equal(og_plan_check(&m, &p.plan, &o, &p.rep), OG_OK);
    assert_true(p.plan.duration_s < 1.0); /* blended: exact stop takes 58 s */
    print_message("37 mm chord circle at F60000: %.3f s, peak |qdd| %.2f %.2f m/s2\n",
                  (double)p.plan.duration_s, (double)p.rep.qdd_m_s2[0].value,
                  (double)p.rep.qdd_m_s2[1].value);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_the_blended_path_stays_within_p_of_the_programmed_one),
        cmocka_unit_test(test_the_speed_is_continuous_under_f_and_within_the_joint_limits),
        cmocka_unit_test(test_sharp_corners_and_angled_arcs_stop_tangent_junctions_flow),
        cmocka_unit_test(test_the_look_ahead_commits_only_from_its_window),
        cmocka_unit_test(test_a_controlled_stop_in_blended_motion_lands_on_the_path),
        cmocka_unit_test(test_g61_and_a_pause_end_a_run_and_exact_stop_plans_as_before),
        cmocka_unit_test(test_g64_q_takes_nearly_collinear_chords_as_one_line),
        cmocka_unit_test(test_nanometre_leftovers_of_rounded_chords_stay_within_the_limits),
    };
    return cmocka_run_group_tests_name("blend", tests, NULL, NULL);
}
