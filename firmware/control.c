/* control.c - joint-space computed torque with PID, saturation, anti-windup and the latched
 * safe stop (thesis eq. 5.8-5.11, control.h). */
#include "control.h"

#include "kinematics.h"

void og_ctl_params_from_omega(const og_machine *m, og_real omega_rad_s, og_real sat_budget_s,
                              og_ctl_params *p)
{
    const og_real limit = og_machine_force_limit_n(m);

    /* Triple pole at -omega: (s + omega)^3 = s^3 + 3 omega s^2 + 3 omega^2 s + omega^3. */
    p->kv_s = OG_R(3.0) * omega_rad_s;
    p->kp_s2 = OG_R(3.0) * omega_rad_s * omega_rad_s;
    p->ki_s3 = omega_rad_s * omega_rad_s * omega_rad_s;
    for (int i = 0; i < 3; i++) {
        p->force_limit_n[i] = limit;
    }
    p->sat_budget_s = sat_budget_s;
    p->hold_omega_rad_s = OG_R(0.5) * omega_rad_s;
    p->restore_integral = true;
}

/* Forget the integrals kept across rests. */
static void rest_memory_clear(og_ctl_state *s)
{
    for (int i = 0; i < 3; i++) {
        s->moving[i] = false;
        s->have_motion_end[i] = false;
        s->motion_end_integral_m_s[i] = 0;
    }
}

void og_ctl_init(og_ctl_state *s)
{
    for (int i = 0; i < 3; i++) {
        s->integral_m_s[i] = 0;
        s->hold_q_m[i] = 0;
        s->last_q_m[i] = 0;
    }
    s->sat_time_s = 0;
    s->faulted = false;
    s->fault_code = OG_OK;
    s->have_last_q = false;
    s->restores = 0;
    s->steps = 0;
    rest_memory_clear(s);
}

void og_ctl_reset(og_ctl_state *s)
{
    for (int i = 0; i < 3; i++) {
        s->integral_m_s[i] = 0;
    }
    s->sat_time_s = 0;
    s->faulted = false;
    s->fault_code = OG_OK;
    rest_memory_clear(s);
}

void og_ctl_fault(og_ctl_state *s, int code)
{
    /* The first reason stays: a fault while faulted changes neither the code nor the hold. */
    if (s->faulted) {
        return;
    }
    s->faulted = true;
    s->fault_code = (code == OG_OK) ? OG_EFAULT : code;
    for (int i = 0; i < 3; i++) {
        s->hold_q_m[i] = s->have_last_q ? s->last_q_m[i] : (og_real)NAN;
    }
}

/* Clamp raw to the per-axis limits and fill the force fields of out. */
static void saturate(const og_ctl_params *p, const og_real raw[3], og_ctl_output *out)
{
    for (int i = 0; i < 3; i++) {
        const og_real lim = p->force_limit_n[i];
        out->force_raw_n[i] = raw[i];
        out->saturated[i] = og_fabs(raw[i]) > lim;
        if (raw[i] > lim) {
            out->force_n[i] = lim;
        } else if (raw[i] < -lim) {
            out->force_n[i] = -lim;
        } else {
            out->force_n[i] = raw[i];
        }
    }
}

/* Gravity force at the last good position, or at the isotropic pose when none was ever
 * measured; zero only if even that fails (it cannot with a valid machine). */
static void gravity_fallback(const og_machine *m, const og_ctl_state *s, og_real g_n[3])
{
    const og_real zero[3] = {0, 0, 0};
    og_real q[3];
    og_dyn_terms t;

    for (int i = 0; i < 3; i++) {
        q[i] = s->have_last_q ? s->last_q_m[i] : m->leg_length_m;
    }
    if (og_dyn_terms_eval(m, q, zero, &t) == OG_OK && og_all_finite(t.gravity_n, 3)) {
        for (int i = 0; i < 3; i++) {
            g_n[i] = t.gravity_n[i];
        }
        return;
    }
    for (int i = 0; i < 3; i++) {
        g_n[i] = 0;
    }
}

/* Safe-stop output of the latched fault. q_ok says q_m is finite, p_m = MGD(q_m) and J exists.
 * Hold law w = omega_h^2 (hold - q) - 2 omega_h qd, force = A w + Coriolis + gravity (qd taken
 * as zero when it is not finite); without a usable q, the gravity force at the last good q. */
static int safe_stop(const og_machine *m, const og_ctl_params *p, og_ctl_state *s,
                     const og_real q_m[3], const og_real p_m[3], bool q_ok,
                     const og_real qd_m_s[3], og_ctl_output *out)
{
    const og_real wh = p->hold_omega_rad_s;
    og_real raw[3] = {0, 0, 0}, v[3], w[3];
    og_dyn_terms t;

    if (q_ok && !og_all_finite(s->hold_q_m, 3)) {
        for (int i = 0; i < 3; i++) {
            s->hold_q_m[i] = q_m[i];
        }
    }
    for (int i = 0; i < 3; i++) {
        v[i] = og_all_finite(qd_m_s, 3) ? qd_m_s[i] : OG_R(0.0);
    }
    if (q_ok && og_dyn_terms_eval_at(m, q_m, p_m, v, &t) == OG_OK) {
        for (int i = 0; i < 3; i++) {
            out->error_m[i] = s->hold_q_m[i] - q_m[i];
            w[i] = wh * wh * out->error_m[i] - OG_R(2.0) * wh * v[i];
        }
        for (int r = 0; r < 3; r++) {
            raw[r] = t.a[r][0] * w[0] + t.a[r][1] * w[1] + t.a[r][2] * w[2] + t.coriolis_n[r] +
                     t.gravity_n[r];
        }
    } else {
        q_ok = false;
    }
    if (!q_ok || !og_all_finite(raw, 3)) {
        gravity_fallback(m, s, raw);
        for (int i = 0; i < 3; i++) {
            out->error_m[i] = 0;
        }
    }
    saturate(p, raw, out);
    return OG_EFAULT;
}

/* Computed-torque force for the integral integ: A w + Coriolis + gravity + friction. */
static void law(const og_ctl_params *p, const og_dyn_terms *t, const og_real fric_n[3],
                const og_real e[3], const og_real ed[3], const og_real qdd_d[3],
                const og_real integ[3], og_real raw[3])
{
    og_real w[3];

    for (int i = 0; i < 3; i++) {
        w[i] = qdd_d[i] + p->kp_s2 * e[i] + p->kv_s * ed[i] + p->ki_s3 * integ[i];
    }
    for (int r = 0; r < 3; r++) {
        raw[r] = t->a[r][0] * w[0] + t->a[r][1] * w[1] + t->a[r][2] * w[2] + t->coriolis_n[r] +
                 t->gravity_n[r] + fric_n[r];
    }
}

int og_ctl_step(const og_machine *m, const og_ctl_params *p, og_ctl_state *s,
                const og_real q_d_m[3], const og_real qd_d_m_s[3], const og_real qd_ff_m_s[3],
                const og_real qdd_ff_m_s2[3], const og_real q_m[3], const og_real qd_m_s[3],
                og_real dt_s, og_ctl_output *out)
{
    og_real p_m[3], e[3], ed[3], integ[3], fric[3], raw[3];
    og_dyn_terms t;
    int err = OG_EINVAL;

    s->steps++;

    /* Remember the measured position when it is usable (finite, MGD and J exist): the safe
     * stop holds it. */
    og_real jac[3][3];
    bool q_ok = og_all_finite(q_m, 3) && (err = og_kin_mgd(m, q_m, p_m)) == OG_OK &&
                (err = og_kin_jac(m, p_m, q_m, jac)) == OG_OK;
    out->pose_ok = q_ok;
    for (int i = 0; i < 3; i++) {
        out->p_m[i] = q_ok ? p_m[i] : 0;
    }
    if (q_ok) {
        for (int i = 0; i < 3; i++) {
            s->last_q_m[i] = q_m[i];
        }
        s->have_last_q = true;
    }
    if (s->faulted) {
        return safe_stop(m, p, s, q_m, p_m, q_ok, qd_m_s, out);
    }

    /* Inputs: anything non-finite or a non-positive period is OG_EINVAL; then the MGD's code. */
    if (!og_all_finite(q_d_m, 3) || !og_all_finite(qd_d_m_s, 3) ||
        !og_all_finite(qd_ff_m_s, 3) || !og_all_finite(qdd_ff_m_s2, 3) || !og_all_finite(q_m, 3) || !og_all_finite(qd_m_s, 3) ||
        !isfinite(dt_s) || !(dt_s > 0)) {
        og_ctl_fault(s, OG_EINVAL);
        return safe_stop(m, p, s, q_m, p_m, q_ok, qd_m_s, out);
    }
    if (!q_ok || (err = og_dyn_terms_eval_at(m, q_m, p_m, qd_m_s, &t)) != OG_OK) {
        og_ctl_fault(s, err);
        return safe_stop(m, p, s, q_m, p_m, false, qd_m_s, out);
    }

    /* Across a rest: an axis whose desired motion starts again takes back the integral its
     * previous motion ended with (the one wound up against static friction meanwhile is
     * dropped). */
    bool moving[3];
    for (int i = 0; i < 3; i++) {
        moving[i] = qd_d_m_s[i] != 0 || qd_ff_m_s[i] != 0 || qdd_ff_m_s2[i] != 0;
        if (p->restore_integral && moving[i] && !s->moving[i] && s->have_motion_end[i]) {
            s->integral_m_s[i] = s->motion_end_integral_m_s[i];
            s->restores++;
        }
    }

    /* PID with rectangular integration of this step's error; Coulomb on the feedforward
     * velocity. */
    for (int i = 0; i < 3; i++) {
        e[i] = q_d_m[i] - q_m[i];
        ed[i] = qd_d_m_s[i] - qd_m_s[i];
        integ[i] = s->integral_m_s[i] + e[i] * dt_s;
    }
    og_dyn_friction(m, qd_m_s, qd_ff_m_s, fric);
    law(p, &t, fric, e, ed, qdd_ff_m_s2, integ, raw);

    /* Conditional integration: an axis saturated with its error pushing further into the limit
     * keeps its previous integral; the force is then recomputed with the integral kept. */
    bool frozen = false;
    for (int i = 0; i < 3; i++) {
        const og_real lim = p->force_limit_n[i];
        if ((raw[i] > lim && e[i] > 0) || (raw[i] < -lim && e[i] < 0)) {
            integ[i] = s->integral_m_s[i];
            frozen = true;
        }
    }
    if (frozen) {
        law(p, &t, fric, e, ed, qdd_ff_m_s2, integ, raw);
    }
    if (!og_all_finite(raw, 3)) {
        og_ctl_fault(s, OG_ESINGULAR);
        return safe_stop(m, p, s, q_m, p_m, q_ok, qd_m_s, out);
    }
    for (int i = 0; i < 3; i++) {
        s->integral_m_s[i] = integ[i];
        out->error_m[i] = e[i];
        if (s->moving[i] && !moving[i]) {
            s->motion_end_integral_m_s[i] = integ[i];
            s->have_motion_end[i] = true;
        }
        s->moving[i] = moving[i];
    }
    saturate(p, raw, out);

    /* Saturation budget: continuous saturation of any axis. */
    if (out->saturated[0] || out->saturated[1] || out->saturated[2]) {
        s->sat_time_s += dt_s;
    } else {
        s->sat_time_s = 0;
    }
    if (p->sat_budget_s > 0 && s->sat_time_s > p->sat_budget_s) {
        og_ctl_fault(s, OG_EFORCE);
        return safe_stop(m, p, s, q_m, p_m, q_ok, qd_m_s, out);
    }
    return OG_OK;
}
