/* test_kinematics.c - geometric and kinematic models against independent checks: round trips,
 * finite differences, the isotropic pose, the cube's corners, and every rejection path. */
#include "og_test.h"

#include "firmware/drive.h"
#include "firmware/kinematics.h"

#include <math.h>

/* Round-trip tolerance: 1e-12 m in double (the bound); float keeps ~6e-7 m relative. */
#define TOL_ROUND_TRIP_M OG_TOL(1e-12, 4e-6)
#define N_RANDOM 10000

static og_machine machine(void)
{
    og_machine m;
    og_machine_defaults(&m);
    return m;
}

static void test_mgi_isotropic_pose_gives_leg_length_on_every_axis(void **state)
{
    (void)state;
    og_machine m = machine();
    og_real p[3] = {0, 0, 0}, q[3];
    assert_int_equal(og_kin_mgi(&m, p, q), OG_OK);
    for (int i = 0; i < 3; i++) {
        assert_near(q[i], m.leg_length_m, OG_TOL(1e-15, 1e-7));
    }
}

static void test_jacobian_is_identity_at_isotropic_pose(void **state)
{
    (void)state;
    og_machine m = machine();
    og_real p[3] = {0, 0, 0}, q[3], j[3][3], ji[3][3];
    assert_int_equal(og_kin_mgi(&m, p, q), OG_OK);
    assert_int_equal(og_kin_jac(&m, p, q, j), OG_OK);
    assert_int_equal(og_kin_jac_inv(&m, p, q, ji), OG_OK);
    for (int r = 0; r < 3; r++) {
        for (int c = 0; c < 3; c++) {
            assert_near(j[r][c], r == c ? 1.0 : 0.0, OG_TOL(1e-15, 1e-7));
            assert_near(ji[r][c], r == c ? 1.0 : 0.0, OG_TOL(1e-15, 1e-7));
        }
    }
}

static void test_mgd_of_mgi_and_mgi_of_mgd_round_trip_at_random_workspace_points(void **state)
{
    (void)state;
    og_machine m = machine();
    og_rng rng;
    og_rng_seed(&rng, 2);
    double worst_p = 0, worst_q = 0;
    for (int n = 0; n < N_RANDOM; n++) {
        og_real p[3], q[3], p2[3], q2[3];
        og_test_random_pose(&rng, &m, 0.0, p);
        assert_int_equal(og_kin_mgi(&m, p, q), OG_OK);
        assert_int_equal(og_kin_mgd(&m, q, p2), OG_OK);
        assert_int_equal(og_kin_mgi(&m, p2, q2), OG_OK);
        for (int i = 0; i < 3; i++) {
            worst_p = fmax(worst_p, fabs((double)(p2[i] - p[i])));
            worst_q = fmax(worst_q, fabs((double)(q2[i] - q[i])));
        }
    }
    assert_near(worst_p, 0.0, TOL_ROUND_TRIP_M);
    assert_near(worst_q, 0.0, TOL_ROUND_TRIP_M);
}

static void test_mgd_picks_the_working_branch_at_the_isotropic_joints(void **state)
{
    (void)state;
    og_machine m = machine();
    og_real l = m.leg_length_m;
    og_real q[3] = {l, l, l}, p[3];
    /* The other branch is (2L/3)(1, 1, 1), beyond the carriages' plane. */
    assert_int_equal(og_kin_mgd(&m, q, p), OG_OK);
    for (int i = 0; i < 3; i++) {
        assert_near(p[i], 0.0, OG_TOL(1e-15, 1e-7));
    }
}

/* Central difference of the MGD: column k of J = dp/dq. */
static void fd_mgd_column(const og_machine *m, const og_real q[3], int k, og_real h, og_real col[3])
{
    og_real qp[3] = {q[0], q[1], q[2]}, qm[3] = {q[0], q[1], q[2]}, pp[3], pm[3];
    qp[k] += h;
    qm[k] -= h;
    assert_int_equal(og_kin_mgd(m, qp, pp), OG_OK);
    assert_int_equal(og_kin_mgd(m, qm, pm), OG_OK);
    for (int i = 0; i < 3; i++) {
        col[i] = (pp[i] - pm[i]) / (2 * h);
    }
}

static void test_jacobians_match_central_finite_differences(void **state)
{
    (void)state;
    og_machine m = machine();
    og_rng rng;
    og_rng_seed(&rng, 3);
    /* h^2 truncation: h = 1e-5 m gives ~1e-9 in double; float needs a larger step. */
    const og_real h = OG_TOL(1e-5, 1e-2);
    const double tol = OG_TOL(1e-8, 2e-2);
    for (int n = 0; n < 200; n++) {
        og_real p[3], q[3], j[3][3], ji[3][3];
        og_test_random_pose(&rng, &m, 0.02, p);
        assert_int_equal(og_kin_mgi(&m, p, q), OG_OK);
        assert_int_equal(og_kin_jac(&m, p, q, j), OG_OK);
        assert_int_equal(og_kin_jac_inv(&m, p, q, ji), OG_OK);
        for (int k = 0; k < 3; k++) {
            og_real col[3], pp[3] = {p[0], p[1], p[2]}, pm[3] = {p[0], p[1], p[2]}, qp[3], qm[3];
            fd_mgd_column(&m, q, k, h, col);
            pp[k] += h;
            pm[k] -= h;
            assert_int_equal(og_kin_mgi(&m, pp, qp), OG_OK);
            assert_int_equal(og_kin_mgi(&m, pm, qm), OG_OK);
            for (int i = 0; i < 3; i++) {
                assert_near(j[i][k], col[i], tol);
                assert_near(ji[i][k], (qp[i] - qm[i]) / (2 * h), tol);
            }
        }
    }
}

static void test_jdot_qdot_matches_finite_difference_of_the_jacobian(void **state)
{
    (void)state;
    og_machine m = machine();
    og_rng rng;
    og_rng_seed(&rng, 4);
    const og_real h = OG_TOL(1e-5, 1e-2);
    for (int n = 0; n < 200; n++) {
        og_real p[3], q[3], j[3][3], qd[3], pd[3], bias[3];
        og_test_random_pose(&rng, &m, 0.03, p);
        for (int i = 0; i < 3; i++) {
            qd[i] = (og_real)og_rng_uniform(&rng, -1.0, 1.0);
        }
        assert_int_equal(og_kin_mgi(&m, p, q), OG_OK);
        assert_int_equal(og_kin_jac(&m, p, q, j), OG_OK);
        for (int r = 0; r < 3; r++) {
            pd[r] = j[r][0] * qd[0] + j[r][1] * qd[1] + j[r][2] * qd[2];
        }
        assert_int_equal(og_kin_jdot_qdot(j, p, q, pd, qd, bias), OG_OK);

        /* dJ/dt qd = (J(q + h qd) - J(q - h qd)) qd / (2h). */
        og_real qa[3], qb[3], pa[3], pb[3], ja[3][3], jb[3][3];
        for (int i = 0; i < 3; i++) {
            qa[i] = q[i] + h * qd[i];
            qb[i] = q[i] - h * qd[i];
        }
        assert_int_equal(og_kin_mgd(&m, qa, pa), OG_OK);
        assert_int_equal(og_kin_mgd(&m, qb, pb), OG_OK);
        assert_int_equal(og_kin_jac(&m, pa, qa, ja), OG_OK);
        assert_int_equal(og_kin_jac(&m, pb, qb, jb), OG_OK);
        for (int r = 0; r < 3; r++) {
            og_real fd = 0;
            for (int c = 0; c < 3; c++) {
                fd += (ja[r][c] - jb[r][c]) / (2 * h) * qd[c];
            }
            assert_near(bias[r], fd, OG_TOL(1e-7, 5e-2));
        }
    }
}

static void test_cartesian_to_joint_motion_matches_finite_differences_along_a_parabola(void **state)
{
    (void)state;
    og_machine m = machine();
    og_rng rng;
    og_rng_seed(&rng, 5);
    const og_real h = OG_TOL(1e-4, 1e-2);
    for (int n = 0; n < 200; n++) {
        og_real p0[3], v[3], a[3], q[3], qd[3], qdd[3];
        og_test_random_pose(&rng, &m, 0.05, p0);
        for (int i = 0; i < 3; i++) {
            v[i] = (og_real)og_rng_uniform(&rng, -1.0, 1.0);
            a[i] = (og_real)og_rng_uniform(&rng, -10.0, 10.0);
        }
        assert_int_equal(og_kin_cart_to_joint(&m, p0, v, a, q, qd, qdd), OG_OK);
        /* p(t) = p0 + v t + a t^2 / 2 sampled at -h, 0, h. */
        og_real pp[3], pm[3], qp[3], qm[3];
        for (int i = 0; i < 3; i++) {
            pp[i] = p0[i] + v[i] * h + OG_R(0.5) * a[i] * h * h;
            pm[i] = p0[i] - v[i] * h + OG_R(0.5) * a[i] * h * h;
        }
        assert_int_equal(og_kin_mgi(&m, pp, qp), OG_OK);
        assert_int_equal(og_kin_mgi(&m, pm, qm), OG_OK);
        for (int i = 0; i < 3; i++) {
            assert_near(qd[i], (qp[i] - qm[i]) / (2 * h), OG_TOL(1e-6, 5e-2));
            assert_near(qdd[i], (qp[i] - 2 * q[i] + qm[i]) / (h * h), OG_TOL(1e-4, 2.0));
        }
    }
}

static void test_transmission_factors_within_half_and_two_at_the_cube_corners(void **state)
{
    (void)state;
    og_machine m = machine();
    for (int c = 0; c < 8; c++) {
        og_real p[3], q[3], j[3][3], s[3];
        og_violation v;
        for (int i = 0; i < 3; i++) {
            p[i] = (c >> i) & 1 ? m.workspace_max_m[i] : m.workspace_min_m[i];
        }
        assert_int_equal(og_kin_mgi(&m, p, q), OG_OK);
        assert_int_equal(og_kin_jac(&m, p, q, j), OG_OK);
        assert_int_equal(og_kin_singular_values(j, s), OG_OK);
        assert_true(s[0] >= s[1] && s[1] >= s[2]);
        assert_true(s[0] <= 2.0 * (1 + OG_TOL(1e-12, 1e-5)));
        assert_true(s[2] >= 0.5 * (1 - OG_TOL(1e-12, 1e-5)));
        assert_int_equal(og_kin_check_pose(&m, p, &v), OG_OK);
    }
    /* The corner Q1 = (-L/sqrt6)(1,1,1) reaches both bounds: sigma = (2, 2, 1/2). */
    og_real p[3], q[3], j[3][3], s[3];
    for (int i = 0; i < 3; i++) {
        p[i] = m.workspace_min_m[i];
    }
    assert_int_equal(og_kin_mgi(&m, p, q), OG_OK);
    assert_int_equal(og_kin_jac(&m, p, q, j), OG_OK);
    assert_int_equal(og_kin_singular_values(j, s), OG_OK);
    assert_near(s[0], 2.0, OG_TOL(1e-12, 1e-5));
    assert_near(s[1], 2.0, OG_TOL(1e-12, 1e-5));
    assert_near(s[2], 0.5, OG_TOL(1e-12, 1e-5));
}

static void test_singular_values_satisfy_determinant_and_frobenius_identities(void **state)
{
    (void)state;
    og_rng rng;
    og_rng_seed(&rng, 6);
    for (int n = 0; n < 500; n++) {
        og_real a[3][3], s[3];
        double fro = 0;
        for (int r = 0; r < 3; r++) {
            for (int c = 0; c < 3; c++) {
                a[r][c] = (og_real)og_rng_uniform(&rng, -2.0, 2.0);
                fro += (double)(a[r][c] * a[r][c]);
            }
        }
        double det = (double)(a[0][0] * (a[1][1] * a[2][2] - a[1][2] * a[2][1]) -
                              a[0][1] * (a[1][0] * a[2][2] - a[1][2] * a[2][0]) +
                              a[0][2] * (a[1][0] * a[2][1] - a[1][1] * a[2][0]));
        assert_int_equal(og_kin_singular_values(a, s), OG_OK);
        /* Float loses the smallest singular value's relative precision (a^T a squares the
         * condition number), hence an absolute 1e-3 there. */
        assert_rel(s[0] * s[1] * s[2], fabs(det), OG_TOL(1e-10, 1e-3), OG_TOL(1e-3, 1.0));
        assert_rel(s[0] * s[0] + s[1] * s[1] + s[2] * s[2], fro, OG_TOL(1e-12, 1e-5), 1.0);
    }
    og_real bad[3][3] = {{1, 0, 0}, {0, NAN, 0}, {0, 0, 1}}, s[3];
    assert_int_equal(og_kin_singular_values(bad, s), OG_EINVAL);
}

static void test_mgi_rejects_non_finite_and_unreachable_points(void **state)
{
    (void)state;
    og_machine m = machine();
    og_real q[3];
    og_real nan_p[3] = {0, NAN, 0};
    og_real far_p[3] = {0, 0.6, 0.6}; /* 0.36 + 0.36 > L^2 = 0.6006 */
    assert_int_equal(og_kin_mgi(&m, nan_p, q), OG_EINVAL);
    assert_int_equal(og_kin_mgi(&m, far_p, q), OG_EUNREACHABLE);
}

static void test_mgd_rejects_invalid_unreachable_and_singular_joints(void **state)
{
    (void)state;
    og_machine m = machine();
    og_real l = m.leg_length_m, p[3];
    og_real zero_q[3] = {0, l, l};
    og_real nan_q[3] = {l, NAN, l};
    og_real far_q[3] = {2, 2, 2};
    /* q = L sqrt(3/2) on every axis: both branches merge at (q/3)(1,1,1), legs coplanar. */
    og_real qs = l * og_sqrt(OG_R(1.5));
    og_real sing_q[3] = {qs, qs, qs};
    assert_int_equal(og_kin_mgd(&m, zero_q, p), OG_EINVAL);
    assert_int_equal(og_kin_mgd(&m, nan_q, p), OG_EINVAL);
    assert_int_equal(og_kin_mgd(&m, far_q, p), OG_EUNREACHABLE);
    assert_int_equal(og_kin_mgd(&m, sing_q, p), OG_ESINGULAR);
}

static void test_jacobians_reject_singular_configurations(void **state)
{
    (void)state;
    og_machine m = machine();
    og_real j[3][3], c[3];
    /* Leg x orthogonal to its axis: p_x = q_x. */
    og_real p1[3] = {0.2, 0.1, 0.1}, q1[3] = {0.2, 0.8, 0.8}, v[3] = {0.1, 0.1, 0.1};
    assert_int_equal(og_kin_jac_inv(&m, p1, q1, j), OG_ESINGULAR);
    assert_int_equal(og_kin_jac(&m, p1, q1, j), OG_ESINGULAR);
    assert_int_equal(og_kin_accel_bias(p1, q1, v, v, c), OG_ESINGULAR);
    /* Coplanar legs: the merged branch point of test_mgd_rejects_..., det J^-1 = 0. */
    og_real qs = m.leg_length_m * og_sqrt(OG_R(1.5));
    og_real q2[3] = {qs, qs, qs}, p2[3] = {qs / 3, qs / 3, qs / 3};
    assert_int_equal(og_kin_jac(&m, p2, q2, j), OG_ESINGULAR);
}

static void test_check_pose_names_each_violated_constraint(void **state)
{
    (void)state;
    og_machine m = machine();
    og_violation v;

    og_real nan_p[3] = {0, 0, NAN};
    assert_int_equal(og_kin_check_pose(&m, nan_p, &v), OG_EINVAL);
    assert_int_equal(v.constraint, OG_CONSTRAINT_FINITE);
    assert_int_equal(v.axis, 2);

    og_real low[3] = {0, -0.35, 0};
    assert_int_equal(og_kin_check_pose(&m, low, &v), OG_EWORKSPACE);
    assert_int_equal(v.constraint, OG_CONSTRAINT_WORKSPACE_MIN);
    assert_int_equal(v.axis, 1);
    assert_near(v.excess, 0.35 - 0.775 / sqrt(6.0), OG_TOL(1e-12, 1e-6));

    og_real high[3] = {0.2, 0, 0};
    assert_int_equal(og_kin_check_pose(&m, high, &v), OG_EWORKSPACE);
    assert_int_equal(v.constraint, OG_CONSTRAINT_WORKSPACE_MAX);
    assert_int_equal(v.axis, 0);
    assert_near(v.excess, 0.2 - 0.775 / sqrt(18.0), OG_TOL(1e-12, 1e-6));

    /* A cube larger than the legs' reach: the reach check names the leg. */
    og_machine big = m;
    for (int i = 0; i < 3; i++) {
        big.workspace_min_m[i] = -1;
        big.workspace_max_m[i] = 1;
    }
    og_real far_p[3] = {0, 0.6, 0.6};
    assert_int_equal(og_kin_check_pose(&big, far_p, &v), OG_EUNREACHABLE);
    assert_int_equal(v.constraint, OG_CONSTRAINT_REACH);
    assert_int_equal(v.axis, 0);
    assert_true(v.value < 0);

    /* A narrower joint range: q_z at p = 0 is L = 0.775 m. */
    og_machine narrow = m;
    narrow.q_max_m[2] = 0.7;
    og_real iso[3] = {0, 0, 0};
    assert_int_equal(og_kin_check_pose(&narrow, iso, &v), OG_EJOINTRANGE);
    assert_int_equal(v.constraint, OG_CONSTRAINT_JOINT_MAX);
    assert_int_equal(v.axis, 2);
    assert_near(v.excess, 0.075, OG_TOL(1e-12, 1e-6));
    narrow = m;
    narrow.q_min_m[0] = 0.8;
    assert_int_equal(og_kin_check_pose(&narrow, iso, &v), OG_EJOINTRANGE);
    assert_int_equal(v.constraint, OG_CONSTRAINT_JOINT_MIN);
    assert_int_equal(v.axis, 0);

    /* Tighter transmission bounds: the cube corner Q1 has sigma = (2, 2, 1/2). */
    og_machine tight = m;
    tight.transmission_max = 1.5;
    og_real q1[3] = {m.workspace_min_m[0], m.workspace_min_m[1], m.workspace_min_m[2]};
    assert_int_equal(og_kin_check_pose(&tight, q1, &v), OG_ETRANSMISSION);
    assert_int_equal(v.constraint, OG_CONSTRAINT_TRANSMISSION_MAX);
    assert_near(v.value, 2.0, OG_TOL(1e-12, 1e-5));
    assert_near(v.excess, 0.5, OG_TOL(1e-12, 1e-5));
    tight = m;
    tight.transmission_min = 0.6;
    assert_int_equal(og_kin_check_pose(&tight, q1, &v), OG_ETRANSMISSION);
    assert_int_equal(v.constraint, OG_CONSTRAINT_TRANSMISSION_MIN);
    assert_near(v.value, 0.5, OG_TOL(1e-12, 1e-5));

    /* Null violation pointer is allowed. */
    assert_int_equal(og_kin_check_pose(&m, high, NULL), OG_EWORKSPACE);
    assert_int_equal(og_kin_check_pose(&m, iso, NULL), OG_OK);
}

static void test_check_joints_names_each_violated_constraint(void **state)
{
    (void)state;
    og_machine m = machine();
    og_violation v;
    og_real l = m.leg_length_m;

    og_real nan_q[3] = {l, l, NAN};
    assert_int_equal(og_kin_check_joints(&m, nan_q, &v), OG_EINVAL);
    assert_int_equal(v.axis, 2);

    og_real low[3] = {l, 0.2, l};
    assert_int_equal(og_kin_check_joints(&m, low, &v), OG_EJOINTRANGE);
    assert_int_equal(v.constraint, OG_CONSTRAINT_JOINT_MIN);
    assert_int_equal(v.axis, 1);
    assert_near(v.excess, 0.306 - 0.2, OG_TOL(1e-12, 1e-6));

    og_real high[3] = {1.0, l, l};
    assert_int_equal(og_kin_check_joints(&m, high, &v), OG_EJOINTRANGE);
    assert_int_equal(v.constraint, OG_CONSTRAINT_JOINT_MAX);
    assert_int_equal(v.axis, 0);

    /* In range on every axis but no pose: on the diagonal q cannot exceed
     * L/sqrt(6) + L sqrt(2/3) = 0.949 m. */
    og_real none[3] = {0.96, 0.96, 0.96};
    assert_int_equal(og_kin_check_joints(&m, none, &v), OG_EUNREACHABLE);
    assert_int_equal(v.constraint, OG_CONSTRAINT_ASSEMBLY);

    /* In range on every axis but the pose leaves the cube: q = (0.94, 0.94, 0.94) puts the
     * platform at p_i = 0.2513 m > 0.1827 m. */
    og_real out[3] = {0.94, 0.94, 0.94};
    assert_int_equal(og_kin_check_joints(&m, out, &v), OG_EWORKSPACE);
    assert_int_equal(v.constraint, OG_CONSTRAINT_WORKSPACE_MAX);

    og_real iso[3] = {l, l, l};
    assert_int_equal(og_kin_check_joints(&m, iso, &v), OG_OK);
}

/* In both builds, against double arithmetic written here: the MGI, MGD(MGI(p)) and the servo's
 * joint error e = q_d - q (q from the drive's increments) within a quarter of an encoder
 * increment (1.0417 um) over 10 000 random points of the workspace cube and its 8 corners
 * (measured in float: 0.11, 0.17 and under 0.1 increment). */
static void test_mgi_mgd_and_the_joint_error_within_a_quarter_increment_of_double(void **state)
{
    (void)state;
    og_machine m;
    og_machine_defaults(&m);
    const double inc = 1e-3 / 960.0, L = (double)m.leg_length_m;
    const double lo = (double)m.workspace_min_m[0], hi = (double)m.workspace_max_m[0];
    og_rng r;
    og_rng_seed(&r, 40);
    double w_mgi = 0, w_rt = 0, w_e = 0;
    int n = 0;
    for (int k = 0; k < 10008; k++) {
        double pd[3];
        for (int i = 0; i < 3; i++) {
            pd[i] = k < 8 ? ((k >> i) & 1 ? hi : lo) : og_rng_uniform(&r, lo, hi);
        }
        og_real p[3] = {(og_real)pd[0], (og_real)pd[1], (og_real)pd[2]}, q[3], p2[3];
        if (og_kin_mgi(&m, p, q) != OG_OK || og_kin_mgd(&m, q, p2) != OG_OK) {
            continue;
        }
        n++;
        for (int i = 0; i < 3; i++) {
            const int j = (i + 1) % 3, l = (i + 2) % 3;
            /* the exact MGI of the point as the build holds it */
            const double pi = (double)p[i], pj = (double)p[j], pl = (double)p[l];
            const double qx = pi + sqrt(L * L - pj * pj - pl * pl);
            w_mgi = fmax(w_mgi, fabs((double)q[i] - qx));
            w_rt = fmax(w_rt, fabs((double)p2[i] - pi));
            /* the drive reports the exact joint rounded to increments; e against double */
            const int32_t counts = (int32_t)lround(qx / inc);
            const og_real q_meas = og_drive_inc_to_m(&m, counts);
            const double e = (double)(q[i] - q_meas), e_exact = qx - counts * inc;
            w_e = fmax(w_e, fabs(e - e_exact));
        }
    }
    print_message("%d points: MGI %.3f, MGD(MGI) %.3f, joint error %.3f increment\n", n,
                  w_mgi / inc, w_rt / inc, w_e / inc);
    assert_true(n > 5000);
    assert_true(w_mgi <= 0.25 * inc);
    assert_true(w_rt <= 0.25 * inc);
    assert_true(w_e <= 0.25 * inc);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_mgi_isotropic_pose_gives_leg_length_on_every_axis),
        cmocka_unit_test(test_jacobian_is_identity_at_isotropic_pose),
        cmocka_unit_test(test_mgd_of_mgi_and_mgi_of_mgd_round_trip_at_random_workspace_points),
        cmocka_unit_test(test_mgd_picks_the_working_branch_at_the_isotropic_joints),
        cmocka_unit_test(test_jacobians_match_central_finite_differences),
        cmocka_unit_test(test_jdot_qdot_matches_finite_difference_of_the_jacobian),
        cmocka_unit_test(
            test_cartesian_to_joint_motion_matches_finite_differences_along_a_parabola),
        cmocka_unit_test(test_transmission_factors_within_half_and_two_at_the_cube_corners),
        cmocka_unit_test(test_singular_values_satisfy_determinant_and_frobenius_identities),
        cmocka_unit_test(test_mgi_rejects_non_finite_and_unreachable_points),
        cmocka_unit_test(test_mgd_rejects_invalid_unreachable_and_singular_joints),
        cmocka_unit_test(test_jacobians_reject_singular_configurations),
        cmocka_unit_test(test_check_pose_names_each_violated_constraint),
        cmocka_unit_test(test_check_joints_names_each_violated_constraint),
        cmocka_unit_test(test_mgi_mgd_and_the_joint_error_within_a_quarter_increment_of_double),
    };
    return cmocka_run_group_tests_name("kinematics", tests, NULL, NULL);
}
