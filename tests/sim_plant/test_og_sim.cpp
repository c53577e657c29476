// test_og_sim.cpp - the offline closed loop (firmware core + plant): the thesis path's tracking
// figures as bounds computed from the run, determinism, and og-sim's command line.
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <string>
#include <sys/wait.h>

#include "sim_plant/og_sim.hpp"
#include "sim_plant/plant_params.hpp"

extern "C" {
#include "firmware/gcode.h"
#include "firmware/planner.h"
#include "hal/linux/og_program.h"
}

#include <cmath>

// cmocka's macros (fail, ...) clash with the C++ headers: include it last.
extern "C" {
#include "og_test.h"
}

namespace
{

struct Run {
    og::sim::SimSummary sum;
    std::string log;
};

Run run(const og::plant::PlantParams &plant, double duration_s, bool with_log)
{
    og_config cfg;
    og_config_defaults(&cfg);
    og_traj traj;
    og_violation v;
    assert_int_equal(og_traj_thesis_circle(&cfg.machine, &cfg.circle, &traj, &v), OG_OK);
    og::sim::SimOptions opt;
    opt.duration_s = duration_s;
    char *buf = nullptr;
    size_t len = 0;
    if (with_log) {
        opt.log = open_memstream(&buf, &len);
        assert_non_null(opt.log);
        og::sim::write_log_header(opt.log);
    }
    Run r;
    r.sum = og::sim::run_closed_loop(cfg, plant, traj, opt);
    if (with_log) {
        std::fclose(opt.log);
        r.log.assign(buf, len);
        std::free(buf);
    }
    return r;
}

// Thesis path, plant = controller model (zero errors), 12 s as in the thesis. Targets of the
// issues: max joint error after 50 ms <= 5 um, RMS <= 1.5 um (measured 3.0 um and 0.98 um in
// the double build with the feedforward 1.5 periods ahead; 11.1 um and 1.19 um without). The
// float core keeps the same bounds.
void test_thesis_path_tracks_within_5_um_max_and_1_5_um_rms_when_plant_equals_model(void **state)
{
    (void)state;
    Run r = run(og::plant::PlantParams{}, 12.0, false);
    std::printf("plant = model: max %.3g m, rms %.3g m, cartesian %.3g m, peak force %.4g N\n",
                r.sum.max_joint_error_m, r.sum.rms_joint_error_m, r.sum.max_cartesian_error_m,
                r.sum.peak_force_n);
    assert_int_equal(r.sum.cycles, 12000);
    assert_int_equal(r.sum.fault, OG_SERVO_OK);
    assert_true(r.sum.max_joint_error_m <= 5e-6);
    assert_true(r.sum.rms_joint_error_m <= 1.5e-6);
    assert_true(r.sum.max_cartesian_error_m <= 7e-6);
    /* The run moved: the z drive carries the weight, 421.8 N at rest. */
    assert_true(r.sum.peak_force_n > 400);
}

// Masses +10 %, friction +20 % in the plant only: the integrator and feedback absorb it
// (measured 58 um max, 5.4 um RMS); bounds with a margin of about 1.7x.
void test_heavier_plant_with_more_friction_tracks_within_100_um(void **state)
{
    (void)state;
    og::plant::PlantParams p;
    p.carriage_mass_kg *= 1.1;
    p.leg_mass_kg *= 1.1;
    p.platform_mass_kg *= 1.1;
    p.viscous_n_s_m *= 1.2;
    p.coulomb_n *= 1.2;
    p.static_n *= 1.2;
    Run r = run(p, 12.0, false);
    std::printf("plant +10 %% mass, +20 %% friction: max %.3g m, rms %.3g m\n",
                r.sum.max_joint_error_m, r.sum.rms_joint_error_m);
    assert_int_equal(r.sum.fault, OG_SERVO_OK);
    assert_true(r.sum.max_joint_error_m <= 100e-6);
    assert_true(r.sum.rms_joint_error_m <= 10e-6);
    /* And it is worse than the matched plant: the mismatch is really simulated. */
    Run nominal = run(og::plant::PlantParams{}, 12.0, false);
    assert_true(r.sum.max_joint_error_m > 2 * nominal.sum.max_joint_error_m);
}

// A program's plan from its text (firmware parser and planner, from the isotropic pose).
struct Program {
    og_gcode_block blocks[32];
    og_plan_entry entries[33];
    og_plan plan;
};

void plan_program(const og_machine &m, const std::string &text, Program &p)
{
    size_t n = 0;
    og_gcode_error e;
    assert_int_equal(
        og_gcode_parse(text.data(), text.size(), nullptr, nullptr, p.blocks, 32, &n, &e), OG_OK);
    og_plan_init(&p.plan, p.entries, 33);
    assert_int_equal(og_plan_build(&m, p.blocks, n, &p.plan, nullptr), OG_OK);
}

// The max joint error (m) of each program line 1..9 (0 when the line has no samples) of a run
// of text through og-sim's loop: cfg's servo, plant.
struct Lines {
    double max_m[10] = {0};
    og::sim::SimSummary sum;
};

Lines run_program(const og_config &cfg, const og::plant::PlantParams &plant,
                  const std::string &text)
{
    static Program p;
    plan_program(cfg.machine, text, p);
    og::sim::SimOptions opt;
    opt.duration_s = (double)p.plan.duration_s + 0.5;
    Lines l;
    l.sum = og::sim::run_closed_loop(cfg, plant, p.plan, opt);
    assert_int_equal(l.sum.fault, OG_SERVO_OK);
    for (int k = 0; k < l.sum.track.n_lines; k++) {
        const og_track_line &tl = l.sum.track.lines[k];
        if (tl.line >= 0 && tl.line < 10) {
            l.max_m[tl.line] = tl.max_joint_error_m;
        }
    }
    return l;
}

// examples/thesis_circle.ngc without its comments: rapid (line 2), dwell (3), arc (4).
const char thesis_text[] = "G17 G21 G90\n"
                           "G0 X83.1 Y-66.9 Z-66.9\n"
                           "G4 P0.5\n"
                           "G3 X-66.9 Y-216.9 I-150 J0 F53014.376\n"
                           "M30\n";

og_config config_at(double period_s, double lead_periods)
{
    og_config cfg;
    og_config_defaults(&cfg);
    cfg.machine.servo_period_s = (og_real)period_s;
    cfg.feedforward_lead_periods = (og_real)lead_periods;
    return cfg;
}

// The thesis program, plant = model. Targets of the issue: every line <= 10 um at 1 ms and
// <= 30 um at 4 ms (measured, double: rapid 7.6, dwell 3.4, arc 4.4 um at 1 ms; 21.2, 21.9,
// 18.3 um at 4 ms; without the lead and the restored integral 127, 128, 81 um at 1 ms).
void test_thesis_program_tracks_every_line_within_10_um_at_1_ms_and_30_um_at_4_ms(void **state)
{
    (void)state;
    const double bound[2] = {10e-6, 30e-6}, period[2] = {1e-3, 4e-3};
    for (int c = 0; c < 2; c++) {
        Lines l = run_program(config_at(period[c], 1.5), og::plant::PlantParams{}, thesis_text);
        std::printf("%.0f ms: rapid %.2f um, dwell %.2f um, arc %.2f um\n", period[c] * 1e3,
                    l.max_m[2] * 1e6, l.max_m[3] * 1e6, l.max_m[4] * 1e6);
        for (int line = 2; line <= 4; line++) {
            assert_true(l.max_m[line] > 0); /* the line ran */
            assert_true(l.max_m[line] <= bound[c]);
        }
    }
}

// The feedforward acts where the command does, 1.5 periods after the feedback: a lead of 1.5
// periods tracks the rapid at least 3x better than 1 or 2 periods (measured 7.6 um against
// 42.7 and 50.3 um at 1 ms), and no lead at all is worse still (127 um).
void test_feedforward_lead_of_one_and_a_half_periods_beats_one_and_two(void **state)
{
    (void)state;
    const double leads[4] = {0.0, 1.0, 1.5, 2.0};
    double rapid[4];
    for (int k = 0; k < 4; k++) {
        rapid[k] =
            run_program(config_at(1e-3, leads[k]), og::plant::PlantParams{}, thesis_text).max_m[2];
        std::printf("lead %.1f periods: rapid %.2f um\n", leads[k], rapid[k] * 1e6);
    }
    assert_true(3 * rapid[2] <= rapid[1]);
    assert_true(3 * rapid[2] <= rapid[3]);
    assert_true(rapid[1] <= rapid[0]);
}

// A drive's current loop (first-order lag tau) delays the force by tau more: the best lead moves
// to 1.5 + tau / T. With tau = 0.5 ms at 1 ms, 2 periods track the rapid at least 2x better than
// 1.5 and 2.5 (measured 10.9 um against 42.9 and 51.3 um).
void test_with_a_current_lag_the_best_lead_grows_by_the_lag(void **state)
{
    (void)state;
    og::plant::PlantParams plant;
    plant.current_lag_s = 0.5e-3;
    const double leads[3] = {1.5, 2.0, 2.5};
    double rapid[3];
    for (int k = 0; k < 3; k++) {
        rapid[k] = run_program(config_at(1e-3, leads[k]), plant, thesis_text).max_m[2];
        std::printf("current lag 0.5 ms, lead %.1f periods: rapid %.2f um\n", leads[k],
                    rapid[k] * 1e6);
    }
    assert_true(2 * rapid[1] <= rapid[0]);
    assert_true(2 * rapid[1] <= rapid[2]);
}

// The integral across rests: the dwell winds the integral up against static friction; restored
// at the arc's start, the arc tracks within 10 um whatever the dwell (0.5 s or 2 s; measured
// 4.4 and 4.4 um), where the wound integral gives at least 3x more (measured 21.8 and 83.6 um).
void test_restoring_the_integral_keeps_the_arc_after_a_dwell_of_any_length(void **state)
{
    (void)state;
    const char *dwell[2] = {"G4 P0.5\n", "G4 P2\n"};
    for (int d = 0; d < 2; d++) {
        std::string text = thesis_text;
        text.replace(text.find("G4 P0.5\n"), 8, dwell[d]);
        og_config on = config_at(1e-3, 1.5), off = on;
        off.restore_integral = 0;
        const double arc_on = run_program(on, og::plant::PlantParams{}, text).max_m[4];
        const double arc_off = run_program(off, og::plant::PlantParams{}, text).max_m[4];
        std::printf("dwell %.1f s: arc %.2f um restored, %.2f um wound\n", d == 0 ? 0.5 : 2.0,
                    arc_on * 1e6, arc_off * 1e6);
        assert_true(arc_on <= 10e-6);
        assert_true(3 * arc_on <= arc_off);
    }
}

// A circle of radius 10 mm about the isotropic pose as 0.1 mm G1 chords at F6000 (a CAM curve).
std::string chord_circle(const char *mode)
{
    std::string t = std::string("G21 G90 G17 ") + mode + "\nG0 X10 Y0 Z0\nG1 F6000\n";
    const int n = 628;
    char row[64];
    for (int k = 1; k <= n; k++) {
        const double a = 2 * 3.14159265358979323846 * k / n;
        std::snprintf(row, sizeof row, "X%.5f Y%.5f\n", 10 * std::cos(a), 10 * std::sin(a));
        t += row;
    }
    return t + "M2\n";
}

// Blended (G64 P0.01), the chord circle takes the feed: at least 10x faster than exact stop
// (measured 0.693 s planned against 31.27 s); executed by og-sim (plant = model), the true
// path stays within P = 10 um of the 10 mm circle (measured 5.4 um) and every joint within
// 25 um of its desired position (measured 20.8 um, at the start of the circle).
void test_a_blended_chord_circle_runs_at_its_feed_within_p_in_og_sim(void **state)
{
    (void)state;
    og_config cfg;
    og_config_defaults(&cfg);
    static og_program blended, exact;
    double dur[2];
    for (int c = 0; c < 2; c++) {
        const std::string text = chord_circle(c == 0 ? "G64 P0.01" : "G61");
        const char *path = "/tmp/og-sim-chord-circle.ngc";
        std::FILE *f = std::fopen(path, "w");
        assert_non_null(f);
        std::fputs(text.c_str(), f);
        std::fclose(f);
        og_program *p = c == 0 ? &blended : &exact;
        char err[512];
        assert_int_equal(og_program_load(p, path, &cfg.machine, nullptr, 0, 0, err, sizeof err), 0);
        dur[c] = (double)p->plan.duration_s;
        std::remove(path);
    }
    std::printf("chord circle: %.3f s blended, %.3f s exact stop (%.1fx)\n", dur[0], dur[1],
                dur[1] / dur[0]);
    assert_true(dur[1] >= 10 * dur[0]);
    og::sim::SimOptions opt;
    opt.duration_s = dur[0] + 0.3;
    char *buf = nullptr;
    size_t len = 0;
    opt.log = open_memstream(&buf, &len);
    assert_non_null(opt.log);
    og::sim::write_log_header(opt.log);
    og::sim::SimSummary sum =
        og::sim::run_closed_loop(cfg, og::plant::PlantParams{}, blended.plan, opt);
    std::fclose(opt.log);
    assert_int_equal(sum.fault, OG_SERVO_OK);
    // The circle is run from the rapid's end (its first entry) to the plan's end.
    const double t0 = (double)blended.plan.entries[1].start_s;
    double worst = 0;
    long rows = 0;
    for (const char *line = std::strchr(buf, '\n') + 1; *line != '\0';
         line = std::strchr(line, '\n') + 1) {
        double v[7];
        int n = 0;
        const char *c = line;
        while (n < 7) {
            char *end;
            v[n++] = std::strtod(c, &end);
            c = end + 1;
        }
        if (v[0] > t0 + 0.01 && v[0] < dur[0] - 0.01) {
            worst = std::fmax(worst, std::fabs(std::hypot(v[4], v[5]) - 0.010));
            rows++;
        }
    }
    std::free(buf);
    std::printf("og-sim: %ld rows on the circle, the true path within %.2f um of it; max joint "
                "error %.1f um\n",
                rows, worst * 1e6, sum.max_joint_error_m * 1e6);
    assert_true(rows > 500);
    assert_true(worst <= 10e-6);
    assert_true(sum.max_joint_error_m <= 25e-6);
    og_program_free(&blended);
    og_program_free(&exact);
}

void test_same_run_twice_gives_an_identical_log(void **state)
{
    (void)state;
    Run a = run(og::plant::PlantParams{}, 2.0, true);
    Run b = run(og::plant::PlantParams{}, 2.0, true);
    assert_true(a.log.size() > 2001 * 100);
    assert_true(a.log == b.log);
}

// The command computed at t_k is applied over [t_{k+1}, t_{k+2}): the force logged at t_k (applied
// over [t_{k-1}, t_k)) is the command of row k - 2, in the drive's 1.5 N quantum.
void test_force_applied_is_the_command_of_two_rows_before(void **state)
{
    (void)state;
    Run r = run(og::plant::PlantParams{}, 0.5, true);
    const char *line = std::strchr(r.log.c_str(), '\n') + 1; /* skip the header */
    double cmd[2][3] = {{0, 0, 0}, {0, 0, 0}};               /* rows k - 2 and k - 1 */
    int rows = 0, moving = 0;
    while (*line != '\0') {
        double v[32];
        int n = 0;
        const char *c = line;
        while (n < 32) {
            char *end;
            v[n++] = std::strtod(c, &end);
            if (*end != ',') {
                break;
            }
            c = end + 1;
        }
        assert_int_equal(n, 32);
        if (rows >= 2) {
            for (int i = 0; i < 3; i++) {
                assert_near(v[25 + i], cmd[0][i] * 1.5, 1e-3);
            }
            moving += cmd[0][0] != cmd[1][0];
        }
        for (int i = 0; i < 3; i++) {
            cmd[0][i] = cmd[1][i];
            cmd[1][i] = v[28 + i];
        }
        rows++;
        line = std::strchr(line, '\n') + 1;
    }
    assert_int_equal(rows, 501);
    assert_true(moving > 100); /* the commands change: the check is not on a constant */
}

int og_sim_cli(const std::string &args, std::string &err)
{
    const char *bin = std::getenv("OG_BIN");
    std::string cmd = std::string(bin ? bin : "build/bin") + "/og-sim " + args +
                      " >/dev/null 2>/tmp/og-sim-test.err";
    int st = std::system(cmd.c_str());
    err.clear();
    if (std::FILE *f = std::fopen("/tmp/og-sim-test.err", "r")) {
        char buf[1024];
        size_t n = std::fread(buf, 1, sizeof(buf) - 1, f);
        err.assign(buf, n);
        std::fclose(f);
    }
    std::remove("/tmp/og-sim-test.err");
    return WIFEXITED(st) ? WEXITSTATUS(st) : -1;
}

void test_cli_writes_the_summary_json_with_every_key(void **state)
{
    (void)state;
    std::string err;
    assert_int_equal(og_sim_cli("--duration 0.3 --summary-json /tmp/og-sim-test.json", err), 0);
    std::FILE *f = std::fopen("/tmp/og-sim-test.json", "r");
    assert_non_null(f);
    char buf[2048];
    size_t n = std::fread(buf, 1, sizeof(buf) - 1, f);
    buf[n] = '\0';
    std::fclose(f);
    std::remove("/tmp/og-sim-test.json");
    for (const char *key :
         {"\"max_joint_error_m\"", "\"rms_joint_error_m\"", "\"max_cartesian_error_m\"",
          "\"peak_force_n\"", "\"realtime_factor\"", "\"cycles\": 300"}) {
        if (std::strstr(buf, key) == nullptr) {
            print_error("summary lacks %s: %s\n", key, buf);
            fail();
        }
    }
}

void test_cli_rejects_bad_input_naming_it_and_writes_nothing(void **state)
{
    (void)state;
    std::string err;
    std::FILE *f = std::fopen("/tmp/og-sim-bad-plant.ini", "w");
    assert_non_null(f);
    std::fputs("[dynamics]\nplatform_mass_kg = heavy\n", f);
    std::fclose(f);
    std::remove("/tmp/og-sim-test.csv");
    assert_int_equal(
        og_sim_cli("--plant /tmp/og-sim-bad-plant.ini --log /tmp/og-sim-test.csv", err), 1);
    assert_non_null(std::strstr(err.c_str(), "/tmp/og-sim-bad-plant.ini:2"));
    assert_non_null(std::strstr(err.c_str(), "platform_mass_kg"));
    assert_null(std::fopen("/tmp/og-sim-test.csv", "r"));
    std::remove("/tmp/og-sim-bad-plant.ini");

    assert_int_equal(og_sim_cli("--duration abc", err), 1);
    assert_non_null(std::strstr(err.c_str(), "--duration 'abc'"));
    assert_int_equal(og_sim_cli("--path square", err), 1);
    assert_non_null(std::strstr(err.c_str(), "--path 'square'"));
    assert_int_equal(og_sim_cli("--log /nonexistent/dir/x.csv", err), 1);
    assert_non_null(std::strstr(err.c_str(), "/nonexistent/dir/x.csv: cannot write"));
}

// --config given twice: the second file's keys override the first's (an identified [dynamics]
// over the machine's config); a bad overlay is refused naming its file and line, nothing run.
void test_cli_config_overlays_apply_in_order_and_a_bad_one_is_named(void **state)
{
    (void)state;
    std::string err;
    std::FILE *f = std::fopen("/tmp/og-sim-overlay.ini", "w");
    assert_non_null(f);
    std::fputs("[servo]\nperiod_us = 4000\n", f);
    std::fclose(f);
    std::remove("/tmp/og-sim-overlay.json");
    assert_int_equal(og_sim_cli("--config config/orthoglide.ini --config /tmp/og-sim-overlay.ini "
                                "--duration 0.1 --summary-json /tmp/og-sim-overlay.json",
                                err),
                     0);
    std::FILE *j = std::fopen("/tmp/og-sim-overlay.json", "r");
    assert_non_null(j);
    char buf[4096];
    size_t n = std::fread(buf, 1, sizeof(buf) - 1, j);
    buf[n] = '\0';
    std::fclose(j);
    assert_non_null(std::strstr(buf, "\"servo_period_s\": 0.004,"));
    assert_non_null(std::strstr(buf, "\"cycles\": 25,"));
    f = std::fopen("/tmp/og-sim-overlay.ini", "w");
    assert_non_null(f);
    std::fputs("[dynamics]\n\ncarriage_mass_kg = 15 16\n", f);
    std::fclose(f);
    std::remove("/tmp/og-sim-overlay.json");
    assert_int_equal(og_sim_cli("--config config/orthoglide.ini --config /tmp/og-sim-overlay.ini "
                                "--summary-json /tmp/og-sim-overlay.json",
                                err),
                     1);
    assert_non_null(std::strstr(err.c_str(), "/tmp/og-sim-overlay.ini:3"));
    assert_non_null(std::strstr(err.c_str(), "carriage_mass_kg"));
    assert_null(std::fopen("/tmp/og-sim-overlay.json", "r"));
    std::remove("/tmp/og-sim-overlay.ini");
}

} // namespace

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(
            test_thesis_path_tracks_within_5_um_max_and_1_5_um_rms_when_plant_equals_model),
        cmocka_unit_test(
            test_thesis_program_tracks_every_line_within_10_um_at_1_ms_and_30_um_at_4_ms),
        cmocka_unit_test(test_feedforward_lead_of_one_and_a_half_periods_beats_one_and_two),
        cmocka_unit_test(test_with_a_current_lag_the_best_lead_grows_by_the_lag),
        cmocka_unit_test(test_restoring_the_integral_keeps_the_arc_after_a_dwell_of_any_length),
        cmocka_unit_test(test_a_blended_chord_circle_runs_at_its_feed_within_p_in_og_sim),
        cmocka_unit_test(test_heavier_plant_with_more_friction_tracks_within_100_um),
        cmocka_unit_test(test_same_run_twice_gives_an_identical_log),
        cmocka_unit_test(test_force_applied_is_the_command_of_two_rows_before),
        cmocka_unit_test(test_cli_writes_the_summary_json_with_every_key),
        cmocka_unit_test(test_cli_rejects_bad_input_naming_it_and_writes_nothing),
        cmocka_unit_test(test_cli_config_overlays_apply_in_order_and_a_bad_one_is_named),
    };
    return cmocka_run_group_tests_name("og-sim", tests, NULL, NULL);
}
