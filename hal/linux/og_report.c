/* og_report.c - human-readable text for core errors and violations. */
#include "og_report.h"

#include <stdio.h>

char og_report_axis(int i)
{
    return (i >= 0 && i < 3) ? "xyz"[i] : '-';
}

char *og_report_violation(char *buf, size_t n, int err, const og_violation *v)
{
    if (v == NULL || v->constraint == OG_CONSTRAINT_NONE) {
        snprintf(buf, n, "%s", og_strerror(err));
        return buf;
    }
    const char *unit = og_constraint_unit(v->constraint);
    const char *sp = unit[0] != '\0' ? " " : "";
    char where[32] = "";
    if (v->axis >= 0 && v->axis < 3) {
        snprintf(where, sizeof(where), " on %c", og_report_axis(v->axis));
    }
    char when[48] = "";
    if (v->t_s > 0) {
        snprintf(when, sizeof(when), " at t = %.6g s", (double)v->t_s);
    }
    if (v->constraint == OG_CONSTRAINT_FINITE || v->constraint == OG_CONSTRAINT_SINGULAR ||
        v->constraint == OG_CONSTRAINT_ASSEMBLY) {
        snprintf(buf, n, "%s: %s%s%s", og_strerror(err), og_constraint_name(v->constraint), where,
                 when);
        return buf;
    }
    snprintf(buf, n, "%s: %s%s%s: value %.6g%s%s, limit %.6g%s%s, off by %.3g%s%s",
             og_strerror(err), og_constraint_name(v->constraint), where, when, (double)v->value,
             sp, unit, (double)v->limit, sp, unit, (double)v->excess, sp, unit);
    return buf;
}
