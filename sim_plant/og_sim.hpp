// og_sim.hpp - the offline closed loop: the firmware core (C) drives the plant (C++), no CAN.
//
// One servo period k: the drives latch the encoders at t_k; the controller samples the desired
// motion at t_k and computes the force; that command reaches the drives at the next period and
// is applied over [t_{k+1}, t_{k+2}) (one period of actuation delay, as a synchronous RPDO on
// CANopen); the force is quantized to the drive's permille. Time is passed in: the loop never
// reads a clock, so two runs of the same input give the same log.
#ifndef OG_SIM_HPP
#define OG_SIM_HPP

#include <cstdio>
#include <string>
#include <vector>

extern "C" {
#include "firmware/planner.h"
#include "firmware/servo.h"
#include "firmware/trajectory.h"
#include "hal/linux/og_config.h"
#include "hal/linux/og_track.h"
}
#include "sim_plant/plant_params.hpp"

namespace og::sim {

// What to run and where to log.
struct SimOptions {
    double duration_s = 12.0;       // simulated time from the motion's start, thesis: 12 s
    double hold_before_s = 0.5;     // the loop holds the start pose this long before t = 0
    double settle_s = 0.05;         // error figures skip the first settle_s
    std::FILE *log = nullptr;       // CSV log, one row per period; nullptr: none
    // M0 pause k lasts pause_cycles[k] servo periods (as an operator's resume that came then:
    // og-firmware's summary "pause_cycles" replays an HIL run); beyond the list, or 0: one
    // period (resumed at once).
    std::vector<long> pause_cycles;
};

// The figures of one run. Errors are desired minus true (the true joint expressed in the
// controller's coordinates, q_true - encoder offset, unquantized).
struct SimSummary {
    long cycles = 0;                  // periods from t = 0 on
    double duration_s = 0;
    double max_joint_error_m = 0;     // max over axes and periods after settle_s
    double rms_joint_error_m = 0;     // RMS over axes and periods after settle_s
    double max_cartesian_error_m = 0; // max |p_d - p_true| after settle_s
    double peak_force_n = 0;          // max |applied force| over axes and the whole run
    long saturated_cycles = 0;        // periods with an axis at the drive limit
    og_track track{};                 // the figures, also per program line
    og_track measured{};              // the same with the joints as the controller measures
                                      // them (encoder increments): og-firmware's figures
    long pauses_resumed = 0;          // M0 pauses met (resumed at once: no operator)
    og_servo_fault fault = OG_SERVO_OK; // latched by the servo supervision
    double fault_time_s = -1;         // when it latched, -1 when none
};

// Run the closed loop of cfg (controller model, servo, gains) against plant on the trajectory
// traj. The plant starts at rest at the trajectory's start (true joint = q_d(0) + offset), its
// drives preloaded with the model's static force; the loop then holds that pose for
// hold_before_s (as a machine enabled before its program starts) and the motion starts at t = 0.
// Only t >= 0 is logged and counted.
// Throws og::plant::KinematicsError / std::runtime_error when the plant cannot be assembled or
// the trajectory cannot be sampled.
SimSummary run_closed_loop(const og_config &cfg, const og::plant::PlantParams &plant,
                           const og_traj &traj, const SimOptions &opt);

// The same on a plan (a part program: hal/linux/og_program.h), run by the motion supervisor
// (firmware/motion.h) from t = 0; an M0 pause resumes after opt.pause_cycles (at once by
// default: nobody to press the button).
SimSummary run_closed_loop(const og_config &cfg, const og::plant::PlantParams &plant,
                           const og_plan &plan, const SimOptions &opt);

// Write the CSV header of the log (the columns of one row of run_closed_loop).
void write_log_header(std::FILE *log);

} // namespace og::sim

#endif
