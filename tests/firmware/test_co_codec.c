/* test_co_codec.c - firmware/co_codec.c: NMT, heartbeat, SYNC and EMCY frame bytes against
 * hand-written frames, PDO mapping round trips and range checks, the output buffer. */
#include "og_test.h"

#include <stdbool.h>

#include "firmware/co_codec.h"

#include "co_test.h"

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

/* Random mappings (1..8 entries of 1..32 bits, up to 64 in all, fields across bit 32 among
 * them) and values at and between their ends: the frame's bytes are those of a bit-by-bit
 * packing written here (bit j of the value at bit off + j of the data, least significant
 * first), and decoding gives the values back, whatever the bytes past the frame's length hold;
 * one past either end is refused. */
static void test_pdo_packing_equals_a_bit_by_bit_reference_over_random_mappings(void **state)
{
    (void)state;
    uint32_t seed = 12345u;
    long across = 0;
    for (int trial = 0; trial < 2000; trial++) {
        og_co_pdo_map m = {.name = "rand", .dir = OG_CO_TPDO, .num = 1, .cob_base = 0x180,
                           .trans_type = 1};
        unsigned total = 0;
        while (m.n_entries < OG_CO_MAX_ENTRIES) {
            seed = seed * 1103515245u + 12345u;
            const unsigned bits = 1u + (seed >> 16) % 32u;
            if (total + bits > 64) {
                break;
            }
            seed = seed * 1103515245u + 12345u;
            m.entry[m.n_entries].index = 0x2000;
            m.entry[m.n_entries].sub = m.n_entries;
            m.entry[m.n_entries].bits = (uint8_t)bits;
            m.entry[m.n_entries].is_signed = ((seed >> 16) & 1u) != 0;
            across += total < 32 && total + bits > 32;
            total += bits;
            m.n_entries++;
        }
        assert_int_equal(og_co_pdo_check(&m), OG_OK);
        int64_t in[OG_CO_MAX_ENTRIES], out[OG_CO_MAX_ENTRIES];
        uint8_t want[8] = {0};
        unsigned off = 0;
        for (unsigned i = 0; i < m.n_entries; i++) {
            const og_co_map_entry *e = &m.entry[i];
            const int64_t lo = e->is_signed ? -((int64_t)1 << (e->bits - 1)) : 0;
            const int64_t hi = e->is_signed ? ((int64_t)1 << (e->bits - 1)) - 1
                                            : ((int64_t)1 << e->bits) - 1;
            seed = seed * 1103515245u + 12345u;
            const unsigned pick = (seed >> 16) % 4u;
            seed = seed * 1103515245u + 12345u;
            const uint64_t r = ((uint64_t)seed << 16) ^ (seed >> 3);
            in[i] = pick == 0 ? lo : (pick == 1 ? hi : lo + (int64_t)(r % (uint64_t)(hi - lo + 1)));
            for (unsigned j = 0; j < e->bits; j++) {
                const unsigned bit = (unsigned)(((uint64_t)in[i] >> j) & 1u);
                want[(off + j) / 8] |= (uint8_t)(bit << ((off + j) % 8));
            }
            off += e->bits;
        }
        og_co_frame f;
        assert_int_equal(og_co_pdo_encode(&m, 5, in, &f), OG_OK);
        assert_int_equal(f.id, 0x185);
        assert_int_equal(f.len, (total + 7) / 8);
        assert_memory_equal(f.data, want, f.len);
        /* The bytes past the length are not the PDO's: whatever a driver left there. */
        memset(&f.data[f.len], 0xA5, sizeof f.data - f.len);
        assert_int_equal(og_co_pdo_decode(&m, 5, &f, out), OG_OK);
        assert_memory_equal(out, in, m.n_entries * sizeof in[0]);
        memset(&f.data[f.len], 0, sizeof f.data - f.len);
        /* One past an end of the first entry: refused, the frame untouched. */
        const og_co_frame before = f;
        const og_co_map_entry *e0 = &m.entry[0];
        const int64_t keep = in[0];
        in[0] = e0->is_signed ? ((int64_t)1 << (e0->bits - 1)) : ((int64_t)1 << e0->bits);
        assert_int_equal(og_co_pdo_encode(&m, 5, in, &f), OG_CO_EVALUE);
        in[0] = e0->is_signed ? -((int64_t)1 << (e0->bits - 1)) - 1 : -1;
        assert_int_equal(og_co_pdo_encode(&m, 5, in, &f), OG_CO_EVALUE);
        in[0] = keep;
        assert_memory_equal(&f, &before, sizeof f);
    }
    assert_true(across > 200);
}

/* ---- output buffer --------------------------------------------------------------------------- */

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

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_nmt_commands_are_cob_0_with_command_and_node_bytes),
        cmocka_unit_test(test_bootup_and_heartbeat_frames_parse_to_node_and_state),
        cmocka_unit_test(test_sync_is_cob_0x80_without_data_or_with_a_counter_byte),
        cmocka_unit_test(test_emcy_frame_round_trips_little_endian),
        cmocka_unit_test(test_rpdo1_target_torque_is_int16_little_endian_on_0x200_plus_node),
        cmocka_unit_test(test_rpdo2_controlword_is_uint16_on_0x300_plus_node),
        cmocka_unit_test(test_tpdo1_carries_position_and_velocity_int32_and_checks_length_and_id),
        cmocka_unit_test(test_tpdo2_carries_statusword_and_signed_mode_display_in_3_bytes),
        cmocka_unit_test(test_pdo_encode_refuses_values_outside_the_mapped_type),
        cmocka_unit_test(test_generic_mapping_packs_bit_fields_lsb_first),
        cmocka_unit_test(test_pdo_packing_equals_a_bit_by_bit_reference_over_random_mappings),
        cmocka_unit_test(test_a_full_output_buffer_drops_and_counts),
    };
    return cmocka_run_group_tests_name("co_codec", tests, NULL, NULL);
}
