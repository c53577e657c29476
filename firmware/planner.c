/* planner.c - blocks -> quintic segments, dwells and stops; the whole-program pre-check.
 * See planner.h for the contract and docs/gcode.md for the rules. */
#include "planner.h"

#include "og_text.h"

#include "dynamics.h"
#include "kinematics.h"

#include <stdint.h>
#include <string.h>

/* Relative slack of the pre-check's sampled joint-rate check over the limits: og_traj keeps the
 * planned peaks within 1e-9 (double) / 1e-5 (float) of them, sampling adds rounding only. */
#ifdef OG_REAL_FLOAT
#define RATE_SLACK OG_R(1e-4)
#else
#define RATE_SLACK OG_R(1e-6)
#endif

/* Pre-check without dense sampling: uniform samples of an entry whose bounds prove it within
 * every limit, at least, per metre of path and per radian swept at the fastest (arcs), besides
 * the quintic's rate peaks tau = 1/2 -+ sqrt(3)/6. 12 per radian: a sampled peak of a rate
 * turning with the tangent is low by (1/24)^2 / 2 < 1e-3 at most. */
#define COARSE_MIN_SAMPLES 4
#define COARSE_SAMPLES_PER_M OG_R(1000.0)
#define COARSE_SAMPLES_PER_RAD OG_R(12.0)

/* ----- report ----- */

void og_check_options_defaults(og_check_options *o)
{
    if (o == NULL) {
        return;
    }
    o->bus_load = 0;
    o->sample_period_s = 0;
    o->max_samples_per_entry = OG_CHECK_DEFAULT_MAX_SAMPLES;
    o->dense = 0;
    o->progress = NULL;
    o->progress_ctx = NULL;
}

void og_check_report_init(og_check_report *r)
{
    if (r == NULL) {
        return;
    }
    memset(r, 0, sizeof *r);
}

static void report_add(og_check_report *rep, enum og_check_kind kind, int err, int line,
                       const og_violation *v)
{
    if (rep == NULL) {
        return;
    }
    if (rep->n_violations >= OG_CHECK_MAX_VIOLATIONS) {
        rep->n_dropped++;
        return;
    }
    og_check_violation *cv = &rep->violations[rep->n_violations++];
    cv->kind = kind;
    cv->err = err;
    cv->line = line;
    cv->v = *v;
}

/* Stable insertion sort by line (the bus, line 0, first). */
static void report_sort(og_check_report *rep)
{
    for (int i = 1; i < rep->n_violations; i++) {
        og_check_violation x = rep->violations[i];
        int j = i;
        while (j > 0 && rep->violations[j - 1].line > x.line) {
            rep->violations[j] = rep->violations[j - 1];
            j--;
        }
        rep->violations[j] = x;
    }
}

static void peak_update(og_check_peak *pk, og_real value, og_real t_s, int line)
{
    og_real a = og_fabs(value);
    if (a > pk->value) {
        pk->value = a;
        pk->t_s = t_s;
        pk->line = line;
    }
}

/* ----- planning ----- */

void og_plan_init(og_plan *plan, og_plan_entry *storage, size_t capacity)
{
    if (plan == NULL) {
        return;
    }
    memset(plan, 0, sizeof(*plan));
    plan->entries = storage;
    plan->capacity = storage != NULL ? capacity : 0;
    plan->err = OG_OK;
}

void og_plan_set_blend(og_plan *plan, og_traj_knot *knots, size_t knots_cap,
                       const og_blend_work *work, og_blend_piece *pieces, size_t pieces_cap)
{
    if (plan == NULL) {
        return;
    }
    const int ok = knots != NULL && work != NULL && pieces != NULL && work->cap >= knots_cap;
    plan->knots = ok ? knots : NULL;
    plan->knots_cap = ok ? knots_cap : 0;
    plan->n_knots = 0;
    plan->pieces = ok ? pieces : NULL;
    plan->pieces_cap = ok ? pieces_cap : 0;
    if (ok) {
        plan->blend_work = *work;
    }
}

#ifdef OG_REAL_FIXED
void og_plan_set_fx_knots(og_plan *plan, og_fx_traj_knot *knots, size_t knots_cap)
{
    if (plan == NULL) {
        return;
    }
    plan->fx_knots = knots;
    plan->fx_knots_cap = knots != NULL ? knots_cap : 0;
}

int og_plan_compile_fx(const og_fx_kin_model *k, const og_plan *plan, og_plan_entry *e)
{
    if (k == NULL || plan == NULL || e == NULL) {
        return OG_EINVAL;
    }
    e->fx_ok = false;
    bool ok = e->err == OG_OK;
    for (int i = 0; i < 3; i++) {
        e->fx_hold_p[i] = og_fx_from_real(e->hold_m[i], OG_FX_LEN_FRAC, &ok);
    }
    if (!ok || og_fx_traj_time_from_s(e->duration_s, &e->fx_duration) != OG_OK ||
        og_fx_kin_mgi(k, e->fx_hold_p, e->fx_hold_q) != OG_OK) {
        return OG_EINVAL;
    }
    if (e->kind == OG_PLAN_MOTION) {
        /* A profile's knots are compiled at the same index in the plan's fixed-point pool. */
        og_fx_traj_knot *fk = NULL;
        size_t cap = 0;
        if (e->traj.knots != NULL) {
            const uintptr_t at = (uintptr_t)e->traj.knots, base = (uintptr_t)plan->knots;
            const size_t idx = (size_t)(at - base) / sizeof(og_traj_knot);
            if (plan->knots == NULL || plan->fx_knots == NULL || at < base ||
                idx + (size_t)e->traj.n_knots > plan->n_knots ||
                idx + (size_t)e->traj.n_knots > plan->fx_knots_cap) {
                return OG_EINVAL;
            }
            fk = plan->fx_knots + idx;
            cap = plan->fx_knots_cap - idx;
        }
        if (og_fx_traj_compile(&e->traj, &e->fx, fk, cap) != OG_OK) {
            return OG_EINVAL;
        }
    }
    e->fx_ok = true;
    return OG_OK;
}

/* Every entry of plan in its fixed-point form. */
static void plan_compile_fx(const og_machine *m, og_plan *plan)
{
    og_fx_kin_model k;
    const bool have_model = og_fx_kin_model_init(m, &k) == OG_OK;
    plan->fx_ok = have_model;
    for (size_t j = 0; j < plan->count; j++) {
        plan->entries[j].fx_ok = false;
        if (!have_model || og_plan_compile_fx(&k, plan, &plan->entries[j]) != OG_OK) {
            plan->fx_ok = false;
        }
    }
}
#endif

/* A block a G64 run may hold: a feed move under G64. */
static int blendable(const og_gcode_block *b)
{
    return (b->kind == OG_GCODE_LINE || b->kind == OG_GCODE_ARC) && b->feed_m_s > 0 &&
           b->aux.path_mode == 64;
}

/* Plan the G64 run blocks[k..k + n) blended into entries from plan->count on; returns 0 when it
 * did not (no room, a failure: the caller plans it segment by segment). */
static int plan_run(const og_machine *m, const og_gcode_block *blocks, size_t k, size_t n,
                    og_plan *plan, og_real cur[3], og_real *t)
{
    size_t np = 0, nk = 0;
    if (plan->knots == NULL || plan->pieces_cap < 2 * n ||
        plan->capacity < plan->count + 2 * n + 1) {
        return 0;
    }
    og_violation v;
    int err = og_blend_run(m, &blocks[k], n, cur, plan->pieces, plan->pieces_cap, &np,
                           plan->knots + plan->n_knots, plan->knots_cap - plan->n_knots, &nk,
                           &plan->blend_work, &v);
    if (err != OG_OK) {
        return 0;
    }
    for (size_t j = 0; j < np; j++) {
        const og_blend_piece *pc = &plan->pieces[j];
        const og_gcode_block *b = &blocks[k + (size_t)pc->block];
        og_plan_entry *e = &plan->entries[plan->count++];
        memset(e, 0, sizeof *e);
        e->kind = OG_PLAN_MOTION;
        e->source = b->kind;
        e->traj = pc->traj;
        e->start_s = *t;
        e->duration_s = pc->traj.t_f_s;
        e->line = b->line;
        e->column = b->column;
        e->length_m = pc->length_m;
        e->t_feed_s = b->feed_m_s > 0 ? pc->length_m / b->feed_m_s : 0;
        e->limit = OG_PLAN_LIMIT_PROFILE;
        e->aux = b->aux;
        e->flows = pc->v_end_m_s > 0;
        e->deviation_m = pc->deviation_m;
        for (int i = 0; i < 3; i++) {
            e->hold_m[i] = pc->end_m[i];
        }
        *t += e->duration_s;
    }
    plan->n_knots += nk;
    for (int i = 0; i < 3; i++) {
        cur[i] = plan->entries[plan->count - 1].hold_m[i];
    }
    return 1;
}

static og_real dist3(const og_real a[3], const og_real b[3])
{
    og_real d0 = b[0] - a[0], d1 = b[1] - a[1], d2 = b[2] - a[2];
    return og_sqrt(d0 * d0 + d1 * d1 + d2 * d2);
}

static int block_finite(const og_gcode_block *b)
{
    return og_all_finite(b->start_m, 3) && og_all_finite(b->end_m, 3) &&
           og_all_finite(b->centre_m, 3) && og_all_finite(b->u, 3) && og_all_finite(b->v, 3) &&
           isfinite(b->radius_m) && isfinite(b->sweep_rad) && isfinite(b->helix_m) &&
           isfinite(b->feed_m_s) && isfinite(b->dwell_s) && b->feed_m_s >= 0 && b->dwell_s >= 0;
}

/* The segment of a motion block from cur (lines) or its own geometry (arcs, helices) lasting
 * t_f_s (0: the minimum time). */
static int traj_init(const og_machine *m, const og_gcode_block *b, const og_real cur[3],
                     og_real t_f_s, og_traj *t, og_violation *v)
{
    if (b->kind == OG_GCODE_ARC) {
        return og_traj_helix_init(m, b->centre_m, b->u, b->v, b->radius_m, 0, b->sweep_rad,
                                  b->helix_m, t_f_s, t, v);
    }
    return og_traj_line_init(m, cur, b->end_m, t_f_s, t, v);
}

/* The same segment lasting at least t_floor_s: *t_joint_s its minimum time, or a bound of it
 * below t_floor_s (og_traj_line_plan). */
static int traj_plan(const og_machine *m, const og_gcode_block *b, const og_real cur[3],
                     og_real t_floor_s, og_traj *t, og_real *t_joint_s, og_violation *v)
{
    if (b->kind == OG_GCODE_ARC) {
        return og_traj_helix_plan(m, b->centre_m, b->u, b->v, b->radius_m, 0, b->sweep_rad,
                                  b->helix_m, t_floor_s, t, t_joint_s, v);
    }
    return og_traj_line_plan(m, cur, b->end_m, t_floor_s, t, t_joint_s, v);
}

og_real og_plan_min_segment_s(const og_machine *m)
{
    return m != NULL ? (og_real)OG_PLAN_MIN_SEGMENT_PERIODS * m->servo_period_s : 0;
}

/* Plan one motion block into e; cur is the actual end of the previous motion, updated.
 * *from_failed says cur is the programmed end of a segment that could not be planned. */
static void plan_motion(const og_machine *m, const og_gcode_block *b, og_real cur[3],
                        int *from_failed, og_plan_entry *e, og_plan *plan, og_check_report *rep)
{
    og_violation v;
    og_traj t;
    int err;

    e->kind = OG_PLAN_MOTION;
    if (b->kind == OG_GCODE_ARC) {
        og_real arc = b->radius_m * b->sweep_rad;
        e->length_m = og_sqrt(arc * arc + b->helix_m * b->helix_m);
    } else {
        e->length_m = dist3(cur, b->end_m);
    }
    e->t_feed_s = 0;
    if (b->kind != OG_GCODE_RAPID && b->feed_m_s > 0) {
        e->t_feed_s = OG_R(15.0) * e->length_m / (OG_R(8.0) * b->feed_m_s);
    }
    memset(&v, 0, sizeof v);
    /* The duration is at least the feed's and the servo floor's: below them the joint time need
     * not be searched (a segment of zero length has no floor: it lasts 0). */
    const og_real t_servo = og_plan_min_segment_s(m);
    const og_real t_floor = e->length_m > 0 ? og_fmax(e->t_feed_s, t_servo) : 0;
    og_real t_joint = 0;
    err = traj_plan(m, b, cur, t_floor, &t, &t_joint, &v);
    if (err == OG_OK) {
        og_traj_sample s;
        e->t_joint_s = t_joint;
        if (e->t_feed_s > t_joint && e->t_feed_s >= t_servo) {
            t.t_f_s = e->t_feed_s;
            e->limit = OG_PLAN_LIMIT_FEED;
        } else if (t_joint > 0 && t_servo > t_joint && t_servo > e->t_feed_s) {
            t.t_f_s = t_servo;
            e->limit = OG_PLAN_LIMIT_SERVO;
        } else {
            t.t_f_s = t_joint;
            e->limit = t_joint > 0 ? OG_PLAN_LIMIT_JOINT : OG_PLAN_LIMIT_NONE;
        }
        e->traj = t;
        e->duration_s = t.t_f_s;
        if (og_traj_sample_at(m, &t, t.t_f_s, &s) == OG_OK) {
            for (int i = 0; i < 3; i++) {
                cur[i] = s.p_m[i];
            }
        } else {
            for (int i = 0; i < 3; i++) {
                cur[i] = b->end_m[i];
            }
        }
        for (int i = 0; i < 3; i++) {
            e->hold_m[i] = cur[i];
        }
        *from_failed = 0;
        return;
    }
    /* Not plannable. og_traj reports the failure's time under its sampled minimum time; when
     * the feed would make the segment slower, the time under t_feed is the later of the two. */
    if (e->t_feed_s > 0) {
        og_violation v2;
        memset(&v2, 0, sizeof v2);
        if (traj_init(m, b, cur, e->t_feed_s, &t, &v2) == err && v2.t_s > v.t_s) {
            v.t_s = v2.t_s;
        }
    }
    /* A segment that fails at its very start after a failed one starts where that one would
     * have ended: a consequence, not a violation of its own. */
    if (!(*from_failed && v.t_s == 0)) {
        v.t_s += e->start_s;
        report_add(rep, OG_CHECK_PATH, err, b->line, &v);
    }
    *from_failed = 1;
    e->err = err;
    e->duration_s = 0;
    e->limit = OG_PLAN_LIMIT_NONE;
    if (plan->err == OG_OK) {
        plan->err = err;
    }
    for (int i = 0; i < 3; i++) {
        cur[i] = b->end_m[i];
        e->hold_m[i] = cur[i];
    }
}

/* og_plan_build, calling opt->progress (opt may be NULL) every OG_CHECK_PROGRESS_EVERY blocks. */
static int plan_build(const og_machine *m, const og_gcode_block *blocks, size_t n_blocks,
                      og_plan *plan, og_check_report *rep, const og_check_options *opt)
{
    og_real cur[3] = {0, 0, 0};
    og_real t = 0;
    int last_line = 0, from_failed = 0;
    og_gcode_aux last_aux;

    memset(&last_aux, 0, sizeof last_aux);

    if (plan == NULL) {
        return OG_EINVAL;
    }
    plan->count = 0;
    plan->duration_s = 0;
    plan->err = OG_OK;
#ifdef OG_REAL_FIXED
    plan->fx_ok = false;
#endif
    if (m == NULL || (blocks == NULL && n_blocks > 0) || plan->entries == NULL ||
        plan->capacity < n_blocks + 1 || n_blocks + 1 == 0) {
        return OG_EINVAL;
    }
    for (size_t k = 0; k < n_blocks; k++) {
        if (!block_finite(&blocks[k]) || blocks[k].kind < OG_GCODE_RAPID ||
            blocks[k].kind > OG_GCODE_END) {
            return OG_EINVAL;
        }
    }
    if (n_blocks > 0) {
        for (int i = 0; i < 3; i++) {
            cur[i] = blocks[0].start_m[i];
        }
    }
    plan->n_knots = 0;
    size_t no_blend_until = 0; /* a run that could not be blended: its blocks one by one */
    for (size_t k = 0; k < n_blocks; k++) {
        const og_gcode_block *b = &blocks[k];
        /* A G64 run of two feed moves or more, blended. */
        if (plan->knots != NULL && blendable(b) && !from_failed && k >= no_blend_until) {
            size_t n = 1;
            while (k + n < n_blocks && blendable(&blocks[k + n])) {
                n++;
            }
            if (n >= 2 && plan_run(m, blocks, k, n, plan, cur, &t)) {
                last_line = blocks[k + n - 1].line;
                last_aux = blocks[k + n - 1].aux;
                k += n - 1;
                continue;
            }
            no_blend_until = k + n;
        }
        og_plan_entry *e = &plan->entries[plan->count++];
        if (opt != NULL && opt->progress != NULL && k % OG_CHECK_PROGRESS_EVERY == 0) {
            opt->progress(opt->progress_ctx, 0, b->line, blocks[n_blocks - 1].line);
        }
        memset(e, 0, sizeof *e);
        e->source = b->kind;
        e->start_s = t;
        e->line = b->line;
        e->column = b->column;
        e->aux = b->aux;
        e->err = OG_OK;
        last_line = b->line;
        last_aux = b->aux;
        switch (b->kind) {
        case OG_GCODE_RAPID:
        case OG_GCODE_LINE:
        case OG_GCODE_ARC:
            plan_motion(m, b, cur, &from_failed, e, plan, rep);
            break;
        case OG_GCODE_DWELL:
            e->kind = OG_PLAN_DWELL;
            e->duration_s = b->dwell_s;
            break;
        case OG_GCODE_PAUSE:
            e->kind = OG_PLAN_PAUSE;
            break;
        case OG_GCODE_END:
            e->kind = OG_PLAN_END;
            break;
        }
        if (e->kind != OG_PLAN_MOTION) {
            for (int i = 0; i < 3; i++) {
                e->hold_m[i] = cur[i];
            }
        }
        t += e->duration_s;
        if (e->kind == OG_PLAN_END) {
            break;
        }
    }
    if (plan->count == 0 || plan->entries[plan->count - 1].kind != OG_PLAN_END) {
        og_plan_entry *e = &plan->entries[plan->count++];
        memset(e, 0, sizeof *e);
        e->kind = OG_PLAN_END;
        e->source = OG_GCODE_END;
        e->start_s = t;
        e->line = last_line;
        e->aux = last_aux;
        e->err = OG_OK;
        for (int i = 0; i < 3; i++) {
            e->hold_m[i] = cur[i];
        }
    }
    plan->duration_s = t;
#ifdef OG_REAL_FIXED
    plan_compile_fx(m, plan);
#endif
    return plan->err;
}

int og_plan_build(const og_machine *m, const og_gcode_block *blocks, size_t n_blocks, og_plan *plan,
                  og_check_report *rep)
{
    return plan_build(m, blocks, n_blocks, plan, rep, NULL);
}

int og_plan_entry_at(const og_plan *plan, og_real t_s, size_t *index)
{
    size_t lo, hi;

    if (plan == NULL || index == NULL || plan->entries == NULL || plan->count == 0 ||
        !isfinite(t_s)) {
        return OG_EINVAL;
    }
    /* Last entry with start_s <= t_s: invariant start[lo] <= t_s (or lo = 0), start[hi] > t_s. */
    lo = 0;
    hi = plan->count;
    while (hi - lo > 1) {
        size_t mid = lo + (hi - lo) / 2;
        if (plan->entries[mid].start_s <= t_s) {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    *index = lo;
    return OG_OK;
}

/* At rest at p. */
int og_plan_rest_sample(const og_machine *m, const og_real p[3], og_traj_sample *s)
{
    const og_real zero[3] = {0, 0, 0};
#ifdef OG_REAL_FIXED
    og_traj_sample_clear_fx(s); /* og_real only */
#endif
    for (int i = 0; i < 3; i++) {
        s->p_m[i] = p[i];
        s->pd_m_s[i] = 0;
        s->pdd_m_s2[i] = 0;
    }
    return og_kin_cart_to_joint(m, p, zero, zero, s->q_m, s->qd_m_s, s->qdd_m_s2);
}

int og_plan_sample_at(const og_machine *m, const og_plan *plan, og_real t_s, og_traj_sample *s,
                      size_t *index)
{
    size_t k;
    int err;

    if (m == NULL || s == NULL) {
        return OG_EINVAL;
    }
    if ((err = og_plan_entry_at(plan, t_s, &k)) != OG_OK) {
        return err;
    }
    if (plan->err != OG_OK) {
        return plan->err;
    }
    if (index != NULL) {
        *index = k;
    }
    const og_plan_entry *e = &plan->entries[k];
    if (e->err != OG_OK) {
        return e->err;
    }
    if (e->kind == OG_PLAN_MOTION) {
        return og_traj_sample_at(m, &e->traj, t_s - e->start_s, s);
    }
    return og_plan_rest_sample(m, e->hold_m, s);
}

/* ----- pre-check ----- */

/* Worst excess of one quantity over one entry, per axis. */
typedef struct worst {
    int found[3];
    og_real value[3];
    og_real t_s[3];
} worst;

static void worst_update(worst *w, int axis, og_real value, og_real limit, og_real t_s)
{
    og_real a = og_fabs(value);
    if (a > limit && (!w->found[axis] || a > w->value[axis])) {
        w->found[axis] = 1;
        w->value[axis] = a;
        w->t_s[axis] = t_s;
    }
}

static void worst_report(const worst *w, og_check_report *rep, enum og_check_kind kind, int err,
                         enum og_constraint c, const og_real limit[3], int line)
{
    for (int i = 0; i < 3; i++) {
        if (w->found[i]) {
            og_violation v;
            og_violation_set(&v, err, c, i, w->value[i], limit[i]);
            v.t_s = w->t_s[i];
            report_add(rep, kind, err, line, &v);
        }
    }
}

/* Check one state at program time t_s: peaks and the three worst trackers. */
static int check_state(const og_machine *m, const og_traj_sample *s, og_real t_s, int line,
                       og_real f_lim, og_check_report *rep, worst *wv, worst *wa, worst *wf)
{
    og_real f[3];
    int err = og_dyn_inverse(m, s->q_m, s->qd_m_s, s->qdd_m_s2, f);
    og_real pd = og_sqrt(s->pd_m_s[0] * s->pd_m_s[0] + s->pd_m_s[1] * s->pd_m_s[1] +
                         s->pd_m_s[2] * s->pd_m_s[2]);

    rep->n_samples++;
    peak_update(&rep->path_speed_m_s, pd, t_s, line);
    for (int i = 0; i < 3; i++) {
        peak_update(&rep->qd_m_s[i], s->qd_m_s[i], t_s, line);
        peak_update(&rep->qdd_m_s2[i], s->qdd_m_s2[i], t_s, line);
        worst_update(wv, i, s->qd_m_s[i], m->qd_max_m_s[i] * (1 + RATE_SLACK), t_s);
        worst_update(wa, i, s->qdd_m_s2[i], m->qdd_max_m_s2[i] * (1 + RATE_SLACK), t_s);
        if (err == OG_OK) {
            peak_update(&rep->force_n[i], f[i], t_s, line);
            worst_update(wf, i, f[i], f_lim, t_s);
        }
    }
    return err;
}

/* Upper bound of |F_i| (N) over a motion of duration tf_s with bounds b: |A| |qdd| + |H_c| +
 * |G_i| + friction, with |A|_2 <= m_j |J|^2 + 2 max(m_leg/6) |J| + max(m_c + m_leg/3) (m_j = m_p +
 * sum m_leg/3, dynamics.h), |H_c| <= (m_j |J| + max(m_leg/6)) |J| |c|, |G_i| <= (m_c,i +
 * m_leg,i/2) |g_i| + (m_p + sum m_leg/2) |J| |g|, |viscous| <= Fv |qd_i|, |Coulomb| <= Fs. */
static void force_bound(const og_machine *m, const og_traj_bounds *b, og_real tf_s, og_real fb[3])
{
    const og_real legs = m->leg_mass_kg[0] + m->leg_mass_kg[1] + m->leg_mass_kg[2];
    const og_real mj = m->platform_mass_kg + legs / OG_R(3.0);
    const og_real mg = m->platform_mass_kg + legs / OG_R(2.0);
    const og_real jn = b->jac_norm;
    const og_real *g = m->gravity_m_s2;
    og_real leg6 = 0, diag = 0, qdd2 = 0;

    for (int i = 0; i < 3; i++) {
        leg6 = og_fmax(leg6, og_fabs(m->leg_mass_kg[i]) / OG_R(6.0));
        diag = og_fmax(diag, og_fabs(m->carriage_mass_kg[i] + m->leg_mass_kg[i] / OG_R(3.0)));
        og_real a = b->qdd_m[i] / (tf_s * tf_s);
        qdd2 += a * a;
    }
    og_real a_norm = mj * jn * jn + 2 * leg6 * jn + diag;
    og_real hc = (mj * jn + leg6) * jn * b->bias_m / (tf_s * tf_s);
    og_real gn = og_sqrt(g[0] * g[0] + g[1] * g[1] + g[2] * g[2]);
    for (int i = 0; i < 3; i++) {
        fb[i] = a_norm * og_sqrt(qdd2) + hc +
                og_fabs((m->carriage_mass_kg[i] + m->leg_mass_kg[i] / OG_R(2.0)) * g[i]) +
                og_fabs(mg) * jn * gn + og_fabs(m->viscous_n_s_m[i]) * b->qd_m[i] / tf_s +
                og_fabs(m->coulomb_n[i]);
    }
}

/* Whether a motion entry's bounds prove every sampled check of it passes: joint speed and
 * acceleration within the limits (with half the slack) and the force bound within f_lim. */
static int entry_proven(const og_machine *m, const og_plan_entry *e, og_real f_lim)
{
    const og_traj_bounds *b = &e->traj.bounds;
    og_real tf = e->duration_s, fb[3];

    if (!b->valid || !(tf > 0)) {
        return 0;
    }
    force_bound(m, b, tf, fb);
    for (int i = 0; i < 3; i++) {
        if (!(b->qd_m[i] / tf <= m->qd_max_m_s[i] * (1 + RATE_SLACK / 2) &&
              b->qdd_m[i] / (tf * tf) <= m->qdd_max_m_s2[i] * (1 + RATE_SLACK / 2) &&
              fb[i] <= f_lim * (1 - RATE_SLACK))) {
            return 0;
        }
    }
    return 1;
}

/* Number of uniform coarse samples of a proven entry (k / n, k = 0..n, n <= n_dense). */
static long coarse_count(const og_plan_entry *e, long n_dense)
{
    long n = COARSE_MIN_SAMPLES;
    og_real r = e->length_m * COARSE_SAMPLES_PER_M;
    if (e->traj.kind == OG_TRAJ_ARC) {
        r = og_fmax(r,
                    og_fabs(e->traj.sweep_rad) * OG_R(15.0) / OG_R(8.0) * COARSE_SAMPLES_PER_RAD);
    }
    if (r > (og_real)n) {
        n = r < (og_real)n_dense ? (long)r + 1 : n_dense;
    }
    return n < n_dense ? n : n_dense;
}

int og_plan_check(const og_machine *m, const og_plan *plan, const og_check_options *opt,
                  og_check_report *rep)
{
    og_check_options o;
    og_real f_lim, period;
    og_real f_lims[3];
    int any_failed = 0;

    if (opt != NULL) {
        o = *opt;
    } else {
        og_check_options_defaults(&o);
    }
    if (m == NULL || plan == NULL || rep == NULL || plan->entries == NULL || !(o.bus_load >= 0) ||
        !isfinite(o.bus_load) || !(o.sample_period_s >= 0) || !isfinite(o.sample_period_s)) {
        return OG_EINVAL;
    }
    if (o.max_samples_per_entry <= 0) {
        o.max_samples_per_entry = OG_CHECK_DEFAULT_MAX_SAMPLES;
    }
    if (o.max_samples_per_entry < OG_CHECK_MIN_SAMPLES) {
        o.max_samples_per_entry = OG_CHECK_MIN_SAMPLES;
    }
    period = o.sample_period_s > 0 ? o.sample_period_s : m->servo_period_s;
    f_lim = og_machine_force_limit_n(m);
    for (int i = 0; i < 3; i++) {
        f_lims[i] = f_lim;
    }
    rep->duration_s = plan->duration_s;
    rep->force_limit_n = f_lim;
    rep->bus_load = o.bus_load;
    if (o.bus_load > 1) {
        og_violation v;
        og_violation_set(&v, OG_EINVAL, OG_CONSTRAINT_NONE, -1, o.bus_load, 1);
        report_add(rep, OG_CHECK_BUS_LOAD, OG_EINVAL, 0, &v);
    }
    for (size_t k = 0; k < plan->count; k++) {
        const og_plan_entry *e = &plan->entries[k];
        worst wv, wa, wf;
        if (o.progress != NULL && k % OG_CHECK_PROGRESS_EVERY == 0) {
            o.progress(o.progress_ctx, 1, e->line, plan->entries[plan->count - 1].line);
        }
        og_traj_sample s;
        memset(&wv, 0, sizeof wv);
        memset(&wa, 0, sizeof wa);
        memset(&wf, 0, sizeof wf);
        if (e->err != OG_OK) {
            any_failed = 1;
            continue;
        }
        if (e->kind == OG_PLAN_MOTION && e->duration_s > 0) {
            og_real tf = e->duration_s;
            og_real nr = tf / period;
            long n = nr < (og_real)o.max_samples_per_entry ? (long)nr : o.max_samples_per_entry;
            if ((og_real)n < nr && n < o.max_samples_per_entry) {
                n++; /* ceil */
            }
            if (n < OG_CHECK_MIN_SAMPLES) {
                n = OG_CHECK_MIN_SAMPLES;
            }
            /* Where the bounds prove every check passes, a few samples for the peaks: n
             * uniform and the quintic's two acceleration peaks. */
            long extra = 0;
            if (!o.dense && entry_proven(m, e, f_lim)) {
                n = coarse_count(e, n);
                extra = 2;
            }
            const og_real tau_a = OG_R(0.5) - og_sqrt(OG_R(3.0)) / OG_R(6.0);
            int bad = OG_OK;
            for (long j = 0; j <= n + extra; j++) {
                og_real ts = j == n ? tf : tf * (og_real)j / (og_real)n;
                if (j > n) {
                    ts = tf * (j == n + 1 ? tau_a : 1 - tau_a);
                }
                int err = og_traj_sample_at(m, &e->traj, ts, &s);
                if (err == OG_OK) {
                    err = check_state(m, &s, e->start_s + ts, e->line, f_lim, rep, &wv, &wa, &wf);
                }
                if (err != OG_OK && bad == OG_OK) {
                    og_violation v;
                    bad = err;
                    og_violation_set(&v, err, OG_CONSTRAINT_SINGULAR, -1, 0, 0);
                    v.t_s = e->start_s + ts;
                    report_add(rep, OG_CHECK_PATH, err, e->line, &v);
                }
            }
        } else {
            og_violation v;
            int err = og_kin_check_pose(m, e->hold_m, &v);
            if (err == OG_OK) {
                err = og_plan_rest_sample(m, e->hold_m, &s);
            }
            if (err == OG_OK) {
                err = check_state(m, &s, e->start_s, e->line, f_lim, rep, &wv, &wa, &wf);
            }
            if (err != OG_OK) {
                /* Only an illegal start position can get here unreported: the end of a failed
                 * segment already has its violation. */
                if (!any_failed) {
                    v.t_s = e->start_s;
                    report_add(rep, OG_CHECK_PATH, err, e->line, &v);
                    any_failed = 1;
                }
                continue;
            }
        }
        worst_report(&wv, rep, OG_CHECK_JOINT_SPEED, OG_EJOINTSPEED, OG_CONSTRAINT_JOINT_SPEED,
                     m->qd_max_m_s, e->line);
        worst_report(&wa, rep, OG_CHECK_JOINT_ACCEL, OG_EJOINTACCEL, OG_CONSTRAINT_JOINT_ACCEL,
                     m->qdd_max_m_s2, e->line);
        worst_report(&wf, rep, OG_CHECK_DRIVE_FORCE, OG_EFORCE, OG_CONSTRAINT_NONE, f_lims,
                     e->line);
    }
    report_sort(rep);
    if (rep->n_violations > 0) {
        return rep->violations[0].err;
    }
    return rep->n_dropped > 0 ? OG_EINVAL : OG_OK;
}

int og_program_check(const og_machine *m, const og_gcode_block *blocks, size_t n_blocks,
                     const og_check_options *opt, og_plan *plan, og_check_report *rep)
{
    int err;

    if (rep == NULL) {
        return OG_EINVAL;
    }
    og_check_report_init(rep);
    err = plan_build(m, blocks, n_blocks, plan, rep, opt);
    if (err == OG_EINVAL && rep->n_violations == 0) {
        return OG_EINVAL;
    }
    return og_plan_check(m, plan, opt, rep);
}

const char *og_check_kind_name(enum og_check_kind k)
{
    switch (k) {
    case OG_CHECK_PATH:
        return "path";
    case OG_CHECK_JOINT_SPEED:
        return "joint speed";
    case OG_CHECK_JOINT_ACCEL:
        return "joint acceleration";
    case OG_CHECK_DRIVE_FORCE:
        return "drive force";
    case OG_CHECK_BUS_LOAD:
        return "bus load";
    default:
        return "unknown check";
    }
}

size_t og_check_violation_format(const og_check_violation *cv, char *buf, size_t n)
{
    static const char axes[3] = {'x', 'y', 'z'};
    og_sbuf b;
    const char *unit;

    og_sb_init(&b, buf, buf != NULL ? n : 0);
    if (cv == NULL) {
        return 0;
    }
    if (cv->kind == OG_CHECK_BUS_LOAD) {
        og_sb_puts(&b, "bus load ");
        og_sb_putr(&b, cv->v.value);
        og_sb_puts(&b, " > ");
        og_sb_putr(&b, cv->v.limit);
        return b.len;
    }
    og_sb_puts(&b, "line ");
    og_sb_putu(&b, (uint64_t)(cv->line > 0 ? cv->line : 0));
    og_sb_puts(&b, ": ");
    if (cv->kind == OG_CHECK_PATH) {
        if (cv->v.constraint != OG_CONSTRAINT_NONE && cv->v.constraint != OG_CONSTRAINT_SINGULAR) {
            og_sb_puts(&b, og_constraint_name(cv->v.constraint));
        } else {
            og_sb_puts(&b, og_strerror(cv->err));
        }
        unit = og_constraint_unit(cv->v.constraint);
    } else {
        og_sb_puts(&b, og_check_kind_name(cv->kind));
        unit = cv->kind == OG_CHECK_DRIVE_FORCE ? "N" : og_constraint_unit(cv->v.constraint);
    }
    if (cv->v.axis >= 0 && cv->v.axis < 3) {
        og_sb_puts(&b, ", axis ");
        og_sb_putc(&b, axes[cv->v.axis]);
    }
    if (cv->v.constraint != OG_CONSTRAINT_NONE || cv->kind != OG_CHECK_PATH) {
        if (cv->v.constraint != OG_CONSTRAINT_SINGULAR &&
            cv->v.constraint != OG_CONSTRAINT_FINITE) {
            og_sb_puts(&b, ": ");
            og_sb_putr(&b, cv->v.value);
            if (unit[0] != '\0') {
                og_sb_putc(&b, ' ');
                og_sb_puts(&b, unit);
            }
            og_sb_puts(&b, cv->v.value < cv->v.limit ? " < " : " > ");
            og_sb_putr(&b, cv->v.limit);
            if (unit[0] != '\0') {
                og_sb_putc(&b, ' ');
                og_sb_puts(&b, unit);
            }
        }
    }
    og_sb_puts(&b, " at t = ");
    og_sb_putr(&b, cv->v.t_s);
    og_sb_puts(&b, " s");
    return b.len;
}
