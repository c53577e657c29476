/* fx.c - integer division, square root, sine/cosine and tanh of the fixed-point servo path, and
 * the host side's conversions (fx.h). */
#include "fx.h"

#include <stddef.h>

/* Leading zero bits of x != 0 (32 bits). */
static int clz32(uint32_t x)
{
#if defined(__GNUC__)
    return __builtin_clz(x);
#else
    int n = 0;
    while (!(x & 0x80000000u)) {
        x <<= 1;
        n++;
    }
    return n;
#endif
}

/* (u1 2^32 + u0) / v and its remainder for u1 < v (the quotient fits 32 bits), by two 16-bit
 * quotient digits on the normalised divisor (Knuth's algorithm D, as Hacker's Delight's divlu):
 * 32-bit divisions only, one UDIV each on a Cortex-M3, where a 64-bit one is a library call. */
static uint32_t div64_32(uint32_t u1, uint32_t u0, uint32_t v, uint32_t *rem)
{
    const uint32_t b = 65536u;
    const int s = clz32(v);
    v <<= s;
    const uint32_t vn1 = v >> 16, vn0 = v & 0xffffu;
    const uint32_t un32 = (u1 << s) | (s != 0 ? u0 >> (32 - s) : 0);
    const uint32_t un10 = u0 << s;
    const uint32_t un1 = un10 >> 16, un0 = un10 & 0xffffu;

    /* First digit: estimate from the top two digits, then at most two corrections. */
    uint32_t q1 = un32 / vn1;
    uint32_t rhat = un32 - q1 * vn1;
    while (q1 >= b || q1 * vn0 > b * rhat + un1) {
        q1--;
        rhat += vn1;
        if (rhat >= b) {
            break;
        }
    }
    const uint32_t un21 = un32 * b + un1 - q1 * v;
    /* Second digit, likewise. */
    uint32_t q0 = un21 / vn1;
    rhat = un21 - q0 * vn1;
    while (q0 >= b || q0 * vn0 > b * rhat + un0) {
        q0--;
        rhat += vn1;
        if (rhat >= b) {
            break;
        }
    }
    *rem = (un21 * b + un0 - q0 * v) >> s;
    return q1 * b + q0;
}

int32_t og_fx_div(int64_t num, int32_t den)
{
    const bool neg = (num < 0) != (den < 0);
    const uint64_t n = num < 0 ? (uint64_t)0 - (uint64_t)num : (uint64_t)num;
    const uint32_t d = den < 0 ? (uint32_t)0 - (uint32_t)den : (uint32_t)den;

    if (d == 0) {
        return num == 0 ? 0 : (num > 0 ? INT32_MAX : INT32_MIN);
    }
    /* A quotient of 2^32 or more saturates; below, it fits the 64 / 32-bit division. */
    const uint32_t u1 = (uint32_t)(n >> 32);
    if (u1 >= d) {
        return neg ? INT32_MIN : INT32_MAX;
    }
    uint32_t r;
    const uint32_t q = div64_32(u1, (uint32_t)n, d, &r);
    /* Round half away from zero on the magnitudes; anything at or above 2^31 saturates. */
    const uint64_t qr = (uint64_t)q + (r >= d - r ? 1u : 0u);
    if (neg) {
        return qr >= (uint64_t)1 << 31 ? INT32_MIN : -(int32_t)qr;
    }
    return qr > INT32_MAX ? INT32_MAX : (int32_t)qr;
}

/* Leading zero bits of x != 0. */
static int clz64(uint64_t x)
{
#if defined(__GNUC__)
    return __builtin_clzll(x);
#else
    int n = 0;
    while (!(x & ((uint64_t)1 << 63))) {
        x <<= 1;
        n++;
    }
    return n;
#endif
}

/* 1 / sqrt(u) in Q2.30 at the centres of the 24 intervals [i/32, (i+1)/32), i = 8..31. */
static const uint32_t rsqrt_seed[24] = {
    2083365155u, 1970666148u, 1874477404u, 1791125178u, 1717986918u, 1653133683u,
    1595110809u, 1542797797u, 1495315679u, 1451963954u, 1412176548u, 1375490368u,
    1341522400u, 1309952745u, 1280511845u, 1252970736u, 1227133513u, 1202831433u,
    1179918260u, 1158266544u, 1137764631u, 1118314230u, 1099828424u, 1082230034u};

uint32_t og_fx_isqrt64(uint64_t x)
{
    uint32_t m;
    int sh;
    return og_fx_isqrt64_recip(x, &m, &sh);
}

uint32_t og_fx_isqrt64_recip(uint64_t x, uint32_t *r_m, int *r_sh)
{
    *r_m = 0;
    *r_sh = 0;
    if (x == 0) {
        return 0;
    }
    /* Normalise by an even shift: y = x 2^e in [2^62, 2^64), u its top 32 bits. */
    const int e = clz64(x) & ~1;
    const uint64_t y = x << e;
    const uint32_t u = (uint32_t)(y >> 32);
    /* r = 1 / sqrt(u / 2^32) in Q2.30 by Newton r (3 - u r^2) / 2 from a 3 % seed: multiplies
     * only (UMULL), 1e-9 after three steps. */
    uint32_t r = rsqrt_seed[(u >> 27) - 8];
    for (int k = 0; k < 3; k++) {
        const uint32_t r2 = (uint32_t)(((uint64_t)r * r) >> 31); /* Q29 */
        const uint32_t t = (uint32_t)(((uint64_t)u * r2) >> 32); /* u r^2, Q29 */
        r = (uint32_t)(((uint64_t)r * ((3u << 29) - t)) >> 30);  /* Q30 */
    }
    /* g = u r / 2^30 ~ sqrt(y) within some 30 units; one correction by the residual
     * d = y - g^2 (g + d / (2 g), 1 / (2 g) = r / 2^63) leaves it within one. */
    /* 1 / sqrt(x) = 2^(e/2) / (2^16 sqrt(u)) = r / 2^(62 - e/2), r in (2^30, 2^31]: halved
     * (rounded) into (2^29, 2^30]. */
    *r_m = (r >> 1) + (r & 1u);
    *r_sh = 61 - e / 2;
    uint64_t g = ((uint64_t)u * r) >> 30;
    if (g > UINT32_MAX) {
        g = UINT32_MAX;
    }
    const int64_t d = (int64_t)(y - g * g);
    g = (uint64_t)((int64_t)g + (((d >> 8) * (int64_t)r) >> 55));
    /* Back to x's scale, then exact: the floor of the root. */
    uint64_t root = g >> (e / 2);
    if (root > UINT32_MAX) {
        root = UINT32_MAX;
    }
    while (root * root > x) {
        root--;
    }
    while (root < UINT32_MAX && (root + 1) * (root + 1) <= x) {
        root++;
    }
    return (uint32_t)root;
}

/* Q1.30 constants. */
#define Q30(x) ((int32_t)((x)*1073741824.0 + ((x) >= 0 ? 0.5 : -0.5)))

/* t = c + z t / 2^30 over the coefficients, highest first: Horner in Q1.30. */
static int32_t horner30(int32_t z, const int32_t *c, int n)
{
    int32_t t = c[0];
    for (int k = 1; k < n; k++) {
        t = c[k] + (int32_t)og_fx_rshift64((int64_t)z * t, 30);
    }
    return t;
}

/* sin(theta) / theta and cos(theta) for z = theta^2 in Q1.30, |theta| <= pi / 4: Taylor series
 * to theta^12 (remainder below 1e-11). */
static const int32_t sin_c[] = {Q30(-1.0 / 39916800.0), Q30(1.0 / 362880.0), Q30(-1.0 / 5040.0),
                                Q30(1.0 / 120.0),       Q30(-1.0 / 6.0),     Q30(1.0)};
static const int32_t cos_c[] = {Q30(1.0 / 479001600.0),
                                Q30(-1.0 / 3628800.0),
                                Q30(1.0 / 40320.0),
                                Q30(-1.0 / 720.0),
                                Q30(1.0 / 24.0),
                                Q30(-0.5),
                                Q30(1.0)};

void og_fx_sincos(og_fx_turn a, og_fx_unit *s, og_fx_unit *c)
{
    /* Octant reduction: a = quadrant * 1/4 turn + x, x folded into [0, 1/8] turn. */
    const uint32_t quadrant = a >> 30;
    uint32_t x = a & 0x3fffffffu;
    const bool fold = x > 0x20000000u;
    if (fold) {
        x = 0x40000000u - x;
    }
    /* theta = x (pi / 2) / 2^30 in Q1.30, at most pi / 4. */
    const int32_t half_pi_q30 = 1686629713;
    const int32_t theta = (int32_t)og_fx_rshift64((int64_t)x * half_pi_q30, 30);
    const int32_t z = (int32_t)og_fx_rshift64((int64_t)theta * theta, 30);
    const int32_t sn = (int32_t)og_fx_rshift64((int64_t)theta * horner30(z, sin_c, 6), 30);
    const int32_t cs = horner30(z, cos_c, 7);
    /* Unfold: over [1/8, 1/4] turn sin and cos swap. */
    const int32_t s0 = fold ? cs : sn;
    const int32_t c0 = fold ? sn : cs;
    switch (quadrant) {
    case 0:
        *s = s0;
        *c = c0;
        break;
    case 1:
        *s = c0;
        *c = -s0;
        break;
    case 2:
        *s = -s0;
        *c = -c0;
        break;
    default:
        *s = -c0;
        *c = s0;
        break;
    }
}

/* exp(-u) for u = f ln 2, f in [0, 1/16) in Q1.30 (u < 0.0434): Taylor series to u^5 (remainder
 * 9e-12); the rest of f, in sixteenths, from the table 2^(-j/16) in Q1.30. */
static const int32_t exp_c[] = {Q30(-1.0 / 120.0), Q30(1.0 / 24.0), Q30(-1.0 / 6.0),
                                Q30(0.5),          Q30(-1.0),       Q30(1.0)};
static const int32_t exp2_sixteenths[16] = {
    1073741824, 1028218693, 984625594, 942880699, 902905651, 864625413, 827968132, 792865000,
    759250125,  727060411,  696235434, 666717336, 638450708, 611382493, 585461881, 560640218};

og_fx_unit og_fx_tanh(int32_t x, int frac)
{
    const bool neg = x < 0;
    const uint32_t ax = neg ? (uint32_t)0 - (uint32_t)x : (uint32_t)x;

    /* |x| / 2^frac >= 11: tanh is 1 to within 5.5e-10, below half a unit of Q1.30. */
    if ((uint64_t)ax >= (uint64_t)11 << frac) {
        return neg ? -OG_FX_ONE(30) : OG_FX_ONE(30);
    }
    /* e = exp(-2 y) = 2^-(k + f), y = |x| / 2^frac: w = 2 y log2(e) in Q(frac + 29). */
    const uint32_t two_log2e_q29 = 1549082005u;
    const uint64_t w = (uint64_t)ax * two_log2e_q29;
    const int wf = frac + 29;
    const unsigned k = (unsigned)(w >> wf);
    const uint64_t fw = w - ((uint64_t)k << wf);
    const int32_t f30 =
        (int32_t)(wf >= 30 ? og_fx_rshift64((int64_t)fw, wf - 30) : (int64_t)fw << 1);
    const int32_t ln2_q30 = 744261118;
    const int32_t u = (int32_t)og_fx_rshift64((int64_t)(f30 & ((1 << 26) - 1)) * ln2_q30, 30);
    int64_t e = og_fx_rshift64((int64_t)exp2_sixteenths[f30 >> 26] * horner30(u, exp_c, 6), 30);
    e = k >= 40 ? 0 : (k == 0 ? e : og_fx_rshift64(e, (int)k));
    /* tanh y = (1 - e) / (1 + e), the denominator halved to fit (1 + e <= 2^31). */
    const int32_t t =
        og_fx_div(((int64_t)OG_FX_ONE(30) - e) << 29, (int32_t)(((int64_t)OG_FX_ONE(30) + e) >> 1));
    return neg ? -t : t;
}

int32_t og_fx_from_real(og_real x, int frac, bool *ok)
{
    /* A power-of-two scale is exact in either precision: only x's own rounding remains. */
    const og_real s = x * (og_real)((int64_t)1 << frac);
    int32_t r;

    if (!(s == s)) {
        if (ok != NULL) {
            *ok = false;
        }
        return 0;
    }
    if (s >= OG_R(2147483647.0) || s <= OG_R(-2147483648.0)) {
        if (ok != NULL && (s > OG_R(2147483647.0) || s < OG_R(-2147483648.0))) {
            *ok = false;
        }
        return s > 0 ? INT32_MAX : INT32_MIN;
    }
    r = (int32_t)s;
    const og_real rest = s - (og_real)r;
    if (rest >= OG_R(0.5)) {
        r++;
    } else if (rest <= OG_R(-0.5)) {
        r--;
    }
    return r;
}

og_real og_fx_to_real(int64_t raw, int frac)
{
    const og_real scale = (og_real)((int64_t)1 << frac);
    if (raw >= INT32_MIN && raw <= INT32_MAX) {
        return (og_real)(int32_t)raw / scale;
    }
    return (og_real)raw / scale;
}

og_fx_turn og_fx_turn_from_rad(og_real a_rad)
{
    og_real t = a_rad / (OG_R(2.0) * OG_PI);
    t -= og_floor(t);
    const og_real s = t * OG_R(4294967296.0);
    if (!(s >= 0) || !(s < OG_R(4294967296.0))) {
        return 0;
    }
    return (og_fx_turn)s;
}
