/* test_og_program.c - part programs from files (hal/linux/og_program.c) and the command lines
 * that use them: og-firmware --check (no CAN), og-firmware --program refusing before the bus is
 * opened, og-sim --program. Runs $OG_BIN/og-firmware and $OG_BIN/og-sim from the repository. */
#include "og_test.h"

#include "hal/linux/og_program.h"

#include <errno.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/wait.h>
#include <unistd.h>

static char out[1 << 20];
static char errtext[16384];

/* Run the program prog of $OG_BIN with args; stdout into out, stderr into errtext. */
static int run(const char *prog, const char *args)
{
    const char *bin = getenv("OG_BIN");
    char errfile[64], cmd[1024];
    snprintf(errfile, sizeof(errfile), "/tmp/og-program-test-%d.err", (int)getpid());
    snprintf(cmd, sizeof(cmd), "%s/%s %s 2>%s", bin ? bin : "build/bin", prog, args, errfile);
    FILE *p = popen(cmd, "r");
    assert_non_null(p);
    size_t n = fread(out, 1, sizeof(out) - 1, p);
    out[n] = '\0';
    int st = pclose(p);
    FILE *e = fopen(errfile, "r");
    n = e ? fread(errtext, 1, sizeof(errtext) - 1, e) : 0;
    errtext[n] = '\0';
    if (e) {
        fclose(e);
    }
    remove(errfile);
    return WIFEXITED(st) ? WEXITSTATUS(st) : -1;
}

static void expect_in(const char *text, const char *needle)
{
    if (strstr(text, needle) == NULL) {
        print_error("'%s' not found in:\n%s\n", needle, text);
        fail();
    }
}

static og_machine machine(void)
{
    og_machine m;
    og_machine_defaults(&m);
    return m;
}

static void test_the_thesis_program_loads_clean_with_its_four_entries(void **st)
{
    (void)st;
    og_machine m = machine();
    og_program p;
    char err[512];
    assert_int_equal(
        og_program_load(&p, "examples/thesis_circle.ngc", &m, NULL, 0.685, 0, err, sizeof(err)), 0);
    assert_int_equal(p.plan.count, 4);
    assert_int_equal(p.n_pauses, 0);
    assert_int_equal(p.rep.n_violations, 0);
    assert_rel(p.rep.duration_s, 0.16593 + 0.5 + 1.5, 1e-4, 0);
    og_program_free(&p);
    assert_int_equal(
        og_program_load(&p, "examples/inch_pause.ngc", &m, NULL, 0, 0, err, sizeof(err)), 0);
    assert_int_equal(p.n_pauses, 1);
    og_program_free(&p);
}

static void test_a_program_error_names_file_line_and_column(void **st)
{
    (void)st;
    og_machine m = machine();
    char path[64], err[512];
    snprintf(path, sizeof(path), "/tmp/og-program-bad-%d.ngc", (int)getpid());
    FILE *f = fopen(path, "w");
    assert_non_null(f);
    fputs("G0 X1\n  G6 X2\n", f);
    fclose(f);
    og_program p;
    assert_int_equal(og_program_load(&p, path, &m, NULL, 0, 0, err, sizeof(err)), 1);
    char want[128];
    snprintf(want, sizeof(want), "%s:2:3: unknown G code G6", path);
    assert_string_equal(err, want);
    assert_int_equal(p.n_blocks, 0);
    og_program_free(&p);
    remove(path);
    assert_true(og_program_load(&p, "/nonexistent/prog.ngc", &m, NULL, 0, 0, err, sizeof(err)) ==
                -ENOENT);
    expect_in(err, "/nonexistent/prog.ngc: cannot read the program");
    og_program_free(&p);
}

static void test_violations_are_kept_with_their_lines(void **st)
{
    (void)st;
    og_machine m = machine();
    og_program p;
    char err[512];
    assert_int_equal(
        og_program_load(&p, "examples/out_of_workspace.ngc", &m, NULL, 0, 0, err, sizeof(err)), 1);
    expect_in(err, "refused by the pre-check: 2 violations");
    assert_int_equal(p.rep.n_violations, 2);
    assert_int_equal(p.rep.violations[0].line, 5);
    assert_int_equal(p.rep.violations[1].line, 7);
    og_program_free(&p);
    /* A bus load above 1 is a violation of its own (line 0). */
    assert_int_equal(
        og_program_load(&p, "examples/thesis_circle.ngc", &m, NULL, 1.2, 0, err, sizeof(err)), 1);
    assert_int_equal(p.rep.violations[0].kind, OG_CHECK_BUS_LOAD);
    og_program_free(&p);
}

static void test_check_prints_duration_peaks_and_exits_0_when_clean(void **st)
{
    (void)st;
    assert_int_equal(run("og-firmware", "--check examples/thesis_circle.ngc"), 0);
    expect_in(out, "examples/thesis_circle.ngc: 4 blocks, 2 motions, 0 pauses, duration 2.1659 s");
    expect_in(out, "peak joint speed");
    expect_in(out, "peak drive force");
    expect_in(out, "bus load            68.5 %");
    expect_in(out, "examples/thesis_circle.ngc: no violation");
}

static void test_check_lists_every_violation_with_its_line_and_exits_1(void **st)
{
    (void)st;
    assert_int_equal(run("og-firmware", "--check examples/out_of_workspace.ngc"), 1);
    expect_in(out, "examples/out_of_workspace.ngc: line 5: workspace max, axis x");
    expect_in(out, "examples/out_of_workspace.ngc: line 7: workspace max, axis x");
    assert_int_equal(run("og-firmware", "--check /nonexistent.ngc"), 1);
    expect_in(errtext, "/nonexistent.ngc: cannot read the program");
}

static void test_program_refused_before_the_bus_is_opened(void **st)
{
    (void)st;
    /* No such interface: a refusal must come first, naming the line. */
    assert_int_equal(run("og-firmware", "--can og-none0 --program examples/out_of_workspace.ngc"),
                     1);
    expect_in(errtext, "refused by the pre-check: 2 violations; nothing moved");
    expect_in(errtext, "examples/out_of_workspace.ngc: line 5: workspace max");
    assert_int_equal(run("og-firmware", "--can og-none0 --program examples/inch_pause.ngc"), 1);
    expect_in(errtext, "examples/inch_pause.ngc: line 5: M0 waits for an operator");
    assert_int_equal(run("og-firmware", "--can og-none0 --path thesis-circle --program x.ngc"), 2);
    /* A clean program gets as far as the bus. */
    assert_int_equal(run("og-firmware", "--can og-none0 --program examples/thesis_circle.ngc"), 1);
    expect_in(errtext, "cannot open the CAN interface og-none0");
}

static void test_og_sim_runs_a_program_and_reports_per_line_errors(void **st)
{
    (void)st;
    assert_int_equal(run("og-sim", "--program examples/thesis_circle.ngc"), 0);
    /* 2.166 s of program and 0.5 s held. */
    expect_in(out, "\"cycles\": 2666");
    expect_in(out, "{\"line\": 10, \"max_joint_error_m\": ");
    assert_int_equal(run("og-sim", "--program examples/out_of_workspace.ngc"), 1);
    expect_in(errtext, "examples/out_of_workspace.ngc: line 7: workspace max, axis x");
    expect_in(errtext, "nothing ran");
    assert_string_equal(out, "");
    assert_int_equal(run("og-sim", "--program examples/inch_pause.ngc"), 0);
    expect_in(out, "\"pauses_resumed\": 1");
}

/* A violation of a program in a work coordinate system names the point in both frames. */
static void test_a_violation_names_machine_and_program_coordinates(void **st)
{
    (void)st;
    og_machine m = machine();
    og_gcode_setup gs;
    og_gcode_setup_defaults(&gs);
    gs.work_offset_m[0][0] = (og_real)-0.1;
    const char *path = "/tmp/og-program-g54.ngc";
    FILE *f = fopen(path, "w");
    assert_non_null(f);
    fputs("G21 G90 G54\nG0 X300 Y0 Z0\nM2\n", f);
    fclose(f);
    og_program p;
    char err[512];
    assert_int_equal(og_program_load(&p, path, &m, &gs, 0, 0, err, sizeof(err)), 1);
    char *buf = NULL;
    size_t len = 0;
    FILE *mem = open_memstream(&buf, &len);
    assert_non_null(mem);
    og_program_print_check(mem, &p);
    fclose(mem);
    /* machine x = 300 - 100 = 200 mm at the failing point is past 182.67 mm: the first failing
     * sample, on its way there. */
    expect_in(buf, "line 2: workspace max, axis x:");
    expect_in(buf, "mm = program X = ");
    char *mx = strstr(buf, "machine x = ");
    char *px = strstr(buf, "program X = ");
    assert_non_null(mx);
    assert_non_null(px);
    assert_float_equal(atof(px + 12) - atof(mx + 12), 100.0, 1e-3);
    free(buf);
    og_program_free(&p);
    remove(path);
}

/* A program longer than the maximum duration is refused with its duration and the limit. */
static void test_a_program_longer_than_the_maximum_is_refused_with_its_duration(void **st)
{
    (void)st;
    og_machine m = machine();
    const char *path = "/tmp/og-program-long.ngc";
    FILE *f = fopen(path, "w");
    assert_non_null(f);
    fputs("G4 P99999\nG4 P99999\nG4 P99999\nM2\n", f);
    fclose(f);
    og_program p;
    char err[512];
    assert_int_equal(og_program_load(&p, path, &m, NULL, 0, 86400, err, sizeof(err)), 1);
    expect_in(err, "refused: the program takes 299997.0 s (83.33 h), more than the maximum "
                   "86400 s ([program] max_duration_s)");
    og_program_free(&p);
    assert_int_equal(og_program_load(&p, path, &m, NULL, 0, 0, err, sizeof(err)), 0);
    og_program_free(&p);
    /* og-firmware --check says it too, and exits 1. */
    char args[256];
    snprintf(args, sizeof(args), "--check %s --config config/orthoglide.ini", path);
    assert_int_equal(run("og-firmware", args), 1);
    expect_in(out, "more than the maximum 86400 s");
    remove(path);
}

static void test_a_long_check_prints_its_progress_and_a_short_one_does_not(void **st)
{
    (void)st;
    og_machine m = machine();
    char path[64], err[512], text[4096];
    snprintf(path, sizeof(path), "/tmp/og-program-progress-%d.ngc", (int)getpid());
    FILE *f = fopen(path, "w");
    assert_non_null(f);
    fputs("G21 G90\n", f);
    for (int k = 0; k < 600; k++) {
        fprintf(f, "G1 X%d Y%d F3000\n", k % 50, (k / 50) % 7);
    }
    fputs("M30\n", f);
    fclose(f);
    /* Progress after 0 s: the first planning step prints the line reached of the last. */
    FILE *pf = tmpfile();
    assert_non_null(pf);
    og_program p;
    assert_int_equal(og_program_load_progress(&p, path, &m, NULL, 0, 0, pf, 0.0, err, sizeof(err)),
                     0);
    og_program_free(&p);
    rewind(pf);
    size_t n = fread(text, 1, sizeof(text) - 1, pf);
    text[n] = '\0';
    fclose(pf);
    char want[128];
    snprintf(want, sizeof(want), "%s: planned 2 of 602 lines...\n", path);
    expect_in(text, want);
    /* Not after a day: nothing. */
    pf = tmpfile();
    assert_non_null(pf);
    assert_int_equal(
        og_program_load_progress(&p, path, &m, NULL, 0, 0, pf, 86400.0, err, sizeof(err)), 0);
    og_program_free(&p);
    assert_int_equal(ftell(pf), 0);
    fclose(pf);
    remove(path);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_a_long_check_prints_its_progress_and_a_short_one_does_not),
        cmocka_unit_test(test_the_thesis_program_loads_clean_with_its_four_entries),
        cmocka_unit_test(test_a_program_error_names_file_line_and_column),
        cmocka_unit_test(test_violations_are_kept_with_their_lines),
        cmocka_unit_test(test_check_prints_duration_peaks_and_exits_0_when_clean),
        cmocka_unit_test(test_check_lists_every_violation_with_its_line_and_exits_1),
        cmocka_unit_test(test_program_refused_before_the_bus_is_opened),
        cmocka_unit_test(test_og_sim_runs_a_program_and_reports_per_line_errors),
        cmocka_unit_test(test_a_violation_names_machine_and_program_coordinates),
        cmocka_unit_test(test_a_program_longer_than_the_maximum_is_refused_with_its_duration),
    };
    return cmocka_run_group_tests_name("og_program", tests, NULL, NULL);
}
