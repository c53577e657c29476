/* test_gcode_corpus.c - the programs of tests/gcode/ (in the shapes CAM post-processors and
 * senders write them: Fusion's LinuxCNC post, FreeCAD Path, pcb2gcode's drill file, a Fanuc-style
 * post, a GRBL sender's file, a helical bore in inches; and programs that must be refused) are
 * interpreted, planned and pre-checked as og-firmware --check does, with config/orthoglide.ini
 * and tests/gcode/corpus.ini (work offsets, the example tool table). Each file says in its first
 * lines what must happen: "expect: ok", or "expect: refused LINE:COLUMN text" (the refusal names
 * that place and contains the text). */
#include "og_test.h"

#include <dirent.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "hal/linux/og_config.h"
#include "hal/linux/og_program.h"

#define DIR_PATH "tests/gcode"

/* The expectation of a file: ok, or the place and text of its refusal. */
typedef struct expect {
    int ok;
    int line, column;
    char text[128];
} expect;

static int read_expect(const char *path, expect *x)
{
    FILE *f = fopen(path, "r");
    char buf[256];
    int found = 0;
    memset(x, 0, sizeof(*x));
    for (int k = 0; f != NULL && k < 3 && fgets(buf, sizeof(buf), f) != NULL && !found; k++) {
        const char *p = strstr(buf, "expect: ");
        if (p == NULL) {
            continue;
        }
        p += strlen("expect: ");
        if (strncmp(p, "ok", 2) == 0) {
            x->ok = 1;
            found = 1;
        } else if (sscanf(p, "refused %d:%d %127[^)\n]", &x->line, &x->column, x->text) == 3) {
            size_t n = strlen(x->text);
            while (n > 0 && x->text[n - 1] == ' ') {
                x->text[--n] = '\0';
            }
            found = 1;
        }
    }
    if (f != NULL) {
        fclose(f);
    }
    return found;
}

static int by_name(const void *a, const void *b)
{
    return strcmp(*(char *const *)a, *(char *const *)b);
}

static void test_every_corpus_program_is_accepted_or_refused_as_it_says(void **state)
{
    (void)state;
    static og_config cfg;
    char err[512];
    og_config_defaults(&cfg);
    assert_int_equal(og_config_load("config/orthoglide.ini", &cfg, err, sizeof(err)), 0);
    if (og_config_load(DIR_PATH "/corpus.ini", &cfg, err, sizeof(err)) != 0) {
        print_error("%s\n", err);
        fail();
    }
    og_gcode_setup gs;
    og_config_gcode_setup(&cfg, &gs);
    assert_int_equal((int)gs.n_tools, 3);

    DIR *d = opendir(DIR_PATH);
    assert_non_null(d);
    char *names[64];
    int n = 0;
    for (struct dirent *de = readdir(d); de != NULL; de = readdir(d)) {
        size_t len = strlen(de->d_name);
        if (len > 4 && strcmp(de->d_name + len - 4, ".ngc") == 0 && n < 64) {
            names[n++] = strdup(de->d_name);
        }
    }
    closedir(d);
    qsort(names, (size_t)n, sizeof(names[0]), by_name);
    int accepted = 0, refused = 0;
    for (int k = 0; k < n; k++) {
        char path[256];
        snprintf(path, sizeof(path), "%s/%s", DIR_PATH, names[k]);
        expect x;
        if (!read_expect(path, &x)) {
            print_error("%s: no \"expect:\" line in its first three lines\n", path);
            fail();
        }
        static og_program prog;
        int rc = og_program_load(&prog, path, &cfg.machine, &gs, 0.685, cfg.max_duration_s, err,
                                 sizeof(err));
        if (x.ok) {
            if (rc != 0) {
                og_program_print_check(stderr, &prog);
                print_error("%s: expected to be accepted: %s\n", path, err);
                fail();
            }
            accepted++;
        } else {
            char place[300];
            snprintf(place, sizeof(place), "%s:%d:%d: ", path, x.line, x.column);
            if (rc != 1 || strncmp(err, place, strlen(place)) != 0 || strstr(err, x.text) == NULL) {
                print_error("%s: expected a refusal at %d:%d with \"%s\"; got %d: %s\n", path,
                            x.line, x.column, x.text, rc, err);
                fail();
            }
            refused++;
        }
        print_message("%-40s %s\n", names[k], rc == 0 ? "accepted" : err + strlen(path) + 1);
        og_program_free(&prog);
        free(names[k]);
    }
    print_message("corpus: %d accepted, %d refused as expected\n", accepted, refused);
    assert_true(accepted >= 6 && refused >= 4);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_every_corpus_program_is_accepted_or_refused_as_it_says),
    };
    return cmocka_run_group_tests_name("gcode-corpus", tests, NULL, NULL);
}
