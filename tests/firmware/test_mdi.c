/* test_mdi.c - manual data input: a move answers "ok" once it has ended where it was asked to;
 * modal state carries over between requests; errors (syntax, pre-check) answer at once with the
 * place and move nothing; one move at a time; '!' stops along the path and the next request
 * starts where the machine stopped; M0 then '~'; M2 refused. */
#include "og_test.h"

#include "firmware/kinematics.h"
#include "firmware/mdi.h"
#include "firmware/motion.h"

#include <stdlib.h>
#include <string.h>

#define DT 1e-3
#define POS_TOL OG_TOL(1e-12, 2e-6)

typedef struct session {
    og_machine m;
    og_mot mo;
    og_mdi md;
    char reply[OG_MDI_REPLY_MAX];
} session;

static session *new_session(void)
{
    static session s;
    memset(&s, 0, sizeof(s));
    og_machine_defaults(&s.m);
    const og_real p0[3] = {0, 0, 0};
    og_real q0[3];
    assert_int_equal(og_kin_mgi(&s.m, p0, q0), OG_OK);
    assert_int_equal(og_mot_init(&s.mo, &s.m, q0), OG_OK);
    og_mdi_init(&s.md, NULL, NULL);
    return &s;
}

static enum og_mdi_result req(session *s, int client, const char *line)
{
    return og_mdi_request(&s->md, &s->mo, &s->m, client, line, strlen(line), s->reply,
                          sizeof(s->reply));
}

/* Step the supervisor for at most max_steps periods or until idle; returns the steps done. */
static long run(session *s, long max_steps)
{
    og_traj_sample d;
    long k = 0;
    while (s->mo.state != OG_MOT_IDLE && k < max_steps) {
        assert_int_equal(og_mot_step(&s->mo, &s->m, DT, &d), OG_OK);
        k++;
    }
    return k;
}

static void expect_poll(session *s, int client, const char *prefix)
{
    int who = -1;
    assert_int_equal(og_mdi_poll(&s->md, &s->mo, true, &who, s->reply, sizeof(s->reply)), 1);
    assert_int_equal(who, client);
    if (strncmp(s->reply, prefix, strlen(prefix)) != 0) {
        print_error("reply '%s', expected '%s...'\n", s->reply, prefix);
    }
    assert_true(strncmp(s->reply, prefix, strlen(prefix)) == 0);
}

static void test_a_move_answers_ok_once_ended_at_the_requested_pose(void **st)
{
    (void)st;
    session *s = new_session();
    assert_int_equal(req(s, 3, "G0 X10 Y-5"), OG_MDI_PENDING);
    assert_int_equal(s->mo.state, OG_MOT_RUNNING);
    int who;
    assert_int_equal(og_mdi_poll(&s->md, &s->mo, true, &who, s->reply, sizeof(s->reply)), 0);
    assert_true(run(s, 100000) > 10);
    expect_poll(s, 3, "ok");
    assert_int_equal(og_mdi_poll(&s->md, &s->mo, true, &who, s->reply, sizeof(s->reply)), 0);
    assert_near(s->mo.hold_p_m[0], 0.010, POS_TOL);
    assert_near(s->mo.hold_p_m[1], -0.005, POS_TOL);
    assert_near(s->mo.hold_p_m[2], 0, POS_TOL);
}

static void test_modal_state_carries_over_and_lines_without_motion_answer_at_once(void **st)
{
    (void)st;
    session *s = new_session();
    assert_int_equal(req(s, 0, "G91 (incremental from now on)"), OG_MDI_REPLIED);
    assert_string_equal(s->reply, "ok");
    assert_int_equal(req(s, 0, "G1 X5 F600"), OG_MDI_PENDING);
    run(s, 100000);
    expect_poll(s, 0, "ok");
    assert_int_equal(req(s, 0, "X5"), OG_MDI_PENDING); /* G1 and F are modal */
    long steps = run(s, 100000);
    expect_poll(s, 0, "ok");
    assert_near(s->mo.hold_p_m[0], 0.010, POS_TOL);
    /* 5 mm at F600 (10 mm/s): t_f = 15 L / (8 F) = 0.9375 s. */
    assert_true(labs(steps - 938) <= 2);
}

static void test_errors_answer_at_once_with_the_place_and_move_nothing(void **st)
{
    (void)st;
    session *s = new_session();
    assert_int_equal(req(s, 1, "G6 X1"), OG_MDI_REPLIED);
    assert_string_equal(s->reply, "error: line 1, column 1: unknown G code G6");
    assert_int_equal(s->mo.state, OG_MOT_IDLE);
    assert_int_equal(req(s, 1, "G0 X500"), OG_MDI_REPLIED);
    assert_true(strncmp(s->reply, "error: line 2: workspace", 24) == 0);
    assert_int_equal(s->mo.state, OG_MOT_IDLE);
    assert_int_equal(req(s, 1, "M2"), OG_MDI_REPLIED);
    assert_true(strncmp(s->reply, "error: M2 and M30", 17) == 0);
    char longline[300];
    memset(longline, 'X', sizeof(longline) - 1);
    longline[sizeof(longline) - 1] = '\0';
    assert_int_equal(req(s, 1, longline), OG_MDI_REPLIED);
    assert_string_equal(s->reply, "error: request longer than 255 bytes");
    /* A refused line leaves the modal state: G91 inside a bad line does not stick. */
    assert_int_equal(req(s, 1, "G91 G0 X500"), OG_MDI_REPLIED);
    assert_int_equal(req(s, 1, "G0 X1"), OG_MDI_PENDING);
    run(s, 100000);
    expect_poll(s, 1, "ok");
    assert_near(s->mo.hold_p_m[0], 0.001, POS_TOL);
    assert_near(s->mo.hold_p_m[1], 0, POS_TOL);
}

static void test_one_move_at_a_time(void **st)
{
    (void)st;
    session *s = new_session();
    assert_int_equal(req(s, 1, "G0 X50"), OG_MDI_PENDING);
    assert_int_equal(req(s, 2, "G0 X0"), OG_MDI_REPLIED);
    assert_string_equal(s->reply, "error: busy: request 1 is running");
    run(s, 100000);
    expect_poll(s, 1, "ok");
}

static void test_a_stop_ends_the_move_on_its_path_and_the_next_starts_there(void **st)
{
    (void)st;
    session *s = new_session();
    assert_int_equal(req(s, 1, "G1 X100 F3000"), OG_MDI_PENDING);
    run(s, 1000); /* 1 s of the 3.75 s move */
    assert_int_equal(s->mo.state, OG_MOT_RUNNING);
    assert_int_equal(req(s, 2, "!"), OG_MDI_PENDING);
    assert_int_equal(req(s, 2, "!"), OG_MDI_REPLIED);
    assert_string_equal(s->reply, "error: busy: a stop is already under way");
    long n = run(s, 100000);
    assert_true(n >= 2 && n <= (long)(1.0 / OG_MOT_STOP_RATE_MIN_1_S / DT) + 2);
    expect_poll(s, 1, "error: stopped: request 1 ended at x ");
    expect_poll(s, 2, "ok");
    const double x_stop = (double)s->mo.hold_p_m[0];
    assert_true(x_stop > 0.005 && x_stop < 0.095);
    assert_near(s->mo.hold_p_m[1], 0, POS_TOL);
    /* Relative to where it stopped. */
    assert_int_equal(req(s, 1, "G91 G0 X1"), OG_MDI_PENDING);
    run(s, 100000);
    expect_poll(s, 1, "ok");
    assert_near(s->mo.hold_p_m[0], x_stop + 0.001, POS_TOL);
    /* Idle: '!' answers at once. */
    assert_int_equal(req(s, 2, "!"), OG_MDI_REPLIED);
    assert_string_equal(s->reply, "ok");
}

static void test_m0_pauses_until_resume(void **st)
{
    (void)st;
    session *s = new_session();
    assert_int_equal(req(s, 1, "~"), OG_MDI_REPLIED);
    assert_string_equal(s->reply, "error: not paused");
    assert_int_equal(req(s, 1, "G0 X10 M0"), OG_MDI_PENDING);
    run(s, 5000);
    assert_int_equal(s->mo.state, OG_MOT_PAUSED);
    int who;
    assert_int_equal(og_mdi_poll(&s->md, &s->mo, true, &who, s->reply, sizeof(s->reply)), 0);
    assert_int_equal(req(s, 2, "~"), OG_MDI_REPLIED);
    assert_string_equal(s->reply, "ok");
    run(s, 100000);
    expect_poll(s, 1, "ok");
    assert_near(s->mo.hold_p_m[0], 0.010, POS_TOL);
}

static void test_ok_waits_until_the_machine_is_in_position(void **st)
{
    (void)st;
    session *s = new_session();
    assert_int_equal(req(s, 1, "G0 X10"), OG_MDI_PENDING);
    assert_int_equal(og_mdi_settling(&s->md, &s->mo), 0);
    run(s, 100000);
    int who;
    assert_int_equal(og_mdi_settling(&s->md, &s->mo), 1);
    assert_int_equal(og_mdi_poll(&s->md, &s->mo, false, &who, s->reply, sizeof(s->reply)), 0);
    assert_int_equal(og_mdi_poll(&s->md, &s->mo, true, &who, s->reply, sizeof(s->reply)), 1);
    assert_string_equal(s->reply, "ok");
    /* Never settling: the caller gives up with a reason. */
    assert_int_equal(req(s, 1, "G0 X0"), OG_MDI_PENDING);
    run(s, 100000);
    assert_int_equal(og_mdi_abort(&s->md, "not in position", &who, s->reply, sizeof(s->reply)),
                     1);
    assert_string_equal(s->reply, "error: not in position");
    assert_int_equal(og_mdi_settling(&s->md, &s->mo), 0);
}

static void test_a_fault_answers_every_waiting_request(void **st)
{
    (void)st;
    assert_int_equal(og_mdi_is_status(" ?\r", 3), 1);
    assert_int_equal(og_mdi_is_status("??", 2), 0);
    assert_int_equal(og_mdi_is_status("G0", 2), 0);
    assert_int_equal(og_mdi_is_status("!", 1), 0);
    session *s = new_session();
    assert_int_equal(req(s, 4, "G0 X50"), OG_MDI_PENDING);
    assert_int_equal(req(s, 5, "!"), OG_MDI_PENDING);
    int who;
    assert_int_equal(og_mdi_abort(&s->md, "fault: following error", &who, s->reply, sizeof(s->reply)),
                     1);
    assert_int_equal(who, 4);
    assert_string_equal(s->reply, "error: fault: following error");
    assert_int_equal(og_mdi_abort(&s->md, "fault: following error", &who, s->reply, sizeof(s->reply)),
                     1);
    assert_int_equal(who, 5);
    assert_int_equal(og_mdi_abort(&s->md, "x", &who, s->reply, sizeof(s->reply)), 0);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_a_move_answers_ok_once_ended_at_the_requested_pose),
        cmocka_unit_test(test_modal_state_carries_over_and_lines_without_motion_answer_at_once),
        cmocka_unit_test(test_errors_answer_at_once_with_the_place_and_move_nothing),
        cmocka_unit_test(test_one_move_at_a_time),
        cmocka_unit_test(test_a_stop_ends_the_move_on_its_path_and_the_next_starts_there),
        cmocka_unit_test(test_m0_pauses_until_resume),
        cmocka_unit_test(test_ok_waits_until_the_machine_is_in_position),
        cmocka_unit_test(test_a_fault_answers_every_waiting_request),
    };
    return cmocka_run_group_tests_name("mdi", tests, NULL, NULL);
}
