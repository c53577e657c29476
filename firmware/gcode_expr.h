/* gcode_expr.h - RS274/NGC values: numbers, parameters (#1, #<name>) and expressions ([...],
 * functions, binary operators), and parameter assignments staged until the line is read.
 *
 * Pure: no OS, no allocation, no clock. The reference is LinuxCNC's dialect (docs/gcode-
 * expressions.md has the full rules and what is left out). Text is (const char *, size_t, index):
 * one line, comments already removed by the caller; columns in errors are the index + 1.
 *
 * Values:  number    [+|-] digits [. digits], at most 9 integer digits, 18 significant digits
 *                    kept, no exponent; the value is mantissa / 10^fraction, exactly as the
 *                    G-code lexer computes it (bit for bit)
 *          #k        numbered parameter k (k itself a value: #1, ##1, #[1+2])
 *          #<name>   named parameter (spaces and case ignored); #<_name> global, else local to
 *                    the call level (subroutine) that set it
 *          [expr]    binary operators, from the highest precedence: **; * / MOD; + -;
 *                    EQ NE GT GE LT LE; AND OR XOR; left associative (2 ** 3 ** 2 = 64)
 *          F[expr]   ABS ACOS ASIN COS EXP FIX FUP LN ROUND SIN SQRT TAN (degrees), ATAN[y]/[x]
 *                    (degrees, -180..180), EXISTS[#<name>] / EXISTS[#k] (1 or 0)
 *          +v, -v    a sign before any value (a sign directly before digits is the number's)
 * Whitespace may separate any two tokens but not split a number.
 */
#ifndef OG_GCODE_EXPR_H
#define OG_GCODE_EXPR_H

#include "gcode.h"
#include "og_error.h"
#include "og_real.h"

#include <stddef.h>
#include <stdint.h>

#ifdef __cplusplus
extern "C" {
#endif

/* Largest count of numbered parameters (#1..#5399, LinuxCNC's table without #0). */
#define OG_GEXPR_MAX_NUMBERED 5399
/* Named parameters: table size, longest name (characters after normalisation, NUL excluded). */
#ifndef OG_GEXPR_MAX_NAMES
#define OG_GEXPR_MAX_NAMES 64
#endif
#define OG_GEXPR_NAME_LEN 31
/* Most assignments one line may stage. */
#define OG_GEXPR_MAX_PENDING 16
/* Deepest nesting of values inside values ([ ], #, functions, signs), to bound the recursion. */
#define OG_GEXPR_MAX_DEPTH 32
/* Two values are EQ when closer than this (LinuxCNC's TOLERANCE_EQUAL). */
#define OG_GEXPR_EQ_TOL OG_R(1e-6)
/* Scope (og_gexpr_named.level) of the global names, those starting with '_'. */
#define OG_GEXPR_GLOBAL (-1)

/* One named parameter. name is normalised (lower case, no spaces), "" never used. */
typedef struct og_gexpr_named {
    char name[OG_GEXPR_NAME_LEN + 1];
    int level; /* OG_GEXPR_GLOBAL, or the call level that set it (0: main program) */
    og_real value;
} og_gexpr_named;

/* Parameter storage. #k is num[k - 1] for 1 <= k <= n (n <= OG_GEXPR_MAX_NUMBERED; n = 0 and
 * num = NULL: no numbered parameters). level is the current call level (0 main program; the
 * O-word driver raises it for a subroutine, og_gexpr_scope_enter/leave). Fields are read-only
 * for callers: use the functions below. */
typedef struct og_gcode_params {
    og_real *num;
    size_t n;
    int level;
    int n_named;
    og_gexpr_named named[OG_GEXPR_MAX_NAMES];
} og_gcode_params;

/* One staged assignment. */
typedef struct og_gexpr_assign {
    int named;     /* 1: #<name>, 0: #index */
    size_t index;  /* numbered: 1..n */
    char name[OG_GEXPR_NAME_LEN + 1];
    int level;     /* named: scope it is set in */
    og_real value;
} og_gexpr_assign;

/* The assignments of one line, in the order written. Start it with n = 0 (or pending_apply). */
typedef struct og_gexpr_pending {
    int n;
    og_gexpr_assign a[OG_GEXPR_MAX_PENDING];
} og_gexpr_pending;

/* A plain number as the lexer reads it: significant digits, how many follow the point, sign. */
typedef struct og_gexpr_num {
    uint64_t mant;
    int frac;
    int neg;
    og_real value; /* mant / 10^frac, negated when neg and mant != 0 (never -0) */
} og_gexpr_num;

/* Start a parameter set: numbered parameters in storage[0..n-1] (zeroed; storage may be NULL
 * when n = 0), no named parameter, call level 0. n beyond OG_GEXPR_MAX_NUMBERED is cut to it.
 * Returns OG_OK, or OG_EINVAL (p NULL, or storage NULL with n > 0: nothing done). */
int og_gexpr_params_init(og_gcode_params *p, og_real *storage, size_t n);

/* Read / write numbered parameter #k (1 <= k <= p->n).
 * Returns OG_OK, or OG_EINVAL (k out of range, NULL argument, v not finite for set). */
int og_gexpr_param_get(const og_gcode_params *p, long k, og_real *v);
int og_gexpr_param_set(og_gcode_params *p, long k, og_real v);

/* Read / write named parameter name (NUL-terminated, as between < >: spaces and case ignored;
 * a leading '_' makes it global, else it is local to p->level). Set creates it when needed.
 * Returns OG_OK, or OG_EINVAL (not defined (get), empty or longer than OG_GEXPR_NAME_LEN,
 * table full (set), v not finite (set), NULL argument). */
int og_gexpr_named_get(const og_gcode_params *p, const char *name, og_real *v);
int og_gexpr_named_set(og_gcode_params *p, const char *name, og_real v);

/* Enter a subroutine's scope (level + 1) / leave it: its local names are forgotten, level - 1
 * (leave at level 0 does nothing). #1..#30 are the O-word driver's business (gcode_flow.h). */
void og_gexpr_scope_enter(og_gcode_params *p);
void og_gexpr_scope_leave(og_gcode_params *p);

/* Read a plain number at text[*k] (no whitespace skipped), the lexer's syntax and value.
 * On success *k is past it. A number directly followed by '.' (1.2.3) is malformed; by 'e' and
 * a digit, an exponent. line: the line number for err.
 * Returns OG_OK, or OG_EINVAL (err: "malformed number", "value out of range" (more than 9
 * integer digits), "exponent in a number"; *k unchanged). */
int og_gexpr_number(const char *text, size_t len, size_t *k, og_gexpr_num *num,
                    og_gcode_error *err, int line);

/* Read one value at text[*k] (leading whitespace skipped): a number, #..., [...], a function or
 * a signed value, against params (read only; NULL: no parameters at all). A plain number
 * directly followed by '+', '-' or '.' is malformed, as in the lexer (X1-2). On success *value
 * is finite (never -0) and *k is past the value (trailing whitespace not consumed).
 * Returns OG_OK, or OG_EINVAL (err (may be NULL) says where and why, reason one of:
 * "malformed number", "value out of range", "exponent in a number", "spaces inside numbers are
 * not allowed", "value expected", "unclosed bracket", "unknown operator", "unknown function",
 * "'[' expected", "division by zero", "argument outside the function's domain",
 * "value not finite", "expression nested too deep", "parameter number out of range",
 * "parameter number not an integer", "named parameter not defined", "bad parameter name",
 * "missing argument" (NULL text, k or value); *k unchanged). */
int og_gexpr_value(const char *text, size_t len, size_t *k, const og_gcode_params *params,
                   og_real *value, og_gcode_error *err, int line);

/* Read one assignment "#k = value" or "#<name> = value" at text[*k] ('#' there, whitespace
 * allowed between the parts) and stage it in pending; nothing changes in params until
 * og_gexpr_pending_apply. Values read on the rest of the line see the old parameters.
 * Returns OG_OK (*k past the value), or OG_EINVAL (err: the reasons of og_gexpr_value, and
 * "malformed parameter assignment" ('#' or '=' missing), "too many parameter assignments on one
 * line" (more than OG_GEXPR_MAX_PENDING), "named parameter table full" (counting the names the
 * line creates); *k unchanged, pending unchanged). */
int og_gexpr_assignment(const char *text, size_t len, size_t *k, const og_gcode_params *params,
                        og_gexpr_pending *pending, og_gcode_error *err, int line);

/* Apply the staged assignments in order (a later one to the same parameter wins), then empty
 * pending. All or nothing: nothing is applied on error.
 * Returns OG_OK, or OG_EINVAL (err (may be NULL): "named parameter table full" when params
 * changed since staging, "parameter number out of range" likewise; "missing argument"). */
int og_gexpr_pending_apply(og_gcode_params *params, og_gexpr_pending *pending,
                           og_gcode_error *err);

#ifdef __cplusplus
}
#endif

#endif
