/* blend.c - corner blends and the look-ahead speed profile of a G64 run (blend.h). */
#include "blend.h"

#include "kinematics.h"

#include <string.h>

/* A line shorter than this is what rounding leaves of one two blends took whole: dropped (the
 * float build rounds ~0.3 m points to ~3e-8 m). */
#ifdef OG_REAL_FLOAT
#define MIN_PIECE_M OG_R(1e-7)
#else
#define MIN_PIECE_M OG_R(1e-9)
#endif

/* Intervals shorter than this keep one speed (a = 0): over a few nanometres the bisection's
 * rounding of the speeds alone would make a path acceleration of hundreds of m/s^2. */
#define MIN_DS_M OG_R(1e-6)

/* Bisection steps of the speed searches (2^-24 of the bracket). */
#define BISECT 24

size_t og_blend_knots_bound(size_t n_blocks)
{
    return 2 * n_blocks * (OG_BLEND_KNOTS + 1) + 2;
}

static og_real dot3(const og_real a[3], const og_real b[3])
{
    return a[0] * b[0] + a[1] * b[1] + a[2] * b[2];
}

static og_real norm3(const og_real a[3])
{
    return og_sqrt(dot3(a, a));
}

/* The angle between two unit directions (rad), from the cross and dot products: accurate near 0,
 * where the dot product alone is not (1 - cos of 1e-3 is a few float ulps). */
static og_real turn_angle(const og_real u1[3], const og_real u2[3])
{
    og_real cr[3];
    for (int i = 0; i < 3; i++) {
        cr[i] = u1[(i + 1) % 3] * u2[(i + 2) % 3] - u1[(i + 2) % 3] * u2[(i + 1) % 3];
    }
    return og_atan2(norm3(cr), dot3(u1, u2));
}

/* The element starting with block j from cur: the block's ARC, or a LINE that takes the
 * following lines too while every point they pass through is within q_tol of it (G64 Q, the
 * naive-CAM tolerance; 0: one block) and none turns back. *jn: the block after it; *feed: the
 * lowest feed of its blocks. */
static int element(const og_gcode_block *b, size_t n, size_t j, const og_real cur[3], og_real q_tol,
                   og_traj *t, og_real *len, size_t *jn, og_real *feed)
{
    *jn = j + 1;
    *feed = b[j].feed_m_s;
    if (b[j].kind == OG_GCODE_ARC) {
        int err = og_traj_helix_shape(b[j].centre_m, b[j].u, b[j].v, b[j].radius_m, b[j].sweep_rad,
                                      b[j].helix_m, t);
        og_real arc = b[j].radius_m * b[j].sweep_rad;
        *len = og_sqrt(arc * arc + b[j].helix_m * b[j].helix_m);
        return err;
    }
    size_t k = j;
    while (q_tol > 0 && k + 1 < n && b[k + 1].kind == OG_GCODE_LINE) {
        /* Would cur -> end of block k + 1 pass within q_tol of every point before it? */
        const og_real *e = b[k + 1].end_m;
        og_real d[3] = {e[0] - cur[0], e[1] - cur[1], e[2] - cur[2]};
        const og_real dd = dot3(d, d);
        int ok = dd > 0;
        for (size_t i = j; ok && i <= k; i++) {
            og_real w[3] = {b[i].end_m[0] - cur[0], b[i].end_m[1] - cur[1], b[i].end_m[2] - cur[2]};
            const og_real s = dot3(w, d) / dd;
            og_real r[3] = {w[0] - s * d[0], w[1] - s * d[1], w[2] - s * d[2]};
            ok = s > 0 && s < 1 && norm3(r) <= q_tol;
        }
        if (!ok) {
            break;
        }
        k++;
        *feed = b[k].feed_m_s < *feed ? b[k].feed_m_s : *feed;
    }
    *jn = k + 1;
    og_real d[3] = {b[k].end_m[0] - cur[0], b[k].end_m[1] - cur[1], b[k].end_m[2] - cur[2]};
    *len = norm3(d);
    return og_traj_line_shape(cur, b[k].end_m, t);
}

/* The naive-CAM tolerance of block j (G64 Q, at most half of P) and its corners' (P less it). */
static void tolerances(const og_gcode_block *b, og_real *q_tol, og_real *p_tol)
{
    og_real p = b->aux.blend_tol_m > 0 ? b->aux.blend_tol_m : OG_BLEND_DEFAULT_TOL_M;
    og_real q = b->aux.naive_tol_m;
    q = q > OG_R(0.5) * p ? OG_R(0.5) * p : q;
    *q_tol = q;
    *p_tol = p - q;
}

/* Unit tangent of t at frac 0 (end = 0) or 1 (end = 1); 0 when it has none. */
static void tangent(const og_traj *t, int end, og_real u[3])
{
    og_real p[3], dp[3], ddp[3];
    og_traj_path_eval(t, end ? OG_R(1.0) : OG_R(0.0), p, dp, ddp);
    og_real n = norm3(dp);
    for (int i = 0; i < 3; i++) {
        u[i] = n > 0 ? dp[i] / n : 0;
    }
}

/* A piece: geometry t of length len from block k into pieces[*np]. */
static int add_piece(og_blend_piece *pieces, size_t cap, size_t *np, const og_traj *t, og_real len,
                     int block, int blend, og_real dev, og_real feed)
{
    if (*np >= cap) {
        return OG_EINVAL;
    }
    og_blend_piece *pc = &pieces[(*np)++];
    memset(pc, 0, sizeof(*pc));
    pc->traj = *t;
    pc->traj.length_m = len;
    pc->length_m = len;
    pc->block = block;
    pc->blend = blend;
    pc->deviation_m = dev;
    pc->feed_m_s = feed;
    og_real p[3], dp[3], ddp[3];
    og_traj_path_eval(t, OG_R(1.0), p, dp, ddp);
    for (int i = 0; i < 3; i++) {
        pc->end_m[i] = p[i];
    }
    return OG_OK;
}

/* The limits at a knot: from the piece's joint rates (q', q''), the feed, the margin. */
static og_real knot_vlim(const og_machine *m, const og_real qp[3], const og_real qpp[3],
                         og_real feed)
{
    og_real v = feed;
    for (int i = 0; i < 3; i++) {
        const og_real vq = OG_BLEND_MARGIN * m->qd_max_m_s[i];
        const og_real aq = OG_BLEND_MARGIN * m->qdd_max_m_s2[i];
        if (og_fabs(qp[i]) * v > vq) {
            v = vq / og_fabs(qp[i]);
        }
        if (og_fabs(qpp[i]) * v * v > aq) {
            v = og_sqrt(aq / og_fabs(qpp[i]));
        }
    }
    return v;
}

/* The range [lo, hi] of path accelerations (m/s^2) the joint limits allow at speed v. */
static void accel_range(const og_machine *m, const og_real qp[3], const og_real qpp[3], og_real v,
                        og_real *lo, og_real *hi)
{
    og_real l = -OG_R(1e30), h = OG_R(1e30);
    for (int i = 0; i < 3; i++) {
        const og_real aq = OG_BLEND_MARGIN * m->qdd_max_m_s2[i];
        const og_real c = qpp[i] * v * v;
        if (og_fabs(qp[i]) < OG_R(1e-12)) {
            continue;
        }
        og_real a1 = (-aq - c) / qp[i], a2 = (aq - c) / qp[i];
        if (a1 > a2) {
            og_real x = a1;
            a1 = a2;
            a2 = x;
        }
        l = a1 > l ? a1 : l;
        h = a2 < h ? a2 : h;
    }
    *lo = l;
    *hi = h;
}

int og_blend_run(const og_machine *m, const og_gcode_block *b, size_t n, const og_real start_m[3],
                 og_blend_piece *pieces, size_t cap, size_t *n_pieces, og_traj_knot *knots,
                 size_t knots_cap, size_t *n_knots, const og_blend_work *work, og_violation *v)
{
    og_violation v_local;
    og_violation *viol = v != NULL ? v : &v_local;
    if (m == NULL || b == NULL || start_m == NULL || pieces == NULL || n_pieces == NULL ||
        knots == NULL || n_knots == NULL || work == NULL || work->cap < knots_cap || n == 0) {
        return OG_EINVAL;
    }
    *n_pieces = 0;
    *n_knots = 0;
    og_violation_set(viol, OG_OK, OG_CONSTRAINT_NONE, -1, 0, 0);

    /* 1. Geometry: each block's element, the corners between two lines rounded. trim[j]: how
     * much of element j's start is taken by the blend before it. */
    og_real cur[3] = {start_m[0], start_m[1], start_m[2]};
    og_traj el, next_el;
    og_real len, next_len, trim_start = 0;
    size_t np = 0;
    for (size_t j = 0; j < n; j++) {
        if (b[j].kind != OG_GCODE_LINE && b[j].kind != OG_GCODE_ARC) {
            return OG_EINVAL;
        }
    }
    size_t bj = 0, bn, bnn = 0;
    og_real q_tol, p_tol, feed, next_feed = 0;
    tolerances(&b[0], &q_tol, &p_tol);
    if (element(b, n, 0, cur, q_tol, &el, &len, &bn, &feed) != OG_OK) {
        return OG_EINVAL;
    }
    while (bj < n) {
        og_real trim_end = 0, rho = 0, theta = 0, dev = 0;
        og_real u1[3], u2[3], corner[3];
        int has_next = bn < n, blend = 0;
        if (has_next) {
            og_real p[3], dp[3], ddp[3], q2, p2;
            og_traj_path_eval(&el, OG_R(1.0), p, dp, ddp);
            tolerances(&b[bn], &q2, &p2);
            if (element(b, n, bn, p, q2, &next_el, &next_len, &bnn, &next_feed) != OG_OK) {
                return OG_EINVAL;
            }
            for (int i = 0; i < 3; i++) {
                corner[i] = p[i];
            }
            tangent(&el, 1, u1);
            tangent(&next_el, 0, u2);
            theta = turn_angle(u1, u2);
            if (b[bj].kind == OG_GCODE_LINE && b[bn].kind == OG_GCODE_LINE &&
                theta > OG_BLEND_TANGENT_RAD && theta <= OG_BLEND_MAX_TURN_RAD && len > 0 &&
                next_len > 0) {
                const og_real tol = p_tol < p2 ? p_tol : p2;
                const og_real half = OG_R(0.5) * theta;
                const og_real tn = og_sin(half) / og_cos(half);
                const og_real k_dev = OG_R(1.0) / og_cos(half) - 1;
                /* Each corner may take half of each of its lines: two corners never overlap,
                 * and evenly spaced chords (a CAM curve) become arcs end to end. */
                const og_real room = OG_R(0.5) * (len < next_len ? len : next_len);
                rho = tol / k_dev;
                if (rho * tn > room) {
                    rho = room / tn;
                }
                trim_end = rho * tn;
                dev = rho * k_dev;
                blend = rho > 0 && trim_end > 0;
            }
            p_tol = p2;
            q_tol = q2;
        }
        /* The element's own piece (a line trimmed at both ends). */
        if (el.kind == OG_TRAJ_LINE) {
            og_real p0[3], p1[3], d[3];
            for (int i = 0; i < 3; i++) {
                d[i] = len > 0 ? (el.p1_m[i] - el.p0_m[i]) / len : 0;
                p0[i] = el.p0_m[i] + trim_start * d[i];
                p1[i] = el.p1_m[i] - trim_end * d[i];
            }
            const og_real l = len - trim_start - trim_end;
            if (l > MIN_PIECE_M) {
                og_traj t;
                if (og_traj_line_shape(p0, p1, &t) != OG_OK ||
                    add_piece(pieces, cap, &np, &t, l, (int)bj, 0, 0, feed) != OG_OK) {
                    return OG_EINVAL;
                }
            }
        } else if (add_piece(pieces, cap, &np, &el, len, (int)bj, 0, 0, feed) != OG_OK) {
            return OG_EINVAL;
        }
        /* The corner's blend: an arc tangent to both lines, from T1 = corner - d u1. */
        if (blend) {
            og_real nrm[3], cen[3], ua[3];
            for (int i = 0; i < 3; i++) {
                nrm[i] = u2[i] - dot3(u2, u1) * u1[i];
            }
            const og_real nn = norm3(nrm);
            for (int i = 0; i < 3; i++) {
                nrm[i] /= nn;
                cen[i] = corner[i] - trim_end * u1[i] + rho * nrm[i];
                ua[i] = -nrm[i];
            }
            og_traj t;
            const og_real fb = feed < next_feed ? feed : next_feed;
            if (og_traj_helix_shape(cen, ua, u1, rho, theta, 0, &t) != OG_OK ||
                add_piece(pieces, cap, &np, &t, rho * theta, (int)bj, 1, dev, fb) != OG_OK) {
                return OG_EINVAL;
            }
        }
        bj = bn;
        if (has_next) {
            el = next_el;
            len = next_len;
            feed = next_feed;
            bn = bnn;
            trim_start = blend ? trim_end : 0;
        }
    }

    /* 2. Knots: per piece, its intervals; at each knot the joint rates of its piece. */
    size_t nk = 0;
    for (size_t j = 0; j < np; j++) {
        og_blend_piece *pc = &pieces[j];
        og_traj *t = &pc->traj;
        /* Two intervals at least: a piece between two stops accelerates, then decelerates. */
        int iv = 2;
        const og_real by_len = pc->length_m / OG_BLEND_DS_M;
        const og_real by_ang = t->kind == OG_TRAJ_ARC ? og_fabs(t->sweep_rad) / OG_BLEND_DA_RAD : 0;
        const og_real want = by_len > by_ang ? by_len : by_ang;
        while (iv < OG_BLEND_KNOTS && (og_real)iv < want) {
            iv++;
        }
        if (nk + (size_t)iv + 1 > knots_cap) {
            return OG_EINVAL;
        }
        t->knots = &knots[nk];
        t->n_knots = iv + 1;
        const og_real vf = pc->feed_m_s;
        for (int k = 0; k <= iv; k++) {
            const og_real frac = (og_real)k / (og_real)iv;
            og_real p[3], dp[3], ddp[3], pd[3], pdd[3], q[3];
            og_traj_path_eval(t, frac, p, dp, ddp);
            const og_real L = pc->length_m;
            for (int i = 0; i < 3; i++) {
                pd[i] = L > 0 ? dp[i] / L : 0;
                pdd[i] = L > 0 ? ddp[i] / (L * L) : 0;
            }
            int err = og_kin_cart_to_joint(m, p, pd, pdd, q, work->qp[nk], work->qpp[nk]);
            if (err != OG_OK) {
                og_real s_run = 0;
                for (size_t jj = 0; jj < j; jj++) {
                    s_run += pieces[jj].length_m;
                }
                og_kin_check_pose(m, p, viol);
                viol->t_s = s_run + frac * L;
                return err;
            }
            knots[nk].s_m = frac * L;
            knots[nk].v_m_s = 0;
            knots[nk].t_s = 0;
            work->vlim[nk] = knot_vlim(m, work->qp[nk], work->qpp[nk], vf);
            nk++;
        }
    }
    /* A boundary's two knots (end of one piece, start of the next) share one speed; s is made
     * cumulative for the passes, and put back per piece afterwards. */
    og_real s0 = 0;
    size_t kk = 0;
    for (size_t j = 0; j < np; j++) {
        for (int k = 0; k < pieces[j].traj.n_knots; k++) {
            knots[kk++].s_m += s0;
        }
        s0 += pieces[j].length_m;
    }
    /* A junction that stops (not blended, not tangent) has no speed. The direction of a
     * leftover line of less than MIN_DS_M (rounding between two blends) means nothing: the
     * junction is judged between the pieces around it. */
    kk = 0;
    for (size_t j = 0; j + 1 < np; j++) {
        kk += (size_t)pieces[j].traj.n_knots;
        og_real u1[3], u2[3];
        size_t a = j, c = j + 1;
        while (a > 0 && pieces[a].length_m < MIN_DS_M) {
            a--;
        }
        while (c + 1 < np && pieces[c].length_m < MIN_DS_M) {
            c++;
        }
        tangent(&pieces[a].traj, 1, u1);
        tangent(&pieces[c].traj, 0, u2);
        if (turn_angle(u1, u2) > OG_BLEND_TANGENT_RAD) {
            work->vlim[kk - 1] = 0;
            work->vlim[kk] = 0;
        }
    }

    /* 3. Speeds: look-ahead windows of OG_BLEND_WINDOW pieces ending at rest; half of each is
     * committed. */
    size_t done = 0;      /* pieces committed */
    size_t kdone = 0;     /* their knots */
    og_real v_commit = 0; /* speed at the first knot not committed */
    while (done < np) {
        /* The window: OG_BLEND_WINDOW pieces and OG_BLEND_WINDOW_M of path at least (short
         * chords: a piece count alone would leave too little room to stop), capped. */
        size_t end = done;
        og_real wlen = 0;
        while (end < np && end - done < OG_BLEND_WINDOW_MAX &&
               (end - done < OG_BLEND_WINDOW || wlen < OG_BLEND_WINDOW_M)) {
            wlen += pieces[end].length_m;
            end++;
        }
        size_t kend = kdone;
        for (size_t j = done; j < end; j++) {
            kend += (size_t)pieces[j].traj.n_knots;
        }
        /* Backward from rest at the window's end (the speeds in v_m_s), each speed the largest
         * that still decelerates to the next one within the limits at both ends. */
        {
            knots[kend - 1].v_m_s = 0;
            for (size_t k = kend - 1; k-- > kdone;) {
                og_real vnext = knots[k + 1].v_m_s;
                const og_real ds = knots[k + 1].s_m - knots[k].s_m;
                if (!(ds > MIN_DS_M)) {
                    knots[k].v_m_s = vnext < work->vlim[k] ? vnext : work->vlim[k];
                    continue;
                }
                og_real lo1, hi1, lo0, hi0;
                accel_range(m, work->qp[k + 1], work->qpp[k + 1], vnext, &lo1, &hi1);
                og_real good = 0, bad = work->vlim[k];
                accel_range(m, work->qp[k], work->qpp[k], bad, &lo0, &hi0);
                og_real a = (vnext * vnext - bad * bad) / (2 * ds);
                if (a >= (lo0 > lo1 ? lo0 : lo1)) {
                    knots[k].v_m_s = bad;
                    continue;
                }
                for (int it = 0; it < BISECT; it++) {
                    const og_real vv = OG_R(0.5) * (good + bad);
                    accel_range(m, work->qp[k], work->qpp[k], vv, &lo0, &hi0);
                    a = (vnext * vnext - vv * vv) / (2 * ds);
                    if (a >= (lo0 > lo1 ? lo0 : lo1)) {
                        good = vv;
                    } else {
                        bad = vv;
                    }
                }
                knots[k].v_m_s = good;
            }
        }
        /* Forward from the committed speed: each the largest below the backward one that the
         * acceleration limits at both ends reach. */
        knots[kdone].v_m_s = v_commit < knots[kdone].v_m_s ? v_commit : knots[kdone].v_m_s;
        for (size_t k = kdone; k + 1 < kend; k++) {
            const og_real ds = knots[k + 1].s_m - knots[k].s_m;
            const og_real vk = knots[k].v_m_s, vb1 = knots[k + 1].v_m_s;
            if (!(ds > MIN_DS_M)) {
                knots[k + 1].v_m_s = vk < vb1 ? vk : vb1;
                continue;
            }
            og_real lo0, hi0, lo1, hi1;
            accel_range(m, work->qp[k], work->qpp[k], vk, &lo0, &hi0);
            og_real good = 0, bad = vb1;
            accel_range(m, work->qp[k + 1], work->qpp[k + 1], bad, &lo1, &hi1);
            og_real a = (bad * bad - vk * vk) / (2 * ds);
            if (a <= (hi0 < hi1 ? hi0 : hi1)) {
                continue; /* the backward speed is reached */
            }
            for (int it = 0; it < BISECT; it++) {
                const og_real vv = OG_R(0.5) * (good + bad);
                accel_range(m, work->qp[k + 1], work->qpp[k + 1], vv, &lo1, &hi1);
                a = (vv * vv - vk * vk) / (2 * ds);
                if (a <= (hi0 < hi1 ? hi0 : hi1)) {
                    good = vv;
                } else {
                    bad = vv;
                }
            }
            knots[k + 1].v_m_s = good;
        }
        /* Commit half the window (all of it at the run's end). */
        size_t commit = end == np ? end : done + (end - done + 1) / 2;
        if (commit > end) {
            commit = end;
        }
        for (size_t j = done; j < commit; j++) {
            kdone += (size_t)pieces[j].traj.n_knots;
        }
        done = commit;
        v_commit = done < np ? knots[kdone].v_m_s : 0;
    }

    /* 4. Times along each piece; s back to per-piece; flow at the ends. */
    kk = 0;
    og_real s_base = 0;
    for (size_t j = 0; j < np; j++) {
        og_blend_piece *pc = &pieces[j];
        og_traj_knot *k = &knots[kk];
        const int nkp = pc->traj.n_knots;
        og_real t = 0;
        for (int i = 0; i < nkp; i++) {
            k[i].s_m -= s_base;
        }
        k[0].t_s = 0;
        for (int i = 0; i + 1 < nkp; i++) {
            const og_real ds = k[i + 1].s_m - k[i].s_m;
            og_real vs = k[i].v_m_s + k[i + 1].v_m_s;
            if (ds > 0 && !(vs > 0)) {
                /* Both ends at rest inside a piece: a singular knot stopped it. */
                og_kin_check_pose(m, pc->end_m, viol);
                return OG_ESINGULAR;
            }
            t += ds > 0 ? 2 * ds / vs : 0;
            k[i + 1].t_s = t;
        }
        pc->traj.t_f_s = t;
        pc->v_end_m_s = k[nkp - 1].v_m_s;
        s_base += pc->length_m;
        kk += (size_t)nkp;
    }
    *n_pieces = np;
    *n_knots = kk;
    return OG_OK;
}
