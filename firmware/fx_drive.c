/* fx_drive.c - CiA 402 wire units <-> Q formats by constant scales (fx_drive.h). */
#include "fx_drive.h"

#include <stddef.h>

/* Host side: x > 0 as the exact ratio n / 2^e (n odd, n < 2^63). Doubling and halving a binary
 * floating-point value are exact, so nothing is rounded. Returns false when x is not positive
 * and finite or does not fit. */
static bool real_as_ratio(og_real x, uint64_t *n, int *e)
{
    const og_real two63 = OG_R(9223372036854775808.0);
    int k = 0;

    if (!(x > 0) || !(x < two63)) {
        return false;
    }
    /* Values at or above 2^53 are integers in either precision: the loop stops below 2^63. */
    while (x != (og_real)(uint64_t)x) {
        if (++k > 1100) {
            return false;
        }
        x *= 2;
    }
    uint64_t v = (uint64_t)x;
    while ((v & 1u) == 0) {
        v >>= 1;
        k--;
    }
    *n = v;
    *e = k;
    return true;
}

/* Number of significant bits of v > 0. */
static int bit_length(uint64_t v)
{
    int l = 0;
    while (v != 0) {
        v >>= 1;
        l++;
    }
    return l;
}

/* Host side: ceil(n 2^t / d) by long division, one bit of n then t zero bits at a time
 * (0 < n, d < 2^63, t >= 0); the caller keeps the quotient below 2^63. */
static uint64_t ceil_div_pow2(uint64_t n, int t, uint64_t d)
{
    uint64_t q = 0, rem = 0;

    for (int i = 63; i >= -t; i--) {
        const uint64_t bit = i >= 0 ? (n >> i) & 1u : 0u;
        rem = (rem << 1) | bit;
        q <<= 1;
        if (rem >= d) {
            rem -= d;
            q |= 1u;
        }
    }
    return q + (rem != 0 ? 1u : 0u);
}

int og_fx_drive_scale_init(og_real a, og_real b, int frac, og_fx_drive_scale *s)
{
    uint64_t na, nb;
    int ea, eb;

    if (!real_as_ratio(a, &na, &ea) || !real_as_ratio(b, &nb, &eb)) {
        return OG_EINVAL;
    }
    /* a / b 2^frac = (na / nb) 2^(frac + eb - ea); na / nb 2^t lies in (2^60, 2^62) for
     * t = 61 - len(na) + len(nb), and shift = t - (frac + eb - ea). */
    const int t = 61 - bit_length(na) + bit_length(nb);
    const int shift = t - (frac + eb - ea);
    if (t < 0 || shift < 1 || shift > 126) {
        return OG_EINVAL;
    }
    s->mul = ceil_div_pow2(na, t, nb);
    s->shift = shift;
    return OG_OK;
}

int32_t og_fx_drive_scale_apply(const og_fx_drive_scale *s, int32_t x)
{
    /* On the magnitude (|INT32_MIN| = 2^31 fits uint32_t): rounding half up there is rounding
     * half away from zero. */
    const uint32_t ax = x < 0 ? (uint32_t)0 - (uint32_t)x : (uint32_t)x;
    uint64_t y;
    if (s->shift >= 33 && s->shift <= 95) {
        /* mul ax = A 2^32 + B with A = mul_hi ax < 2^61 and B = mul_lo ax < 2^63; the half
         * 2^(shift - 1) is a multiple of 2^32, so B's low word cannot carry into the result:
         * (A + B / 2^32 + 2^(shift - 33)) >> (shift - 32), below 2^63, is the exact rounding
         * (the machine's four scales all shift by 33..95: two multiplications, no 96-bit sum). */
        const uint64_t a = (s->mul >> 32) * (uint64_t)ax;
        const uint64_t b = (s->mul & 0xffffffffu) * (uint64_t)ax;
        y = (a + (b >> 32) + ((uint64_t)1 << (s->shift - 33))) >> (s->shift - 32);
    } else {
        y = og_fx_drive_mulshift(s->mul, ax, s->shift);
    }

    if (x < 0) {
        return y >= (uint64_t)1 << 31 ? INT32_MIN : -(int32_t)y;
    }
    return y > (uint64_t)INT32_MAX ? INT32_MAX : (int32_t)y;
}

int og_fx_drive_init(const og_machine *m, og_fx_drive *d)
{
    const og_real lim = m->force_max_permille;
    int32_t hi = INT16_MAX;

    if (og_fx_drive_scale_init(OG_R(1.0), m->encoder_inc_per_m, OG_FX_LEN_FRAC, &d->inc_to_len) !=
            OG_OK ||
        og_fx_drive_scale_init(OG_R(1.0), m->encoder_inc_per_m, OG_FX_VEL_FRAC, &d->inc_s_to_vel) !=
            OG_OK ||
        og_fx_drive_scale_init(OG_R(1000.0), m->rated_force_n, -OG_FX_FORCE_FRAC,
                               &d->force_to_permille) != OG_OK ||
        og_fx_drive_scale_init(m->rated_force_n, OG_R(1000.0), OG_FX_FORCE_FRAC,
                               &d->permille_to_force) != OG_OK) {
        return OG_EINVAL;
    }
    /* The limit in whole permille, truncated and clamped to INT16 as drive.c does. */
    if (!(lim >= 0)) {
        hi = 0;
    } else if (lim < (og_real)INT16_MAX) {
        hi = (int32_t)lim;
    }
    d->permille_max = (int16_t)hi;
    d->force_max = og_fx_drive_scale_apply(&d->permille_to_force, hi);
    return OG_OK;
}

og_fx_len og_fx_drive_inc_to_len(const og_fx_drive *d, int32_t inc)
{
    return og_fx_drive_scale_apply(&d->inc_to_len, inc);
}

og_fx_vel og_fx_drive_inc_s_to_vel(const og_fx_drive *d, int32_t inc_s)
{
    return og_fx_drive_scale_apply(&d->inc_s_to_vel, inc_s);
}

int16_t og_fx_drive_force_to_permille(const og_fx_drive *d, og_fx_force force, bool *saturated)
{
    /* Beyond the limit force clamp first: the product then always fits INT16. */
    const bool sat = force > d->force_max || force < -d->force_max;
    int32_t pm;

    if (sat) {
        pm = force > 0 ? d->permille_max : -d->permille_max;
    } else {
        pm = og_fx_clamp(og_fx_drive_scale_apply(&d->force_to_permille, force), d->permille_max);
    }
    if (saturated != NULL) {
        *saturated = sat;
    }
    return (int16_t)pm;
}

og_fx_force og_fx_drive_permille_to_force(const og_fx_drive *d, int16_t permille)
{
    return og_fx_drive_scale_apply(&d->permille_to_force, permille);
}
