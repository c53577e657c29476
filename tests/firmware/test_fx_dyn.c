/* test_fx_dyn.c - the fixed-point dynamic model (firmware/fx_dyn.c) against the og_real model of
 * firmware/dynamics.c: the constants, inertia, gravity, Coriolis and friction from J, the terms
 * at a state through the fixed kinematics, the inverse dynamics, and saturation instead of
 * wrapping. Points: 10 000 random workspace points and the cube's 8 corners; joint velocities up
 * to 1.2 m/s, accelerations up to 30 m/s^2. */
#include "og_test.h"

#include <math.h>

#include "firmware/dynamics.h"
#include "firmware/fx.h"
#include "firmware/fx_dyn.h"
#include "firmware/fx_kin.h"
#include "firmware/kinematics.h"

#define N_RANDOM 10000
#define N_POINTS (N_RANDOM + 8)
#define QD_MAX 1.2   /* m/s */
#define QDD_MAX 30.0 /* m/s^2 */

/* Tolerances: the brief's 1e-4 kg and 0.1 N (the hard limit is 1 permille of the rated
 * force, 1.5 N). The reference is og_real: in the float build it is itself only float-accurate
 * (a few 1e-5 relative on the products of J), which the same bounds cover. */
#define TOL_MASS_KG 1e-4
#define TOL_FORCE_N 0.1

static og_machine machine(void)
{
    og_machine m;
    og_machine_defaults(&m);
    return m;
}

/* Point n of the test set: the cube's corners first, then random points. */
static void test_point(const og_machine *m, og_rng *r, int n, og_real p[3])
{
    if (n < 8) {
        for (int i = 0; i < 3; i++) {
            p[i] = (n >> i) & 1 ? m->workspace_max_m[i] : m->workspace_min_m[i];
        }
        return;
    }
    og_test_random_pose(r, m, 0.0, p);
}

static void to_fx(const og_real *x, int n, int frac, int32_t *y)
{
    for (int i = 0; i < n; i++) {
        bool ok = true;
        y[i] = og_fx_from_real(x[i], frac, &ok);
        assert_true(ok);
    }
}

static void to_real(const int32_t *x, int n, int frac, og_real *y)
{
    for (int i = 0; i < n; i++) {
        y[i] = og_fx_to_real(x[i], frac);
    }
}

/* A state in Q formats and the same values in og_real: p, q = MGI(p) rounded to og_fx_len, J
 * from og_kin_jac rounded to og_fx_ratio (and back, so that both models see the same J), qd. */
typedef struct state {
    og_fx_len p[3], q[3];
    og_fx_vel qd[3];
    og_fx_acc qdd[3];
    og_fx_ratio j[3][3];
    og_real pr[3], qr[3], qdr[3], qddr[3], jr[3][3];
} dyn_state;

static void make_state(const og_machine *m, og_rng *r, int n, dyn_state *s)
{
    og_real p[3], q[3], j[3][3], v[3], a[3];
    test_point(m, r, n, p);
    assert_int_equal(og_kin_mgi(m, p, q), OG_OK);
    assert_int_equal(og_kin_jac(m, p, q, j), OG_OK);
    for (int i = 0; i < 3; i++) {
        v[i] = (og_real)og_rng_uniform(r, -QD_MAX, QD_MAX);
        a[i] = (og_real)og_rng_uniform(r, -QDD_MAX, QDD_MAX);
    }
    to_fx(p, 3, OG_FX_LEN_FRAC, s->p);
    to_fx(q, 3, OG_FX_LEN_FRAC, s->q);
    to_fx(v, 3, OG_FX_VEL_FRAC, s->qd);
    to_fx(a, 3, OG_FX_ACC_FRAC, s->qdd);
    to_real(s->p, 3, OG_FX_LEN_FRAC, s->pr);
    to_real(s->q, 3, OG_FX_LEN_FRAC, s->qr);
    to_real(s->qd, 3, OG_FX_VEL_FRAC, s->qdr);
    to_real(s->qdd, 3, OG_FX_ACC_FRAC, s->qddr);
    for (int i = 0; i < 3; i++) {
        to_fx(j[i], 3, OG_FX_RATIO_FRAC, s->j[i]);
        to_real(s->j[i], 3, OG_FX_RATIO_FRAC, s->jr[i]);
    }
}

static double mass_kg(og_fx_mass x)
{
    return (double)og_fx_to_real(x, OG_FX_MASS_FRAC);
}

static double force_n(og_fx_force x)
{
    return (double)og_fx_to_real(x, OG_FX_FORCE_FRAC);
}

/* The constants of the default machine in their formats (exact to the last unit: 24 kg, 4/6 kg,
 * 15 + 4/3 kg, 17 x 9.81 N on z, 26 x 9.81 N on z, 40 N s/m, 30 N, 1 / 1e-4 m/s), and
 * OG_EINVAL for a value outside its format or not finite. */
static void
test_fx_dyn_model_holds_the_machine_constants_and_rejects_what_does_not_fit(void **state)
{
    (void)state;
    og_machine m = machine();
    og_fx_dyn_model d;
    const double q22 = 1.0 / 4194304.0;
    assert_int_equal(og_fx_dyn_model_init(&m, &d), OG_OK);
    assert_near(mass_kg(d.inertia_j_kg), 24.0, 0.5 * q22);
    for (int i = 0; i < 3; i++) {
        assert_near(mass_kg(d.leg_sixth_kg[i]), 4.0 / 6.0, OG_TOL(0.5 * q22, 2 * q22));
        assert_near(mass_kg(d.inertia_diag_kg[i]), 15.0 + 4.0 / 3.0, OG_TOL(0.5 * q22, 8 * q22));
        assert_near(force_n(d.viscous_n_s_m[i]), 40.0, 0);
        assert_near(force_n(d.coulomb_n[i]), 30.0, 0);
    }
    assert_near(force_n(d.gravity_axis_n[2]), 17.0 * 9.81, OG_TOL(0.5 / 65536.0, 1e-4));
    assert_near(force_n(d.gravity_weight_n[2]), 26.0 * 9.81, OG_TOL(0.5 / 65536.0, 1e-4));
    assert_true(d.gravity_axis_n[0] == 0 && d.gravity_weight_n[1] == 0);
    assert_false(d.coulomb_hard_sign);
    assert_near((double)og_fx_to_real(d.coulomb_inv_scale, d.coulomb_inv_frac), 1e4,
                OG_TOL(1e-4, 2e-3));

    og_machine bad = m;
    bad.platform_mass_kg = 600; /* beyond +-512 kg */
    assert_int_equal(og_fx_dyn_model_init(&bad, &d), OG_EINVAL);
    bad = m;
    bad.gravity_m_s2[2] = -2000; /* a weight beyond 32768 N */
    assert_int_equal(og_fx_dyn_model_init(&bad, &d), OG_EINVAL);
    bad = m;
    bad.viscous_n_s_m[1] = (og_real)NAN;
    assert_int_equal(og_fx_dyn_model_init(&bad, &d), OG_EINVAL);
    bad = m;
    bad.coulomb_smooth_m_s = OG_R(1e-10); /* 1 / scale does not fit */
    assert_int_equal(og_fx_dyn_model_init(&bad, &d), OG_EINVAL);
    bad = m;
    bad.coulomb_smooth_m_s = 0; /* the hard sign */
    assert_int_equal(og_fx_dyn_model_init(&bad, &d), OG_OK);
    assert_true(d.coulomb_hard_sign);
}

/* A, G and H_c from the same J (og_kin_jac rounded to og_fx_ratio) and the same Cartesian bias
 * (og_kin_jdot_qdot rounded to og_fx_acc) as og_dyn_inertia, og_dyn_gravity and the Coriolis
 * term of og_dyn_terms_eval_at: A within 1e-4 kg, forces within 0.1 N, at 10 008 points. */
static void
test_fx_inertia_gravity_coriolis_from_j_are_within_1e_4_kg_and_0_1_n_of_og_real(void **state)
{
    (void)state;
    og_machine m = machine();
    og_fx_dyn_model d;
    og_rng r;
    double worst_a = 0, worst_g = 0, worst_h = 0, worst_sym = 0;
    assert_int_equal(og_fx_dyn_model_init(&m, &d), OG_OK);
    og_rng_seed(&r, 1701);

    for (int n = 0; n < N_POINTS; n++) {
        dyn_state s;
        og_real a[3][3], g[3], pd[3], ac[3];
        og_fx_mass fa[3][3];
        og_fx_force fg[3], fh[3];
        og_fx_acc fac[3];
        og_dyn_terms t;
        make_state(&m, &r, n, &s);

        og_dyn_inertia(&m, s.jr, a);
        og_dyn_gravity(&m, s.jr, g);
        og_fx_dyn_inertia(&d, s.j, fa);
        og_fx_dyn_gravity(&d, s.j, fg);
        /* The reference Coriolis term comes with the terms; its bias a_c, rounded, is the
         * fixed model's input. */
        assert_int_equal(og_dyn_terms_eval_at(&m, s.qr, s.pr, s.qdr, &t), OG_OK);
        for (int k = 0; k < 3; k++) {
            pd[k] = t.j[k][0] * s.qdr[0] + t.j[k][1] * s.qdr[1] + t.j[k][2] * s.qdr[2];
        }
        assert_int_equal(og_kin_jdot_qdot(t.j, s.pr, s.qr, pd, s.qdr, ac), OG_OK);
        to_fx(ac, 3, OG_FX_ACC_FRAC, fac);
        og_fx_ratio tj[3][3];
        for (int k = 0; k < 3; k++) {
            to_fx(t.j[k], 3, OG_FX_RATIO_FRAC, tj[k]);
        }
        og_fx_dyn_coriolis(&d, tj, fac, fh);

        for (int i = 0; i < 3; i++) {
            for (int k = 0; k < 3; k++) {
                worst_a = fmax(worst_a, fabs(mass_kg(fa[i][k]) - (double)a[i][k]));
                worst_sym = fmax(worst_sym, fabs(mass_kg(fa[i][k]) - mass_kg(fa[k][i])));
            }
            worst_g = fmax(worst_g, fabs(force_n(fg[i]) - (double)g[i]));
            worst_h = fmax(worst_h, fabs(force_n(fh[i]) - (double)t.coriolis_n[i]));
        }
    }
    print_message("from J: A within %.3g kg, G within %.3g N, H_c within %.3g N\n", worst_a,
                  worst_g, worst_h);
    assert_true(worst_a <= TOL_MASS_KG);
    assert_true(worst_g <= TOL_FORCE_N);
    assert_true(worst_h <= TOL_FORCE_N);
    assert_true(worst_sym == 0);
}

/* Friction Fv qd + Fs tanh(v / 1e-4) against og_dyn_friction over velocities from 0 to 1.2 m/s
 * on a log scale both signs (the smooth sign's knee around 1e-4 m/s included): within 1e-4 N
 * (the argument v / scale in Q24, tanh within 2e-9); with the scale 0 the hard sign, exactly
 * +-30 N plus the viscous part, and 0 at v = 0. */
static void test_fx_friction_follows_og_dyn_friction_smooth_and_hard_sign(void **state)
{
    (void)state;
    og_machine m = machine();
    og_fx_dyn_model d;
    double worst = 0;
    assert_int_equal(og_fx_dyn_model_init(&m, &d), OG_OK);
    for (int k = -1; k <= 2000; k++) {
        const double mag = k < 0 ? 0.0 : 1e-9 * pow(1.2e9, k / 2000.0);
        for (int sgn = -1; sgn <= 1; sgn += 2) {
            og_real v[3] = {(og_real)(sgn * mag), (og_real)(-sgn * mag * 0.5),
                            (og_real)(sgn * mag * 0.01)};
            og_real vs[3] = {v[1], v[2], v[0]};
            og_fx_vel fv[3], fvs[3];
            og_fx_force f[3];
            og_real fr[3], vr[3], vsr[3];
            to_fx(v, 3, OG_FX_VEL_FRAC, fv);
            to_fx(vs, 3, OG_FX_VEL_FRAC, fvs);
            to_real(fv, 3, OG_FX_VEL_FRAC, vr);
            to_real(fvs, 3, OG_FX_VEL_FRAC, vsr);
            og_fx_dyn_friction(&d, fv, fvs, f);
            og_dyn_friction(&m, vr, vsr, fr);
            for (int i = 0; i < 3; i++) {
                worst = fmax(worst, fabs(force_n(f[i]) - (double)fr[i]));
            }
        }
    }
    print_message("friction within %.3g N\n", worst);
    assert_true(worst <= OG_TOL(1e-4, 2e-4));

    m.coulomb_smooth_m_s = 0;
    assert_int_equal(og_fx_dyn_model_init(&m, &d), OG_OK);
    const og_fx_vel qd[3] = {OG_FX_ONE(OG_FX_VEL_FRAC), 0, 0};
    const og_fx_vel vs[3] = {1, -1, 0};
    og_fx_force f[3];
    og_fx_dyn_friction(&d, qd, vs, f);
    assert_int_equal(f[0], 70 * 65536);
    assert_int_equal(f[1], -30 * 65536);
    assert_int_equal(f[2], 0);
}

/* The terms at a state through the fixed kinematics (p given, J = og_fx_kin_jac, pd = J qd,
 * Jdot qd = J c from og_fx_kin_accel_bias) against og_dyn_terms_eval_at at the same og_fx_len
 * q and p: J within 1e-6, A within 1e-4 kg, G and H_c within 0.1 N at 10 008 points with
 * joint velocities up to 1.2 m/s. */
static void test_fx_terms_eval_at_is_within_1e_4_kg_and_0_1_n_of_og_dyn_terms_eval_at(void **state)
{
    (void)state;
    og_machine m = machine();
    og_fx_kin_model k;
    og_fx_dyn_model d;
    og_rng r;
    double worst_j = 0, worst_a = 0, worst_g = 0, worst_h = 0;
    assert_int_equal(og_fx_kin_model_init(&m, &k), OG_OK);
    assert_int_equal(og_fx_dyn_model_init(&m, &d), OG_OK);
    og_rng_seed(&r, 1702);

    for (int n = 0; n < N_POINTS; n++) {
        dyn_state s;
        og_dyn_terms t;
        og_fx_dyn_terms ft;
        make_state(&m, &r, n, &s);
        assert_int_equal(og_dyn_terms_eval_at(&m, s.qr, s.pr, s.qdr, &t), OG_OK);
        assert_int_equal(og_fx_dyn_terms_eval_at(&k, &d, s.q, s.p, s.qd, &ft), OG_OK);
        for (int i = 0; i < 3; i++) {
            assert_int_equal(ft.p[i], s.p[i]);
            for (int c = 0; c < 3; c++) {
                worst_j = fmax(worst_j, fabs((double)og_fx_to_real(ft.j[i][c], OG_FX_RATIO_FRAC) -
                                             (double)t.j[i][c]));
                worst_a = fmax(worst_a, fabs(mass_kg(ft.a[i][c]) - (double)t.a[i][c]));
            }
            worst_g = fmax(worst_g, fabs(force_n(ft.gravity[i]) - (double)t.gravity_n[i]));
            worst_h = fmax(worst_h, fabs(force_n(ft.coriolis[i]) - (double)t.coriolis_n[i]));
        }
    }
    print_message("terms: J within %.3g, A within %.3g kg, G within %.3g N, H_c within %.3g N\n",
                  worst_j, worst_a, worst_g, worst_h);
    assert_true(worst_j <= OG_TOL(1e-6, 2e-5));
    assert_true(worst_a <= TOL_MASS_KG);
    assert_true(worst_g <= TOL_FORCE_N);
    assert_true(worst_h <= TOL_FORCE_N);
}

/* Inverse dynamics A qdd + H + Fv qd + Fs s(qd), the MGD inside, against og_dyn_inverse at the
 * same og_fx_len q: within 0.1 N at 10 008 points, velocities up to 1.2 m/s, accelerations up
 * to 30 m/s^2. */
static void test_fx_inverse_dynamics_is_within_0_1_n_of_og_dyn_inverse(void **state)
{
    (void)state;
    og_machine m = machine();
    og_fx_kin_model k;
    og_fx_dyn_model d;
    og_rng r;
    double worst = 0, peak = 0;
    assert_int_equal(og_fx_kin_model_init(&m, &k), OG_OK);
    assert_int_equal(og_fx_dyn_model_init(&m, &d), OG_OK);
    og_rng_seed(&r, 1703);

    for (int n = 0; n < N_POINTS; n++) {
        dyn_state s;
        og_real f[3];
        og_fx_force ff[3];
        make_state(&m, &r, n, &s);
        assert_int_equal(og_dyn_inverse(&m, s.qr, s.qdr, s.qddr, f), OG_OK);
        assert_int_equal(og_fx_dyn_inverse(&k, &d, s.q, s.qd, s.qdd, ff), OG_OK);
        for (int i = 0; i < 3; i++) {
            worst = fmax(worst, fabs(force_n(ff[i]) - (double)f[i]));
            peak = fmax(peak, fabs((double)f[i]));
        }
    }
    print_message("inverse dynamics within %.3g N (forces up to %.0f N)\n", worst, peak);
    assert_true(worst <= TOL_FORCE_N);
}

/* The kinematic codes come through: q_i <= 0 is OG_EINVAL, joints whose spheres do not meet
 * OG_EUNREACHABLE (as og_dyn_terms_eval and og_dyn_inverse). */
static void test_fx_terms_eval_returns_the_kinematic_codes(void **state)
{
    (void)state;
    og_machine m = machine();
    og_fx_kin_model k;
    og_fx_dyn_model d;
    og_fx_dyn_terms t;
    og_fx_force f[3];
    const og_fx_vel zero[3] = {0, 0, 0};
    const og_fx_acc zacc[3] = {0, 0, 0};
    const og_fx_len l = OG_FX_ONE(OG_FX_LEN_FRAC) / 4 * 3; /* 0.75 m */
    const og_fx_len neg[3] = {-l, l, l}, far[3] = {4 * l, 4 * l, 4 * l};
    const og_real negr[3] = {OG_R(-0.75), OG_R(0.75), OG_R(0.75)}, farr[3] = {3, 3, 3};
    const og_real zr[3] = {0, 0, 0};
    og_real fr[3];
    assert_int_equal(og_fx_kin_model_init(&m, &k), OG_OK);
    assert_int_equal(og_fx_dyn_model_init(&m, &d), OG_OK);
    assert_int_equal(og_fx_dyn_terms_eval(&k, &d, neg, zero, &t), OG_EINVAL);
    assert_int_equal(og_fx_dyn_inverse(&k, &d, neg, zero, zacc, f), OG_EINVAL);
    assert_int_equal(og_dyn_inverse(&m, negr, zr, zr, fr), OG_EINVAL);
    assert_int_equal(og_fx_dyn_terms_eval(&k, &d, far, zero, &t), OG_EUNREACHABLE);
    assert_int_equal(og_dyn_inverse(&m, farr, zr, zr, fr), OG_EUNREACHABLE);
}

/* Out-of-range operands saturate with the right sign, never wrap: J entries at the ends of
 * their format (+-8) give A entries at +-512 kg, a Cartesian bias of +-2048 m/s^2 saturates
 * H_c, accelerations of +-2048 m/s^2 on such an A saturate the force at +-32768 N. */
static void test_fx_dynamics_saturate_out_of_range_instead_of_wrapping(void **state)
{
    (void)state;
    og_machine m = machine();
    og_fx_dyn_model d;
    og_fx_ratio j[3][3];
    og_fx_mass a[3][3];
    og_fx_force h[3], g[3], f[3];
    assert_int_equal(og_fx_dyn_model_init(&m, &d), OG_OK);
    for (int r = 0; r < 3; r++) {
        for (int c = 0; c < 3; c++) {
            j[r][c] = (r + c) % 2 == 0 ? INT32_MAX : INT32_MIN;
        }
    }
    og_fx_dyn_inertia(&d, j, a);
    /* J^T J has entries +-3 x 64: 24 kg times that is far beyond 512 kg. */
    for (int r = 0; r < 3; r++) {
        for (int c = 0; c < 3; c++) {
            assert_int_equal(a[r][c], (r + c) % 2 == 0 ? INT32_MAX : INT32_MIN);
        }
    }
    const og_fx_acc big[3] = {INT32_MAX, INT32_MAX, INT32_MAX};
    og_fx_dyn_coriolis(&d, j, big, h);
    /* mj^T a_c: column r of J is (+, -, +) or (-, +, -) times 8: the sum is +-8 x 2048 x 24. */
    assert_int_equal(h[0], INT32_MAX);
    assert_int_equal(h[1], INT32_MIN);
    assert_int_equal(h[2], INT32_MAX);
    og_fx_dyn_gravity(&d, j, g);
    /* G_z = -17 g_z - 26 g_z J[2][2] = 166.8 + 255 x 8 N: within range, exact sign. */
    assert_near(force_n(g[2]), 17.0 * 9.81 + 26.0 * 9.81 * 8.0, 1e-3);

    og_fx_dyn_terms t;
    for (int r = 0; r < 3; r++) {
        t.gravity[r] = INT32_MAX;
        t.coriolis[r] = INT32_MAX;
        for (int c = 0; c < 3; c++) {
            t.a[r][c] = r == c ? INT32_MAX : 0;
        }
    }
    const og_fx_acc down[3] = {INT32_MIN, INT32_MIN, 0};
    og_fx_dyn_force(&t, down, NULL, f);
    assert_int_equal(f[0], INT32_MIN);
    assert_int_equal(f[1], INT32_MIN);
    assert_int_equal(f[2], INT32_MAX);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(
            test_fx_dyn_model_holds_the_machine_constants_and_rejects_what_does_not_fit),
        cmocka_unit_test(
            test_fx_inertia_gravity_coriolis_from_j_are_within_1e_4_kg_and_0_1_n_of_og_real),
        cmocka_unit_test(test_fx_friction_follows_og_dyn_friction_smooth_and_hard_sign),
        cmocka_unit_test(test_fx_terms_eval_at_is_within_1e_4_kg_and_0_1_n_of_og_dyn_terms_eval_at),
        cmocka_unit_test(test_fx_inverse_dynamics_is_within_0_1_n_of_og_dyn_inverse),
        cmocka_unit_test(test_fx_terms_eval_returns_the_kinematic_codes),
        cmocka_unit_test(test_fx_dynamics_saturate_out_of_range_instead_of_wrapping),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
