// test_og_sim.cpp - the offline closed loop (firmware core + plant): the thesis path's tracking
// figures as bounds computed from the run, determinism, and og-sim's command line.
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <string>
#include <sys/wait.h>

#include "sim_plant/og_sim.hpp"
#include "sim_plant/plant_params.hpp"

// cmocka's macros (fail, ...) clash with the C++ headers: include it last.
extern "C" {
#include "og_test.h"
}

namespace {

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
// issue: max joint error after 50 ms <= 15 um, RMS <= 5 um (measured 11.1 um and 1.19 um in
// the double build). The float core keeps the same bounds.
void test_thesis_path_tracks_within_15_um_max_and_5_um_rms_when_plant_equals_model(void **state)
{
    (void)state;
    Run r = run(og::plant::PlantParams{}, 12.0, false);
    std::printf("plant = model: max %.3g m, rms %.3g m, cartesian %.3g m, peak force %.4g N\n",
                r.sum.max_joint_error_m, r.sum.rms_joint_error_m, r.sum.max_cartesian_error_m,
                r.sum.peak_force_n);
    assert_int_equal(r.sum.cycles, 12000);
    assert_int_equal(r.sum.fault, OG_SERVO_OK);
    assert_true(r.sum.max_joint_error_m <= 15e-6);
    assert_true(r.sum.rms_joint_error_m <= 5e-6);
    assert_true(r.sum.max_cartesian_error_m <= 20e-6);
    /* The run moved: the z drive carries the weight, 421.8 N at rest. */
    assert_true(r.sum.peak_force_n > 400);
}

// Masses +10 %, friction +20 % in the plant only: the integrator and feedback absorb it
// (measured 59 um max, 5.3 um RMS); bounds with a margin of about 1.7x.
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
    double cmd[2][3] = {{0, 0, 0}, {0, 0, 0}}; /* rows k - 2 and k - 1 */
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
    for (const char *key : {"\"max_joint_error_m\"", "\"rms_joint_error_m\"",
                            "\"max_cartesian_error_m\"", "\"peak_force_n\"",
                            "\"realtime_factor\"", "\"cycles\": 300"}) {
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
    assert_int_equal(og_sim_cli("--plant /tmp/og-sim-bad-plant.ini --log /tmp/og-sim-test.csv",
                                err),
                     1);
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

} // namespace

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(
            test_thesis_path_tracks_within_15_um_max_and_5_um_rms_when_plant_equals_model),
        cmocka_unit_test(test_heavier_plant_with_more_friction_tracks_within_100_um),
        cmocka_unit_test(test_same_run_twice_gives_an_identical_log),
        cmocka_unit_test(test_force_applied_is_the_command_of_two_rows_before),
        cmocka_unit_test(test_cli_writes_the_summary_json_with_every_key),
        cmocka_unit_test(test_cli_rejects_bad_input_naming_it_and_writes_nothing),
    };
    return cmocka_run_group_tests_name("og-sim", tests, NULL, NULL);
}
