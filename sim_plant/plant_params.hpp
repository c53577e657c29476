// plant_params.hpp - the true parameters of the simulated Orthoglide (the plant).
//
// The plant is the machine the controller drives, written independently of firmware/. Its
// parameters are the controller's (config/orthoglide.ini: geometry, dynamics, drive, servo) plus
// the errors of the real machine and plant-only settings (friction model, drive lag, integrator).
// A default-constructed PlantParams is the nominal machine of DESIGN.md §3 with zero errors.
// SI units everywhere; the unit is in each name. Axis i: 0 = x, 1 = y, 2 = z.
#ifndef OG_PLANT_PARAMS_HPP
#define OG_PLANT_PARAMS_HPP

#include <cstdint>
#include <optional>
#include <stdexcept>
#include <string>

#include <Eigen/Core>

namespace og::plant {

// A refused configuration or parameter set; what() names the file, line, key, value and reason.
class ConfigError : public std::runtime_error {
  public:
    using std::runtime_error::runtime_error;
};

// [indicator] the dial indicator og-plant puts on the bus as a CANopen node (CiA 406 style,
// docs/drive-sim.md): it reads the lateral displacement of a leg for the calibration (DESIGN §7).
struct IndicatorParams {
    bool enabled = true;
    int node_id = 0x20;         // not 1, 2, 3 (the drives)
    double resolution_m = 10e-6; // reading quantum, a whole number of micrometres
    double noise_m = 0.0;       // standard deviation of the Gaussian noise added to each reading
    uint64_t seed = 1;          // of the noise generator (splitmix64)
    double travel_m = 0.010;    // plunger travel each side of where it was mounted
};

struct PlantParams {
    // [geometry] nominal leg length (carriage joint to platform joint); per-leg errors below
    double leg_length_m = 0.775;

    // [dynamics] masses, gravity, friction (DESIGN.md §3, assumed values)
    Eigen::Vector3d carriage_mass_kg{15.0, 15.0, 15.0};
    Eigen::Vector3d leg_mass_kg{4.0, 4.0, 4.0}; // each leg as one uniform slender bar
    double platform_mass_kg = 20.0;
    Eigen::Vector3d gravity_m_s2{0.0, 0.0, -9.81};
    Eigen::Vector3d viscous_n_s_m{40.0, 40.0, 40.0};
    Eigen::Vector3d coulomb_n{30.0, 30.0, 30.0}; // sliding (kinetic) dry friction

    // [friction] stick-slip: breakaway force (>= coulomb_n) and the rest window of Karnopp's model
    Eigen::Vector3d static_n{30.0, 30.0, 30.0};
    double stick_velocity_m_s = 1e-6;

    // [drive] force command in permille of rated force, clamp, quantum, current-loop lag, encoder
    double rated_force_n = 1500.0;    // force at 1000 permille
    int force_max_permille = 3000;    // clamp of the command
    int force_quantum_permille = 1;   // the drive resolves multiples of this
    double current_lag_s = 0.0;       // first-order current-loop time constant, 0 = none
    double encoder_inc_per_m = 960000.0;

    // [servo] and [integration]: RK4 substeps per servo period
    double servo_period_s = 1e-3;
    int substeps = 4;

    // [errors] of the true machine against the nominal one
    // encoder offset: true joint minus the joint the controller believes (reported = q - offset)
    Eigen::Vector3d encoder_offset_m = Eigen::Vector3d::Zero();
    // true leg length of leg i = leg_length_m + leg_length_error_m(i)
    Eigen::Vector3d leg_length_error_m = Eigen::Vector3d::Zero();
    // column i: origin of axis i in the base frame (nominal 0)
    Eigen::Matrix3d axis_origin_error_m = Eigen::Matrix3d::Zero();
    // column i: tilt of axis i toward axis i+1 and toward axis i+2 (cyclic), rad
    Eigen::Matrix<double, 2, 3> axis_direction_error_rad = Eigen::Matrix<double, 2, 3>::Zero();

    // [indicator] the measuring instrument of the calibration (not part of the machine)
    IndicatorParams indicator;
};

// Exact field-by-field equality (used to check that a config file equals the defaults).
bool operator==(const PlantParams &a, const PlantParams &b);
bool operator!=(const PlantParams &a, const PlantParams &b);

// One inconsistent parameter: the config section and key it comes from, and why.
struct ParamIssue {
    const char *section;
    const char *key;
    std::string reason;
};

// The first inconsistent parameter of p (non-finite, non-positive mass, static < Coulomb, ...),
// or nothing when p is a usable plant.
std::optional<ParamIssue> find_param_issue(const PlantParams &p);

// Throw ConfigError("[section] key: reason") when find_param_issue finds something.
void check_params(const PlantParams &p);

// Unit direction of axis i: with (a, b) = axis_direction_error_rad.col(i), j = i+1, k = i+2,
// d_i = cos b (cos a e_i + sin a e_j) + sin b e_k.
Eigen::Vector3d axis_direction(const PlantParams &p, int axis);

// True length of leg i (m).
double leg_length_true_m(const PlantParams &p, int axis);

// Force limit (N) = rated_force_n * force_max_permille / 1000.
double force_limit_n(const PlantParams &p);

} // namespace og::plant

#endif
