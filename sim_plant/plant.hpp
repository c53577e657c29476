// plant.hpp - the true Orthoglide the controller drives: mechanics, friction, drives, encoders.
//
// State: joint positions q and velocities qd (the platform point p follows by Newton, warm
// started). advance(dt) holds the drive command over dt and integrates with RK4 in fixed
// substeps (params.substeps per servo period); time is passed in, no clock is read, nothing is
// allocated, so the same inputs give bit-identical states. docs/plant.md has the models.
//
//   Plant plant(load_plant_config("config/plant.ini"));
//   plant.reset_pose(Eigen::Vector3d::Zero());       // isotropic pose, at rest
//   plant.set_force_permille({100, 0, -20});         // CiA 402 target torque, permille of rated
//   if (plant.advance(1e-3) != KinStatus::ok) ...    // one servo period
//   auto pos = plant.encoder_position_inc();         // CiA 402 position actual, increments
#ifndef OG_PLANT_HPP
#define OG_PLANT_HPP

#include <array>
#include <cstdint>

#include <Eigen/Core>

#include "sim_plant/plant_config.hpp"
#include "sim_plant/plant_model.hpp"
#include "sim_plant/plant_params.hpp"

namespace og::plant {

class Plant {
  public:
    // The plant at the isotropic pose (p = 0), at rest, zero command. Throws ConfigError on bad
    // parameters, KinematicsError when the pose p = 0 cannot be assembled.
    explicit Plant(const PlantParams &params);

    // Put the machine at joint positions q_m with velocities qd_m_s; the drives restart with a
    // zero command and zero applied force, time restarts at 0. Throws KinematicsError when q_m
    // cannot be assembled (std::invalid_argument when not finite).
    void reset_joints(const Eigen::Vector3d &q_m,
                      const Eigen::Vector3d &qd_m_s = Eigen::Vector3d::Zero());

    // As reset_joints at the joints of the platform point p_m (inverse model), at rest.
    void reset_pose(const Eigen::Vector3d &p_m);

    // Drive command, held until the next call: permille of rated force (CiA 402 0x6071), clamped
    // to +-force_max_permille and rounded to a multiple of force_quantum_permille.
    void set_force_permille(const std::array<int16_t, 3> &permille);

    // The same from newtons: rounded to the nearest permille, then as set_force_permille.
    // Throws std::invalid_argument when not finite.
    void set_force_n(const Eigen::Vector3d &force_n);

    // The current loop has settled on the command held: the applied force equals it now (a
    // drive that was already holding it, as og-sim's start at rest; without it a current lag
    // starts from zero force).
    void settle_force()
    {
        applied_force_n_ = command_force_n_;
    }

    // Advance the physics by dt_s (usually the servo period) in n = ceil(dt / h) equal RK4
    // substeps, h = servo_period_s / substeps, the command held. On a kinematic failure the
    // state stays at the start of the failing substep (or at a friction reversal located inside
    // it), time_s() says where, and the status says why. Throws std::invalid_argument for
    // dt_s < 0 or not finite; dt_s = 0 does nothing.
    [[nodiscard]] KinStatus advance(double dt_s);

    // True mechanical state.
    const Eigen::Vector3d &q_m() const
    {
        return q_m_;
    }
    const Eigen::Vector3d &qd_m_s() const
    {
        return qd_m_s_;
    }
    const Eigen::Vector3d &p_m() const
    {
        return kin_.p_m;
    }
    Eigen::Vector3d pd_m_s() const
    {
        return kin_.j * qd_m_s_;
    }
    const Eigen::Matrix3d &jacobian() const
    {
        return kin_.j;
    }
    double time_s() const
    {
        return time_s_;
    }

    // Drives: the command as held (permille, and newtons) and the force the current loop
    // applies now (equal to the command when current_lag_s = 0).
    const std::array<int16_t, 3> &command_permille() const
    {
        return command_permille_;
    }
    const Eigen::Vector3d &command_force_n() const
    {
        return command_force_n_;
    }
    const Eigen::Vector3d &applied_force_n() const
    {
        return applied_force_n_;
    }

    // Friction at the start of the last substep, as it enters A qdd = F - H - friction: viscous
    // plus dry (the holding force of a stuck joint, coulomb_n * sign(qd) of a sliding one), so
    // positive when it resists a positive motion or push; and which joints were stuck.
    const Eigen::Vector3d &friction_n() const
    {
        return friction_n_;
    }
    const std::array<bool, 3> &stuck() const
    {
        return stuck_;
    }

    // Encoders: the joint the controller believes, q - encoder_offset_m, unquantized and as
    // CiA 402 position actual (round to nearest increment); velocity actual in increments/s.
    Eigen::Vector3d measured_q_m() const;
    std::array<int32_t, 3> encoder_position_inc() const;
    std::array<int32_t, 3> encoder_velocity_inc_s() const;

    // Energies of the current state (J): kinetic, and gravity potential -sum m g . x.
    double kinetic_energy_j() const;
    double potential_energy_j() const;

    const Model &model() const
    {
        return model_;
    }
    const PlantParams &params() const
    {
        return model_.params();
    }

  private:
    // Friction mode of one substep: stuck joints hold qd = qdd = 0; sliding ones see
    // coulomb_n * sigma (sigma = +-1 frozen for the substep).
    struct Mode {
        std::array<bool, 3> stuck{false, false, false};
        Eigen::Vector3d sigma = Eigen::Vector3d::Zero();
    };

    // Drive force at t_rel_s after the start of the current advance (exact first-order lag).
    Eigen::Vector3d force_at(double t_rel_s) const;
    KinStatus substep(double t_rel_s, double h_s, bool may_split);
    KinStatus rk4(double t_rel_s, double h_s, const Mode &mode, const Eigen::Vector3d &v1,
                  const Eigen::Vector3d &a1, Eigen::Vector3d &q_new,
                  Eigen::Vector3d &qd_new) const;
    KinStatus accel(const Eigen::Vector3d &q, const Eigen::Vector3d &qd, const Eigen::Vector3d &f_n,
                    const Mode &mode, Kinematics &k, Eigen::Vector3d &qdd) const;
    bool decide_friction(const Eigen::Vector3d &f0_n, Mode &mode, Eigen::Vector3d &qd_start,
                         Eigen::Vector3d &qdd_start);
    KinStatus commit(const Eigen::Vector3d &q_new, const Eigen::Vector3d &qd_new);

    Model model_;
    Eigen::Vector3d q_m_ = Eigen::Vector3d::Zero();
    Eigen::Vector3d qd_m_s_ = Eigen::Vector3d::Zero();
    Kinematics kin_; // at q_m_
    double time_s_ = 0.0;

    std::array<int16_t, 3> command_permille_{0, 0, 0};
    Eigen::Vector3d command_force_n_ = Eigen::Vector3d::Zero();
    Eigen::Vector3d applied_force_n_ = Eigen::Vector3d::Zero();
    Eigen::Vector3d lag_delta_n_ = Eigen::Vector3d::Zero(); // applied - command at advance start

    Eigen::Vector3d friction_n_ = Eigen::Vector3d::Zero();
    std::array<bool, 3> stuck_{false, false, false};
};

} // namespace og::plant

#endif
