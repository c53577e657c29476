// test_bus_clock.cpp - og-plant's clock (sim_plant/bus_clock.hpp): the wall clock in real time;
// in lockstep, one period per SYNC whatever the wall clock, frozen between SYNCs, the wall clock
// again once no SYNC has come for the timeout (from the last SYNC's time, never going back).
#include <cstdint>

#include "sim_plant/bus_clock.hpp"

// cmocka's macros clash with the C++ headers: include it last.
extern "C" {
#include "og_test.h"
}

namespace {

using og::drivesim::BusClock;

constexpr uint32_t kPeriod = 1000;     // us
constexpr uint64_t kTimeout = 300000;  // us of wall time

void test_real_time_clock_is_the_wall_clock(void **state)
{
    (void)state;
    BusClock c;
    assert_false(c.bus());
    assert_int_equal(c.frame(5000, true, kPeriod), 5000);
    assert_int_equal(c.frame(9000, false, kPeriod), 9000);
    assert_int_equal(c.idle(12345), 12345);
    assert_int_equal(c.wait_us(20000, 12345), 20000 - 12345);
    assert_int_equal(c.wait_us(10000, 12345), 0);
}

void test_bus_clock_is_the_wall_clock_until_the_first_sync(void **state)
{
    (void)state;
    BusClock c(kTimeout);
    assert_true(c.bus());
    assert_int_equal(c.frame(1000, false, kPeriod), 1000);
    assert_int_equal(c.idle(4000), 4000);
    assert_int_equal(c.wait_us(10000, 4000), 6000);
    // A SYNC before the drives know their period (0x1006 = 0) does not lock.
    assert_int_equal(c.frame(5000, true, 0), 5000);
    assert_false(c.locked());
}

void test_bus_clock_advances_one_period_per_sync_whatever_the_wall_clock(void **state)
{
    (void)state;
    BusClock c(kTimeout);
    const uint64_t t0 = c.frame(100000, true, kPeriod);
    assert_int_equal(t0, 100000);
    assert_true(c.locked());
    // SYNCs 0.3 ms, 7 ms (a host stall) and 250 ms apart on the wall clock: one period each.
    const uint64_t wall[] = {100300, 107300, 357300, 357400};
    for (int k = 0; k < 4; k++) {
        // Frames and idle wake-ups between SYNCs see the time of the last SYNC.
        assert_int_equal(c.frame(wall[k] - 50, false, kPeriod), t0 + (uint64_t)k * kPeriod);
        assert_int_equal(c.idle(wall[k] - 10), t0 + (uint64_t)k * kPeriod);
        assert_int_equal(c.frame(wall[k], true, kPeriod), t0 + (uint64_t)(k + 1) * kPeriod);
    }
    assert_int_equal(c.unlocks(), 0);
}

void test_bus_clock_waits_for_the_next_sync_up_to_the_wall_bound(void **state)
{
    (void)state;
    BusClock c(kTimeout);
    const uint64_t t0 = c.frame(1000000, true, kPeriod);
    // A deadline already reached in the bus's time is due now.
    assert_int_equal(c.wait_us(t0, 1000500), 0);
    // A later one only comes with SYNCs: wait for frames until the wall bound.
    assert_int_equal(c.wait_us(t0 + 5 * kPeriod, 1000500), 1000000 + kTimeout - 1000500);
    assert_int_equal(c.wait_us(t0 + 5 * kPeriod, 1000000 + kTimeout + 7), 0);
}

void test_bus_clock_runs_on_the_wall_clock_after_the_timeout_and_locks_again(void **state)
{
    (void)state;
    BusClock c(kTimeout);
    uint64_t t = c.frame(2000000, true, kPeriod);
    t = c.frame(2000400, true, kPeriod);
    assert_int_equal(t, 2001000);
    // Just before the bound: still frozen.
    assert_int_equal(c.idle(2000400 + kTimeout - 1), 2001000);
    assert_true(c.locked());
    // At the bound: free, from the last SYNC's time, as much later as the wall clock went on
    // (so the drives' 3-period watchdog, due 3 ms after the last SYNC, trips at once).
    const uint64_t free1 = c.idle(2000400 + kTimeout);
    assert_false(c.locked());
    assert_int_equal(c.unlocks(), 1);
    assert_int_equal(free1, 2001000 + kTimeout);
    assert_int_equal(c.idle(2000400 + kTimeout + 2500), free1 + 2500);
    assert_int_equal(c.wait_us(free1 + 3500, 2000400 + kTimeout + 2500), 1000);
    // The controller is back: the next SYNC locks at the current time, never earlier.
    const uint64_t back = c.frame(2000400 + kTimeout + 4000, true, kPeriod);
    assert_true(c.locked());
    assert_int_equal(back, free1 + 4000);
    assert_int_equal(c.frame(2000400 + kTimeout + 4001, true, kPeriod), back + kPeriod);
}

} // namespace

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_real_time_clock_is_the_wall_clock),
        cmocka_unit_test(test_bus_clock_is_the_wall_clock_until_the_first_sync),
        cmocka_unit_test(test_bus_clock_advances_one_period_per_sync_whatever_the_wall_clock),
        cmocka_unit_test(test_bus_clock_waits_for_the_next_sync_up_to_the_wall_bound),
        cmocka_unit_test(test_bus_clock_runs_on_the_wall_clock_after_the_timeout_and_locks_again),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
