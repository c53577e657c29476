/* motion.c - the motion supervisor: one plan at a time, pauses, controlled stops, the held pose. */
#include "motion.h"

#include "kinematics.h"
#ifdef OG_REAL_FIXED
#include "fx_traj.h"
#endif

#include <stdbool.h>
#include <string.h>

/* Joint speeds below this (m/s) do not bound the stop's deceleration. */
#define STOP_SPEED_FLOOR_M_S 1e-9

/* Add dt to the clock (tau_s + tau_lo_s), compensated (Kahan): in a long entry (a dwell of
 * hours) a float tau_s alone would stop moving once the period is below half its ulp. */
static void clock_add(og_mot *mo, og_real dt)
{
    const og_real y = dt - mo->tau_lo_s;
    const og_real t = mo->tau_s + y;
    mo->tau_lo_s = (t - mo->tau_s) - y;
    mo->tau_s = t;
}

#ifdef OG_REAL_FIXED
/* The fixed-point sample fs as og_traj_sample: carried as it is (fx), and in og_real, exact in
 * double, rounded in float. */
static void sample_of_fx(const og_fx_sample *fs, og_traj_sample *s)
{
    s->fx = *fs;
    s->fx_ok = true;
    for (int i = 0; i < 3; i++) {
        s->p_m[i] = og_fx_to_real(fs->p[i], OG_FX_LEN_FRAC);
        s->pd_m_s[i] = og_fx_to_real(fs->pd[i], OG_FX_VEL_FRAC);
        s->pdd_m_s2[i] = og_fx_to_real(fs->pdd[i], OG_FX_ACC_FRAC);
        s->q_m[i] = og_fx_to_real(fs->q[i], OG_FX_LEN_FRAC);
        s->qd_m_s[i] = og_fx_to_real(fs->qd[i], OG_FX_VEL_FRAC);
        s->qdd_m_s2[i] = og_fx_to_real(fs->qdd[i], OG_FX_ACC_FRAC);
    }
}

/* A motion's desired state at t_s through the fixed-point trajectory (fx_traj.h): t compiled to
 * Q formats, sampled in integer arithmetic (an entry without its compiled form). */
static int sample_motion(const og_machine *m, const og_traj *t, og_real t_s, og_traj_sample *s)
{
    og_fx_kin_model k;
    og_fx_traj f;
    og_fx_traj_knot knots[OG_BLEND_KNOTS + 1];
    og_fx_time tt;
    og_fx_sample fs;
    if (og_fx_kin_model_init(m, &k) != OG_OK ||
        og_fx_traj_compile(t, &f, knots, sizeof knots / sizeof knots[0]) != OG_OK ||
        og_fx_traj_time_from_s(t_s, &tt) != OG_OK) {
        return OG_EINVAL;
    }
    const int err = og_fx_traj_sample(&k, &f, tt, &fs);
    if (err == OG_OK) {
        sample_of_fx(&fs, s);
    }
    return err;
}

/* At rest at p_m: q from the fixed-point inverse model. */
static int rest_sample(const og_machine *m, const og_real p_m[3], og_traj_sample *s)
{
    og_fx_kin_model k;
    og_fx_sample fs;
    bool ok = true;
    memset(&fs, 0, sizeof fs);
    for (int i = 0; i < 3; i++) {
        fs.p[i] = og_fx_from_real(p_m[i], OG_FX_LEN_FRAC, &ok);
    }
    if (!ok || og_fx_kin_model_init(m, &k) != OG_OK) {
        return OG_EINVAL;
    }
    const int err = og_fx_kin_mgi(&k, fs.p, fs.q);
    if (err == OG_OK) {
        sample_of_fx(&fs, s);
    }
    return err;
}

/* At rest where entry e holds: its compiled pose and joints. */
static int entry_rest(const og_mot *mo, const og_machine *m, const og_plan_entry *e,
                      og_traj_sample *s)
{
    (void)mo;
    if (!e->fx_ok) {
        return rest_sample(m, e->hold_m, s);
    }
    og_fx_sample fs;
    memset(&fs, 0, sizeof fs);
    for (int i = 0; i < 3; i++) {
        fs.p[i] = e->fx_hold_p[i];
        fs.q[i] = e->fx_hold_q[i];
    }
    sample_of_fx(&fs, s);
    return OG_OK;
}

/* Entry e's motion at t_s from its form compiled at plan time, with the supervisor's model. */
static int entry_motion(const og_mot *mo, const og_machine *m, const og_plan_entry *e, og_real t_s,
                        og_traj_sample *s)
{
    if (!e->fx_ok || !mo->fx_kin_ok) {
        return sample_motion(m, &e->traj, t_s, s);
    }
    og_fx_time tt;
    og_fx_sample fs;
    if (og_fx_traj_time_from_s(t_s, &tt) != OG_OK) {
        return OG_EINVAL;
    }
    const int err = og_fx_traj_sample(&mo->fx_kin, &e->fx, tt, &fs);
    if (err == OG_OK) {
        sample_of_fx(&fs, s);
    }
    return err;
}
#else
static int entry_rest(const og_mot *mo, const og_machine *m, const og_plan_entry *e,
                      og_traj_sample *s)
{
    (void)mo;
    return og_plan_rest_sample(m, e->hold_m, s);
}

static int entry_motion(const og_mot *mo, const og_machine *m, const og_plan_entry *e, og_real t_s,
                        og_traj_sample *s)
{
    (void)mo;
    return og_traj_sample_at(m, &e->traj, t_s, s);
}
#endif

/* The plan's own state (derivatives with respect to program time) at t_s into entry e. */
static int sample_entry(const og_mot *mo, const og_machine *m, const og_plan_entry *e, og_real t_s,
                        og_traj_sample *s)
{
    if (e->kind == OG_PLAN_MOTION) {
        return entry_motion(mo, m, e, t_s, s);
    }
    return entry_rest(mo, m, e, s);
}

/* The plan's state s at a clock running at rate r, changing at rd (1/s), into d:
 *   qd = q' r,  qdd = q'' r^2 + q' rd  (likewise p). At r = 1, rd = 0 it is s itself. */
static void scale_sample(const og_traj_sample *s, og_real r, og_real rd, og_traj_sample *d)
{
    if (r == 1 && rd == 0) {
        *d = *s;
        return;
    }
    for (int i = 0; i < 3; i++) {
        d->p_m[i] = s->p_m[i];
        d->pd_m_s[i] = s->pd_m_s[i] * r;
        d->pdd_m_s2[i] = s->pdd_m_s2[i] * r * r + s->pd_m_s[i] * rd;
        d->q_m[i] = s->q_m[i];
        d->qd_m_s[i] = s->qd_m_s[i] * r;
        d->qdd_m_s2[i] = s->qdd_m_s2[i] * r * r + s->qd_m_s[i] * rd;
    }
#ifdef OG_REAL_FIXED
    d->fx_ok = false; /* the scaled rates are og_real's */
#endif
}

/* Go idle holding the pose of s (at rest). */
static void go_idle(og_mot *mo, const og_traj_sample *s, enum og_mot_end how)
{
    for (int i = 0; i < 3; i++) {
        mo->hold_p_m[i] = s->p_m[i];
        mo->hold_q_m[i] = s->q_m[i];
    }
#ifdef OG_REAL_FIXED
    mo->hold_fx_ok = s->fx_ok;
    for (int i = 0; i < 3; i++) {
        mo->hold_fx_p[i] = s->fx.p[i];
        mo->hold_fx_q[i] = s->fx.q[i];
    }
#endif
    mo->state = OG_MOT_IDLE;
    mo->plan = NULL;
    mo->entry = 0;
    mo->tau_s = 0;
    mo->tau_lo_s = 0;
    mo->rate = 1;
    mo->last_end = how;
    mo->ended++;
}

static void hold_sample(const og_mot *mo, og_traj_sample *d)
{
    memset(d, 0, sizeof(*d));
    for (int i = 0; i < 3; i++) {
        d->p_m[i] = mo->hold_p_m[i];
        d->q_m[i] = mo->hold_q_m[i];
    }
#ifdef OG_REAL_FIXED
    d->fx_ok = mo->hold_fx_ok;
    for (int i = 0; i < 3; i++) {
        d->fx.p[i] = mo->hold_fx_p[i];
        d->fx.q[i] = mo->hold_fx_q[i];
    }
#endif
}

int og_mot_init(og_mot *mo, const og_machine *m, const og_real q_m[3])
{
    if (mo == NULL || m == NULL || q_m == NULL) {
        return OG_EINVAL;
    }
    for (int i = 0; i < 3; i++) {
        if (!isfinite(q_m[i])) {
            return OG_EINVAL;
        }
    }
    memset(mo, 0, sizeof(*mo));
    mo->state = OG_MOT_IDLE;
    mo->rate = 1;
    for (int i = 0; i < 3; i++) {
        mo->hold_q_m[i] = q_m[i];
    }
    int err = og_kin_mgd(m, q_m, mo->hold_p_m);
    if (err != OG_OK) {
        for (int i = 0; i < 3; i++) {
            mo->hold_p_m[i] = 0;
        }
    }
#ifdef OG_REAL_FIXED
    /* The held pose in the fixed formats: q as given, p by the fixed MGD. */
    mo->fx_kin_ok = og_fx_kin_model_init(m, &mo->fx_kin) == OG_OK;
    bool ok = mo->fx_kin_ok && err == OG_OK;
    for (int i = 0; i < 3; i++) {
        mo->hold_fx_q[i] = og_fx_from_real(q_m[i], OG_FX_LEN_FRAC, &ok);
    }
    mo->hold_fx_ok = ok && og_fx_kin_mgd(&mo->fx_kin, mo->hold_fx_q, mo->hold_fx_p) == OG_OK;
#endif
    hold_sample(mo, &mo->last);
    return err;
}

int og_mot_start(og_mot *mo, const og_machine *m, const og_plan *plan, og_real start_tol_m)
{
    if (mo == NULL || m == NULL || plan == NULL || plan->count == 0 || plan->entries == NULL ||
        plan->err != OG_OK || !(start_tol_m > 0)) {
        return OG_EINVAL;
    }
    if (mo->state != OG_MOT_IDLE) {
        return OG_EFAULT;
    }
    /* The first entry's start must be the pose held. */
    og_traj_sample s0;
    if (sample_entry(mo, m, &plan->entries[0], 0, &s0) != OG_OK) {
        return OG_EINVAL;
    }
    og_real d2 = 0;
    for (int i = 0; i < 3; i++) {
        og_real e = s0.p_m[i] - mo->hold_p_m[i];
        d2 += e * e;
    }
    if (!(og_sqrt(d2) <= start_tol_m)) {
        return OG_EINVAL;
    }
    mo->plan = plan;
    mo->entry = 0;
    mo->tau_s = 0;
    mo->tau_lo_s = 0;
    mo->rate = 1;
    mo->state = OG_MOT_RUNNING;
    return OG_OK;
}

int og_mot_stop(og_mot *mo)
{
    if (mo == NULL) {
        return OG_EINVAL;
    }
    if (mo->state == OG_MOT_RUNNING || mo->state == OG_MOT_PAUSED) {
        mo->state = OG_MOT_STOPPING;
    }
    return OG_OK;
}

int og_mot_resume(og_mot *mo)
{
    if (mo == NULL) {
        return OG_EINVAL;
    }
    if (mo->state != OG_MOT_PAUSED) {
        return OG_EFAULT;
    }
    mo->entry++;
    mo->state = OG_MOT_RUNNING;
    return OG_OK;
}

/* Go idle at rest where entry e holds (at the last desired pose if that has no joints). */
static void idle_at_entry(og_mot *mo, const og_machine *m, const og_plan_entry *e,
                          enum og_mot_end how)
{
    og_traj_sample s;
    if (entry_rest(mo, m, e, &s) != OG_OK) {
        s = mo->last;
    }
    go_idle(mo, &s, how);
}

/* Walk past the entries that are over at the current program time: a motion or dwell whose
 * time has passed, a pause left by og_mot_resume; stop at a pause (paused), at the END (idle).
 * A stop that reaches a pause or a motion's end (at rest) is complete there. */
static void resolve_entries(og_mot *mo, const og_machine *m)
{
    for (;;) {
        const og_plan_entry *e = &mo->plan->entries[mo->entry];
        const bool stopping = mo->state == OG_MOT_STOPPING;
        if (e->kind == OG_PLAN_END || mo->entry + 1 >= mo->plan->count) {
            idle_at_entry(mo, m, e, stopping ? OG_MOT_END_STOPPED : OG_MOT_END_DONE);
            return;
        }
        if (e->kind == OG_PLAN_PAUSE) {
            mo->tau_s = 0;
            mo->tau_lo_s = 0;
            if (stopping) {
                idle_at_entry(mo, m, e, OG_MOT_END_STOPPED);
            } else {
                mo->state = OG_MOT_PAUSED;
            }
            return;
        }
        if (mo->tau_s < e->duration_s) {
            return;
        }
        /* A stop ends at a motion's end, at rest; a blended motion flows into the next one. */
        if (stopping && !(e->kind == OG_PLAN_MOTION && e->flows)) {
            idle_at_entry(mo, m, e, OG_MOT_END_STOPPED);
            return;
        }
        /* The clock is the time into the running entry: it stays small (a float keeps the
         * period's microseconds over a program of days). */
        mo->tau_s -= e->duration_s; /* exact: tau_s is within an ulp or so of the duration */
        clock_add(mo, 0);
        mo->entry++;
    }
}

/* The stop's next clock rate: the fastest fall of r keeping every axis within its joint
 * acceleration limit, given the plan's q' and q'' (per program time) at the current time. */
static og_real stop_next_rate(const og_machine *m, const og_traj_sample *s, og_real r, og_real dt_s)
{
    og_real fall = -1;
    for (int i = 0; i < 3; i++) {
        og_real v = og_fabs(s->qd_m_s[i]);
        if (v > (og_real)STOP_SPEED_FLOOR_M_S) {
            og_real a = (m->qdd_max_m_s2[i] - r * r * og_fabs(s->qdd_m_s2[i])) / v;
            if (fall < 0 || a < fall) {
                fall = a;
            }
        }
    }
    if (fall < 0) {
        return 0; /* no axis moves: stopped */
    }
    if (fall < (og_real)OG_MOT_STOP_RATE_MIN_1_S) {
        fall = (og_real)OG_MOT_STOP_RATE_MIN_1_S;
    }
    og_real next = r - fall * dt_s;
    return next > 0 ? next : 0;
}

int og_mot_step(og_mot *mo, const og_machine *m, og_real dt_s, og_traj_sample *d)
{
    if (mo == NULL || m == NULL || d == NULL || !isfinite(dt_s) || !(dt_s > 0)) {
        return OG_EINVAL;
    }
    int err = OG_OK;
    og_traj_sample s;

    if (mo->state == OG_MOT_RUNNING || mo->state == OG_MOT_STOPPING) {
        if (mo->state == OG_MOT_STOPPING && mo->rate <= 0) {
            /* The stop is complete: hold the pose reached. */
            err = sample_entry(mo, m, &mo->plan->entries[mo->entry], mo->tau_s, &s);
            go_idle(mo, err == OG_OK ? &s : &mo->last, OG_MOT_END_STOPPED);
        } else {
            resolve_entries(mo, m);
        }
    }
    if (mo->state == OG_MOT_STOPPING && mo->plan->entries[mo->entry].kind != OG_PLAN_MOTION) {
        /* Stopping during a dwell: already at rest. */
        if ((err = sample_entry(mo, m, &mo->plan->entries[mo->entry], mo->tau_s, &s)) != OG_OK) {
            s = mo->last;
        }
        go_idle(mo, &s, OG_MOT_END_STOPPED);
    }

    mo->last_on_plan = false;
    if (mo->state == OG_MOT_IDLE) {
        hold_sample(mo, d);
    } else if (mo->state == OG_MOT_PAUSED) {
        err = entry_rest(mo, m, &mo->plan->entries[mo->entry], d);
    } else {
        err = sample_entry(mo, m, &mo->plan->entries[mo->entry], mo->tau_s, &s);
        if (err == OG_OK) {
            const og_real r = mo->rate;
            const og_real r_next =
                mo->state == OG_MOT_STOPPING ? stop_next_rate(m, &s, r, dt_s) : (og_real)1;
            const og_real rd = (r_next - r) / dt_s;
            mo->last_on_plan = true;
            mo->last_entry = mo->entry;
            mo->last_tau_s = mo->tau_s;
            mo->last_rate = r;
            mo->last_rate_dot_1_s = rd;
            /* The plan's state at the scaled clock (at rate 1, the plan's own). */
            scale_sample(&s, r, rd, d);
            clock_add(mo, dt_s * (r + r_next) / 2);
            mo->rate = r_next;
        }
    }
    if (err != OG_OK) {
        mo->last_on_plan = false;
        /* Cannot happen for a plan built without error: end it, holding the last pose. */
        if (mo->state != OG_MOT_IDLE) {
            go_idle(mo, &mo->last, OG_MOT_END_ERROR);
        }
        mo->err = err;
        hold_sample(mo, d);
    }
    mo->last = *d;
    return err;
}

int og_mot_lead(const og_mot *mo, const og_machine *m, og_real lead_s, og_traj_sample *ff)
{
    if (mo == NULL || m == NULL || ff == NULL) {
        return OG_EINVAL;
    }
    *ff = mo->last;
    if (!isfinite(lead_s) || lead_s < 0) {
        return OG_EINVAL;
    }
    if (!mo->last_on_plan || mo->plan == NULL || lead_s == 0) {
        return OG_OK;
    }
    /* The clock rate lead_s ahead, its change held (a stop's rate floored at 0, where the
     * plan's clock stops: at rest). */
    const og_real r0 = mo->last_rate;
    og_real rd = mo->last_rate_dot_1_s;
    og_real r1 = r0 + rd * lead_s;
    og_real dtau = lead_s * (r0 + r1) / 2;
    if (r1 <= 0) {
        dtau = rd < 0 ? r0 * r0 / (-2 * rd) : 0;
        r1 = 0;
        rd = 0;
    }
    og_real tau = mo->last_tau_s + dtau; /* into entry last_entry */

    /* The entry running at tau: walk past motions and dwells that are over; a pause or the
     * END holds at rest; a stop never goes past the running motion. */
    const bool stopping = mo->state == OG_MOT_STOPPING;
    size_t k = mo->last_entry;
    for (;;) {
        const og_plan_entry *e = &mo->plan->entries[k];
        const bool over = tau >= e->duration_s;
        if (e->kind == OG_PLAN_PAUSE || e->kind == OG_PLAN_END || k + 1 >= mo->plan->count ||
            (e->kind == OG_PLAN_MOTION && over && stopping && !e->flows)) {
            og_traj_sample s;
            int err = e->kind == OG_PLAN_MOTION ? entry_motion(mo, m, e, e->duration_s, &s)
                                                : entry_rest(mo, m, e, &s);
            if (err != OG_OK) {
                return err;
            }
            if (e->kind == OG_PLAN_MOTION) {
                /* A motion ends at rest: only its end pose. */
                for (int i = 0; i < 3; i++) {
                    s.pd_m_s[i] = s.pdd_m_s2[i] = s.qd_m_s[i] = s.qdd_m_s2[i] = 0;
#ifdef OG_REAL_FIXED
                    s.fx.pd[i] = s.fx.pdd[i] = s.fx.qd[i] = s.fx.qdd[i] = 0;
#endif
                }
            }
            *ff = s;
            return OG_OK;
        }
        if (!over) {
            break;
        }
        tau -= e->duration_s;
        k++;
    }
    const og_plan_entry *e = &mo->plan->entries[k];
    og_traj_sample s;
    int err = sample_entry(mo, m, e, tau, &s);
    if (err != OG_OK) {
        return err;
    }
    if (e->kind != OG_PLAN_MOTION) {
        *ff = s;
        return OG_OK;
    }
    scale_sample(&s, r1, rd, ff);
    return OG_OK;
}

int og_mot_line(const og_mot *mo)
{
    if (mo == NULL || mo->state == OG_MOT_IDLE || mo->plan == NULL) {
        return 0;
    }
    return mo->plan->entries[mo->entry].line;
}

const char *og_mot_state_name(enum og_mot_state s)
{
    switch (s) {
    case OG_MOT_IDLE:
        return "idle";
    case OG_MOT_RUNNING:
        return "running";
    case OG_MOT_PAUSED:
        return "paused";
    case OG_MOT_STOPPING:
        return "stopping";
    }
    return "unknown";
}

int og_mot_plan_single(const og_machine *m, const og_traj *traj, og_plan *plan,
                       og_plan_entry *storage, size_t capacity)
{
    if (m == NULL || traj == NULL || plan == NULL || storage == NULL || capacity < 2 ||
        !isfinite(traj->t_f_s) || traj->t_f_s < 0) {
        return OG_EINVAL;
    }
    og_plan_init(plan, storage, capacity);
    og_traj_sample s1;
    int err = og_traj_sample_at(m, traj, traj->t_f_s, &s1);
    if (err != OG_OK) {
        plan->err = err;
        return err;
    }
    og_plan_entry *e = &storage[0];
    memset(e, 0, sizeof(*e));
    e->kind = OG_PLAN_MOTION;
    e->source = traj->kind == OG_TRAJ_ARC ? OG_GCODE_ARC : OG_GCODE_LINE;
    e->traj = *traj;
    e->duration_s = traj->t_f_s;
    e->t_joint_s = traj->t_f_s;
    e->limit = OG_PLAN_LIMIT_JOINT;
    og_plan_entry *end = &storage[1];
    memset(end, 0, sizeof(*end));
    end->kind = OG_PLAN_END;
    end->source = OG_GCODE_END;
    end->start_s = e->duration_s;
    for (int i = 0; i < 3; i++) {
        e->hold_m[i] = s1.p_m[i];
        end->hold_m[i] = s1.p_m[i];
    }
    plan->count = 2;
    plan->duration_s = e->duration_s;
    plan->err = OG_OK;
#ifdef OG_REAL_FIXED
    og_fx_kin_model k;
    if (og_fx_kin_model_init(m, &k) == OG_OK) {
        og_plan_compile_fx(&k, plan, e);
        og_plan_compile_fx(&k, plan, end);
    }
#endif
    return OG_OK;
}

int og_mot_plan_joint_move(const og_machine *m, const og_real q0_m[3], const og_real q1_m[3],
                           og_real slowdown, og_plan *plan, og_plan_entry *storage, size_t capacity,
                           og_violation *viol)
{
    if (m == NULL || q0_m == NULL || q1_m == NULL || plan == NULL || storage == NULL ||
        capacity < 2 || !isfinite(slowdown) || !(slowdown >= 1)) {
        return OG_EINVAL;
    }
    og_violation v_local;
    og_violation *v = viol != NULL ? viol : &v_local;
    og_traj t;
    int err = og_traj_joint_init(m, q0_m, q1_m, 0, &t, v);
    const og_real t_min = t.t_f_s;
    if (err == OG_OK && t_min > 0) {
        og_real t_f = t_min * slowdown;
        if (t_f < og_plan_min_segment_s(m)) {
            t_f = og_plan_min_segment_s(m);
        }
        if (t_f > t_min) {
            err = og_traj_joint_init(m, q0_m, q1_m, t_f, &t, v);
        }
    }
    if (err != OG_OK) {
        og_plan_init(plan, storage, capacity);
        plan->err = err;
        return err;
    }
    err = og_mot_plan_single(m, &t, plan, storage, capacity);
    if (err == OG_OK) {
        storage[0].source = OG_GCODE_RAPID;
        storage[0].t_joint_s = t_min;
    }
    return err;
}
