/* test_canopen.c - CiA 301 master: frame bytes against hand-written frames, PDO mapping
 * round trips, SDO client (expedited, segmented, abort, timeout, toggle), configuration script
 * against a scripted fake server, heartbeat and EMCY consumers, the master's cycle, the budget. */
#include "og_test.h"

#include <stdbool.h>
#include <string.h>

#include "firmware/canopen.h"

/* A frame from its id, length and bytes. */
static og_co_frame mk(uint32_t id, uint8_t len, const uint8_t *d)
{
    og_co_frame f;
    memset(&f, 0, sizeof(f));
    f.id = id;
    f.len = len;
    memcpy(f.data, d, len);
    return f;
}
#define MK(id, len, ...) mk((id), (len), (const uint8_t[]){0, __VA_ARGS__} + 1)

/* Fail unless *f has exactly this id, length and data bytes. */
static void frame_is(const og_co_frame *f, uint32_t id, uint8_t len, const uint8_t *d, int line)
{
    if (f->id != id || f->len != len || memcmp(f->data, d, len) != 0) {
        print_error("line %d: frame %03X [%u]", line, (unsigned)f->id, f->len);
        for (int i = 0; i < f->len; i++) {
            print_error(" %02X", f->data[i]);
        }
        print_error(", expected %03X [%u]", (unsigned)id, len);
        for (int i = 0; i < len; i++) {
            print_error(" %02X", d[i]);
        }
        print_error("\n");
        fail();
    }
}
#define FRAME_IS(f, id, len, ...) \
    frame_is((f), (id), (len), (const uint8_t[]){0, __VA_ARGS__} + 1, __LINE__)
#define FRAME_EMPTY(f, id) frame_is((f), (id), 0, (const uint8_t[]){0}, __LINE__)

static og_co_cfg defaults(void)
{
    og_co_cfg c;
    og_co_cfg_defaults(&c);
    return c;
}

/* ---- NMT, heartbeat, SYNC -------------------------------------------------------------------- */

static void test_nmt_commands_are_cob_0_with_command_and_node_bytes(void **state)
{
    (void)state;
    og_co_frame f;
    assert_int_equal(og_co_nmt_encode(OG_CO_NMT_START, 1, &f), OG_OK);
    FRAME_IS(&f, 0x000, 2, 0x01, 0x01);
    assert_int_equal(og_co_nmt_encode(OG_CO_NMT_STOP, 0, &f), OG_OK);
    FRAME_IS(&f, 0x000, 2, 0x02, 0x00);
    assert_int_equal(og_co_nmt_encode(OG_CO_NMT_PREOP, 3, &f), OG_OK);
    FRAME_IS(&f, 0x000, 2, 0x80, 0x03);
    assert_int_equal(og_co_nmt_encode(OG_CO_NMT_RESET_NODE, 2, &f), OG_OK);
    FRAME_IS(&f, 0x000, 2, 0x81, 0x02);
    assert_int_equal(og_co_nmt_encode(OG_CO_NMT_RESET_COMM, 127, &f), OG_OK);
    FRAME_IS(&f, 0x000, 2, 0x82, 0x7F);
    assert_int_equal(og_co_nmt_encode(0x03, 1, &f), OG_EINVAL);
    assert_int_equal(og_co_nmt_encode(OG_CO_NMT_START, 128, &f), OG_EINVAL);
}

static void test_bootup_and_heartbeat_frames_parse_to_node_and_state(void **state)
{
    (void)state;
    uint8_t node = 0, st = 0;
    og_co_frame f = MK(0x701, 1, 0x00);
    assert_int_equal(og_co_heartbeat_decode(&f, &node, &st), OG_OK);
    assert_int_equal(node, 1);
    assert_int_equal(st, OG_CO_STATE_BOOTUP);
    f = MK(0x702, 1, 0x05);
    assert_int_equal(og_co_heartbeat_decode(&f, &node, &st), OG_OK);
    assert_int_equal(node, 2);
    assert_int_equal(st, OG_CO_STATE_OPERATIONAL);
    f = MK(0x703, 1, 0x7F);
    assert_int_equal(og_co_heartbeat_decode(&f, &node, &st), OG_OK);
    assert_int_equal(st, OG_CO_STATE_PREOP);
    f = MK(0x77F, 1, 0x04);
    assert_int_equal(og_co_heartbeat_decode(&f, &node, &st), OG_OK);
    assert_int_equal(node, 127);
    assert_int_equal(st, OG_CO_STATE_STOPPED);

    /* Every state round-trips. */
    const uint8_t states[] = {0x00, 0x04, 0x05, 0x7F};
    for (size_t i = 0; i < sizeof(states); i++) {
        assert_int_equal(og_co_heartbeat_encode(5, states[i], &f), OG_OK);
        FRAME_IS(&f, 0x705, 1, states[i]);
        assert_int_equal(og_co_heartbeat_decode(&f, &node, &st), OG_OK);
        assert_int_equal(node, 5);
        assert_int_equal(st, states[i]);
    }

    f = MK(0x701, 2, 0x05, 0x00);
    assert_int_equal(og_co_heartbeat_decode(&f, &node, &st), OG_CO_ELEN);
    f = MK(0x701, 0, 0);
    assert_int_equal(og_co_heartbeat_decode(&f, &node, &st), OG_CO_ELEN);
    f = MK(0x701, 1, 0x06);
    assert_int_equal(og_co_heartbeat_decode(&f, &node, &st), OG_CO_EVALUE);
    f = MK(0x700, 1, 0x05);
    assert_int_equal(og_co_heartbeat_decode(&f, &node, &st), OG_CO_ECOBID);
    f = MK(0x681, 1, 0x05);
    assert_int_equal(og_co_heartbeat_decode(&f, &node, &st), OG_CO_ECOBID);
    f = MK(0x701, 1, 0x05);
    f.flags = OG_CO_FLAG_RTR;
    assert_int_equal(og_co_heartbeat_decode(&f, &node, &st), OG_CO_ECOBID);
    assert_int_equal(og_co_heartbeat_encode(0, 0x05, &f), OG_EINVAL);
    assert_int_equal(og_co_heartbeat_encode(1, 0x01, &f), OG_EINVAL);
}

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

static void test_sync_is_cob_0x80_without_data_or_with_a_counter_byte(void **state)
{
    (void)state;
    og_co_frame f;
    assert_int_equal(og_co_sync_encode(0, &f), OG_OK);
    FRAME_EMPTY(&f, 0x080);
    assert_int_equal(og_co_sync_encode(17, &f), OG_OK);
    FRAME_IS(&f, 0x080, 1, 17);
    assert_int_equal(og_co_sync_encode(241, &f), OG_EINVAL);
}

/* ---- EMCY ------------------------------------------------------------------------------------ */

static void test_emcy_frame_round_trips_little_endian(void **state)
{
    (void)state;
    /* 0x2310 continuous over-current, error register 0x03 (generic + current). */
    og_co_frame f = MK(0x082, 8, 0x10, 0x23, 0x03, 0x01, 0x02, 0x03, 0x04, 0x05);
    uint8_t node;
    og_co_emcy e;
    assert_int_equal(og_co_emcy_decode(&f, &node, &e), OG_OK);
    assert_int_equal(node, 2);
    assert_int_equal(e.code, 0x2310);
    assert_int_equal(e.reg, 0x03);
    assert_memory_equal(e.mfr, ((const uint8_t[]){1, 2, 3, 4, 5}), 5);
    og_co_frame g;
    assert_int_equal(og_co_emcy_encode(2, &e, &g), OG_OK);
    FRAME_IS(&g, 0x082, 8, 0x10, 0x23, 0x03, 0x01, 0x02, 0x03, 0x04, 0x05);
    f.len = 7;
    assert_int_equal(og_co_emcy_decode(&f, &node, &e), OG_CO_ELEN);
    f = MK(0x080, 8, 0, 0, 0, 0, 0, 0, 0, 0);
    assert_int_equal(og_co_emcy_decode(&f, &node, &e), OG_CO_ECOBID);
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

/* ---- PDO ------------------------------------------------------------------------------------- */

static void test_rpdo1_target_torque_is_int16_little_endian_on_0x200_plus_node(void **state)
{
    (void)state;
    og_co_frame f;
    assert_int_equal(og_co_encode_target_torque(1, -1500, &f), OG_OK);
    FRAME_IS(&f, 0x201, 2, 0x24, 0xFA);
    assert_int_equal(og_co_encode_target_torque(3, 3000, &f), OG_OK);
    FRAME_IS(&f, 0x203, 2, 0xB8, 0x0B);
    const int16_t values[] = {0, 1, -1, 3000, -3000, INT16_MAX, INT16_MIN};
    for (size_t i = 0; i < sizeof(values) / sizeof(values[0]); i++) {
        int64_t v;
        assert_int_equal(og_co_encode_target_torque(2, values[i], &f), OG_OK);
        assert_int_equal(og_co_pdo_decode(&og_co_rpdo1_torque, 2, &f, &v), OG_OK);
        assert_int_equal(v, values[i]);
    }
    f.len = 3;
    int64_t v;
    assert_int_equal(og_co_pdo_decode(&og_co_rpdo1_torque, 2, &f, &v), OG_CO_ELEN);
}

static void test_rpdo2_controlword_is_uint16_on_0x300_plus_node(void **state)
{
    (void)state;
    og_co_frame f;
    assert_int_equal(og_co_encode_controlword(3, 0x000F, &f), OG_OK);
    FRAME_IS(&f, 0x303, 2, 0x0F, 0x00);
    assert_int_equal(og_co_encode_controlword(1, 0x0080, &f), OG_OK);
    FRAME_IS(&f, 0x301, 2, 0x80, 0x00);
    assert_int_equal(og_co_encode_controlword(1, 0xFFFF, &f), OG_OK);
    int64_t v;
    assert_int_equal(og_co_pdo_decode(&og_co_rpdo2_controlword, 1, &f, &v), OG_OK);
    assert_int_equal(v, 0xFFFF); /* unsigned: no sign extension */
}

static void test_tpdo1_carries_position_and_velocity_int32_and_checks_length_and_id(void **state)
{
    (void)state;
    /* -744000 inc (-0.775 m) = 0xFFF4A5C0, 1152000 inc/s (1.2 m/s) = 0x00119400. */
    og_co_frame f = MK(0x182, 8, 0xC0, 0xA5, 0xF4, 0xFF, 0x00, 0x94, 0x11, 0x00);
    int32_t p = 0, v = 0;
    assert_int_equal(og_co_decode_position_velocity(2, &f, &p, &v), OG_OK);
    assert_int_equal(p, -744000);
    assert_int_equal(v, 1152000);
    int64_t in[2] = {-744000, 1152000};
    og_co_frame g;
    assert_int_equal(og_co_pdo_encode(&og_co_tpdo1_pos_vel, 2, in, &g), OG_OK);
    FRAME_IS(&g, 0x182, 8, 0xC0, 0xA5, 0xF4, 0xFF, 0x00, 0x94, 0x11, 0x00);
    int64_t ext[2] = {INT32_MIN, INT32_MAX};
    assert_int_equal(og_co_pdo_encode(&og_co_tpdo1_pos_vel, 1, ext, &g), OG_OK);
    FRAME_IS(&g, 0x181, 8, 0x00, 0x00, 0x00, 0x80, 0xFF, 0xFF, 0xFF, 0x7F);
    assert_int_equal(og_co_decode_position_velocity(1, &g, &p, &v), OG_OK);
    assert_int_equal(p, INT32_MIN);
    assert_int_equal(v, INT32_MAX);

    p = 7;
    f.len = 7;
    assert_int_equal(og_co_decode_position_velocity(2, &f, &p, &v), OG_CO_ELEN);
    assert_int_equal(p, 7);
    f.len = 8;
    assert_int_equal(og_co_decode_position_velocity(1, &f, &p, &v), OG_CO_ECOBID);
    f.flags = OG_CO_FLAG_RTR;
    assert_int_equal(og_co_decode_position_velocity(2, &f, &p, &v), OG_CO_ECOBID);
}

static void test_tpdo2_carries_statusword_and_signed_mode_display_in_3_bytes(void **state)
{
    (void)state;
    og_co_frame f = MK(0x281, 3, 0x37, 0x02, 0x0A);
    uint16_t sw;
    int8_t mode;
    assert_int_equal(og_co_decode_status(1, &f, &sw, &mode), OG_OK);
    assert_int_equal(sw, 0x0237);
    assert_int_equal(mode, 10);
    f = MK(0x283, 3, 0x18, 0x82, 0xFF);
    assert_int_equal(og_co_decode_status(3, &f, &sw, &mode), OG_OK);
    assert_int_equal(sw, 0x8218);
    assert_int_equal(mode, -1);
    int64_t in[2] = {0x8218, -1};
    og_co_frame g;
    assert_int_equal(og_co_pdo_encode(&og_co_tpdo2_status, 3, in, &g), OG_OK);
    FRAME_IS(&g, 0x283, 3, 0x18, 0x82, 0xFF);
    assert_int_equal(og_co_pdo_len(&og_co_tpdo2_status), 3);
    f.len = 4;
    assert_int_equal(og_co_decode_status(3, &f, &sw, &mode), OG_CO_ELEN);
    f.len = 2;
    assert_int_equal(og_co_decode_status(3, &f, &sw, &mode), OG_CO_ELEN);
}

static void test_pdo_encode_refuses_values_outside_the_mapped_type(void **state)
{
    (void)state;
    og_co_frame f = MK(0x123, 1, 0xAA);
    int64_t v = 40000;
    assert_int_equal(og_co_pdo_encode(&og_co_rpdo1_torque, 1, &v, &f), OG_CO_EVALUE);
    v = -32769;
    assert_int_equal(og_co_pdo_encode(&og_co_rpdo1_torque, 1, &v, &f), OG_CO_EVALUE);
    v = -1;
    assert_int_equal(og_co_pdo_encode(&og_co_rpdo2_controlword, 1, &v, &f), OG_CO_EVALUE);
    v = 0x10000;
    assert_int_equal(og_co_pdo_encode(&og_co_rpdo2_controlword, 1, &v, &f), OG_CO_EVALUE);
    FRAME_IS(&f, 0x123, 1, 0xAA); /* untouched */
    v = 0;
    assert_int_equal(og_co_pdo_encode(&og_co_rpdo2_controlword, 0, &v, &f), OG_EINVAL);
    assert_int_equal(og_co_pdo_encode(&og_co_rpdo2_controlword, 128, &v, &f), OG_EINVAL);
}

static void test_generic_mapping_packs_bit_fields_lsb_first(void **state)
{
    (void)state;
    const og_co_pdo_map m = {
        .name = "bits",
        .dir = OG_CO_TPDO,
        .num = 3,
        .cob_base = 0x380,
        .trans_type = 1,
        .n_entries = 4,
        .entry = {{0x2000, 1, 4, false}, {0x2000, 2, 12, true}, {0x2000, 3, 1, false},
                  {0x2000, 4, 7, false}},
    };
    assert_int_equal(og_co_pdo_check(&m), OG_OK);
    assert_int_equal(og_co_pdo_len(&m), 3);
    /* 0xA | (-2 & 0xFFF) << 4 | 1 << 16 | 0x55 << 17 = 0xABFFEA */
    int64_t in[4] = {0xA, -2, 1, 0x55};
    og_co_frame f;
    assert_int_equal(og_co_pdo_encode(&m, 4, in, &f), OG_OK);
    FRAME_IS(&f, 0x384, 3, 0xEA, 0xFF, 0xAB);
    int64_t out[4];
    assert_int_equal(og_co_pdo_decode(&m, 4, &f, out), OG_OK);
    assert_memory_equal(out, in, sizeof(in));
    assert_int_equal(og_co_pdo_comm_index(&m), 0x1802);
    assert_int_equal(og_co_pdo_map_index(&m), 0x1A02);
    assert_int_equal(og_co_map_entry_value(&m.entry[1]), 0x2000020C);

    og_co_pdo_map bad = m;
    bad.entry[0].bits = 33;
    assert_int_equal(og_co_pdo_check(&bad), OG_EINVAL);
    bad = m;
    bad.n_entries = 0;
    assert_int_equal(og_co_pdo_check(&bad), OG_EINVAL);
    bad = m;
    bad.n_entries = 3;
    bad.entry[0].bits = 32;
    bad.entry[1].bits = 32;
    bad.entry[2].bits = 1; /* 65 bits */
    assert_int_equal(og_co_pdo_check(&bad), OG_EINVAL);
    bad = m;
    bad.cob_base = 0x790;
    assert_int_equal(og_co_pdo_check(&bad), OG_EINVAL);
}

static void expect_writes(const og_co_sdo_write *got, size_t n, const og_co_sdo_write *want,
                          size_t n_want)
{
    assert_int_equal(n, n_want);
    for (size_t i = 0; i < n; i++) {
        if (got[i].index != want[i].index || got[i].sub != want[i].sub ||
            got[i].size != want[i].size || got[i].value != want[i].value) {
            print_error("write %zu: %04X:%02X [%u] = 0x%08X, expected %04X:%02X [%u] = 0x%08X\n",
                        i, got[i].index, got[i].sub, got[i].size, (unsigned)got[i].value,
                        want[i].index, want[i].sub, want[i].size, (unsigned)want[i].value);
            fail();
        }
    }
}

static void test_pdo_configuration_disables_maps_sets_type_and_reenables(void **state)
{
    (void)state;
    og_co_sdo_write w[16];
    size_t n = 0;
    assert_int_equal(og_co_pdo_config_writes(&og_co_tpdo2_status, 2, w, 16, &n), OG_OK);
    const og_co_sdo_write tpdo2[] = {
        {0x1801, 1, 4, 0x80000282}, {0x1A01, 0, 1, 0},   {0x1A01, 1, 4, 0x60410010},
        {0x1A01, 2, 4, 0x60610008}, {0x1A01, 0, 1, 2},   {0x1801, 2, 1, 255},
        {0x1801, 3, 2, 100},        {0x1801, 1, 4, 0x282},
    };
    expect_writes(w, n, tpdo2, 8);
    n = 0;
    assert_int_equal(og_co_pdo_config_writes(&og_co_rpdo1_torque, 1, w, 16, &n), OG_OK);
    const og_co_sdo_write rpdo1[] = {
        {0x1400, 1, 4, 0x80000201}, {0x1600, 0, 1, 0}, {0x1600, 1, 4, 0x60710010},
        {0x1600, 0, 1, 1},          {0x1400, 2, 1, 1}, {0x1400, 1, 4, 0x201},
    };
    expect_writes(w, n, rpdo1, 6);
    /* Too small: nothing appended. */
    n = 10;
    assert_int_equal(og_co_pdo_config_writes(&og_co_tpdo2_status, 2, w, 16, &n), OG_CO_ENOSPACE);
    assert_int_equal(n, 10);
}

/* ---- SDO client ------------------------------------------------------------------------------ */

static void test_sdo_expedited_download_of_1_2_3_4_bytes_sends_the_exact_request(void **state)
{
    (void)state;
    og_co_sdo s;
    og_co_tx tx = {0};
    og_co_sdo_init(&s, 1, 0);
    assert_int_equal(s.timeout_us, 100000);

    const uint8_t mode = 10;
    assert_int_equal(og_co_sdo_download(&s, 0x6060, 0, &mode, 1, 0, &tx), OG_OK);
    FRAME_IS(&tx.frame[0], 0x601, 8, 0x2F, 0x60, 0x60, 0x00, 0x0A, 0x00, 0x00, 0x00);
    assert_true(og_co_sdo_busy(&s));
    og_co_tx_clear(&tx);
    og_co_frame r = MK(0x581, 8, 0x60, 0x60, 0x60, 0x00, 0, 0, 0, 0);
    assert_int_equal(og_co_sdo_rx(&s, &r, 10, &tx), OG_OK);
    assert_int_equal(s.status, OG_CO_SDO_DONE);
    assert_int_equal(tx.n, 0);

    const uint8_t hb[2] = {0x64, 0x00};
    assert_int_equal(og_co_sdo_download(&s, 0x1017, 0, hb, 2, 20, &tx), OG_OK);
    FRAME_IS(&tx.frame[0], 0x601, 8, 0x2B, 0x17, 0x10, 0x00, 0x64, 0x00, 0x00, 0x00);
    r = MK(0x581, 8, 0x60, 0x17, 0x10, 0x00, 0, 0, 0, 0);
    assert_int_equal(og_co_sdo_rx(&s, &r, 30, &tx), OG_OK);
    assert_int_equal(s.status, OG_CO_SDO_DONE);
    og_co_tx_clear(&tx);

    const uint8_t three[3] = {1, 2, 3};
    assert_int_equal(og_co_sdo_download(&s, 0x2001, 7, three, 3, 40, &tx), OG_OK);
    FRAME_IS(&tx.frame[0], 0x601, 8, 0x27, 0x01, 0x20, 0x07, 0x01, 0x02, 0x03, 0x00);
    r = MK(0x581, 8, 0x60, 0x01, 0x20, 0x07, 0, 0, 0, 0);
    assert_int_equal(og_co_sdo_rx(&s, &r, 50, &tx), OG_OK);
    og_co_tx_clear(&tx);

    const uint8_t hbc[4] = {0x2C, 0x01, 0x7F, 0x00};
    assert_int_equal(og_co_sdo_download(&s, 0x1016, 1, hbc, 4, 60, &tx), OG_OK);
    FRAME_IS(&tx.frame[0], 0x601, 8, 0x23, 0x16, 0x10, 0x01, 0x2C, 0x01, 0x7F, 0x00);
    r = MK(0x581, 8, 0x60, 0x16, 0x10, 0x01, 0, 0, 0, 0);
    assert_int_equal(og_co_sdo_rx(&s, &r, 70, &tx), OG_OK);
    assert_int_equal(s.status, OG_CO_SDO_DONE);
    assert_int_equal(og_co_sdo_download(&s, 0x1016, 1, hbc, 0, 80, &tx), OG_EINVAL);
}

static void test_sdo_expedited_upload_of_1_2_4_bytes_reads_the_indicated_size(void **state)
{
    (void)state;
    og_co_sdo s;
    og_co_tx tx = {0};
    uint8_t buf[8];
    og_co_sdo_init(&s, 2, 0);

    assert_int_equal(og_co_sdo_upload(&s, 0x6061, 0, buf, sizeof(buf), 0, &tx), OG_OK);
    FRAME_IS(&tx.frame[0], 0x602, 8, 0x40, 0x61, 0x60, 0x00, 0x00, 0x00, 0x00, 0x00);
    og_co_frame r = MK(0x582, 8, 0x4F, 0x61, 0x60, 0x00, 0x0A, 0x00, 0x00, 0x00);
    assert_int_equal(og_co_sdo_rx(&s, &r, 1, &tx), OG_OK);
    assert_int_equal(s.status, OG_CO_SDO_DONE);
    assert_int_equal(s.size, 1);
    assert_int_equal(buf[0], 10);

    assert_int_equal(og_co_sdo_upload(&s, 0x6041, 0, buf, sizeof(buf), 2, &tx), OG_OK);
    r = MK(0x582, 8, 0x4B, 0x41, 0x60, 0x00, 0x37, 0x02, 0x00, 0x00);
    assert_int_equal(og_co_sdo_rx(&s, &r, 3, &tx), OG_OK);
    assert_int_equal(s.size, 2);
    assert_memory_equal(buf, ((const uint8_t[]){0x37, 0x02}), 2);

    assert_int_equal(og_co_sdo_upload(&s, 0x6064, 0, buf, sizeof(buf), 4, &tx), OG_OK);
    r = MK(0x582, 8, 0x43, 0x64, 0x60, 0x00, 0xC0, 0xA5, 0xF4, 0xFF);
    assert_int_equal(og_co_sdo_rx(&s, &r, 5, &tx), OG_OK);
    assert_int_equal(s.size, 4);
    assert_memory_equal(buf, ((const uint8_t[]){0xC0, 0xA5, 0xF4, 0xFF}), 4);

    /* Expedited without the size: the buffer's capacity (at most 4) is taken. */
    assert_int_equal(og_co_sdo_upload(&s, 0x6061, 0, buf, 1, 6, &tx), OG_OK);
    r = MK(0x582, 8, 0x42, 0x61, 0x60, 0x00, 0x08, 0xEE, 0xEE, 0xEE);
    assert_int_equal(og_co_sdo_rx(&s, &r, 7, &tx), OG_OK);
    assert_int_equal(s.size, 1);
    assert_int_equal(buf[0], 8);
    assert_false(s.size_known);
}

static void test_sdo_segmented_download_of_an_11_byte_string_toggles_each_segment(void **state)
{
    (void)state;
    og_co_sdo s;
    og_co_tx tx = {0};
    og_co_sdo_init(&s, 1, 0);
    const char *text = "hello world";
    assert_int_equal(og_co_sdo_download(&s, 0x2000, 1, (const uint8_t *)text, 11, 0, &tx), OG_OK);
    FRAME_IS(&tx.frame[0], 0x601, 8, 0x21, 0x00, 0x20, 0x01, 0x0B, 0x00, 0x00, 0x00);
    og_co_tx_clear(&tx);
    og_co_frame r = MK(0x581, 8, 0x60, 0x00, 0x20, 0x01, 0, 0, 0, 0);
    assert_int_equal(og_co_sdo_rx(&s, &r, 1, &tx), OG_OK);
    /* Segment 1: toggle 0, 7 bytes, not last. */
    FRAME_IS(&tx.frame[0], 0x601, 8, 0x00, 'h', 'e', 'l', 'l', 'o', ' ', 'w');
    og_co_tx_clear(&tx);
    r = MK(0x581, 8, 0x20, 0, 0, 0, 0, 0, 0, 0);
    assert_int_equal(og_co_sdo_rx(&s, &r, 2, &tx), OG_OK);
    /* Segment 2: toggle 1, 4 bytes (n = 3 unused), last: 0x10 | 3 << 1 | 1 = 0x17. */
    FRAME_IS(&tx.frame[0], 0x601, 8, 0x17, 'o', 'r', 'l', 'd', 0x00, 0x00, 0x00);
    og_co_tx_clear(&tx);
    assert_true(og_co_sdo_busy(&s));
    r = MK(0x581, 8, 0x30, 0, 0, 0, 0, 0, 0, 0);
    assert_int_equal(og_co_sdo_rx(&s, &r, 3, &tx), OG_OK);
    assert_int_equal(s.status, OG_CO_SDO_DONE);
    assert_int_equal(tx.n, 0);
}

static void test_sdo_segmented_upload_of_an_11_byte_string_toggles_each_request(void **state)
{
    (void)state;
    og_co_sdo s;
    og_co_tx tx = {0};
    uint8_t buf[16] = {0};
    og_co_sdo_init(&s, 3, 0);
    assert_int_equal(og_co_sdo_upload(&s, 0x1008, 0, buf, sizeof(buf), 0, &tx), OG_OK);
    FRAME_IS(&tx.frame[0], 0x603, 8, 0x40, 0x08, 0x10, 0x00, 0, 0, 0, 0);
    og_co_tx_clear(&tx);
    og_co_frame r = MK(0x583, 8, 0x41, 0x08, 0x10, 0x00, 0x0B, 0x00, 0x00, 0x00);
    assert_int_equal(og_co_sdo_rx(&s, &r, 1, &tx), OG_OK);
    FRAME_IS(&tx.frame[0], 0x603, 8, 0x60, 0, 0, 0, 0, 0, 0, 0);
    og_co_tx_clear(&tx);
    r = MK(0x583, 8, 0x00, 'h', 'e', 'l', 'l', 'o', ' ', 'w');
    assert_int_equal(og_co_sdo_rx(&s, &r, 2, &tx), OG_OK);
    FRAME_IS(&tx.frame[0], 0x603, 8, 0x70, 0, 0, 0, 0, 0, 0, 0);
    og_co_tx_clear(&tx);
    r = MK(0x583, 8, 0x17, 'o', 'r', 'l', 'd', 0, 0, 0);
    assert_int_equal(og_co_sdo_rx(&s, &r, 3, &tx), OG_OK);
    assert_int_equal(s.status, OG_CO_SDO_DONE);
    assert_int_equal(s.size, 11);
    assert_memory_equal(buf, "hello world", 11);
    assert_int_equal(tx.n, 0);
}

static void test_sdo_segmented_upload_without_size_ends_at_the_last_segment(void **state)
{
    (void)state;
    og_co_sdo s;
    og_co_tx tx = {0};
    uint8_t buf[16] = {0};
    og_co_sdo_init(&s, 3, 0);
    og_co_sdo_upload(&s, 0x1008, 0, buf, sizeof(buf), 0, &tx);
    og_co_frame r = MK(0x583, 8, 0x40, 0x08, 0x10, 0x00, 0, 0, 0, 0);
    assert_int_equal(og_co_sdo_rx(&s, &r, 1, &tx), OG_OK);
    r = MK(0x583, 8, 0x0B, 'a', 'b', 0, 0, 0, 0, 0); /* n = 5, last */
    assert_int_equal(og_co_sdo_rx(&s, &r, 2, &tx), OG_OK);
    assert_int_equal(s.status, OG_CO_SDO_DONE);
    assert_int_equal(s.size, 2);
    assert_memory_equal(buf, "ab", 2);
}

static void test_sdo_abort_from_the_server_fails_with_its_code_and_sends_nothing(void **state)
{
    (void)state;
    og_co_sdo s;
    og_co_tx tx = {0};
    og_co_sdo_init(&s, 1, 0);
    const uint8_t v[4] = {0x10, 0x00, 0x71, 0x60};
    og_co_sdo_download(&s, 0x1600, 1, v, 4, 0, &tx);
    og_co_tx_clear(&tx);
    og_co_frame r = MK(0x581, 8, 0x80, 0x00, 0x16, 0x01, 0x00, 0x00, 0x02, 0x06);
    assert_int_equal(og_co_sdo_rx(&s, &r, 1, &tx), OG_CO_ESDO_ABORT);
    assert_int_equal(s.status, OG_CO_SDO_FAILED);
    assert_int_equal(s.abort_code, 0x06020000);
    assert_int_equal(tx.n, 0);
    assert_string_equal(og_co_abort_name(s.abort_code), "object does not exist");
    /* Late frames after the end are ignored. */
    assert_int_equal(og_co_sdo_rx(&s, &r, 2, &tx), OG_OK);
    assert_int_equal(og_co_sdo_tick(&s, 1000000, &tx), OG_OK);
    assert_int_equal(tx.n, 0);
}

static void test_sdo_timeout_sends_abort_05040000_exactly_at_the_timeout(void **state)
{
    (void)state;
    og_co_sdo s;
    og_co_tx tx = {0};
    og_co_sdo_init(&s, 2, 0);
    const uint8_t v[2] = {0x64, 0x00};
    uint32_t t0 = 0xFFFFFFF0u;
    og_co_sdo_download(&s, 0x1017, 0, v, 2, t0, &tx);
    og_co_tx_clear(&tx);
    assert_int_equal(og_co_sdo_tick(&s, t0 + 99999u, &tx), OG_OK);
    assert_int_equal(tx.n, 0);
    assert_int_equal(og_co_sdo_tick(&s, t0 + 100000u, &tx), OG_CO_ESDO_TIMEOUT);
    FRAME_IS(&tx.frame[0], 0x602, 8, 0x80, 0x17, 0x10, 0x00, 0x00, 0x00, 0x04, 0x05);
    assert_int_equal(s.status, OG_CO_SDO_FAILED);
    assert_int_equal(s.err, OG_CO_ESDO_TIMEOUT);
    assert_int_equal(s.abort_code, OG_CO_ABORT_TIMEOUT);
}

static void test_sdo_timeout_restarts_with_every_segment(void **state)
{
    (void)state;
    og_co_sdo s;
    og_co_tx tx = {0};
    og_co_sdo_init(&s, 1, 50000);
    const char *text = "hello world";
    og_co_sdo_download(&s, 0x2000, 1, (const uint8_t *)text, 11, 0, &tx);
    og_co_frame r = MK(0x581, 8, 0x60, 0x00, 0x20, 0x01, 0, 0, 0, 0);
    og_co_sdo_rx(&s, &r, 40000, &tx);
    assert_int_equal(og_co_sdo_tick(&s, 89999, &tx), OG_OK);
    assert_int_equal(og_co_sdo_tick(&s, 90000, &tx), OG_CO_ESDO_TIMEOUT);
}

static void test_sdo_toggle_error_aborts_with_05030000(void **state)
{
    (void)state;
    og_co_sdo s;
    og_co_tx tx = {0};
    og_co_sdo_init(&s, 1, 0);
    const char *text = "hello world";
    og_co_sdo_download(&s, 0x2000, 1, (const uint8_t *)text, 11, 0, &tx);
    og_co_frame r = MK(0x581, 8, 0x60, 0x00, 0x20, 0x01, 0, 0, 0, 0);
    og_co_sdo_rx(&s, &r, 1, &tx);
    og_co_tx_clear(&tx);
    r = MK(0x581, 8, 0x30, 0, 0, 0, 0, 0, 0, 0); /* toggle 1 answering segment with toggle 0 */
    assert_int_equal(og_co_sdo_rx(&s, &r, 2, &tx), OG_CO_ESDO_PROTOCOL);
    FRAME_IS(&tx.frame[0], 0x601, 8, 0x80, 0x00, 0x20, 0x01, 0x00, 0x00, 0x03, 0x05);
    assert_int_equal(s.abort_code, OG_CO_ABORT_TOGGLE);

    /* Upload: a segment with the wrong toggle. */
    uint8_t buf[16];
    og_co_tx_clear(&tx);
    og_co_sdo_upload(&s, 0x1008, 0, buf, sizeof(buf), 3, &tx);
    r = MK(0x581, 8, 0x41, 0x08, 0x10, 0x00, 0x0B, 0, 0, 0);
    og_co_sdo_rx(&s, &r, 4, &tx);
    og_co_tx_clear(&tx);
    r = MK(0x581, 8, 0x10, 'h', 'e', 'l', 'l', 'o', ' ', 'w');
    assert_int_equal(og_co_sdo_rx(&s, &r, 5, &tx), OG_CO_ESDO_PROTOCOL);
    FRAME_IS(&tx.frame[0], 0x601, 8, 0x80, 0x08, 0x10, 0x00, 0x00, 0x00, 0x03, 0x05);
}

static void test_sdo_unexpected_response_aborts_with_command_or_parameter_code(void **state)
{
    (void)state;
    og_co_sdo s;
    og_co_tx tx = {0};
    og_co_sdo_init(&s, 1, 0);
    const uint8_t v[1] = {10};
    og_co_sdo_download(&s, 0x6060, 0, v, 1, 0, &tx);
    og_co_tx_clear(&tx);
    og_co_frame r = MK(0x581, 8, 0x4F, 0x60, 0x60, 0x00, 0x0A, 0, 0, 0); /* an upload answer */
    assert_int_equal(og_co_sdo_rx(&s, &r, 1, &tx), OG_CO_ESDO_PROTOCOL);
    FRAME_IS(&tx.frame[0], 0x601, 8, 0x80, 0x60, 0x60, 0x00, 0x01, 0x00, 0x04, 0x05);

    og_co_tx_clear(&tx);
    og_co_sdo_download(&s, 0x6060, 0, v, 1, 2, &tx);
    og_co_tx_clear(&tx);
    r = MK(0x581, 8, 0x60, 0x61, 0x60, 0x00, 0, 0, 0, 0); /* another object's confirmation */
    assert_int_equal(og_co_sdo_rx(&s, &r, 3, &tx), OG_CO_ESDO_PROTOCOL);
    FRAME_IS(&tx.frame[0], 0x601, 8, 0x80, 0x60, 0x60, 0x00, 0x43, 0x00, 0x04, 0x06);
}

static void test_sdo_upload_larger_than_the_buffer_or_than_indicated_aborts(void **state)
{
    (void)state;
    og_co_sdo s;
    og_co_tx tx = {0};
    uint8_t buf[8];
    og_co_sdo_init(&s, 1, 0);
    og_co_sdo_upload(&s, 0x1008, 0, buf, sizeof(buf), 0, &tx);
    og_co_tx_clear(&tx);
    og_co_frame r = MK(0x581, 8, 0x41, 0x08, 0x10, 0x00, 0x0B, 0, 0, 0);
    assert_int_equal(og_co_sdo_rx(&s, &r, 1, &tx), OG_CO_ESDO_OVERFLOW);
    FRAME_IS(&tx.frame[0], 0x601, 8, 0x80, 0x08, 0x10, 0x00, 0x05, 0x00, 0x04, 0x05);

    /* Indicated 4 bytes, the segment carries 7: length mismatch. */
    og_co_tx_clear(&tx);
    og_co_sdo_upload(&s, 0x1008, 0, buf, sizeof(buf), 2, &tx);
    r = MK(0x581, 8, 0x41, 0x08, 0x10, 0x00, 0x04, 0, 0, 0);
    og_co_sdo_rx(&s, &r, 3, &tx);
    og_co_tx_clear(&tx);
    r = MK(0x581, 8, 0x01, 1, 2, 3, 4, 5, 6, 7);
    assert_int_equal(og_co_sdo_rx(&s, &r, 4, &tx), OG_CO_ESDO_PROTOCOL);
    FRAME_IS(&tx.frame[0], 0x601, 8, 0x80, 0x08, 0x10, 0x00, 0x10, 0x00, 0x07, 0x06);
}

static void test_sdo_is_one_transfer_at_a_time_and_ignores_other_frames(void **state)
{
    (void)state;
    og_co_sdo s;
    og_co_tx tx = {0};
    og_co_sdo_init(&s, 1, 0);
    const uint8_t v[1] = {10};
    og_co_frame r = MK(0x581, 8, 0x60, 0x60, 0x60, 0x00, 0, 0, 0, 0);
    assert_int_equal(og_co_sdo_rx(&s, &r, 0, &tx), OG_OK); /* idle: ignored */
    assert_int_equal(s.status, OG_CO_SDO_IDLE);
    assert_int_equal(og_co_sdo_download(&s, 0x6060, 0, v, 1, 0, &tx), OG_OK);
    assert_int_equal(og_co_sdo_download(&s, 0x6060, 0, v, 1, 0, &tx), OG_CO_EBUSY);
    uint8_t buf[4];
    assert_int_equal(og_co_sdo_upload(&s, 0x6061, 0, buf, 4, 0, &tx), OG_CO_EBUSY);
    og_co_frame other = MK(0x582, 8, 0x60, 0x60, 0x60, 0x00, 0, 0, 0, 0);
    assert_int_equal(og_co_sdo_rx(&s, &other, 1, &tx), OG_OK);
    og_co_frame short_frame = MK(0x581, 4, 0x60, 0x60, 0x60, 0x00);
    assert_int_equal(og_co_sdo_rx(&s, &short_frame, 1, &tx), OG_OK);
    assert_true(og_co_sdo_busy(&s));
    /* A client-side abort. */
    og_co_tx_clear(&tx);
    assert_int_equal(og_co_sdo_abort(&s, OG_CO_ABORT_GENERAL, &tx), OG_OK);
    FRAME_IS(&tx.frame[0], 0x601, 8, 0x80, 0x60, 0x60, 0x00, 0x00, 0x00, 0x00, 0x08);
    assert_int_equal(s.err, OG_CO_ESDO_ABORT);
    assert_int_equal(og_co_sdo_rx(&s, &r, 2, &tx), OG_OK); /* the late answer is ignored */
    assert_int_equal(s.status, OG_CO_SDO_FAILED);
}

static void test_abort_codes_have_their_cia301_names(void **state)
{
    (void)state;
    assert_string_equal(og_co_abort_name(0x06090011), "subindex does not exist");
    assert_string_equal(og_co_abort_name(0x06010002), "attempt to write a read-only object");
    assert_string_equal(og_co_abort_name(0x06070010),
                        "data type does not match, length does not match");
    assert_string_equal(og_co_abort_name(0x06090030), "invalid value for parameter");
    assert_string_equal(og_co_abort_name(0x08000022),
                        "data cannot be transferred or stored: device state");
    assert_string_equal(og_co_abort_name(0x05040000), "SDO protocol timed out");
    assert_string_equal(og_co_abort_name(0x12345678), "unknown abort code");
    assert_string_equal(og_co_strerror(OG_CO_ESDO_TIMEOUT), "SDO timeout");
    assert_string_equal(og_co_strerror(OG_EINVAL), "invalid argument");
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

static void test_script_start_checks_sizes_and_an_empty_script_is_done(void **state)
{
    (void)state;
    og_co_sdo s;
    og_co_script r;
    og_co_tx tx = {0};
    og_co_sdo_init(&s, 1, 0);
    const og_co_sdo_write bad[] = {{0x6060, 0, 3, 10}};
    assert_int_equal(og_co_script_start(&r, &s, bad, 1, 0, &tx), OG_EINVAL);
    assert_int_equal(og_co_script_start(&r, &s, bad, 0, 0, &tx), OG_OK);
    assert_int_equal(r.status, OG_CO_SCRIPT_DONE);
    assert_int_equal(tx.n, 0);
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

static void test_a_full_output_buffer_drops_and_counts(void **state)
{
    (void)state;
    og_co_tx tx = {0};
    og_co_frame f;
    og_co_sync_encode(0, &f);
    for (int i = 0; i < OG_CO_TX_MAX; i++) {
        assert_int_equal(og_co_tx_push(&tx, &f), OG_OK);
    }
    assert_int_equal(og_co_tx_push(&tx, &f), OG_CO_ETXFULL);
    assert_int_equal(tx.dropped, 1);
    og_co_tx_clear(&tx);
    assert_int_equal(tx.n, 0);
    assert_int_equal(tx.dropped, 1);
}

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
        cmocka_unit_test(test_nmt_commands_are_cob_0_with_command_and_node_bytes),
        cmocka_unit_test(test_bootup_and_heartbeat_frames_parse_to_node_and_state),
        cmocka_unit_test(test_heartbeat_loss_latches_exactly_at_the_consumer_time_and_not_before),
        cmocka_unit_test(test_sync_is_cob_0x80_without_data_or_with_a_counter_byte),
        cmocka_unit_test(test_emcy_frame_round_trips_little_endian),
        cmocka_unit_test(test_emcy_with_a_code_latches_a_fault_and_code_0000_resets_it),
        cmocka_unit_test(test_rpdo1_target_torque_is_int16_little_endian_on_0x200_plus_node),
        cmocka_unit_test(test_rpdo2_controlword_is_uint16_on_0x300_plus_node),
        cmocka_unit_test(test_tpdo1_carries_position_and_velocity_int32_and_checks_length_and_id),
        cmocka_unit_test(test_tpdo2_carries_statusword_and_signed_mode_display_in_3_bytes),
        cmocka_unit_test(test_pdo_encode_refuses_values_outside_the_mapped_type),
        cmocka_unit_test(test_generic_mapping_packs_bit_fields_lsb_first),
        cmocka_unit_test(test_pdo_configuration_disables_maps_sets_type_and_reenables),
        cmocka_unit_test(test_sdo_expedited_download_of_1_2_3_4_bytes_sends_the_exact_request),
        cmocka_unit_test(test_sdo_expedited_upload_of_1_2_4_bytes_reads_the_indicated_size),
        cmocka_unit_test(test_sdo_segmented_download_of_an_11_byte_string_toggles_each_segment),
        cmocka_unit_test(test_sdo_segmented_upload_of_an_11_byte_string_toggles_each_request),
        cmocka_unit_test(test_sdo_segmented_upload_without_size_ends_at_the_last_segment),
        cmocka_unit_test(test_sdo_abort_from_the_server_fails_with_its_code_and_sends_nothing),
        cmocka_unit_test(test_sdo_timeout_sends_abort_05040000_exactly_at_the_timeout),
        cmocka_unit_test(test_sdo_timeout_restarts_with_every_segment),
        cmocka_unit_test(test_sdo_toggle_error_aborts_with_05030000),
        cmocka_unit_test(test_sdo_unexpected_response_aborts_with_command_or_parameter_code),
        cmocka_unit_test(test_sdo_upload_larger_than_the_buffer_or_than_indicated_aborts),
        cmocka_unit_test(test_sdo_is_one_transfer_at_a_time_and_ignores_other_frames),
        cmocka_unit_test(test_abort_codes_have_their_cia301_names),
        cmocka_unit_test(test_drive_script_is_the_design_sequence_of_34_writes),
        cmocka_unit_test(test_configuration_script_runs_against_a_fake_server_to_the_end),
        cmocka_unit_test(test_configuration_script_stops_at_the_first_abort_and_names_index_sub),
        cmocka_unit_test(test_configuration_script_reports_a_silent_drive_as_a_timeout),
        cmocka_unit_test(test_script_start_checks_sizes_and_an_empty_script_is_done),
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
        cmocka_unit_test(test_a_full_output_buffer_drops_and_counts),
        cmocka_unit_test(test_frame_bits_follow_the_exact_stuffing_formula_which_is_55_plus_10n),
        cmocka_unit_test(test_the_design_set_costs_685_bits_per_1_ms_cycle),
        cmocka_unit_test(test_a_second_per_cycle_tpdo_per_drive_is_refused_above_100_percent),
        cmocka_unit_test(test_load_is_warned_above_80_percent_and_refused_above_100_exactly),
        cmocka_unit_test(test_a_2_ms_period_halves_the_cyclic_load),
    };
    return cmocka_run_group_tests_name("canopen", tests, NULL, NULL);
}
