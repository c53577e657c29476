/* trajectory.c - quintic time law, minimum-time law and the motions built on them (thesis §5.1).
 *
 * A motion is a geometric path run by the time law s = r(t / t_f). For a joint move the path is
 * linear in q, so eq. 5.4 gives its minimum time exactly. For a Cartesian path the joint speed and
 * acceleration at t_f are those at t_f = 1 divided by t_f and t_f^2, so the peaks are found once
 * at t_f = 1: sampled at OG_TRAJ_CHECK_SAMPLES evenly spaced tau, every sampled local maximum near
 * the largest refined by golden-section search, then raised by PEAK_MARGIN to cover rounding.
 *
 * Before that, box bounds (cart_bound): the path's tau range is cut into pieces, each enclosed in
 * a box of p with interval ranges of p' and p''. Over a box: the cube by its corners; q_i = p_i +
 * w_i, w_i = sqrt(L^2 - p_j^2 - p_k^2), by the ranges of p_i and w_i; J^-1 = M, M_ik = -p_k / w_i
 * (k != i), M_ii = 1, by entry intervals, and J's singular values 1 / sigma(M) by Weyl's
 * inequality |sigma_k(M) - sigma_k(M_c)| <= |M - M_c|_F around the box centre; the joint rates
 * qd_i = A_i r', qdd_i = B_i r'^2 + A_i r'' with A = M p', B = M p'' - c~ (c~ the bias at unit
 * rate) by interval products. A piece that cannot be proven inside every limit is halved, down to
 * BOUND_MAX_DEPTH; one that still cannot sends the whole path to the dense sampling, so the
 * verdict and the violation are the dense sampling's. Rates only need the dense search when their
 * bound would set the duration.
 */
#include "trajectory.h"

#include "kinematics.h"

#include <stddef.h>
#include <string.h>

/* PEAK_MARGIN: relative raise of the refined Cartesian peaks, covering rounding (measured: float
 * evaluations scatter ~4e-7, double ~1e-15). ORTHO_TOL: largest |u.v| of an arc's unit vectors.
 * REFINE_TOL: width in tau at which the golden-section search stops. */
#ifdef OG_REAL_FLOAT
#define PEAK_MARGIN OG_R(1e-5)
#define ORTHO_TOL OG_R(1e-4)
#define REFINE_TOL OG_R(1e-6)
#else
#define PEAK_MARGIN OG_R(1e-9)
#define ORTHO_TOL OG_R(1e-6)
#define REFINE_TOL OG_R(1e-10)
#endif

/* Box bounds: pieces per radian swept at the fastest (r' = 15/8) for an arc, halvings of a piece
 * that cannot be proven, most pieces evaluated for one path before it is sampled densely. */
#define BOUND_PIECES_PER_RAD OG_R(1.0)
#define BOUND_MAX_DEPTH 6
#define BOUND_MAX_PIECES 256
/* Rounding guard of the box bounds in units of OG_REAL_EPS (relative). */
#define BOUND_GUARD OG_R(64.0)

/* A sampled local maximum at least this fraction of the largest sample so far is refined; the
 * refinement gains O(h^2) relative, far less than this. */
#define REFINE_FRACTION OG_R(0.99)
#define REFINE_MAX_ITER 80

/* Peak joint rates of a motion at t_f = 1 (|qd| t_f and |qdd| t_f^2, both in m) and the tau where
 * they occur. */
typedef struct peak_set {
    og_real speed[3];
    og_real accel[3];
    og_real tau_speed[3];
    og_real tau_accel[3];
} peak_set;

void og_thesis_circle_defaults(og_thesis_circle *c)
{
    for (int i = 0; i < 3; i++) {
        c->centre_m[i] = OG_R(-0.0669);
    }
    c->radius_m = OG_R(0.15);
    c->angle0_rad = OG_R(0.0);
    c->sweep_rad = OG_R(1.5) * OG_PI;
    c->t_f_s = OG_R(1.5);
}

void og_traj_quintic(og_real tau, og_real *r, og_real *dr_dtau, og_real *ddr_dtau2)
{
    og_real r0 = 0, r1 = 0, r2 = 0;

    if (tau >= 1) {
        r0 = 1;
    } else if (tau > 0) {
        /* Factored forms: r' = 30 tau^2 (1 - tau)^2, r'' = 60 tau (1 - tau)(1 - 2 tau). */
        og_real w = 1 - tau;
        og_real t2 = tau * tau;
        r0 = t2 * tau * (OG_R(10.0) + tau * (OG_R(-15.0) + OG_R(6.0) * tau));
        r1 = OG_R(30.0) * t2 * w * w;
        r2 = OG_R(60.0) * tau * w * (1 - 2 * tau);
    } else if (!(tau <= 0)) {
        r0 = r1 = r2 = tau; /* NaN in, NaN out */
    }
    if (r != NULL) {
        *r = r0;
    }
    if (dr_dtau != NULL) {
        *dr_dtau = r1;
    }
    if (ddr_dtau2 != NULL) {
        *ddr_dtau2 = r2;
    }
}

/* Peaks of a joint move by d at t_f = 1: 15|D|/8 at tau = 1/2, 10|D|/sqrt(3) at 1/2 - sqrt(3)/6. */
static void joint_peaks(const og_real d_m[3], peak_set *pk)
{
    const og_real sqrt3 = og_sqrt(OG_R(3.0));

    for (int i = 0; i < 3; i++) {
        og_real d = og_fabs(d_m[i]);
        pk->speed[i] = OG_R(15.0) * d / OG_R(8.0);
        pk->accel[i] = OG_R(10.0) * d / sqrt3;
        pk->tau_speed[i] = OG_R(0.5);
        pk->tau_accel[i] = OG_R(0.5) - sqrt3 / OG_R(6.0);
    }
}

/* Minimum time of a motion with peaks pk: max_i max(V_i / K_v, sqrt(A_i / K_a)). *axis and
 * *accel (may be NULL) name the binding joint and whether its acceleration binds. */
static og_real peaks_min_time(const og_machine *m, const peak_set *pk, int *axis, int *accel)
{
    og_real t_min = 0;
    int ax = 0, acc = 0;

    for (int i = 0; i < 3; i++) {
        og_real tv = pk->speed[i] / m->qd_max_m_s[i];
        og_real ta = og_sqrt(pk->accel[i] / m->qdd_max_m_s2[i]);
        if (tv > t_min) {
            t_min = tv;
            ax = i;
            acc = 0;
        }
        if (ta > t_min) {
            t_min = ta;
            ax = i;
            acc = 1;
        }
    }
    if (axis != NULL) {
        *axis = ax;
    }
    if (accel != NULL) {
        *accel = acc;
    }
    return t_min;
}

og_real og_traj_min_time_s(const og_machine *m, const og_real d_m[3])
{
    peak_set pk;

    if (!og_all_finite(d_m, 3)) {
        return (og_real)NAN;
    }
    joint_peaks(d_m, &pk);
    return peaks_min_time(m, &pk, NULL, NULL);
}

/* Duration of a motion with peaks pk: t_f_s, or the minimum time when t_f_s = 0. A t_f_s below
 * the minimum is refused, naming the binding joint, its peak at t_f_s and where it occurs. */
static int choose_time(const og_machine *m, const peak_set *pk, og_real t_f_s, og_real *t_f,
                       og_violation *v)
{
    int axis, accel, err;
    og_real t_min = peaks_min_time(m, pk, &axis, &accel);
    og_real t_s;

    if (t_f_s == 0) {
        *t_f = t_min;
        return OG_OK;
    }
    if (t_f_s >= t_min) {
        *t_f = t_f_s;
        return OG_OK;
    }
    if (accel) {
        err = og_violation_set(v, OG_EJOINTACCEL, OG_CONSTRAINT_JOINT_ACCEL, axis,
                               pk->accel[axis] / (t_f_s * t_f_s), m->qdd_max_m_s2[axis]);
        t_s = pk->tau_accel[axis] * t_f_s;
    } else {
        err = og_violation_set(v, OG_EJOINTSPEED, OG_CONSTRAINT_JOINT_SPEED, axis,
                               pk->speed[axis] / t_f_s, m->qd_max_m_s[axis]);
        t_s = pk->tau_speed[axis] * t_f_s;
    }
    if (v != NULL) {
        v->t_s = t_s;
    }
    return err;
}

/* Refuse a non-finite input (value, axis) or an argument outside its domain. */
static int invalid(og_violation *v, enum og_constraint c, int axis, og_real value)
{
    return og_violation_set(v, OG_EINVAL, c, axis, value, 0);
}

/* Check the common arguments: n finite vectors and a finite, non-negative duration. */
static int check_args(const og_real *const vecs[], int n, og_real t_f_s, og_violation *v)
{
    for (int k = 0; k < n; k++) {
        for (int i = 0; i < 3; i++) {
            if (!isfinite(vecs[k][i])) {
                return invalid(v, OG_CONSTRAINT_FINITE, i, vecs[k][i]);
            }
        }
    }
    if (!isfinite(t_f_s)) {
        return invalid(v, OG_CONSTRAINT_FINITE, -1, t_f_s);
    }
    if (t_f_s < 0) {
        return invalid(v, OG_CONSTRAINT_NONE, -1, t_f_s);
    }
    return OG_OK;
}

/* a + s (b - a), exact at s = 0 and s = 1. */
static og_real lerp(og_real a, og_real b, og_real s)
{
    return s < OG_R(0.5) ? a + s * (b - a) : b - (1 - s) * (b - a);
}

/* Geometric path of a LINE or ARC at parameter s in [0, 1]: p(s), p'(s), p''(s). */
static void path_eval(const og_traj *t, og_real s, og_real p[3], og_real dp[3], og_real ddp[3])
{
    if (t->kind == OG_TRAJ_LINE) {
        for (int i = 0; i < 3; i++) {
            p[i] = lerp(t->p0_m[i], t->p1_m[i], s);
            dp[i] = t->p1_m[i] - t->p0_m[i];
            ddp[i] = 0;
        }
        return;
    }
    og_real a = t->angle0_rad + s * t->sweep_rad;
    og_real c = og_cos(a), sn = og_sin(a);
    og_real rw = t->radius_m * t->sweep_rad;
    for (int i = 0; i < 3; i++) {
        og_real radial = c * t->u[i] + sn * t->v[i];
        p[i] = t->centre_m[i] + t->radius_m * radial;
        dp[i] = rw * (c * t->v[i] - sn * t->u[i]);
        ddp[i] = -rw * t->sweep_rad * radial;
    }
    if (t->helix_m != 0) {
        for (int i = 0; i < 3; i++) {
            p[i] += s * t->helix_m * t->n[i];
            dp[i] += t->helix_m * t->n[i];
        }
    }
}

/* Cartesian state of a LINE or ARC at tau for a duration t_f (t_f = 0: no motion, rates 0):
 * p = p(s), pd = p' sd, pdd = p'' sd^2 + p' sdd with s = r(tau), sd = r'/t_f, sdd = r''/t_f^2. */
static void cart_state(const og_traj *t, og_real tau, og_real t_f, og_real p[3], og_real pd[3],
                       og_real pdd[3])
{
    og_real r, dr, ddr, dp[3], ddp[3];
    og_real sd = 0, sdd = 0;

    og_traj_quintic(tau, &r, &dr, &ddr);
    if (t_f > 0) {
        sd = dr / t_f;
        sdd = ddr / (t_f * t_f);
    }
    path_eval(t, r, p, dp, ddp);
    for (int i = 0; i < 3; i++) {
        pd[i] = dp[i] * sd;
        pdd[i] = ddp[i] * sd * sd + dp[i] * sdd;
    }
}

/* Joint rates of a Cartesian path at tau with t_f = 1: g[0..2] = |qd_i|, g[3..5] = |qdd_i|. */
static int unit_rates(const og_machine *m, const og_traj *t, og_real tau, og_real g[6])
{
    og_real p[3], pd[3], pdd[3], q[3], qd[3], qdd[3];
    int err;

    cart_state(t, tau, OG_R(1.0), p, pd, pdd);
    if ((err = og_kin_cart_to_joint(m, p, pd, pdd, q, qd, qdd)) != OG_OK) {
        return err;
    }
    for (int i = 0; i < 3; i++) {
        g[i] = og_fabs(qd[i]);
        g[3 + i] = og_fabs(qdd[i]);
    }
    return OG_OK;
}

/* Kinematic failure of a Cartesian path at tau: the pose check's violation when it names one. */
static int path_failure(const og_machine *m, const og_traj *t, og_real tau, int err,
                        og_violation *v)
{
    og_real p[3], pd[3], pdd[3];

    cart_state(t, tau, OG_R(1.0), p, pd, pdd);
    int e = og_kin_check_pose(m, p, v);
    if (e != OG_OK) {
        return e;
    }
    return og_violation_set(v, err, OG_CONSTRAINT_SINGULAR, -1, 0, 0);
}

/* Golden-section search for the maximum of rate j on [a, b]; *peak and *tau_peak are raised to
 * the largest value evaluated. On a kinematic failure *tau_fail is where it happened. */
static int refine_peak(const og_machine *m, const og_traj *t, int j, og_real a, og_real b,
                       og_real *peak, og_real *tau_peak, og_real *tau_fail)
{
    const og_real phi = (og_sqrt(OG_R(5.0)) - 1) / 2;
    og_real g[6];
    og_real x1 = b - phi * (b - a), x2 = a + phi * (b - a);
    og_real f1, f2;
    int err;

    if ((err = unit_rates(m, t, x1, g)) != OG_OK) {
        *tau_fail = x1;
        return err;
    }
    f1 = g[j];
    if ((err = unit_rates(m, t, x2, g)) != OG_OK) {
        *tau_fail = x2;
        return err;
    }
    f2 = g[j];
    for (int it = 0; it < REFINE_MAX_ITER && b - a > REFINE_TOL; it++) {
        int left = f1 >= f2;
        og_real x;
        if (left) {
            b = x2;
            x2 = x1;
            f2 = f1;
            x = x1 = b - phi * (b - a);
        } else {
            a = x1;
            x1 = x2;
            f1 = f2;
            x = x2 = a + phi * (b - a);
        }
        if ((err = unit_rates(m, t, x, g)) != OG_OK) {
            *tau_fail = x;
            return err;
        }
        if (left) {
            f1 = g[j];
        } else {
            f2 = g[j];
        }
        if (g[j] > *peak) {
            *peak = g[j];
            *tau_peak = x;
        }
    }
    if (f1 > *peak) {
        *peak = f1;
        *tau_peak = x1;
    }
    if (f2 > *peak) {
        *peak = f2;
        *tau_peak = x2;
    }
    return OG_OK;
}

/* ----- box bounds ----- */

/* The smallest integer value >= x, in og_real. */
static og_real ceil_r(og_real x)
{
#ifdef OG_REAL_FLOAT
    return ceilf(x);
#else
    return ceil(x);
#endif
}

/* A closed interval. */
typedef struct ival {
    og_real lo, hi;
} ival;

static ival ival_of(og_real a, og_real b)
{
    ival r = {og_fmin(a, b), og_fmax(a, b)};
    return r;
}

static ival ival_add(ival a, ival b)
{
    ival r = {a.lo + b.lo, a.hi + b.hi};
    return r;
}

/* The product of two intervals. */
static ival ival_mul(ival a, ival b)
{
    og_real p0 = a.lo * b.lo, p1 = a.lo * b.hi, p2 = a.hi * b.lo, p3 = a.hi * b.hi;
    ival r = {og_fmin(og_fmin(p0, p1), og_fmin(p2, p3)), og_fmax(og_fmax(p0, p1), og_fmax(p2, p3))};
    return r;
}

/* The largest |x| over a, and the largest x^2. */
static og_real ival_abs_max(ival a)
{
    return og_fmax(og_fabs(a.lo), og_fabs(a.hi));
}

static og_real ival_sq_max(ival a)
{
    og_real m = ival_abs_max(a);
    return m * m;
}

/* The smallest |x| over a (0 when a holds 0). */
static og_real ival_abs_min(ival a)
{
    return (a.lo <= 0 && a.hi >= 0) ? 0 : og_fmin(og_fabs(a.lo), og_fabs(a.hi));
}

/* Per-axis phases of an arc: u_i cos a + v_i sin a = rho_i cos(a - phi_i). */
typedef struct arc_phase {
    og_real rho[3];
    og_real phi[3];
} arc_phase;

/* Range of rho cos(a - phi) over [alo, ahi], given its values e0, e1 at the ends: the ends, and
 * +-rho where a - phi crosses a multiple of pi inside. */
static ival cos_range(og_real rho, og_real phi, og_real alo, og_real ahi, og_real e0, og_real e1)
{
    const og_real two_pi = OG_R(2.0) * OG_PI;
    ival r = ival_of(e0, e1);

    if (ahi - alo >= two_pi) {
        r.lo = -rho;
        r.hi = rho;
        return r;
    }
    og_real k = ceil_r((alo - phi) / two_pi);
    if (phi + two_pi * k <= ahi) {
        r.hi = rho;
    }
    k = ceil_r((alo - phi - OG_PI) / two_pi);
    if (phi + OG_PI + two_pi * k <= ahi) {
        r.lo = -rho;
    }
    return r;
}

/* Largest r' and |r''| of the quintic over [t0, t1] (r' peaks at 1/2, |r''| at 1/2 -+ sqrt3/6). */
static void quintic_rate_max(og_real t0, og_real t1, og_real *r1_max, og_real *r2_max)
{
    const og_real ta = OG_R(0.5) - og_sqrt(OG_R(3.0)) / OG_R(6.0);
    const og_real cand[4] = {t0, t1, ta, 1 - ta};
    og_real d1, d2, tm = t0 > OG_R(0.5) ? t0 : (t1 < OG_R(0.5) ? t1 : OG_R(0.5));

    og_traj_quintic(tm, NULL, r1_max, NULL);
    *r2_max = 0;
    for (int k = 0; k < 4; k++) {
        if (cand[k] >= t0 && cand[k] <= t1) {
            og_traj_quintic(cand[k], NULL, &d1, &d2);
            *r2_max = og_fmax(*r2_max, og_fabs(d2));
        }
    }
}

/* Prove the piece tau in [t0, t1] of a LINE or ARC legal (cube, reach, joint range, transmission
 * factors) and raise b by its rate bounds at t_f = 1. Returns 1 when proven, 0 when not (which
 * says nothing about the path). */
static int piece_bound(const og_machine *m, const og_traj *t, const arc_phase *ph, og_real t0,
                       og_real t1, og_traj_bounds *b)
{
    const og_real g = BOUND_GUARD * OG_REAL_EPS;
    const og_real l2 = m->leg_length_m * m->leg_length_m;
    ival p[3], dp[3], ddp[3], mi[3][3];
    og_real s0, s1, pc[3], mc[3][3], sg[3], wlo[3], w_c[3];

    og_traj_quintic(t0, &s0, NULL, NULL);
    og_traj_quintic(t1, &s1, NULL, NULL);
    if (t->kind == OG_TRAJ_LINE) {
        for (int i = 0; i < 3; i++) {
            og_real d = t->p1_m[i] - t->p0_m[i];
            p[i] = ival_of(lerp(t->p0_m[i], t->p1_m[i], s0), lerp(t->p0_m[i], t->p1_m[i], s1));
            dp[i] = ival_of(d, d);
            ddp[i] = ival_of(0, 0);
        }
    } else {
        og_real a0 = t->angle0_rad + s0 * t->sweep_rad, a1 = t->angle0_rad + s1 * t->sweep_rad;
        og_real alo = og_fmin(a0, a1), ahi = og_fmax(a0, a1);
        og_real c0 = og_cos(a0), n0 = og_sin(a0), c1 = og_cos(a1), n1 = og_sin(a1);
        og_real rw = t->radius_m * t->sweep_rad, k2 = rw * t->sweep_rad;
        og_real rpad = g * (2 + og_fabs(alo) + og_fabs(ahi));
        for (int i = 0; i < 3; i++) {
            ival r = cos_range(ph->rho[i], ph->phi[i], alo, ahi, c0 * t->u[i] + n0 * t->v[i],
                               c1 * t->u[i] + n1 * t->v[i]);
            ival tg = cos_range(ph->rho[i], ph->phi[i] - OG_PI / 2, alo, ahi,
                                c0 * t->v[i] - n0 * t->u[i], c1 * t->v[i] - n1 * t->u[i]);
            og_real hn = t->helix_m * t->n[i];
            ival ax = ival_of(s0 * hn, s1 * hn);
            og_real ppad = g * (og_fabs(t->centre_m[i]) + t->radius_m + og_fabs(hn));
            r.lo -= rpad;
            r.hi += rpad;
            tg.lo -= rpad;
            tg.hi += rpad;
            p[i] = ival_add(
                ival_of(t->centre_m[i] + t->radius_m * r.lo, t->centre_m[i] + t->radius_m * r.hi),
                ax);
            p[i].lo -= ppad;
            p[i].hi += ppad;
            dp[i] = ival_of(rw * tg.lo + hn, rw * tg.hi + hn);
            ddp[i] = ival_of(-k2 * r.lo, -k2 * r.hi);
        }
    }
    /* The cube, then reach and the joint range through w_i. */
    for (int i = 0; i < 3; i++) {
        if (!(p[i].lo >= m->workspace_min_m[i] && p[i].hi <= m->workspace_max_m[i])) {
            return 0;
        }
        pc[i] = OG_R(0.5) * (p[i].lo + p[i].hi);
    }
    for (int i = 0; i < 3; i++) {
        int j = (i + 1) % 3, k = (i + 2) % 3;
        og_real aj = ival_abs_max(p[j]), ak = ival_abs_max(p[k]);
        og_real bj = ival_abs_min(p[j]), bk = ival_abs_min(p[k]);
        og_real w2 = l2 - aj * aj - ak * ak;
        if (!(w2 > 0)) {
            return 0;
        }
        wlo[i] = og_sqrt(w2) * (1 - g);
        og_real whi = og_sqrt(l2 - bj * bj - bk * bk) * (1 + g);
        og_real qpad = g * (m->leg_length_m + ival_abs_max(p[i]));
        if (!(p[i].lo + wlo[i] - qpad >= m->q_min_m[i] && p[i].hi + whi + qpad <= m->q_max_m[i])) {
            return 0;
        }
        w_c[i] = og_sqrt(l2 - pc[j] * pc[j] - pc[k] * pc[k]);
        for (int c = 0; c < 3; c++) {
            if (c == i) {
                mi[i][c] = ival_of(1, 1);
                mc[i][c] = 1;
                continue;
            }
            og_real lo_a = -p[c].hi / wlo[i], lo_b = -p[c].hi / whi;
            og_real hi_a = -p[c].lo / wlo[i], hi_b = -p[c].lo / whi;
            mi[i][c].lo = og_fmin(lo_a, lo_b);
            mi[i][c].hi = og_fmax(hi_a, hi_b);
            mc[i][c] = -pc[c] / w_c[i];
        }
    }
    /* J's singular values: sigma(J) = 1 / sigma(M), Weyl around the centre. */
    og_real d2 = 0;
    for (int i = 0; i < 3; i++) {
        for (int c = 0; c < 3; c++) {
            og_real d = og_fmax(mi[i][c].hi - mc[i][c], mc[i][c] - mi[i][c].lo);
            d2 += d * d;
        }
    }
    if (og_kin_singular_values(mc, sg) != OG_OK) {
        return 0;
    }
    og_real delta = og_sqrt(d2) + g * (1 + sg[0]);
    og_real smin = sg[2] - delta, smax = sg[0] + delta;
    if (!(smin > 0)) {
        return 0;
    }
    og_real jn = 1 / smin;
    if (!(jn <= m->transmission_max && 1 / smax >= m->transmission_min)) {
        return 0;
    }
    /* Rates at t_f = 1: A = M p', B = M p'' - c~, c~_i = |p' - A_i e_i|^2 / w_i. */
    og_real r1, r2, pd2 = 0, c2 = 0;
    quintic_rate_max(t0, t1, &r1, &r2);
    for (int k = 0; k < 3; k++) {
        pd2 += ival_sq_max(dp[k]);
    }
    for (int i = 0; i < 3; i++) {
        ival sa = {0, 0}, bq = ival_mul(mi[i][i], ddp[i]);
        og_real rest = 0;
        for (int c = 0; c < 3; c++) {
            if (c != i) {
                sa = ival_add(sa, ival_mul(mi[i][c], dp[c]));
                bq = ival_add(bq, ival_mul(mi[i][c], ddp[c]));
                rest += ival_sq_max(dp[c]);
            }
        }
        og_real a_max = ival_abs_max(ival_add(dp[i], sa)) * (1 + g);
        og_real ct = (rest + ival_sq_max(sa)) / wlo[i] * (1 + g);
        og_real b_max = og_fmax(og_fabs(bq.lo - ct), og_fabs(bq.hi)) * (1 + g);
        b->qd_m[i] = og_fmax(b->qd_m[i], a_max * r1);
        b->qdd_m[i] = og_fmax(b->qdd_m[i], b_max * r1 * r1 + a_max * r2);
        c2 += ct * ct;
        b->w_min_m = og_fmin(b->w_min_m, wlo[i]);
    }
    b->pd_m = og_fmax(b->pd_m, og_sqrt(pd2) * r1 * (1 + g));
    b->bias_m = og_fmax(b->bias_m, og_sqrt(c2) * r1 * r1);
    b->jac_norm = og_fmax(b->jac_norm, jn);
    return 1;
}

/* Prove a whole LINE or ARC legal by pieces (halving those that cannot be proven) and fill b
 * (b->valid = 1). Returns 1 when proven, 0 when some piece could not be: sample it densely. */
static int cart_bound(const og_machine *m, const og_traj *t, og_traj_bounds *b)
{
    struct piece {
        og_real t0, t1;
        int depth;
    } stack[BOUND_MAX_DEPTH + 2];
    arc_phase ph;
    int n0 = 1, evaluated = 0;

    memset(b, 0, sizeof *b);
    b->w_min_m = m->leg_length_m;
    if (t->kind == OG_TRAJ_ARC) {
        og_real np = ceil_r(og_fabs(t->sweep_rad) * OG_R(15.0) / OG_R(8.0) * BOUND_PIECES_PER_RAD);
        if (!(np <= (og_real)BOUND_MAX_PIECES)) {
            return 0;
        }
        n0 = np > 1 ? (int)np : 1;
        for (int i = 0; i < 3; i++) {
            ph.rho[i] = og_sqrt(t->u[i] * t->u[i] + t->v[i] * t->v[i]);
            ph.phi[i] = og_atan2(t->v[i], t->u[i]);
        }
    }
    for (int k = 0; k < n0; k++) {
        int top = 0;
        stack[top].t0 = (og_real)k / (og_real)n0;
        stack[top].t1 = k + 1 == n0 ? 1 : (og_real)(k + 1) / (og_real)n0;
        stack[top++].depth = 0;
        while (top > 0) {
            struct piece pc = stack[--top];
            if (++evaluated > BOUND_MAX_PIECES) {
                return 0;
            }
            if (piece_bound(m, t, &ph, pc.t0, pc.t1, b)) {
                continue;
            }
            if (pc.depth >= BOUND_MAX_DEPTH) {
                return 0;
            }
            og_real mid = OG_R(0.5) * (pc.t0 + pc.t1);
            stack[top].t0 = mid;
            stack[top].t1 = pc.t1;
            stack[top++].depth = pc.depth + 1;
            stack[top].t0 = pc.t0;
            stack[top].t1 = mid;
            stack[top++].depth = pc.depth + 1;
        }
    }
    b->valid = 1;
    return 1;
}

/* The dense sampling of a Cartesian path: one pass over the samples checks every pose (when
 * check_poses) and collects the joint-rate peaks at t_f = 1, refining each sampled local maximum
 * near the largest so far; *pk gets them raised by PEAK_MARGIN. A pose failure is reported at the
 * time of its sample under t_f_s, or under the minimum time of the sampled peaks when t_f_s = 0.
 * Returns OG_OK or the first failure's code. */
static int cart_dense(const og_machine *m, const og_traj *t, int check_poses, og_real t_f_s,
                      peak_set *pk_out, og_violation *v)
{
    const int n = OG_TRAJ_CHECK_SAMPLES;
    peak_set pk = {.speed = {0}};
    og_real prev[2][6] = {{0}};
    og_real fail_tau = 0;
    og_violation fail_v = {.constraint = OG_CONSTRAINT_NONE, .axis = -1};
    int fail_err = OG_OK;
    int err;

    for (int k = 0; k < n; k++) {
        og_real tau = (og_real)k / (og_real)(n - 1);
        og_real p[3], pd[3], pdd[3], q[3], qd[3], qdd[3], g[6];
        og_violation pv;

        cart_state(t, tau, OG_R(1.0), p, pd, pdd);
        if (check_poses && (err = og_kin_check_pose(m, p, &pv)) != OG_OK && fail_err == OG_OK) {
            fail_err = err;
            fail_v = pv;
            fail_tau = tau;
        }
        if ((err = og_kin_cart_to_joint(m, p, pd, pdd, q, qd, qdd)) != OG_OK) {
            if (fail_err == OG_OK) {
                fail_err = og_violation_set(&fail_v, err, OG_CONSTRAINT_SINGULAR, -1, 0, 0);
                fail_tau = tau;
            }
            continue;
        }
        for (int i = 0; i < 3; i++) {
            g[i] = og_fabs(qd[i]);
            g[3 + i] = og_fabs(qdd[i]);
        }
        for (int j = 0; j < 6; j++) {
            og_real *peak = j < 3 ? &pk.speed[j] : &pk.accel[j - 3];
            og_real *tau_peak = j < 3 ? &pk.tau_speed[j] : &pk.tau_accel[j - 3];
            if (g[j] > *peak) {
                *peak = g[j];
                *tau_peak = tau;
            }
            /* prev[1] is a sampled local maximum: the true one lies in [tau_{k-2}, tau_k]. */
            if (fail_err == OG_OK && k >= 2 && prev[1][j] > 0 && prev[1][j] >= prev[0][j] &&
                prev[1][j] >= g[j] && prev[1][j] >= REFINE_FRACTION * *peak) {
                og_real a = (og_real)(k - 2) / (og_real)(n - 1);
                og_real ft;
                if ((err = refine_peak(m, t, j, a, tau, peak, tau_peak, &ft)) != OG_OK) {
                    err = path_failure(m, t, ft, err, v);
                    if (v != NULL) {
                        v->t_s = ft * (t_f_s > 0 ? t_f_s : peaks_min_time(m, &pk, NULL, NULL));
                    }
                    return err;
                }
            }
            prev[0][j] = prev[1][j];
            prev[1][j] = g[j];
        }
    }
    if (fail_err != OG_OK) {
        if (v != NULL) {
            *v = fail_v;
            v->t_s = fail_tau * (t_f_s > 0 ? t_f_s : peaks_min_time(m, &pk, NULL, NULL));
        }
        return fail_err;
    }
    for (int i = 0; i < 3; i++) {
        pk.speed[i] *= 1 + PEAK_MARGIN;
        pk.accel[i] *= 1 + PEAK_MARGIN;
    }
    *pk_out = pk;
    return OG_OK;
}

/* Check a Cartesian path and choose its duration: t_f_s > 0 as given (refused when too short),
 * t_f_s = 0 the larger of the minimum time and t_floor_s, *t_joint_s (may be NULL) the minimum
 * time, or an upper bound of it below t_floor_s. The box bounds first; the dense sampling for a
 * path they cannot prove, and the peak search when their rate bound would set the duration. */
static int cart_init(const og_machine *m, og_traj *t, og_real t_f_s, og_real t_floor_s,
                     og_real *t_joint_s, og_violation *v)
{
    peak_set pk;
    int proven = cart_bound(m, t, &t->bounds);
    int err;

    if (proven) {
        /* Raised like the searched peaks, so a bound never undercuts them. */
        for (int i = 0; i < 3; i++) {
            pk.speed[i] = t->bounds.qd_m[i] * (1 + 2 * PEAK_MARGIN);
            pk.accel[i] = t->bounds.qdd_m[i] * (1 + 2 * PEAK_MARGIN);
        }
        og_real t_ub = peaks_min_time(m, &pk, NULL, NULL);
        og_real limit = t_f_s > 0 ? t_f_s : t_floor_s;
        if (t_ub < limit || (t_f_s > 0 && t_ub == t_f_s)) {
            t->t_f_s = limit;
            if (t_joint_s != NULL) {
                *t_joint_s = t_ub;
            }
            return OG_OK;
        }
    } else {
        memset(&t->bounds, 0, sizeof t->bounds);
    }
    if ((err = cart_dense(m, t, !proven, t_f_s, &pk, v)) != OG_OK) {
        return err;
    }
    if ((err = choose_time(m, &pk, t_f_s, &t->t_f_s, v)) != OG_OK) {
        return err;
    }
    if (t_joint_s != NULL) {
        *t_joint_s = t->t_f_s;
    }
    if (t_f_s == 0 && t_floor_s > t->t_f_s) {
        t->t_f_s = t_floor_s;
    }
    return OG_OK;
}

/* An og_traj with every field zero but its kind. */
static og_traj traj_of_kind(enum og_traj_kind kind)
{
    og_traj t = {.kind = kind};
    return t;
}

int og_traj_joint_init(const og_machine *m, const og_real q0_m[3], const og_real q1_m[3],
                       og_real t_f_s, og_traj *t, og_violation *v)
{
    const og_real *const vecs[] = {q0_m, q1_m};
    const int n = OG_TRAJ_CHECK_SAMPLES;
    og_traj w = traj_of_kind(OG_TRAJ_JOINT);
    og_real d[3];
    peak_set pk;
    int err;

    if ((err = check_args(vecs, 2, t_f_s, v)) != OG_OK) {
        return err;
    }
    for (int i = 0; i < 3; i++) {
        w.q0_m[i] = q0_m[i];
        w.q1_m[i] = q1_m[i];
        d[i] = q1_m[i] - q0_m[i];
    }
    joint_peaks(d, &pk);
    /* Start, end, then the straight joint line between them (the earliest failing sample), each
     * reported at its time under the chosen t_f. */
    og_real t_scale = t_f_s > 0 ? t_f_s : peaks_min_time(m, &pk, NULL, NULL);
    if ((err = og_kin_check_joints(m, q0_m, v)) != OG_OK) {
        return err;
    }
    if ((err = og_kin_check_joints(m, q1_m, v)) != OG_OK) {
        if (v != NULL) {
            v->t_s = t_scale;
        }
        return err;
    }
    for (int k = 1; k < n - 1; k++) {
        og_real tau = (og_real)k / (og_real)(n - 1);
        og_real s, q[3];
        og_traj_quintic(tau, &s, NULL, NULL);
        for (int i = 0; i < 3; i++) {
            q[i] = lerp(q0_m[i], q1_m[i], s);
        }
        if ((err = og_kin_check_joints(m, q, v)) != OG_OK) {
            if (v != NULL) {
                v->t_s = tau * t_scale;
            }
            return err;
        }
    }
    if ((err = choose_time(m, &pk, t_f_s, &w.t_f_s, v)) != OG_OK) {
        return err;
    }
    *t = w;
    return OG_OK;
}

/* A line's geometry into w after checking the arguments. */
static int line_geometry(const og_real p0_m[3], const og_real p1_m[3], og_real t_f_s, og_traj *w,
                         og_violation *v)
{
    const og_real *const vecs[] = {p0_m, p1_m};
    int err;

    *w = traj_of_kind(OG_TRAJ_LINE);
    if ((err = check_args(vecs, 2, t_f_s, v)) != OG_OK) {
        return err;
    }
    for (int i = 0; i < 3; i++) {
        w->p0_m[i] = p0_m[i];
        w->p1_m[i] = p1_m[i];
    }
    return OG_OK;
}

int og_traj_line_init(const og_machine *m, const og_real p0_m[3], const og_real p1_m[3],
                      og_real t_f_s, og_traj *t, og_violation *v)
{
    og_traj w;
    int err;

    if ((err = line_geometry(p0_m, p1_m, t_f_s, &w, v)) != OG_OK) {
        return err;
    }
    if ((err = cart_init(m, &w, t_f_s, 0, NULL, v)) != OG_OK) {
        return err;
    }
    *t = w;
    return OG_OK;
}

int og_traj_line_plan(const og_machine *m, const og_real p0_m[3], const og_real p1_m[3],
                      og_real t_floor_s, og_traj *t, og_real *t_joint_s, og_violation *v)
{
    og_traj w;
    int err;

    if ((err = line_geometry(p0_m, p1_m, t_floor_s, &w, v)) != OG_OK) {
        return err;
    }
    if ((err = cart_init(m, &w, 0, t_floor_s, t_joint_s, v)) != OG_OK) {
        return err;
    }
    *t = w;
    return OG_OK;
}

/* Euclidean norm of a 3-vector. */
static og_real norm3(const og_real a[3])
{
    return og_sqrt(a[0] * a[0] + a[1] * a[1] + a[2] * a[2]);
}

/* A helix's geometry into w after checking the arguments: u, v normalised, v made orthogonal to
 * u, n = u x v. */
static int helix_geometry(const og_real centre_m[3], const og_real u[3], const og_real v[3],
                          og_real radius_m, og_real angle0_rad, og_real sweep_rad, og_real helix_m,
                          og_real t_f_s, og_traj *w, og_violation *viol)
{
    const og_real *const vecs[] = {centre_m, u, v};
    og_real nu, nv, dot;
    int err;

    *w = traj_of_kind(OG_TRAJ_ARC);
    if ((err = check_args(vecs, 3, t_f_s, viol)) != OG_OK) {
        return err;
    }
    if (!isfinite(radius_m) || !isfinite(angle0_rad) || !isfinite(sweep_rad) ||
        !isfinite(helix_m)) {
        return invalid(viol, OG_CONSTRAINT_FINITE, -1,
                       !isfinite(radius_m) ? radius_m
                                           : (!isfinite(angle0_rad)
                                                  ? angle0_rad
                                                  : (!isfinite(sweep_rad) ? sweep_rad : helix_m)));
    }
    if (!(radius_m > 0)) {
        return invalid(viol, OG_CONSTRAINT_NONE, -1, radius_m);
    }
    if (sweep_rad == 0) {
        return invalid(viol, OG_CONSTRAINT_NONE, -1, sweep_rad);
    }
    nu = norm3(u);
    nv = norm3(v);
    if (!(nu > 0) || !(nv > 0)) {
        return invalid(viol, OG_CONSTRAINT_NONE, -1, og_fmin(nu, nv));
    }
    for (int i = 0; i < 3; i++) {
        w->u[i] = u[i] / nu;
        w->v[i] = v[i] / nv;
    }
    dot = w->u[0] * w->v[0] + w->u[1] * w->v[1] + w->u[2] * w->v[2];
    if (!(og_fabs(dot) <= ORTHO_TOL)) {
        return og_violation_set(viol, OG_EINVAL, OG_CONSTRAINT_NONE, -1, og_fabs(dot), ORTHO_TOL);
    }
    /* Remove the residual u component so the path is an exact circle. */
    for (int i = 0; i < 3; i++) {
        w->v[i] -= dot * w->u[i];
    }
    nv = norm3(w->v);
    for (int i = 0; i < 3; i++) {
        w->v[i] /= nv;
        w->centre_m[i] = centre_m[i];
    }
    for (int i = 0; i < 3; i++) {
        int j = (i + 1) % 3, k = (i + 2) % 3;
        w->n[i] = w->u[j] * w->v[k] - w->u[k] * w->v[j];
    }
    w->radius_m = radius_m;
    w->angle0_rad = angle0_rad;
    w->sweep_rad = sweep_rad;
    w->helix_m = helix_m;
    return OG_OK;
}

int og_traj_helix_init(const og_machine *m, const og_real centre_m[3], const og_real u[3],
                       const og_real v[3], og_real radius_m, og_real angle0_rad, og_real sweep_rad,
                       og_real helix_m, og_real t_f_s, og_traj *t, og_violation *viol)
{
    og_traj w;
    int err;

    if ((err = helix_geometry(centre_m, u, v, radius_m, angle0_rad, sweep_rad, helix_m, t_f_s, &w,
                              viol)) != OG_OK) {
        return err;
    }
    if ((err = cart_init(m, &w, t_f_s, 0, NULL, viol)) != OG_OK) {
        return err;
    }
    *t = w;
    return OG_OK;
}

int og_traj_helix_plan(const og_machine *m, const og_real centre_m[3], const og_real u[3],
                       const og_real v[3], og_real radius_m, og_real angle0_rad, og_real sweep_rad,
                       og_real helix_m, og_real t_floor_s, og_traj *t, og_real *t_joint_s,
                       og_violation *viol)
{
    og_traj w;
    int err;

    if ((err = helix_geometry(centre_m, u, v, radius_m, angle0_rad, sweep_rad, helix_m, t_floor_s,
                              &w, viol)) != OG_OK) {
        return err;
    }
    if ((err = cart_init(m, &w, 0, t_floor_s, t_joint_s, viol)) != OG_OK) {
        return err;
    }
    *t = w;
    return OG_OK;
}

int og_traj_arc_init(const og_machine *m, const og_real centre_m[3], const og_real u[3],
                     const og_real v[3], og_real radius_m, og_real angle0_rad, og_real sweep_rad,
                     og_real t_f_s, og_traj *t, og_violation *viol)
{
    return og_traj_helix_init(m, centre_m, u, v, radius_m, angle0_rad, sweep_rad, 0, t_f_s, t,
                              viol);
}

int og_traj_thesis_circle(const og_machine *m, const og_thesis_circle *c, og_traj *t,
                          og_violation *v)
{
    const og_real ux[3] = {1, 0, 0};
    const og_real uy[3] = {0, 1, 0};

    return og_traj_arc_init(m, c->centre_m, ux, uy, c->radius_m, c->angle0_rad, c->sweep_rad,
                            c->t_f_s, t, v);
}

/* Joint-space state at tau, then p by the MGD, pd = J qd and pdd = J (qdd + c). */
static int joint_state(const og_machine *m, const og_traj *t, og_real tau, og_traj_sample *s)
{
    og_real r, dr, ddr, j[3][3], c[3];
    og_real sd = 0, sdd = 0;
    int err;

    og_traj_quintic(tau, &r, &dr, &ddr);
    if (t->t_f_s > 0) {
        sd = dr / t->t_f_s;
        sdd = ddr / (t->t_f_s * t->t_f_s);
    }
    for (int i = 0; i < 3; i++) {
        og_real d = t->q1_m[i] - t->q0_m[i];
        s->q_m[i] = lerp(t->q0_m[i], t->q1_m[i], r);
        s->qd_m_s[i] = d * sd;
        s->qdd_m_s2[i] = d * sdd;
    }
    if ((err = og_kin_mgd(m, s->q_m, s->p_m)) != OG_OK) {
        return err;
    }
    if ((err = og_kin_jac(m, s->p_m, s->q_m, j)) != OG_OK) {
        return err;
    }
    for (int i = 0; i < 3; i++) {
        s->pd_m_s[i] = j[i][0] * s->qd_m_s[0] + j[i][1] * s->qd_m_s[1] + j[i][2] * s->qd_m_s[2];
    }
    if ((err = og_kin_accel_bias(s->p_m, s->q_m, s->pd_m_s, s->qd_m_s, c)) != OG_OK) {
        return err;
    }
    for (int i = 0; i < 3; i++) {
        og_real a0 = s->qdd_m_s2[0] + c[0], a1 = s->qdd_m_s2[1] + c[1];
        og_real a2 = s->qdd_m_s2[2] + c[2];
        s->pdd_m_s2[i] = j[i][0] * a0 + j[i][1] * a1 + j[i][2] * a2;
    }
    return OG_OK;
}

/* Cartesian state of a profiled LINE or ARC at time t_s (clamped to its knots): the interval's
 * constant path acceleration gives s, v, a; then p(s), pd = p' v, pdd = p'' v^2 + p' a. */
static void profile_state(const og_traj *t, og_real t_s, og_real p[3], og_real pd[3],
                          og_real pdd[3])
{
    const og_traj_knot *k = t->knots;
    int lo = 0, hi = t->n_knots - 1;
    if (t_s <= k[0].t_s) {
        t_s = k[0].t_s;
    }
    if (t_s >= k[hi].t_s) {
        t_s = k[hi].t_s;
        lo = hi - 1;
    } else {
        /* The interval [lo, lo + 1] holding t_s. */
        while (hi - lo > 1) {
            int mid = (lo + hi) / 2;
            if (k[mid].t_s <= t_s) {
                lo = mid;
            } else {
                hi = mid;
            }
        }
    }
    const og_traj_knot *k0 = &k[lo], *k1 = &k[lo + 1];
    const og_real ds = k1->s_m - k0->s_m;
    const og_real a = ds > 0 ? (k1->v_m_s * k1->v_m_s - k0->v_m_s * k0->v_m_s) / (2 * ds) : 0;
    const og_real dt = t_s - k0->t_s;
    og_real sv = k0->s_m + k0->v_m_s * dt + OG_R(0.5) * a * dt * dt;
    og_real v = k0->v_m_s + a * dt;
    sv = sv < k0->s_m ? k0->s_m : (sv > k1->s_m ? k1->s_m : sv);
    v = v < 0 ? 0 : v;
    og_real dp[3], ddp[3];
    const og_real len = t->length_m;
    const og_real frac = len > 0 ? sv / len : 0;
    path_eval(t, frac < 0 ? 0 : (frac > 1 ? 1 : frac), p, dp, ddp);
    const og_real vl = len > 0 ? v / len : 0, al = len > 0 ? a / len : 0;
    for (int i = 0; i < 3; i++) {
        pd[i] = dp[i] * vl;
        pdd[i] = ddp[i] * vl * vl + dp[i] * al;
    }
}

void og_traj_path_eval(const og_traj *t, og_real frac, og_real p[3], og_real dp[3], og_real ddp[3])
{
    path_eval(t, frac, p, dp, ddp);
}

int og_traj_line_shape(const og_real p0_m[3], const og_real p1_m[3], og_traj *t)
{
    og_violation v;
    return line_geometry(p0_m, p1_m, 0, t, &v);
}

int og_traj_helix_shape(const og_real centre_m[3], const og_real u[3], const og_real v[3],
                        og_real radius_m, og_real sweep_rad, og_real helix_m, og_traj *t)
{
    og_violation viol;
    return helix_geometry(centre_m, u, v, radius_m, 0, sweep_rad, helix_m, 0, t, &viol);
}

void og_traj_sample_zero_rates(og_traj_sample *s)
{
    for (int i = 0; i < 3; i++) {
        s->pd_m_s[i] = s->pdd_m_s2[i] = s->qd_m_s[i] = s->qdd_m_s2[i] = 0;
    }
#ifdef OG_REAL_FIXED
    og_fx_sample_zero_rates(&s->fx);
#endif
}

#ifdef OG_REAL_FIXED
void og_traj_sample_fill_real(og_traj_sample *s)
{
    if (s == NULL || !s->fx_ok) {
        return;
    }
    for (int i = 0; i < 3; i++) {
        s->p_m[i] = og_fx_to_real(s->fx.p[i], OG_FX_LEN_FRAC);
        s->pd_m_s[i] = og_fx_to_real(s->fx.pd[i], OG_FX_VEL_FRAC);
        s->pdd_m_s2[i] = og_fx_to_real(s->fx.pdd[i], OG_FX_ACC_FRAC);
        s->q_m[i] = og_fx_to_real(s->fx.q[i], OG_FX_LEN_FRAC);
        s->qd_m_s[i] = og_fx_to_real(s->fx.qd[i], OG_FX_VEL_FRAC);
        s->qdd_m_s2[i] = og_fx_to_real(s->fx.qdd[i], OG_FX_ACC_FRAC);
    }
}
#endif

int og_traj_sample_at(const og_machine *m, const og_traj *t, og_real t_s, og_traj_sample *s)
{
    og_real tau = 1;
#ifdef OG_REAL_FIXED
    if (s != NULL) {
        og_traj_sample_clear_fx(s); /* og_real only */
    }
#endif

    if (!isfinite(t_s)) {
        return OG_EINVAL;
    }
    if (t->knots != NULL && (t->kind == OG_TRAJ_LINE || t->kind == OG_TRAJ_ARC)) {
        if (t->n_knots < 2) {
            return OG_EINVAL;
        }
        profile_state(t, t_s, s->p_m, s->pd_m_s, s->pdd_m_s2);
        return og_kin_cart_to_joint(m, s->p_m, s->pd_m_s, s->pdd_m_s2, s->q_m, s->qd_m_s,
                                    s->qdd_m_s2);
    }
    if (t->t_f_s > 0) {
        og_real tc = t_s < 0 ? 0 : (t_s > t->t_f_s ? t->t_f_s : t_s);
        tau = tc / t->t_f_s;
    }
    switch (t->kind) {
    case OG_TRAJ_JOINT:
        return joint_state(m, t, tau, s);
    case OG_TRAJ_LINE:
    case OG_TRAJ_ARC:
        cart_state(t, tau, t->t_f_s, s->p_m, s->pd_m_s, s->pdd_m_s2);
        return og_kin_cart_to_joint(m, s->p_m, s->pd_m_s, s->pdd_m_s2, s->q_m, s->qd_m_s,
                                    s->qdd_m_s2);
    default:
        return OG_EINVAL;
    }
}
