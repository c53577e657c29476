/* test_app.c - the controller (firmware/app.c) run by the port loop (hal/port.c) over a fake HAL:
 * a virtual microsecond clock and three scripted CiA 402 drives with the machine behind them
 * (fake_drives.h). No OS, no vcan: every run is deterministic.
 *
 * What is checked: the whole sequence boot -> enabled -> approach -> path -> stop; the node named
 * when it is missing at boot or its configuration fails; the fault reset before the first
 * enable; every supervised fault latching the quick stop of every drive in the cycle where it is
 * seen; MDI: in position, settle timeout, abort on fault, not ready.
 */
#include <stdio.h>
#include <string.h>

#include "firmware/app.h"
#include "firmware/kinematics.h"
#include "firmware/motion.h"
#include "firmware/servo.h"
#include "firmware/trajectory.h"
#include "hal/hal.h"
#include "tests/firmware/fake_drives.h"
#include "tests/og_test.h"

enum inject {
    INJ_NONE = 0,
    INJ_HEARTBEAT,
    INJ_EMCY,
    INJ_STATUSWORD,
    INJ_TPDO,
    INJ_STUCK,
    INJ_OVERRUN,
    INJ_BUS,
    INJ_STOP,
    INJ_KILLED,     /* every drive silent from now on (og-plant killed) */
    INJ_STALLED,    /* every drive silent for 8 periods, then back (og-plant stalled) */
    INJ_JUMP,       /* a forged +10 mm position in one drive's TPDO1 */
    INJ_SELF_FAULT, /* the drive's own heartbeat consumer of the master tripped: EMCY 0x8130 */
    INJ_SYNC_LOST,  /* the SYNCs stop reaching the drives */
    INJ_BUS_IN_WAIT, /* bus-off seen by the HAL during the next cycle's TPDO wait */
};

/* One test's machine, controller, bus and records. */
typedef struct rig {
    og_machine m;
    og_app_params p;
    og_app a;
    fake_bus bus;
    og_traj path;
    og_plan plan;
    og_plan_entry plan_st[2];
    uint32_t now_us;
    /* injection: what, at which RUN cycle, on which drive */
    enum inject inj;
    uint32_t inj_run_cycle;
    uint32_t inj_cycle;             /* a.cycles when it was injected */
    uint32_t stall_until_cycle;
    int inj_axis;
    bool injected;
    uint32_t late_us;   /* the next wake-up comes this late */
    bool bus_off;
    bool bus_off_armed;   /* INJ_BUS_IN_WAIT: bus-off at the first receive after the next SYNC */
    bool bus_off_at_recv;
    bool stop;
    /* records */
    uint32_t phases_seen;          /* bit per og_app_phase */
    uint32_t fault_cycle;          /* the cycle in which the fault latched (0: none) */
    bool qs_sent[3];               /* controlword with quick stop sent in that cycle */
    bool cw_this_cycle[3];
    uint16_t cw_value[3];
    int16_t torque_this_cycle[3];  /* RPDO1 sent in this cycle */
    int max_torque_after_fault;    /* largest |RPDO1| from the fault's cycle on (permille) */
    uint32_t rpdo1_after_fault;    /* how many of them */
    og_real max_fe_run_m;          /* largest |q_d - q| in RUN before any fault */
    /* MDI: scripted requests, each sent once the controller is in its phase for its cycles
     * and every earlier request was answered; the replies */
    struct mdi_step {
        enum og_app_phase phase;
        uint32_t after; /* cycles in the phase (HALTED: ms) */
        const char *line;
    } script[4];
    int n_script, next_step;
    int stop_after_replies;        /* a stop request once this many replies came (0: never) */
    int heal_after_replies;        /* the injected heartbeat loss ends after this many (0: never) */
    uint32_t t_reset_us, t_reset_ok_us;
    char reply[6][OG_MDI_REPLY_MAX];
    int n_reply;
    og_real fe_at_ok_m;            /* following error when "ok" came */
    uint32_t ok_cycle;
    int32_t dither_after_mdi;      /* position dither switched on once the request is sent */
    /* lockstep (hal.h lockstep_wait_us, 0: real time) and host stalls: every stall_every-th
     * wake-up comes stall_us late */
    uint32_t lockstep_wait_us;
    uint32_t stall_every, stall_us, wakeups;
    uint32_t wall_in_waits_us;     /* wall time spent in receive waits that ran to their end */
} rig;

/* ---- the fake HAL ----------------------------------------------------------------------------- */

static uint32_t f_now_us(void *ctx)
{
    return ((rig *)ctx)->now_us;
}

static void advance(rig *r, uint32_t t_us)
{
    if ((int32_t)(t_us - r->now_us) > 0) {
        r->now_us = t_us;
    }
    fake_bus_advance(&r->bus, r->now_us);
}

static int f_wait_until_us(void *ctx, uint32_t t_us)
{
    rig *r = ctx;
    uint32_t stall = 0;
    if (r->stall_every != 0 && ++r->wakeups % r->stall_every == 0) {
        stall = r->stall_us;
    }
    advance(r, t_us + r->late_us + stall);
    r->late_us = 0;
    return 0;
}

static int f_can_send(void *ctx, const og_co_frame *f)
{
    rig *r = ctx;
    for (int i = 0; i < 3; i++) {
        if (f->id == 0x300u + (uint32_t)(i + 1) && f->len == 2) {
            r->cw_this_cycle[i] = true;
            r->cw_value[i] = (uint16_t)(f->data[0] | (f->data[1] << 8));
        }
        if (f->id == 0x200u + (uint32_t)(i + 1) && f->len == 2) {
            r->torque_this_cycle[i] = (int16_t)(f->data[0] | (f->data[1] << 8));
        }
    }
    if (f->id == 0x080u && r->bus_off_armed) {
        r->bus_off_armed = false;
        r->bus_off_at_recv = true;
    }
    r->bus.now_us = r->now_us;
    fake_bus_send(&r->bus, f);
    return 0;
}

static int f_can_recv(void *ctx, og_co_frame *f, uint32_t timeout_us)
{
    rig *r = ctx;
    if (r->bus_off_at_recv) {
        r->bus_off_at_recv = false;
        r->bus_off = true; /* the error frame taken in the TPDO wait */
    }
    if (fake_bus_recv(&r->bus, f)) {
        return 1;
    }
    advance(r, r->now_us + timeout_us);
    r->wall_in_waits_us += timeout_us; /* a wait to its end (what came then is not waited for) */
    return fake_bus_recv(&r->bus, f);
}

static bool f_bus_fault(void *ctx, int *state)
{
    *state = 3;
    return ((rig *)ctx)->bus_off;
}

static bool f_stop(void *ctx, int *value)
{
    *value = 15;
    return ((rig *)ctx)->stop;
}

static int f_mdi_poll(void *ctx, int *client, char *line, size_t n, bool *overlong)
{
    rig *r = ctx;
    if (r->next_step >= r->n_script || r->n_reply < r->next_step) {
        return 0;
    }
    const struct mdi_step *st = &r->script[r->next_step];
    /* after: cycles in the phase; in HALTED, which runs no cycle, milliseconds. */
    const uint32_t in_phase = r->a.phase == OG_APP_HALTED ? (r->now_us - r->a.t_phase_us) / 1000u
                                                          : r->a.phase_cycles;
    if (r->a.phase != st->phase || in_phase < st->after ||
        (st->phase == OG_APP_ENABLE && !r->a.have_hold)) {
        return 0;
    }
    r->next_step++;
    snprintf(line, n, "%s", st->line);
    if (strcmp(st->line, "reset") == 0) {
        r->t_reset_us = r->now_us;
    }
    *client = 7;
    *overlong = false;
    if (r->dither_after_mdi) {
        for (int i = 0; i < 3; i++) {
            r->bus.d[i].dither_inc = r->dither_after_mdi;
        }
    }
    return 1;
}

static void f_mdi_reply(void *ctx, int client, const char *text)
{
    rig *r = ctx;
    assert_int_equal(client, 7);
    if (r->n_reply < 6) {
        snprintf(r->reply[r->n_reply++], OG_MDI_REPLY_MAX, "%s", text);
    }
    if (r->n_reply == r->stop_after_replies) {
        r->stop = true;
    }
    if (r->n_reply == r->heal_after_replies) {
        r->bus.d[r->inj_axis].no_heartbeat = false;
    }
    if (strcmp(text, "ok") == 0 && r->t_reset_us != 0 && r->t_reset_ok_us == 0) {
        r->t_reset_ok_us = r->now_us;
    }
    if (strcmp(text, "ok") == 0) {
        og_real fe = 0;
        og_traj_sample d;
        og_servo_command cmd;
        og_app_view(&r->a, &d, &cmd, NULL);
        for (int i = 0; i < 3; i++) {
            og_real e = d.q_m[i] - cmd.q_m[i];
            fe = e < 0 ? (e > -fe ? fe : -e) : (e > fe ? e : fe);
        }
        r->fe_at_ok_m = fe;
        r->ok_cycle = r->a.cycles;
    }
}

static void f_mdi_status(void *ctx, int client, const og_app *a)
{
    (void)a;
    f_mdi_reply(ctx, client, "status");
}

/* Injections before the cycle, records after it. */
static void f_hook(void *ctx, const og_app *a, enum og_hal_hook when)
{
    rig *r = ctx;
    if (when == OG_HAL_CYCLE_BEGIN) {
        if (r->stall_until_cycle != 0 && a->cycles >= r->stall_until_cycle) {
            for (int i = 0; i < 3; i++) {
                r->bus.d[i].off = false;
            }
            r->stall_until_cycle = 0;
        }
        memset(r->cw_this_cycle, 0, sizeof(r->cw_this_cycle));
        memset(r->torque_this_cycle, 0, sizeof(r->torque_this_cycle));
        if (r->inj != INJ_NONE && !r->injected && a->phase == OG_APP_RUN &&
            a->phase_cycles == r->inj_run_cycle) {
            r->injected = true;
            r->inj_cycle = a->cycles + 1; /* this cycle's number once it has run */
            fake_drive *d = &r->bus.d[r->inj_axis];
            switch (r->inj) {
            case INJ_HEARTBEAT:
                d->no_heartbeat = true;
                break;
            case INJ_EMCY:
                fake_bus_fault(&r->bus, r->inj_axis, 0x2310);
                break;
            case INJ_STATUSWORD:
                fake_bus_set_state(&r->bus, r->inj_axis, OG_CIA402_SWITCH_ON_DISABLED);
                break;
            case INJ_TPDO:
                d->no_tpdo1 = true;
                break;
            case INJ_STUCK:
                d->stuck = true;
                break;
            case INJ_OVERRUN:
                r->late_us = 5 * r->p.co.sync_period_us;
                break;
            case INJ_BUS:
                r->bus_off = true;
                break;
            case INJ_BUS_IN_WAIT:
                r->bus_off_armed = true;
                r->inj_cycle = a->cycles + 2; /* the next cycle, whose TPDO wait takes it */
                break;
            case INJ_STOP:
                r->stop = true;
                break;
            case INJ_KILLED:
                for (int i = 0; i < 3; i++) {
                    r->bus.d[i].off = true;
                }
                break;
            case INJ_STALLED:
                for (int i = 0; i < 3; i++) {
                    r->bus.d[i].off = true;
                }
                r->stall_until_cycle = a->cycles + 8;
                break;
            case INJ_JUMP:
                d->jump_inc_once = 9600; /* 10 mm at 960 inc/mm */
                break;
            case INJ_SELF_FAULT:
                fake_bus_fault(&r->bus, r->inj_axis, 0x8130);
                break;
            case INJ_SYNC_LOST:
                r->bus.sync_lost = true;
                break;
            default:
                break;
            }
        }
        return;
    }
    r->phases_seen |= 1u << a->cycle_phase;
    if (a->cycle_phase == OG_APP_RUN && !a->ss.faulted) {
        og_traj_sample d;
        og_servo_command cmd;
        og_app_view(a, &d, &cmd, NULL);
        for (int i = 0; i < 3; i++) {
            og_real e = d.q_m[i] - cmd.q_m[i];
            e = e < 0 ? -e : e;
            r->max_fe_run_m = e > r->max_fe_run_m ? e : r->max_fe_run_m;
        }
    }
    if (a->ss.faulted && r->fault_cycle == 0) {
        r->fault_cycle = a->cycles;
        for (int i = 0; i < 3; i++) {
            r->qs_sent[i] = r->cw_this_cycle[i] && (r->cw_value[i] & 0x86u) == 0x02u;
        }
    }
    if (a->ss.faulted) {
        for (int i = 0; i < 3; i++) {
            const int t = r->torque_this_cycle[i] < 0 ? -r->torque_this_cycle[i]
                                                      : r->torque_this_cycle[i];
            r->max_torque_after_fault = t > r->max_torque_after_fault ? t : r->max_torque_after_fault;
        }
        r->rpdo1_after_fault++;
    }
}

/* ---- set-up and run ----------------------------------------------------------------------------- */

static void rig_init(rig *r, bool with_path)
{
    memset(r, 0, sizeof(*r));
    og_machine_defaults(&r->m);
    og_app_params_defaults(&r->m, 50, (og_real)0.05, &r->p);
    r->p.co.hb_consumer_ms = 300;
    /* Start away from the path so that the approach moves. */
    const og_real p0[3] = {(og_real)0.02, (og_real)-0.015, (og_real)0.01};
    og_real q0[3];
    assert_int_equal(og_kin_mgi(&r->m, p0, q0), OG_OK);
    fake_bus_init(&r->bus, &r->m, q0);
    if (with_path) {
        og_thesis_circle c;
        og_thesis_circle_defaults(&c);
        assert_int_equal(og_traj_thesis_circle(&r->m, &c, &r->path, NULL), OG_OK);
        assert_int_equal(og_mot_plan_single(&r->m, &r->path, &r->plan, r->plan_st, 2), OG_OK);
        r->p.plan = &r->plan;
        r->p.path_mode = true;
        r->p.duration_cycles = 2000; /* 2 s: the 1.5 s path, then held */
    }
    r->now_us = 1000000u;
    r->bus.now_us = r->now_us;
}

static int rig_run(rig *r)
{
    const og_hal h = {
        .ctx = r,
        .now_us = f_now_us,
        .wait_until_us = f_wait_until_us,
        .can_send = f_can_send,
        .can_recv = f_can_recv,
        .can_bus_fault = f_bus_fault,
        .stop_requested = f_stop,
        .mdi_poll = r->p.mdi ? f_mdi_poll : NULL,
        .mdi_request = og_app_mdi,
        .mdi_reply = f_mdi_reply,
        .mdi_status = f_mdi_status,
        .cycle_hook = f_hook,
        .tpdo_wait_us = 850,
        .lockstep_wait_us = r->lockstep_wait_us,
    };
    return og_port_run(&h, &r->m, &r->p, &r->a, NULL);
}

static bool drives_disabled(const rig *r)
{
    for (int i = 0; i < 3; i++) {
        const int ds = r->bus.d[i].ds;
        if (ds == OG_CIA402_OPERATION_ENABLED || ds == OG_CIA402_QUICK_STOP_ACTIVE) {
            return false;
        }
    }
    return true;
}

/* ---- the sequence -------------------------------------------------------------------------------- */

static void test_app_runs_boot_enable_approach_path_stop(void **state)
{
    (void)state;
    static rig r;
    rig_init(&r, true);
    assert_int_equal(rig_run(&r), 0);
    assert_true(og_app_done(&r.a));
    assert_string_equal(r.a.error, "");
    assert_false(r.a.ss.faulted);
    const uint32_t want = (1u << OG_APP_ENABLE) | (1u << OG_APP_APPROACH) | (1u << OG_APP_HOLD) |
                          (1u << OG_APP_RUN) | (1u << OG_APP_STOP);
    assert_int_equal(r.phases_seen, want);
    assert_int_equal(r.a.run_cycles, 2000);
    /* Plant = the controller's model (Euler, 4 substeps, 1 ms), after an approach and a 0.5 s
     * hold: the path is tracked within 40 um (measured 22.7 um double, 22.5 um float; og-sim from the
     * idealised start: 11 um; the difference is the integrator's stiction after the hold and
     * the feedforward's timing, issue 13). */
    assert_true(r.max_fe_run_m < (og_real)40e-6);
    assert_true(r.max_fe_run_m > 0);
    /* It ended where the path ends, every drive disabled, the drives told to go pre-op. */
    og_traj_sample end;
    og_traj_sample_at(&r.m, &r.path, r.path.t_f_s, &end);
    for (int i = 0; i < 3; i++) {
        assert_near(r.bus.q_m[i], end.q_m[i], 50e-6);
        assert_int_equal(r.bus.d[i].nmt, 0x7F);
        assert_true(r.bus.d[i].sdo_writes > 10);
        assert_int_equal(r.bus.d[i].period_us, 1000);
        assert_int_equal(r.bus.d[i].mode, 10);
    }
    assert_true(drives_disabled(&r));
    assert_int_equal(r.bus.preop_cmds, 3);
    assert_int_equal(r.a.skipped_syncs, 0);
    assert_int_equal(r.bus.dropped, 0);
}

static void test_app_names_the_node_missing_at_boot(void **state)
{
    (void)state;
    static rig r;
    rig_init(&r, true);
    r.bus.d[1].off = true;
    assert_int_equal(rig_run(&r), 1);
    assert_non_null(strstr(r.a.error, "no boot-up from drive node 2 (y)"));
    assert_null(strstr(r.a.error, "node 1"));
    assert_int_equal(r.bus.syncs, 0);
    assert_int_equal(r.a.cycles, 0);
    /* The boot-up wait is the 5 s timeout, counted on the clock passed in. */
    assert_true(r.now_us - 1000000u >= 5000000u && r.now_us - 1000000u < 5100000u);
}

static void test_app_names_the_node_whose_configuration_fails(void **state)
{
    (void)state;
    static rig r;
    rig_init(&r, true);
    r.bus.d[2].sdo_abort_index = 0x6060;
    assert_int_equal(rig_run(&r), 1);
    assert_non_null(strstr(r.a.error, "drive node 3 (z): configuration"));
    assert_non_null(strstr(r.a.error, "6060"));
    assert_int_equal(r.a.cycles, 0);
    for (int i = 0; i < 3; i++) {
        assert_int_not_equal(r.bus.d[i].ds, OG_CIA402_OPERATION_ENABLED);
    }
}

static void test_app_resets_a_drive_left_in_fault_before_enabling(void **state)
{
    (void)state;
    static rig r;
    rig_init(&r, true);
    r.bus.d[0].start_in_fault = true;
    assert_int_equal(rig_run(&r), 0);
    assert_false(r.a.ss.faulted);
    assert_int_equal(r.a.run_cycles, 2000);
}

/* ---- supervised faults ------------------------------------------------------------------------ */

/* Inject at RUN cycle 300 (mid-path) on axis; the fault is fault, latched with the quick stop of
 * every drive still enabled in the very cycle, then the run ends with every drive disabled. */
static void expect_fault_within(enum inject inj, int axis, enum og_servo_fault fault, int exit_code,
                                uint32_t max_periods)
{
    static rig r;
    rig_init(&r, true);
    r.inj = inj;
    r.inj_run_cycle = 300;
    r.inj_axis = axis;
    assert_int_equal(rig_run(&r), exit_code);
    assert_true(r.injected);
    assert_true(r.a.ss.faulted);
    if (r.a.ss.fault != fault) {
        fail_msg("fault %s, expected %s", og_servo_fault_name(r.a.ss.fault),
                 og_servo_fault_name(fault));
    }
    assert_true(r.fault_cycle > 0);
    /* Latency: from the cycle the fault was injected to the cycle whose frames carry the quick
     * stop (the fault's cycle: asserted below). */
    const uint32_t latency = r.fault_cycle - r.inj_cycle;
    if (latency > max_periods) {
        fail_msg("quick stop %u periods after the injection (at most %u)", (unsigned)latency,
                 (unsigned)max_periods);
    }
    print_message("%-32s latency %u periods, max |RPDO1| after it %d permille\n",
                  og_servo_fault_name(fault), (unsigned)latency, r.max_torque_after_fault);
    for (int i = 0; i < 3; i++) {
        if (inj == INJ_EMCY || inj == INJ_STATUSWORD || inj == INJ_SELF_FAULT ? i != axis : true) {
            if (!r.qs_sent[i]) {
                fail_msg("drive %d: no quick stop in the fault's cycle %u (controlword 0x%04x)",
                         i + 1, (unsigned)r.fault_cycle, r.cw_value[i]);
            }
        }
    }
    if (inj != INJ_KILLED) { /* dead drives hear nothing: their own watchdog stops them */
        assert_true(drives_disabled(&r));
        assert_int_equal(r.bus.preop_cmds, 3);
    }
    /* Every torque command from the fault's cycle on is the safe stop, within its bound. */
    assert_true(r.rpdo1_after_fault >= 2 * r.p.stop_cycles);
    if (r.max_torque_after_fault > 400) {
        fail_msg("torque %d permille after the fault (bound 400)", r.max_torque_after_fault);
    }
    if (exit_code != 0) {
        assert_non_null(strstr(r.a.error, og_servo_fault_name(fault)));
    }
}

/* Faults carried by a frame or an input of the next cycle (injected after this cycle's
 * feedback): the first cycle that can see them is the next one, and it sends the quick stop. */
static void expect_fault(enum inject inj, int axis, enum og_servo_fault fault, int exit_code)
{
    expect_fault_within(inj, axis, fault, exit_code, 1);
}

static void test_app_heartbeat_lost_stops_every_drive_in_its_cycle(void **state)
{
    (void)state;
    /* Seen once the 300 ms consumer time has passed since the last heartbeat (100 ms period). */
    expect_fault_within(INJ_HEARTBEAT, 1, OG_SERVO_HEARTBEAT_LOST, 1, 300 + 3);
}

static void test_app_emcy_stops_every_drive_in_its_cycle(void **state)
{
    (void)state;
    expect_fault(INJ_EMCY, 2, OG_SERVO_EMCY, 1);
}

static void test_app_drive_leaving_operation_enabled_stops_the_others_in_its_cycle(void **state)
{
    (void)state;
    expect_fault(INJ_STATUSWORD, 0, OG_SERVO_STATUSWORD, 1);
}

static void test_app_missing_tpdo_stops_every_drive_in_its_cycle(void **state)
{
    (void)state;
    expect_fault_within(INJ_TPDO, 0, OG_SERVO_TPDO_MISSING, 1, 3); /* tpdo_missing_max = 3 */
}

static void test_app_following_error_stops_every_drive_in_its_cycle(void **state)
{
    (void)state;
    expect_fault_within(INJ_STUCK, 1, OG_SERVO_FOLLOWING_ERROR, 1, 50); /* 1 mm to build up */
}

static void test_app_overrun_stops_every_drive_in_its_cycle(void **state)
{
    (void)state;
    expect_fault(INJ_OVERRUN, 0, OG_SERVO_OVERRUN, 1);
}

static void test_app_bus_off_stops_every_drive_in_its_cycle(void **state)
{
    (void)state;
    expect_fault(INJ_BUS, 0, OG_SERVO_BUS, 1);
}

/* A bus error frame taken while the cycle waits for its TPDOs (after its SYNC) stops the drives
 * in that very cycle (HIL: 0 or 1 SYNC after the frame), not in the next. */
static void test_app_bus_off_taken_in_the_tpdo_wait_stops_every_drive_in_that_cycle(void **state)
{
    (void)state;
    expect_fault_within(INJ_BUS_IN_WAIT, 0, OG_SERVO_BUS, 1, 0);
}

/* The controller starts with every servo period and feedforward lead the config accepts
 * ([servo] period_us 100..100 000, feedforward_lead_periods 0..10: up to a 1 s lead), in every
 * build (the fixed build's integer clock takes them all). */
static void test_app_starts_with_the_longest_period_and_lead_the_config_allows(void **state)
{
    (void)state;
    static const og_real periods_s[] = {OG_R(100e-6), OG_R(1e-3), OG_R(0.1)};
    static const og_real leads[] = {0, OG_R(1.5), OG_R(10.0)};
    static og_app a;
    static og_co_tx tx;
    for (size_t i = 0; i < sizeof periods_s / sizeof periods_s[0]; i++) {
        for (size_t j = 0; j < sizeof leads / sizeof leads[0]; j++) {
            og_machine m;
            og_app_params p;
            og_machine_defaults(&m);
            m.servo_period_s = periods_s[i];
            og_app_params_defaults(&m, 50, (og_real)0.05, &p);
            p.servo.feedforward_lead_periods = leads[j];
            og_co_tx_clear(&tx);
            assert_int_equal(og_app_start(&m, &p, &a, 0, &tx), OG_OK);
        }
    }
}

/* A refused start says what it refused (og-firmware prints og_app_refusal_name): the CANopen
 * configuration, a period not positive, no TPDO1; in the fixed build an in-position tolerance
 * outside its format. */
static void test_app_start_refusals_name_what_they_refuse(void **state)
{
    (void)state;
    static og_app a;
    static og_co_tx tx;
    og_machine m;
    og_app_params p;
    og_machine_defaults(&m);
    og_app_params_defaults(&m, 50, (og_real)0.05, &p);

    og_app_params bad = p;
    bad.co.n_nodes = 0;
    assert_int_equal(og_app_start(&m, &bad, &a, 0, &tx), OG_EINVAL);
    assert_int_equal(a.refused, OG_APP_REFUSED_CANOPEN);
    assert_non_null(strstr(og_app_refusal_name(a.refused), "CANopen configuration is not valid"));

    og_machine m0 = m;
    m0.servo_period_s = -OG_R(0.001);
    assert_int_equal(og_app_start(&m0, &p, &a, 0, &tx), OG_EINVAL);
    assert_int_equal(a.refused, OG_APP_REFUSED_PERIOD);
    assert_string_equal(og_app_refusal_name(a.refused), "the servo period is not positive");

    bad = p;
    for (int k = 0; k < bad.co.n_pdos; k++) {
        if (bad.co.pdo[k] == &og_co_tpdo1_pos_vel) {
            bad.co.pdo[k] = bad.co.pdo[bad.co.n_pdos - 1];
            bad.co.n_pdos--;
            break;
        }
    }
    assert_int_equal(og_app_start(&m, &bad, &a, 0, &tx), OG_EINVAL);
    assert_int_equal(a.refused, OG_APP_REFUSED_TPDO1);
    assert_non_null(strstr(og_app_refusal_name(a.refused), "no TPDO1"));
#ifdef OG_REAL_FIXED
    bad = p;
    bad.in_position_m = OG_R(5.0);
    assert_int_equal(og_app_start(&m, &bad, &a, 0, &tx), OG_EINVAL);
    assert_int_equal(a.refused, OG_APP_REFUSED_FX_IN_POSITION);
    assert_non_null(strstr(og_app_refusal_name(a.refused), "in-position tolerances"));
#endif
    og_co_tx_clear(&tx);
    assert_int_equal(og_app_start(&m, &p, &a, 0, &tx), OG_OK);
    assert_int_equal(a.refused, OG_APP_REFUSED_NONE);
}

static void test_app_plant_killed_stops_every_drive_within_3_periods(void **state)
{
    (void)state;
    expect_fault_within(INJ_KILLED, 0, OG_SERVO_TPDO_MISSING, 1, 3);
}

static void test_app_plant_stalled_stops_every_drive_within_3_periods(void **state)
{
    (void)state;
    expect_fault_within(INJ_STALLED, 0, OG_SERVO_TPDO_MISSING, 1, 3);
}

static void test_app_forged_position_jump_stops_every_drive_in_the_next_cycle(void **state)
{
    (void)state;
    expect_fault(INJ_JUMP, 2, OG_SERVO_FOLLOWING_ERROR, 1);
}

static void test_app_drive_faulting_itself_stops_the_others_in_the_next_cycle(void **state)
{
    (void)state;
    expect_fault(INJ_SELF_FAULT, 1, OG_SERVO_EMCY, 1);
}

static void test_app_sync_lost_stops_every_drive_within_3_periods(void **state)
{
    (void)state;
    expect_fault_within(INJ_SYNC_LOST, 0, OG_SERVO_TPDO_MISSING, 1, 3);
}

static void test_app_stop_request_stops_every_drive_and_exits_zero(void **state)
{
    (void)state;
    expect_fault(INJ_STOP, 0, OG_SERVO_STOP_REQUEST, 0);
}

/* ---- lockstep (the bus clock) --------------------------------------------------------------------- */

/* Host stalls of 7 periods every 50th wake-up: in real time they are overruns; in lockstep the
 * controller's time advances one period per SYNC whatever the wall clock, so the run is the one
 * without stalls, period for period: same cycles, no skipped SYNC, the same tracking error (bit
 * for bit: the drives advance per SYNC, the frames are stamped with the cycle's time). */
static void test_app_lockstep_host_stalls_change_nothing_of_the_run(void **state)
{
    (void)state;
    static rig calm, stalled, realtime;
    rig_init(&calm, true);
    calm.lockstep_wait_us = 1000000;
    assert_int_equal(rig_run(&calm), 0);
    rig_init(&stalled, true);
    stalled.lockstep_wait_us = 1000000;
    stalled.stall_every = 50;
    stalled.stall_us = 7000;
    assert_int_equal(rig_run(&stalled), 0);
    assert_false(stalled.a.ss.faulted);
    assert_int_equal(stalled.a.skipped_syncs, 0);
    assert_int_equal(stalled.a.cycles, calm.a.cycles);
    assert_int_equal(stalled.a.run_cycles, calm.a.run_cycles);
    assert_true(stalled.max_fe_run_m == calm.max_fe_run_m);
    for (int i = 0; i < 3; i++) {
        assert_true(stalled.bus.q_m[i] == calm.bus.q_m[i]);
    }
    /* The wall clock went on: the controller's time lags it by the stalls (each 7 periods late
     * where one was due: 6 ms). */
    assert_true(stalled.now_us - calm.now_us >= (stalled.wakeups / 50 - 1) * 6000u);
    /* The same stalls in real time are overruns (3 periods or more skipped). */
    rig_init(&realtime, true);
    realtime.stall_every = 50;
    realtime.stall_us = 7000;
    assert_int_equal(rig_run(&realtime), 1);
    assert_int_equal(realtime.a.ss.fault, OG_SERVO_OVERRUN);
}

/* A drive whose TPDO1 stops: each lockstep cycle waits the wall-clock bound for it, then runs
 * without it; tpdo_missing_max (3) such cycles latch the fault and name the drive. */
static void test_app_lockstep_finds_a_dead_drive_within_3_cycles_of_wall_waits(void **state)
{
    (void)state;
    static rig r;
    rig_init(&r, true);
    r.lockstep_wait_us = 200000;
    r.inj = INJ_TPDO;
    r.inj_run_cycle = 300;
    r.inj_axis = 1;
    assert_int_equal(rig_run(&r), 1);
    assert_int_equal(r.a.ss.fault, OG_SERVO_TPDO_MISSING);
    assert_true(r.fault_cycle - r.inj_cycle <= 3);
    if (strstr(r.a.error, "node 2") == NULL) {
        fail_msg("the error does not name node 2: %s", r.a.error);
    }
    /* 3 cycles of the missing feedback, each waiting the 200 ms bound; the stop that follows
     * waits too (the drive stays silent): at least 3 waits, and no SYNC skipped meanwhile. */
    if (r.wall_in_waits_us < 3u * 200000u) {
        fail_msg("%u us waited for the missing TPDO1 (at least 3 x 200 ms)",
                 (unsigned)r.wall_in_waits_us);
    }
    assert_int_equal(r.a.skipped_syncs, 0);
}

/* ---- MDI ---------------------------------------------------------------------------------------- */

static void mdi_rig(rig *r, const char *line)
{
    rig_init(r, false);
    r->p.mdi = true;
    r->p.duration_cycles = 3000;
    r->script[0] = (struct mdi_step){OG_APP_RUN, 10, line};
    r->n_script = 1;
}

static void test_app_mdi_move_answers_ok_once_in_position(void **state)
{
    (void)state;
    static rig r;
    mdi_rig(&r, "G91 G1 X10 F3000");
    assert_int_equal(rig_run(&r), 0);
    assert_int_equal(r.n_reply, 1);
    assert_string_equal(r.reply[0], "ok");
    assert_true(r.fe_at_ok_m <= r.p.in_position_m);
    assert_true(r.ok_cycle > 200); /* 10 mm at 50 mm/s take 0.2 s at least */
}

static void test_app_mdi_move_that_does_not_settle_times_out(void **state)
{
    (void)state;
    static rig r;
    mdi_rig(&r, "G91 G1 Y5 F3000");
    r.dither_after_mdi = 30; /* +-31 um of reported position: never within 10 um */
    r.p.duration_cycles = 4000;
    assert_int_equal(rig_run(&r), 0);
    assert_int_equal(r.n_reply, 1);
    assert_non_null(strstr(r.reply[0], "error: not in position 2 s after the move"));
    assert_false(r.a.ss.faulted);
}

static void test_app_mdi_move_is_answered_with_the_fault(void **state)
{
    (void)state;
    static rig r;
    mdi_rig(&r, "G91 G1 X20 F1200");
    r.inj = INJ_EMCY;
    r.inj_run_cycle = 200;
    r.inj_axis = 0;
    assert_int_equal(rig_run(&r), 1);
    assert_int_equal(r.n_reply, 1);
    assert_string_equal(r.reply[0], "error: fault: drive emergency 0x2310 (axis x, node 1)");
}

static void test_app_stop_during_an_mdi_move_answers_it_and_stops_every_drive(void **state)
{
    (void)state;
    static rig r;
    mdi_rig(&r, "G91 G1 X20 F1200");
    r.inj = INJ_STOP;
    r.inj_run_cycle = 200;
    assert_int_equal(rig_run(&r), 0);
    assert_int_equal(r.n_reply, 1);
    assert_string_equal(r.reply[0], "error: fault: stop requested");
    assert_true(r.fault_cycle - r.inj_cycle <= 1);
    for (int i = 0; i < 3; i++) {
        assert_true(r.qs_sent[i]);
    }
    assert_true(r.max_torque_after_fault <= 400);
    assert_true(drives_disabled(&r));
}

static void test_app_mdi_before_the_machine_is_enabled_is_refused(void **state)
{
    (void)state;
    static rig r;
    mdi_rig(&r, "G91 G1 X1");
    r.script[0].phase = OG_APP_ENABLE;
    assert_int_equal(rig_run(&r), 0);
    assert_int_equal(r.n_reply, 1);
    assert_string_equal(r.reply[0], "error: not ready: the machine is enabling");
}

/* ---- reset after a fault ------------------------------------------------------------------------- */

/* An MDI session that halts on faults, with a fault injected at RUN cycle 100 on axis. */
static void reset_rig(rig *r, enum inject inj, int axis)
{
    rig_init(r, false);
    r->p.mdi = true;
    r->p.halt_on_fault = true;
    r->inj = inj;
    r->inj_run_cycle = 100;
    r->inj_axis = axis;
}

static void test_app_reset_after_a_fault_re_enables_and_holds_where_the_machine_stands(void **state)
{
    (void)state;
    static rig r;
    reset_rig(&r, INJ_EMCY, 0);
    r.script[0] = (struct mdi_step){OG_APP_HALTED, 20, "G91 G1 X1"};
    r.script[1] = (struct mdi_step){OG_APP_HALTED, 20, "reset"};
    r.script[2] = (struct mdi_step){OG_APP_RUN, 50, "G91 G1 X2 F1200"};
    r.n_script = 3;
    r.stop_after_replies = 3;
    assert_int_equal(rig_run(&r), 0);
    assert_int_equal(r.n_reply, 3);
    assert_non_null(strstr(r.reply[0], "error: fault latched (fault: drive emergency 0x2310"));
    assert_non_null(strstr(r.reply[0], "send 'reset'"));
    assert_string_equal(r.reply[1], "ok");
    assert_string_equal(r.reply[2], "ok");
    assert_int_equal(r.a.resets, 1);
    /* Reset to enabled and held: boot, configuration, the drive's fault reset, 0.5 s held. */
    const uint32_t reset_us = r.t_reset_ok_us - r.t_reset_us;
    assert_true(reset_us > 500000u && reset_us < 1000000u);
    assert_string_equal(r.a.error, "");
    assert_int_equal(r.a.ss.fault, OG_SERVO_STOP_REQUEST); /* the end of the session */
    /* The move after the reset went from where the machine stood: 2 mm further on x (the
     * joint moves 1.998 mm for it there). */
    assert_near(r.bus.q_m[0] - r.a.hold_q_m[0], 2e-3, 1e-4);
    assert_true(drives_disabled(&r));
}

static void test_app_reset_is_refused_while_a_drive_has_no_heartbeat(void **state)
{
    (void)state;
    static rig r;
    reset_rig(&r, INJ_HEARTBEAT, 1);
    r.script[0] = (struct mdi_step){OG_APP_HALTED, 10, "reset"};
    r.script[1] = (struct mdi_step){OG_APP_HALTED, 300, "reset"};
    r.n_script = 2;
    r.heal_after_replies = 1; /* the heartbeat comes back once the first reset was refused */
    r.stop_after_replies = 2;
    assert_int_equal(rig_run(&r), 0);
    assert_int_equal(r.n_reply, 2);
    assert_string_equal(r.reply[0], "error: reset refused: drive node 2 (y): no heartbeat");
    assert_string_equal(r.reply[1], "ok");
}

static void test_app_reset_fails_with_its_reason_when_a_drive_stays_in_fault(void **state)
{
    (void)state;
    static rig r;
    reset_rig(&r, INJ_EMCY, 2);
    r.bus.d[2].fault_sticky = true;
    r.p.enable_timeout_cycles = 300;
    r.script[0] = (struct mdi_step){OG_APP_HALTED, 10, "reset"};
    r.n_script = 1;
    r.stop_after_replies = 1;
    assert_int_equal(rig_run(&r), 1);
    assert_int_equal(r.n_reply, 1);
    assert_non_null(strstr(r.reply[0], "error: reset failed: drives not in Operation enabled: "
                                       "node 3: fault"));
    assert_true(drives_disabled(&r));
}

static void test_app_reset_without_a_fault_is_refused(void **state)
{
    (void)state;
    static rig r;
    mdi_rig(&r, "reset");
    assert_int_equal(rig_run(&r), 0);
    assert_int_equal(r.n_reply, 1);
    assert_string_equal(r.reply[0], "error: nothing to reset: no fault latched");
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_app_runs_boot_enable_approach_path_stop),
        cmocka_unit_test(test_app_names_the_node_missing_at_boot),
        cmocka_unit_test(test_app_names_the_node_whose_configuration_fails),
        cmocka_unit_test(test_app_resets_a_drive_left_in_fault_before_enabling),
        cmocka_unit_test(test_app_heartbeat_lost_stops_every_drive_in_its_cycle),
        cmocka_unit_test(test_app_emcy_stops_every_drive_in_its_cycle),
        cmocka_unit_test(test_app_drive_leaving_operation_enabled_stops_the_others_in_its_cycle),
        cmocka_unit_test(test_app_missing_tpdo_stops_every_drive_in_its_cycle),
        cmocka_unit_test(test_app_following_error_stops_every_drive_in_its_cycle),
        cmocka_unit_test(test_app_overrun_stops_every_drive_in_its_cycle),
        cmocka_unit_test(test_app_bus_off_stops_every_drive_in_its_cycle),
        cmocka_unit_test(test_app_bus_off_taken_in_the_tpdo_wait_stops_every_drive_in_that_cycle),
        cmocka_unit_test(test_app_starts_with_the_longest_period_and_lead_the_config_allows),
        cmocka_unit_test(test_app_start_refusals_name_what_they_refuse),
        cmocka_unit_test(test_app_plant_killed_stops_every_drive_within_3_periods),
        cmocka_unit_test(test_app_plant_stalled_stops_every_drive_within_3_periods),
        cmocka_unit_test(test_app_forged_position_jump_stops_every_drive_in_the_next_cycle),
        cmocka_unit_test(test_app_drive_faulting_itself_stops_the_others_in_the_next_cycle),
        cmocka_unit_test(test_app_sync_lost_stops_every_drive_within_3_periods),
        cmocka_unit_test(test_app_stop_request_stops_every_drive_and_exits_zero),
        cmocka_unit_test(test_app_lockstep_host_stalls_change_nothing_of_the_run),
        cmocka_unit_test(test_app_lockstep_finds_a_dead_drive_within_3_cycles_of_wall_waits),
        cmocka_unit_test(test_app_mdi_move_answers_ok_once_in_position),
        cmocka_unit_test(test_app_mdi_move_that_does_not_settle_times_out),
        cmocka_unit_test(test_app_mdi_move_is_answered_with_the_fault),
        cmocka_unit_test(test_app_stop_during_an_mdi_move_answers_it_and_stops_every_drive),
        cmocka_unit_test(test_app_mdi_before_the_machine_is_enabled_is_refused),
        cmocka_unit_test(test_app_reset_after_a_fault_re_enables_and_holds_where_the_machine_stands),
        cmocka_unit_test(test_app_reset_is_refused_while_a_drive_has_no_heartbeat),
        cmocka_unit_test(test_app_reset_fails_with_its_reason_when_a_drive_stays_in_fault),
        cmocka_unit_test(test_app_reset_without_a_fault_is_refused),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
