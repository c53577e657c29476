/* fx_kin.h - the geometric and kinematic models of kinematics.h in Q formats (fx.h), for the
 * fixed-point servo path (make REAL=fixed, docs/fixed-point.md).
 *
 * Same models, same working branch, same error codes as kinematics.h; positions in og_fx_len
 * (Q2.29 m), velocities og_fx_vel (Q5.26 m/s), accelerations og_fx_acc (Q11.20 m/s^2), J and
 * J^-1 entries og_fx_ratio (Q3.28). Integer arithmetic only (int64_t intermediates); nothing
 * here allocates, reads a clock or touches og_real, except og_fx_kin_model_init (host side).
 */
#ifndef OG_FX_KIN_H
#define OG_FX_KIN_H

#include "fx.h"
#include "machine.h"
#include "og_error.h"

#ifdef __cplusplus
extern "C" {
#endif

/* The constant geometry in Q formats, built once from an og_machine. */
typedef struct og_fx_kin_model {
    og_fx_len leg_length;       /* L */
    int64_t leg_length_sq;      /* L^2 in Q4.58 (a product of two og_fx_len) */
    og_fx_ratio inv_leg_length; /* 1/L (m^-1): the MGD's closed form works in units of L */
    int64_t residual_tol;       /* MGD: largest | |p - q_i e_i|^2 - L^2 | accepted after the
                                 * Newton step, Q4.58 m^2 (L 2^-25 m: about 0.06 encoder
                                 * increment of position in the cube) */
} og_fx_kin_model;

/* Host side: k from m. Returns OG_OK, OG_EINVAL (a value not finite or outside its format; the
 * formats hold for L in (1/8, 2) m). */
int og_fx_kin_model_init(const og_machine *m, og_fx_kin_model *k);

/* Inverse geometric model q_i = p_i + sqrt(L^2 - p_j^2 - p_k^2).
 * Returns OG_OK, OG_EUNREACHABLE (L^2 - p_j^2 - p_k^2 < 0). */
int og_fx_kin_mgi(const og_fx_kin_model *k, const og_fx_len p[3], og_fx_len q[3]);

/* Direct geometric model, working branch (as og_kin_mgd).
 * Returns OG_OK, OG_EINVAL (q_i <= 0, or q_i < L/8: below the fixed formats' domain, 0.2 m under
 * the joint range), OG_EUNREACHABLE, OG_ESINGULAR (also: the Newton-corrected point still misses
 * a constraint by more than residual_tol). */
int og_fx_kin_mgd(const og_fx_kin_model *k, const og_fx_len q[3], og_fx_len p[3]);

/* The MGD from a pose p_near close to the answer (the servo's: the last period's, carried
 * forward by J): Newton's step on the three spheres (with its second-order term from 15 um
 * away), the closed form of og_fx_kin_mgd only when that misses a constraint by more than a
 * quarter of residual_tol (p_near a few tenths of a millimetre away or more). Same domain and
 * return codes as og_fx_kin_mgd, its answer to 1 unit of Q2.29 from starts within 30 um, 4
 * within 2 mm; without the closed form's square root and two divisions (on the Cortex-M3 the
 * servo period takes about 500 instructions fewer). */
int og_fx_kin_mgd_near(const og_fx_kin_model *k, const og_fx_len q[3], const og_fx_len p_near[3],
                       og_fx_len p[3]);

/* og_fx_kin_mgd_near's p and J at it, for the servo's measured pose: when Newton's one step
 * from p_near was below 2^-21 m (half an encoder increment), J from that step's own cofactors,
 * J at p_near (a pose no encoder tells from p; the difference to J at p is of order 1e-5),
 * else og_fx_kin_jac's at p. Returns og_fx_kin_mgd_near's codes, then og_fx_kin_jac's; p and j
 * are untouched when the MGD fails (j also when J does). */
int og_fx_kin_mgd_jac_near(const og_fx_kin_model *k, const og_fx_len q[3],
                           const og_fx_len p_near[3], og_fx_len p[3], og_fx_ratio j[3][3]);

/* J^-1 = dq/dp at a consistent (p, q): row i = (p - q_i e_i)^T / (p_i - q_i).
 * Returns OG_OK, OG_ESINGULAR (p_i = q_i, or an entry past Q3.28: |p_k| >= 8 |p_i - q_i|). */
int og_fx_kin_jac_inv(const og_fx_len p[3], const og_fx_len q[3], og_fx_ratio jinv[3][3]);

/* J = dp/dq at a consistent (p, q), the inverse of J^-1.
 * Returns OG_OK, OG_ESINGULAR (p_i = q_i, det J^-1 = 0, or an entry of magnitude 8 or more). */
int og_fx_kin_jac(const og_fx_len p[3], const og_fx_len q[3], og_fx_ratio j[3][3]);

/* c_i = |pd - qd_i e_i|^2 / (q_i - p_i): qdd = J^-1 pdd - c, Jdot qd = J c (saturated at
 * +-2048 m/s^2). Returns OG_OK, OG_ESINGULAR (p_i = q_i). */
int og_fx_kin_accel_bias(const og_fx_len p[3], const og_fx_len q[3], const og_fx_vel pd[3],
                         const og_fx_vel qd[3], og_fx_acc c[3]);

/* Cartesian to joint motion: q = MGI(p), qd = J^-1 pd, qdd = J^-1 pdd - c. pdd and qdd may
 * both be NULL; qd and qdd saturate at their formats' ends (qdd then follows the saturated qd).
 * Returns OG_OK, OG_EUNREACHABLE, OG_ESINGULAR (where og_fx_kin_jac_inv would at (p, q)). */
int og_fx_kin_cart_to_joint(const og_fx_kin_model *k, const og_fx_len p[3], const og_fx_vel pd[3],
                            const og_fx_acc pdd[3], og_fx_len q[3], og_fx_vel qd[3],
                            og_fx_acc qdd[3]);

#ifdef __cplusplus
}
#endif

#endif
