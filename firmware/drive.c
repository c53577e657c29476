/* drive.c - SI <-> CiA 402 drive units, rounded and saturated. */
#include "drive.h"

#include <stddef.h>

/* Round x to the nearest integer in [lo, hi] (ties away from zero); NaN gives 0. Only og_real
 * and int32_t operations: a 64-bit conversion links the soft-double __aeabi_f2lz on a
 * single-precision FPU. The truncation and its fraction are exact in either precision (|x| < 2^31
 * inside the bounds, and x - trunc(x) is representable), so no x + 0.5 rounding error moves a
 * result across a tie (float: 0.49999997 + 0.5 rounds to 1). (og_real)hi may round up to 2^31
 * in float; x below it still truncates within int32_t. */
static int32_t round_clamp(og_real x, int32_t lo, int32_t hi, bool *saturated)
{
    bool sat = false;
    int32_t r;

    if (!(x == x)) {
        r = 0;
        sat = true;
    } else if (x >= (og_real)hi) {
        r = hi;
        sat = x > (og_real)hi;
    } else if (x <= (og_real)lo) {
        r = lo;
        sat = x < (og_real)lo;
    } else {
        r = (int32_t)x; /* toward zero */
        const og_real frac = x - (og_real)r;
        if (frac >= OG_R(0.5)) {
            r++;
        } else if (frac <= OG_R(-0.5)) {
            r--;
        }
    }
    if (saturated != NULL) {
        *saturated = sat;
    }
    return r;
}

int16_t og_drive_force_to_permille(const og_machine *m, og_real force_n, bool *saturated)
{
    const og_real lim = m->force_max_permille;
    /* The limit in whole permille, clamped to INT16 (og_machine_validate keeps it in 1..32767;
     * anything else is clamped, not converted out of range). */
    int32_t hi = INT16_MAX;
    if (!(lim >= 0)) {
        hi = 0;
    } else if (lim < (og_real)INT16_MAX) {
        hi = (int32_t)lim;
    }
    return (int16_t)round_clamp(force_n * OG_R(1000.0) / m->rated_force_n, -hi, hi, saturated);
}

og_real og_drive_permille_to_force_n(const og_machine *m, int16_t permille)
{
    return (og_real)permille * m->rated_force_n / OG_R(1000.0);
}

int32_t og_drive_m_to_inc(const og_machine *m, og_real q_m, bool *saturated)
{
    return round_clamp(q_m * m->encoder_inc_per_m, INT32_MIN, INT32_MAX, saturated);
}

og_real og_drive_inc_to_m(const og_machine *m, int32_t inc)
{
    return (og_real)inc / m->encoder_inc_per_m;
}

int32_t og_drive_m_s_to_inc_s(const og_machine *m, og_real qd_m_s, bool *saturated)
{
    return round_clamp(qd_m_s * m->encoder_inc_per_m, INT32_MIN, INT32_MAX, saturated);
}

og_real og_drive_inc_s_to_m_s(const og_machine *m, int32_t inc_s)
{
    return (og_real)inc_s / m->encoder_inc_per_m;
}
