/* fx_ctl.c - joint-space computed torque with PID, saturation, anti-windup and the latched safe
 * stop in Q formats, the integer mirror of control.c (fx_ctl.h). */
#include "fx_ctl.h"

#include <stddef.h>

/* Bound of the wide products and of w: sums of a few of them stay far inside int64_t. */
#define WIDE_MAX ((int64_t)1 << 59)
/* Bound of the integral sums (og_fx_len periods): 2^33 m periods, never reached in practice. */
#define INTEGRAL_MAX ((int64_t)1 << 62)

/* Host side: g in Q(f), the finest f in 0..40 with |g| 2^f < 2^30; x_frac is the format of what
 * it multiplies. */
static bool gain_init(og_real g, int x_frac, og_fx_ctl_gain *out)
{
    const og_real lim = OG_R(1073741824.0);
    bool ok = true;
    int f = 40;

    if (!(g == g) || !(og_fabs(g) < lim)) {
        return false;
    }
    while (f > 0 && !(og_fabs(g) * (og_real)((int64_t)1 << f) < lim)) {
        f--;
    }
    out->raw = og_fx_from_real(g, f, &ok);
    out->shift = f + x_frac - OG_FX_ACC_FRAC;
    return ok;
}

int og_fx_ctl_params_init(const og_machine *m, const og_ctl_params *p, og_real period_s,
                          og_fx_ctl_params *fp)
{
    const og_real wh = p->hold_omega_rad_s;
    bool ok = true;

    if (!(period_s > 0) || !(period_s < OG_R(4294.0))) {
        return OG_EINVAL;
    }
    const og_real us = period_s * OG_R(1e6) + OG_R(0.5);
    fp->period_us = (uint32_t)us;
    if (fp->period_us == 0) {
        return OG_EINVAL;
    }
    ok = gain_init(p->kp_s2, OG_FX_LEN_FRAC, &fp->kp) && ok;
    ok = gain_init(p->kv_s, OG_FX_VEL_FRAC, &fp->kv) && ok;
    /* K_i T with T the whole microseconds the step runs at (exact for whole gains). */
    const og_real t_us = (og_real)fp->period_us;
    ok = gain_init(p->ki_s3 * t_us / OG_R(1e6), OG_FX_LEN_FRAC, &fp->ki) && ok;
    ok = gain_init(wh * wh, OG_FX_LEN_FRAC, &fp->hold_kp) && ok;
    ok = gain_init(OG_R(2.0) * wh, OG_FX_VEL_FRAC, &fp->hold_kv) && ok;
    for (int i = 0; i < 3; i++) {
        const og_real lim = p->force_limit_n[i];
        if (!(lim >= 0) || !(lim < OG_R(32767.0))) {
            ok = false;
        }
        fp->force_limit[i] = og_fx_from_real(lim, OG_FX_FORCE_FRAC, &ok);
    }
    /* Budget in whole periods: the fault latches once more than n periods in a row saturated
     * (a budget within 1e-4 period of a multiple counts as that multiple). */
    fp->sat_budget_periods = OG_FX_CTL_NO_BUDGET;
    if (p->sat_budget_s > 0) {
        const og_real n = p->sat_budget_s * OG_R(1e6) / t_us + OG_R(1e-4);
        fp->sat_budget_periods = n < OG_R(4294967040.0) ? (uint32_t)n : OG_FX_CTL_NO_BUDGET - 1u;
    } else if (!(p->sat_budget_s == p->sat_budget_s)) {
        ok = false;
    }
    fp->restore_integral = p->restore_integral;
    if (og_fx_drive_init(m, &fp->drive) != OG_OK) {
        ok = false;
    }
    return ok ? OG_OK : OG_EINVAL;
}

/* Forget the integrals kept across rests. */
static void rest_memory_clear(og_fx_ctl_state *s)
{
    for (int i = 0; i < 3; i++) {
        s->moving[i] = false;
        s->have_motion_end[i] = false;
        s->motion_end_integral[i] = 0;
    }
}

void og_fx_ctl_init(og_fx_ctl_state *s)
{
    for (int i = 0; i < 3; i++) {
        s->integral[i] = 0;
        s->hold_q[i] = 0;
        s->last_q[i] = 0;
        s->last_gravity[i] = 0;
        s->last_pose[i] = 0;
        for (int c = 0; c < 3; c++) {
            s->last_j[i][c] = 0;
        }
    }
    s->sat_periods = 0;
    s->faulted = false;
    s->fault_code = OG_OK;
    s->have_hold = false;
    s->have_last_q = false;
    s->restores = 0;
    s->steps = 0;
    rest_memory_clear(s);
}

void og_fx_ctl_reset(og_fx_ctl_state *s)
{
    for (int i = 0; i < 3; i++) {
        s->integral[i] = 0;
    }
    s->sat_periods = 0;
    s->faulted = false;
    s->fault_code = OG_OK;
    rest_memory_clear(s);
}

void og_fx_ctl_fault(og_fx_ctl_state *s, int code)
{
    /* The first reason stays: a fault while faulted changes neither the code nor the hold. */
    if (s->faulted) {
        return;
    }
    s->faulted = true;
    s->fault_code = (code == OG_OK) ? OG_EFAULT : code;
    s->have_hold = s->have_last_q;
    for (int i = 0; i < 3; i++) {
        s->hold_q[i] = s->last_q[i];
    }
}

/* mul_wide's a beyond int32_t: the 96-bit product on the magnitudes. */
static int64_t mul_wide_beyond(int64_t a, int32_t b, int shift)
{
    const bool neg = (a < 0) != (b < 0);
    const uint64_t ua = a < 0 ? (uint64_t)0 - (uint64_t)a : (uint64_t)a;
    const uint32_t ub = b < 0 ? (uint32_t)0 - (uint32_t)b : (uint32_t)b;
    uint64_t y = og_fx_drive_mulshift(ua, ub, shift);
    if (y > (uint64_t)WIDE_MAX) {
        y = (uint64_t)WIDE_MAX;
    }
    return neg ? -(int64_t)y : (int64_t)y;
}

/* round(a b / 2^shift) (shift 3..62) bounded by +-WIDE_MAX: one 32 x 32 multiplication while a
 * fits int32_t (inline: the law's 18 products, 9 of them by a constant shift, every period),
 * the 96-bit product beyond. */
static inline int64_t mul_wide(int64_t a, int32_t b, int shift)
{
    if (a >= INT32_MIN && a <= INT32_MAX) {
        return og_fx_rshift64((int64_t)(int32_t)a * b, shift);
    }
    return mul_wide_beyond(a, b, shift);
}

/* g x in Q20 (og_fx_acc), bounded by +-WIDE_MAX. */
static int64_t gain_mul(const og_fx_ctl_gain *g, int64_t x)
{
    return mul_wide(x, g->raw, g->shift);
}

/* raw = A w + bias (w in Q20, bias and raw in Q16, int64_t). */
static void force_of(const og_fx_dyn_terms *t, const int64_t w[3], const int64_t bias[3],
                     int64_t raw[3])
{
    for (int r = 0; r < 3; r++) {
        raw[r] = bias[r] + mul_wide(w[0], t->a[r][0], 26) + mul_wide(w[1], t->a[r][1], 26) +
                 mul_wide(w[2], t->a[r][2], 26);
    }
}

/* Clamp raw to the per-axis limits and fill the force and torque fields of out. */
static void saturate(const og_fx_ctl_params *p, const int64_t raw[3], og_fx_ctl_output *out)
{
    for (int i = 0; i < 3; i++) {
        const og_fx_force lim = p->force_limit[i];
        out->force_raw[i] = og_fx_sat32(raw[i]);
        out->saturated[i] = raw[i] > lim || raw[i] < -lim;
        out->force[i] = og_fx_clamp(out->force_raw[i], lim);
        out->torque_permille[i] =
            og_fx_drive_force_to_permille(&p->drive, out->force[i], &out->torque_saturated[i]);
    }
}

/* Safe-stop output of the latched fault. q_ok says q has an MGD and J (a hold not yet set is
 * then q), t is the terms at q (with the measured qd), NULL when q is unusable. Hold law w =
 * omega_h^2 (hold - q) - 2 omega_h qd, force = A w + Coriolis + gravity; without a usable q, the
 * gravity force at the last good q (at the isotropic pose, J = I, when there never was one). */
static int safe_stop(const og_fx_dyn_model *dyn, const og_fx_ctl_params *p, og_fx_ctl_state *s,
                     const og_fx_len q[3], bool q_ok, const og_fx_dyn_terms *t,
                     const og_fx_vel qd[3], og_fx_ctl_output *out)
{
    int64_t raw[3], w[3], bias[3];

    if (q_ok && !s->have_hold) {
        for (int i = 0; i < 3; i++) {
            s->hold_q[i] = q[i];
        }
        s->have_hold = true;
    }
    if (q_ok && t != NULL) {
        for (int i = 0; i < 3; i++) {
            const int64_t e = (int64_t)s->hold_q[i] - q[i];
            out->error[i] = og_fx_sat32(e);
            w[i] = gain_mul(&p->hold_kp, e) - gain_mul(&p->hold_kv, qd[i]);
            bias[i] = (int64_t)t->coriolis[i] + t->gravity[i];
        }
        force_of(t, w, bias, raw);
    } else {
        og_fx_force g[3];
        if (s->have_last_q) {
            for (int i = 0; i < 3; i++) {
                g[i] = s->last_gravity[i];
            }
        } else {
            const og_fx_ratio eye[3][3] = {{OG_FX_ONE(OG_FX_RATIO_FRAC), 0, 0},
                                           {0, OG_FX_ONE(OG_FX_RATIO_FRAC), 0},
                                           {0, 0, OG_FX_ONE(OG_FX_RATIO_FRAC)}};
            og_fx_dyn_gravity(dyn, eye, g);
        }
        for (int i = 0; i < 3; i++) {
            raw[i] = g[i];
            out->error[i] = 0;
        }
    }
    saturate(p, raw, out);
    return OG_EFAULT;
}

/* Computed-torque force for the integral sums integ: A w + bias (Coriolis + gravity +
 * friction), w = qdd_ff + K_p e + K_v ed + K_i T integ. */
static void law(const og_fx_ctl_params *p, const og_fx_dyn_terms *t, const int64_t bias[3],
                const int64_t e[3], const int64_t ed[3], const og_fx_acc qdd_ff[3],
                const int64_t integ[3], int64_t raw[3])
{
    int64_t w[3];

    for (int i = 0; i < 3; i++) {
        w[i] = qdd_ff[i] + gain_mul(&p->kp, e[i]) + gain_mul(&p->kv, ed[i]) +
               gain_mul(&p->ki, integ[i]);
    }
    force_of(t, w, bias, raw);
}

/* The MGD of the measured q and J there: from the last measured pose carried forward by its
 * J, p_last + J (q - q_last) (Q28 x Q29 >> 28, truncated: only a start; within about
 * |J|^2 |dq|^2 / L of the answer, a fraction of a micron at a period's travel), by
 * og_fx_kin_mgd_jac_near (J at the start when that was within half an encoder increment); the
 * closed form and og_fx_kin_jac when there is none. */
static int measured_pose(const og_fx_kin_model *kin, const og_fx_ctl_state *s,
                         const og_fx_len q[3], og_fx_len pose[3], og_fx_ratio j[3][3])
{
    int err;
    if (!s->have_last_q) {
        return (err = og_fx_kin_mgd(kin, q, pose)) == OG_OK ? og_fx_kin_jac(pose, q, j) : err;
    }
    /* Past 2^-6 m (16 mm) of travel on an axis the last pose itself is the start (from which
     * og_fx_kin_mgd_jac_near falls back on the closed form); within it each product is below
     * 2^54 and their sum fits. */
    const int32_t lim = (int32_t)1 << (OG_FX_LEN_FRAC - 6);
    int64_t d[3];
    int32_t dq[3];
    og_fx_len guess[3];
    bool near = true;
    for (int i = 0; i < 3; i++) {
        d[i] = (int64_t)q[i] - s->last_q[i];
        near = near && d[i] <= lim && d[i] >= -lim;
    }
    for (int i = 0; i < 3; i++) {
        dq[i] = near ? (int32_t)d[i] : 0;
    }
    for (int r = 0; r < 3; r++) {
        const int64_t dp = (int64_t)s->last_j[r][0] * dq[0] + (int64_t)s->last_j[r][1] * dq[1] +
                           (int64_t)s->last_j[r][2] * dq[2];
        guess[r] = og_fx_add(s->last_pose[r], (int32_t)(dp >> OG_FX_RATIO_FRAC));
    }
    return og_fx_kin_mgd_jac_near(kin, q, guess, pose, j);
}

int og_fx_ctl_step(const og_fx_kin_model *kin, const og_fx_dyn_model *dyn,
                   const og_fx_ctl_params *p, og_fx_ctl_state *s, const og_fx_len q_d[3],
                   const og_fx_vel qd_d[3], const og_fx_vel qd_ff[3], const og_fx_acc qdd_ff[3],
                   const og_fx_len q[3], const og_fx_vel qd[3], uint32_t period_us,
                   og_fx_ctl_output *out)
{
    og_fx_len pose[3];
    og_fx_ratio j[3][3];
    og_fx_dyn_terms t;
    int64_t e[3], ed[3], integ[3], bias[3], raw[3];
    og_fx_force fric[3];
    int err, terms_err = OG_EINVAL;

    s->steps++;

    /* The measured position is usable when it has an MGD and J: remember it, them and its
     * gravity force (the safe stop falls back on them; the next step's MGD starts from the
     * pose and J). The terms at (q, qd) serve the law and the safe stop alike. */
    const bool q_ok = (err = measured_pose(kin, s, q, pose, j)) == OG_OK;
    out->pose_ok = q_ok;
    for (int i = 0; i < 3; i++) {
        out->pose[i] = q_ok ? pose[i] : 0;
    }
    if (q_ok) {
        terms_err = og_fx_dyn_terms_from_jac(dyn, q, pose, qd, j, &t);
        for (int i = 0; i < 3; i++) {
            s->last_q[i] = q[i];
            s->last_pose[i] = pose[i];
            for (int c = 0; c < 3; c++) {
                s->last_j[i][c] = j[i][c];
            }
        }
        if (terms_err == OG_OK) {
            for (int i = 0; i < 3; i++) {
                s->last_gravity[i] = t.gravity[i];
            }
        } else {
            og_fx_dyn_gravity(dyn, j, s->last_gravity);
        }
        s->have_last_q = true;
    }
    const og_fx_dyn_terms *usable = (q_ok && terms_err == OG_OK) ? &t : NULL;
    if (s->faulted) {
        return safe_stop(dyn, p, s, q, q_ok, usable, qd, out);
    }

    /* Inputs: a period other than the parameters' is OG_EINVAL; then the kinematics' code. */
    if (period_us != p->period_us) {
        og_fx_ctl_fault(s, OG_EINVAL);
        return safe_stop(dyn, p, s, q, q_ok, usable, qd, out);
    }
    if (usable == NULL) {
        og_fx_ctl_fault(s, q_ok ? terms_err : err);
        return safe_stop(dyn, p, s, q, false, NULL, qd, out);
    }

    /* Across a rest: an axis whose desired motion starts again takes back the integral its
     * previous motion ended with (the one wound up against static friction meanwhile is
     * dropped). */
    bool moving[3];
    for (int i = 0; i < 3; i++) {
        moving[i] = qd_d[i] != 0 || qd_ff[i] != 0 || qdd_ff[i] != 0;
        if (p->restore_integral && moving[i] && !s->moving[i] && s->have_motion_end[i]) {
            s->integral[i] = s->motion_end_integral[i];
            s->restores++;
        }
    }

    /* PID on exact errors, the integral summing this step's error; Coulomb on the feedforward
     * velocity. */
    og_fx_dyn_friction(dyn, qd, qd_ff, fric);
    for (int i = 0; i < 3; i++) {
        e[i] = (int64_t)q_d[i] - q[i];
        ed[i] = (int64_t)qd_d[i] - qd[i];
        integ[i] = s->integral[i] + e[i];
        integ[i] = integ[i] > INTEGRAL_MAX ? INTEGRAL_MAX
                                           : (integ[i] < -INTEGRAL_MAX ? -INTEGRAL_MAX : integ[i]);
        bias[i] = (int64_t)t.coriolis[i] + t.gravity[i] + fric[i];
    }
    law(p, &t, bias, e, ed, qdd_ff, integ, raw);

    /* Conditional integration: an axis saturated with its error pushing further into the limit
     * keeps its previous integral; the force is then recomputed with the integral kept. */
    bool frozen = false;
    for (int i = 0; i < 3; i++) {
        const og_fx_force lim = p->force_limit[i];
        if ((raw[i] > lim && e[i] > 0) || (raw[i] < -lim && e[i] < 0)) {
            integ[i] = s->integral[i];
            frozen = true;
        }
    }
    if (frozen) {
        law(p, &t, bias, e, ed, qdd_ff, integ, raw);
    }
    for (int i = 0; i < 3; i++) {
        s->integral[i] = integ[i];
        out->error[i] = og_fx_sat32(e[i]);
        if (s->moving[i] && !moving[i]) {
            s->motion_end_integral[i] = integ[i];
            s->have_motion_end[i] = true;
        }
        s->moving[i] = moving[i];
    }
    saturate(p, raw, out);

    /* Saturation budget: continuous saturation of any axis, in periods. */
    if (out->saturated[0] || out->saturated[1] || out->saturated[2]) {
        if (s->sat_periods < UINT32_MAX) {
            s->sat_periods++;
        }
    } else {
        s->sat_periods = 0;
    }
    if (s->sat_periods > p->sat_budget_periods) {
        og_fx_ctl_fault(s, OG_EFORCE);
        return safe_stop(dyn, p, s, q, q_ok, usable, qd, out);
    }
    return OG_OK;
}
