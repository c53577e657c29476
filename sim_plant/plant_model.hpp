// plant_model.hpp - geometric and dynamic model of the true machine (general geometry).
//
// Axis i carries its carriage at c_i = o_i + q_i d_i (origin o_i, unit direction d_i); leg i is a
// rigid bar of length L_i from c_i to the platform point p: |p - c_i| = L_i. With u_i = p - c_i
// (rows of U) the constraint rates give U pd = diag(u_i . d_i) qd, hence J = dp/dq =
// U^-1 diag(u_i . d_i), and once more U pdd = diag(u_i . d_i) qdd - w, w_i = |pd - qd_i d_i|^2.
// Working branch: det U < 0, i.e. the platform on the origin side of the plane of the carriages
// (det U = (p - c_1) . ((c_2 - c_1) x (c_3 - c_1))). Nominal: o_i = 0, d_i = e_i, L_i = L.
//
// Dynamics (Lagrange) from body points: each body point b moves with x_b = alpha c_i + beta p, so
// v_b = J_b qd with J_b = alpha d_i e_i^T + beta J, and Jdot_b qd = beta pdd_bias (d_i constant).
//   A = sum m_b J_b^T J_b, coriolis = sum m_b J_b^T (Jdot_b qd), gravity = -sum m_b J_b^T g.
// Bodies: carriage i (point mass, alpha 1), leg i (uniform slender bar = m/6 at each end and 2m/3
// at its midpoint), platform (point mass at p, beta 1).
#ifndef OG_PLANT_MODEL_HPP
#define OG_PLANT_MODEL_HPP

#include <array>
#include <stdexcept>

#include <Eigen/Core>

#include "sim_plant/plant_params.hpp"

namespace og::plant {

// Outcome of a kinematic computation.
enum class KinStatus {
    ok = 0,
    invalid,        // non-finite input
    unreachable,    // inverse model: a leg cannot reach the point
    singular,       // legs coplanar (det U = 0): the platform is in the plane of the carriages
    no_convergence, // Newton did not converge (the spheres do not meet, or a bad start)
    wrong_branch,   // Newton converged to the mirror assembly (det U > 0)
};

const char *to_string(KinStatus s);

// A kinematic failure reported by the throwing model queries.
class KinematicsError : public std::runtime_error {
  public:
    KinematicsError(const std::string &what, KinStatus status)
        : std::runtime_error(what), status_(status)
    {
    }
    KinStatus status() const
    {
        return status_;
    }

  private:
    KinStatus status_;
};

// One point mass of the body model: x_b = carriage_weight c_axis + platform_weight p.
struct BodyPoint {
    double mass_kg;
    int axis;               // carriage of this axis, -1 when carriage_weight = 0
    double carriage_weight; // alpha
    double platform_weight; // beta
};

constexpr int kBodyPoints = 13; // 3 carriages, 3 legs x 3 points, the platform

// The kinematics at one joint configuration, solved by Newton.
struct Kinematics {
    Eigen::Vector3d q_m = Eigen::Vector3d::Zero();
    Eigen::Vector3d p_m = Eigen::Vector3d::Zero();
    Eigen::Matrix3d u_m = Eigen::Matrix3d::Zero();     // row i = (p - c_i)^T
    Eigen::Matrix3d u_inv = Eigen::Matrix3d::Zero();   // U^-1 (1/m)
    Eigen::Vector3d u_dot_d_m = Eigen::Vector3d::Zero(); // u_i . d_i
    Eigen::Matrix3d j = Eigen::Matrix3d::Identity();   // J = dp/dq
    int iterations = 0;                                // Newton iterations used
};

// Result of the forward geometric model.
struct FkResult {
    Eigen::Vector3d p_m = Eigen::Vector3d::Zero();
    KinStatus status = KinStatus::invalid;
    int iterations = 0;
};

// Result of the inverse geometric model.
struct IkResult {
    Eigen::Vector3d q_m = Eigen::Vector3d::Zero();
    KinStatus status = KinStatus::invalid;
};

// Dynamic terms at one state (q, qd): A(q) qdd + coriolis + gravity = forces on the joints.
struct ModelTerms {
    KinStatus status = KinStatus::invalid;
    Eigen::Vector3d p_m = Eigen::Vector3d::Zero();
    Eigen::Matrix3d j = Eigen::Matrix3d::Zero();            // dp/dq
    Eigen::Vector3d pdd_bias_m_s2 = Eigen::Vector3d::Zero(); // Jdot qd (pdd when qdd = 0)
    Eigen::Matrix3d inertia_kg = Eigen::Matrix3d::Zero();    // A(q)
    Eigen::Vector3d coriolis_n = Eigen::Vector3d::Zero();    // Coriolis/centrifugal forces
    Eigen::Vector3d gravity_n = Eigen::Vector3d::Zero();     // dV/dq
};

// Newton stops when the predicted remaining error |p - p*| is below this (m).
constexpr double kFkToleranceM = 1e-14;
constexpr int kFkMaxIterations = 30;

class Model {
  public:
    explicit Model(const PlantParams &params);

    const PlantParams &params() const
    {
        return params_;
    }
    const Eigen::Vector3d &origin_m(int axis) const
    {
        return origin_m_[axis];
    }
    const Eigen::Vector3d &direction(int axis) const
    {
        return direction_[axis];
    }
    double leg_length_m(int axis) const
    {
        return leg_length_m_(axis);
    }
    const std::array<BodyPoint, kBodyPoints> &bodies() const
    {
        return bodies_;
    }

    // Carriage joint of axis i at joint position q_m.
    Eigen::Vector3d carriage_m(int axis, double q_m) const;

    // Inverse geometric model (closed form per leg, carriage beyond the platform along d_i).
    IkResult ik(const Eigen::Vector3d &p_m) const;

    // Forward geometric model: Newton on |p - c_i|^2 - L_i^2 from the nominal closed form
    // (three spheres centred at q_i e_i of the mean leg length), or from p_start_m.
    FkResult fk(const Eigen::Vector3d &q_m) const;
    FkResult fk(const Eigen::Vector3d &q_m, const Eigen::Vector3d &p_start_m) const;

    // The nominal closed form used as the cold start (the platform point when there are no errors).
    Eigen::Vector3d fk_start_m(const Eigen::Vector3d &q_m) const;

    // Newton from p_start_m, then U^-1 and J at the solution: the integrator's kinematics.
    KinStatus solve(const Eigen::Vector3d &q_m, const Eigen::Vector3d &p_start_m,
                    Kinematics &k) const;

    // Jdot qd (m/s^2): the platform acceleration when qdd = 0.
    Eigen::Vector3d pdd_bias_m_s2(const Kinematics &k, const Eigen::Vector3d &qd_m_s) const;

    // A, coriolis + gravity at a solved configuration: the sums over body points collected per
    // axis at construction (the integrator's path; equal to terms_from_bodies).
    void dynamics(const Kinematics &k, const Eigen::Vector3d &qd_m_s, Eigen::Matrix3d &a_kg,
                  Eigen::Vector3d &coriolis_n, Eigen::Vector3d &gravity_n) const;

    // All terms at (q, qd) by the integrator's path (status set, no throw).
    ModelTerms terms(const Eigen::Vector3d &q_m, const Eigen::Vector3d &qd_m_s) const;

    // All terms at (q, qd) by the explicit loop over the body points (the reference).
    ModelTerms terms_from_bodies(const Eigen::Vector3d &q_m, const Eigen::Vector3d &qd_m_s) const;

    // Reference queries (body-point loop); throw KinematicsError when the FK fails.
    Eigen::Vector3d fk_m(const Eigen::Vector3d &q_m) const;
    Eigen::Matrix3d jacobian(const Eigen::Vector3d &q_m) const;
    Eigen::Matrix3d inertia_kg(const Eigen::Vector3d &q_m) const;
    Eigen::Vector3d coriolis_n(const Eigen::Vector3d &q_m, const Eigen::Vector3d &qd_m_s) const;
    Eigen::Vector3d gravity_n(const Eigen::Vector3d &q_m) const;

    // Energies summed over the body points: T = 1/2 sum m_b |v_b|^2, V = -sum m_b g . x_b.
    double kinetic_energy_j(const Kinematics &k, const Eigen::Vector3d &qd_m_s) const;
    double potential_energy_j(const Kinematics &k) const;

  private:
    Kinematics solved_or_throw(const Eigen::Vector3d &q_m) const;
    void fill_from_bodies(const Kinematics &k, const Eigen::Vector3d &qd_m_s, ModelTerms &t) const;

    PlantParams params_;
    std::array<Eigen::Vector3d, 3> origin_m_;
    std::array<Eigen::Vector3d, 3> direction_;
    Eigen::Vector3d leg_length_m_;
    std::array<BodyPoint, kBodyPoints> bodies_;

    // Body-point sums per axis i: sum m alpha^2, sum m alpha beta, sum m alpha; and over all
    // points: sum m beta^2, sum m beta.
    Eigen::Vector3d sum_m_aa_kg_;
    Eigen::Vector3d sum_m_ab_kg_;
    Eigen::Vector3d sum_m_a_kg_;
    double sum_m_bb_kg_ = 0.0;
    double sum_m_b_kg_ = 0.0;
    Eigen::Vector3d g_;        // gravity (m/s^2)
    Eigen::Vector3d d_dot_g_;  // d_i . g
};

} // namespace og::plant

#endif
