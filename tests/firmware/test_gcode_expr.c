/* test_gcode_expr.c - RS274/NGC values: plain numbers bit for bit as the lexer reads them,
 * operator precedence against C's own, every function against the C library, numbered and
 * named parameters with their scopes, assignments taking effect after the line, and every error
 * with its column, reason and detail. */
#include "og_test.h"

#include "firmware/gcode.h"
#include "firmware/gcode_expr.h"

#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#define PI 3.14159265358979323846
#define NPARAM 100
/* Results of a few operations in the core's precision. */
#define TOL OG_TOL(1e-12, 2e-5)

static og_real storage[NPARAM];
static og_gcode_params P;

static int reset(void **state)
{
    (void)state;
    assert_int_equal(og_gexpr_params_init(&P, storage, NPARAM), OG_OK);
    return 0;
}

/* The value of s read from its start, which must consume all of it but trailing blanks. */
static og_real value_of(const char *s)
{
    size_t k = 0;
    og_real v = -12345;
    og_gcode_error e;
    int rc = og_gexpr_value(s, strlen(s), &k, &P, &v, &e, 3);
    if (rc != OG_OK) {
        char msg[128];
        og_gcode_error_format(&e, msg, sizeof msg);
        print_error("\"%s\": %s\n", s, msg);
    }
    assert_int_equal(rc, OG_OK);
    while (k < strlen(s) && s[k] == ' ') {
        k++;
    }
    if (k != strlen(s)) {
        print_error("\"%s\": stopped at %zu\n", s, k);
    }
    assert_int_equal(k, strlen(s));
    return v;
}

/* s is refused at column col with reason, and detail when not NULL; k stays put. */
static void expect_error(const char *s, int col, const char *reason, const char *detail)
{
    size_t k = 0;
    og_real v = 0;
    og_gcode_error e;
    int rc = og_gexpr_value(s, strlen(s), &k, &P, &v, &e, 9);
    if (rc != OG_EINVAL || e.line != 9 || e.column != col || e.reason == NULL ||
        strcmp(e.reason, reason) != 0 || (detail != NULL && strcmp(e.detail, detail) != 0)) {
        print_error("\"%s\": rc %d, line %d, column %d, reason \"%s\", detail \"%s\"\n"
                    "expected column %d, reason \"%s\", detail \"%s\"\n",
                    s, rc, e.line, e.column, e.reason != NULL ? e.reason : "(null)", e.detail, col,
                    reason, detail != NULL ? detail : "(any)");
        fail();
    }
    assert_int_equal(k, 0);
}

/* ----- numbers ----- */

static void test_plain_numbers_equal_the_lexers_value_bit_for_bit(void **state)
{
    og_rng rng;
    (void)state;
    og_rng_seed(&rng, 42);
    for (int n = 0; n < 2000; n++) {
        char text[64], line[80];
        int ip = (int)og_rng_uniform(&rng, 0, 9999999);
        int frac = (int)og_rng_uniform(&rng, 0, 9);
        long fp = (long)og_rng_uniform(&rng, 0, 99999999);
        if (frac == 0) {
            snprintf(text, sizeof text, "%d", ip);
        } else {
            snprintf(text, sizeof text, "%d.%0*ld", ip, frac, fp % (long)pow(10, frac));
        }
        og_real v = value_of(text);
        /* the lexer's F keeps the value as written */
        og_gcode_state gs;
        og_gcode_block out[OG_GCODE_MAX_PER_LINE];
        int nb;
        og_gcode_error e;
        if (v > 0) {
            og_gcode_init(&gs, NULL, NULL);
            snprintf(line, sizeof line, "G1 X0 F%s", text);
            assert_int_equal(
                og_gcode_line(&gs, line, strlen(line), 1, out, OG_GCODE_MAX_PER_LINE, &nb, &e),
                OG_OK);
            if (gs.feed != v) {
                print_error("%s: %.17g against the lexer's %.17g\n", text, (double)v,
                            (double)gs.feed);
                fail();
            }
        }
#ifndef OG_REAL_FLOAT
        /* at most 16 digits: mantissa / 10^frac is correctly rounded, as strtod */
        assert_true(v == strtod(text, NULL));
#endif
        /* og_gexpr_number gives the same value and its digits */
        og_gexpr_num num;
        size_t k = 0;
        assert_int_equal(og_gexpr_number(text, strlen(text), &k, &num, &e, 1), OG_OK);
        assert_true(num.value == v);
        assert_int_equal(k, strlen(text));
        assert_int_equal(num.frac, frac);
    }
}

static void test_number_forms_signs_and_no_negative_zero(void **state)
{
    (void)state;
    assert_near(value_of(".5"), 0.5, 0);
    assert_near(value_of("5."), 5, 0);
    assert_near(value_of("-0.25"), -0.25, 0);
    assert_near(value_of("+3"), 3, 0);
    assert_near(value_of("007"), 7, 0);
    assert_near(value_of("  12"), 12, 0);
    assert_near(value_of("123456789.123456789"), 123456789.123456789, OG_TOL(2e-8, 8));
    assert_false(signbit(value_of("-0")));
    assert_false(signbit(value_of("[0 * -1]")));
    assert_false(signbit(value_of("-[0]")));
    /* a sign before a non-number is an operator; signs stack as in LinuxCNC */
    assert_near(value_of("-[2]"), -2, 0);
    assert_near(value_of("--2"), 2, 0);
    assert_near(value_of("- [1 + 1]"), -2, 0);
    assert_near(value_of("[3 - -2]"), 5, 0);
    assert_near(value_of("[3--2]"), 5, 0);
    assert_near(value_of("[-2 ** 2]"), 4, 0);   /* the sign belongs to the number */
    assert_near(value_of("[-[2] ** 2]"), 4, 0); /* and binds tighter than ** */
    /* og_gexpr_number reads the digits of a sign */
    og_gexpr_num num;
    og_gcode_error e;
    size_t k = 0;
    assert_int_equal(og_gexpr_number("-1.50X", 6, &k, &num, &e, 1), OG_OK);
    assert_int_equal(k, 5);
    assert_true(num.neg);
    assert_int_equal((int)num.mant, 150);
    assert_int_equal(num.frac, 2);
    assert_near(num.value, -1.5, 0);
}

/* ----- operators ----- */

static void test_binary_operators_follow_linuxcnc_precedence_left_to_right(void **state)
{
    (void)state;
    assert_near(value_of("[1 + 2 * 3]"), 7, 0);
    assert_near(value_of("[2 * 3 ** 2]"), 18, 0);
    assert_near(value_of("[2 ** 3 ** 2]"), 64, 0); /* (2 ** 3) ** 2, not 2 ** 9 */
    assert_near(value_of("[10 - 4 - 3]"), 3, 0);
    assert_near(value_of("[12 / 3 / 2]"), 2, 0);
    assert_near(value_of("[7 MOD 3 * 2]"), 2, 0); /* same level: (7 MOD 3) * 2 */
    assert_near(value_of("[2 * 7 MOD 4]"), 2, 0); /* (2 * 7) MOD 4 */
    assert_near(value_of("[-7 MOD 3]"), 2, 0);    /* LinuxCNC: never negative */
    assert_near(value_of("[7.5 MOD 2]"), 1.5, 0);
    assert_near(value_of("[2 + 3 EQ 5]"), 1, 0);   /* + before EQ */
    assert_near(value_of("[1 LT 2 EQ 1]"), 1, 0);  /* (1 LT 2) EQ 1 */
    assert_near(value_of("[1 OR 0 AND 0]"), 0, 0); /* one level: (1 OR 0) AND 0 */
    assert_near(value_of("[0 AND 0 OR 1]"), 1, 0);
    assert_near(value_of("[1 XOR 1]"), 0, 0);
    assert_near(value_of("[2 XOR 0]"), 1, 0);
    assert_near(value_of("[1 EQ 1 AND 2 GT 1]"), 1, 0); /* EQ, GT before AND */
    assert_near(value_of("[1 + 1 GT 1]"), 1, 0);
    assert_near(value_of("[[1 + 2] * 3]"), 9, 0);
    assert_near(value_of("[1+2*3-4/2**2]"), 6, 0);
    /* comparisons, EQ within LinuxCNC's 1e-6 */
    assert_near(value_of("[1 EQ 1.0000001]"), 1, 0);
    assert_near(value_of("[1 NE 1.0000001]"), 0, 0);
    assert_near(value_of("[1 NE 1.001]"), 1, 0);
    assert_near(value_of("[2 GE 2]"), 1, 0);
    assert_near(value_of("[2 LE 1]"), 0, 0);
    assert_near(value_of("[1 GT 2]"), 0, 0);
    assert_near(value_of("[1 LT 2]"), 1, 0);
    /* names in any case, with or without spaces (LinuxCNC ignores them) */
    assert_near(value_of("[7mod4]"), 3, 0);
    assert_near(value_of("[1 and SIN[90]]"), 1, 0);
    assert_near(value_of("[1ANDSIN[90]]"), 1, 0);
    assert_near(value_of("[ 1 +2 ]"), 3, 0);
}

/* Random four-term expressions of + - * / against C's precedence (the same for these four). */
static void test_random_arithmetic_matches_c_evaluation(void **state)
{
    og_rng rng;
    static const char ops[4] = {'+', '-', '*', '/'};
    (void)state;
    og_rng_seed(&rng, 7);
    for (int n = 0; n < 3000; n++) {
        double a[4];
        int o[3];
        char text[128];
        for (int i = 0; i < 4; i++) {
            a[i] = floor(og_rng_uniform(&rng, 1, 1000)) / 8; /* exact in float and double */
        }
        for (int i = 0; i < 3; i++) {
            o[i] = (int)og_rng_uniform(&rng, 0, 4);
        }
        snprintf(text, sizeof text, "[%g %c %g %c %g %c %g]", a[0], ops[o[0]], a[1], ops[o[1]],
                 a[2], ops[o[2]], a[3]);
        /* C evaluation: first the * and / left to right, then + and - */
        double term[4];
        int sign[4], nt = 0;
        term[0] = a[0];
        sign[0] = 1;
        for (int i = 0; i < 3; i++) {
            if (o[i] >= 2) {
                term[nt] = o[i] == 2 ? term[nt] * a[i + 1] : term[nt] / a[i + 1];
            } else {
                nt++;
                term[nt] = a[i + 1];
                sign[nt] = o[i] == 0 ? 1 : -1;
            }
        }
        double expect = 0;
        for (int i = 0; i <= nt; i++) {
            expect += sign[i] * term[i];
        }
        assert_rel(value_of(text), expect, OG_TOL(1e-14, 1e-5), 1);
    }
}

/* ----- functions ----- */

static void test_functions_match_the_c_library_in_degrees(void **state)
{
    (void)state;
    const double d = PI / 180;
    assert_near(value_of("SIN[30]"), sin(30 * d), TOL);
    assert_near(value_of("cos[60]"), cos(60 * d), TOL);
    assert_near(value_of("TAN[45]"), tan(45 * d), TOL);
    assert_near(value_of("ASIN[0.5]"), asin(0.5) / d, OG_TOL(1e-12, 1e-4));
    assert_near(value_of("ACOS[-1]"), 180, OG_TOL(1e-12, 1e-4));
    assert_near(value_of("ASIN[1]"), 90, OG_TOL(1e-12, 1e-4));
    assert_near(value_of("ATAN[1]/[1]"), 45, OG_TOL(1e-12, 1e-4));
    assert_near(value_of("ATAN[1]/[-1]"), 135, OG_TOL(1e-12, 1e-4));
    assert_near(value_of("ATAN [-1] / [-1]"), -135, OG_TOL(1e-12, 1e-4));
    assert_near(value_of("ATAN[0]/[-1]"), 180, OG_TOL(1e-12, 1e-4));
    assert_near(value_of("ATAN[3]/[4]"), atan2(3, 4) / d, OG_TOL(1e-12, 1e-4));
    assert_near(value_of("SQRT[2]"), sqrt(2), TOL);
    assert_near(value_of("EXP[1]"), exp(1), TOL);
    assert_near(value_of("LN[10]"), log(10), TOL);
    assert_near(value_of("ABS[-3.5]"), 3.5, 0);
    assert_near(value_of("FIX[-2.5]"), -3, 0);
    assert_near(value_of("FIX[2.5]"), 2, 0);
    assert_near(value_of("FUP[-2.5]"), -2, 0);
    assert_near(value_of("FUP[2.1]"), 3, 0);
    assert_near(value_of("ROUND[2.5]"), 3, 0); /* half away from zero */
    assert_near(value_of("ROUND[-2.5]"), -3, 0);
    assert_near(value_of("ROUND[2.4999]"), 2, 0);
    assert_near(value_of("[2 ** 0.5]"), sqrt(2), TOL);
    assert_near(value_of("[-2 ** 3]"), -8, 0);
    assert_near(value_of("[SIN[30] + COS[60]]"), 1, TOL);
    assert_near(value_of("SQRT[SQRT[16]]"), 2, 0);
    assert_near(value_of("Sqrt [ 9 ]"), 3, 0);
    /* the identity sin^2 + cos^2 = 1 at random angles */
    og_rng rng;
    og_rng_seed(&rng, 3);
    for (int n = 0; n < 200; n++) {
        char text[96];
        double a = og_rng_uniform(&rng, -720, 720);
        snprintf(text, sizeof text, "[SIN[%.4f] ** 2 + COS[%.4f] ** 2]", a, a);
        assert_near(value_of(text), 1, OG_TOL(1e-14, 1e-6));
    }
}

/* ----- parameters ----- */

static void test_numbered_parameters_read_through_values(void **state)
{
    (void)state;
    assert_near(value_of("#5"), 0, 0); /* all 0 at first */
    assert_int_equal(og_gexpr_param_set(&P, 1, OG_R(3)), OG_OK);
    assert_int_equal(og_gexpr_param_set(&P, 3, OG_R(2.5)), OG_OK);
    assert_int_equal(og_gexpr_param_set(&P, 100, OG_R(-1)), OG_OK);
    assert_near(value_of("#1"), 3, 0);
    assert_near(value_of("##1"), 2.5, 0);      /* #[#1] = #3 */
    assert_near(value_of("#[1 + 2]"), 2.5, 0); /* #3 */
    assert_near(value_of("# 3"), 2.5, 0);
    assert_near(value_of("#100"), -1, 0);
    assert_near(value_of("#2.99999"), 2.5, 0); /* within 1e-4 of 3: #3 */
    assert_near(value_of("-#1"), -3, 0);
    assert_near(value_of("[#1 * #3]"), 7.5, 0);
    assert_near(value_of("EXISTS[#100]"), 1, 0);
    assert_near(value_of("EXISTS[#101]"), 0, 0);
    og_real v;
    assert_int_equal(og_gexpr_param_get(&P, 3, &v), OG_OK);
    assert_near(v, 2.5, 0);
    assert_int_equal(og_gexpr_param_get(&P, 0, &v), OG_EINVAL);
    assert_int_equal(og_gexpr_param_get(&P, 101, &v), OG_EINVAL);
    assert_int_equal(og_gexpr_param_set(&P, 101, 1), OG_EINVAL);
    assert_int_equal(og_gexpr_param_set(&P, 1, OG_R(NAN)), OG_EINVAL);
    /* no storage at all: every #k is out of range */
    og_gcode_params none;
    assert_int_equal(og_gexpr_params_init(&none, NULL, 0), OG_OK);
    og_gcode_error e;
    size_t k = 0;
    assert_int_equal(og_gexpr_value("#1", 2, &k, &none, &v, &e, 1), OG_EINVAL);
    assert_string_equal(e.detail, "#1: there are no numbered parameters");
    assert_int_equal(og_gexpr_params_init(NULL, NULL, 0), OG_EINVAL);
    assert_int_equal(og_gexpr_params_init(&none, NULL, 5), OG_EINVAL);
}

static void test_named_parameters_ignore_case_and_spaces_and_have_scopes(void **state)
{
    og_real v;
    (void)state;
    assert_int_equal(og_gexpr_named_set(&P, "Depth", OG_R(2)), OG_OK);
    assert_near(value_of("#<depth>"), 2, 0);
    assert_near(value_of("#<DE PTH>"), 2, 0);
    assert_near(value_of("[#<depth> * 3]"), 6, 0);
    assert_near(value_of("EXISTS[#<depth>]"), 1, 0);
    assert_near(value_of("EXISTS[#<width>]"), 0, 0);
    assert_int_equal(og_gexpr_named_set(&P, "_g", OG_R(5)), OG_OK);
    /* a subroutine sees the globals, not the caller's locals */
    og_gexpr_scope_enter(&P);
    assert_near(value_of("#<_g>"), 5, 0);
    assert_near(value_of("EXISTS[#<depth>]"), 0, 0);
    assert_int_equal(og_gexpr_named_set(&P, "depth", OG_R(9)), OG_OK);
    assert_int_equal(og_gexpr_named_set(&P, "_g", OG_R(6)), OG_OK);
    assert_near(value_of("#<depth>"), 9, 0);
    og_gexpr_scope_leave(&P);
    /* its locals are gone, its global stays */
    assert_near(value_of("#<depth>"), 2, 0);
    assert_near(value_of("#<_g>"), 6, 0);
    assert_int_equal(P.level, 0);
    og_gexpr_scope_leave(&P); /* at level 0: nothing */
    assert_int_equal(P.level, 0);
    assert_int_equal(og_gexpr_named_get(&P, "DEPTH", &v), OG_OK);
    assert_near(v, 2, 0);
    assert_int_equal(og_gexpr_named_get(&P, "nope", &v), OG_EINVAL);
    assert_int_equal(og_gexpr_named_get(&P, "  ", &v), OG_EINVAL);
    assert_int_equal(og_gexpr_named_set(&P, "abcdefghijklmnopqrstuvwxyz789012", 1), OG_EINVAL);
    assert_int_equal(og_gexpr_named_set(&P, "abcdefghijklmnopqrstuvwxyz78901", 1), OG_OK);
    /* the table holds OG_GEXPR_MAX_NAMES */
    while (P.n_named < OG_GEXPR_MAX_NAMES) {
        char nm[16];
        snprintf(nm, sizeof nm, "n%d", P.n_named);
        assert_int_equal(og_gexpr_named_set(&P, nm, 1), OG_OK);
    }
    assert_int_equal(og_gexpr_named_set(&P, "onemore", 1), OG_EINVAL);
    assert_int_equal(og_gexpr_named_set(&P, "depth", 4), OG_OK); /* existing: fine */
}

/* ----- assignments ----- */

/* Stage every assignment of s ('#'s separated by blanks) and return the reader's result. */
static int stage_line(const char *s, og_gexpr_pending *pd, og_gcode_error *e)
{
    size_t k = 0, n = strlen(s);
    pd->n = 0;
    while (k < n) {
        if (s[k] == ' ') {
            k++;
            continue;
        }
        int rc = og_gexpr_assignment(s, n, &k, &P, pd, e, 4);
        if (rc != OG_OK) {
            return rc;
        }
    }
    return OG_OK;
}

static void test_assignments_take_effect_after_the_whole_line(void **state)
{
    og_gexpr_pending pd;
    og_gcode_error e;
    (void)state;
    assert_int_equal(og_gexpr_param_set(&P, 1, 5), OG_OK);
    /* LinuxCNC: "#1=10 #2=#1" sets #2 to the old #1 */
    assert_int_equal(stage_line("#1=10 #2=#1 #3 = [#1 + 1]", &pd, &e), OG_OK);
    assert_int_equal(pd.n, 3);
    assert_near(value_of("#1"), 5, 0); /* nothing applied yet */
    assert_int_equal(og_gexpr_pending_apply(&P, &pd, &e), OG_OK);
    assert_int_equal(pd.n, 0);
    assert_near(value_of("#1"), 10, 0);
    assert_near(value_of("#2"), 5, 0);
    assert_near(value_of("#3"), 6, 0);
    /* in order: the last one wins; indirect targets */
    assert_int_equal(stage_line("#4=1 #4=2 ##1=7 #[2*5+1]=8", &pd, &e), OG_OK);
    assert_int_equal(og_gexpr_pending_apply(&P, &pd, &e), OG_OK);
    assert_near(value_of("#4"), 2, 0);
    assert_near(value_of("#10"), 7, 0);
    assert_near(value_of("#11"), 8, 0);
    /* named: created when applied, read before that is an error */
    assert_int_equal(stage_line("#<x>=1 #<_y>=2", &pd, &e), OG_OK);
    assert_near(value_of("EXISTS[#<x>]"), 0, 0);
    assert_int_equal(og_gexpr_pending_apply(&P, &pd, &e), OG_OK);
    assert_near(value_of("[#<X> + #<_Y>]"), 3, 0);
    assert_int_equal(stage_line("#<a>=1 #<b>=#<a>", &pd, &e), OG_EINVAL);
    assert_int_equal(e.column, 13);
    assert_string_equal(e.detail, "#<a> is not defined");
    /* a local set inside a subroutine's scope */
    og_gexpr_scope_enter(&P);
    assert_int_equal(stage_line("#<x>=5", &pd, &e), OG_OK);
    assert_int_equal(og_gexpr_pending_apply(&P, &pd, &e), OG_OK);
    assert_near(value_of("#<x>"), 5, 0);
    og_gexpr_scope_leave(&P);
    assert_near(value_of("#<x>"), 1, 0);
    /* the reader stops after the value: the rest of the line is the caller's */
    size_t k = 0;
    pd.n = 0;
    assert_int_equal(og_gexpr_assignment("#1=2 G0 X1", 10, &k, &P, &pd, &e, 1), OG_OK);
    assert_int_equal(k, 4);
}

static void expect_assign_error(const char *s, int col, const char *reason, const char *detail)
{
    og_gexpr_pending pd;
    og_gcode_error e;
    int rc = stage_line(s, &pd, &e);
    if (rc != OG_EINVAL || e.line != 4 || e.column != col || strcmp(e.reason, reason) != 0 ||
        (detail != NULL && strcmp(e.detail, detail) != 0)) {
        print_error("\"%s\": rc %d, column %d, reason \"%s\", detail \"%s\"\n", s, rc, e.column,
                    e.reason != NULL ? e.reason : "(null)", e.detail);
        fail();
    }
}

static void test_assignment_errors_name_their_place(void **state)
{
    (void)state;
    expect_assign_error("#1 5", 4, "malformed parameter assignment",
                        "'=' expected after the parameter");
    expect_assign_error("#1=", 4, "value expected", "value expected at the end of the line");
    expect_assign_error("#0=1", 1, "parameter number out of range", "#0: only #1..#100 exist");
    expect_assign_error("#101=1", 1, "parameter number out of range", "#101: only #1..#100 exist");
    expect_assign_error("#1.5=1", 1, "parameter number not an integer", NULL);
    expect_assign_error("#<x =1", 1, "bad parameter name", NULL);
    expect_assign_error("#1=[1/0]", 6, "division by zero", "division by zero");
    expect_assign_error("#1=1-2", 4, "malformed number", "malformed number 1-2");
    og_gexpr_pending pd;
    og_gcode_error e;
    size_t k = 0;
    pd.n = 0;
    assert_int_equal(og_gexpr_assignment("X1", 2, &k, &P, &pd, &e, 4), OG_EINVAL);
    assert_string_equal(e.reason, "malformed parameter assignment");
    /* at most OG_GEXPR_MAX_PENDING per line */
    char line[256] = "";
    for (int i = 1; i <= OG_GEXPR_MAX_PENDING + 1; i++) {
        char a[16];
        snprintf(a, sizeof a, "#%d=%d ", i, i);
        strcat(line, a);
    }
    assert_int_equal(stage_line(line, &pd, &e), OG_EINVAL);
    assert_string_equal(e.reason, "too many parameter assignments on one line");
    assert_int_equal(pd.n, OG_GEXPR_MAX_PENDING);
    /* the names a line creates count against the table; a repeated one once */
    while (P.n_named < OG_GEXPR_MAX_NAMES - 1) {
        char nm[16];
        snprintf(nm, sizeof nm, "n%d", P.n_named);
        assert_int_equal(og_gexpr_named_set(&P, nm, 1), OG_OK);
    }
    assert_int_equal(stage_line("#<a>=1 #<A>=2 #<n0>=3", &pd, &e), OG_OK);
    assert_int_equal(og_gexpr_pending_apply(&P, &pd, &e), OG_OK);
    assert_int_equal(P.n_named, OG_GEXPR_MAX_NAMES);
    assert_near(value_of("#<a>"), 2, 0);
    expect_assign_error("#<n1>=5 #<new>=1", 9, "named parameter table full",
                        "#<new>: all 64 named parameters are in use");
    /* applying after the table filled up since staging: nothing is applied */
    og_gcode_params q;
    og_real st[4];
    assert_int_equal(og_gexpr_params_init(&q, st, 4), OG_OK);
    pd.n = 0;
    k = 0;
    assert_int_equal(og_gexpr_assignment("#<late>=1", 9, &k, &q, &pd, &e, 1), OG_OK);
    k = 0;
    assert_int_equal(og_gexpr_assignment("#2=7", 4, &k, &q, &pd, &e, 1), OG_OK);
    while (q.n_named < OG_GEXPR_MAX_NAMES) {
        char nm[16];
        snprintf(nm, sizeof nm, "m%d", q.n_named);
        assert_int_equal(og_gexpr_named_set(&q, nm, 1), OG_OK);
    }
    assert_int_equal(og_gexpr_pending_apply(&q, &pd, &e), OG_EINVAL);
    assert_string_equal(e.reason, "named parameter table full");
    assert_near(st[1], 0, 0);
}

/* ----- errors ----- */

static void test_value_errors_report_column_reason_and_detail(void **state)
{
    (void)state;
    assert_int_equal(og_gexpr_param_set(&P, 1, -4), OG_OK);
    expect_error("[1 / 0]", 4, "division by zero", "division by zero");
    expect_error("[5 MOD [1 - 1]]", 4, "division by zero", "division by zero (MOD 0)");
    expect_error("[0 ** -1]", 4, "division by zero", NULL);
    expect_error("SQRT[#1]", 1, "argument outside the function's domain", "SQRT of -4: negative");
    expect_error("[1 + LN[0]]", 6, "argument outside the function's domain", "LN of 0: not > 0");
    expect_error("ACOS[1.5]", 1, "argument outside the function's domain",
                 "ACOS of 1.5: outside [-1, 1]");
    expect_error("ASIN[-2]", 1, "argument outside the function's domain",
                 "ASIN of -2: outside [-1, 1]");
    expect_error("[#1 ** 0.5]", 5, "argument outside the function's domain", NULL);
    expect_error("[1 + 2", 1, "unclosed bracket", "unclosed bracket");
    expect_error("  [[1]", 3, "unclosed bracket", "unclosed bracket");
    expect_error("[1 FOO 2]", 4, "unknown operator", "unknown operator 'FOO'");
    expect_error("[1 = 2]", 4, "unknown operator", NULL);
    expect_error("[1 LESS 2]", 4, "unknown operator", "unknown operator 'LESS'");
    expect_error("FOO[1]", 1, "unknown function", "unknown function 'FOO'");
    expect_error("[2 * BAR[1]]", 6, "unknown function", "unknown function 'BAR'");
    expect_error("SIN 30", 5, "'[' expected", "'[' expected after SIN");
    expect_error("ATAN[1]", 8, "'[' expected", "ATAN needs two arguments: ATAN[y]/[x]");
    expect_error("ATAN[1]/2", 9, "'[' expected", "'[' expected after ATAN[y]/");
    expect_error("EXP[1000000]", 1, "value not finite", "value not finite: EXP");
    expect_error("[100000000 ** 1000]", 12, "value not finite", "value not finite: result of '**'");
    expect_error("[1e309]", 3, "exponent in a number", "exponents (1e309) are not G-code");
    expect_error("1E-5", 2, "exponent in a number", "exponents (1E-5) are not G-code");
    expect_error("#7000", 1, "parameter number out of range", "#7000: only #1..#100 exist");
    expect_error("[1 + #<depth>]", 6, "named parameter not defined", "#<depth> is not defined");
    expect_error("#<depth", 1, "bad parameter name", "'>' missing after #<depth");
    expect_error("#< >", 1, "bad parameter name", "#<> has no name");
    expect_error("#<abcdefghijklmnopqrstuvwxyz0123456>", 1, "bad parameter name", NULL);
    expect_error("#2.5", 1, "parameter number not an integer", NULL);
    expect_error("[1 2]", 4, "spaces inside numbers are not allowed", NULL);
    expect_error("[1 + ]", 6, "value expected", "value expected, found ']'");
    expect_error("", 1, "value expected", "value expected at the end of the line");
    expect_error("-", 2, "value expected", NULL);
    expect_error("1.2.3", 1, "malformed number", "malformed number 1.2.3");
    expect_error(".", 1, "malformed number", NULL);
    expect_error("1-2", 1, "malformed number", "malformed number 1-2"); /* as X1-2 */
    expect_error("1234567890", 1, "value out of range", NULL);
    expect_error("EXISTS[1]", 8, "value expected", NULL);
    expect_error("EXISTS[#<a>", 12, "unclosed bracket", NULL);
    /* nesting is bounded: 32 levels read, 33 refused at the 33rd */
    char deep[80], ok[80];
    memset(deep, '[', 32);
    deep[32] = '1';
    memset(deep + 33, ']', 32);
    deep[65] = '\0';
    memset(ok, '[', 31);
    ok[31] = '1';
    memset(ok + 32, ']', 31);
    ok[63] = '\0';
    assert_near(value_of(ok), 1, 0); /* 31 brackets + the number: 32 levels */
    expect_error(deep, 33, "expression nested too deep", "expression nested deeper than 32 levels");
    /* the line number given is the one reported; NULL arguments */
    og_gcode_error e;
    og_real v;
    size_t k = 0;
    assert_int_equal(og_gexpr_value(NULL, 3, &k, &P, &v, &e, 1), OG_EINVAL);
    assert_string_equal(e.reason, "missing argument");
    assert_int_equal(og_gexpr_value("1", 1, NULL, &P, &v, NULL, 1), OG_EINVAL);
    /* without a parameter set, numbers and expressions still work */
    assert_int_equal(og_gexpr_value("[1+1]", 5, &k, NULL, &v, NULL, 1), OG_OK);
    assert_near(v, 2, 0);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test_setup(test_plain_numbers_equal_the_lexers_value_bit_for_bit, reset),
        cmocka_unit_test_setup(test_number_forms_signs_and_no_negative_zero, reset),
        cmocka_unit_test_setup(test_binary_operators_follow_linuxcnc_precedence_left_to_right,
                               reset),
        cmocka_unit_test_setup(test_random_arithmetic_matches_c_evaluation, reset),
        cmocka_unit_test_setup(test_functions_match_the_c_library_in_degrees, reset),
        cmocka_unit_test_setup(test_numbered_parameters_read_through_values, reset),
        cmocka_unit_test_setup(test_named_parameters_ignore_case_and_spaces_and_have_scopes, reset),
        cmocka_unit_test_setup(test_assignments_take_effect_after_the_whole_line, reset),
        cmocka_unit_test_setup(test_assignment_errors_name_their_place, reset),
        cmocka_unit_test_setup(test_value_errors_report_column_reason_and_detail, reset),
    };
    return cmocka_run_group_tests_name("gcode_expr", tests, NULL, NULL);
}
