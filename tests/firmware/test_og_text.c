/* test_og_text.c - the core's bounded text builder: integers, hexadecimal codes, reals, and the
 * truncation that keeps the full length. */
#include "og_test.h"

#include <string.h>

#include "firmware/og_text.h"

static void test_hex_codes_have_their_digits_and_prefix(void **state)
{
    (void)state;
    char buf[64];
    og_sbuf b;
    og_sb_init(&b, buf, sizeof(buf));
    og_sb_puthex(&b, 0x2310, 4);
    og_sb_putc(&b, ' ');
    og_sb_puthex(&b, 0x37, 4);
    og_sb_putc(&b, ' ');
    og_sb_puthex(&b, 0x06090030u, 8);
    og_sb_putc(&b, ' ');
    og_sb_puthex(&b, 0xABCDEF12u, 2);
    og_sb_putc(&b, ' ');
    og_sb_puthex(&b, 0, 1);
    assert_string_equal(buf, "0x2310 0x0037 0x06090030 0xABCDEF12 0x0");
}

static void test_integers_and_reals_read_back(void **state)
{
    (void)state;
    char buf[128];
    og_sbuf b;
    og_sb_init(&b, buf, sizeof(buf));
    og_sb_puti(&b, -42);
    og_sb_putc(&b, ' ');
    og_sb_putu(&b, 18446744073709551615u);
    og_sb_putc(&b, ' ');
    og_sb_putr(&b, OG_R(0.18267));
    og_sb_putc(&b, ' ');
    og_sb_putr(&b, OG_R(4096.5));
    og_sb_putc(&b, ' ');
    og_sb_putr(&b, OG_R(0.0001));
    og_sb_putc(&b, ' ');
    og_sb_putr(&b, OG_R(-812.25));
    og_sb_putc(&b, ' ');
    og_sb_putr(&b, OG_R(8589934592.0)); /* 2^33: the upper half of the conversion */
    assert_string_equal(buf, "-42 18446744073709551615 0.18267 4096.5 0.0001 -812.25 8589934592");
}

static void test_truncated_text_is_terminated_and_counts_its_full_length(void **state)
{
    (void)state;
    char buf[8];
    og_sbuf b;
    og_sb_init(&b, buf, sizeof(buf));
    og_sb_puts(&b, "drive node ");
    og_sb_puthex(&b, 0x6060, 4);
    assert_int_equal(strlen(buf), 7);
    assert_string_equal(buf, "drive n");
    assert_int_equal(b.len, strlen("drive node 0x6060"));
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_hex_codes_have_their_digits_and_prefix),
        cmocka_unit_test(test_integers_and_reals_read_back),
        cmocka_unit_test(test_truncated_text_is_terminated_and_counts_its_full_length),
    };
    return cmocka_run_group_tests_name("og_text", tests, NULL, NULL);
}
