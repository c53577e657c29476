/* test_og_kin.c - the og-kin command line: outputs against hand-computed values and the core,
 * exit status 1 with a one-line reason for every bad input. Runs $OG_BIN/og-kin. */
#include "og_test.h"

#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/wait.h>

static char out[1 << 20];
static char errtext[4096];

/* Run og-kin with args; stdout into out, stderr into errtext; returns the exit status. */
static int og_kin(const char *args)
{
    const char *bin = getenv("OG_BIN");
    char cmd[1024];
    snprintf(cmd, sizeof(cmd), "%s/og-kin %s 2>/tmp/og-kin-test.err", bin ? bin : "build/bin",
             args);
    FILE *p = popen(cmd, "r");
    assert_non_null(p);
    size_t n = fread(out, 1, sizeof(out) - 1, p);
    out[n] = '\0';
    int st = pclose(p);
    FILE *e = fopen("/tmp/og-kin-test.err", "r");
    n = e ? fread(errtext, 1, sizeof(errtext) - 1, e) : 0;
    errtext[n] = '\0';
    if (e) {
        fclose(e);
    }
    remove("/tmp/og-kin-test.err");
    return WIFEXITED(st) ? WEXITSTATUS(st) : -1;
}

/* Expect failure (exit 1) and one stderr line containing needle. */
static void expect_rejected(const char *args, const char *needle)
{
    int rc = og_kin(args);
    if (rc != 1 || strstr(errtext, needle) == NULL || strchr(errtext, '\n') != strrchr(errtext, '\n')) {
        print_error("og-kin %s: exit %d, stderr '%s', expected exit 1 and one line with '%s'\n",
                    args, rc, errtext, needle);
        fail();
    }
    assert_string_equal(out, "");
}

static void test_mgi_at_isotropic_pose_prints_leg_length(void **state)
{
    (void)state;
    double q[3];
    assert_int_equal(og_kin("mgi 0 0 0"), 0);
    assert_int_equal(sscanf(out, "%lf %lf %lf", &q[0], &q[1], &q[2]), 3);
    for (int i = 0; i < 3; i++) {
        assert_near(q[i], 0.775, OG_TOL(1e-15, 1e-7));
    }
}

static void test_mgd_of_mgi_output_round_trips(void **state)
{
    (void)state;
    double q[3], p[3];
    assert_int_equal(og_kin("mgi 0.1 -0.2 0.05"), 0);
    assert_int_equal(sscanf(out, "%lf %lf %lf", &q[0], &q[1], &q[2]), 3);
    /* %.17g output parses back to the same doubles. */
    char args[256];
    snprintf(args, sizeof(args), "mgd %.17g %.17g %.17g", q[0], q[1], q[2]);
    assert_int_equal(og_kin(args), 0);
    assert_int_equal(sscanf(out, "%lf %lf %lf", &p[0], &p[1], &p[2]), 3);
    assert_near(p[0], 0.1, OG_TOL(1e-12, 4e-6));
    assert_near(p[1], -0.2, OG_TOL(1e-12, 4e-6));
    assert_near(p[2], 0.05, OG_TOL(1e-12, 4e-6));
}

static void test_jac_at_isotropic_pose_prints_identity_rows(void **state)
{
    (void)state;
    double j[9];
    assert_int_equal(og_kin("jac 0 0 0"), 0);
    assert_int_equal(sscanf(out, "%lf %lf %lf\n%lf %lf %lf\n%lf %lf %lf", &j[0], &j[1], &j[2],
                            &j[3], &j[4], &j[5], &j[6], &j[7], &j[8]),
                     9);
    for (int i = 0; i < 9; i++) {
        assert_near(j[i], i % 4 == 0 ? 1.0 : 0.0, OG_TOL(1e-15, 1e-7));
    }
}

static void test_dyn_at_rest_at_isotropic_pose_is_the_weight_on_z(void **state)
{
    (void)state;
    double f[3];
    /* At rest, J = I: carriage 15 + half of each leg 2 on z, platform 20 + the other halves
     * 3 x 2 = 6: 43 kg x 9.81 m/s^2 = 421.83 N on z, nothing on x and y. */
    assert_int_equal(og_kin("dyn 0.775 0.775 0.775 0 0 0 0 0 0"), 0);
    assert_int_equal(sscanf(out, "%lf %lf %lf", &f[0], &f[1], &f[2]), 3);
    assert_near(f[0], 0, OG_TOL(1e-9, 1e-3));
    assert_near(f[1], 0, OG_TOL(1e-9, 1e-3));
    assert_near(f[2], 421.83, OG_TOL(1e-9, 1e-3));
}

static void test_path_thesis_circle_prints_the_csv_at_the_servo_period(void **state)
{
    (void)state;
    assert_int_equal(og_kin("path thesis-circle"), 0);
    const char *header = "t_s,px_m,py_m,pz_m,q1_m,q2_m,q3_m,qd1_m_s,qd2_m_s,qd3_m_s,qdd1_m_s2,"
                         "qdd2_m_s2,qdd3_m_s2,force1_n,force2_n,force3_n";
    assert_true(strncmp(out, header, strlen(header)) == 0);
    int lines = 0;
    for (const char *c = out; *c; c++) {
        lines += *c == '\n';
    }
    assert_int_equal(lines, 1 + 1501); /* 0 .. 1.5 s every 1 ms */
    double t, px, py, pz;
    const char *row1 = strchr(out, '\n') + 1;
    assert_int_equal(sscanf(row1, "%lf,%lf,%lf,%lf", &t, &px, &py, &pz), 4);
    assert_near(t, 0, 0);
    assert_near(px, -0.0669 + 0.15, OG_TOL(1e-12, 1e-6));
    assert_near(py, -0.0669, OG_TOL(1e-12, 1e-6));
    assert_near(pz, -0.0669, OG_TOL(1e-12, 1e-6));
}

static void test_out_of_workspace_and_unreachable_inputs_exit_1_with_a_reason(void **state)
{
    (void)state;
    expect_rejected("mgi 0 0.3 0", "workspace max on y");
    expect_rejected("mgi 0 -0.4 0", "workspace min on y");
    expect_rejected("jac 0.5 0 0", "workspace max on x");
    expect_rejected("mgd 2 2 2", "joint range max on x");
    expect_rejected("mgd 0.96 0.96 0.96", "unreachable");
    expect_rejected("dyn 0.1 0.775 0.775 0 0 0 0 0 0", "joint range min on x");
}

static void test_malformed_command_lines_exit_1_naming_the_argument(void **state)
{
    (void)state;
    expect_rejected("mgi 0 abc 0", "argument 2 'abc'");
    expect_rejected("mgi 0 0", "takes 3 numbers");
    expect_rejected("path square", "unknown path 'square'");
    expect_rejected("frobnicate", "unknown command 'frobnicate'");
    expect_rejected("--config /nonexistent.ini mgi 0 0 0", "/nonexistent.ini: cannot open");
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_mgi_at_isotropic_pose_prints_leg_length),
        cmocka_unit_test(test_mgd_of_mgi_output_round_trips),
        cmocka_unit_test(test_jac_at_isotropic_pose_prints_identity_rows),
        cmocka_unit_test(test_dyn_at_rest_at_isotropic_pose_is_the_weight_on_z),
        cmocka_unit_test(test_path_thesis_circle_prints_the_csv_at_the_servo_period),
        cmocka_unit_test(test_out_of_workspace_and_unreachable_inputs_exit_1_with_a_reason),
        cmocka_unit_test(test_malformed_command_lines_exit_1_naming_the_argument),
    };
    return cmocka_run_group_tests_name("og-kin", tests, NULL, NULL);
}
