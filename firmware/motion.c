/* motion.c - the motion supervisor: one plan at a time, pauses, controlled stops, the held pose.
 *
 * One supervisor for every build, on a clock of its own types (motion.h): og_real seconds and
 * rates, or in the fixed build integers (og_fx_time, rate in Q1.30, its change in Q16.16 1/s)
 * with the plan's entries compiled at plan time (og_plan_compile_fx), so that the fixed build's
 * step and lead sample, scale and walk the plan without float. */
#include "motion.h"

#include "kinematics.h"
#ifdef OG_REAL_FIXED
#include "fx_traj.h"
#endif

#include <stdbool.h>
#include <string.h>

#ifdef OG_REAL_FIXED
/* ----- the fixed build's clock: og_fx_time, rate Q1.30, rate change Q16.16 1/s ----- */

#define RATE_ONE OG_FX_ONE(30)
#define RATE_DOT_FRAC 16
/* og_fx_time units per second over 2^14: a rate change (Q16 1/s) times a time (Q16 us) is a
 * rate (Q30) once divided by this; a rate over a time, times it, is a rate change. */
#define RATE_TIME_DIV 4000000
/* 2^52 / RATE_TIME_DIV rounded: x / RATE_TIME_DIV = (x / 2^22) (this / 2^30), within 1.4e-10. */
#define RATE_TIME_RECIP 1125899907
/* Times beyond this (og_fx_time, 16.8 s) bring any stop's rate to 0: products are bounded so. */
#define FX_TIME_BOUND ((og_fx_time)1 << 40)

static og_mot_time entry_duration(const og_plan_entry *e)
{
    return e->fx_duration;
}

/* a b / 2^sh rounded to nearest, exact for |a| < 2^63, |b| < 2^31, 1 <= sh <= 62, the result
 * within int64_t: the 96-bit product in two 64-bit halves. */
static int64_t mul_shift(int64_t a, int32_t b, int sh)
{
    const bool neg = (a < 0) != (b < 0);
    const uint64_t ua = a < 0 ? (uint64_t)0 - (uint64_t)a : (uint64_t)a;
    const uint64_t ub = b < 0 ? (uint64_t)0 - (uint64_t)(int64_t)b : (uint64_t)b;
    const uint64_t hi = (ua >> 32) * ub;
    const uint64_t lo = (ua & 0xFFFFFFFFu) * ub + ((uint64_t)1 << (sh - 1));
    const uint64_t q = sh <= 32 ? (hi << (32 - sh)) + (lo >> sh)
                                : (hi + (lo >> 32)) >> (sh - 32);
    return neg ? -(int64_t)q : (int64_t)q;
}

/* x / RATE_TIME_DIV, x = a b (a time and a rate change, or a fall): see RATE_TIME_RECIP. */
static int64_t rate_time(int64_t a, int32_t b)
{
    return mul_shift(mul_shift(a, b, 22), RATE_TIME_RECIP, 30);
}

/* Program time over a period dt at a rate going from r to rn (trapezoid); exact at rate 1. */
static og_mot_time clock_span(og_fx_time dt, og_mot_rate r, og_mot_rate rn)
{
    if (r == RATE_ONE && rn == RATE_ONE) {
        return dt;
    }
    return mul_shift(dt, r + rn, 31); /* r + rn < 2^31 unless both are 1 */
}

static void clock_add(og_mot *mo, og_mot_time dt)
{
    mo->tau += dt;
}

/* a / b rounded to nearest, b > 0. */
static int64_t div_round(int64_t a, int64_t b)
{
    return a >= 0 ? (a + b / 2) / b : -((-a + b / 2) / b);
}

/* The fixed-point sample fs as og_traj_sample: fx only (og_traj_sample_fill_real gives the
 * og_real fields to whoever needs them). */
static void sample_of_fx(const og_fx_sample *fs, og_traj_sample *s)
{
    s->fx = *fs;
    s->fx_ok = true;
}

/* At rest where entry e holds: its compiled pose and joints. */
static int fx_rest(const og_plan_entry *e, og_fx_sample *fs)
{
    if (!e->fx_ok) {
        return OG_EINVAL;
    }
    memset(fs, 0, sizeof *fs);
    for (int i = 0; i < 3; i++) {
        fs->p[i] = e->fx_hold_p[i];
        fs->q[i] = e->fx_hold_q[i];
    }
    return OG_OK;
}

/* Entry e's motion at t into it, from its form compiled at plan time; prev: its sample a period
 * (mo->ff_dt) before, or NULL (og_fx_traj_sample_after: a joint move's MGD and J start from it). */
static int fx_motion(const og_mot *mo, const og_plan_entry *e, og_mot_time t,
                     const og_fx_sample *prev, og_fx_sample *fs)
{
    return e->fx_ok ? og_fx_traj_sample_after(&mo->fx_kin, &e->fx, t, prev, mo->ff_dt_q32_s, fs)
                    : OG_EINVAL;
}

static int entry_rest(const og_mot *mo, const og_machine *m, const og_plan_entry *e,
                      og_traj_sample *s)
{
    (void)mo;
    (void)m;
    og_fx_sample fs;
    const int err = fx_rest(e, &fs);
    if (err == OG_OK) {
        sample_of_fx(&fs, s);
    }
    return err;
}

static int entry_motion(const og_mot *mo, const og_machine *m, const og_plan_entry *e,
                        og_mot_time t, og_traj_sample *s)
{
    (void)m;
    og_fx_sample fs;
    const int err = fx_motion(mo, e, t, NULL, &fs);
    if (err == OG_OK) {
        sample_of_fx(&fs, s);
    }
    return err;
}

/* The stop's next clock rate (motion.h): the fastest fall of r keeping every axis within its
 * joint acceleration limit, given the plan's q' and q'' at the current time; the fall in
 * Q16.16 1/s, (qdd_max - r^2 |q''|) (Q20) over |q'| (Q26). */
static og_mot_rate stop_next_rate(const og_mot *mo, const og_machine *m, const og_traj_sample *s,
                                  og_mot_rate r, og_mot_time dt)
{
    (void)m;
    const int64_t r2 = og_fx_rshift64((int64_t)r * r, 30);
    bool moving = false;
    int64_t fall = 0;
    for (int i = 0; i < 3; i++) {
        const int64_t v = s->fx.qd[i] < 0 ? -(int64_t)s->fx.qd[i] : s->fx.qd[i];
        if (v > 0) {
            const int64_t qdd = s->fx.qdd[i] < 0 ? -(int64_t)s->fx.qdd[i] : s->fx.qdd[i];
            const int64_t room = (int64_t)mo->qdd_max_fx[i] - og_fx_rshift64(r2 * qdd, 30);
            const int64_t a = og_fx_div(room * ((int64_t)1 << 22), (int32_t)v);
            if (!moving || a < fall) {
                fall = a;
            }
            moving = true;
        }
    }
    if (!moving) {
        return 0; /* no axis moves: stopped */
    }
    const int64_t fall_min = (int64_t)(OG_MOT_STOP_RATE_MIN_1_S * (1 << RATE_DOT_FRAC));
    if (fall < fall_min) {
        fall = fall_min;
    }
    const int64_t next = (int64_t)r - rate_time(dt < FX_TIME_BOUND ? dt : FX_TIME_BOUND,
                                                (int32_t)fall);
    return next > 0 ? (og_mot_rate)next : 0;
}

/* The rate's change over a period dt from r to rn. */
static og_mot_rate_dot rate_dot(og_mot_rate r, og_mot_rate rn, og_fx_time dt)
{
    if (rn == r) {
        return 0; /* the running plan's every period: no division */
    }
    int64_t num = ((int64_t)rn - r) * RATE_TIME_DIV;
    int64_t den = dt;
    while (den > INT32_MAX) {
        den >>= 1;
        num /= 2;
    }
    return og_fx_div(num, (int32_t)den);
}

/* The plan's state s at a clock running at rate r, changing at rd, into d:
 *   qd = q' r,  qdd = q'' r^2 + q' rd  (likewise p), in the fixed formats only (as
 * sample_of_fx). At r = 1, rd = 0 it is s itself. */
static void scale_sample(const og_traj_sample *s, og_mot_rate r, og_mot_rate_dot rd,
                         og_traj_sample *d)
{
    if (r == RATE_ONE && rd == 0) {
        *d = *s;
        return;
    }
    const int64_t r2 = og_fx_rshift64((int64_t)r * r, 30);
    og_fx_sample f = s->fx;
    for (int i = 0; i < 3; i++) {
        /* Q26 x Q30 >> 30; Q20 x Q30 >> 30 + Q26 x Q16 >> 22. */
        f.pd[i] = og_fx_round32((int64_t)s->fx.pd[i] * r, 30);
        f.pdd[i] = og_fx_sat32(og_fx_rshift64(s->fx.pdd[i] * r2, 30) +
                               og_fx_rshift64((int64_t)s->fx.pd[i] * rd, 22));
        f.qd[i] = og_fx_round32((int64_t)s->fx.qd[i] * r, 30);
        f.qdd[i] = og_fx_sat32(og_fx_rshift64(s->fx.qdd[i] * r2, 30) +
                               og_fx_rshift64((int64_t)s->fx.qd[i] * rd, 22));
    }
    sample_of_fx(&f, d);
}

/* The rate lead ahead of r0 changing at rd, held (floored at 0, where the plan's clock stops:
 * at rest), and the program time it covers. */
static void lead_clock(og_mot_rate r0, og_mot_rate_dot rd, og_fx_time lead, og_mot_rate *r1,
                       og_mot_rate_dot *rd1, og_mot_time *dtau)
{
    if (rd == 0) {
        *r1 = r0;
        *rd1 = 0;
        *dtau = clock_span(lead, r0, r0);
        return;
    }
    const int64_t r = (int64_t)r0 + rate_time(lead < FX_TIME_BOUND ? lead : FX_TIME_BOUND, rd);
    if (r <= 0) {
        /* r0^2 / (-2 rd): Q30 r0^2 over Q16 rd, in og_fx_time. */
        const int64_t r0sq = og_fx_rshift64((int64_t)r0 * r0, 30);
        *dtau = rd < 0 ? div_round(r0sq * (RATE_TIME_DIV / 2), -(int64_t)rd) : 0;
        *r1 = 0;
        *rd1 = 0;
        return;
    }
    *r1 = (og_mot_rate)(r > RATE_ONE ? RATE_ONE : r);
    *rd1 = rd;
    *dtau = clock_span(lead, r0, *r1);
}
#else
/* ----- the og_real clock: seconds, rate 1 running ----- */

#define RATE_ONE ((og_real)1)

/* Joint speeds below this (m/s) do not bound the stop's deceleration. */
#define STOP_SPEED_FLOOR_M_S 1e-9

static og_mot_time entry_duration(const og_plan_entry *e)
{
    return e->duration_s;
}

static og_mot_time clock_span(og_mot_time dt, og_mot_rate r, og_mot_rate rn)
{
    return dt * (r + rn) / 2;
}

/* Add dt to the clock (tau + tau_lo_s), compensated (Kahan): in a long entry (a dwell of
 * hours) a float tau alone would stop moving once the period is below half its ulp. */
static void clock_add(og_mot *mo, og_mot_time dt)
{
    const og_real y = dt - mo->tau_lo_s;
    const og_real t = mo->tau + y;
    mo->tau_lo_s = (t - mo->tau) - y;
    mo->tau = t;
}

static int entry_rest(const og_mot *mo, const og_machine *m, const og_plan_entry *e,
                      og_traj_sample *s)
{
    (void)mo;
    return og_plan_rest_sample(m, e->hold_m, s);
}

static int entry_motion(const og_mot *mo, const og_machine *m, const og_plan_entry *e,
                        og_mot_time t, og_traj_sample *s)
{
    (void)mo;
    return og_traj_sample_at(m, &e->traj, t, s);
}

/* The stop's next clock rate (motion.h): the fastest fall of r keeping every axis within its
 * joint acceleration limit, given the plan's q' and q'' (per program time) at the current time. */
static og_mot_rate stop_next_rate(const og_mot *mo, const og_machine *m, const og_traj_sample *s,
                                  og_mot_rate r, og_mot_time dt)
{
    (void)mo;
    bool moving = false;
    og_real fall = 0;
    for (int i = 0; i < 3; i++) {
        og_real v = og_fabs(s->qd_m_s[i]);
        if (v > (og_real)STOP_SPEED_FLOOR_M_S) {
            og_real a = (m->qdd_max_m_s2[i] - r * r * og_fabs(s->qdd_m_s2[i])) / v;
            if (!moving || a < fall) {
                fall = a;
            }
            moving = true;
        }
    }
    if (!moving) {
        return 0; /* no axis moves: stopped */
    }
    if (fall < (og_real)OG_MOT_STOP_RATE_MIN_1_S) {
        fall = (og_real)OG_MOT_STOP_RATE_MIN_1_S;
    }
    og_real next = r - fall * dt;
    return next > 0 ? next : 0;
}

static og_mot_rate_dot rate_dot(og_mot_rate r, og_mot_rate rn, og_mot_time dt)
{
    return (rn - r) / dt;
}

/* The plan's state s at a clock running at rate r, changing at rd (1/s), into d:
 *   qd = q' r,  qdd = q'' r^2 + q' rd  (likewise p). At r = 1, rd = 0 it is s itself. */
static void scale_sample(const og_traj_sample *s, og_mot_rate r, og_mot_rate_dot rd,
                         og_traj_sample *d)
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
}

/* The rate lead ahead of r0 changing at rd, held (floored at 0, where the plan's clock stops:
 * at rest), and the program time it covers. */
static void lead_clock(og_mot_rate r0, og_mot_rate_dot rd, og_mot_time lead, og_mot_rate *r1,
                       og_mot_rate_dot *rd1, og_mot_time *dtau)
{
    og_real r = r0 + rd * lead;
    *dtau = lead * (r0 + r) / 2;
    *rd1 = rd;
    if (r <= 0) {
        *dtau = rd < 0 ? r0 * r0 / (-2 * rd) : 0;
        r = 0;
        *rd1 = 0;
    }
    *r1 = r;
}
#endif

/* The plan's own state (derivatives with respect to program time) at t into entry e. */
static int sample_entry(const og_mot *mo, const og_machine *m, const og_plan_entry *e,
                        og_mot_time t, og_traj_sample *s)
{
    if (e->kind == OG_PLAN_MOTION) {
        return entry_motion(mo, m, e, t, s);
    }
    return entry_rest(mo, m, e, s);
}

/* Where on the plan a time falls (plan_point_at): in a motion, at rest (a dwell, a pause, the
 * END), at a motion's end (at rest there). */
enum { POINT_MOTION = 0, POINT_REST = 1, POINT_MOTION_END = 2 };

typedef struct plan_point {
    size_t entry;
    og_mot_time tau; /* time into entry */
    int kind;
} plan_point;

/* The point tau after the start of entry k: past the motions and dwells that are over; a pause,
 * the END or the last entry holds at rest; while stopping, a motion that does not flow into the
 * next is not passed (the stop ends at its end). */
static void plan_point_at(const og_mot *mo, size_t k, og_mot_time tau, bool stopping,
                          plan_point *pt)
{
    for (;;) {
        const og_plan_entry *e = &mo->plan->entries[k];
        const og_mot_time duration = entry_duration(e);
        const bool over = tau >= duration;
        if (e->kind == OG_PLAN_PAUSE || e->kind == OG_PLAN_END || k + 1 >= mo->plan->count ||
            (e->kind == OG_PLAN_MOTION && over && stopping && !e->flows)) {
            pt->kind = e->kind == OG_PLAN_MOTION ? POINT_MOTION_END : POINT_REST;
            break;
        }
        if (!over) {
            pt->kind = e->kind == OG_PLAN_MOTION ? POINT_MOTION : POINT_REST;
            break;
        }
        tau -= duration;
        k++;
    }
    pt->entry = k;
    pt->tau = tau;
}

#ifdef OG_REAL_FIXED
/* The plan's own state at pt in the fixed formats (a motion's end at rest: its end pose); prev
 * as fx_motion's, for a point in a motion. */
static int point_fx(const og_mot *mo, const plan_point *pt, const og_fx_sample *prev,
                    og_fx_sample *fs)
{
    const og_plan_entry *e = &mo->plan->entries[pt->entry];
    if (pt->kind == POINT_REST) {
        return fx_rest(e, fs);
    }
    const int err = pt->kind == POINT_MOTION ? fx_motion(mo, e, pt->tau, prev, fs)
                                             : fx_motion(mo, e, e->fx_duration, NULL, fs);
    if (err == OG_OK && pt->kind == POINT_MOTION_END) {
        og_fx_sample_zero_rates(fs);
    }
    return err;
}
#endif

/* The plan's own state at pt (a motion's end at rest: its end pose). */
static int point_sample(const og_mot *mo, const og_machine *m, const plan_point *pt,
                        og_traj_sample *s)
{
#ifdef OG_REAL_FIXED
    (void)m;
    og_fx_sample fs;
    const int err = point_fx(mo, pt, NULL, &fs);
    if (err == OG_OK) {
        sample_of_fx(&fs, s);
    }
    return err;
#else
    const og_plan_entry *e = &mo->plan->entries[pt->entry];
    if (pt->kind == POINT_REST) {
        return entry_rest(mo, m, e, s);
    }
    const og_mot_time t = pt->kind == POINT_MOTION ? pt->tau : entry_duration(e);
    const int err = entry_motion(mo, m, e, t, s);
    if (err == OG_OK && pt->kind == POINT_MOTION_END) {
        og_traj_sample_zero_rates(s);
    }
    return err;
#endif
}

#ifdef OG_REAL_FIXED
/* ----- og_mot_step_ff_fx's samples, kept from period to period ----- */

static void ff_clear(og_mot *mo)
{
    mo->ff_count = 0;
}

static unsigned ff_slot(const og_mot *mo, unsigned j)
{
    const unsigned i = mo->ff_base + j;
    return i >= OG_MOT_FF_NODES ? i - OG_MOT_FF_NODES : i;
}

/* True when node n was sampled at pt (at rest too: the nodes are one period apart in time). */
static bool node_is(const og_mot_node *n, const plan_point *pt)
{
    return n->entry == pt->entry && n->tau == pt->tau && n->kind == pt->kind;
}

/* Append the sample at pt as the next node (ff_count < OG_MOT_FF_NODES): have when the caller
 * took it already, else sampled into the node; inside a motion a period after the last node of
 * the same motion, from that node (point_fx's prev). */
static int ff_append(og_mot *mo, const plan_point *pt, const og_fx_sample *have)
{
    og_mot_node *n = &mo->ff_node[ff_slot(mo, mo->ff_count)];
    if (have != NULL) {
        n->s = *have;
    } else {
        const og_mot_node *last =
            mo->ff_count > 0 ? &mo->ff_node[ff_slot(mo, mo->ff_count - 1)] : NULL;
        const bool after = last != NULL && last->kind == POINT_MOTION &&
                           last->entry == pt->entry && pt->tau - last->tau == mo->ff_dt;
        const int err = point_fx(mo, pt, after ? &last->s : NULL, &n->s);
        if (err != OG_OK) {
            return err;
        }
    }
    n->entry = pt->entry;
    n->tau = pt->tau;
    n->kind = pt->kind;
    mo->ff_count++;
    mo->ff_taken++;
    return OG_OK;
}

/* At a run's start (og_mot_start, og_mot_resume: at rest, in the period before the run's
 * first), the nodes of its first k periods but the last, for the lead og_mot_step_ff_fx last
 * ran with: the run's first period then samples only k periods ahead, as every later one. first:
 * the sample at the start when the caller took it (NULL: taken here). Nothing kept when the
 * lead is not known yet or a sample fails (the first period then takes all k + 1). */
static void ff_prefill(og_mot *mo, const og_fx_sample *first)
{
    ff_clear(mo);
    for (int j = 0; j < mo->ff_k; j++) {
        plan_point pt;
        plan_point_at(mo, mo->entry, mo->tau + (og_mot_time)j * mo->ff_dt, false, &pt);
        const bool is_first = j == 0 && first != NULL && pt.entry == mo->entry &&
                              pt.tau == mo->tau && pt.kind != POINT_MOTION_END;
        if (ff_append(mo, &pt, is_first ? first : NULL) != OG_OK) {
            ff_clear(mo);
            return;
        }
    }
}

/* This period's sample while the plan runs at rate 1: the node an earlier period kept for it
 * (after dropping the period before's), or a new one, the first of the kept nodes. */
static int ff_step_sample(og_mot *mo, og_traj_sample *s)
{
    const og_plan_entry *e = &mo->plan->entries[mo->entry];
    const plan_point pt = {mo->entry, mo->tau,
                           e->kind == OG_PLAN_MOTION ? POINT_MOTION : POINT_REST};
    if (mo->ff_count >= 2 && node_is(&mo->ff_node[ff_slot(mo, 1)], &pt)) {
        mo->ff_base = ff_slot(mo, 1);
        mo->ff_count--;
    }
    if (mo->ff_count == 0 || !node_is(&mo->ff_node[mo->ff_base], &pt)) {
        ff_clear(mo);
        const int err = ff_append(mo, &pt, NULL);
        if (err != OG_OK) {
            return err;
        }
    }
    sample_of_fx(&mo->ff_node[mo->ff_base].s, s);
    return OG_OK;
}
#endif

/* Go idle holding the pose of s (at rest). */
static void go_idle(og_mot *mo, const og_traj_sample *s, enum og_mot_end how)
{
#ifdef OG_REAL_FIXED
    og_traj_sample r = *s;
    og_traj_sample_fill_real(&r);
    s = &r;
    mo->hold_fx_ok = s->fx_ok;
    for (int i = 0; i < 3; i++) {
        mo->hold_fx_p[i] = s->fx.p[i];
        mo->hold_fx_q[i] = s->fx.q[i];
    }
#endif
    for (int i = 0; i < 3; i++) {
        mo->hold_p_m[i] = s->p_m[i];
        mo->hold_q_m[i] = s->q_m[i];
    }
    mo->state = OG_MOT_IDLE;
    mo->plan = NULL;
    mo->entry = 0;
    mo->tau = 0;
    mo->tau_lo_s = 0;
    mo->rate = RATE_ONE;
#ifdef OG_REAL_FIXED
    ff_clear(mo);
#endif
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
#ifdef OG_REAL_FIXED
    /* The fixed clock's constants: the geometry and the stop's limits. */
    og_fx_kin_model k;
    og_fx_acc qdd_max[3];
    bool fits = og_fx_kin_model_init(m, &k) == OG_OK;
    for (int i = 0; i < 3; i++) {
        qdd_max[i] = og_fx_from_real(m->qdd_max_m_s2[i], OG_FX_ACC_FRAC, &fits);
    }
    if (!fits) {
        return OG_EINVAL;
    }
#endif
    memset(mo, 0, sizeof(*mo));
    mo->state = OG_MOT_IDLE;
    mo->rate = RATE_ONE;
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
    mo->fx_kin = k;
    bool ok = err == OG_OK;
    for (int i = 0; i < 3; i++) {
        mo->qdd_max_fx[i] = qdd_max[i];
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
#ifdef OG_REAL_FIXED
    if (!plan->fx_ok) {
        return OG_EINVAL;
    }
#endif
    if (mo->state != OG_MOT_IDLE) {
        return OG_EFAULT;
    }
    /* The first entry's start must be the pose held. */
    og_traj_sample s0;
    if (sample_entry(mo, m, &plan->entries[0], 0, &s0) != OG_OK) {
        return OG_EINVAL;
    }
#ifdef OG_REAL_FIXED
    og_traj_sample_fill_real(&s0);
#endif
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
    mo->tau = 0;
    mo->tau_lo_s = 0;
    mo->rate = RATE_ONE;
    mo->state = OG_MOT_RUNNING;
#ifdef OG_REAL_FIXED
    /* A new plan: nothing kept from the last one's entries; its first periods' nodes, the
     * start's own sample (the entry's at time 0) first. */
    ff_prefill(mo, &s0.fx);
#endif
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
#ifdef OG_REAL_FIXED
    ff_prefill(mo, NULL);
#endif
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
            mo->tau = 0;
            mo->tau_lo_s = 0;
            if (stopping) {
                idle_at_entry(mo, m, e, OG_MOT_END_STOPPED);
            } else {
                mo->state = OG_MOT_PAUSED;
            }
            return;
        }
        const og_mot_time duration = entry_duration(e);
        if (mo->tau < duration) {
            return;
        }
        /* A stop ends at a motion's end, at rest; a blended motion flows into the next one. */
        if (stopping && !(e->kind == OG_PLAN_MOTION && e->flows)) {
            idle_at_entry(mo, m, e, OG_MOT_END_STOPPED);
            return;
        }
        /* The clock is the time into the running entry: it stays small (a float keeps the
         * period's microseconds over a program of days; the fixed clock is exact). */
        mo->tau -= duration; /* exact: tau is within an ulp or so of the duration */
        clock_add(mo, 0);
        mo->entry++;
    }
}

/* og_mot_step on the supervisor's clock (m unused by the fixed build's); keep (the fixed
 * build's og_mot_step_ff_fx): this period's sample from the kept nodes while running. */
static int mot_step(og_mot *mo, const og_machine *m, og_mot_time dt, bool keep,
                    og_traj_sample *d)
{
    int err = OG_OK;
    og_traj_sample s;

    if (mo->state == OG_MOT_RUNNING || mo->state == OG_MOT_STOPPING) {
        if (mo->state == OG_MOT_STOPPING && mo->rate <= 0) {
            /* The stop is complete: hold the pose reached. */
            err = sample_entry(mo, m, &mo->plan->entries[mo->entry], mo->tau, &s);
            go_idle(mo, err == OG_OK ? &s : &mo->last, OG_MOT_END_STOPPED);
        } else {
            resolve_entries(mo, m);
        }
    }
    if (mo->state == OG_MOT_STOPPING && mo->plan->entries[mo->entry].kind != OG_PLAN_MOTION) {
        /* Stopping during a dwell: already at rest. */
        if ((err = sample_entry(mo, m, &mo->plan->entries[mo->entry], mo->tau, &s)) != OG_OK) {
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
        /* Running at rate 1 the plan's sample is the desired state itself: taken into d. */
        const bool as_is = mo->state == OG_MOT_RUNNING && mo->rate == RATE_ONE;
        og_traj_sample *at = as_is ? d : &s;
#ifdef OG_REAL_FIXED
        if (keep && mo->state == OG_MOT_RUNNING) {
            err = ff_step_sample(mo, at);
        } else {
            ff_clear(mo);
            err = sample_entry(mo, m, &mo->plan->entries[mo->entry], mo->tau, at);
        }
#else
        (void)keep;
        err = sample_entry(mo, m, &mo->plan->entries[mo->entry], mo->tau, at);
#endif
        if (err == OG_OK) {
            const og_mot_rate r = mo->rate;
            const og_mot_rate r_next =
                mo->state == OG_MOT_STOPPING ? stop_next_rate(mo, m, at, r, dt) : RATE_ONE;
            const og_mot_rate_dot rd = rate_dot(r, r_next, dt);
            mo->last_on_plan = true;
            mo->last_entry = mo->entry;
            mo->last_tau = mo->tau;
            mo->last_rate = r;
            mo->last_rate_dot = rd;
            /* The plan's state at the scaled clock (at rate 1, the plan's own). */
            if (!as_is) {
                scale_sample(&s, r, rd, d);
            }
            clock_add(mo, clock_span(dt, r, r_next));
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

/* og_mot_lead on the supervisor's clock, lead > 0, after a sample on the plan. */
static int mot_lead(const og_mot *mo, const og_machine *m, og_mot_time lead, og_traj_sample *ff)
{
    og_mot_rate r1;
    og_mot_rate_dot rd;
    og_mot_time dtau;
    lead_clock(mo->last_rate, mo->last_rate_dot, lead, &r1, &rd, &dtau);
    plan_point pt;
    plan_point_at(mo, mo->last_entry, mo->last_tau + dtau, mo->state == OG_MOT_STOPPING, &pt);
    og_traj_sample s;
    const int err = point_sample(mo, m, &pt, &s);
    if (err != OG_OK) {
        return err;
    }
    if (pt.kind != POINT_MOTION) {
        *ff = s;
        return OG_OK;
    }
    scale_sample(&s, r1, rd, ff);
    return OG_OK;
}

#ifdef OG_REAL_FIXED
int og_mot_step_fx(og_mot *mo, og_fx_time dt, og_traj_sample *d)
{
    if (mo == NULL || d == NULL || dt <= 0) {
        return OG_EINVAL;
    }
    return mot_step(mo, NULL, dt, false, d);
}

int og_mot_step(og_mot *mo, const og_machine *m, og_real dt_s, og_traj_sample *d)
{
    og_fx_time dt;
    if (mo == NULL || m == NULL || d == NULL || !isfinite(dt_s) || !(dt_s > 0) ||
        og_fx_traj_time_from_s(dt_s, &dt) != OG_OK) {
        return OG_EINVAL;
    }
    const int err = og_mot_step_fx(mo, dt, d);
    og_traj_sample_fill_real(d);
    return err;
}

int og_mot_lead_fx(const og_mot *mo, og_fx_time lead, og_traj_sample *ff)
{
    if (mo == NULL || ff == NULL) {
        return OG_EINVAL;
    }
    *ff = mo->last;
    if (lead < 0) {
        return OG_EINVAL;
    }
    if (!mo->last_on_plan || mo->plan == NULL || lead == 0) {
        return OG_OK;
    }
    return mot_lead(mo, NULL, lead, ff);
}

int og_mot_step_ff_fx(og_mot *mo, og_fx_time dt, og_fx_time lead, og_traj_sample *d,
                      og_traj_sample *ff)
{
    if (mo == NULL || d == NULL || ff == NULL || dt <= 0) {
        return OG_EINVAL;
    }
    /* The lead's nodes and weights, for this dt and lead (none for a lead of 0 or too long). */
    if (dt != mo->ff_dt || lead != mo->ff_lead) {
        mo->ff_dt = dt;
        /* Q16 us to Q0.32 s: dt 2^16 / 10^6, once per change of dt (from 1 s on saturated,
         * which og_fx_traj_sample_after takes as too long to start from the last node). */
        const uint64_t q32 = ((uint64_t)dt << 16) / 1000000u;
        mo->ff_dt_q32_s =
            dt < ((og_fx_time)1000000 << OG_FX_TIME_FRAC) ? (uint32_t)q32 : UINT32_MAX;
        mo->ff_lead = lead;
        if (og_fx_lead_weights(dt, lead, OG_MOT_FF_NODES - 1, &mo->ff_k, mo->ff_w) != OG_OK) {
            mo->ff_k = 0;
        }
        mo->ff_near = 0;
        for (int j = 1; j < 3; j++) {
            mo->ff_near = mo->ff_w[j] > mo->ff_w[mo->ff_near] ? j : mo->ff_near;
        }
        ff_clear(mo);
    }
    mo->ff_taken = 0;
    const bool keep = mo->ff_k > 0;
    const int err = mot_step(mo, NULL, dt, keep, d);
    if (err != OG_OK) {
        *ff = mo->last;
        return err;
    }
    if (!keep || mo->state != OG_MOT_RUNNING || !mo->last_on_plan) {
        ff_clear(mo);
        return og_mot_lead_fx(mo, lead, ff);
    }
    /* Running at rate 1: the nodes up to k periods ahead (one new one per period once kept),
     * each where the plan is at j dt after this period's sample. */
    const og_mot_node *n0 = &mo->ff_node[mo->ff_base];
    while (mo->ff_count <= (unsigned)mo->ff_k) {
        plan_point pt;
        plan_point_at(mo, n0->entry, n0->tau + (og_mot_time)mo->ff_count * dt, false, &pt);
        const int e = ff_append(mo, &pt, NULL);
        if (e != OG_OK) {
            ff_clear(mo);
            *ff = mo->last;
            return e;
        }
    }
    /* Interpolated only where the lead and the three nodes are in one motion and between two
     * knots of its profile, where the plan is smooth; across an entry's start or end (a rest,
     * a jump of the acceleration from or to 0) or a knot (a jump of the path acceleration) the
     * exact lead, as og_mot_lead_fx has it: the servo's friction and integral restore key on the
     * feedforward's rates, and a stick-slip at a slow feed on when they start and stop. */
    const unsigned k = (unsigned)mo->ff_k;
    const og_mot_node *first = &mo->ff_node[ff_slot(mo, k - 2)];
    const og_mot_node *last = &mo->ff_node[ff_slot(mo, k)];
    plan_point at;
    plan_point_at(mo, n0->entry, n0->tau + lead, false, &at);
    if (at.kind != POINT_MOTION || first->kind != POINT_MOTION || last->kind != POINT_MOTION ||
        first->entry != at.entry || last->entry != at.entry ||
        og_fx_traj_knot_between(&mo->plan->entries[at.entry].fx, first->tau, last->tau)) {
        return og_mot_lead_fx(mo, lead, ff);
    }
    /* The joint state interpolated; the Cartesian one that of the node weighing most (the
     * lead's own at a whole number of periods; the servo takes none of it). */
    ff->fx = mo->ff_node[ff_slot(mo, k - 2 + (unsigned)mo->ff_near)].s;
    ff->fx_ok = true;
    og_fx_sample_interp_joint(mo->ff_w, &first->s, &mo->ff_node[ff_slot(mo, k - 1)].s, &last->s,
                              &ff->fx);
    return OG_OK;
}

int og_mot_step_ff(og_mot *mo, const og_machine *m, og_real dt_s, og_real lead_s,
                   og_traj_sample *d, og_traj_sample *ff)
{
    og_fx_time dt, lead;
    if (mo == NULL || m == NULL || d == NULL || ff == NULL || !isfinite(dt_s) || !(dt_s > 0) ||
        og_fx_traj_time_from_s(dt_s, &dt) != OG_OK || !isfinite(lead_s) || lead_s < 0 ||
        og_fx_traj_time_from_s(lead_s, &lead) != OG_OK) {
        return OG_EINVAL;
    }
    const int err = og_mot_step_ff_fx(mo, dt, lead, d, ff);
    og_traj_sample_fill_real(d);
    og_traj_sample_fill_real(ff);
    return err;
}

int og_mot_lead(const og_mot *mo, const og_machine *m, og_real lead_s, og_traj_sample *ff)
{
    if (mo == NULL || m == NULL || ff == NULL) {
        return OG_EINVAL;
    }
    og_fx_time lead;
    if (!isfinite(lead_s) || lead_s < 0 || og_fx_traj_time_from_s(lead_s, &lead) != OG_OK) {
        *ff = mo->last;
        og_traj_sample_fill_real(ff);
        return OG_EINVAL;
    }
    const int err = og_mot_lead_fx(mo, lead, ff);
    og_traj_sample_fill_real(ff);
    return err;
}

og_real og_mot_last_tau_s(const og_mot *mo)
{
    return mo != NULL ? og_fx_to_real(mo->last_tau, OG_FX_TIME_FRAC) * OG_R(1e-6) : 0;
}
#else
int og_mot_step(og_mot *mo, const og_machine *m, og_real dt_s, og_traj_sample *d)
{
    if (mo == NULL || m == NULL || d == NULL || !isfinite(dt_s) || !(dt_s > 0)) {
        return OG_EINVAL;
    }
    return mot_step(mo, m, dt_s, false, d);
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
    return mot_lead(mo, m, lead_s, ff);
}

og_real og_mot_last_tau_s(const og_mot *mo)
{
    return mo != NULL ? mo->last_tau : 0;
}

int og_mot_step_ff(og_mot *mo, const og_machine *m, og_real dt_s, og_real lead_s,
                   og_traj_sample *d, og_traj_sample *ff)
{
    if (d == NULL || ff == NULL) {
        return OG_EINVAL;
    }
    const int err = og_mot_step(mo, m, dt_s, d);
    const int lerr = og_mot_lead(mo, m, lead_s, ff);
    return err != OG_OK ? err : lerr;
}
#endif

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
    plan->fx_ok = og_fx_kin_model_init(m, &k) == OG_OK && og_plan_compile_fx(&k, plan, e) == OG_OK &&
                  og_plan_compile_fx(&k, plan, end) == OG_OK;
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
