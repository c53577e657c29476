/* trajectory.h - quintic time law, minimum-time law and the motions built on them (thesis §5.1).
 *
 * r(tau) = 10 tau^3 - 15 tau^4 + 6 tau^5, tau = t / t_f in [0, 1]; before 0 the motion is at its
 * start, after t_f it holds its end. Minimum time of a joint move of D under K_v, K_a (eq. 5.4):
 * t_f = max(15 |D| / (8 K_v), sqrt(10 |D| / (sqrt(3) K_a))), coordinated on the slowest joint.
 * Cartesian motions (line, arc) run the time law on their path parameter; their minimum time is
 * the smallest t_f for which every joint's speed and acceleration stays within the machine limits
 * along the whole path (joint speed scales as 1/t_f and acceleration as 1/t_f^2 exactly).
 * Path checks first bound the path by boxes (interval bounds of q, J^-1 and the joint rates over
 * each box, Weyl's bound on J's singular values): a path inside every limit with a margin is
 * proven legal with a few evaluations; only a path that comes near a limit is sampled densely,
 * as before, so the verdict and the violation reported are those of the dense sampling.
 */
#ifndef OG_TRAJECTORY_H
#define OG_TRAJECTORY_H

#include "machine.h"
#include "og_error.h"
#ifdef OG_REAL_FIXED
#include "fx.h"
#include <stdbool.h>
#include <stddef.h>
#include <string.h>
#endif

#ifdef __cplusplus
extern "C" {
#endif

/* Number of samples along a path used for the minimum-time law and the path checks. */
#define OG_TRAJ_CHECK_SAMPLES 2001

/* Desired state at one instant, Cartesian and joint. */
typedef struct og_traj_sample {
    og_real p_m[3];
    og_real pd_m_s[3];
    og_real pdd_m_s2[3];
    og_real q_m[3];
    og_real qd_m_s[3];
    og_real qdd_m_s2[3];
#ifdef OG_REAL_FIXED
    /* The fixed build: the same state as the fixed-point trajectory gave it, valid when fx_ok,
     * for og_servo_cycle_fx to take as is. og_mot_step and og_mot_lead set both, og_mot_step_fx
     * and og_mot_lead_fx only fx (og_traj_sample_fill_real then fills the fields above),
     * og_traj_sample_at and og_plan_rest_sample clear fx_ok; whoever changes a field above
     * clears it. */
    bool fx_ok;
    og_fx_sample fx;
#endif
} og_traj_sample;

/* s at rest where it is: its velocities and accelerations zero (in the fixed build in fx too),
 * its pose and joints kept. */
void og_traj_sample_zero_rates(og_traj_sample *s);

#ifdef OG_REAL_FIXED
/* Fixed build: the og_real fields of s from s->fx when s->fx_ok (the motion supervisor's integer
 * path, og_mot_step_fx and og_mot_lead_fx, fills only fx); nothing otherwise. Exact in double,
 * rounded in float. */
void og_traj_sample_fill_real(og_traj_sample *s);

/* Fixed build: s without its fixed-point state (fx_ok false, fx and its padding zero, so that
 * samples of the same og_real values compare equal byte for byte). */
static inline void og_traj_sample_clear_fx(og_traj_sample *s)
{
    memset(&s->fx_ok, 0, sizeof(*s) - offsetof(og_traj_sample, fx_ok));
}
#endif

enum og_traj_kind {
    OG_TRAJ_JOINT = 1, /* straight line in joint space */
    OG_TRAJ_LINE = 2,  /* straight line in Cartesian space */
    OG_TRAJ_ARC = 3,   /* circular arc or helix in Cartesian space */
};

/* Upper bounds over a whole Cartesian motion at t_f = 1 (scale by 1/t_f, 1/t_f^2 for a duration
 * t_f), proven by the box bounds; the pre-check uses them to skip the dense sampling where no
 * limit can bind. valid = 0: not known (a JOINT motion, or a path sampled densely). */
typedef struct og_traj_bounds {
    int valid;
    og_real qd_m[3];   /* |qd_i| t_f */
    og_real qdd_m[3];  /* |qdd_i| t_f^2 */
    og_real pd_m;      /* |pd| t_f, Cartesian */
    og_real bias_m;    /* |c| t_f^2, the velocity term of og_kin_accel_bias (2-norm) */
    og_real jac_norm;  /* largest singular value of J = dp/dq anywhere along the path */
    og_real w_min_m;   /* smallest q_i - p_i along the path */
} og_traj_bounds;

/* One knot of a motion's speed profile (the blended motions of G64, firmware/blend.h): arc
 * length s from the motion's start, the path speed v there, the time t. Between two knots the
 * path acceleration is constant: a = (v1^2 - v0^2) / (2 (s1 - s0)). */
typedef struct og_traj_knot {
    og_real s_m;
    og_real v_m_s;
    og_real t_s;
} og_traj_knot;

/* One motion: the quintic time law (an og_traj_*_init function), or a speed profile along its
 * LINE or ARC path (knots set: its first knot at s = 0, t = 0, its last at the path's length and
 * t_f; speeds may be non-zero at both ends, where the motion flows into its neighbours). */
typedef struct og_traj {
    enum og_traj_kind kind;
    og_real t_f_s;      /* duration of the motion */
    og_real q0_m[3];    /* JOINT: start */
    og_real q1_m[3];    /* JOINT: end */
    og_real p0_m[3];    /* LINE: start */
    og_real p1_m[3];    /* LINE: end */
    og_real centre_m[3]; /* ARC: centre */
    og_real u[3];        /* ARC: unit vector, angle 0 */
    og_real v[3];        /* ARC: unit vector orthogonal to u, angle pi/2 */
    og_real radius_m;    /* ARC: radius */
    og_real angle0_rad;  /* ARC: start angle */
    og_real sweep_rad;   /* ARC: signed swept angle (any magnitude: turns beyond 2 pi) */
    og_real n[3];        /* ARC: unit normal u x v, the helix axis */
    og_real helix_m;     /* ARC: displacement along n over the whole sweep, 0 for a planar arc */
    og_traj_bounds bounds; /* LINE, ARC: what the path checks proved */
    const og_traj_knot *knots; /* NULL: the quintic law; else n_knots >= 2 of a profile */
    int n_knots;
    og_real length_m;          /* the path's length (profile: the last knot's s) */
} og_traj;

/* The thesis path: three quarters of a circle, quintic law on the angle (DESIGN.md §4). */
typedef struct og_thesis_circle {
    og_real centre_m[3];
    og_real radius_m;
    og_real angle0_rad;
    og_real sweep_rad;
    og_real t_f_s; /* 0: the minimum time under the joint limits */
} og_thesis_circle;

/* Fill c with the defaults: centre (-0.0669, -0.0669, -0.0669) m, xy-plane, radius 0.15 m,
 * start angle 0, sweep 3 pi / 2, t_f = 1.5 s. */
void og_thesis_circle_defaults(og_thesis_circle *c);

/* Quintic law and its derivatives with respect to tau, tau clamped to [0, 1] (derivatives 0
 * outside; NaN gives NaN). r, dr, ddr may be NULL. */
void og_traj_quintic(og_real tau, og_real *r, og_real *dr_dtau, og_real *ddr_dtau2);

/* Minimum coordinated time (s) of a joint move by d_m (eq. 5.4) under the machine limits; NaN when
 * d_m is not finite. */
og_real og_traj_min_time_s(const og_machine *m, const og_real d_m[3]);

/* Joint-space motion q0 -> q1. t_f_s = 0 asks for the minimum time; a given t_f_s shorter than the
 * minimum is refused. Start and end are checked with og_kin_check_joints, then the straight joint
 * line sampled (the earliest failing sample); fills v (may be NULL) on failure, v->t_s being the
 * time of the failing point (or of the peak, for a refused t_f) under the chosen t_f. Path checks
 * come before the time check. t is written only on success.
 * A move of zero length gets t_f = 0 when t_f_s = 0 (it holds its end).
 * Returns OG_OK, OG_EINVAL (non-finite input, t_f_s < 0), OG_EJOINTSPEED or OG_EJOINTACCEL
 * (t_f too short, whichever sets the minimum time), or a kinematic check's code. */
int og_traj_joint_init(const og_machine *m, const og_real q0_m[3], const og_real q1_m[3],
                       og_real t_f_s, og_traj *t, og_violation *v);

/* Cartesian straight line p0 -> p1, same contract as og_traj_joint_init (poses checked with
 * og_kin_check_pose at OG_TRAJ_CHECK_SAMPLES points, the earliest failure reported). The minimum
 * time of a Cartesian path comes from its joint-rate peaks at t_f = 1: sampled at
 * OG_TRAJ_CHECK_SAMPLES evenly spaced tau, each sampled local maximum near the largest refined by
 * golden-section search, then raised by a relative 1e-9 (1e-5 in the float build) for rounding,
 * so the planned peaks stay within the limits. When t_f_s = 0 and a pose fails, v->t_s is scaled
 * by the minimum time of the sampled peaks. */
int og_traj_line_init(const og_machine *m, const og_real p0_m[3], const og_real p1_m[3],
                      og_real t_f_s, og_traj *t, og_violation *v);

/* Cartesian arc: p(angle) = centre + radius (cos angle u + sin angle v), angle from angle0_rad
 * to angle0_rad + sweep_rad. u and v are normalised and must be orthogonal: |u.v| <= 1e-6 after
 * normalisation (1e-4 in the float build), then v is made exactly orthogonal to u. OG_EINVAL also
 * for a zero u or v, radius_m <= 0 or sweep_rad = 0. Same contract (viol as v above). */
int og_traj_arc_init(const og_machine *m, const og_real centre_m[3], const og_real u[3],
                     const og_real v[3], og_real radius_m, og_real angle0_rad, og_real sweep_rad,
                     og_real t_f_s, og_traj *t, og_violation *viol);

/* Helix: p(a) = centre + radius (cos a u + sin a v) + ((a - angle0) / sweep) helix_m n, n = u x v,
 * a from angle0_rad to angle0_rad + sweep_rad, the quintic law on a. u, v as og_traj_arc_init
 * (helix_m = 0 is that arc exactly); helix_m must be finite. Same contract. */
int og_traj_helix_init(const og_machine *m, const og_real centre_m[3], const og_real u[3],
                       const og_real v[3], og_real radius_m, og_real angle0_rad,
                       og_real sweep_rad, og_real helix_m, og_real t_f_s, og_traj *t,
                       og_violation *viol);

/* The planner's forms: the motion of og_traj_line_init / og_traj_helix_init with t_f_s = 0, but
 * lasting max(its minimum time, t_floor_s) (t_floor_s >= 0, finite), the same checks and
 * violations. *t_joint_s (may be NULL) receives the minimum time when it is at least t_floor_s,
 * found as og_traj_line_init finds it; below, it does not set the duration and only an upper
 * bound of it (< t_floor_s, from the box bounds) is given, the peak search skipped.
 * Returns OG_OK, OG_EINVAL (as the inits, or a bad t_floor_s) or a kinematic check's code. */
int og_traj_line_plan(const og_machine *m, const og_real p0_m[3], const og_real p1_m[3],
                      og_real t_floor_s, og_traj *t, og_real *t_joint_s, og_violation *v);
int og_traj_helix_plan(const og_machine *m, const og_real centre_m[3], const og_real u[3],
                       const og_real v[3], og_real radius_m, og_real angle0_rad,
                       og_real sweep_rad, og_real helix_m, og_real t_floor_s, og_traj *t,
                       og_real *t_joint_s, og_violation *viol);

/* The thesis path as an arc in the xy-plane. Same contract. */
int og_traj_thesis_circle(const og_machine *m, const og_thesis_circle *c, og_traj *t,
                          og_violation *v);

/* The geometry of a LINE or ARC t at fraction frac of its path (0..1): p, dp/dfrac,
 * d2p/dfrac2 (no time law). */
void og_traj_path_eval(const og_traj *t, og_real frac, og_real p[3], og_real dp[3],
                       og_real ddp[3]);

/* A LINE p0 -> p1 / an ARC (helix) as og_traj_helix_init has it, geometry only (no checks, no
 * time law: t_f 0). Returns OG_OK or OG_EINVAL (non-finite input; an ARC: radius <= 0, a zero
 * sweep, u and v not orthogonal). */
int og_traj_line_shape(const og_real p0_m[3], const og_real p1_m[3], og_traj *t);
int og_traj_helix_shape(const og_real centre_m[3], const og_real u[3], const og_real v[3],
                        og_real radius_m, og_real sweep_rad, og_real helix_m, og_traj *t);

/* Desired state at time t_s (clamped to [0, t_f]; a motion with t_f = 0 gives its end).
 * Returns OG_OK, OG_EINVAL (t_s not finite, unknown kind), or a kinematic error (cannot happen
 * for a trajectory whose init succeeded). */
int og_traj_sample_at(const og_machine *m, const og_traj *t, og_real t_s, og_traj_sample *s);

#ifdef __cplusplus
}
#endif

#endif
