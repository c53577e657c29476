/* drive.c - SI <-> CiA 402 drive units, rounded and saturated. */
#include "drive.h"

#include <stddef.h>

/* Round x to the nearest integer in [lo, hi] (ties away from zero); NaN gives 0. Computed in
 * double where the core is double; in the float build in float (exact to 2^24). */
static int64_t round_clamp(og_real x, int64_t lo, int64_t hi, bool *saturated)
{
    bool sat = false;
    int64_t r;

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
        og_real h = x < 0 ? x - OG_R(0.5) : x + OG_R(0.5);
        r = (int64_t)h;
    }
    if (saturated != NULL) {
        *saturated = sat;
    }
    return r;
}

int16_t og_drive_force_to_permille(const og_machine *m, og_real force_n, bool *saturated)
{
    og_real lim = m->force_max_permille;
    int64_t hi = (int64_t)lim;
    if (hi > INT16_MAX) {
        hi = INT16_MAX;
    }
    return (int16_t)round_clamp(force_n * OG_R(1000.0) / m->rated_force_n, -hi, hi, saturated);
}

og_real og_drive_permille_to_force_n(const og_machine *m, int16_t permille)
{
    return (og_real)permille * m->rated_force_n / OG_R(1000.0);
}

int32_t og_drive_m_to_inc(const og_machine *m, og_real q_m, bool *saturated)
{
    return (int32_t)round_clamp(q_m * m->encoder_inc_per_m, INT32_MIN, INT32_MAX, saturated);
}

og_real og_drive_inc_to_m(const og_machine *m, int32_t inc)
{
    return (og_real)inc / m->encoder_inc_per_m;
}

int32_t og_drive_m_s_to_inc_s(const og_machine *m, og_real qd_m_s, bool *saturated)
{
    return (int32_t)round_clamp(qd_m_s * m->encoder_inc_per_m, INT32_MIN, INT32_MAX, saturated);
}

og_real og_drive_inc_s_to_m_s(const og_machine *m, int32_t inc_s)
{
    return (og_real)inc_s / m->encoder_inc_per_m;
}
