/* og-bench - benchmarks of the core: median nanoseconds per call, one JSON object on stdout.
 *
 * Each figure is the median over BATCHES batches of the mean time of one call in a batch of
 * CALLS calls, with inputs cycling through POINTS poses of the thesis path so no call can be
 * folded away. control_step_ns is one servo step: trajectory sample (MGI, J^-1, bias) + computed
 * torque (MGD, J, A, H, PID) for the three axes. sim_realtime_factor is og-sim's: simulated time
 * over wall time of the 12 s thesis run (plant with its default integration, no log), median of
 * SIM_RUNS runs. motion_step_ns is one period of the motion supervisor on the thesis path (plan
 * entry walk + quintic sample), motion_step_lead_ns the same with the feedforward's lead sample
 * (og_mot_lead, a second quintic sample); mdi_request_us one MDI line interpreted, planned and
 * pre-checked as a program (a 150 mm rapid from the isotropic pose, the calibration's longest
 * move), median of MDI_RUNS: og-firmware does it at the end of a cycle, so it delays the next
 * wake-up. check_blocks_per_s is the whole pre-check (parse + og_program_check, as og-firmware
 * --check) on a generated CAM-like pocket of CAM_MOVES motion blocks, in motion blocks per second
 * of wall time, median of CAM_RUNS (--cam-program N PATH writes that program of N moves).
 * blend_*: G64 blending (docs/blend-bench.md): the speed-up of a chord circle over G61, the
 * blended runs' time over an independent time-optimal bound (cmd/topp_bound.h) for a circle, a
 * spiral and a sine of chords, and og_plan_build's throughput on a 60 000-chord G64 program. */
#include <errno.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>

#include "firmware/control.h"
#include "firmware/dynamics.h"
#include "firmware/fx_ctl.h"
#include "firmware/fx_traj.h"
#include "firmware/gcode.h"
#include "firmware/kinematics.h"
#include "firmware/mdi.h"
#include "firmware/motion.h"
#include "firmware/planner.h"
#include "firmware/trajectory.h"
#include "hal/linux/og_config.h"
#include "sim_plant/og_sim_c.h"
#include "cmd/topp_bound.h"

#define POINTS 256
#define CALLS 2000
#define BATCHES 101
#define SIM_RUNS 5
#define SIM_DURATION_S 12.0
#define MDI_RUNS 51
#define BENCH_PI 3.14159265358979323846

static volatile double sink;

static double now_ns(void)
{
    struct timespec ts;
    clock_gettime(CLOCK_MONOTONIC, &ts);
    return (double)ts.tv_sec * 1e9 + (double)ts.tv_nsec;
}

static int cmp_double(const void *a, const void *b)
{
    double x = *(const double *)a, y = *(const double *)b;
    return (x > y) - (x < y);
}

struct bench_data {
    const og_config *cfg;
    const og_traj *traj;
    og_ctl_params ctl;
    og_traj_sample s[POINTS];
    og_real force[POINTS][3];
    /* the fixed-point servo path (docs/fixed-point.md): models, the compiled path, its samples */
    og_fx_kin_model fx_kin;
    og_fx_dyn_model fx_dyn;
    og_fx_ctl_params fx_ctl;
    og_fx_traj fx_traj;
    og_fx_traj_knot fx_knots[4];
    og_fx_sample fx_s[POINTS];
};

typedef double (*bench_fn)(struct bench_data *d, int k);

static double run_mgi(struct bench_data *d, int k)
{
    og_real q[3];
    og_kin_mgi(&d->cfg->machine, d->s[k].p_m, q);
    return (double)q[0];
}

static double run_mgd(struct bench_data *d, int k)
{
    og_real p[3];
    og_kin_mgd(&d->cfg->machine, d->s[k].q_m, p);
    return (double)p[0];
}

static double run_inverse_dynamics(struct bench_data *d, int k)
{
    og_real f[3];
    og_dyn_inverse(&d->cfg->machine, d->s[k].q_m, d->s[k].qd_m_s, d->s[k].qdd_m_s2, f);
    return (double)f[0];
}

static double run_control_step(struct bench_data *d, int k)
{
    static og_ctl_state st;
    static int init;
    const og_machine *m = &d->cfg->machine;
    og_traj_sample des;
    og_ctl_output out;
    if (!init) {
        og_ctl_init(&st);
        init = 1;
    }
    og_real t = (og_real)k * d->traj->t_f_s / POINTS;
    og_traj_sample_at(m, d->traj, t, &des);
    /* Measured state: the desired one 5 um off, as in tracking. */
    og_real q[3] = {des.q_m[0] + OG_R(5e-6), des.q_m[1] - OG_R(5e-6), des.q_m[2]};
    if (og_ctl_step(m, &d->ctl, &st, des.q_m, des.qd_m_s, des.qd_m_s, des.qdd_m_s2, q, des.qd_m_s,
                    m->servo_period_s, &out) != OG_OK) {
        og_ctl_reset(&st);
    }
    return (double)out.force_n[0];
}

static double run_fx_mgi(struct bench_data *d, int k)
{
    og_fx_len q[3];
    og_fx_kin_mgi(&d->fx_kin, d->fx_s[k].p, q);
    return (double)q[0];
}

static double run_fx_mgd(struct bench_data *d, int k)
{
    og_fx_len p[3];
    og_fx_kin_mgd(&d->fx_kin, d->fx_s[k].q, p);
    return (double)p[0];
}

static double run_fx_inverse_dynamics(struct bench_data *d, int k)
{
    og_fx_force f[3];
    og_fx_dyn_inverse(&d->fx_kin, &d->fx_dyn, d->fx_s[k].q, d->fx_s[k].qd, d->fx_s[k].qdd, f);
    return (double)f[0];
}

/* One fixed-point trajectory sample of the thesis path (path, time law, MGI, J^-1, bias). */
static double run_fx_traj_sample(struct bench_data *d, int k)
{
    og_fx_sample s;
    og_fx_time t = (og_fx_time)k * (og_fx_time)d->fx_traj.t_f / POINTS;
    og_fx_traj_sample(&d->fx_kin, &d->fx_traj, t, &s);
    return (double)s.q[0];
}

/* The fixed-point law as run_control_step runs og_ctl_step: 5 um off the desired state. */
static double run_fx_control_step(struct bench_data *d, int k)
{
    static og_fx_ctl_state st;
    static int init;
    og_fx_ctl_output out;
    if (!init) {
        og_fx_ctl_init(&st);
        init = 1;
    }
    const og_fx_sample *des = &d->fx_s[k];
    const og_fx_len off = (og_fx_len)(5e-6 * (double)OG_FX_ONE(OG_FX_LEN_FRAC));
    og_fx_len q[3] = {des->q[0] + off, des->q[1] - off, des->q[2]};
    if (og_fx_ctl_step(&d->fx_kin, &d->fx_dyn, &d->fx_ctl, &st, des->q, des->qd, des->qd,
                       des->qdd, q, des->qd, d->fx_ctl.period_us, &out) != OG_OK) {
        og_fx_ctl_reset(&st);
    }
    return (double)out.force[0];
}

static og_mot bench_mot;
static og_plan bench_plan;
static og_plan_entry bench_plan_st[2];

static double run_motion_step(struct bench_data *d, int k)
{
    (void)k;
    og_traj_sample s;
    if (bench_mot.state == OG_MOT_IDLE) {
        og_traj_sample s0;
        og_plan_sample_at(&d->cfg->machine, &bench_plan, 0, &s0, NULL);
        og_mot_init(&bench_mot, &d->cfg->machine, s0.q_m);
        og_mot_start(&bench_mot, &d->cfg->machine, &bench_plan, (og_real)1e-5);
    }
    og_mot_step(&bench_mot, &d->cfg->machine, d->cfg->machine.servo_period_s, &s);
    return (double)s.q_m[0];
}

/* The same period with the feedforward's lead sample (1.5 periods ahead), as the cycle does. */
static double run_motion_step_lead(struct bench_data *d, int k)
{
    og_traj_sample ff;
    double q = run_motion_step(d, k);
    og_mot_lead(&bench_mot, &d->cfg->machine, OG_R(1.5) * d->cfg->machine.servo_period_s, &ff);
    return q + (double)ff.qdd_m_s2[0];
}

/* Median wall time (us) of one MDI request planned and checked from the isotropic pose. */
static double mdi_request_us(const og_machine *m)
{
    static og_mot mo;
    static og_mdi md;
    double us[MDI_RUNS];
    const og_real p0[3] = {0, 0, 0};
    og_real q0[3];
    og_kin_mgi(m, p0, q0);
    for (int r = 0; r < MDI_RUNS; r++) {
        char reply[OG_MDI_REPLY_MAX];
        og_mot_init(&mo, m, q0);
        og_mdi_init(&md, NULL, NULL);
        double t0 = now_ns();
        og_mdi_request(&md, &mo, m, 0, "G0 X150", 7, reply, sizeof(reply));
        us[r] = (now_ns() - t0) * 1e-3;
        sink = (double)mo.state;
    }
    qsort(us, MDI_RUNS, sizeof(us[0]), cmp_double);
    return us[MDI_RUNS / 2];
}

/* ----- the pre-check's speed on a CAM-like program ----- */

/* Motion blocks of the generated program for check_blocks_per_s. */
#define CAM_MOVES 60000
/* Runs of the whole pre-check on it (the median is reported). */
#define CAM_RUNS 3

/* Next value of a fixed linear congruential sequence, uniform in [0, 1). */
static double cam_rand(unsigned long *s)
{
    *s = *s * 6364136223846793005UL + 1442695040888963407UL;
    return (double)((*s >> 11) & ((1UL << 53) - 1)) / (double)(1UL << 53);
}

/* A CAM-like pocket of n_moves motion blocks in mm into buf (cap bytes): layers of zig-zag rows
 * along x in [-200, 100] mm, y in [-200, 100] mm, z from -21 mm down by 1 mm a layer, rows made of
 * G1 segments of 0.1 to 5 mm at F 500 to 5000 mm/min, every 8th a G2/G3 arc of 60 degrees over
 * the same chord, rows joined by 1 mm semicircles; inside the cube [-316, 182]^3 mm. Returns the
 * text's length (0 when cap is too small). */
static size_t cam_program(char *buf, size_t cap, int n_moves)
{
    unsigned long seed = 12345;
    size_t len = 0;
    int moves = 0, dir = 1, k = 0;
    double x = -200, y = -200, z = -21;
#define CAM_PUT(...)                                                                               \
    do {                                                                                           \
        int w_ = snprintf(buf + len, cap - len, __VA_ARGS__);                                      \
        if (w_ < 0 || (size_t)w_ >= cap - len) {                                                   \
            return 0;                                                                              \
        }                                                                                          \
        len += (size_t)w_;                                                                         \
    } while (0)
    CAM_PUT("(og-bench CAM-like pocket, %d moves)\nG21 G90 G17\n", n_moves);
    CAM_PUT("G0 X%.3f Y%.3f Z%.3f\n", x, y, z + 5);
    CAM_PUT("G1 Z%.3f F1000\n", z);
    moves = 2;
    while (moves < n_moves - 1) {
        double d = 0.1 + 4.9 * cam_rand(&seed);
        double f = 500 + 4500 * cam_rand(&seed);
        if ((dir > 0 && x + d > 100) || (dir < 0 && x - d < -200)) {
            if (y + 2 > 100) {
                /* Next layer: lift, rapid back to the corner, plunge 1 mm deeper. */
                y = -200;
                x = -200;
                z -= 1;
                dir = 1;
                CAM_PUT("G0 Z%.3f\nG0 X%.3f Y%.3f\nG1 Z%.3f F1000\n", z + 5, x, y, z);
                moves += 3;
                continue;
            }
            /* Row end: a semicircle of 1 mm radius to the next row, 2 mm further in y. */
            y += 2;
            CAM_PUT("%s X%.3f Y%.3f R1 F%.0f\n", dir > 0 ? "G3" : "G2", x, y, f);
            dir = -dir;
            moves++;
            continue;
        }
        x += dir * d;
        if (++k % 8 == 0) {
            CAM_PUT("%s X%.3f R%.3f F%.0f\n", (k / 8) % 2 ? "G2" : "G3", x, d, f);
        } else {
            CAM_PUT("G1 X%.3f F%.0f\n", x, f);
        }
        moves++;
    }
    CAM_PUT("G0 Z%.3f\nM30\n", z + 5);
#undef CAM_PUT
    return len;
}

/* Motion blocks per second of the whole pre-check (parse + og_program_check, as og-firmware
 * --check does) on the generated program; median of CAM_RUNS. 0 when it fails. */
static double check_blocks_per_s(const og_machine *m)
{
    const size_t cap = (size_t)CAM_MOVES * 48 + 256;
    char *text = malloc(cap);
    size_t len = text != NULL ? cam_program(text, cap, CAM_MOVES) : 0;
    size_t max_blocks = (size_t)CAM_MOVES + 64;
    og_gcode_block *blocks = calloc(max_blocks, sizeof(*blocks));
    og_plan_entry *entries = calloc(max_blocks + 1, sizeof(*entries));
    static og_check_report rep;
    double rate[CAM_RUNS], result = 0;
    if (len == 0 || blocks == NULL || entries == NULL) {
        goto out;
    }
    for (int r = 0; r < CAM_RUNS; r++) {
        size_t n = 0, motions = 0;
        og_gcode_error ge;
        og_plan plan;
        og_check_options o;
        double t0 = now_ns();
        if (og_gcode_parse(text, len, NULL, NULL, blocks, max_blocks, &n, &ge) != OG_OK) {
            fprintf(stderr, "og-bench: the CAM program: line %d: %s\n", ge.line, ge.detail);
            goto out;
        }
        og_plan_init(&plan, entries, max_blocks + 1);
        og_check_options_defaults(&o);
        int rc = og_program_check(m, blocks, n, &o, &plan, &rep);
        double t1 = now_ns();
        if (rc != OG_OK) {
            fprintf(stderr, "og-bench: the CAM program is refused (%d violations)\n",
                    rep.n_violations);
            goto out;
        }
        for (size_t k = 0; k < plan.count; k++) {
            motions += plan.entries[k].kind == OG_PLAN_MOTION;
        }
        rate[r] = (double)motions / ((t1 - t0) * 1e-9);
    }
    qsort(rate, CAM_RUNS, sizeof(rate[0]), cmp_double);
    result = rate[CAM_RUNS / 2];
out:
    free(text);
    free(blocks);
    free(entries);
    return result;
}

/* ----- blending figures (G64): speed-up, efficiency against a time-optimal bound, throughput ---
 * docs/blend-bench.md says how each is computed. */

/* Grid step of the time-optimal bound (m). */
#define BOUND_DS_M 1e-5
/* Segments of the throughput program, and its runs (the median is reported). */
#define BLEND_SEGMENTS 60000
#define BLEND_RUNS 3
/* Runs of the CAM pocket's throughput under G64 (slow while blend.c cannot blend a run that ends
 * with a line shorter than OG_BLEND_DS_M after a stop: docs/blend-bench.md). */
#define BLEND_CAM_RUNS 1
/* The feed (mm/min) of the joint-limited variants of the efficiency paths (1 m/s). */
#define FAST_FEED 60000

/* A program, its blocks and a plan with the blending storage og_program_load gives. */
struct blend_prog {
    og_gcode_block *blocks;
    size_t n_blocks;
    og_plan_entry *entries;
    size_t n_entries;
    og_traj_knot *knots;
    og_blend_piece *pieces;
    og_real (*qp)[3], (*qpp)[3], *vlim;
    size_t nk, n_pieces, n_motions;
    og_plan plan;
};

static void blend_prog_free(struct blend_prog *bp)
{
    free(bp->blocks);
    free(bp->entries);
    free(bp->knots);
    free(bp->pieces);
    free(bp->qp);
    free(bp->qpp);
    free(bp->vlim);
    memset(bp, 0, sizeof(*bp));
}

/* (Re)attach the plan's storage, as og_program_load does. */
static void blend_prog_plan_init(struct blend_prog *bp)
{
    og_plan_init(&bp->plan, bp->entries, bp->n_entries);
    if (bp->knots != NULL) {
        og_blend_work w = {bp->qp, bp->qpp, bp->vlim, bp->nk};
        og_plan_set_blend(&bp->plan, bp->knots, bp->nk, &w, bp->pieces, bp->n_pieces);
    }
}

/* Parse text from start_m and allocate the plan's storage as og_program_load does (the entries,
 * and for G64 runs the knots, pieces and work arrays). Returns 0, or -1 (reported). */
static int blend_prog_load(struct blend_prog *bp, const char *text, size_t len,
                           const og_real start_m[3])
{
    og_gcode_error ge;
    size_t max_blocks = 0;
    memset(bp, 0, sizeof(*bp));
    if (og_gcode_parse(text, len, start_m, NULL, NULL, 0, &max_blocks, &ge) != OG_OK ||
        (bp->blocks = calloc(max_blocks + 1, sizeof(*bp->blocks))) == NULL ||
        og_gcode_parse(text, len, start_m, NULL, bp->blocks, max_blocks + 1, &bp->n_blocks, &ge) !=
            OG_OK) {
        fprintf(stderr, "og-bench: a blending program: line %d: %s\n", ge.line, ge.detail);
        blend_prog_free(bp);
        return -1;
    }
    size_t n_blend = 0, run = 0, longest = 0;
    for (size_t k = 0; k < bp->n_blocks; k++) {
        const og_gcode_block *b = &bp->blocks[k];
        const int move = b->kind == OG_GCODE_LINE || b->kind == OG_GCODE_ARC;
        const int g64 = move && b->aux.path_mode == 64;
        bp->n_motions += move || b->kind == OG_GCODE_RAPID;
        run = g64 ? run + 1 : 0;
        n_blend += g64 ? 1 : 0;
        longest = run > longest ? run : longest;
    }
    bp->n_entries = bp->n_blocks + 1 + n_blend;
    bp->entries = calloc(bp->n_entries, sizeof(*bp->entries));
    if (bp->entries == NULL) {
        blend_prog_free(bp);
        return -1;
    }
    if (n_blend > 1) {
        bp->nk = og_blend_knots_bound(n_blend);
        bp->n_pieces = 2 * longest + 2;
        bp->knots = calloc(bp->nk, sizeof(*bp->knots));
        bp->pieces = calloc(bp->n_pieces, sizeof(*bp->pieces));
        bp->qp = calloc(bp->nk, sizeof(*bp->qp));
        bp->qpp = calloc(bp->nk, sizeof(*bp->qpp));
        bp->vlim = calloc(bp->nk, sizeof(*bp->vlim));
        if (bp->knots == NULL || bp->pieces == NULL || bp->qp == NULL || bp->qpp == NULL ||
            bp->vlim == NULL) {
            blend_prog_free(bp);
            return -1;
        }
    }
    blend_prog_plan_init(bp);
    return 0;
}

/* Plan the loaded program; its duration (s), or -1 when it fails. */
static double blend_prog_build(const og_machine *m, struct blend_prog *bp)
{
    blend_prog_plan_init(bp);
    if (og_plan_build(m, bp->blocks, bp->n_blocks, &bp->plan, NULL) != OG_OK) {
        fprintf(stderr, "og-bench: a blending program cannot be planned (%d)\n", bp->plan.err);
        return -1;
    }
    return (double)bp->plan.duration_s;
}

/* Points of a chord polyline, mm, in the xy-plane at z = 0. */
struct polyline {
    double (*p)[2];
    size_t n, cap;
};

static int poly_add(struct polyline *pl, double x, double y)
{
    if (pl->n == pl->cap) {
        size_t cap = pl->cap ? 2 * pl->cap : 1024;
        double(*np)[2] = realloc(pl->p, cap * sizeof(*np));
        if (np == NULL) {
            return -1;
        }
        pl->p = np;
        pl->cap = cap;
    }
    pl->p[pl->n][0] = x;
    pl->p[pl->n][1] = y;
    pl->n++;
    return 0;
}

/* A circle of radius r (mm) about the isotropic pose by chords of about chord mm, closed. */
static int poly_circle(struct polyline *pl, double r, double chord)
{
    const long n = (long)ceil(2 * BENCH_PI * r / chord);
    for (long k = 0; k <= n; k++) {
        const double a = 2 * BENCH_PI * (double)(k % n) / (double)n;
        if (poly_add(pl, r * cos(a), r * sin(a)) != 0) {
            return -1;
        }
    }
    return 0;
}

/* An Archimedean spiral r = r0 + pitch theta / (2 pi) (mm) by chords of about chord mm, out to
 * r1, or to max_chords chords when max_chords > 0. */
static int poly_spiral(struct polyline *pl, double r0, double r1, double pitch, double chord,
                       long max_chords)
{
    const double b = pitch / (2 * BENCH_PI);
    double th = 0, r = r0;
    if (poly_add(pl, r0, 0) != 0) {
        return -1;
    }
    while (max_chords > 0 ? (long)pl->n <= max_chords : r < r1) {
        /* the chord's arc length from the local radius (mid-step) */
        const double dth0 = chord / sqrt(r * r + b * b);
        const double rm = r + 0.5 * b * dth0;
        th += chord / sqrt(rm * rm + b * b);
        r = r0 + b * th;
        if (max_chords <= 0 && r > r1) {
            r = r1;
            th = (r1 - r0) / b;
        }
        if (poly_add(pl, r * cos(th), r * sin(th)) != 0) {
            return -1;
        }
    }
    return 0;
}

/* y = amp sin(2 pi x / wavelength) for x in [x0, x1] (mm) by chords of about chord mm. */
static int poly_sine(struct polyline *pl, double amp, double wavelength, double x0, double x1,
                     double chord)
{
    const double k = 2 * BENCH_PI / wavelength;
    double x = x0;
    if (poly_add(pl, x, amp * sin(k * x)) != 0) {
        return -1;
    }
    while (x < x1) {
        const double s0 = amp * k * cos(k * x);
        const double xm = x + 0.5 * chord / sqrt(1 + s0 * s0);
        const double sm = amp * k * cos(k * xm);
        x += chord / sqrt(1 + sm * sm);
        x = x > x1 ? x1 : x;
        if (poly_add(pl, x, amp * sin(k * x)) != 0) {
            return -1;
        }
    }
    return 0;
}

/* The program of a polyline: mode ("G64 P0.01", "G61"), feed (mm/min), one G1 per chord from
 * its first point (where the program starts: no rapid). Heap text, *len bytes; NULL on failure. */
static char *poly_program(const struct polyline *pl, const char *mode, double feed, size_t *len)
{
    const size_t cap = pl->n * 40 + 256;
    char *buf = malloc(cap);
    size_t n = 0;
    if (buf == NULL) {
        return NULL;
    }
    n += (size_t)snprintf(buf + n, cap - n, "(og-bench chords)\nG21 G90 G17 %s\n", mode);
    for (size_t k = 1; k < pl->n; k++) {
        int w = snprintf(buf + n, cap - n, k == 1 ? "G1 X%.4f Y%.4f F%.0f\n" : "G1 X%.4f Y%.4f\n",
                         pl->p[k][0], pl->p[k][1], feed);
        if (w < 0 || (size_t)w >= cap - n) {
            free(buf);
            return NULL;
        }
        n += (size_t)w;
    }
    n += (size_t)snprintf(buf + n, cap - n, "M30\n");
    *len = n;
    return buf;
}

/* Plan a polyline's program under mode; its duration, -1 on failure. bp keeps the plan (free it
 * with blend_prog_free). */
static double poly_plan(const og_machine *m, const struct polyline *pl, const char *mode,
                        double feed, struct blend_prog *bp)
{
    size_t len = 0;
    char *text = poly_program(pl, mode, feed, &len);
    const og_real start[3] = {(og_real)(1e-3 * pl->p[0][0]), (og_real)(1e-3 * pl->p[0][1]), 0};
    double d = -1;
    if (text != NULL && blend_prog_load(bp, text, len, start) == 0) {
        d = blend_prog_build(m, bp);
    }
    free(text);
    return d;
}

/* Efficiency of one path: program time of its blended run / the bound (topp_bound.h). */
struct blend_eff {
    double program_s, bound_s, efficiency, grid_change, ratio;
    long n_faster;
    int ok;
};

static struct blend_eff blend_efficiency(const og_machine *m, const struct polyline *pl,
                                         double feed, const char *name)
{
    struct blend_eff out = {0};
    struct blend_prog bp;
    size_t first, count;
    topp_result r, r2;
    if (poly_plan(m, pl, "G64 P0.01", feed, &bp) < 0) {
        return out;
    }
    if (!topp_find_run(&bp.plan, 0, &first, &count)) {
        fprintf(stderr, "og-bench: %s: no blended run in the plan\n", name);
    } else if (topp_bound(m, &bp.plan, first, count, BOUND_DS_M, &r) != OG_OK ||
               topp_bound(m, &bp.plan, first, count, 0.5 * BOUND_DS_M, &r2) != OG_OK) {
        fprintf(stderr, "og-bench: %s: the bound failed (%d)\n", name, r.err);
    } else {
        out.program_s = r.profile_s;
        out.bound_s = r.bound_s;
        out.efficiency = r.profile_s / r.bound_s;
        out.grid_change = fabs(r.bound_s - r2.bound_s) / r2.bound_s;
        out.ratio = r.profile_ratio;
        out.n_faster = r.n_faster;
        out.ok = 1;
        if (getenv("OG_BENCH_VERBOSE") != NULL) {
            fprintf(stderr,
                    "og-bench: %s: %d entries, %.1f mm, %ld points, profile %.4f s, bound %.4f s "
                    "(ds/2: %.4f s), kinks %d, planner stops %d, flows through kinks %d, "
                    "profile/limit %.4f (kind %d at s = %.2f mm), faster points %ld (max %.3g "
                    "at s = %.2f mm)\n",
                    name, r.n_entries, 1e3 * r.length_m, r.n_samples, r.profile_s, r.bound_s,
                    r2.bound_s, r.n_kinks, r.n_planner_stops, r.n_flow_kinks, r.profile_ratio,
                    r.profile_ratio_kind, 1e3 * r.profile_ratio_s_m, r.n_faster, r.faster_max,
                    1e3 * r.faster_s_m);
        }
    }
    blend_prog_free(&bp);
    return out;
}

/* og_plan_build's throughput on a G64 program: motion blocks per second of wall time, median of
 * BLEND_RUNS (the parse and the allocation outside the timing). 0 on failure. */
static double blend_build_rate(const og_machine *m, const char *text, size_t len,
                               const og_real start_m[3], int runs, size_t *segments)
{
    struct blend_prog bp;
    double rate[BLEND_RUNS];
    runs = runs < 1 ? 1 : runs > BLEND_RUNS ? BLEND_RUNS : runs;
    if (blend_prog_load(&bp, text, len, start_m) != 0) {
        return 0;
    }
    for (int r = 0; r < runs; r++) {
        blend_prog_plan_init(&bp);
        double t0 = now_ns();
        int rc = og_plan_build(m, bp.blocks, bp.n_blocks, &bp.plan, NULL);
        double t1 = now_ns();
        if (rc != OG_OK) {
            fprintf(stderr, "og-bench: the throughput program cannot be planned (%d)\n", rc);
            blend_prog_free(&bp);
            return 0;
        }
        rate[r] = (double)bp.n_motions / ((t1 - t0) * 1e-9);
    }
    *segments = bp.n_motions;
    blend_prog_free(&bp);
    qsort(rate, (size_t)runs, sizeof(rate[0]), cmp_double);
    return rate[runs / 2];
}

struct blend_figures {
    double circle_s, exact_circle_s, speedup;
    struct blend_eff circle, spiral, sine;
    struct blend_eff circle_fast, spiral_fast, sine_fast; /* at FAST_FEED: joint-limited */
    double seg_per_s, cam_seg_per_s;
    size_t segments, cam_segments;
};

static int blend_figures(const og_machine *m, struct blend_figures *f)
{
    struct polyline circle = {0}, spiral = {0}, sine = {0}, longsp = {0};
    struct blend_prog bp;
    int ok = 0;
    memset(f, 0, sizeof(*f));
    if (poly_circle(&circle, 10, 0.1) != 0 || poly_spiral(&spiral, 2, 40, 2, 0.2, 0) != 0 ||
        poly_sine(&sine, 10, 40, -40, 40, 0.2) != 0 ||
        poly_spiral(&longsp, 2, 0, 2, 0.2, BLEND_SEGMENTS) != 0) {
        goto out;
    }
    /* 1. The chord circle, blended and in exact stop. */
    f->circle_s = poly_plan(m, &circle, "G64 P0.01", 6000, &bp);
    blend_prog_free(&bp);
    f->exact_circle_s = poly_plan(m, &circle, "G61", 6000, &bp);
    blend_prog_free(&bp);
    if (f->circle_s <= 0 || f->exact_circle_s <= 0) {
        goto out;
    }
    f->speedup = f->exact_circle_s / f->circle_s;
    /* 2. Efficiency against the bound. */
    f->circle = blend_efficiency(m, &circle, 6000, "circle");
    f->spiral = blend_efficiency(m, &spiral, 3000, "spiral");
    f->sine = blend_efficiency(m, &sine, 4000, "sine");
    f->circle_fast = blend_efficiency(m, &circle, FAST_FEED, "circle fast");
    f->spiral_fast = blend_efficiency(m, &spiral, FAST_FEED, "spiral fast");
    f->sine_fast = blend_efficiency(m, &sine, FAST_FEED, "sine fast");
    /* 3. Throughput: the spiral continued to BLEND_SEGMENTS chords; the CAM pocket under G64. */
    {
        size_t len = 0;
        char *text = poly_program(&longsp, "G64 P0.01", 3000, &len);
        const og_real start[3] = {(og_real)(1e-3 * longsp.p[0][0]), 0, 0};
        f->seg_per_s =
            text != NULL ? blend_build_rate(m, text, len, start, BLEND_RUNS, &f->segments) : 0;
        free(text);
    }
    {
        const size_t cap = (size_t)BLEND_SEGMENTS * 48 + 256;
        char *text = malloc(cap + 32);
        size_t len = 0;
        if (text != NULL) {
            int w = snprintf(text, 32, "G64 P0.01\n");
            len = cam_program(text + w, cap, BLEND_SEGMENTS);
            len = len > 0 ? len + (size_t)w : 0;
        }
        f->cam_seg_per_s =
            len > 0 ? blend_build_rate(m, text, len, NULL, BLEND_CAM_RUNS, &f->cam_segments) : 0;
        free(text);
    }
    ok = f->circle.ok && f->spiral.ok && f->sine.ok && f->circle_fast.ok && f->spiral_fast.ok &&
         f->sine_fast.ok && f->seg_per_s > 0;
out:
    free(circle.p);
    free(spiral.p);
    free(sine.p);
    free(longsp.p);
    return ok ? 0 : -1;
}

/* Write the generated program of n_moves moves to path (og-bench --cam-program N PATH). */
static int write_cam_program(const char *n_text, const char *path)
{
    char *end;
    long n = strtol(n_text, &end, 10);
    if (end == n_text || *end != '\0' || n < 8 || n > 1000000) {
        fprintf(stderr, "og-bench: --cam-program N: 8 to 1000000 moves\n");
        return 2;
    }
    size_t cap = (size_t)n * 48 + 256;
    char *text = malloc(cap);
    size_t len = text != NULL ? cam_program(text, cap, (int)n) : 0;
    FILE *f = len > 0 ? fopen(path, "w") : NULL;
    int ok = f != NULL && fwrite(text, 1, len, f) == len;
    if (f != NULL && fclose(f) != 0) {
        ok = 0;
    }
    free(text);
    if (!ok) {
        fprintf(stderr, "og-bench: cannot write %s: %s\n", path, strerror(errno));
        return 1;
    }
    return 0;
}

static double median_ns(struct bench_data *d, bench_fn fn)
{
    double per_call[BATCHES];
    for (int b = 0; b < BATCHES; b++) {
        double acc = 0;
        double t0 = now_ns();
        for (int c = 0; c < CALLS; c++) {
            acc += fn(d, c % POINTS);
        }
        double t1 = now_ns();
        sink = acc;
        per_call[b] = (t1 - t0) / CALLS;
    }
    qsort(per_call, BATCHES, sizeof(per_call[0]), cmp_double);
    return per_call[BATCHES / 2];
}

int main(int argc, char **argv)
{
    og_config cfg;
    og_config_defaults(&cfg);
    if (argc == 3 && strcmp(argv[1], "--config") == 0) {
        char err[512];
        if (og_config_load(argv[2], &cfg, err, sizeof(err)) != 0) {
            fprintf(stderr, "og-bench: %s\n", err);
            return 1;
        }
    } else if (argc == 4 && strcmp(argv[1], "--cam-program") == 0) {
        return write_cam_program(argv[2], argv[3]);
    } else if (argc != 1) {
        fprintf(stderr, "usage: og-bench [--config FILE] | og-bench --cam-program N PATH\n");
        return 2;
    }

    static struct bench_data d;
    og_traj traj;
    og_violation v;
    d.cfg = &cfg;
    if (og_traj_thesis_circle(&cfg.machine, &cfg.circle, &traj, &v) != OG_OK) {
        fprintf(stderr, "og-bench: the thesis path is not legal on this machine\n");
        return 1;
    }
    d.traj = &traj;
    og_ctl_params_from_omega(&cfg.machine, cfg.omega_rad_s, cfg.sat_budget_s, &d.ctl);
    for (int k = 0; k < POINTS; k++) {
        og_real t = (og_real)k * traj.t_f_s / POINTS;
        if (og_traj_sample_at(&cfg.machine, &traj, t, &d.s[k]) != OG_OK) {
            fprintf(stderr, "og-bench: sampling the thesis path failed at t = %g s\n", (double)t);
            return 1;
        }
    }

    /* Warm up caches and the branch predictor. */
    median_ns(&d, run_control_step);

    double mgi = median_ns(&d, run_mgi);
    double mgd = median_ns(&d, run_mgd);
    double dyn = median_ns(&d, run_inverse_dynamics);
    double ctl = median_ns(&d, run_control_step);
    if (og_mot_plan_single(&cfg.machine, &traj, &bench_plan, bench_plan_st, 2) != OG_OK) {
        fprintf(stderr, "og-bench: the thesis path cannot be planned\n");
        return 1;
    }
    /* The fixed-point servo path on the same points. */
    if (og_fx_kin_model_init(&cfg.machine, &d.fx_kin) != OG_OK ||
        og_fx_dyn_model_init(&cfg.machine, &d.fx_dyn) != OG_OK ||
        og_fx_ctl_params_init(&cfg.machine, &d.ctl, cfg.machine.servo_period_s, &d.fx_ctl) !=
            OG_OK ||
        og_fx_traj_compile(&traj, &d.fx_traj, d.fx_knots, 4) != OG_OK) {
        fprintf(stderr, "og-bench: the fixed-point models do not fit this machine\n");
        return 1;
    }
    for (int k = 0; k < POINTS; k++) {
        og_fx_time t = (og_fx_time)k * (og_fx_time)d.fx_traj.t_f / POINTS;
        if (og_fx_traj_sample(&d.fx_kin, &d.fx_traj, t, &d.fx_s[k]) != OG_OK) {
            fprintf(stderr, "og-bench: the fixed-point sample failed at point %d\n", k);
            return 1;
        }
    }
    double fx_mgi = median_ns(&d, run_fx_mgi);
    double fx_mgd = median_ns(&d, run_fx_mgd);
    double fx_dyn = median_ns(&d, run_fx_inverse_dynamics);
    double fx_ctl = median_ns(&d, run_fx_control_step);
    double fx_sample = median_ns(&d, run_fx_traj_sample);
    double mot = median_ns(&d, run_motion_step);
    double mot_lead = median_ns(&d, run_motion_step_lead);
    double mdi = mdi_request_us(&cfg.machine);
    double period_ns = (double)cfg.machine.servo_period_s * 1e9;
    double check_bps = check_blocks_per_s(&cfg.machine);

    struct blend_figures bf;
    if (blend_figures(&cfg.machine, &bf) != 0) {
        fprintf(stderr, "og-bench: the blending figures failed\n");
        return 1;
    }
    const struct blend_eff *bfe[6] = {&bf.circle,      &bf.spiral,      &bf.sine,
                                      &bf.circle_fast, &bf.spiral_fast, &bf.sine_fast};
    double bf_ratio = 0, bf_grid = 0;
    long bf_faster = 0;
    for (int k = 0; k < 6; k++) {
        bf_ratio = fmax(bf_ratio, bfe[k]->ratio);
        bf_grid = fmax(bf_grid, bfe[k]->grid_change);
        bf_faster += bfe[k]->n_faster;
    }

    double sim_wall[SIM_RUNS], sim_err = 0;
    for (int r = 0; r < SIM_RUNS; r++) {
        char err[256];
        double t0 = now_ns();
        if (og_sim_thesis_run(&cfg, SIM_DURATION_S, &sim_err, err, sizeof(err)) != 0) {
            fprintf(stderr, "og-bench: og-sim run failed: %s\n", err);
            return 1;
        }
        sim_wall[r] = (now_ns() - t0) * 1e-9;
    }
    qsort(sim_wall, SIM_RUNS, sizeof(sim_wall[0]), cmp_double);
    double sim_rt = SIM_DURATION_S / sim_wall[SIM_RUNS / 2];

    printf("{\"real\": \"%s\", \"batches\": %d, \"calls_per_batch\": %d, "
           "\"mgi_ns\": %.1f, \"mgd_ns\": %.1f, \"inverse_dynamics_ns\": %.1f, "
           "\"control_step_ns\": %.1f, \"servo_period_ns\": %.0f, "
           "\"control_step_fraction_of_period\": %.6f, \"sim_realtime_factor\": %.1f, "
           "\"sim_duration_s\": %.1f, \"sim_max_joint_error_m\": %.3e, "
           "\"motion_step_ns\": %.1f, \"motion_step_lead_ns\": %.1f, \"mdi_request_us\": %.1f, "
           "\"check_blocks_per_s\": %.0f, \"check_moves\": %d, ",
           OG_REAL_NAME, BATCHES, CALLS, mgi, mgd, dyn, ctl, period_ns, ctl / period_ns, sim_rt,
           SIM_DURATION_S, sim_err, mot, mot_lead, mdi, check_bps, CAM_MOVES);
    printf("\"fx_mgi_ns\": %.1f, \"fx_mgd_ns\": %.1f, \"fx_inverse_dynamics_ns\": %.1f, "
           "\"fx_control_step_ns\": %.1f, \"fx_traj_sample_ns\": %.1f, ",
           fx_mgi, fx_mgd, fx_dyn, fx_ctl, fx_sample);
    printf("\"blend_circle_s\": %.4f, \"exact_circle_s\": %.4f, \"blend_circle_speedup\": %.2f, "
           "\"blend_efficiency_circle\": %.4f, \"blend_efficiency_spiral\": %.4f, "
           "\"blend_efficiency_sine\": %.4f, \"blend_program_circle_s\": %.4f, "
           "\"blend_program_spiral_s\": %.4f, \"blend_program_sine_s\": %.4f, "
           "\"blend_bound_circle_s\": %.4f, \"blend_bound_spiral_s\": %.4f, "
           "\"blend_bound_sine_s\": %.4f, \"blend_fast_feed_mm_min\": %d, "
           "\"blend_efficiency_circle_fast\": %.4f, \"blend_efficiency_spiral_fast\": %.4f, "
           "\"blend_efficiency_sine_fast\": %.4f, \"blend_bound_circle_fast_s\": %.4f, "
           "\"blend_bound_spiral_fast_s\": %.4f, \"blend_bound_sine_fast_s\": %.4f, "
           "\"blend_bound_step_m\": %.0e, "
           "\"blend_bound_grid_change\": %.2e, \"blend_profile_limit_ratio\": %.4f, "
           "\"blend_profile_faster_points\": %ld, \"blend_segments_per_s\": %.0f, "
           "\"blend_segments\": %zu, \"blend_segments_per_s_cam\": %.0f, "
           "\"blend_segments_cam\": %zu}\n",
           bf.circle_s, bf.exact_circle_s, bf.speedup, bf.circle.efficiency, bf.spiral.efficiency,
           bf.sine.efficiency, bf.circle.program_s, bf.spiral.program_s, bf.sine.program_s,
           bf.circle.bound_s, bf.spiral.bound_s, bf.sine.bound_s, FAST_FEED,
           bf.circle_fast.efficiency, bf.spiral_fast.efficiency, bf.sine_fast.efficiency,
           bf.circle_fast.bound_s, bf.spiral_fast.bound_s, bf.sine_fast.bound_s, BOUND_DS_M,
           bf_grid, bf_ratio, bf_faster, bf.seg_per_s, bf.segments, bf.cam_seg_per_s,
           bf.cam_segments);
    return 0;
}
