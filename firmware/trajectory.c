/* trajectory.c - quintic time law, minimum-time law and the motions built on them (thesis §5.1).
 *
 * A motion is a geometric path run by the time law s = r(t / t_f). For a joint move the path is
 * linear in q, so eq. 5.4 gives its minimum time exactly. For a Cartesian path the joint speed and
 * acceleration at t_f are those at t_f = 1 divided by t_f and t_f^2, so the peaks are found once
 * at t_f = 1: sampled at OG_TRAJ_CHECK_SAMPLES evenly spaced tau, every sampled local maximum near
 * the largest refined by golden-section search, then raised by PEAK_MARGIN to cover rounding.
 */
#include "trajectory.h"

#include "kinematics.h"

#include <stddef.h>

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

/* Check a Cartesian path and choose its duration. One pass over the samples checks every pose
 * and collects the joint-rate peaks at t_f = 1, refining each sampled local maximum near the
 * largest so far. A pose failure is reported at the time of its sample under t_f_s, or under the
 * minimum time of the sampled peaks when t_f_s = 0. */
static int cart_init(const og_machine *m, og_traj *t, og_real t_f_s, og_violation *v)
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
        if ((err = og_kin_check_pose(m, p, &pv)) != OG_OK && fail_err == OG_OK) {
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
    return choose_time(m, &pk, t_f_s, &t->t_f_s, v);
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

int og_traj_line_init(const og_machine *m, const og_real p0_m[3], const og_real p1_m[3],
                      og_real t_f_s, og_traj *t, og_violation *v)
{
    const og_real *const vecs[] = {p0_m, p1_m};
    og_traj w = traj_of_kind(OG_TRAJ_LINE);
    int err;

    if ((err = check_args(vecs, 2, t_f_s, v)) != OG_OK) {
        return err;
    }
    for (int i = 0; i < 3; i++) {
        w.p0_m[i] = p0_m[i];
        w.p1_m[i] = p1_m[i];
    }
    if ((err = cart_init(m, &w, t_f_s, v)) != OG_OK) {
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

int og_traj_arc_init(const og_machine *m, const og_real centre_m[3], const og_real u[3],
                     const og_real v[3], og_real radius_m, og_real angle0_rad, og_real sweep_rad,
                     og_real t_f_s, og_traj *t, og_violation *viol)
{
    const og_real *const vecs[] = {centre_m, u, v};
    og_traj w = traj_of_kind(OG_TRAJ_ARC);
    og_real nu, nv, dot;
    int err;

    if ((err = check_args(vecs, 3, t_f_s, viol)) != OG_OK) {
        return err;
    }
    if (!isfinite(radius_m) || !isfinite(angle0_rad) || !isfinite(sweep_rad)) {
        return invalid(viol, OG_CONSTRAINT_FINITE, -1,
                       !isfinite(radius_m) ? radius_m
                                           : (!isfinite(angle0_rad) ? angle0_rad : sweep_rad));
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
        w.u[i] = u[i] / nu;
        w.v[i] = v[i] / nv;
    }
    dot = w.u[0] * w.v[0] + w.u[1] * w.v[1] + w.u[2] * w.v[2];
    if (!(og_fabs(dot) <= ORTHO_TOL)) {
        return og_violation_set(viol, OG_EINVAL, OG_CONSTRAINT_NONE, -1, og_fabs(dot),
                                ORTHO_TOL);
    }
    /* Remove the residual u component so the path is an exact circle. */
    for (int i = 0; i < 3; i++) {
        w.v[i] -= dot * w.u[i];
    }
    nv = norm3(w.v);
    for (int i = 0; i < 3; i++) {
        w.v[i] /= nv;
        w.centre_m[i] = centre_m[i];
    }
    w.radius_m = radius_m;
    w.angle0_rad = angle0_rad;
    w.sweep_rad = sweep_rad;
    if ((err = cart_init(m, &w, t_f_s, viol)) != OG_OK) {
        return err;
    }
    *t = w;
    return OG_OK;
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

int og_traj_sample_at(const og_machine *m, const og_traj *t, og_real t_s, og_traj_sample *s)
{
    og_real tau = 1;

    if (!isfinite(t_s)) {
        return OG_EINVAL;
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
