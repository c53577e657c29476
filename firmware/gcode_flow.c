/* gcode_flow.c - O-word control flow over a program text (see gcode_flow.h and
 * docs/gcode-expressions.md).
 *
 * The program counter is a byte offset and its line number. Open blocks and calls are frames
 * on a fixed stack; a jump forward (a false condition, break, a sub definition) scans the
 * following lines for the O-word of the same name with the wanted keyword, as LinuxCNC does; a
 * jump back (a loop) returns to a place its frame remembers. Names are canonical strings built
 * on the fly from the text (digits without leading zeros; <name> lower case without blanks).
 */
#include "gcode_flow.h"

#include "og_text.h"

#include <string.h>

enum kw {
    KW_SUB, KW_ENDSUB, KW_CALL, KW_RETURN, KW_IF, KW_ELSEIF, KW_ELSE, KW_ENDIF, KW_WHILE,
    KW_ENDWHILE, KW_DO, KW_REPEAT, KW_ENDREPEAT, KW_BREAK, KW_CONTINUE, KW_COUNT
};

static const char *const kw_names[KW_COUNT] = {
    "sub",   "endsub",   "call", "return", "if",        "elseif", "else",    "endif",
    "while", "endwhile", "do",   "repeat", "endrepeat", "break",  "continue"};

#define BIT(k) (1u << (k))

/* Frame kinds. */
enum { F_IF, F_WHILE, F_DO, F_REPEAT, F_CALL };

static const char *const r_syntax = "O-word syntax";
static const char *const r_unmatched = "unmatched O-word";
static const char *const r_unclosed = "unclosed O-word block";
static const char *const r_nested_sub = "nested subroutine definition";
static const char *const r_undefined = "undefined subroutine";
static const char *const r_calls = "too many nested calls";
static const char *const r_nest = "O-word nesting too deep";
static const char *const r_args = "too many call arguments";
static const char *const r_long = "program runs too long";
static const char *const r_comment = "unclosed comment";
static const char *const r_limits = "bad limits";
static const char *const r_null = "missing argument";
static const char *const r_refused = "line refused";

/* Longest canonical name (as #<name>), NUL excluded. */
#define NAME_MAX_LEN 31
/* Most characters of a name shown in a message. */
#define SHOW 20

static int is_blank(char c)
{
    return c == ' ' || c == '\t' || c == '\r' || c == '\n' || c == '\f' || c == '\v';
}

static int is_digit(char c)
{
    return c >= '0' && c <= '9';
}

static int is_alpha(char c)
{
    return (c >= 'A' && c <= 'Z') || (c >= 'a' && c <= 'z');
}

static char to_lower(char c)
{
    return (c >= 'A' && c <= 'Z') ? (char)(c - 'A' + 'a') : c;
}

/* ----- the run ----- */

typedef struct run {
    og_gflow_work *w;
    const char *t;
    size_t len;
    og_gcode_params *p;
    og_gcode_error *e;
    int max_calls;
    unsigned long max_lines;
} run;

/* One parsed O-word line. Offsets are into the text; columns count from the line start. */
typedef struct oline {
    size_t start;    /* the line's first byte */
    size_t end;      /* end of its content: the line end or the first comment */
    size_t name_off; /* the name as written: digits, or <...> with the brackets */
    size_t name_len;
    int kw;
    size_t rest; /* first byte after the keyword */
    int line;
} oline;

/* The line starting at pos: its end (the terminator's index) and the next line's start. */
static void line_bounds(const run *r, size_t pos, size_t *end, size_t *next)
{
    size_t j = pos;
    while (j < r->len && r->t[j] != '\n' && r->t[j] != '\r') {
        j++;
    }
    *end = j;
    if (j < r->len && r->t[j] == '\r' && j + 1 < r->len && r->t[j + 1] == '\n') {
        *next = j + 2;
    } else {
        *next = j < r->len ? j + 1 : j;
    }
}

/* Canonical form of the name t[off..off+n) into out; returns its length. */
static int canon(const char *t, size_t off, size_t n, char out[NAME_MAX_LEN + 1])
{
    int m = 0;
    if (n > 0 && t[off] == '<') {
        for (size_t i = off + 1; i + 1 < off + n && m < NAME_MAX_LEN; i++) {
            if (!is_blank(t[i])) {
                out[m++] = to_lower(t[i]);
            }
        }
    } else {
        size_t i = off;
        while (i + 1 < off + n && t[i] == '0') {
            i++;
        }
        while (i < off + n && m < NAME_MAX_LEN) {
            out[m++] = t[i++];
        }
    }
    out[m] = '\0';
    return m;
}

static int same_name(const run *r, size_t a_off, size_t a_len, size_t b_off, size_t b_len)
{
    char a[NAME_MAX_LEN + 1], b[NAME_MAX_LEN + 1];
    canon(r->t, a_off, a_len, a);
    canon(r->t, b_off, b_len, b);
    return strcmp(a, b) == 0;
}

/* "O100" or "O<name>" as written (at most SHOW characters of the name). */
static void sb_oname(og_sbuf *b, const run *r, size_t off, size_t n)
{
    og_sb_putc(b, 'O');
    og_sb_putn(b, r->t + off, n < SHOW ? n : SHOW);
    if (n > SHOW) {
        og_sb_puts(b, "...");
    }
}

/* "O100 if (line 3)" for a frame. */
static void sb_frame(og_sbuf *b, const run *r, const og_gflow_frame *f)
{
    static const char *const opener[] = {"if", "while", "do", "repeat", "call"};
    sb_oname(b, r, f->name_off, f->name_len);
    og_sb_putc(b, ' ');
    og_sb_puts(b, opener[f->kind]);
    og_sb_puts(b, " (line ");
    og_sb_puti(b, f->line);
    og_sb_putc(b, ')');
}

/* Is the line at pos an O-word line? When it is, parse its name and keyword into ol (1); a
 * plain line gives 0; a malformed O-word line -1 (err). */
static int parse_oline(run *r, size_t pos, int line, oline *ol)
{
    size_t end, next, i = pos;
    og_sbuf b;
    line_bounds(r, pos, &end, &next);
    while (i < end && is_blank(r->t[i])) {
        i++;
    }
    if (i >= end || (r->t[i] != 'O' && r->t[i] != 'o')) {
        return 0;
    }
    ol->start = pos;
    ol->line = line;
    /* comments end the content; only comments may follow one */
    ol->end = end;
    for (size_t j = i; j < end; j++) {
        if (r->t[j] == ';' || r->t[j] == '(') {
            ol->end = j;
            break;
        }
    }
    for (size_t j = ol->end; j < end;) {
        if (r->t[j] == ';') {
            break;
        }
        if (is_blank(r->t[j])) {
            j++;
            continue;
        }
        if (r->t[j] == '(') {
            size_t c = j + 1;
            while (c < end && r->t[c] != ')') {
                c++;
            }
            if (c >= end) {
                (void)og_gcode_fail(r->e, line, (int)(j - pos) + 1, r_comment);
                return -1;
            }
            j = c + 1;
            continue;
        }
        b = og_gcode_err_at(r->e, line, (int)(j - pos) + 1, r_syntax);
        og_sb_puts(&b, "only comments may follow a comment on an O-word line");
        return -1;
    }
    /* the name */
    size_t o = i++;
    while (i < ol->end && is_blank(r->t[i])) {
        i++;
    }
    ol->name_off = i;
    if (i < ol->end && r->t[i] == '<') {
        size_t j = i + 1;
        int n = 0;
        while (j < ol->end && r->t[j] != '>') {
            n += !is_blank(r->t[j]);
            j++;
        }
        if (j >= ol->end || n == 0 || n > NAME_MAX_LEN) {
            b = og_gcode_err_at(r->e, line, (int)(o - pos) + 1, r_syntax);
            og_sb_puts(&b, j >= ol->end ? "O<name: '>' missing"
                                        : (n == 0 ? "O<> has no name"
                                                  : "O<name> longer than 31 characters"));
            return -1;
        }
        i = j + 1;
    } else {
        while (i < ol->end && is_digit(r->t[i])) {
            i++;
        }
        if (i == ol->name_off || i - ol->name_off > NAME_MAX_LEN) {
            b = og_gcode_err_at(r->e, line, (int)(o - pos) + 1, r_syntax);
            og_sb_puts(&b, "O needs a number or a <name>");
            return -1;
        }
    }
    ol->name_len = i - ol->name_off;
    /* the keyword */
    while (i < ol->end && is_blank(r->t[i])) {
        i++;
    }
    size_t k0 = i;
    while (i < ol->end && is_alpha(r->t[i])) {
        i++;
    }
    ol->kw = -1;
    for (int k = 0; k < KW_COUNT && i > k0; k++) {
        const char *s = kw_names[k];
        size_t n = strlen(s), j = 0;
        if (n != i - k0) {
            continue;
        }
        while (j < n && to_lower(r->t[k0 + j]) == s[j]) {
            j++;
        }
        if (j == n) {
            ol->kw = k;
            break;
        }
    }
    if (ol->kw < 0) {
        b = og_gcode_err_at(r->e, line, (int)(k0 - pos) + 1, r_syntax);
        if (i == k0) {
            sb_oname(&b, r, ol->name_off, ol->name_len);
            og_sb_puts(&b, ": keyword expected (sub, call, if, while...)");
        } else {
            og_sb_puts(&b, "unknown O-word keyword '");
            og_sb_putn(&b, r->t + k0, i - k0 < SHOW ? i - k0 : SHOW);
            og_sb_putc(&b, '\'');
        }
        return -1;
    }
    ol->rest = i;
    return 1;
}

/* Nothing but blanks in t[i..end) of ol, else an error at the first other character. */
static int expect_end(run *r, const oline *ol, size_t i)
{
    while (i < ol->end && is_blank(r->t[i])) {
        i++;
    }
    if (i < ol->end) {
        og_sbuf b = og_gcode_err_at(r->e, ol->line, (int)(i - ol->start) + 1, r_syntax);
        og_sb_puts(&b, "unexpected text after O-word ");
        og_sb_puts(&b, kw_names[ol->kw]);
        return OG_EINVAL;
    }
    return OG_OK;
}

/* The value after the keyword (a condition, a count), alone on the line. */
static int keyword_value(run *r, const oline *ol, og_real *v)
{
    size_t k = ol->rest - ol->start;
    size_t i = ol->rest;
    while (i < ol->end && is_blank(r->t[i])) {
        i++;
    }
    if (i >= ol->end) {
        og_sbuf b = og_gcode_err_at(r->e, ol->line, (int)(i - ol->start) + 1, r_syntax);
        sb_oname(&b, r, ol->name_off, ol->name_len);
        og_sb_putc(&b, ' ');
        og_sb_puts(&b, kw_names[ol->kw]);
        og_sb_puts(&b, " needs a value: [...]");
        return OG_EINVAL;
    }
    if (og_gexpr_value(r->t + ol->start, ol->end - ol->start, &k, r->p, v, r->e, ol->line) !=
        OG_OK) {
        return OG_EINVAL;
    }
    return expect_end(r, ol, ol->start + k);
}

/* Find, from the line at pos (numbered line), the next O-word line named like (off, n) with a
 * keyword in mask. Returns 1 (found: *ol), 0 (not found), -1 (error). Stops with an error at a
 * sub of the same name when looking for its endsub. */
static int find_forward(run *r, size_t pos, int line, size_t off, size_t n, unsigned mask,
                        oline *ol)
{
    while (pos < r->len) {
        size_t end, next;
        int rc = parse_oline(r, pos, line, ol);
        if (rc < 0) {
            return -1;
        }
        if (rc > 0 && same_name(r, ol->name_off, ol->name_len, off, n)) {
            if (BIT(ol->kw) & mask) {
                return 1;
            }
            if (ol->kw == KW_SUB && (mask & BIT(KW_ENDSUB))) {
                og_sbuf b = og_gcode_err_at(r->e, line, 1, r_nested_sub);
                sb_oname(&b, r, off, n);
                og_sb_puts(&b, " sub inside its own definition");
                return -1;
            }
        }
        line_bounds(r, pos, &end, &next);
        pos = next;
        line++;
    }
    return 0;
}

/* The end of the line of ol: the next line's start. */
static size_t after(const run *r, const oline *ol)
{
    size_t end, next;
    line_bounds(r, ol->start, &end, &next);
    return next;
}

static int push(run *r, const oline *ol, int kind, og_gflow_frame **f)
{
    if (r->w->n >= OG_GFLOW_MAX_NEST) {
        og_sbuf b = og_gcode_err_at(r->e, ol->line, 1, r_nest);
        og_sb_puts(&b, "O-word blocks nested deeper than 32");
        return OG_EINVAL;
    }
    *f = &r->w->stack[r->w->n++];
    memset(*f, 0, sizeof **f);
    (*f)->kind = kind;
    (*f)->name_off = ol->name_off;
    (*f)->name_len = ol->name_len;
    (*f)->line = ol->line;
    return OG_OK;
}

/* The top frame must be kind with ol's name (elseif, else, endif, endwhile, endrepeat), and
 * must not be the caller's. */
static int check_top(run *r, const oline *ol, int kind)
{
    og_gflow_frame *f = r->w->n > 0 ? &r->w->stack[r->w->n - 1] : NULL;
    static const char *const opener[] = {"if", "while", "do", "repeat", "sub"};
    og_sbuf b;
    if (f != NULL && f->kind == kind && same_name(r, f->name_off, f->name_len, ol->name_off,
                                                  ol->name_len)) {
        return OG_OK;
    }
    b = og_gcode_err_at(r->e, ol->line, 1, r_unmatched);
    sb_oname(&b, r, ol->name_off, ol->name_len);
    og_sb_putc(&b, ' ');
    og_sb_puts(&b, kw_names[ol->kw]);
    if (f == NULL || f->kind == F_CALL) {
        og_sb_puts(&b, " without ");
        og_sb_puts(&b, opener[kind]);
    } else {
        og_sb_puts(&b, " does not match ");
        sb_frame(&b, r, f);
    }
    return OG_EINVAL;
}

/* The missing end of an opening O-word at ol. */
static int no_end(run *r, const oline *ol, const char *end_kw)
{
    og_sbuf b = og_gcode_err_at(r->e, ol->line, 1, r_unmatched);
    sb_oname(&b, r, ol->name_off, ol->name_len);
    og_sb_putc(&b, ' ');
    og_sb_puts(&b, kw_names[ol->kw]);
    og_sb_puts(&b, " has no ");
    og_sb_puts(&b, end_kw);
    return OG_EINVAL;
}

/* The innermost loop named like ol, not beyond the current call; -1 when none. */
static int find_loop(run *r, const oline *ol)
{
    for (int i = r->w->n - 1; i >= 0; i--) {
        const og_gflow_frame *f = &r->w->stack[i];
        if (f->kind == F_CALL) {
            break;
        }
        if (f->kind != F_IF && same_name(r, f->name_off, f->name_len, ol->name_off,
                                         ol->name_len)) {
            return i;
        }
    }
    return -1;
}

/* The O-word line closing a loop frame: endwhile, endrepeat, or the while of a do. */
static unsigned loop_end_kw(int kind)
{
    return kind == F_WHILE ? BIT(KW_ENDWHILE) : (kind == F_REPEAT ? BIT(KW_ENDREPEAT)
                                                                   : BIT(KW_WHILE));
}

/* Where the sub named like ol is defined: its line and body. */
static int find_sub(run *r, const oline *ol, const og_gflow_sub **sub)
{
    og_gflow_work *w = r->w;
    oline def;
    int rc;
    for (int i = 0; i < w->n_subs; i++) {
        if (same_name(r, w->subs[i].name_off, w->subs[i].name_len, ol->name_off,
                      ol->name_len)) {
            *sub = &w->subs[i];
            return OG_OK;
        }
    }
    rc = find_forward(r, 0, 1, ol->name_off, ol->name_len, BIT(KW_SUB), &def);
    if (rc < 0) {
        return OG_EINVAL;
    }
    if (rc == 0) {
        og_sbuf b = og_gcode_err_at(r->e, ol->line, 1, r_undefined);
        sb_oname(&b, r, ol->name_off, ol->name_len);
        og_sb_puts(&b, " call: no such sub (subroutine files unsupported)");
        return OG_EINVAL;
    }
    /* remembered in the cache, or in its last entry when it is full */
    og_gflow_sub *s = &w->subs[w->n_subs < OG_GFLOW_SUB_CACHE ? w->n_subs++ : w->n_subs - 1];
    s->name_off = def.name_off;
    s->name_len = def.name_len;
    s->body = after(r, &def);
    s->body_line = def.line + 1;
    s->line = def.line;
    *sub = s;
    return OG_OK;
}

/* O.. call [a] [b] ...: arguments, then the new frame. Sets *pos, *line to the sub's body. */
static int do_call(run *r, const oline *ol, size_t next, size_t *pos, int *line)
{
    og_gflow_work *w = r->w;
    size_t i = ol->rest, lt = ol->start;
    int nargs = 0, m;
    const og_gflow_sub *sub;
    og_gflow_frame *f;
    og_sbuf b;

    for (;;) {
        while (i < ol->end && is_blank(r->t[i])) {
            i++;
        }
        if (i >= ol->end) {
            break;
        }
        if (r->t[i] != '[') {
            b = og_gcode_err_at(r->e, ol->line, (int)(i - lt) + 1, r_syntax);
            og_sb_puts(&b, "call arguments are bracketed: O1 call [1] [2]");
            return OG_EINVAL;
        }
        if (nargs >= OG_GFLOW_SUB_PARAMS) {
            b = og_gcode_err_at(r->e, ol->line, (int)(i - lt) + 1, r_args);
            og_sb_puts(&b, "more than 30 call arguments");
            return OG_EINVAL;
        }
        size_t k = i - lt;
        if (og_gexpr_value(r->t + lt, ol->end - lt, &k, r->p, &w->args[nargs], r->e,
                           ol->line) != OG_OK) {
            return OG_EINVAL;
        }
        nargs++;
        i = lt + k;
    }
    m = r->p->n < OG_GFLOW_SUB_PARAMS ? (int)r->p->n : OG_GFLOW_SUB_PARAMS;
    if (nargs > m) {
        b = og_gcode_err_at(r->e, ol->line, 1, r_args);
        og_sb_puts(&b, "argument ");
        og_sb_puti(&b, nargs);
        og_sb_puts(&b, " needs #");
        og_sb_puti(&b, nargs);
        og_sb_puts(&b, ": only #1..#");
        og_sb_puti(&b, m);
        og_sb_puts(&b, " exist");
        return OG_EINVAL;
    }
    if (w->calls >= r->max_calls) {
        b = og_gcode_err_at(r->e, ol->line, 1, r_calls);
        sb_oname(&b, r, ol->name_off, ol->name_len);
        og_sb_puts(&b, " call: more than ");
        og_sb_puti(&b, r->max_calls);
        og_sb_puts(&b, " nested calls");
        return OG_EINVAL;
    }
    if (find_sub(r, ol, &sub) != OG_OK || push(r, ol, F_CALL, &f) != OG_OK) {
        return OG_EINVAL;
    }
    f->pos = next;
    f->pos_line = ol->line + 1;
    f->sub_line = sub->line;
    for (int k = 0; k < m; k++) {
        w->saved[w->calls][k] = r->p->num[k];
        r->p->num[k] = k < nargs ? w->args[k] : OG_R(0);
    }
    w->calls++;
    og_gexpr_scope_enter(r->p);
    *pos = sub->body;
    *line = sub->body_line;
    return OG_OK;
}

/* O.. endsub / return [value]: back to the caller. */
static int do_return(run *r, const oline *ol, size_t *pos, int *line)
{
    og_gflow_work *w = r->w;
    int c = w->n - 1;
    og_real v = 0;
    int has_value = 0;
    og_sbuf b;

    while (c >= 0 && w->stack[c].kind != F_CALL) {
        c--;
    }
    if (c < 0) {
        b = og_gcode_err_at(r->e, ol->line, 1, r_unmatched);
        sb_oname(&b, r, ol->name_off, ol->name_len);
        og_sb_putc(&b, ' ');
        og_sb_puts(&b, kw_names[ol->kw]);
        og_sb_puts(&b, " outside a subroutine");
        return OG_EINVAL;
    }
    og_gflow_frame *f = &w->stack[c];
    if (!same_name(r, f->name_off, f->name_len, ol->name_off, ol->name_len)) {
        b = og_gcode_err_at(r->e, ol->line, 1, r_unmatched);
        sb_oname(&b, r, ol->name_off, ol->name_len);
        og_sb_putc(&b, ' ');
        og_sb_puts(&b, kw_names[ol->kw]);
        og_sb_puts(&b, " in ");
        sb_oname(&b, r, f->name_off, f->name_len);
        og_sb_puts(&b, " sub (line ");
        og_sb_puti(&b, f->sub_line);
        og_sb_putc(&b, ')');
        return OG_EINVAL;
    }
    if (ol->kw == KW_ENDSUB && c != w->n - 1) {
        b = og_gcode_err_at(r->e, ol->line, 1, r_unmatched);
        og_sb_puts(&b, "endsub before the end of ");
        sb_frame(&b, r, &w->stack[w->n - 1]);
        return OG_EINVAL;
    }
    size_t i = ol->rest;
    while (i < ol->end && is_blank(r->t[i])) {
        i++;
    }
    if (i < ol->end) {
        if (keyword_value(r, ol, &v) != OG_OK) {
            return OG_EINVAL;
        }
        has_value = 1;
    }
    /* back to the caller: parameters, scope, program counter */
    w->calls--;
    int m = r->p->n < OG_GFLOW_SUB_PARAMS ? (int)r->p->n : OG_GFLOW_SUB_PARAMS;
    for (int k = 0; k < m; k++) {
        r->p->num[k] = w->saved[w->calls][k];
    }
    og_gexpr_scope_leave(r->p);
    *pos = f->pos;
    *line = f->pos_line;
    w->n = c;
    if ((has_value && og_gexpr_named_set(r->p, "_value", v) != OG_OK) ||
        og_gexpr_named_set(r->p, "_value_returned", has_value ? OG_R(1) : OG_R(0)) != OG_OK) {
        b = og_gcode_err_at(r->e, ol->line, 1, "named parameter table full");
        og_sb_puts(&b, "no room for #<_value>: all 64 named parameters in use");
        return OG_EINVAL;
    }
    return OG_OK;
}

/* Run the O-word line ol; *pos, *line: the next line to run (set to the following line by the
 * caller, changed by a jump). */
static int o_word(run *r, const oline *ol, size_t *pos, int *line)
{
    og_gflow_work *w = r->w;
    size_t next = after(r, ol);
    og_gflow_frame *f;
    oline found;
    og_real v;
    int rc, top = w->n - 1;

    *pos = next;
    *line = ol->line + 1;
    switch (ol->kw) {
    case KW_SUB:
        if (expect_end(r, ol, ol->rest) != OG_OK) {
            return OG_EINVAL;
        }
        rc = find_forward(r, next, ol->line + 1, ol->name_off, ol->name_len,
                          BIT(KW_ENDSUB), &found);
        if (rc <= 0) {
            return rc < 0 ? OG_EINVAL : no_end(r, ol, "endsub");
        }
        *pos = after(r, &found);
        *line = found.line + 1;
        return OG_OK;
    case KW_ENDSUB:
    case KW_RETURN:
        return do_return(r, ol, pos, line);
    case KW_CALL:
        return do_call(r, ol, next, pos, line);
    case KW_IF:
        if (keyword_value(r, ol, &v) != OG_OK) {
            return OG_EINVAL;
        }
        for (const oline *at = ol; v == 0;) {
            rc = find_forward(r, after(r, at), at->line + 1, ol->name_off, ol->name_len,
                              BIT(KW_ELSEIF) | BIT(KW_ELSE) | BIT(KW_ENDIF), &found);
            if (rc <= 0) {
                return rc < 0 ? OG_EINVAL : no_end(r, ol, "endif");
            }
            *pos = after(r, &found);
            *line = found.line + 1;
            if (found.kw == KW_ENDIF) {
                return OG_OK;
            }
            if (found.kw == KW_ELSE) {
                if (expect_end(r, &found, found.rest) != OG_OK) {
                    return OG_EINVAL;
                }
                break;
            }
            if (++w->lines > r->max_lines) {
                return og_gcode_fail(r->e, found.line, 0, r_long);
            }
            if (keyword_value(r, &found, &v) != OG_OK) {
                return OG_EINVAL;
            }
            at = &found;
        }
        return push(r, ol, F_IF, &f);
    case KW_ELSEIF:
    case KW_ELSE:
        /* the end of a branch that ran: on to the endif */
        if (check_top(r, ol, F_IF) != OG_OK ||
            (ol->kw == KW_ELSE && expect_end(r, ol, ol->rest) != OG_OK)) {
            return OG_EINVAL;
        }
        rc = find_forward(r, next, ol->line + 1, ol->name_off, ol->name_len, BIT(KW_ENDIF),
                          &found);
        if (rc <= 0) {
            return rc < 0 ? OG_EINVAL : no_end(r, ol, "endif");
        }
        w->n--;
        *pos = after(r, &found);
        *line = found.line + 1;
        return OG_OK;
    case KW_ENDIF:
        if (check_top(r, ol, F_IF) != OG_OK || expect_end(r, ol, ol->rest) != OG_OK) {
            return OG_EINVAL;
        }
        w->n--;
        return OG_OK;
    case KW_WHILE:
        if (top >= 0 && w->stack[top].kind == F_DO &&
            same_name(r, w->stack[top].name_off, w->stack[top].name_len, ol->name_off,
                      ol->name_len)) {
            /* the end of a do loop */
            if (keyword_value(r, ol, &v) != OG_OK) {
                return OG_EINVAL;
            }
            if (v != 0) {
                *pos = w->stack[top].pos;
                *line = w->stack[top].pos_line;
            } else {
                w->n--;
            }
            return OG_OK;
        }
        if (keyword_value(r, ol, &v) != OG_OK) {
            return OG_EINVAL;
        }
        if (v == 0) {
            rc = find_forward(r, next, ol->line + 1, ol->name_off, ol->name_len,
                              BIT(KW_ENDWHILE), &found);
            if (rc <= 0) {
                return rc < 0 ? OG_EINVAL : no_end(r, ol, "endwhile");
            }
            *pos = after(r, &found);
            *line = found.line + 1;
            return OG_OK;
        }
        if (push(r, ol, F_WHILE, &f) != OG_OK) {
            return OG_EINVAL;
        }
        f->pos = ol->start; /* each iteration runs the while line again */
        f->pos_line = ol->line;
        return OG_OK;
    case KW_ENDWHILE:
        if (check_top(r, ol, F_WHILE) != OG_OK || expect_end(r, ol, ol->rest) != OG_OK) {
            return OG_EINVAL;
        }
        w->n--;
        *pos = w->stack[w->n].pos;
        *line = w->stack[w->n].pos_line;
        return OG_OK;
    case KW_DO:
        if (expect_end(r, ol, ol->rest) != OG_OK || push(r, ol, F_DO, &f) != OG_OK) {
            return OG_EINVAL;
        }
        f->pos = next;
        f->pos_line = ol->line + 1;
        return OG_OK;
    case KW_REPEAT:
        if (keyword_value(r, ol, &v) != OG_OK) {
            return OG_EINVAL;
        }
        if (v > OG_R(1e9)) {
            og_sbuf b = og_gcode_err_at(r->e, ol->line, 1, r_long);
            og_sb_puts(&b, "repeat count beyond 1000000000");
            return OG_EINVAL;
        }
        long count = v >= OG_R(0.5) ? (long)(v + OG_R(0.5)) : 0; /* rounded */
        if (count == 0) {
            rc = find_forward(r, next, ol->line + 1, ol->name_off, ol->name_len,
                              BIT(KW_ENDREPEAT), &found);
            if (rc <= 0) {
                return rc < 0 ? OG_EINVAL : no_end(r, ol, "endrepeat");
            }
            *pos = after(r, &found);
            *line = found.line + 1;
            return OG_OK;
        }
        if (push(r, ol, F_REPEAT, &f) != OG_OK) {
            return OG_EINVAL;
        }
        f->pos = next;
        f->pos_line = ol->line + 1;
        f->count = count;
        return OG_OK;
    case KW_ENDREPEAT:
        if (check_top(r, ol, F_REPEAT) != OG_OK || expect_end(r, ol, ol->rest) != OG_OK) {
            return OG_EINVAL;
        }
        f = &w->stack[top];
        if (--f->count > 0) {
            *pos = f->pos;
            *line = f->pos_line;
        } else {
            w->n--;
        }
        return OG_OK;
    default: { /* KW_BREAK, KW_CONTINUE */
        int i = find_loop(r, ol);
        if (expect_end(r, ol, ol->rest) != OG_OK) {
            return OG_EINVAL;
        }
        if (i < 0) {
            og_sbuf b = og_gcode_err_at(r->e, ol->line, 1, r_unmatched);
            sb_oname(&b, r, ol->name_off, ol->name_len);
            og_sb_putc(&b, ' ');
            og_sb_puts(&b, kw_names[ol->kw]);
            og_sb_puts(&b, " outside a loop of that name");
            return OG_EINVAL;
        }
        f = &w->stack[i];
        w->n = i + 1; /* blocks opened inside the loop are left */
        if (ol->kw == KW_CONTINUE && f->kind == F_WHILE) {
            w->n = i;
            *pos = f->pos;
            *line = f->pos_line;
            return OG_OK;
        }
        rc = find_forward(r, next, ol->line + 1, ol->name_off, ol->name_len,
                          loop_end_kw(f->kind), &found);
        if (rc <= 0) {
            oline open;
            if (rc < 0) {
                return OG_EINVAL;
            }
            open.name_off = f->name_off;
            open.name_len = f->name_len;
            open.line = f->line;
            open.kw = f->kind == F_REPEAT ? KW_REPEAT : KW_DO;
            return no_end(r, &open, f->kind == F_REPEAT ? "endrepeat" : "while");
        }
        if (ol->kw == KW_CONTINUE) {
            *pos = found.start; /* run the endrepeat / the do's while */
            *line = found.line;
        } else {
            w->n = i;
            *pos = after(r, &found);
            *line = found.line + 1;
        }
        return OG_OK;
    }
    }
}

/* The error of a run beyond max_lines: at the innermost loop (or call) when there is one. */
static int too_long(run *r, int line)
{
    og_sbuf b;
    const og_gflow_frame *f = NULL;
    for (int i = r->w->n - 1; i >= 0 && f == NULL; i--) {
        if (r->w->stack[i].kind != F_IF) {
            f = &r->w->stack[i];
        }
    }
    b = og_gcode_err_at(r->e, f != NULL ? f->line : line, 0, r_long);
    og_sb_puts(&b, "more than ");
    og_sb_putu(&b, r->max_lines);
    og_sb_puts(&b, " lines run");
    if (f != NULL) {
        og_sb_puts(&b, ": ");
        sb_frame(&b, r, f);
        og_sb_puts(&b, " never ends");
    }
    return OG_EINVAL;
}

int og_gflow_run(og_gflow_work *work, const char *text, size_t len, og_gcode_params *params,
                 og_gflow_line_fn fn, void *ctx, const og_gflow_limits *limits,
                 og_gcode_error *err)
{
    og_gcode_error scratch;
    og_gcode_error *e = err != NULL ? err : &scratch;
    run r;
    size_t pos = 0;
    int line = 1;

    e->line = 0;
    e->column = 0;
    e->reason = NULL;
    e->detail[0] = '\0';
    if (work == NULL || params == NULL || fn == NULL || (text == NULL && len > 0) ||
        len > OG_GCODE_MAX_TEXT) {
        return og_gcode_fail(e, 0, 0, r_null);
    }
    r.w = work;
    r.t = text;
    r.len = len;
    r.p = params;
    r.e = e;
    r.max_calls = OG_GFLOW_MAX_CALLS;
    r.max_lines = OG_GFLOW_DEFAULT_MAX_LINES;
    if (limits != NULL) {
        if (limits->max_call_depth < 0 || limits->max_call_depth > OG_GFLOW_MAX_CALLS) {
            return og_gcode_fail(e, 0, 0, r_limits);
        }
        if (limits->max_call_depth > 0) {
            r.max_calls = limits->max_call_depth;
        }
        if (limits->max_lines > 0) {
            r.max_lines = limits->max_lines;
        }
    }
    work->n = 0;
    work->calls = 0;
    work->n_subs = 0;
    work->lines = 0;
    while (pos < len) {
        oline ol;
        size_t end, next;
        int rc;
        if (++work->lines > r.max_lines) {
            return too_long(&r, line);
        }
        rc = parse_oline(&r, pos, line, &ol);
        if (rc < 0) {
            return OG_EINVAL;
        }
        if (rc > 0) {
            if (o_word(&r, &ol, &pos, &line) != OG_OK) {
                return OG_EINVAL;
            }
            continue;
        }
        line_bounds(&r, pos, &end, &next);
        rc = fn(ctx, text + pos, end - pos, line, e);
        if (rc == OG_GFLOW_END) {
            return OG_OK;
        }
        if (rc != OG_OK) {
            if (e->reason == NULL) {
                (void)og_gcode_fail(e, line, 0, r_refused);
            }
            return rc < 0 ? rc : OG_EINVAL;
        }
        pos = next;
        line++;
    }
    if (work->n > 0) {
        const og_gflow_frame *f = &work->stack[work->n - 1];
        og_sbuf b = og_gcode_err_at(e, f->kind == F_CALL ? f->sub_line : f->line, 0, r_unclosed);
        if (f->kind == F_CALL) {
            sb_oname(&b, &r, f->name_off, f->name_len);
            og_sb_puts(&b, " sub has no endsub");
        } else {
            sb_frame(&b, &r, f);
            og_sb_puts(&b, " is not closed");
        }
        return OG_EINVAL;
    }
    return OG_OK;
}
