/* fx_dyn.h - the dynamic model of dynamics.h in Q formats (fx.h), for the fixed-point servo path
 * (make REAL=fixed, docs/fixed-point.md).
 *
 *   Gamma = A(q) qdd + H_c(q, qd) + G(q) + Fv qd + Fs s(v_sign)
 *
 * Same bodies, same formulas as dynamics.c: A = (m_p + sum m_leg/3) J^T J + sum_i (m_leg,i/6)
 * (E_i J + J^T E_i) + diag(m_c,i + m_leg,i/3), H_c = (m_p + sum m_leg/3) J^T a_c + sum_i
 * (m_leg,i/6) E_i a_c with a_c = Jdot qd = J c, G_i = -(m_c,i + m_leg,i/2) g_i - (m_p + sum
 * m_leg/2) (J^T g)_i, s() = tanh(v / coulomb_smooth_m_s) (the hard sign when the scale is not
 * positive).
 *
 * Formats: masses og_fx_mass (Q9.22 kg), forces og_fx_force (Q15.16 N; Fv in Q16 N s/m), J
 * og_fx_ratio (Q3.28), positions og_fx_len (Q2.29 m), velocities og_fx_vel (Q5.26 m/s),
 * accelerations og_fx_acc (Q11.20 m/s^2). Internal formats of the products (int64_t sums; each
 * product of two int32_t is pre-shifted by the bits the sum needs so that no sum can overflow,
 * whatever the int32_t operands; one rounding to nearest at the end, saturated to int32_t):
 *   (m_p + sum m_leg/3) J        Q22 kg, the "mass-weighted J" shared by A and H_c (rounded)
 *   A                            Q50 products (Q22 x Q28) >> 2 -> Q48 sum -> Q22
 *   pd = J qd                    Q54 (Q28 x Q26) >> 1 -> Q53 sum -> Q26
 *   a_c = J c                    Q48 (Q28 x Q20) >> 1 -> Q47 sum -> Q20
 *   H_c                          Q42 (Q22 x Q20) >> 2 -> Q40 sum -> Q16
 *   G                            Q44 (Q28 x Q16) >> 1 -> Q43 sum -> Q16
 *   Fv qd                        Q42 (Q16 x Q26) -> Q16
 *   Fs s(v)                      v / scale in Q24 (tanh's argument, +-128), Q46 (Q16 x Q30) -> Q16
 *   A qdd + forces               Q42 (Q22 x Q20) >> 2 -> Q40 sum -> Q16
 * The model is valid while every quantity stays in its format: J entries within +-8 (the
 * workspace keeps them within +-2), Cartesian bias within +-2048 m/s^2, forces within +-32768 N;
 * beyond, the results saturate (never wrap). Integer only; nothing here allocates or touches
 * og_real except og_fx_dyn_model_init (host side).
 */
#ifndef OG_FX_DYN_H
#define OG_FX_DYN_H

#include "fx.h"
#include "fx_kin.h"
#include "machine.h"
#include "og_error.h"

#ifdef __cplusplus
extern "C" {
#endif

/* The constant dynamic model in Q formats, built once from an og_machine. */
typedef struct og_fx_dyn_model {
    og_fx_mass inertia_j_kg;         /* m_p + sum m_leg / 3: weight of J^T J and J^T a_c */
    og_fx_mass leg_sixth_kg[3];      /* m_leg,i / 6: weight of E_i J + J^T E_i and E_i a_c */
    og_fx_mass inertia_diag_kg[3];   /* m_c,i + m_leg,i / 3 */
    og_fx_force gravity_axis_n[3];   /* -(m_c,i + m_leg,i / 2) g_i */
    og_fx_force gravity_weight_n[3]; /* -(m_p + sum m_leg / 2) g: G = gravity_axis_n
                                        + J^T gravity_weight_n */
    og_fx_force viscous_n_s_m[3];    /* Fv, N s/m in Q16 */
    og_fx_force coulomb_n[3];        /* Fs */
    bool coulomb_hard_sign;          /* coulomb_smooth_m_s <= 0: s() is the sign */
    int32_t coulomb_inv_scale;       /* 1 / coulomb_smooth_m_s (s/m) in Q(coulomb_inv_frac) */
    int coulomb_inv_frac;            /* 0..30, the most that keeps the value below 2^30 */
} og_fx_dyn_model;

/* Configuration-dependent terms at one state (as og_dyn_terms). */
typedef struct og_fx_dyn_terms {
    og_fx_len p[3];          /* platform point */
    og_fx_ratio j[3][3];     /* J = dp/dq */
    og_fx_mass a[3][3];      /* inertia matrix A(q), symmetric */
    og_fx_force coriolis[3]; /* Coriolis/centrifugal part of H(q, qd) */
    og_fx_force gravity[3];  /* gravity part of H(q) */
} og_fx_dyn_terms;

/* Host side: d from m. Returns OG_OK, OG_EINVAL (a value not finite or outside its format:
 * masses beyond +-512 kg, forces, Fv and the weights beyond +-32768 N, a Coulomb scale below
 * 9.4e-10 m/s). */
int og_fx_dyn_model_init(const og_machine *m, og_fx_dyn_model *d);

/* Inertia matrix A(q) (og_fx_mass) from J (og_fx_ratio), as og_dyn_inertia. */
void og_fx_dyn_inertia(const og_fx_dyn_model *d, const og_fx_ratio j[3][3], og_fx_mass a[3][3]);

/* Gravity forces G(q) (og_fx_force) from J, as og_dyn_gravity. */
void og_fx_dyn_gravity(const og_fx_dyn_model *d, const og_fx_ratio j[3][3], og_fx_force g[3]);

/* Coriolis/centrifugal forces H_c (og_fx_force) from J and the Cartesian bias a_c = Jdot qd
 * (og_fx_acc), as the coriolis() of dynamics.c. */
void og_fx_dyn_coriolis(const og_fx_dyn_model *d, const og_fx_ratio j[3][3], const og_fx_acc a_c[3],
                        og_fx_force h[3]);

/* Friction forces Fv qd + Fs s(v_sign) (og_fx_force) from the joint velocity qd and the
 * velocity v_sign that signs the Coulomb part (og_fx_vel), as og_dyn_friction. */
void og_fx_dyn_friction(const og_fx_dyn_model *d, const og_fx_vel qd[3], const og_fx_vel v_sign[3],
                        og_fx_force f[3]);

/* The terms at (q, p, qd) when J at (p, q) is already known (the controller's check computed
 * it): pd = J qd, c from og_fx_kin_accel_bias, a_c = J c, then A, H_c, G.
 * Returns OG_OK, OG_ESINGULAR (p_i = q_i, from og_fx_kin_accel_bias). */
int og_fx_dyn_terms_from_jac(const og_fx_dyn_model *d, const og_fx_len q[3], const og_fx_len p[3],
                             const og_fx_vel qd[3], const og_fx_ratio j[3][3], og_fx_dyn_terms *t);

/* As og_dyn_terms_eval_at: the terms at (q, qd) when p = MGD(q) is known; J from
 * og_fx_kin_jac. kin is the geometry the caller's p came from (unused by J, kept for the
 * mirror of og_dyn_terms_eval_at). Returns OG_OK, OG_ESINGULAR. */
int og_fx_dyn_terms_eval_at(const og_fx_kin_model *kin, const og_fx_dyn_model *d,
                            const og_fx_len q[3], const og_fx_len p[3], const og_fx_vel qd[3],
                            og_fx_dyn_terms *t);

/* As og_dyn_terms_eval: the MGD (og_fx_kin_mgd) runs inside.
 * Returns OG_OK, OG_EINVAL (q_i <= 0), OG_EUNREACHABLE, OG_ESINGULAR. */
int og_fx_dyn_terms_eval(const og_fx_kin_model *kin, const og_fx_dyn_model *d, const og_fx_len q[3],
                         const og_fx_vel qd[3], og_fx_dyn_terms *t);

/* force = A qdd + H_c + G + extra (og_fx_force, saturated) at the terms t; extra (the friction,
 * or NULL for none) in og_fx_force, qdd in og_fx_acc. */
void og_fx_dyn_force(const og_fx_dyn_terms *t, const og_fx_acc qdd[3], const og_fx_force extra[3],
                     og_fx_force force[3]);

/* Inverse dynamic model, as og_dyn_inverse: force = A qdd + H + Fv qd + Fs s(qd).
 * Returns OG_OK, OG_EINVAL, OG_EUNREACHABLE, OG_ESINGULAR. */
int og_fx_dyn_inverse(const og_fx_kin_model *kin, const og_fx_dyn_model *d, const og_fx_len q[3],
                      const og_fx_vel qd[3], const og_fx_acc qdd[3], og_fx_force force[3]);

#ifdef __cplusplus
}
#endif

#endif
