/* og_track.c - tracking-error figures of a run. */
#include "og_track.h"

#include <math.h>
#include <stdio.h>
#include <string.h>

void og_track_init(og_track *t)
{
    t->max_joint_error_m = 0;
    t->sum_sq_m2 = 0;
    t->n = 0;
    t->max_cartesian_error_m = 0;
    t->n_lines = 0;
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

void og_track_add_line(og_track *t, int line, const double q_d_m[3], const double q_m[3],
                       const double p_d_m[3], const double p_m[3])
{
    og_track_add(t, q_d_m, q_m, p_d_m, p_m);
    og_track_line *l = NULL;
    for (int k = t->n_lines - 1; k >= 0 && l == NULL; k--) {
        if (t->lines[k].line == line) {
            l = &t->lines[k];
        }
    }
    if (l == NULL) {
        if (t->n_lines == OG_TRACK_MAX_LINES) {
            return;
        }
        l = &t->lines[t->n_lines++];
        memset(l, 0, sizeof(*l));
        l->line = line;
    }
    for (int i = 0; i < 3; i++) {
        const double e = q_d_m[i] - q_m[i];
        l->max_joint_error_m = fmax(l->max_joint_error_m, fabs(e));
        l->sum_sq_m2 += e * e;
        l->n++;
    }
}

char *og_track_lines_json(const og_track *t, char *buf, size_t n)
{
    if (n < 3) {
        if (n > 0) {
            buf[0] = '\0';
        }
        return buf;
    }
    size_t len = 1;
    buf[0] = '[';
    for (int k = 0; k < t->n_lines; k++) {
        const og_track_line *l = &t->lines[k];
        char item[128];
        int m = snprintf(item, sizeof(item),
                         "%s{\"line\": %d, \"max_joint_error_m\": %.4e, "
                         "\"rms_joint_error_m\": %.4e}",
                         k > 0 ? ", " : "", l->line, l->max_joint_error_m,
                         l->n > 0 ? sqrt(l->sum_sq_m2 / (double)l->n) : 0.0);
        if (m < 0 || len + (size_t)m + 2 > n) {
            break;
        }
        memcpy(buf + len, item, (size_t)m);
        len += (size_t)m;
    }
    buf[len++] = ']';
    buf[len] = '\0';
    return buf;
}
