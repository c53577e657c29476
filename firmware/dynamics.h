/* dynamics.h - Lagrange dynamic model of the Orthoglide in joint space (thesis eq. 4.8):
 *
 *   Gamma = A(q) qdd + H(q, qd) + Fv qd + Fs s(qd)
 *
 * H holds the Coriolis/centrifugal and gravity forces. Bodies: carriages (point masses moving
 * along e_i), legs (uniform bars from q_i e_i to p), platform (point mass at p). docs/model.md has
 * the derivation. s() is the smooth sign tanh(v / coulomb_smooth_m_s).
 */
#ifndef OG_DYNAMICS_H
#define OG_DYNAMICS_H

#include "machine.h"
#include "og_error.h"

#ifdef __cplusplus
extern "C" {
#endif

/* Configuration-dependent terms at one state, computed once and reused by the model functions. */
typedef struct og_dyn_terms {
    og_real p_m[3];           /* platform point (MGD of q) */
    og_real j[3][3];          /* J = dp/dq */
    og_real a[3][3];          /* inertia matrix A(q), kg, symmetric positive definite */
    og_real coriolis_n[3];    /* Coriolis/centrifugal part of H(q, qd), N */
    og_real gravity_n[3];     /* gravity part of H(q), N */
} og_dyn_terms;

/* Evaluate p, J, A, Coriolis and gravity at (q_m, qd_m_s); the MGD runs inside.
 * Returns OG_OK, OG_EINVAL, OG_EUNREACHABLE, OG_ESINGULAR (from the kinematics). */
int og_dyn_terms_eval(const og_machine *m, const og_real q_m[3], const og_real qd_m_s[3],
                      og_dyn_terms *t);

/* As og_dyn_terms_eval when p_m = MGD(q_m) is already known (saves the MGD). Same returns. */
int og_dyn_terms_eval_at(const og_machine *m, const og_real q_m[3], const og_real p_m[3],
                         const og_real qd_m_s[3], og_dyn_terms *t);

/* Inertia matrix A(q) (kg) from J: diag(m_c,i + m_leg,i/3) + (m_p + sum m_leg/3) J^T J
 * + sum_i (m_leg,i/6)(E_i J + J^T E_i), E_i = e_i e_i^T (each leg contributes m_leg/3 to J^T J). */
void og_dyn_inertia(const og_machine *m, const og_real j[3][3], og_real a[3][3]);

/* Gravity forces G(q) = dV/dq (N) from J:
 * G_i = -(m_c,i + m_leg,i/2) g_i - (m_p + sum m_leg/2) (J^T g)_i. */
void og_dyn_gravity(const og_machine *m, const og_real j[3][3], og_real g_n[3]);

/* Friction forces Fv qd + Fs s(v_sign) (N): the viscous part uses qd_m_s, the Coulomb part the
 * velocity v_sign_m_s (the measured or the desired velocity: the controller chooses). */
void og_dyn_friction(const og_machine *m, const og_real qd_m_s[3], const og_real v_sign_m_s[3],
                     og_real f_n[3]);

/* Kinetic energy T = 1/2 qd^T A qd (J) at the state whose terms are t. */
og_real og_dyn_kinetic_energy(const og_dyn_terms *t, const og_real qd_m_s[3]);

/* Potential energy V(q) (J) of gravity, zero at q = 0, p = 0. */
og_real og_dyn_potential_energy(const og_machine *m, const og_real q_m[3], const og_real p_m[3]);

/* Inverse dynamic model: force_n = A qdd + H + Fv qd + Fs s(qd).
 * Returns OG_OK, OG_EINVAL, OG_EUNREACHABLE, OG_ESINGULAR. */
int og_dyn_inverse(const og_machine *m, const og_real q_m[3], const og_real qd_m_s[3],
                   const og_real qdd_m_s2[3], og_real force_n[3]);

/* Direct dynamic model: qdd solving A qdd = force - H - Fv qd - Fs s(qd).
 * Returns OG_OK, OG_EINVAL, OG_EUNREACHABLE, OG_ESINGULAR (also when A is not invertible). */
int og_dyn_direct(const og_machine *m, const og_real q_m[3], const og_real qd_m_s[3],
                  const og_real force_n[3], og_real qdd_m_s2[3]);

/* Solve the symmetric positive definite system a x = b by Cholesky (3x3).
 * Returns OG_OK, OG_ESINGULAR (a not positive definite). */
int og_dyn_solve_spd(const og_real a[3][3], const og_real b[3], og_real x[3]);

#ifdef __cplusplus
}
#endif

#endif
