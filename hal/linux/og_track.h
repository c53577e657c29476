/* og_track.h - tracking-error figures of a run (og-sim, og-firmware): max and RMS joint error,
 * max Cartesian error, accumulated one sample at a time, so both programs report the same way. */
#ifndef OG_TRACK_H
#define OG_TRACK_H

#include <stddef.h>

#ifdef __cplusplus
extern "C" {
#endif

/* Program lines with figures of their own; samples of further lines count only in the totals. */
#define OG_TRACK_MAX_LINES 64

/* The figures of the samples taken while one program line ran (line 0: holding, no line). */
typedef struct og_track_line {
    int line;
    double max_joint_error_m;
    double sum_sq_m2;
    long n;
} og_track_line;

typedef struct og_track {
    double max_joint_error_m;     /* max |q_d - q| over axes and samples */
    double sum_sq_m2;             /* sum of (q_d - q)^2 over axes and samples */
    long n;                       /* axis samples in sum_sq_m2 */
    double max_cartesian_error_m; /* max |p_d - p| over samples */
    og_track_line lines[OG_TRACK_MAX_LINES]; /* in order of first appearance */
    int n_lines;
} og_track;

/* Reset t to no samples. */
void og_track_init(og_track *t);

/* Add one sample: desired and actual joints q_d_m, q_m and platform points p_d_m, p_m (m). */
void og_track_add(og_track *t, const double q_d_m[3], const double q_m[3], const double p_d_m[3],
                  const double p_m[3]);

/* og_track_add, also counted for program line (>= 0; 0 = no line) in its own figures. */
void og_track_add_line(og_track *t, int line, const double q_d_m[3], const double q_m[3],
                       const double p_d_m[3], const double p_m[3]);

/* The per-line figures as a JSON array, [{"line": 9, "max_joint_error_m": 1.1e-05,
 * "rms_joint_error_m": 1.2e-06}, ...], into buf (n bytes, NUL-terminated; "[]" when there are
 * none, truncated entries dropped whole). Returns buf. */
char *og_track_lines_json(const og_track *t, char *buf, size_t n);

/* RMS joint error (m) over axes and samples, 0 without samples. */
double og_track_rms_m(const og_track *t);

#ifdef __cplusplus
}
#endif

#endif
