/* og_program.c - a part program from a file: read, interpreted, planned, pre-checked. */
#include "hal/linux/og_program.h"

#include <errno.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>
#include <unistd.h>

#include "firmware/gcode_expr.h"
#include "firmware/gcode_flow.h"
#include "hal/linux/og_report.h"

/* The whole file into a heap buffer (*len bytes, NUL-terminated). */
static int read_file(const char *path, char **text, size_t *len, char *err, size_t n)
{
    FILE *f = fopen(path, "rb");
    if (f == NULL) {
        int e = errno;
        snprintf(err, n, "%s: cannot read the program: %s", path, strerror(e));
        return -e;
    }
    char *buf = malloc(OG_PROGRAM_MAX_BYTES + 1);
    if (buf == NULL) {
        fclose(f);
        snprintf(err, n, "%s: out of memory", path);
        return -ENOMEM;
    }
    size_t got = fread(buf, 1, OG_PROGRAM_MAX_BYTES + 1, f);
    int bad = ferror(f);
    fclose(f);
    if (bad) {
        free(buf);
        snprintf(err, n, "%s: read error", path);
        return -EIO;
    }
    if (got > OG_PROGRAM_MAX_BYTES) {
        free(buf);
        snprintf(err, n, "%s: longer than %zu bytes", path, OG_PROGRAM_MAX_BYTES);
        return -EFBIG;
    }
    buf[got] = '\0';
    *text = buf;
    *len = got;
    return 0;
}

/* Least interval between two progress lines (s). */
#define PROGRESS_INTERVAL_S 0.25

/* The progress printer's state (og_check_progress_fn's ctx). */
typedef struct progress {
    FILE *f;
    const char *path;
    double t0_s, after_s, last_s;
    int tty, printed;
} progress;

static double mono_s(void)
{
    struct timespec ts;
    clock_gettime(CLOCK_MONOTONIC, &ts);
    return (double)ts.tv_sec + 1e-9 * (double)ts.tv_nsec;
}

/* og_check_progress_fn: a line once after_s have passed, then at most every PROGRESS_INTERVAL_S. */
static void progress_line(void *ctx, int phase, int line, int last_line)
{
    progress *pr = ctx;
    double now = mono_s();
    if (now - pr->t0_s < pr->after_s || (pr->printed && now - pr->last_s < PROGRESS_INTERVAL_S)) {
        return;
    }
    fprintf(pr->f, "%s%s: %s %d of %d lines...%s", pr->tty ? "\r" : "", pr->path,
            phase == 0 ? "planned" : "checked", line, last_line, pr->tty ? "" : "\n");
    fflush(pr->f);
    pr->last_s = now;
    pr->printed = 1;
}

int og_program_load(og_program *p, const char *path, const og_machine *m,
                    const og_gcode_setup *setup, double bus_load, double max_duration_s, char *err,
                    size_t n)
{
    return og_program_load_progress(p, path, m, setup, bus_load, max_duration_s, stderr, 1.0, err,
                                    n);
}

int og_program_load_progress(og_program *p, const char *path, const og_machine *m,
                             const og_gcode_setup *setup, double bus_load, double max_duration_s,
                             FILE *progress_f, double after_s, char *err, size_t n)
{
    const double t_start = mono_s();
    memset(p, 0, sizeof(*p));
    p->path = path;
    p->machine = m;
    og_check_report_init(&p->rep);
    char *text = NULL;
    size_t len = 0;
    int rc = read_file(path, &text, &len, err, n);
    if (rc != 0) {
        return rc;
    }
    /* Interpreted twice: counted (a canned cycle or a loop can give many blocks a line), then
     * into an array of that size; and the END the planner appends. */
    og_gcode_error ge;
    size_t max_blocks = 0;
    /* LinuxCNC's parameters #1..#5399 and named ones, O-word flow: both passes start from the
     * same (zero) parameters. */
    og_real *num = calloc(OG_GEXPR_MAX_NUMBERED, sizeof(*num));
    og_gcode_params *params = calloc(1, sizeof(*params));
    og_gflow_work *flow = calloc(1, sizeof(*flow));
    if (num == NULL || params == NULL || flow == NULL) {
        free(num);
        free(params);
        free(flow);
        free(text);
        snprintf(err, n, "%s: out of memory", path);
        return -ENOMEM;
    }
    og_gexpr_params_init(params, num, OG_GEXPR_MAX_NUMBERED);
    rc = og_gcode_parse_full(text, len, NULL, setup, params, flow, NULL, 0, &max_blocks, &ge);
    if (rc == OG_OK) {
        p->blocks = calloc(max_blocks > 0 ? max_blocks : 1, sizeof(*p->blocks));
        p->entries = NULL; /* sized below, with the blending's */
        if (p->blocks == NULL) {
            free(num);
            free(params);
            free(flow);
            free(text);
            snprintf(err, n, "%s: out of memory", path);
            return -ENOMEM;
        }
        og_gexpr_params_init(params, num, OG_GEXPR_MAX_NUMBERED);
        rc = og_gcode_parse_full(text, len, NULL, setup, params, flow, p->blocks, max_blocks,
                                 &p->n_blocks, &ge);
    }
    free(num);
    free(params);
    free(flow);
    free(text);
    if (rc != OG_OK) {
        if (ge.line > 0 && ge.column > 0) {
            snprintf(err, n, "%s:%d:%d: %s", path, ge.line, ge.column, ge.detail);
        } else if (ge.line > 0) {
            snprintf(err, n, "%s:%d: %s", path, ge.line, ge.detail);
        } else {
            snprintf(err, n, "%s: %s", path, ge.detail[0] ? ge.detail : "cannot interpret");
        }
        return 1;
    }
    /* Blending (G64 runs): a corner's blend is an entry more, and the profiles' knots. */
    size_t n_blend = 0, run = 0, longest = 0;
    for (size_t k = 0; k < p->n_blocks; k++) {
        const og_gcode_block *b = &p->blocks[k];
        const int g64 =
            (b->kind == OG_GCODE_LINE || b->kind == OG_GCODE_ARC) && b->aux.path_mode == 64;
        run = g64 ? run + 1 : 0;
        n_blend += g64 ? 1 : 0;
        longest = run > longest ? run : longest;
    }
    const size_t n_entries = max_blocks + 1 + n_blend;
    p->entries = calloc(n_entries, sizeof(*p->entries));
    if (p->entries == NULL) {
        snprintf(err, n, "%s: out of memory", path);
        return -ENOMEM;
    }
    og_plan_init(&p->plan, p->entries, n_entries);
    if (n_blend > 1) {
        const size_t nk = og_blend_knots_bound(n_blend);
        p->knots = calloc(nk, sizeof(*p->knots));
        p->pieces = calloc(2 * longest + 2, sizeof(*p->pieces));
        p->qp = calloc(nk, sizeof(*p->qp));
        p->qpp = calloc(nk, sizeof(*p->qpp));
        p->vlim = calloc(nk, sizeof(*p->vlim));
        if (p->knots == NULL || p->pieces == NULL || p->qp == NULL || p->qpp == NULL ||
            p->vlim == NULL) {
            snprintf(err, n, "%s: out of memory (blending %zu moves)", path, n_blend);
            return -ENOMEM;
        }
        og_blend_work w = {p->qp, p->qpp, p->vlim, nk};
        og_plan_set_blend(&p->plan, p->knots, nk, &w, p->pieces, 2 * longest + 2);
#ifdef OG_REAL_FIXED
        p->fx_knots = calloc(nk, sizeof(*p->fx_knots));
        if (p->fx_knots == NULL) {
            snprintf(err, n, "%s: out of memory (blending %zu moves)", path, n_blend);
            return -ENOMEM;
        }
        og_plan_set_fx_knots(&p->plan, p->fx_knots, nk);
#endif
    }
    og_check_options opt;
    og_check_options_defaults(&opt);
    opt.bus_load = (og_real)bus_load;
    progress pr = {.f = progress_f, .path = path, .t0_s = t_start, .after_s = after_s};
    if (progress_f != NULL) {
        pr.tty = isatty(fileno(progress_f));
        opt.progress = progress_line;
        opt.progress_ctx = &pr;
    }
    rc = og_program_check(m, p->blocks, p->n_blocks, &opt, &p->plan, &p->rep);
    if (pr.printed && pr.tty) {
        fputc('\n', progress_f);
    }
    for (size_t k = 0; k < p->plan.count; k++) {
        p->n_pauses += p->plan.entries[k].kind == OG_PLAN_PAUSE;
    }
    if (rc == OG_OK && max_duration_s > 0 && (double)p->plan.duration_s > max_duration_s) {
        snprintf(err, n,
                 "%s: refused: the program takes %.1f s (%.2f h), more than the maximum %.0f s "
                 "([program] max_duration_s)",
                 path, (double)p->plan.duration_s, (double)p->plan.duration_s / 3600.0,
                 max_duration_s);
        return 1;
    }
    if (rc != OG_OK) {
        if (p->rep.n_violations > 0) {
            snprintf(err, n, "%s: refused by the pre-check: %d violation%s", path,
                     p->rep.n_violations + p->rep.n_dropped,
                     p->rep.n_violations + p->rep.n_dropped > 1 ? "s" : "");
        } else {
            char msg[128];
            snprintf(err, n, "%s: cannot be planned: %s", path,
                     og_report_violation(msg, sizeof(msg), rc, NULL));
        }
        return 1;
    }
    err[0] = '\0';
    return 0;
}

static void print_peaks(FILE *f, const char *what, const og_check_peak pk[3], const char *unit)
{
    fprintf(f, "  %-18s", what);
    for (int i = 0; i < 3; i++) {
        fprintf(f, "  %c %8.4g %s (line %d)", og_report_axis(i), (double)pk[i].value, unit,
                pk[i].line);
    }
    fputc('\n', f);
}

/* Where a violation is, in the machine frame and the program's (the offsets of its line's
 * block): the desired pose at its time when the plan samples, the coordinate itself for a
 * workspace bound, else the block's programmed end; "" when the line has no block. */
static void violation_place(const og_program *p, const og_check_violation *cv, char *buf, size_t n)
{
    buf[0] = '\0';
    const og_gcode_block *b = NULL;
    for (size_t k = 0; k < p->n_blocks && b == NULL && cv->line > 0; k++) {
        if (p->blocks[k].line == cv->line) {
            b = &p->blocks[k];
        }
    }
    if (b == NULL) {
        return;
    }
    const double off[3] = {(double)b->offset_m[0], (double)b->offset_m[1], (double)b->offset_m[2]};
    og_traj_sample s;
    const int i = cv->v.axis;
    if (p->plan.err == OG_OK &&
        og_plan_sample_at(p->machine, &p->plan, cv->v.t_s, &s, NULL) == OG_OK) {
        double m[3] = {(double)s.p_m[0], (double)s.p_m[1], (double)s.p_m[2]};
        snprintf(buf, n, ", at machine (%.3f, %.3f, %.3f) mm = program (%.3f, %.3f, %.3f) mm",
                 1e3 * m[0], 1e3 * m[1], 1e3 * m[2], 1e3 * (m[0] - off[0]), 1e3 * (m[1] - off[1]),
                 1e3 * (m[2] - off[2]));
    } else if ((cv->v.constraint == OG_CONSTRAINT_WORKSPACE_MIN ||
                cv->v.constraint == OG_CONSTRAINT_WORKSPACE_MAX) &&
               i >= 0 && i < 3) {
        const double v = (double)cv->v.value;
        snprintf(buf, n, ", machine %c = %.3f mm = program %c = %.3f mm", "xyz"[i], 1e3 * v,
                 "XYZ"[i], 1e3 * (v - off[i]));
    } else {
        const double e[3] = {(double)b->end_m[0], (double)b->end_m[1], (double)b->end_m[2]};
        snprintf(buf, n,
                 "; the block ends at machine (%.3f, %.3f, %.3f) mm = program (%.3f, %.3f, "
                 "%.3f) mm",
                 1e3 * e[0], 1e3 * e[1], 1e3 * e[2], 1e3 * (e[0] - off[0]), 1e3 * (e[1] - off[1]),
                 1e3 * (e[2] - off[2]));
    }
}

void og_program_print_check(FILE *f, const og_program *p)
{
    const og_check_report *r = &p->rep;
    size_t motions = 0;
    for (size_t k = 0; k < p->plan.count; k++) {
        motions += p->plan.entries[k].kind == OG_PLAN_MOTION;
    }
    fprintf(f, "%s: %zu blocks, %zu motions, %d pauses, duration %.4f s\n", p->path, p->n_blocks,
            motions, p->n_pauses, (double)r->duration_s);
    print_peaks(f, "peak joint speed", r->qd_m_s, "m/s");
    print_peaks(f, "peak joint accel", r->qdd_m_s2, "m/s2");
    print_peaks(f, "peak drive force", r->force_n, "N");
    fprintf(f, "  %-18s  %.4g m/s (line %d)\n", "peak path speed", (double)r->path_speed_m_s.value,
            r->path_speed_m_s.line);
    fprintf(f, "  %-18s  %.4g N\n", "drive force limit", (double)r->force_limit_n);
    fprintf(f, "  %-18s  %.1f %%\n", "bus load", 100 * (double)r->bus_load);
    for (int k = 0; k < r->n_violations; k++) {
        char msg[256], where[160];
        og_check_violation_format(&r->violations[k], msg, sizeof(msg));
        violation_place(p, &r->violations[k], where, sizeof(where));
        fprintf(f, "%s: %s%s\n", p->path, msg, where);
    }
    if (r->n_dropped > 0) {
        fprintf(f, "%s: ... and %d more violations\n", p->path, r->n_dropped);
    }
    if (r->n_violations == 0) {
        fprintf(f, "%s: no violation\n", p->path);
    }
}

void og_program_free(og_program *p)
{
    free(p->blocks);
    free(p->entries);
    free(p->knots);
    free(p->pieces);
    free(p->qp);
    free(p->qpp);
    free(p->vlim);
    p->blocks = NULL;
    p->entries = NULL;
    p->knots = NULL;
    p->pieces = NULL;
    p->qp = p->qpp = NULL;
    p->vlim = NULL;
#ifdef OG_REAL_FIXED
    free(p->fx_knots);
    p->fx_knots = NULL;
#endif
    p->n_blocks = 0;
}
