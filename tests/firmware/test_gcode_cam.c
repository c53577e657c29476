/* test_gcode_cam.c - the interpreter on the words CAM post-processors write (LinuxCNC's
 * semantics): work offsets (G54..G59.3, G10 L2/L20, G92 family, G53), tools (T, M6, G43 H,
 * G43.1, G49), spindle and coolant, path control, helical arcs and turns, canned cycles (G81 G82
 * G83 G73, G98 G99, L), G28 through a point, line ends and the byte order mark, the minimum
 * feed, and the refusals that name the feature. Expected points are written out by hand from
 * the rules (machine = program + work offset + G92 + tool length), not computed by the code. */
#include "og_test.h"

#include "firmware/gcode.h"
#include "firmware/gcode_expr.h"
#include "firmware/gcode_flow.h"

#include <math.h>
#include <string.h>

#define PI 3.14159265358979323846
#define CAP 256
/* Positions: mm parsed then divided by 1000, plus offsets (float: ~1 ulp of 0.3 m). */
#define POS_TOL OG_TOL(1e-12, 3e-7)

typedef struct parsed {
    int rc;
    size_t n;
    og_gcode_block b[CAP];
    og_gcode_error e;
} parsed;

static parsed *parse_with(const char *text, const og_gcode_setup *setup)
{
    static parsed p;
    memset(&p, 0, sizeof p);
    p.rc = og_gcode_parse(text, strlen(text), NULL, setup, p.b, CAP, &p.n, &p.e);
    if (p.rc != OG_OK) {
        char msg[200];
        og_gcode_error_format(&p.e, msg, sizeof msg);
        print_message("parse: %s\n", msg);
    }
    return &p;
}

static parsed *ok_with(const char *text, const og_gcode_setup *setup)
{
    parsed *p = parse_with(text, setup);
    assert_int_equal(p->rc, OG_OK);
    return p;
}

/* Refused at (line, column) with the reason, and a detail containing part (when not NULL). */
static void refused_with(const char *text, const og_gcode_setup *setup, int line, int column,
                         const char *reason, const char *part)
{
    parsed *p = parse_with(text, setup);
    assert_int_equal(p->rc, OG_EINVAL);
    assert_int_equal(p->n, 0);
    if (p->e.line != line || p->e.column != column || strcmp(p->e.reason, reason) != 0 ||
        (part != NULL && strstr(p->e.detail, part) == NULL)) {
        print_error("\"%s\": line %d column %d reason \"%s\" detail \"%s\"; expected %d %d \"%s\" "
                    "\"%s\"\n",
                    text, p->e.line, p->e.column, p->e.reason, p->e.detail, line, column, reason,
                    part != NULL ? part : "");
        fail();
    }
}

static void assert_point(const og_real p[3], double x_mm, double y_mm, double z_mm)
{
    assert_near(p[0], x_mm / 1000, POS_TOL);
    assert_near(p[1], y_mm / 1000, POS_TOL);
    assert_near(p[2], z_mm / 1000, POS_TOL);
}

static og_gcode_setup setup_with_offsets(void)
{
    og_gcode_setup s;
    og_gcode_setup_defaults(&s);
    for (int c = 0; c < OG_GCODE_N_COORD; c++) {
        s.work_offset_m[c][0] = (og_real)(-0.010 * (c + 1)); /* G54 -10 mm, G55 -20 mm, ... */
        s.work_offset_m[c][1] = (og_real)0.005;
        s.work_offset_m[c][2] = (og_real)-0.100;
    }
    return s;
}

static const og_gcode_tool tools[2] = {{1, (og_real)0.050, (og_real)0.006},
                                       {7, (og_real)0.0625, (og_real)0.003}};

/* G54..G59.3 select their offsets; G10 L2 sets one (P0 = the active one), G10 L20 makes the
 * current point the given coordinates; G0 in each lands at program + offset. */
static void test_work_offsets_g54_to_g59_3_and_g10_l2_l20_shift_the_machine_point(void **state)
{
    (void)state;
    og_gcode_setup s = setup_with_offsets();
    parsed *p = ok_with("G54 G0 X1 Y2 Z3\n"
                        "G55 X1\n"
                        "G59.3 X1\n"
                        "G10 L2 P2 X-7 Y0 Z0\n"
                        "G55 X1 Y2 Z3\n"
                        "G10 L20 P0 X0 Y0 Z0\n"
                        "G0 X5 Y6 Z7\n"
                        "G54 X0 Y0 Z0\n",
                        &s);
    assert_int_equal(p->n, 6);
    assert_point(p->b[0].end_m, 1 - 10, 2 + 5, 3 - 100);
    assert_point(p->b[0].offset_m, -10, 5, -100);
    assert_point(p->b[1].end_m, 1 - 20, 2 + 5, 3 - 100);
    assert_point(p->b[2].end_m, 1 - 90, 2 + 5, 3 - 100);
    /* G10 L2 P2: G55's offset is (-7, 0, 0) from then on. */
    assert_point(p->b[3].end_m, 1 - 7, 2, 3);
    /* G10 L20 P0 at (-6, 2, 3): this point is G55's origin now. */
    assert_point(p->b[4].end_m, 5 - 6, 6 + 2, 7 + 3);
    /* G54 unchanged by both. */
    assert_point(p->b[5].end_m, -10, 5, -100);
    assert_int_equal(p->b[5].line, 8);
}

/* G92 makes the current point the given coordinates (a G92 offset on top of G54); G92.2
 * suspends it, G92.3 restores it, G92.1 clears it. */
static void test_g92_family_sets_suspends_restores_and_clears_the_offset(void **state)
{
    (void)state;
    og_gcode_setup s = setup_with_offsets();
    parsed *p = ok_with("G0 X10 Y0 Z0\n" /* machine (0, 5, -100) */
                        "G92 X0\n"       /* program x 0 here: G92 x = 10 mm */
                        "G0 X1\n"        /* machine x = 1 - 10 + 10 = 1 */
                        "G92.2\n"
                        "G0 X1\n" /* -9 */
                        "G92.3\n"
                        "G0 X2\n" /* 2 */
                        "G92.1\n"
                        "G0 X3\n", /* -7 */
                        &s);
    assert_int_equal(p->n, 5);
    assert_point(p->b[0].end_m, 0, 5, -100);
    assert_point(p->b[1].end_m, 1, 5, -100);
    assert_point(p->b[2].end_m, -9, 5, -100);
    assert_point(p->b[3].end_m, 2, 5, -100);
    assert_point(p->b[4].end_m, -7, 5, -100);
    refused_with("G92\n", &s, 1, 1, "axis words without a motion mode",
                 "G92 needs at least one axis word");
}

/* G53: machine coordinates for its block only, G0 or G1 in G90; the offsets come back after. */
static void test_g53_moves_in_machine_coordinates_for_one_block(void **state)
{
    (void)state;
    og_gcode_setup s = setup_with_offsets();
    parsed *p = ok_with("G0 X0 Y0 Z0\nG53 G0 Z-20\nX4\nG53 G1 X-30 F100\n", &s);
    assert_int_equal(p->n, 4);
    assert_point(p->b[1].end_m, -10, 5, -20);
    assert_point(p->b[2].end_m, 4 - 10, 5, -20);
    assert_point(p->b[3].end_m, -30, 5, -20);
    refused_with("G53 G2 X1 I1 F100\n", &s, 1, 1, "G53 needs G0 or G1 and G90", NULL);
    refused_with("G91 G53 G0 X1\n", &s, 1, 5, "G53 needs G0 or G1 and G90", NULL);
    refused_with("G53\n", &s, 1, 1, "G53 needs G0 or G1 and G90", NULL);
}

/* T selects, M6 pauses for the operator and loads it; G43 H adds the table's length along +z
 * (the spindle point above the tool tip), G43 alone the loaded tool's, G43.1 the given
 * offsets, G49 none; a tool missing from the table is refused, naming it. */
static void test_tool_length_offsets_and_the_tool_change_pause(void **state)
{
    (void)state;
    og_gcode_setup s;
    og_gcode_setup_defaults(&s);
    s.tools = tools;
    s.n_tools = 2;
    parsed *p = ok_with("T7 M6\n"
                        "G43 H7 G0 X0 Y0 Z10\n"
                        "G43 Z10\n"    /* H: the loaded tool 7 */
                        "G43 H1 Z10\n" /* tool 1 */
                        "G43.1 Z5\n"   /* a dynamic offset of 5 mm */
                        "G0 Z10\n"
                        "G49 Z10\n",
                        &s);
    assert_int_equal(p->n, 6);
    assert_int_equal(p->b[0].kind, OG_GCODE_PAUSE);
    assert_string_equal(p->b[0].word, "M6");
    assert_int_equal(p->b[0].aux.tool, 7);
    assert_int_equal(p->b[1].aux.tool, 7);
    assert_point(p->b[1].end_m, 0, 0, 10 + 62.5);
    assert_point(p->b[2].end_m, 0, 0, 10 + 62.5);
    assert_point(p->b[3].end_m, 0, 0, 10 + 50);
    assert_point(p->b[4].end_m, 0, 0, 10 + 5);
    assert_point(p->b[5].end_m, 0, 0, 10);
    refused_with("T3\n", &s, 1, 1, "tool not in the tool table", "T3: tool 3 is not in the tool");
    refused_with("G43 H3 Z1\n", &s, 1, 5, "tool not in the tool table", "H3: tool 3");
    refused_with("M6\n", &s, 1, 1, "tool not in the tool table", "M6 without a tool selected");
    og_gcode_setup none;
    og_gcode_setup_defaults(&none);
    refused_with("G43 H1 G0 Z1\n", &none, 1, 5, "tool not in the tool table",
                 "no tool table is set up");
    /* H0, and no table needed for T and M6 alone. */
    p = ok_with("T5 M6 G43 H0 G0 Z1\n", &none);
    assert_point(p->b[1].end_m, 0, 0, 1);
}

/* M3/M4/M5 with S and M7/M8/M9 are recorded in every block after them (external spindle); with
 * none they are refused, saying so; M5 and M9 are always fine. */
static void test_spindle_and_coolant_are_recorded_and_refused_without_a_spindle(void **state)
{
    (void)state;
    parsed *p = ok_with("S12000 M3 M8\nG0 X1\nM7\nG0 X2\nM4 S500 M9\nG0 X3\nM5\nG0 X4\n", NULL);
    assert_int_equal(p->n, 4);
    assert_int_equal(p->b[0].aux.spindle, 3);
    assert_near(p->b[0].aux.spindle_rpm, 12000, 0);
    assert_int_equal(p->b[0].aux.coolant, OG_GCODE_FLOOD);
    assert_int_equal(p->b[1].aux.coolant, OG_GCODE_FLOOD | OG_GCODE_MIST);
    assert_int_equal(p->b[2].aux.spindle, 4);
    assert_near(p->b[2].aux.spindle_rpm, 500, 0);
    assert_int_equal(p->b[2].aux.coolant, 0);
    assert_int_equal(p->b[3].aux.spindle, 0);
    p = ok_with("M7 M8 G0 X1\n", NULL);
    assert_int_equal(p->b[0].aux.coolant, OG_GCODE_FLOOD | OG_GCODE_MIST);
    og_gcode_setup none;
    og_gcode_setup_defaults(&none);
    none.spindle_external = 0;
    refused_with("G0 X1\nS1000 M3\n", &none, 2, 7, "no spindle driven",
                 "M3: this controller drives no spindle");
    refused_with("M8\n", &none, 1, 1, "no spindle driven", "M8: this controller");
    p = ok_with("S1000 M5 M9 G0 X1\n", &none);
    assert_int_equal(p->b[0].aux.spindle, 0);
    refused_with("M3 M4\n", NULL, 1, 4, "two codes of the same modal group", NULL);
}

/* G61, G61.1 and G64 P Q are recorded (P, Q in program units); the preamble every post writes
 * is accepted and changes nothing else. */
static void test_preamble_and_path_control_words_are_accepted_and_recorded(void **state)
{
    (void)state;
    parsed *p = ok_with("G17 G21 G90 G94 G64 G40 G49 G54 G80 G97 G98 G91.1 M5 M9\n"
                        "G0 X1\n"
                        "G64 P0.01 Q0.02\n"
                        "G0 X2\n"
                        "G20 G64 P0.001\n"
                        "G0 X0.1\n"
                        "G61.1\n"
                        "G0 X0.2\n"
                        "G61 G0 X0\n",
                        NULL);
    assert_int_equal(p->n, 5);
    assert_point(p->b[0].end_m, 1, 0, 0);
    assert_int_equal(p->b[0].aux.path_mode, 64);
    assert_near(p->b[0].aux.blend_tol_m, 0, 0);
    assert_near(p->b[1].aux.blend_tol_m, 1e-5, OG_TOL(1e-18, 1e-11));
    assert_near(p->b[1].aux.naive_tol_m, 2e-5, OG_TOL(1e-18, 1e-11));
    assert_near(p->b[2].aux.blend_tol_m, 2.54e-5, OG_TOL(1e-18, 1e-11));
    assert_int_equal(p->b[3].aux.path_mode, 611);
    assert_int_equal(p->b[4].aux.path_mode, 61);
    refused_with("G93 G1 X1 F1\n", NULL, 1, 1, "unsupported feature", "inverse-time feed (G93)");
    refused_with("G95\n", NULL, 1, 1, "unsupported feature", "feed per revolution (G95)");
    refused_with("G96 S100\n", NULL, 1, 1, "unsupported feature", "constant surface speed");
    refused_with("G41 D1\n", NULL, 1, 1, "unsupported feature", "cutter radius compensation");
    refused_with("G1 X1 D3 F1\n", NULL, 1, 7, "unsupported word", "D word: cutter radius");
}

/* A helix: G2/G3 with the third axis gives helix_m along the plane normal; P turns add full
 * circles to the sweep; the end is the programmed one. */
static void test_helical_arcs_and_p_turns_give_the_axial_move_and_sweep(void **state)
{
    (void)state;
    parsed *p = ok_with("G0 X10 Y0 Z5\n"
                        "G3 X-10 Y0 Z3 I-10 J0 F600\n" /* half turn, down 2 mm */
                        "G2 X-10 Y0 Z0 I10 P3\n"       /* 3 full turns, down 3 mm */
                        "G18 G2 X0 Y2 Z-10 I0 K-10\n", /* ZX plane: normal y, 3/4 turn */
                        NULL);
    assert_int_equal(p->n, 4);
    const og_gcode_block *h = &p->b[1];
    assert_int_equal(h->kind, OG_GCODE_ARC);
    assert_near(h->sweep_rad, PI, OG_TOL(1e-12, 2e-6));
    assert_near(h->helix_m, -0.002, POS_TOL);
    assert_near(h->radius_m, 0.010, POS_TOL);
    assert_point(h->end_m, -10, 0, 3);
    assert_near(p->b[2].sweep_rad, -6 * PI, OG_TOL(1e-12, 1e-5));
    assert_near(p->b[2].helix_m, -0.003, POS_TOL);
    assert_point(p->b[2].end_m, -10, 0, 0);
    assert_near(p->b[3].helix_m, 0.002, POS_TOL);
    /* From +z to +x about the centre, clockwise about +y: three quarters of a turn. */
    assert_near(p->b[3].sweep_rad, -1.5 * PI, OG_TOL(1e-12, 2e-6));
    /* A planar arc has none; a zero offset along the normal (FreeCAD's K0) says nothing. */
    p = ok_with("G0 X10\nG3 X-10 I-10 K0 F600\n", NULL);
    assert_near(p->b[1].helix_m, 0, 0);
    refused_with("G0 X10\nG3 X-10 I-10 K1 F600\n", NULL, 2, 14, "offset along the plane normal",
                 "K word not allowed with G17");
}

/* Canned cycles as LinuxCNC runs them, drilling along -z in G17: from above R, rapid over the
 * hole, rapid to R, feed to Z (G82: dwell P; G83: pecks of Q with a retract to R, back down to
 * 0.254 mm above the last depth; G73: pecks with a 0.254 mm retract), rapid back to the start
 * level (G98) or to R (G99). Modal: the next line with X Y drills again. */
static void test_canned_cycles_expand_into_rapids_feeds_and_dwells(void **state)
{
    (void)state;
    parsed *p = ok_with("G0 X0 Y0 Z10\n"
                        "G98 G81 X5 Y6 R2 Z-3 F120\n"
                        "X7\n"
                        "G80\n",
                        NULL);
    /* rapid + (rapid XY, rapid R, feed Z, rapid back) x 2 */
    assert_int_equal(p->n, 9);
    assert_int_equal(p->b[1].kind, OG_GCODE_RAPID);
    assert_point(p->b[1].end_m, 5, 6, 10);
    assert_point(p->b[2].end_m, 5, 6, 2);
    assert_int_equal(p->b[3].kind, OG_GCODE_LINE);
    assert_point(p->b[3].end_m, 5, 6, -3);
    assert_near(p->b[3].feed_m_s, 0.002, OG_TOL(1e-15, 1e-9));
    assert_point(p->b[4].end_m, 5, 6, 10); /* G98: the level before the series */
    assert_string_equal(p->b[4].word, "G81");
    assert_point(p->b[5].end_m, 7, 6, 10);
    assert_point(p->b[8].end_m, 7, 6, 10);
    assert_int_equal(p->b[8].line, 3);

    /* G99 to R, G82's dwell, G91 with L: three holes 10 mm apart, R and Z relative. */
    p = ok_with("G0 X0 Y0 Z10\nG99 G82 X1 Y1 R2 Z-5 P0.5 F100\nG91 X10 L3 R-8 Z-5\n", NULL);
    assert_int_equal(p->b[4].kind, OG_GCODE_DWELL);
    assert_near(p->b[4].dwell_s, 0.5, 0);
    assert_point(p->b[5].end_m, 1, 1, 2); /* G99: R */
    /* G91: R -8 from z = 2 is -6, Z -5 from R is -11; x 11, 21, 31; G82 modal: each hole
     * rapid, rapid, feed, dwell, rapid. */
    assert_point(p->b[6].end_m, 11, 1, 2);
    assert_point(p->b[7].end_m, 11, 1, -6);
    assert_point(p->b[8].end_m, 11, 1, -11);
    assert_int_equal(p->b[9].kind, OG_GCODE_DWELL);
    assert_point(p->b[10].end_m, 11, 1, -6);
    assert_point(p->b[16].end_m, 31, 1, -6);
    assert_point(p->b[18].end_m, 31, 1, -11);
    assert_int_equal(p->n, 21);

    /* G83: 3 pecks of 2 mm from R 1 to Z -5: feed -1, up 1, down to -0.746, feed -3, up,
     * down -2.746, feed -5, back. */
    p = ok_with("G0 X0 Y0 Z10\nG83 R1 Z-5 Q2 F100\n", NULL);
    const double z83[] = {10, 1, -1, 1, -1 + 0.254, -3, 1, -3 + 0.254, -5, 10};
    const int k83[] = {OG_GCODE_RAPID, OG_GCODE_RAPID, OG_GCODE_LINE,  OG_GCODE_RAPID,
                       OG_GCODE_RAPID, OG_GCODE_LINE,  OG_GCODE_RAPID, OG_GCODE_RAPID,
                       OG_GCODE_LINE,  OG_GCODE_RAPID};
    assert_int_equal(p->n, 1 + 10);
    for (int k = 0; k < 10; k++) {
        assert_int_equal(p->b[1 + k].kind, k83[k]);
        assert_point(p->b[1 + k].end_m, 0, 0, z83[k]);
    }
    /* G73: feed -1, up 0.254, feed -3, up, feed -5, back. */
    p = ok_with("G0 X0 Y0 Z10\nG73 R1 Z-5 Q2 F100\n", NULL);
    const double z73[] = {10, 1, -1, -1 + 0.254, -3, -3 + 0.254, -5, 10};
    assert_int_equal(p->n, 1 + 8);
    for (int k = 0; k < 8; k++) {
        assert_point(p->b[1 + k].end_m, 0, 0, z73[k]);
    }
    /* Below R: up to R first. */
    p = ok_with("G0 X0 Y0 Z-1\nG81 X3 R2 Z-4 F100\n", NULL);
    assert_point(p->b[1].end_m, 0, 0, 2);
    assert_point(p->b[2].end_m, 3, 0, 2);

    refused_with("G81 X1 Z-1 F100\n", NULL, 1, 1, "canned cycle parameters", "G81 needs R and Z");
    refused_with("G83 X1 R1 Z-1 F100\n", NULL, 1, 1, "canned cycle parameters", "needs Q");
    refused_with("G81 X1 R1 Z2 F100\n", NULL, 1, 1, "canned cycle parameters",
                 "must be below the retract level R");
    refused_with("G81 X1 R1 Z-2\n", NULL, 1, 1, "feed rate F not set", "G81 needs a feed");
    refused_with("G81 X1 R1 Z-2 F100 L0\n", NULL, 1, 20, "canned cycle parameters", "L (repeats)");
    refused_with("G80 X1\n", NULL, 1, 5, "axis words without a motion mode", "G80 cancels");
    refused_with("G84 X1 R1 Z-2 F100\n", NULL, 1, 1, "unsupported feature", "tapping");
    /* Fanuc posts' safety line: G80 beside G0 cancels the cycle, G0 is the mode. */
    p = ok_with("G81 X1 R1 Z-2 F100\nG0 G17 G40 G49 G80 G90 X5\nY5\n", NULL);
    assert_point(p->b[p->n - 1].end_m, 5, 5, 1);
    assert_int_equal(p->b[p->n - 1].kind, OG_GCODE_RAPID);
    refused_with("G80 G81 X1 R1 Z-2 F100\n", NULL, 1, 5, "two codes of the same modal group",
                 "G81 conflicts with G80");
}

/* G28 with axis words: a rapid to that point (program coordinates), then those axes home to
 * the isotropic pose; "G28 G91 Z0" lifts z home from where it is. */
static void test_g28_goes_through_the_given_point_and_homes_its_axes(void **state)
{
    (void)state;
    parsed *p = ok_with("G0 X10 Y20 Z-30\nG28 G91 Z0\nG90 G28 X5\nG28\n", NULL);
    assert_int_equal(p->n, 6);
    assert_point(p->b[1].end_m, 10, 20, -30);
    assert_point(p->b[2].end_m, 10, 20, 0);
    assert_point(p->b[3].end_m, 5, 20, 0);
    assert_point(p->b[4].end_m, 0, 20, 0);
    assert_point(p->b[5].end_m, 0, 0, 0);
}

/* LF, CR LF and a lone CR each end a line (a CR never merges two lines); a UTF-8 byte order
 * mark is skipped; comments may hold any bytes. */
static void test_line_ends_and_the_byte_order_mark(void **state)
{
    (void)state;
    parsed *p = ok_with("G0 X10\rY10\r\nZ10\n(\xc3\xa9t\xc3\xa9)X1", NULL);
    assert_int_equal(p->n, 4);
    assert_point(p->b[0].end_m, 10, 0, 0);
    assert_point(p->b[1].end_m, 10, 10, 0);
    assert_int_equal(p->b[1].line, 2);
    assert_int_equal(p->b[2].line, 3);
    assert_int_equal(p->b[3].line, 4);
    p = ok_with("\xef\xbb\xbfG0 X1\n", NULL);
    assert_int_equal(p->n, 1);
    refused_with("G0 X1\n\xef\xbb\xbfG0 X2\n", NULL, 2, 1, "unexpected character",
                 "unexpected byte 0xef (not ASCII");
}

/* A feed below the setup's minimum is refused with both figures; the F word's column. */
static void test_a_feed_below_the_minimum_is_refused_with_the_figure(void **state)
{
    (void)state;
    og_gcode_setup s;
    og_gcode_setup_defaults(&s);
    s.min_feed_m_s = (og_real)(1.0 / 60000.0); /* 1 mm/min */
    refused_with("G1 X1 F0.000000001\n", &s, 1, 7, "feed below the minimum",
                 "G1 feed F0.000000001 is below the minimum 1 mm/min");
    refused_with("G20 G1 X1 F0.01\n", &s, 1, 11, "feed below the minimum",
                 "G1 feed F0.01 (0.254 mm/min) is below the minimum 1 mm/min");
    refused_with("G1 X1 F0.5\nX2\n", &s, 1, 7, "feed below the minimum", NULL);
    ok_with("G1 X1 F1\n", &s);
    refused_with("G1 X1 F99999999\n", NULL, 1, 7, "value out of range",
                 "F99999999 out of range: |F| is at most 10000000 (units per minute)");
}

/* The features this dialect leaves out name themselves and where they are. */
static void test_unsupported_features_name_themselves(void **state)
{
    (void)state;
    refused_with("G0 X1\nO100 sub\n", NULL, 2, 1, "unsupported word", "O-word");
    refused_with("G0 X1 A20\n", NULL, 1, 7, "unsupported word", "X Y Z only");
    refused_with("M60\n", NULL, 1, 1, "unsupported feature", "pallet");
    refused_with("G38.2 Z-5 F10\n", NULL, 1, 1, "unsupported feature", "probing");
    refused_with("G33 Z-5 K1\n", NULL, 1, 1, "unsupported feature", "spindle-synchronised");
    refused_with("G10 L1 P1 Z5\n", NULL, 1, 5, "G10 needs L2 or L20 and P0..P9", "tool table");
    refused_with("G10 L2 P10 X1\n", NULL, 1, 1, "G10 needs L2 or L20 and P0..P9", NULL);
    refused_with("G0 X1 E2\n", NULL, 1, 7, "unsupported word", "extruder");
    refused_with("G1 X1 F100 Q1\n", NULL, 1, 12, "word not used by any command of the line",
                 "Q word unused");
    refused_with("G0 X1 L2\n", NULL, 1, 7, "word not used by any command of the line",
                 "L word unused");
    refused_with("G0 X1 H2\n", NULL, 1, 7, "word not used by any command of the line",
                 "H word unused");
    refused_with("G0 G92 X1\n", NULL, 1, 1, "a motion and G10, G28, G43.1 or G92 on one line",
                 "G0 and G92");
}

/* The streaming API: a canned cycle line that needs more blocks than the caller holds is
 * refused, saying so, and changes nothing; counting needs no array. */
static void test_the_line_api_refuses_more_blocks_than_it_holds(void **state)
{
    (void)state;
    og_gcode_state s;
    og_gcode_block out[4];
    og_gcode_error e;
    int n = -1;
    og_gcode_init(&s, NULL, NULL);
    const char *l = "G81 X1 Y1 R2 Z-1 F100 L2";
    assert_int_equal(og_gcode_line(&s, l, strlen(l), 1, out, 4, &n, &e), OG_EINVAL);
    assert_int_equal(n, 0);
    assert_string_equal(e.reason, "line produces too many blocks");
    assert_string_equal(e.detail, "line produces more than 4 blocks");
    assert_int_equal(s.motion, -1); /* unchanged */
    /* Up to R from z = 0 first, then two holes of four moves. */
    assert_int_equal(og_gcode_line(&s, l, strlen(l), 1, NULL, 0, &n, &e), OG_OK);
    assert_int_equal(n, 9);
}

/* og_gcode_parse_full: parameters and expressions in words (values read before the line's own
 * assignments apply), codes from expressions, O-word loops and calls producing their blocks in
 * execution order with their own line numbers; an error inside a subroutine names its line. */
static void test_parameters_expressions_and_o_words_in_a_whole_program(void **state)
{
    (void)state;
    static og_real num[100];
    static og_gcode_params params;
    static og_gflow_work flow;
    static og_gcode_block b[CAP];
    og_gcode_error e;
    size_t n = 0;
    const char *text = "#1 = 10 (x)\n"
                       "G0 X#1 Y[#1 * 2] #1 = 3\n" /* X 10, Y 20: #1 is 3 after the line */
                       "G[0 + 1] X#1 F[50 * 2]\n"  /* G1 X3 at 100 mm/min */
                       "O10 sub\n"
                       "  G0 Z[#1 - 1]\n"
                       "O10 endsub\n"
                       "#2 = 0\n"
                       "O11 while [#2 LT 2]\n"
                       "  O10 call [#2 * 5]\n"
                       "  #2 = [#2 + 1]\n"
                       "O11 endwhile\n"
                       "G0 X[ATAN[1]/[1]] Y[SQRT[16]]\n"
                       "M2\n";
    assert_int_equal(og_gexpr_params_init(&params, num, 100), OG_OK);
    int rc = og_gcode_parse_full(text, strlen(text), NULL, NULL, &params, &flow, b, CAP, &n, &e);
    if (rc != OG_OK) {
        char msg[200];
        og_gcode_error_format(&e, msg, sizeof msg);
        print_error("%s\n", msg);
    }
    assert_int_equal(rc, OG_OK);
    assert_int_equal(n, 6);
    assert_point(b[0].end_m, 10, 20, 0);
    assert_int_equal(b[1].kind, OG_GCODE_LINE);
    assert_point(b[1].end_m, 3, 20, 0);
    assert_near(b[1].feed_m_s, 0.1 / 60, OG_TOL(1e-15, 1e-9));
    /* The sub ran twice with #1 = 0 then 5 (its argument): Z -1 then 4, both from line 5. */
    assert_point(b[2].end_m, 3, 20, -1);
    assert_int_equal(b[2].line, 5);
    assert_point(b[3].end_m, 3, 20, 4);
    assert_int_equal(b[3].line, 5);
    assert_point(b[4].end_m, 45, 4, 4);
    assert_int_equal(b[5].kind, OG_GCODE_END);

    /* Counting gives the same number. */
    size_t counted = 0;
    assert_int_equal(og_gexpr_params_init(&params, num, 100), OG_OK);
    assert_int_equal(
        og_gcode_parse_full(text, strlen(text), NULL, NULL, &params, &flow, NULL, 0, &counted, &e),
        OG_OK);
    assert_int_equal(counted, 6);

    /* An error in a subroutine: its own line; a value out of a word's range likewise. */
    const char *bad = "O1 sub\nG0 X[1/0]\nO1 endsub\nO1 call\n";
    assert_int_equal(og_gexpr_params_init(&params, num, 100), OG_OK);
    assert_int_equal(
        og_gcode_parse_full(bad, strlen(bad), NULL, NULL, &params, &flow, b, CAP, &n, &e),
        OG_EINVAL);
    assert_int_equal(e.line, 2);
    assert_int_equal(n, 0);
    assert_string_equal(e.reason, "division by zero");
    const char *range = "#1 = 200000\nG0 X#1\n";
    assert_int_equal(og_gexpr_params_init(&params, num, 100), OG_OK);
    assert_int_equal(
        og_gcode_parse_full(range, strlen(range), NULL, NULL, &params, &flow, b, CAP, &n, &e),
        OG_EINVAL);
    assert_int_equal(e.line, 2);
    assert_int_equal(e.column, 4);
    assert_string_equal(e.reason, "value out of range");
    /* Without parameters, '#' is refused as before; without the flow, O-words. */
    assert_int_equal(og_gcode_parse_full("#1 = 2\n", 7, NULL, NULL, NULL, NULL, b, CAP, &n, &e),
                     OG_EINVAL);
    assert_string_equal(e.detail, "parameters (#) are not supported");
    assert_int_equal(og_gexpr_params_init(&params, num, 100), OG_OK);
    assert_int_equal(og_gcode_parse_full("O1 sub\n", 7, NULL, NULL, &params, NULL, b, CAP, &n, &e),
                     OG_EINVAL);
    assert_string_equal(e.reason, "unsupported word");
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_work_offsets_g54_to_g59_3_and_g10_l2_l20_shift_the_machine_point),
        cmocka_unit_test(test_g92_family_sets_suspends_restores_and_clears_the_offset),
        cmocka_unit_test(test_g53_moves_in_machine_coordinates_for_one_block),
        cmocka_unit_test(test_tool_length_offsets_and_the_tool_change_pause),
        cmocka_unit_test(test_spindle_and_coolant_are_recorded_and_refused_without_a_spindle),
        cmocka_unit_test(test_preamble_and_path_control_words_are_accepted_and_recorded),
        cmocka_unit_test(test_helical_arcs_and_p_turns_give_the_axial_move_and_sweep),
        cmocka_unit_test(test_canned_cycles_expand_into_rapids_feeds_and_dwells),
        cmocka_unit_test(test_g28_goes_through_the_given_point_and_homes_its_axes),
        cmocka_unit_test(test_line_ends_and_the_byte_order_mark),
        cmocka_unit_test(test_a_feed_below_the_minimum_is_refused_with_the_figure),
        cmocka_unit_test(test_unsupported_features_name_themselves),
        cmocka_unit_test(test_the_line_api_refuses_more_blocks_than_it_holds),
        cmocka_unit_test(test_parameters_expressions_and_o_words_in_a_whole_program),
    };
    return cmocka_run_group_tests_name("gcode-cam", tests, NULL, NULL);
}
