// plant.cpp - the true machine in time: Karnopp stick-slip friction, RK4 substeps, drives with
// force quantum, clamp and current-loop lag, quantized encoders.
#include "sim_plant/plant.hpp"

#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <limits>
#include <stdexcept>


namespace og::plant {

namespace {

// Solve the symmetric positive definite 3x3 system a x = b by Cholesky, unrolled.
bool solve_spd3(const Eigen::Matrix3d &a, const Eigen::Vector3d &b, Eigen::Vector3d &x)
{
    if (!(a(0, 0) > 0.0)) {
        return false;
    }
    const double r0 = std::sqrt(a(0, 0));
    const double l10 = a(1, 0) / r0;
    const double l20 = a(2, 0) / r0;
    const double d1 = a(1, 1) - l10 * l10;
    if (!(d1 > 0.0)) {
        return false;
    }
    const double r1 = std::sqrt(d1);
    const double l21 = (a(2, 1) - l20 * l10) / r1;
    const double d2 = a(2, 2) - l20 * l20 - l21 * l21;
    if (!(d2 > 0.0)) {
        return false;
    }
    const double r2 = std::sqrt(d2);
    const double y0 = b(0) / r0;
    const double y1 = (b(1) - l10 * y0) / r1;
    const double y2 = (b(2) - l20 * y0 - l21 * y1) / r2;
    x(2) = y2 / r2;
    x(1) = (y1 - l21 * x(2)) / r1;
    x(0) = (y0 - l10 * x(1) - l20 * x(2)) / r0;
    return x.allFinite();
}

// Solve a x = rhs with the stuck joints held: x_i = 0 for stuck i, the others from the
// sub-system A_RR x_R = rhs_R (A_RS x_S vanishes because x_S = 0).
bool solve_held(Eigen::Matrix3d a, Eigen::Vector3d rhs, const std::array<bool, 3> &stuck,
                Eigen::Vector3d &x)
{
    for (int i = 0; i < 3; i++) {
        if (stuck[i]) {
            a.row(i).setZero();
            a.col(i).setZero();
            a(i, i) = 1.0;
            rhs(i) = 0.0;
        }
    }
    if (!solve_spd3(a, rhs, x)) {
        return false;
    }
    for (int i = 0; i < 3; i++) {
        if (stuck[i]) {
            x(i) = 0.0;
        }
    }
    return true;
}

int32_t round_to_int32(double v)
{
    const double r = std::round(v);
    if (!(r > static_cast<double>(std::numeric_limits<int32_t>::min()))) {
        return std::numeric_limits<int32_t>::min();
    }
    if (!(r < static_cast<double>(std::numeric_limits<int32_t>::max()))) {
        return std::numeric_limits<int32_t>::max();
    }
    return static_cast<int32_t>(r);
}

} // namespace

Plant::Plant(const PlantParams &params) : model_(params)
{
    reset_pose(Eigen::Vector3d::Zero());
}

void Plant::reset_joints(const Eigen::Vector3d &q_m, const Eigen::Vector3d &qd_m_s)
{
    if (!q_m.allFinite() || !qd_m_s.allFinite()) {
        throw std::invalid_argument("Plant::reset_joints: non-finite joint state");
    }
    Kinematics k;
    const KinStatus s = model_.solve(q_m, model_.fk_start_m(q_m), k);
    if (s != KinStatus::ok) {
        char buf[160];
        std::snprintf(buf, sizeof(buf), "Plant::reset_joints: q = (%.17g, %.17g, %.17g) m: %s",
                      q_m(0), q_m(1), q_m(2), to_string(s));
        throw KinematicsError(buf, s);
    }
    q_m_ = q_m;
    qd_m_s_ = qd_m_s;
    kin_ = k;
    time_s_ = 0.0;
    command_permille_ = {0, 0, 0};
    command_force_n_.setZero();
    applied_force_n_.setZero();
    friction_n_.setZero();
    stuck_ = {false, false, false};
}

void Plant::reset_pose(const Eigen::Vector3d &p_m)
{
    const IkResult r = model_.ik(p_m);
    if (r.status != KinStatus::ok) {
        char buf[160];
        std::snprintf(buf, sizeof(buf), "Plant::reset_pose: p = (%.17g, %.17g, %.17g) m: %s",
                      p_m(0), p_m(1), p_m(2), to_string(r.status));
        throw KinematicsError(buf, r.status);
    }
    reset_joints(r.q_m);
}

void Plant::set_force_permille(const std::array<int16_t, 3> &permille)
{
    const PlantParams &p = params();
    const int max = p.force_max_permille;
    const int quantum = p.force_quantum_permille;
    for (int i = 0; i < 3; i++) {
        // Clamp, then round the magnitude to the nearest multiple of the quantum (half away
        // from zero), never beyond the clamp.
        int c = permille[i];
        c = c > max ? max : (c < -max ? -max : c);
        int mag = (std::abs(c) + quantum / 2) / quantum * quantum;
        if (mag > max) {
            mag -= quantum;
        }
        c = c < 0 ? -mag : mag;
        command_permille_[i] = static_cast<int16_t>(c);
        command_force_n_(i) = c * p.rated_force_n / 1000.0;
    }
}

void Plant::set_force_n(const Eigen::Vector3d &force_n)
{
    if (!force_n.allFinite()) {
        throw std::invalid_argument("Plant::set_force_n: non-finite force");
    }
    std::array<int16_t, 3> permille{};
    for (int i = 0; i < 3; i++) {
        double x = std::round(force_n(i) / params().rated_force_n * 1000.0);
        x = x > 32767.0 ? 32767.0 : (x < -32768.0 ? -32768.0 : x);
        permille[i] = static_cast<int16_t>(x);
    }
    set_force_permille(permille);
}

KinStatus Plant::advance(double dt_s)
{
    if (!std::isfinite(dt_s) || dt_s < 0.0) {
        throw std::invalid_argument("Plant::advance: dt must be finite and >= 0");
    }
    if (dt_s == 0.0) {
        return KinStatus::ok;
    }
    const PlantParams &p = params();
    const double ratio = dt_s * p.substeps / p.servo_period_s;
    const double n_real = std::ceil(ratio * (1.0 - 1e-12));
    const long n = n_real < 1.0 ? 1 : static_cast<long>(n_real);
    const double h = dt_s / static_cast<double>(n);
    const double t0 = time_s_;

    // The command is held over dt; the current loop follows it with a first-order lag.
    lag_delta_n_ = p.current_lag_s > 0.0 ? Eigen::Vector3d(applied_force_n_ - command_force_n_)
                                         : Eigen::Vector3d::Zero();
    for (long s = 0; s < n; s++) {
        const double t_rel = static_cast<double>(s) * h;
        const KinStatus st = substep(t_rel, h, true);
        if (st != KinStatus::ok) {
            applied_force_n_ = force_at(t_rel);
            time_s_ = t0 + t_rel;
            return st;
        }
    }
    applied_force_n_ = force_at(dt_s);
    time_s_ = t0 + dt_s;
    return KinStatus::ok;
}

Eigen::Vector3d Plant::force_at(double t_rel_s) const
{
    const double tau = params().current_lag_s;
    if (!(tau > 0.0)) {
        return command_force_n_;
    }
    return command_force_n_ + std::exp(-t_rel_s / tau) * lag_delta_n_;
}

KinStatus Plant::accel(const Eigen::Vector3d &q, const Eigen::Vector3d &qd,
                       const Eigen::Vector3d &f_n, const Mode &mode, Kinematics &k,
                       Eigen::Vector3d &qdd) const
{
    // Newton warm-started on the first-order prediction from the substep's start.
    const Eigen::Vector3d p_start = kin_.p_m + kin_.j * (q - kin_.q_m);
    const KinStatus s = model_.solve(q, p_start, k);
    if (s != KinStatus::ok) {
        return s;
    }
    const PlantParams &p = params();
    Eigen::Matrix3d a;
    Eigen::Vector3d coriolis;
    Eigen::Vector3d gravity;
    model_.dynamics(k, qd, a, coriolis, gravity);
    const Eigen::Vector3d rhs = f_n - coriolis - gravity - p.viscous_n_s_m.cwiseProduct(qd) -
                                p.coulomb_n.cwiseProduct(mode.sigma);
    return solve_held(a, rhs, mode.stuck, qdd) ? KinStatus::ok : KinStatus::singular;
}

bool Plant::decide_friction(const Eigen::Vector3d &f0_n, Mode &mode, Eigen::Vector3d &qd_start,
                            Eigen::Vector3d &qdd_start)
{
    const PlantParams &p = params();

    // Candidates: joints with dry friction (static_n > 0, hence static_n >= coulomb_n > 0 or a
    // pure breakaway force) whose speed is inside the rest window. Try them at rest; the other
    // joints with dry friction slide against coulomb_n * sign(qd); joints without dry friction
    // have sigma = 0 (no dry force, no clamping at reversals).
    std::array<bool, 3> candidate{};
    Eigen::Vector3d qd_rest = qd_m_s_;
    for (int i = 0; i < 3; i++) {
        const bool dry = p.static_n(i) > 0.0;
        candidate[i] = dry && std::fabs(qd_m_s_(i)) < p.stick_velocity_m_s;
        mode.stuck[i] = candidate[i];
        mode.sigma(i) = 0.0;
        if (candidate[i]) {
            qd_rest(i) = 0.0;
        } else if (dry) {
            mode.sigma(i) = qd_m_s_(i) > 0.0 ? 1.0 : -1.0;
        }
    }

    // b = drive - coriolis - gravity - viscous: what is left for A qdd + dry friction.
    Eigen::Matrix3d a;
    Eigen::Vector3d coriolis;
    Eigen::Vector3d gravity;
    model_.dynamics(kin_, qd_rest, a, coriolis, gravity);
    const Eigen::Vector3d b =
        f0_n - coriolis - gravity - p.viscous_n_s_m.cwiseProduct(qd_rest);

    // With the stuck set S held (qdd_S = 0) the sliding joints follow A_RR qdd_R = b_R - f_R and
    // the dry force that holds S is f_S = b_S - A_SR qdd_R. Release the joint of S that exceeds
    // its breakaway force by the largest ratio, in the direction of its f_S, and solve again,
    // until every held joint is within its breakaway force (at most three releases).
    Eigen::Vector3d dry = Eigen::Vector3d::Zero();
    for (int pass = 0; pass <= 3; pass++) {
        if (!solve_held(a, b - p.coulomb_n.cwiseProduct(mode.sigma), mode.stuck, qdd_start)) {
            return false;
        }
        dry = b - a * qdd_start;
        int worst = -1;
        double worst_ratio = 1.0;
        for (int i = 0; i < 3; i++) {
            if (mode.stuck[i] && std::fabs(dry(i)) > worst_ratio * p.static_n(i)) {
                worst = i;
                worst_ratio = std::fabs(dry(i)) / p.static_n(i);
            }
        }
        if (worst < 0) {
            break;
        }
        mode.stuck[worst] = false;
        mode.sigma(worst) = dry(worst) > 0.0 ? 1.0 : -1.0;
    }

    // A released candidate keeps its (small) velocity; a held one is exactly at rest.
    qd_start = qd_rest;
    for (int i = 0; i < 3; i++) {
        if (candidate[i] && !mode.stuck[i]) {
            qd_start(i) = qd_m_s_(i);
        }
    }
    if (qd_start != qd_rest) {
        model_.dynamics(kin_, qd_start, a, coriolis, gravity);
        const Eigen::Vector3d rhs = f0_n - coriolis - gravity -
                                    p.viscous_n_s_m.cwiseProduct(qd_start) -
                                    p.coulomb_n.cwiseProduct(mode.sigma);
        if (!solve_held(a, rhs, mode.stuck, qdd_start)) {
            return false;
        }
    }
    for (int i = 0; i < 3; i++) {
        const double dry_i = mode.stuck[i] ? dry(i) : p.coulomb_n(i) * mode.sigma(i);
        friction_n_(i) = p.viscous_n_s_m(i) * qd_start(i) + dry_i;
    }
    stuck_ = mode.stuck;
    return true;
}

KinStatus Plant::rk4(double t_rel_s, double h_s, const Mode &mode, const Eigen::Vector3d &v1,
                     const Eigen::Vector3d &a1, Eigen::Vector3d &q_new,
                     Eigen::Vector3d &qd_new) const
{
    // Classical RK4 on (q, qd) from the current state with the mode frozen; held joints have
    // zero rates at every stage, so their q stays bit-identical and their qd exactly 0.
    const Eigen::Vector3d &q0 = q_m_;
    const Eigen::Vector3d f_mid = force_at(t_rel_s + 0.5 * h_s);
    const Eigen::Vector3d f1 = force_at(t_rel_s + h_s);
    Kinematics k;
    Eigen::Vector3d a2;
    Eigen::Vector3d a3;
    Eigen::Vector3d a4;
    const Eigen::Vector3d v2 = v1 + 0.5 * h_s * a1;
    KinStatus s = accel(q0 + 0.5 * h_s * v1, v2, f_mid, mode, k, a2);
    if (s != KinStatus::ok) {
        return s;
    }
    const Eigen::Vector3d v3 = v1 + 0.5 * h_s * a2;
    s = accel(q0 + 0.5 * h_s * v2, v3, f_mid, mode, k, a3);
    if (s != KinStatus::ok) {
        return s;
    }
    const Eigen::Vector3d v4 = v1 + h_s * a3;
    s = accel(q0 + h_s * v3, v4, f1, mode, k, a4);
    if (s != KinStatus::ok) {
        return s;
    }
    q_new = q0 + (h_s / 6.0) * (v1 + 2.0 * v2 + 2.0 * v3 + v4);
    qd_new = v1 + (h_s / 6.0) * (a1 + 2.0 * a2 + 2.0 * a3 + a4);
    for (int i = 0; i < 3; i++) {
        if (mode.stuck[i]) {
            qd_new(i) = 0.0;
        }
    }
    return KinStatus::ok;
}

KinStatus Plant::commit(const Eigen::Vector3d &q_new, const Eigen::Vector3d &qd_new)
{
    Kinematics k_new;
    const KinStatus s = model_.solve(q_new, kin_.p_m + kin_.j * (q_new - kin_.q_m), k_new);
    if (s != KinStatus::ok) {
        return s;
    }
    q_m_ = q_new;
    qd_m_s_ = qd_new;
    kin_ = k_new;
    return KinStatus::ok;
}

KinStatus Plant::substep(double t_rel_s, double h_s, bool may_split)
{
    // Friction mode and the first RK4 stage at the start of the substep.
    Mode mode;
    Eigen::Vector3d v1;
    Eigen::Vector3d a1;
    if (!decide_friction(force_at(t_rel_s), mode, v1, a1)) {
        return KinStatus::singular;
    }
    Eigen::Vector3d q_new;
    Eigen::Vector3d qd_new;
    KinStatus s = rk4(t_rel_s, h_s, mode, v1, a1, q_new, qd_new);
    if (s != KinStatus::ok) {
        return s;
    }

    // A sliding joint whose velocity changed sign reversed inside the substep. Locate the first
    // such reversal by linear interpolation of the velocity (fraction theta of the substep),
    // integrate up to it with the same mode, stop the joint there, and let a fresh friction
    // decision run the rest of the substep. Without a usable theta (a joint released against
    // its initial velocity), or in the remainder, the joint is stopped at the substep's end.
    double theta = 1.0;
    int first = -1;
    for (int i = 0; i < 3; i++) {
        const double sigma = mode.sigma(i);
        if (sigma != 0.0 && qd_new(i) * sigma < 0.0 && v1(i) * sigma > 0.0) {
            const double th = v1(i) / (v1(i) - qd_new(i));
            if (th < theta) {
                theta = th;
                first = i;
            }
        }
    }
    if (may_split && first >= 0 && theta > 0.0 && theta < 1.0) {
        s = rk4(t_rel_s, theta * h_s, mode, v1, a1, q_new, qd_new);
        if (s != KinStatus::ok) {
            return s;
        }
        qd_new(first) = 0.0;
        for (int i = 0; i < 3; i++) {
            if (qd_new(i) * mode.sigma(i) < 0.0) {
                qd_new(i) = 0.0;
            }
        }
        s = commit(q_new, qd_new);
        if (s != KinStatus::ok) {
            return s;
        }
        return substep(t_rel_s + theta * h_s, (1.0 - theta) * h_s, false);
    }
    for (int i = 0; i < 3; i++) {
        if (qd_new(i) * mode.sigma(i) < 0.0) {
            qd_new(i) = 0.0;
        }
    }
    return commit(q_new, qd_new);
}

Eigen::Vector3d Plant::measured_q_m() const
{
    return q_m_ - params().encoder_offset_m;
}

std::array<int32_t, 3> Plant::encoder_position_inc() const
{
    const Eigen::Vector3d inc = measured_q_m() * params().encoder_inc_per_m;
    return {round_to_int32(inc(0)), round_to_int32(inc(1)), round_to_int32(inc(2))};
}

std::array<int32_t, 3> Plant::encoder_velocity_inc_s() const
{
    const Eigen::Vector3d inc = qd_m_s_ * params().encoder_inc_per_m;
    return {round_to_int32(inc(0)), round_to_int32(inc(1)), round_to_int32(inc(2))};
}

double Plant::kinetic_energy_j() const
{
    return model_.kinetic_energy_j(kin_, qd_m_s_);
}

double Plant::potential_energy_j() const
{
    return model_.potential_energy_j(kin_);
}

} // namespace og::plant
