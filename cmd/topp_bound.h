/* topp_bound.h - an independent time-optimal bound of a blended run (og-bench's
 * blend_efficiency): a fine-grained TOPP pass over the geometry the planner produced.
 *
 * The run's MOTION entries (LINE or ARC geometry, og_traj_path_eval) are sampled at a step of at
 * most ds_m of arc length (at least TOPP_MIN_SAMPLES intervals an entry, and a multiple of the
 * entry's profile intervals, so every knot of the planner's profile is a grid point). At each
 * grid point the joint rates per unit path speed, q' = dq/ds and q'' (og_kin_cart_to_joint with
 * pd = the unit tangent and pdd = the curvature vector), give the constraints, in x = v^2 and the
 * path acceleration a = (x_{k+1} - x_k) / (2 ds) of the step ahead (TOPP-RA's collocation):
 *   |q'_i| v <= qd_max_i,  |q'_i a + q''_i x| <= qdd_max_i  (the FULL limits, no margin),
 *   v <= F (the entry's block feed), v = 0 at both ends of the run and at junctions whose
 *   tangents turn by more than TOPP_KINK_RAD.
 * All of them are linear in (x_k, x_{k+1}), so the backward pass (the largest x_k from which the
 * end can still be reached, in closed form) and the greedy forward pass give the time-optimal
 * profile of this discrete problem exactly (Pham and Pham, TOPP-RA, 2018); its time is
 * sum 2 ds / (v_k + v_{k+1}), exact for constant acceleration over a step.
 *
 * Why it bounds the planner's time: the planner's profile has constant path acceleration between
 * its knots, which are grid points, so at every grid point its x and a are those of the step
 * ahead; it obeys the same constraints with OG_BLEND_MARGIN at its knots (and the pre-check
 * checks the full ones at the servo period). If it obeys the full ones at every grid point
 * (og_topp_result.profile_ratio <= 1, checked here), it is a feasible point of the discrete
 * problem and cannot be faster than its optimum: bound_s <= profile_s exactly. What the grid
 * costs is the gap between the discrete optimum and the continuous one: the constraints change
 * by O(ds / radius) over a step, the largest relative change of the bound when the step is
 * halved is reported by og-bench (blend_bound_grid_change), well under 1e-3 at 0.01 mm. */
#ifndef OG_TOPP_BOUND_H
#define OG_TOPP_BOUND_H

#include <stddef.h>

#include "firmware/machine.h"
#include "firmware/planner.h"

/* Fewest intervals an entry is cut into. */
#define TOPP_MIN_SAMPLES 8
/* A junction whose tangents turn by more than this stops (the planner's OG_BLEND_TANGENT_RAD:
 * below, a junction counts as smooth, which only lets the bound be faster). */
#define TOPP_KINK_RAD 1e-3

typedef struct topp_result {
    double bound_s;   /* time-optimal time of the run on the grid (s) */
    double profile_s; /* the planner's: the sum of the entries' durations (s) */
    double length_m;  /* the run's path length */
    long n_samples;   /* grid points */
    int n_entries;
    int n_kinks;         /* interior junctions the geometry stops at */
    int n_planner_stops; /* interior entries that end at rest (flows = 0) */
    int n_flow_kinks;    /* of the kinks, those the planner flows through (a planner bug) */
    /* The planner's profile on the grid: the largest ratio of a constraint to its full limit
     * (<= 1: feasible for the bound's problem, the bound then holds exactly), where (arc length
     * from the run's start, m) and which (0 feed, 1 joint speed, 2 joint acceleration). */
    double profile_ratio;
    double profile_ratio_s_m;
    int profile_ratio_kind;
    /* Grid points where the planner's speed is above the bound's optimal profile by more than
     * 1e-9 relative (0 when the bound holds pointwise), and the largest excess (relative). */
    long n_faster;
    double faster_max;
    double faster_s_m;
    int err; /* OG_OK, or the og_kin_cart_to_joint code of a grid point without inverse */
} topp_result;

/* The first run of blended entries at or after entry from: the contiguous MOTION entries with
 * limit OG_PLAN_LIMIT_PROFILE, [*first, *first + *count). Returns 0 when there is none. */
int topp_find_run(const og_plan *plan, size_t from, size_t *first, size_t *count);

/* The bound of the run plan->entries[first .. first + count) at step ds_m (m). Returns OG_OK,
 * OG_EINVAL (bad arguments, an entry that is not a LINE or ARC motion, out of memory), or a
 * kinematic code (r->err). */
int topp_bound(const og_machine *m, const og_plan *plan, size_t first, size_t count, double ds_m,
               topp_result *r);

#endif
