/* blend.h - continuous motion through a G64 run of feed moves (G1 G2 G3): corners rounded within
 * the path tolerance, and one speed profile along the whole run under the joint speed and
 * acceleration limits, planned with a bounded look-ahead window.
 *
 * Geometry. Between two lines turning by theta (0 < theta <= OG_BLEND_MAX_TURN_RAD) a circular
 * arc tangent to both replaces the corner: radius rho = min(P / (1 / cos(theta / 2) - 1),
 * min(L1, L2) / (2 tan(theta / 2))), so the arc stays within P of the corner (hence of the
 * programmed path) and uses at most half of each line. Junctions with an arc pass at speed when
 * the directions agree within OG_BLEND_TANGENT_RAD; any other junction (a sharper corner, an arc
 * meeting at an angle) stops there. P is G64's P (the smaller of the two blocks'), or
 * OG_BLEND_DEFAULT_TOL_M without one.
 *
 * Speed. Every piece (line, arc, blend) is cut into at most OG_BLEND_KNOTS intervals; at each
 * knot the joint velocity per unit path speed q' = J^-1 t and the joint acceleration at unit
 * speed q'' = J^-1 (kappa n - c) give the limits |q'_i| v <= qd_max_i, |q'_i a + q''_i v^2| <=
 * qdd_max_i (both times OG_BLEND_MARGIN), and v <= the block's feed. A backward pass from a stop
 * at the end of the look-ahead window (OG_BLEND_WINDOW pieces and OG_BLEND_WINDOW_M of path at
 * least) and a forward pass from the committed speed give the profile (constant path
 * acceleration between knots); half a window (in pieces) is committed at a time, so the speed at every knot lets the machine stop within the pieces known
 * when it was planned. The pre-check then checks every sample of the result (og_plan_check).
 */
#ifndef OG_BLEND_H
#define OG_BLEND_H

#include "gcode.h"
#include "machine.h"
#include "og_error.h"
#include "og_real.h"
#include "trajectory.h"

#include <stddef.h>

#ifdef __cplusplus
extern "C" {
#endif

/* Look-ahead window: at least OG_BLEND_WINDOW pieces (a block gives at most two: its line and a
 * corner's blend) and OG_BLEND_WINDOW_M of path (more than the stopping distance at the joint
 * limits: 1.2 m/s at 17 m/s^2 is 42 mm), at most OG_BLEND_WINDOW_MAX pieces. */
#define OG_BLEND_WINDOW 128
#define OG_BLEND_WINDOW_M OG_R(0.05)
#define OG_BLEND_WINDOW_MAX 4096
/* Intervals of the speed profile per piece at most (one per OG_BLEND_DS_M of length or
 * OG_BLEND_DA_RAD of turning, at least two). */
#define OG_BLEND_KNOTS 8
#define OG_BLEND_DS_M OG_R(0.005)
#define OG_BLEND_DA_RAD OG_R(0.2)
/* The path tolerance of G64 without P (m). */
#define OG_BLEND_DEFAULT_TOL_M OG_R(2e-5)
/* Corners sharper than this (rad) stop instead of being rounded. */
#define OG_BLEND_MAX_TURN_RAD OG_R(2.8)
/* Directions closer than this (rad) pass without a blend. */
#define OG_BLEND_TANGENT_RAD OG_R(1e-3)
/* The share of the joint limits the profile plans with (the pre-check checks the full ones). */
#define OG_BLEND_MARGIN OG_R(0.95)

/* Knots a run of n blocks needs at most: each block's two pieces with OG_BLEND_KNOTS + 1
 * knots each. */
size_t og_blend_knots_bound(size_t n_blocks);

/* The caller's working storage of a run: per knot the joint rates of its piece. */
typedef struct og_blend_work {
    og_real (*qp)[3];  /* q' = dq/ds at the knot (1) */
    og_real (*qpp)[3]; /* q'' at unit speed and zero path acceleration (1/m) */
    og_real *vlim;     /* the speed limit at the knot (m/s) */
    size_t cap;        /* knots the arrays hold */
} og_blend_work;

/* One piece of a blended run, written by og_blend_run into the caller's arrays. */
typedef struct og_blend_piece {
    og_traj traj;     /* LINE or ARC geometry, knots and t_f set */
    og_real length_m;
    og_real end_m[3]; /* where it ends */
    og_real v_end_m_s; /* speed at its end: > 0 when it flows into the next piece */
    int block;        /* index of the block it comes from */
    int blend;        /* 1: a corner's blend arc */
    og_real deviation_m; /* a blend: its largest distance from the programmed corner */
    og_real feed_m_s;    /* the speed bound of its blocks (F) */
} og_blend_piece;

/* Plan the run of n feed blocks b[0..n) (LINE or ARC, feed > 0) from start_m: pieces into
 * pieces[0..cap) (*n_pieces of them, at most 2 n), their profiles into knots[0..knots_cap)
 * (*n_knots used), with work (cap >= knots_cap). The run starts and ends at rest.
 * Returns OG_OK, OG_EINVAL (a NULL argument, a block that is not a feed move, storage too
 * small), or a kinematic code when a knot's pose has no inverse (v, may be NULL, says where:
 * v->t_s is the knot's arc length from the run's start). */
int og_blend_run(const og_machine *m, const og_gcode_block *b, size_t n, const og_real start_m[3],
                 og_blend_piece *pieces, size_t cap, size_t *n_pieces, og_traj_knot *knots,
                 size_t knots_cap, size_t *n_knots, const og_blend_work *work, og_violation *v);

#ifdef __cplusplus
}
#endif

#endif
