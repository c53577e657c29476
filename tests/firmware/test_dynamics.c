/* test_dynamics.c - tests of firmware/dynamics.c: the inertia matrix, energies, gravity and
 * Coriolis terms against independent computations, the inverse/direct pair and error paths. */
#include "og_test.h"

#include <math.h>

#include "firmware/dynamics.h"
#include "firmware/kinematics.h"

/* Default machine with different masses on every axis, so per-axis mix-ups show. */
static void uneven_machine(og_machine *m)
{
    og_machine_defaults(m);
    m->carriage_mass_kg[0] = OG_R(12.0);
    m->carriage_mass_kg[1] = OG_R(15.0);
    m->carriage_mass_kg[2] = OG_R(19.0);
    m->leg_mass_kg[0] = OG_R(3.0);
    m->leg_mass_kg[1] = OG_R(4.0);
    m->leg_mass_kg[2] = OG_R(5.5);
    m->platform_mass_kg = OG_R(21.0);
}

/* Joint positions of a random workspace point, shrunk by margin_m. */
static void random_joints(og_rng *r, const og_machine *m, double margin_m, og_real q[3])
{
    og_real p[3];
    og_test_random_pose(r, m, margin_m, p);
    assert_int_equal(og_kin_mgi(m, p, q), OG_OK);
}

static void random_vec(og_rng *r, double amp, og_real v[3])
{
    for (int i = 0; i < 3; i++) {
        v[i] = (og_real)og_rng_uniform(r, -amp, amp);
    }
}

/* A(q) through the public path: MGD, J, og_dyn_inertia. */
static void inertia_at(const og_machine *m, const og_real q[3], og_real a[3][3])
{
    og_real p[3], j[3][3];
    assert_int_equal(og_kin_mgd(m, q, p), OG_OK);
    assert_int_equal(og_kin_jac(m, p, q, j), OG_OK);
    og_dyn_inertia(m, j, a);
}

static double quad_form(const og_real a[3][3], const og_real v[3])
{
    double s = 0;
    for (int r = 0; r < 3; r++) {
        for (int c = 0; c < 3; c++) {
            s += (double)v[r] * (double)a[r][c] * (double)v[c];
        }
    }
    return s;
}

static double max_abs(const og_real v[3])
{
    return fmax(fabs((double)v[0]), fmax(fabs((double)v[1]), fabs((double)v[2])));
}

/* Leading principal minors of a 3x3 matrix, computed in double. */
static void leading_minors(const og_real a[3][3], double d[3])
{
    double x[3][3];
    for (int r = 0; r < 3; r++) {
        for (int c = 0; c < 3; c++) {
            x[r][c] = (double)a[r][c];
        }
    }
    d[0] = x[0][0];
    d[1] = x[0][0] * x[1][1] - x[0][1] * x[1][0];
    d[2] = x[0][0] * (x[1][1] * x[2][2] - x[1][2] * x[2][1]) -
           x[0][1] * (x[1][0] * x[2][2] - x[1][2] * x[2][0]) +
           x[0][2] * (x[1][0] * x[2][1] - x[1][1] * x[2][0]);
}

/* a. Over 1000 random points (both machines): A symmetric, Cholesky succeeds and solves, the
 * Sylvester minors of A - diag(m_c) are positive (A exceeds the carriages' inertia alone, so its
 * smallest eigenvalue is above min m_c). Tolerances: symmetry 1e-12 (float 1e-5) relative,
 * solve residual 1e-12 (float 1e-5) relative. */
static void test_inertia_is_symmetric_positive_definite_over_workspace(void **state)
{
    (void)state;
    og_machine ms[2];
    og_rng r;
    og_rng_seed(&r, 11);
    og_machine_defaults(&ms[0]);
    uneven_machine(&ms[1]);

    for (int mi = 0; mi < 2; mi++) {
        const og_machine *m = &ms[mi];
        for (int n = 0; n < 1000; n++) {
            og_real q[3], a[3][3], b[3], x[3];
            random_joints(&r, m, 0.0, q);
            inertia_at(m, q, a);

            for (int i = 0; i < 3; i++) {
                for (int k = 0; k < 3; k++) {
                    assert_rel(a[i][k], a[k][i], OG_TOL(1e-12, 1e-5), 1.0);
                }
            }
            double d[3];
            leading_minors(a, d);
            for (int i = 0; i < 3; i++) {
                assert_true(d[i] > 0);
            }
            og_real ac[3][3];
            for (int i = 0; i < 3; i++) {
                for (int k = 0; k < 3; k++) {
                    ac[i][k] = a[i][k] - (i == k ? m->carriage_mass_kg[i] : OG_R(0.0));
                }
            }
            leading_minors(ac, d);
            for (int i = 0; i < 3; i++) {
                assert_true(d[i] > 0);
            }

            random_vec(&r, 100.0, b);
            assert_int_equal(og_dyn_solve_spd(a, b, x), OG_OK);
            for (int i = 0; i < 3; i++) {
                og_real ax = a[i][0] * x[0] + a[i][1] * x[1] + a[i][2] * x[2];
                assert_rel(ax, b[i], OG_TOL(1e-12, 1e-5), max_abs(b));
            }
        }
    }
}

/* a. At the isotropic pose J = I and A is diagonal, A_ii = m_c,i + 2 m_leg,i/3 + m_p +
 * sum m_leg/3. Exact from J = I (1e-12 kg, float 1e-5), and through the MGD (1e-9 kg, float
 * 1e-4: J is I only to the MGD's rounding). */
static void test_inertia_at_isotropic_pose_equals_closed_form(void **state)
{
    (void)state;
    og_machine m;
    uneven_machine(&m);
    const og_real id[3][3] = {{1, 0, 0}, {0, 1, 0}, {0, 0, 1}};
    const og_real q_iso[3] = {m.leg_length_m, m.leg_length_m, m.leg_length_m};
    double legs = (double)(m.leg_mass_kg[0] + m.leg_mass_kg[1] + m.leg_mass_kg[2]);
    og_real a[3][3], a2[3][3];

    og_dyn_inertia(&m, id, a);
    inertia_at(&m, q_iso, a2);
    for (int i = 0; i < 3; i++) {
        for (int k = 0; k < 3; k++) {
            double expect = 0;
            if (i == k) {
                expect = (double)m.carriage_mass_kg[i] + 2.0 * (double)m.leg_mass_kg[i] / 3.0 +
                         (double)m.platform_mass_kg + legs / 3.0;
            }
            assert_near(a[i][k], expect, OG_TOL(1e-12, 1e-5));
            assert_near(a2[i][k], expect, OG_TOL(1e-9, 1e-4));
        }
    }
    /* Default machine: 15 + 8/3 + 20 + 4 = 41.667 kg on every axis. */
    og_machine_defaults(&m);
    og_dyn_inertia(&m, id, a);
    assert_near(a[2][2], 15.0 + 8.0 / 3.0 + 20.0 + 4.0, OG_TOL(1e-12, 1e-5));
}

/* b. 1/2 qd^T A qd equals the body sum computed here: carriages 1/2 m_c qd_i^2, platform
 * 1/2 m_p |pd|^2, each leg a uniform rod (m/6)(|a|^2 + a.b + |b|^2) with a = qd_i e_i, b = pd.
 * pd = J qd, itself checked against a central difference of the MGD (1e-7 m/s, float 2e-3).
 * 500 random states; relative 1e-12 (float 1e-5). */
static void test_kinetic_energy_equals_body_sum_of_rods(void **state)
{
    (void)state;
    og_machine m;
    og_rng r;
    uneven_machine(&m);
    og_rng_seed(&r, 12);

    for (int n = 0; n < 500; n++) {
        og_real q[3], qd[3], pd[3];
        og_dyn_terms t;
        random_joints(&r, &m, 0.005, q);
        random_vec(&r, 1.2, qd);
        assert_int_equal(og_dyn_terms_eval(&m, q, qd, &t), OG_OK);
        for (int i = 0; i < 3; i++) {
            pd[i] = t.j[i][0] * qd[0] + t.j[i][1] * qd[1] + t.j[i][2] * qd[2];
        }

        const double h = OG_TOL(1e-6, 1e-3);
        og_real qp[3], qm[3], pp[3], pm[3];
        for (int i = 0; i < 3; i++) {
            qp[i] = q[i] + (og_real)h * qd[i];
            qm[i] = q[i] - (og_real)h * qd[i];
        }
        assert_int_equal(og_kin_mgd(&m, qp, pp), OG_OK);
        assert_int_equal(og_kin_mgd(&m, qm, pm), OG_OK);
        for (int i = 0; i < 3; i++) {
            assert_near(pd[i], ((double)pp[i] - (double)pm[i]) / (2 * h), OG_TOL(1e-7, 2e-3));
        }

        double pd2 = 0, tb = 0;
        for (int i = 0; i < 3; i++) {
            pd2 += (double)pd[i] * (double)pd[i];
        }
        tb += 0.5 * (double)m.platform_mass_kg * pd2;
        for (int i = 0; i < 3; i++) {
            double a2 = (double)qd[i] * (double)qd[i];
            double ab = (double)qd[i] * (double)pd[i];
            tb += 0.5 * (double)m.carriage_mass_kg[i] * a2;
            tb += (double)m.leg_mass_kg[i] / 6.0 * (a2 + ab + pd2);
        }
        assert_rel(og_dyn_kinetic_energy(&t, qd), tb, OG_TOL(1e-12, 1e-5), 1e-9);
        assert_rel(0.5 * quad_form(t.a, qd), tb, OG_TOL(1e-12, 1e-5), 1e-9);
    }
}

/* c. direct(inverse(q, qd, qdd)) = qdd and inverse(direct(q, qd, F)) = F, with friction and
 * gravity, 1000 random states: relative 1e-9 (float 1e-3) of max(|qdd|, 1 m/s^2) and of
 * max(|F|, 1 N). */
static void test_direct_dynamics_inverts_inverse_dynamics(void **state)
{
    (void)state;
    og_machine m;
    og_rng r;
    uneven_machine(&m);
    og_rng_seed(&r, 13);

    for (int n = 0; n < 1000; n++) {
        og_real q[3], qd[3], qdd[3], f[3], qdd2[3], f2[3], f3[3];
        random_joints(&r, &m, 0.0, q);
        random_vec(&r, 1.2, qd);
        random_vec(&r, 17.0, qdd);
        assert_int_equal(og_dyn_inverse(&m, q, qd, qdd, f), OG_OK);
        assert_int_equal(og_dyn_direct(&m, q, qd, f, qdd2), OG_OK);
        double sq = fmax(max_abs(qdd), 1.0);
        for (int i = 0; i < 3; i++) {
            assert_near(qdd2[i], qdd[i], OG_TOL(1e-9, 1e-3) * sq);
        }

        random_vec(&r, 2000.0, f2);
        assert_int_equal(og_dyn_direct(&m, q, qd, f2, qdd2), OG_OK);
        assert_int_equal(og_dyn_inverse(&m, q, qd, qdd2, f3), OG_OK);
        double sf = fmax(max_abs(f2), 1.0);
        for (int i = 0; i < 3; i++) {
            assert_near(f3[i], f2[i], OG_TOL(1e-9, 1e-3) * sf);
        }
    }
}

/* Free motion (no force) state derivative for RK4. */
static void free_rhs(const og_machine *m, const og_real x[6], og_real dx[6])
{
    const og_real zero[3] = {0, 0, 0};
    og_real qdd[3];
    assert_int_equal(og_dyn_direct(m, x, x + 3, zero, qdd), OG_OK);
    for (int i = 0; i < 3; i++) {
        dx[i] = x[3 + i];
        dx[3 + i] = qdd[i];
    }
}

static void rk4_free(const og_machine *m, og_real x[6], og_real h)
{
    og_real k1[6], k2[6], k3[6], k4[6], y[6];
    free_rhs(m, x, k1);
    for (int i = 0; i < 6; i++) {
        y[i] = x[i] + OG_R(0.5) * h * k1[i];
    }
    free_rhs(m, y, k2);
    for (int i = 0; i < 6; i++) {
        y[i] = x[i] + OG_R(0.5) * h * k2[i];
    }
    free_rhs(m, y, k3);
    for (int i = 0; i < 6; i++) {
        y[i] = x[i] + h * k3[i];
    }
    free_rhs(m, y, k4);
    for (int i = 0; i < 6; i++) {
        x[i] += h / OG_R(6.0) * (k1[i] + OG_R(2.0) * k2[i] + OG_R(2.0) * k3[i] + k4[i]);
    }
}

/* T + V of state x. */
static double total_energy(const og_machine *m, const og_real x[6])
{
    og_dyn_terms t;
    assert_int_equal(og_dyn_terms_eval(m, x, x + 3, &t), OG_OK);
    return (double)og_dyn_kinetic_energy(&t, x + 3) +
           (double)og_dyn_potential_energy(m, x, t.p_m);
}

/* Integrate free motion from (q0, qd0) for n steps of h; return the largest relative drift of
 * T + V and check every visited pose is legal. */
static double energy_drift(const og_machine *m, const og_real q0[3], const og_real qd0[3],
                           og_real h, int n)
{
    og_real x[6];
    for (int i = 0; i < 3; i++) {
        x[i] = q0[i];
        x[3 + i] = qd0[i];
    }
    og_dyn_terms t0;
    assert_int_equal(og_dyn_terms_eval(m, q0, qd0, &t0), OG_OK);
    double t_kin = (double)og_dyn_kinetic_energy(&t0, qd0);
    double e0 = total_energy(m, x), drift = 0;
    for (int k = 0; k < n; k++) {
        rk4_free(m, x, h);
        assert_int_equal(og_kin_check_joints(m, x, NULL), OG_OK);
        drift = fmax(drift, fabs(total_energy(m, x) - e0) / t_kin);
    }
    return drift;
}

/* d. Gamma = 0, no friction, no gravity: RK4 at 10 kHz for 1 s crossing the workspace through
 * the isotropic pose (0.45 m/s joint speed), kinetic energy drift below 1e-9 relative (float
 * 1e-4: the state itself is rounded to 6e-8 every step). */
static void test_kinetic_energy_is_conserved_in_free_motion(void **state)
{
    (void)state;
    og_machine m;
    og_machine_defaults(&m);
    for (int i = 0; i < 3; i++) {
        m.gravity_m_s2[i] = 0;
        m.viscous_n_s_m[i] = 0;
        m.coulomb_n[i] = 0;
    }
    const og_real qd0[3] = {OG_R(0.3), OG_R(-0.25), OG_R(0.2)};
    og_real q0[3];
    for (int i = 0; i < 3; i++) {
        q0[i] = m.leg_length_m - OG_R(0.5) * qd0[i];
    }
    double drift = energy_drift(&m, q0, qd0, OG_R(1e-4), 10000);
    assert_true(drift < OG_TOL(1e-9, 1e-4));
}

/* d'. With gravity (all three components, uneven masses) and no friction, T + V is conserved:
 * 0.2 s of a throw upward along z at 10 kHz, drift below 1e-9 of T0 (float 1e-4). */
static void test_total_energy_is_conserved_under_gravity(void **state)
{
    (void)state;
    og_machine m;
    uneven_machine(&m);
    m.gravity_m_s2[0] = OG_R(1.5);
    m.gravity_m_s2[1] = OG_R(-2.0);
    for (int i = 0; i < 3; i++) {
        m.viscous_n_s_m[i] = 0;
        m.coulomb_n[i] = 0;
    }
    const og_real q0[3] = {m.leg_length_m, m.leg_length_m, m.leg_length_m};
    const og_real qd0[3] = {OG_R(0.2), OG_R(-0.1), OG_R(1.0)};
    double drift = energy_drift(&m, q0, qd0, OG_R(1e-4), 2000);
    assert_true(drift < OG_TOL(1e-9, 1e-4));
}

/* e. G = dV/dq: central differences of og_dyn_potential_energy (p by the MGD), 300 random
 * poses, gravity with three components; relative 1e-6 (float 2e-3) of max(|G|, 1 N). V = 0 at
 * q = 0, p = 0. */
static void test_gravity_is_gradient_of_potential_energy(void **state)
{
    (void)state;
    og_machine m;
    og_rng r;
    uneven_machine(&m);
    m.gravity_m_s2[0] = OG_R(1.5);
    m.gravity_m_s2[1] = OG_R(-2.5);
    og_rng_seed(&r, 14);
    const og_real zero[3] = {0, 0, 0};
    assert_near(og_dyn_potential_energy(&m, zero, zero), 0.0, 0.0);

    for (int n = 0; n < 300; n++) {
        og_real q[3], p[3], jac[3][3], g[3];
        random_joints(&r, &m, 0.005, q);
        assert_int_equal(og_kin_mgd(&m, q, p), OG_OK);
        assert_int_equal(og_kin_jac(&m, p, q, jac), OG_OK);
        og_dyn_gravity(&m, jac, g);
        double scale = fmax(max_abs(g), 1.0);
        const og_real h = OG_TOL(OG_R(1e-5), OG_R(2e-3));
        for (int k = 0; k < 3; k++) {
            og_real qp[3] = {q[0], q[1], q[2]}, qm[3] = {q[0], q[1], q[2]}, pp[3], pm[3];
            qp[k] += h;
            qm[k] -= h;
            assert_int_equal(og_kin_mgd(&m, qp, pp), OG_OK);
            assert_int_equal(og_kin_mgd(&m, qm, pm), OG_OK);
            double fd = ((double)og_dyn_potential_energy(&m, qp, pp) -
                         (double)og_dyn_potential_energy(&m, qm, pm)) /
                        ((double)qp[k] - (double)qm[k]);
            assert_near(g[k], fd, OG_TOL(1e-6, 2e-3) * scale);
        }
    }
}

/* f. Coriolis/centrifugal term against Lagrange: H_c = Adot qd - 1/2 d(qd^T A qd)/dq, Adot the
 * central difference of A along qd, the gradient by central differences along each q_k.
 * 300 random states; relative 1e-6 (float 2e-2) of max(|H_c|, 1 N). */
static void test_coriolis_matches_lagrange_finite_differences(void **state)
{
    (void)state;
    og_machine m;
    og_rng r;
    uneven_machine(&m);
    og_rng_seed(&r, 15);

    for (int n = 0; n < 300; n++) {
        og_real q[3], qd[3];
        og_dyn_terms t;
        random_joints(&r, &m, 0.01, q);
        random_vec(&r, 1.2, qd);
        assert_int_equal(og_dyn_terms_eval(&m, q, qd, &t), OG_OK);

        const og_real h = OG_TOL(OG_R(1e-6), OG_R(1e-3));
        og_real qp[3], qm[3], ap[3][3], am[3][3];
        for (int i = 0; i < 3; i++) {
            qp[i] = q[i] + h * qd[i];
            qm[i] = q[i] - h * qd[i];
        }
        inertia_at(&m, qp, ap);
        inertia_at(&m, qm, am);
        double adot_qd[3];
        for (int i = 0; i < 3; i++) {
            adot_qd[i] = 0;
            for (int k = 0; k < 3; k++) {
                adot_qd[i] += ((double)ap[i][k] - (double)am[i][k]) / (2.0 * (double)h) *
                              (double)qd[k];
            }
        }
        double hc[3];
        for (int k = 0; k < 3; k++) {
            og_real qkp[3] = {q[0], q[1], q[2]}, qkm[3] = {q[0], q[1], q[2]};
            qkp[k] += h;
            qkm[k] -= h;
            inertia_at(&m, qkp, ap);
            inertia_at(&m, qkm, am);
            double grad =
                (quad_form(ap, qd) - quad_form(am, qd)) / ((double)qkp[k] - (double)qkm[k]);
            hc[k] = adot_qd[k] - 0.5 * grad;
        }
        double scale = fmax(fmax(fabs(hc[0]), fmax(fabs(hc[1]), fabs(hc[2]))), 1.0);
        for (int k = 0; k < 3; k++) {
            assert_near(t.coriolis_n[k], hc[k], OG_TOL(1e-6, 2e-2) * scale);
        }
    }
}

/* Friction: Fv qd + Fs tanh(v_sign / scale); the Coulomb part follows v_sign, not qd
 * (1e-12 N, float 1e-4). */
static void test_friction_is_viscous_plus_smooth_coulomb_of_v_sign(void **state)
{
    (void)state;
    og_machine m;
    og_machine_defaults(&m);
    m.viscous_n_s_m[1] = OG_R(55.0);
    m.coulomb_n[2] = OG_R(12.0);
    const og_real s = m.coulomb_smooth_m_s;
    const og_real qd[3] = {OG_R(-0.1), OG_R(0.2), OG_R(0.0)};
    const og_real vs[3] = {OG_R(0.1), s, OG_R(0.0)};
    og_real f[3];
    og_dyn_friction(&m, qd, vs, f);
    assert_near(f[0], 40.0 * -0.1 + 30.0 * tanh(0.1 / (double)s), OG_TOL(1e-12, 1e-4));
    assert_near(f[1], 55.0 * 0.2 + 30.0 * tanh(1.0), OG_TOL(1e-12, 1e-4));
    assert_near(f[2], 0.0, 0.0);
}

/* g. Unreachable, non-finite or non-positive q gives the MGD's code from every entry point;
 * non-finite qd, qdd or force gives OG_EINVAL. */
static void test_dynamics_return_kinematic_error_for_bad_joints(void **state)
{
    (void)state;
    og_machine m;
    og_machine_defaults(&m);
    const og_real far[3] = {2, 2, 2};
    const og_real nan_q[3] = {OG_R(0.7), (og_real)NAN, OG_R(0.7)};
    const og_real neg_q[3] = {OG_R(0.7), OG_R(-0.1), OG_R(0.7)};
    const og_real good[3] = {OG_R(0.7), OG_R(0.75), OG_R(0.8)};
    const og_real zero[3] = {0, 0, 0};
    const og_real bad_v[3] = {0, (og_real)INFINITY, 0};
    const og_real *qs[3] = {far, nan_q, neg_q};
    const int codes[3] = {OG_EUNREACHABLE, OG_EINVAL, OG_EINVAL};
    og_real out[3], p[3];
    og_dyn_terms t;

    for (int c = 0; c < 3; c++) {
        assert_int_equal(og_kin_mgd(&m, qs[c], p), codes[c]);
        assert_int_equal(og_dyn_inverse(&m, qs[c], zero, zero, out), codes[c]);
        assert_int_equal(og_dyn_direct(&m, qs[c], zero, zero, out), codes[c]);
        assert_int_equal(og_dyn_terms_eval(&m, qs[c], zero, &t), codes[c]);
    }
    assert_int_equal(og_dyn_inverse(&m, good, bad_v, zero, out), OG_EINVAL);
    assert_int_equal(og_dyn_inverse(&m, good, zero, bad_v, out), OG_EINVAL);
    assert_int_equal(og_dyn_direct(&m, good, bad_v, zero, out), OG_EINVAL);
    assert_int_equal(og_dyn_direct(&m, good, zero, bad_v, out), OG_EINVAL);
    assert_int_equal(og_kin_mgd(&m, good, p), OG_OK);
    assert_int_equal(og_dyn_terms_eval_at(&m, good, p, bad_v, &t), OG_EINVAL);
    assert_int_equal(og_dyn_terms_eval_at(&m, good, p, zero, &t), OG_OK);
}

/* g. Cholesky rejects indefinite, negative, singular and NaN matrices with OG_ESINGULAR. */
static void test_solve_spd_rejects_non_positive_definite_matrix(void **state)
{
    (void)state;
    const og_real b[3] = {1, 2, 3};
    const og_real bad[7][3][3] = {
        {{1, 0, 0}, {0, 1, 0}, {0, 0, -1}},
        {{1, 0, 0}, {0, 1, 1}, {0, 1, 1}},
        {{1, 0, 0}, {0, -1, 0}, {0, 0, 1}},
        {{1, 2, 0}, {2, 1, 0}, {0, 0, 1}},
        {{1, 1, 0}, {1, 1, 0}, {0, 0, 1}},
        {{0, 0, 0}, {0, 0, 0}, {0, 0, 0}},
        {{1, 0, 0}, {0, (og_real)NAN, 0}, {0, 0, 1}},
    };
    og_real x[3];
    for (int c = 0; c < 7; c++) {
        assert_int_equal(og_dyn_solve_spd(bad[c], b, x), OG_ESINGULAR);
    }
}

/* Cholesky solves a known SPD system: 1e-13 (float 1e-6). */
static void test_solve_spd_solves_known_system(void **state)
{
    (void)state;
    const og_real a[3][3] = {{4, 2, OG_R(0.4)}, {2, 5, 1}, {OG_R(0.4), 1, 3}};
    const og_real xe[3] = {OG_R(1.5), OG_R(-2.0), OG_R(0.25)};
    og_real b[3], x[3];
    for (int i = 0; i < 3; i++) {
        b[i] = a[i][0] * xe[0] + a[i][1] * xe[1] + a[i][2] * xe[2];
    }
    assert_int_equal(og_dyn_solve_spd(a, b, x), OG_OK);
    for (int i = 0; i < 3; i++) {
        assert_near(x[i], xe[i], OG_TOL(1e-13, 1e-6));
    }
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_inertia_is_symmetric_positive_definite_over_workspace),
        cmocka_unit_test(test_inertia_at_isotropic_pose_equals_closed_form),
        cmocka_unit_test(test_kinetic_energy_equals_body_sum_of_rods),
        cmocka_unit_test(test_direct_dynamics_inverts_inverse_dynamics),
        cmocka_unit_test(test_kinetic_energy_is_conserved_in_free_motion),
        cmocka_unit_test(test_total_energy_is_conserved_under_gravity),
        cmocka_unit_test(test_gravity_is_gradient_of_potential_energy),
        cmocka_unit_test(test_coriolis_matches_lagrange_finite_differences),
        cmocka_unit_test(test_friction_is_viscous_plus_smooth_coulomb_of_v_sign),
        cmocka_unit_test(test_dynamics_return_kinematic_error_for_bad_joints),
        cmocka_unit_test(test_solve_spd_rejects_non_positive_definite_matrix),
        cmocka_unit_test(test_solve_spd_solves_known_system),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
