/* topp_bound.c - the time-optimal bound of a blended run on a fine grid (topp_bound.h).
 * Independent of firmware/blend.c: only the entries' geometry (og_traj_path_eval), their
 * lengths, feeds and knot counts are read, and the kinematics (og_kin_cart_to_joint). */
#include "cmd/topp_bound.h"

#include <math.h>
#include <stdlib.h>
#include <string.h>

#include "firmware/kinematics.h"
#include "firmware/trajectory.h"

/* |q'_i| below this: the axis does not move with the path (its acceleration is q''_i v^2). */
#define QP_EPS 1e-12

int topp_find_run(const og_plan *plan, size_t from, size_t *first, size_t *count)
{
    size_t k = from;
    while (k < plan->count && !(plan->entries[k].kind == OG_PLAN_MOTION &&
                                plan->entries[k].limit == OG_PLAN_LIMIT_PROFILE)) {
        k++;
    }
    if (k >= plan->count) {
        return 0;
    }
    size_t j = k;
    while (j < plan->count && plan->entries[j].kind == OG_PLAN_MOTION &&
           plan->entries[j].limit == OG_PLAN_LIMIT_PROFILE) {
        j++;
    }
    *first = k;
    *count = j - k;
    return 1;
}

/* One grid point: its arc length, the joint rates of the step ahead, the feed, the largest x
 * the point allows (speeds, the acceleration's existence, the feed, a stop), and the planner's
 * x and a there (for the checks only). */
typedef struct grid_pt {
    double s, qp[3], qpp[3], feed, xlim, px, pa;
} grid_pt;

/* Unit tangent of a LINE or ARC at frac. */
static void unit_tangent(const og_traj *t, double frac, double u[3])
{
    og_real p[3], dp[3], ddp[3];
    og_traj_path_eval(t, (og_real)frac, p, dp, ddp);
    double n = sqrt((double)dp[0] * dp[0] + (double)dp[1] * dp[1] + (double)dp[2] * dp[2]);
    for (int i = 0; i < 3; i++) {
        u[i] = n > 0 ? (double)dp[i] / n : 0;
    }
}

/* Intervals of an entry: a multiple of its profile's intervals, >= TOPP_MIN_SAMPLES, >= L / ds. */
static long entry_intervals(const og_plan_entry *e, double ds)
{
    long iv = e->traj.knots != NULL && e->traj.n_knots >= 2 ? e->traj.n_knots - 1 : 1;
    double want = ceil((double)e->length_m / ds);
    long n = want > TOPP_MIN_SAMPLES ? (long)want : TOPP_MIN_SAMPLES;
    return iv * ((n + iv - 1) / iv);
}

/* The largest x = v^2 the point allows by itself: joint speeds, the feed, and an acceleration
 * meeting every axis's bound at once (a pair of axes i, j: lo_i(x) <= hi_j(x)). */
static double point_xlim(const og_machine *m, const grid_pt *g)
{
    double x = g->feed * g->feed, gi[3], ci[3];
    int moving[3];
    for (int i = 0; i < 3; i++) {
        const double A = (double)m->qdd_max_m_s2[i], V = (double)m->qd_max_m_s[i];
        const double qp = fabs(g->qp[i]);
        moving[i] = qp > QP_EPS;
        if (moving[i]) {
            const double xv = (V / qp) * (V / qp);
            x = xv < x ? xv : x;
            gi[i] = A / qp;
            ci[i] = -g->qpp[i] / g->qp[i];
        } else if (fabs(g->qpp[i]) > 0) {
            const double xa = A / fabs(g->qpp[i]);
            x = xa < x ? xa : x;
        }
    }
    for (int i = 0; i < 3; i++) {
        for (int j = 0; j < 3; j++) {
            if (i != j && moving[i] && moving[j] && ci[i] > ci[j]) {
                const double xp = (gi[i] + gi[j]) / (ci[i] - ci[j]);
                x = xp < x ? xp : x;
            }
        }
    }
    return x > 0 ? x : 0;
}

int topp_bound(const og_machine *m, const og_plan *plan, size_t first, size_t count, double ds_m,
               topp_result *r)
{
    if (m == NULL || plan == NULL || r == NULL || count == 0 || first + count > plan->count ||
        !(ds_m > 0)) {
        return OG_EINVAL;
    }
    memset(r, 0, sizeof(*r));
    r->err = OG_OK;
    size_t n_pts = 1;
    for (size_t j = first; j < first + count; j++) {
        const og_plan_entry *e = &plan->entries[j];
        if (e->kind != OG_PLAN_MOTION ||
            (e->traj.kind != OG_TRAJ_LINE && e->traj.kind != OG_TRAJ_ARC)) {
            return OG_EINVAL;
        }
        n_pts += (size_t)entry_intervals(e, ds_m);
    }
    grid_pt *g = calloc(n_pts, sizeof(*g));
    double *K = calloc(n_pts, sizeof(*K)), *x = calloc(n_pts, sizeof(*x));
    if (g == NULL || K == NULL || x == NULL) {
        free(g);
        free(K);
        free(x);
        return OG_EINVAL;
    }

    /* 1. The grid: each entry's points, its first merged with the previous entry's last. */
    size_t k0 = 0;
    double s_base = 0;
    for (size_t j = first; j < first + count; j++) {
        const og_plan_entry *e = &plan->entries[j];
        const og_traj *t = &e->traj;
        const double L = (double)e->length_m;
        const long n = entry_intervals(e, ds_m);
        const long iv = t->knots != NULL && t->n_knots >= 2 ? t->n_knots - 1 : 1;
        const long per = n / iv;
        const double feed = e->t_feed_s > 0 ? L / (double)e->t_feed_s : INFINITY;
        int kink = 0;
        if (j > first) {
            double u1[3], u2[3];
            unit_tangent(&plan->entries[j - 1].traj, 1, u1);
            unit_tangent(t, 0, u2);
            const double cr[3] = {u1[1] * u2[2] - u1[2] * u2[1], u1[2] * u2[0] - u1[0] * u2[2],
                                  u1[0] * u2[1] - u1[1] * u2[0]};
            const double ang = atan2(sqrt(cr[0] * cr[0] + cr[1] * cr[1] + cr[2] * cr[2]),
                                     u1[0] * u2[0] + u1[1] * u2[1] + u1[2] * u2[2]);
            kink = ang > TOPP_KINK_RAD;
            r->n_kinks += kink;
            r->n_planner_stops += !plan->entries[j - 1].flows;
            r->n_flow_kinks += kink && plan->entries[j - 1].flows;
        }
        for (long k = 0; k <= n; k++) {
            const double frac = (double)k / (double)n;
            grid_pt *pt = &g[k0 + (size_t)k];
            const double xprev = pt->xlim; /* the previous entry's last point, when merged */
            og_real p[3], dp[3], ddp[3], pd[3], pdd[3], q[3], qp[3], qpp[3];
            og_traj_path_eval(t, (og_real)frac, p, dp, ddp);
            for (int i = 0; i < 3; i++) {
                pd[i] = L > 0 ? dp[i] / (og_real)L : 0;
                pdd[i] = L > 0 ? ddp[i] / (og_real)(L * L) : 0;
            }
            int err = og_kin_cart_to_joint(m, p, pd, pdd, q, qp, qpp);
            if (err != OG_OK) {
                r->err = err;
                free(g);
                free(K);
                free(x);
                return err;
            }
            pt->s = s_base + frac * L;
            for (int i = 0; i < 3; i++) {
                pt->qp[i] = (double)qp[i];
                pt->qpp[i] = (double)qpp[i];
            }
            pt->feed = feed;
            pt->xlim = point_xlim(m, pt);
            if (k == 0 && j > first) {
                pt->xlim = kink ? 0 : (xprev < pt->xlim ? xprev : pt->xlim);
            }
            /* The planner's profile at the point (x, and a over the step ahead). */
            if (t->knots != NULL) {
                const long ki = k < n ? k / per : iv - 1;
                const double w = (double)(k - ki * per) / (double)per;
                const double v0 = (double)t->knots[ki].v_m_s, v1 = (double)t->knots[ki + 1].v_m_s;
                const double dsk = (double)(t->knots[ki + 1].s_m - t->knots[ki].s_m);
                pt->px = v0 * v0 + w * (v1 * v1 - v0 * v0);
                pt->pa = dsk > 0 ? (v1 * v1 - v0 * v0) / (2 * dsk) : 0;
            }
        }
        k0 += (size_t)n;
        s_base += L;
        r->profile_s += (double)e->duration_s;
    }
    const size_t N = k0; /* the last point */
    g[0].xlim = 0;
    g[N].xlim = 0;
    g[N].pa = 0;
    r->length_m = s_base;
    r->n_samples = (long)N + 1;
    r->n_entries = (int)count;

    /* 2. Backward: K[k], the largest x at k from which the run's end (at rest) is reachable:
     * some x_{k+1} in [x + 2 ds lo(x), x + 2 ds hi(x)] inside [0, K[k+1]], with
     * lo_i(x) = -g_i + c_i x, hi_i(x) = g_i + c_i x (g_i = A_i / |q'_i|, c_i = -q''_i / q'_i):
     * every bound linear in x and true at x = 0, so K[k] is the least of their roots. */
    K[N] = 0;
    for (size_t k = N; k-- > 0;) {
        const double ds = g[k + 1].s - g[k].s;
        double xk = g[k].xlim;
        if (ds > 0) {
            for (int i = 0; i < 3; i++) {
                const double qp = fabs(g[k].qp[i]);
                if (!(qp > QP_EPS)) {
                    continue;
                }
                const double gi = (double)m->qdd_max_m_s2[i] / qp, ci = -g[k].qpp[i] / g[k].qp[i];
                const double sl = 1 + 2 * ds * ci;
                if (sl > 0) {
                    const double xb = (K[k + 1] + 2 * ds * gi) / sl;
                    xk = xb < xk ? xb : xk;
                } else if (sl < 0) {
                    const double xb = 2 * ds * gi / -sl;
                    xk = xb < xk ? xb : xk;
                }
            }
        } else {
            xk = K[k + 1] < xk ? K[k + 1] : xk;
        }
        K[k] = xk > 0 ? xk : 0;
    }
    /* 3. Forward from rest: each x the largest the step allows inside K (TOPP-RA's greedy pass,
     * optimal for the discrete problem); the time 2 ds / (v_k + v_{k+1}) a step. */
    x[0] = 0;
    double T = 0;
    for (size_t k = 0; k < N; k++) {
        const double ds = g[k + 1].s - g[k].s;
        double xn = K[k + 1];
        if (ds > 0) {
            for (int i = 0; i < 3; i++) {
                const double qp = fabs(g[k].qp[i]);
                if (!(qp > QP_EPS)) {
                    continue;
                }
                const double gi = (double)m->qdd_max_m_s2[i] / qp, ci = -g[k].qpp[i] / g[k].qp[i];
                const double xh = x[k] + 2 * ds * (gi + ci * x[k]);
                xn = xh < xn ? xh : xn;
            }
        } else {
            xn = x[k] < xn ? x[k] : xn;
        }
        x[k + 1] = xn > 0 ? xn : 0;
        const double vs = sqrt(x[k]) + sqrt(x[k + 1]);
        if (ds > 0) {
            if (!(vs > 0)) {
                r->err = OG_ESINGULAR; /* stuck at rest: a point allows no speed */
                break;
            }
            T += 2 * ds / vs;
        }
    }
    r->bound_s = T;

    /* 4. The planner's profile on the grid: its constraints against the full limits, and its
     * speed against the optimum (a feasible profile is below it everywhere). */
    r->profile_ratio = 0;
    for (size_t k = 0; k <= N; k++) {
        const grid_pt *pt = &g[k];
        const double px = pt->px > 0 ? pt->px : 0, pv = sqrt(px);
        double ratio[3] = {isfinite(pt->feed) ? pv / pt->feed : 0, 0, 0};
        for (int i = 0; i < 3; i++) {
            const double rv = fabs(pt->qp[i]) * pv / (double)m->qd_max_m_s[i];
            const double ra =
                fabs(pt->qp[i] * pt->pa + pt->qpp[i] * px) / (double)m->qdd_max_m_s2[i];
            ratio[1] = rv > ratio[1] ? rv : ratio[1];
            ratio[2] = k < N && ra > ratio[2] ? ra : ratio[2];
        }
        for (int c = 0; c < 3; c++) {
            if (ratio[c] > r->profile_ratio) {
                r->profile_ratio = ratio[c];
                r->profile_ratio_s_m = pt->s;
                r->profile_ratio_kind = c;
            }
        }
        const double vb = sqrt(x[k]);
        if (pv > vb * (1 + 1e-9) + 1e-12) {
            const double ex = vb > 0 ? pv / vb - 1 : INFINITY;
            r->n_faster++;
            if (ex > r->faster_max) {
                r->faster_max = ex;
                r->faster_s_m = pt->s;
            }
        }
    }
    free(g);
    free(K);
    free(x);
    return r->err;
}
