/* test_co_budget.c - firmware/co_budget.c: frame lengths in bits against the stuffing formula,
 * the DESIGN set's load, the 80 % warning and the 100 % refusal. */
#include "og_test.h"

#include <stdbool.h>

#include "firmware/co_budget.h"

#include "co_test.h"

/* ---- bus-load budget ------------------------------------------------------------------------- */

static void test_frame_bits_follow_the_exact_stuffing_formula_which_is_55_plus_10n(void **state)
{
    (void)state;
    for (uint8_t n = 0; n <= 8; n++) {
        uint32_t exact = 44u + 8u * n + (34u + 8u * n - 1u) / 4u + 3u;
        assert_int_equal(og_co_frame_bits(n), exact);
        assert_int_equal(og_co_frame_bits(n), 55u + 10u * n);
        assert_int_equal(og_co_frame_bits_nostuff(n), 47u + 8u * n);
    }
    assert_int_equal(og_co_frame_bits(0), 55);
    assert_int_equal(og_co_frame_bits(2), 75);
    assert_int_equal(og_co_frame_bits(8), 135);
}

static void test_the_design_set_costs_685_bits_per_1_ms_cycle(void **state)
{
    (void)state;
    og_co_cfg c = defaults();
    og_co_budget b;
    assert_int_equal(og_co_budget_compute(&c, &b), OG_OK);
    assert_int_equal(b.cyclic_bits, 685); /* 55 + 3 x 75 + 3 x 135 */
    assert_near(b.cyclic_load, 0.685, OG_TOL(1e-12, 1e-6));
    assert_int_equal(b.cyclic_bits_nostuff, 569); /* 47 + 3 x 63 + 3 x 111 */
    assert_near(b.cyclic_load_nostuff, 0.569, OG_TOL(1e-12, 1e-6));
    assert_int_equal(b.worst_cycle_bits, 820);
    assert_false(b.warn);
    /* RPDO2 (75 bits) at worst every 1 ms, TPDO2 (85 bits) every 10 ms, three drives. */
    assert_int_equal(b.event_bits_s, 3 * 75 * 1000 + 3 * 85 * 100);
    assert_near(b.event_load, 0.2505, OG_TOL(1e-12, 1e-6));
    /* Four heartbeats of 65 bits every 100 ms. */
    assert_int_equal(b.heartbeat_bits_s, 4 * 65 * 10);
    assert_near(b.heartbeat_load, 0.0026, OG_TOL(1e-12, 1e-6));
    assert_near(b.total_load, 0.685 + 0.2505 + 0.0026, OG_TOL(1e-12, 1e-6));
}

static void test_a_second_per_cycle_tpdo_per_drive_is_refused_above_100_percent(void **state)
{
    (void)state;
    og_co_cfg c = defaults();
    og_co_pdo_map tpdo3 = og_co_tpdo1_pos_vel;
    tpdo3.num = 3;
    tpdo3.cob_base = 0x380;
    c.pdo[c.n_pdos++] = &tpdo3;
    og_co_budget b;
    assert_int_equal(og_co_budget_compute(&c, &b), OG_CO_EBUSLOAD);
    assert_int_equal(b.cyclic_bits, 685 + 3 * 135);
    assert_near(b.cyclic_load, 1.09, OG_TOL(1e-12, 1e-6));
    assert_true(b.warn);
}

static void test_load_is_warned_above_80_percent_and_refused_above_100_exactly(void **state)
{
    (void)state;
    og_co_cfg c = defaults();
    og_co_budget b;
    c.bit_rate = 856250; /* 685 / 856.25 = 80.0 % exactly: no warning */
    assert_int_equal(og_co_budget_compute(&c, &b), OG_OK);
    assert_false(b.warn);
    c.bit_rate = 856249;
    assert_int_equal(og_co_budget_compute(&c, &b), OG_OK);
    assert_true(b.warn);
    c.bit_rate = 685000; /* 100 % exactly: accepted */
    assert_int_equal(og_co_budget_compute(&c, &b), OG_OK);
    assert_true(b.warn);
    c.bit_rate = 684999;
    assert_int_equal(og_co_budget_compute(&c, &b), OG_CO_EBUSLOAD);
    /* A fourth drive at 1 Mbit/s: 55 + 4 x 210 = 895 bits, warned. */
    c = defaults();
    c.n_nodes = 4;
    c.node_id[3] = 4;
    assert_int_equal(og_co_budget_compute(&c, &b), OG_OK);
    assert_int_equal(b.cyclic_bits, 895);
    assert_true(b.warn);
    c.sync_period_us = 0;
    assert_int_equal(og_co_budget_compute(&c, &b), OG_EINVAL);
}

static void test_a_2_ms_period_halves_the_cyclic_load(void **state)
{
    (void)state;
    og_co_cfg c = defaults();
    og_co_budget b1, b2;
    og_co_budget_compute(&c, &b1);
    c.sync_period_us = 2000;
    assert_int_equal(og_co_budget_compute(&c, &b2), OG_OK);
    assert_int_equal(b2.cyclic_bits, b1.cyclic_bits);
    assert_near(b2.cyclic_load, b1.cyclic_load / 2, OG_TOL(1e-12, 1e-6));
    assert_near(b2.cyclic_load, 0.3425, OG_TOL(1e-12, 1e-6));
    /* RPDO2's worst rate follows the period; TPDO2's is its 10 ms inhibit time. */
    assert_int_equal(b2.event_bits_s, 3 * 75 * 500 + 3 * 85 * 100);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_frame_bits_follow_the_exact_stuffing_formula_which_is_55_plus_10n),
        cmocka_unit_test(test_the_design_set_costs_685_bits_per_1_ms_cycle),
        cmocka_unit_test(test_a_second_per_cycle_tpdo_per_drive_is_refused_above_100_percent),
        cmocka_unit_test(test_load_is_warned_above_80_percent_and_refused_above_100_exactly),
        cmocka_unit_test(test_a_2_ms_period_halves_the_cyclic_load),
    };
    return cmocka_run_group_tests_name("co_budget", tests, NULL, NULL);
}
