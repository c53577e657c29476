/* og_track.c - tracking-error figures of a run. */
#include "og_track.h"

#include <math.h>

void og_track_init(og_track *t)
{
    t->max_joint_error_m = 0;
    t->sum_sq_m2 = 0;
    t->n = 0;
    t->max_cartesian_error_m = 0;
}

void og_track_add(og_track *t, const double q_d_m[3], const double q_m[3], const double p_d_m[3],
                  const double p_m[3])
{
    double pe2 = 0;
    for (int i = 0; i < 3; i++) {
        const double e = q_d_m[i] - q_m[i];
        t->max_joint_error_m = fmax(t->max_joint_error_m, fabs(e));
        t->sum_sq_m2 += e * e;
        t->n++;
        const double pe = p_d_m[i] - p_m[i];
        pe2 += pe * pe;
    }
    t->max_cartesian_error_m = fmax(t->max_cartesian_error_m, sqrt(pe2));
}

double og_track_rms_m(const og_track *t)
{
    return t->n > 0 ? sqrt(t->sum_sq_m2 / (double)t->n) : 0.0;
}
