/* test_co_sdo.c - firmware/co_sdo.c: the SDO client (expedited, segmented, abort, timeout,
 * toggle) against exact request bytes, abort names, the PDO configuration writes, script start. */
#include "og_test.h"

#include <stdbool.h>

#include "firmware/co_sdo.h"

#include "co_test.h"

/* ---- PDO configuration writes ---------------------------------------------------------------- */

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

/* ---- configuration script -------------------------------------------------------------------- */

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

int main(void)
{
    const struct CMUnitTest tests[] = {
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
        cmocka_unit_test(test_script_start_checks_sizes_and_an_empty_script_is_done),
    };
    return cmocka_run_group_tests_name("co_sdo", tests, NULL, NULL);
}
