/* fx_kin.c - the geometric and kinematic models of kinematics.c in Q formats (fx_kin.h).
 *
 * Integer only after og_fx_kin_model_init: int64_t products, rounded to nearest when shifted
 * back, saturated where a value can leave its format (the comments say where and why not).
 * Each division is one og_fx_div: an exactly rounded quotient, or a reciprocal with 30
 * significant bits (recip64) shared by the products that need it; square roots go through
 * og_fx_isqrt64. Per call (og_fx_div / og_fx_isqrt64): MGI 0 / 3, MGD 3 / 1 (og_fx_kin_mgd_near
 * from a near start 1 / 0), J^-1 3 / 0, J 1 / 0, the acceleration bias 3 / 0, cart_to_joint
 * 0 / 3 (its rows' reciprocals come with the roots, og_fx_isqrt64_recip). The Cortex-M3's
 * figures per servo period: make mcu-bench (docs/mcu.md).
 */
#include "fx_kin.h"

#include <stddef.h>

/* Fractional bits of the formats used here (fx.h's for the public ones). */
#define LEN OG_FX_LEN_FRAC     /* 29: m */
#define VEL OG_FX_VEL_FRAC     /* 26: m/s */
#define ACC OG_FX_ACC_FRAC     /* 20: m/s^2 */
#define RATIO OG_FX_RATIO_FRAC /* 28 */

/* J and J^-1 entries of magnitude 8 or more do not fit Q3.28: a transmission factor of 8 is far
 * past the machine's [1/2, 2], so such a pose counts as singular. */
#define RATIO_LIMIT 8

/* Number of significant bits of v (0 for 0): CLZ where the compiler has it (one instruction
 * per word on the Cortex-M3), a binary search otherwise. */
static int bitlen64(uint64_t v)
{
#if defined(__GNUC__)
    return v == 0 ? 0 : 64 - __builtin_clzll(v);
#else
    int n = 0;
    for (int step = 32; step > 0; step /= 2) {
        if (v >> step) {
            v >>= step;
            n += step;
        }
    }
    return n + (int)v;
#endif
}

/* round(x m / 2^n) for any int64_t x and int32_t m, saturated at +-2^62 (callers narrow
 * further): any n when x fits int32_t (the common, cheap case), n >= 1 otherwise. A wider x m is
 * split as (x_hi 2^32 + x_lo) m: both partial products fit int64_t. Past 32 bits of shift the
 * lowest 32 bits of x_lo m are dropped before rounding (an error below 2^(32-n) of the last
 * place). */
static int64_t mul_shift(int64_t x, int32_t m, int n)
{
    const int64_t sat = (int64_t)1 << 62;
    if (x >= INT32_MIN && x <= INT32_MAX) {
        const int64_t pr = x * m; /* |pr| <= 2^62 */
        if (n > 0) {
            return n > 62 ? 0 : og_fx_rshift64(pr, n);
        }
        if (n < -30 || pr >= sat >> -n || pr <= -(sat >> -n)) {
            return pr == 0 ? 0 : (pr > 0 ? sat : -sat);
        }
        return pr * ((int64_t)1 << -n);
    }
    const int64_t hi = x >> 32;                        /* floor(x / 2^32), |hi| <= 2^31 */
    const int64_t lo = (int64_t)(uint32_t)(uint64_t)x; /* x - hi 2^32 in [0, 2^32) */
    const int64_t t = hi * m;                          /* |t| <= 2^62 */
    const int64_t u = lo * m;                          /* |u| < 2^63 */
    if (n >= 32) {
        const int64_t s = t + (u >> 32); /* floor(x m / 2^32), |s| <= 2^62 + 2^31 */
        if (n == 32) {
            return s + (((uint64_t)u & 0xffffffffu) >= 0x80000000u ? 1 : 0);
        }
        return n - 32 > 62 ? 0 : og_fx_rshift64(s, n - 32);
    }
    const int64_t lim = (int64_t)1 << (30 + n); /* |t| 2^(32-n) >= 2^62: saturate */
    if (t >= lim || t <= -lim) {
        return t > 0 ? sat : -sat;
    }
    return t * ((int64_t)1 << (32 - n)) + og_fx_rshift64(u, n);
}

/* A reciprocal with 30 significant bits: 1/d ~= m / 2^sh, 2^29 < |m| <= 2^30, sh = 29 +
 * bitlen(|d|) (so x / d = x m / 2^sh, shifted by the formats' difference). One og_fx_div; the
 * relative error is at most 1.5 2^-30 (d rounded to 31 bits, then the quotient). d != 0. */
typedef struct fx_recip {
    int32_t m;
    int sh;
} fx_recip;

static fx_recip recip64(int64_t d)
{
    const uint64_t ud = d < 0 ? (uint64_t)0 - (uint64_t)d : (uint64_t)d;
    int b = bitlen64(ud);
    int32_t den;
    int64_t num;
    if (b > 31) {
        uint64_t r = ((ud >> (b - 32)) + 1) >> 1; /* the top 31 bits, rounded */
        if (r >> 31) {
            r >>= 1;
            b++;
        }
        den = (int32_t)r; /* in [2^30, 2^31) */
        num = (int64_t)1 << 60;
    } else {
        den = (int32_t)ud; /* in [2^(b-1), 2^b) */
        num = (int64_t)1 << (29 + b);
    }
    const int32_t m = og_fx_div(num, den); /* in (2^29, 2^30] */
    return (fx_recip){d < 0 ? -m : m, 29 + b};
}

/* x / d = x m / 2^(sh + extra), rounded and saturated to int32_t: extra = x's fractional bits
 * - d's - the result's (sh + extra >= 1 for every call here). */
static int32_t div_recip(int64_t x, fx_recip r, int extra)
{
    return og_fx_sat32(mul_shift(x, r.m, r.sh + extra));
}

/* sqrt(x) rounded to nearest from r = floor(sqrt(x)): (r + 1/2)^2 = r^2 + r + 1/4, so round up
 * when x - r^2 > r. x < 2^62 here, so the root stays below 2^31. */
static int32_t isqrt_round(uint64_t x)
{
    uint64_t r = og_fx_isqrt64(x);
    if (x - r * r > r) {
        r++;
    }
    return (int32_t)r;
}

/* isqrt_round(x), and -1 / sqrt(x) in the fx_recip form (og_fx_isqrt64_recip: within 2^-28,
 * recip64's 1.5 2^-30 about twice over). x > 0. */
static int32_t isqrt_round_neg_recip(uint64_t x, fx_recip *nr)
{
    uint32_t m;
    int sh;
    uint64_t r = og_fx_isqrt64_recip(x, &m, &sh);
    if (x - r * r > r) {
        r++;
    }
    *nr = (fx_recip){-(int32_t)m, sh};
    return (int32_t)r;
}

int og_fx_kin_model_init(const og_machine *m, og_fx_kin_model *k)
{
    bool ok = true;
    const int32_t l = og_fx_from_real(m->leg_length_m, LEN, &ok);

    /* L < 2 m keeps L^2 < 2^60 in Q58 and every q = MGI(p) <= 2L inside og_fx_len; L > 1/8 m
     * keeps 1/L inside Q3.28. */
    if (!ok || l <= OG_FX_ONE(LEN) / 8 || l >= 2 * OG_FX_ONE(LEN)) {
        return OG_EINVAL;
    }
    k->leg_length = l;
    k->leg_length_sq = (int64_t)l * l;
    k->inv_leg_length = og_fx_div((int64_t)1 << (LEN + RATIO), l);
    k->residual_tol = (int64_t)l * 16; /* L 2^-25 in Q58 */
    return OG_OK;
}

/* The three legs' L^2 - p_j^2 - p_k^2 in Q58, or OG_EUNREACHABLE when one is negative: exact,
 * L^2 < 2^60 and each square is at most 2^62, so it stays above -2^63. */
static int mgi_radicands(const og_fx_kin_model *k, const og_fx_len p[3], int64_t r[3])
{
    for (int i = 0; i < 3; i++) {
        const int j = (i + 1) % 3, l = (i + 2) % 3;
        r[i] = k->leg_length_sq - (int64_t)p[j] * p[j] - (int64_t)p[l] * p[l];
        if (r[i] < 0) {
            return OG_EUNREACHABLE;
        }
    }
    return OG_OK;
}

/* The three leg roots sqrt(L^2 - p_j^2 - p_k^2) in Q29 (rounded), or OG_EUNREACHABLE. */
static int mgi_roots(const og_fx_kin_model *k, const og_fx_len p[3], int32_t root[3])
{
    int64_t r[3];
    const int err = mgi_radicands(k, p, r);
    if (err != OG_OK) {
        return err;
    }
    for (int i = 0; i < 3; i++) {
        root[i] = isqrt_round((uint64_t)r[i]);
    }
    return OG_OK;
}

int og_fx_kin_mgi(const og_fx_kin_model *k, const og_fx_len p[3], og_fx_len q[3])
{
    int32_t root[3];
    const int err = mgi_roots(k, p, root);
    if (err != OG_OK) {
        return err;
    }
    /* All three roots real means |p_i| <= L, so q_i <= 2L < 4 m: the saturation never acts. */
    for (int i = 0; i < 3; i++) {
        q[i] = og_fx_sat32((int64_t)p[i] + root[i]);
    }
    return OG_OK;
}

/* The rows u_i = p - q_i e_i of the constraints' half-gradient U (Q29). Consistent (p, q) have
 * |u_i| = L < 2 m; the diagonal saturates only for inconsistent input. */
static void leg_vectors(const og_fx_len p[3], const og_fx_len q[3], int32_t u[3][3])
{
    for (int i = 0; i < 3; i++) {
        for (int c = 0; c < 3; c++) {
            u[i][c] = c == i ? og_fx_sub(p[c], q[i]) : p[c];
        }
    }
}

/* |u|^2 of a row in Q58, exact: three squares of at most 2^62 sum below 2^64. */
static uint64_t norm2(const int32_t u[3])
{
    uint64_t s = 0;
    for (int c = 0; c < 3; c++) {
        s += (uint64_t)((int64_t)u[c] * u[c]);
    }
    return s;
}

/* Cofactors of U (entries in one format Qf; cof[i][c] the signed minor of u[i][c]) scaled by
 * 2^-e, and det U = sum_c u_0c cof_0c / 4 (Q(3f - e - 2)): U^-1 = cof^T / det whatever e. With
 * e < 0 the scale is chosen so that the largest cofactor has 31 bits; otherwise e is given (the
 * result saturates if a cofactor does not fit). A minor is below 2^63 (two products of int32_t),
 * the quarter products keep det's sum in range. Returns det. */
static int64_t cofactors(const int32_t u[3][3], int e, int32_t cof[3][3])
{
    int64_t minor[3][3];
    uint64_t big = 0;
    for (int i = 0; i < 3; i++) {
        const int i1 = (i + 1) % 3, i2 = (i + 2) % 3;
        for (int c = 0; c < 3; c++) {
            const int c1 = (c + 1) % 3, c2 = (c + 2) % 3;
            const int64_t v = (int64_t)u[i1][c1] * u[i2][c2] - (int64_t)u[i1][c2] * u[i2][c1];
            if (e < 0) {
                const uint64_t av = v < 0 ? (uint64_t)0 - (uint64_t)v : (uint64_t)v;
                big = av > big ? av : big;
            }
            minor[i][c] = v;
        }
    }
    if (e < 0) {
        const int b = bitlen64(big);
        e = b > 31 ? b - 31 : 0;
    }
    for (int i = 0; i < 3; i++) {
        for (int c = 0; c < 3; c++) {
            cof[i][c] = e > 0 ? og_fx_round32(minor[i][c], e) : og_fx_sat32(minor[i][c]);
        }
    }
    int64_t det = 0;
    for (int c = 0; c < 3; c++) {
        det += og_fx_rshift64((int64_t)u[0][c] * cof[0][c], 2);
    }
    return det;
}

/* -f_i / 2 = (L^2 - |u_i|^2) / 2 in Q40 (f exact in Q58), clamped at +-2^-11 m^2: past that the
 * closed form has missed by about a millimetre, one Newton step cannot recover, and the final
 * residual check refuses the result. */
static int32_t half_residual_q40(const int32_t u[3], int64_t l2)
{
    const uint64_t n2 = norm2(u);
    const bool over = n2 >= (uint64_t)l2;
    const uint64_t f = over ? n2 - (uint64_t)l2 : (uint64_t)l2 - n2;
    const int32_t h = f >= (uint64_t)1 << 48 ? (int32_t)1 << 29 : (int32_t)((f + (1u << 18)) >> 19);
    return over ? -h : h;
}

/* The MGD's domain: Below L/8 (0.2 m under the joint range) the closed form's fixed formats lose
 * the precision the Newton step needs (OG_EINVAL). Spheres i and j (centres q_i e_i, q_j e_j,
 * radius L) meet only if q_i^2 + q_j^2 <= 4 L^2, exact in uint64_t (each square < 2^62,
 * 4 L^2 < 2^62): past it the double model finds a negative discriminant too (OG_EUNREACHABLE);
 * within it every q_i <= 2L, which bounds the closed form. */
static int mgd_domain(const og_fx_kin_model *k, const og_fx_len q[3])
{
    for (int i = 0; i < 3; i++) {
        if (q[i] < k->leg_length / 8) {
            return OG_EINVAL;
        }
    }
    for (int i = 0; i < 3; i++) {
        const int j = (i + 1) % 3;
        const uint64_t s = (uint64_t)((int64_t)q[i] * q[i]) + (uint64_t)((int64_t)q[j] * q[j]);
        if (s > (uint64_t)k->leg_length_sq * 4) {
            return OG_EUNREACHABLE;
        }
    }
    return OG_OK;
}

/* J = U^-1 D = cof^T D / det U from U (D its diagonal, p_i - q_i) and its cofactors scaled to
 * 31 bits (cofactors with e < 0), det their determinant: one reciprocal. J_rc = cof_cr d_c /
 * det U: cof_cr d_c (< 2^62) narrowed by 2^-31 (Q(3f - e - 31), so it fits whatever the input),
 * (Q(3f - e - 31) / Q(3f - e - 2)) -> Q28, whatever the scale; an entry of 8 or more is
 * singular. Returns OG_OK, OG_ESINGULAR (a zero det, p_i = q_i, or such an entry); j is
 * untouched on error. */
static int jac_from_cofactors(const int32_t u[3][3], const int32_t cof[3][3], int64_t det,
                              og_fx_ratio j[3][3])
{
    int32_t out[3][3];
    if (det == 0 || u[0][0] == 0 || u[1][1] == 0 || u[2][2] == 0) {
        return OG_ESINGULAR;
    }
    const fx_recip r = recip64(det);
    for (int rr = 0; rr < 3; rr++) {
        for (int c = 0; c < 3; c++) {
            const int32_t num = og_fx_round32((int64_t)cof[c][rr] * u[c][c], 31);
            const int n = r.sh - 57; /* bitlen(det) - 28: below 1 only for a tiny det */
            const int64_t v =
                n >= 1 && n <= 62 ? og_fx_rshift64((int64_t)num * r.m, n) : mul_shift(num, r.m, n);
            if (v > INT32_MAX || v < INT32_MIN) {
                return OG_ESINGULAR;
            }
            out[rr][c] = (int32_t)v;
        }
    }
    for (int rr = 0; rr < 3; rr++) {
        for (int c = 0; c < 3; c++) {
            j[rr][c] = out[rr][c];
        }
    }
    return OG_OK;
}

/* True when every |v_c| <= lim. */
static bool all_within(const int32_t v[3], int32_t lim)
{
    return v[0] <= lim && v[0] >= -lim && v[1] <= lim && v[1] >= -lim && v[2] <= lim &&
           v[2] >= -lim;
}

/* Newton's step on f_i = |p - q_i e_i|^2 - L^2 from p0: U dp = -f / 2 with the rows
 * u_i = p0 - q_i e_i, dp = cof^T (-f / 2) / det U. After the closed form (near false): the
 * cofactors in Q29 (at most L^2 for consistent rows), det in Q56, the sums of cof times -f / 2
 * (Q40, <= 2^29; below 3 2^60 in Q69) narrowed to Q50 (saturating only past 2^-19 m^4, far
 * beyond its few 1e-7 m), (Q50 / Q56) -> Q29.
 *
 * From a near start (near true): the cofactors scaled to 31 bits, as J's (the sums, below
 * 3 2^60, narrowed by 2^-31: Q(67 - e) / Q(85 - e) -> Q29 whatever their scale e; -f / 2 is
 * clamped at 2^-11 m^2, a start millimetres away); when dp is 15 um or more the step is taken
 * again with -f / 2 - |dp|^2 / 2 (f is exactly quadratic: f_i(p0 + dp) = f_i(p0) + 2 u_i dp +
 * |dp|^2, the same |dp|^2 in every row), which leaves an error of order |dp|^3 / L^2 instead of
 * |dp|^2 / L; and the result must meet the constraints four times closer (a unit or two of
 * Q2.29 off). With j, when the one step was below 2^-21 m (half an encoder increment), J at
 * p0 from the same cofactors (jac_from_cofactors) and *j_set.
 *
 * The result is refused when it still misses a constraint by more than residual_tol. Returns
 * OG_OK, OG_ESINGULAR (a zero det: the legs coplanar; or the miss). */
static int newton(const og_fx_kin_model *k, const og_fx_len q[3], const int32_t p0[3], bool near,
                  og_fx_len p[3], og_fx_ratio j[3][3], bool *j_set)
{
    const int64_t l2 = k->leg_length_sq;
    int32_t u[3][3], cof[3][3], rhs[3], dp[3], p1[3];
    bool one_pass = true;

    leg_vectors(p0, q, u);
    for (int i = 0; i < 3; i++) {
        rhs[i] = half_residual_q40(u[i], l2);
    }
    const int64_t det = cofactors(u, near ? -1 : LEN, cof);
    if (det == 0) {
        return OG_ESINGULAR;
    }
    const fx_recip rdet = recip64(det);
    const int narrow = near ? 31 : 19, extra = near ? -18 - LEN : 50 - 56 - LEN;
    for (int pass = 0; pass < (near ? 2 : 1); pass++) {
        if (pass == 1) {
            /* Within 2^-16 m (15 um) the first pass's error, |dp|^2 / L, is below half a
             * unit of Q2.29: no second pass. */
            if (all_within(dp, (int32_t)1 << (LEN - 16))) {
                break;
            }
            one_pass = false;
            /* |dp|^2 / 2: Q58 >> 19 -> Q40, bounded as the rows' -f / 2 are. */
            uint64_t d2 = 0;
            for (int c = 0; c < 3; c++) {
                d2 += (uint64_t)((int64_t)dp[c] * dp[c]);
            }
            const uint64_t h = (d2 + (1u << 18)) >> 19;
            const int32_t half = h >= (uint64_t)1 << 29 ? (int32_t)1 << 29 : (int32_t)h;
            for (int i = 0; i < 3; i++) {
                rhs[i] = og_fx_sub(rhs[i], half);
            }
        }
        for (int c = 0; c < 3; c++) {
            int64_t sum = 0;
            for (int i = 0; i < 3; i++) {
                sum += (int64_t)cof[i][c] * rhs[i];
            }
            dp[c] = div_recip(og_fx_round32(sum, narrow), rdet, extra);
        }
    }
    for (int c = 0; c < 3; c++) {
        p1[c] = og_fx_add(p0[c], dp[c]);
    }

    /* Refuse a result that still misses a constraint: near the merge of the branches, q far
     * outside the machine's scale where the closed form's formats lose their precision, or a
     * start too far away. */
    int32_t u1[3][3];
    leg_vectors(p1, q, u1);
    for (int i = 0; i < 3; i++) {
        const uint64_t n2 = norm2(u1[i]);
        const uint64_t miss = n2 >= (uint64_t)l2 ? n2 - (uint64_t)l2 : (uint64_t)l2 - n2;
        if (miss > (uint64_t)(near ? k->residual_tol / 4 : k->residual_tol)) {
            return OG_ESINGULAR;
        }
    }
    for (int i = 0; i < 3; i++) {
        p[i] = p1[i];
    }
    if (j != NULL && one_pass && all_within(dp, (int32_t)1 << (LEN - 21))) {
        *j_set = jac_from_cofactors(u, cof, det, j) == OG_OK;
    }
    return OG_OK;
}

int og_fx_kin_mgd(const og_fx_kin_model *k, const og_fx_len q[3], og_fx_len p[3])
{
    int32_t x[3], t[3], w[3], p0[3];

    const int dom = mgd_domain(k, q);
    if (dom != OG_OK) {
        return dom;
    }

    /* Closed form, in units of L: x_i = q_i / L (Q30, in [1/8, 2); the top saturates by one
     * unit), t_i = x_i^2 (Q29, < 4), w_i = t_i - 1 (Q29, in [-1, 3]). The spheres give
     * p_i = (s + w_i) / (2 x_i) with s = |p|^2 / L^2; s = sum p_i^2 times 4 t_0 t_1 t_2 is
     * A s^2 + 2 B s + C = 0 with c_i = t_j t_k, A = sum c_i, B = t_0 t_1 t_2 - A,
     * C = sum c_i w_i^2 (the double model's qa, qb / 2, qc scaled by 4 t_0 t_1 t_2). With
     * t_i + t_j <= 4 (the domain): c_i <= 4 (Q29), t_0 t_1 t_2 <= 8, A <= 12,
     * -12 <= B < 0 (1/t_i + 1/t_j >= 1), c_i |w_i| <= 4 (Q29), c_i w_i^2 <= 5.07, C <= 15.2:
     * the sums fit Q58 and Q27 holds A, B and C. The closed form needs only about 1e-6 of
     * relative precision: the Newton step squares its error. */
    for (int i = 0; i < 3; i++) {
        x[i] = og_fx_round32((int64_t)q[i] * k->inv_leg_length, LEN + RATIO - 30);
        t[i] = og_fx_round32((int64_t)x[i] * x[i], 31);
        w[i] = t[i] - OG_FX_ONE(29);
    }
    int64_t a58 = 0, c58 = 0;
    int32_t ci[3];
    for (int i = 0; i < 3; i++) {
        ci[i] = og_fx_round32((int64_t)t[(i + 1) % 3] * t[(i + 2) % 3], 29);
        const int32_t cw = og_fx_round32((int64_t)ci[i] * w[i], 29);
        a58 += (int64_t)ci[i] * OG_FX_ONE(29);
        c58 += (int64_t)cw * w[i];
    }
    const int64_t b58 = (int64_t)ci[0] * t[0] - a58;
    const int32_t qa = og_fx_round32(a58, 31), qb = og_fx_round32(b58, 31),
                  qc = og_fx_round32(c58, 31);

    /* D = B^2 - A C in Q54 (B^2 <= 144, A C <= 183). B < 0 whenever t > 0, and a real root with
     * B >= 0 would be negative (s = |p|^2 cannot be): both are a miss. A discriminant within
     * 2^-20 B^2 of zero is the merge of both branches (the double model's test, at this
     * precision: D is good to about 1e-8 B^2 in the joint range). */
    const int64_t bb = (int64_t)qb * qb;
    const int64_t disc = bb - (int64_t)qa * qc;
    const int64_t disc_tol = bb >> 20;
    if (qb >= 0 || disc < -disc_tol) {
        return OG_EUNREACHABLE;
    }
    if (disc <= disc_tol) {
        return OG_ESINGULAR;
    }

    /* The working branch is the smaller root s = C / T (Q29, <= 3), T = -B + sqrt(D) in
     * (0, 24] (Q26; the double model's product form). p_i = (s + w_i) a_i with
     * a_i = 1 / (2 x_i) = m_i h (Q27, <= 4), m_i = x_j x_k (Q30, <= 2), h = 1 / (2 G) (Q23,
     * <= 256: saturated by one unit at the domain's corner), G = x_0 x_1 x_2 (Q29, in
     * [2^-9, 2.83)). Two divisions, exactly rounded. */
    const int32_t tt = (int32_t)og_fx_rshift64(-(int64_t)qb + isqrt_round((uint64_t)disc), 1);
    const int32_t s = og_fx_div((int64_t)qc * ((int64_t)1 << 28), tt);
    int32_t mi[3];
    for (int i = 0; i < 3; i++) {
        mi[i] = og_fx_round32((int64_t)x[(i + 1) % 3] * x[(i + 2) % 3], 30);
    }
    const int32_t h = og_fx_div((int64_t)1 << 51, og_fx_round32((int64_t)mi[0] * x[0], 31));
    for (int i = 0; i < 3; i++) {
        const int32_t ai = og_fx_round32((int64_t)mi[i] * h, 26);
        const int32_t pn = og_fx_round32((int64_t)og_fx_add(s, w[i]) * ai, 26); /* Q30 */
        p0[i] = og_fx_round32((int64_t)pn * k->leg_length, 30);
    }

    /* One Newton step: it corrects a few 1e-7 m, so U^-1 needs little precision. */
    return newton(k, q, p0, false, p, NULL, NULL);
}

/* og_fx_kin_mgd_near and, with j, J from the step (newton's j and *j_set). From a start within
 * a few tenths of a millimetre the two passes land within a unit or two of the closed form (the
 * servo's starts are microns away); the residual check refuses a start too far for them, and
 * the closed form takes over. */
static int mgd_near(const og_fx_kin_model *k, const og_fx_len q[3], const og_fx_len p_near[3],
                    og_fx_len p[3], og_fx_ratio j[3][3], bool *j_set)
{
    const int dom = mgd_domain(k, q);
    if (dom != OG_OK) {
        return dom;
    }
    if (newton(k, q, p_near, true, p, j, j_set) == OG_OK) {
        return OG_OK;
    }
    return og_fx_kin_mgd(k, q, p);
}

int og_fx_kin_mgd_near(const og_fx_kin_model *k, const og_fx_len q[3], const og_fx_len p_near[3],
                       og_fx_len p[3])
{
    return mgd_near(k, q, p_near, p, NULL, NULL);
}

int og_fx_kin_mgd_jac_near(const og_fx_kin_model *k, const og_fx_len q[3],
                           const og_fx_len p_near[3], og_fx_len p[3], og_fx_ratio j[3][3])
{
    og_fx_len pp[3];
    bool j_set = false;
    int err = mgd_near(k, q, p_near, pp, j, &j_set);
    if (err == OG_OK && !j_set) {
        err = og_fx_kin_jac(pp, q, j);
    }
    for (int i = 0; i < 3 && err == OG_OK; i++) {
        p[i] = pp[i];
    }
    return err;
}

/* J^-1's rows at (p, q) refused: p_i = q_i, or an entry of magnitude 8 or more
 * (|p_k| >= 8 |p_i - q_i|: exact in int64_t). */
static int row_check(const og_fx_len p[3], const og_fx_len q[3])
{
    for (int i = 0; i < 3; i++) {
        const int64_t d = (int64_t)p[i] - q[i];
        const int64_t ad = d < 0 ? -d : d;
        if (ad == 0) {
            return OG_ESINGULAR;
        }
        for (int c = 0; c < 3; c++) {
            const int64_t ap = p[c] < 0 ? -(int64_t)p[c] : p[c];
            if (c != i && ap >= RATIO_LIMIT * ad) {
                return OG_ESINGULAR;
            }
        }
    }
    return OG_OK;
}

/* 1 / (p_i - q_i) per row, after row_check's refusals. */
static int row_recips(const og_fx_len p[3], const og_fx_len q[3], fx_recip r[3])
{
    const int err = row_check(p, q);
    if (err != OG_OK) {
        return err;
    }
    for (int i = 0; i < 3; i++) {
        r[i] = recip64((int64_t)p[i] - q[i]);
    }
    return OG_OK;
}

int og_fx_kin_jac_inv(const og_fx_len p[3], const og_fx_len q[3], og_fx_ratio jinv[3][3])
{
    fx_recip r[3];
    const int err = row_recips(p, q, r);
    if (err != OG_OK) {
        return err;
    }
    /* p_k / (p_i - q_i) in Q28: (Q29 / Q29) << 28; below 8 by row_recips (the saturation only
     * catches a value rounded up to 8). */
    for (int i = 0; i < 3; i++) {
        for (int c = 0; c < 3; c++) {
            /* shift sh - 28 = 1 + bitlen(|p_i - q_i|), in [2, 33] */
            jinv[i][c] =
                c == i ? OG_FX_ONE(RATIO) : og_fx_round32((int64_t)p[c] * r[i].m, r[i].sh - RATIO);
        }
    }
    return OG_OK;
}

int og_fx_kin_jac(const og_fx_len p[3], const og_fx_len q[3], og_fx_ratio j[3][3])
{
    int32_t u[3][3], cof[3][3];
    int64_t d[3];
    bool wide = false;

    /* J^-1 = D^-1 U with D = diag(p_i - q_i), so J = U^-1 D = cof^T D / det U: one
     * reciprocal, no J^-1 entry needed. U in Q29, or in Q28 when a p_i - q_i leaves +-4 m
     * (never for a consistent pair, whose rows have length L < 2 m). */
    for (int i = 0; i < 3; i++) {
        d[i] = (int64_t)p[i] - q[i];
        if (d[i] == 0) {
            return OG_ESINGULAR;
        }
        wide = wide || d[i] > INT32_MAX || d[i] < INT32_MIN;
    }
    for (int i = 0; i < 3; i++) {
        for (int c = 0; c < 3; c++) {
            const int64_t v = c == i ? d[i] : p[c];
            u[i][c] = wide ? og_fx_round32(v, 1) : (int32_t)v;
        }
    }
    const int64_t det = cofactors(u, -1, cof);
    return jac_from_cofactors(u, cof, det, j);
}

/* |pd - qd_i e_i|^2 in Q49: the difference exact in int64_t (|.| < 2^32, so its square < 2^64
 * in uint64_t), each square pre-shifted by 3, so the sum stays below 3 2^61. */
static int64_t rel_speed2_q49(const og_fx_vel pd[3], const og_fx_vel qd[3], int i)
{
    int64_t s = 0;
    for (int c = 0; c < 3; c++) {
        const int64_t v = c == i ? (int64_t)pd[c] - qd[i] : pd[c];
        const uint64_t av = (uint64_t)(v < 0 ? -v : v);
        s += (int64_t)((av * av + 4) >> 3);
    }
    return s;
}

int og_fx_kin_accel_bias(const og_fx_len p[3], const og_fx_len q[3], const og_fx_vel pd[3],
                         const og_fx_vel qd[3], og_fx_acc c[3])
{
    for (int i = 0; i < 3; i++) {
        if (p[i] == q[i]) {
            return OG_ESINGULAR;
        }
    }
    /* c_i = |pd - qd_i e_i|^2 / (q_i - p_i): Q49 / Q29 is Q20, one division each (exactly
     * rounded), saturated at +-2048 m/s^2 (only for |pd - qd_i e_i|^2 >= 2048 |q_i - p_i|, far
     * past the machine's speeds). A q_i - p_i past int32_t (inconsistent input, |.| >= 4 m) is
     * halved with the numerator. */
    for (int i = 0; i < 3; i++) {
        const int64_t n2 = rel_speed2_q49(pd, qd, i), d = (int64_t)q[i] - p[i];
        c[i] = d >= INT32_MIN && d <= INT32_MAX
                   ? og_fx_div(n2, (int32_t)d)
                   : og_fx_div(og_fx_rshift64(n2, 1), og_fx_round32(d, 1));
    }
    return OG_OK;
}

int og_fx_kin_cart_to_joint(const og_fx_kin_model *k, const og_fx_len p[3], const og_fx_vel pd[3],
                            const og_fx_acc pdd[3], og_fx_len q[3], og_fx_vel qd[3],
                            og_fx_acc qdd[3])
{
    int32_t qq[3], u[3][3], qdv[3];
    int64_t rr[3];
    fx_recip r[3];
    int err;

    /* The MGI's roots, each with its reciprocal from the same iteration: p_i - q_i = -root_i,
     * so -1 / sqrt(L^2 - p_j^2 - p_k^2) is the row's 1 / (p_i - q_i), shared by qd and qdd
     * (of the exact root, which the rounded one is within about 2^-27 of), no division. */
    if ((err = mgi_radicands(k, p, rr)) != OG_OK) {
        return err;
    }
    for (int i = 0; i < 3; i++) {
        const int32_t root = rr[i] > 0 ? isqrt_round_neg_recip((uint64_t)rr[i], &r[i]) : 0;
        qq[i] = og_fx_sat32((int64_t)p[i] + root); /* <= 2L: never saturates (og_fx_kin_mgi) */
    }
    /* The same refusals as og_fx_kin_jac_inv (a zero root among them). */
    if ((err = row_check(p, qq)) != OG_OK) {
        return err;
    }
    leg_vectors(p, qq, u);

    /* qd_i = (J^-1 pd)_i = u_i . pd / (p_i - q_i): the Q55 products (each < 2^61: |u| <= L)
     * summed in Q53, then (Q53 / Q29) -> Q26, saturated at +-32 m/s. */
    for (int i = 0; i < 3; i++) {
        int64_t s = 0;
        for (int c = 0; c < 3; c++) {
            s += og_fx_rshift64((int64_t)u[i][c] * pd[c], 2);
        }
        qdv[i] = div_recip(s, r[i], 53 - LEN - VEL);
    }
    if (pdd != NULL && qdd != NULL) {
        /* qdd_i = (J^-1 pdd)_i - c_i = (u_i . pdd + |pd - qd_i e_i|^2) / (p_i - q_i): the Q49
         * products and square both brought to Q47 (|sum| < 6 2^59), then (Q47 / Q29) -> Q20,
         * saturated at +-2048 m/s^2. c_i is that of the qd returned: once a qd_i saturates,
         * qdd follows the saturated value (32 m/s: never within the machine's speeds). */
        for (int i = 0; i < 3; i++) {
            int64_t s = og_fx_rshift64(rel_speed2_q49(pd, qdv, i), 2);
            for (int c = 0; c < 3; c++) {
                s += og_fx_rshift64((int64_t)u[i][c] * pdd[c], 2);
            }
            qdd[i] = div_recip(s, r[i], 47 - LEN - ACC);
        }
    }
    for (int i = 0; i < 3; i++) {
        q[i] = qq[i];
        qd[i] = qdv[i];
    }
    return OG_OK;
}
