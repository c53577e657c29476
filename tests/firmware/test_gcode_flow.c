/* test_gcode_flow.c - O-word control flow: lines in execution order with their numbers, the
 * three line ends, if/elseif/else, while, do-while, repeat, break and continue, calls with
 * arguments, #1..#30 and local names restored, return values, recursion and its limit, an
 * endless loop bounded, and every structural error naming its lines.
 *
 * The callback is a small interpreter of its own: "#..." lines are assignments (applied after
 * the line), "P v" appends the value v to a trace, "M2" ends the run, "BAD" is refused; every
 * other line is only recorded by its number. */
#include "og_test.h"

#include "firmware/gcode_expr.h"
#include "firmware/gcode_flow.h"

#include <stdio.h>
#include <string.h>

#define NPARAM 100

static og_real storage[NPARAM];
static og_gcode_params P;
static og_gflow_work W;
static char trace[8192];
static int lines_seen[256];
static int n_lines;

static int reset(void **state)
{
    (void)state;
    assert_int_equal(og_gexpr_params_init(&P, storage, NPARAM), OG_OK);
    trace[0] = '\0';
    n_lines = 0;
    return 0;
}

static void add_trace(const char *s)
{
    size_t n = strlen(trace);
    snprintf(trace + n, sizeof trace - n, "%s", s);
}

static int line_cb(void *ctx, const char *t, size_t len, int line_no, og_gcode_error *err)
{
    og_gcode_params *p = ctx;
    size_t k = 0;
    while (k < len && t[k] == ' ') {
        k++;
    }
    if (n_lines < 256) {
        lines_seen[n_lines++] = line_no;
    }
    if (k < len && t[k] == '#') {
        og_gexpr_pending pd;
        pd.n = 0;
        while (k < len) {
            if (t[k] == ' ') {
                k++;
                continue;
            }
            if (og_gexpr_assignment(t, len, &k, p, &pd, err, line_no) != OG_OK) {
                return OG_EINVAL;
            }
        }
        return og_gexpr_pending_apply(p, &pd, err);
    }
    if (k < len && t[k] == 'P') {
        og_real v;
        char s[32];
        k++;
        if (og_gexpr_value(t, len, &k, p, &v, err, line_no) != OG_OK) {
            return OG_EINVAL;
        }
        snprintf(s, sizeof s, "%g ", (double)v);
        add_trace(s);
        return OG_OK;
    }
    if (len - k >= 2 && strncmp(t + k, "M2", 2) == 0) {
        add_trace("end ");
        return OG_GFLOW_END;
    }
    if (len - k >= 3 && strncmp(t + k, "BAD", 3) == 0) {
        err->line = line_no;
        err->column = (int)k + 1;
        err->reason = "bad line";
        snprintf(err->detail, sizeof err->detail, "BAD is refused");
        return OG_EJOINTRANGE; /* any negative code comes back as it is */
    }
    return OG_OK;
}

static int run_limits(const char *text, const og_gflow_limits *lim, og_gcode_error *e)
{
    return og_gflow_run(&W, text, strlen(text), &P, line_cb, &P, lim, e);
}

/* Runs text successfully and returns the trace. */
static const char *run_ok(const char *text)
{
    og_gcode_error e;
    int rc = run_limits(text, NULL, &e);
    if (rc != OG_OK) {
        char msg[128];
        og_gcode_error_format(&e, msg, sizeof msg);
        print_error("program:\n%s\nerror: %s (reason \"%s\")\n", text, msg,
                    e.reason != NULL ? e.reason : "(null)");
    }
    assert_int_equal(rc, OG_OK);
    return trace;
}

/* text is refused at line (column col, -1: any) with reason and the detail when not NULL. */
static void expect_error_lim(const char *text, const og_gflow_limits *lim, int line, int col,
                             const char *reason, const char *detail)
{
    og_gcode_error e;
    int rc = run_limits(text, lim, &e);
    if (rc != OG_EINVAL || e.line != line || (col >= 0 && e.column != col) ||
        e.reason == NULL || strcmp(e.reason, reason) != 0 ||
        (detail != NULL && strcmp(e.detail, detail) != 0)) {
        print_error("program:\n%s\nrc %d, line %d, column %d, reason \"%s\", detail \"%s\"\n"
                    "expected line %d, column %d, reason \"%s\", detail \"%s\"\n",
                    text, rc, e.line, e.column, e.reason != NULL ? e.reason : "(null)", e.detail,
                    line, col, reason, detail != NULL ? detail : "(any)");
        fail();
    }
}

static void expect_error(const char *text, int line, int col, const char *reason,
                         const char *detail)
{
    expect_error_lim(text, NULL, line, col, reason, detail);
}

/* ----- plain lines ----- */

static void test_plain_lines_run_in_order_with_their_numbers_and_three_line_ends(void **state)
{
    (void)state;
    run_ok("P1\r\nP2\rP3\nP4");
    assert_string_equal(trace, "1 2 3 4 ");
    assert_int_equal(n_lines, 4);
    for (int i = 0; i < 4; i++) {
        assert_int_equal(lines_seen[i], i + 1);
    }
    /* blank lines count and reach the callback; "\n\r" is two line ends */
    reset(NULL);
    run_ok("\n\n\n\rP5\n");
    assert_string_equal(trace, "5 ");
    assert_int_equal(n_lines, 5);
    assert_int_equal(lines_seen[4], 5);
    /* empty text: nothing runs */
    reset(NULL);
    run_ok("");
    assert_int_equal(n_lines, 0);
    /* M2 stops the run successfully, even inside a loop */
    reset(NULL);
    run_ok("P1\no1 while [1]\nM2\no1 endwhile\nP2\n");
    assert_string_equal(trace, "1 end ");
    /* a refused line stops the run with its code and error */
    reset(NULL);
    og_gcode_error e;
    assert_int_equal(run_limits("P1\n  BAD\nP2\n", NULL, &e), OG_EJOINTRANGE);
    assert_int_equal(e.line, 2);
    assert_int_equal(e.column, 3);
    assert_string_equal(e.detail, "BAD is refused");
    assert_string_equal(trace, "1 ");
}

/* ----- conditions ----- */

static void test_if_elseif_else_take_exactly_one_branch(void **state)
{
    static const char *prog = "o10 if [#1 EQ 1]\n"
                              "  P10\n"
                              "o10 elseif [#1 EQ 2]\n"
                              "  P20\n"
                              "o10 elseif [#1 EQ 3]\n"
                              "  P30\n"
                              "o10 else\n"
                              "  P40\n"
                              "o10 endif\n"
                              "P99\n";
    static const char *expect[5] = {"", "10 99 ", "20 99 ", "30 99 ", "40 99 "};
    (void)state;
    for (int v = 1; v <= 4; v++) {
        reset(NULL);
        storage[0] = (og_real)v;
        run_ok(prog);
        assert_string_equal(trace, expect[v]);
    }
    /* without else: nothing when false; nested conditions; comments and case */
    reset(NULL);
    run_ok("O20 IF [0]\nP1\nO20 ENDIF\n"
           "o21 if [1] (outer)\n"
           "  o22 if [2 GT 3] ; inner\n"
           "    P2\n"
           "  o22 else\n"
           "    P3\n"
           "  o22 endif\n"
           "  P4\n"
           "o21 endif\n");
    assert_string_equal(trace, "3 4 ");
    /* O-numbers are numbers (O021 = o21); names ignore case and spaces */
    reset(NULL);
    run_ok("O021 if [1]\nP1\no21 endif\no<My Block> if [1]\nP2\nO<myblock> endif\n");
    assert_string_equal(trace, "1 2 ");
}

/* ----- loops ----- */

static void test_while_do_and_repeat_loop_the_expected_number_of_times(void **state)
{
    (void)state;
    run_ok("#1=0\n"
           "o1 while [#1 LT 5]\n"
           "  P#1\n"
           "  #1=[#1+1]\n"
           "o1 endwhile\n"
           "P99\n");
    assert_string_equal(trace, "0 1 2 3 4 99 ");
    /* a false while runs nothing */
    reset(NULL);
    run_ok("o1 while [0]\nP1\no1 endwhile\nP2\n");
    assert_string_equal(trace, "2 ");
    /* do ... while runs at least once */
    reset(NULL);
    run_ok("#1=10\no2 do\n  P#1\n  #1=[#1+1]\no2 while [#1 LT 3]\nP99\n");
    assert_string_equal(trace, "10 99 ");
    reset(NULL);
    run_ok("o2 do\n  P#1\n  #1=[#1+1]\no2 while [#1 LT 3]\n");
    assert_string_equal(trace, "0 1 2 ");
    /* repeat: n times, 0 times, rounded count; nested: 3 x 4 */
    reset(NULL);
    run_ok("o3 repeat [3]\nP1\no3 endrepeat\no4 repeat [0]\nP2\no4 endrepeat\n"
           "o5 repeat [1.6]\nP3\no5 endrepeat\n");
    assert_string_equal(trace, "1 1 1 3 3 ");
    reset(NULL);
    run_ok("#5=0\no6 repeat [3]\n  o7 repeat [4]\n    #5=[#5+1]\n  o7 endrepeat\no6 endrepeat\n"
           "P#5\n");
    assert_string_equal(trace, "12 ");
    /* a while inside a repeat inside a while: 2 * 3 * 2 */
    reset(NULL);
    run_ok("#1=0 #9=0\n"
           "o1 while [#1 LT 2]\n"
           "  o2 repeat [3]\n"
           "    #2=0\n"
           "    o3 while [#2 LT 2]\n"
           "      #9=[#9+1] #2=[#2+1]\n"
           "    o3 endwhile\n"
           "  o2 endrepeat\n"
           "  #1=[#1+1]\n"
           "o1 endwhile\n"
           "P#9\n");
    assert_string_equal(trace, "12 ");
}

static void test_break_and_continue_leave_or_restart_the_named_loop(void **state)
{
    (void)state;
    /* break from inside an if inside the loop */
    run_ok("#1=0\n"
           "o1 while [1]\n"
           "  #1=[#1+1]\n"
           "  o2 if [#1 EQ 4]\n"
           "    o1 break\n"
           "  o2 endif\n"
           "  P#1\n"
           "o1 endwhile\n"
           "P99\n");
    assert_string_equal(trace, "1 2 3 99 ");
    /* continue skips the rest of the body */
    reset(NULL);
    run_ok("#1=0\n"
           "o1 while [#1 LT 6]\n"
           "  #1=[#1+1]\n"
           "  o2 if [#1 MOD 2 EQ 0]\n"
           "    o1 continue\n"
           "  o2 endif\n"
           "  P#1\n"
           "o1 endwhile\n");
    assert_string_equal(trace, "1 3 5 ");
    /* in repeat: continue counts an iteration, break leaves */
    reset(NULL);
    run_ok("#1=0\n"
           "o3 repeat [5]\n"
           "  #1=[#1+1]\n"
           "  o4 if [#1 EQ 2]\n"
           "    o3 continue\n"
           "  o4 endif\n"
           "  o5 if [#1 EQ 4]\n"
           "    o3 break\n"
           "  o5 endif\n"
           "  P#1\n"
           "o3 endrepeat\n"
           "P99\n");
    assert_string_equal(trace, "1 3 99 ");
    /* in do-while: continue goes to the condition */
    reset(NULL);
    run_ok("#1=0\n"
           "o6 do\n"
           "  #1=[#1+1]\n"
           "  o7 if [#1 EQ 2]\n"
           "    o6 continue\n"
           "  o7 endif\n"
           "  P#1\n"
           "o6 while [#1 LT 3]\n"
           "o8 do\n  o8 break\n  P7\no8 while [1]\nP9\n");
    assert_string_equal(trace, "1 3 9 ");
    /* break of the outer loop from an inner one */
    reset(NULL);
    run_ok("o1 repeat [3]\n  o2 repeat [3]\n    P1\n    o1 break\n  o2 endrepeat\n"
           "o1 endrepeat\nP2\n");
    assert_string_equal(trace, "1 2 ");
}

/* ----- subroutines ----- */

static void test_calls_pass_arguments_and_restore_the_callers_parameters(void **state)
{
    (void)state;
    run_ok("o<add> sub\n"
           "  P#3\n"                         /* arguments not given are 0 */
           "  #<sum> = [#1 + #2]\n"          /* a local of the sub */
           "  #1 = 100\n"                    /* changes the sub's #1 only */
           "  o<add> return [#<sum>]\n"
           "  P666\n"
           "o<add> endsub\n"
           "#1 = 7 #30 = 30 #31 = 31 #<sum> = -1\n"
           "o<add> call [2] [1 + 2]\n"
           "P#<_value>\n"
           "P#<_value_returned>\n"
           "P#1\nP#30\nP#31\nP#<sum>\n");
    assert_string_equal(trace, "0 5 1 7 30 31 -1 ");
    /* the body's lines went to the callback with their own numbers, the definition did not */
    int saw2 = 0, saw5 = 0;
    for (int i = 0; i < n_lines; i++) {
        saw2 |= lines_seen[i] == 2;
        saw5 |= lines_seen[i] == 5;
    }
    assert_true(saw2);
    assert_false(saw5); /* after return */
    /* a call with 30 arguments sets #1..#30; endsub without a value */
    reset(NULL);
    run_ok("o1 sub\n  P[#1 + #15 + #30]\no1 endsub\n"
           "o1 call [1] [2] [3] [4] [5] [6] [7] [8] [9] [10] [11] [12] [13] [14] [15] [16] [17] "
           "[18] [19] [20] [21] [22] [23] [24] [25] [26] [27] [28] [29] [30]\n"
           "P#<_value_returned>\n");
    assert_string_equal(trace, "46 0 ");
    /* a sub defined after its call; a definition where it stands is skipped */
    reset(NULL);
    run_ok("P1\no2 call [4]\nP3\nM2\no2 sub\n  P[#1 * 10]\no2 endsub\n");
    assert_string_equal(trace, "1 40 3 end ");
    /* locals of the caller are not seen by the callee; globals are */
    reset(NULL);
    run_ok("o3 sub\n  P EXISTS[#<loc>]\n  P #<_glob>\n  #<_glob> = 2\no3 endsub\n"
           "#<loc> = 1 #<_glob> = 1\no3 call\nP #<_glob>\nP #<loc>\n");
    assert_string_equal(trace, "0 1 2 1 ");
    /* nested calls, each with its own #1 */
    reset(NULL);
    run_ok("o<inner> sub\n  P#1\no<inner> endsub\n"
           "o<outer> sub\n  P#1\n  o<inner> call [#1 + 1]\n  P#1\no<outer> endsub\n"
           "o<outer> call [10]\n");
    assert_string_equal(trace, "10 11 10 ");
    /* more subroutines than the cache remembers, each called twice */
    reset(NULL);
    char prog[4096] = "";
    for (int i = 0; i < OG_GFLOW_SUB_CACHE + 4; i++) {
        char s[96];
        snprintf(s, sizeof s, "o%d sub\n  #<_s> = [#<_s> + %d]\no%d endsub\n", 100 + i, i, 100 + i);
        strcat(prog, s);
    }
    strcat(prog, "#<_s> = 0\n");
    for (int rep = 0; rep < 2; rep++) {
        for (int i = 0; i < OG_GFLOW_SUB_CACHE + 4; i++) {
            char s[32];
            snprintf(s, sizeof s, "o%d call\n", 100 + i);
            strcat(prog, s);
        }
    }
    strcat(prog, "P#<_s>\n");
    run_ok(prog);
    assert_string_equal(trace, "380 "); /* 2 * (0 + 1 + ... + 19) */
}

static const char *const fact = "o<fact> sub\n"
                                "  o10 if [#1 LE 1]\n"
                                "    o<fact> return [1]\n"
                                "  o10 endif\n"
                                "  o<fact> call [#1 - 1]\n"
                                "  o<fact> return [#1 * #<_value>]\n"
                                "o<fact> endsub\n";

static void test_recursion_works_up_to_the_call_depth_limit(void **state)
{
    char prog[512];
    (void)state;
    snprintf(prog, sizeof prog, "%so<fact> call [5]\nP#<_value>\n", fact);
    run_ok(prog);
    assert_string_equal(trace, "120 ");
    reset(NULL);
    snprintf(prog, sizeof prog, "%so<fact> call [10]\nP#<_value>\n", fact);
    run_ok(prog);
    assert_string_equal(trace, "3.6288e+06 ");
    /* 11 nested calls: one too many */
    reset(NULL);
    snprintf(prog, sizeof prog, "%so<fact> call [11]\nP#<_value>\n", fact);
    expect_error(prog, 5, 1, "too many nested calls", "O<fact> call: more than 10 nested calls");
    /* a smaller limit */
    og_gflow_limits lim = {3, 0};
    reset(NULL);
    snprintf(prog, sizeof prog, "%so<fact> call [3]\nP#<_value>\n", fact);
    assert_int_equal(run_limits(prog, &lim, NULL), OG_OK);
    assert_string_equal(trace, "6 ");
    reset(NULL);
    snprintf(prog, sizeof prog, "%so<fact> call [4]\n", fact);
    expect_error_lim(prog, &lim, 5, 1, "too many nested calls",
                     "O<fact> call: more than 3 nested calls");
    /* endless recursion ends at the limit too */
    reset(NULL);
    expect_error("o1 sub\n  o1 call\no1 endsub\no1 call\n", 2, 1, "too many nested calls", NULL);
}

static void test_an_endless_loop_ends_at_the_line_limit_naming_the_loop(void **state)
{
    og_gflow_limits lim = {0, 1000};
    (void)state;
    expect_error_lim("P1\nG0 X1\no7 while [1]\n  G0 X2\no7 endwhile\n", &lim, 3, 0,
                     "program runs too long",
                     "more than 1000 lines run: O7 while (line 3) never ends");
    /* exactly the limit is fine: 3 lines */
    lim.max_lines = 3;
    reset(NULL);
    assert_int_equal(run_limits("P1\nP2\nP3\n", &lim, NULL), OG_OK);
    reset(NULL);
    expect_error_lim("P1\nP2\nP3\nP4\n", &lim, 4, 0, "program runs too long",
                     "more than 3 lines run");
    /* a repeat with a huge count, and a do loop */
    lim.max_lines = 500;
    reset(NULL);
    expect_error_lim("o2 repeat [100000]\nP1\no2 endrepeat\n", &lim, 1, 0,
                     "program runs too long", NULL);
    reset(NULL);
    expect_error_lim("o3 do\no3 while [1]\n", &lim, 1, 0, "program runs too long",
                     "more than 500 lines run: O3 do (line 1) never ends");
}

/* ----- errors ----- */

static void test_structural_errors_name_both_lines(void **state)
{
    (void)state;
    expect_error("o100 if [1]\nP1\no101 endif\n", 3, 1, "unmatched O-word",
                 "O101 endif does not match O100 if (line 1)");
    expect_error("o1 while [1]\no1 endif\n", 2, 1, "unmatched O-word",
                 "O1 endif does not match O1 while (line 1)");
    expect_error("o1 endwhile\n", 1, 1, "unmatched O-word", "O1 endwhile without while");
    expect_error("o1 repeat [2]\no2 endrepeat\n", 2, 1, "unmatched O-word",
                 "O2 endrepeat does not match O1 repeat (line 1)");
    expect_error("o1 else\n", 1, 1, "unmatched O-word", "O1 else without if");
    expect_error("o1 if [0]\nP1\n", 1, 1, "unmatched O-word", "O1 if has no endif");
    expect_error("o1 while [0]\nP1\n", 1, 1, "unmatched O-word", "O1 while has no endwhile");
    expect_error("o1 if [1]\nP1\n", 1, 0, "unclosed O-word block", "O1 if (line 1) is not closed");
    expect_error("P1\no2 do\nP1\n", 2, 0, "unclosed O-word block", "O2 do (line 2) is not closed");
    expect_error("o1 break\n", 1, 1, "unmatched O-word", "O1 break outside a loop of that name");
    expect_error("o1 repeat [2]\no2 continue\no1 endrepeat\n", 2, 1, "unmatched O-word", NULL);
    expect_error("o1 return\n", 1, 1, "unmatched O-word", "O1 return outside a subroutine");
    expect_error("o5 sub\nP1\n", 1, 1, "unmatched O-word", "O5 sub has no endsub");
    expect_error("o5 sub\no5 sub\no5 endsub\n", 2, 1, "nested subroutine definition", NULL);
    expect_error("o6 sub\n  o7 return\no6 endsub\no6 call\n", 2, 1, "unmatched O-word",
                 "O7 return in O6 sub (line 1)");
    expect_error("o6 call\nM2\no6 sub\n  o1 if [1]\no6 endsub\n", 5, 1, "unmatched O-word",
                 "endsub before the end of O1 if (line 4)");
    /* a loop opened in the caller is not the callee's to end */
    expect_error("o6 sub\n  o1 endwhile\no6 endsub\no1 while [1]\n  o6 call\no1 endwhile\n", 2, 1,
                 "unmatched O-word", "O1 endwhile without while");
    expect_error("o100 call [1]\n", 1, 1, "undefined subroutine",
                 "O100 call: no such sub (subroutine files unsupported)");
    expect_error("o<probe> call\n", 1, 1, "undefined subroutine", NULL);
}

static void test_o_word_syntax_and_value_errors_report_their_column(void **state)
{
    (void)state;
    expect_error("  o1 foo\n", 1, 6, "O-word syntax", "unknown O-word keyword 'foo'");
    expect_error("o1\n", 1, 3, "O-word syntax", "O1: keyword expected (sub, call, if, while...)");
    expect_error("o if [1]\n", 1, 1, "O-word syntax", "O needs a number or a <name>");
    expect_error("o<ab if [1]\n", 1, 1, "O-word syntax", "O<name: '>' missing");
    expect_error("o<> if [1]\n", 1, 1, "O-word syntax", "O<> has no name");
    expect_error("o1 if\n", 1, 6, "O-word syntax", "O1 if needs a value: [...]");
    expect_error("o1 if [1] 2\no1 endif\n", 1, 11, "O-word syntax",
                 "unexpected text after O-word if");
    expect_error("o1 if [1]\no1 else 5\no1 endif\n", 2, 9, "O-word syntax", NULL);
    expect_error("o1 if [0]\no1 else 5\no1 endif\n", 2, 9, "O-word syntax", NULL);
    expect_error("o1 if [1] (c) X\no1 endif\n", 1, 15, "O-word syntax",
                 "only comments may follow a comment on an O-word line");
    expect_error("o1 if [1] (c\no1 endif\n", 1, 11, "unclosed comment", NULL);
    expect_error("o1 if [1 / 0]\no1 endif\n", 1, 10, "division by zero", NULL);
    expect_error("P1\no1 while [#<nope>]\no1 endwhile\n", 2, 11, "named parameter not defined",
                 "#<nope> is not defined");
    expect_error("o1 repeat [SQRT[-1]]\no1 endrepeat\n", 1, 12,
                 "argument outside the function's domain", NULL);
    expect_error("o1 sub\no1 endsub\no1 call 5\n", 3, 9, "O-word syntax",
                 "call arguments are bracketed: O1 call [1] [2]");
    expect_error("o1 sub\no1 endsub\no1 call [1] [2 +]\n", 3, 17, "value expected", NULL);
    char prog[512] = "o1 sub\no1 endsub\no1 call";
    for (int i = 0; i < 31; i++) {
        strcat(prog, " [1]");
    }
    strcat(prog, "\n");
    expect_error(prog, 3, 129, "too many call arguments", "more than 30 call arguments");
    /* fewer numbered parameters than arguments */
    og_gcode_params small;
    og_real st[4];
    og_gcode_error e;
    const char *p5 = "o1 sub\no1 endsub\no1 call [1] [2] [3] [4] [5]\n";
    assert_int_equal(og_gexpr_params_init(&small, st, 4), OG_OK);
    assert_int_equal(og_gflow_run(&W, p5, strlen(p5), &small, line_cb, &small, NULL, &e),
                     OG_EINVAL);
    assert_string_equal(e.reason, "too many call arguments");
    assert_string_equal(e.detail, "argument 5 needs #5: only #1..#4 exist");
    /* and with 4 arguments the caller's #1..#4 come back */
    const char *p4 = "o1 sub\n#1=9\no1 endsub\n#1=3\no1 call [1] [2] [3] [4]\nP#1\n";
    trace[0] = '\0';
    assert_int_equal(og_gflow_run(&W, p4, strlen(p4), &small, line_cb, &small, NULL, &e), OG_OK);
    assert_string_equal(trace, "3 ");
    /* arguments: NULL pointers, bad limits */
    assert_int_equal(og_gflow_run(NULL, "", 0, &P, line_cb, &P, NULL, &e), OG_EINVAL);
    assert_string_equal(e.reason, "missing argument");
    assert_int_equal(og_gflow_run(&W, NULL, 3, &P, line_cb, &P, NULL, &e), OG_EINVAL);
    assert_int_equal(og_gflow_run(&W, "", 0, &P, NULL, &P, NULL, &e), OG_EINVAL);
    og_gflow_limits bad = {OG_GFLOW_MAX_CALLS + 1, 0};
    assert_int_equal(og_gflow_run(&W, "", 0, &P, line_cb, &P, &bad, &e), OG_EINVAL);
    assert_string_equal(e.reason, "bad limits");
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test_setup(
            test_plain_lines_run_in_order_with_their_numbers_and_three_line_ends, reset),
        cmocka_unit_test_setup(test_if_elseif_else_take_exactly_one_branch, reset),
        cmocka_unit_test_setup(test_while_do_and_repeat_loop_the_expected_number_of_times,
                               reset),
        cmocka_unit_test_setup(test_break_and_continue_leave_or_restart_the_named_loop, reset),
        cmocka_unit_test_setup(test_calls_pass_arguments_and_restore_the_callers_parameters,
                               reset),
        cmocka_unit_test_setup(test_recursion_works_up_to_the_call_depth_limit, reset),
        cmocka_unit_test_setup(test_an_endless_loop_ends_at_the_line_limit_naming_the_loop,
                               reset),
        cmocka_unit_test_setup(test_structural_errors_name_both_lines, reset),
        cmocka_unit_test_setup(test_o_word_syntax_and_value_errors_report_their_column, reset),
    };
    return cmocka_run_group_tests_name("gcode_flow", tests, NULL, NULL);
}
