/* planner.h - G-code blocks -> a timed plan of quintic segments, dwells and stops, and the
 * whole-program pre-check run before anything moves.
 *
 * Every motion block becomes one og_traj (a Cartesian LINE for G0, G1 and G28, an ARC for G2 and
 * G3) with the quintic time law (thesis eq. 5.3), starting and ending at rest, as the thesis does.
 * Its duration is the smallest one meeting every limit along the whole path:
 *   t_f = max(t_joint, t_feed, t_servo),
 *   t_joint = og_traj_line_init / og_traj_arc_init with t_f = 0 (joint speed and acceleration
 *             limits along the whole segment, sampled and refined),
 *   t_feed  = 15 L / (8 F) for G1, G2, G3 (the quintic law's peak path speed 15 L / (8 t_f) is
 *             then F); 0 for the rapids G0 and G28,
 *   t_servo = OG_PLAN_MIN_SEGMENT_PERIODS servo periods for a segment of non-zero length: the
 *             loop samples every segment at least that often (a 3 mm rapid at the joint limits
 *             lasts 32 ms, 8 periods at 4 ms: computed torque with one period of actuation delay
 *             overshot it by 5 mm in HIL).
 * Joint rates scale as 1/t_f and 1/t_f^2, so lengthening t_joint to t_feed keeps the limits.
 * No allocation: the caller gives the entry array (og_plan_init). Times are program time: pauses
 * (M0) take none; the runner holds the clock at a PAUSE entry until the operator resumes.
 */
#ifndef OG_PLANNER_H
#define OG_PLANNER_H

#include "blend.h"
#include "gcode.h"
#include "machine.h"
#include "og_error.h"
#include "trajectory.h"
#ifdef OG_REAL_FIXED
#include "fx_traj.h"
#endif

#include <stdbool.h>
#include <stddef.h>

#ifdef __cplusplus
extern "C" {
#endif

/* Most violations a report stores; further ones are only counted (og_check_report.n_dropped). */
#define OG_CHECK_MAX_VIOLATIONS 32
/* Samples of a motion entry in the pre-check: one per sample period, at least this many... */
#define OG_CHECK_MIN_SAMPLES 16
/* ... and by default at most this many (longer, slower moves are sampled more coarsely). */
#define OG_CHECK_DEFAULT_MAX_SAMPLES 20000L

enum og_plan_kind {
    OG_PLAN_MOTION = 1, /* a quintic segment, traj */
    OG_PLAN_DWELL = 2,  /* G4: hold hold_m for duration_s */
    OG_PLAN_PAUSE = 3,  /* M0: hold hold_m until resumed; duration 0 in program time */
    OG_PLAN_END = 4,    /* M2, M30 or the end of the blocks: hold hold_m; always the last entry */
};

/* What set a motion entry's duration. */
enum og_plan_limit {
    OG_PLAN_LIMIT_NONE = 0,  /* no motion (zero length, or not a motion entry) */
    OG_PLAN_LIMIT_JOINT = 1, /* a joint speed or acceleration limit (t_joint >= t_feed) */
    OG_PLAN_LIMIT_FEED = 2,  /* the feed rate F (t_feed > t_joint) */
    OG_PLAN_LIMIT_SERVO = 3, /* the shortest segment the servo loop samples well (t_servo) */
    OG_PLAN_LIMIT_PROFILE = 4, /* a blended run's speed profile (feed, joint limits, look-ahead) */
};

/* The shortest motion segment, in servo periods (og_plan_min_segment_s). */
#define OG_PLAN_MIN_SEGMENT_PERIODS 50

typedef struct og_plan_entry {
    enum og_plan_kind kind;
    enum og_gcode_kind source; /* the block it comes from */
    og_traj traj;              /* MOTION: the segment, traj.t_f_s = duration_s */
    og_real start_s;           /* program time at which it starts (s) */
    og_real duration_s;        /* MOTION: t_f; DWELL: P; PAUSE, END: 0 */
    int line;                  /* source line of the block */
    int column;                /* column of the block's motion or stop word */
    og_real hold_m[3];         /* MOTION: its end point; others: the position held */
    og_real length_m;          /* MOTION: path length L */
    og_real t_joint_s;         /* MOTION: minimum time under the joint limits; when below the
                                * feed's and the servo floor's, only an upper bound of it
                                * (still below them), the peak search skipped */
    og_real t_feed_s;          /* MOTION: 15 L / (8 F), 0 for rapids */
    enum og_plan_limit limit;
    og_gcode_aux aux;          /* the block's spindle, coolant, tool, path mode (the END the
                                * planner appends: the last block's) */
    int flows;                 /* MOTION of a blended run (G64): it ends moving, into the next
                                * entry (no rest between them) */
    og_real deviation_m;       /* a corner's blend: its largest distance from the programmed
                                * corner (<= the path tolerance P) */
    /* OG_OK, or the og_traj_*_init code: this segment could not be planned (then duration 0,
     * traj unusable). */
    int err;
#ifdef OG_REAL_FIXED
    /* The fixed servo path's form of the entry (docs/fixed-point.md), compiled once when the
     * plan is built so that the servo cycle samples it with integers only. fx_ok is false when
     * it could not be (a profile without og_plan_set_fx_knots storage, a value outside its
     * format): the fixed build's motion supervisor does not run such a plan. */
    bool fx_ok;
    og_fx_traj fx;          /* MOTION: traj compiled (og_fx_traj_compile) */
    og_fx_time fx_duration; /* duration_s */
    og_fx_len fx_hold_p[3]; /* hold_m */
    og_fx_len fx_hold_q[3]; /* its joints (og_fx_kin_mgi) */
#endif
} og_plan_entry;

typedef struct og_plan {
    og_plan_entry *entries; /* caller's storage */
    size_t capacity;
    size_t count;
    og_real duration_s; /* sum of the durations */
    int err;            /* OG_OK when every entry was planned, else the first failure's code */
    /* continuous motion through G64 runs (og_plan_set_blend; none: every segment stops) */
    og_traj_knot *knots;
    size_t knots_cap, n_knots;
    og_blend_piece *pieces;
    size_t pieces_cap;
    og_blend_work blend_work;
#ifdef OG_REAL_FIXED
    og_fx_traj_knot *fx_knots; /* the profiles' knots compiled (og_plan_set_fx_knots) */
    size_t fx_knots_cap;
    bool fx_ok; /* every entry compiled (fx_ok): the fixed build's supervisor runs only these */
#endif
} og_plan;

/* Progress of og_program_check (the core has no clock: the caller times and prints): phase 0
 * while planning, 1 while checking; line is the source line reached, last_line the program's
 * last. */
typedef void (*og_check_progress_fn)(void *ctx, int phase, int line, int last_line);
/* og_check_options.progress is called every this many blocks planned and entries checked. */
#define OG_CHECK_PROGRESS_EVERY 256

/* Pre-check options. */
typedef struct og_check_options {
    og_real bus_load;           /* fraction of the bus capacity the configured cyclic traffic
                                 * needs (computed by the caller); > 1 is refused, 0 = no bus */
    og_real sample_period_s;    /* sampling step along motions; 0 = the machine's servo period */
    long max_samples_per_entry; /* cap on the samples of one motion; 0 = the default */
    int dense;                  /* 1: every motion sampled at sample_period_s, even where its
                                 * bounds prove no check can fail (the reference); 0 = the
                                 * default: such motions get a few samples, for the peaks */
    og_check_progress_fn progress; /* NULL = none (the default) */
    void *progress_ctx;            /* its first argument */
} og_check_options;

/* What a pre-check violation is about. */
enum og_check_kind {
    OG_CHECK_PATH = 1,    /* the segment leaves the workspace, the joint range, the
                           * transmission range, or meets a singularity (og_traj_*_init) */
    OG_CHECK_JOINT_SPEED, /* sampled |qd| above the limit (a planner bug if ever seen) */
    OG_CHECK_JOINT_ACCEL, /* sampled |qdd| above the limit (likewise) */
    OG_CHECK_DRIVE_FORCE, /* inverse-dynamics force above og_machine_force_limit_n */
    OG_CHECK_BUS_LOAD,    /* bus_load > 1 */
};

/* One violation. err is the code it maps to: PATH the og_traj code (OG_EWORKSPACE,
 * OG_EJOINTRANGE, OG_ETRANSMISSION, OG_EUNREACHABLE, OG_ESINGULAR, OG_EINVAL), JOINT_SPEED
 * OG_EJOINTSPEED, JOINT_ACCEL OG_EJOINTACCEL, DRIVE_FORCE OG_EFORCE (saturation with a zero time
 * budget), BUS_LOAD OG_EINVAL (a configuration outside its domain). line is the program line,
 * 0 for the bus. v: for PATH as og_traj gives it; JOINT_SPEED / JOINT_ACCEL / DRIVE_FORCE: axis,
 * value = the worst |qd| (m/s), |qdd| (m/s^2), |F| (N) over the entry, limit, excess; BUS_LOAD:
 * value = bus_load, limit 1, axis -1. v.t_s is always program time (s). One violation per entry
 * and axis for the sampled kinds. */
typedef struct og_check_violation {
    enum og_check_kind kind;
    int err;
    int line;
    og_violation v;
} og_check_violation;

/* A peak: largest absolute value, when and on which line it occurs. */
typedef struct og_check_peak {
    og_real value;
    og_real t_s;
    int line;
} og_check_peak;

typedef struct og_check_report {
    og_real duration_s;        /* program time of the plan (pauses excluded) */
    og_check_peak qd_m_s[3];   /* per axis: peak |qd| */
    og_check_peak qdd_m_s2[3]; /* per axis: peak |qdd| */
    og_check_peak force_n[3];  /* per axis: peak |F| by og_dyn_inverse (incl. gravity, friction) */
    og_check_peak path_speed_m_s; /* peak Cartesian speed |pd| */
    og_real force_limit_n;        /* the drive limit used */
    og_real bus_load;             /* as passed */
    long n_samples;               /* states evaluated */
    int n_violations;             /* stored in violations[], sorted by line */
    int n_dropped;                /* more violations found than stored */
    og_check_violation violations[OG_CHECK_MAX_VIOLATIONS];
} og_check_report;

/* The shortest duration of a motion segment of non-zero length on machine m (s):
 * OG_PLAN_MIN_SEGMENT_PERIODS servo periods (0 for a NULL m). */
og_real og_plan_min_segment_s(const og_machine *m);

/* Attach storage: capacity entries at storage. An empty plan, without blending. */
void og_plan_init(og_plan *plan, og_plan_entry *storage, size_t capacity);

/* Let og_plan_build blend G64 runs (firmware/blend.h) with the caller's storage: knots
 * (knots_cap, og_blend_knots_bound of the blocks), work (its arrays of work->cap >= knots_cap)
 * and pieces (pieces_cap >= twice the longest run). The entries then need capacity 2 n + 1 for
 * n blocks. A run that does not fit, or that cannot be blended, is planned segment by segment
 * (each stopping). NULL knots: no blending. */
void og_plan_set_blend(og_plan *plan, og_traj_knot *knots, size_t knots_cap,
                       const og_blend_work *work, og_blend_piece *pieces, size_t pieces_cap);

#ifdef OG_REAL_FIXED
/* Fixed build: storage for the compiled knots of blended runs, knots_cap >= og_plan_set_blend's
 * (the same indexing); without it a plan with a blended run is not compiled whole (plan->fx_ok
 * false: the motion supervisor refuses to run it). */
void og_plan_set_fx_knots(og_plan *plan, og_fx_traj_knot *knots, size_t knots_cap);

/* Fixed build: compile entry e of plan (its motion, duration, held pose and joints) into its
 * fx fields with the model k, setting e->fx_ok (og_plan_build and og_mot_plan_single call it
 * for every entry). Returns OG_OK, OG_EINVAL (a value outside its format; e->fx_ok false). */
int og_plan_compile_fx(const og_fx_kin_model *k, const og_plan *plan, og_plan_entry *e);
#endif

/* Plan n_blocks blocks (from og_gcode_parse) into plan, replacing its contents; an END entry is
 * appended when the blocks do not end with one, so capacity must be >= n_blocks + 1. Blocks after
 * an END are ignored. The plan starts at blocks[0].start_m (p = 0 when n_blocks = 0). A motion
 * block whose segment cannot be planned gets an entry with err set and duration 0, its violation
 * goes to rep (may be NULL; initialised by og_check_report_init) with its line, and planning goes
 * on from the block's programmed end, so every failing block is reported (except a segment
 * failing at its very start right after a failed one: it starts where that one would have ended,
 * a consequence; its entry still has err set).
 * Returns OG_OK, OG_EINVAL (NULL plan or m, capacity too small, a block of unknown kind or with a
 * non-finite or negative field), or the first failing segment's og_traj code (= plan->err). */
int og_plan_build(const og_machine *m, const og_gcode_block *blocks, size_t n_blocks, og_plan *plan,
                  og_check_report *rep);

/* Index of the entry running at program time t_s: the last one with start_s <= t_s (the first
 * for t_s < 0, the END entry after the end). Returns OG_OK, OG_EINVAL (empty plan, t_s not
 * finite, NULL argument). */
int og_plan_entry_at(const og_plan *plan, og_real t_s, size_t *index);

/* Desired state at program time t_s: the motion's og_traj sample, or at rest at hold_m during a
 * dwell, a pause, the end, before 0 (the first entry's start) and after the end. index (may be
 * NULL) receives the entry's index. Returns OG_OK, OG_EINVAL (as og_plan_entry_at, or NULL m or
 * s), plan->err when some segment could not be planned (such a plan never runs), or a kinematic
 * code (not for a plan built without error). */
int og_plan_sample_at(const og_machine *m, const og_plan *plan, og_real t_s, og_traj_sample *s,
                      size_t *index);

/* The desired state at rest at p_m (m): q from the inverse model, zero rates. Returns OG_OK or
 * the og_kin_cart_to_joint code. */
int og_plan_rest_sample(const og_machine *m, const og_real p_m[3], og_traj_sample *s);

/* Defaults: bus_load 0, the servo period, OG_CHECK_DEFAULT_MAX_SAMPLES, not dense, no
 * progress. */
void og_check_options_defaults(og_check_options *o);

/* An empty report (no peaks, no violations). */
void og_check_report_init(og_check_report *r);

/* Pre-check of a built plan: the bus budget, then every motion entry sampled at
 * t_f k / n, k = 0..n, n = clamp(ceil(t_f / period), OG_CHECK_MIN_SAMPLES, max), and every
 * other entry once at rest. A motion whose og_traj bounds prove |qd|, |qdd| and an upper bound of
 * |F| (inertia, Coriolis, gravity, friction by norms) within the limits cannot fail: unless
 * opt->dense it gets n = 4 (lines) or 2.5 per radian swept at the peak rate (arcs) uniform samples
 * and the quintic's acceleration peaks tau = 1/2 -+ sqrt(3)/6, for the peaks (within 0.2 % of
 * the dense ones, docs/gcode.md). Each sample: q, qd, qdd from the trajectory, F = og_dyn_inverse, checked against
 * the joint limits and og_machine_force_limit_n. Fills the duration and peaks of rep and appends
 * the violations (keeping those og_plan_build put there), then sorts them by line. opt may be
 * NULL (defaults). Returns OG_OK when rep holds no violation at all, OG_EINVAL for bad
 * arguments (NULL m, plan or rep; bus_load negative or not finite; sample_period_s negative),
 * else the err of rep->violations[0]. */
int og_plan_check(const og_machine *m, const og_plan *plan, const og_check_options *opt,
                  og_check_report *rep);

/* The whole pre-check: og_check_report_init, og_plan_build, og_plan_check. Returns OG_OK when
 * the program may run; OG_EINVAL for bad arguments (as og_plan_build or og_plan_check, rep then
 * holding no violation); else the err of the first violation (by line). */
int og_program_check(const og_machine *m, const og_gcode_block *blocks, size_t n_blocks,
                     const og_check_options *opt, og_plan *plan, og_check_report *rep);

/* Short name of a violation kind ("drive force", ...); never NULL. */
const char *og_check_kind_name(enum og_check_kind k);

/* One line of text for a violation, e.g.
 *   "line 3: drive force, axis z: 812.3 N > 600 N at t = 1.234 s"
 *   "line 5: workspace max, axis x: 0.2 m > 0.18267 m at t = 0.42 s"
 *   "bus load 1.2 > 1"
 * into buf of size n (NUL-terminated when n > 0, truncated if needed). Returns the length of the
 * full text, as snprintf does. */
size_t og_check_violation_format(const og_check_violation *cv, char *buf, size_t n);

#ifdef __cplusplus
}
#endif

#endif
