/* motion.h - the motion supervisor: runs one plan at a time on the servo clock, with program
 * pauses (M0), an operator's controlled stop along the path, and the held pose in between
 * (before and after a program, between MDI lines).
 *
 * Time is passed in: og_mot_step(m, mo, dt_s, d) advances the plan's clock by one servo period
 * and gives the desired state. Entries run in order: a MOTION samples its quintic segment, a
 * DWELL holds for its duration, a PAUSE holds until og_mot_resume, the END makes the supervisor
 * idle at the end point.
 *
 * Controlled stop (og_mot_stop, "feed hold"): the plan's clock slows down. Program time tau
 * advances at a rate r falling from 1 to 0, and the desired state is the plan's own
 *   q(tau),  qd = q'(tau) r,  qdd = q''(tau) r^2 + q'(tau) dr/dt
 * (likewise p), so the machine decelerates on the programmed path, not across it. Each period
 * dr/dt is the fastest fall that keeps every axis within its joint acceleration limit,
 *   dr/dt = -min_i (qdd_max_i - r^2 |q''_i|) / |q'_i|,
 * floored at OG_MOT_STOP_RATE_MIN_1_S so that a stop always ends (within 1 / that floor s; the
 * floor can pass the limit by at most OG_MOT_STOP_RATE_MIN_1_S |q'_i|, and only where the plan
 * itself sits at the limit). Joint speeds only fall. Once r = 0 the supervisor is idle, holding
 * the pose reached; the rest of the plan is dropped.
 */
#ifndef OG_MOTION_H
#define OG_MOTION_H

#include "machine.h"
#include "og_error.h"
#include "og_real.h"
#include "planner.h"
#include "trajectory.h"

#include <stdbool.h>
#include <stddef.h>

#ifdef __cplusplus
extern "C" {
#endif

/* Slowest fall of the stop's clock rate (1/s): a controlled stop lasts at most 1 / this. */
#define OG_MOT_STOP_RATE_MIN_1_S 1.0

enum og_mot_state {
    OG_MOT_IDLE = 0,     /* no plan: holding hold_p_m at rest */
    OG_MOT_RUNNING = 1,  /* a plan's clock runs at rate 1 */
    OG_MOT_PAUSED = 2,   /* at a PAUSE entry (M0), at rest, until og_mot_resume */
    OG_MOT_STOPPING = 3, /* a controlled stop: the clock slows to 0 */
};

/* How the last plan ended. */
enum og_mot_end {
    OG_MOT_END_NONE = 0,    /* none ended yet */
    OG_MOT_END_DONE = 1,    /* it reached its END entry */
    OG_MOT_END_STOPPED = 2, /* a controlled stop ended it */
    OG_MOT_END_ERROR = 3,   /* it could not be sampled (err): held where it was */
};

/* The supervisor's clock: program time, its rate and the rate's change. The fixed build keeps
 * them in integers (docs/fixed-point.md), so that the servo cycle needs no float for them:
 * time in og_fx_time (Q47.16 us), the rate in Q1.30, its change in Q16.16 1/s. */
#ifdef OG_REAL_FIXED
typedef og_fx_time og_mot_time;
typedef int32_t og_mot_rate;
typedef int32_t og_mot_rate_dot;
#else
typedef og_real og_mot_time;     /* s */
typedef og_real og_mot_rate;     /* 1 running */
typedef og_real og_mot_rate_dot; /* 1/s */
#endif

#ifdef OG_REAL_FIXED
/* Samples og_mot_step_ff_fx keeps from period to period: this period's and the next ones, up to
 * a lead of OG_MOT_FF_NODES - 1 periods. */
#define OG_MOT_FF_NODES 12

/* One sample of the running plan, and where on the plan it was taken. */
typedef struct og_mot_node {
    size_t entry;    /* the entry it was sampled in */
    og_mot_time tau; /* ... at this time into it */
    int kind;        /* motion.c's point kinds: in the motion, at rest, at the motion's end */
    og_fx_sample s;
} og_mot_node;
#endif

typedef struct og_mot {
    enum og_mot_state state;
    const og_plan *plan; /* the running plan (caller's storage, unchanged while it runs) */
    size_t entry;        /* index of the running entry */
    og_mot_time tau;     /* time into the running entry; in the float build with tau_lo_s the
                            compensation of its sum: it keeps the period over a program or a
                            dwell of any length */
    og_real tau_lo_s;
    og_mot_rate rate;    /* clock rate: 1 running, falling to 0 while stopping */
    og_real hold_p_m[3]; /* pose held when idle (m) */
    og_real hold_q_m[3]; /* its joints (m) */
    og_traj_sample last; /* the last desired state given */
    /* where the last sample came from, for og_mot_lead */
    bool last_on_plan;         /* sampled from a MOTION of the running or stopping plan */
    size_t last_entry;         /* ... that entry */
    og_mot_time last_tau;      /* ... at this time into it */
    og_mot_rate last_rate;     /* ... at this clock rate */
    og_mot_rate_dot last_rate_dot; /* ... changing this fast (< 0 while stopping) */
    enum og_mot_end last_end;
    int err;        /* OG_MOT_END_ERROR: the sampling code */
    unsigned ended; /* plans ended so far (a caller waiting for the end compares it) */
#ifdef OG_REAL_FIXED
    og_fx_kin_model fx_kin;     /* the samples' geometry (og_mot_init) */
    og_fx_acc qdd_max_fx[3];    /* the stop's joint acceleration limits (og_mot_init's m) */
    bool hold_fx_ok;            /* the held pose in the fixed formats too: */
    og_fx_len hold_fx_p[3];     /* hold_p_m */
    og_fx_len hold_fx_q[3];     /* hold_q_m */
    /* og_mot_step_ff_fx's samples: ff_count of them from ff_node[ff_base] on, one period apart,
     * the first this period's; the lead's nodes and weights for ff_dt, ff_lead. */
    og_mot_node ff_node[OG_MOT_FF_NODES];
    unsigned ff_base;
    unsigned ff_count;
    og_fx_time ff_dt;
    uint32_t ff_dt_q32_s; /* ff_dt in Q0.32 s (saturated from 1 s on): a node from the last */
    og_fx_time ff_lead;
    int ff_k;          /* the newest node needed: ff_k periods after this one, 0 when none */
    int32_t ff_w[3];   /* og_fx_lead_weights' */
    int ff_near;       /* the node of the largest weight (0, 1, 2: k - 2, k - 1, k) */
    unsigned ff_taken; /* nodes the last og_mot_step_ff_fx sampled: 1 once kept, k + 1 first */
#endif
} og_mot;

/* Idle, holding the joint position q_m (m, 3). Returns OG_OK, OG_EINVAL (NULL argument, q_m not
 * finite; in the fixed build also m's geometry or joint acceleration limits outside their
 * formats, which the stop and the samples then use from this call on), or og_kin_mgd's code
 * when q_m has no pose (mo is then idle at q_m, p = 0). */
int og_mot_init(og_mot *mo, const og_machine *m, const og_real q_m[3]);

/* Run plan (built without error, caller's storage, left untouched until the plan ends), which
 * must start where the supervisor holds: its first entry's start within tol_m (m, > 0) of
 * hold_p_m. Returns OG_OK, OG_EINVAL (NULL argument, an empty plan, plan->err set, tol_m not
 * positive, a start farther than tol_m; in the fixed build a plan not compiled whole,
 * plan->fx_ok false), OG_EFAULT when not idle (a plan is running). */
int og_mot_start(og_mot *mo, const og_machine *m, const og_plan *plan, og_real start_tol_m);

/* Ask for a controlled stop of the running plan (at a pause or a dwell it ends at once, at rest).
 * Nothing happens when idle. Returns OG_OK, OG_EINVAL (NULL). */
int og_mot_stop(og_mot *mo);

/* Leave a PAUSE (M0): the plan goes on with its next entry. Returns OG_OK, OG_EINVAL (NULL),
 * OG_EFAULT when not paused. */
int og_mot_resume(og_mot *mo);

/* Advance the clock by dt_s (s, > 0) and write the desired state to d (in the fixed build with
 * d->fx, d->fx_ok, the state as the fixed-point trajectory gave it, where it did: not while
 * a stop scales the clock). Entries ended during the
 * period are passed (a MOTION that ends gives way to the next entry, at its start); when the
 * plan reaches END or a stop ends, the supervisor goes idle at that pose and ended counts up.
 * A sampling failure (impossible for a plan built without error) ends the plan with
 * OG_MOT_END_ERROR, holding the last desired pose, and returns the code.
 * Returns OG_OK, OG_EINVAL (NULL argument, dt_s not positive or not finite), or a kinematic
 * code as above (d then holds the last pose at rest). */
int og_mot_step(og_mot *mo, const og_machine *m, og_real dt_s, og_traj_sample *d);

/* The desired state lead_s seconds (>= 0) after the last one og_mot_step gave, into ff (with
 * ff->fx, ff->fx_ok as og_mot_step): the
 * inverse-dynamics feedforward of a command that acts later than it is computed (the actuation
 * delay, docs/controller.md). It looks ahead across the plan's entries (a motion ending into a
 * dwell, the END or the next motion, a pause at rest), during a controlled stop with the clock
 * rate extrapolated at its current rate of change (floored at 0, and not past the running
 * motion's end, where the stop ends), and at rest when idle or paused. No state changes.
 * Returns OG_OK, OG_EINVAL (NULL argument, lead_s negative or not finite; ff then holds the last
 * sample), or a sampling code (impossible for a plan built without error; ff holds the last
 * sample). */
int og_mot_lead(const og_mot *mo, const og_machine *m, og_real lead_s, og_traj_sample *ff);

#ifdef OG_REAL_FIXED
/* og_mot_step with the period dt (og_fx_time, > 0), the fixed build's integer clock (og_mot_step
 * converts its dt_s, calls it and fills d's og_real fields): no float on the way, the sample in
 * d->fx only (d's og_real fields are left as they were: og_traj_sample_fill_real). Returns as
 * og_mot_step (OG_EINVAL for dt not positive). */
int og_mot_step_fx(og_mot *mo, og_fx_time dt, og_traj_sample *d);

/* og_mot_lead with lead in og_fx_time (>= 0), ff->fx only as og_mot_step_fx. Returns as
 * og_mot_lead. */
int og_mot_lead_fx(const og_mot *mo, og_fx_time lead, og_traj_sample *ff);
#endif

#ifdef OG_REAL_FIXED
/* og_mot_step_fx then og_mot_lead_fx (lead >= 0), the servo cycle's pair, taking one trajectory
 * sample per period where those take two: while the plan runs at rate 1, ff's joint state is
 * the quadratic interpolation at lead (og_fx_lead_weights) of the plan's samples k - 2, k - 1
 * and k periods after this one, k = max(2, ceil(lead / dt)), which are kept (mo->ff_node) until
 * they are this period's d: each period samples only k periods ahead (its Cartesian state is the
 * node's of the largest weight). d is og_mot_step_fx's bit for bit, but in a joint move, whose
 * nodes take their MGD and J from the node a period before (og_fx_traj_sample_after): there its
 * joint state is, its Cartesian one within a unit of Q2.29 and the rates J gives. ff is
 * og_mot_lead_fx's bit for bit (in a joint move its joint state) for a lead of whole periods
 * (1, 2, ...), within the interpolation's error otherwise (docs/fixed-point.md);
 * og_mot_lead_fx's own where the three nodes and the lead are not in one motion between two
 * knots of its profile (an entry's start or end, a knot), where the clock is not at rate 1
 * (stopping, paused, idle), for a lead of 0 or beyond OG_MOT_FF_NODES - 1 periods.
 * og_mot_start and og_mot_resume keep a run's first k nodes for the lead last given here; a run
 * started before any call, or with a new dt or lead, takes its k + 1 samples in its first
 * period. mo->ff_taken counts the nodes each call sampled. Returns as og_mot_step_fx,
 * else as og_mot_lead_fx. */
int og_mot_step_ff_fx(og_mot *mo, og_fx_time dt, og_fx_time lead, og_traj_sample *d,
                      og_traj_sample *ff);
#endif

/* The desired state and the feedforward of one servo period, as this build's servo cycle takes
 * them: og_mot_step (dt_s) then og_mot_lead (lead_s); in the fixed build og_mot_step_ff_fx, d
 * and ff with their og_real fields filled. Returns og_mot_step's code, else og_mot_lead's. */
int og_mot_step_ff(og_mot *mo, const og_machine *m, og_real dt_s, og_real lead_s,
                   og_traj_sample *d, og_traj_sample *ff);

/* Program time into the entry the last sample came from (s): og_mot_step's clock. */
og_real og_mot_last_tau_s(const og_mot *mo);

/* Source line of what runs now (the running entry's line), 0 when idle. */
int og_mot_line(const og_mot *mo);

/* Short name of a state ("idle", "running", "paused", "stopping"); never NULL. */
const char *og_mot_state_name(enum og_mot_state s);

/* A plan of the one motion traj (initialised by an og_traj_*_init function), then END: the thesis
 * path as a plan. storage holds capacity (>= 2) entries. Returns OG_OK, OG_EINVAL (NULL argument,
 * capacity < 2, t_f not finite or negative), or the sampling code of its end. */
int og_mot_plan_single(const og_machine *m, const og_traj *traj, og_plan *plan,
                       og_plan_entry *storage, size_t capacity);

/* A plan of one joint-space move from q0_m to q1_m (m, 3) taking slowdown (>= 1) times its
 * minimum time under the joint limits (at least og_plan_min_segment_s), then END: the approach to a program's start. storage
 * holds capacity (>= 2) entries. Returns OG_OK, OG_EINVAL (NULL argument, capacity < 2,
 * slowdown < 1 or not finite), or og_traj_joint_init's code (viol, may be NULL, says why). */
int og_mot_plan_joint_move(const og_machine *m, const og_real q0_m[3], const og_real q1_m[3],
                           og_real slowdown, og_plan *plan, og_plan_entry *storage,
                           size_t capacity, og_violation *viol);

#ifdef __cplusplus
}
#endif

#endif
