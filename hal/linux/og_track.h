/* og_track.h - tracking-error figures of a run (og-sim, og-firmware): max and RMS joint error,
 * max Cartesian error, accumulated one sample at a time, so both programs report the same way. */
#ifndef OG_TRACK_H
#define OG_TRACK_H

#ifdef __cplusplus
extern "C" {
#endif

typedef struct og_track {
    double max_joint_error_m;     /* max |q_d - q| over axes and samples */
    double sum_sq_m2;             /* sum of (q_d - q)^2 over axes and samples */
    long n;                       /* axis samples in sum_sq_m2 */
    double max_cartesian_error_m; /* max |p_d - p| over samples */
} og_track;

/* Reset t to no samples. */
void og_track_init(og_track *t);

/* Add one sample: desired and actual joints q_d_m, q_m and platform points p_d_m, p_m (m). */
void og_track_add(og_track *t, const double q_d_m[3], const double q_m[3], const double p_d_m[3],
                  const double p_m[3]);

/* RMS joint error (m) over axes and samples, 0 without samples. */
double og_track_rms_m(const og_track *t);

#ifdef __cplusplus
}
#endif

#endif
