// og-sim - the computed-torque loop of the firmware core against the plant, in one process.
//
//   og-sim [--config F]... [--plant F] [--path thesis-circle | --program PROG.ngc] [--duration S]
//          [--log FILE.csv] [--summary-json FILE] [--pause-cycles N[,N...]]
//
// A program (docs/gcode.md) is pre-checked as a whole first (refused with its violations, nothing
// run), starts at the isotropic pose and runs to its end, then 0.5 s held (or for --duration);
// an M0 resumes at once, or (--pause-cycles) M0 number k after N_k servo periods, as the
// operator of an HIL run resumed it (og-firmware's summary "pause_cycles"); the default duration
// grows by the pauses. The path runs for --duration (12 s).
// Prints the summary JSON on stdout (and into FILE with --summary-json). Exit 0 when the run
// completed without a controller fault, 1 on a fault or bad input, 2 on usage errors.
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <exception>
#include <string>
#include <vector>

#include "sim_plant/og_sim.hpp"
#include "sim_plant/plant_config.hpp"

extern "C" {
#include "firmware/canopen.h"
#include "firmware/motion.h"
#include "firmware/og_error.h"
#include "hal/linux/og_program.h"
#include "hal/linux/og_report.h"
}

namespace {

const char usage[] =
    "usage: og-sim [--config F]... [--plant F] [--path thesis-circle | --program PROG.ngc]\n"
    "              [--duration S] [--log FILE.csv] [--summary-json FILE]\n"
    "              [--pause-cycles N[,N...]]\n";

int fail(const std::string &msg)
{
    std::fprintf(stderr, "og-sim: %s\n", msg.c_str());
    return 1;
}

std::string summary_json(const og::sim::SimSummary &s, double wall_s, double period_s,
                         int substeps)
{
    char lines[4096], measured[4096], buf[10240];
    og_track_lines_json(&s.track, lines, sizeof(lines));
    og_track_lines_json(&s.measured, measured, sizeof(measured));
    std::snprintf(buf, sizeof(buf),
                  "{\"cycles\": %ld, \"duration_s\": %.6g, \"servo_period_s\": %.6g, "
                  "\"plant_substeps\": %d, \"max_joint_error_m\": %.6e, "
                  "\"rms_joint_error_m\": %.6e, \"max_cartesian_error_m\": %.6e, "
                  "\"peak_force_n\": %.6g, \"saturated_cycles\": %ld, \"fault\": \"%s\", "
                  "\"fault_time_s\": %.6g, \"wall_s\": %.6g, \"realtime_factor\": %.6g, "
                  "\"pauses_resumed\": %ld, \"max_joint_error_measured_m\": %.6e, "
                  "\"by_line\": %s, \"by_line_measured\": %s}",
                  s.cycles, s.duration_s, period_s, substeps, s.max_joint_error_m,
                  s.rms_joint_error_m, s.max_cartesian_error_m, s.peak_force_n,
                  s.saturated_cycles, s.fault != OG_SERVO_OK ? og_servo_fault_name(s.fault) : "",
                  s.fault_time_s, wall_s, wall_s > 0 ? s.duration_s / wall_s : 0.0,
                  s.pauses_resumed, s.measured.max_joint_error_m, lines, measured);
    return buf;
}

} // namespace

int main(int argc, char **argv)
{
    std::vector<const char *> config_paths;
    const char *plant_path = nullptr, *log_path = nullptr;
    const char *summary_path = nullptr, *path_name = nullptr, *program_path = nullptr;
    double duration_s = -1;
    std::vector<long> pause_cycles;

    for (int a = 1; a < argc; a++) {
        const char *arg = argv[a];
        if (std::strcmp(arg, "--help") == 0 || std::strcmp(arg, "-h") == 0) {
            std::fputs(usage, stdout);
            return 0;
        }
        if (a + 1 >= argc) {
            std::fprintf(stderr, "og-sim: %s needs a value\n%s", arg, usage);
            return 2;
        }
        const char *val = argv[++a];
        if (std::strcmp(arg, "--config") == 0) {
            config_paths.push_back(val);
        } else if (std::strcmp(arg, "--plant") == 0) {
            plant_path = val;
        } else if (std::strcmp(arg, "--path") == 0) {
            path_name = val;
        } else if (std::strcmp(arg, "--program") == 0) {
            program_path = val;
        } else if (std::strcmp(arg, "--log") == 0) {
            log_path = val;
        } else if (std::strcmp(arg, "--summary-json") == 0) {
            summary_path = val;
        } else if (std::strcmp(arg, "--duration") == 0) {
            char *end;
            duration_s = std::strtod(val, &end);
            if (end == val || *end != '\0' || !std::isfinite(duration_s) || duration_s <= 0 ||
                duration_s > 3600) {
                return fail(std::string("--duration '") + val + "' must be a number in (0, 3600] s");
            }
        } else if (std::strcmp(arg, "--pause-cycles") == 0) {
            const char *p = val;
            for (;;) {
                char *end;
                const long n = std::strtol(p, &end, 10);
                if (end == p || n < 1 || n > 100000000 || (*end != ',' && *end != '\0') ||
                    pause_cycles.size() >= 64) {
                    return fail(std::string("--pause-cycles '") + val +
                                "' must be up to 64 counts of periods in 1..1e8, comma-separated");
                }
                pause_cycles.push_back(n);
                if (*end == '\0') {
                    break;
                }
                p = end + 1;
            }
        } else {
            std::fprintf(stderr, "og-sim: unknown option '%s'\n%s", arg, usage);
            return 2;
        }
    }
    if (path_name != nullptr && program_path != nullptr) {
        std::fprintf(stderr, "og-sim: --path and --program exclude each other\n%s", usage);
        return 2;
    }
    if (program_path == nullptr && path_name == nullptr) {
        path_name = "thesis-circle";
    }
    if (path_name != nullptr && std::strcmp(path_name, "thesis-circle") != 0) {
        return fail(std::string("--path '") + path_name + "': unknown path (known: thesis-circle)");
    }

    og_config cfg;
    og_config_defaults(&cfg);
    for (const char *config_path : config_paths) {
        char err[512];
        if (og_config_load(config_path, &cfg, err, sizeof(err)) != 0) {
            return fail(err);
        }
    }
    og::plant::PlantParams plant;
    try {
        if (plant_path != nullptr) {
            plant = og::plant::load_plant_config(plant_path);
        }
    } catch (const std::exception &e) {
        return fail(e.what());
    }

    // The motion: the thesis path as a plan of one segment, or the program, pre-checked.
    static og_plan_entry path_storage[2];
    og_plan path_plan;
    static og_program prog;
    const og_plan *plan = &path_plan;
    if (program_path != nullptr) {
        char err[512];
        og_co_cfg co;
        og_co_cfg_defaults(&co);
        co.sync_period_us = (uint32_t)std::lround((double)cfg.machine.servo_period_s * 1e6);
        og_co_budget budget;
        og_co_budget_compute(&co, &budget);
        og_gcode_setup gs;
        og_config_gcode_setup(&cfg, &gs);
        int prc = og_program_load(&prog, program_path, &cfg.machine, &gs,
                                  (double)budget.cyclic_load, cfg.max_duration_s, err,
                                  sizeof(err));
        if (prc != 0) {
            if (prc == 1 && prog.plan.count > 0) {
                og_program_print_check(stderr, &prog);
            }
            og_program_free(&prog);
            return fail(std::string(err) + "; nothing ran");
        }
        plan = &prog.plan;
        if (duration_s < 0) {
            long paused = 0;
            for (long n : pause_cycles) {
                paused += n;
            }
            duration_s = (double)prog.plan.duration_s + 0.5 +
                         (double)paused * (double)cfg.machine.servo_period_s;
        }
        path_name = program_path;
    } else {
        og_traj traj;
        og_violation v;
        int terr = og_traj_thesis_circle(&cfg.machine, &cfg.circle, &traj, &v);
        if (terr == OG_OK) {
            terr = og_mot_plan_single(&cfg.machine, &traj, &path_plan, path_storage, 2);
        }
        if (terr != OG_OK) {
            char msg[256];
            return fail(std::string("thesis-circle: ") +
                        og_report_violation(msg, sizeof(msg), terr, &v));
        }
        if (duration_s < 0) {
            duration_s = 12.0;
        }
    }

    // Open every output before the run so a bad path costs nothing.
    std::FILE *log = nullptr;
    if (log_path != nullptr && (log = std::fopen(log_path, "w")) == nullptr) {
        return fail(std::string(log_path) + ": cannot write the log: " + std::strerror(errno));
    }
    std::FILE *sj = nullptr;
    if (summary_path != nullptr && (sj = std::fopen(summary_path, "w")) == nullptr) {
        if (log != nullptr) {
            std::fclose(log);
        }
        return fail(std::string(summary_path) + ": cannot write the summary: " +
                    std::strerror(errno));
    }
    static char logbuf[1 << 20];
    if (log != nullptr) {
        std::setvbuf(log, logbuf, _IOFBF, sizeof(logbuf));
        og::sim::write_log_header(log);
    }

    og::sim::SimOptions opt;
    opt.duration_s = duration_s;
    opt.log = log;
    opt.pause_cycles = pause_cycles;
    og::sim::SimSummary sum;
    auto t0 = std::chrono::steady_clock::now();
    try {
        sum = og::sim::run_closed_loop(cfg, plant, *plan, opt);
    } catch (const std::exception &e) {
        if (log != nullptr) {
            std::fclose(log);
        }
        if (sj != nullptr) {
            std::fclose(sj);
        }
        return fail(e.what());
    }
    auto t1 = std::chrono::steady_clock::now();
    double wall_s = std::chrono::duration<double>(t1 - t0).count();

    int rc = 0;
    if (log != nullptr && std::fclose(log) != 0) {
        rc = fail(std::string(log_path) + ": write failed");
    }
    std::string json = summary_json(sum, wall_s, (double)cfg.machine.servo_period_s, plant.substeps);
    std::printf("%s\n", json.c_str());
    std::fprintf(stderr,
                 "og-sim: %.6g s of %s: max joint error %.2f um, RMS %.2f um, max Cartesian "
                 "error %.2f um, peak force %.1f N, %.0fx real time\n",
                 sum.duration_s, path_name, sum.max_joint_error_m * 1e6,
                 sum.rms_joint_error_m * 1e6, sum.max_cartesian_error_m * 1e6, sum.peak_force_n,
                 wall_s > 0 ? sum.duration_s / wall_s : 0.0);
    if (sj != nullptr) {
        std::fprintf(sj, "%s\n", json.c_str());
        if (std::fclose(sj) != 0) {
            rc = fail(std::string(summary_path) + ": write failed");
        }
    }
    if (sum.fault != OG_SERVO_OK) {
        char msg[64];
        std::snprintf(msg, sizeof(msg), "%.6g", sum.fault_time_s);
        rc = fail(std::string("the controller faulted at t = ") + msg + " s: " +
                  og_servo_fault_name(sum.fault));
    }
    og_program_free(&prog);
    return rc;
}
