/* fx_dyn.c - the Lagrange dynamic model of dynamics.c in Q formats (fx_dyn.h). */
#include "fx_dyn.h"

#include <stddef.h>

/* The product a b of two int32_t, divided by 2^pre (floor): with pre = 1 a sum of three such
 * terms, with pre = 2 a sum of five, cannot overflow int64_t. */
static int64_t prod(int32_t a, int32_t b, int pre)
{
    return ((int64_t)a * b) >> pre;
}

/* x 2^k without the undefined left shift of a negative value. */
static int64_t scale_up(int32_t x, int k)
{
    return (int64_t)x * ((int64_t)1 << k);
}

int og_fx_dyn_model_init(const og_machine *m, og_fx_dyn_model *d)
{
    const og_real *g = m->gravity_m_s2;
    const og_real legs = m->leg_mass_kg[0] + m->leg_mass_kg[1] + m->leg_mass_kg[2];
    const og_real mj = m->platform_mass_kg + legs / OG_R(3.0);
    const og_real mg = m->platform_mass_kg + legs / OG_R(2.0);
    const og_real scale = m->coulomb_smooth_m_s;
    bool ok = true;

    /* The same expressions as dynamics.c, each rounded once into its format. */
    d->inertia_j_kg = og_fx_from_real(mj, OG_FX_MASS_FRAC, &ok);
    for (int i = 0; i < 3; i++) {
        d->leg_sixth_kg[i] = og_fx_from_real(m->leg_mass_kg[i] / OG_R(6.0), OG_FX_MASS_FRAC, &ok);
        d->inertia_diag_kg[i] = og_fx_from_real(
            m->carriage_mass_kg[i] + m->leg_mass_kg[i] / OG_R(3.0), OG_FX_MASS_FRAC, &ok);
        d->gravity_axis_n[i] =
            og_fx_from_real(-(m->carriage_mass_kg[i] + m->leg_mass_kg[i] / OG_R(2.0)) * g[i],
                            OG_FX_FORCE_FRAC, &ok);
        d->gravity_weight_n[i] = og_fx_from_real(-mg * g[i], OG_FX_FORCE_FRAC, &ok);
        d->viscous_n_s_m[i] = og_fx_from_real(m->viscous_n_s_m[i], OG_FX_FORCE_FRAC, &ok);
        d->coulomb_n[i] = og_fx_from_real(m->coulomb_n[i], OG_FX_FORCE_FRAC, &ok);
    }
    /* 1 / scale in the finest format that keeps it below 2^30 (tanh's argument is then
     * v inv >> (frac + 2) in Q24 without overflow); hard sign for a scale that is not
     * positive, as dynamics.c. */
    d->coulomb_hard_sign = !(scale > 0);
    d->coulomb_inv_scale = 0;
    d->coulomb_inv_frac = 0;
    if (!(scale == scale)) {
        ok = false;
    } else if (scale > 0) {
        const og_real inv = OG_R(1.0) / scale;
        int f = 30;
        while (f > 0 && !(inv * (og_real)((int64_t)1 << f) < OG_R(1073741824.0))) {
            f--;
        }
        if (!(inv < OG_R(1073741824.0))) {
            ok = false;
        }
        d->coulomb_inv_frac = f;
        d->coulomb_inv_scale = og_fx_from_real(inv, f, &ok);
    }
    return ok ? OG_OK : OG_EINVAL;
}

/* (m_p + sum m_leg/3) J in Q22, shared by the inertia matrix and the Coriolis forces. */
static void mass_weighted_jac(const og_fx_dyn_model *d, const og_fx_ratio j[3][3],
                              og_fx_mass mj[3][3])
{
    for (int k = 0; k < 3; k++) {
        for (int c = 0; c < 3; c++) {
            mj[k][c] = og_fx_mul(d->inertia_j_kg, j[k][c], OG_FX_RATIO_FRAC);
        }
    }
}

/* A from J and mj = (m_p + sum m_leg/3) J: the upper triangle, mirrored. */
static void inertia_of(const og_fx_dyn_model *d, const og_fx_ratio j[3][3],
                       const og_fx_mass mj[3][3], og_fx_mass a[3][3])
{
    for (int r = 0; r < 3; r++) {
        for (int c = r; c < 3; c++) {
            /* Q22 x Q28 = Q50 products >> 2: a Q48 sum of five terms and the diagonal. */
            int64_t s = prod(mj[0][r], j[0][c], 2) + prod(mj[1][r], j[1][c], 2) +
                        prod(mj[2][r], j[2][c], 2) + prod(d->leg_sixth_kg[r], j[r][c], 2) +
                        prod(d->leg_sixth_kg[c], j[c][r], 2);
            if (r == c) {
                s += scale_up(d->inertia_diag_kg[r], 26);
            }
            a[r][c] = og_fx_round32(s, 26);
            a[c][r] = a[r][c];
        }
    }
}

/* H_c = mj^T a_c + (m_leg,r / 6) a_c[r]: Q22 x Q20 = Q42 products >> 2, a Q40 sum. */
static void coriolis_of(const og_fx_dyn_model *d, const og_fx_mass mj[3][3], const og_fx_acc a_c[3],
                        og_fx_force h[3])
{
    for (int r = 0; r < 3; r++) {
        const int64_t s = prod(mj[0][r], a_c[0], 2) + prod(mj[1][r], a_c[1], 2) +
                          prod(mj[2][r], a_c[2], 2) + prod(d->leg_sixth_kg[r], a_c[r], 2);
        h[r] = og_fx_round32(s, 24);
    }
}

void og_fx_dyn_inertia(const og_fx_dyn_model *d, const og_fx_ratio j[3][3], og_fx_mass a[3][3])
{
    og_fx_mass mj[3][3];

    mass_weighted_jac(d, j, mj);
    inertia_of(d, j, mj, a);
}

void og_fx_dyn_coriolis(const og_fx_dyn_model *d, const og_fx_ratio j[3][3], const og_fx_acc a_c[3],
                        og_fx_force h[3])
{
    og_fx_mass mj[3][3];

    mass_weighted_jac(d, j, mj);
    coriolis_of(d, mj, a_c, h);
}

void og_fx_dyn_gravity(const og_fx_dyn_model *d, const og_fx_ratio j[3][3], og_fx_force g[3])
{
    /* G_r = gravity_axis_n[r] + sum_k J[k][r] gravity_weight_n[k]: Q28 x Q16 = Q44 >> 1. */
    for (int r = 0; r < 3; r++) {
        const int64_t s =
            scale_up(d->gravity_axis_n[r], 27) + prod(j[0][r], d->gravity_weight_n[0], 1) +
            prod(j[1][r], d->gravity_weight_n[1], 1) + prod(j[2][r], d->gravity_weight_n[2], 1);
        g[r] = og_fx_round32(s, 27);
    }
}

/* The smooth sign tanh(v / scale) in Q30, the hard sign when the scale is not positive (and at
 * v = 0, a plan's rest: tanh(0) = 0 without og_fx_tanh's division). */
static og_fx_unit smooth_sign(const og_fx_dyn_model *d, og_fx_vel v)
{
    if (d->coulomb_hard_sign || v == 0) {
        return v > 0 ? OG_FX_ONE(30) : (v < 0 ? -OG_FX_ONE(30) : 0);
    }
    /* v / scale = v inv: Q26 x Q(frac) -> Q24 (saturated: tanh is 1 from 11 on). */
    const int32_t x = og_fx_mul(v, d->coulomb_inv_scale, d->coulomb_inv_frac + 2);
    return og_fx_tanh(x, 24);
}

void og_fx_dyn_friction(const og_fx_dyn_model *d, const og_fx_vel qd[3], const og_fx_vel v_sign[3],
                        og_fx_force f[3])
{
    for (int i = 0; i < 3; i++) {
        /* Fv qd: Q16 x Q26 -> Q16; Fs s(v): Q16 x Q30 -> Q16. */
        const int64_t viscous = og_fx_rshift64((int64_t)d->viscous_n_s_m[i] * qd[i], 26);
        const int64_t coulomb =
            og_fx_rshift64((int64_t)d->coulomb_n[i] * smooth_sign(d, v_sign[i]), 30);
        f[i] = og_fx_sat32(viscous + coulomb);
    }
}

int og_fx_dyn_terms_from_jac(const og_fx_dyn_model *d, const og_fx_len q[3], const og_fx_len p[3],
                             const og_fx_vel qd[3], const og_fx_ratio j[3][3], og_fx_dyn_terms *t)
{
    og_fx_vel pd[3];
    og_fx_acc c[3], a_c[3];
    og_fx_mass mj[3][3];
    int err;

    /* pd = J qd (Q28 x Q26 >> 1, Q53 sum -> Q26), c from the kinematics, a_c = Jdot qd = J c
     * (Q28 x Q20 >> 1, Q47 sum -> Q20). */
    for (int r = 0; r < 3; r++) {
        pd[r] = og_fx_round32(
            prod(j[r][0], qd[0], 1) + prod(j[r][1], qd[1], 1) + prod(j[r][2], qd[2], 1), 27);
    }
    if ((err = og_fx_kin_accel_bias(p, q, pd, qd, c)) != OG_OK) {
        return err;
    }
    for (int r = 0; r < 3; r++) {
        a_c[r] = og_fx_round32(
            prod(j[r][0], c[0], 1) + prod(j[r][1], c[1], 1) + prod(j[r][2], c[2], 1), 27);
    }
    for (int r = 0; r < 3; r++) {
        t->p[r] = p[r];
        for (int k = 0; k < 3; k++) {
            t->j[r][k] = j[r][k];
        }
    }
    mass_weighted_jac(d, j, mj);
    inertia_of(d, j, mj, t->a);
    coriolis_of(d, mj, a_c, t->coriolis);
    og_fx_dyn_gravity(d, j, t->gravity);
    return OG_OK;
}

int og_fx_dyn_terms_eval_at(const og_fx_kin_model *kin, const og_fx_dyn_model *d,
                            const og_fx_len q[3], const og_fx_len p[3], const og_fx_vel qd[3],
                            og_fx_dyn_terms *t)
{
    og_fx_ratio j[3][3];
    int err;

    (void)kin;
    if ((err = og_fx_kin_jac(p, q, j)) != OG_OK) {
        return err;
    }
    return og_fx_dyn_terms_from_jac(d, q, p, qd, j, t);
}

int og_fx_dyn_terms_eval(const og_fx_kin_model *kin, const og_fx_dyn_model *d, const og_fx_len q[3],
                         const og_fx_vel qd[3], og_fx_dyn_terms *t)
{
    og_fx_len p[3];
    int err;

    if ((err = og_fx_kin_mgd(kin, q, p)) != OG_OK) {
        return err;
    }
    return og_fx_dyn_terms_eval_at(kin, d, q, p, qd, t);
}

void og_fx_dyn_force(const og_fx_dyn_terms *t, const og_fx_acc qdd[3], const og_fx_force extra[3],
                     og_fx_force force[3])
{
    /* A qdd: Q22 x Q20 = Q42 >> 2, a Q40 sum with the forces (Q16 << 24). */
    for (int r = 0; r < 3; r++) {
        int64_t s = prod(t->a[r][0], qdd[0], 2) + prod(t->a[r][1], qdd[1], 2) +
                    prod(t->a[r][2], qdd[2], 2) + scale_up(t->coriolis[r], 24) +
                    scale_up(t->gravity[r], 24);
        if (extra != NULL) {
            s += scale_up(extra[r], 24);
        }
        force[r] = og_fx_round32(s, 24);
    }
}

int og_fx_dyn_inverse(const og_fx_kin_model *kin, const og_fx_dyn_model *d, const og_fx_len q[3],
                      const og_fx_vel qd[3], const og_fx_acc qdd[3], og_fx_force force[3])
{
    og_fx_dyn_terms t;
    og_fx_force f[3];
    int err;

    if ((err = og_fx_dyn_terms_eval(kin, d, q, qd, &t)) != OG_OK) {
        return err;
    }
    og_fx_dyn_friction(d, qd, qd, f);
    og_fx_dyn_force(&t, qdd, f, force);
    return OG_OK;
}
