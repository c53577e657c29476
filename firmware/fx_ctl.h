/* fx_ctl.h - the computed-torque law of control.h in Q formats (fx.h), for the fixed-point servo
 * path (make REAL=fixed, docs/fixed-point.md).
 *
 *   e = q_d - q,  w = qdd_ff + K_p e + K_v (qd_d - qd) + K_i T sum(e)
 *   Gamma = A(q) w + H_c(q, qd) + G(q) + Fv qd + Fs s(qd_ff)
 *
 * A faithful integer mirror of og_ctl_step (control.h): the same reference / feedforward split,
 * per-axis saturation, conditional-integration anti-windup (the force recomputed with the kept
 * integral), the integral restored across rests, the saturation budget and the latched safe
 * stop (hold law, gravity at the last usable q). What differs, because it is integer:
 * - the parameters are built once for one servo period T (a whole number of microseconds); the
 *   integral is the exact sum of the joint errors (og_fx_len per period, int64_t: nothing is
 *   lost in a long run; bounded at +-2^62, 2^33 m periods) and T is folded into the integral gain
 *   (K_i T);
 * - the saturation budget counts whole periods: the fault latches when more than
 *   floor(sat_budget_s / T) consecutive periods saturated (og_ctl_step sums dt in og_real, so an
 *   exact multiple of T may latch one period earlier there);
 * - no input can be non-finite: OG_EINVAL is a period other than the parameters' one; the
 *   computed force saturates instead of becoming infinite (no OG_ESINGULAR from the law);
 * - an axis's desired motion runs while any of its qd_d, qd_ff, qdd_ff raw values is non-zero.
 * Internal formats: e and qd_d - qd exact in int64_t (Q29, Q26); w in Q20 (og_fx_acc) int64_t;
 * each gain g in Q(f) with the finest f that keeps |g| 2^f below 2^30, so that g x is one
 * 32 x 32 -> 64 multiplication while x fits int32_t (a 64 x 32 one beyond); A w in Q16 int64_t,
 * products saturated at 2^59 (never wrapping); force_raw saturates at the og_fx_force range
 * (+-32768 N), force at the per-axis limit. Integer only, except og_fx_ctl_params_init.
 */
#ifndef OG_FX_CTL_H
#define OG_FX_CTL_H

#include <stdbool.h>
#include <stdint.h>

#include "control.h"
#include "fx.h"
#include "fx_drive.h"
#include "fx_dyn.h"
#include "fx_kin.h"
#include "machine.h"
#include "og_error.h"

#ifdef __cplusplus
extern "C" {
#endif

/* sat_budget_periods when there is no budget (og_ctl_params.sat_budget_s <= 0). */
#define OG_FX_CTL_NO_BUDGET UINT32_MAX

/* A gain g in Q(f): g x is raw * x >> shift in og_fx_acc (Q20). */
typedef struct og_fx_ctl_gain {
    int32_t raw;
    int shift; /* f + (format of x) - 20, at least 6 */
} og_fx_ctl_gain;

/* Controller parameters for one servo period (constant during motion). */
typedef struct og_fx_ctl_params {
    og_fx_ctl_gain kp;           /* K_p (1/s^2) on e (og_fx_len) */
    og_fx_ctl_gain kv;           /* K_v (1/s) on qd_d - qd (og_fx_vel) */
    og_fx_ctl_gain ki;           /* K_i T (1/s^2) on the integral sum (og_fx_len periods) */
    og_fx_ctl_gain hold_kp;      /* safe stop: omega_h^2 (1/s^2) on hold_q - q (og_fx_len) */
    og_fx_ctl_gain hold_kv;      /* safe stop: 2 omega_h (1/s) on qd (og_fx_vel) */
    og_fx_force force_limit[3];  /* symmetric saturation per axis */
    uint32_t sat_budget_periods; /* saturated periods allowed in a row, OG_FX_CTL_NO_BUDGET */
    uint32_t period_us;          /* the servo period T the parameters are built for */
    bool restore_integral;       /* a motion starts with the integral of the previous end */
    og_fx_drive drive;           /* force -> torque permille */
} og_fx_ctl_params;

/* Mutable controller state. Initialise with og_fx_ctl_init. */
typedef struct og_fx_ctl_state {
    int64_t integral[3];  /* sum of the joint errors, og_fx_len (Q29 m) per period */
    uint32_t sat_periods; /* current continuous saturation (any axis), periods */
    bool faulted;         /* latched fault */
    int fault_code;       /* OG_E* that latched the fault, OG_OK when none */
    og_fx_len hold_q[3];  /* safe stop: joint position held, valid when have_hold */
    bool have_hold;
    og_fx_len last_q[3];         /* last measured position that had an MGD and J */
    og_fx_force last_gravity[3]; /* the gravity force there */
    og_fx_len last_pose[3];      /* its MGD and J: the next step's MGD starts from them */
    og_fx_ratio last_j[3][3];
    bool have_last_q;
    bool moving[3];                 /* the axis's desired motion ran at the last step */
    bool have_motion_end[3];        /* a motion of the axis has ended: motion_end_integral set */
    int64_t motion_end_integral[3]; /* the integral sum when it ended */
    uint32_t restores;              /* integrals restored at a motion's start */
    uint32_t steps;                 /* steps taken (wraps) */
} og_fx_ctl_state;

/* What one step produced, for the drives, logs and supervision. */
typedef struct og_fx_ctl_output {
    og_fx_force force[3];       /* commanded force after saturation */
    og_fx_force force_raw[3];   /* before saturation (itself saturated at +-32768 N) */
    og_fx_len error[3];         /* q_d - q; in the fault state hold_q - q (0 without usable q) */
    bool saturated[3];          /* |raw force| above the axis's limit */
    int16_t torque_permille[3]; /* force as the drives' target torque (0x6071) */
    bool torque_saturated[3];   /* the torque conversion clamped at the drive limit */
    og_fx_len pose[3];          /* the measured q's MGD, the platform point (0 unless pose_ok) */
    bool pose_ok;               /* the measured q had an MGD and J this step */
} og_fx_ctl_output;

/* Host side: fp from the og_ctl_params p, the drive of m and the servo period period_s (rounded
 * to whole microseconds). Returns OG_OK, OG_EINVAL (period not positive and finite or above
 * 4294 s, a gain not finite or with |g| >= 2^30, a force limit not in 0..32767 N, the drive
 * constants of m). */
int og_fx_ctl_params_init(const og_machine *m, const og_ctl_params *p, og_real period_s,
                          og_fx_ctl_params *fp);

/* Reset s to a fresh, unfaulted controller with zero integral. */
void og_fx_ctl_init(og_fx_ctl_state *s);

/* Clear a latched fault, the integral (and those kept across rests) and the saturation count
 * (operator reset), as og_ctl_reset. */
void og_fx_ctl_reset(og_fx_ctl_state *s);

/* Latch a fault from outside the control law, as og_ctl_fault: the next steps return OG_EFAULT
 * with the safe-stop output, holding the last usable measured q. code is the reason (OG_E*;
 * OG_OK is recorded as OG_EFAULT); when already faulted, the first reason and hold are kept. */
void og_fx_ctl_fault(og_fx_ctl_state *s, int code);

/* One servo step, as og_ctl_step: reference q_d (og_fx_len), qd_d (og_fx_vel) at the feedback's
 * time, feedforward qd_ff (og_fx_vel), qdd_ff (og_fx_acc) where the command acts, measured q
 * (og_fx_len, its MGD from og_fx_kin_mgd) and qd (og_fx_vel), period_us the period that ran
 * (must be p->period_us) -> out. Returns OG_OK; OG_EFAULT when the controller is (or just
 * became) faulted, out then holds the safe-stop force; s->fault_code says why (OG_EINVAL wrong
 * period, OG_EFORCE saturation budget exceeded, or the kinematic code when the measured q has
 * no MGD or J: OG_EINVAL for q_i <= 0, OG_EUNREACHABLE, OG_ESINGULAR). Safe stop: hold law
 * w = omega_h^2 (hold_q - q) - 2 omega_h qd, force = A w + Coriolis + gravity at the measured q,
 * saturated; when the measured q is unusable, the gravity force at the last usable q (at the
 * isotropic pose, J = I, if there never was one). */
int og_fx_ctl_step(const og_fx_kin_model *kin, const og_fx_dyn_model *dyn,
                   const og_fx_ctl_params *p, og_fx_ctl_state *s, const og_fx_len q_d[3],
                   const og_fx_vel qd_d[3], const og_fx_vel qd_ff[3], const og_fx_acc qdd_ff[3],
                   const og_fx_len q[3], const og_fx_vel qd[3], uint32_t period_us,
                   og_fx_ctl_output *out);

#ifdef __cplusplus
}
#endif

#endif
