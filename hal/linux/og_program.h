/* og_program.h - a part program from a file: read, interpreted from the isotropic pose, planned
 * and pre-checked as a whole (firmware/gcode.h, firmware/planner.h), for og-firmware and og-sim
 * (--check, --program). Programs start at the isotropic pose: the runner first brings the
 * machine there. */
#ifndef OG_PROGRAM_H
#define OG_PROGRAM_H

#include <stddef.h>
#include <stdio.h>

#include "firmware/gcode.h"
#include "firmware/machine.h"
#include "firmware/planner.h"

#ifdef __cplusplus
extern "C" {
#endif

/* Largest program file read (bytes). */
#define OG_PROGRAM_MAX_BYTES ((size_t)16 << 20)

typedef struct og_program {
    const char *path;         /* as given (not copied) */
    const og_machine *machine; /* the machine it was planned for (caller's, not copied) */
    og_gcode_block *blocks;   /* n_blocks, heap */
    size_t n_blocks;
    og_plan_entry *entries;   /* the plan's storage, heap */
    og_traj_knot *knots;      /* blending's (G64): the profiles, heap; NULL without G64 */
#ifdef OG_REAL_FIXED
    og_fx_traj_knot *fx_knots; /* knots compiled for the fixed servo path, heap */
#endif
    og_blend_piece *pieces;
    og_real (*qp)[3], (*qpp)[3], *vlim;
    og_plan plan;
    og_check_report rep;
    int n_pauses;             /* M0 entries in the plan */
} og_program;

/* Read path, interpret it from p = 0 with setup (work offsets, tool table, spindle; NULL =
 * defaults), plan it and pre-check it with bus_load (the configured cyclic load, a fraction;
 * 0 = not on a bus) and max_duration_s (a longer program is refused; 0 = no limit). Returns 0
 * when the program may run; 1 when it may not: a program error (err says "PATH:LINE:COLUMN:
 * reason"), pre-check violations (err says how many; og_program_print_check lists them) or too
 * long a duration (err gives it and the limit); a negative errno when the file cannot be read
 * (err says why, naming the file). err: n bytes, NUL-terminated. Free with og_program_free
 * whatever the result. */
int og_program_load(og_program *p, const char *path, const og_machine *m,
                    const og_gcode_setup *setup, double bus_load, double max_duration_s,
                    char *err, size_t n);

/* og_program_load with a progress line on progress (NULL: none) once the pre-check has run
 * after_s seconds: "PATH: planned 24000 of 60000 lines..." then "checked ...", at most four a
 * second ('\r'-updated on a terminal, one line each otherwise), a final newline on a terminal.
 * og_program_load is this with stderr and 1 s. Same returns. */
int og_program_load_progress(og_program *p, const char *path, const og_machine *m,
                             const og_gcode_setup *setup, double bus_load, double max_duration_s,
                             FILE *progress, double after_s, char *err, size_t n);

/* The pre-check report for people: duration, peak joint speed, acceleration and force per axis
 * (with their lines), peak path speed, bus load, then every violation as "PATH: line L: ...". */
void og_program_print_check(FILE *f, const og_program *p);

/* Release what og_program_load allocated (p may be partly filled or zeroed). */
void og_program_free(og_program *p);

#ifdef __cplusplus
}
#endif

#endif
