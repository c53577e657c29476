/* og_report.h - human-readable text for core errors and violations (command-line tools, logs). */
#ifndef OG_REPORT_H
#define OG_REPORT_H

#include <stddef.h>

#include "firmware/og_error.h"

#ifdef __cplusplus
extern "C" {
#endif

/* Write "REASON: CONSTRAINT on AXIS: value V UNIT, limit L UNIT, off by E UNIT" into buf (n
 * bytes) for error err with violation v (v may be NULL: the reason alone). Returns buf. */
char *og_report_violation(char *buf, size_t n, int err, const og_violation *v);

/* Axis letter of index i ('x', 'y', 'z', or '-' outside 0..2). */
char og_report_axis(int i);

#ifdef __cplusplus
}
#endif

#endif
