/* gcode_expr.c - RS274/NGC values, parameters and expressions (see gcode_expr.h and
 * docs/gcode-expressions.md).
 *
 * A recursive-descent reader: a value is a number, #..., [...], a function or a signed value;
 * inside brackets the binary operators are reduced with a stack of at most one pending operator
 * per precedence level (5), so a bracket level costs a fixed, small frame. The recursion depth
 * is bounded by OG_GEXPR_MAX_DEPTH.
 */
#include "gcode_expr.h"

#include "og_text.h"

#include <string.h>

/* Kept out of read_value, which is on the stack once per nesting level. */
#if defined(__GNUC__)
#define NOINLINE __attribute__((noinline))
#else
#define NOINLINE
#endif

/* The math functions og_real.h does not name, in the core's precision. */
#ifdef OG_REAL_FLOAT
#define m_acos acosf
#define m_asin asinf
#define m_tan tanf
#define m_exp expf
#define m_log logf
#define m_floor floorf
#define m_ceil ceilf
#define m_round roundf
#define m_pow powf
#define m_fmod fmodf
#else
#define m_acos acos
#define m_asin asin
#define m_tan tan
#define m_exp exp
#define m_log log
#define m_floor floor
#define m_ceil ceil
#define m_round round
#define m_pow pow
#define m_fmod fmod
#endif

/* The lexer's number syntax (gcode.c). */
#define MAX_INT_DIGITS 9
#define MAX_SIG_DIGITS 18
#define MAX_FRAC_DIGITS 18
/* A parameter number within this of an integer is that integer (LinuxCNC). */
#define INDEX_TOL OG_R(1e-4)
/* Function and operator names shown in messages: at most this many characters. */
#define SHOW_NAME 16

static const char *const r_malformed = "malformed number";
static const char *const r_range = "value out of range";
static const char *const r_exponent = "exponent in a number";
static const char *const r_space = "spaces inside numbers are not allowed";
static const char *const r_value = "value expected";
static const char *const r_unclosed = "unclosed bracket";
static const char *const r_operator = "unknown operator";
static const char *const r_function = "unknown function";
static const char *const r_bracket = "'[' expected";
static const char *const r_div0 = "division by zero";
static const char *const r_domain = "argument outside the function's domain";
static const char *const r_finite = "value not finite";
static const char *const r_deep = "expression nested too deep";
static const char *const r_index = "parameter number out of range";
static const char *const r_integer = "parameter number not an integer";
static const char *const r_undefined = "named parameter not defined";
static const char *const r_name = "bad parameter name";
static const char *const r_assign = "malformed parameter assignment";
static const char *const r_pending = "too many parameter assignments on one line";
static const char *const r_full = "named parameter table full";
static const char *const r_null = "missing argument";

static const og_real pow10_table[MAX_FRAC_DIGITS + 1] = {
    OG_R(1e0),  OG_R(1e1),  OG_R(1e2),  OG_R(1e3),  OG_R(1e4),  OG_R(1e5),  OG_R(1e6),
    OG_R(1e7),  OG_R(1e8),  OG_R(1e9),  OG_R(1e10), OG_R(1e11), OG_R(1e12), OG_R(1e13),
    OG_R(1e14), OG_R(1e15), OG_R(1e16), OG_R(1e17), OG_R(1e18),
};

/* ----- characters ----- */

static int is_digit(char c)
{
    return c >= '0' && c <= '9';
}

static int is_alpha(char c)
{
    return (c >= 'A' && c <= 'Z') || (c >= 'a' && c <= 'z');
}

static int is_blank(char c)
{
    return c == ' ' || c == '\t' || c == '\r' || c == '\n' || c == '\f' || c == '\v';
}

static char to_upper(char c)
{
    return (c >= 'a' && c <= 'z') ? (char)(c - 'a' + 'A') : c;
}

static char to_lower(char c)
{
    return (c >= 'A' && c <= 'Z') ? (char)(c - 'A' + 'a') : c;
}

/* ----- errors ----- */

static void clear_err(og_gcode_error *e)
{
    e->line = 0;
    e->column = 0;
    e->reason = NULL;
    e->detail[0] = '\0';
}

/* ----- the reader ----- */

typedef struct reader {
    const char *t;
    size_t len;
    size_t i;
    const og_gcode_params *p;
    og_gcode_error *e;
    int line;
    int depth;
} reader;

static int col_of(const reader *r, size_t i)
{
    (void)r;
    return (int)i + 1;
}

static char peek(const reader *r, size_t i)
{
    return i < r->len ? r->t[i] : '\0';
}

/* Skip whitespace; returns how many characters were skipped. */
static size_t skip_ws(reader *r)
{
    size_t i0 = r->i;
    while (r->i < r->len && is_blank(r->t[r->i])) {
        r->i++;
    }
    return r->i - i0;
}

/* Append t[a..b) to b, at most SHOW_NAME characters ("..." when cut). */
static void sb_text(og_sbuf *b, const char *t, size_t a, size_t end)
{
    size_t n = end - a;
    og_sb_putn(b, t + a, n < SHOW_NAME ? n : SHOW_NAME);
    if (n > SHOW_NAME) {
        og_sb_puts(b, "...");
    }
}

static int not_finite(reader *r, size_t at, const char *what)
{
    og_sbuf b = og_gcode_err_at(r->e, r->line, col_of(r, at), r_finite);
    og_sb_puts(&b, "value not finite: ");
    og_sb_puts(&b, what);
    return OG_EINVAL;
}

static int read_value(reader *r, og_real *v, int top);

/* ----- numbers ----- */

static int number_at(const char *t, size_t len, size_t *k, og_gexpr_num *num, og_gcode_error *e,
                     int line)
{
    size_t i = *k, start = *k;
    int any = 0, int_digits = 0, sig = 0, too_big = 0;
    og_sbuf b;

    num->mant = 0;
    num->frac = 0;
    num->neg = 0;
    num->value = 0;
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
    if (any && i < len && (t[i] == 'e' || t[i] == 'E')) {
        size_t j = i + 1;
        if (j < len && (t[j] == '+' || t[j] == '-')) {
            j++;
        }
        if (j < len && is_digit(t[j])) {
            while (j < len && is_digit(t[j])) {
                j++;
            }
            b = og_gcode_err_at(e, line, (int)i + 1, r_exponent);
            og_sb_puts(&b, "exponents (");
            sb_text(&b, t, start, j);
            og_sb_puts(&b, ") are not G-code");
            return OG_EINVAL;
        }
    }
    if (!any || (i < len && t[i] == '.')) {
        while (i < len && (is_digit(t[i]) || t[i] == '.')) {
            i++;
        }
        b = og_gcode_err_at(e, line, (int)start + 1, r_malformed);
        og_sb_puts(&b, "malformed number ");
        sb_text(&b, t, start, i);
        return OG_EINVAL;
    }
    if (too_big) {
        b = og_gcode_err_at(e, line, (int)start + 1, r_range);
        og_sb_puts(&b, "value out of range: ");
        sb_text(&b, t, start, i);
        og_sb_puts(&b, " (at most 9 integer digits)");
        return OG_EINVAL;
    }
    num->value = (og_real)num->mant / pow10_table[num->frac];
    if (num->neg && num->mant != 0) {
        num->value = -num->value;
    }
    *k = i;
    return OG_OK;
}

int og_gexpr_number(const char *text, size_t len, size_t *k, og_gexpr_num *num,
                    og_gcode_error *err, int line)
{
    og_gcode_error scratch;
    og_gcode_error *e = err != NULL ? err : &scratch;
    if (k == NULL || num == NULL || (text == NULL && len > 0)) {
        return og_gcode_fail(e, line, 0, r_null);
    }
    clear_err(e);
    return number_at(text, len, k, num, e, line);
}

/* ----- named parameters ----- */

/* Normalise a name: lower case, blanks removed. Returns its length, -1 when longer than
 * OG_GEXPR_NAME_LEN. */
static int normalise(const char *s, size_t n, char out[OG_GEXPR_NAME_LEN + 1])
{
    int m = 0;
    for (size_t i = 0; i < n; i++) {
        if (is_blank(s[i])) {
            continue;
        }
        if (m >= OG_GEXPR_NAME_LEN) {
            return -1;
        }
        out[m++] = to_lower(s[i]);
    }
    out[m] = '\0';
    return m;
}

static int scope_of(const og_gcode_params *p, const char *name)
{
    return name[0] == '_' ? OG_GEXPR_GLOBAL : p->level;
}

/* Index of the normalised name in its scope, -1 when absent. */
static int find_named(const og_gcode_params *p, const char *name, int level)
{
    for (int i = 0; i < p->n_named; i++) {
        if (p->named[i].level == level && strcmp(p->named[i].name, name) == 0) {
            return i;
        }
    }
    return -1;
}

static int set_named(og_gcode_params *p, const char *name, int level, og_real v)
{
    int i = find_named(p, name, level);
    if (i < 0) {
        if (p->n_named >= OG_GEXPR_MAX_NAMES) {
            return OG_EINVAL;
        }
        i = p->n_named++;
        strcpy(p->named[i].name, name);
        p->named[i].level = level;
    }
    p->named[i].value = v;
    return OG_OK;
}

int og_gexpr_params_init(og_gcode_params *p, og_real *storage, size_t n)
{
    if (p == NULL || (storage == NULL && n > 0)) {
        return OG_EINVAL;
    }
    if (n > OG_GEXPR_MAX_NUMBERED) {
        n = OG_GEXPR_MAX_NUMBERED;
    }
    memset(p, 0, sizeof *p);
    p->num = storage;
    p->n = n;
    for (size_t i = 0; i < n; i++) {
        storage[i] = 0;
    }
    return OG_OK;
}

int og_gexpr_param_get(const og_gcode_params *p, long k, og_real *v)
{
    if (p == NULL || v == NULL || k < 1 || (size_t)k > p->n) {
        return OG_EINVAL;
    }
    *v = p->num[k - 1];
    return OG_OK;
}

int og_gexpr_param_set(og_gcode_params *p, long k, og_real v)
{
    if (p == NULL || k < 1 || (size_t)k > p->n || !isfinite(v)) {
        return OG_EINVAL;
    }
    p->num[k - 1] = v;
    return OG_OK;
}

int og_gexpr_named_get(const og_gcode_params *p, const char *name, og_real *v)
{
    char nm[OG_GEXPR_NAME_LEN + 1];
    int i;
    if (p == NULL || name == NULL || v == NULL || normalise(name, strlen(name), nm) <= 0) {
        return OG_EINVAL;
    }
    i = find_named(p, nm, scope_of(p, nm));
    if (i < 0) {
        return OG_EINVAL;
    }
    *v = p->named[i].value;
    return OG_OK;
}

int og_gexpr_named_set(og_gcode_params *p, const char *name, og_real v)
{
    char nm[OG_GEXPR_NAME_LEN + 1];
    if (p == NULL || name == NULL || !isfinite(v) || normalise(name, strlen(name), nm) <= 0) {
        return OG_EINVAL;
    }
    return set_named(p, nm, scope_of(p, nm), v);
}

void og_gexpr_scope_enter(og_gcode_params *p)
{
    if (p != NULL) {
        p->level++;
    }
}

void og_gexpr_scope_leave(og_gcode_params *p)
{
    if (p == NULL || p->level <= 0) {
        return;
    }
    for (int i = 0; i < p->n_named;) {
        if (p->named[i].level == p->level) {
            p->named[i] = p->named[--p->n_named];
        } else {
            i++;
        }
    }
    p->level--;
}

/* Read "<name>" at r->i ('<' there) into out (normalised). at: column of the '#'. */
static int read_name(reader *r, size_t at, char out[OG_GEXPR_NAME_LEN + 1])
{
    size_t a = r->i + 1, j = a;
    og_sbuf b;
    int n;
    while (j < r->len && r->t[j] != '>') {
        j++;
    }
    if (j >= r->len) {
        b = og_gcode_err_at(r->e, r->line, col_of(r, at), r_name);
        og_sb_puts(&b, "'>' missing after #<");
        sb_text(&b, r->t, a, j);
        return OG_EINVAL;
    }
    n = normalise(r->t + a, j - a, out);
    if (n == 0) {
        b = og_gcode_err_at(r->e, r->line, col_of(r, at), r_name);
        og_sb_puts(&b, "#<> has no name");
        return OG_EINVAL;
    }
    if (n < 0) {
        b = og_gcode_err_at(r->e, r->line, col_of(r, at), r_name);
        og_sb_puts(&b, "#<");
        sb_text(&b, r->t, a, j);
        og_sb_puts(&b, "> is longer than 31 characters");
        return OG_EINVAL;
    }
    r->i = j + 1;
    return OG_OK;
}

/* The value v read as a parameter number: 1..n. at: column of the '#'. */
static int param_index(reader *r, size_t at, og_real v, size_t *index)
{
    og_sbuf b;
    og_real f;
    if (!(v > OG_R(-1e9) && v < OG_R(1e9))) {
        b = og_gcode_err_at(r->e, r->line, col_of(r, at), r_index);
        og_sb_puts(&b, "#");
        og_sb_putr(&b, v);
        og_sb_puts(&b, ": parameter number out of range");
        return OG_EINVAL;
    }
    f = m_floor(v);
    if (v - f > OG_R(1) - INDEX_TOL) {
        f += OG_R(1);
    } else if (v - f > INDEX_TOL) {
        b = og_gcode_err_at(r->e, r->line, col_of(r, at), r_integer);
        og_sb_puts(&b, "#");
        og_sb_putr(&b, v);
        og_sb_puts(&b, ": a parameter number is an integer");
        return OG_EINVAL;
    }
    if (f < OG_R(1) || (size_t)f > (r->p != NULL ? r->p->n : 0)) {
        b = og_gcode_err_at(r->e, r->line, col_of(r, at), r_index);
        og_sb_putc(&b, '#');
        og_sb_puti(&b, (int64_t)f);
        if (r->p == NULL || r->p->n == 0) {
            og_sb_puts(&b, ": there are no numbered parameters");
        } else {
            og_sb_puts(&b, ": only #1..#");
            og_sb_putu(&b, r->p->n);
            og_sb_puts(&b, " exist");
        }
        return OG_EINVAL;
    }
    *index = (size_t)f;
    return OG_OK;
}

/* #k or #<name> at r->i ('#' there). */
NOINLINE static int read_param(reader *r, og_real *v)
{
    size_t at = r->i;
    r->i++;
    (void)skip_ws(r);
    if (peek(r, r->i) == '<') {
        char nm[OG_GEXPR_NAME_LEN + 1];
        int i;
        if (read_name(r, at, nm) != OG_OK) {
            return OG_EINVAL;
        }
        i = r->p != NULL ? find_named(r->p, nm, scope_of(r->p, nm)) : -1;
        if (i < 0) {
            og_sbuf b = og_gcode_err_at(r->e, r->line, col_of(r, at), r_undefined);
            og_sb_puts(&b, "#<");
            og_sb_puts(&b, nm);
            og_sb_puts(&b, "> is not defined");
            return OG_EINVAL;
        }
        *v = r->p->named[i].value;
        return OG_OK;
    }
    og_real k;
    size_t index;
    if (read_value(r, &k, 0) != OG_OK || param_index(r, at, k, &index) != OG_OK) {
        return OG_EINVAL;
    }
    *v = r->p->num[index - 1];
    return OG_OK;
}

/* ----- operators ----- */

enum op {
    OP_POW, /* precedence 5 */
    OP_MUL, OP_DIV, OP_MOD, /* 4 */
    OP_ADD, OP_SUB, /* 3 */
    OP_EQ, OP_NE, OP_GT, OP_GE, OP_LT, OP_LE, /* 2 */
    OP_AND, OP_OR, OP_XOR, /* 1 */
};

static int precedence(int op)
{
    static const unsigned char prec[] = {5, 4, 4, 4, 3, 3, 2, 2, 2, 2, 2, 2, 1, 1, 1};
    return prec[op];
}

static const char *const op_names[] = {"**", "*",  "/",  "MOD", "+",   "-",  "EQ", "NE",
                                       "GT", "GE", "LT", "LE",  "AND", "OR", "XOR"};

/* The named operator t[a..a+n) (case-insensitive), -1 when none. */
static int named_op(const char *t, size_t a, size_t n)
{
    for (int op = OP_MOD; op <= OP_XOR; op++) {
        const char *s = op_names[op];
        size_t m = strlen(s);
        if (s[0] < 'A' || m != n) {
            continue;
        }
        size_t j = 0;
        while (j < m && to_upper(t[a + j]) == s[j]) {
            j++;
        }
        if (j == m) {
            return op;
        }
    }
    return -1;
}

enum fn {
    FN_ABS, FN_ACOS, FN_ASIN, FN_ATAN, FN_COS, FN_EXISTS, FN_EXP, FN_FIX, FN_FUP, FN_LN,
    FN_ROUND, FN_SIN, FN_SQRT, FN_TAN, FN_COUNT
};

static const char *const fn_names[FN_COUNT] = {"ABS", "ACOS", "ASIN", "ATAN", "COS",
                                               "EXISTS", "EXP", "FIX", "FUP", "LN",
                                               "ROUND", "SIN", "SQRT", "TAN"};

static int function_of(const char *t, size_t a, size_t n)
{
    for (int f = 0; f < FN_COUNT; f++) {
        const char *s = fn_names[f];
        size_t m = strlen(s), j = 0;
        if (m != n) {
            continue;
        }
        while (j < m && to_upper(t[a + j]) == s[j]) {
            j++;
        }
        if (j == m) {
            return f;
        }
    }
    return -1;
}

/* Read a binary operator at r->i (whitespace skipped before). Letters form one name; a name
 * that is an operator followed by a function name ("ANDSIN[" with LinuxCNC's optional spaces)
 * is split after the operator. */
static int read_op(reader *r, int *op)
{
    size_t a = r->i;
    char c = peek(r, a);
    og_sbuf b;
    switch (c) {
    case '+':
        *op = OP_ADD;
        r->i++;
        return OG_OK;
    case '-':
        *op = OP_SUB;
        r->i++;
        return OG_OK;
    case '/':
        *op = OP_DIV;
        r->i++;
        return OG_OK;
    case '*':
        if (peek(r, a + 1) == '*') {
            *op = OP_POW;
            r->i += 2;
        } else {
            *op = OP_MUL;
            r->i++;
        }
        return OG_OK;
    default:
        break;
    }
    if (is_alpha(c)) {
        size_t j = a;
        while (j < r->len && is_alpha(r->t[j])) {
            j++;
        }
        int o = named_op(r->t, a, j - a);
        if (o >= 0) {
            *op = o;
            r->i = j;
            return OG_OK;
        }
        for (size_t m = 2; m <= 3 && a + m < j; m++) {
            o = named_op(r->t, a, m);
            if (o >= 0 && function_of(r->t, a + m, j - a - m) >= 0) {
                *op = o;
                r->i = a + m;
                return OG_OK;
            }
        }
        b = og_gcode_err_at(r->e, r->line, col_of(r, a), r_operator);
        og_sb_puts(&b, "unknown operator '");
        sb_text(&b, r->t, a, j);
        og_sb_putc(&b, '\'');
        return OG_EINVAL;
    }
    b = og_gcode_err_at(r->e, r->line, col_of(r, a), r_operator);
    og_sb_puts(&b, "unknown operator '");
    og_sb_putc(&b, c);
    og_sb_puts(&b, "': an operator or ']' expected");
    return OG_EINVAL;
}

/* l = l op rv, with the checks of each operator; at: the operator's index. */
NOINLINE static int apply_op(reader *r, og_real *l, int op, og_real rv, size_t at)
{
    og_real x = *l;
    og_sbuf b;
    switch (op) {
    case OP_POW:
        if (x < 0 && m_floor(rv) != rv) {
            b = og_gcode_err_at(r->e, r->line, col_of(r, at), r_domain);
            og_sb_puts(&b, "negative value ");
            og_sb_putr(&b, x);
            og_sb_puts(&b, " ** non-integer ");
            og_sb_putr(&b, rv);
            return OG_EINVAL;
        }
        if (x == 0 && rv < 0) {
            b = og_gcode_err_at(r->e, r->line, col_of(r, at), r_div0);
            og_sb_puts(&b, "division by zero: 0 ** ");
            og_sb_putr(&b, rv);
            return OG_EINVAL;
        }
        x = m_pow(x, rv);
        break;
    case OP_MUL:
        x = x * rv;
        break;
    case OP_DIV:
    case OP_MOD:
        if (rv == 0) {
            b = og_gcode_err_at(r->e, r->line, col_of(r, at), r_div0);
            og_sb_puts(&b, op == OP_DIV ? "division by zero" : "division by zero (MOD 0)");
            return OG_EINVAL;
        }
        if (op == OP_DIV) {
            x = x / rv;
        } else {
            x = m_fmod(x, rv); /* LinuxCNC: the result is made >= 0 */
            if (x < 0) {
                x += og_fabs(rv);
            }
        }
        break;
    case OP_ADD:
        x = x + rv;
        break;
    case OP_SUB:
        x = x - rv;
        break;
    case OP_EQ:
        x = og_fabs(x - rv) < OG_GEXPR_EQ_TOL ? OG_R(1) : OG_R(0);
        break;
    case OP_NE:
        x = og_fabs(x - rv) >= OG_GEXPR_EQ_TOL ? OG_R(1) : OG_R(0);
        break;
    case OP_GT:
        x = x > rv ? OG_R(1) : OG_R(0);
        break;
    case OP_GE:
        x = (og_fabs(x - rv) < OG_GEXPR_EQ_TOL || x >= rv) ? OG_R(1) : OG_R(0);
        break;
    case OP_LT:
        x = x < rv ? OG_R(1) : OG_R(0);
        break;
    case OP_LE:
        x = (og_fabs(x - rv) < OG_GEXPR_EQ_TOL || x <= rv) ? OG_R(1) : OG_R(0);
        break;
    case OP_AND:
        x = (x != 0 && rv != 0) ? OG_R(1) : OG_R(0);
        break;
    case OP_OR:
        x = (x != 0 || rv != 0) ? OG_R(1) : OG_R(0);
        break;
    default: /* OP_XOR */
        x = ((x != 0) != (rv != 0)) ? OG_R(1) : OG_R(0);
        break;
    }
    if (!isfinite(x)) {
        b = og_gcode_err_at(r->e, r->line, col_of(r, at), r_finite);
        og_sb_puts(&b, "value not finite: result of '");
        og_sb_puts(&b, op_names[op]);
        og_sb_putc(&b, '\'');
        return OG_EINVAL;
    }
    *l = x;
    return OG_OK;
}

/* [ expr ] at r->i ('[' there). */
static int read_bracket(reader *r, og_real *v)
{
    size_t open = r->i;
    og_real vals[6];
    int ops[5];
    size_t cols[5];
    int n = 0;

    r->i++;
    if (read_value(r, &vals[0], 0) != OG_OK) {
        return OG_EINVAL;
    }
    for (;;) {
        size_t spaced = skip_ws(r);
        char c = peek(r, r->i);
        int op;
        if (r->i >= r->len) {
            return og_gcode_fail(r->e, r->line, col_of(r, open), r_unclosed);
        }
        if (c == ']') {
            r->i++;
            while (n > 0) {
                n--;
                if (apply_op(r, &vals[n], ops[n], vals[n + 1], cols[n]) != OG_OK) {
                    return OG_EINVAL;
                }
            }
            *v = vals[0];
            return OG_OK;
        }
        if (spaced > 0 && (is_digit(c) || c == '.')) {
            return og_gcode_fail(r->e, r->line, col_of(r, r->i), r_space);
        }
        size_t at = r->i;
        if (read_op(r, &op) != OG_OK) {
            return OG_EINVAL;
        }
        while (n > 0 && precedence(ops[n - 1]) >= precedence(op)) {
            n--;
            if (apply_op(r, &vals[n], ops[n], vals[n + 1], cols[n]) != OG_OK) {
                return OG_EINVAL;
            }
        }
        ops[n] = op;
        cols[n] = at;
        n++;
        if (read_value(r, &vals[n], 0) != OG_OK) {
            return OG_EINVAL;
        }
    }
}

/* ----- functions ----- */

static int domain_error(reader *r, size_t at, const char *fn, og_real x, const char *why)
{
    og_sbuf b = og_gcode_err_at(r->e, r->line, col_of(r, at), r_domain);
    og_sb_puts(&b, fn);
    og_sb_puts(&b, " of ");
    og_sb_putr(&b, x);
    og_sb_puts(&b, why);
    return OG_EINVAL;
}

/* '[' at r->i after whitespace, else an error naming what needs it. */
static int expect_bracket(reader *r, const char *what)
{
    (void)skip_ws(r);
    if (peek(r, r->i) != '[') {
        og_sbuf b = og_gcode_err_at(r->e, r->line, col_of(r, r->i), r_bracket);
        og_sb_puts(&b, "'[' expected after ");
        og_sb_puts(&b, what);
        return OG_EINVAL;
    }
    return OG_OK;
}

/* EXISTS[#<name>] or EXISTS[#k] ('[' at r->i). */
NOINLINE static int read_exists(reader *r, og_real *v)
{
    size_t at;
    r->i++;
    (void)skip_ws(r);
    at = r->i;
    if (peek(r, at) != '#') {
        og_sbuf b = og_gcode_err_at(r->e, r->line, col_of(r, at), r_value);
        og_sb_puts(&b, "EXISTS needs a parameter: EXISTS[#<name>]");
        return OG_EINVAL;
    }
    r->i++;
    (void)skip_ws(r);
    if (peek(r, r->i) == '<') {
        char nm[OG_GEXPR_NAME_LEN + 1];
        if (read_name(r, at, nm) != OG_OK) {
            return OG_EINVAL;
        }
        *v = (r->p != NULL && find_named(r->p, nm, scope_of(r->p, nm)) >= 0) ? OG_R(1) : OG_R(0);
    } else {
        og_real k;
        if (read_value(r, &k, 0) != OG_OK) {
            return OG_EINVAL;
        }
        *v = (k >= OG_R(1) && r->p != NULL && k <= (og_real)r->p->n && m_floor(k) == k) ? OG_R(1)
                                                                                       : OG_R(0);
    }
    (void)skip_ws(r);
    if (peek(r, r->i) != ']') {
        og_sbuf b = og_gcode_err_at(r->e, r->line, col_of(r, r->i), r_unclosed);
        og_sb_puts(&b, "']' expected after EXISTS[#...");
        return OG_EINVAL;
    }
    r->i++;
    return OG_OK;
}

/* The function name at r->i and its '['; *f its code. */
NOINLINE static int function_name(reader *r, int *f)
{
    size_t a = r->i, j = a;
    while (j < r->len && is_alpha(r->t[j])) {
        j++;
    }
    *f = function_of(r->t, a, j - a);
    if (*f < 0) {
        og_sbuf b = og_gcode_err_at(r->e, r->line, col_of(r, a), r_function);
        og_sb_puts(&b, "unknown function '");
        sb_text(&b, r->t, a, j);
        og_sb_putc(&b, '\'');
        return OG_EINVAL;
    }
    r->i = j;
    return expect_bracket(r, fn_names[*f]);
}

/* *v = f(x), x the bracket just read (ATAN: y, its [x] read here); a: the name's index. */
NOINLINE static int function_apply(reader *r, int f, size_t a, og_real x, og_real *v)
{
    const og_real deg = OG_PI / OG_R(180);
    switch (f) {
    case FN_ABS:
        x = og_fabs(x);
        break;
    case FN_ACOS:
    case FN_ASIN:
        if (x < OG_R(-1) || x > OG_R(1)) {
            return domain_error(r, a, fn_names[f], x, ": outside [-1, 1]");
        }
        x = (f == FN_ACOS ? m_acos(x) : m_asin(x)) / deg;
        break;
    case FN_ATAN: {
        og_real xx;
        (void)skip_ws(r);
        if (peek(r, r->i) != '/') {
            og_sbuf b = og_gcode_err_at(r->e, r->line, col_of(r, r->i), r_bracket);
            og_sb_puts(&b, "ATAN needs two arguments: ATAN[y]/[x]");
            return OG_EINVAL;
        }
        r->i++;
        if (expect_bracket(r, "ATAN[y]/") != OG_OK || read_bracket(r, &xx) != OG_OK) {
            return OG_EINVAL;
        }
        x = og_atan2(x, xx) / deg;
        break;
    }
    case FN_COS:
        x = og_cos(x * deg);
        break;
    case FN_EXP:
        x = m_exp(x);
        break;
    case FN_FIX:
        x = m_floor(x);
        break;
    case FN_FUP:
        x = m_ceil(x);
        break;
    case FN_LN:
        if (!(x > 0)) {
            return domain_error(r, a, "LN", x, ": not > 0");
        }
        x = m_log(x);
        break;
    case FN_ROUND:
        x = m_round(x); /* half away from zero, as LinuxCNC */
        break;
    case FN_SIN:
        x = og_sin(x * deg);
        break;
    case FN_SQRT:
        if (x < 0) {
            return domain_error(r, a, "SQRT", x, ": negative");
        }
        x = og_sqrt(x);
        break;
    default: /* FN_TAN */
        x = m_tan(x * deg);
        break;
    }
    if (!isfinite(x)) {
        return not_finite(r, a, fn_names[f]);
    }
    *v = x;
    return OG_OK;
}

/* ----- values ----- */

/* A plain number at r->i; at the top level (a word's value) a '+' or '-' right after it makes
 * it malformed, as in the lexer (X1-2). */
NOINLINE static int read_plain(reader *r, og_real *v, int top)
{
    og_gexpr_num num;
    size_t start = r->i;
    if (number_at(r->t, r->len, &r->i, &num, r->e, r->line) != OG_OK) {
        return OG_EINVAL;
    }
    if (top && r->i < r->len && (r->t[r->i] == '+' || r->t[r->i] == '-')) {
        size_t j = r->i;
        while (j < r->len &&
               (is_digit(r->t[j]) || r->t[j] == '.' || r->t[j] == '+' || r->t[j] == '-')) {
            j++;
        }
        og_sbuf b = og_gcode_err_at(r->e, r->line, col_of(r, start), r_malformed);
        og_sb_puts(&b, "malformed number ");
        sb_text(&b, r->t, start, j);
        return OG_EINVAL;
    }
    *v = num.value;
    return OG_OK;
}

NOINLINE static int value_error(reader *r, int deep)
{
    og_sbuf b;
    if (deep) {
        b = og_gcode_err_at(r->e, r->line, col_of(r, r->i), r_deep);
        og_sb_puts(&b, "expression nested deeper than 32 levels");
    } else if (r->i >= r->len) {
        b = og_gcode_err_at(r->e, r->line, col_of(r, r->i), r_value);
        og_sb_puts(&b, "value expected at the end of the line");
    } else {
        b = og_gcode_err_at(r->e, r->line, col_of(r, r->i), r_value);
        og_sb_puts(&b, "value expected, found '");
        og_sb_putc(&b, r->t[r->i]);
        og_sb_putc(&b, '\'');
    }
    return OG_EINVAL;
}

static int read_value(reader *r, og_real *v, int top)
{
    int rc;
    char c, c1;
    if (++r->depth > OG_GEXPR_MAX_DEPTH) {
        return value_error(r, 1);
    }
    (void)skip_ws(r);
    c = peek(r, r->i);
    c1 = peek(r, r->i + 1);
    if (r->i >= r->len) {
        return value_error(r, 0);
    }
    if (c == '[') {
        rc = read_bracket(r, v);
    } else if (c == '#') {
        rc = read_param(r, v);
    } else if ((c == '+' || c == '-') && !is_digit(c1) && c1 != '.') {
        r->i++;
        rc = read_value(r, v, 0);
        if (rc == OG_OK && c == '-') {
            *v = -*v;
        }
    } else if (is_digit(c) || c == '.' || c == '+' || c == '-') {
        rc = read_plain(r, v, top);
    } else if (is_alpha(c)) {
        size_t a = r->i;
        int f;
        rc = function_name(r, &f);
        if (rc == OG_OK && f == FN_EXISTS) {
            rc = read_exists(r, v);
        } else if (rc == OG_OK) {
            rc = read_bracket(r, v);
            if (rc == OG_OK) {
                rc = function_apply(r, f, a, *v, v);
            }
        }
    } else {
        return value_error(r, 0);
    }
    r->depth--;
    return rc;
}

int og_gexpr_value(const char *text, size_t len, size_t *k, const og_gcode_params *params,
                   og_real *value, og_gcode_error *err, int line)
{
    og_gcode_error scratch;
    og_gcode_error *e = err != NULL ? err : &scratch;
    reader r;
    og_real v;
    if (k == NULL || value == NULL || (text == NULL && len > 0)) {
        return og_gcode_fail(e, line, 0, r_null);
    }
    clear_err(e);
    r.t = text;
    r.len = len;
    r.i = *k;
    r.p = params;
    r.e = e;
    r.line = line;
    r.depth = 0;
    if (read_value(&r, &v, 1) != OG_OK) {
        return OG_EINVAL;
    }
    *value = v == 0 ? OG_R(0) : v; /* no -0 */
    *k = r.i;
    return OG_OK;
}

/* ----- assignments ----- */

/* How many names the staged assignments (and extra, when not NULL) would add to the table. */
static int count_fresh(const og_gcode_params *p, const og_gexpr_pending *pending,
                       const og_gexpr_assign *extra)
{
    int fresh = 0;
    int n = pending->n + (extra != NULL);
    for (int i = 0; i < n; i++) {
        const og_gexpr_assign *q = i < pending->n ? &pending->a[i] : extra;
        int seen = 0;
        if (!q->named || find_named(p, q->name, q->level) >= 0) {
            continue;
        }
        for (int j = 0; j < i && !seen; j++) {
            seen = pending->a[j].named && pending->a[j].level == q->level &&
                   strcmp(pending->a[j].name, q->name) == 0;
        }
        fresh += !seen;
    }
    return fresh;
}

int og_gexpr_assignment(const char *text, size_t len, size_t *k, const og_gcode_params *params,
                        og_gexpr_pending *pending, og_gcode_error *err, int line)
{
    og_gcode_error scratch;
    og_gcode_error *e = err != NULL ? err : &scratch;
    og_gexpr_assign a;
    reader r;
    size_t at;
    og_sbuf b;

    if (k == NULL || pending == NULL || params == NULL || (text == NULL && len > 0)) {
        return og_gcode_fail(e, line, 0, r_null);
    }
    clear_err(e);
    memset(&a, 0, sizeof a);
    r.t = text;
    r.len = len;
    r.i = *k;
    r.p = params;
    r.e = e;
    r.line = line;
    r.depth = 0;
    at = r.i;
    if (peek(&r, at) != '#' || at >= len) {
        b = og_gcode_err_at(e, line, col_of(&r, at), r_assign);
        og_sb_puts(&b, "'#' expected: #1 = value or #<name> = value");
        return OG_EINVAL;
    }
    r.i++;
    (void)skip_ws(&r);
    if (peek(&r, r.i) == '<') {
        if (read_name(&r, at, a.name) != OG_OK) {
            return OG_EINVAL;
        }
        a.named = 1;
        a.level = scope_of(params, a.name);
    } else {
        og_real idx;
        if (read_value(&r, &idx, 0) != OG_OK || param_index(&r, at, idx, &a.index) != OG_OK) {
            return OG_EINVAL;
        }
    }
    (void)skip_ws(&r);
    if (peek(&r, r.i) != '=' || r.i >= len) {
        b = og_gcode_err_at(e, line, col_of(&r, r.i), r_assign);
        og_sb_puts(&b, "'=' expected after the parameter");
        return OG_EINVAL;
    }
    r.i++;
    r.depth = 0;
    if (read_value(&r, &a.value, 1) != OG_OK) {
        return OG_EINVAL;
    }
    if (a.value == 0) {
        a.value = 0;
    }
    if (pending->n < 0 || pending->n >= OG_GEXPR_MAX_PENDING) {
        b = og_gcode_err_at(e, line, col_of(&r, at), r_pending);
        og_sb_puts(&b, "more than 16 parameter assignments on one line");
        return OG_EINVAL;
    }
    if (a.named && params->n_named + count_fresh(params, pending, &a) > OG_GEXPR_MAX_NAMES) {
        b = og_gcode_err_at(e, line, col_of(&r, at), r_full);
        og_sb_puts(&b, "#<");
        og_sb_puts(&b, a.name);
        og_sb_puts(&b, ">: all 64 named parameters are in use");
        return OG_EINVAL;
    }
    pending->a[pending->n++] = a;
    *k = r.i;
    return OG_OK;
}

int og_gexpr_pending_apply(og_gcode_params *params, og_gexpr_pending *pending,
                           og_gcode_error *err)
{
    og_gcode_error scratch;
    og_gcode_error *e = err != NULL ? err : &scratch;
    if (params == NULL || pending == NULL || pending->n < 0 ||
        pending->n > OG_GEXPR_MAX_PENDING) {
        return og_gcode_fail(e, 0, 0, r_null);
    }
    clear_err(e);
    for (int i = 0; i < pending->n; i++) {
        const og_gexpr_assign *q = &pending->a[i];
        if (!q->named && (q->index < 1 || q->index > params->n)) {
            return og_gcode_fail(e, 0, 0, r_index);
        }
    }
    if (params->n_named + count_fresh(params, pending, NULL) > OG_GEXPR_MAX_NAMES) {
        return og_gcode_fail(e, 0, 0, r_full);
    }
    for (int i = 0; i < pending->n; i++) {
        const og_gexpr_assign *q = &pending->a[i];
        if (q->named) {
            (void)set_named(params, q->name, q->level, q->value);
        } else {
            params->num[q->index - 1] = q->value;
        }
    }
    pending->n = 0;
    return OG_OK;
}
