/* test_config.c - the INI loader: the shipped file equals the defaults, every key is read with
 * its unit, and every bad input is refused with file, line, key and value, changing nothing. */
#include "og_test.h"

#include <errno.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <unistd.h>

#include "hal/linux/og_config.h"

static char path[64];

/* Write text to a fresh temporary INI file; its name is left in path. */
static const char *write_ini(const char *text)
{
    strcpy(path, "/tmp/og-test-config-XXXXXX");
    int fd = mkstemp(path);
    assert_true(fd >= 0);
    FILE *f = fdopen(fd, "w");
    assert_non_null(f);
    fputs(text, f);
    fclose(f);
    return path;
}

/* Load text over the defaults, expect failure with every needle in the message and the
 * configuration unchanged. */
static void expect_refused(const char *text, const char *const needles[])
{
    og_config c, before;
    char err[512] = "";
    og_config_defaults(&c);
    before = c;
    const char *p = write_ini(text);
    int rc = og_config_load(p, &c, err, sizeof(err));
    unlink(p);
    if (rc != -EINVAL) {
        print_error("expected -EINVAL, got %d (%s) for:\n%s\n", rc, err, text);
        fail();
    }
    assert_true(strncmp(err, p, strlen(p)) == 0);
    for (int i = 0; needles[i] != NULL; i++) {
        if (strstr(err, needles[i]) == NULL) {
            print_error("message '%s' lacks '%s'\n", err, needles[i]);
            fail();
        }
    }
    assert_memory_equal(&c, &before, sizeof(c));
}

static void test_shipped_config_sets_every_key_to_the_builtin_default(void **state)
{
    (void)state;
    og_config c, d;
    char err[512];
    og_config_defaults(&d);
    og_config_defaults(&c);
    assert_int_equal(og_config_load("config/orthoglide.ini", &c, err, sizeof(err)), 0);

    FILE *f = fopen("config/orthoglide.ini", "r");
    assert_non_null(f);
    static char text[16384];
    size_t n = fread(text, 1, sizeof(text) - 1, f);
    text[n] = '\0';
    fclose(f);
    for (size_t k = 0; k < og_config_key_count(); k++) {
        const char *section;
        const char *name = og_config_key(k, &section, NULL);
        char needle[128];
        snprintf(needle, sizeof(needle), "\n%s = ", name);
        if (strstr(text, needle) == NULL) {
            print_error("config/orthoglide.ini does not set [%s] %s\n", section, name);
            fail();
        }
    }

    const og_real *a = (const og_real *)&c.machine, *b = (const og_real *)&d.machine;
    for (size_t i = 0; i < sizeof(og_machine) / sizeof(og_real); i++) {
        assert_rel(a[i], b[i], OG_TOL(1e-15, 1e-7), 1e-12);
    }
    for (int i = 0; i < 3; i++) {
        assert_rel(c.circle.centre_m[i], d.circle.centre_m[i], OG_TOL(1e-15, 1e-7), 1e-12);
    }
    assert_rel(c.circle.radius_m, d.circle.radius_m, OG_TOL(1e-15, 1e-7), 1e-12);
    assert_rel(c.circle.sweep_rad, d.circle.sweep_rad, OG_TOL(1e-15, 1e-7), 1e-12);
    assert_rel(c.circle.t_f_s, d.circle.t_f_s, OG_TOL(1e-15, 1e-7), 1e-12);
    assert_rel(c.omega_rad_s, d.omega_rad_s, 0, 1);
    assert_rel(c.sat_budget_s, d.sat_budget_s, OG_TOL(1e-15, 1e-7), 1);
}

static void test_per_axis_keys_take_one_or_three_values_and_units_convert(void **state)
{
    (void)state;
    og_config c;
    char err[512];
    og_config_defaults(&c);
    const char *p = write_ini("[dynamics]\ncoulomb_n = 25\nviscous_n_s_m = 10, 20, 30\n"
                              "[drive]\nencoder_inc_per_mm = 1000\n"
                              "[servo]\nperiod_us = 500\n"
                              "[path.thesis_circle]\nsweep_deg = 90\n");
    int rc = og_config_load(p, &c, err, sizeof(err));
    unlink(p);
    assert_int_equal(rc, 0);
    for (int i = 0; i < 3; i++) {
        assert_near(c.machine.coulomb_n[i], 25, 0);
        assert_near(c.machine.viscous_n_s_m[i], 10 * (i + 1), 0);
    }
    assert_near(c.machine.encoder_inc_per_m, 1e6, 0);
    assert_near(c.machine.servo_period_s, 5e-4, OG_TOL(1e-18, 1e-10));
    assert_near(c.circle.sweep_rad, 3.14159265358979 / 2, OG_TOL(1e-12, 1e-6));
}

static void test_safe_stop_keys_take_per_axis_bounds_and_whole_number_flags(void **state)
{
    (void)state;
    og_config c;
    char err[512];
    og_config_defaults(&c);
    assert_int_equal(c.stop_force_max_permille[2], 400);
    const char *p = write_ini("[servo]\nstop_force_max_permille = 300\nstop_zero_torque = 1 1 0\n");
    int rc = og_config_load(p, &c, err, sizeof(err));
    unlink(p);
    assert_int_equal(rc, 0);
    og_servo_config s;
    og_config_servo(&c, &s);
    for (int i = 0; i < 3; i++) {
        assert_near(c.stop_force_max_permille[i], 300, 0);
        assert_near(s.stop_force_max_n[i], 450, OG_TOL(1e-12, 1e-4)); /* of 1500 N */
        assert_int_equal(s.stop_zero[i], i < 2);
    }
    expect_refused("[servo]\nstop_zero_torque = 0 0.5 1\n",
                   (const char *const[]){"stop_zero_torque", "whole number", NULL});
    expect_refused("[servo]\nstop_zero_torque = 2\n",
                   (const char *const[]){"stop_zero_torque", "out of range [0, 1]", NULL});
}

static void test_missing_file_is_refused_with_its_name(void **state)
{
    (void)state;
    og_config c, before;
    char err[512];
    og_config_defaults(&c);
    before = c;
    assert_int_equal(og_config_load("/nonexistent/og.ini", &c, err, sizeof(err)), -ENOENT);
    assert_non_null(strstr(err, "/nonexistent/og.ini: cannot open"));
    assert_memory_equal(&c, &before, sizeof(c));
}

static void test_unknown_key_is_refused_with_line_key_and_value(void **state)
{
    (void)state;
    expect_refused("[geometry]\nleg_length_m = 0.775\nleg_lenght_m = 0.8\n",
                   (const char *const[]){":3:", "[geometry]", "leg_lenght_m", "'0.8'",
                                         "unknown key", NULL});
}

static void test_unknown_section_is_refused(void **state)
{
    (void)state;
    expect_refused("[geometry]\nleg_length_m = 0.775\n[geometry2]\nx = 1\n",
                   (const char *const[]){":4:", "[geometry2]", "unknown section", NULL});
}

static void test_bad_number_is_refused(void **state)
{
    (void)state;
    expect_refused("[dynamics]\nplatform_mass_kg = 20kg\n",
                   (const char *const[]){":2:", "platform_mass_kg", "'20kg'", "not a number", NULL});
    expect_refused("[dynamics]\nplatform_mass_kg = nan\n",
                   (const char *const[]){":2:", "'nan'", "not a number", NULL});
    expect_refused("[dynamics]\nplatform_mass_kg =\n",
                   (const char *const[]){":2:", "no value", NULL});
}

static void test_out_of_range_value_is_refused_with_the_range(void **state)
{
    (void)state;
    expect_refused("\n[drive]\nforce_max_permille = 40000\n",
                   (const char *const[]){":3:", "force_max_permille", "'40000'", "out of range",
                                         "32767", NULL});
    expect_refused("[joints]\nqd_max_m_s = 1.2 -1 1.2\n",
                   (const char *const[]){":2:", "qd_max_m_s", "out of range", NULL});
}

static void test_wrong_count_and_duplicate_keys_are_refused(void **state)
{
    (void)state;
    expect_refused("[joints]\nq_min_m = 0.3 0.3\n",
                   (const char *const[]){":2:", "q_min_m", "one or three", NULL});
    expect_refused("[geometry]\nleg_length_m = 0.7 0.8\n",
                   (const char *const[]){":2:", "expects one number", NULL});
    expect_refused("[servo]\nomega_rad_s = 50\nomega_rad_s = 60\n",
                   (const char *const[]){":3:", "omega_rad_s", "duplicate key", NULL});
}

static void test_syntax_error_is_refused_with_its_line(void **state)
{
    (void)state;
    expect_refused("[servo]\nomega_rad_s = 50\nthis line has no equals sign\n",
                   (const char *const[]){":3:", "syntax error", NULL});
}

static void test_inconsistent_machine_is_refused_naming_the_field(void **state)
{
    (void)state;
    expect_refused("[joints]\nq_min_m = 0.9\nq_max_m = 0.5\n",
                   (const char *const[]){"q_min_m", "inconsistent", NULL});
    /* A thesis circle leaving the workspace is not a legal path. */
    expect_refused("[path.thesis_circle]\nradius_m = 0.4\n",
                   (const char *const[]){"[path.thesis_circle]", "outside the workspace", NULL});
}

/* What the fixed-point servo path cannot hold is refused in the fixed build, named, the config
 * unchanged; the other builds take it. */
static void test_values_beyond_the_fixed_point_formats_are_refused_in_the_fixed_build(void **state)
{
    (void)state;
    const char *text = "[drive]\nrated_force_n = 15000\n"; /* a 45 000 N drive limit */
#ifdef OG_REAL_FIXED
    expect_refused(text, (const char *const[]){"the control law", "32768 N", "fixed-point", NULL});
#else
    og_config c;
    char err[512] = "";
    og_config_defaults(&c);
    const char *p = write_ini(text);
    const int rc = og_config_load(p, &c, err, sizeof(err));
    unlink(p);
    assert_int_equal(rc, 0);
    assert_near(c.machine.rated_force_n, 15000, 0);
#endif
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_shipped_config_sets_every_key_to_the_builtin_default),
        cmocka_unit_test(test_per_axis_keys_take_one_or_three_values_and_units_convert),
        cmocka_unit_test(test_safe_stop_keys_take_per_axis_bounds_and_whole_number_flags),
        cmocka_unit_test(test_missing_file_is_refused_with_its_name),
        cmocka_unit_test(test_unknown_key_is_refused_with_line_key_and_value),
        cmocka_unit_test(test_unknown_section_is_refused),
        cmocka_unit_test(test_bad_number_is_refused),
        cmocka_unit_test(test_out_of_range_value_is_refused_with_the_range),
        cmocka_unit_test(test_wrong_count_and_duplicate_keys_are_refused),
        cmocka_unit_test(test_syntax_error_is_refused_with_its_line),
        cmocka_unit_test(test_inconsistent_machine_is_refused_naming_the_field),
        cmocka_unit_test(test_values_beyond_the_fixed_point_formats_are_refused_in_the_fixed_build),
    };
    return cmocka_run_group_tests_name("config", tests, NULL, NULL);
}
