/* gcode.h - RS274/NGC (G-code) interpreter, LinuxCNC's dialect where a word's meaning is in
 * doubt: program text -> canonical motion blocks in machine coordinates.
 *
 * Pure: no OS, no allocation, no clock. The program text is given as (const char *, size_t) and
 * need not be NUL-terminated. Two entry points:
 *   og_gcode_parse  a whole program into a caller-provided array of blocks (all or nothing), or
 *                   only counted (blocks NULL) to size that array;
 *   og_gcode_line   one line at a time against a persistent og_gcode_state (MDI, streaming).
 *
 * Machine coordinates: the platform point p in metres with the origin at the isotropic pose.
 * Program coordinates are millimetres (G21, default) or inches (G20) in the active work
 * coordinate system: machine = program + work offset (G54..G59.3, G10) + G92 offset + tool
 * length offset (G43 H, G43.1); G53 gives machine coordinates for one block. Blocks are in SI
 * units (m, m/s, s, rad), absolute, machine coordinates.
 *
 * Supported (docs/gcode.md has the full rules): G0 G1 G2 G3 (I J K or R, helical with the third
 * axis, P turns), G4 P (s), G10 L2/L20 P, G17 G18 G19, G20 G21, G28 (rapid to p = 0, through the
 * given axes' point), G40, G43 H / G43.1 / G49, G53, G54..G59.3, G61 G61.1 G64 [P Q] (recorded),
 * G73 G81 G82 G83 with G98 G99, R Q P L, G80, G90 G91, G90.1 G91.1, G92 G92.1 G92.2 G92.3, G94,
 * G97, M0 M1 M2 M30, M3 M4 M5 S, M6 T, M7 M8 M9, F (units/min), N, comments ( ) and ;, '%'
 * delimiters. Line ends: LF, CR LF or a lone CR. Words are case-insensitive; spaces may separate
 * words and a letter from its number, never split a number. Anything else is an error with its
 * line, column and reason, naming the feature, and nothing of the program is returned.
 */
#ifndef OG_GCODE_H
#define OG_GCODE_H

#include "og_error.h"
#include "og_real.h"
#include "og_text.h"

#include <stddef.h>

#ifdef __cplusplus
extern "C" {
#endif

/* Size of og_gcode_error.detail, NUL included. */
#define OG_GCODE_DETAIL_LEN 128
/* Most blocks one line produces without a canned cycle: a dwell (G4), a tool change (M6), G28's
 * two rapids or one motion, a stop (M0 M2 M30). A canned cycle gives 4 or more per hole. */
#define OG_GCODE_MAX_PER_LINE 5
/* Work coordinate systems G54 G55 G56 G57 G58 G59 G59.1 G59.2 G59.3. */
#define OG_GCODE_N_COORD 9
/* Longest program text accepted (bytes), so lines and columns fit an int. */
#define OG_GCODE_MAX_TEXT ((size_t)1 << 30)

/* Where and why a program was refused. reason is a static string naming the rule broken (the
 * same for every instance: "unknown G code", "duplicate word", ...; NULL when there is no error);
 * detail is the specific message ("unknown G code G5", "duplicate word X"). line is 1-based;
 * column is the 1-based byte offset in the line of the word or character at fault (a tab counts
 * one), 0 when the error concerns no particular place. */
typedef struct og_gcode_error {
    int line;
    int column;
    const char *reason;
    char detail[OG_GCODE_DETAIL_LEN];
} og_gcode_error;

/* Start an error report for the parser, its expressions and its flow: line, column and reason
 * set, the detail empty; returns a builder on e->detail for the specific message. */
og_sbuf og_gcode_err_at(og_gcode_error *e, int line, int col, const char *reason);

/* Report an error whose detail is its reason. Returns OG_EINVAL. */
int og_gcode_fail(og_gcode_error *e, int line, int col, const char *reason);

/* What a block does. */
enum og_gcode_kind {
    OG_GCODE_RAPID = 1, /* G0 or G28: straight line, only the joint limits bound its time */
    OG_GCODE_LINE = 2,  /* G1: straight line at the feed rate */
    OG_GCODE_ARC = 3,   /* G2 (clockwise) or G3 (counter-clockwise): circular arc at the feed */
    OG_GCODE_DWELL = 4, /* G4 P: stay still for dwell_s */
    OG_GCODE_PAUSE = 5, /* M0, or M6 (a tool change): stop until the operator resumes */
    OG_GCODE_END = 6,   /* M2 or M30: end of program */
};

/* Coolant bits of og_gcode_aux.coolant. */
#define OG_GCODE_MIST 1u  /* M7 */
#define OG_GCODE_FLOOD 2u /* M8 (M9 clears both) */

/* The modal state a block runs under that moves nothing: spindle, coolant, tool, path control.
 * The planner copies it into its entries (for the MDI status, the log, the blending to come). */
typedef struct og_gcode_aux {
    int spindle;         /* 0 stopped (M5), 3 clockwise (M3), 4 counter-clockwise (M4) */
    og_real spindle_rpm; /* S, revolutions per minute (0 none given) */
    unsigned coolant;    /* OG_GCODE_MIST | OG_GCODE_FLOOD */
    int tool;            /* tool in the spindle (T then M6), 0 none */
    int path_mode;       /* 61 exact path (G61, the default), 611 exact stop (G61.1), 64 (G64) */
    og_real blend_tol_m; /* G64 P: path tolerance (m), 0 none given */
    og_real naive_tol_m; /* G64 Q: naive cam tolerance (m), 0 none given */
} og_gcode_aux;

/* One canonical command, absolute, SI units. */
typedef struct og_gcode_block {
    enum og_gcode_kind kind;
    int line;     /* source line (1-based) */
    int column;   /* column of the word that caused it (motion code, first axis word, G4, M) */
    long n_word;  /* the line's N number, -1 when it has none */
    char word[8]; /* the code that caused it: "G0", "G1", "G2", "G3", "G28", "G4", "M0", "M6",
                     "G81" (every block of a canned cycle), ... */
    og_real start_m[3]; /* position before the block (m) */
    og_real end_m[3];   /* position after the block (m); = start_m for DWELL, PAUSE, END */
    og_real feed_m_s;   /* LINE, ARC: F converted to m/s; 0 otherwise */
    /* ARC only: p(a) = centre + radius (cos a u + sin a v) + (a / sweep_rad) helix_m n, a from
     * 0 to sweep_rad. u = (start - centre) / radius, v = n x u with n the plane normal (G17: +z,
     * G18: +y, G19: +x), so sweep_rad > 0 is counter-clockwise about n (G3), < 0 clockwise
     * (G2); |sweep_rad| = 2 pi for a full circle, more with P turns (2 pi (P - 1) added).
     * helix_m: the displacement along n over the whole arc (a helix), 0 for a planar arc.
     * end_m is the arc's end. */
    og_real centre_m[3];
    og_real u[3];
    og_real v[3];
    og_real radius_m;
    og_real sweep_rad;
    og_real helix_m;
    int plane;       /* 17, 18 or 19: the plane in effect (every block) */
    og_real dwell_s; /* DWELL: P in seconds; 0 otherwise */
    og_real offset_m[3]; /* machine - program coordinates in effect (work, G92, tool length) */
    og_gcode_aux aux; /* spindle, coolant, tool, path control in effect */
} og_gcode_block;

/* One tool of the tool table (LinuxCNC's tool.tbl: T, Z, D). */
typedef struct og_gcode_tool {
    int number;         /* T number, >= 1 */
    og_real length_m;   /* length offset along +z (G43 H): the spindle point is this far above
                           the tool tip */
    og_real diameter_m; /* for the record (no cutter compensation) */
} og_gcode_tool;

/* What the interpreter is set up with (constant while it runs; the caller's storage). */
typedef struct og_gcode_setup {
    og_real work_offset_m[OG_GCODE_N_COORD][3]; /* G54..G59.3 at the start (machine - program) */
    const og_gcode_tool *tools; /* the tool table, n_tools entries; NULL: none (G43 H refused) */
    size_t n_tools;
    int spindle_external;  /* 1: M3 M4 M5, M7 M8 M9 accepted and passed on (an operator- or
                              PLC-run spindle); 0: M3 M4 M7 M8 refused (no spindle driven) */
    og_real min_feed_m_s;  /* a feed move slower than this is refused (0: any feed > 0) */
} og_gcode_setup;

struct og_gcode_params; /* gcode_expr.h */
struct og_gflow_work;   /* gcode_flow.h */

/* Modal state of the interpreter between lines. Fields are read-only for callers, except
 * params. */
typedef struct og_gcode_state {
    og_real pos_m[3]; /* current position, machine coordinates (m) */
    int motion;       /* active motion mode, the G code times ten: 0 10 20 30 (G0..G3), 730 810
                         820 830 (canned cycles), -1 none (at the start, after G80) */
    int plane;        /* 17, 18 or 19 */
    int inches;       /* 1 after G20, 0 after G21 */
    int incremental;  /* 1 after G91, 0 after G90 */
    int ijk_absolute; /* 1 after G90.1 (arc centres absolute), 0 after G91.1 (the default) */
    og_real feed;     /* last F as written (program units per minute), 0 = none yet */
    int ended;        /* 0, or 2 / 30 once M2 / M30 ran: nothing may follow */
    /* coordinate systems */
    const og_gcode_setup *setup;                /* never NULL after og_gcode_init */
    og_real work_offset_m[OG_GCODE_N_COORD][3]; /* current values (G10 changes them) */
    int coord;                                  /* active system, 0 = G54 .. 8 = G59.3 */
    og_real g92_m[3];  /* G92 offset (m) */
    int g92_on;        /* applied (G92, G92.3) or not (G92.1, G92.2, at the start) */
    og_real tool_offset_m[3]; /* tool length offset (G43 H: (0, 0, length); G43.1: given) */
    int tool_comp;     /* 0 (G49), 430 (G43), 431 (G43.1) */
    int tool_selected; /* T, -1 none */
    og_gcode_aux aux;  /* spindle, coolant, tool loaded, path mode: copied into every block */
    /* canned cycles (modal values, kept between the lines of a series) */
    int retract_r;     /* 1 after G99 (retract to R), 0 after G98 (to the start's level) */
    og_real cycle_r_m, cycle_z_m, cycle_q_m, cycle_p_s; /* R, Z, Q (program units -> m), P */
    int cycle_has;     /* bits: 1 R, 2 Z, 4 Q, 8 P seen in the series */
    int cycle_series;  /* 1 while contiguous cycle lines run: cycle_level_m holds */
    og_real cycle_level_m; /* the drilling axis's machine coordinate before the series */
    /* parameters and expressions (gcode_expr.h): NULL after og_gcode_init, and then '#' and
     * '[' are refused; a caller may point it at its og_gcode_params */
    struct og_gcode_params *params;
} og_gcode_state;

/* Defaults: no work offsets, no tool table, spindle words accepted (external), no minimum feed
 * beyond > 0. */
void og_gcode_setup_defaults(og_gcode_setup *s);

/* Initial state: position start_m (machine, m; NULL = the isotropic pose p = 0), setup (caller's
 * storage, kept by pointer; NULL = og_gcode_setup_defaults), G54 with setup's offsets, no G92,
 * G49, no tool, spindle stopped, G61, no motion mode, G17, G21 (mm), G90, G91.1, G98, no feed. */
void og_gcode_init(og_gcode_state *s, const og_real start_m[3], const og_gcode_setup *setup);

/* The program coordinates (m, not program units) of machine point m_m in s's active system. */
void og_gcode_to_program(const og_gcode_state *s, const og_real m_m[3], og_real prog_m[3]);

/* Set the current programmed position (m), keeping the modal state: where the machine really is
 * after an interrupted move (an MDI stop). NULL arguments do nothing. */
void og_gcode_set_position(og_gcode_state *s, const og_real pos_m[3]);

/* Interpret one line of len bytes (no line end needed; CR and LF are whitespace), numbered
 * line_no for the error reports. On success writes its blocks to out[0..max_out-1] in execution
 * order (dwell, tool change, G28 or motion or canned cycle, stop), sets *n_out and updates s;
 * out NULL (max_out ignored) only counts them. On error s and out are untouched, *n_out = 0 and
 * err (may be NULL) says where and why; a line that produces more than max_out blocks is such
 * an error ("line produces more than N blocks"). A line holding only '%' is an error here:
 * og_gcode_parse handles the delimiters.
 * Returns OG_OK, or OG_EINVAL (program error, described in err; or a NULL argument). */
int og_gcode_line(og_gcode_state *s, const char *text, size_t len, int line_no,
                  og_gcode_block *out, size_t max_out, int *n_out, og_gcode_error *err);

/* Interpret a whole program of len bytes (lines end with LF, CR LF or a lone CR; a UTF-8 byte
 * order mark at the start is skipped), starting at start_m (machine, m; NULL = p = 0) with setup
 * (NULL = defaults). When the first non-blank line is "%", the program runs to the next "%" line
 * and anything after it is ignored; a "%" anywhere else, or an unclosed one, is an error.
 * Nothing may follow M2 / M30 but blank and comment lines. Blocks go to
 * blocks[0..max_blocks-1]; *n_blocks is their count (0 on error: nothing runs). blocks NULL
 * only counts them (max_blocks ignored): the size of the array to allocate.
 * Returns OG_OK, or OG_EINVAL (program error or more than max_blocks blocks, described in err
 * (may be NULL); or a NULL argument, text longer than OG_GCODE_MAX_TEXT, a start_m component
 * not finite or beyond 1000 m: err->line = 0 then). */
int og_gcode_parse(const char *text, size_t len, const og_real start_m[3],
                   const og_gcode_setup *setup, og_gcode_block *blocks, size_t max_blocks,
                   size_t *n_blocks, og_gcode_error *err);

/* og_gcode_parse with LinuxCNC's parameters, expressions and O-word control flow: numbered and
 * named parameters and their assignments (#1 = 5, #<depth> = [#1 * 2]), values as expressions
 * (X[#1 + 2], Z-#<depth>, SIN[30]) against params (the caller's, initialised with
 * og_gexpr_params_init: the program starts with them), and O-word subroutines, conditions and
 * loops run by og_gflow_run in flow (the caller's working storage, about 5 KB). params NULL:
 * '#' and '[' are refused; flow NULL: O-words are refused. Same returns as og_gcode_parse; the
 * errors of gcode_expr.h and gcode_flow.h too. */
int og_gcode_parse_full(const char *text, size_t len, const og_real start_m[3],
                        const og_gcode_setup *setup, struct og_gcode_params *params,
                        struct og_gflow_work *flow, og_gcode_block *blocks, size_t max_blocks,
                        size_t *n_blocks, og_gcode_error *err);

/* Write "line 7, column 12: unknown G code G5" (or "line 7: ..." when column is 0, or only the
 * message when line is 0) into buf of size n, always NUL-terminated when n > 0, truncated if
 * needed. Returns the length the full message has (excluding the NUL), as snprintf does. */
size_t og_gcode_error_format(const og_gcode_error *e, char *buf, size_t n);

#ifdef __cplusplus
}
#endif

#endif
