/* test_fx.c - the Q-format primitives of fx.h against exact integer references (__int128) and
 * libm in double: rounding, saturation, division, square root, sine/cosine and tanh. */
#include "og_test.h"

#include "firmware/fx.h"

#include <math.h>

#define PI 3.14159265358979323846

/* round(n / d), ties away from zero, exactly. */
static __int128 div_ref(__int128 n, __int128 d)
{
    const bool neg = (n < 0) != (d < 0);
    const __int128 an = n < 0 ? -n : n, ad = d < 0 ? -d : d;
    const __int128 q = (2 * an + ad) / (2 * ad);
    return neg ? -q : q;
}

static int32_t sat_ref(__int128 x)
{
    return x > INT32_MAX ? INT32_MAX : (x < INT32_MIN ? INT32_MIN : (int32_t)x);
}

static uint64_t rand_u64(og_rng *r)
{
    const uint64_t hi = (uint64_t)og_rng_uniform(r, 0, 4294967296.0);
    const uint64_t lo = (uint64_t)og_rng_uniform(r, 0, 4294967296.0);
    return hi << 32 | lo;
}

static void test_fx_mul_rounds_to_nearest_and_saturates(void **state)
{
    (void)state;
    /* 1.5 * 2.5 in Q16 is 3.75; 3 * 1 ulp / 2 rounds half up. */
    assert_int_equal(og_fx_mul(3 << 15, 5 << 15, 16), (int32_t)(3.75 * 65536));
    assert_int_equal(og_fx_mul(3, 1, 1), 2);
    assert_int_equal(og_fx_mul(-3, 1, 1), -1);
    assert_int_equal(og_fx_mul(INT32_MAX, INT32_MAX, 1), INT32_MAX);
    assert_int_equal(og_fx_mul(INT32_MIN, INT32_MAX, 1), INT32_MIN);
    assert_int_equal(og_fx_add(INT32_MAX, 1), INT32_MAX);
    assert_int_equal(og_fx_sub(INT32_MIN, 1), INT32_MIN);
    assert_int_equal(og_fx_convert(1 << 20, 20, 29), 1 << 29);
    assert_int_equal(og_fx_convert(1 << 20, 20, 31), INT32_MAX);
    assert_int_equal(og_fx_convert(-(3 << 8), 10, 1), -1); /* -1.5 units of Q1 round up */
    assert_int_equal(og_fx_clamp(-7, 5), -5);
    og_rng rng;
    og_rng_seed(&rng, 7);
    for (int n = 0; n < 100000; n++) {
        const int32_t a = (int32_t)rand_u64(&rng), b = (int32_t)rand_u64(&rng);
        const int shift = 1 + (int)og_rng_uniform(&rng, 0, 40);
        const __int128 p = (__int128)a * b;
        const __int128 ref = (p + ((__int128)1 << (shift - 1))) >> shift;
        assert_int_equal(og_fx_mul(a, b, shift), sat_ref(ref));
    }
}

static void test_fx_div_is_the_exactly_rounded_quotient_and_saturates(void **state)
{
    (void)state;
    og_rng rng;
    og_rng_seed(&rng, 11);
    for (int n = 0; n < 200000; n++) {
        /* Numerators of every width, so both in-range and saturating quotients occur. */
        const int bits = 1 + (int)og_rng_uniform(&rng, 0, 62);
        int64_t num = (int64_t)(rand_u64(&rng) >> (64 - bits));
        num = og_rng_uniform(&rng, 0, 1) < 0.5 ? -num : num;
        int32_t den = (int32_t)rand_u64(&rng) >> (int)og_rng_uniform(&rng, 0, 31);
        if (den == 0) {
            den = 1;
        }
        assert_int_equal(og_fx_div(num, den), sat_ref(div_ref(num, den)));
    }
    assert_int_equal(og_fx_div(7, 2), 4);
    assert_int_equal(og_fx_div(-7, 2), -4);
    assert_int_equal(og_fx_div(5, 0), INT32_MAX);
    assert_int_equal(og_fx_div(-5, 0), INT32_MIN);
    assert_int_equal(og_fx_div(0, 0), 0);
    assert_int_equal(og_fx_div(INT64_MIN, -1), INT32_MAX);
    assert_int_equal(og_fx_div((int64_t)INT32_MIN, 1), INT32_MIN);
    assert_int_equal(og_fx_div((int64_t)INT32_MIN, INT32_MIN), 1);
}

static void test_fx_isqrt64_is_the_floor_of_the_root_everywhere(void **state)
{
    (void)state;
    og_rng rng;
    og_rng_seed(&rng, 13);
    for (int n = 0; n < 200000; n++) {
        const uint64_t x = rand_u64(&rng) >> (int)og_rng_uniform(&rng, 0, 64);
        const uint64_t r = og_fx_isqrt64(x);
        assert_true(r * r <= x);
        assert_true((unsigned __int128)(r + 1) * (r + 1) > x);
    }
    /* Perfect squares and their neighbours, and the top of the range. */
    for (uint64_t r = 0; r < 70000; r += 7) {
        assert_int_equal(og_fx_isqrt64(r * r), r);
        if (r > 0) {
            assert_int_equal(og_fx_isqrt64(r * r - 1), r - 1);
        }
    }
    assert_int_equal(og_fx_isqrt64(UINT64_MAX), UINT32_MAX);
    assert_int_equal(og_fx_isqrt64((uint64_t)UINT32_MAX * UINT32_MAX), UINT32_MAX);
}

/* og_fx_isqrt64_recip: the same root as og_fx_isqrt64, and m / 2^sh within 2^-28 of 1 / sqrt(x)
 * (long double reference; measured 2^-28.4) with m in [2^29, 2^30], over 200 000 random x of
 * every magnitude, the powers of two and the top of the range; x = 0 gives m = 0. */
static void test_fx_isqrt64_recip_is_the_root_and_its_reciprocal_to_2_pow_minus_28(void **state)
{
    (void)state;
    og_rng rng;
    og_rng_seed(&rng, 14);
    double worst = 0;
    for (int n = 0; n < 200000 + 64 + 2; n++) {
        uint64_t x;
        if (n < 64) {
            x = (uint64_t)1 << n;
        } else if (n < 66) {
            x = n == 64 ? UINT64_MAX : 3;
        } else {
            x = rand_u64(&rng) >> (int)og_rng_uniform(&rng, 0, 64);
            x = x == 0 ? 1 : x;
        }
        uint32_t m;
        int sh;
        assert_int_equal(og_fx_isqrt64_recip(x, &m, &sh), og_fx_isqrt64(x));
        assert_true(m >= (1u << 29) && m <= (1u << 30));
        const long double want = 1.0L / sqrtl((long double)x);
        const double rel = (double)fabsl(ldexpl((long double)m, -sh) / want - 1.0L);
        worst = fmax(worst, rel);
    }
    uint32_t m = 1;
    int sh = 1;
    assert_int_equal(og_fx_isqrt64_recip(0, &m, &sh), 0);
    assert_int_equal(m, 0);
    print_message("1 / sqrt: worst relative error %.3g (2^%.1f)\n", worst, log2(worst));
    assert_true(worst <= ldexp(1.0, -28));
}

/* sin and cos within 2 units of Q1.30 over the whole turn (1e6 angles + the octant ends). */
static void test_fx_sincos_is_within_two_units_of_libm_over_the_turn(void **state)
{
    (void)state;
    og_rng rng;
    og_rng_seed(&rng, 17);
    double worst = 0, worst_norm = 0;
    for (int n = 0; n < 1000000 + 9; n++) {
        const og_fx_turn a =
            n < 9 ? (og_fx_turn)((uint64_t)n * 0x20000000u) : (og_fx_turn)rand_u64(&rng);
        og_fx_unit s, c;
        og_fx_sincos(a, &s, &c);
        const double rad = (double)a / 4294967296.0 * 2.0 * PI;
        worst = fmax(worst, fabs(s - sin(rad) * 1073741824.0));
        worst = fmax(worst, fabs(c - cos(rad) * 1073741824.0));
        const double norm = ((double)s * s + (double)c * c) / 1073741824.0 - 1073741824.0;
        worst_norm = fmax(worst_norm, fabs(norm));
    }
    print_message("sincos: worst %.2f units of 2^-30, |s^2 + c^2 - 1| <= %.2f units\n", worst,
                  worst_norm);
    assert_true(worst <= 2.0);
    og_fx_unit s, c;
    og_fx_sincos(0, &s, &c);
    assert_int_equal(s, 0);
    assert_int_equal(c, 1 << 30);
    og_fx_sincos(0x40000000u, &s, &c);
    assert_int_equal(s, 1 << 30);
    assert_int_equal(c, 0);
}

/* tanh within 3 units of Q1.30 for every input format used (frac 0..30), odd and monotonic. */
static void test_fx_tanh_is_within_three_units_odd_and_monotonic(void **state)
{
    (void)state;
    og_rng rng;
    og_rng_seed(&rng, 19);
    double worst = 0;
    const int fracs[] = {0, 8, 16, 20, 26, 30};
    for (size_t f = 0; f < sizeof fracs / sizeof fracs[0]; f++) {
        const int frac = fracs[f];
        /* Arguments up to 16 (beyond the saturation at 11), or the format's range. */
        const double xmax = fmin(16.0 * (double)(1u << frac), 2147483647.0);
        int32_t prev = INT32_MIN;
        for (int n = 0; n <= 200000; n++) {
            const int32_t x = (int32_t)(-xmax + 2.0 * xmax * n / 200000.0);
            const int32_t t = og_fx_tanh(x, frac);
            worst = fmax(worst, fabs(t - tanh(x / (double)(1u << frac)) * 1073741824.0));
            assert_true(t >= prev);
            prev = t;
            assert_int_equal(og_fx_tanh(-x, frac), -t);
        }
        for (int n = 0; n < 100000; n++) {
            const int32_t x = (int32_t)og_rng_uniform(&rng, -xmax, xmax);
            worst = fmax(worst,
                         fabs(og_fx_tanh(x, frac) - tanh(x / (double)(1u << frac)) * 1073741824.0));
        }
    }
    print_message("tanh: worst %.2f units of 2^-30\n", worst);
    assert_true(worst <= 3.0);
    assert_int_equal(og_fx_tanh(0, 16), 0);
    assert_int_equal(og_fx_tanh(INT32_MAX, 0), 1 << 30);
    assert_int_equal(og_fx_tanh(INT32_MIN, 0), -(1 << 30));
}

static void test_fx_from_real_rounds_saturates_and_flags_what_does_not_fit(void **state)
{
    (void)state;
    bool ok = true;
    assert_int_equal(og_fx_from_real(OG_R(0.775), OG_FX_LEN_FRAC, &ok),
                     (int32_t)lround((double)OG_R(0.775) * 536870912.0));
    assert_int_equal(og_fx_from_real(OG_R(-1.5), 1, &ok), -3);
    assert_int_equal(og_fx_from_real(OG_R(0.25), 1, &ok), 1); /* 0.5 rounds away from zero */
    assert_int_equal(og_fx_from_real(OG_R(-0.25), 1, &ok), -1);
    assert_true(ok);
    assert_int_equal(og_fx_from_real(OG_R(5.0), OG_FX_LEN_FRAC, &ok), INT32_MAX);
    assert_false(ok);
    ok = true;
    assert_int_equal(og_fx_from_real(OG_R(-5.0), OG_FX_LEN_FRAC, &ok), INT32_MIN);
    assert_false(ok);
    ok = true;
    assert_int_equal(og_fx_from_real((og_real)NAN, 10, &ok), 0);
    assert_false(ok);
    ok = true;
    assert_int_equal(og_fx_from_real((og_real)INFINITY, 10, &ok), INT32_MAX);
    assert_false(ok);
    /* Round trip to the format's resolution. */
    og_rng rng;
    og_rng_seed(&rng, 23);
    for (int n = 0; n < 10000; n++) {
        const og_real x = (og_real)og_rng_uniform(&rng, -3.9, 3.9);
        ok = true;
        const int32_t raw = og_fx_from_real(x, OG_FX_LEN_FRAC, &ok);
        assert_true(ok);
        assert_near(og_fx_to_real(raw, OG_FX_LEN_FRAC), x, OG_TOL(0.5 / 536870912.0, 2.4e-7));
    }
    assert_near(og_fx_to_real((int64_t)3 << 40, 40), 3.0, 0.0);
}

static void test_fx_turn_from_rad_wraps_to_the_turn(void **state)
{
    (void)state;
    assert_int_equal(og_fx_turn_from_rad(0), 0);
    assert_int_equal(og_fx_turn_from_rad(OG_PI / 2), 0x40000000u);
    assert_int_equal(og_fx_turn_from_rad(-OG_PI / 2), 0xc0000000u);
    assert_int_equal(og_fx_turn_from_rad(5 * OG_PI / 2), OG_TOL(0x40000000u, 0x40000000u));
    const og_fx_turn t = og_fx_turn_from_rad(OG_R(1.0));
    assert_near((double)t / 4294967296.0 * 2 * PI, 1.0, OG_TOL(2e-9, 2e-7));
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_fx_mul_rounds_to_nearest_and_saturates),
        cmocka_unit_test(test_fx_div_is_the_exactly_rounded_quotient_and_saturates),
        cmocka_unit_test(test_fx_isqrt64_is_the_floor_of_the_root_everywhere),
        cmocka_unit_test(test_fx_isqrt64_recip_is_the_root_and_its_reciprocal_to_2_pow_minus_28),
        cmocka_unit_test(test_fx_sincos_is_within_two_units_of_libm_over_the_turn),
        cmocka_unit_test(test_fx_tanh_is_within_three_units_odd_and_monotonic),
        cmocka_unit_test(test_fx_from_real_rounds_saturates_and_flags_what_does_not_fit),
        cmocka_unit_test(test_fx_turn_from_rad_wraps_to_the_turn),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
