/* test_gcode.c - the RS274/NGC subset interpreter: every G and M code, comments, N words,
 * units, distance modes, modal motion, arcs (I J K and R, three planes, full circle), '%'
 * delimiters, the streaming line API, and every error path with its line, column and reason. */
#include "og_test.h"

#include "firmware/gcode.h"

#include <math.h>
#include <stdio.h>
#include <string.h>

#define PI 3.14159265358979323846
#define CAP 64

/* Positions: mm parsed then divided by 1000 (double: rounding only; float: ~1 ulp of 0.3 m). */
#define POS_TOL OG_TOL(1e-15, 1e-7)
/* Arc geometry through sqrt/atan2. */
#define ARC_TOL OG_TOL(1e-12, 2e-6)

typedef struct parsed {
    int rc;
    size_t n;
    og_gcode_block b[CAP];
    og_gcode_error e;
} parsed;

static parsed *parse_at(const char *text, const og_real start[3])
{
    static parsed p;
    memset(&p, 0, sizeof p);
    p.rc = og_gcode_parse(text, strlen(text), start, NULL, p.b, CAP, &p.n, &p.e);
    return &p;
}

static parsed *parse(const char *text)
{
    return parse_at(text, NULL);
}

static parsed *parse_ok(const char *text)
{
    parsed *p = parse(text);
    if (p->rc != OG_OK) {
        char msg[128];
        og_gcode_error_format(&p->e, msg, sizeof msg);
        print_error("parse error: %s\n", msg);
    }
    assert_int_equal(p->rc, OG_OK);
    return p;
}

static void assert_point(const og_real p[3], double x_mm, double y_mm, double z_mm, double tol)
{
    assert_near(p[0], x_mm / 1000, tol);
    assert_near(p[1], y_mm / 1000, tol);
    assert_near(p[2], z_mm / 1000, tol);
}

/* The program is refused at (line, column) with this reason, and this detail when not NULL. */
static void expect_error(const char *text, int line, int column, const char *reason,
                         const char *detail)
{
    og_gcode_block b[CAP];
    og_gcode_error e;
    size_t n = 99;
    int rc = og_gcode_parse(text, strlen(text), NULL, NULL, b, CAP, &n, &e);
    if (rc != OG_EINVAL || e.line != line || e.column != column || e.reason == NULL ||
        strcmp(e.reason, reason) != 0 || (detail != NULL && strcmp(e.detail, detail) != 0)) {
        print_error("program \"%s\": rc %d, line %d, column %d, reason \"%s\", detail \"%s\"\n"
                    "expected line %d, column %d, reason \"%s\", detail \"%s\"\n",
                    text, rc, e.line, e.column, e.reason != NULL ? e.reason : "(null)", e.detail,
                    line, column, reason, detail != NULL ? detail : "(any)");
        fail();
    }
    assert_int_equal(n, 0); /* nothing runs */
}

/* ----- a. each code ----- */

static void test_empty_blank_and_comment_only_programs_give_no_blocks(void **state)
{
    (void)state;
    assert_int_equal(parse_ok("")->n, 0);
    assert_int_equal(parse_ok("\n\n   \t\n")->n, 0);
    assert_int_equal(parse_ok("(only a comment)\n; and another\n")->n, 0);
}

static void test_g0_is_a_rapid_straight_move_to_the_programmed_point_in_mm(void **state)
{
    (void)state;
    parsed *p = parse_ok("G0 X10 Y-20.5 Z3\n");
    assert_int_equal(p->n, 1);
    assert_int_equal(p->b[0].kind, OG_GCODE_RAPID);
    assert_string_equal(p->b[0].word, "G0");
    assert_int_equal(p->b[0].line, 1);
    assert_int_equal(p->b[0].column, 1);
    assert_point(p->b[0].start_m, 0, 0, 0, 0);
    assert_point(p->b[0].end_m, 10, -20.5, 3, POS_TOL);
    assert_true(p->b[0].feed_m_s == 0);
}

static void test_g1_is_a_line_at_the_feed_f_in_mm_per_min_converted_to_m_per_s(void **state)
{
    (void)state;
    parsed *p = parse_ok("G1 X10 F600\nY5\n");
    assert_int_equal(p->n, 2);
    assert_int_equal(p->b[0].kind, OG_GCODE_LINE);
    assert_near(p->b[0].feed_m_s, 0.01, OG_TOL(1e-17, 1e-9)); /* 600 mm/min = 10 mm/s */
    assert_point(p->b[0].end_m, 10, 0, 0, POS_TOL);
    /* The feed is modal too. */
    assert_int_equal(p->b[1].kind, OG_GCODE_LINE);
    assert_near(p->b[1].feed_m_s, 0.01, OG_TOL(1e-17, 1e-9));
    assert_point(p->b[1].start_m, 10, 0, 0, POS_TOL);
    assert_point(p->b[1].end_m, 10, 5, 0, POS_TOL);
}

/* p(sweep) of an arc block from its centre, u, v, radius. */
static void arc_point(const og_gcode_block *b, double a, double out[3])
{
    for (int i = 0; i < 3; i++) {
        out[i] = (double)b->centre_m[i] +
                 (double)b->radius_m * (cos(a) * (double)b->u[i] + sin(a) * (double)b->v[i]);
    }
}

static void assert_arc_ends_at_its_end(const og_gcode_block *b)
{
    double start[3], end[3];
    arc_point(b, 0, start);
    arc_point(b, (double)b->sweep_rad, end);
    for (int i = 0; i < 3; i++) {
        assert_near(start[i], b->start_m[i], ARC_TOL);
        assert_near(end[i], b->end_m[i], ARC_TOL);
    }
}

static void test_g2_with_i_j_is_a_clockwise_arc_about_the_offset_centre(void **state)
{
    (void)state;
    /* From (10, 0) about (0, 0) clockwise to (0, -10): a quarter, sweep -pi/2. */
    parsed *p = parse_ok("G0 X10\nG2 X0 Y-10 I-10 J0 F100\n");
    const og_gcode_block *b = &p->b[1];
    assert_int_equal(b->kind, OG_GCODE_ARC);
    assert_string_equal(b->word, "G2");
    assert_int_equal(b->plane, 17);
    assert_point(b->centre_m, 0, 0, 0, POS_TOL);
    assert_near(b->radius_m, 0.01, ARC_TOL);
    assert_near(b->sweep_rad, -PI / 2, ARC_TOL);
    assert_near(b->u[0], 1, ARC_TOL);
    assert_near(b->v[1], 1, ARC_TOL); /* v = z x u */
    assert_arc_ends_at_its_end(b);
    /* The other way round the same points is three quarters. */
    p = parse_ok("G0 X10\nG3 X0 Y-10 I-10 F100\n");
    assert_near(p->b[1].sweep_rad, 3 * PI / 2, ARC_TOL);
    assert_arc_ends_at_its_end(&p->b[1]);
}

static void test_g3_with_i_j_gives_the_thesis_three_quarter_circle(void **state)
{
    (void)state;
    parsed *p = parse_ok("G0 X83.1 Y-66.9 Z-66.9\nG17 G3 X-66.9 Y-216.9 I-150 J0 F53014.376\n");
    const og_gcode_block *b = &p->b[1];
    assert_int_equal(b->kind, OG_GCODE_ARC);
    assert_point(b->centre_m, -66.9, -66.9, -66.9, OG_TOL(1e-15, 1e-7));
    assert_near(b->radius_m, 0.15, OG_TOL(1e-14, 1e-7));
    assert_near(b->sweep_rad, 1.5 * PI, ARC_TOL);
    assert_point(b->end_m, -66.9, -216.9, -66.9, ARC_TOL);
    assert_rel(b->feed_m_s, 53014.376 / 60000, OG_TOL(1e-15, 1e-6), 0);
}

static void test_r_arcs_positive_short_negative_long_match_the_ijk_form(void **state)
{
    (void)state;
    const char *forms[][2] = {
        {"G0 X10\nG3 X0 Y10 R10 F100\n", "G0 X10\nG3 X0 Y10 I-10 J0 F100\n"},  /* 90 deg */
        {"G0 X10\nG3 X0 Y10 R-10 F100\n", "G0 X10\nG3 X0 Y10 I0 J10 F100\n"},  /* 270 deg */
        {"G0 X10\nG2 X0 Y10 R10 F100\n", "G0 X10\nG2 X0 Y10 I0 J10 F100\n"},   /* -90 deg */
        {"G0 X10\nG2 X0 Y10 R-10 F100\n", "G0 X10\nG2 X0 Y10 I-10 J0 F100\n"}, /* -270 deg */
        {"G0 X10\nG2 X-10 R10 F100\n", "G0 X10\nG2 X-10 I-10 F100\n"},         /* half */
    };
    const double sweeps[] = {PI / 2, 3 * PI / 2, -PI / 2, -3 * PI / 2, -PI};
    for (size_t k = 0; k < sizeof forms / sizeof forms[0]; k++) {
        og_gcode_block r, ijk;
        r = parse_ok(forms[k][0])->b[1];
        ijk = parse_ok(forms[k][1])->b[1];
        assert_near(r.sweep_rad, sweeps[k], OG_TOL(1e-12, 1e-5));
        assert_near(ijk.sweep_rad, sweeps[k], OG_TOL(1e-12, 1e-5));
        assert_near(r.radius_m, ijk.radius_m, OG_TOL(1e-15, 1e-8));
        for (int i = 0; i < 3; i++) {
            assert_near(r.centre_m[i], ijk.centre_m[i], OG_TOL(1e-14, 1e-7));
            assert_near(r.u[i], ijk.u[i], OG_TOL(1e-12, 1e-5));
            assert_near(r.v[i], ijk.v[i], OG_TOL(1e-12, 1e-5));
            assert_near(r.end_m[i], ijk.end_m[i], OG_TOL(1e-14, 1e-7));
        }
        assert_arc_ends_at_its_end(&r);
    }
}

static void test_an_arc_ending_at_its_start_is_a_full_circle(void **state)
{
    (void)state;
    /* Both with the end written out and with no axis words at all. */
    const char *progs[] = {"G0 X10 Y5\nG2 X10 Y5 I-10 F100\n", "G0 X10 Y5\nG2 I-10 F100\n",
                           "G0 X10 Y5\nG91 G2 X0 Y0 I-10 F100\n"};
    for (size_t k = 0; k < 3; k++) {
        parsed *p = parse_ok(progs[k]);
        assert_int_equal(p->n, 2);
        assert_near(p->b[1].sweep_rad, -2 * PI, OG_TOL(1e-15, 1e-6));
        assert_point(p->b[1].end_m, 10, 5, 0, POS_TOL);
    }
    parsed *p = parse_ok("G3 J7 F100\n");
    assert_near(p->b[0].sweep_rad, 2 * PI, OG_TOL(1e-15, 1e-6));
    assert_point(p->b[0].centre_m, 0, 7, 0, POS_TOL);
}

static void test_g18_and_g19_arcs_use_their_offsets_and_right_handed_normals(void **state)
{
    (void)state;
    /* G18 (ZX, normal +y): from x = 10 about the origin, G3 X0 Z-10 is a quarter: rotating +x
     * about +y by +pi/2 gives -z. */
    parsed *p = parse_ok("G0 X10\nG18 G3 X0 Z-10 I-10 K0 F100\n");
    const og_gcode_block *b = &p->b[1];
    assert_int_equal(b->plane, 18);
    assert_point(b->centre_m, 0, 0, 0, POS_TOL);
    assert_near(b->sweep_rad, PI / 2, ARC_TOL);
    assert_arc_ends_at_its_end(b);
    /* G19 (YZ, normal +x): +y about +x by +pi/2 gives +z. */
    p = parse_ok("G0 Y10\nG19 G3 Y0 Z10 J-10 F100\n");
    b = &p->b[1];
    assert_int_equal(b->plane, 19);
    assert_near(b->sweep_rad, PI / 2, ARC_TOL);
    assert_arc_ends_at_its_end(b);
    /* R form in G19, clockwise. */
    p = parse_ok("G0 Y10\nG19 G2 Y0 Z-10 R10 F100\n");
    assert_near(p->b[1].sweep_rad, -PI / 2, ARC_TOL);
    assert_point(p->b[1].centre_m, 0, 0, 0, ARC_TOL);
    /* The plane is modal. */
    p = parse_ok("G18\nG0 X10\nG2 X-10 I-10 F100\n");
    assert_int_equal(p->b[1].plane, 18);
}

static void test_arc_end_slightly_off_the_circle_is_moved_onto_it(void **state)
{
    (void)state;
    /* 0.002 mm off a 10 mm circle: within 0.005 mm, the arc ends on the circle. */
    parsed *p = parse_ok("G0 X10\nG3 X0 Y10.002 I-10 F100\nG1 X5\n");
    assert_near(p->b[1].radius_m, 0.01, ARC_TOL);
    assert_point(p->b[1].end_m, 0, 10, 0, ARC_TOL);
    assert_point(p->b[2].start_m, 0, 10, 0, ARC_TOL);
}

static void test_g4_p_is_a_dwell_in_seconds_at_the_current_position(void **state)
{
    (void)state;
    parsed *p = parse_ok("G0 X5\nG4 P1.25\nG4 P0\n");
    assert_int_equal(p->n, 3);
    assert_int_equal(p->b[1].kind, OG_GCODE_DWELL);
    assert_string_equal(p->b[1].word, "G4");
    assert_near(p->b[1].dwell_s, 1.25, 0);
    assert_point(p->b[1].start_m, 5, 0, 0, POS_TOL);
    assert_point(p->b[1].end_m, 5, 0, 0, POS_TOL);
    assert_near(p->b[2].dwell_s, 0, 0);
}

static void test_g20_reads_inches_and_g21_millimetres_for_axes_offsets_r_and_f(void **state)
{
    (void)state;
    parsed *p = parse_ok("G20 G1 X1 F10\nG2 X3 R1\nG21 G1 X10\n");
    const double tol = OG_TOL(1e-16, 1e-8);
    assert_near(p->b[0].end_m[0], 0.0254, tol);
    assert_near(p->b[0].feed_m_s, 10 * 0.0254 / 60, OG_TOL(1e-17, 1e-9)); /* 10 in/min */
    assert_near(p->b[1].end_m[0], 3 * 0.0254, tol);
    assert_near(p->b[1].radius_m, 0.0254, OG_TOL(1e-15, 1e-8));
    assert_near(p->b[1].sweep_rad, -PI, OG_TOL(1e-12, 1e-5));
    assert_near(p->b[2].end_m[0], 0.010, tol);
    /* F is read as a number and applies in the units in force at the move (RS274/NGC). */
    assert_near(p->b[2].feed_m_s, 10 * 0.001 / 60, OG_TOL(1e-17, 1e-9));
    /* I J K in inches. */
    p = parse_ok("G20\nG3 X-1 I-0.5 F1\n");
    assert_near(p->b[0].centre_m[0], -0.5 * 0.0254, tol);
}

static void test_g91_moves_by_increments_and_g90_to_absolute_points(void **state)
{
    (void)state;
    parsed *p = parse_ok("G0 X10 Y10\nG91 G0 X5 Z-2\nX5\nG90 X1\nG91 G1 Y-1 F50\n");
    assert_point(p->b[1].end_m, 15, 10, -2, POS_TOL);
    assert_point(p->b[2].end_m, 20, 10, -2, POS_TOL);
    assert_point(p->b[3].end_m, 1, 10, -2, POS_TOL);
    assert_point(p->b[4].end_m, 1, 9, -2, POS_TOL);
    /* Arc ends are incremental too; offsets are always relative to the start. */
    p = parse_ok("G0 X10\nG91 G3 X-10 Y10 I-10 F100\n");
    assert_point(p->b[1].end_m, 0, 10, 0, ARC_TOL);
    assert_point(p->b[1].centre_m, 0, 0, 0, POS_TOL);
}

static void test_motion_mode_is_modal_for_blocks_with_coordinates_only(void **state)
{
    (void)state;
    parsed *p = parse_ok("G1 F100\nX1\nF200\nY1\nG0\nZ1\nG2 X3 I1\nX5 I1\n");
    /* G1 alone sets the mode without moving; F alone only sets the feed. */
    assert_int_equal(p->n, 5);
    assert_int_equal(p->b[0].kind, OG_GCODE_LINE);
    assert_string_equal(p->b[0].word, "G1");
    assert_int_equal(p->b[0].line, 2);
    assert_int_equal(p->b[0].column, 1); /* the first axis word */
    assert_int_equal(p->b[1].kind, OG_GCODE_LINE);
    assert_near(p->b[1].feed_m_s, 200.0 / 60000, OG_TOL(1e-17, 1e-9));
    assert_int_equal(p->b[2].kind, OG_GCODE_RAPID);
    assert_int_equal(p->b[3].kind, OG_GCODE_ARC);
    assert_int_equal(p->b[4].kind, OG_GCODE_ARC); /* modal G2 with new axis words */
    assert_string_equal(p->b[4].word, "G2");
    assert_near(p->b[4].sweep_rad, -PI, OG_TOL(1e-12, 1e-5));
}

static void test_g28_goes_to_the_isotropic_pose_by_a_rapid_line(void **state)
{
    (void)state;
    parsed *p = parse_ok("G1 X10 Y-5 Z2 F100\nG28\nX1\n");
    assert_int_equal(p->n, 3);
    assert_int_equal(p->b[1].kind, OG_GCODE_RAPID);
    assert_string_equal(p->b[1].word, "G28");
    assert_point(p->b[1].start_m, 10, -5, 2, POS_TOL);
    assert_point(p->b[1].end_m, 0, 0, 0, 0);
    /* G28 is non-modal: the next coordinates use G1 again. */
    assert_int_equal(p->b[2].kind, OG_GCODE_LINE);
    /* Also in incremental mode. */
    p = parse_ok("G91 G0 X10\nG28\n");
    assert_point(p->b[1].end_m, 0, 0, 0, 0);
}

static void test_m0_is_a_pause_and_m2_m30_end_the_program(void **state)
{
    (void)state;
    parsed *p = parse_ok("G0 X1\nM0\nG0 X2\nM30\n");
    assert_int_equal(p->n, 4);
    assert_int_equal(p->b[1].kind, OG_GCODE_PAUSE);
    assert_string_equal(p->b[1].word, "M0");
    assert_point(p->b[1].start_m, 1, 0, 0, POS_TOL);
    assert_int_equal(p->b[3].kind, OG_GCODE_END);
    assert_string_equal(p->b[3].word, "M30");
    p = parse_ok("M2\n\n(comment after the end)\n;\n");
    assert_int_equal(p->n, 1);
    assert_int_equal(p->b[0].kind, OG_GCODE_END);
    assert_string_equal(p->b[0].word, "M2");
    p = parse_ok("M00\nM02\n");
    assert_int_equal(p->b[0].kind, OG_GCODE_PAUSE);
    assert_int_equal(p->b[1].kind, OG_GCODE_END);
}

static void test_one_line_runs_dwell_then_motion_then_stop(void **state)
{
    (void)state;
    parsed *p = parse_ok("M0 G1 X3 G4 P0.5 F100\nM2 G28\n");
    assert_int_equal(p->n, 5);
    assert_int_equal(p->b[0].kind, OG_GCODE_DWELL);
    assert_point(p->b[0].end_m, 0, 0, 0, 0);
    assert_int_equal(p->b[1].kind, OG_GCODE_LINE);
    assert_int_equal(p->b[2].kind, OG_GCODE_PAUSE);
    assert_point(p->b[2].start_m, 3, 0, 0, POS_TOL);
    assert_int_equal(p->b[3].kind, OG_GCODE_RAPID);
    assert_int_equal(p->b[4].kind, OG_GCODE_END);
    assert_point(p->b[4].start_m, 0, 0, 0, 0);
    for (size_t k = 0; k < 3; k++) {
        assert_int_equal(p->b[k].line, 1);
    }
}

/* ----- b. lexical rules ----- */

static void test_comments_in_parentheses_and_after_semicolons_are_ignored(void **state)
{
    (void)state;
    parsed *p = parse_ok("(header) G0 (mid) X1 (x) Y2 ; Z9 (not read\n; full line\nG0(tight)Z3\n");
    assert_int_equal(p->n, 2);
    assert_point(p->b[0].end_m, 1, 2, 0, POS_TOL);
    assert_point(p->b[1].end_m, 1, 2, 3, POS_TOL);
    /* Comment content is free, including %, # and ;. */
    assert_int_equal(parse_ok("G0 X1 (50% #1 ; [x])\n")->n, 1);
}

static void test_n_words_are_recorded_and_otherwise_ignored(void **state)
{
    (void)state;
    parsed *p = parse_ok("N10 G0 X1\nN0020 G4 P1\nG0 X2\n");
    assert_int_equal(p->b[0].n_word, 10);
    assert_int_equal(p->b[1].n_word, 20);
    assert_int_equal(p->b[2].n_word, -1);
    assert_int_equal(parse_ok("N5\n")->n, 0);
}

static void test_lower_case_spaces_between_words_and_after_letters_number_forms(void **state)
{
    (void)state;
    parsed *p = parse_ok("g0x1y2\ng1 x 3 f 100\n\tG01\tX+.5  Y-0.25 Z5.\nG1.0 X007\n");
    assert_int_equal(p->n, 4);
    assert_point(p->b[0].end_m, 1, 2, 0, POS_TOL);
    assert_int_equal(p->b[1].kind, OG_GCODE_LINE);
    assert_point(p->b[1].end_m, 3, 2, 0, POS_TOL);
    assert_point(p->b[2].end_m, 0.5, -0.25, 5, POS_TOL);
    assert_point(p->b[3].end_m, 7, -0.25, 5, POS_TOL);
    /* Many digits: extra fraction digits are read up to 18 significant ones. */
    p = parse_ok("G0 X1.000000000000000000001 Y-0.000000000000000000000000001\n");
    assert_point(p->b[0].end_m, 1, 0, 0, POS_TOL);
}

static void test_crlf_line_endings_and_a_last_line_without_newline(void **state)
{
    (void)state;
    parsed *p = parse_ok("G0 X1\r\nG0 X2\r\nG0 X3");
    assert_int_equal(p->n, 3);
    assert_int_equal(p->b[2].line, 3);
    assert_point(p->b[2].end_m, 3, 0, 0, POS_TOL);
}

static void
test_percent_delimits_the_program_and_text_after_the_closing_one_is_ignored(void **state)
{
    (void)state;
    parsed *p = parse_ok("\n  %  \nG0 X1\n%\nthis is not G-code #!\n");
    assert_int_equal(p->n, 1);
    assert_int_equal(p->b[0].line, 3);
    assert_int_equal(parse_ok("%\n%\n")->n, 0);
}

static void test_program_starts_at_the_callers_position(void **state)
{
    (void)state;
    const og_real start[3] = {OG_R(0.01), OG_R(-0.02), OG_R(0.03)};
    parsed *p = parse_at("G91 G0 X1\n", start);
    assert_int_equal(p->rc, OG_OK);
    assert_point(p->b[0].start_m, 10, -20, 30, POS_TOL);
    assert_point(p->b[0].end_m, 11, -20, 30, POS_TOL);
    p = parse_at("G90 G3 X0 Y-10 I-10 F100\n", start);
    assert_int_equal(p->rc, OG_OK);
    assert_point(p->b[0].centre_m, 0, -20, 30, POS_TOL);
    assert_point(p->b[0].end_m, 0, -10, 30, ARC_TOL);
    const og_real bad[3] = {0, (og_real)NAN, 0};
    p = parse_at("G0 X1\n", bad);
    assert_int_equal(p->rc, OG_EINVAL);
    assert_int_equal(p->e.line, 0);
    assert_string_equal(p->e.reason, "start position not finite or out of range");
}

/* ----- c. streaming and formatting ----- */

static void test_line_api_keeps_modal_state_and_a_refused_line_changes_nothing(void **state)
{
    (void)state;
    og_gcode_state s;
    og_gcode_block out[OG_GCODE_MAX_PER_LINE];
    og_gcode_error e;
    int n = -1;
    og_gcode_init(&s, NULL, NULL);
    assert_int_equal(s.motion, -1);
    assert_int_equal(s.plane, 17);
    assert_int_equal(og_gcode_line(&s, "G91 G1 X1 F100", 14, 1, out, OG_GCODE_MAX_PER_LINE, &n, &e),
                     OG_OK);
    assert_int_equal(n, 1);
    og_gcode_state before = s;
    /* Refused after the state-changing words were read: nothing of it is kept. */
    assert_int_equal(
        og_gcode_line(&s, "G90 G20 F5 G0 X1 I3", 19, 2, out, OG_GCODE_MAX_PER_LINE, &n, &e),
        OG_EINVAL);
    assert_int_equal(n, 0);
    assert_int_equal(e.line, 2);
    assert_int_equal(e.column, 18);
    assert_memory_equal(&s, &before, sizeof s);
    assert_int_equal(og_gcode_line(&s, "X1", 2, 3, out, OG_GCODE_MAX_PER_LINE, &n, &e), OG_OK);
    assert_near(out[0].end_m[0], 0.002, POS_TOL); /* still G91 G1 in mm */
    /* Not NUL-terminated: only len bytes are read. */
    assert_int_equal(og_gcode_line(&s, "X1 garbage", 2, 4, out, OG_GCODE_MAX_PER_LINE, &n, &e),
                     OG_OK);
    assert_near(out[0].end_m[0], 0.003, POS_TOL);
    /* NULL error pointer is fine; NULL state is not. */
    assert_int_equal(og_gcode_line(&s, "G5", 2, 5, out, OG_GCODE_MAX_PER_LINE, &n, NULL),
                     OG_EINVAL);
    assert_int_equal(og_gcode_line(NULL, "G0", 2, 5, out, OG_GCODE_MAX_PER_LINE, &n, &e),
                     OG_EINVAL);
    assert_int_equal(og_gcode_line(&s, "%", 1, 6, out, OG_GCODE_MAX_PER_LINE, &n, &e), OG_EINVAL);
    assert_string_equal(e.reason, "% must be alone on the first and last lines");
}

static void test_error_format_gives_line_column_and_the_specific_message(void **state)
{
    (void)state;
    char buf[96];
    parsed *p = parse("G0 X1\n\n\n\n\n\nG1 F100 X2 G6 Y3\n");
    assert_int_equal(p->rc, OG_EINVAL);
    assert_int_equal(og_gcode_error_format(&p->e, buf, sizeof buf),
                     strlen("line 7, column 12: unknown G code G6"));
    assert_string_equal(buf, "line 7, column 12: unknown G code G6");
    /* Truncated but terminated. */
    assert_int_equal(og_gcode_error_format(&p->e, buf, 8), 36);
    assert_string_equal(buf, "line 7,");
    og_gcode_error e = {.line = 3, .column = 0, .reason = "x", .detail = ""};
    og_gcode_error_format(&e, buf, sizeof buf);
    assert_string_equal(buf, "line 3: x");
}

static void test_more_blocks_than_the_array_holds_is_refused(void **state)
{
    (void)state;
    og_gcode_block b[2];
    og_gcode_error e;
    size_t n = 7;
    const char *text = "G0 X1\nG0 X2\nG4 P1 G0 X3\n";
    assert_int_equal(og_gcode_parse(text, strlen(text), NULL, NULL, b, 2, &n, &e), OG_EINVAL);
    assert_int_equal(n, 0);
    assert_int_equal(e.line, 3);
    assert_int_equal(e.column, 1);
    assert_string_equal(e.reason, "program too long");
    assert_string_equal(e.detail, "program too long: more than 2 blocks");
    /* No array: the blocks are only counted (the size to allocate). */
    assert_int_equal(og_gcode_parse(text, strlen(text), NULL, NULL, NULL, 0, &n, &e), OG_OK);
    assert_int_equal(n, 4);
    assert_int_equal(og_gcode_parse(NULL, 3, NULL, NULL, b, 2, &n, &e), OG_EINVAL);
    assert_int_equal(og_gcode_parse("", 0, NULL, NULL, NULL, 0, &n, &e), OG_OK);
}

/* ----- d. errors ----- */

static void test_lexical_errors_report_line_column_and_reason(void **state)
{
    (void)state;
    expect_error("G0 X0\nG0 X1 X2\n", 2, 7, "duplicate word", "duplicate word X");
    expect_error("G0 X1.2.3\n", 1, 4, "malformed number", "malformed number X1.2.3");
    expect_error("G0 X\n", 1, 4, "malformed number", "X needs a number");
    expect_error("G0 X Y1\n", 1, 4, "malformed number", "X needs a number");
    expect_error("G0 X-\n", 1, 4, "malformed number", "X needs a number");
    expect_error("G0 Y.\n", 1, 4, "malformed number", "Y needs a number");
    expect_error("G0 X+-1\n", 1, 4, "malformed number", "malformed number X+-1");
    expect_error("G0 X1-2\n", 1, 4, "malformed number", "malformed number X1-2");
    expect_error("G0 X1 0\n", 1, 7, "spaces inside numbers are not allowed", NULL);
    expect_error("G0 X1  .5\n", 1, 8, "spaces inside numbers are not allowed", NULL);
    expect_error("G0 10\n", 1, 4, "spaces inside numbers are not allowed", NULL);
    expect_error("10 G0\n", 1, 1, "number without a word letter", NULL);
    expect_error("G0 X1 -2\n", 1, 7, "number without a word letter", NULL);
    expect_error("G0 X1 (c) 0\n", 1, 11, "number without a word letter", NULL);
    expect_error("G0 X1234567890\n", 1, 4, "value out of range",
                 "value out of range: X1234567890 (at most 9 digits before the point)");
    expect_error("G0 Y-100001\n", 1, 4, "value out of range", NULL);
    expect_error("G0 E1\n", 1, 4, "unsupported word",
                 "unsupported word E: E is an extruder axis: 3D-printer G-code is not "
                 "machine-tool G-code");
    expect_error("G0 X1E5\n", 1, 6, "malformed number",
                 "exponents (1e309) are not G-code numbers: write the digits");
    expect_error("g0 a1000\n", 1, 4, "unsupported word",
                 "unsupported word A: A is an axis this machine does not have (X Y Z only)");
    expect_error("O100 sub\n", 1, 1, "unsupported word",
                 "unsupported word O: O starts an O-word: subroutines, loops and conditions "
                 "are not supported");
    expect_error("G1 X1 Y2 #1\n", 1, 10, "unexpected character",
                 "parameters (#) are not supported");
    expect_error("G0 X[1+2]\n", 1, 4, "malformed number",
                 "X[...]: expressions ([ ]) are not supported");
    expect_error("G0 X#1\n", 1, 4, "malformed number", "X#...: parameters (#) are not supported");
    expect_error("G0 [1]\n", 1, 4, "unexpected character", "expressions ([ ]) are not supported");
    expect_error("/G0 X1\n", 1, 1, "unexpected character", "block delete (/) is not supported");
    expect_error("G0 X1 @\n", 1, 7, "unexpected character", "unexpected character '@'");
    expect_error("G0 X1 \x01\n", 1, 7, "unexpected character", "unexpected byte 0x01");
    {
        const char nul[] = "G0 X1\nG0\0X1\n";
        og_gcode_block b[4];
        og_gcode_error e;
        size_t n;
        assert_int_equal(og_gcode_parse(nul, sizeof nul - 1, NULL, NULL, b, 4, &n, &e), OG_EINVAL);
        assert_int_equal(e.line, 2);
        assert_int_equal(e.column, 3);
        assert_string_equal(e.detail, "unexpected byte 0x00");
    }
    expect_error("G0 X1 (comment\n", 1, 7, "unclosed comment", NULL);
    expect_error("G0 (a (b) c)\n", 1, 7, "nested comment", NULL);
    expect_error("G0 X1 )\n", 1, 7, "comment not opened", NULL);
    expect_error("G0 X1 %\n", 1, 7, "% must be alone on the first and last lines", NULL);
    expect_error("G0 X1\n %\n", 2, 2, "% must be alone on the first and last lines", NULL);
    expect_error("(c)\n%\nG0 X1\n%\n", 2, 1, "% must be alone on the first and last lines", NULL);
    expect_error("%\nG0 X1\n", 1, 1, "program opened with % is not closed", NULL);
    expect_error("G0 X1 N5\n", 1, 7, "N word must come first", NULL);
    expect_error("N1 N2 G0\n", 1, 4, "N word must come first", NULL);
    expect_error("N1.5 G0\n", 1, 1, "N must be an integer >= 0", NULL);
    expect_error("N-1 G0\n", 1, 1, "N must be an integer >= 0", NULL);
    expect_error("N123456789 G0\n", 1, 1, "value out of range", NULL);
}

static void test_code_and_word_errors_report_line_column_and_reason(void **state)
{
    (void)state;
    expect_error("G0 X0\nG6 X1\n", 2, 1, "unknown G code", "unknown G code G6");
    expect_error("G0 X0\nG5 X1\n", 2, 1, "unsupported feature",
                 "G5: splines (G5, G5.1, G5.2) are not supported");
    expect_error("G17.2\n", 1, 1, "unknown G code", "unknown G code G17.2");
    expect_error("G17.1\n", 1, 1, "unsupported feature",
                 "G17.1: the planes G17.1, G18.1, G19.1 are not supported");
    expect_error("G1.5 X1\n", 1, 1, "unknown G code", "unknown G code G1.5");
    expect_error("G-1\n", 1, 1, "unknown G code", "unknown G code G-1");
    expect_error("G 66\n", 1, 1, "unknown G code", "unknown G code G 66");
    expect_error("M98\n", 1, 1, "unknown M code", "unknown M code M98");
    expect_error("M104 S200\n", 1, 1, "unsupported feature",
                 "M104: 3D-printer M codes (extruder, temperatures, fans, motors off) are not "
                 "machine-tool G-code");
    expect_error("G0 X1 M97\n", 1, 7, "unknown M code", "unknown M code M97");
    expect_error("G0 G1 X1\n", 1, 4, "two codes of the same modal group",
                 "G1 conflicts with G0 (same modal group)");
    expect_error("G1 g01 X1\n", 1, 4, "two codes of the same modal group",
                 "G01 conflicts with G1 (same modal group)");
    expect_error("G17 G18\n", 1, 5, "two codes of the same modal group", NULL);
    expect_error("G20 G21\n", 1, 5, "two codes of the same modal group", NULL);
    expect_error("G90 G91\n", 1, 5, "two codes of the same modal group", NULL);
    expect_error("G4 P1 G28\n", 1, 7, "two codes of the same modal group", NULL);
    expect_error("M0 M2\n", 1, 4, "two codes of the same modal group",
                 "M2 conflicts with M0 (same modal group)");
    expect_error("G1 X1 F0\n", 1, 7, "F must be > 0", NULL);
    expect_error("G1 X1 F-5\n", 1, 7, "F must be > 0", NULL);
    expect_error("G1 X1 F20000000\n", 1, 7, "value out of range", NULL);
    expect_error("G1.05 X1\n", 1, 1, "unknown G code", "unknown G code G1.05");
    expect_error("G4 P-1\n", 1, 4, "P must be >= 0", NULL);
    expect_error("G4 P100001\n", 1, 4, "value out of range", NULL);
    expect_error("G0 X1\nG4\n", 2, 1, "G4 needs P", NULL);
    expect_error("G0 X1 P2\n", 1, 7, "word not used by any command of the line",
                 "P word unused: P goes with G4, G10, G64, G82, G2/G3");
    expect_error("G1 X1\n", 1, 1, "feed rate F not set", "G1 needs a feed rate F");
    expect_error("G3 I1\n", 1, 1, "feed rate F not set", "G3 needs a feed rate F");
    expect_error("X1\n", 1, 1, "axis words without a motion mode",
                 "axis words without a motion mode (G0 G1 G2 G3)");
    expect_error("G4 P1 Z1\n", 1, 7, "axis words without a motion mode", NULL);
    expect_error("G0 X1 I2\n", 1, 7, "I, J, K and R need a G2 or G3 move",
                 "I word without a G2/G3 move or canned cycle");
    expect_error("G2 F100 X2 I1\nR3\n", 2, 1, "I, J, K and R need a G2 or G3 move",
                 "R word without a G2/G3 move or canned cycle");
    expect_error("G17 K1 J2\n", 1, 5, "I, J, K and R need a G2 or G3 move",
                 "K word without a G2/G3 move or canned cycle");
    expect_error("G2 F100 G28 I1\n", 1, 1, "a motion and G10, G28, G43.1 or G92 on one line",
                 "G2 and G28 on one line: a line takes one of them");
    expect_error("G20 G0 X99999\n", 1, 8, "value out of range",
                 "position out of range on X: more than 1000 m from the machine origin");
    expect_error("G91 G0 X90000\nX90000\nX90000\nX90000\nX90000\nX90000\nX90000\nX90000\nX90000"
                 "\nX90000\nX90000\nX90000\n",
                 12, 1, "value out of range",
                 "position out of range on X: more than 1000 m from the machine origin");
}

static void test_arc_errors_report_line_column_and_reason(void **state)
{
    (void)state;
    expect_error("F100 G2 X1\n", 1, 6, "arc needs its offsets or R", "G2 needs I, J (G17) or R");
    expect_error("F100 G18 G3 X1\n", 1, 10, "arc needs its offsets or R",
                 "G3 needs I, K (G18) or R");
    expect_error("F100 G19\nG2 Y1\n", 2, 1, "arc needs its offsets or R",
                 "G2 needs J, K (G19) or R");
    expect_error("F100 G2\n", 1, 6, "arc needs its offsets or R", NULL);
    expect_error("F100 G2 X1 I1 K1\n", 1, 15, "offset along the plane normal",
                 "K word not allowed with G17");
    expect_error("F100 G18 G2 X1 I1 J1\n", 1, 19, "offset along the plane normal",
                 "J word not allowed with G18");
    expect_error("F100 G19 G2 Y1 I1 J1\n", 1, 16, "offset along the plane normal",
                 "I word not allowed with G19");
    expect_error("F100 G2 X2 I1 R1\n", 1, 15, "R and I, J, K in one arc", NULL);
    expect_error("F100 G2 X2 Z1 I1 P0\n", 1, 18, "P (turns) must be a whole number from 1 to 1000",
                 NULL);
    expect_error("F100 G2 X2 Z1 I1 P1.5\n", 1, 18,
                 "P (turns) must be a whole number from 1 to 1000", NULL);
    expect_error("F100 G2 X10 R2\n", 1, 13, "R arc: endpoint too far for the radius", NULL);
    expect_error("F100 G2 R2\n", 1, 9, "R arc: endpoint equal to the start", NULL);
    expect_error("F100 G2 X1 Y1 R0.0001\n", 1, 15, "arc radius too small", NULL);
    expect_error("F100 G2 X0.0001 I0.0005\n", 1, 17, "arc radius too small", NULL);
    expect_error("F100 G2 X1 I2\n", 1, 6, "arc endpoint not on the circle", NULL);
    expect_error("G0 X10\nF100 G3 X0 Y10.02 I-10\n", 2, 6, "arc endpoint not on the circle", NULL);
    expect_error("G0 X10\nG2 F100 X-10 I-10\nX10 I5\n", 3, 1, "arc endpoint not on the circle",
                 NULL);
}

static void test_nothing_may_follow_m2_or_m30_but_blank_and_comment_lines(void **state)
{
    (void)state;
    expect_error("G0 X1\nM30\nG0 X2\n", 3, 1, "M2 and M30 must be last", "M30 must be last");
    expect_error("M2\n\n(fine)\n  N10\n", 4, 3, "M2 and M30 must be last", "M2 must be last");
    expect_error("M30\nM30\n", 2, 1, "M2 and M30 must be last", "M30 must be last");
    /* In one line, the stop comes after the motion. */
    assert_int_equal(parse_ok("G0 X1 M30\n")->n, 2);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_empty_blank_and_comment_only_programs_give_no_blocks),
        cmocka_unit_test(test_g0_is_a_rapid_straight_move_to_the_programmed_point_in_mm),
        cmocka_unit_test(test_g1_is_a_line_at_the_feed_f_in_mm_per_min_converted_to_m_per_s),
        cmocka_unit_test(test_g2_with_i_j_is_a_clockwise_arc_about_the_offset_centre),
        cmocka_unit_test(test_g3_with_i_j_gives_the_thesis_three_quarter_circle),
        cmocka_unit_test(test_r_arcs_positive_short_negative_long_match_the_ijk_form),
        cmocka_unit_test(test_an_arc_ending_at_its_start_is_a_full_circle),
        cmocka_unit_test(test_g18_and_g19_arcs_use_their_offsets_and_right_handed_normals),
        cmocka_unit_test(test_arc_end_slightly_off_the_circle_is_moved_onto_it),
        cmocka_unit_test(test_g4_p_is_a_dwell_in_seconds_at_the_current_position),
        cmocka_unit_test(test_g20_reads_inches_and_g21_millimetres_for_axes_offsets_r_and_f),
        cmocka_unit_test(test_g91_moves_by_increments_and_g90_to_absolute_points),
        cmocka_unit_test(test_motion_mode_is_modal_for_blocks_with_coordinates_only),
        cmocka_unit_test(test_g28_goes_to_the_isotropic_pose_by_a_rapid_line),
        cmocka_unit_test(test_m0_is_a_pause_and_m2_m30_end_the_program),
        cmocka_unit_test(test_one_line_runs_dwell_then_motion_then_stop),
        cmocka_unit_test(test_comments_in_parentheses_and_after_semicolons_are_ignored),
        cmocka_unit_test(test_n_words_are_recorded_and_otherwise_ignored),
        cmocka_unit_test(test_lower_case_spaces_between_words_and_after_letters_number_forms),
        cmocka_unit_test(test_crlf_line_endings_and_a_last_line_without_newline),
        cmocka_unit_test(
            test_percent_delimits_the_program_and_text_after_the_closing_one_is_ignored),
        cmocka_unit_test(test_program_starts_at_the_callers_position),
        cmocka_unit_test(test_line_api_keeps_modal_state_and_a_refused_line_changes_nothing),
        cmocka_unit_test(test_error_format_gives_line_column_and_the_specific_message),
        cmocka_unit_test(test_more_blocks_than_the_array_holds_is_refused),
        cmocka_unit_test(test_lexical_errors_report_line_column_and_reason),
        cmocka_unit_test(test_code_and_word_errors_report_line_column_and_reason),
        cmocka_unit_test(test_arc_errors_report_line_column_and_reason),
        cmocka_unit_test(test_nothing_may_follow_m2_or_m30_but_blank_and_comment_lines),
    };
    return cmocka_run_group_tests_name("gcode", tests, NULL, NULL);
}
