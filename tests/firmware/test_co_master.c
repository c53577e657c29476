/* test_co_master.c - firmware/co_master.c: heartbeat and EMCY consumers, the drive script and
 * its run against a scripted fake server, the master's cycle, RPDOs, NMT, configuration checks. */
#include "og_test.h"

#include <stdbool.h>
#include <string.h>

#include "firmware/co_master.h"

#include "co_test.h"

/* ---- heartbeat and EMCY consumers ------------------------------------------------------------ */

static void test_heartbeat_loss_latches_exactly_at_the_consumer_time_and_not_before(void **state)
{
    (void)state;
    og_co_hb h;
    og_co_hb_init(&h);
    /* Not monitored before the first heartbeat. */
    assert_false(og_co_hb_check(&h, 300, 4000000000u));
    assert_int_equal(h.state, OG_CO_STATE_UNKNOWN);

    uint32_t t0 = 0xFFFF0000u; /* across the wrap of the microsecond clock */
    og_co_hb_rx(&h, OG_CO_STATE_PREOP, t0);
    assert_false(og_co_hb_check(&h, 300, t0 + 299999u));
    assert_true(og_co_hb_check(&h, 300, t0 + 300000u));
    /* Latched: a late heartbeat does not clear it. */
    og_co_hb_rx(&h, OG_CO_STATE_OPERATIONAL, t0 + 310000u);
    assert_true(og_co_hb_check(&h, 300, t0 + 310001u));
    og_co_hb_clear(&h);
    assert_false(og_co_hb_check(&h, 300, t0 + 310001u));
    /* Still silent after the clear: latches again from the last reception. */
    assert_true(og_co_hb_check(&h, 300, t0 + 610000u));
    /* Consumer time 0 disables. */
    og_co_hb_clear(&h);
    assert_false(og_co_hb_check(&h, 0, t0 + 900000000u));
    assert_int_equal(h.count, 2);
    assert_int_equal(h.state, OG_CO_STATE_OPERATIONAL);
}

static void test_emcy_with_a_code_latches_a_fault_and_code_0000_resets_it(void **state)
{
    (void)state;
    og_co_cfg c = defaults();
    og_co_master m;
    og_co_tx tx = {0};
    og_co_master_init(&c, &m, 0);
    og_co_frame f = MK(0x083, 8, 0x10, 0x23, 0x03, 0, 0, 0, 0, 0);
    assert_int_equal(og_co_rx(&c, &m, &f, 10, &tx), OG_OK);
    assert_true(m.node[2].emcy.fault);
    assert_int_equal(m.node[2].emcy.fault_emcy.code, 0x2310);
    assert_true(og_co_node_faulted(&m, 2));
    assert_false(og_co_node_faulted(&m, 0));
    /* A second EMCY keeps the first as the cause. */
    f = MK(0x083, 8, 0x10, 0x32, 0x05, 0, 0, 0, 0, 0);
    og_co_rx(&c, &m, &f, 20, &tx);
    assert_int_equal(m.node[2].emcy.fault_emcy.code, 0x2310);
    assert_int_equal(m.node[2].emcy.last.code, 0x3210);
    /* Clearing the node's latches does not clear the drive's error. */
    og_co_node_clear(&m, 2);
    assert_true(og_co_node_faulted(&m, 2));
    f = MK(0x083, 8, 0x00, 0x00, 0x00, 0, 0, 0, 0, 0);
    assert_int_equal(og_co_rx(&c, &m, &f, 30, &tx), OG_OK);
    assert_false(m.node[2].emcy.fault);
    assert_false(og_co_node_faulted(&m, 2));
    assert_int_equal(m.node[2].emcy.count, 3);
    /* Malformed EMCY of a configured node: reported, counted. */
    f = MK(0x083, 2, 0x10, 0x23);
    assert_int_equal(og_co_rx(&c, &m, &f, 40, &tx), OG_CO_ELEN);
    assert_int_equal(m.node[2].rx_bad, 1);
    assert_int_equal(tx.n, 0);
}

/* ---- configuration script against a fake server ---------------------------------------------- */

/* The drive side: answers expedited downloads, logs them, aborts or stays silent on request. */
typedef struct fake_server {
    uint8_t node;
    og_co_sdo_write log[64];
    size_t n;
    uint16_t fail_index;
    uint8_t fail_sub;
    uint32_t fail_code; /* 0: never abort */
    bool silent_on_fail; /* no answer at all instead of an abort */
} fake_server;

/* Answer request *q into *a; false when there is no answer. */
static bool fake_answer(fake_server *fs, const og_co_frame *q, og_co_frame *a)
{
    assert_int_equal(q->id, 0x600u + fs->node);
    assert_int_equal(q->len, 8);
    uint8_t cmd = q->data[0];
    assert_int_equal(cmd & 0xE3, 0x23); /* expedited download with the size indicated */
    uint8_t size = (uint8_t)(4 - ((cmd >> 2) & 3));
    uint16_t index = (uint16_t)(q->data[1] | (q->data[2] << 8));
    uint8_t sub = q->data[3];
    uint32_t value = 0;
    for (int i = 0; i < size; i++) {
        value |= (uint32_t)q->data[4 + i] << (8 * i);
    }
    for (int i = size; i < 4; i++) {
        assert_int_equal(q->data[4 + i], 0);
    }
    assert_true(fs->n < 64);
    fs->log[fs->n++] = (og_co_sdo_write){index, sub, size, value};
    memset(a, 0, sizeof(*a));
    a->id = 0x580u + fs->node;
    a->len = 8;
    a->data[1] = q->data[1];
    a->data[2] = q->data[2];
    a->data[3] = sub;
    if (fs->fail_code != 0 && index == fs->fail_index && sub == fs->fail_sub) {
        if (fs->silent_on_fail) {
            return false;
        }
        a->data[0] = 0x80;
        for (int i = 0; i < 4; i++) {
            a->data[4 + i] = (uint8_t)(fs->fail_code >> (8 * i));
        }
        return true;
    }
    a->data[0] = 0x60;
    return true;
}

/* Run the master's configuration of node index 0 against fs, 1 ms per round trip. */
static int run_script(const og_co_cfg *c, og_co_master *m, fake_server *fs, uint32_t *t)
{
    og_co_tx tx = {0};
    int first = og_co_configure(c, m, 0, *t, &tx);
    for (int step = 0; step < 1000 && m->node[0].script.status == OG_CO_SCRIPT_RUNNING; step++) {
        og_co_tx out = tx;
        og_co_tx_clear(&tx);
        for (int i = 0; i < out.n; i++) {
            og_co_frame a;
            if (out.frame[i].id == 0x600u + fs->node && fake_answer(fs, &out.frame[i], &a)) {
                int rc = og_co_rx(c, m, &a, *t + 500, &tx);
                if (first == OG_OK) {
                    first = rc;
                }
            }
        }
        *t += 1000;
        int rc = og_co_tick(c, m, *t, &tx);
        if (first == OG_OK) {
            first = rc;
        }
    }
    return first;
}

static const og_co_sdo_write design_script_node1[] = {
    {0x1017, 0, 2, 100},
    {0x1016, 1, 4, 0x007F012C},
    {0x1400, 1, 4, 0x80000201},
    {0x1600, 0, 1, 0},
    {0x1600, 1, 4, 0x60710010},
    {0x1600, 0, 1, 1},
    {0x1400, 2, 1, 1},
    {0x1400, 1, 4, 0x201},
    {0x1401, 1, 4, 0x80000301},
    {0x1601, 0, 1, 0},
    {0x1601, 1, 4, 0x60400010},
    {0x1601, 0, 1, 1},
    {0x1401, 2, 1, 255},
    {0x1401, 1, 4, 0x301},
    {0x1800, 1, 4, 0x80000181},
    {0x1A00, 0, 1, 0},
    {0x1A00, 1, 4, 0x60640020},
    {0x1A00, 2, 4, 0x606C0020},
    {0x1A00, 0, 1, 2},
    {0x1800, 2, 1, 1},
    {0x1800, 3, 2, 0},
    {0x1800, 1, 4, 0x181},
    {0x1801, 1, 4, 0x80000281},
    {0x1A01, 0, 1, 0},
    {0x1A01, 1, 4, 0x60410010},
    {0x1A01, 2, 4, 0x60610008},
    {0x1A01, 0, 1, 2},
    {0x1801, 2, 1, 255},
    {0x1801, 3, 2, 100},
    {0x1801, 1, 4, 0x281},
    {0x6007, 0, 2, 3},
    {0x6060, 0, 1, 10},
    {0x6072, 0, 2, 3000},
    {0x1006, 0, 4, 1000},
};
#define DESIGN_SCRIPT_LEN (sizeof(design_script_node1) / sizeof(design_script_node1[0]))

static void test_drive_script_is_the_design_sequence_of_34_writes(void **state)
{
    (void)state;
    og_co_cfg c = defaults();
    og_co_sdo_write w[OG_CO_SCRIPT_MAX];
    size_t n = 0;
    assert_int_equal(og_co_drive_script(&c, 1, w, OG_CO_SCRIPT_MAX, &n), OG_OK);
    expect_writes(w, n, design_script_node1, DESIGN_SCRIPT_LEN);
    n = 0;
    assert_int_equal(og_co_drive_script(&c, 1, w, 20, &n), OG_CO_ENOSPACE);
    assert_int_equal(n, 0);
    /* Signed values are written as their two's complement in the object's size. */
    c.abort_option = -1;
    c.op_mode = -2;
    assert_int_equal(og_co_drive_script(&c, 1, w, OG_CO_SCRIPT_MAX, &n), OG_OK);
    assert_int_equal(w[30].value, 0xFFFF);
    assert_int_equal(w[31].value, 0xFE);
}

static void test_configuration_script_runs_against_a_fake_server_to_the_end(void **state)
{
    (void)state;
    og_co_cfg c = defaults();
    og_co_master m;
    og_co_master_init(&c, &m, 0);
    fake_server fs = {.node = 1};
    uint32_t t = 0;
    assert_int_equal(run_script(&c, &m, &fs, &t), OG_OK);
    assert_int_equal(m.node[0].script.status, OG_CO_SCRIPT_DONE);
    assert_true(m.node[0].configured);
    expect_writes(fs.log, fs.n, design_script_node1, DESIGN_SCRIPT_LEN);
    char text[80];
    og_co_script_report(&m.node[0].script, text, sizeof(text));
    assert_string_equal(text, "done: 34 writes");
}

static void test_configuration_script_stops_at_the_first_abort_and_names_index_sub(void **state)
{
    (void)state;
    og_co_cfg c = defaults();
    og_co_master m;
    og_co_master_init(&c, &m, 0);
    fake_server fs = {.node = 1, .fail_index = 0x1A00, .fail_sub = 2, .fail_code = 0x06040041};
    uint32_t t = 0;
    assert_int_equal(run_script(&c, &m, &fs, &t), OG_CO_ESDO_ABORT);
    const og_co_script *r = &m.node[0].script;
    assert_int_equal(r->status, OG_CO_SCRIPT_FAILED);
    assert_int_equal(r->failed_index, 0x1A00);
    assert_int_equal(r->failed_sub, 2);
    assert_int_equal(r->abort_code, 0x06040041);
    assert_false(m.node[0].configured);
    /* Nothing sent after the failing write. */
    expect_writes(fs.log, fs.n, design_script_node1, 18);
    char text[96];
    og_co_script_report(r, text, sizeof(text));
    assert_string_equal(text, "failed at write 18/34 0x1A00:02: abort 0x06040041 object cannot be "
                              "mapped to the PDO");
    /* A short buffer truncates and stays terminated. */
    assert_int_equal(og_co_script_report(r, text, 10), 9);
    assert_string_equal(text, "failed at");
}

static void test_configuration_script_reports_a_silent_drive_as_a_timeout(void **state)
{
    (void)state;
    og_co_cfg c = defaults();
    og_co_master m;
    og_co_master_init(&c, &m, 0);
    fake_server fs = {.node = 1, .fail_index = 0x6060, .fail_sub = 0, .fail_code = 1,
                      .silent_on_fail = true};
    uint32_t t = 0;
    assert_int_equal(run_script(&c, &m, &fs, &t), OG_CO_ESDO_TIMEOUT);
    const og_co_script *r = &m.node[0].script;
    assert_int_equal(r->failed_index, 0x6060);
    char text[96];
    og_co_script_report(r, text, sizeof(text));
    assert_string_equal(text, "failed at write 32/34 0x6060:00: abort 0x05040000 SDO protocol "
                              "timed out");
}

/* ---- the master ------------------------------------------------------------------------------ */

static void test_master_sends_sync_and_its_heartbeat_on_their_grids(void **state)
{
    (void)state;
    og_co_cfg c = defaults();
    og_co_master m;
    og_co_tx tx = {0};
    og_co_master_init(&c, &m, 0);
    assert_int_equal(og_co_tick(&c, &m, 0, &tx), OG_OK);
    assert_int_equal(tx.n, 2);
    FRAME_EMPTY(&tx.frame[0], 0x080);
    FRAME_IS(&tx.frame[1], 0x77F, 1, 0x05);
    og_co_tx_clear(&tx);
    og_co_tick(&c, &m, 999, &tx);
    assert_int_equal(tx.n, 0);
    og_co_tick(&c, &m, 1000, &tx);
    assert_int_equal(tx.n, 1);
    FRAME_EMPTY(&tx.frame[0], 0x080);
    og_co_tx_clear(&tx);
    og_co_tick(&c, &m, 1999, &tx);
    og_co_tick(&c, &m, 2040, &tx); /* late by 40 us: one SYNC, grid kept */
    assert_int_equal(tx.n, 1);
    og_co_tx_clear(&tx);
    og_co_tick(&c, &m, 3000, &tx);
    assert_int_equal(tx.n, 1);
    og_co_tx_clear(&tx);
    og_co_tick(&c, &m, 5500, &tx); /* 4000 missed, 5000 sent late: one SYNC, one skipped */
    assert_int_equal(tx.n, 1);
    assert_int_equal(m.sync_skipped, 1);
    og_co_tx_clear(&tx);
    og_co_tick(&c, &m, 6000, &tx);
    assert_int_equal(tx.n, 1);
    assert_int_equal(m.sync_count, 6);
    og_co_tx_clear(&tx);
    for (uint32_t t = 7000; t <= 100000; t += 1000) {
        og_co_tick(&c, &m, t, &tx);
    }
    assert_int_equal(tx.n, 24); /* capacity: 94 SYNCs + 1 heartbeat did not fit */
    assert_true(tx.dropped > 0);
}

static void test_sync_counter_runs_from_1_to_its_overflow_value(void **state)
{
    (void)state;
    og_co_cfg c = defaults();
    c.sync_counter_max = 3;
    c.master_hb_ms = 0;
    c.drive_hb_consumer_ms = 0;
    assert_int_equal(og_co_cfg_validate(&c), OG_OK);
    og_co_master m;
    og_co_tx tx = {0};
    og_co_master_init(&c, &m, 0);
    for (uint32_t t = 0; t < 5000; t += 1000) {
        og_co_tick(&c, &m, t, &tx);
    }
    assert_int_equal(tx.n, 5);
    const uint8_t want[5] = {1, 2, 3, 1, 2};
    for (int i = 0; i < 5; i++) {
        FRAME_IS(&tx.frame[i], 0x080, 1, want[i]);
    }
}

static void test_master_stores_tpdo_objects_per_node_and_ignores_others(void **state)
{
    (void)state;
    og_co_cfg c = defaults();
    og_co_master m;
    og_co_tx tx = {0};
    og_co_master_init(&c, &m, 0);
    og_co_frame f = MK(0x182, 8, 0xC0, 0xA5, 0xF4, 0xFF, 0x00, 0x94, 0x11, 0x00);
    assert_int_equal(og_co_rx(&c, &m, &f, 100, &tx), OG_OK);
    assert_int_equal(m.node[1].position_inc, -744000);
    assert_int_equal(m.node[1].velocity_inc_s, 1152000);
    assert_int_equal(m.node[1].tpdo_count[2], 1);
    f = MK(0x283, 3, 0x37, 0x02, 0x0A);
    assert_int_equal(og_co_rx(&c, &m, &f, 200, &tx), OG_OK);
    assert_true(m.node[2].status_seen);
    assert_int_equal(m.node[2].statusword, 0x0237);
    assert_int_equal(m.node[2].mode_display, 10);
    /* Wrong length from a configured node: an error, counted. */
    f = MK(0x283, 2, 0x37, 0x02);
    assert_int_equal(og_co_rx(&c, &m, &f, 300, &tx), OG_CO_ELEN);
    assert_int_equal(m.node[2].rx_bad, 1);
    assert_int_equal(m.node[2].statusword, 0x0237);
    /* Other nodes, RTR, unknown ids, error frames: ignored. */
    f = MK(0x184, 8, 0, 0, 0, 0, 0, 0, 0, 0);
    assert_int_equal(og_co_rx(&c, &m, &f, 400, &tx), OG_OK);
    f = MK(0x181, 0, 0);
    f.flags = OG_CO_FLAG_RTR;
    assert_int_equal(og_co_rx(&c, &m, &f, 400, &tx), OG_OK);
    f = MK(0x481, 8, 0, 0, 0, 0, 0, 0, 0, 0);
    assert_int_equal(og_co_rx(&c, &m, &f, 400, &tx), OG_OK);
    f = MK(0x080, 0, 0);
    assert_int_equal(og_co_rx(&c, &m, &f, 400, &tx), OG_OK);
    assert_int_equal(m.rx_ignored, 4);
    f = MK(0x000, 0, 0);
    f.flags = OG_CO_FLAG_ERR;
    assert_int_equal(og_co_rx(&c, &m, &f, 400, &tx), OG_OK);
    assert_int_equal(m.rx_error_frames, 1);
    assert_int_equal(m.node[0].tpdo_count[2], 0);
    assert_int_equal(tx.n, 0);
}

static void test_missing_sync_tpdo_latches_after_tpdo_miss_max_periods(void **state)
{
    (void)state;
    og_co_cfg c = defaults();
    og_co_master m;
    og_co_tx tx = {0};
    og_co_master_init(&c, &m, 0);
    og_co_nmt(&c, &m, OG_CO_NMT_START, 0, &tx);
    og_co_frame tp = MK(0x181, 8, 0, 0, 0, 0, 0, 0, 0, 0);
    og_co_tick(&c, &m, 0, &tx);
    og_co_rx(&c, &m, &tp, 300, &tx); /* node 1 answers SYNC 1, then goes silent */
    og_co_tick(&c, &m, 1000, &tx);
    assert_int_equal(m.node[0].tpdo_missed, 0);
    og_co_tick(&c, &m, 2000, &tx);
    og_co_tick(&c, &m, 3000, &tx);
    assert_int_equal(m.node[0].tpdo_missed, 2);
    assert_false(og_co_node_faulted(&m, 0));
    og_co_tick(&c, &m, 4000, &tx);
    assert_true(m.node[0].tpdo_missing);
    assert_true(og_co_node_faulted(&m, 0));
    /* Nodes that never sent a TPDO are not monitored (start-up is the program's timeout). */
    assert_false(m.node[1].tpdo_missing);
    /* The latch stays when the TPDO comes back, until cleared. */
    og_co_rx(&c, &m, &tp, 4300, &tx);
    og_co_tick(&c, &m, 5000, &tx);
    assert_true(m.node[0].tpdo_missing);
    og_co_node_clear(&m, 0);
    assert_false(og_co_node_faulted(&m, 0));
    /* Stopping the node disarms the monitor, and a late TPDO does not re-arm it. */
    og_co_nmt(&c, &m, OG_CO_NMT_PREOP, 1, &tx);
    og_co_rx(&c, &m, &tp, 5300, &tx);
    for (uint32_t t = 6000; t < 20000; t += 1000) {
        og_co_tick(&c, &m, t, &tx);
    }
    assert_false(m.node[0].tpdo_missing);
}

static void test_master_declares_a_silent_drive_lost_at_300_ms(void **state)
{
    (void)state;
    og_co_cfg c = defaults();
    og_co_master m;
    og_co_tx tx = {0};
    og_co_master_init(&c, &m, 0);
    og_co_frame hb = MK(0x702, 1, 0x7F);
    og_co_rx(&c, &m, &hb, 1000, &tx);
    og_co_tick(&c, &m, 300999, &tx);
    assert_false(m.node[1].hb.lost);
    og_co_tick(&c, &m, 301000, &tx);
    assert_true(m.node[1].hb.lost);
    assert_true(og_co_node_faulted(&m, 1));
    assert_false(m.node[0].hb.lost); /* never heard: not monitored */
    /* A reset command disarms the consumer until the boot-up. */
    og_co_node_clear(&m, 1);
    og_co_nmt(&c, &m, OG_CO_NMT_RESET_NODE, 2, &tx);
    og_co_tick(&c, &m, 2000000, &tx);
    assert_false(m.node[1].hb.lost);
    og_co_frame boot = MK(0x702, 1, 0x00);
    og_co_rx(&c, &m, &boot, 2000000, &tx);
    assert_true(m.node[1].hb.bootup_seen);
    assert_false(m.node[1].rebooted); /* it was not configured */
    assert_false(og_co_node_faulted(&m, 1));
}

static void test_a_bootup_after_configuration_is_a_fault(void **state)
{
    (void)state;
    og_co_cfg c = defaults();
    og_co_master m;
    og_co_master_init(&c, &m, 0);
    fake_server fs = {.node = 1};
    uint32_t t = 0;
    run_script(&c, &m, &fs, &t);
    assert_true(m.node[0].configured);
    og_co_tx tx = {0};
    og_co_frame boot = MK(0x701, 1, 0x00);
    og_co_rx(&c, &m, &boot, t, &tx);
    assert_true(m.node[0].rebooted);
    assert_false(m.node[0].configured);
    assert_true(og_co_node_faulted(&m, 0));
    /* Later ticks and a cleared latch do not make it configured again: it must be configured
     * anew (its PDO mapping is gone). */
    og_co_tick(&c, &m, t + 1000, &tx);
    og_co_node_clear(&m, 0);
    og_co_tick(&c, &m, t + 2000, &tx);
    assert_false(m.node[0].configured);
    assert_false(og_co_node_faulted(&m, 0));
}

static void test_rpdos_go_every_cycle_for_torque_and_on_change_for_the_controlword(void **state)
{
    (void)state;
    og_co_cfg c = defaults();
    og_co_master m;
    og_co_tx tx = {0};
    og_co_master_init(&c, &m, 0);
    int16_t torque[3] = {100, -200, 300};
    uint16_t cw[3] = {6, 6, 6};
    assert_int_equal(og_co_send_rpdos(&c, &m, 0, torque, cw, &tx), OG_OK);
    assert_int_equal(tx.n, 6);
    FRAME_IS(&tx.frame[0], 0x201, 2, 0x64, 0x00);
    FRAME_IS(&tx.frame[1], 0x202, 2, 0x38, 0xFF);
    FRAME_IS(&tx.frame[2], 0x203, 2, 0x2C, 0x01);
    FRAME_IS(&tx.frame[3], 0x301, 2, 0x06, 0x00);
    FRAME_IS(&tx.frame[4], 0x302, 2, 0x06, 0x00);
    FRAME_IS(&tx.frame[5], 0x303, 2, 0x06, 0x00);
    og_co_tx_clear(&tx);
    og_co_send_rpdos(&c, &m, 1000, torque, cw, &tx);
    assert_int_equal(tx.n, 3);
    og_co_tx_clear(&tx);
    cw[1] = 7;
    og_co_send_rpdos(&c, &m, 2000, torque, cw, &tx);
    assert_int_equal(tx.n, 4);
    FRAME_IS(&tx.frame[3], 0x302, 2, 0x07, 0x00);
    assert_int_equal(og_co_send_rpdos(&c, &m, 3000, NULL, cw, &tx), OG_EINVAL);
}

static void test_an_rpdo_inhibit_time_holds_a_change_until_it_expires(void **state)
{
    (void)state;
    og_co_cfg c = defaults();
    og_co_pdo_map rpdo2 = og_co_rpdo2_controlword;
    rpdo2.inhibit_100us = 50; /* 5 ms */
    c.pdo[1] = &rpdo2;
    c.n_nodes = 1;
    og_co_master m;
    og_co_tx tx = {0};
    og_co_master_init(&c, &m, 0);
    int16_t torque[1] = {0};
    uint16_t cw[1] = {6};
    og_co_send_rpdos(&c, &m, 0, torque, cw, &tx);
    assert_int_equal(tx.n, 2);
    og_co_tx_clear(&tx);
    cw[0] = 7;
    og_co_send_rpdos(&c, &m, 4999, torque, cw, &tx);
    assert_int_equal(tx.n, 1);
    og_co_tx_clear(&tx);
    og_co_send_rpdos(&c, &m, 5000, torque, cw, &tx);
    assert_int_equal(tx.n, 2);
    FRAME_IS(&tx.frame[1], 0x301, 2, 0x07, 0x00);
}

static void test_nmt_through_the_master_checks_the_node(void **state)
{
    (void)state;
    og_co_cfg c = defaults();
    og_co_master m;
    og_co_tx tx = {0};
    og_co_master_init(&c, &m, 0);
    assert_int_equal(og_co_nmt(&c, &m, OG_CO_NMT_START, 0, &tx), OG_OK);
    FRAME_IS(&tx.frame[0], 0x000, 2, 0x01, 0x00);
    assert_int_equal(og_co_nmt(&c, &m, OG_CO_NMT_STOP, 3, &tx), OG_OK);
    FRAME_IS(&tx.frame[1], 0x000, 2, 0x02, 0x03);
    assert_int_equal(m.node[2].nmt_cmd, OG_CO_NMT_STOP);
    assert_int_equal(m.node[0].nmt_cmd, OG_CO_NMT_START);
    assert_int_equal(og_co_nmt(&c, &m, OG_CO_NMT_START, 9, &tx), OG_CO_ENODE);
    assert_int_equal(og_co_nmt(&c, &m, 0x42, 1, &tx), OG_EINVAL);
    assert_int_equal(tx.n, 2);
}

static void test_configuration_is_validated(void **state)
{
    (void)state;
    og_co_cfg c = defaults();
    assert_int_equal(og_co_cfg_validate(&c), OG_OK);
    assert_int_equal(og_co_node_index(&c, 3), 2);
    assert_int_equal(og_co_node_index(&c, 4), OG_CO_ENODE);
    c.node_id[1] = 1;
    assert_int_equal(og_co_cfg_validate(&c), OG_EINVAL);
    c = defaults();
    c.master_id = 2;
    assert_int_equal(og_co_cfg_validate(&c), OG_EINVAL);
    c = defaults();
    c.hb_consumer_ms = 100; /* not longer than the 100 ms producer */
    assert_int_equal(og_co_cfg_validate(&c), OG_EINVAL);
    c = defaults();
    c.master_hb_ms = 0; /* drives would consume a heartbeat nobody sends */
    assert_int_equal(og_co_cfg_validate(&c), OG_EINVAL);
    c = defaults();
    c.sync_counter_max = 1;
    assert_int_equal(og_co_cfg_validate(&c), OG_EINVAL);
    c = defaults();
    c.pdo[1] = &og_co_rpdo1_torque; /* the same PDO twice */
    assert_int_equal(og_co_cfg_validate(&c), OG_EINVAL);
    og_co_pdo_map clash = og_co_tpdo1_pos_vel;
    clash.num = 3; /* another PDO on TPDO1's COB-IDs */
    c = defaults();
    c.pdo[c.n_pdos++] = &clash;
    assert_int_equal(og_co_cfg_validate(&c), OG_EINVAL);
    c = defaults();
    c.pdo[1] = &og_co_tpdo1_pos_vel; /* order does not matter */
    c.pdo[2] = &og_co_rpdo2_controlword;
    assert_int_equal(og_co_cfg_validate(&c), OG_OK);
    og_co_pdo_map odd = og_co_rpdo1_torque;
    odd.entry[0].index = 0x607A; /* target position: the master does not produce it */
    c = defaults();
    c.pdo[0] = &odd;
    assert_int_equal(og_co_cfg_validate(&c), OG_EINVAL);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_heartbeat_loss_latches_exactly_at_the_consumer_time_and_not_before),
        cmocka_unit_test(test_emcy_with_a_code_latches_a_fault_and_code_0000_resets_it),
        cmocka_unit_test(test_drive_script_is_the_design_sequence_of_34_writes),
        cmocka_unit_test(test_configuration_script_runs_against_a_fake_server_to_the_end),
        cmocka_unit_test(test_configuration_script_stops_at_the_first_abort_and_names_index_sub),
        cmocka_unit_test(test_configuration_script_reports_a_silent_drive_as_a_timeout),
        cmocka_unit_test(test_master_sends_sync_and_its_heartbeat_on_their_grids),
        cmocka_unit_test(test_sync_counter_runs_from_1_to_its_overflow_value),
        cmocka_unit_test(test_master_stores_tpdo_objects_per_node_and_ignores_others),
        cmocka_unit_test(test_missing_sync_tpdo_latches_after_tpdo_miss_max_periods),
        cmocka_unit_test(test_master_declares_a_silent_drive_lost_at_300_ms),
        cmocka_unit_test(test_a_bootup_after_configuration_is_a_fault),
        cmocka_unit_test(test_rpdos_go_every_cycle_for_torque_and_on_change_for_the_controlword),
        cmocka_unit_test(test_an_rpdo_inhibit_time_holds_a_change_until_it_expires),
        cmocka_unit_test(test_nmt_through_the_master_checks_the_node),
        cmocka_unit_test(test_configuration_is_validated),
    };
    return cmocka_run_group_tests_name("co_master", tests, NULL, NULL);
}
