// og_sim.cpp - the offline closed loop: firmware core + plant, one period of actuation delay.
#include "sim_plant/og_sim.hpp"

#include <array>
#include <cmath>
#include <stdexcept>
#include <string>

extern "C" {
#include "firmware/servo.h"
#include "hal/linux/og_track.h"
#include "firmware/drive.h"
#include "firmware/dynamics.h"
#include "firmware/kinematics.h"
#include "firmware/motion.h"
}
#include "sim_plant/plant.hpp"

namespace og::sim {

void write_log_header(std::FILE *log)
{
    std::fputs("t_s,px_d_m,py_d_m,pz_d_m,px_m,py_m,pz_m,"
               "q1_d_m,q2_d_m,q3_d_m,q1_m,q2_m,q3_m,"
               "qd1_d_m_s,qd2_d_m_s,qd3_d_m_s,qd1_m_s,qd2_m_s,qd3_m_s,"
               "qdd1_d_m_s2,qdd2_d_m_s2,qdd3_d_m_s2,qdd1_m_s2,qdd2_m_s2,qdd3_m_s2,"
               "force1_n,force2_n,force3_n,cmd1_permille,cmd2_permille,cmd3_permille,fault\n",
               log);
}

namespace {

// Append x with a fixed number of decimals to *out: the log's hot path, about ten times faster
// than printf("%.10g"). Values beyond 1e9 or non-finite are written with printf.
char *put_fixed(char *out, double x, int decimals)
{
    static const double scale[] = {1, 1e1, 1e2, 1e3, 1e4, 1e5, 1e6, 1e7, 1e8, 1e9, 1e10};
    if (!std::isfinite(x) || std::fabs(x) >= 1e9) {
        return out + std::sprintf(out, "%.10g", x);
    }
    if (x < 0) {
        *out++ = '-';
        x = -x;
    }
    const unsigned long long v = (unsigned long long)std::llround(x * scale[decimals]);
    const unsigned long long p10 = (unsigned long long)scale[decimals];
    unsigned long long ip = v / p10, fp = v % p10;
    char tmp[24];
    int n = 0;
    do {
        tmp[n++] = (char)('0' + ip % 10);
        ip /= 10;
    } while (ip != 0);
    while (n > 0) {
        *out++ = tmp[--n];
    }
    if (decimals > 0) {
        *out++ = '.';
        for (int k = decimals - 1; k >= 0; k--) {
            out[k] = (char)('0' + fp % 10);
            fp /= 10;
        }
        out += decimals;
    }
    return out;
}

char *put3(char *out, const double v[3], int decimals)
{
    for (int i = 0; i < 3; i++) {
        *out++ = ',';
        out = put_fixed(out, v[i], decimals);
    }
    return out;
}

// One CSV row at t_k: the state latched at t_k, the force the drives applied over
// [t_{k-1}, t_k), and the command computed now (applied over [t_{k+1}, t_{k+2})).
// Positions to 0.1 nm, velocities to 1 nm/s, accelerations to 1 um/s^2, forces to
// 1 mN. qdd is the true mean acceleration over the last period (velocity difference).
void write_row(std::FILE *log, double t, const og_traj_sample &d, const Eigen::Vector3d &p,
               const Eigen::Vector3d &q, const Eigen::Vector3d &qd, const Eigen::Vector3d &qdd,
               const Eigen::Vector3d &force, const std::array<int16_t, 3> &cmd, int fault)
{
    char line[1024];
    char *o = put_fixed(line, t, 6);
    const double pd[3] = {(double)d.p_m[0], (double)d.p_m[1], (double)d.p_m[2]};
    const double qdes[3] = {(double)d.q_m[0], (double)d.q_m[1], (double)d.q_m[2]};
    const double qd_des[3] = {(double)d.qd_m_s[0], (double)d.qd_m_s[1], (double)d.qd_m_s[2]};
    const double qdd_des[3] = {(double)d.qdd_m_s2[0], (double)d.qdd_m_s2[1],
                               (double)d.qdd_m_s2[2]};
    o = put3(o, pd, 10);
    o = put3(o, p.data(), 10);
    o = put3(o, qdes, 10);
    o = put3(o, q.data(), 10);
    o = put3(o, qd_des, 9);
    o = put3(o, qd.data(), 9);
    o = put3(o, qdd_des, 6);
    o = put3(o, qdd.data(), 6);
    o = put3(o, force.data(), 3);
    const double c[3] = {(double)cmd[0], (double)cmd[1], (double)cmd[2]};
    o = put3(o, c, 0);
    o += std::sprintf(o, ",%d\n", fault);
    std::fwrite(line, 1, (size_t)(o - line), log);
}

} // namespace

SimSummary run_closed_loop(const og_config &cfg, const og::plant::PlantParams &plant_params,
                           const og_traj &traj, const SimOptions &opt)
{
    og_plan_entry storage[2];
    og_plan plan;
    if (og_mot_plan_single(&cfg.machine, &traj, &plan, storage, 2) != OG_OK) {
        throw std::runtime_error("og-sim: the trajectory cannot be sampled at its end");
    }
    return run_closed_loop(cfg, plant_params, plan, opt);
}

SimSummary run_closed_loop(const og_config &cfg, const og::plant::PlantParams &plant_params,
                           const og_plan &plan, const SimOptions &opt)
{
    const og_machine &m = cfg.machine;
    const double period = (double)m.servo_period_s;
    const long n = std::lround(opt.duration_s / period);
    const long n_pre = std::lround(opt.hold_before_s / period);
    og::plant::Plant plant(plant_params);

    og_servo_config servo_cfg;
    og_servo_state st;
    og_config_servo(&cfg, &servo_cfg);
    og_servo_init(&st);

    // Start at rest where the controller believes the motion starts.
    og_traj_sample d;
    if (og_plan_sample_at(&m, &plan, 0, &d, nullptr) != OG_OK) {
        throw std::runtime_error("og-sim: the plan cannot be sampled at t = 0");
    }
    og_mot mo;
    og_mot_init(&mo, &m, d.q_m);
    Eigen::Vector3d q0((double)d.q_m[0], (double)d.q_m[1], (double)d.q_m[2]);
    plant.reset_joints(q0 + plant_params.encoder_offset_m);

    // Before t = 0 the machine was already held at rest by the loop: the drives start with the
    // static force (gravity) in their command, not with zero.
    og_real zero[3] = {0, 0, 0}, hold[3];
    if (og_dyn_inverse(&m, d.q_m, zero, zero, hold) != OG_OK) {
        throw std::runtime_error("og-sim: no static force at the start of the trajectory");
    }
    std::array<int16_t, 3> pending;
    for (int i = 0; i < 3; i++) {
        pending[i] = og_drive_force_to_permille(&m, hold[i], nullptr);
    }
    plant.set_force_permille(pending);
    plant.settle_force();

    SimSummary sum;
    og_track track, measured;
    og_track_init(&track);
    og_track_init(&measured);
    Eigen::Vector3d qd_prev = plant.qd_m_s();
    long paused_cycles = 0;
    for (long k = -n_pre; k <= n; k++) {
        const double t = (double)k * period;

        // The drives latch position and velocity actual at the period start.
        og_servo_feedback fb;
        const std::array<int32_t, 3> pos = plant.encoder_position_inc();
        const std::array<int32_t, 3> vel = plant.encoder_velocity_inc_s();
        for (int i = 0; i < 3; i++) {
            fb.position_inc[i] = pos[i];
            fb.velocity_inc_s[i] = vel[i];
            fb.fresh[i] = true;
        }

        // The motion supervisor holds the start until t = 0 (within 10 um: the float build's
        // MGD(MGI) round trip), then runs the plan; nobody is
        // there to resume an M0: it resumes at once.
        if (k == 0 && og_mot_start(&mo, &m, &plan, (og_real)1e-5) != OG_OK) {
            throw std::runtime_error("og-sim: the plan does not start where the machine is");
        }
        if (mo.state == OG_MOT_PAUSED) {
            const std::size_t kp = (std::size_t)sum.pauses_resumed;
            const long want = kp < opt.pause_cycles.size() && opt.pause_cycles[kp] > 1
                                  ? opt.pause_cycles[kp]
                                  : 1;
            if (paused_cycles >= want) {
                og_mot_resume(&mo);
                sum.pauses_resumed++;
                paused_cycles = 0;
            }
        }
        // The desired state and the feedforward as og-firmware's cycle has them (motion.h).
        og_traj_sample ff;
        if (og_mot_step_ff(&mo, &m, m.servo_period_s,
                           servo_cfg.feedforward_lead_periods * m.servo_period_s, &d,
                           &ff) != OG_OK) {
            throw std::runtime_error("og-sim: the plan cannot be sampled at t = " +
                                     std::to_string(t));
        }
        paused_cycles += mo.state == OG_MOT_PAUSED ? 1 : 0;
        og_servo_command out;
        int rc = og_servo_cycle(&m, &servo_cfg, &st, &d, &ff, &fb, (og_real)t, m.servo_period_s,
                                &out);
        if (rc != OG_OK && sum.fault == OG_SERVO_OK) {
            sum.fault = st.fault;
            sum.fault_time_s = t;
        }
        std::array<int16_t, 3> cmd;
        bool any_sat = false;
        for (int i = 0; i < 3; i++) {
            cmd[i] = out.torque_permille[i];
            any_sat = any_sat || out.ctl.saturated[i];
        }
        sum.saturated_cycles += any_sat ? 1 : 0;

        // Figures and log of this period's state, from the motion's start on.
        const Eigen::Vector3d q_true = plant.measured_q_m();
        const Eigen::Vector3d qd_true = plant.qd_m_s();
        const Eigen::Vector3d qdd_true = (qd_true - qd_prev) / period;
        qd_prev = qd_true;
        if (k >= 0 && t >= opt.settle_s) {
            const double q_d[3] = {(double)d.q_m[0], (double)d.q_m[1], (double)d.q_m[2]};
            const double p_d[3] = {(double)d.p_m[0], (double)d.p_m[1], (double)d.p_m[2]};
            og_track_add_line(&track, og_mot_line(&mo), q_d, q_true.data(), p_d,
                              plant.p_m().data());
            const double q_meas[3] = {(double)out.q_m[0], (double)out.q_m[1],
                                      (double)out.q_m[2]};
            double p_meas[3];
            og_real q_r[3] = {out.q_m[0], out.q_m[1], out.q_m[2]}, p_r[3];
            if (og_kin_mgd(&m, q_r, p_r) == OG_OK) {
                p_meas[0] = (double)p_r[0];
                p_meas[1] = (double)p_r[1];
                p_meas[2] = (double)p_r[2];
            } else {
                p_meas[0] = p_meas[1] = p_meas[2] = 0;
            }
            og_track_add_line(&measured, og_mot_line(&mo), q_d, q_meas, p_d, p_meas);
        }
        const Eigen::Vector3d &applied = plant.applied_force_n();
        sum.peak_force_n = std::fmax(sum.peak_force_n, applied.cwiseAbs().maxCoeff());
        if (opt.log != nullptr && k >= 0) {
            write_row(opt.log, t, d, plant.p_m(), q_true, qd_true, qdd_true, applied, cmd,
                      (int)st.fault);
        }
        if (k == n) {
            break;
        }

        // The previous period's command reaches the drives at this SYNC; this one waits.
        plant.set_force_permille(pending);
        pending = cmd;
        og::plant::KinStatus ks = plant.advance(period);
        if (ks != og::plant::KinStatus::ok) {
            throw std::runtime_error(std::string("og-sim: the plant failed at t = ") +
                                     std::to_string(t) + " s: " + og::plant::to_string(ks));
        }
        sum.cycles += k >= 0 ? 1 : 0;
    }
    sum.duration_s = (double)sum.cycles * period;
    sum.max_joint_error_m = track.max_joint_error_m;
    sum.rms_joint_error_m = og_track_rms_m(&track);
    sum.max_cartesian_error_m = track.max_cartesian_error_m;
    sum.track = track;
    sum.measured = measured;
    return sum;
}

} // namespace og::sim
