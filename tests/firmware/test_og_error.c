/* test_og_error.c - names of error codes and constraints, and their range checks. */
#include "og_test.h"

#include <string.h>

#include "firmware/og_error.h"

static void test_every_constraint_has_a_name(void **state)
{
    (void)state;
    for (int c = OG_CONSTRAINT_NONE; c <= OG_CONSTRAINT_ASSEMBLY; c++) {
        assert_string_not_equal(og_constraint_name((enum og_constraint)c), "unknown constraint");
    }
    assert_string_equal(og_constraint_name(OG_CONSTRAINT_JOINT_MAX), "joint range max");
}

/* Out of the table on either side (a negative value through int-sized enums on the host; with
 * -fshort-enums the same unsigned test covers it). */
static void test_constraints_outside_the_table_are_unknown(void **state)
{
    (void)state;
    assert_string_equal(og_constraint_name((enum og_constraint)(OG_CONSTRAINT_ASSEMBLY + 1)),
                        "unknown constraint");
    assert_string_equal(og_constraint_name((enum og_constraint)200), "unknown constraint");
    assert_string_equal(og_constraint_name((enum og_constraint)(-1)), "unknown constraint");
    assert_string_equal(og_strerror(-99), "unknown error");
    assert_string_equal(og_strerror(OG_EFORCE), "force saturated beyond its time budget");
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_every_constraint_has_a_name),
        cmocka_unit_test(test_constraints_outside_the_table_are_unknown),
    };
    return cmocka_run_group_tests_name("og_error", tests, NULL, NULL);
}
