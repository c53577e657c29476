/* kinematics.h - geometric and kinematic models of the Orthoglide (thesis eq. 3.1, 3.2).
 *
 * Leg constraints |p - q_i e_i| = L, i = x, y, z. Working branch: the platform lies on the origin
 * side of the plane through the three carriage joints (p_i < q_i, sum p_i / q_i < 1).
 * J = dp/dq, J^-1 = dq/dp; at the isotropic pose p = 0, q = (L, L, L), J = I.
 * Matrices are row-major og_real[3][3]; vectors og_real[3] in SI units.
 */
#ifndef OG_KINEMATICS_H
#define OG_KINEMATICS_H

#include "machine.h"
#include "og_error.h"

#ifdef __cplusplus
extern "C" {
#endif

/* Inverse geometric model: joint positions q_m of the platform point p_m.
 * Returns OG_OK, OG_EINVAL (non-finite p_m), OG_EUNREACHABLE (L^2 - p_j^2 - p_k^2 < 0). */
int og_kin_mgi(const og_machine *m, const og_real p_m[3], og_real q_m[3]);

/* Direct geometric model: platform point p_m of joint positions q_m, working branch.
 * Closed form (intersection of three spheres) followed by one Newton step on the constraints.
 * Returns OG_OK, OG_EINVAL (non-finite or non-positive q_m), OG_EUNREACHABLE (spheres do not
 * meet), OG_ESINGULAR (platform in the plane of the carriages, both branches merge). */
int og_kin_mgd(const og_machine *m, const og_real q_m[3], og_real p_m[3]);

/* Inverse Jacobian J^-1 = dq/dp at a consistent pair (p_m, q_m).
 * Row i = (p - q_i e_i)^T / (p_i - q_i). Returns OG_OK, OG_ESINGULAR (p_i = q_i). */
int og_kin_jac_inv(const og_machine *m, const og_real p_m[3], const og_real q_m[3],
                   og_real jinv[3][3]);

/* Jacobian J = dp/dq at a consistent pair (p_m, q_m), the inverse of og_kin_jac_inv.
 * Returns OG_OK, OG_ESINGULAR (p_i = q_i, or legs coplanar: det J^-1 = 0). */
int og_kin_jac(const og_machine *m, const og_real p_m[3], const og_real q_m[3], og_real j[3][3]);

/* Quadratic velocity term of the joint acceleration: c_i = |pd - qd_i e_i|^2 / (q_i - p_i), so that
 * qdd = J^-1 pdd - c and pdd = J (qdd + c), i.e. Jdot qd = J c.
 * Returns OG_OK, OG_ESINGULAR (p_i = q_i). */
int og_kin_accel_bias(const og_real p_m[3], const og_real q_m[3], const og_real pd_m_s[3],
                      const og_real qd_m_s[3], og_real c_m_s2[3]);

/* Cartesian acceleration bias Jdot qd (m/s^2) = J c, given J and the velocities.
 * Returns OG_OK, OG_ESINGULAR (p_i = q_i). */
int og_kin_jdot_qdot(const og_real j[3][3], const og_real p_m[3], const og_real q_m[3],
                     const og_real pd_m_s[3], const og_real qd_m_s[3], og_real out_m_s2[3]);

/* Cartesian to joint motion: from p, pd, pdd give q, qd, qdd (MGI, J^-1, bias).
 * pdd_m_s2 and qdd_m_s2 may be NULL when only velocities are wanted.
 * Returns OG_OK, OG_EINVAL, OG_EUNREACHABLE, OG_ESINGULAR. */
int og_kin_cart_to_joint(const og_machine *m, const og_real p_m[3], const og_real pd_m_s[3],
                         const og_real pdd_m_s2[3], og_real q_m[3], og_real qd_m_s[3],
                         og_real qdd_m_s2[3]);

/* Singular values of a 3x3 matrix, largest first (the velocity transmission factors when a = J).
 * Returns OG_OK, OG_EINVAL (non-finite entry). */
int og_kin_singular_values(const og_real a[3][3], og_real sigma[3]);

/* Check that p_m is a legal pose: finite, inside the cube, reachable, joints in range,
 * transmission factors in range (checked in that order). On failure fills v (may be NULL).
 * Returns OG_OK, OG_EINVAL, OG_EWORKSPACE, OG_EUNREACHABLE, OG_EJOINTRANGE, OG_ETRANSMISSION,
 * OG_ESINGULAR. */
int og_kin_check_pose(const og_machine *m, const og_real p_m[3], og_violation *v);

/* Check joint positions q_m: finite, in range, MGD exists, and the resulting pose is legal
 * (og_kin_check_pose). On failure fills v (may be NULL). Same return codes. */
int og_kin_check_joints(const og_machine *m, const og_real q_m[3], og_violation *v);

#ifdef __cplusplus
}
#endif

#endif
