/* fx_traj.h - one motion (og_traj, trajectory.h) compiled into Q formats (fx.h) and sampled with
 * integer arithmetic only, for the fixed-point servo path (make REAL=fixed, docs/fixed-point.md).
 *
 * og_fx_traj_compile (host side, og_real) turns an og_traj into constants: end points, centre,
 * radius and unit vectors in og_fx_len / og_fx_unit, arc angles in og_fx_turn with the sweep in an
 * int64_t (any number of turns), the duration in og_fx_time with its normalised reciprocal, the
 * rate factors of the quintic law in fixed Q formats (OG_FX_TRAJ_VEL_FRAC, _ACC_FRAC) and the
 * factors that scale with 1 / radius as a mantissa with its own shift (og_fx_traj_coef).
 * og_fx_traj_sample then evaluates the motion at one instant with no division, no square root
 * and no float: tau = t / t_f by one 32 x 32 multiply, the quintic law by Horner in Q1.30, sine
 * and cosine by og_fx_sincos, the joint state by og_fx_kin_cart_to_joint. On a Cortex-M3 the
 * path part (og_fx_traj_path_at) takes about 280 instructions for a line or joint move, 960 for
 * an arc (180 of them og_fx_sincos), 1240 for a profiled helix.
 *
 * Speed profiles (the knots of a G64 run, og_traj_knot) are compiled into og_fx_traj_knot, in the
 * caller's array: the arc length s is an og_fx_arclen (int64_t, Q23.40: a profiled helix may be
 * longer than og_fx_len's 4 m, and a corner blend's angle s / radius needs more than its 1.86 nm
 * resolution), and each interval gets the reciprocal of its duration, so the fraction
 * u = (t - t_k) / T_k is one multiply and s = s_k + v_k T_k u + a_k T_k^2 u^2 / 2, v = v_k + a_k
 * T_k u (exact for the interval's constant path acceleration a_k) stay within the formats for
 * intervals of any length.
 *
 * Precision against og_traj_sample_at in double (tests/firmware/test_fx_traj.c): the path is
 * within 0.01 encoder increment (1e-8 m) of it on the cube's lines, the thesis circle, a helix of
 * 3 turns, a line of 86 400 s and blended G64 runs. Under the quintic law an arc's angle is
 * r(tau) sweep with r in Q1.30, so its error grows with the path: 0.029 increment on a helix of
 * 20 turns (6.3 m), 0.1 increment near 20 m of path. A profile's angle comes from s (Q23.40):
 * 0.006 increment on the same 6.3 m helix.
 */
#ifndef OG_FX_TRAJ_H
#define OG_FX_TRAJ_H

#include <stddef.h>

#include "fx.h"
#include "fx_kin.h"
#include "og_error.h"
#include "trajectory.h"

#ifdef __cplusplus
extern "C" {
#endif

/* Arc length along a profiled path, m, in int64_t: Q23.40 (+-8.4e6 m, 9.1e-13 m). Finer than
 * og_fx_len because the angle of an arc is s / radius: on a corner blend of 0.1 mm radius
 * og_fx_len's 1.86 nm would turn the centripetal acceleration by 1.9e-5 rad (2e-4 m/s^2 at
 * 12 m/s^2). */
#define OG_FX_ARCLEN_FRAC 40
typedef int64_t og_fx_arclen;

/* Rate factors of the quintic law (x1 - x0) / t_f, (x1 - x0) / t_f^2, radius sweep^2 / t_f^2 ...:
 * velocity factors in Q3.28 m/s (+-8 m/s, 3.7e-9 m/s), acceleration factors in Q7.24 m/s^2
 * (+-128 m/s^2, 6e-8 m/s^2). The law's r' (Q1.30) times a velocity factor, r'' or r'^2 (Q3.28)
 * times an acceleration factor, is the rate in og_fx_vel / og_fx_acc by the high word of one
 * 32 x 32 product (the peaks, 1.875 x 8 m/s and 5.78 x 128 m/s^2, fit those formats). */
#define OG_FX_TRAJ_VEL_FRAC 28
#define OG_FX_TRAJ_ACC_FRAC 24

/* A geometric factor of wide range (1 / radius, turns per metre): out = round(in m / 2^sh),
 * |m| < 2^31, sh chosen for the most bits of m (in, out in the formats named where the factor
 * is declared). */
typedef struct og_fx_traj_coef {
    int32_t m;
    int32_t sh;
} og_fx_traj_coef;

/* The normalised reciprocal of a duration T (og_fx_time, > 0): x / T in Q1.30 is
 * ((x / 2^sh) m) / 2^32 for 0 <= x <= T (sh < 0: x 2^-sh), with T / 2^sh in [2^30, 2^31). */
typedef struct og_fx_traj_recip {
    uint32_t m;
    int32_t sh;
} og_fx_traj_recip;

/* One knot of a compiled speed profile and the interval to the next knot (zero in the last). */
typedef struct og_fx_traj_knot {
    og_fx_time t;            /* time from the motion's start */
    og_fx_arclen s;          /* arc length from the motion's start */
    og_fx_arclen s_v;        /* v_k T_k: the distance at the knot's speed over the interval */
    og_fx_arclen s_a;        /* a_k T_k^2 / 2: the distance the acceleration adds */
    og_fx_vel v;             /* path speed at the knot (m/s) */
    og_fx_vel dv;            /* a_k T_k: the speed the interval adds (m/s) */
    og_fx_acc a;             /* the interval's constant path acceleration (m/s^2) */
    og_fx_traj_recip inv_dt; /* 1 / T_k, T_k the interval's duration (unused when T_k = 0) */
} og_fx_traj_knot;

/* One compiled motion. Quintic law (knots NULL): x = x(r(tau)), tau = t / t_f. Profile (LINE,
 * ARC with knots): x = x(s(t) / length). Fields not named for a kind and law are zero. */
typedef struct og_fx_traj {
    enum og_traj_kind kind;
    og_fx_time t_f;               /* duration (Q47.16 us); 0: the motion holds its end */
    og_fx_traj_recip inv_t_f;     /* quintic: 1 / t_f */
    const og_fx_traj_knot *knots; /* NULL: quintic law; else n_knots >= 2 (caller's storage) */
    int n_knots;
    og_fx_arclen length; /* profile: the path's length, s is clamped to [0, length] */

    /* JOINT (in q) and LINE (in p): the straight line x0 -> x1 (og_fx_len). */
    og_fx_len x0[3];
    og_fx_len x1[3];
    int32_t vel[3];    /* quintic: (x1 - x0) / t_f, Q3.28 m/s (OG_FX_TRAJ_VEL_FRAC) */
    int32_t acc[3];    /* quintic: (x1 - x0) / t_f^2, Q7.24 m/s^2 (OG_FX_TRAJ_ACC_FRAC) */
    og_fx_unit dir[3]; /* profile LINE: (x1 - x0) / length */

    /* ARC: p = centre + radius (cos a u + sin a v) + f helix, a = angle0 + f sweep, f the path
     * fraction (quintic: r(tau); profile: s / length). */
    og_fx_len centre[3];
    og_fx_len radius;
    og_fx_unit u[3];
    og_fx_unit v[3];
    og_fx_turn angle0;
    int64_t sweep;              /* signed swept angle, 2^32 per turn */
    og_fx_len helix[3];         /* helix_m n: the displacement along the axis over the sweep */
    int32_t tan_vel;            /* quintic: radius sweep / t_f, Q3.28 m/s */
    int32_t axial_vel[3];       /* quintic: helix / t_f, Q3.28 m/s */
    int32_t tan_acc;            /* quintic: radius sweep / t_f^2, Q7.24 m/s^2 */
    int32_t axial_acc[3];       /* quintic: helix / t_f^2, Q7.24 m/s^2 */
    int32_t centripetal;        /* quintic: radius sweep^2 / t_f^2, Q7.24 m/s^2 */
    og_fx_unit tan_ratio;       /* profile: radius sweep / length, |dp/ds| along the circle */
    og_fx_unit axial_ratio[3];  /* profile: helix / length */
    og_fx_traj_coef turn_per_s; /* profile: sweep / length, s (og_fx_arclen) -> og_fx_turn */
    og_fx_traj_coef curvature;  /* profile: radius sweep^2 / length^2, v^2 (Q52) -> og_fx_acc */
} og_fx_traj;

/* Host side: t_s (s) as og_fx_time (Q47.16 us), exact to the nearest unit (split so a float
 * og_real does not round the product). Returns OG_OK, OG_EINVAL (not finite, |t_s| >= 1.4e8 s). */
int og_fx_traj_time_from_s(og_real t_s, og_fx_time *t);

/* Host side: compile t into f, its knots (a profile) into knots[0..n_knots) of the caller's
 * array of knots_cap (knots may be NULL when t has none). f refers to knots: keep them while f
 * is sampled. Returns OG_OK, OG_EINVAL (unknown kind; a value not finite or outside its format:
 * points, radius or helix displacement beyond +-4 m, a quintic rate factor beyond its format, a
 * knot's speed or acceleration beyond og_fx_vel / og_fx_acc, t_f or a knot time beyond 1.4e8 s;
 * a profile of fewer than 2 knots, knot times decreasing, knots NULL or knots_cap < n_knots).
 * f is written only on success (knots may be, even on failure). */
int og_fx_traj_compile(const og_traj *t, og_fx_traj *f, og_fx_traj_knot *knots, size_t knots_cap);

/* The motion's own state at time t (og_fx_time from the motion's start, clamped to [0, t_f] as
 * og_traj_sample_at): path and time law, no kinematics. LINE, ARC: x = p, xd = pd, xdd = pdd;
 * JOINT: x = q, xd = qd, xdd = qdd. Integer only, no division.
 * Returns OG_OK, OG_EINVAL (unknown kind). */
int og_fx_traj_path_at(const og_fx_traj *f, og_fx_time t, og_fx_len x[3], og_fx_vel xd[3],
                       og_fx_acc xdd[3]);

/* Desired state at time t (as og_fx_traj_path_at) as og_traj_sample_at has it: LINE, ARC: the
 * path, then q, qd, qdd by og_fx_kin_cart_to_joint; JOINT: q, qd, qdd directly, p by
 * og_fx_kin_mgd, pd = J qd, pdd = J (qdd + c) (og_fx_kin_jac, og_fx_kin_accel_bias). Strictly
 * inside the motion a joint that moves never has qd and qdd both zero (one unit of qdd where
 * they would round to zero), as og_traj_sample_at's are not: the integral restore keys on it.
 * Integer only. Returns OG_OK, OG_EINVAL (unknown kind), or the kinematic code (OG_EUNREACHABLE,
 * OG_ESINGULAR, OG_EINVAL from og_fx_kin_mgd; cannot happen for a motion the planner accepted). */
int og_fx_traj_sample(const og_fx_kin_model *k, const og_fx_traj *f, og_fx_time t, og_fx_sample *s);

/* og_fx_traj_sample where the sample prev of the same motion, dt_q32_s earlier (Q0.32 s), is at
 * hand (og_mot_step_ff_fx's nodes, a period apart): a JOINT motion's MGD and J start from prev
 * carried forward, p + pd dt + pdd dt^2 / 2, by og_fx_kin_mgd_jac_near, instead of the closed
 * form: q, qd, qdd the same bit for bit; p within a unit of Q2.29 of og_fx_traj_sample's, pd and
 * pdd as J is (J of a pose within half an encoder increment). Other kinds, prev NULL or dt of
 * 2^-4 s or more: og_fx_traj_sample. The same return codes. */
int og_fx_traj_sample_after(const og_fx_kin_model *k, const og_fx_traj *f, og_fx_time t,
                            const og_fx_sample *prev, uint32_t dt_q32_s, og_fx_sample *s);

/* True when a knot of f's speed profile lies strictly between t0 and t1 (og_fx_time, t0 <= t1):
 * where its path acceleration changes. False for a quintic law. Integer only. */
bool og_fx_traj_knot_between(const og_fx_traj *f, og_fx_time t0, og_fx_time t1);

/* Weights of the sample at lead after t from the samples at t + (k - 2) dt, t + (k - 1) dt and
 * t + k dt (quadratic, Lagrange), k = max(2, ceil(lead / dt)): a feedforward sampled at a lead
 * that is not a whole number of periods from samples taken one per period (motion.h's
 * og_mot_step_ff_fx). dt (og_fx_time, > 0), lead (og_fx_time, > 0). w (Q1.30, 3) sums to 2^30
 * exactly; a lead on a node weighs that node 2^30 and the others 0 (the sample exactly). Integer
 * only. Returns OG_OK, OG_EINVAL (dt or lead not positive, k above k_max; w, k untouched). */
int og_fx_lead_weights(og_fx_time dt, og_fx_time lead, int k_max, int *k, int32_t w[3]);

/* The joint state q, qd, qdd of out = w[0] s0 + w[1] s1 + w[2] s2 (w Q1.30 as
 * og_fx_lead_weights'), each rounded and saturated to its format; out's Cartesian fields are
 * left as they are (the feedforward the servo takes is joint space). out may be any of s0, s1,
 * s2. Integer only. */
void og_fx_sample_interp_joint(const int32_t w[3], const og_fx_sample *s0, const og_fx_sample *s1,
                               const og_fx_sample *s2, og_fx_sample *out);

#ifdef __cplusplus
}
#endif

#endif
