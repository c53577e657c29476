/* gcode.c - RS274/NGC subset interpreter (see gcode.h and docs/gcode.md).
 *
 * Each line is read in two passes: a lexer turns it into words (letter + number) and checks the
 * word-level rules (number syntax, ranges, duplicates, modal groups, N first); then the line is
 * executed in RS274/NGC order against a copy of the modal state: feed, dwell, plane, units,
 * distance mode, motion mode, G28, motion, stop. The copy is committed only when the whole line
 * is legal, so a refused line changes nothing.
 */
#include "gcode.h"

#include "og_text.h"

#include <stdint.h>
#include <string.h>

/* Geometric tolerances (m). POS_EPS: two points closer than this are the same point (full
 * circle, helix, zero chord); the float build sees ~3e-8 m of rounding at 0.3 m. */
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

/* Word ranges, in program units. */
#define MAX_COORD OG_R(1e5)
#define MAX_FEED OG_R(1e7)
#define MAX_DWELL_S OG_R(1e5)
#define MAX_POS_M OG_R(1000.0)
#define MAX_N 99999999UL

/* Number lexer: at most 9 integer digits (|value| < 1e9), 18 significant digits kept. */
#define MAX_INT_DIGITS 9
#define MAX_SIG_DIGITS 18
#define MAX_FRAC_DIGITS 18

/* Words per letter; at most one G code per modal group (5 groups) and one M code. */
#define N_GROUPS 7
#define MAX_G 5

static const char *const reason_unexpected = "unexpected character";
static const char *const reason_unsupported_word = "unsupported word";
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
static const char *const reason_p_positive = "P must be >= 0";
static const char *const reason_g4_p = "G4 needs P";
static const char *const reason_p_without_g4 = "P word without G4";
static const char *const reason_no_feed = "feed rate F not set";
static const char *const reason_no_motion = "axis words without a motion mode";
static const char *const reason_offset_unused = "I, J, K and R need a G2 or G3 move";
static const char *const reason_arc_needs = "arc needs its offsets or R";
static const char *const reason_offset_normal = "offset along the plane normal";
static const char *const reason_r_and_ijk = "R and I, J, K in one arc";
static const char *const reason_helix = "helical arcs are not supported";
static const char *const reason_r_far = "R arc: endpoint too far for the radius";
static const char *const reason_r_same = "R arc: endpoint equal to the start";
static const char *const reason_radius_small = "arc radius too small";
static const char *const reason_off_circle = "arc endpoint not on the circle";
static const char *const reason_g28_axes = "G28 with axis words is not supported";
static const char *const reason_last = "M2 and M30 must be last";
static const char *const reason_unclosed = "unclosed comment";
static const char *const reason_nested = "nested comment";
static const char *const reason_close_paren = "comment not opened";
static const char *const reason_percent = "% must be alone on the first and last lines";
static const char *const reason_percent_open = "program opened with % is not closed";
static const char *const reason_too_long = "program too long";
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

/* Start an error: location and reason, detail = reason; returns a builder on the detail so the
 * caller can replace it with a specific message (sb_init then sb_puts...). */
static og_sbuf err_set(og_gcode_error *e, int line, int col, const char *reason)
{
    og_sbuf b;
    e->line = line;
    e->column = col;
    e->reason = reason;
    og_sb_init(&b, e->detail, sizeof e->detail);
    og_sb_puts(&b, reason);
    return b;
}

static int fail(og_gcode_error *e, int line, int col, const char *reason)
{
    (void)err_set(e, line, col, reason);
    return OG_EINVAL;
}

/* As err_set with an empty detail: the caller writes the specific message. */
static og_sbuf err_detail(og_gcode_error *e, int line, int col, const char *reason)
{
    og_sbuf b = err_set(e, line, col, reason);
    og_sb_init(&b, e->detail, sizeof e->detail);
    return b;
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
    int group;  /* G: modal group */
} word;

typedef struct parsed_line {
    int n_words;
    int first_col;
    int has[26];
    word w[26];          /* the other letters, by letter */
    int group[N_GROUPS]; /* index in g of the G code of each modal group, -1 */
    word g[MAX_G];
    int n_g;
    int has_m;
    word m;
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

/* Modal group of a G code (times ten), -1 when unknown. Group 0: non-modal (G4, G28);
 * 1: motion; 2: plane; 3: distance; 6: units. */
static int g_group(int code10)
{
    switch (code10) {
    case 40:
    case 280:
        return 0;
    case 0:
    case 10:
    case 20:
    case 30:
        return 1;
    case 170:
    case 180:
    case 190:
        return 2;
    case 900:
    case 910:
        return 3;
    case 200:
    case 210:
        return 6;
    default:
        return -1;
    }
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
    return u == 'F' || u == 'G' || u == 'I' || u == 'J' || u == 'K' || u == 'M' || u == 'N' ||
           u == 'P' || u == 'R' || u == 'X' || u == 'Y' || u == 'Z';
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
            return fail(e, line, w->col, reason_n_first);
        }
        if ((w->num.neg && w->num.mant != 0) || w->num.mant % ipow10(w->num.frac) != 0) {
            return fail(e, line, w->col, reason_n_integer);
        }
        if (w->num.mant / ipow10(w->num.frac) > MAX_N) {
            return fail(e, line, w->col, reason_range);
        }
        w->code10 = (int)(w->num.mant / ipow10(w->num.frac));
        pl->has['N' - 'A'] = 1;
        pl->w['N' - 'A'] = *w;
        break;
    case 'G':
        w->code10 = code_times_ten(&w->num);
        w->group = w->code10 < 0 ? -1 : g_group(w->code10);
        if (w->group < 0) {
            b = err_detail(e, line, w->col, reason_unknown_g);
            og_sb_puts(&b, "unknown G code ");
            sb_word(&b, w);
            return OG_EINVAL;
        }
        if (pl->group[w->group] >= 0) {
            b = err_detail(e, line, w->col, reason_modal);
            sb_word(&b, w);
            og_sb_puts(&b, " conflicts with ");
            sb_word(&b, &pl->g[pl->group[w->group]]);
            og_sb_puts(&b, " (same modal group)");
            return OG_EINVAL;
        }
        pl->group[w->group] = pl->n_g;
        pl->g[pl->n_g++] = *w;
        break;
    case 'M':
        w->code10 = code_times_ten(&w->num);
        if (w->code10 != 0 && w->code10 != 20 && w->code10 != 300) {
            b = err_detail(e, line, w->col, reason_unknown_m);
            og_sb_puts(&b, "unknown M code ");
            sb_word(&b, w);
            return OG_EINVAL;
        }
        if (pl->has_m) {
            b = err_detail(e, line, w->col, reason_modal);
            sb_word(&b, w);
            og_sb_puts(&b, " conflicts with ");
            sb_word(&b, &pl->m);
            og_sb_puts(&b, " (same modal group)");
            return OG_EINVAL;
        }
        pl->has_m = 1;
        pl->m = *w;
        break;
    default: {
        int k = w->letter - 'A';
        if (pl->has[k]) {
            b = err_detail(e, line, w->col, reason_duplicate);
            og_sb_puts(&b, "duplicate word ");
            og_sb_putc(&b, w->letter);
            return OG_EINVAL;
        }
        if (w->letter == 'F') {
            if (!(val > 0)) {
                return fail(e, line, w->col, reason_f_positive);
            }
            if (val > MAX_FEED) {
                return fail(e, line, w->col, reason_range);
            }
        } else if (w->letter == 'P') {
            if (val < 0) {
                return fail(e, line, w->col, reason_p_positive);
            }
            if (val > MAX_DWELL_S) {
                return fail(e, line, w->col, reason_range);
            }
        } else if (og_fabs(val) > MAX_COORD) {
            return fail(e, line, w->col, reason_range);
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

/* Split a line into words. */
static int lex_line(const char *t, size_t len, int line, parsed_line *pl, og_gcode_error *e)
{
    size_t i = 0;
    int after_number = 0; /* the last token was a word's number (whitespace may follow) */
    int spaced = 0;       /* whitespace since that number */
    og_sbuf b;

    memset(pl, 0, sizeof *pl);
    for (int g = 0; g < N_GROUPS; g++) {
        pl->group[g] = -1;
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
                    return fail(e, line, (int)j + 1, reason_nested);
                }
                j++;
            }
            if (j >= len) {
                return fail(e, line, col, reason_unclosed);
            }
            i = j + 1;
            after_number = spaced = 0;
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
            if (!letter_supported(w.letter)) {
                b = err_detail(e, line, col, reason_unsupported_word);
                og_sb_puts(&b, "unsupported word ");
                og_sb_putc(&b, w.letter);
                return OG_EINVAL;
            }
            while (k < len && (t[k] == ' ' || t[k] == '\t')) {
                k++;
            }
            size_t num_start = k;
            r = lex_number(t, len, &k, &w.num);
            if (r == 1) {
                size_t end = num_start;
                int digits = 0;
                while (end < len &&
                       (is_digit(t[end]) || t[end] == '.' || t[end] == '+' || t[end] == '-')) {
                    digits |= is_digit(t[end]);
                    end++;
                }
                w.text_len = end - i;
                b = err_detail(e, line, col, reason_malformed);
                if (!digits) {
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
                b = err_detail(e, line, col, reason_range);
                og_sb_puts(&b, "value out of range: ");
                sb_word(&b, &w);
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
            return fail(e, line, col, reason_space_number);
        }
        if (is_digit(c) || c == '.' || c == '+' || c == '-') {
            return fail(e, line, col, reason_no_letter);
        }
        b = err_detail(e, line, col, reason_unexpected);
        switch (c) {
        case ')':
            (void)err_set(e, line, col, reason_close_paren);
            return OG_EINVAL;
        case '%':
            (void)err_set(e, line, col, reason_percent);
            return OG_EINVAL;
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
            }
            break;
        }
        return OG_EINVAL;
    }
    return OG_OK;
}

/* ----- execution ----- */

void og_gcode_init(og_gcode_state *s, const og_real start_m[3])
{
    if (s == NULL) {
        return;
    }
    for (int i = 0; i < 3; i++) {
        s->pos_m[i] = start_m != NULL ? start_m[i] : 0;
    }
    s->motion = -1;
    s->plane = 17;
    s->inches = 0;
    s->incremental = 0;
    s->feed = 0;
    s->ended = 0;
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
    b.plane = st->plane;
    b.aux.path_mode = 61;
    return b;
}

/* G2 / G3 from st->pos_m to end (m), in st's plane; fills the arc fields of b and b->end_m. */
static int arc_block(const og_gcode_state *st, const parsed_line *pl, int ccw, const og_real end[3],
                     int line, int mcol, og_gcode_block *b, og_gcode_error *e)
{
    const og_real *s = st->pos_m;
    int a, bb, n;
    og_real c[3], u[3] = {0, 0, 0}, v[3] = {0, 0, 0};
    int has_off, has_r;
    int off_col;
    og_sbuf sb;

    plane_axes(st->plane, &a, &bb, &n);
    if (has_letter(pl, offset_letter[n])) {
        const word *w = get_letter(pl, offset_letter[n]);
        sb = err_detail(e, line, w->col, reason_offset_normal);
        og_sb_putc(&sb, offset_letter[n]);
        og_sb_puts(&sb, " word not allowed with G");
        og_sb_puti(&sb, st->plane);
        return OG_EINVAL;
    }
    has_off = has_letter(pl, offset_letter[a]) || has_letter(pl, offset_letter[bb]);
    has_r = has_letter(pl, 'R');
    if (has_r && has_off) {
        return fail(e, line, get_letter(pl, 'R')->col, reason_r_and_ijk);
    }
    if (!has_r && !has_off) {
        sb = err_detail(e, line, mcol, reason_arc_needs);
        og_sb_puts(&sb, ccw ? "G3 needs " : "G2 needs ");
        og_sb_putc(&sb, offset_letter[a < bb ? a : bb]);
        og_sb_puts(&sb, ", ");
        og_sb_putc(&sb, offset_letter[a < bb ? bb : a]);
        og_sb_puts(&sb, " (G");
        og_sb_puti(&sb, st->plane);
        og_sb_puts(&sb, ") or R");
        return OG_EINVAL;
    }
    if (og_fabs(end[n] - s[n]) > POS_EPS_M) {
        int col = has_letter(pl, axis_letter[n]) ? get_letter(pl, axis_letter[n])->col : mcol;
        return fail(e, line, col, reason_helix);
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
        c[a] = s[a] + oa;
        c[bb] = s[bb] + ob;
    } else {
        const word *wr = get_letter(pl, 'R');
        og_real r = to_m(st, wr->num.value);
        og_real ar = og_fabs(r);
        og_real da = end[a] - s[a], db = end[bb] - s[bb];
        og_real dl = hypot2(da, db), half = dl / 2, h = 0;
        og_real sgn = (ccw != 0) == (r > 0) ? OG_R(1.0) : OG_R(-1.0);
        off_col = wr->col;
        if (ar < MIN_RADIUS_M) {
            return fail(e, line, wr->col, reason_radius_small);
        }
        if (dl <= POS_EPS_M) {
            return fail(e, line, wr->col, reason_r_same);
        }
        /* h = sqrt(R^2 - half^2) is ill-conditioned near a half circle: a rounding-level
         * difference is taken as zero (the circle through both ends then has radius half). */
        if (half > ar) {
            if (half - ar > arc_tol(ar)) {
                return fail(e, line, wr->col, reason_r_far);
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
        return fail(e, line, off_col, reason_radius_small);
    }
    og_real ea = end[a] - c[a], eb = end[bb] - c[bb];
    og_real r1 = hypot2(ea, eb);
    int full = hypot2(end[a] - s[a], end[bb] - s[bb]) <= POS_EPS_M;
    if (!full && (!(r1 >= MIN_RADIUS_M) || og_fabs(r1 - r0) > arc_tol(r0))) {
        return fail(e, line, mcol, reason_off_circle);
    }
    u[a] = (s[a] - c[a]) / r0;
    u[bb] = (s[bb] - c[bb]) / r0;
    v[a] = -u[bb]; /* v = n x u */
    v[bb] = u[a];
    og_real sweep;
    if (full) {
        sweep = ccw ? 2 * OG_PI : -2 * OG_PI;
        for (int i = 0; i < 3; i++) {
            b->end_m[i] = s[i];
        }
    } else {
        og_real ang = og_atan2(ea * v[a] + eb * v[bb], ea * u[a] + eb * u[bb]);
        if (ccw) {
            sweep = ang <= 0 ? ang + 2 * OG_PI : ang;
        } else {
            sweep = ang >= 0 ? ang - 2 * OG_PI : ang;
        }
        b->end_m[a] = c[a] + r0 * ea / r1;
        b->end_m[bb] = c[bb] + r0 * eb / r1;
        b->end_m[n] = s[n];
    }
    for (int i = 0; i < 3; i++) {
        b->centre_m[i] = c[i];
        b->u[i] = u[i];
        b->v[i] = v[i];
    }
    b->radius_m = r0;
    b->sweep_rad = sweep;
    return OG_OK;
}

static const char *const motion_name[4] = {"G0", "G1", "G2", "G3"};

/* Execute a lexed line against a copy of *s. */
static int execute(og_gcode_state *s, const parsed_line *pl, int line,
                   og_gcode_block out[OG_GCODE_MAX_PER_LINE], int *n_out, og_gcode_error *e)
{
    og_gcode_state st = *s;
    og_gcode_block blk[OG_GCODE_MAX_PER_LINE];
    int nb = 0;
    long n_word = has_letter(pl, 'N') ? (long)get_letter(pl, 'N')->code10 : -1;
    int g0 = pl->group[0] >= 0 ? pl->g[pl->group[0]].code10 : -1;
    int g0col = pl->group[0] >= 0 ? pl->g[pl->group[0]].col : 0;
    int has_axis = 0, axis_col = 0, arc_done = 0;
    og_sbuf sb;

    if (st.ended && pl->n_words > 0) {
        sb = err_detail(e, line, pl->first_col, reason_last);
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
    /* 1. feed rate */
    if (has_letter(pl, 'F')) {
        st.feed = get_letter(pl, 'F')->num.value;
    }
    /* 2. dwell */
    if (g0 == 40) {
        if (!has_letter(pl, 'P')) {
            return fail(e, line, g0col, reason_g4_p);
        }
        blk[nb] = block_base(&st, OG_GCODE_DWELL, line, g0col, n_word, "G4");
        blk[nb++].dwell_s = get_letter(pl, 'P')->num.value;
    } else if (has_letter(pl, 'P')) {
        return fail(e, line, get_letter(pl, 'P')->col, reason_p_without_g4);
    }
    /* 3. plane, units, distance mode */
    if (pl->group[2] >= 0) {
        st.plane = pl->g[pl->group[2]].code10 / 10;
    }
    if (pl->group[6] >= 0) {
        st.inches = pl->g[pl->group[6]].code10 == 200;
    }
    if (pl->group[3] >= 0) {
        st.incremental = pl->g[pl->group[3]].code10 == 910;
    }
    /* 4. motion mode */
    int explicit_motion = pl->group[1] >= 0;
    int mcol = explicit_motion ? pl->g[pl->group[1]].col : axis_col;
    if (explicit_motion) {
        st.motion = pl->g[pl->group[1]].code10 / 10;
    }
    /* 5. G28: home to the isotropic pose, a rapid straight line */
    if (g0 == 280) {
        if (has_axis) {
            return fail(e, line, axis_col, reason_g28_axes);
        }
        blk[nb] = block_base(&st, OG_GCODE_RAPID, line, g0col, n_word, "G28");
        for (int i = 0; i < 3; i++) {
            blk[nb].end_m[i] = 0;
            st.pos_m[i] = 0;
        }
        nb++;
    } else if (has_axis || (explicit_motion && st.motion >= 2)) {
        /* 6. motion */
        og_real end[3];
        if (st.motion < 0) {
            sb = err_detail(e, line, axis_col, reason_no_motion);
            og_sb_puts(&sb, "axis words without a motion mode (G0 G1 G2 G3)");
            return OG_EINVAL;
        }
        for (int i = 0; i < 3; i++) {
            end[i] = st.pos_m[i];
            if (has_letter(pl, axis_letter[i])) {
                const word *w = get_letter(pl, axis_letter[i]);
                og_real d = to_m(&st, w->num.value);
                end[i] = st.incremental ? st.pos_m[i] + d : d;
                if (!(og_fabs(end[i]) <= MAX_POS_M)) {
                    sb = err_detail(e, line, w->col, reason_range);
                    og_sb_puts(&sb, "position out of range on ");
                    og_sb_putc(&sb, axis_letter[i]);
                    return OG_EINVAL;
                }
            }
        }
        if (st.motion >= 1 && !(st.feed > 0)) {
            sb = err_detail(e, line, mcol, reason_no_feed);
            og_sb_puts(&sb, motion_name[st.motion]);
            og_sb_puts(&sb, " needs a feed rate F");
            return OG_EINVAL;
        }
        static const enum og_gcode_kind kinds[4] = {OG_GCODE_RAPID, OG_GCODE_LINE, OG_GCODE_ARC,
                                                    OG_GCODE_ARC};
        og_gcode_block *b = &blk[nb];
        *b = block_base(&st, kinds[st.motion], line, mcol, n_word, motion_name[st.motion]);
        if (st.motion >= 1) {
            b->feed_m_s = st.feed * unit_m(&st) / OG_R(60.0);
        }
        if (st.motion >= 2) {
            if (arc_block(&st, pl, st.motion == 3, end, line, mcol, b, e) != OG_OK) {
                return OG_EINVAL;
            }
            arc_done = 1;
        } else {
            for (int i = 0; i < 3; i++) {
                b->end_m[i] = end[i];
            }
        }
        for (int i = 0; i < 3; i++) {
            st.pos_m[i] = b->end_m[i];
        }
        nb++;
    }
    /* I, J, K, R are only for the arc just executed */
    if (!arc_done) {
        static const char arc_words[4] = {'I', 'J', 'K', 'R'};
        const word *first = NULL;
        for (int k = 0; k < 4; k++) {
            if (has_letter(pl, arc_words[k])) {
                const word *w = get_letter(pl, arc_words[k]);
                if (first == NULL || w->col < first->col) {
                    first = w;
                }
            }
        }
        if (first != NULL) {
            sb = err_detail(e, line, first->col, reason_offset_unused);
            og_sb_putc(&sb, first->letter);
            og_sb_puts(&sb, " word without a G2/G3 move");
            return OG_EINVAL;
        }
    }
    /* 7. stop */
    if (pl->has_m) {
        int code = pl->m.code10 / 10;
        static const char *const names[3] = {"M0", "M2", "M30"};
        const char *name = code == 0 ? names[0] : (code == 2 ? names[1] : names[2]);
        blk[nb++] = block_base(&st, code == 0 ? OG_GCODE_PAUSE : OG_GCODE_END, line, pl->m.col,
                               n_word, name);
        if (code != 0) {
            st.ended = code;
        }
    }
    for (int k = 0; k < nb; k++) {
        out[k] = blk[k];
    }
    *n_out = nb;
    *s = st;
    return OG_OK;
}

int og_gcode_line(og_gcode_state *s, const char *text, size_t len, int line_no,
                  og_gcode_block out[OG_GCODE_MAX_PER_LINE], int *n_out, og_gcode_error *err)
{
    og_gcode_error scratch;
    og_gcode_error *e = err != NULL ? err : &scratch;
    parsed_line pl;

    if (n_out != NULL) {
        *n_out = 0;
    }
    if (s == NULL || (text == NULL && len > 0) || out == NULL || n_out == NULL) {
        return fail(e, line_no, 0, reason_null);
    }
    if (len > OG_GCODE_MAX_TEXT) {
        return fail(e, line_no, 0, reason_text_long);
    }
    e->line = 0;
    e->column = 0;
    e->reason = NULL;
    e->detail[0] = '\0';
    if (lex_line(text, len, line_no, &pl, e) != OG_OK) {
        return OG_EINVAL;
    }
    return execute(s, &pl, line_no, out, n_out, e);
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

int og_gcode_parse(const char *text, size_t len, const og_real start_m[3], og_gcode_block *blocks,
                   size_t max_blocks, size_t *n_blocks, og_gcode_error *err)
{
    og_gcode_error scratch;
    og_gcode_error *e = err != NULL ? err : &scratch;
    og_gcode_state st;
    size_t i = 0, nb = 0;
    int line = 0, seen = 0, open_line = 0, open_col = 0, opened = 0;

    if (n_blocks != NULL) {
        *n_blocks = 0;
    }
    e->line = 0;
    e->column = 0;
    e->reason = NULL;
    e->detail[0] = '\0';
    if ((text == NULL && len > 0) || (blocks == NULL && max_blocks > 0) || n_blocks == NULL) {
        return fail(e, 0, 0, reason_null);
    }
    if (len > OG_GCODE_MAX_TEXT) {
        return fail(e, 0, 0, reason_text_long);
    }
    if (start_m != NULL) {
        for (int k = 0; k < 3; k++) {
            if (!(og_fabs(start_m[k]) <= MAX_POS_M)) {
                return fail(e, 0, 0, reason_start);
            }
        }
    }
    og_gcode_init(&st, start_m);
    while (i < len) {
        size_t j = i;
        int pct, pct_col = 0, n_out;
        og_gcode_block out[OG_GCODE_MAX_PER_LINE];
        while (j < len && text[j] != '\n') {
            j++;
        }
        line++;
        if (blank_or_percent(text + i, j - i, &pct, &pct_col)) {
            if (pct) {
                if (!seen) {
                    opened = 1;
                    open_line = line;
                    open_col = pct_col;
                } else if (opened) {
                    opened = 2; /* closed: the rest is ignored */
                    break;
                } else {
                    return fail(e, line, pct_col, reason_percent);
                }
                seen = 1;
            }
            i = j + 1;
            continue;
        }
        seen = 1;
        if (og_gcode_line(&st, text + i, j - i, line, out, &n_out, e) != OG_OK) {
            return OG_EINVAL;
        }
        for (int k = 0; k < n_out; k++) {
            if (nb >= max_blocks) {
                og_sbuf sb = err_detail(e, line, out[k].column, reason_too_long);
                og_sb_puts(&sb, "program too long: more than ");
                og_sb_putu(&sb, (unsigned long)max_blocks);
                og_sb_puts(&sb, " blocks");
                return OG_EINVAL;
            }
            blocks[nb++] = out[k];
        }
        i = j + 1;
    }
    if (opened == 1) {
        return fail(e, open_line, open_col, reason_percent_open);
    }
    *n_blocks = nb;
    return OG_OK;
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
