/* test_fx_traj.c - the fixed-point sampling of motions (firmware/fx_traj.c) against the og_real
 * reference og_traj_sample_at (firmware/trajectory.c), motion by motion: a joint move, lines
 * across the cube, the thesis circle, a helix of 3 turns, arcs crossing angle 0 both ways, a
 * line of 86 400 s sampled near its end, a profiled helix longer than og_fx_len's 4 m, and the
 * entries of blended G64 runs built by the planner. Each is sampled at 0, t_f, before 0, beyond
 * t_f and at 1000 random instants (a profile also at its knots); the same instant goes to both
 * (og_fx_traj_time_from_s is exact to 15 ps).
 *
 * Targets: p and q within 0.1 encoder increment (1.04e-7 m), pd and qd within 2e-6 m/s, pdd and
 * qdd within 2e-4 m/s^2. In the float build the reference itself is float and errs by up to
 * 1.2 increments in p and q (its quintic loses ~1e-6 relative to cancellation in
 * 10 - 15 tau + 6 tau^2; a helix's angle of 19 rad rounds at 1.9e-6 rad) and 4e-6 m/s in the
 * rates, so there the tolerances are 2 increments and 1e-5 m/s (OG_TOL). */
#include "og_test.h"

#include "firmware/blend.h"
#include "firmware/fx_traj.h"
#include "firmware/gcode.h"
#include "firmware/kinematics.h"
#include "firmware/planner.h"

#include <math.h>
#include <stdio.h>
#include <string.h>

#define INC_M (1.0 / 960000.0)
#define POS_TOL OG_TOL(0.1 * INC_M, 2.0 * INC_M)
#define VEL_TOL OG_TOL(2e-6, 1e-5)
#define ACC_TOL OG_TOL(2e-4, 2e-4)
#define N_RANDOM 1000

/* Worst absolute error of each quantity over a set of samples (m, m/s, m/s^2). */
typedef struct worst {
    double e[6]; /* p, pd, pdd, q, qd, qdd */
    double t_s[6];
    long n;
} worst;

static const char *const quantity[6] = {"p", "pd", "pdd", "q", "qd", "qdd"};

static og_machine machine(void)
{
    og_machine m;
    og_machine_defaults(&m);
    return m;
}

static og_fx_kin_model kin_model(const og_machine *m)
{
    og_fx_kin_model k;
    assert_int_equal(og_fx_kin_model_init(m, &k), OG_OK);
    return k;
}

/* Largest |fixed - reference| over three components. */
static double diff3(const int32_t *fx, int frac, const og_real *ref)
{
    double d = 0;
    for (int i = 0; i < 3; i++) {
        d = fmax(d, fabs((double)og_fx_to_real(fx[i], frac) - (double)ref[i]));
    }
    return d;
}

static void raise_worst(worst *w, int j, double e, og_real t_s)
{
    if (e > w->e[j]) {
        w->e[j] = e;
        w->t_s[j] = (double)t_s;
    }
}

/* One instant: the reference and the fixed sample (k NULL: the path only, og_fx_traj_path_at). */
static void compare_at(const og_machine *m, const og_fx_kin_model *k, const og_traj *t,
                       const og_fx_traj *f, og_real t_s, worst *w)
{
    og_traj_sample ref;
    og_fx_time tf;
    assert_int_equal(og_traj_sample_at(m, t, t_s, &ref), OG_OK);
    assert_int_equal(og_fx_traj_time_from_s(t_s, &tf), OG_OK);
    if (k == NULL) {
        og_fx_len x[3];
        og_fx_vel xd[3];
        og_fx_acc xdd[3];
        assert_int_equal(og_fx_traj_path_at(f, tf, x, xd, xdd), OG_OK);
        const int j = t->kind == OG_TRAJ_JOINT ? 3 : 0;
        const og_real *rx = j ? ref.q_m : ref.p_m, *rxd = j ? ref.qd_m_s : ref.pd_m_s;
        const og_real *rxdd = j ? ref.qdd_m_s2 : ref.pdd_m_s2;
        raise_worst(w, j, diff3(x, OG_FX_LEN_FRAC, rx), t_s);
        raise_worst(w, j + 1, diff3(xd, OG_FX_VEL_FRAC, rxd), t_s);
        raise_worst(w, j + 2, diff3(xdd, OG_FX_ACC_FRAC, rxdd), t_s);
    } else {
        og_fx_sample s;
        assert_int_equal(og_fx_traj_sample(k, f, tf, &s), OG_OK);
        raise_worst(w, 0, diff3(s.p, OG_FX_LEN_FRAC, ref.p_m), t_s);
        raise_worst(w, 1, diff3(s.pd, OG_FX_VEL_FRAC, ref.pd_m_s), t_s);
        raise_worst(w, 2, diff3(s.pdd, OG_FX_ACC_FRAC, ref.pdd_m_s2), t_s);
        raise_worst(w, 3, diff3(s.q, OG_FX_LEN_FRAC, ref.q_m), t_s);
        raise_worst(w, 4, diff3(s.qd, OG_FX_VEL_FRAC, ref.qd_m_s), t_s);
        raise_worst(w, 5, diff3(s.qdd, OG_FX_ACC_FRAC, ref.qdd_m_s2), t_s);
    }
    w->n++;
}

/* t compiled, then sampled at 0, t_f, before 0, beyond t_f, at its knots, at N_RANDOM random
 * instants and (near_end) at 1000 instants 1 ms apart before t_f. */
static void compare_motion(const og_machine *m, const og_fx_kin_model *k, const og_traj *t,
                           og_rng *r, int near_end, worst *w)
{
    static og_fx_traj_knot knots[64];
    og_fx_traj f;
    assert_int_equal(og_fx_traj_compile(t, &f, knots, 64), OG_OK);
    const og_real tf = t->t_f_s;
    const og_real fixed_instants[] = {
        0, tf, -OG_R(1e-3), -OG_R(10.0), tf + OG_R(1e-3), tf + OG_R(100.0)};
    for (size_t i = 0; i < sizeof fixed_instants / sizeof fixed_instants[0]; i++) {
        compare_at(m, k, t, &f, fixed_instants[i], w);
    }
    for (int i = 0; t->knots != NULL && i < t->n_knots; i++) {
        compare_at(m, k, t, &f, t->knots[i].t_s, w);
    }
    for (int i = 0; i < N_RANDOM; i++) {
        compare_at(m, k, t, &f, (og_real)og_rng_uniform(r, 0, (double)tf), w);
    }
    for (int i = 0; near_end && i < 1000; i++) {
        compare_at(m, k, t, &f, tf - (og_real)i * OG_R(1e-3), w);
    }
}

/* Print the worst errors (positions in increments) and check them against the targets; k NULL:
 * only the path's own quantities (p for LINE and ARC, q for JOINT) were compared. */
static void report(const char *name, const worst *w)
{
    print_message("%-28s %6ld samples: p %.4f q %.4f inc, pd %.2e qd %.2e m/s, pdd %.2e qdd "
                  "%.2e m/s2\n",
                  name, w->n, w->e[0] / INC_M, w->e[3] / INC_M, w->e[1], w->e[4], w->e[2], w->e[5]);
    const double tol[6] = {POS_TOL, VEL_TOL, ACC_TOL, POS_TOL, VEL_TOL, ACC_TOL};
    for (int j = 0; j < 6; j++) {
        if (w->e[j] > tol[j]) {
            print_error("%s: %s off by %.3g at t = %.9g s (tolerance %.3g)\n", name, quantity[j],
                        w->e[j], w->t_s[j], tol[j]);
            fail();
        }
    }
}

/* ----- the motions ----- */

/* The cube's corner c (bit i set: the upper end on axis i), shrunk by margin_m. */
static void corner(const og_machine *m, int c, og_real margin_m, og_real p[3])
{
    for (int i = 0; i < 3; i++) {
        p[i] = (c >> i) & 1 ? m->workspace_max_m[i] - margin_m : m->workspace_min_m[i] + margin_m;
    }
}

static void joint_move(const og_machine *m, og_traj *t)
{
    og_real p0[3], p1[3], q0[3], q1[3];
    corner(m, 0, OG_R(0.01), p0);
    corner(m, 7, OG_R(0.01), p1);
    assert_int_equal(og_kin_mgi(m, p0, q0), OG_OK);
    assert_int_equal(og_kin_mgi(m, p1, q1), OG_OK);
    assert_int_equal(og_traj_joint_init(m, q0, q1, 0, t, NULL), OG_OK);
}

static void line_across(const og_machine *m, int c, og_real t_f_s, og_traj *t)
{
    og_real p0[3], p1[3];
    corner(m, c, OG_R(0.001), p0);
    corner(m, 7 - c, OG_R(0.001), p1);
    assert_int_equal(og_traj_line_init(m, p0, p1, t_f_s, t, NULL), OG_OK);
}

static void thesis_circle(const og_machine *m, og_traj *t)
{
    og_thesis_circle c;
    og_thesis_circle_defaults(&c);
    assert_int_equal(og_traj_thesis_circle(m, &c, t, NULL), OG_OK);
}

/* Three turns of radius 0.08 m about z, rising 0.1 m. */
static void helix_3_turns(const og_machine *m, og_traj *t)
{
    const og_real c[3] = {OG_R(-0.07), OG_R(-0.07), OG_R(-0.12)};
    const og_real u[3] = {1, 0, 0}, v[3] = {0, 1, 0};
    assert_int_equal(og_traj_helix_init(m, c, u, v, OG_R(0.08), OG_R(0.3), OG_R(6.0) * OG_PI,
                                        OG_R(0.1), 0, t, NULL),
                     OG_OK);
}

/* Twenty turns of radius 0.05 m about x, 0.2 m long (6.3 m of path), under the quintic law. */
static void helix_20_turns(const og_machine *m, og_traj *t)
{
    const og_real c[3] = {OG_R(-0.07), OG_R(-0.07), OG_R(-0.17)};
    const og_real u[3] = {0, 1, 0}, v[3] = {0, 0, 1};
    assert_int_equal(
        og_traj_helix_init(m, c, u, v, OG_R(0.05), 0, OG_R(40.0) * OG_PI, OG_R(0.2), 0, t, NULL),
        OG_OK);
}

/* An arc in a tilted plane across angle 0: dir > 0 from -1 rad to +1.2 rad, dir < 0 from
 * 0.4 rad down through 0 and -pi to -3.5 rad. */
static void arc_across_zero(const og_machine *m, int dir, og_traj *t)
{
    const og_real c[3] = {OG_R(-0.06), OG_R(-0.08), OG_R(-0.05)};
    const og_real u[3] = {OG_R(0.8), OG_R(0.6), 0}, v[3] = {OG_R(-0.36), OG_R(0.48), OG_R(0.8)};
    const og_real a0 = dir > 0 ? OG_R(-1.0) : OG_R(0.4), sweep = dir > 0 ? OG_R(2.2) : OG_R(-3.9);
    assert_int_equal(og_traj_arc_init(m, c, u, v, OG_R(0.12), a0, sweep, 0, t, NULL), OG_OK);
}

/* A helix of 20 turns (6.3 m of path, beyond og_fx_len's 4 m) under a speed profile: up to
 * 0.2 m/s over 0.1 m, cruise, down to rest over the last 0.1 m. */
static og_traj_knot long_helix_knots[4];

static void long_helix_profile(og_traj *t)
{
    const og_real c[3] = {OG_R(-0.07), OG_R(-0.07), OG_R(-0.17)};
    const og_real u[3] = {0, 1, 0}, v[3] = {0, 0, 1}; /* about x */
    const og_real r = OG_R(0.05), sweep = OG_R(40.0) * OG_PI, h = OG_R(0.2);
    assert_int_equal(og_traj_helix_shape(c, u, v, r, sweep, h, t), OG_OK);
    const og_real len = og_sqrt(r * sweep * r * sweep + h * h), vc = OG_R(0.2);
    og_traj_knot *k = long_helix_knots;
    k[0] = (og_traj_knot){0, 0, 0};
    k[1] = (og_traj_knot){OG_R(0.1), vc, OG_R(1.0)};
    k[2] = (og_traj_knot){len - OG_R(0.1), vc, OG_R(1.0) + (len - OG_R(0.2)) / vc};
    k[3] = (og_traj_knot){len, 0, k[2].t_s + OG_R(1.0)};
    t->knots = k;
    t->n_knots = 4;
    t->length_m = len;
    t->t_f_s = k[3].t_s;
}

/* ----- tests ----- */

static void test_fx_path_of_every_kind_is_within_the_targets_of_og_traj(void **state)
{
    (void)state;
    og_machine m = machine();
    og_rng r;
    og_rng_seed(&r, 171);
    og_traj t;
    struct {
        const char *name;
        int kind;
    } cases[] = {{"joint move (q)", 0},   {"line across the cube", 1},   {"thesis circle", 2},
                 {"helix of 3 turns", 3}, {"arc across 0, ccw", 4},      {"arc across 0, cw", 5},
                 {"line of 86 400 s", 6}, {"profiled 20-turn helix", 7}, {"helix of 20 turns", 8}};
    for (size_t c = 0; c < sizeof cases / sizeof cases[0]; c++) {
        worst w = {0};
#ifdef OG_REAL_FLOAT
        if (cases[c].kind == 8) {
            continue; /* a float angle of 126 rad is 6 increments off itself: not a reference */
        }
#endif
        switch (cases[c].kind) {
        case 0:
            joint_move(&m, &t);
            break;
        case 1:
            line_across(&m, 1, 0, &t);
            break;
        case 2:
            thesis_circle(&m, &t);
            break;
        case 3:
            helix_3_turns(&m, &t);
            break;
        case 4:
        case 5:
            arc_across_zero(&m, cases[c].kind == 4 ? 1 : -1, &t);
            break;
        case 6:
            line_across(&m, 2, OG_R(86400.0), &t);
            break;
        case 7:
            long_helix_profile(&t);
            break;
        default:
            helix_20_turns(&m, &t);
            break;
        }
        compare_motion(&m, NULL, &t, &r, cases[c].kind == 6, &w);
        report(cases[c].name, &w);
    }
}

static void test_fx_sample_of_a_joint_move_is_within_the_targets(void **state)
{
    (void)state;
    og_machine m = machine();
    og_fx_kin_model k = kin_model(&m);
    og_rng r;
    og_rng_seed(&r, 172);
    og_traj t;
    worst w = {0};
    joint_move(&m, &t);
    compare_motion(&m, &k, &t, &r, 0, &w);
    report("joint move", &w);
}

/* og_fx_traj_sample_after along the corner-to-corner joint move at 1 ms (each sample from the one
 * a period before, as og_mot_step_ff_fx's nodes): q, qd, qdd bit for bit og_fx_traj_sample's; p
 * within a unit of Q2.29, pd within 3e-7 m/s and pdd within 2e-5 m/s^2 (J of a pose within half
 * an encoder increment); a line (not JOINT), no previous sample and a period of 2^-4 s or more
 * give og_fx_traj_sample's bit for bit. */
static void test_fx_sample_after_keeps_the_joint_state_and_the_pose_to_a_unit(void **state)
{
    (void)state;
    og_machine m = machine();
    og_fx_kin_model k = kin_model(&m);
    og_traj t, line;
    joint_move(&m, &t);
    line_across(&m, 3, 0, &line);
    og_fx_traj f, fl;
    assert_int_equal(og_fx_traj_compile(&t, &f, NULL, 0), OG_OK);
    assert_int_equal(og_fx_traj_compile(&line, &fl, NULL, 0), OG_OK);
    const og_fx_time T = (og_fx_time)1000 << OG_FX_TIME_FRAC;
    const uint32_t t_q32 = 4294967u; /* 1 ms in Q0.32 s */
    double diff[3] = {0, 0, 0};
    og_fx_sample prev, a, h, b;
    assert_int_equal(og_fx_traj_sample(&k, &f, 0, &prev), OG_OK);
    int n = 0;
    for (og_fx_time tt = T; tt < f.t_f; tt += T, n++) {
        assert_int_equal(og_fx_traj_sample(&k, &f, tt, &a), OG_OK);
        assert_int_equal(og_fx_traj_sample_after(&k, &f, tt, &prev, t_q32, &h), OG_OK);
        assert_memory_equal(a.q, h.q, sizeof a.q);
        assert_memory_equal(a.qd, h.qd, sizeof a.qd);
        assert_memory_equal(a.qdd, h.qdd, sizeof a.qdd);
        for (int i = 0; i < 3; i++) {
            diff[0] = fmax(diff[0], fabs(og_fx_to_real(a.p[i] - h.p[i], OG_FX_LEN_FRAC)));
            diff[1] = fmax(diff[1], fabs(og_fx_to_real(a.pd[i] - h.pd[i], OG_FX_VEL_FRAC)));
            diff[2] = fmax(diff[2], fabs(og_fx_to_real(a.pdd[i] - h.pdd[i], OG_FX_ACC_FRAC)));
        }
        /* The others: og_fx_traj_sample's own. */
        assert_int_equal(og_fx_traj_sample_after(&k, &f, tt, NULL, t_q32, &b), OG_OK);
        assert_memory_equal(&a, &b, sizeof a);
        assert_int_equal(og_fx_traj_sample_after(&k, &f, tt, &prev, (uint32_t)1 << 28, &b), OG_OK);
        assert_memory_equal(&a, &b, sizeof a);
        if (tt < fl.t_f) {
            og_fx_sample la, lb;
            assert_int_equal(og_fx_traj_sample(&k, &fl, tt, &la), OG_OK);
            assert_int_equal(og_fx_traj_sample_after(&k, &fl, tt, &la, t_q32, &lb), OG_OK);
            assert_memory_equal(&la, &lb, sizeof la);
        }
        prev = h; /* the next from this one, as the nodes chain */
    }
    print_message("joint move, %d periods from the last: p within %.3g m, pd %.3g m/s, pdd %.3g "
                  "m/s^2 of og_fx_traj_sample's\n",
                  n, diff[0], diff[1], diff[2]);
    assert_true(n > 100);
    assert_true(diff[0] <= ldexp(1.0, -OG_FX_LEN_FRAC));
    assert_true(diff[1] <= 3e-7);
    assert_true(diff[2] <= 2e-5);
    /* The start is taken: the rates of J at it differ from the closed form's somewhere. */
    assert_true(diff[1] > 0 || diff[2] > 0);
}

/* Moving or not, as og_traj_sample_at has it: 15 ps into a line and a joint move, and as little
 * before their end as og_real tells apart (rates far below the formats' resolution), every
 * moving joint has a non-zero qd or qdd, the joint a
 * JOINT move keeps fixed has none, and at 0 and t_f (rest) all are zero. */
static void test_fx_sample_a_hair_into_a_motion_is_moving_where_the_og_real_one_is(void **state)
{
    (void)state;
    og_machine m = machine();
    og_fx_kin_model k = kin_model(&m);
    og_fx_traj_knot knots[4];
    og_violation v;
    og_traj line, joint;
    const og_real p0[3] = {0.02, -0.03, 0.01}, p1[3] = {0.08, -0.06, -0.05};
    assert_int_equal(og_traj_line_init(&m, p0, p1, 0, &line, &v), OG_OK);
    og_real q0[3], q1[3];
    assert_int_equal(og_kin_mgi(&m, p0, q0), OG_OK);
    for (int i = 0; i < 3; i++) {
        q1[i] = q0[i];
    }
    q1[0] += OG_R(0.05); /* y and z stay */
    assert_int_equal(og_traj_joint_init(&m, q0, q1, 0, &joint, &v), OG_OK);
    const og_traj *motions[2] = {&line, &joint};
    for (int n = 0; n < 2; n++) {
        og_fx_traj f;
        og_fx_sample s;
        og_traj_sample ref;
        assert_int_equal(og_fx_traj_compile(motions[n], &f, knots, 4), OG_OK);
        /* Just before the end: one unit, or the og_real time just below t_f where og_real cannot
         * tell t_f - 1 unit from t_f (float: its ulp at 0.1 s is 7 ns). */
#ifdef OG_REAL_FLOAT
        const og_real below_s = nextafterf(motions[n]->t_f_s, 0.0f);
#else
        const og_real below_s = nextafter(motions[n]->t_f_s, 0.0);
#endif
        og_fx_time below;
        assert_int_equal(og_fx_traj_time_from_s(below_s, &below), OG_OK);
        const og_fx_time at[3] = {1, below < f.t_f - 1 ? below : f.t_f - 1, 0};
        for (int a = 0; a < 3; a++) {
            assert_int_equal(og_fx_traj_sample(&k, &f, at[a], &s), OG_OK);
            const og_real t_s = (og_real)((double)at[a] / 65536.0 * 1e-6);
            assert_int_equal(og_traj_sample_at(&m, motions[n], a == 2 ? 0 : t_s, &ref), OG_OK);
            for (int i = 0; i < 3; i++) {
                const bool ref_moving = ref.qd_m_s[i] != 0 || ref.qdd_m_s2[i] != 0;
                const bool fx_moving = s.qd[i] != 0 || s.qdd[i] != 0;
                assert_true(fx_moving == ref_moving);
                assert_true(fx_moving == (a < 2 && (n == 0 || i == 0)));
            }
        }
    }
}

static void test_fx_sample_of_lines_across_the_cube_is_within_the_targets(void **state)
{
    (void)state;
    og_machine m = machine();
    og_fx_kin_model k = kin_model(&m);
    og_rng r;
    og_rng_seed(&r, 173);
    og_traj t;
    worst w = {0};
    /* The four diagonals, then random chords of the cube. */
    for (int c = 0; c < 4; c++) {
        line_across(&m, c, 0, &t);
        compare_motion(&m, &k, &t, &r, 0, &w);
    }
    for (int n = 0; n < 8; n++) {
        og_real p0[3], p1[3];
        og_test_random_pose(&r, &m, 0.0, p0);
        og_test_random_pose(&r, &m, 0.0, p1);
        assert_int_equal(og_traj_line_init(&m, p0, p1, 0, &t, NULL), OG_OK);
        compare_motion(&m, &k, &t, &r, 0, &w);
    }
    report("12 lines across the cube", &w);
}

static void test_fx_sample_of_the_thesis_circle_is_within_the_targets(void **state)
{
    (void)state;
    og_machine m = machine();
    og_fx_kin_model k = kin_model(&m);
    og_rng r;
    og_rng_seed(&r, 174);
    og_traj t;
    worst w = {0};
    thesis_circle(&m, &t);
    compare_motion(&m, &k, &t, &r, 0, &w);
    report("thesis circle", &w);
}

static void test_fx_sample_of_a_helix_of_3_turns_is_within_the_targets(void **state)
{
    (void)state;
    og_machine m = machine();
    og_fx_kin_model k = kin_model(&m);
    og_rng r;
    og_rng_seed(&r, 175);
    og_traj t;
    worst w = {0};
    helix_3_turns(&m, &t);
    compare_motion(&m, &k, &t, &r, 0, &w);
    report("helix of 3 turns", &w);
}

static void test_fx_sample_of_arcs_crossing_angle_0_is_within_the_targets(void **state)
{
    (void)state;
    og_machine m = machine();
    og_fx_kin_model k = kin_model(&m);
    og_rng r;
    og_rng_seed(&r, 176);
    og_traj t;
    worst w = {0};
    arc_across_zero(&m, 1, &t);
    compare_motion(&m, &k, &t, &r, 0, &w);
    arc_across_zero(&m, -1, &t);
    compare_motion(&m, &k, &t, &r, 0, &w);
    report("arcs across angle 0", &w);
}

static void test_fx_sample_of_a_line_of_86400_s_is_within_the_targets_near_its_end(void **state)
{
    (void)state;
    og_machine m = machine();
    og_fx_kin_model k = kin_model(&m);
    og_rng r;
    og_rng_seed(&r, 177);
    og_traj t;
    worst w = {0};
    line_across(&m, 3, OG_R(86400.0), &t);
    compare_motion(&m, &k, &t, &r, 1, &w);
    report("line of 86 400 s", &w);
    /* At t_f and beyond: the compiled end point exactly, at rest. */
    og_fx_traj f;
    og_fx_time t_end;
    og_fx_sample a;
    assert_int_equal(og_fx_traj_compile(&t, &f, NULL, 0), OG_OK);
    assert_int_equal(og_fx_traj_time_from_s(t.t_f_s, &t_end), OG_OK);
    for (int n = 0; n < 2; n++) {
        assert_int_equal(og_fx_traj_sample(&k, &f, t_end + n * t_end, &a), OG_OK);
        for (int i = 0; i < 3; i++) {
            assert_int_equal(a.p[i], f.x1[i]);
            assert_int_equal(a.pd[i], 0);
            assert_int_equal(a.pdd[i], 0);
        }
    }
}

static void test_fx_sample_of_a_profiled_helix_longer_than_4_m_is_within_the_targets(void **state)
{
    (void)state;
    og_machine m = machine();
    og_fx_kin_model k = kin_model(&m);
    og_rng r;
    og_rng_seed(&r, 178);
    og_traj t;
    worst w = {0};
    long_helix_profile(&t);
    assert_true(t.length_m > 4);
    compare_motion(&m, &k, &t, &r, 0, &w);
    report("profiled 20-turn helix", &w);
}

/* ----- blended G64 runs (built by the planner as tests/firmware/test_blend.c does) ----- */

#define MAXB 64
#define MAXK (2 * MAXB * (OG_BLEND_KNOTS + 1) + 2)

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
    og_fx_traj_knot fx_knots[MAXK];
    bool with_fx_knots; /* plan_blended gives the plan fx_knots */
#endif
} prog;

static void plan_blended(const og_machine *m, prog *p, const char *text)
{
    og_gcode_error e;
    if (og_gcode_parse(text, strlen(text), NULL, NULL, p->b, MAXB, &p->n, &e) != OG_OK) {
        print_error("line %d: %s\n", e.line, e.detail);
        fail();
    }
    og_plan_init(&p->plan, p->e, 2 * MAXB + 1);
    og_blend_work w = {p->qp, p->qpp, p->vlim, MAXK};
    og_plan_set_blend(&p->plan, p->knots, MAXK, &w, p->pieces, 2 * MAXB + 2);
#ifdef OG_REAL_FIXED
    if (p->with_fx_knots) {
        og_plan_set_fx_knots(&p->plan, p->fx_knots, MAXK);
    }
#endif
    og_check_report_init(&p->rep);
    assert_int_equal(og_plan_build(m, p->b, p->n, &p->plan, &p->rep), OG_OK);
}

static void test_fx_sample_of_blended_g64_runs_is_within_the_targets(void **state)
{
    (void)state;
    og_machine m = machine();
    og_fx_kin_model k = kin_model(&m);
    static prog p;
    static char text[4096];
    og_rng r;
    og_rng_seed(&r, 179);
    worst w = {0};
    int profiled_lines = 0, profiled_arcs = 0;
    /* Lines with rounded corners, a tangent arc, an angled helical arc of 3 turns, at a feed
     * (F3000) and where the joint limits bind (F60000). */
    const char *body = "G1 X10\nX20 Y10\nX20 Y20\nG2 X30 Y30 I10 J0\nG1 X40 Y30\n"
                       "G3 X40 Y50 Z10 I0 J10 P3\nG1 X0 Y0 Z0\nX-20 Y5 Z-20\nX-40 Y-30\nM2\n";
    const int feeds[2] = {3000, 60000};
    for (int c = 0; c < 2; c++) {
        snprintf(text, sizeof text, "G21 G90 G64 P0.02\nG1 F%d\n%s", feeds[c], body);
        plan_blended(&m, &p, text);
        for (size_t e = 0; e < p.plan.count; e++) {
            const og_plan_entry *pe = &p.plan.entries[e];
            if (pe->kind != OG_PLAN_MOTION) {
                continue;
            }
            if (pe->traj.knots != NULL) {
                profiled_lines += pe->traj.kind == OG_TRAJ_LINE;
                profiled_arcs += pe->traj.kind == OG_TRAJ_ARC;
            }
            compare_motion(&m, &k, &pe->traj, &r, 0, &w);
        }
    }
    print_message("blended runs: %d profiled lines, %d profiled arcs\n", profiled_lines,
                  profiled_arcs);
    assert_true(profiled_lines >= 8);
    assert_true(profiled_arcs >= 4); /* corner blends, the tangent arc, the helix */
    report("blended G64 runs", &w);
}

#ifdef OG_REAL_FIXED
/* The entries' fixed forms compiled by og_plan_build sample bit for bit as the og_traj compiled
 * at each sample (the supervisor's fallback), and the held poses are the fixed MGI's. */
static void check_plan_fx(const og_fx_kin_model *k, const prog *p, bool profiles_compiled)
{
    static og_fx_traj_knot knots[MAXK];
    int profiles = 0;
    for (size_t j = 0; j < p->plan.count; j++) {
        const og_plan_entry *e = &p->plan.entries[j];
        const bool profile = e->kind == OG_PLAN_MOTION && e->traj.knots != NULL;
        profiles += profile;
        if (profile && !profiles_compiled) {
            assert_false(e->fx_ok);
            continue;
        }
        assert_true(e->fx_ok);
        og_fx_time d;
        assert_int_equal(og_fx_traj_time_from_s(e->duration_s, &d), OG_OK);
        assert_true(e->fx_duration == d);
        og_fx_len q[3];
        bool ok = true;
        og_fx_len hp[3];
        for (int i = 0; i < 3; i++) {
            hp[i] = og_fx_from_real(e->hold_m[i], OG_FX_LEN_FRAC, &ok);
        }
        assert_true(ok);
        assert_int_equal(og_fx_kin_mgi(k, hp, q), OG_OK);
        assert_memory_equal(e->fx_hold_p, hp, sizeof hp);
        assert_memory_equal(e->fx_hold_q, q, sizeof q);
        if (e->kind != OG_PLAN_MOTION) {
            continue;
        }
        og_fx_traj f;
        assert_int_equal(og_fx_traj_compile(&e->traj, &f, knots, MAXK), OG_OK);
        for (int n = 0; n <= 8; n++) {
            og_fx_sample a, b;
            const og_fx_time t = d / 8 * n + (n == 8 ? d % 8 : 0);
            assert_int_equal(og_fx_traj_sample(k, &e->fx, t, &a), OG_OK);
            assert_int_equal(og_fx_traj_sample(k, &f, t, &b), OG_OK);
            assert_memory_equal(&a, &b, sizeof a);
        }
    }
    assert_true(profiles >= 8);
}

static void test_fx_plan_build_compiles_every_entry_as_sampling_compiles_its_traj(void **state)
{
    (void)state;
    og_machine m = machine();
    og_fx_kin_model k = kin_model(&m);
    static prog p;
    const char *text = "G21 G90 G64 P0.02\nG1 F3000\nG1 X10\nX20 Y10\nX20 Y20\n"
                       "G2 X30 Y30 I10 J0\nG1 X40 Y30\nG4 P0.5\nG3 X40 Y50 Z10 I0 J10 P3\n"
                       "M0\nG1 X0 Y0 Z0\nX-20 Y5 Z-20\nX-40 Y-30\nG0 X0 Y0 Z0\nM2\n";
    p.with_fx_knots = true;
    plan_blended(&m, &p, text);
    check_plan_fx(&k, &p, true);
    /* Without fixed-point knot storage the profiles are left to the per-sample compile. */
    p.with_fx_knots = false;
    plan_blended(&m, &p, text);
    check_plan_fx(&k, &p, false);
}
#endif

/* ----- compilation ----- */

static void
test_fx_compile_refuses_unknown_kinds_values_outside_formats_and_small_storage(void **state)
{
    (void)state;
    og_machine m = machine();
    og_traj t;
    og_fx_traj f;
    og_fx_traj_knot knots[4];

    thesis_circle(&m, &t);
    t.kind = (enum og_traj_kind)7;
    assert_int_equal(og_fx_traj_compile(&t, &f, NULL, 0), OG_EINVAL);
    /* A point beyond og_fx_len's 4 m, a duration not finite or negative. */
    line_across(&m, 0, 0, &t);
    t.p1_m[2] = OG_R(4.5);
    assert_int_equal(og_fx_traj_compile(&t, &f, NULL, 0), OG_EINVAL);
    line_across(&m, 0, 0, &t);
    t.t_f_s = (og_real)NAN;
    assert_int_equal(og_fx_traj_compile(&t, &f, NULL, 0), OG_EINVAL);
    t.t_f_s = -1;
    assert_int_equal(og_fx_traj_compile(&t, &f, NULL, 0), OG_EINVAL);
    /* A profile: storage of 3 for 4 knots; no storage; 1 knot; times going back. */
    long_helix_profile(&t);
    assert_int_equal(og_fx_traj_compile(&t, &f, knots, 3), OG_EINVAL);
    assert_int_equal(og_fx_traj_compile(&t, &f, NULL, 4), OG_EINVAL);
    assert_int_equal(og_fx_traj_compile(&t, &f, knots, 4), OG_OK);
    assert_ptr_equal(f.knots, knots);
    assert_int_equal(f.n_knots, 4);
    t.n_knots = 1;
    assert_int_equal(og_fx_traj_compile(&t, &f, knots, 4), OG_EINVAL);
    og_traj_knot back[3] = {{0, 0, 0}, {OG_R(0.1), OG_R(0.2), OG_R(1.0)}, {OG_R(0.2), 0, 0}};
    t.knots = back;
    t.n_knots = 3;
    assert_int_equal(og_fx_traj_compile(&t, &f, knots, 4), OG_EINVAL);
    /* An unknown kind is refused by the sampling too. */
    f.kind = (enum og_traj_kind)0;
    og_fx_len x[3];
    og_fx_vel xd[3];
    og_fx_acc xdd[3];
    assert_int_equal(og_fx_traj_path_at(&f, 0, x, xd, xdd), OG_EINVAL);
}

static void test_fx_time_from_s_is_exact_to_the_unit_and_refuses_what_does_not_fit(void **state)
{
    (void)state;
    og_fx_time t;
    assert_int_equal(og_fx_traj_time_from_s(0, &t), OG_OK);
    assert_true(t == 0);
    assert_int_equal(og_fx_traj_time_from_s(OG_R(86400.0), &t), OG_OK);
    assert_true(t == (og_fx_time)86400 * 1000000 * 65536);
    assert_int_equal(og_fx_traj_time_from_s(OG_R(-1.5), &t), OG_OK);
    assert_true(t == -(og_fx_time)1500000 * 65536);
    /* Values not exact in binary: the nearest unit to the og_real value (long double: 64 bits
     * of mantissa hold the product exactly enough). */
    const og_real odd[] = {OG_R(1e-3), OG_R(0.1234567), OG_R(1.5e-5), OG_R(86399.999), OG_R(3.3e6)};
    for (size_t i = 0; i < sizeof odd / sizeof odd[0]; i++) {
        assert_int_equal(og_fx_traj_time_from_s(odd[i], &t), OG_OK);
        const long long want = llroundl((long double)odd[i] * 65536.0L * 1e6L);
        assert_true(t == want);
    }
    assert_int_equal(og_fx_traj_time_from_s((og_real)INFINITY, &t), OG_EINVAL);
    assert_int_equal(og_fx_traj_time_from_s((og_real)NAN, &t), OG_EINVAL);
    assert_int_equal(og_fx_traj_time_from_s(OG_R(2e8), &t), OG_EINVAL);
}

/* The lead's weights: Lagrange's on three nodes one period apart, summing to 2^30 exactly, a
 * node's own sample on a whole number of periods (1, 2, 3: that node weighs 2^30, the others
 * 0), 1.5 periods giving -1/8, 3/4, 3/8 exactly; independent check: the joint state of
 * quadratics in time sampled at the nodes, interpolated, equals the quadratic at the lead
 * within one unit of the format, at leads from 0.01 to 10 periods and at 0.25 ms and 100 ms
 * periods; a lead of 0, a period of 0 and a lead past k_max periods are refused. */
static void test_fx_lead_weights_interpolate_quadratics_and_give_nodes_exactly(void **st)
{
    (void)st;
    const og_fx_time T = (og_fx_time)1000 << OG_FX_TIME_FRAC; /* 1 ms */
    int k = -1;
    int32_t w[3];
    const int32_t one = (int32_t)1 << 30;
    assert_int_equal(og_fx_lead_weights(T, 3 * T / 2, 11, &k, w), OG_OK);
    assert_int_equal(k, 2);
    assert_true(w[0] == -(one / 8) && w[1] == 3 * (one / 4) && w[2] == 3 * (one / 8));
    for (int n = 1; n <= 3; n++) {
        assert_int_equal(og_fx_lead_weights(T, n * T, 11, &k, w), OG_OK);
        assert_int_equal(k, n < 2 ? 2 : n);
        const int node = n < 2 ? 1 : 2;
        for (int j = 0; j < 3; j++) {
            assert_true(w[j] == (j == node ? one : 0));
        }
    }
    const og_fx_time periods[] = {T / 4, 100 * T};
    long checked = 0;
    for (size_t pi = 0; pi < sizeof periods / sizeof periods[0]; pi++) {
        const og_fx_time dt = periods[pi];
        for (int hundredths = 1; hundredths <= 1000; hundredths += 7) {
            const og_fx_time lead = dt * hundredths / 100;
            assert_int_equal(og_fx_lead_weights(dt, lead, 11, &k, w), OG_OK);
            assert_true((int64_t)w[0] + w[1] + w[2] == one);
            assert_true((og_fx_time)(k - 1) * dt < lead || k == 2);
            assert_true(lead <= (og_fx_time)k * dt);
            /* x(t) = a + b t + c t^2 per field, t in periods, at t = k - 2, k - 1, k. */
            og_fx_sample s[3], out;
            memset(s, 0, sizeof s);
            memset(&out, 0x55, sizeof out);
            const double a = 1.0e7, b = -3.0e6, c = 2.5e5;
            for (int j = 0; j < 3; j++) {
                const double t = (double)(k - 2 + j);
                for (int i = 0; i < 3; i++) {
                    const double x = a * (i + 1) + b * t + c * (i - 1) * t * t;
                    s[j].q[i] = (int32_t)llround(x);
                    s[j].qd[i] = (int32_t)llround(-x / 3);
                    s[j].qdd[i] = (int32_t)llround(x / 7);
                }
            }
            const og_fx_sample before = out;
            og_fx_sample_interp_joint(w, &s[0], &s[1], &s[2], &out);
            const double t = (double)lead / (double)dt;
            for (int i = 0; i < 3; i++) {
                const double x = a * (i + 1) + b * t + c * (i - 1) * t * t;
                assert_near((double)out.q[i], x, 1.5);
                assert_near((double)out.qd[i], -x / 3, 1.5);
                assert_near((double)out.qdd[i], x / 7, 1.5);
                assert_true(out.p[i] == before.p[i] && out.pd[i] == before.pd[i] &&
                            out.pdd[i] == before.pdd[i]);
            }
            checked++;
        }
    }
    assert_true(checked > 250);
    k = -1;
    assert_int_equal(og_fx_lead_weights(T, 0, 11, &k, w), OG_EINVAL);
    assert_int_equal(og_fx_lead_weights(0, T, 11, &k, w), OG_EINVAL);
    assert_int_equal(og_fx_lead_weights(T, 11 * T + 1, 11, &k, w), OG_EINVAL);
    assert_int_equal(k, -1);
    assert_int_equal(og_fx_lead_weights(T, 11 * T, 11, &k, w), OG_OK);
    assert_int_equal(k, 11);
}

/* A knot strictly between two times: the profile's acceleration changes there; none at the
 * ends themselves, none for a quintic law or an empty span. */
static void test_fx_knot_between_finds_knots_strictly_inside_a_span(void **st)
{
    (void)st;
    og_fx_traj_knot k[4];
    memset(k, 0, sizeof k);
    for (int i = 0; i < 4; i++) {
        k[i].t = (og_fx_time)100 * i;
    }
    og_fx_traj f;
    memset(&f, 0, sizeof f);
    f.kind = OG_TRAJ_LINE;
    assert_false(og_fx_traj_knot_between(&f, 50, 150)); /* quintic */
    f.knots = k;
    f.n_knots = 4;
    assert_true(og_fx_traj_knot_between(&f, 50, 150));
    assert_true(og_fx_traj_knot_between(&f, 99, 101));
    assert_true(og_fx_traj_knot_between(&f, -10, 1));
    assert_true(og_fx_traj_knot_between(&f, 250, 301));
    assert_false(og_fx_traj_knot_between(&f, 0, 100));
    assert_false(og_fx_traj_knot_between(&f, 100, 200));
    assert_false(og_fx_traj_knot_between(&f, 210, 290));
    assert_false(og_fx_traj_knot_between(&f, 300, 400));
    assert_false(og_fx_traj_knot_between(&f, 150, 150));
    assert_false(og_fx_traj_knot_between(&f, 160, 140));
    assert_false(og_fx_traj_knot_between(&f, -50, 0));
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_fx_path_of_every_kind_is_within_the_targets_of_og_traj),
        cmocka_unit_test(test_fx_sample_of_a_joint_move_is_within_the_targets),
        cmocka_unit_test(test_fx_sample_after_keeps_the_joint_state_and_the_pose_to_a_unit),
        cmocka_unit_test(test_fx_sample_a_hair_into_a_motion_is_moving_where_the_og_real_one_is),
        cmocka_unit_test(test_fx_sample_of_lines_across_the_cube_is_within_the_targets),
        cmocka_unit_test(test_fx_sample_of_the_thesis_circle_is_within_the_targets),
        cmocka_unit_test(test_fx_sample_of_a_helix_of_3_turns_is_within_the_targets),
        cmocka_unit_test(test_fx_sample_of_arcs_crossing_angle_0_is_within_the_targets),
        cmocka_unit_test(test_fx_sample_of_a_line_of_86400_s_is_within_the_targets_near_its_end),
        cmocka_unit_test(test_fx_sample_of_a_profiled_helix_longer_than_4_m_is_within_the_targets),
        cmocka_unit_test(test_fx_sample_of_blended_g64_runs_is_within_the_targets),
        cmocka_unit_test(
            test_fx_compile_refuses_unknown_kinds_values_outside_formats_and_small_storage),
#ifdef OG_REAL_FIXED
        cmocka_unit_test(test_fx_plan_build_compiles_every_entry_as_sampling_compiles_its_traj),
#endif
        cmocka_unit_test(test_fx_time_from_s_is_exact_to_the_unit_and_refuses_what_does_not_fit),
        cmocka_unit_test(test_fx_lead_weights_interpolate_quadratics_and_give_nodes_exactly),
        cmocka_unit_test(test_fx_knot_between_finds_knots_strictly_inside_a_span),
    };
    return cmocka_run_group_tests_name("fx_traj", tests, NULL, NULL);
}
