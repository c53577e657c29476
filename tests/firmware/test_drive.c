/* test_drive.c - SI <-> CiA 402 units: rounding, round trips and saturation. */
#include "og_test.h"

#include <stdbool.h>

#include "firmware/drive.h"

static og_machine machine(void)
{
    og_machine m;
    og_machine_defaults(&m);
    return m;
}

static void test_force_rounds_to_the_nearest_permille_of_rated(void **state)
{
    (void)state;
    og_machine m = machine();
    bool sat = true;
    assert_int_equal(og_drive_force_to_permille(&m, 1.5, &sat), 1);
    assert_false(sat);
    assert_int_equal(og_drive_force_to_permille(&m, 0.74, NULL), 0);
    assert_int_equal(og_drive_force_to_permille(&m, 0.76, NULL), 1);
    assert_int_equal(og_drive_force_to_permille(&m, -0.76, NULL), -1);
    assert_int_equal(og_drive_force_to_permille(&m, 421.83, NULL), 281);
    assert_int_equal(og_drive_force_to_permille(&m, 4500, &sat), 3000);
    assert_false(sat);
}

static void test_force_saturates_at_the_drive_limit_and_on_non_finite_input(void **state)
{
    (void)state;
    og_machine m = machine();
    bool sat = false;
    assert_int_equal(og_drive_force_to_permille(&m, 4502, &sat), 3000);
    assert_true(sat);
    assert_int_equal(og_drive_force_to_permille(&m, -1e9, &sat), -3000);
    assert_true(sat);
    assert_int_equal(og_drive_force_to_permille(&m, (og_real)INFINITY, &sat), 3000);
    assert_true(sat);
    assert_int_equal(og_drive_force_to_permille(&m, (og_real)NAN, &sat), 0);
    assert_true(sat);
    /* A limit above INT16 is clamped to the type. */
    m.force_max_permille = 32767;
    m.rated_force_n = 1;
    assert_int_equal(og_drive_force_to_permille(&m, 1e6, &sat), 32767);
    assert_true(sat);
}

static void test_every_permille_round_trips_through_newtons(void **state)
{
    (void)state;
    og_machine m = machine();
    for (int k = -3000; k <= 3000; k++) {
        og_real f = og_drive_permille_to_force_n(&m, (int16_t)k);
        assert_near(f, 1.5 * k, OG_TOL(1e-12, 1e-3));
        assert_int_equal(og_drive_force_to_permille(&m, f, NULL), k);
    }
}

static void test_position_converts_at_960_increments_per_mm(void **state)
{
    (void)state;
    og_machine m = machine();
    assert_int_equal(og_drive_m_to_inc(&m, 1e-3, NULL), 960);
    assert_int_equal(og_drive_m_to_inc(&m, 0.775, NULL), 744000);
    assert_int_equal(og_drive_m_to_inc(&m, -0.775, NULL), -744000);
    assert_near(og_drive_inc_to_m(&m, 960), 1e-3, OG_TOL(1e-18, 1e-10));
    og_rng rng;
    og_rng_seed(&rng, 9);
    /* Quantisation error at most half an increment (0.52 um), plus float rounding. */
    for (int n = 0; n < 10000; n++) {
        og_real q = (og_real)og_rng_uniform(&rng, 0.3, 0.97);
        og_real back = og_drive_inc_to_m(&m, og_drive_m_to_inc(&m, q, NULL));
        assert_near(back, q, 0.5 / 960000.0 + OG_TOL(1e-15, 1e-7));
    }
}

static void test_position_and_velocity_saturate_at_int32(void **state)
{
    (void)state;
    og_machine m = machine();
    bool sat = false;
    assert_int_equal(og_drive_m_to_inc(&m, 3000.0, &sat), INT32_MAX);
    assert_true(sat);
    assert_int_equal(og_drive_m_to_inc(&m, -3000.0, &sat), INT32_MIN);
    assert_true(sat);
    assert_int_equal(og_drive_m_s_to_inc_s(&m, 1.2, &sat), 1152000);
    assert_false(sat);
    assert_int_equal(og_drive_m_s_to_inc_s(&m, 1e4, &sat), INT32_MAX);
    assert_true(sat);
    assert_near(og_drive_inc_s_to_m_s(&m, -1152000), -1.2, OG_TOL(1e-15, 1e-6));
}

/* The edges of the rounding, through a unit scale (1 increment per m: x reaches the rounding
 * unchanged): ties go away from zero, the value just below a tie does not round up (x + 0.5
 * would, in float), odd integers above 2^23 stay themselves (x + 0.5 rounds to even in float),
 * the INT32 bounds and the force limit saturate exactly there, NaN gives 0 and saturates. */
static void test_rounding_edges_ties_limits_and_nan(void **state)
{
    (void)state;
    og_machine m = machine();
    m.encoder_inc_per_m = 1;
    bool sat = true;
    assert_int_equal(og_drive_m_to_inc(&m, 0.5, &sat), 1);
    assert_false(sat);
    assert_int_equal(og_drive_m_to_inc(&m, -0.5, NULL), -1);
    assert_int_equal(og_drive_m_to_inc(&m, 1.5, NULL), 2);
    assert_int_equal(og_drive_m_to_inc(&m, 2.5, NULL), 3);
    assert_int_equal(og_drive_m_to_inc(&m, -2.5, NULL), -3);
    const og_real below_half = OG_R(0.5) - OG_R(0.25) * OG_REAL_EPS; /* the next value down */
    assert_true(below_half < OG_R(0.5));
    assert_int_equal(og_drive_m_to_inc(&m, below_half, NULL), 0);
    assert_int_equal(og_drive_m_to_inc(&m, -below_half, NULL), 0);
    assert_int_equal(og_drive_m_to_inc(&m, OG_R(8388609.0), NULL), 8388609); /* 2^23 + 1 */
    assert_int_equal(og_drive_m_to_inc(&m, OG_R(-8388609.0), NULL), -8388609);
    assert_int_equal(og_drive_m_to_inc(&m, OG_R(8388607.5), NULL), 8388608);
    assert_int_equal(og_drive_m_s_to_inc_s(&m, OG_R(-8388607.5), NULL), -8388608);

    /* INT32 limits: -2^31 is exact in both precisions; 2147483520 is the largest float below
     * 2^31 and exact in double too. */
    assert_int_equal(og_drive_m_to_inc(&m, OG_R(-2147483648.0), &sat), INT32_MIN);
    assert_false(sat);
    assert_int_equal(og_drive_m_to_inc(&m, OG_R(2147483520.0), &sat), 2147483520);
    assert_false(sat);
    assert_int_equal(og_drive_m_to_inc(&m, OG_R(3e9), &sat), INT32_MAX);
    assert_true(sat);
    assert_int_equal(og_drive_m_s_to_inc_s(&m, OG_R(-3e9), &sat), INT32_MIN);
    assert_true(sat);
    assert_int_equal(og_drive_m_to_inc(&m, (og_real)INFINITY, &sat), INT32_MAX);
    assert_true(sat);
    assert_int_equal(og_drive_m_to_inc(&m, -(og_real)INFINITY, &sat), INT32_MIN);
    assert_true(sat);
    assert_int_equal(og_drive_m_to_inc(&m, (og_real)NAN, &sat), 0);
    assert_true(sat);
    assert_int_equal(og_drive_m_s_to_inc_s(&m, (og_real)NAN, &sat), 0);
    assert_true(sat);

    /* Torque: 3.75 N is exactly 2.5 permille of 1500 N; the limit 3000 is reached without
     * saturating, 3000.5 permille saturates. */
    og_machine d = machine();
    assert_int_equal(og_drive_force_to_permille(&d, OG_R(3.75), &sat), 3);
    assert_false(sat);
    assert_int_equal(og_drive_force_to_permille(&d, OG_R(-3.75), NULL), -3);
    assert_int_equal(og_drive_force_to_permille(&d, OG_R(4500.0), &sat), 3000);
    assert_false(sat);
    assert_int_equal(og_drive_force_to_permille(&d, OG_R(-4500.75), &sat), -3000);
    assert_true(sat);
    assert_int_equal(og_drive_force_to_permille(&d, -(og_real)NAN, &sat), 0);
    assert_true(sat);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_force_rounds_to_the_nearest_permille_of_rated),
        cmocka_unit_test(test_force_saturates_at_the_drive_limit_and_on_non_finite_input),
        cmocka_unit_test(test_every_permille_round_trips_through_newtons),
        cmocka_unit_test(test_position_converts_at_960_increments_per_mm),
        cmocka_unit_test(test_position_and_velocity_saturate_at_int32),
        cmocka_unit_test(test_rounding_edges_ties_limits_and_nan),
    };
    return cmocka_run_group_tests_name("drive", tests, NULL, NULL);
}
