// plant_params.cpp - consistency checks and derived quantities of the plant parameters.
#include "sim_plant/plant_params.hpp"

#include <cmath>
#include <cstdio>

namespace og::plant {

bool operator==(const PlantParams &a, const PlantParams &b)
{
    return a.leg_length_m == b.leg_length_m && a.carriage_mass_kg == b.carriage_mass_kg &&
           a.leg_mass_kg == b.leg_mass_kg && a.platform_mass_kg == b.platform_mass_kg &&
           a.gravity_m_s2 == b.gravity_m_s2 && a.viscous_n_s_m == b.viscous_n_s_m &&
           a.coulomb_n == b.coulomb_n && a.static_n == b.static_n &&
           a.stick_velocity_m_s == b.stick_velocity_m_s && a.rated_force_n == b.rated_force_n &&
           a.force_max_permille == b.force_max_permille &&
           a.force_quantum_permille == b.force_quantum_permille &&
           a.current_lag_s == b.current_lag_s && a.encoder_inc_per_m == b.encoder_inc_per_m &&
           a.servo_period_s == b.servo_period_s && a.substeps == b.substeps &&
           a.encoder_offset_m == b.encoder_offset_m &&
           a.leg_length_error_m == b.leg_length_error_m &&
           a.axis_origin_error_m == b.axis_origin_error_m &&
           a.axis_direction_error_rad == b.axis_direction_error_rad &&
           a.indicator.enabled == b.indicator.enabled &&
           a.indicator.node_id == b.indicator.node_id &&
           a.indicator.resolution_m == b.indicator.resolution_m &&
           a.indicator.noise_m == b.indicator.noise_m && a.indicator.seed == b.indicator.seed &&
           a.indicator.travel_m == b.indicator.travel_m;
}

bool operator!=(const PlantParams &a, const PlantParams &b)
{
    return !(a == b);
}

namespace {

const char *const kAxisName[3] = {"x", "y", "z"};

template <typename Derived> bool all_finite(const Eigen::MatrixBase<Derived> &m)
{
    return m.allFinite();
}

ParamIssue issue(const char *section, const char *key, const std::string &reason)
{
    return ParamIssue{section, key, reason};
}

std::string axis_reason(int axis, const char *what, double value)
{
    char buf[128];
    std::snprintf(buf, sizeof(buf), "%s on axis %s (%.17g)", what, kAxisName[axis], value);
    return buf;
}

} // namespace

std::optional<ParamIssue> find_param_issue(const PlantParams &p)
{
    // Every number must be finite before any range makes sense.
    if (!std::isfinite(p.leg_length_m) || !(p.leg_length_m > 0.0)) {
        return issue("geometry", "leg_length_m", "must be a positive finite length");
    }
    if (!all_finite(p.carriage_mass_kg) || !(p.carriage_mass_kg.minCoeff() > 0.0)) {
        return issue("dynamics", "carriage_mass_kg", "must be positive and finite");
    }
    if (!all_finite(p.leg_mass_kg) || p.leg_mass_kg.minCoeff() < 0.0) {
        return issue("dynamics", "leg_mass_kg", "must be non-negative and finite");
    }
    if (!std::isfinite(p.platform_mass_kg) || !(p.platform_mass_kg > 0.0)) {
        return issue("dynamics", "platform_mass_kg", "must be positive and finite");
    }
    if (!all_finite(p.gravity_m_s2)) {
        return issue("dynamics", "gravity_m_s2", "must be finite");
    }
    if (!all_finite(p.viscous_n_s_m) || p.viscous_n_s_m.minCoeff() < 0.0) {
        return issue("dynamics", "viscous_n_s_m", "must be non-negative and finite");
    }
    if (!all_finite(p.coulomb_n) || p.coulomb_n.minCoeff() < 0.0) {
        return issue("dynamics", "coulomb_n", "must be non-negative and finite");
    }
    if (!all_finite(p.static_n)) {
        return issue("friction", "static_n", "must be finite");
    }
    // Karnopp's model needs the breakaway force at least as large as the sliding force.
    for (int i = 0; i < 3; i++) {
        if (p.static_n(i) < p.coulomb_n(i)) {
            char buf[160];
            std::snprintf(buf, sizeof(buf),
                          "below [dynamics] coulomb_n on axis %s (%.17g N < %.17g N)",
                          kAxisName[i], p.static_n(i), p.coulomb_n(i));
            return issue("friction", "static_n", buf);
        }
    }
    if (!std::isfinite(p.stick_velocity_m_s) || !(p.stick_velocity_m_s > 0.0)) {
        return issue("friction", "stick_velocity_m_s", "must be positive and finite");
    }
    if (!std::isfinite(p.rated_force_n) || !(p.rated_force_n > 0.0)) {
        return issue("drive", "rated_force_n", "must be positive and finite");
    }
    if (p.force_max_permille < 1 || p.force_max_permille > 32767) {
        return issue("drive", "force_max_permille", "must be in [1, 32767]");
    }
    if (p.force_quantum_permille < 1 || p.force_quantum_permille > p.force_max_permille) {
        return issue("drive", "force_quantum_permille", "must be in [1, force_max_permille]");
    }
    if (!std::isfinite(p.current_lag_s) || p.current_lag_s < 0.0) {
        return issue("drive", "current_lag_s", "must be non-negative and finite");
    }
    if (!std::isfinite(p.encoder_inc_per_m) || !(p.encoder_inc_per_m > 0.0)) {
        return issue("drive", "encoder_inc_per_mm", "must be positive and finite");
    }
    if (!std::isfinite(p.servo_period_s) || !(p.servo_period_s > 0.0)) {
        return issue("servo", "period_us", "must be positive and finite");
    }
    if (p.substeps < 1 || p.substeps > 10000) {
        return issue("integration", "substeps", "must be in [1, 10000]");
    }
    if (!all_finite(p.encoder_offset_m)) {
        return issue("errors", "encoder_offset_m", "must be finite");
    }
    if (!all_finite(p.leg_length_error_m)) {
        return issue("errors", "leg_length_error_m", "must be finite");
    }
    for (int i = 0; i < 3; i++) {
        if (!(leg_length_true_m(p, i) > 0.0)) {
            const std::string why =
                axis_reason(i, "leaves a non-positive leg length", p.leg_length_error_m(i));
            return issue("errors", "leg_length_error_m", why);
        }
    }
    static const char *const origin_key[3] = {"axis_origin_error_x_m", "axis_origin_error_y_m",
                                              "axis_origin_error_z_m"};
    static const char *const direction_key[3] = {
        "axis_direction_error_x_rad", "axis_direction_error_y_rad", "axis_direction_error_z_rad"};
    for (int i = 0; i < 3; i++) {
        if (!all_finite(p.axis_origin_error_m.col(i))) {
            return issue("errors", origin_key[i], "must be finite");
        }
        if (!all_finite(p.axis_direction_error_rad.col(i)) ||
            p.axis_direction_error_rad.col(i).cwiseAbs().maxCoeff() >= 1.0) {
            return issue("errors", direction_key[i], "must be finite and below 1 rad");
        }
    }
    const IndicatorParams &ind = p.indicator;
    if (ind.node_id < 1 || ind.node_id > 127) {
        return issue("indicator", "node_id", "must be a CANopen node id 1..127");
    }
    if (ind.node_id <= 3) {
        return issue("indicator", "node_id", "is a drive's node id (1 x, 2 y, 3 z)");
    }
    const double res_um = ind.resolution_m * 1e6;
    if (!std::isfinite(res_um) || res_um < 1.0 - 1e-9 ||
        std::fabs(res_um - std::round(res_um)) > 1e-6) {
        return issue("indicator", "resolution_m",
                     "must be a whole number of micrometres (the reading is in um)");
    }
    if (!std::isfinite(ind.noise_m) || ind.noise_m < 0.0) {
        return issue("indicator", "noise_m", "must be non-negative and finite");
    }
    if (!std::isfinite(ind.travel_m) || !(ind.travel_m >= ind.resolution_m) || ind.travel_m > 1.0) {
        return issue("indicator", "travel_m",
                     "must be finite, at least resolution_m and at most 1 m");
    }
    return std::nullopt;
}

void check_params(const PlantParams &p)
{
    if (auto bad = find_param_issue(p)) {
        throw ConfigError("[" + std::string(bad->section) + "] " + bad->key + ": " + bad->reason);
    }
}

Eigen::Vector3d axis_direction(const PlantParams &p, int axis)
{
    const int j = (axis + 1) % 3;
    const int k = (axis + 2) % 3;
    const double a = p.axis_direction_error_rad(0, axis);
    const double b = p.axis_direction_error_rad(1, axis);
    Eigen::Vector3d d = Eigen::Vector3d::Zero();
    d(axis) = std::cos(b) * std::cos(a);
    d(j) = std::cos(b) * std::sin(a);
    d(k) = std::sin(b);
    return d;
}

double leg_length_true_m(const PlantParams &p, int axis)
{
    return p.leg_length_m + p.leg_length_error_m(axis);
}

double force_limit_n(const PlantParams &p)
{
    return p.rated_force_n * p.force_max_permille / 1000.0;
}

} // namespace og::plant
