/* test_fx_kin.c - the fixed-point kinematics (fx_kin.h) against the og_real models of
 * kinematics.c: MGI, MGD, J^-1, J, the acceleration bias and cart_to_joint over the workspace
 * cube, its corners and the isotropic pose; every rejection path; and the extremes (10 mm outside
 * the cube, the joint range, the whole Q formats) where a result is either right or the
 * documented error, never a wrapped value (UBSan in the SAN=1 builds). */
#include "og_test.h"

#include "firmware/fx_kin.h"
#include "firmware/kinematics.h"

#include <math.h>
#include <stdlib.h>

#define N_RANDOM 10000
#define INC (1.0 / 960000.0) /* one encoder increment, m */

#define LEN OG_FX_LEN_FRAC
#define VEL OG_FX_VEL_FRAC
#define ACC OG_FX_ACC_FRAC
#define RATIO OG_FX_RATIO_FRAC

/* The default machine with L rounded to Q29, so that both models have the same L. */
static og_machine machine(og_fx_kin_model *k)
{
    og_machine m;
    og_machine_defaults(&m);
    m.leg_length_m = og_fx_to_real(og_fx_from_real(m.leg_length_m, LEN, NULL), LEN);
    assert_int_equal(og_fx_kin_model_init(&m, k), OG_OK);
    return m;
}

/* A raw fixed value in double: exact (a float og_real would round it). */
static double fxd(int64_t raw, int frac)
{
    return ldexp((double)raw, -frac);
}

static void to_fx(const og_real v[3], int frac, int32_t out[3])
{
    for (int i = 0; i < 3; i++) {
        out[i] = og_fx_from_real(v[i], frac, NULL);
    }
}

static void to_real(const int32_t v[3], int frac, og_real out[3])
{
    for (int i = 0; i < 3; i++) {
        out[i] = og_fx_to_real(v[i], frac);
    }
}

/* Largest |fixed - reference| over a vector. */
static double vec_err(const int32_t fx[3], int frac, const og_real ref[3])
{
    double e = 0;
    for (int i = 0; i < 3; i++) {
        e = fmax(e, fabs(fxd(fx[i], frac) - (double)ref[i]));
    }
    return e;
}

/* Point n of the test set: the cube's 8 corners (grown by grow_m), the isotropic pose, then
 * random points of the cube grown by grow_m. */
static void test_point(const og_machine *m, og_rng *rng, int n, double grow_m, og_real p[3])
{
    if (n < 8) {
        for (int i = 0; i < 3; i++) {
            p[i] = (n >> i) & 1 ? m->workspace_max_m[i] + (og_real)grow_m
                                : m->workspace_min_m[i] - (og_real)grow_m;
        }
    } else if (n == 8) {
        p[0] = p[1] = p[2] = 0;
    } else {
        og_test_random_pose(rng, m, -grow_m, p);
    }
}

/* A random vector of norm up to r. */
static void random_vector(og_rng *rng, double r, og_real v[3])
{
    double u[3], n2 = 0;
    do {
        n2 = 0;
        for (int i = 0; i < 3; i++) {
            u[i] = og_rng_uniform(rng, -1, 1);
            n2 += u[i] * u[i];
        }
    } while (n2 > 1 || n2 < 1e-6);
    const double s = r * og_rng_uniform(rng, 0, 1) / sqrt(n2);
    for (int i = 0; i < 3; i++) {
        v[i] = (og_real)(u[i] * s);
    }
}

/* Joints drawn uniformly in the joint range, grown by margin_m on every side. */
static void random_joints(const og_machine *m, og_rng *rng, double margin_m, og_real q[3])
{
    for (int i = 0; i < 3; i++) {
        q[i] = (og_real)og_rng_uniform(rng, (double)m->q_min_m[i] - margin_m,
                                       (double)m->q_max_m[i] + margin_m);
    }
}

/* Worst errors of one sweep over a test set. */
typedef struct sweep {
    double mgi, mgd, round_trip, jinv, jac, qd, qdd, bias;
    int n;
} sweep;

/* Every model at every point of the set against the og_real one at the same fixed-point input. */
static sweep sweep_models(uint64_t seed, double grow_m)
{
    og_fx_kin_model k;
    og_machine m = machine(&k);
    og_rng rng;
    og_rng_seed(&rng, seed);
    sweep w = {0};
    for (int n = 0; n < N_RANDOM + 9; n++) {
        og_real p[3], pr[3], qr[3], pdr[3], pddr[3], ref[3], ref_qd[3], ref_qdd[3], pm[3];
        og_real ji[3][3], jj[3][3], cref[3];
        int32_t pf[3], qf[3], pf2[3], pdf[3], pddf[3], q2[3], qdf[3], qddf[3], cf[3];
        int32_t jif[3][3], jjf[3][3];

        test_point(&m, &rng, n, grow_m, p);
        random_vector(&rng, 1.5, pdr);
        random_vector(&rng, 30.0, pddr);
        to_fx(p, LEN, pf);
        to_fx(pdr, VEL, pdf);
        to_fx(pddr, ACC, pddf);
        to_real(pf, LEN, pr);
        to_real(pdf, VEL, pdr);
        to_real(pddf, ACC, pddr);

        /* MGI, then the MGD of the fixed joints both ways, and the round trip. */
        assert_int_equal(og_fx_kin_mgi(&k, pf, qf), OG_OK);
        assert_int_equal(og_kin_mgi(&m, pr, ref), OG_OK);
        w.mgi = fmax(w.mgi, vec_err(qf, LEN, ref));
        to_real(qf, LEN, qr);
        assert_int_equal(og_fx_kin_mgd(&k, qf, pf2), OG_OK);
        assert_int_equal(og_kin_mgd(&m, qr, pm), OG_OK);
        w.mgd = fmax(w.mgd, vec_err(pf2, LEN, pm));
        w.round_trip = fmax(w.round_trip, vec_err(pf2, LEN, pr));

        /* J^-1 and J at the same (p, q). */
        assert_int_equal(og_fx_kin_jac_inv(pf, qf, jif), OG_OK);
        assert_int_equal(og_fx_kin_jac(pf, qf, jjf), OG_OK);
        assert_int_equal(og_kin_jac_inv(&m, pr, qr, ji), OG_OK);
        assert_int_equal(og_kin_jac(&m, pr, qr, jj), OG_OK);
        for (int r = 0; r < 3; r++) {
            w.jinv = fmax(w.jinv, vec_err(jif[r], RATIO, ji[r]));
            w.jac = fmax(w.jac, vec_err(jjf[r], RATIO, jj[r]));
        }

        /* cart_to_joint, and the bias at the fixed qd. */
        assert_int_equal(og_fx_kin_cart_to_joint(&k, pf, pdf, pddf, q2, qdf, qddf), OG_OK);
        assert_int_equal(og_kin_cart_to_joint(&m, pr, pdr, pddr, ref, ref_qd, ref_qdd), OG_OK);
        for (int i = 0; i < 3; i++) {
            assert_int_equal(q2[i], qf[i]);
        }
        w.qd = fmax(w.qd, vec_err(qdf, VEL, ref_qd));
        w.qdd = fmax(w.qdd, vec_err(qddf, ACC, ref_qdd));
        og_real qdr[3];
        to_real(qdf, VEL, qdr);
        assert_int_equal(og_fx_kin_accel_bias(pf, qf, pdf, qdf, cf), OG_OK);
        assert_int_equal(og_kin_accel_bias(pr, qr, pdr, qdr, cref), OG_OK);
        w.bias = fmax(w.bias, vec_err(cf, ACC, cref));
        w.n++;
    }
    return w;
}

/* Tolerances (the float build's og_real models are only float-accurate, ~0.1 increment). */
#define TOL_MGI OG_TOL(0.05 * INC, 0.3 * INC)
#define TOL_MGD OG_TOL(0.1 * INC, 0.5 * INC)
#define TOL_ROUND_TRIP (0.1 * INC) /* fixed arithmetic only: the same in both builds */
#define TOL_J OG_TOL(2e-7, 1e-6)
#define TOL_QD OG_TOL(3e-8, 1e-6)   /* m/s: 2 units of Q5.26 (the issue asked 1e-6) */
#define TOL_QDD OG_TOL(2e-6, 2e-5)  /* m/s^2: 2 units of Q11.20 (the issue asked 1e-4) */
#define TOL_BIAS OG_TOL(2e-6, 1e-5) /* m/s^2 */
#define TOL_NEAR ldexp(4.0, -LEN) /* m: fixed arithmetic only, the same in every build */
#define TOL_NEAR_SERVO ldexp(1.0, -LEN) /* from starts of 30 um or less (the servo's) */
#define TOL_J_START 2e-5 /* J at a start under half an increment away (measured 1e-5) */

static void check_sweep(const char *what, sweep w)
{
    print_message("%s, %d points: MGI %.4f inc, MGD %.4f inc, MGD(MGI) %.4f inc, J^-1 %.2g, "
                  "J %.2g, qd %.2g m/s, qdd %.2g m/s^2, bias %.2g m/s^2\n",
                  what, w.n, w.mgi / INC, w.mgd / INC, w.round_trip / INC, w.jinv, w.jac, w.qd,
                  w.qdd, w.bias);
    assert_true(w.mgi <= TOL_MGI);
    assert_true(w.mgd <= TOL_MGD);
    assert_true(w.round_trip <= TOL_ROUND_TRIP);
    assert_true(w.jinv <= TOL_J);
    assert_true(w.jac <= TOL_J);
    assert_true(w.qd <= TOL_QD);
    assert_true(w.qdd <= TOL_QDD);
    assert_true(w.bias <= TOL_BIAS);
}

/* Over the cube's 8 corners, the isotropic pose and 10 000 random points, with random pd
 * (|pd| <= 1.5 m/s) and pdd (|pdd| <= 30 m/s^2), in the double build: MGI within 0.05 increment
 * of og_kin_mgi, MGD within 0.1 of og_kin_mgd, MGD(MGI(p)) within 0.1 of p, J^-1 and J within
 * 2e-7, qd within 3e-8 m/s, qdd and the bias within 2e-6 m/s^2 (the float build: the float
 * og_real's own error, TOL_*). */
static void
test_fx_models_are_within_their_tolerances_of_og_real_over_the_cube_and_isotropic_pose(void **state)
{
    (void)state;
    check_sweep("cube", sweep_models(170, 0.0));
}

/* The same 10 mm outside the cube on every side (corners included): nothing overflows there. */
static void
test_fx_models_are_within_their_tolerances_of_og_real_10_mm_outside_the_cube(void **state)
{
    (void)state;
    check_sweep("cube + 10 mm", sweep_models(171, 0.010));
}

static void test_fx_isotropic_pose_gives_leg_length_identity_jacobians_and_back(void **state)
{
    (void)state;
    og_fx_kin_model k;
    (void)machine(&k);
    const int32_t l = k.leg_length;
    int32_t p[3] = {0, 0, 0}, q[3], p2[3], pd[3] = {0, 0, 0}, qd[3], qdd[3];
    int32_t j[3][3], ji[3][3];
    assert_int_equal(og_fx_kin_mgi(&k, p, q), OG_OK);
    for (int i = 0; i < 3; i++) {
        assert_int_equal(q[i], l);
    }
    assert_int_equal(og_fx_kin_mgd(&k, q, p2), OG_OK);
    assert_int_equal(og_fx_kin_jac(p, q, j), OG_OK);
    assert_int_equal(og_fx_kin_jac_inv(p, q, ji), OG_OK);
    for (int r = 0; r < 3; r++) {
        assert_true(abs(p2[r]) <= 1);
        for (int c = 0; c < 3; c++) {
            assert_int_equal(ji[r][c], r == c ? OG_FX_ONE(RATIO) : 0);
            assert_int_equal(j[r][c], r == c ? OG_FX_ONE(RATIO) : 0);
        }
    }
    /* At rest with pdd = (1, 2, 3) m/s^2: qdd = pdd, c = 0. */
    int32_t pdd[3] = {OG_FX_ONE(ACC), 2 * OG_FX_ONE(ACC), 3 * OG_FX_ONE(ACC)};
    assert_int_equal(og_fx_kin_cart_to_joint(&k, p, pd, pdd, q, qd, qdd), OG_OK);
    for (int i = 0; i < 3; i++) {
        assert_int_equal(qd[i], 0);
        assert_int_equal(qdd[i], pdd[i]);
    }
}

static void test_fx_cart_to_joint_without_accelerations_leaves_qdd_alone(void **state)
{
    (void)state;
    og_fx_kin_model k;
    (void)machine(&k);
    int32_t p[3] = {OG_FX_ONE(LEN) / 10, -OG_FX_ONE(LEN) / 5, 0};
    int32_t pd[3] = {OG_FX_ONE(VEL), 0, -OG_FX_ONE(VEL) / 2}, pdd[3] = {0, 0, 0};
    int32_t q[3], qd[3], qdd[3] = {7, 7, 7}, q1[3], qd1[3];
    assert_int_equal(og_fx_kin_cart_to_joint(&k, p, pd, NULL, q, qd, qdd), OG_OK);
    assert_int_equal(og_fx_kin_cart_to_joint(&k, p, pd, pdd, q1, qd1, NULL), OG_OK);
    for (int i = 0; i < 3; i++) {
        assert_int_equal(qdd[i], 7);
        assert_int_equal(q1[i], q[i]);
        assert_int_equal(qd1[i], qd[i]);
    }
}

static void test_fx_model_init_rejects_leg_lengths_outside_the_formats(void **state)
{
    (void)state;
    og_machine m;
    og_fx_kin_model k;
    og_machine_defaults(&m);
    const og_real bad[] = {OG_R(0.0), OG_R(-0.775), OG_R(0.1), OG_R(2.0), OG_R(5.0), NAN, INFINITY};
    for (size_t i = 0; i < sizeof bad / sizeof bad[0]; i++) {
        m.leg_length_m = bad[i];
        assert_int_equal(og_fx_kin_model_init(&m, &k), OG_EINVAL);
    }
    m.leg_length_m = OG_R(1.5);
    assert_int_equal(og_fx_kin_model_init(&m, &k), OG_OK);
}

/* The double model's rejections (tests/firmware/test_kinematics.c), in fixed point. */
static void test_fx_mgi_rejects_unreachable_points(void **state)
{
    (void)state;
    og_fx_kin_model k;
    (void)machine(&k);
    int32_t q[3] = {1, 2, 3};
    const int32_t far[3] = {0, og_fx_from_real(OG_R(0.6), LEN, NULL),
                            og_fx_from_real(OG_R(0.6), LEN, NULL)};
    assert_int_equal(og_fx_kin_mgi(&k, far, q), OG_EUNREACHABLE);
    assert_int_equal(q[0], 1); /* untouched */
    const int32_t big[3] = {INT32_MAX, INT32_MIN, INT32_MAX};
    assert_int_equal(og_fx_kin_mgi(&k, big, q), OG_EUNREACHABLE);
    int32_t p[3] = {0, 0, 0};
    og_fx_len root_edge[3] = {0, 0, k.leg_length}; /* r_0 = r_1 = 0 exactly: reachable */
    assert_int_equal(og_fx_kin_mgi(&k, root_edge, q), OG_OK);
    assert_int_equal(q[0], 0);
    assert_int_equal(q[2], 2 * k.leg_length);
    p[2] = k.leg_length + 1;
    assert_int_equal(og_fx_kin_mgi(&k, p, q), OG_EUNREACHABLE);
}

static void test_fx_mgd_rejects_invalid_unreachable_and_singular_joints(void **state)
{
    (void)state;
    og_fx_kin_model k;
    og_machine m = machine(&k);
    const int32_t l = k.leg_length;
    int32_t p[3] = {1, 2, 3};
    const int32_t zero_q[3] = {0, l, l}, neg_q[3] = {l, -1, l}, min_q[3] = {l, l, INT32_MIN};
    assert_int_equal(og_fx_kin_mgd(&k, zero_q, p), OG_EINVAL);
    assert_int_equal(og_fx_kin_mgd(&k, neg_q, p), OG_EINVAL);
    assert_int_equal(og_fx_kin_mgd(&k, min_q, p), OG_EINVAL);
    /* Below L/8, outside the fixed formats' domain (0.2 m under the joint range). */
    const int32_t low_q[3] = {l, l / 8 - 1, l};
    assert_int_equal(og_fx_kin_mgd(&k, low_q, p), OG_EINVAL);
    /* Legs too far apart (the pairwise test) and too far out on the diagonal (D < 0). */
    const int32_t two = 2 * OG_FX_ONE(LEN), d96 = og_fx_from_real(OG_R(0.96), LEN, NULL);
    const int32_t far_q[3] = {two, two, two}, diag_q[3] = {d96, d96, d96};
    const int32_t max_q[3] = {INT32_MAX, INT32_MAX, INT32_MAX};
    assert_int_equal(og_fx_kin_mgd(&k, far_q, p), OG_EUNREACHABLE);
    assert_int_equal(og_fx_kin_mgd(&k, diag_q, p), OG_EUNREACHABLE);
    assert_int_equal(og_fx_kin_mgd(&k, max_q, p), OG_EUNREACHABLE);
    og_real diag_r[3] = {OG_R(0.96), OG_R(0.96), OG_R(0.96)}, pr[3];
    assert_int_equal(og_kin_mgd(&m, diag_r, pr), OG_EUNREACHABLE);
    /* q = L sqrt(3/2) on every axis: both branches merge, legs coplanar. */
    const int32_t qs = og_fx_from_real(m.leg_length_m * og_sqrt(OG_R(1.5)), LEN, NULL);
    const int32_t sing_q[3] = {qs, qs, qs};
    assert_int_equal(og_fx_kin_mgd(&k, sing_q, p), OG_ESINGULAR);
    assert_int_equal(p[0], 1); /* untouched */
}

static void test_fx_jacobians_and_bias_reject_singular_configurations(void **state)
{
    (void)state;
    og_fx_kin_model k;
    og_machine m = machine(&k);
    int32_t j[3][3], c[3], q[3], qd[3], qdd[3];
    const og_real p1r[3] = {OG_R(0.2), OG_R(0.1), OG_R(0.1)};
    const og_real q1r[3] = {OG_R(0.2), OG_R(0.8), OG_R(0.8)};
    int32_t p1[3], q1[3];
    const int32_t v[3] = {OG_FX_ONE(VEL) / 10, OG_FX_ONE(VEL) / 10, OG_FX_ONE(VEL) / 10};
    to_fx(p1r, LEN, p1);
    to_fx(q1r, LEN, q1);
    /* Leg x orthogonal to its axis: p_x = q_x. */
    assert_int_equal(og_fx_kin_jac_inv(p1, q1, j), OG_ESINGULAR);
    assert_int_equal(og_fx_kin_jac(p1, q1, j), OG_ESINGULAR);
    assert_int_equal(og_fx_kin_accel_bias(p1, q1, v, v, c), OG_ESINGULAR);
    /* Coplanar legs: the merged branch point, det J^-1 = 0 (J past Q3.28). */
    const og_real qs = m.leg_length_m * og_sqrt(OG_R(1.5));
    const og_real q2r[3] = {qs, qs, qs}, p2r[3] = {qs / 3, qs / 3, qs / 3};
    int32_t p2[3], q2[3];
    to_fx(p2r, LEN, p2);
    to_fx(q2r, LEN, q2);
    assert_int_equal(og_fx_kin_jac(p2, q2, j), OG_ESINGULAR);
    /* A J^-1 entry of 8 or more: |p_y| = 8 |p_x - q_x|. */
    const int32_t p3[3] = {0, OG_FX_ONE(LEN) / 2, 0};
    const int32_t q3[3] = {OG_FX_ONE(LEN) / 16, OG_FX_ONE(LEN), OG_FX_ONE(LEN)};
    assert_int_equal(og_fx_kin_jac_inv(p3, q3, j), OG_ESINGULAR);
    const int32_t p4[3] = {p3[0], p3[1] - 1, p3[2]}; /* J^-1_xy = -8 + 2^-25 */
    assert_int_equal(og_fx_kin_jac_inv(p4, q3, j), OG_OK);
    assert_int_equal(j[0][1], INT32_MIN + 8);
    /* cart_to_joint: unreachable, and a leg orthogonal to its axis (root_x = 0). */
    const int32_t far[3] = {0, og_fx_from_real(OG_R(0.6), LEN, NULL),
                            og_fx_from_real(OG_R(0.6), LEN, NULL)};
    const int32_t edge[3] = {0, 0, k.leg_length};
    assert_int_equal(og_fx_kin_cart_to_joint(&k, far, v, v, q, qd, qdd), OG_EUNREACHABLE);
    assert_int_equal(og_fx_kin_cart_to_joint(&k, edge, v, v, q, qd, qdd), OG_ESINGULAR);
    og_real edge_r[3], qr[3], qdr[3], qddr[3], vr[3];
    to_real(edge, LEN, edge_r);
    to_real(v, VEL, vr);
    assert_int_equal(og_kin_cart_to_joint(&m, edge_r, vr, vr, qr, qdr, qddr), OG_ESINGULAR);
}

/* The joint range box [q_min, q_max]^3 (and 10 mm past it): wherever the og_real MGD finds a
 * point, the fixed one finds the same point; wherever it fails, the fixed one fails with the
 * same code. */
static void test_fx_mgd_agrees_with_og_real_over_the_joint_range_and_10_mm_past_it(void **state)
{
    (void)state;
    og_fx_kin_model k;
    og_machine m = machine(&k);
    og_rng rng;
    og_rng_seed(&rng, 172);
    double worst = 0, worst_j = 0;
    int n_ok = 0, n_err = 0;
    for (int n = 0; n < N_RANDOM + 16; n++) {
        og_real qr[3], pr[3];
        int32_t qf[3], pf[3];
        if (n < 16) {
            for (int i = 0; i < 3; i++) {
                const double lo = (double)m.q_min_m[i] - 0.010, hi = (double)m.q_max_m[i] + 0.010;
                qr[i] = n < 8 ? ((n >> i) & 1 ? m.q_max_m[i] : m.q_min_m[i])
                              : (og_real)((n >> i) & 1 ? hi : lo);
            }
        } else {
            random_joints(&m, &rng, 0.010, qr);
        }
        to_fx(qr, LEN, qf);
        to_real(qf, LEN, qr);
        const int ef = og_fx_kin_mgd(&k, qf, pf), er = og_kin_mgd(&m, qr, pr);
        assert_int_equal(ef, er);
        if (ef == OG_OK) {
            worst = fmax(worst, vec_err(pf, LEN, pr));
            n_ok++;
            /* and J^-1, J there */
            og_real ji[3][3], jj[3][3];
            int32_t jif[3][3], jjf[3][3];
            og_real pp[3];
            to_real(pf, LEN, pp);
            assert_int_equal(og_fx_kin_jac_inv(pf, qf, jif), OG_OK);
            assert_int_equal(og_fx_kin_jac(pf, qf, jjf), OG_OK);
            assert_int_equal(og_kin_jac_inv(&m, pp, qr, ji), OG_OK);
            assert_int_equal(og_kin_jac(&m, pp, qr, jj), OG_OK);
            for (int r = 0; r < 3; r++) {
                worst_j = fmax(worst_j,
                               fmax(vec_err(jif[r], RATIO, ji[r]), vec_err(jjf[r], RATIO, jj[r])));
            }
        } else {
            n_err++;
        }
    }
    print_message("joint range + 10 mm: %d points on the branch, %d without; MGD within %.4f "
                  "increment, J^-1 and J within %.2g\n",
                  n_ok, n_err, worst / INC, worst_j);
    assert_true(n_ok > 1000);
    assert_true(worst <= TOL_MGD);
    assert_true(worst_j <= TOL_J);
}

/* og_fx_kin_mgd_near over the joint range and 10 mm past it: from starts 1 um to 2 mm from the
 * answer (Newton's two passes) it gives the closed form's pose to within 4 units of Q2.29
 * (TOL_NEAR; 1 unit from 30 um or less, as the servo's starts are) and agrees with og_real as
 * og_fx_kin_mgd does; from starts too far for them (5 cm away, or the ends of the format) too,
 * the closed form taking over; where og_fx_kin_mgd refuses q, it returns the same code and
 * leaves p alone. */
static void test_fx_mgd_near_gives_the_closed_form_from_any_start_and_its_codes(void **state)
{
    (void)state;
    og_fx_kin_model k;
    og_machine m = machine(&k);
    og_rng rng;
    og_rng_seed(&rng, 173);
    static const double offset_m[] = {1e-7, 3e-7, 1e-6, 3e-5, 3e-4, 1e-3, 2e-3};
    enum { N_OFF = sizeof(offset_m) / sizeof(offset_m[0]) };
    double worst[N_OFF] = {0}, worst_ref = 0, worst_far = 0, worst_j_start = 0;
    int n_ok = 0, n_err = 0;
    for (int n = 0; n < N_RANDOM; n++) {
        og_real qr[3], pr[3], v[3];
        int32_t qf[3], pc[3], pn[3], start[3];
        random_joints(&m, &rng, 0.010, qr);
        to_fx(qr, LEN, qf);
        to_real(qf, LEN, qr);
        const int ec = og_fx_kin_mgd(&k, qf, pc);
        if (ec != OG_OK) {
            const int32_t untouched[3] = {11, 12, 13};
            int32_t p[3] = {11, 12, 13}, jj[3][3] = {{7}};
            assert_int_equal(og_fx_kin_mgd_near(&k, qf, untouched, p), ec);
            assert_memory_equal(p, untouched, sizeof(p));
            assert_int_equal(og_fx_kin_mgd_jac_near(&k, qf, untouched, p, jj), ec);
            assert_memory_equal(p, untouched, sizeof(p));
            assert_int_equal(jj[0][0], 7);
            n_err++;
            continue;
        }
        n_ok++;
        assert_int_equal(og_kin_mgd(&m, qr, pr), OG_OK);
        for (int o = 0; o < N_OFF; o++) {
            random_vector(&rng, offset_m[o], v);
            /* on the sphere of that radius: the vector's own length is up to r */
            double nv = 0;
            for (int i = 0; i < 3; i++) {
                nv += (double)v[i] * (double)v[i];
            }
            for (int i = 0; i < 3; i++) {
                start[i] = pc[i] + (int32_t)lround((double)v[i] / sqrt(nv) * offset_m[o] *
                                                   ldexp(1.0, LEN));
            }
            assert_int_equal(og_fx_kin_mgd_near(&k, qf, start, pn), OG_OK);
            for (int i = 0; i < 3; i++) {
                worst[o] = fmax(worst[o], fabs(fxd((int64_t)pn[i] - pc[i], LEN)));
            }
            /* With J: the same pose; J from the step's cofactors (at the start) within
             * TOL_J_START of og_fx_kin_jac's at the pose from starts below half an increment,
             * og_fx_kin_jac's own from 1 um on. */
            int32_t pj[3], jn[3][3], jc[3][3];
            assert_int_equal(og_fx_kin_mgd_jac_near(&k, qf, start, pj, jn), OG_OK);
            assert_memory_equal(pj, pn, sizeof(pj));
            assert_int_equal(og_fx_kin_jac(pn, qf, jc), OG_OK);
            for (int r = 0; r < 3; r++) {
                for (int c = 0; c < 3; c++) {
                    const double dj = fabs(fxd((int64_t)jn[r][c] - jc[r][c], RATIO));
                    if (offset_m[o] < 4.5e-7) {
                        worst_j_start = fmax(worst_j_start, dj);
                    } else {
                        assert_int_equal(jn[r][c], jc[r][c]);
                    }
                }
            }
            worst_ref = fmax(worst_ref, vec_err(pn, LEN, pr));
        }
        /* Far starts (5 cm, the ends of the format): the same pose, by the closed form where
         * Newton's passes miss. */
        random_vector(&rng, 1.0, v);
        for (int i = 0; i < 3; i++) {
            start[i] = pc[i] + (int32_t)lround((double)v[i] * 0.05 * ldexp(1.0, LEN));
        }
        const int32_t ends[2][3] = {{INT32_MAX, INT32_MIN, INT32_MAX}, {0, 0, 0}};
        for (int e = 0; e < 3; e++) {
            assert_int_equal(og_fx_kin_mgd_near(&k, qf, e < 2 ? ends[e] : start, pn), OG_OK);
            for (int i = 0; i < 3; i++) {
                worst_far = fmax(worst_far, fabs(fxd((int64_t)pn[i] - pc[i], LEN)));
            }
        }
    }
    for (int o = 0; o < N_OFF; o++) {
        print_message("start %.0e m away: within %.2g m (%.2f units of Q2.29) of the closed form\n",
                      offset_m[o], worst[o], worst[o] * ldexp(1.0, LEN));
        assert_true(worst[o] <= (offset_m[o] <= 3e-5 ? TOL_NEAR_SERVO : TOL_NEAR));
    }
    print_message("J from starts under half an increment: within %.2g of og_fx_kin_jac's\n",
                  worst_j_start);
    /* ... and taken: J at the start differs from J at the pose somewhere (the step's own path
     * runs; a closed form taking over every time would give og_fx_kin_jac's everywhere). */
    assert_true(worst_j_start > 0 && worst_j_start <= TOL_J_START);
    print_message("far starts: within %.2g m; %d points on the branch, %d refused alike; against "
                  "og_real within %.4f increment\n",
                  worst_far, n_ok, n_err, worst_ref / INC);
    assert_true(worst_far <= TOL_NEAR);
    assert_true(n_ok > 1000 && n_err > 0);
    assert_true(worst_ref <= TOL_MGD);
}

/* (B^2 - A C) / B^2 of the MGD's quadratic at q, in double (the closed form of fx_kin.c, in
 * units of L): how close q is to the merge of both branches. */
static double merge_distance(const og_real q[3], double l)
{
    double t[3];
    for (int i = 0; i < 3; i++) {
        t[i] = ((double)q[i] / l) * ((double)q[i] / l);
    }
    const double a = t[0] * t[1] + t[1] * t[2] + t[2] * t[0], b = t[0] * t[1] * t[2] - a;
    double c = 0;
    for (int i = 0; i < 3; i++) {
        c += t[(i + 1) % 3] * t[(i + 2) % 3] * (t[i] - 1) * (t[i] - 1);
    }
    return (b * b - a * c) / (b * b);
}

/* q anywhere in (0, 2L]^3: below L/8 the fixed MGD refuses (OG_EINVAL); above, a point it finds
 * lies on the three spheres (checked in double) on the working branch, and it fails exactly
 * where og_real does but in the band where the discriminant is within 2^-20 B^2 of zero (the
 * merge of both branches; og_real's band is 2.3e-13 B^2 wide in double, 1.2e-4 in float). */
static void test_fx_mgd_is_right_or_refuses_for_any_joints_up_to_twice_the_leg(void **state)
{
    (void)state;
    og_fx_kin_model k;
    og_machine m = machine(&k);
    og_rng rng;
    og_rng_seed(&rng, 173);
    const double l = fxd(k.leg_length, LEN);
    double worst = 0, widest = 0, miss = 0;
    int n_ok = 0, n_same = 0, n_band = 0, n_low = 0;
    for (int n = 0; n < 4 * N_RANDOM; n++) {
        og_real qr[3], pr[3];
        int32_t qf[3], pf[3];
        bool low = false;
        for (int i = 0; i < 3; i++) {
            /* one axis in four near the domain's edge */
            const double lo = n % 4 == 0 && i == 0 ? l / 10 : 1e-6;
            const double hi = n % 4 == 0 && i == 0 ? l / 5 : 2 * l;
            qr[i] = (og_real)og_rng_uniform(&rng, lo, hi);
        }
        to_fx(qr, LEN, qf);
        to_real(qf, LEN, qr);
        for (int i = 0; i < 3; i++) {
            low = low || qf[i] < k.leg_length / 8;
        }
        const int ef = og_fx_kin_mgd(&k, qf, pf), er = og_kin_mgd(&m, qr, pr);
        const double md = fabs(merge_distance(qr, l));
        if (low) {
            assert_int_equal(ef, OG_EINVAL);
            n_low++;
            continue;
        }
        if (ef != er) {
            /* only in the merge band: the fixed one's (2^-20), or the float og_real's (1.2e-4) */
            assert_true(ef == OG_ESINGULAR || er == OG_ESINGULAR);
            assert_true(md <= OG_TOL(0x1p-19, 4e-4));
            widest = fmax(widest, md);
            n_band++;
        } else if (ef != OG_OK) {
            n_same++;
        }
        if (ef == OG_OK) {
            /* On the three spheres (in double, exactly from the fixed values) and on the working
             * branch; and on og_real's point, away from where og_real itself is ill-conditioned. */
            double branch = 0;
            for (int i = 0; i < 3; i++) {
                double n2 = 0;
                for (int c = 0; c < 3; c++) {
                    const double u = fxd(pf[c], LEN) - (c == i ? fxd(qf[i], LEN) : 0);
                    n2 += u * u;
                }
                miss = fmax(miss, fabs(sqrt(n2) - l));
                branch += fxd(pf[i], LEN) / fxd(qf[i], LEN);
            }
            assert_true(branch < 1);
            if (er == OG_OK && md > 1e-2) {
                worst = fmax(worst, vec_err(pf, LEN, pr));
            }
            n_ok++;
        }
    }
    print_message("q in (0, 2L]^3: %d below L/8, %d found (off the spheres by %.4f increment, "
                  "off og_real by %.4f), %d refused as og_real, %d in the merge band (|D| / B^2 <= "
                  "%.2g)\n",
                  n_low, n_ok, miss / INC, worst / INC, n_same, n_band, widest);
    assert_true(miss <= 0.01 * INC);
    assert_true(worst <= TOL_MGD);
}

/* p, q anywhere in the format (+-4 m), unrelated: J^-1 and J match og_real wherever their
 * entries fit Q3.28 and refuse (ESINGULAR) where one does not; the bias matches or saturates. */
static void test_fx_jacobians_and_bias_are_right_or_refuse_over_the_whole_format(void **state)
{
    (void)state;
    og_fx_kin_model k;
    og_machine m = machine(&k);
    og_rng rng;
    og_rng_seed(&rng, 174);
    double w_ji = 0, w_j = 0, w_c = 0;
    int n_ji = 0, n_j = 0;
    for (int n = 0; n < N_RANDOM; n++) {
        og_real pr[3], qr[3], pdr[3], qdr[3], ji[3][3], jj[3][3], cr[3];
        int32_t pf[3], qf[3], pdf[3], qdf[3], jif[3][3], jjf[3][3], cf[3];
        for (int i = 0; i < 3; i++) {
            pr[i] = (og_real)og_rng_uniform(&rng, -4, 4);
            qr[i] = (og_real)og_rng_uniform(&rng, -4, 4);
            pdr[i] = (og_real)og_rng_uniform(&rng, -32, 32);
            qdr[i] = (og_real)og_rng_uniform(&rng, -32, 32);
        }
        to_fx(pr, LEN, pf);
        to_fx(qr, LEN, qf);
        to_fx(pdr, VEL, pdf);
        to_fx(qdr, VEL, qdf);
        to_real(pf, LEN, pr);
        to_real(qf, LEN, qr);
        to_real(pdf, VEL, pdr);
        to_real(qdf, VEL, qdr);
        assert_int_equal(og_kin_jac_inv(&m, pr, qr, ji), OG_OK);
        double big = 0;
        for (int r = 0; r < 3; r++) {
            for (int c = 0; c < 3; c++) {
                big = fmax(big, fabs((double)ji[r][c]));
            }
        }
        const int eji = og_fx_kin_jac_inv(pf, qf, jif);
        if (eji == OG_OK) {
            for (int r = 0; r < 3; r++) {
                w_ji = fmax(w_ji, vec_err(jif[r], RATIO, ji[r]));
            }
            n_ji++;
        } else {
            assert_int_equal(eji, OG_ESINGULAR);
            assert_true(big >= 8 * (1 - OG_TOL(1e-9, 1e-6)));
        }
        const int ej = og_fx_kin_jac(pf, qf, jjf);
        if (og_kin_jac(&m, pr, qr, jj) == OG_OK) {
            big = 0;
            for (int r = 0; r < 3; r++) {
                for (int c = 0; c < 3; c++) {
                    big = fmax(big, fabs((double)jj[r][c]));
                }
            }
            if (ej == OG_OK) {
                /* Relative to the size of J: the reference itself loses digits as det -> 0. */
                for (int r = 0; r < 3; r++) {
                    w_j = fmax(w_j, vec_err(jjf[r], RATIO, jj[r]));
                }
                n_j++;
            } else {
                assert_int_equal(ej, OG_ESINGULAR);
                assert_true(big >= 8 * (1 - OG_TOL(1e-6, 1e-3)));
            }
        }
        assert_int_equal(og_fx_kin_accel_bias(pf, qf, pdf, qdf, cf), OG_OK);
        assert_int_equal(og_kin_accel_bias(pr, qr, pdr, qdr, cr), OG_OK);
        for (int i = 0; i < 3; i++) {
            if (fabs((double)cr[i]) < 2047) {
                w_c = fmax(w_c,
                           fabs(fxd(cf[i], ACC) - (double)cr[i]) / fmax(1.0, fabs((double)cr[i])));
            } else {
                assert_int_equal(cf[i], cr[i] > 0 ? INT32_MAX : INT32_MIN);
            }
        }
    }
    print_message("whole format: J^-1 %d in Q3.28 within %.2g, J %d within %.2g, bias within "
                  "%.2g relative\n",
                  n_ji, w_ji, n_j, w_j, w_c);
    assert_true(n_ji > N_RANDOM / 4 && n_j > N_RANDOM / 4);
    assert_true(w_ji <= TOL_J);
    assert_true(w_j <= OG_TOL(1e-6, 1e-4));
    assert_true(w_c <= OG_TOL(1e-6, 1e-5));
}

/* cart_to_joint in double, the reference of the whole-format test (og_real is only float in the
 * float build): OG_EUNREACHABLE, OG_ESINGULAR (p_i = q_i or a J^-1 entry of 8 or more), OG_OK.
 * scale: the sums of the terms' magnitudes (sum_k |J^-1_ik pd_k|, and with |c_i| for qdd), the
 * size a rounding of the reciprocal 1 / (p_i - q_i) scales. */
static int ref_cart_to_joint(double l, const double p[3], const double pd[3], const double pdd[3],
                             double q[3], double qd[3], double qdd[3], double scale[2][3])
{
    double r[3];
    for (int i = 0; i < 3; i++) {
        r[i] = l * l - p[(i + 1) % 3] * p[(i + 1) % 3] - p[(i + 2) % 3] * p[(i + 2) % 3];
        if (r[i] < 0) {
            return OG_EUNREACHABLE;
        }
    }
    for (int i = 0; i < 3; i++) {
        const double d = -sqrt(r[i]);
        q[i] = p[i] - d;
        for (int c = 0; c < 3; c++) {
            if (d == 0 || (c != i && fabs(p[c]) >= 8 * fabs(d))) {
                return OG_ESINGULAR;
            }
        }
    }
    for (int i = 0; i < 3; i++) {
        const double d = p[i] - q[i];
        double a = 0, b = 0, n2 = 0, sa = 0, sb = 0;
        for (int c = 0; c < 3; c++) {
            a += (c == i ? d : p[c]) * pd[c];
            b += (c == i ? d : p[c]) * pdd[c];
            sa += fabs((c == i ? d : p[c]) * pd[c]);
            sb += fabs((c == i ? d : p[c]) * pdd[c]);
        }
        qd[i] = a / d;
        for (int c = 0; c < 3; c++) {
            const double w = pd[c] - (c == i ? qd[i] : 0);
            n2 += w * w;
        }
        qdd[i] = (b + n2) / d;
        scale[0][i] = fmax(1.0, sa / fabs(d));
        scale[1][i] = fmax(1.0, (sb + n2) / fabs(d));
    }
    return OG_OK;
}

/* MGI and cart_to_joint anywhere in the format, against double: the same code, the same values
 * when they succeed; velocities and accelerations saturate at their formats' ends. */
static void test_fx_mgi_and_cart_to_joint_are_right_or_refuse_over_the_whole_format(void **state)
{
    (void)state;
    og_fx_kin_model k;
    (void)machine(&k);
    og_rng rng;
    og_rng_seed(&rng, 175);
    const double l = fxd(k.leg_length, LEN);
    int n_ok = 0, n_sat = 0;
    double w_q = 0, w_qd = 0, w_qdd = 0;
    for (int n = 0; n < N_RANDOM; n++) {
        og_real pr[3], pdr[3], pddr[3];
        double p[3], pd[3], pdd[3], q[3], qd[3], qdd[3], sc[2][3];
        int32_t pf[3], pdf[3], pddf[3], qf[3], qdf[3], qddf[3], q2[3];
        /* Half the points within L of the origin (mostly reachable), half anywhere. */
        const double r = n % 2 ? 4.0 : l;
        for (int i = 0; i < 3; i++) {
            pr[i] = (og_real)og_rng_uniform(&rng, -r, r);
            pdr[i] = (og_real)og_rng_uniform(&rng, -32, 32);
            pddr[i] = (og_real)og_rng_uniform(&rng, -2048, 2048);
        }
        to_fx(pr, LEN, pf);
        to_fx(pdr, VEL, pdf);
        to_fx(pddr, ACC, pddf);
        for (int i = 0; i < 3; i++) {
            p[i] = fxd(pf[i], LEN);
            pd[i] = fxd(pdf[i], VEL);
            pdd[i] = fxd(pddf[i], ACC);
        }
        const int em = og_fx_kin_mgi(&k, pf, q2);
        const int ec = og_fx_kin_cart_to_joint(&k, pf, pdf, pddf, qf, qdf, qddf);
        const int er = ref_cart_to_joint(l, p, pd, pdd, q, qd, qdd, sc);
        assert_int_equal(ec, er);
        if (em != OG_OK) {
            assert_int_equal(em, OG_EUNREACHABLE);
            assert_int_equal(er, OG_EUNREACHABLE);
            continue;
        }
        for (int i = 0; i < 3; i++) {
            w_q = fmax(w_q,
                       fabs(fxd(q2[i], LEN) - (p[i] + sqrt(l * l - p[(i + 1) % 3] * p[(i + 1) % 3] -
                                                           p[(i + 2) % 3] * p[(i + 2) % 3]))));
        }
        if (ec != OG_OK) {
            continue;
        }
        n_ok++;
        bool sat = false;
        for (int i = 0; i < 3; i++) {
            assert_int_equal(qf[i], q2[i]);
            if (fabs(qd[i]) < 32 - 1e-6) {
                w_qd = fmax(w_qd, fabs(fxd(qdf[i], VEL) - qd[i]) / sc[0][i]);
            } else {
                assert_int_equal(qdf[i], qd[i] > 0 ? INT32_MAX : INT32_MIN);
                sat = true;
            }
        }
        n_sat += sat;
        for (int i = 0; i < 3 && !sat; i++) {
            if (fabs(qdd[i]) < 2048 - 1e-4) {
                w_qdd = fmax(w_qdd, fabs(fxd(qddf[i], ACC) - qdd[i]) / sc[1][i]);
            } else {
                assert_int_equal(qddf[i], qdd[i] > 0 ? INT32_MAX : INT32_MIN);
            }
        }
    }
    print_message(
        "whole format: MGI within %.4f increment; %d cart_to_joint (%d with a "
        "saturated qd): qd within %.2g, qdd within %.2g of max(1, the terms' magnitudes)\n",
        w_q / INC, n_ok, n_sat, w_qd, w_qdd);
    assert_true(n_ok > N_RANDOM / 10);
    assert_true(w_q <= 0.01 * INC);
    assert_true(w_qd <= 3e-8);
    assert_true(w_qdd <= 3e-8);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(
            test_fx_models_are_within_their_tolerances_of_og_real_over_the_cube_and_isotropic_pose),
        cmocka_unit_test(
            test_fx_models_are_within_their_tolerances_of_og_real_10_mm_outside_the_cube),
        cmocka_unit_test(test_fx_isotropic_pose_gives_leg_length_identity_jacobians_and_back),
        cmocka_unit_test(test_fx_cart_to_joint_without_accelerations_leaves_qdd_alone),
        cmocka_unit_test(test_fx_model_init_rejects_leg_lengths_outside_the_formats),
        cmocka_unit_test(test_fx_mgi_rejects_unreachable_points),
        cmocka_unit_test(test_fx_mgd_rejects_invalid_unreachable_and_singular_joints),
        cmocka_unit_test(test_fx_jacobians_and_bias_reject_singular_configurations),
        cmocka_unit_test(test_fx_mgd_agrees_with_og_real_over_the_joint_range_and_10_mm_past_it),
        cmocka_unit_test(test_fx_mgd_is_right_or_refuses_for_any_joints_up_to_twice_the_leg),
        cmocka_unit_test(test_fx_mgd_near_gives_the_closed_form_from_any_start_and_its_codes),
        cmocka_unit_test(test_fx_jacobians_and_bias_are_right_or_refuse_over_the_whole_format),
        cmocka_unit_test(test_fx_mgi_and_cart_to_joint_are_right_or_refuse_over_the_whole_format),
    };
    return cmocka_run_group_tests_name("fx_kin", tests, NULL, NULL);
}
