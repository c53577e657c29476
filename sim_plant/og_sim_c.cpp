// og_sim_c.cpp - C entry to the offline closed loop, for og-bench.
#include "sim_plant/og_sim_c.h"

#include <cstdio>
#include <exception>

#include "sim_plant/og_sim.hpp"
#include "sim_plant/plant_params.hpp"

extern "C" int og_sim_thesis_run(const og_config *cfg, double duration_s,
                                 double *max_joint_error_m, char *err, size_t err_len)
{
    og_traj traj;
    og_violation v;
    if (og_traj_thesis_circle(&cfg->machine, &cfg->circle, &traj, &v) != OG_OK) {
        std::snprintf(err, err_len, "the thesis path is not legal on this machine");
        return -1;
    }
    og::sim::SimOptions opt;
    opt.duration_s = duration_s;
    try {
        og::sim::SimSummary s = og::sim::run_closed_loop(*cfg, og::plant::PlantParams{}, traj, opt);
        if (max_joint_error_m != nullptr) {
            *max_joint_error_m = s.max_joint_error_m;
        }
    } catch (const std::exception &e) {
        std::snprintf(err, err_len, "%s", e.what());
        return -1;
    }
    return 0;
}
