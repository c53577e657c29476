/* test_cia402.c - CiA 402 master-side state machine: statusword decoding, the enable sequence,
 * the mode check, fault events and their latch, fault reset as a rising edge, quick stop,
 * disable. A small CiA 402 drive model closes the loop. */
#include "og_test.h"

#include <stdbool.h>

#include "firmware/cia402.h"

/* Canonical statuswords (remote bit 9 set, voltage enabled bit 4 where a drive reports it). */
#define SW_NRTSO 0x0200u
#define SW_SOD 0x0250u
#define SW_RTSO 0x0231u
#define SW_SO 0x0233u
#define SW_OE 0x0237u
#define SW_QSA 0x0217u
#define SW_FRA 0x021Fu
#define SW_FAULT 0x0218u

static og_cia402_cfg cfg(void)
{
    og_cia402_cfg c;
    og_cia402_cfg_defaults(&c);
    return c;
}

/* ---- a minimal CiA 402 drive (device side), quick stop option code 6: stays in QSA ---------- */

typedef struct drive {
    enum og_cia402_state st;
    uint16_t last_cw;
    bool fault_cleared; /* the fault cause is gone: a reset edge leaves Fault */
} drive;

static bool cw_is(uint16_t cw, uint16_t mask, uint16_t value)
{
    return (cw & mask) == value;
}

/* Apply one controlword (CiA 402 transition table) and return the statusword. */
static uint16_t drive_apply(drive *d, uint16_t cw)
{
    bool shutdown = cw_is(cw, 0x87, 0x06);
    bool switch_on = cw_is(cw, 0x8F, 0x07);
    bool enable_op = cw_is(cw, 0x8F, 0x0F);
    bool disable_voltage = cw_is(cw, 0x82, 0x00);
    bool quick_stop = cw_is(cw, 0x86, 0x02);
    bool reset_edge = (cw & 0x80) && !(d->last_cw & 0x80);
    switch (d->st) {
    case OG_CIA402_NOT_READY_TO_SWITCH_ON:
        d->st = OG_CIA402_SWITCH_ON_DISABLED;
        break;
    case OG_CIA402_SWITCH_ON_DISABLED:
        if (shutdown) {
            d->st = OG_CIA402_READY_TO_SWITCH_ON;
        }
        break;
    case OG_CIA402_READY_TO_SWITCH_ON:
        if (switch_on) {
            d->st = OG_CIA402_SWITCHED_ON;
        } else if (enable_op) {
            d->st = OG_CIA402_OPERATION_ENABLED;
        } else if (disable_voltage || quick_stop) {
            d->st = OG_CIA402_SWITCH_ON_DISABLED;
        }
        break;
    case OG_CIA402_SWITCHED_ON:
        if (enable_op) {
            d->st = OG_CIA402_OPERATION_ENABLED;
        } else if (shutdown) {
            d->st = OG_CIA402_READY_TO_SWITCH_ON;
        } else if (disable_voltage || quick_stop) {
            d->st = OG_CIA402_SWITCH_ON_DISABLED;
        }
        break;
    case OG_CIA402_OPERATION_ENABLED:
        if (switch_on) {
            d->st = OG_CIA402_SWITCHED_ON;
        } else if (shutdown) {
            d->st = OG_CIA402_READY_TO_SWITCH_ON;
        } else if (disable_voltage) {
            d->st = OG_CIA402_SWITCH_ON_DISABLED;
        } else if (quick_stop) {
            d->st = OG_CIA402_QUICK_STOP_ACTIVE;
        }
        break;
    case OG_CIA402_QUICK_STOP_ACTIVE:
        if (disable_voltage) {
            d->st = OG_CIA402_SWITCH_ON_DISABLED;
        } else if (enable_op) {
            d->st = OG_CIA402_OPERATION_ENABLED;
        }
        break;
    case OG_CIA402_FAULT_REACTION_ACTIVE:
        d->st = OG_CIA402_FAULT;
        break;
    case OG_CIA402_FAULT:
        if (reset_edge && d->fault_cleared) {
            d->st = OG_CIA402_SWITCH_ON_DISABLED;
        }
        break;
    default:
        break;
    }
    d->last_cw = cw;
    static const uint16_t sw[] = {
        [OG_CIA402_NOT_READY_TO_SWITCH_ON] = SW_NRTSO,
        [OG_CIA402_SWITCH_ON_DISABLED] = SW_SOD,
        [OG_CIA402_READY_TO_SWITCH_ON] = SW_RTSO,
        [OG_CIA402_SWITCHED_ON] = SW_SO,
        [OG_CIA402_OPERATION_ENABLED] = SW_OE,
        [OG_CIA402_QUICK_STOP_ACTIVE] = SW_QSA,
        [OG_CIA402_FAULT_REACTION_ACTIVE] = SW_FRA,
        [OG_CIA402_FAULT] = SW_FAULT,
    };
    return sw[d->st];
}

/* Run master and drive for n cycles of 1 ms from *t_us; returns the last output. */
static og_cia402_out run(const og_cia402_cfg *c, og_cia402 *s, drive *d, uint16_t *sw,
                         enum og_cia402_request req, int n, uint32_t *t_us, uint32_t *events)
{
    og_cia402_out out = {0};
    for (int k = 0; k < n; k++) {
        og_cia402_step(c, s, *sw, 10, req, *t_us, &out);
        if (events != NULL) {
            *events |= out.events;
        }
        *sw = drive_apply(d, out.controlword);
        *t_us += 1000;
    }
    return out;
}

/* ---- decoding -------------------------------------------------------------------------------- */

static void test_every_statusword_pattern_decodes_to_its_state(void **state)
{
    (void)state;
    static const struct {
        uint16_t sw;
        enum og_cia402_state st;
    } cases[] = {
        {0x0000, OG_CIA402_NOT_READY_TO_SWITCH_ON}, {0x0020, OG_CIA402_NOT_READY_TO_SWITCH_ON},
        {0x0040, OG_CIA402_SWITCH_ON_DISABLED},     {0x0250, OG_CIA402_SWITCH_ON_DISABLED},
        {0x0060, OG_CIA402_SWITCH_ON_DISABLED},     {0x0021, OG_CIA402_READY_TO_SWITCH_ON},
        {0x0231, OG_CIA402_READY_TO_SWITCH_ON},     {0x0023, OG_CIA402_SWITCHED_ON},
        {0x0233, OG_CIA402_SWITCHED_ON},            {0x0027, OG_CIA402_OPERATION_ENABLED},
        {0x0637, OG_CIA402_OPERATION_ENABLED},      {0xFFB7, OG_CIA402_OPERATION_ENABLED},
        {0x0007, OG_CIA402_QUICK_STOP_ACTIVE},      {0x0217, OG_CIA402_QUICK_STOP_ACTIVE},
        {0x000F, OG_CIA402_FAULT_REACTION_ACTIVE},  {0x023F, OG_CIA402_FAULT_REACTION_ACTIVE},
        {0x0008, OG_CIA402_FAULT},                  {0x0238, OG_CIA402_FAULT},
        {0x0001, OG_CIA402_UNKNOWN},                {0x0067, OG_CIA402_UNKNOWN},
        {0x0041, OG_CIA402_UNKNOWN},                {0x0003, OG_CIA402_UNKNOWN},
    };
    for (size_t i = 0; i < sizeof(cases) / sizeof(cases[0]); i++) {
        assert_int_equal(og_cia402_decode(cases[i].sw), cases[i].st);
    }
}

static void test_the_16_bit_statusword_space_splits_by_the_fixed_bits_of_each_pattern(void **state)
{
    (void)state;
    /* 0x4F patterns fix 5 bits (2048 words each), 0x6F patterns fix 6 bits (1024 each). */
    unsigned count[OG_CIA402_FAULT + 1] = {0};
    for (uint32_t sw = 0; sw <= 0xFFFF; sw++) {
        count[og_cia402_decode((uint16_t)sw)]++;
    }
    assert_int_equal(count[OG_CIA402_NOT_READY_TO_SWITCH_ON], 2048);
    assert_int_equal(count[OG_CIA402_SWITCH_ON_DISABLED], 2048);
    assert_int_equal(count[OG_CIA402_FAULT_REACTION_ACTIVE], 2048);
    assert_int_equal(count[OG_CIA402_FAULT], 2048);
    assert_int_equal(count[OG_CIA402_READY_TO_SWITCH_ON], 1024);
    assert_int_equal(count[OG_CIA402_SWITCHED_ON], 1024);
    assert_int_equal(count[OG_CIA402_OPERATION_ENABLED], 1024);
    assert_int_equal(count[OG_CIA402_QUICK_STOP_ACTIVE], 1024);
    assert_int_equal(count[OG_CIA402_UNKNOWN], 65536 - 4 * 2048 - 4 * 1024);
    assert_string_equal(og_cia402_state_name(OG_CIA402_OPERATION_ENABLED), "operation enabled");
    assert_string_equal(og_cia402_state_name((enum og_cia402_state)99), "unknown");
    assert_true(og_cia402_remote(SW_OE));
    assert_false(og_cia402_remote(0x0037));
}

/* ---- enable -------------------------------------------------------------------------------- */

static void test_enable_from_switch_on_disabled_is_shutdown_switch_on_enable_op(void **state)
{
    (void)state;
    og_cia402_cfg c = cfg();
    og_cia402 s;
    og_cia402_out o;
    og_cia402_init(&s, 0);

    assert_int_equal(og_cia402_step(&c, &s, SW_SOD, 10, OG_CIA402_REQ_ENABLE, 0, &o), 0x06);
    assert_true(o.changed);
    assert_int_equal(o.state, OG_CIA402_SWITCH_ON_DISABLED);
    assert_false(o.ready);
    /* Same statusword again: same controlword, unchanged (RPDO2 not resent). */
    assert_int_equal(og_cia402_step(&c, &s, SW_SOD, 10, OG_CIA402_REQ_ENABLE, 1000, &o), 0x06);
    assert_false(o.changed);
    assert_int_equal(og_cia402_step(&c, &s, SW_RTSO, 10, OG_CIA402_REQ_ENABLE, 2000, &o), 0x07);
    assert_true(o.changed);
    assert_int_equal(og_cia402_step(&c, &s, SW_SO, 10, OG_CIA402_REQ_ENABLE, 3000, &o), 0x0F);
    assert_false(o.ready);
    assert_int_equal(og_cia402_step(&c, &s, SW_OE, 10, OG_CIA402_REQ_ENABLE, 4000, &o), 0x0F);
    assert_false(o.changed);
    assert_true(o.ready);
    assert_int_equal(o.events, OG_CIA402_EV_READY);
    assert_int_equal(og_cia402_step(&c, &s, SW_OE, 10, OG_CIA402_REQ_ENABLE, 5000, &o), 0x0F);
    assert_true(o.ready);
    assert_int_equal(o.events, 0);
}

static void test_enable_against_the_drive_model_is_ready_in_four_cycles(void **state)
{
    (void)state;
    og_cia402_cfg c = cfg();
    og_cia402 s;
    drive d = {OG_CIA402_NOT_READY_TO_SWITCH_ON, 0, true};
    uint16_t sw = SW_NRTSO;
    uint32_t t = 0, ev = 0;
    og_cia402_init(&s, t);
    /* NRTSO (drive boots by itself), SOD -> 0x06, RTSO -> 0x07, SO -> 0x0F, OE. */
    og_cia402_out o = run(&c, &s, &d, &sw, OG_CIA402_REQ_ENABLE, 4, &t, &ev);
    assert_false(o.ready);
    o = run(&c, &s, &d, &sw, OG_CIA402_REQ_ENABLE, 1, &t, &ev);
    assert_true(o.ready);
    assert_int_equal(ev, OG_CIA402_EV_READY);
}

static void test_mode_display_other_than_10_blocks_enable_operation(void **state)
{
    (void)state;
    og_cia402_cfg c = cfg();
    og_cia402 s;
    og_cia402_out o;
    og_cia402_init(&s, 0);
    og_cia402_step(&c, &s, SW_SO, 8, OG_CIA402_REQ_ENABLE, 0, &o);
    assert_int_equal(o.controlword, 0x07);
    assert_false(o.mode_ok);
    og_cia402_step(&c, &s, SW_SO, 8, OG_CIA402_REQ_ENABLE, 499999, &o);
    assert_int_equal(o.controlword, 0x07);
    assert_int_equal(o.events, 0);
    /* Stuck for the timeout: reported once. */
    og_cia402_step(&c, &s, SW_SO, 8, OG_CIA402_REQ_ENABLE, 500000, &o);
    assert_int_equal(o.events, OG_CIA402_EV_TIMEOUT);
    og_cia402_step(&c, &s, SW_SO, 8, OG_CIA402_REQ_ENABLE, 900000, &o);
    assert_int_equal(o.events, 0);
    assert_false(o.latched);
    /* The mode display becomes 10: enable operation. */
    og_cia402_step(&c, &s, SW_SO, 10, OG_CIA402_REQ_ENABLE, 901000, &o);
    assert_int_equal(o.controlword, 0x0F);
    assert_true(o.mode_ok);
    /* Enabled but the mode display is not 10: never ready, latched. */
    og_cia402_step(&c, &s, SW_OE, -3, OG_CIA402_REQ_ENABLE, 902000, &o);
    assert_false(o.ready);
    assert_true(o.latched);
    assert_int_equal(o.events, OG_CIA402_EV_MODE);
    assert_int_equal(o.controlword, OG_CIA402_CW_QUICK_STOP);
}

/* ---- fault events and reset ------------------------------------------------------------------ */

static void test_leaving_operation_enabled_unasked_is_a_latched_fault_event(void **state)
{
    (void)state;
    og_cia402_cfg c = cfg();
    og_cia402 s;
    og_cia402_out o;
    og_cia402_init(&s, 0);
    og_cia402_step(&c, &s, SW_OE, 10, OG_CIA402_REQ_ENABLE, 0, &o);
    assert_true(o.ready);
    /* The drive drops to Switch on disabled by itself (e.g. safe torque off). */
    og_cia402_step(&c, &s, SW_SOD, 10, OG_CIA402_REQ_ENABLE, 1000, &o);
    assert_int_equal(o.events, OG_CIA402_EV_LEFT_OE);
    assert_true(o.latched);
    assert_false(o.ready);
    assert_int_equal(o.controlword, OG_CIA402_CW_QUICK_STOP);
    /* Still refusing to enable many cycles later: nothing moves until reset. */
    for (uint32_t t = 2000; t < 100000; t += 1000) {
        og_cia402_step(&c, &s, SW_SOD, 10, OG_CIA402_REQ_ENABLE, t, &o);
        assert_int_equal(o.controlword, OG_CIA402_CW_QUICK_STOP);
        assert_int_equal(o.events & OG_CIA402_EV_LEFT_OE, 0);
    }
    /* Reset in Switch on disabled clears the latch; enable starts afresh. */
    og_cia402_step(&c, &s, SW_SOD, 10, OG_CIA402_REQ_FAULT_RESET, 100000, &o);
    assert_int_equal(o.events, OG_CIA402_EV_RESET);
    assert_false(o.latched);
    assert_int_equal(o.controlword, 0x00);
    og_cia402_step(&c, &s, SW_SOD, 10, OG_CIA402_REQ_ENABLE, 101000, &o);
    assert_int_equal(o.controlword, 0x06);
}

static void test_a_fault_while_enabled_reports_left_operation_enabled_and_fault(void **state)
{
    (void)state;
    og_cia402_cfg c = cfg();
    og_cia402 s;
    og_cia402_out o;
    og_cia402_init(&s, 0);
    og_cia402_step(&c, &s, SW_OE, 10, OG_CIA402_REQ_ENABLE, 0, &o);
    og_cia402_step(&c, &s, SW_FRA, 10, OG_CIA402_REQ_ENABLE, 1000, &o);
    assert_int_equal(o.events, OG_CIA402_EV_LEFT_OE | OG_CIA402_EV_FAULT);
    assert_int_equal(s.latched_events, OG_CIA402_EV_LEFT_OE | OG_CIA402_EV_FAULT);
    /* Fault reaction -> Fault is the same fault: no new event. */
    og_cia402_step(&c, &s, SW_FAULT, 10, OG_CIA402_REQ_ENABLE, 2000, &o);
    assert_int_equal(o.events, 0);
    assert_true(o.latched);
}

static void test_fault_reset_is_one_step_with_bit_7_after_a_step_without(void **state)
{
    (void)state;
    og_cia402_cfg c = cfg();
    og_cia402 s;
    og_cia402_out o;
    og_cia402_init(&s, 0);
    og_cia402_step(&c, &s, SW_FAULT, 10, OG_CIA402_REQ_ENABLE, 0, &o);
    assert_int_equal(o.events, OG_CIA402_EV_FAULT);
    assert_int_equal(o.controlword, OG_CIA402_CW_QUICK_STOP); /* bit 7 low */
    og_cia402_step(&c, &s, SW_FAULT, 10, OG_CIA402_REQ_FAULT_RESET, 1000, &o);
    assert_int_equal(o.controlword, 0x80);
    assert_true(o.changed);
    og_cia402_step(&c, &s, SW_FAULT, 10, OG_CIA402_REQ_FAULT_RESET, 2000, &o);
    assert_int_equal(o.controlword, 0x00);
    /* The drive stays in Fault: low until the retry time, then one more edge. */
    for (uint32_t t = 3000; t < 101000; t += 1000) {
        og_cia402_step(&c, &s, SW_FAULT, 10, OG_CIA402_REQ_FAULT_RESET, t, &o);
        assert_int_equal(o.controlword, 0x00);
    }
    og_cia402_step(&c, &s, SW_FAULT, 10, OG_CIA402_REQ_FAULT_RESET, 101000, &o);
    assert_int_equal(o.controlword, 0x80);
    og_cia402_step(&c, &s, SW_FAULT, 10, OG_CIA402_REQ_FAULT_RESET, 102000, &o);
    assert_int_equal(o.controlword, 0x00);
    /* Out of Fault: latch cleared. */
    og_cia402_step(&c, &s, SW_SOD, 10, OG_CIA402_REQ_FAULT_RESET, 103000, &o);
    assert_int_equal(o.events, OG_CIA402_EV_RESET);
    assert_false(o.latched);
}

static void test_fault_reset_on_the_first_step_starts_with_bit_7_low(void **state)
{
    (void)state;
    og_cia402_cfg c = cfg();
    og_cia402 s;
    og_cia402_out o;
    og_cia402_init(&s, 0);
    og_cia402_step(&c, &s, SW_FAULT, 10, OG_CIA402_REQ_FAULT_RESET, 0, &o);
    assert_int_equal(o.controlword, 0x00);
    og_cia402_step(&c, &s, SW_FAULT, 10, OG_CIA402_REQ_FAULT_RESET, 1000, &o);
    assert_int_equal(o.controlword, 0x80);
}

static void test_bit_7_is_never_high_two_steps_in_a_row_and_the_model_leaves_fault(void **state)
{
    (void)state;
    og_cia402_cfg c = cfg();
    og_cia402 s;
    drive d = {OG_CIA402_FAULT, 0x80, false}; /* last cw high: a new edge needs a low first */
    uint16_t sw = SW_FAULT;
    uint32_t t = 0, ev = 0;
    og_cia402_init(&s, t);
    uint16_t prev = 0;
    int edges = 0;
    for (int k = 0; k < 400; k++) {
        og_cia402_out o;
        og_cia402_step(&c, &s, sw, 10, OG_CIA402_REQ_FAULT_RESET, t, &o);
        ev |= o.events;
        assert_false((o.controlword & 0x80) && (prev & 0x80));
        edges += (o.controlword & 0x80) && !(prev & 0x80);
        prev = o.controlword;
        if (k == 250) {
            d.fault_cleared = true; /* the cause goes away: the next edge resets */
        }
        sw = drive_apply(&d, o.controlword);
        t += 1000;
    }
    assert_int_equal(d.st, OG_CIA402_SWITCH_ON_DISABLED);
    assert_int_equal(edges, 4); /* t = 1, 101, 201 ms: still faulty; 301 ms: reset */
    assert_true((ev & OG_CIA402_EV_RESET) != 0);
}

static void test_unknown_statusword_is_a_latched_invalid_event(void **state)
{
    (void)state;
    og_cia402_cfg c = cfg();
    og_cia402 s;
    og_cia402_out o;
    og_cia402_init(&s, 0);
    og_cia402_step(&c, &s, 0x0001, 10, OG_CIA402_REQ_ENABLE, 0, &o);
    assert_int_equal(o.state, OG_CIA402_UNKNOWN);
    assert_int_equal(o.events, OG_CIA402_EV_INVALID);
    assert_true(o.latched);
    assert_int_equal(o.controlword, OG_CIA402_CW_QUICK_STOP);
}

/* ---- quick stop and disable ------------------------------------------------------------------ */

static void test_commanded_quick_stop_is_no_fault_and_enable_restarts_via_disabled(void **state)
{
    (void)state;
    og_cia402_cfg c = cfg();
    og_cia402 s;
    drive d = {OG_CIA402_SWITCH_ON_DISABLED, 0, true};
    uint16_t sw = SW_SOD;
    uint32_t t = 0, ev = 0;
    og_cia402_init(&s, t);
    og_cia402_out o = run(&c, &s, &d, &sw, OG_CIA402_REQ_ENABLE, 4, &t, &ev);
    assert_true(o.ready);
    o = run(&c, &s, &d, &sw, OG_CIA402_REQ_QUICK_STOP, 1, &t, &ev);
    assert_int_equal(o.controlword, OG_CIA402_CW_QUICK_STOP);
    assert_false(o.ready);
    assert_int_equal(d.st, OG_CIA402_QUICK_STOP_ACTIVE);
    o = run(&c, &s, &d, &sw, OG_CIA402_REQ_QUICK_STOP, 3, &t, &ev);
    assert_int_equal(o.state, OG_CIA402_QUICK_STOP_ACTIVE);
    assert_int_equal(o.controlword, OG_CIA402_CW_QUICK_STOP);
    assert_false(o.latched);
    /* From Quick stop active, enable goes through Switch on disabled (disable voltage). */
    o = run(&c, &s, &d, &sw, OG_CIA402_REQ_ENABLE, 1, &t, &ev);
    assert_int_equal(o.controlword, OG_CIA402_CW_DISABLE_VOLTAGE);
    assert_int_equal(d.st, OG_CIA402_SWITCH_ON_DISABLED);
    o = run(&c, &s, &d, &sw, OG_CIA402_REQ_ENABLE, 4, &t, &ev);
    assert_true(o.ready);
    assert_int_equal(ev & OG_CIA402_EV_LATCHING, 0);
}

static void test_disable_goes_disable_operation_then_disable_voltage(void **state)
{
    (void)state;
    og_cia402_cfg c = cfg();
    og_cia402 s;
    og_cia402_out o;
    og_cia402_init(&s, 0);
    og_cia402_step(&c, &s, SW_OE, 10, OG_CIA402_REQ_ENABLE, 0, &o);
    og_cia402_step(&c, &s, SW_OE, 10, OG_CIA402_REQ_DISABLE, 1000, &o);
    assert_int_equal(o.controlword, OG_CIA402_CW_DISABLE_OPERATION);
    og_cia402_step(&c, &s, SW_SO, 10, OG_CIA402_REQ_DISABLE, 2000, &o);
    assert_int_equal(o.controlword, OG_CIA402_CW_DISABLE_VOLTAGE);
    assert_int_equal(o.events, 0);
    og_cia402_step(&c, &s, SW_SOD, 10, OG_CIA402_REQ_DISABLE, 3000, &o);
    assert_int_equal(o.controlword, OG_CIA402_CW_DISABLE_VOLTAGE);
    assert_int_equal(o.events, 0);
    assert_false(o.latched);
    /* Reached: no timeout however long it stays there. */
    og_cia402_step(&c, &s, SW_SOD, 10, OG_CIA402_REQ_DISABLE, 10000000, &o);
    assert_int_equal(o.events, 0);
}

static void test_disable_is_obeyed_while_latched(void **state)
{
    (void)state;
    og_cia402_cfg c = cfg();
    og_cia402 s;
    og_cia402_out o;
    og_cia402_init(&s, 0);
    og_cia402_step(&c, &s, SW_OE, 10, OG_CIA402_REQ_ENABLE, 0, &o);
    og_cia402_step(&c, &s, SW_QSA, 10, OG_CIA402_REQ_ENABLE, 1000, &o);
    assert_true(o.latched);
    og_cia402_step(&c, &s, SW_QSA, 10, OG_CIA402_REQ_DISABLE, 2000, &o);
    assert_int_equal(o.controlword, OG_CIA402_CW_DISABLE_VOLTAGE);
    assert_true(o.latched); /* disabling is not a reset */
}

static void test_timeout_is_measured_across_the_time_wrap(void **state)
{
    (void)state;
    og_cia402_cfg c = cfg();
    og_cia402 s;
    og_cia402_out o;
    uint32_t t0 = 0xFFFFF000u;
    og_cia402_init(&s, t0);
    og_cia402_step(&c, &s, SW_NRTSO, 10, OG_CIA402_REQ_ENABLE, t0, &o);
    og_cia402_step(&c, &s, SW_NRTSO, 10, OG_CIA402_REQ_ENABLE, t0 + 499999u, &o);
    assert_int_equal(o.events, 0);
    og_cia402_step(&c, &s, SW_NRTSO, 10, OG_CIA402_REQ_ENABLE, t0 + 500000u, &o);
    assert_int_equal(o.events, OG_CIA402_EV_TIMEOUT);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_every_statusword_pattern_decodes_to_its_state),
        cmocka_unit_test(test_the_16_bit_statusword_space_splits_by_the_fixed_bits_of_each_pattern),
        cmocka_unit_test(test_enable_from_switch_on_disabled_is_shutdown_switch_on_enable_op),
        cmocka_unit_test(test_enable_against_the_drive_model_is_ready_in_four_cycles),
        cmocka_unit_test(test_mode_display_other_than_10_blocks_enable_operation),
        cmocka_unit_test(test_leaving_operation_enabled_unasked_is_a_latched_fault_event),
        cmocka_unit_test(test_a_fault_while_enabled_reports_left_operation_enabled_and_fault),
        cmocka_unit_test(test_fault_reset_is_one_step_with_bit_7_after_a_step_without),
        cmocka_unit_test(test_fault_reset_on_the_first_step_starts_with_bit_7_low),
        cmocka_unit_test(test_bit_7_is_never_high_two_steps_in_a_row_and_the_model_leaves_fault),
        cmocka_unit_test(test_unknown_statusword_is_a_latched_invalid_event),
        cmocka_unit_test(test_commanded_quick_stop_is_no_fault_and_enable_restarts_via_disabled),
        cmocka_unit_test(test_disable_goes_disable_operation_then_disable_voltage),
        cmocka_unit_test(test_disable_is_obeyed_while_latched),
        cmocka_unit_test(test_timeout_is_measured_across_the_time_wrap),
    };
    return cmocka_run_group_tests_name("cia402", tests, NULL, NULL);
}
