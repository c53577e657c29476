/* servo.c - one servo cycle: feedback -> computed torque -> commands, with supervision. */
#include "servo.h"

#include "drive.h"
#include "dynamics.h"
#ifdef OG_REAL_FIXED
#include "fx_traj.h"
#endif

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
#ifdef OG_REAL_FIXED
    c->fx.ready = false;
#endif
    og_servo_config_prepare(m, c, NULL);
}

int og_servo_config_prepare(const og_machine *m, og_servo_config *c, const char **what)
{
    const char *bad = NULL;
#ifdef OG_REAL_FIXED
    og_servo_fx *f = &c->fx;
    bool ok = true;
    f->ready = false;
    if (og_fx_kin_model_init(m, &f->kin) != OG_OK) {
        bad = "the geometry (leg length in (L/8, 2) m)";
    } else if (og_fx_dyn_model_init(m, &f->dyn) != OG_OK) {
        bad = "the dynamic model (masses within 512 kg, forces within 32768 N)";
    } else if (og_fx_ctl_params_init(m, &c->ctl, m->servo_period_s, &f->ctl) != OG_OK) {
        bad = "the control law (gains below 2^30, force limits below 32768 N, a period of whole "
              "microseconds)";
    }
    f->following_error_max = og_fx_from_real(c->following_error_max_m, OG_FX_LEN_FRAC, &ok);
    if (bad == NULL && !ok) {
        bad = "following_error_max_m (within 4 m)";
    }
    for (int i = 0; i < 3; i++) {
        f->stop_force_max[i] = og_fx_from_real(c->stop_force_max_n[i], OG_FX_FORCE_FRAC, &ok);
    }
    if (bad == NULL && !ok) {
        bad = "the safe stop's force limit (within 32768 N)";
    }
    const og_real gain = OG_R(2.0) * c->ctl.hold_omega_rad_s * OG_R(65536.0);
    const og_real period_q32 = (og_real)f->ctl.period_us * OG_R(4294.967296);
    if (bad == NULL && (!(gain >= 0) || !(gain < OG_R(4294967295.0)))) {
        bad = "the safe stop's hold bandwidth (2 omega below 65536 1/s)";
    }
    if (bad == NULL && !(period_q32 < OG_R(4294967295.0))) {
        bad = "the servo period (below 1 s)";
    }
    if (bad == NULL) {
        f->stop_damping_gain_q16 = (uint32_t)(gain + OG_R(0.5));
        f->period_q32_s = (uint32_t)(period_q32 + OG_R(0.5));
        f->ready = true;
    }
#else
    (void)m;
    (void)c;
#endif
    if (what != NULL) {
        *what = bad;
    }
    return bad == NULL ? OG_OK : OG_EINVAL;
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
#ifndef OG_REAL_FIXED
    s->max_following_error_m = 0;
#endif
    s->stop_ready = false;
    for (int i = 0; i < 3; i++) {
        s->stop_gravity_n[i] = s->stop_damping_n_s_m[i] = 0;
        s->last_torque_permille[i] = 0;
        s->last_force_n[i] = 0;
    }
#ifdef OG_REAL_FIXED
    og_fx_ctl_init(&s->fx_ctl);
    for (int i = 0; i < 3; i++) {
        s->stop_gravity_fx[i] = s->stop_damping_fx[i] = s->last_force_fx[i] = 0;
    }
    s->max_following_error_fx = 0;
#endif
}

void og_servo_raise(og_servo_state *s, enum og_servo_fault f, int axis, og_real value, og_real t_s)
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
#ifdef OG_REAL_FIXED
    og_fx_ctl_fault(&s->fx_ctl, OG_EFAULT);
#endif
}

og_real og_servo_max_following_error_m(const og_servo_state *s)
{
#ifdef OG_REAL_FIXED
    return og_fx_to_real(s->max_following_error_fx, OG_FX_LEN_FRAC);
#else
    return s->max_following_error_m;
#endif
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
#ifdef OG_REAL_FIXED
    og_fx_ctl_reset(&s->fx_ctl);
#endif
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

#ifdef OG_REAL_FIXED
/* The safe stop's gravity and damping in fixed point, once, at the pose of the last fresh
 * feedback (the og_real ones are kept for the record). */
static void stop_prepare_fx(const og_servo_config *c, og_servo_state *s)
{
    const og_fx_vel zero[3] = {0, 0, 0};
    og_fx_len q_hold[3];
    og_fx_dyn_terms t;
    for (int i = 0; i < 3; i++) {
        q_hold[i] = og_fx_drive_inc_to_len(&c->fx.ctl.drive, s->last_position_inc[i]);
    }
    const bool ok = og_fx_dyn_terms_eval(&c->fx.kin, &c->fx.dyn, q_hold, zero, &t) == OG_OK;
    for (int i = 0; i < 3; i++) {
        /* A_ii (Q22 kg) 2 omega_h (Q16 1/s) -> N s/m in Q16. */
        const int64_t damp = ok ? ((int64_t)t.a[i][i] * c->fx.stop_damping_gain_q16) >> 22 : 0;
        s->stop_gravity_fx[i] = ok ? t.gravity[i] : 0;
        s->stop_damping_fx[i] = og_fx_sat32(damp);
        s->stop_gravity_n[i] = og_fx_to_real(s->stop_gravity_fx[i], OG_FX_FORCE_FRAC);
        s->stop_damping_n_s_m[i] = og_fx_to_real(s->stop_damping_fx[i], OG_FX_FORCE_FRAC);
    }
    s->stop_ready = true;
}

/* The safe-stop command of the cycle in fixed point (law in servo.h); qd the measured
 * velocities (og_fx_vel). */
static void safe_stop_fx(const og_servo_config *c, og_servo_state *s, const og_servo_feedback *fb,
                         const og_fx_vel qd[3], og_servo_command *cmd)
{
    if (!s->stop_ready) {
        stop_prepare_fx(c, s);
    }
    for (int i = 0; i < 3; i++) {
        const int64_t v = fb->fresh[i] ? qd[i] : 0;
        const int64_t raw = c->stop_zero[i] ? 0
                                            : (int64_t)s->stop_gravity_fx[i] -
                                                  og_fx_rshift64((int64_t)s->stop_damping_fx[i] * v,
                                                                 OG_FX_VEL_FRAC);
        const og_fx_force lim = c->fx.stop_force_max[i];
        const og_fx_force f = og_fx_clamp(og_fx_sat32(raw), lim);
        cmd->force_raw_fx[i] = og_fx_sat32(raw);
        cmd->ctl.saturated[i] = raw > lim || raw < -lim;
        cmd->force_fx[i] = f;
        cmd->error_fx[i] = 0;
        cmd->torque_permille[i] = og_fx_drive_force_to_permille(&c->fx.ctl.drive, f, NULL);
    }
}

/* The desired states d (reference) and ff (feedforward) in the servo path's formats; false when
 * a value does not fit (not finite, beyond the format). A sample that came from the fixed-point
 * trajectory (motion.c) converts exactly. */
static bool desired_fx(const og_traj_sample *d, const og_traj_sample *ff, const og_fx_sample *d_fx,
                       const og_fx_sample *ff_fx, og_fx_len q_d[3], og_fx_vel qd_d[3],
                       og_fx_vel qd_ff[3], og_fx_acc qdd_ff[3])
{
    bool ok = true;
    for (int i = 0; i < 3; i++) {
        if (d_fx != NULL) {
            q_d[i] = d_fx->q[i];
            qd_d[i] = d_fx->qd[i];
        } else {
            q_d[i] = og_fx_from_real(d->q_m[i], OG_FX_LEN_FRAC, &ok);
            qd_d[i] = og_fx_from_real(d->qd_m_s[i], OG_FX_VEL_FRAC, &ok);
        }
        if (ff_fx != NULL) {
            qd_ff[i] = ff_fx->qd[i];
            qdd_ff[i] = ff_fx->qdd[i];
        } else {
            qd_ff[i] = og_fx_from_real(ff->qd_m_s[i], OG_FX_VEL_FRAC, &ok);
            qdd_ff[i] = og_fx_from_real(ff->qdd_m_s2[i], OG_FX_ACC_FRAC, &ok);
        }
    }
    return ok;
}

uint32_t og_servo_period_us(og_real dt_s)
{
    const og_real us = dt_s * OG_R(1e6) + OG_R(0.5);
    return us >= 1 && us < OG_R(4294967295.0) ? (uint32_t)us : 0;
}
#endif

#ifdef OG_REAL_FIXED
void og_servo_command_fill_real(og_servo_command *cmd)
{
    if (cmd == NULL || cmd->real_ok) {
        return;
    }
    for (int i = 0; i < 3; i++) {
        cmd->q_m[i] = og_fx_to_real(cmd->q_fx[i], OG_FX_LEN_FRAC);
        cmd->qd_m_s[i] = og_fx_to_real(cmd->qd_fx[i], OG_FX_VEL_FRAC);
        cmd->ctl.force_n[i] = og_fx_to_real(cmd->force_fx[i], OG_FX_FORCE_FRAC);
        cmd->ctl.force_raw_n[i] = og_fx_to_real(cmd->force_raw_fx[i], OG_FX_FORCE_FRAC);
        cmd->ctl.error_m[i] = og_fx_to_real(cmd->error_fx[i], OG_FX_LEN_FRAC);
        if (cmd->ctl.pose_ok) {
            cmd->ctl.p_m[i] = og_fx_to_real(cmd->pose_fx[i], OG_FX_LEN_FRAC);
        }
    }
    cmd->real_ok = true;
}

/* The cycle's time for a fault's record (s): in the fixed build converted from its og_fx_time
 * only when a fault is raised. */
#define CYCLE_T_S (og_fx_to_real(t, OG_FX_TIME_FRAC) * OG_R(1e-6))

int og_servo_cycle(const og_machine *m, const og_servo_config *c, og_servo_state *s,
                   const og_traj_sample *d, const og_traj_sample *ff, const og_servo_feedback *fb,
                   og_real t_s, og_real dt_s, og_servo_command *cmd)
{
    og_fx_time t = 0;
    (void)og_fx_traj_time_from_s(t_s, &t); /* beyond 1.4e8 s: 0, the record's time only */
    const int rc =
        og_servo_cycle_fx(m, c, s, d, ff, NULL, NULL, fb, t, og_servo_period_us(dt_s), cmd);
    og_servo_command_fill_real(cmd);
    return rc;
}

int og_servo_cycle_fx(const og_machine *m, const og_servo_config *c, og_servo_state *s,
                      const og_traj_sample *d, const og_traj_sample *ff, const og_fx_sample *d_fx,
                      const og_fx_sample *ff_fx, const og_servo_feedback *fb, og_fx_time t,
                      uint32_t period_us, og_servo_command *cmd)
#else
int og_servo_cycle(const og_machine *m, const og_servo_config *c, og_servo_state *s,
                   const og_traj_sample *d, const og_traj_sample *ff, const og_servo_feedback *fb,
                   og_real t_s, og_real dt_s, og_servo_command *cmd)
#define CYCLE_T_S t_s
#endif
{
    s->cycles++;
    if (ff == NULL) {
        ff = d;
#ifdef OG_REAL_FIXED
        ff_fx = d_fx;
#endif
    }
    cmd->ctl.pose_ok = false; /* set when the law computes the measured pose */
#ifdef OG_REAL_FIXED
    cmd->real_ok = false;
    /* The fixed-point path: measured and desired states in Q formats (fx.h). */
    og_fx_len fq[3], q_d[3];
    og_fx_vel fqd[3], qd_d[3], qd_ff[3];
    og_fx_acc qdd_ff[3];
    const bool fx_ready = c->fx.ready;
    if (!fx_ready) {
        og_servo_raise(s, OG_SERVO_CONTROL, -1, (og_real)OG_EINVAL, CYCLE_T_S);
    }
#endif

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
                og_servo_raise(s, OG_SERVO_TPDO_MISSING, i, (og_real)s->tpdo_missing[i], CYCLE_T_S);
            }
        }
#ifdef OG_REAL_FIXED
        fq[i] = og_fx_drive_inc_to_len(&c->fx.ctl.drive, s->last_position_inc[i]);
        fqd[i] = og_fx_drive_inc_s_to_vel(&c->fx.ctl.drive, s->last_velocity_inc_s[i]);
        if (!fb->fresh[i]) {
            /* Dead reckoning: qd (Q26) T (Q0.32 s) is Q29 per period, times the periods. */
            const int64_t per = og_fx_rshift64((int64_t)fqd[i] * c->fx.period_q32_s, 29);
            fq[i] = og_fx_sat32((int64_t)fq[i] + per * (int64_t)s->tpdo_missing[i]);
        }
        cmd->q_fx[i] = fq[i];
        cmd->qd_fx[i] = fqd[i];
#else
        cmd->q_m[i] = og_drive_inc_to_m(m, s->last_position_inc[i]);
        cmd->qd_m_s[i] = og_drive_inc_s_to_m_s(m, s->last_velocity_inc_s[i]);
        /* Missing feedback: dead-reckon from the last velocity rather than use a stale position
         * (1.2 m/s for one 1 ms period is 1.2 mm). */
        if (!fb->fresh[i]) {
            cmd->q_m[i] += cmd->qd_m_s[i] * (og_real)s->tpdo_missing[i] * dt_s;
        }
#endif
    }

#ifdef OG_REAL_FIXED
    if (!desired_fx(d, ff, d_fx, ff_fx, q_d, qd_d, qd_ff, qdd_ff)) {
        og_servo_raise(s, OG_SERVO_CONTROL, -1, (og_real)OG_EINVAL, CYCLE_T_S);
    }
#endif

    /* Following error, before the law so that a runaway cannot push on. */
    if (!s->faulted) {
        for (int i = 0; i < 3; i++) {
#ifdef OG_REAL_FIXED
            /* In og_real only for the fault's record. */
            const int64_t ed = (int64_t)q_d[i] - fq[i];
            const int64_t ea = ed < 0 ? -ed : ed;
            if (ea > s->max_following_error_fx) {
                s->max_following_error_fx = ea;
            }
            if (ea > c->fx.following_error_max) {
                og_servo_raise(s, OG_SERVO_FOLLOWING_ERROR, i, og_fx_to_real(ea, OG_FX_LEN_FRAC),
                               CYCLE_T_S);
                break;
            }
#else
            og_real e = og_fabs(d->q_m[i] - cmd->q_m[i]);
            if (e > s->max_following_error_m) {
                s->max_following_error_m = e;
            }
            if (e > c->following_error_max_m) {
                og_servo_raise(s, OG_SERVO_FOLLOWING_ERROR, i, e, CYCLE_T_S);
                break;
            }
#endif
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
#ifdef OG_REAL_FIXED
        og_fx_ctl_output fo;
        const int rc = og_fx_ctl_step(&c->fx.kin, &c->fx.dyn, &c->fx.ctl, &s->fx_ctl, q_d, qd_d,
                                      qd_ff, qdd_ff, fq, fqd, period_us, &fo);
        for (int i = 0; i < 3; i++) {
            cmd->force_fx[i] = fo.force[i];
            cmd->force_raw_fx[i] = fo.force_raw[i];
            cmd->error_fx[i] = fo.error[i];
            cmd->ctl.saturated[i] = fo.saturated[i];
            cmd->torque_permille[i] = fo.torque_permille[i];
            cmd->pose_fx[i] = fo.pose[i];
        }
        cmd->ctl.pose_ok = fo.pose_ok;
        const int fault_code = s->fx_ctl.fault_code;
#else
        int rc = og_ctl_step(m, &c->ctl, &s->ctl, d->q_m, d->qd_m_s, ff->qd_m_s, ff->qdd_m_s2,
                             cmd->q_m, cmd->qd_m_s, dt_s, &cmd->ctl);
        for (int i = 0; i < 3; i++) {
            cmd->torque_permille[i] = og_drive_force_to_permille(m, cmd->ctl.force_n[i], NULL);
        }
        const int fault_code = s->ctl.fault_code;
#endif
        if (rc != OG_OK && !s->faulted) {
            og_servo_raise(s, fault_code == OG_EFORCE ? OG_SERVO_FORCE : OG_SERVO_CONTROL, -1,
                           (og_real)fault_code, CYCLE_T_S);
        }
    } else if (!s->faulted) {
        for (int i = 0; i < 3; i++) {
            cmd->torque_permille[i] = s->last_torque_permille[i];
#ifdef OG_REAL_FIXED
            cmd->force_fx[i] = cmd->force_raw_fx[i] = s->last_force_fx[i];
#else
            cmd->ctl.force_n[i] = cmd->ctl.force_raw_n[i] = s->last_force_n[i];
#endif
        }
    }
    if (s->faulted) {
#ifdef OG_REAL_FIXED
        if (fx_ready) {
            safe_stop_fx(c, s, fb, fqd, cmd);
        } else {
            /* Not prepared: the og_real safe stop on the og_real feedback, cmd in og_real. */
            for (int i = 0; i < 3; i++) {
                cmd->q_m[i] = og_drive_inc_to_m(m, s->last_position_inc[i]);
                cmd->qd_m_s[i] = og_drive_inc_s_to_m_s(m, s->last_velocity_inc_s[i]);
            }
            safe_stop(m, c, s, fb, cmd);
            cmd->real_ok = true;
        }
#else
        safe_stop(m, c, s, fb, cmd);
#endif
    }
    for (int i = 0; i < 3; i++) {
        s->last_torque_permille[i] = cmd->torque_permille[i];
#ifdef OG_REAL_FIXED
        if (!cmd->real_ok) {
            s->last_force_fx[i] = cmd->force_fx[i];
        }
#else
        s->last_force_n[i] = cmd->ctl.force_n[i];
#endif
    }
    cmd->quick_stop = s->faulted;
    return s->faulted ? OG_EFAULT : OG_OK;
}

#undef CYCLE_T_S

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
