/* fuzz_gcode.c - libFuzzer target: arbitrary bytes through the G-code interpreter, the planner
 * and the pre-check, checking their contracts (abort on a breach; the sanitizers catch the rest).
 *
 *   clang -fsanitize=fuzzer,address,undefined -I. tests/fuzz/fuzz_gcode.c firmware/\*.c -lm
 *   ./fuzz_gcode -max_total_time=20 -dict=tests/fuzz/gcode.dict CORPUS examples
 *
 * The first byte also picks the bus load (0, 0.5, 1, 1.5) so the bus check is exercised. The
 * pre-check samples coarsely (10 ms, at most 200 samples a segment) to keep runs fast; the
 * planner's own sampling (OG_TRAJ_CHECK_SAMPLES per segment) is unchanged. */
#include "firmware/gcode.h"
#include "firmware/kinematics.h"
#include "firmware/planner.h"

#include <stdint.h>
#include <stdlib.h>
#include <string.h>

#define FUZZ_MAX_BLOCKS 16

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size);

static void require(int ok)
{
    if (!ok) {
        abort();
    }
}

static int finite3(const og_real v[3])
{
    return og_all_finite(v, 3);
}

static void check_blocks(const og_gcode_block *b, size_t n)
{
    for (size_t k = 0; k < n; k++) {
        require(b[k].kind >= OG_GCODE_RAPID && b[k].kind <= OG_GCODE_END);
        require(b[k].line >= 1);
        require(finite3(b[k].start_m) && finite3(b[k].end_m));
        require(memchr(b[k].word, '\0', sizeof b[k].word) != NULL);
        if (k > 0) {
            /* Each block starts where the previous one ended. */
            for (int i = 0; i < 3; i++) {
                require(b[k].start_m[i] == b[k - 1].end_m[i]);
            }
        }
        if (b[k].kind == OG_GCODE_ARC) {
            og_real nu = b[k].u[0] * b[k].u[0] + b[k].u[1] * b[k].u[1] + b[k].u[2] * b[k].u[2];
            require(b[k].radius_m > 0 && isfinite(b[k].sweep_rad) && b[k].sweep_rad != 0);
            require(og_fabs(b[k].sweep_rad) <= 2000 * OG_PI + OG_R(1e-2)); /* P: 1000 turns */
            require(isfinite(b[k].helix_m));
            require(og_fabs(nu - 1) < OG_R(1e-3));
        }
        if (b[k].kind == OG_GCODE_LINE || b[k].kind == OG_GCODE_ARC) {
            require(b[k].feed_m_s > 0);
        }
        if (b[k].kind == OG_GCODE_END) {
            require(k + 1 == n);
        }
    }
}

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size)
{
    static og_gcode_block blocks[FUZZ_MAX_BLOCKS];
    static og_plan_entry entries[2 * FUZZ_MAX_BLOCKS + 1];
    /* G64 runs blended, as og_program_load sets it up. */
    enum { NK = 2 * FUZZ_MAX_BLOCKS * (OG_BLEND_KNOTS + 1) + 2 };
    static og_traj_knot knots[NK];
    static og_real qp[NK][3], qpp[NK][3], vlim[NK];
    static og_blend_piece pieces[2 * FUZZ_MAX_BLOCKS + 2];
    static og_check_report rep;
    og_machine m;
    og_gcode_error e;
    og_plan plan;
    og_check_options o;
    size_t n = 12345;
    char msg[160];

    og_machine_defaults(&m);
    /* Work offsets, a tool table and the external spindle, so that their words run too. */
    static const og_gcode_tool tools[2] = {{1, OG_R(0.05), OG_R(0.006)}, {2, OG_R(0.02), 0}};
    og_gcode_setup setup;
    og_gcode_setup_defaults(&setup);
    setup.tools = tools;
    setup.n_tools = 2;
    setup.min_feed_m_s = OG_R(1.0) / OG_R(60000.0);
    for (int c = 0; c < OG_GCODE_N_COORD; c++) {
        setup.work_offset_m[c][0] = OG_R(-0.01) * (og_real)c;
        setup.work_offset_m[c][2] = OG_R(-0.1);
    }
    size_t counted = 0;
    int rc_count = og_gcode_parse((const char *)data, size, NULL, &setup, NULL, 0, &counted, &e);
    int rc =
        og_gcode_parse((const char *)data, size, NULL, &setup, blocks, FUZZ_MAX_BLOCKS, &n, &e);
    /* Counting agrees with filling, whenever the array was large enough. */
    require(rc_count == OG_OK || rc != OG_OK);
    require(rc != OG_OK || counted == n);
    size_t len = og_gcode_error_format(&e, msg, sizeof msg);
    require(strlen(msg) == (len < sizeof msg ? len : sizeof msg - 1));
    if (rc != OG_OK) {
        require(rc == OG_EINVAL && n == 0);
        require(e.reason != NULL && e.line >= 0 && e.column >= 0);
        require(memchr(e.detail, '\0', sizeof e.detail) != NULL);
        return 0;
    }
    require(e.reason == NULL && n <= FUZZ_MAX_BLOCKS);
    check_blocks(blocks, n);

    og_check_options_defaults(&o);
    o.sample_period_s = OG_R(0.01);
    o.max_samples_per_entry = 200;
    o.bus_load = size > 0 ? OG_R(0.5) * (og_real)(data[0] & 3) : 0;
    og_plan_init(&plan, entries, 2 * FUZZ_MAX_BLOCKS + 1);
    og_blend_work bw = {qp, qpp, vlim, NK};
    og_plan_set_blend(&plan, knots, NK, &bw, pieces, 2 * FUZZ_MAX_BLOCKS + 2);
    rc = og_program_check(&m, blocks, n, &o, &plan, &rep);
    require(rc != OG_EINVAL || rep.n_violations > 0); /* the arguments are valid */
    require((rc == OG_OK) == (rep.n_violations == 0));
    require(rep.n_violations <= OG_CHECK_MAX_VIOLATIONS && rep.n_dropped >= 0);
    require(plan.count >= 1 && plan.count <= 2 * n + 1);
    require(plan.entries[plan.count - 1].kind == OG_PLAN_END);
    for (int k = 0; k < rep.n_violations; k++) {
        const og_check_violation *cv = &rep.violations[k];
        require(cv->err < 0 && cv->line >= 0);
        require(k == 0 || cv->line >= rep.violations[k - 1].line);
        og_check_violation_format(cv, msg, sizeof msg);
    }
    if (plan.err != OG_OK) {
        og_traj_sample s;
        require(og_plan_sample_at(&m, &plan, 0, &s, NULL) == plan.err);
        return 0;
    }
    /* A plan without failures: time is monotonic, sampling works everywhere, the joint
     * limits hold wherever it is sampled (the pre-check found nothing above them), and so do
     * the pose limits up to what the planner's OG_TRAJ_CHECK_SAMPLES path samples can miss
     * between them on an arc (the sagitta of one step, ~1 um at r = 0.3 m). */
    og_machine loose = m;
    for (int i = 0; i < 3; i++) {
        loose.workspace_min_m[i] -= OG_R(1e-5);
        loose.workspace_max_m[i] += OG_R(1e-5);
        loose.q_min_m[i] -= OG_R(1e-5);
        loose.q_max_m[i] += OG_R(1e-5);
    }
    loose.transmission_min *= OG_R(0.9999);
    loose.transmission_max *= OG_R(1.0001);
    og_real t_prev = 0;
    for (size_t k = 0; k < plan.count; k++) {
        require(plan.entries[k].start_s >= t_prev && plan.entries[k].duration_s >= 0);
        t_prev = plan.entries[k].start_s;
    }
    for (int j = 0; j <= 16; j++) {
        og_traj_sample s;
        size_t idx;
        og_real t = plan.duration_s * (og_real)j / 16;
        require(og_plan_sample_at(&m, &plan, t, &s, &idx) == OG_OK);
        require(idx < plan.count);
        for (int i = 0; i < 3; i++) {
            require(og_fabs(s.qd_m_s[i]) <= m.qd_max_m_s[i] * OG_R(1.0001));
            require(og_fabs(s.qdd_m_s2[i]) <= m.qdd_max_m_s2[i] * OG_R(1.0001));
        }
        require(og_kin_check_pose(&loose, s.p_m, NULL) == OG_OK);
    }
    return 0;
}
