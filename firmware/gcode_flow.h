/* gcode_flow.h - O-word control flow (LinuxCNC's subroutines, conditions and loops) over a
 * whole program text, with a program counter; every other line goes to a callback, in execution
 * order, with its own line number.
 *
 * Pure: no OS, no allocation, no clock. The text need not be NUL-terminated; "\r\n", "\n" and a
 * lone "\r" each end one line. An O-word line is one whose first non-blank character is O or o:
 *   O<n|name> sub / endsub [value] / return [value] / call [a1] [a2] ... (at most 30)
 *   O.. if v / elseif v / else / endif      O.. while v / endwhile      O.. do / while v
 *   O.. repeat v / endrepeat                O.. break / continue
 * n is digits (O0100 = O100 = O<100>), name as in #<name> (spaces and case ignored); v is a
 * value of gcode_expr.h (a condition is true when not 0). Comments may end an O-word line.
 * Subroutine definitions are skipped where they stand; a call finds its sub anywhere in the
 * text. A call saves #1..#30 (those of them params has), sets them to the arguments (the rest
 * 0), enters a new scope for the local #<names> (gcode_expr.h), and restores both on return;
 * return/endsub with a value sets the global #<_value> and #<_value_returned> = 1 (without one:
 * #<_value_returned> = 0). Matching O-words (endif of the if, ...) are checked. docs/gcode-
 * expressions.md has the full rules and what is left out (M98/M99, subroutine files).
 */
#ifndef OG_GCODE_FLOW_H
#define OG_GCODE_FLOW_H

#include "gcode.h"
#include "gcode_expr.h"
#include "og_error.h"
#include "og_real.h"

#include <stddef.h>

#ifdef __cplusplus
extern "C" {
#endif

/* A line callback's "stop here, successfully" (M2, M30, the closing '%'). */
#define OG_GFLOW_END 1
/* Deepest nesting of calls (LinuxCNC: 10) and of O-word blocks, calls included. */
#define OG_GFLOW_MAX_CALLS 10
#define OG_GFLOW_MAX_NEST 32
/* The parameters a call sets: #1..#30; the most arguments a call takes. */
#define OG_GFLOW_SUB_PARAMS 30
/* Subroutines whose place is remembered (more are found again by a scan of the text). */
#define OG_GFLOW_SUB_CACHE 16
/* Default bound on the lines run (plain and O-word), so an endless loop ends. */
#define OG_GFLOW_DEFAULT_MAX_LINES 10000000UL

/* Run one plain (non O-word) line of len bytes (no line end), numbered line_no; ctx as given
 * to og_gflow_run; err (never NULL) is the run's error to fill on failure. Values and
 * assignments on the line are the callback's, against the same og_gcode_params.
 * Returns OG_OK (go on), OG_GFLOW_END (stop the run successfully), or a negative og_err code
 * (stop the run with that error, described in err). */
typedef int (*og_gflow_line_fn)(void *ctx, const char *text, size_t len, int line_no,
                                og_gcode_error *err);

/* Bounds of one run; a NULL og_gflow_limits or a 0 field takes the default. */
typedef struct og_gflow_limits {
    int max_call_depth;      /* 1..OG_GFLOW_MAX_CALLS nested calls (default 10) */
    unsigned long max_lines; /* lines run before the run stops with an error (default 1e7) */
} og_gflow_limits;

/* An open O-word block (if, loop) or call. Names are offsets into the program text. */
typedef struct og_gflow_frame {
    int kind;
    size_t name_off;
    size_t name_len; /* the name as written after the O: digits or <...> */
    int line;        /* line of the O-word that opened it */
    size_t pos;      /* loops: where an iteration starts; calls: where the run returns */
    int pos_line;
    long count;      /* repeat: iterations left */
    int sub_line;    /* call: line of the sub */
} og_gflow_frame;

/* A subroutine found in the text. */
typedef struct og_gflow_sub {
    size_t name_off;
    size_t name_len;
    size_t body; /* first line after "O.. sub" */
    int body_line;
    int line;
} og_gflow_sub;

/* Working memory of a run (caller-provided so the run takes little stack; its contents need no
 * initialisation and mean nothing between runs). */
typedef struct og_gflow_work {
    og_gflow_frame stack[OG_GFLOW_MAX_NEST];
    int n;
    int calls;
    og_real saved[OG_GFLOW_MAX_CALLS][OG_GFLOW_SUB_PARAMS];
    og_real args[OG_GFLOW_SUB_PARAMS];
    og_gflow_sub subs[OG_GFLOW_SUB_CACHE];
    int n_subs;
    unsigned long lines;
} og_gflow_work;

/* Run the program text[0..len) from its first line: O-word lines are executed here against
 * params (conditions, arguments, #1..#30 and scopes of calls), every other line (blank and
 * comment lines too) goes to fn(ctx, ...) in execution order. On error the run stops where it
 * is: params keep what the run set until then.
 * Returns OG_OK (the text ran to its end with every block closed, or fn returned
 * OG_GFLOW_END), the negative code fn returned (err as fn filled it), or OG_EINVAL (err:
 * reason "O-word syntax", "unmatched O-word", "unclosed O-word block", "nested subroutine
 * definition", "undefined subroutine", "too many nested calls", "O-word nesting too deep",
 * "too many call arguments", "program runs too long" (err->line: the innermost loop's line),
 * "unclosed comment", any reason of og_gexpr_value (a condition, a count, an argument),
 * "named parameter table full" (#<_value>), "bad limits", "missing argument" (NULL work,
 * params or fn, NULL text with len > 0, len beyond OG_GCODE_MAX_TEXT)). */
int og_gflow_run(og_gflow_work *work, const char *text, size_t len, og_gcode_params *params,
                 og_gflow_line_fn fn, void *ctx, const og_gflow_limits *limits,
                 og_gcode_error *err);

#ifdef __cplusplus
}
#endif

#endif
