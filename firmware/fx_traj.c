/* fx_traj.c - a motion compiled into Q formats and sampled with integer arithmetic only
 * (fx_traj.h).
 *
 * Per sample: tau = t / t_f (one 32 x 32 multiply by the normalised reciprocal), the quintic law
 * in Q1.30 by Horner from the nearer end (r(1 - tau) = 1 - r(tau), so the end is exact), the
 * path at the fraction r, its derivatives as r', r'' times the rate factors (the high word of one
 * product each). A profile finds its interval by bisection over the knot times, u =
 * (t - t_k) / T_k the same way, then s, v, a along the path. No division, no square root, no
 * float; only og_fx_traj_compile and og_fx_traj_time_from_s use og_real (host side).
 */
#include "fx_traj.h"

#include <stddef.h>

#define ONE30 ((int32_t)1 << 30)
/* An og_fx_arclen times an og_fx_unit back to og_fx_len. */
#define S_TO_LEN (OG_FX_ARCLEN_FRAC + OG_FX_UNIT_FRAC - OG_FX_LEN_FRAC)

/* ----- integer helpers (per sample) ----- */

/* round(a b / 2^sh) for sh in 0..62, from the exact 96-bit product: a = hi 2^32 + lo, lo
 * unsigned. Where the result does not fit int64_t it wraps modulo 2^64 (the angles rely on the
 * low 32 bits only). */
static int64_t mul_wide(int64_t a, int32_t b, int sh)
{
    const int64_t hi = (a >> 32) * b;
    const int64_t lo = (int64_t)(uint32_t)a * b; /* |lo| < 2^63 - 2^32 */

    if (sh <= 32) {
        const uint64_t low = (uint64_t)(sh > 0 ? og_fx_rshift64(lo, sh) : lo);
        return (int64_t)(((uint64_t)hi << (32 - sh)) + low);
    }
    /* sh > 32: the low 32 bits of lo cannot change the rounded quotient (the rounding constant
     * 2^(sh - 1) is a multiple of 2^32). */
    return og_fx_rshift64(hi + (lo >> 32), sh - 32);
}

/* round(a b / 2^32): a law's rate times a rate factor (fx_traj.h: the products stay below 2^30
 * in magnitude, no saturation needed). */
static int32_t mul_hi(int32_t a, int32_t b)
{
    return (int32_t)og_fx_rshift64((int64_t)a * b, 32);
}

/* in (int64_t) times a geometric factor, rounded and saturated. */
static int32_t coef_apply_wide(og_fx_traj_coef c, int64_t in)
{
    return og_fx_sat32(mul_wide(in, c.m, c.sh));
}

/* x / T in Q1.30 for 0 <= x, T > 0 through the reciprocal r of T: 0 at x <= 0, exactly 1 from
 * x >= T on. */
static int32_t fraction_of(og_fx_time x, og_fx_time T, og_fx_traj_recip r)
{
    if (x <= 0) {
        return 0;
    }
    if (x >= T) {
        return ONE30;
    }
    /* x < T: x / 2^sh < 2^31. */
    const uint32_t xn = (uint32_t)(r.sh > 0 ? og_fx_rshift64(x, r.sh) : x << -r.sh);
    const uint32_t f = (uint32_t)(((uint64_t)xn * r.m + ((uint64_t)1 << 31)) >> 32);
    return f > (uint32_t)ONE30 ? ONE30 : (int32_t)f;
}

/* The quintic law at tau (Q1.30, 0..1): r (Q1.30), r' (Q1.30, at most 1.875), r'' (Q3.28, at
 * most 5.78). Horner from the nearer end x = min(tau, 1 - tau); r' = 30 (tau (1 - tau))^2,
 * r'' = 60 tau (1 - tau) (1 - 2 tau). */
static void quintic(int32_t tau, int32_t *r, int32_t *dr, int32_t *ddr)
{
    /* Every product is 32 x 32 -> 64 bits (one SMULL or UMULL on a Cortex-M3). */
    const int32_t w = ONE30 - tau;
    const int32_t x = tau <= w ? tau : w; /* <= 2^29 */
    const int32_t x2 = (int32_t)og_fx_rshift64((int64_t)x * x, 30);
    const int32_t x3 = (int32_t)og_fx_rshift64((int64_t)x2 * x, 30);
    /* r(x) = x^3 (10 - 15 x + 6 x^2) <= 1/2, the bracket within [4, 10]: unsigned Q4.28
     * (x, x2, x3 >= 0: unsigned products, one UMULL each). */
    const uint32_t poly =
        (uint32_t)og_fx_rshift64((int64_t)10 * ONE30 - 15 * (int64_t)x + 6 * (int64_t)x2, 2);
    const int32_t r_near = (int32_t)(((uint64_t)(uint32_t)x3 * poly + ((uint64_t)1 << 27)) >> 28);
    const int32_t tw = (int32_t)og_fx_rshift64((int64_t)tau * w, 30); /* <= 2^28 */

    *r = tau <= w ? r_near : ONE30 - r_near;
    *dr = (int32_t)og_fx_rshift64(30 * ((int64_t)tw * tw), 30);
    /* 60 tw (w - tau) / 2^32: Q1.30 -> Q3.28. */
    *ddr = (int32_t)og_fx_rshift64(15 * ((int64_t)tw * (w - tau)), 30);
}

/* The rates of an arc at one instant, from the time law: tangential speed vt and acceleration
 * at along d(cos a u + sin a v)/da, axial rates va, aa, the centripetal acceleration cm (>= 0);
 * the position's angle and axial displacement. */
typedef struct arc_state {
    og_fx_turn angle;
    og_fx_len axial[3];
    og_fx_vel vt, va[3];
    og_fx_acc at, aa[3], cm;
} arc_state;

/* An arc with a displacement along its axis (else every axial term is 0: skipped). */
static bool helical(const og_fx_traj *f)
{
    return (f->helix[0] | f->helix[1] | f->helix[2]) != 0;
}

/* p, pd, pdd of an arc from its state: radial and tangential unit vectors by og_fx_sincos. */
static void arc_eval(const og_fx_traj *f, const arc_state *a, og_fx_len p[3], og_fx_vel pd[3],
                     og_fx_acc pdd[3])
{
    og_fx_unit sn, cs;

    og_fx_sincos(a->angle, &sn, &cs);
    for (int i = 0; i < 3; i++) {
        const int32_t rad =
            og_fx_round32((int64_t)cs * f->u[i] + (int64_t)sn * f->v[i], OG_FX_UNIT_FRAC);
        const int32_t tg =
            og_fx_round32((int64_t)cs * f->v[i] - (int64_t)sn * f->u[i], OG_FX_UNIT_FRAC);
        p[i] = og_fx_add(og_fx_add(f->centre[i], og_fx_mul(f->radius, rad, OG_FX_UNIT_FRAC)),
                         a->axial[i]);
        pd[i] = og_fx_add(og_fx_mul(a->vt, tg, OG_FX_UNIT_FRAC), a->va[i]);
        pdd[i] = og_fx_sub(og_fx_add(og_fx_mul(a->at, tg, OG_FX_UNIT_FRAC), a->aa[i]),
                           og_fx_mul(a->cm, rad, OG_FX_UNIT_FRAC));
    }
}

/* A motion under the quintic law at time t. */
static void quintic_state(const og_fx_traj *f, og_fx_time t, og_fx_len x[3], og_fx_vel xd[3],
                          og_fx_acc xdd[3])
{
    int32_t tau = ONE30, r, dr, ddr;

    if (f->t_f > 0) {
        tau = fraction_of(t, f->t_f, f->inv_t_f);
    }
    quintic(tau, &r, &dr, &ddr);
    if (f->kind != OG_TRAJ_ARC) {
        /* (1 - r) x0 + r x1: exact at both ends. */
        for (int i = 0; i < 3; i++) {
            x[i] = og_fx_round32((int64_t)f->x0[i] * (ONE30 - r) + (int64_t)f->x1[i] * r, 30);
            xd[i] = mul_hi(dr, f->vel[i]);
            xdd[i] = mul_hi(ddr, f->acc[i]);
        }
        return;
    }
    arc_state a;
    const int32_t dr2 = mul_hi(dr, dr); /* Q3.28, <= 3.52 */
    a.angle = f->angle0 + (og_fx_turn)(uint64_t)mul_wide(f->sweep, r, 30);
    a.vt = mul_hi(dr, f->tan_vel);
    a.at = mul_hi(ddr, f->tan_acc);
    a.cm = mul_hi(dr2, f->centripetal);
    for (int i = 0; i < 3; i++) {
        a.axial[i] = a.va[i] = a.aa[i] = 0;
        if (helical(f)) {
            a.axial[i] = og_fx_mul(f->helix[i], r, 30);
            a.va[i] = mul_hi(dr, f->axial_vel[i]);
            a.aa[i] = mul_hi(ddr, f->axial_acc[i]);
        }
    }
    arc_eval(f, &a, x, xd, xdd);
}

/* A profiled LINE or ARC at time t (clamped to its knots, as trajectory.c's profile_state): the
 * interval's constant path acceleration gives s, v, a. */
static void profile_state(const og_fx_traj *f, og_fx_time t, og_fx_len x[3], og_fx_vel xd[3],
                          og_fx_acc xdd[3])
{
    const og_fx_traj_knot *k = f->knots;
    int lo = 0, hi = f->n_knots - 1;

    if (t <= k[0].t) {
        t = k[0].t;
    }
    if (t >= k[hi].t) {
        t = k[hi].t;
        lo = hi - 1;
    } else {
        /* The interval [lo, lo + 1] holding t. */
        while (hi - lo > 1) {
            const int mid = (lo + hi) / 2;
            if (k[mid].t <= t) {
                lo = mid;
            } else {
                hi = mid;
            }
        }
    }
    const og_fx_traj_knot *k0 = &k[lo], *k1 = &k[lo + 1];
    const og_fx_time dt = k1->t - k0->t;
    const int32_t u = dt > 0 ? fraction_of(t - k0->t, dt, k0->inv_dt) : 0;

    /* s = s_k + u (v T + u a T^2 / 2), v = v_k + u a T, clamped as trajectory.c clamps them. */
    og_fx_arclen s = k0->s + mul_wide(k0->s_v + mul_wide(k0->s_a, u, 30), u, 30);
    s = s < k0->s ? k0->s : (s > k1->s ? k1->s : s);
    s = s < 0 ? 0 : (s > f->length ? f->length : s);
    og_fx_vel v = og_fx_add(k0->v, og_fx_mul(k0->dv, u, 30));
    v = v < 0 ? 0 : v;
    const og_fx_acc acc = k0->a;

    if (f->kind == OG_TRAJ_LINE) {
        for (int i = 0; i < 3; i++) {
            x[i] = og_fx_add(f->x0[i], og_fx_sat32(mul_wide(s, f->dir[i], S_TO_LEN)));
            xd[i] = og_fx_mul(v, f->dir[i], 30);
            xdd[i] = og_fx_mul(acc, f->dir[i], 30);
        }
        return;
    }
    arc_state a;
    a.angle = f->angle0 + (og_fx_turn)(uint64_t)mul_wide(s, f->turn_per_s.m, f->turn_per_s.sh);
    a.vt = og_fx_mul(v, f->tan_ratio, 30);
    a.at = og_fx_mul(acc, f->tan_ratio, 30);
    a.cm = coef_apply_wide(f->curvature, (int64_t)v * v);
    for (int i = 0; i < 3; i++) {
        a.axial[i] = a.va[i] = a.aa[i] = 0;
        if (helical(f)) {
            a.axial[i] = og_fx_sat32(mul_wide(s, f->axial_ratio[i], S_TO_LEN));
            a.va[i] = og_fx_mul(v, f->axial_ratio[i], 30);
            a.aa[i] = og_fx_mul(acc, f->axial_ratio[i], 30);
        }
    }
    arc_eval(f, &a, x, xd, xdd);
}

int og_fx_traj_path_at(const og_fx_traj *f, og_fx_time t, og_fx_len x[3], og_fx_vel xd[3],
                       og_fx_acc xdd[3])
{
    switch (f->kind) {
    case OG_TRAJ_JOINT:
        quintic_state(f, t, x, xd, xdd);
        return OG_OK;
    case OG_TRAJ_LINE:
    case OG_TRAJ_ARC:
        if (f->knots != NULL) {
            profile_state(f, t, x, xd, xdd);
        } else {
            quintic_state(f, t, x, xd, xdd);
        }
        return OG_OK;
    default:
        return OG_EINVAL;
    }
}

/* Inside a motion (0 < t < t_f) a joint that moves has rates that are not zero, however small,
 * as og_traj_sample_at gives them: the controller keys its integral across rests on that
 * (control.h: a plan's rest samples are exactly zero). Rates below the formats' resolution,
 * where a motion starts or ends, would round to zero: such a joint keeps one unit of
 * acceleration (9.5e-7 m/s^2) instead. A JOINT motion's axis with x0 = x1 does not move. */
static void keep_moving(const og_fx_traj *f, og_fx_time t, og_fx_sample *s)
{
    if (!(t > 0 && t < f->t_f)) {
        return;
    }
    for (int i = 0; i < 3; i++) {
        const bool moves = f->kind != OG_TRAJ_JOINT || f->x0[i] != f->x1[i];
        if (moves && s->qd[i] == 0 && s->qdd[i] == 0) {
            s->qdd[i] = 1;
        }
    }
}

/* The sample at t; a JOINT motion's Cartesian state from the start p_near when one is given
 * (og_fx_kin_mgd_jac_near), else by the closed form and og_fx_kin_jac. */
static int sample_at(const og_fx_kin_model *k, const og_fx_traj *f, og_fx_time t,
                     const og_fx_len *p_near, og_fx_sample *s)
{
    int err;

    if (f->kind != OG_TRAJ_JOINT) {
        if ((err = og_fx_traj_path_at(f, t, s->p, s->pd, s->pdd)) != OG_OK) {
            return err;
        }
        err = og_fx_kin_cart_to_joint(k, s->p, s->pd, s->pdd, s->q, s->qd, s->qdd);
        if (err == OG_OK) {
            keep_moving(f, t, s);
        }
        return err;
    }
    /* Joint space: p by the MGD, pd = J qd, pdd = J (qdd + c) as trajectory.c's joint_state. */
    og_fx_ratio j[3][3];
    og_fx_acc c[3], w[3];
    quintic_state(f, t, s->q, s->qd, s->qdd);
    if (p_near != NULL) {
        if ((err = og_fx_kin_mgd_jac_near(k, s->q, p_near, s->p, j)) != OG_OK) {
            return err;
        }
    } else if ((err = og_fx_kin_mgd(k, s->q, s->p)) != OG_OK ||
               (err = og_fx_kin_jac(s->p, s->q, j)) != OG_OK) {
        return err;
    }
    for (int i = 0; i < 3; i++) {
        s->pd[i] = og_fx_dot3(j[i], s->qd, OG_FX_RATIO_FRAC);
    }
    if ((err = og_fx_kin_accel_bias(s->p, s->q, s->pd, s->qd, c)) != OG_OK) {
        return err;
    }
    for (int i = 0; i < 3; i++) {
        w[i] = og_fx_add(s->qdd[i], c[i]);
    }
    for (int i = 0; i < 3; i++) {
        s->pdd[i] = og_fx_dot3(j[i], w, OG_FX_RATIO_FRAC);
    }
    keep_moving(f, t, s);
    return OG_OK;
}

int og_fx_traj_sample(const og_fx_kin_model *k, const og_fx_traj *f, og_fx_time t, og_fx_sample *s)
{
    return sample_at(k, f, t, NULL, s);
}

int og_fx_traj_sample_after(const og_fx_kin_model *k, const og_fx_traj *f, og_fx_time t,
                            const og_fx_sample *prev, uint32_t dt_q32_s, og_fx_sample *s)
{
    if (f->kind != OG_TRAJ_JOINT || prev == NULL || dt_q32_s >= (uint32_t)1 << 28) {
        return sample_at(k, f, t, NULL, s);
    }
    /* prev carried dt forward, p + pd dt + pdd dt^2 / 2: Q26 x Q32 >> 29 and Q20 x Q32 >> 24
     * (dt^2 in Q32) to Q29; dt below 2^-4 s keeps both products below 2^59. Off by about
     * jerk dt^3 / 6, nanometres at a servo period. */
    const int64_t dt2 = (int64_t)(((uint64_t)dt_q32_s * dt_q32_s) >> 32);
    og_fx_len start[3];
    for (int i = 0; i < 3; i++) {
        const int64_t d = og_fx_rshift64((int64_t)prev->pd[i] * dt_q32_s, 29) +
                          og_fx_rshift64((int64_t)prev->pdd[i] * dt2, 24);
        start[i] = og_fx_add(prev->p[i], og_fx_sat32(d));
    }
    return sample_at(k, f, t, start, s);
}

bool og_fx_traj_knot_between(const og_fx_traj *f, og_fx_time t0, og_fx_time t1)
{
    if (f->knots == NULL || f->n_knots < 1 || !(t0 < t1)) {
        return false;
    }
    /* The first knot after t0, then whether it is before t1. */
    int lo = 0, hi = f->n_knots;
    while (lo < hi) {
        const int mid = (lo + hi) / 2;
        if (f->knots[mid].t <= t0) {
            lo = mid + 1;
        } else {
            hi = mid;
        }
    }
    return lo < f->n_knots && f->knots[lo].t < t1;
}

int og_fx_lead_weights(og_fx_time dt, og_fx_time lead, int k_max, int *k, int32_t w[3])
{
    if (dt <= 0 || lead <= 0) {
        return OG_EINVAL;
    }
    /* k periods cover the lead: the nodes k - 2, k - 1, k around it, u = lead / dt - (k - 2). */
    og_fx_time n = (lead + dt - 1) / dt;
    n = n < 2 ? 2 : n;
    if (n > k_max) {
        return OG_EINVAL;
    }
    og_fx_time num = lead - (n - 2) * dt; /* in (0, 2 dt] */
    og_fx_time den = dt;
    while (den >= ((og_fx_time)1 << 31)) {
        den >>= 1;
        num >>= 1;
    }
    /* u in Q30 (at most 2^31), then w0 = (u - 1)(u - 2) / 2, w2 = u (u - 1) / 2. */
    const int64_t u = (num * ((int64_t)1 << 30) + den / 2) / den;
    const int64_t one = (int64_t)1 << 30;
    const int32_t w0 = (int32_t)og_fx_rshift64((u - one) * (u - 2 * one), 31);
    const int32_t w2 = (int32_t)og_fx_rshift64(u * (u - one), 31);
    w[0] = w0;
    w[1] = (int32_t)(one - w0 - w2);
    w[2] = w2;
    *k = (int)n;
    return OG_OK;
}

/* w[0] a + w[1] b + w[2] c in the values' format. */
static int32_t interp3(const int32_t w[3], int32_t a, int32_t b, int32_t c)
{
    const int64_t s = (int64_t)w[0] * a + (int64_t)w[1] * b + (int64_t)w[2] * c;
    return og_fx_round32(s, 30);
}

void og_fx_sample_interp_joint(const int32_t w[3], const og_fx_sample *s0, const og_fx_sample *s1,
                               const og_fx_sample *s2, og_fx_sample *out)
{
    for (int i = 0; i < 3; i++) {
        out->q[i] = interp3(w, s0->q[i], s1->q[i], s2->q[i]);
        out->qd[i] = interp3(w, s0->qd[i], s1->qd[i], s2->qd[i]);
        out->qdd[i] = interp3(w, s0->qdd[i], s1->qdd[i], s2->qdd[i]);
    }
}

/* ----- host side: compilation (og_real) ----- */

/* 2^n in og_real, exact (0 <= n <= 62). */
static og_real pow2(int n)
{
    return (og_real)((int64_t)1 << n);
}

/* round(x 2^frac) as int64_t; *ok cleared when x is not finite or |x 2^frac| >= 2^62. */
static int64_t wide_of(og_real x, int frac, bool *ok)
{
    const og_real y = x * pow2(frac);

    if (!(og_fabs(y) < pow2(62))) {
        *ok = false;
        return 0;
    }
    const og_real fl = og_floor(y);
    return (int64_t)fl + (y - fl >= OG_R(0.5) ? 1 : 0);
}

/* A geometric factor x (real, from the input's raw unit to the output's) with the most bits of
 * mantissa; *ok cleared when x is not finite or too large for a shift >= 0. */
static og_fx_traj_coef coef_of(og_real x, bool *ok)
{
    og_fx_traj_coef c = {0, 62};

    if (!isfinite(x)) {
        *ok = false;
        return c;
    }
    for (int sh = 62; sh >= 0; sh--) {
        const og_real y = x * pow2(sh);
        /* 2^31 less a float's rounding of it. */
        if (og_fabs(y) < OG_R(2147483520.0)) {
            c.m = og_fx_from_real(y, 0, ok);
            c.sh = sh;
            return c;
        }
    }
    *ok = false;
    return c;
}

/* The reciprocal of T > 0 (og_fx_time). */
static og_fx_traj_recip recip_of(og_fx_time T)
{
    og_fx_traj_recip r = {0, 0};
    int bits = 0;

    while (bits < 63 && ((uint64_t)T >> bits) != 0) {
        bits++;
    }
    /* T / 2^sh in [2^30, 2^31): m = 2^62 / (T / 2^sh), in (2^31, 2^32]. */
    r.sh = bits - 31;
    const uint64_t tn = r.sh > 0 ? (uint64_t)og_fx_rshift64(T, r.sh) : (uint64_t)T << -r.sh;
    const uint64_t m = (((uint64_t)1 << 62) + tn / 2) / tn;
    r.m = m > UINT32_MAX ? UINT32_MAX : (uint32_t)m;
    return r;
}

int og_fx_traj_time_from_s(og_real t_s, og_fx_time *t)
{
    /* 2^16 us per s is 2^22 15625: t_s 2^22 is exact, its integer part times 15625 exact in
     * int64_t, the fraction's product below 15625 rounds within 0.002. */
    const og_real y = t_s * pow2(22);

    if (!(og_fabs(y) < OG_R(5.9e14))) {
        return OG_EINVAL;
    }
    const og_real fl = og_floor(y);
    const og_real rest = (y - fl) * OG_R(15625.0);
    const og_real rest_fl = og_floor(rest);
    *t = (int64_t)fl * 15625 + (int64_t)rest_fl + (rest - rest_fl >= OG_R(0.5) ? 1 : 0);
    return OG_OK;
}

/* Points of a JOINT or LINE: x0, x1 and the quintic rate factors for duration t_f_s. */
static void line_compile(const og_real x0[3], const og_real x1[3], og_real t_f_s, og_fx_traj *f,
                         bool *ok)
{
    for (int i = 0; i < 3; i++) {
        const og_real d = x1[i] - x0[i];
        f->x0[i] = og_fx_from_real(x0[i], OG_FX_LEN_FRAC, ok);
        f->x1[i] = og_fx_from_real(x1[i], OG_FX_LEN_FRAC, ok);
        if (t_f_s > 0) {
            f->vel[i] = og_fx_from_real(d / t_f_s, OG_FX_TRAJ_VEL_FRAC, ok);
            f->acc[i] = og_fx_from_real(d / (t_f_s * t_f_s), OG_FX_TRAJ_ACC_FRAC, ok);
        }
    }
}

/* An arc's geometry: centre, radius, unit vectors, angles, the helix displacement. */
static void arc_geometry(const og_traj *t, og_fx_traj *f, bool *ok)
{
    const og_real two_pi = OG_R(2.0) * OG_PI;

    for (int i = 0; i < 3; i++) {
        f->centre[i] = og_fx_from_real(t->centre_m[i], OG_FX_LEN_FRAC, ok);
        f->u[i] = og_fx_from_real(t->u[i], OG_FX_UNIT_FRAC, ok);
        f->v[i] = og_fx_from_real(t->v[i], OG_FX_UNIT_FRAC, ok);
        f->helix[i] = og_fx_from_real(t->helix_m * t->n[i], OG_FX_LEN_FRAC, ok);
    }
    f->radius = og_fx_from_real(t->radius_m, OG_FX_LEN_FRAC, ok);
    if (!isfinite(t->angle0_rad)) {
        *ok = false;
    }
    f->angle0 = og_fx_turn_from_rad(t->angle0_rad);
    f->sweep = wide_of(t->sweep_rad / two_pi, 32, ok);
}

/* The quintic rate factors of an arc for its duration. */
static void arc_quintic(const og_traj *t, og_fx_traj *f, bool *ok)
{
    const og_real tf = t->t_f_s, rw = t->radius_m * t->sweep_rad;

    if (!(tf > 0)) {
        return;
    }
    f->tan_vel = og_fx_from_real(rw / tf, OG_FX_TRAJ_VEL_FRAC, ok);
    f->tan_acc = og_fx_from_real(rw / (tf * tf), OG_FX_TRAJ_ACC_FRAC, ok);
    f->centripetal = og_fx_from_real(rw * t->sweep_rad / (tf * tf), OG_FX_TRAJ_ACC_FRAC, ok);
    for (int i = 0; i < 3; i++) {
        const og_real h = t->helix_m * t->n[i];
        f->axial_vel[i] = og_fx_from_real(h / tf, OG_FX_TRAJ_VEL_FRAC, ok);
        f->axial_acc[i] = og_fx_from_real(h / (tf * tf), OG_FX_TRAJ_ACC_FRAC, ok);
    }
}

/* A profile's knots into k[0..n): times, arc lengths, speeds, each interval's distances, speed
 * gain, acceleration and reciprocal (trajectory.c's a = (v1^2 - v0^2) / (2 ds), 0 when ds = 0). */
static void knots_compile(const og_traj *t, og_fx_traj_knot *k, bool *ok)
{
    const int n = t->n_knots;

    for (int i = 0; i < n; i++) {
        const og_traj_knot *a = &t->knots[i];
        og_fx_traj_knot z = {0};
        if (og_fx_traj_time_from_s(a->t_s, &z.t) != OG_OK) {
            *ok = false;
        }
        z.s = wide_of(a->s_m, OG_FX_ARCLEN_FRAC, ok);
        z.v = og_fx_from_real(a->v_m_s, OG_FX_VEL_FRAC, ok);
        k[i] = z;
    }
    for (int i = 0; i + 1 < n; i++) {
        const og_traj_knot *a = &t->knots[i], *b = &t->knots[i + 1];
        const og_real ds = b->s_m - a->s_m, dt = b->t_s - a->t_s;
        const og_real acc = ds > 0 ? (b->v_m_s * b->v_m_s - a->v_m_s * a->v_m_s) / (2 * ds) : 0;
        if (k[i + 1].t < k[i].t) {
            *ok = false;
        }
        k[i].a = og_fx_from_real(acc, OG_FX_ACC_FRAC, ok);
        k[i].dv = og_fx_from_real(acc * dt, OG_FX_VEL_FRAC, ok);
        k[i].s_v = wide_of(a->v_m_s * dt, OG_FX_ARCLEN_FRAC, ok);
        k[i].s_a = wide_of(OG_R(0.5) * acc * dt * dt, OG_FX_ARCLEN_FRAC, ok);
        if (k[i + 1].t > k[i].t) {
            k[i].inv_dt = recip_of(k[i + 1].t - k[i].t);
        }
    }
}

/* The profile's path factors: per unit of s rather than of the path fraction. */
static void profile_compile(const og_traj *t, og_fx_traj *f, bool *ok)
{
    const og_real len = t->length_m;

    f->length = wide_of(len, OG_FX_ARCLEN_FRAC, ok);
    if (!(len >= 0)) {
        *ok = false;
    }
    if (!(len > 0)) {
        return; /* trajectory.c: fraction and rates 0 */
    }
    if (t->kind == OG_TRAJ_LINE) {
        for (int i = 0; i < 3; i++) {
            f->dir[i] = og_fx_from_real((t->p1_m[i] - t->p0_m[i]) / len, OG_FX_UNIT_FRAC, ok);
        }
        return;
    }
    const og_real rw = t->radius_m * t->sweep_rad;
    f->tan_ratio = og_fx_from_real(rw / len, OG_FX_UNIT_FRAC, ok);
    for (int i = 0; i < 3; i++) {
        f->axial_ratio[i] = og_fx_from_real(t->helix_m * t->n[i] / len, OG_FX_UNIT_FRAC, ok);
    }
    /* s (og_fx_arclen) -> turns (2^32); v^2 (Q52) -> og_fx_acc. */
    f->turn_per_s =
        coef_of(t->sweep_rad / (OG_R(2.0) * OG_PI) / len * pow2(32) / pow2(OG_FX_ARCLEN_FRAC), ok);
    f->curvature = coef_of(
        rw * t->sweep_rad / (len * len) * pow2(OG_FX_ACC_FRAC) / pow2(2 * OG_FX_VEL_FRAC), ok);
}

int og_fx_traj_compile(const og_traj *t, og_fx_traj *f, og_fx_traj_knot *knots, size_t knots_cap)
{
    og_fx_traj w = {0};
    bool ok = true;
    const bool profile = t->knots != NULL && t->kind != OG_TRAJ_JOINT;

    if (t->kind != OG_TRAJ_JOINT && t->kind != OG_TRAJ_LINE && t->kind != OG_TRAJ_ARC) {
        return OG_EINVAL;
    }
    w.kind = t->kind;
    if (profile) {
        if (t->n_knots < 2 || knots == NULL || knots_cap < (size_t)t->n_knots) {
            return OG_EINVAL;
        }
        knots_compile(t, knots, &ok);
        w.knots = knots;
        w.n_knots = t->n_knots;
        w.t_f = knots[t->n_knots - 1].t;
        profile_compile(t, &w, &ok);
    } else {
        if (!(t->t_f_s >= 0) || og_fx_traj_time_from_s(t->t_f_s, &w.t_f) != OG_OK) {
            return OG_EINVAL;
        }
        if (w.t_f > 0) {
            w.inv_t_f = recip_of(w.t_f);
        }
    }
    switch (t->kind) {
    case OG_TRAJ_JOINT:
        line_compile(t->q0_m, t->q1_m, t->t_f_s, &w, &ok);
        break;
    case OG_TRAJ_LINE:
        line_compile(t->p0_m, t->p1_m, profile ? 0 : t->t_f_s, &w, &ok);
        break;
    default:
        arc_geometry(t, &w, &ok);
        if (!profile) {
            arc_quintic(t, &w, &ok);
        }
        break;
    }
    if (!ok) {
        return OG_EINVAL;
    }
    *f = w;
    return OG_OK;
}
