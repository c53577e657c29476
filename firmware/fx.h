/* fx.h - Q-format integer arithmetic of the fixed-point servo path (make REAL=fixed,
 * docs/fixed-point.md).
 *
 * A quantity in format Qf is the int32_t raw = round(value * 2^f). Each physical quantity of the
 * servo path has one format (the OG_FX_*_FRAC below: range +-2^(31-f), resolution 2^-f), so a
 * product of two formats and the shift that brings it back are known at compile time. Products
 * are formed in int64_t (one SMULL on a Cortex-M3) and rounded to nearest when shifted back;
 * every narrowing to int32_t saturates (og_fx_sat32) rather than wraps. Division, square root,
 * sine/cosine and tanh are integer-only (fx.c): no float and no double anywhere in this header's
 * functions, so the servo context of a Cortex-M3 image links no soft-float helper.
 *
 * The conversions from and to og_real (og_fx_from_real, og_fx_to_real) are for the host side:
 * building the constant models and compiling trajectories before they run, logs and tests. They
 * are never called per servo cycle.
 */
#ifndef OG_FX_H
#define OG_FX_H

#include <stdbool.h>
#include <stdint.h>

#include "og_real.h"

#ifdef __cplusplus
extern "C" {
#endif

/* Formats (fractional bits) of the quantities of the servo path; docs/fixed-point.md gives the
 * range and resolution of each and why it suffices. */
#define OG_FX_LEN_FRAC 29   /* length, m: +-4 m, 1.86 nm (1/560 encoder increment) */
#define OG_FX_VEL_FRAC 26   /* velocity, m/s: +-32 m/s, 14.9 nm/s */
#define OG_FX_ACC_FRAC 20   /* acceleration, m/s^2: +-2048 m/s^2, 0.95 um/s^2 */
#define OG_FX_RATIO_FRAC 28 /* dimensionless (J, J^-1 entries, unit vectors): +-8, 3.7e-9 */
#define OG_FX_UNIT_FRAC 30  /* in [-1, 1] (sin, cos, tanh, the quintic r(tau), tau): 9.3e-10 */
#define OG_FX_MASS_FRAC 22  /* mass, kg: +-512 kg, 2.4e-7 kg */
#define OG_FX_FORCE_FRAC 16 /* force, N (also N s/m for viscous friction): +-32768 N, 15 uN */
#define OG_FX_TIME_FRAC 16  /* time, us, in int64_t: 15 ps; any program length */

typedef int32_t og_fx_len;   /* m, Q2.29 */
typedef int32_t og_fx_vel;   /* m/s, Q5.26 */
typedef int32_t og_fx_acc;   /* m/s^2, Q11.20 */
typedef int32_t og_fx_ratio; /* dimensionless, Q3.28 */
typedef int32_t og_fx_unit;  /* [-1, 1], Q1.30 */
typedef int32_t og_fx_mass;  /* kg, Q9.22 */
typedef int32_t og_fx_force; /* N, Q15.16 */
typedef int64_t og_fx_time;  /* us, Q47.16 */
typedef uint32_t og_fx_turn; /* angle, 2^32 = one turn (wraps like the angle) */

#define OG_FX_ONE(frac) ((int32_t)1 << (frac))

/* Desired state at one instant, Cartesian and joint (og_fx_traj_sample; carried in
 * og_traj_sample by the fixed build). */
typedef struct og_fx_sample {
    og_fx_len p[3];
    og_fx_vel pd[3];
    og_fx_acc pdd[3];
    og_fx_len q[3];
    og_fx_vel qd[3];
    og_fx_acc qdd[3];
} og_fx_sample;

/* s brought to rest where it is: its rates zero, its pose and joints kept. */
static inline void og_fx_sample_zero_rates(og_fx_sample *s)
{
    for (int i = 0; i < 3; i++) {
        s->pd[i] = s->pdd[i] = s->qd[i] = s->qdd[i] = 0;
    }
}

/* Narrow x to int32_t, saturating at INT32_MIN / INT32_MAX. */
static inline int32_t og_fx_sat32(int64_t x)
{
    return x > INT32_MAX ? INT32_MAX : (x < INT32_MIN ? INT32_MIN : (int32_t)x);
}

/* x / 2^shift rounded to nearest (ties toward +infinity), shift 1..62, not saturated. */
static inline int64_t og_fx_rshift64(int64_t x, int shift)
{
    return (x + ((int64_t)1 << (shift - 1))) >> shift;
}

/* x / 2^shift rounded to nearest and saturated to int32_t (shift 1..62; 0 only saturates). */
static inline int32_t og_fx_round32(int64_t x, int shift)
{
    return og_fx_sat32(shift > 0 ? og_fx_rshift64(x, shift) : x);
}

/* a * b / 2^shift, rounded and saturated: the product of formats Qa and Qb brought to
 * Q(a + b - shift). shift 1..62. */
static inline int32_t og_fx_mul(int32_t a, int32_t b, int shift)
{
    return og_fx_round32((int64_t)a * b, shift);
}

/* (a0 b0 + a1 b1 + a2 b2) / 2^shift, accumulated in int64_t, rounded and saturated. Each
 * product must stay within +-2^62 (true for any two int32_t); the sum of three within int64_t
 * (true unless all three are near +-2^62). */
static inline int32_t og_fx_dot3(const int32_t a[3], const int32_t b[3], int shift)
{
    const int64_t s = (int64_t)a[0] * b[0] + (int64_t)a[1] * b[1] + (int64_t)a[2] * b[2];
    return og_fx_round32(s, shift);
}

/* Saturating a + b and a - b. */
static inline int32_t og_fx_add(int32_t a, int32_t b)
{
    return og_fx_sat32((int64_t)a + b);
}
static inline int32_t og_fx_sub(int32_t a, int32_t b)
{
    return og_fx_sat32((int64_t)a - b);
}

/* x converted from format Qfrom to Qto, rounded and saturated (0 <= from, to <= 62). */
static inline int32_t og_fx_convert(int32_t x, int from, int to)
{
    if (to >= from) {
        return og_fx_sat32((int64_t)x * ((int64_t)1 << (to - from)));
    }
    return og_fx_round32(x, from - to);
}

/* x clamped to [-lim, lim] (lim >= 0). */
static inline int32_t og_fx_clamp(int32_t x, int32_t lim)
{
    return x > lim ? lim : (x < -lim ? -lim : x);
}

/* num / den rounded to nearest (ties away from zero), saturated to int32_t; den = 0 saturates
 * toward the sign of num (0 / 0 gives 0). The caller shifts num to the format it wants:
 * (int64_t)a << s / b is a / b in Q(fa + s - fb). Integer only (a 64-bit division on 32-bit
 * targets: fx.c uses a normalised 32-bit reciprocal where the quotient allows). */
int32_t og_fx_div(int64_t num, int32_t den);

/* floor(sqrt(x)) of an unsigned 64-bit integer: the square root of Q2f is Qf. */
uint32_t og_fx_isqrt64(uint64_t x);

/* og_fx_isqrt64(x), and 1 / sqrt(x) as *r_m / 2^*r_sh (r_m in [2^29, 2^30], relative error
 * below 2^-28) from the same Newton iteration: a root's reciprocal without a division. x > 0
 * (x = 0: root 0, *r_m = 0). */
uint32_t og_fx_isqrt64_recip(uint64_t x, uint32_t *r_m, int *r_sh);

/* sin and cos of angle a (2^32 per turn) in Q1.30, within 2 units of the last place (1.9e-9). */
void og_fx_sincos(og_fx_turn a, og_fx_unit *s, og_fx_unit *c);

/* tanh(x / 2^frac) in Q1.30 (frac 0..30), within 3 units of the last place (2.8e-9); odd,
 * monotonic, +-2^30 once |x / 2^frac| >= 11 (tanh(11) = 1 - 5.5e-10). */
og_fx_unit og_fx_tanh(int32_t x, int frac);

/* Host side: round(x * 2^frac) saturated to int32_t, NaN gives 0; *ok (may be NULL) is set
 * false when x is not finite or does not fit (never set true: clear it once, check once). */
int32_t og_fx_from_real(og_real x, int frac, bool *ok);

/* Host side: raw / 2^frac as og_real. */
og_real og_fx_to_real(int64_t raw, int frac);

/* Host side: an angle (rad) as a turn fraction (2^32 per turn, wrapped). */
og_fx_turn og_fx_turn_from_rad(og_real a_rad);

#ifdef __cplusplus
}
#endif

#endif
