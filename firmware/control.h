/* control.h - joint-space computed torque with PID (thesis eq. 5.8-5.11).
 *
 *   e = q_d - q,  w = qdd_ff + K_p e + K_v (qd_d - qd) + K_i integral(e)
 *   Gamma = A(q) w + H(q, qd) + Fv qd + Fs s(qd_ff)
 *
 * The reference (q_d, qd_d) is the desired state at the feedback's time t; the feedforward
 * (qd_ff, qdd_ff) is the desired state where the command will act: the torque computed at t is
 * applied over [t + T, t + 2 T] (one period of RPDO delay, then held), so the callers sample it
 * feedforward_lead_periods later (og_mot_lead, docs/controller.md). Coulomb friction is
 * compensated with the sign of the feedforward velocity (smooth tanh law): the measured velocity
 * chatters at every reversal. Gains from a triple pole at -omega: K_v = 3 omega,
 * K_p = 3 omega^2, K_i = omega^3. Each axis saturates at the drive limit; the integrator stops
 * integrating an axis while it is saturated in the direction of its error (conditional-
 * integration anti-windup). The integral across rests (restore_integral): when an axis's desired
 * motion starts again, its integral is set back to the value it had when its previous motion
 * ended; at rest the integral winds up against static friction, and that bias would start the
 * next motion (docs/model.md). Saturation lasting longer than the budget, or a non-finite input,
 * latches a fault: from then on every step returns OG_EFAULT and the one safe-stop output (hold
 * the position at the fault, damp the velocity, compensate gravity), until og_ctl_reset.
 */
#ifndef OG_CONTROL_H
#define OG_CONTROL_H

#include <stdbool.h>

#include "dynamics.h"
#include "machine.h"
#include "og_error.h"

#ifdef __cplusplus
extern "C" {
#endif

/* Controller parameters (constant during motion). */
typedef struct og_ctl_params {
    og_real kp_s2;            /* K_p, 1/s^2 */
    og_real kv_s;             /* K_v, 1/s */
    og_real ki_s3;            /* K_i, 1/s^3 */
    og_real force_limit_n[3]; /* symmetric saturation per axis */
    og_real sat_budget_s;     /* continuous saturation allowed before a fault (0: no limit) */
    og_real hold_omega_rad_s; /* safe stop: hold law bandwidth (K_p = omega^2, K_v = 2 omega) */
    bool restore_integral;    /* a motion starts with the integral of the previous motion's end */
} og_ctl_params;

/* Mutable controller state. Initialise with og_ctl_init. */
typedef struct og_ctl_state {
    og_real integral_m_s[3]; /* integral of the joint error */
    og_real sat_time_s;      /* current continuous saturation time (any axis) */
    bool faulted;            /* latched fault */
    int fault_code;          /* OG_E* that latched the fault, OG_OK when none */
    og_real hold_q_m[3];     /* safe stop: joint position held (NaN until a usable q is seen) */
    og_real last_q_m[3];     /* last measured position that was finite and had an MGD and J */
    bool have_last_q;
    bool moving[3];          /* the axis's desired motion ran at the last step */
    bool have_motion_end[3]; /* a motion of the axis has ended: motion_end_integral is set */
    og_real motion_end_integral_m_s[3]; /* the integral when it ended */
    unsigned long restores;  /* integrals restored at a motion's start */
    unsigned long steps;     /* steps taken */
} og_ctl_state;

/* What one step produced, for logs and supervision. */
typedef struct og_ctl_output {
    og_real force_n[3];      /* commanded force after saturation */
    og_real force_raw_n[3];  /* before saturation */
    og_real error_m[3];      /* q_d - q; in the fault state hold_q - q (0 without a usable q) */
    bool saturated[3];
    og_real p_m[3];          /* the measured q's MGD, the platform point (0 unless pose_ok) */
    bool pose_ok;            /* the measured q was finite and had an MGD and J this step */
} og_ctl_output;

/* Parameters from the triple-pole bandwidth omega_rad_s, the drive limit of m
 * (og_machine_force_limit_n on every axis) and a saturation budget sat_budget_s; the safe-stop
 * hold bandwidth is omega_rad_s / 2 (critically damped: K_p = omega^2 / 4, K_v = omega); the
 * integral restored across rests. */
void og_ctl_params_from_omega(const og_machine *m, og_real omega_rad_s, og_real sat_budget_s,
                              og_ctl_params *p);

/* Reset s to a fresh, unfaulted controller with zero integral. */
void og_ctl_init(og_ctl_state *s);

/* Clear a latched fault, the integral (and those kept across rests) and the saturation time
 * (operator reset). */
void og_ctl_reset(og_ctl_state *s);

/* One servo step of dt_s seconds: reference (q_d, qd_d) at the feedback's time, feedforward
 * (qd_ff, qdd_ff) where the command acts, measured (q, qd) -> out. An axis's desired motion runs
 * while any of qd_d, qd_ff, qdd_ff is non-zero on it (a plan's rest samples are exactly zero).
 * Returns OG_OK; OG_EFAULT when the controller is (or just became) faulted, out then holds the
 * safe-stop force; s->fault_code says why (OG_EINVAL non-finite input or dt <= 0, OG_EFORCE
 * saturation budget exceeded, or a kinematic code when the measured q has no MGD or J:
 * OG_EUNREACHABLE, OG_ESINGULAR, also OG_ESINGULAR when the computed force is not finite).
 * Safe stop: hold law w = omega_h^2 (hold_q - q) - 2 omega_h qd, force = A w + Coriolis + gravity
 * at the measured q (qd taken as 0 if not finite), saturated; when the measured q is unusable,
 * the gravity force at the last usable q (at the isotropic pose if there never was one). */
int og_ctl_step(const og_machine *m, const og_ctl_params *p, og_ctl_state *s,
                const og_real q_d_m[3], const og_real qd_d_m_s[3], const og_real qd_ff_m_s[3],
                const og_real qdd_ff_m_s2[3], const og_real q_m[3], const og_real qd_m_s[3],
                og_real dt_s, og_ctl_output *out);

/* Latch a fault from outside the control law (supervisor: heartbeat lost, following error...).
 * The next steps return OG_EFAULT with the safe-stop output, holding the last usable measured q.
 * code is the reason (OG_E*; OG_OK is recorded as OG_EFAULT); when already faulted, the first
 * reason and hold are kept. */
void og_ctl_fault(og_ctl_state *s, int code);

#ifdef __cplusplus
}
#endif

#endif
