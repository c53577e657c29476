/* servo.c - one servo cycle: feedback -> computed torque -> commands, with supervision. */
#include "servo.h"

#include "drive.h"
#include "dynamics.h"

#include <stddef.h>

void og_servo_config_defaults(const og_machine *m, og_real omega_rad_s, og_real sat_budget_s,
                              og_servo_config *c)
{
    og_ctl_params_from_omega(m, omega_rad_s, sat_budget_s, &c->ctl);
    c->feedforward_lead_periods = OG_R(1.5);
    c->following_error_max_m = OG_R(1e-3);
    c->tpdo_missing_max = 3;
    for (int i = 0; i < 3; i++) {
        c->stop_force_max_n[i] = m->rated_force_n * OG_R(0.4);
        c->stop_zero[i] = false;
    }
}

void og_servo_init(og_servo_state *s)
{
    og_ctl_init(&s->ctl);
    for (int i = 0; i < 3; i++) {
        s->tpdo_missing[i] = 0;
        s->have_feedback[i] = false;
        s->last_position_inc[i] = 0;
        s->last_velocity_inc_s[i] = 0;
    }
    s->tpdo_lost = 0;
    s->faulted = false;
    s->fault = OG_SERVO_OK;
    s->fault_axis = -1;
    s->fault_time_s = 0;
    s->fault_value = 0;
    s->cycles = 0;
    s->max_following_error_m = 0;
    s->stop_ready = false;
    for (int i = 0; i < 3; i++) {
        s->stop_gravity_n[i] = s->stop_damping_n_s_m[i] = 0;
        s->last_torque_permille[i] = 0;
        s->last_force_n[i] = 0;
    }
}

void og_servo_raise(og_servo_state *s, enum og_servo_fault f, int axis, og_real value,
                    og_real t_s)
{
    if (s->faulted || f == OG_SERVO_OK) {
        return;
    }
    s->faulted = true;
    s->fault = f;
    s->fault_axis = axis;
    s->fault_value = value;
    s->fault_time_s = t_s;
    og_ctl_fault(&s->ctl, OG_EFAULT);
}

void og_servo_reset(og_servo_state *s)
{
    s->faulted = false;
    s->fault = OG_SERVO_OK;
    s->fault_axis = -1;
    s->fault_value = 0;
    for (int i = 0; i < 3; i++) {
        s->tpdo_missing[i] = 0;
    }
    s->stop_ready = false;
    og_ctl_reset(&s->ctl);
}

/* The safe stop's gravity and damping, once, at the pose of the last fresh feedback. */
static void stop_prepare(const og_machine *m, const og_servo_config *c, og_servo_state *s)
{
    og_real q_hold[3];
    const og_real zero[3] = {0, 0, 0};
    for (int i = 0; i < 3; i++) {
        q_hold[i] = og_drive_inc_to_m(m, s->last_position_inc[i]);
    }
    og_dyn_terms t;
    const bool ok = og_dyn_terms_eval(m, q_hold, zero, &t) == OG_OK;
    const og_real two_omega_h = OG_R(2) * c->ctl.hold_omega_rad_s;
    for (int i = 0; i < 3; i++) {
        s->stop_gravity_n[i] = ok ? t.gravity_n[i] : 0;
        s->stop_damping_n_s_m[i] = ok ? two_omega_h * t.a[i][i] : 0;
    }
    s->stop_ready = true;
}

/* The safe-stop command of the cycle (law in servo.h). */
static void safe_stop(const og_machine *m, const og_servo_config *c, og_servo_state *s,
                      const og_servo_feedback *fb, og_servo_command *cmd)
{
    if (!s->stop_ready) {
        stop_prepare(m, c, s);
    }
    for (int i = 0; i < 3; i++) {
        const og_real v = fb->fresh[i] ? cmd->qd_m_s[i] : 0;
        og_real f = c->stop_zero[i] ? 0 : s->stop_gravity_n[i] - s->stop_damping_n_s_m[i] * v;
        const og_real lim = c->stop_force_max_n[i];
        cmd->ctl.force_raw_n[i] = f;
        cmd->ctl.saturated[i] = f > lim || f < -lim;
        f = f > lim ? lim : (f < -lim ? -lim : f);
        if (!(f == f)) {
            f = 0; /* NaN from a non-finite velocity */
        }
        cmd->ctl.force_n[i] = f;
        cmd->ctl.error_m[i] = 0;
        cmd->torque_permille[i] = og_drive_force_to_permille(m, f, NULL);
    }
}

int og_servo_cycle(const og_machine *m, const og_servo_config *c, og_servo_state *s,
                   const og_traj_sample *d, const og_traj_sample *ff,
                   const og_servo_feedback *fb, og_real t_s, og_real dt_s,
                   og_servo_command *cmd)
{
    s->cycles++;
    if (ff == NULL) {
        ff = d;
    }

    /* Feedback: a missing TPDO reuses the last values and counts toward the fault. */
    for (int i = 0; i < 3; i++) {
        if (fb->fresh[i]) {
            s->last_position_inc[i] = fb->position_inc[i];
            s->last_velocity_inc_s[i] = fb->velocity_inc_s[i];
            s->have_feedback[i] = true;
            s->tpdo_missing[i] = 0;
        } else {
            s->tpdo_missing[i]++;
            s->tpdo_lost++;
            if (s->tpdo_missing[i] >= c->tpdo_missing_max || !s->have_feedback[i]) {
                og_servo_raise(s, OG_SERVO_TPDO_MISSING, i, (og_real)s->tpdo_missing[i], t_s);
            }
        }
        cmd->q_m[i] = og_drive_inc_to_m(m, s->last_position_inc[i]);
        cmd->qd_m_s[i] = og_drive_inc_s_to_m_s(m, s->last_velocity_inc_s[i]);
        /* Missing feedback: dead-reckon from the last velocity rather than use a stale position
         * (1.2 m/s for one 1 ms period is 1.2 mm). */
        if (!fb->fresh[i]) {
            cmd->q_m[i] += cmd->qd_m_s[i] * (og_real)s->tpdo_missing[i] * dt_s;
        }
    }

    /* Following error, before the law so that a runaway cannot push on. */
    if (!s->faulted) {
        for (int i = 0; i < 3; i++) {
            og_real e = og_fabs(d->q_m[i] - cmd->q_m[i]);
            if (e > s->max_following_error_m) {
                s->max_following_error_m = e;
            }
            if (e > c->following_error_max_m) {
                og_servo_raise(s, OG_SERVO_FOLLOWING_ERROR, i, e, t_s);
                break;
            }
        }
    }

    /* The law while every feedback is fresh; the last command held for the first
     * OG_SERVO_HOLD_MISSING cycles a feedback is missing (a late TPDO: no jump on a stale or
     * extrapolated position). A supervision looser than that (tpdo_missing_max larger, for a
     * stalling test host) runs the law on the extrapolated position after them. */
    unsigned missing = 0;
    for (int i = 0; i < 3; i++) {
        missing = s->tpdo_missing[i] > missing ? s->tpdo_missing[i] : missing;
    }
    const bool fresh = missing == 0 || missing > OG_SERVO_HOLD_MISSING;
    if (!s->faulted && fresh) {
        int rc = og_ctl_step(m, &c->ctl, &s->ctl, d->q_m, d->qd_m_s, ff->qd_m_s, ff->qdd_m_s2,
                             cmd->q_m, cmd->qd_m_s, dt_s, &cmd->ctl);
        if (rc != OG_OK && !s->faulted) {
            og_servo_raise(s, s->ctl.fault_code == OG_EFORCE ? OG_SERVO_FORCE : OG_SERVO_CONTROL,
                           -1, (og_real)s->ctl.fault_code, t_s);
        }
        for (int i = 0; i < 3; i++) {
            cmd->torque_permille[i] = og_drive_force_to_permille(m, cmd->ctl.force_n[i], NULL);
        }
    } else if (!s->faulted) {
        for (int i = 0; i < 3; i++) {
            cmd->torque_permille[i] = s->last_torque_permille[i];
            cmd->ctl.force_n[i] = cmd->ctl.force_raw_n[i] = s->last_force_n[i];
        }
    }
    if (s->faulted) {
        safe_stop(m, c, s, fb, cmd);
    }
    for (int i = 0; i < 3; i++) {
        s->last_torque_permille[i] = cmd->torque_permille[i];
        s->last_force_n[i] = cmd->ctl.force_n[i];
    }
    cmd->quick_stop = s->faulted;
    return s->faulted ? OG_EFAULT : OG_OK;
}

const char *og_servo_fault_name(enum og_servo_fault f)
{
    switch (f) {
    case OG_SERVO_OK:
        return "none";
    case OG_SERVO_HEARTBEAT_LOST:
        return "drive heartbeat lost";
    case OG_SERVO_TPDO_MISSING:
        return "drive feedback (TPDO) missing";
    case OG_SERVO_EMCY:
        return "drive emergency";
    case OG_SERVO_STATUSWORD:
        return "drive left Operation enabled";
    case OG_SERVO_FOLLOWING_ERROR:
        return "following error over limit";
    case OG_SERVO_FORCE:
        return "force saturated beyond its budget";
    case OG_SERVO_CONTROL:
        return "control law refused its input";
    case OG_SERVO_OVERRUN:
        return "servo overrun";
    case OG_SERVO_BUS:
        return "CAN bus-off or error-passive";
    case OG_SERVO_STOP_REQUEST:
        return "stop requested";
    default:
        return "unknown fault";
    }
}
