/* fx_drive.h - the conversions of drive.h between the CiA 402 wire units and the Q formats of
 * the fixed-point servo path (fx.h, make REAL=fixed, docs/fixed-point.md).
 *
 * Position actual 0x6064 (INT32 increments) -> og_fx_len, velocity actual 0x606C (INT32
 * increments/s) -> og_fx_vel, og_fx_force -> target torque 0x6071 (INT16 permille of the rated
 * force, clamped to the drive limit) and permille -> og_fx_force. Each conversion is one
 * multiplication by a constant scale r 2^-s (r in (2^60, 2^62], rounded up) in 96-bit unsigned
 * arithmetic on the magnitude, rounded to nearest with ties away from zero as drive.c and
 * og_fx_from_real round, and saturated. Rounded up, r keeps exact ties and exact integers where
 * they are, and moves any other result up by less than 2^-29 of a unit (r's relative error is
 * below 2^-60, results below 2^31): the result is the correctly rounded one unless the exact
 * value lies within 2^-29 of a tie without being one. For the default drive the exact values
 * are multiples of 1/1875 (increments) and 1/98304 (torque) of a unit: always correctly
 * rounded (tests/firmware/test_fx_ctl.c checks it exhaustively). The scales are built once,
 * host side,
 * from the og_machine as exact rationals of its og_real values (no og_real rounding: the same
 * constants in the float and double builds); the per-cycle conversions are integer only.
 */
#ifndef OG_FX_DRIVE_H
#define OG_FX_DRIVE_H

#include <stdbool.h>
#include <stdint.h>

#include "fx.h"
#include "machine.h"
#include "og_error.h"

#ifdef __cplusplus
extern "C" {
#endif

/* A constant multiplier r 2^-shift: y = round(x r / 2^shift). */
typedef struct og_fx_drive_scale {
    uint64_t mul; /* r, in (2^60, 2^62], the exact value rounded up */
    int shift;    /* 1..126 */
} og_fx_drive_scale;

/* The drive conversions' constants, built once from an og_machine. */
typedef struct og_fx_drive {
    og_fx_drive_scale inc_to_len;        /* increments -> og_fx_len: 2^29 / encoder_inc_per_m */
    og_fx_drive_scale inc_s_to_vel;      /* increments/s -> og_fx_vel: 2^26 / encoder_inc_per_m */
    og_fx_drive_scale force_to_permille; /* og_fx_force -> permille: 1000 / (rated_force_n 2^16) */
    og_fx_drive_scale permille_to_force; /* permille -> og_fx_force: rated_force_n 2^16 / 1000 */
    int16_t permille_max;                /* force_max_permille in whole permille (0..INT16_MAX, as
                                            drive.c truncates and clamps it) */
    og_fx_force force_max;               /* permille_max permille as og_fx_force (Q16 N): a force
                                            beyond it in magnitude is clamped and reported */
} og_fx_drive;

/* a b / 2^shift rounded to nearest (ties up) in 96-bit unsigned arithmetic, saturated at
 * INT64_MAX (so that the caller can apply a sign); shift 1..126. A primitive fx.h lacks (a
 * 64 x 32-bit product that does not fit int64_t): two 32 x 32 -> 64 multiplications. */
static inline uint64_t og_fx_drive_mulshift(uint64_t a, uint32_t b, int shift)
{
    /* a b = hi 2^32 + lo as the 128-bit pair (h, l). */
    const uint64_t lo = (a & 0xffffffffu) * (uint64_t)b;
    const uint64_t hi = (a >> 32) * (uint64_t)b;
    uint64_t l = lo + (hi << 32);
    uint64_t h = (hi >> 32) + (l < lo ? 1u : 0u);
    uint64_t y;

    /* + 2^(shift - 1), then >> shift. */
    if (shift <= 64) {
        const uint64_t half = (uint64_t)1 << (shift - 1);
        l += half;
        h += l < half ? 1u : 0u;
    } else {
        h += (uint64_t)1 << (shift - 65);
    }
    if (shift < 64) {
        if ((h >> shift) != 0) {
            return INT64_MAX;
        }
        y = (h << (64 - shift)) | (l >> shift);
    } else {
        y = shift == 64 ? h : h >> (shift - 64);
    }
    return y > (uint64_t)INT64_MAX ? (uint64_t)INT64_MAX : y;
}

/* Host side: the scale r 2^-shift of a / b * 2^frac (a, b > 0 and finite), exact to the
 * rounding up of r. Returns OG_OK, OG_EINVAL (a or b not positive and finite, or a shift
 * outside 1..126: the ratio does not fit a 32-bit conversion). */
int og_fx_drive_scale_init(og_real a, og_real b, int frac, og_fx_drive_scale *s);

/* round(x r / 2^shift), ties away from zero, saturated to int32_t. */
int32_t og_fx_drive_scale_apply(const og_fx_drive_scale *s, int32_t x);

/* Host side: d from m (encoder_inc_per_m, rated_force_n, force_max_permille).
 * Returns OG_OK, OG_EINVAL (a value not positive and finite, or a scale that does not fit). */
int og_fx_drive_init(const og_machine *m, og_fx_drive *d);

/* Encoder increments (0x6064) to joint position (og_fx_len, Q2.29 m), rounded, saturated at the
 * format's +-4 m. */
og_fx_len og_fx_drive_inc_to_len(const og_fx_drive *d, int32_t inc);

/* Increments per second (0x606C) to joint velocity (og_fx_vel, Q5.26 m/s), rounded, saturated
 * at the format's +-32 m/s. */
og_fx_vel og_fx_drive_inc_s_to_vel(const og_fx_drive *d, int32_t inc_s);

/* Force (og_fx_force, Q15.16 N) to target torque (permille of rated_force_n, 0x6071), rounded,
 * clamped to +-permille_max; *saturated (may be NULL) is set true when |force| > force_max. */
int16_t og_fx_drive_force_to_permille(const og_fx_drive *d, og_fx_force force, bool *saturated);

/* Target or actual torque (permille) to force (og_fx_force, Q15.16 N), rounded. */
og_fx_force og_fx_drive_permille_to_force(const og_fx_drive *d, int16_t permille);

#ifdef __cplusplus
}
#endif

#endif
