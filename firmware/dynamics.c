/* dynamics.c - Lagrange dynamic model of the Orthoglide in joint space (docs/model.md).
 *
 * Bodies as point masses with velocity J_b qd: carriage i (E_i qd), platform (J qd), and leg i as
 * a uniform bar, i.e. m/6 at each end (E_i qd, J qd) and 2m/3 at the midpoint ((E_i + J) qd / 2),
 * with E_i = e_i e_i^T. A = sum m_b J_b^T J_b, H_c = sum m_b J_b^T Jdot_b qd, G = dV/dq.
 */
#include "dynamics.h"

#include "kinematics.h"

/* Sum of the leg masses (kg). */
static og_real leg_mass_sum(const og_machine *m)
{
    return m->leg_mass_kg[0] + m->leg_mass_kg[1] + m->leg_mass_kg[2];
}

/* Smooth sign tanh(v / scale); the hard sign when the scale is not positive. */
static og_real smooth_sign(og_real v, og_real scale)
{
    if (scale > 0) {
        return og_tanh(v / scale);
    }
    return (v > 0) ? OG_R(1.0) : ((v < 0) ? -OG_R(1.0) : OG_R(0.0));
}

/* Coriolis/centrifugal forces from J and the Cartesian bias a_c = Jdot qd:
 * H_c = (m_p + sum m_leg/3) J^T a_c + sum_i (m_leg,i / 6) E_i a_c. */
static void coriolis(const og_machine *m, const og_real j[3][3], const og_real a_c[3],
                     og_real h_n[3])
{
    const og_real mj = m->platform_mass_kg + leg_mass_sum(m) / OG_R(3.0);

    for (int r = 0; r < 3; r++) {
        og_real jt_a = j[0][r] * a_c[0] + j[1][r] * a_c[1] + j[2][r] * a_c[2];
        h_n[r] = mj * jt_a + m->leg_mass_kg[r] / OG_R(6.0) * a_c[r];
    }
}

void og_dyn_inertia(const og_machine *m, const og_real j[3][3], og_real a[3][3])
{
    const og_real mj = m->platform_mass_kg + leg_mass_sum(m) / OG_R(3.0);

    /* (m_p + sum m_leg/3) J^T J + sum_i (m_leg,i/6)(E_i J + J^T E_i) + diag(m_c,i + m_leg,i/3):
     * (E_i J) has row i of J in row i, (J^T E_i) its transpose. */
    for (int r = 0; r < 3; r++) {
        for (int c = 0; c < 3; c++) {
            og_real jtj = j[0][r] * j[0][c] + j[1][r] * j[1][c] + j[2][r] * j[2][c];
            a[r][c] = mj * jtj + m->leg_mass_kg[r] / OG_R(6.0) * j[r][c] +
                      m->leg_mass_kg[c] / OG_R(6.0) * j[c][r];
        }
        a[r][r] += m->carriage_mass_kg[r] + m->leg_mass_kg[r] / OG_R(3.0);
    }
}

void og_dyn_gravity(const og_machine *m, const og_real j[3][3], og_real g_n[3])
{
    const og_real *g = m->gravity_m_s2;
    const og_real mj = m->platform_mass_kg + leg_mass_sum(m) / OG_R(2.0);

    /* G = -(m_c,i + m_leg,i/2) g_i - (m_p + sum m_leg/2) (J^T g)_i. */
    for (int r = 0; r < 3; r++) {
        og_real jt_g = j[0][r] * g[0] + j[1][r] * g[1] + j[2][r] * g[2];
        g_n[r] = -(m->carriage_mass_kg[r] + m->leg_mass_kg[r] / OG_R(2.0)) * g[r] - mj * jt_g;
    }
}

void og_dyn_friction(const og_machine *m, const og_real qd_m_s[3], const og_real v_sign_m_s[3],
                     og_real f_n[3])
{
    for (int i = 0; i < 3; i++) {
        f_n[i] = m->viscous_n_s_m[i] * qd_m_s[i] +
                 m->coulomb_n[i] * smooth_sign(v_sign_m_s[i], m->coulomb_smooth_m_s);
    }
}

int og_dyn_terms_eval_at(const og_machine *m, const og_real q_m[3], const og_real p_m[3],
                         const og_real qd_m_s[3], og_dyn_terms *t)
{
    og_real pd[3], a_c[3];
    int err;

    if (!og_all_finite(q_m, 3) || !og_all_finite(p_m, 3) || !og_all_finite(qd_m_s, 3)) {
        return OG_EINVAL;
    }
    for (int i = 0; i < 3; i++) {
        t->p_m[i] = p_m[i];
    }
    if ((err = og_kin_jac(m, p_m, q_m, t->j)) != OG_OK) {
        return err;
    }
    for (int r = 0; r < 3; r++) {
        pd[r] = t->j[r][0] * qd_m_s[0] + t->j[r][1] * qd_m_s[1] + t->j[r][2] * qd_m_s[2];
    }
    if ((err = og_kin_jdot_qdot(t->j, p_m, q_m, pd, qd_m_s, a_c)) != OG_OK) {
        return err;
    }
    og_dyn_inertia(m, t->j, t->a);
    coriolis(m, t->j, a_c, t->coriolis_n);
    og_dyn_gravity(m, t->j, t->gravity_n);
    return OG_OK;
}

int og_dyn_terms_eval(const og_machine *m, const og_real q_m[3], const og_real qd_m_s[3],
                      og_dyn_terms *t)
{
    og_real p[3];
    int err;

    if ((err = og_kin_mgd(m, q_m, p)) != OG_OK) {
        return err;
    }
    return og_dyn_terms_eval_at(m, q_m, p, qd_m_s, t);
}

og_real og_dyn_kinetic_energy(const og_dyn_terms *t, const og_real qd_m_s[3])
{
    og_real e = 0;

    for (int r = 0; r < 3; r++) {
        e += qd_m_s[r] *
             (t->a[r][0] * qd_m_s[0] + t->a[r][1] * qd_m_s[1] + t->a[r][2] * qd_m_s[2]);
    }
    return OG_R(0.5) * e;
}

og_real og_dyn_potential_energy(const og_machine *m, const og_real q_m[3], const og_real p_m[3])
{
    const og_real *g = m->gravity_m_s2;
    const og_real mp = m->platform_mass_kg + leg_mass_sum(m) / OG_R(2.0);
    og_real v = 0;

    /* V = -g . (sum m_c,i q_i e_i + m_p p + sum m_leg,i (q_i e_i + p) / 2). */
    for (int i = 0; i < 3; i++) {
        v -= g[i] * ((m->carriage_mass_kg[i] + m->leg_mass_kg[i] / OG_R(2.0)) * q_m[i] +
                     mp * p_m[i]);
    }
    return v;
}

int og_dyn_inverse(const og_machine *m, const og_real q_m[3], const og_real qd_m_s[3],
                   const og_real qdd_m_s2[3], og_real force_n[3])
{
    og_dyn_terms t;
    og_real f[3];
    int err;

    if (!og_all_finite(qdd_m_s2, 3)) {
        return OG_EINVAL;
    }
    if ((err = og_dyn_terms_eval(m, q_m, qd_m_s, &t)) != OG_OK) {
        return err;
    }
    og_dyn_friction(m, qd_m_s, qd_m_s, f);
    for (int r = 0; r < 3; r++) {
        force_n[r] = t.a[r][0] * qdd_m_s2[0] + t.a[r][1] * qdd_m_s2[1] +
                     t.a[r][2] * qdd_m_s2[2] + t.coriolis_n[r] + t.gravity_n[r] + f[r];
    }
    return OG_OK;
}

int og_dyn_direct(const og_machine *m, const og_real q_m[3], const og_real qd_m_s[3],
                  const og_real force_n[3], og_real qdd_m_s2[3])
{
    og_dyn_terms t;
    og_real f[3], b[3];
    int err;

    if (!og_all_finite(force_n, 3)) {
        return OG_EINVAL;
    }
    if ((err = og_dyn_terms_eval(m, q_m, qd_m_s, &t)) != OG_OK) {
        return err;
    }
    og_dyn_friction(m, qd_m_s, qd_m_s, f);
    for (int r = 0; r < 3; r++) {
        b[r] = force_n[r] - t.coriolis_n[r] - t.gravity_n[r] - f[r];
    }
    return og_dyn_solve_spd(t.a, b, qdd_m_s2);
}

int og_dyn_solve_spd(const og_real a[3][3], const og_real b[3], og_real x[3])
{
    og_real l[3][3] = {{0}};
    og_real y[3];
    og_real scale = 0;

    for (int i = 0; i < 3; i++) {
        scale = og_fmax(scale, og_fabs(a[i][i]));
    }
    /* Cholesky a = L L^T; a pivot at or below the rounding level of the diagonal means a is not
     * (numerically) positive definite. NaN entries fail the same test. */
    for (int c = 0; c < 3; c++) {
        og_real d = a[c][c];
        for (int k = 0; k < c; k++) {
            d -= l[c][k] * l[c][k];
        }
        if (!(d > OG_R(16.0) * OG_REAL_EPS * scale)) {
            return OG_ESINGULAR;
        }
        l[c][c] = og_sqrt(d);
        for (int r = c + 1; r < 3; r++) {
            og_real s = a[r][c];
            for (int k = 0; k < c; k++) {
                s -= l[r][k] * l[c][k];
            }
            l[r][c] = s / l[c][c];
        }
    }
    /* Forward then backward substitution. */
    for (int r = 0; r < 3; r++) {
        og_real s = b[r];
        for (int k = 0; k < r; k++) {
            s -= l[r][k] * y[k];
        }
        y[r] = s / l[r][r];
    }
    for (int r = 2; r >= 0; r--) {
        og_real s = y[r];
        for (int k = r + 1; k < 3; k++) {
            s -= l[k][r] * x[k];
        }
        x[r] = s / l[r][r];
    }
    return OG_OK;
}
