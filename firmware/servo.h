/* servo.h - one servo cycle of the machine controller and its supervision (DESIGN.md §8).
 *
 * Feedback in drive units (TPDO1: position and velocity actual) -> computed torque -> torque
 * commands in drive units (RPDO1), with the checks that belong to the cycle: a drive whose TPDO
 * is missing for tpdo_missing_max cycles, a following error over its limit, the controller's
 * own faults (force saturation beyond its budget, non-finite input). Faults found outside the
 * cycle (heartbeat lost, EMCY, statusword leaving Operation enabled, overrun, bus-off, a stop
 * signal) are raised with og_servo_raise. Any fault latches: from then on every cycle asks all
 * drives for a quick stop and outputs the safe-stop command and only that, until og_servo_reset.
 * og-firmware and og-sim share this cycle.
 *
 * Safe-stop law (docs/controller.md), per axis i, from the cycle the fault latches:
 *   F_i = clamp(G_i - D_i v_i, +-stop_force_max_n[i])     (or 0 where stop_zero[i]: the drive brakes)
 * G the gravity force at the pose held (the last joints measured with fresh feedback when the
 * fault latched), D_i = 2 omega_h A_ii there (omega_h = ctl.hold_omega_rad_s), v_i the measured
 * velocity when drive i's feedback is fresh this cycle, else 0. No integral, no position term:
 * a dead or stalled plant cannot make it grow, and it never exceeds the bound on the bus.
 * Feedback missing (before any fault): the last command is held unchanged, the integral frozen,
 * for OG_SERVO_HOLD_MISSING cycles, never a jump; with the default tpdo_missing_max (3) the
 * fault comes next. A looser tpdo_missing_max runs the law on the position extrapolated with the
 * last velocity after those cycles.
 */
#ifndef OG_SERVO_H
#define OG_SERVO_H

#include <stdbool.h>
#include <stdint.h>

#include "control.h"
#include "machine.h"
#include "trajectory.h"
#ifdef OG_REAL_FIXED
#include "fx_ctl.h"
#endif

#ifdef __cplusplus
extern "C" {
#endif

/* Cycles of missing feedback over which the last command is held (servo.c). */
#define OG_SERVO_HOLD_MISSING 2u

/* Why the servo stopped (DESIGN.md §8). */
enum og_servo_fault {
    OG_SERVO_OK = 0,
    OG_SERVO_HEARTBEAT_LOST,  /* a drive's heartbeat missing (raised by the caller) */
    OG_SERVO_TPDO_MISSING,    /* no position feedback from a drive for tpdo_missing_max cycles */
    OG_SERVO_EMCY,            /* a drive sent an emergency (raised by the caller) */
    OG_SERVO_STATUSWORD,      /* a drive left Operation enabled (raised by the caller) */
    OG_SERVO_FOLLOWING_ERROR, /* |q_d - q| above following_error_max_m */
    OG_SERVO_FORCE,           /* force saturated beyond the controller's budget */
    OG_SERVO_CONTROL,         /* the control law refused its input (non-finite, no MGD) */
    OG_SERVO_OVERRUN,         /* the cycle missed its deadline (raised by the caller) */
    OG_SERVO_BUS,             /* bus-off or error-passive (raised by the caller) */
    OG_SERVO_STOP_REQUEST,    /* SIGINT/SIGTERM or an operator stop (raised by the caller) */
};

#ifdef OG_REAL_FIXED
/* The fixed-point servo path's constants (make REAL=fixed, docs/fixed-point.md), built from the
 * og_real fields by og_servo_config_prepare. */
typedef struct og_servo_fx {
    bool ready;                     /* prepared since the last change */
    og_fx_kin_model kin;            /* geometry */
    og_fx_dyn_model dyn;            /* dynamics */
    og_fx_ctl_params ctl;           /* the law for the machine's period, the drive conversions */
    og_fx_len following_error_max;  /* following_error_max_m */
    og_fx_force stop_force_max[3];  /* stop_force_max_n */
    uint32_t stop_damping_gain_q16; /* 2 hold_omega (1/s) in Q16 */
    uint32_t period_q32_s;          /* the period in seconds, Q0.32 (dead reckoning) */
} og_servo_fx;
#endif

/* Constant supervision and control parameters. */
typedef struct og_servo_config {
    og_ctl_params ctl;
    og_real feedforward_lead_periods; /* the feedforward's sample lead (servo periods, >= 0): the
                                         callers give og_servo_cycle og_mot_lead's sample this
                                         far ahead; 1.5 = the centre of the period the command
                                         acts in (docs/controller.md) */
    og_real following_error_max_m; /* per-axis joint following error limit */
    unsigned tpdo_missing_max;     /* consecutive cycles without feedback before a fault */
    og_real stop_force_max_n[3];   /* safe stop: bound of each axis's command (N) */
    bool stop_zero[3];             /* safe stop: zero torque on this axis (its drive brakes) */
#ifdef OG_REAL_FIXED
    og_servo_fx fx;                /* og_servo_config_prepare */
#endif
} og_servo_config;

/* Feedback of one cycle, in drive units. fresh[i] is false when drive i's TPDO1 did not arrive
 * this cycle: its last position is then extrapolated with its last velocity. */
typedef struct og_servo_feedback {
    int32_t position_inc[3];
    int32_t velocity_inc_s[3];
    bool fresh[3];
} og_servo_feedback;

/* Output of one cycle. */
typedef struct og_servo_command {
    int16_t torque_permille[3]; /* target torque, RPDO1 */
    bool quick_stop;            /* true once faulted: send quick stop to every drive */
    og_real q_m[3];             /* measured joint position used (m) */
    og_real qd_m_s[3];          /* measured joint velocity used (m/s) */
    og_ctl_output ctl;          /* the control law's output (forces, errors, saturation) */
#ifdef OG_REAL_FIXED
    /* The fixed build: the cycle's values in the fixed formats. og_servo_cycle_fx leaves the
     * og_real ones above (q_m, qd_m_s, ctl.force_n, force_raw_n, error_m, p_m) as they were
     * unless real_ok: og_servo_command_fill_real fills them (og_servo_cycle does). */
    bool real_ok;
    og_fx_len q_fx[3];
    og_fx_vel qd_fx[3];
    og_fx_force force_fx[3];
    og_fx_force force_raw_fx[3];
    og_fx_len error_fx[3];
    og_fx_len pose_fx[3]; /* when ctl.pose_ok */
#endif
} og_servo_command;

/* Mutable state. Initialise with og_servo_init. */
typedef struct og_servo_state {
    og_ctl_state ctl;
    unsigned tpdo_missing[3];  /* consecutive cycles without feedback, per drive */
    unsigned long tpdo_lost;   /* total cycles with a drive's feedback missing */
    bool have_feedback[3];
    int32_t last_position_inc[3];
    int32_t last_velocity_inc_s[3];
    bool faulted;
    enum og_servo_fault fault;
    int fault_axis;            /* 0..2, or -1 when not axis-specific */
    og_real fault_time_s;
    og_real fault_value;       /* e.g. the following error (m) that tripped */
    unsigned long cycles;
#ifndef OG_REAL_FIXED
    og_real max_following_error_m; /* the largest so far: og_servo_max_following_error_m */
#endif
    /* the safe stop, computed once when the fault latched */
    bool stop_ready;
    og_real stop_gravity_n[3];
    og_real stop_damping_n_s_m[3];
    /* the last command sent, held while feedback is missing */
    int16_t last_torque_permille[3];
    og_real last_force_n[3];
#ifdef OG_REAL_FIXED
    og_fx_ctl_state fx_ctl;          /* the fixed-point law's state (replaces ctl's role) */
    og_fx_force stop_gravity_fx[3];  /* the safe stop's gravity and damping, fixed point */
    og_fx_force stop_damping_fx[3];  /* N s/m, Q16 */
    og_fx_force last_force_fx[3];
    int64_t max_following_error_fx; /* the largest so far, og_fx_len units */
#endif
} og_servo_state;

/* Defaults: control gains from omega_rad_s and m's drive limit, saturation budget sat_budget_s,
 * feedforward lead 1.5 periods, following error limit 1 mm, 3 missing TPDOs, safe stop held on every axis within 400 permille
 * of the rated force (600 N with the default drive: the gravity hold of z is 420-530 N). */
void og_servo_config_defaults(const og_machine *m, og_real omega_rad_s, og_real sat_budget_s,
                              og_servo_config *c);
/* Derive what the cycle needs from c's fields for machine m: call after the last change of c
 * (og_servo_config_defaults and og_config_servo call it). In the fixed build it builds c->fx,
 * and a cycle with c not prepared latches OG_SERVO_CONTROL; elsewhere it only checks. *what
 * (may be NULL) names what does not fit, or is set to NULL.
 * Returns OG_OK, OG_EINVAL (a value outside its fixed-point format, docs/fixed-point.md: the
 * geometry, the dynamic model, the law's gains, force limits or period, the following error or
 * stop force limits). */
int og_servo_config_prepare(const og_machine *m, og_servo_config *c, const char **what);

/* Reset s: no fault, no feedback yet, zero integral. */
void og_servo_init(og_servo_state *s);

/* One cycle at time t_s (s, for the fault record) of period dt_s: desired state d at t_s (the
 * reference of the PID and of the following error), the feedforward sample ff (og_mot_lead's,
 * feedforward_lead_periods later; NULL: d), feedback fb -> cmd. Returns OG_OK, or OG_EFAULT when faulted (now or before): cmd->quick_stop is then
 * true and the torque is the safe-stop command (law above). */
int og_servo_cycle(const og_machine *m, const og_servo_config *c, og_servo_state *s,
                   const og_traj_sample *d, const og_traj_sample *ff,
                   const og_servo_feedback *fb, og_real t_s, og_real dt_s,
                   og_servo_command *cmd);

#ifdef OG_REAL_FIXED
/* og_servo_cycle with the desired states also in the fixed formats, taken as they are instead
 * of converted from d and ff's og_real fields (exact in double, rounded in float): d_fx for d,
 * ff_fx for ff (og_mot_step's and og_mot_lead's og_traj_sample.fx where fx_ok); either may be
 * NULL (then converted; ff NULL: d_fx for both); the cycle's time t as og_fx_time (Q47.16 us,
 * og_servo_cycle's t_s: a fault's record, converted only when one is raised) and the period in
 * whole microseconds, period_us (og_servo_period_us of og_servo_cycle's dt_s; the law refuses
 * another than its parameters'): no float on the way. cmd gets the fixed values only (real_ok false, og_servo_command_fill_real),
 * but where the fixed parameters were not prepared. Returns as og_servo_cycle. */
int og_servo_cycle_fx(const og_machine *m, const og_servo_config *c, og_servo_state *s,
                      const og_traj_sample *d, const og_traj_sample *ff, const og_fx_sample *d_fx,
                      const og_fx_sample *ff_fx, const og_servo_feedback *fb, og_fx_time t,
                      uint32_t period_us, og_servo_command *cmd);

/* The period dt_s (s) in whole microseconds, rounded; 0 when it is not one the fixed law can
 * run at (not positive, not finite, 2^32 us or more). */
uint32_t og_servo_period_us(og_real dt_s);
#endif

#ifdef OG_REAL_FIXED
/* Fixed build: cmd's og_real fields from its fixed ones, unless they are current (real_ok). */
void og_servo_command_fill_real(og_servo_command *cmd);
#endif

/* Latch fault f (axis 0..2 or -1, value for the record) found outside the cycle at t_s. The
 * first fault is kept; later ones are ignored. */
void og_servo_raise(og_servo_state *s, enum og_servo_fault f, int axis, og_real value,
                    og_real t_s);

/* The largest following error the cycle saw since og_servo_init (m): in the fixed build
 * converted here from its fixed value, not every time it grows. */
og_real og_servo_max_following_error_m(const og_servo_state *s);

/* Clear a latched fault (operator reset after the cause is gone). */
void og_servo_reset(og_servo_state *s);

/* Short English name of a fault ("heartbeat lost", ...); never NULL. */
const char *og_servo_fault_name(enum og_servo_fault f);

#ifdef __cplusplus
}
#endif

#endif
