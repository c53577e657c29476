/* gcode.c - RS274/NGC interpreter, LinuxCNC's dialect (see gcode.h and docs/gcode.md).
 *
 * Each line is read in two passes: a lexer turns it into words (letter + number) and checks the
 * word-level rules (number syntax, ranges, duplicates, modal groups, N first); then the line is
 * executed in RS274/NGC order against a copy of the modal state: feed, spindle speed, tool
 * select, tool change, spindle, coolant, dwell, plane, units, cutter compensation, tool length
 * offset, coordinate system, path control, distance modes, retract mode, G28 / G10 / G92, the
 * motion (or canned cycle), stop. The copy is committed only when the whole line is legal, so a
 * refused line changes nothing.
 */
#include "gcode.h"

#include "gcode_expr.h"
#include "gcode_flow.h"
#include "og_text.h"

#include <stdint.h>
#include <string.h>

/* Geometric tolerances (m). POS_EPS: two points closer than this are the same point (full
 * circle, zero chord); the float build sees ~3e-8 m of rounding at 0.3 m. */
#ifdef OG_REAL_FLOAT
#define POS_EPS_M OG_R(1e-7)
#else
#define POS_EPS_M OG_R(1e-9)
#endif
#define MIN_RADIUS_M OG_R(1e-6)
/* An arc's end may be off its circle by min(0.5 mm, max(0.005 mm, 0.1 % of the radius)), the
 * LinuxCNC rule; the end is then moved radially onto the circle. */
#define ARC_TOL_ABS_M OG_R(5e-6)
#define ARC_TOL_REL OG_R(1e-3)
#define ARC_TOL_MAX_M OG_R(5e-4)
/* G73's retract after each peck and G83's stop above the last depth: LinuxCNC's 0.010 inch. */
#define PECK_CLEAR_M OG_R(0.000254)
/* Most holes one canned-cycle line repeats (L) and pecks one hole takes. */
#define MAX_L 1000
#define MAX_PECKS 10000

/* Word ranges, in program units. */
#define MAX_COORD OG_R(1e5)
#define MAX_FEED OG_R(1e7)
#define MAX_DWELL_S OG_R(1e5)
#define MAX_SPEED OG_R(1e6)
#define MAX_POS_M OG_R(1000.0)
#define MAX_N 99999999UL
#define MAX_TOOL 99999

/* Number lexer: at most 9 integer digits (|value| < 1e9), 18 significant digits kept. */
#define MAX_INT_DIGITS 9
#define MAX_SIG_DIGITS 18
#define MAX_FRAC_DIGITS 18

/* Modal groups of G codes (LinuxCNC's numbers) and of M codes. */
#define N_GROUPS 15
#define MAX_G 16
#define M_STOP 4
#define M_TOOL 6
#define M_SPINDLE 7
#define M_COOLANT 8
#define N_M_GROUPS 9

static const char *const reason_unexpected = "unexpected character";
static const char *const reason_unsupported_word = "unsupported word";
static const char *const reason_unsupported = "unsupported feature";
static const char *const reason_malformed = "malformed number";
static const char *const reason_space_number = "spaces inside numbers are not allowed";
static const char *const reason_no_letter = "number without a word letter";
static const char *const reason_range = "value out of range";
static const char *const reason_duplicate = "duplicate word";
static const char *const reason_unknown_g = "unknown G code";
static const char *const reason_unknown_m = "unknown M code";
static const char *const reason_modal = "two codes of the same modal group";
static const char *const reason_n_first = "N word must come first";
static const char *const reason_n_integer = "N must be an integer >= 0";
static const char *const reason_f_positive = "F must be > 0";
static const char *const reason_feed_min = "feed below the minimum";
static const char *const reason_p_positive = "P must be >= 0";
static const char *const reason_g4_p = "G4 needs P";
static const char *const reason_word_unused = "word not used by any command of the line";
static const char *const reason_no_feed = "feed rate F not set";
static const char *const reason_no_motion = "axis words without a motion mode";
static const char *const reason_offset_unused = "I, J, K and R need a G2 or G3 move";
static const char *const reason_arc_needs = "arc needs its offsets or R";
static const char *const reason_offset_normal = "offset along the plane normal";
static const char *const reason_r_and_ijk = "R and I, J, K in one arc";
static const char *const reason_turns = "P (turns) must be a whole number from 1 to 1000";
static const char *const reason_r_far = "R arc: endpoint too far for the radius";
static const char *const reason_r_same = "R arc: endpoint equal to the start";
static const char *const reason_radius_small = "arc radius too small";
static const char *const reason_off_circle = "arc endpoint not on the circle";
static const char *const reason_axes_twice = "a motion and G10, G28, G43.1 or G92 on one line";
static const char *const reason_g53 = "G53 needs G0 or G1 and G90";
static const char *const reason_g10 = "G10 needs L2 or L20 and P0..P9";
static const char *const reason_tool = "tool not in the tool table";
static const char *const reason_spindle = "no spindle driven";
static const char *const reason_cycle = "canned cycle parameters";
static const char *const reason_last = "M2 and M30 must be last";
static const char *const reason_unclosed = "unclosed comment";
static const char *const reason_nested = "nested comment";
static const char *const reason_close_paren = "comment not opened";
static const char *const reason_percent = "% must be alone on the first and last lines";
static const char *const reason_percent_open = "program opened with % is not closed";
static const char *const reason_too_long = "program too long";
static const char *const reason_line_blocks = "line produces too many blocks";
static const char *const reason_text_long = "program text too long";
static const char *const reason_null = "missing argument";
static const char *const reason_start = "start position not finite or out of range";

/* ----- characters ----- */

static int is_space(char c)
{
    return c == ' ' || c == '\t' || c == '\r' || c == '\n' || c == '\f' || c == '\v';
}

static int is_digit(char c)
{
    return c >= '0' && c <= '9';
}

static int is_letter(char c)
{
    return (c >= 'A' && c <= 'Z') || (c >= 'a' && c <= 'z');
}

static char to_upper(char c)
{
    return (c >= 'a' && c <= 'z') ? (char)(c - 'a' + 'A') : c;
}

/* ----- errors ----- */

og_sbuf og_gcode_err_at(og_gcode_error *e, int line, int col, const char *reason)
{
    og_sbuf b;
    e->line = line;
    e->column = col;
    e->reason = reason;
    og_sb_init(&b, e->detail, sizeof e->detail);
    return b;
}

int og_gcode_fail(og_gcode_error *e, int line, int col, const char *reason)
{
    og_sbuf b = og_gcode_err_at(e, line, col, reason);
    og_sb_puts(&b, reason);
    return OG_EINVAL;
}

/* An error whose detail is the message msg. */
static int fail_msg(og_gcode_error *e, int line, int col, const char *reason, const char *msg)
{
    og_sbuf b = og_gcode_err_at(e, line, col, reason);
    og_sb_puts(&b, msg);
    return OG_EINVAL;
}

/* ----- lexer ----- */

typedef struct number {
    uint64_t mant; /* significant digits */
    int frac;      /* how many of them follow the point */
    int neg;
    og_real value;
} number;

typedef struct word {
    char letter;      /* upper case */
    int col;          /* 1-based column of the letter */
    const char *text; /* the word as written, letter first */
    size_t text_len;
    number num;
    int code10; /* G, M: the code times ten (G17.1 -> 171); N: the number */
    int group;  /* G, M: modal group */
} word;

typedef struct parsed_line {
    int n_words;
    int first_col;
    int has[26];
    word w[26];          /* the other letters, by letter */
    int group[N_GROUPS]; /* index in g of the G code of each modal group, -1 */
    word g[MAX_G];
    int n_g;
    int mgroup[N_M_GROUPS]; /* index in m of the M code of each group, -1 */
    word m[N_M_GROUPS];
    int n_m;
    unsigned coolant_on; /* M7 / M8 bits of the line (both may appear together) */
    int g80;             /* G80 on the line (kept out of group[1]: it may go with G0..G3) */
    word g80_word;
    const og_gcode_params *params; /* the values of '#' and '[' (NULL: refused) */
    og_gexpr_pending *pending;     /* the line's assignments, applied once it ran */
} parsed_line;

static const og_real pow10_table[MAX_FRAC_DIGITS + 1] = {
    OG_R(1e0),  OG_R(1e1),  OG_R(1e2),  OG_R(1e3),  OG_R(1e4),  OG_R(1e5),  OG_R(1e6),
    OG_R(1e7),  OG_R(1e8),  OG_R(1e9),  OG_R(1e10), OG_R(1e11), OG_R(1e12), OG_R(1e13),
    OG_R(1e14), OG_R(1e15), OG_R(1e16), OG_R(1e17), OG_R(1e18),
};

static uint64_t ipow10(int k)
{
    uint64_t r = 1;
    while (k-- > 0) {
        r *= 10;
    }
    return r;
}

/* Number at t[*k..len): [+-] digits [. digits], at least one digit. Returns 0 (ok, *k past
 * it), 1 (malformed), 2 (more than MAX_INT_DIGITS integer digits). */
static int lex_number(const char *t, size_t len, size_t *k, number *num)
{
    size_t i = *k;
    int any = 0, int_digits = 0, sig = 0, too_big = 0;

    num->mant = 0;
    num->frac = 0;
    num->neg = 0;
    if (i < len && (t[i] == '+' || t[i] == '-')) {
        num->neg = t[i] == '-';
        i++;
    }
    while (i < len && is_digit(t[i])) {
        int d = t[i] - '0';
        any = 1;
        i++;
        if (num->mant == 0 && d == 0) {
            continue; /* leading zero */
        }
        if (++int_digits > MAX_INT_DIGITS) {
            too_big = 1;
        } else {
            num->mant = num->mant * 10 + (uint64_t)d;
            sig++;
        }
    }
    if (i < len && t[i] == '.') {
        i++;
        while (i < len && is_digit(t[i])) {
            int d = t[i] - '0';
            any = 1;
            i++;
            if (sig < MAX_SIG_DIGITS && num->frac < MAX_FRAC_DIGITS) {
                num->mant = num->mant * 10 + (uint64_t)d;
                num->frac++;
                if (num->mant != 0) {
                    sig++;
                }
            }
        }
    }
    *k = i;
    if (!any || (i < len && (t[i] == '.' || t[i] == '+' || t[i] == '-'))) {
        return 1;
    }
    if (too_big) {
        return 2;
    }
    num->value = (og_real)num->mant / pow10_table[num->frac];
    if (num->neg && num->mant != 0) {
        num->value = -num->value;
    }
    return 0;
}

/* The value times ten when it is a multiple of 0.1 and below 10000, else -1. */
static int code_times_ten(const number *num)
{
    uint64_t v;
    if (num->neg && num->mant != 0) {
        return -1;
    }
    if (num->frac == 0) {
        v = num->mant * 10;
    } else {
        uint64_t p = ipow10(num->frac - 1);
        if (num->mant % p != 0) {
            return -1;
        }
        v = num->mant / p;
    }
    return v < 100000 ? (int)v : -1;
}

/* The value as an integer when it is a whole number (|v| < 1e9), else *ok = 0. */
static long whole(const number *num, int *ok)
{
    uint64_t p = ipow10(num->frac);
    *ok = num->mant % p == 0;
    long v = (long)(num->mant / p);
    return num->neg ? -v : v;
}

/* Modal group of a supported G code (times ten), -1 when it is not one. Group 0: non-modal;
 * 1 motion; 2 plane; 3 distance; 4 arc centre distance; 5 feed mode; 6 units; 7 cutter radius
 * compensation; 8 tool length offset; 10 canned-cycle return; 12 coordinate system; 13 path
 * control; 14 spindle speed mode. */
static int g_group(int code10)
{
    switch (code10) {
    case 40:
    case 100:
    case 280:
    case 530:
    case 920:
    case 921:
    case 922:
    case 923:
        return 0;
    case 0:
    case 10:
    case 20:
    case 30:
    case 730:
    case 800:
    case 810:
    case 820:
    case 830:
        return 1;
    case 170:
    case 180:
    case 190:
        return 2;
    case 900:
    case 910:
        return 3;
    case 901:
    case 911:
        return 4;
    case 940:
        return 5;
    case 200:
    case 210:
        return 6;
    case 400:
        return 7;
    case 430:
    case 431:
    case 490:
        return 8;
    case 980:
    case 990:
        return 10;
    case 540:
    case 550:
    case 560:
    case 570:
    case 580:
    case 590:
    case 591:
    case 592:
    case 593:
        return 12;
    case 610:
    case 611:
    case 640:
        return 13;
    case 970:
        return 14;
    default:
        return -1;
    }
}

/* Why a known G code (times ten) is refused, NULL when it is not a known one. */
static const char *g_unsupported(int code10)
{
    switch (code10) {
    case 50:
    case 51:
    case 52:
        return "splines (G5, G5.1, G5.2) are not supported";
    case 70:
    case 80:
        return "lathe diameter/radius modes (G7, G8) are not supported";
    case 330:
    case 331:
        return "spindle-synchronised motion (G33, G33.1) is not supported";
    case 382:
    case 383:
    case 384:
    case 385:
        return "probing (G38.2..G38.5) is not supported";
    case 410:
    case 411:
    case 420:
    case 421:
        return "cutter radius compensation (G41, G42) is not supported: post the tool-centre "
               "path (compensation in the CAM)";
    case 520:
        return "G52 local offsets are not supported: use G92 or G10 L2";
    case 281:
    case 301:
        return "storing a home position (G28.1, G30.1) is not supported";
    case 300:
        return "G30 is not supported: G28 goes to the isotropic pose";
    case 680:
    case 690:
        return "coordinate rotation (G68, G69) is not supported";
    case 150:
    case 160:
        return "polar coordinates (G15, G16) are not supported";
    case 510:
    case 501:
        return "scaling (G50, G51) is not supported";
    case 760:
        return "the threading cycle G76 is not supported";
    case 840:
    case 741:
    case 740:
        return "tapping cycles (G74, G84) need a synchronised spindle: not supported";
    case 850:
    case 860:
    case 870:
    case 880:
    case 890:
        return "boring cycles (G85..G89) are not supported (G73 G81 G82 G83 are)";
    case 930:
        return "inverse-time feed (G93) is not supported: use G94 (units per minute)";
    case 950:
        return "feed per revolution (G95) is not supported: use G94 (units per minute)";
    case 960:
        return "constant surface speed (G96) is not supported: use G97 (rpm)";
    case 171:
    case 181:
    case 191:
        return "the planes G17.1, G18.1, G19.1 are not supported";
    case 643:
        return "G64 with arc blending parameters other than P Q is not supported";
    default:
        return NULL;
    }
}

/* Modal group of a supported M code (times ten), -1 when it is not one. */
static int m_group(int code10)
{
    switch (code10) {
    case 0:
    case 10:
    case 20:
    case 300:
        return M_STOP;
    case 60:
        return M_TOOL;
    case 30:
    case 40:
    case 50:
        return M_SPINDLE;
    case 70:
    case 80:
    case 90:
        return M_COOLANT;
    default:
        return -1;
    }
}

/* Why a known M code (times ten) is refused, NULL when it is not a known one. */
static const char *m_unsupported(int code10)
{
    int c = code10 / 10;
    if (code10 % 10 != 0) {
        return NULL;
    }
    switch (c) {
    case 60:
        return "pallet change (M60) is not supported";
    case 19:
        return "spindle orientation (M19) is not supported";
    case 48:
    case 49:
    case 50:
    case 51:
    case 52:
    case 53:
        return "override control (M48..M53) is not supported";
    case 61:
        return "M61 (set the tool without a change) is not supported: use T and M6";
    case 62:
    case 63:
    case 64:
    case 65:
    case 66:
    case 67:
    case 68:
        return "digital and analog outputs (M62..M68) are not supported";
    case 70:
    case 71:
    case 72:
    case 73:
        return "modal state save and restore (M70..M73) is not supported";
    case 82:
    case 83:
    case 84:
    case 104:
    case 105:
    case 106:
    case 107:
    case 109:
    case 140:
    case 190:
        return "3D-printer M codes (extruder, temperatures, fans, motors off) are not machine-"
               "tool G-code";
    default:
        break;
    }
    if (c >= 100 && c <= 199) {
        return "user M codes (M100..M199) are not supported";
    }
    return NULL;
}

/* The word as written, at most 20 characters. */
static void sb_word(og_sbuf *b, const word *w)
{
    size_t n = w->text_len < 20 ? w->text_len : 20;
    og_sb_putc(b, w->letter);
    og_sb_putn(b, w->text + 1, n - 1);
}

static int letter_supported(char u)
{
    switch (u) {
    case 'D':
    case 'F':
    case 'G':
    case 'H':
    case 'I':
    case 'J':
    case 'K':
    case 'L':
    case 'M':
    case 'N':
    case 'P':
    case 'Q':
    case 'R':
    case 'S':
    case 'T':
    case 'X':
    case 'Y':
    case 'Z':
        return 1;
    default:
        return 0;
    }
}

/* The message for a letter that is not a word of this dialect. */
static const char *letter_message(char u)
{
    switch (u) {
    case 'A':
    case 'B':
    case 'C':
    case 'U':
    case 'V':
    case 'W':
        return "is an axis this machine does not have (X Y Z only)";
    case 'E':
        return "is an extruder axis: 3D-printer G-code is not machine-tool G-code";
    case 'O':
        return "starts an O-word: subroutines, loops and conditions are not supported";
    default:
        return NULL;
    }
}

/* Fail on a word the dialect names but does not run: "G41: cutter compensation ...". */
static int fail_unsupported(og_gcode_error *e, int line, const word *w, const char *why)
{
    og_sbuf b = og_gcode_err_at(e, line, w->col, reason_unsupported);
    sb_word(&b, w);
    og_sb_puts(&b, ": ");
    og_sb_puts(&b, why);
    return OG_EINVAL;
}

/* Fail on two codes of one modal group on a line: "G1 conflicts with G0 (same modal group)". */
static int fail_modal(og_gcode_error *e, int line, const word *w, const word *other)
{
    og_sbuf b = og_gcode_err_at(e, line, w->col, reason_modal);
    sb_word(&b, w);
    og_sb_puts(&b, " conflicts with ");
    sb_word(&b, other);
    og_sb_puts(&b, " (same modal group)");
    return OG_EINVAL;
}

/* Record one word, checking the word-level rules. */
static int add_word(parsed_line *pl, word *w, int line, og_gcode_error *e)
{
    og_real val = w->num.value;
    og_sbuf b;

    if (pl->n_words == 0) {
        pl->first_col = w->col;
    }
    switch (w->letter) {
    case 'N':
        if (pl->n_words > 0) {
            return og_gcode_fail(e, line, w->col, reason_n_first);
        }
        if ((w->num.neg && w->num.mant != 0) || w->num.mant % ipow10(w->num.frac) != 0) {
            return og_gcode_fail(e, line, w->col, reason_n_integer);
        }
        if (w->num.mant / ipow10(w->num.frac) > MAX_N) {
            b = og_gcode_err_at(e, line, w->col, reason_range);
            sb_word(&b, w);
            og_sb_puts(&b, ": N is at most 99999999");
            return OG_EINVAL;
        }
        w->code10 = (int)(w->num.mant / ipow10(w->num.frac));
        pl->has['N' - 'A'] = 1;
        pl->w['N' - 'A'] = *w;
        break;
    case 'G': {
        w->code10 = code_times_ten(&w->num);
        w->group = w->code10 < 0 ? -1 : g_group(w->code10);
        const char *why = w->code10 < 0 ? NULL : g_unsupported(w->code10);
        if (why != NULL) {
            return fail_unsupported(e, line, w, why);
        }
        if (w->group < 0) {
            b = og_gcode_err_at(e, line, w->col, reason_unknown_g);
            og_sb_puts(&b, "unknown G code ");
            sb_word(&b, w);
            return OG_EINVAL;
        }
        /* G80 beside G0..G3 (Fanuc posts' safety line "G0 G17 G40 G49 G80 G90"): the cycle
         * is cancelled and the other code sets the motion mode; G80 is kept apart. */
        if (w->code10 == 800 || (w->group == 1 && pl->g80)) {
            const word *other = w->code10 == 800 ? (pl->group[1] >= 0 ? &pl->g[pl->group[1]] : NULL)
                                                 : &pl->g80_word;
            const int oc = other != NULL ? other->code10 : -1;
            if ((w->code10 == 800 && pl->g80) || oc >= 730 || (w->code10 >= 730 && oc == 800)) {
                return fail_modal(e, line, w, other != NULL ? other : &pl->g80_word);
            }
            if (w->code10 == 800) {
                pl->g80 = 1;
                pl->g80_word = *w;
                break;
            }
        }
        if (pl->group[w->group] >= 0 || pl->n_g >= MAX_G) {
            return fail_modal(e, line, w,
                              &pl->g[pl->group[w->group] >= 0 ? pl->group[w->group] : 0]);
        }
        pl->group[w->group] = pl->n_g;
        pl->g[pl->n_g++] = *w;
        break;
    }
    case 'M': {
        w->code10 = code_times_ten(&w->num);
        w->group = w->code10 < 0 ? -1 : m_group(w->code10);
        const char *why = w->code10 < 0 ? NULL : m_unsupported(w->code10);
        if (why != NULL) {
            return fail_unsupported(e, line, w, why);
        }
        if (w->group < 0) {
            b = og_gcode_err_at(e, line, w->col, reason_unknown_m);
            og_sb_puts(&b, "unknown M code ");
            sb_word(&b, w);
            return OG_EINVAL;
        }
        /* M7 and M8 may share a line (both coolants on), as in LinuxCNC. */
        const int both_coolants = w->group == M_COOLANT && pl->mgroup[M_COOLANT] >= 0 &&
                                  w->code10 != 90 && pl->m[pl->mgroup[M_COOLANT]].code10 != 90 &&
                                  pl->m[pl->mgroup[M_COOLANT]].code10 != w->code10;
        if (pl->mgroup[w->group] >= 0 && !both_coolants) {
            return fail_modal(e, line, w, &pl->m[pl->mgroup[w->group]]);
        }
        if (w->group == M_COOLANT && w->code10 != 90) {
            pl->coolant_on |= w->code10 == 70 ? OG_GCODE_MIST : OG_GCODE_FLOOD;
        }
        if (pl->mgroup[w->group] < 0) {
            pl->mgroup[w->group] = pl->n_m;
            pl->m[pl->n_m++] = *w;
        }
        break;
    }
    default: {
        int k = w->letter - 'A';
        if (pl->has[k]) {
            b = og_gcode_err_at(e, line, w->col, reason_duplicate);
            og_sb_puts(&b, "duplicate word ");
            og_sb_putc(&b, w->letter);
            return OG_EINVAL;
        }
        og_real max = MAX_COORD;
        const char *what = "";
        if (w->letter == 'F') {
            if (!(val > 0)) {
                return og_gcode_fail(e, line, w->col, reason_f_positive);
            }
            max = MAX_FEED;
            what = " (units per minute)";
        } else if (w->letter == 'S') {
            max = MAX_SPEED;
            what = " (rpm)";
            if (val < 0) {
                return fail_msg(e, line, w->col, reason_range, "S must be >= 0");
            }
        } else if (w->letter == 'P') {
            max = MAX_DWELL_S;
        } else if (w->letter == 'T' || w->letter == 'H' || w->letter == 'D') {
            max = (og_real)MAX_TOOL;
        } else if (w->letter == 'L') {
            max = (og_real)MAX_L;
        }
        if (og_fabs(val) > max) {
            b = og_gcode_err_at(e, line, w->col, reason_range);
            sb_word(&b, w);
            og_sb_puts(&b, " out of range: |");
            og_sb_putc(&b, w->letter);
            og_sb_puts(&b, "| is at most ");
            og_sb_putr(&b, max);
            og_sb_puts(&b, what);
            return OG_EINVAL;
        }
        if (w->num.value == 0) {
            w->num.value = 0; /* no negative zero */
        }
        pl->has[k] = 1;
        pl->w[k] = *w;
        break;
    }
    }
    pl->n_words++;
    return OG_OK;
}

/* True when t[k..] is a computed value: '#', '[', a function (two letters or more, then '['),
 * or a sign before one of them. */
static int starts_expression(const char *t, size_t len, size_t k)
{
    if (k < len && (t[k] == '+' || t[k] == '-')) {
        k++;
        while (k < len && (t[k] == ' ' || t[k] == '\t')) {
            k++;
        }
    }
    if (k >= len) {
        return 0;
    }
    if (t[k] == '#' || t[k] == '[') {
        return 1;
    }
    size_t j = k;
    while (j < len && is_letter(t[j])) {
        j++;
    }
    while (j < len && (t[j] == ' ' || t[j] == '\t')) {
        j++;
    }
    return j - k >= 2 && j < len && t[j] == '[';
}

/* A computed value as a number: mantissa and fraction (6 decimals at most, trailing zeros
 * dropped) for the codes read from it (G[1+2] is G3). Beyond 1e9 the mantissa is 0: the value
 * ranges refuse it. No 64-bit conversion of an og_real (soft helpers on a Cortex-M4F). */
static void number_of_value(og_real v, number *num)
{
    og_real a = og_fabs(v);
    num->neg = v < 0;
    num->value = v == 0 ? OG_R(0.0) : v;
    num->mant = 0;
    num->frac = 0;
    if (a < OG_R(1e9)) {
        const uint32_t ip = (uint32_t)a;
        uint32_t fp = (uint32_t)((a - (og_real)ip) * OG_R(1e6) + OG_R(0.5));
        uint64_t mant = (uint64_t)ip * 1000000u + fp;
        int frac = 6;
        while (frac > 0 && mant % 10 == 0) {
            mant /= 10;
            frac--;
        }
        num->mant = mant;
        num->frac = frac;
    }
}

/* Split a line into words. */
static int lex_line(const char *t, size_t len, int line, parsed_line *pl, og_gcode_error *e)
{
    size_t i = 0;
    int after_number = 0; /* the last token was a word's number (whitespace may follow) */
    int spaced = 0;       /* whitespace since that number */
    og_sbuf b;

    const og_gcode_params *params = pl->params;
    og_gexpr_pending *pending = pl->pending;
    memset(pl, 0, sizeof *pl);
    pl->params = params;
    pl->pending = pending;
    if (pending != NULL) {
        pending->n = 0;
    }
    for (int g = 0; g < N_GROUPS; g++) {
        pl->group[g] = -1;
    }
    for (int g = 0; g < N_M_GROUPS; g++) {
        pl->mgroup[g] = -1;
    }
    while (i < len) {
        char c = t[i];
        int col = (int)i + 1;
        if (is_space(c)) {
            spaced = after_number;
            i++;
            continue;
        }
        if (c == ';') {
            break;
        }
        if (c == '(') {
            size_t j = i + 1;
            while (j < len && t[j] != ')') {
                if (t[j] == '(') {
                    return og_gcode_fail(e, line, (int)j + 1, reason_nested);
                }
                j++;
            }
            if (j >= len) {
                return og_gcode_fail(e, line, col, reason_unclosed);
            }
            i = j + 1;
            after_number = spaced = 0;
            continue;
        }
        if (c == '#' && pl->params != NULL && pl->pending != NULL) {
            /* #k = value, #<name> = value: staged, applied once the line ran. */
            if (og_gexpr_assignment(t, len, &i, pl->params, pl->pending, e, line) != OG_OK) {
                return OG_EINVAL;
            }
            after_number = 1;
            spaced = 0;
            continue;
        }
        if (is_letter(c)) {
            word w;
            size_t k = i + 1;
            int r;
            memset(&w, 0, sizeof w);
            w.letter = to_upper(c);
            w.col = col;
            w.text = t + i;
            if (w.letter == 'E' && after_number && !spaced && i > 0 && is_digit(t[i - 1])) {
                return fail_msg(e, line, col, reason_malformed,
                                "exponents (1e309) are not G-code numbers: write the digits");
            }
            if (!letter_supported(w.letter)) {
                const char *why = letter_message(w.letter);
                b = og_gcode_err_at(e, line, col, reason_unsupported_word);
                og_sb_puts(&b, "unsupported word ");
                og_sb_putc(&b, w.letter);
                if (why != NULL) {
                    og_sb_puts(&b, ": ");
                    og_sb_putc(&b, w.letter);
                    og_sb_putc(&b, ' ');
                    og_sb_puts(&b, why);
                }
                return OG_EINVAL;
            }
            while (k < len && (t[k] == ' ' || t[k] == '\t')) {
                k++;
            }
            size_t num_start = k;
            if (pl->params != NULL && starts_expression(t, len, k)) {
                og_real v;
                if (og_gexpr_value(t, len, &k, pl->params, &v, e, line) != OG_OK) {
                    return OG_EINVAL;
                }
                number_of_value(v, &w.num);
                r = 0;
            } else {
                r = lex_number(t, len, &k, &w.num);
            }
            if (r == 1) {
                size_t end = num_start;
                int digits = 0;
                while (end < len &&
                       (is_digit(t[end]) || t[end] == '.' || t[end] == '+' || t[end] == '-')) {
                    digits |= is_digit(t[end]);
                    end++;
                }
                w.text_len = end - i;
                b = og_gcode_err_at(e, line, col, reason_malformed);
                if (num_start < len && (t[num_start] == '#' || t[num_start] == '[')) {
                    og_sb_putc(&b, w.letter);
                    og_sb_puts(&b, t[num_start] == '#'
                                       ? "#...: parameters (#) are not supported"
                                       : "[...]: expressions ([ ]) are not supported");
                } else if (!digits) {
                    og_sb_putc(&b, w.letter);
                    og_sb_puts(&b, " needs a number");
                } else {
                    og_sb_puts(&b, "malformed number ");
                    sb_word(&b, &w);
                }
                return OG_EINVAL;
            }
            w.text_len = k - i;
            if (r == 2) {
                b = og_gcode_err_at(e, line, col, reason_range);
                og_sb_puts(&b, "value out of range: ");
                sb_word(&b, &w);
                og_sb_puts(&b, " (at most 9 digits before the point)");
                return OG_EINVAL;
            }
            if (add_word(pl, &w, line, e) != OG_OK) {
                return OG_EINVAL;
            }
            i = k;
            after_number = 1;
            spaced = 0;
            continue;
        }
        if ((is_digit(c) || c == '.') && after_number && spaced) {
            return og_gcode_fail(e, line, col, reason_space_number);
        }
        if (is_digit(c) || c == '.' || c == '+' || c == '-') {
            return og_gcode_fail(e, line, col, reason_no_letter);
        }
        b = og_gcode_err_at(e, line, col, reason_unexpected);
        switch (c) {
        case ')':
            return og_gcode_fail(e, line, col, reason_close_paren);
        case '%':
            return og_gcode_fail(e, line, col, reason_percent);
        case '#':
            og_sb_puts(&b, "parameters (#) are not supported");
            break;
        case '[':
        case ']':
            og_sb_puts(&b, "expressions ([ ]) are not supported");
            break;
        case '/':
            og_sb_puts(&b, "block delete (/) is not supported");
            break;
        default:
            if (c > ' ' && c < 127) {
                og_sb_puts(&b, "unexpected character '");
                og_sb_putc(&b, c);
                og_sb_putc(&b, '\'');
            } else {
                static const char hex[] = "0123456789abcdef";
                unsigned char u = (unsigned char)c;
                og_sb_puts(&b, "unexpected byte 0x");
                og_sb_putc(&b, hex[u >> 4]);
                og_sb_putc(&b, hex[u & 15]);
                if (u >= 0x80) {
                    og_sb_puts(&b, " (not ASCII: G-code is ASCII outside comments)");
                }
            }
            break;
        }
        return OG_EINVAL;
    }
    return OG_OK;
}

/* ----- execution ----- */

void og_gcode_setup_defaults(og_gcode_setup *s)
{
    if (s == NULL) {
        return;
    }
    memset(s, 0, sizeof *s);
    s->spindle_external = 1;
}

static const og_gcode_setup default_setup = {{{0}}, NULL, 0, 1, 0};

void og_gcode_init(og_gcode_state *s, const og_real start_m[3], const og_gcode_setup *setup)
{
    if (s == NULL) {
        return;
    }
    memset(s, 0, sizeof *s);
    s->setup = setup != NULL ? setup : &default_setup;
    for (int i = 0; i < 3; i++) {
        s->pos_m[i] = start_m != NULL ? start_m[i] : 0;
    }
    for (int c = 0; c < OG_GCODE_N_COORD; c++) {
        for (int i = 0; i < 3; i++) {
            s->work_offset_m[c][i] = s->setup->work_offset_m[c][i];
        }
    }
    s->motion = -1;
    s->plane = 17;
    s->tool_selected = -1;
    s->aux.path_mode = 61;
}

void og_gcode_set_position(og_gcode_state *s, const og_real pos_m[3])
{
    if (s == NULL || pos_m == NULL) {
        return;
    }
    for (int i = 0; i < 3; i++) {
        s->pos_m[i] = pos_m[i];
    }
}

/* machine - program of s's active coordinate system (m). */
static void offset_of(const og_gcode_state *s, og_real off[3])
{
    for (int i = 0; i < 3; i++) {
        off[i] =
            s->work_offset_m[s->coord][i] + (s->g92_on ? s->g92_m[i] : 0) + s->tool_offset_m[i];
    }
}

void og_gcode_to_program(const og_gcode_state *s, const og_real m_m[3], og_real prog_m[3])
{
    og_real off[3];
    if (s == NULL || m_m == NULL || prog_m == NULL) {
        return;
    }
    offset_of(s, off);
    for (int i = 0; i < 3; i++) {
        prog_m[i] = m_m[i] - off[i];
    }
}

/* Metres per program unit. */
static og_real unit_m(const og_gcode_state *s)
{
    return s->inches ? OG_R(0.0254) : OG_R(0.001);
}

/* A length in program units to metres (mm: divide by 1000, exact for exact inputs). */
static og_real to_m(const og_gcode_state *s, og_real v)
{
    return s->inches ? v * OG_R(0.0254) : v / OG_R(1000.0);
}

/* Axes of the plane: a first, b second, n normal, (a, b, n) right-handed. G18 is the ZX plane
 * of RS274/NGC: first axis z, second x. */
static void plane_axes(int plane, int *a, int *b, int *n)
{
    switch (plane) {
    case 18:
        *a = 2;
        *b = 0;
        *n = 1;
        break;
    case 19:
        *a = 1;
        *b = 2;
        *n = 0;
        break;
    default:
        *a = 0;
        *b = 1;
        *n = 2;
        break;
    }
}

static og_real hypot2(og_real x, og_real y)
{
    return og_sqrt(x * x + y * y);
}

static og_real arc_tol(og_real r)
{
    og_real t = ARC_TOL_REL * r;
    if (t < ARC_TOL_ABS_M) {
        t = ARC_TOL_ABS_M;
    }
    return t > ARC_TOL_MAX_M ? ARC_TOL_MAX_M : t;
}

static const char axis_letter[3] = {'X', 'Y', 'Z'};
static const char offset_letter[3] = {'I', 'J', 'K'};

static int has_letter(const parsed_line *pl, char c)
{
    return pl->has[c - 'A'];
}

static const word *get_letter(const parsed_line *pl, char c)
{
    return &pl->w[c - 'A'];
}

/* Where a line's blocks go: out[0..cap) (counted only when out is NULL); program: the error on
 * overflow says the program is too long, else the line. */
typedef struct sink {
    og_gcode_block *out;
    size_t cap;
    size_t n;
    int program;
} sink;

static int emit(sink *k, const og_gcode_block *b, og_gcode_error *e)
{
    if (k->out != NULL) {
        if (k->n >= k->cap) {
            og_sbuf sb = og_gcode_err_at(e, b->line, b->column,
                                         k->program ? reason_too_long : reason_line_blocks);
            og_sb_puts(&sb,
                       k->program ? "program too long: more than " : "line produces more than ");
            og_sb_putu(&sb, (unsigned long)k->cap);
            og_sb_puts(&sb, " blocks");
            return OG_EINVAL;
        }
        k->out[k->n] = *b;
    }
    k->n++;
    return OG_OK;
}

static og_gcode_block block_base(const og_gcode_state *st, enum og_gcode_kind kind, int line,
                                 int col, long n_word, const char *name)
{
    og_gcode_block b;
    size_t k = 0;
    memset(&b, 0, sizeof b);
    b.kind = kind;
    b.line = line;
    b.column = col;
    b.n_word = n_word;
    while (name[k] != '\0' && k + 1 < sizeof b.word) {
        b.word[k] = name[k];
        k++;
    }
    b.word[k] = '\0';
    for (int i = 0; i < 3; i++) {
        b.start_m[i] = st->pos_m[i];
        b.end_m[i] = st->pos_m[i];
    }
    offset_of(st, b.offset_m);
    b.plane = st->plane;
    b.aux = st->aux;
    return b;
}

/* A straight move of st from where it is to end (machine, m), emitted; st follows it. */
static int move_to(og_gcode_state *st, enum og_gcode_kind kind, og_real feed_m_s,
                   const og_real end[3], int line, int col, long n_word, const char *name,
                   sink *out, og_gcode_error *e)
{
    og_gcode_block b = block_base(st, kind, line, col, n_word, name);
    for (int i = 0; i < 3; i++) {
        b.end_m[i] = end[i];
        st->pos_m[i] = end[i];
    }
    b.feed_m_s = kind == OG_GCODE_LINE ? feed_m_s : 0;
    return emit(out, &b, e);
}

/* The feed (m/s) of a feed move named name: F set, and not below the setup's minimum. */
static int feed_of(const og_gcode_state *st, const parsed_line *pl, int line, int col,
                   const char *name, og_real *feed_m_s, og_gcode_error *e)
{
    og_sbuf sb;
    if (!(st->feed > 0)) {
        sb = og_gcode_err_at(e, line, col, reason_no_feed);
        og_sb_puts(&sb, name);
        og_sb_puts(&sb, " needs a feed rate F");
        return OG_EINVAL;
    }
    *feed_m_s = st->feed * unit_m(st) / OG_R(60.0);
    const og_real min = st->setup->min_feed_m_s;
    if (min > 0 && *feed_m_s < min) {
        const int here = has_letter(pl, 'F');
        int fcol = here ? get_letter(pl, 'F')->col : col;
        sb = og_gcode_err_at(e, line, fcol, reason_feed_min);
        og_sb_puts(&sb, name);
        og_sb_puts(&sb, " feed ");
        if (here) {
            sb_word(&sb, get_letter(pl, 'F'));
        } else {
            og_sb_putc(&sb, 'F');
            og_sb_putr(&sb, st->feed);
        }
        if (st->inches) {
            og_sb_puts(&sb, " (");
            og_sb_putr(&sb, *feed_m_s * OG_R(60000.0));
            og_sb_puts(&sb, " mm/min)");
        }
        og_sb_puts(&sb, " is below the minimum ");
        og_sb_putr(&sb, min * OG_R(60000.0));
        og_sb_puts(&sb, " mm/min");
        return OG_EINVAL;
    }
    return OG_OK;
}

/* The machine end point of a move: each axis word in program coordinates (G90: + the offsets;
 * G91: from where the machine is), or in machine coordinates with G53; other axes stay. */
static int target(const og_gcode_state *st, const parsed_line *pl, int g53, int line,
                  og_real end[3], og_gcode_error *e)
{
    og_real off[3];
    offset_of(st, off);
    for (int i = 0; i < 3; i++) {
        end[i] = st->pos_m[i];
        if (has_letter(pl, axis_letter[i])) {
            const word *w = get_letter(pl, axis_letter[i]);
            og_real d = to_m(st, w->num.value);
            end[i] = g53 ? d : (st->incremental ? st->pos_m[i] + d : d + off[i]);
            if (!(og_fabs(end[i]) <= MAX_POS_M)) {
                og_sbuf sb = og_gcode_err_at(e, line, w->col, reason_range);
                og_sb_puts(&sb, "position out of range on ");
                og_sb_putc(&sb, axis_letter[i]);
                og_sb_puts(&sb, ": more than 1000 m from the machine origin");
                return OG_EINVAL;
            }
        }
    }
    return OG_OK;
}

/* G2 / G3 from st->pos_m to end (machine, m), in st's plane: a circular arc, or a helix when the
 * end moves along the plane normal; P turns add whole circles. Fills the arc fields of b and
 * b->end_m. */
static int arc_block(const og_gcode_state *st, const parsed_line *pl, int ccw, const og_real end[3],
                     int line, int mcol, og_gcode_block *b, og_gcode_error *e)
{
    const og_real *s = st->pos_m;
    int a, bb, n;
    og_real c[3], u[3] = {0, 0, 0}, v[3] = {0, 0, 0}, off[3];
    int has_off, has_r;
    int off_col;
    og_sbuf sb;

    offset_of(st, off);
    plane_axes(st->plane, &a, &bb, &n);
    /* An offset along the normal is refused, but a zero one (FreeCAD's posts write K0 in G17)
     * says nothing. */
    if (has_letter(pl, offset_letter[n]) && get_letter(pl, offset_letter[n])->num.value != 0) {
        const word *w = get_letter(pl, offset_letter[n]);
        sb = og_gcode_err_at(e, line, w->col, reason_offset_normal);
        og_sb_putc(&sb, offset_letter[n]);
        og_sb_puts(&sb, " word not allowed with G");
        og_sb_puti(&sb, st->plane);
        return OG_EINVAL;
    }
    has_off = has_letter(pl, offset_letter[a]) || has_letter(pl, offset_letter[bb]);
    has_r = has_letter(pl, 'R');
    if (has_r && has_off) {
        return og_gcode_fail(e, line, get_letter(pl, 'R')->col, reason_r_and_ijk);
    }
    if (!has_r && !has_off) {
        sb = og_gcode_err_at(e, line, mcol, reason_arc_needs);
        og_sb_puts(&sb, ccw ? "G3 needs " : "G2 needs ");
        og_sb_putc(&sb, offset_letter[a < bb ? a : bb]);
        og_sb_puts(&sb, ", ");
        og_sb_putc(&sb, offset_letter[a < bb ? bb : a]);
        og_sb_puts(&sb, " (G");
        og_sb_puti(&sb, st->plane);
        og_sb_puts(&sb, ") or R");
        return OG_EINVAL;
    }
    /* P turns: a whole number >= 1 (LinuxCNC), each beyond the first a full circle more. */
    long turns = 1;
    if (has_letter(pl, 'P')) {
        int ok;
        const word *wp = get_letter(pl, 'P');
        turns = whole(&wp->num, &ok);
        if (!ok || turns < 1 || turns > 1000) {
            return og_gcode_fail(e, line, wp->col, reason_turns);
        }
    }
    c[n] = s[n];
    if (has_off) {
        const word *wa = get_letter(pl, offset_letter[a]), *wb = get_letter(pl, offset_letter[bb]);
        og_real oa = has_letter(pl, offset_letter[a]) ? to_m(st, wa->num.value) : 0;
        og_real ob = has_letter(pl, offset_letter[bb]) ? to_m(st, wb->num.value) : 0;
        off_col = has_letter(pl, offset_letter[a]) ? wa->col : wb->col;
        if (has_letter(pl, offset_letter[a]) && has_letter(pl, offset_letter[bb]) &&
            wb->col < off_col) {
            off_col = wb->col;
        }
        if (st->ijk_absolute) {
            /* G90.1: the centre in program coordinates; a missing offset is the start's. */
            c[a] = has_letter(pl, offset_letter[a]) ? oa + off[a] : s[a];
            c[bb] = has_letter(pl, offset_letter[bb]) ? ob + off[bb] : s[bb];
        } else {
            c[a] = s[a] + oa;
            c[bb] = s[bb] + ob;
        }
    } else {
        const word *wr = get_letter(pl, 'R');
        og_real r = to_m(st, wr->num.value);
        og_real ar = og_fabs(r);
        og_real da = end[a] - s[a], db = end[bb] - s[bb];
        og_real dl = hypot2(da, db), half = dl / 2, h = 0;
        og_real sgn = (ccw != 0) == (r > 0) ? OG_R(1.0) : OG_R(-1.0);
        off_col = wr->col;
        if (ar < MIN_RADIUS_M) {
            return og_gcode_fail(e, line, wr->col, reason_radius_small);
        }
        if (dl <= POS_EPS_M) {
            return og_gcode_fail(e, line, wr->col, reason_r_same);
        }
        /* h = sqrt(R^2 - half^2) is ill-conditioned near a half circle: a rounding-level
         * difference is taken as zero (the circle through both ends then has radius half). */
        if (half > ar) {
            if (half - ar > arc_tol(ar)) {
                return og_gcode_fail(e, line, wr->col, reason_r_far);
            }
        } else if (ar - half > 8 * OG_REAL_EPS * ar) {
            h = og_sqrt((ar - half) * (ar + half));
        }
        /* Centre: chord midpoint + h along the chord's left normal (n x w) for a short G3 arc
         * (or a long G2 one), along its right normal otherwise. */
        og_real wa = da / dl, wb = db / dl;
        c[a] = s[a] + half * wa - sgn * h * wb;
        c[bb] = s[bb] + half * wb + sgn * h * wa;
    }
    og_real r0 = hypot2(s[a] - c[a], s[bb] - c[bb]);
    if (!(r0 >= MIN_RADIUS_M)) {
        return og_gcode_fail(e, line, off_col, reason_radius_small);
    }
    og_real ea = end[a] - c[a], eb = end[bb] - c[bb];
    og_real r1 = hypot2(ea, eb);
    int full = hypot2(end[a] - s[a], end[bb] - s[bb]) <= POS_EPS_M;
    if (!full && (!(r1 >= MIN_RADIUS_M) || og_fabs(r1 - r0) > arc_tol(r0))) {
        return og_gcode_fail(e, line, mcol, reason_off_circle);
    }
    u[a] = (s[a] - c[a]) / r0;
    u[bb] = (s[bb] - c[bb]) / r0;
    v[a] = -u[bb]; /* v = n x u */
    v[bb] = u[a];
    og_real sweep;
    if (full) {
        sweep = ccw ? 2 * OG_PI : -2 * OG_PI;
        b->end_m[a] = s[a];
        b->end_m[bb] = s[bb];
    } else {
        og_real ang = og_atan2(ea * v[a] + eb * v[bb], ea * u[a] + eb * u[bb]);
        if (ccw) {
            sweep = ang <= 0 ? ang + 2 * OG_PI : ang;
        } else {
            sweep = ang >= 0 ? ang - 2 * OG_PI : ang;
        }
        b->end_m[a] = c[a] + r0 * ea / r1;
        b->end_m[bb] = c[bb] + r0 * eb / r1;
    }
    sweep += (og_real)(turns - 1) * (ccw ? 2 * OG_PI : -2 * OG_PI);
    b->end_m[n] = end[n];
    for (int i = 0; i < 3; i++) {
        b->centre_m[i] = c[i];
        b->u[i] = u[i];
        b->v[i] = v[i];
    }
    b->radius_m = r0;
    b->sweep_rad = sweep;
    b->helix_m = og_fabs(end[n] - s[n]) > POS_EPS_M ? end[n] - s[n] : 0;
    return OG_OK;
}

static const char *cycle_name(int code10)
{
    switch (code10) {
    case 730:
        return "G73";
    case 810:
        return "G81";
    case 820:
        return "G82";
    default:
        return "G83";
    }
}

/* One canned-cycle line (G73 G81 G82 G83, LinuxCNC's semantics, drilling along the plane
 * normal n toward -n): for each of L holes, rapid to the hole over the clear level, rapid to R,
 * feed to the bottom Z (G83: pecks of Q with a full retract to R, G73: pecks of Q with a short
 * retract), dwell P at the bottom (G82), rapid back to R (G99) or to the higher of R and the
 * level before the series (G98). G90: R and Z are levels in program coordinates; G91: R is
 * relative to where the machine is, Z to R, and each repeat moves by the X Y increments. */
static int cycle(og_gcode_state *st, const parsed_line *pl, int line, int col, long n_word,
                 sink *out, og_gcode_error *e)
{
    const int code = st->motion;
    const char *name = cycle_name(code);
    int a, bb, n;
    og_real off[3], feed;
    og_sbuf sb;

    plane_axes(st->plane, &a, &bb, &n);
    offset_of(st, off);
    /* The modal R, Z (the normal axis's word), Q, P of the series. */
    if (has_letter(pl, 'R')) {
        st->cycle_r_m = to_m(st, get_letter(pl, 'R')->num.value);
        st->cycle_has |= 1;
    }
    if (has_letter(pl, axis_letter[n])) {
        st->cycle_z_m = to_m(st, get_letter(pl, axis_letter[n])->num.value);
        st->cycle_has |= 2;
    }
    if (has_letter(pl, 'Q')) {
        const word *wq = get_letter(pl, 'Q');
        if (!(wq->num.value > 0)) {
            return fail_msg(e, line, wq->col, reason_cycle, "Q (the peck depth) must be > 0");
        }
        st->cycle_q_m = to_m(st, wq->num.value);
        st->cycle_has |= 4;
    }
    if (has_letter(pl, 'P')) {
        const word *wp = get_letter(pl, 'P');
        if (wp->num.value < 0) {
            return og_gcode_fail(e, line, wp->col, reason_p_positive);
        }
        st->cycle_p_s = wp->num.value;
        st->cycle_has |= 8;
    }
    if ((st->cycle_has & 3) != 3) {
        sb = og_gcode_err_at(e, line, col, reason_cycle);
        og_sb_puts(&sb, name);
        og_sb_puts(&sb, " needs R and ");
        og_sb_putc(&sb, axis_letter[n]);
        og_sb_puts(&sb, " (the retract level and the hole bottom)");
        return OG_EINVAL;
    }
    if ((code == 730 || code == 830) && !(st->cycle_has & 4)) {
        sb = og_gcode_err_at(e, line, col, reason_cycle);
        og_sb_puts(&sb, name);
        og_sb_puts(&sb, " needs Q (the peck depth)");
        return OG_EINVAL;
    }
    if (feed_of(st, pl, line, col, name, &feed, e) != OG_OK) {
        return OG_EINVAL;
    }
    long repeats = 1;
    if (has_letter(pl, 'L')) {
        int ok;
        const word *wl = get_letter(pl, 'L');
        repeats = whole(&wl->num, &ok);
        if (!ok || repeats < 1) {
            return fail_msg(e, line, wl->col, reason_cycle,
                            "L (repeats) must be a whole number >= 1");
        }
    }
    if (!st->cycle_series) {
        st->cycle_level_m = st->pos_m[n];
        st->cycle_series = 1;
    }
    const og_real base = st->pos_m[n];
    const og_real r_lvl = st->incremental ? base + st->cycle_r_m : st->cycle_r_m + off[n];
    const og_real z_lvl = st->incremental ? r_lvl + st->cycle_z_m : st->cycle_z_m + off[n];
    if (!(z_lvl < r_lvl)) {
        sb = og_gcode_err_at(e, line, col, reason_cycle);
        og_sb_puts(&sb, name);
        og_sb_puts(&sb, ": the hole bottom ");
        og_sb_putc(&sb, axis_letter[n]);
        og_sb_puts(&sb, " must be below the retract level R");
        return OG_EINVAL;
    }
    if ((code == 730 || code == 830) && (r_lvl - z_lvl) / st->cycle_q_m > (og_real)MAX_PECKS) {
        sb = og_gcode_err_at(e, line, col, reason_cycle);
        og_sb_puts(&sb, name);
        og_sb_puts(&sb, ": more than 10000 pecks of Q in the hole");
        return OG_EINVAL;
    }
    const og_real clear =
        st->retract_r ? r_lvl : (st->cycle_level_m > r_lvl ? st->cycle_level_m : r_lvl);
    for (long k = 0; k < repeats; k++) {
        og_real p[3];
        for (int i = 0; i < 3; i++) {
            p[i] = st->pos_m[i];
        }
        /* Below R: up to R first. */
        if (p[n] < r_lvl) {
            p[n] = r_lvl;
            if (move_to(st, OG_GCODE_RAPID, 0, p, line, col, n_word, name, out, e) != OG_OK) {
                return OG_EINVAL;
            }
        }
        const int ax[2] = {a, bb};
        for (int j = 0; j < 2; j++) {
            const int i = ax[j];
            if (has_letter(pl, axis_letter[i])) {
                og_real d = to_m(st, get_letter(pl, axis_letter[i])->num.value);
                p[i] = st->incremental ? st->pos_m[i] + d : d + off[i];
            }
        }
        if (move_to(st, OG_GCODE_RAPID, 0, p, line, col, n_word, name, out, e) != OG_OK) {
            return OG_EINVAL;
        }
        p[n] = r_lvl;
        if (move_to(st, OG_GCODE_RAPID, 0, p, line, col, n_word, name, out, e) != OG_OK) {
            return OG_EINVAL;
        }
        if (code == 810 || code == 820) {
            p[n] = z_lvl;
            if (move_to(st, OG_GCODE_LINE, feed, p, line, col, n_word, name, out, e) != OG_OK) {
                return OG_EINVAL;
            }
        } else {
            og_real depth = r_lvl;
            while (depth > z_lvl) {
                og_real next = depth - st->cycle_q_m;
                if (next < z_lvl) {
                    next = z_lvl;
                }
                if (code == 830 && depth < r_lvl) {
                    /* Back down to just above the last depth. */
                    p[n] = depth + PECK_CLEAR_M;
                    if (move_to(st, OG_GCODE_RAPID, 0, p, line, col, n_word, name, out, e) !=
                        OG_OK) {
                        return OG_EINVAL;
                    }
                }
                p[n] = next;
                if (move_to(st, OG_GCODE_LINE, feed, p, line, col, n_word, name, out, e) != OG_OK) {
                    return OG_EINVAL;
                }
                if (next > z_lvl) {
                    p[n] = code == 830 ? r_lvl : next + PECK_CLEAR_M;
                    if (move_to(st, OG_GCODE_RAPID, 0, p, line, col, n_word, name, out, e) !=
                        OG_OK) {
                        return OG_EINVAL;
                    }
                }
                depth = next;
            }
        }
        if (code == 820 && st->cycle_p_s > 0) {
            og_gcode_block d = block_base(st, OG_GCODE_DWELL, line, col, n_word, name);
            d.dwell_s = st->cycle_p_s;
            if (emit(out, &d, e) != OG_OK) {
                return OG_EINVAL;
            }
        }
        p[n] = clear;
        if (move_to(st, OG_GCODE_RAPID, 0, p, line, col, n_word, name, out, e) != OG_OK) {
            return OG_EINVAL;
        }
    }
    return OG_OK;
}

static const char *const motion_name[4] = {"G0", "G1", "G2", "G3"};

/* The G code of group g on the line (times ten), -1 when none. */
static int gcode_of(const parsed_line *pl, int g)
{
    return pl->group[g] >= 0 ? pl->g[pl->group[g]].code10 : -1;
}

static int gcol_of(const parsed_line *pl, int g)
{
    return pl->group[g] >= 0 ? pl->g[pl->group[g]].col : 0;
}

/* The M code of group g on the line (times ten), -1 when none. */
static int mcode_of(const parsed_line *pl, int g)
{
    return pl->mgroup[g] >= 0 ? pl->m[pl->mgroup[g]].code10 : -1;
}

static int mcol_of(const parsed_line *pl, int g)
{
    return pl->mgroup[g] >= 0 ? pl->m[pl->mgroup[g]].col : 0;
}

/* The tool numbered t of the setup's table, NULL when absent (or no table). */
static const og_gcode_tool *find_tool(const og_gcode_state *st, long t)
{
    for (size_t k = 0; st->setup->tools != NULL && k < st->setup->n_tools; k++) {
        if (st->setup->tools[k].number == t) {
            return &st->setup->tools[k];
        }
    }
    return NULL;
}

/* "T7: tool 7 is not in the tool table" (or "there is no tool table"). */
static int fail_tool(const og_gcode_state *st, og_gcode_error *e, int line, int col, char letter,
                     long t)
{
    og_sbuf sb = og_gcode_err_at(e, line, col, reason_tool);
    og_sb_putc(&sb, letter);
    og_sb_puti(&sb, t);
    og_sb_puts(&sb, ": tool ");
    og_sb_puti(&sb, t);
    og_sb_puts(&sb, st->setup->tools != NULL ? " is not in the tool table"
                                             : ": no tool table is set up");
    return OG_EINVAL;
}

/* Execute a lexed line against a copy of *s. */
static int execute(og_gcode_state *s, const parsed_line *pl, int line, sink *out, og_gcode_error *e)
{
    og_gcode_state st = *s;
    long n_word = has_letter(pl, 'N') ? (long)get_letter(pl, 'N')->code10 : -1;
    const int g0 = gcode_of(pl, 0), g0col = gcol_of(pl, 0);
    int has_axis = 0, axis_col = 0, axes_used = 0;
    int used[26] = {0};
    og_sbuf sb;
    og_gcode_block b;

    if (st.ended && pl->n_words > 0) {
        sb = og_gcode_err_at(e, line, pl->first_col, reason_last);
        og_sb_puts(&sb, st.ended == 30 ? "M30 must be last" : "M2 must be last");
        return OG_EINVAL;
    }
    for (int i = 0; i < 3; i++) {
        if (has_letter(pl, axis_letter[i])) {
            int col = get_letter(pl, axis_letter[i])->col;
            if (!has_axis || col < axis_col) {
                axis_col = col; /* the leftmost axis word */
            }
            has_axis = 1;
        }
    }
    if (has_letter(pl, 'D')) {
        return fail_msg(e, line, get_letter(pl, 'D')->col, reason_unsupported_word,
                        "D word: cutter radius compensation (G41, G42) is not supported");
    }
    /* 1. feed rate (the feed mode is G94 only) */
    if (has_letter(pl, 'F')) {
        st.feed = get_letter(pl, 'F')->num.value;
    }
    /* 2. spindle speed */
    if (has_letter(pl, 'S')) {
        st.aux.spindle_rpm = get_letter(pl, 'S')->num.value;
    }
    /* 3. tool select */
    if (has_letter(pl, 'T')) {
        const word *wt = get_letter(pl, 'T');
        int ok;
        long t = whole(&wt->num, &ok);
        if (!ok || t < 0) {
            return fail_msg(e, line, wt->col, reason_range, "T must be a whole number >= 0");
        }
        if (t > 0 && st.setup->tools != NULL && find_tool(&st, t) == NULL) {
            return fail_tool(&st, e, line, wt->col, 'T', t);
        }
        st.tool_selected = (int)t;
    }
    /* 4. tool change: a pause for the operator, the new tool then in the spindle */
    if (mcode_of(pl, M_TOOL) == 60) {
        if (st.tool_selected < 0) {
            return fail_msg(e, line, mcol_of(pl, M_TOOL), reason_tool,
                            "M6 without a tool selected: T first");
        }
        st.aux.tool = st.tool_selected;
        b = block_base(&st, OG_GCODE_PAUSE, line, mcol_of(pl, M_TOOL), n_word, "M6");
        if (emit(out, &b, e) != OG_OK) {
            return OG_EINVAL;
        }
    }
    /* 5. spindle, 6. coolant */
    const int msp = mcode_of(pl, M_SPINDLE);
    const int mco = mcode_of(pl, M_COOLANT);
    if (!st.setup->spindle_external && (msp == 30 || msp == 40 || pl->coolant_on != 0)) {
        const int col = (msp == 30 || msp == 40) ? mcol_of(pl, M_SPINDLE) : mcol_of(pl, M_COOLANT);
        sb = og_gcode_err_at(e, line, col, reason_spindle);
        og_sb_puts(&sb, (msp == 30 || msp == 40) ? (msp == 30 ? "M3" : "M4")
                                                 : (pl->coolant_on & OG_GCODE_MIST ? "M7" : "M8"));
        og_sb_puts(&sb, ": this controller drives no spindle or coolant ([spindle] mode = none)");
        return OG_EINVAL;
    }
    if (msp >= 0) {
        st.aux.spindle = msp == 50 ? 0 : msp / 10;
    }
    if (mco == 90) {
        st.aux.coolant = 0;
    }
    st.aux.coolant |= pl->coolant_on;
    /* 7. dwell */
    if (g0 == 40) {
        if (!has_letter(pl, 'P')) {
            return og_gcode_fail(e, line, g0col, reason_g4_p);
        }
        const word *wp = get_letter(pl, 'P');
        if (wp->num.value < 0) {
            return og_gcode_fail(e, line, wp->col, reason_p_positive);
        }
        used['P' - 'A'] = 1;
        b = block_base(&st, OG_GCODE_DWELL, line, g0col, n_word, "G4");
        b.dwell_s = wp->num.value;
        if (emit(out, &b, e) != OG_OK) {
            return OG_EINVAL;
        }
    }
    /* 8. plane, units */
    if (pl->group[2] >= 0) {
        st.plane = gcode_of(pl, 2) / 10;
    }
    if (pl->group[6] >= 0) {
        st.inches = gcode_of(pl, 6) == 200;
    }
    /* 9. cutter radius compensation: G40 (off) is all there is */
    /* 10. tool length offset */
    const int g8 = gcode_of(pl, 8);
    if (g8 == 490) {
        st.tool_comp = 0;
        for (int i = 0; i < 3; i++) {
            st.tool_offset_m[i] = 0;
        }
    } else if (g8 == 430) {
        long t = st.aux.tool;
        int col = gcol_of(pl, 8);
        if (has_letter(pl, 'H')) {
            int ok;
            const word *wh = get_letter(pl, 'H');
            t = whole(&wh->num, &ok);
            col = wh->col;
            if (!ok || t < 0) {
                return fail_msg(e, line, wh->col, reason_range, "H must be a whole number >= 0");
            }
            used['H' - 'A'] = 1;
        }
        const og_gcode_tool *tool = t > 0 ? find_tool(&st, t) : NULL;
        if (t > 0 && tool == NULL) {
            return fail_tool(&st, e, line, col, 'H', t);
        }
        st.tool_comp = 430;
        st.tool_offset_m[0] = st.tool_offset_m[1] = 0;
        st.tool_offset_m[2] = tool != NULL ? tool->length_m : 0;
    } else if (g8 == 431) {
        st.tool_comp = 431;
        for (int i = 0; i < 3; i++) {
            if (has_letter(pl, axis_letter[i])) {
                st.tool_offset_m[i] = to_m(&st, get_letter(pl, axis_letter[i])->num.value);
            }
        }
        axes_used = 431;
    }
    /* 11. coordinate system */
    if (pl->group[12] >= 0) {
        const int c = gcode_of(pl, 12);
        st.coord = c < 590 ? (c - 540) / 10 : (c == 590 ? 5 : 5 + (c - 590));
    }
    /* 12. path control (recorded for the blending to come; every segment stops today) */
    if (pl->group[13] >= 0) {
        st.aux.path_mode = gcode_of(pl, 13);
        st.aux.blend_tol_m = st.aux.naive_tol_m = 0;
        if (st.aux.path_mode == 640) {
            st.aux.path_mode = 64;
            if (has_letter(pl, 'P')) {
                st.aux.blend_tol_m = og_fabs(to_m(&st, get_letter(pl, 'P')->num.value));
                used['P' - 'A'] = 1;
            }
            if (has_letter(pl, 'Q')) {
                st.aux.naive_tol_m = og_fabs(to_m(&st, get_letter(pl, 'Q')->num.value));
                used['Q' - 'A'] = 1;
            }
        } else {
            st.aux.path_mode = st.aux.path_mode == 610 ? 61 : 611;
        }
    }
    /* 13. distance modes, 14. canned-cycle return */
    if (pl->group[3] >= 0) {
        st.incremental = gcode_of(pl, 3) == 910;
    }
    if (pl->group[4] >= 0) {
        st.ijk_absolute = gcode_of(pl, 4) == 901;
    }
    if (pl->group[10] >= 0) {
        st.retract_r = gcode_of(pl, 10) == 990;
    }
    /* 15. G28, G10, G92 */
    if (g0 == 280) {
        /* Through the given axes' point (program coordinates), then those axes (all without
         * any) home: the isotropic pose p = 0 of the machine. */
        og_real mid[3], home[3];
        if (target(&st, pl, 0, line, mid, e) != OG_OK) {
            return OG_EINVAL;
        }
        for (int i = 0; i < 3; i++) {
            home[i] = (!has_axis || has_letter(pl, axis_letter[i])) ? 0 : mid[i];
        }
        if (has_axis &&
            move_to(&st, OG_GCODE_RAPID, 0, mid, line, g0col, n_word, "G28", out, e) != OG_OK) {
            return OG_EINVAL;
        }
        if (move_to(&st, OG_GCODE_RAPID, 0, home, line, g0col, n_word, "G28", out, e) != OG_OK) {
            return OG_EINVAL;
        }
        axes_used = axes_used ? axes_used : 280;
    } else if (g0 == 100) {
        int ok_l = 1, ok_p = 1;
        const long l = has_letter(pl, 'L') ? whole(&get_letter(pl, 'L')->num, &ok_l) : -1;
        const long p = has_letter(pl, 'P') ? whole(&get_letter(pl, 'P')->num, &ok_p) : -1;
        if (ok_l && (l == 1 || l == 10 || l == 11)) {
            return fail_msg(e, line, get_letter(pl, 'L')->col, reason_g10,
                            "G10 L1, L10, L11 (tool table) are not supported: edit the tool "
                            "table file");
        }
        if (!ok_l || !ok_p || (l != 2 && l != 20) || p < 0 || p > OG_GCODE_N_COORD) {
            return og_gcode_fail(e, line, g0col, reason_g10);
        }
        if (has_letter(pl, 'R')) {
            return fail_msg(e, line, get_letter(pl, 'R')->col, reason_g10,
                            "G10 R (a rotated coordinate system) is not supported");
        }
        const int c = p == 0 ? st.coord : (int)p - 1;
        for (int i = 0; i < 3; i++) {
            if (has_letter(pl, axis_letter[i])) {
                og_real v = to_m(&st, get_letter(pl, axis_letter[i])->num.value);
                st.work_offset_m[c][i] =
                    l == 2 ? v
                           : st.pos_m[i] - (st.g92_on ? st.g92_m[i] : 0) - st.tool_offset_m[i] - v;
            }
        }
        used['L' - 'A'] = used['P' - 'A'] = 1;
        axes_used = axes_used ? axes_used : 100;
    } else if (g0 == 920) {
        if (!has_axis) {
            return fail_msg(e, line, g0col, reason_no_motion, "G92 needs at least one axis word");
        }
        if (!st.g92_on) {
            st.g92_m[0] = st.g92_m[1] = st.g92_m[2] = 0;
        }
        for (int i = 0; i < 3; i++) {
            if (has_letter(pl, axis_letter[i])) {
                og_real v = to_m(&st, get_letter(pl, axis_letter[i])->num.value);
                st.g92_m[i] = st.pos_m[i] - st.work_offset_m[st.coord][i] - st.tool_offset_m[i] - v;
            }
        }
        st.g92_on = 1;
        axes_used = axes_used ? axes_used : 920;
    } else if (g0 == 921) {
        st.g92_on = 0;
        st.g92_m[0] = st.g92_m[1] = st.g92_m[2] = 0;
    } else if (g0 == 922) {
        st.g92_on = 0;
    } else if (g0 == 923) {
        st.g92_on = 1;
    }
    if (axes_used && pl->group[1] >= 0) {
        sb = og_gcode_err_at(e, line, gcol_of(pl, 1), reason_axes_twice);
        og_sb_puts(&sb, "G");
        og_sb_putr(&sb, (og_real)gcode_of(pl, 1) / 10);
        og_sb_puts(&sb, " and G");
        og_sb_putr(&sb, (og_real)axes_used / 10);
        og_sb_puts(&sb, " on one line: a line takes one of them");
        return OG_EINVAL;
    }
    /* 16. motion */
    const int explicit_motion = pl->group[1] >= 0;
    int mcol = explicit_motion ? gcol_of(pl, 1) : axis_col;
    if (pl->g80) {
        st.motion = -1;
        st.cycle_series = 0;
        st.cycle_has = 0;
    }
    if (explicit_motion) {
        st.motion = gcode_of(pl, 1);
    }
    const int g53 = g0 == 530;
    if (pl->g80 && !explicit_motion) {
        if (has_axis && !axes_used) {
            return fail_msg(e, line, axis_col, reason_no_motion,
                            "axis words with G80: G80 cancels the canned cycle and moves nothing");
        }
    } else if (st.motion >= 730 && (has_axis || explicit_motion) && !axes_used) {
        if (g53) {
            return og_gcode_fail(e, line, g0col, reason_g53);
        }
        if (cycle(&st, pl, line, mcol, n_word, out, e) != OG_OK) {
            return OG_EINVAL;
        }
        used['R' - 'A'] = used['Q' - 'A'] = used['P' - 'A'] = used['L' - 'A'] = 1;
    } else if (!axes_used &&
               (has_axis || (explicit_motion && st.motion >= 20 && st.motion <= 30))) {
        og_real end[3];
        if (st.motion < 0) {
            sb = og_gcode_err_at(e, line, axis_col, reason_no_motion);
            og_sb_puts(&sb, "axis words without a motion mode (G0 G1 G2 G3)");
            return OG_EINVAL;
        }
        if (g53 && (st.motion > 10 || st.incremental)) {
            return og_gcode_fail(e, line, g0col, reason_g53);
        }
        if (target(&st, pl, g53, line, end, e) != OG_OK) {
            return OG_EINVAL;
        }
        const int m = st.motion / 10;
        og_real feed = 0;
        if (m >= 1 && feed_of(&st, pl, line, mcol, motion_name[m], &feed, e) != OG_OK) {
            return OG_EINVAL;
        }
        static const enum og_gcode_kind kinds[4] = {OG_GCODE_RAPID, OG_GCODE_LINE, OG_GCODE_ARC,
                                                    OG_GCODE_ARC};
        b = block_base(&st, kinds[m], line, mcol, n_word, motion_name[m]);
        b.feed_m_s = feed;
        if (m >= 2) {
            if (arc_block(&st, pl, m == 3, end, line, mcol, &b, e) != OG_OK) {
                return OG_EINVAL;
            }
            used['I' - 'A'] = used['J' - 'A'] = used['K' - 'A'] = used['R' - 'A'] = 1;
            used['P' - 'A'] = 1;
        } else {
            for (int i = 0; i < 3; i++) {
                b.end_m[i] = end[i];
            }
        }
        for (int i = 0; i < 3; i++) {
            st.pos_m[i] = b.end_m[i];
        }
        if (emit(out, &b, e) != OG_OK) {
            return OG_EINVAL;
        }
        st.cycle_series = 0;
    } else if (g53) {
        return og_gcode_fail(e, line, g0col, reason_g53);
    }
    /* Words no command of the line used. */
    {
        static const char letters[] = "IJKRPQLH";
        const word *first = NULL;
        for (int k = 0; letters[k] != '\0'; k++) {
            if (has_letter(pl, letters[k]) && !used[letters[k] - 'A']) {
                const word *w = get_letter(pl, letters[k]);
                if (first == NULL || w->col < first->col) {
                    first = w;
                }
            }
        }
        if (first != NULL) {
            if (first->letter == 'I' || first->letter == 'J' || first->letter == 'K' ||
                first->letter == 'R') {
                sb = og_gcode_err_at(e, line, first->col, reason_offset_unused);
                og_sb_putc(&sb, first->letter);
                og_sb_puts(&sb, " word without a G2/G3 move or canned cycle");
                return OG_EINVAL;
            }
            sb = og_gcode_err_at(e, line, first->col, reason_word_unused);
            og_sb_putc(&sb, first->letter);
            og_sb_puts(&sb,
                       first->letter == 'P'   ? " word unused: P goes with G4, G10, G64, G82, G2/G3"
                       : first->letter == 'Q' ? " word unused: Q goes with G64, G73, G83"
                       : first->letter == 'L' ? " word unused: L goes with G10 and canned cycles"
                                              : " word unused: H goes with G43");
            return OG_EINVAL;
        }
    }
    /* 17. stop: M0 pauses, M1 (optional stop) is ignored as with the optional-stop switch off,
     * M2 / M30 end */
    const int mst = mcode_of(pl, M_STOP);
    if (mst == 0 || mst == 20 || mst == 300) {
        static const char *const names[3] = {"M0", "M2", "M30"};
        const char *name = mst == 0 ? names[0] : (mst == 20 ? names[1] : names[2]);
        b = block_base(&st, mst == 0 ? OG_GCODE_PAUSE : OG_GCODE_END, line, mcol_of(pl, M_STOP),
                       n_word, name);
        if (emit(out, &b, e) != OG_OK) {
            return OG_EINVAL;
        }
        if (mst != 0) {
            st.ended = mst / 10;
        }
    }
    *s = st;
    return OG_OK;
}

/* One line: lexed (values read with the parameters as they are), executed against *s, then its
 * parameter assignments applied; all or nothing. */
static int run_line(og_gcode_state *s, const char *text, size_t len, int line_no, parsed_line *pl,
                    sink *out, og_gcode_error *e)
{
    og_gexpr_pending pending;
    pl->params = s->params;
    pl->pending = s->params != NULL ? &pending : NULL;
    if (lex_line(text, len, line_no, pl, e) != OG_OK) {
        return OG_EINVAL;
    }
    if (pl->pending == NULL || pending.n == 0) {
        return execute(s, pl, line_no, out, e);
    }
    const og_gcode_state before = *s;
    const size_t n0 = out->n;
    if (execute(s, pl, line_no, out, e) != OG_OK) {
        return OG_EINVAL;
    }
    if (og_gexpr_pending_apply(s->params, &pending, e) != OG_OK) {
        *s = before;
        out->n = n0;
        if (e->line == 0) {
            e->line = line_no;
        }
        return OG_EINVAL;
    }
    return OG_OK;
}

int og_gcode_line(og_gcode_state *s, const char *text, size_t len, int line_no, og_gcode_block *out,
                  size_t max_out, int *n_out, og_gcode_error *err)
{
    og_gcode_error scratch;
    og_gcode_error *e = err != NULL ? err : &scratch;
    parsed_line pl;

    if (n_out != NULL) {
        *n_out = 0;
    }
    if (s == NULL || (text == NULL && len > 0) || n_out == NULL || s->setup == NULL) {
        return og_gcode_fail(e, line_no, 0, reason_null);
    }
    if (len > OG_GCODE_MAX_TEXT) {
        return og_gcode_fail(e, line_no, 0, reason_text_long);
    }
    e->line = 0;
    e->column = 0;
    e->reason = NULL;
    e->detail[0] = '\0';
    sink k = {out, out != NULL ? max_out : 0, 0, 0};
    if (run_line(s, text, len, line_no, &pl, &k, e) != OG_OK) {
        return OG_EINVAL;
    }
    *n_out = (int)k.n;
    return OG_OK;
}

/* True when t[0..n) is only whitespace; *pct = 1 when it is "%" with optional whitespace. */
static int blank_or_percent(const char *t, size_t n, int *pct, int *pct_col)
{
    int count = 0;
    *pct = 0;
    for (size_t i = 0; i < n; i++) {
        if (is_space(t[i])) {
            continue;
        }
        if (t[i] == '%' && count == 0) {
            *pct_col = (int)i + 1;
            count = 1;
            continue;
        }
        return 0;
    }
    *pct = count;
    return 1;
}

/* The state of a whole-program parse, for its per-line step. */
typedef struct program {
    og_gcode_state st;
    sink out;
    int seen, opened, open_line, open_col;
} program;

/* One line of a whole program (og_gflow_line_fn): blank and '%' lines (the delimiters), else
 * interpreted; OG_GFLOW_END at the closing '%'. */
static int program_line(void *ctx, const char *text, size_t len, int line, og_gcode_error *e)
{
    program *pr = ctx;
    int pct, pct_col = 0;
    if (blank_or_percent(text, len, &pct, &pct_col)) {
        if (pct) {
            if (!pr->seen) {
                pr->opened = 1;
                pr->open_line = line;
                pr->open_col = pct_col;
            } else if (pr->opened) {
                pr->opened = 2; /* closed: the rest is ignored */
                return OG_GFLOW_END;
            } else {
                return fail_msg(e, line, pct_col, reason_percent,
                                "% here closes nothing: a program delimited by % opens with % "
                                "alone on its first line");
            }
            pr->seen = 1;
        }
        return OG_OK;
    }
    pr->seen = 1;
    parsed_line pl;
    return run_line(&pr->st, text, len, line, &pl, &pr->out, e);
}

int og_gcode_parse_full(const char *text, size_t len, const og_real start_m[3],
                        const og_gcode_setup *setup, struct og_gcode_params *params,
                        struct og_gflow_work *flow, og_gcode_block *blocks, size_t max_blocks,
                        size_t *n_blocks, og_gcode_error *err)
{
    og_gcode_error scratch;
    og_gcode_error *e = err != NULL ? err : &scratch;
    size_t i = 0;

    if (n_blocks != NULL) {
        *n_blocks = 0;
    }
    e->line = 0;
    e->column = 0;
    e->reason = NULL;
    e->detail[0] = '\0';
    if ((text == NULL && len > 0) || n_blocks == NULL) {
        return og_gcode_fail(e, 0, 0, reason_null);
    }
    if (len > OG_GCODE_MAX_TEXT) {
        return og_gcode_fail(e, 0, 0, reason_text_long);
    }
    if (start_m != NULL) {
        for (int k = 0; k < 3; k++) {
            if (!(og_fabs(start_m[k]) <= MAX_POS_M)) {
                return og_gcode_fail(e, 0, 0, reason_start);
            }
        }
    }
    program pr;
    memset(&pr, 0, sizeof pr);
    og_gcode_init(&pr.st, start_m, setup);
    pr.st.params = params;
    pr.out.out = blocks;
    pr.out.cap = blocks != NULL ? max_blocks : 0;
    pr.out.program = 1;
    /* A UTF-8 byte order mark is no part of the program. */
    if (len >= 3 && (unsigned char)text[0] == 0xEF && (unsigned char)text[1] == 0xBB &&
        (unsigned char)text[2] == 0xBF) {
        i = 3;
    }
    if (flow != NULL && params != NULL) {
        int rc = og_gflow_run(flow, text + i, len - i, params, program_line, &pr, NULL, e);
        if (rc != OG_OK) {
            return OG_EINVAL;
        }
    } else {
        int line = 0;
        while (i < len) {
            /* A line ends at LF, CR LF or a lone CR. */
            size_t j = i;
            while (j < len && text[j] != '\n' && text[j] != '\r') {
                j++;
            }
            size_t next =
                j < len && text[j] == '\r' && j + 1 < len && text[j + 1] == '\n' ? j + 2 : j + 1;
            line++;
            int rc = program_line(&pr, text + i, j - i, line, e);
            if (rc == OG_GFLOW_END) {
                break;
            }
            if (rc != OG_OK) {
                return OG_EINVAL;
            }
            i = next;
        }
    }
    if (pr.opened == 1) {
        return og_gcode_fail(e, pr.open_line, pr.open_col, reason_percent_open);
    }
    *n_blocks = pr.out.n;
    return OG_OK;
}

int og_gcode_parse(const char *text, size_t len, const og_real start_m[3],
                   const og_gcode_setup *setup, og_gcode_block *blocks, size_t max_blocks,
                   size_t *n_blocks, og_gcode_error *err)
{
    return og_gcode_parse_full(text, len, start_m, setup, NULL, NULL, blocks, max_blocks, n_blocks,
                               err);
}

size_t og_gcode_error_format(const og_gcode_error *e, char *buf, size_t n)
{
    og_sbuf b;
    og_sb_init(&b, buf, buf != NULL ? n : 0);
    if (e == NULL) {
        return 0;
    }
    if (e->line > 0) {
        og_sb_puts(&b, "line ");
        og_sb_puti(&b, e->line);
        if (e->column > 0) {
            og_sb_puts(&b, ", column ");
            og_sb_puti(&b, e->column);
        }
        og_sb_puts(&b, ": ");
    }
    if (e->detail[0] != '\0') {
        size_t k = 0;
        while (k < sizeof e->detail && e->detail[k] != '\0') {
            og_sb_putc(&b, e->detail[k++]);
        }
    } else if (e->reason != NULL) {
        og_sb_puts(&b, e->reason);
    } else {
        og_sb_puts(&b, "no error");
    }
    return b.len;
}
