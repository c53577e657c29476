// plant_model.cpp - Newton on the leg constraints, implicit-function Jacobians, body-point
// Lagrange dynamics of the true machine. Derived from the general geometry in plant_model.hpp.
#include "sim_plant/plant_model.hpp"

#include <cmath>
#include <cstdio>
#include <string>


namespace og::plant {

const char *to_string(KinStatus s)
{
    switch (s) {
    case KinStatus::ok:
        return "ok";
    case KinStatus::invalid:
        return "non-finite input";
    case KinStatus::unreachable:
        return "unreachable";
    case KinStatus::singular:
        return "singular (legs coplanar)";
    case KinStatus::no_convergence:
        return "no convergence";
    case KinStatus::wrong_branch:
        return "wrong assembly branch";
    }
    return "unknown";
}

Model::Model(const PlantParams &params) : params_(params)
{
    check_params(params_);
    for (int i = 0; i < 3; i++) {
        origin_m_[i] = params_.axis_origin_error_m.col(i);
        direction_[i] = axis_direction(params_, i);
        leg_length_m_(i) = leg_length_true_m(params_, i);
    }

    // Body points: carriage i, leg i as m/6 at each end and 2m/3 at the midpoint, the platform.
    int n = 0;
    for (int i = 0; i < 3; i++) {
        const double m_leg = params_.leg_mass_kg(i);
        bodies_[n++] = BodyPoint{params_.carriage_mass_kg(i), i, 1.0, 0.0};
        bodies_[n++] = BodyPoint{m_leg / 6.0, i, 1.0, 0.0};
        bodies_[n++] = BodyPoint{2.0 * m_leg / 3.0, i, 0.5, 0.5};
        bodies_[n++] = BodyPoint{m_leg / 6.0, i, 0.0, 1.0};
    }
    bodies_[n++] = BodyPoint{params_.platform_mass_kg, -1, 0.0, 1.0};

    // Collect the body-point sums of the integrator's path, and d_i . g.
    g_ = params_.gravity_m_s2;
    for (int i = 0; i < 3; i++) {
        d_dot_g_(i) = direction_[i].dot(g_);
    }
    sum_m_aa_kg_.setZero();
    sum_m_ab_kg_.setZero();
    sum_m_a_kg_.setZero();
    for (const BodyPoint &b : bodies_) {
        if (b.axis >= 0) {
            sum_m_aa_kg_(b.axis) += b.mass_kg * b.carriage_weight * b.carriage_weight;
            sum_m_ab_kg_(b.axis) += b.mass_kg * b.carriage_weight * b.platform_weight;
            sum_m_a_kg_(b.axis) += b.mass_kg * b.carriage_weight;
        }
        sum_m_bb_kg_ += b.mass_kg * b.platform_weight * b.platform_weight;
        sum_m_b_kg_ += b.mass_kg * b.platform_weight;
    }
}

Eigen::Vector3d Model::carriage_m(int axis, double q_m) const
{
    return origin_m_[axis] + q_m * direction_[axis];
}

IkResult Model::ik(const Eigen::Vector3d &p_m) const
{
    IkResult r;
    if (!p_m.allFinite()) {
        r.status = KinStatus::invalid;
        return r;
    }
    // |w - q d|^2 = L^2 with w = p - o: q = d.w + sqrt((d.w)^2 - |w|^2 + L^2), the root that
    // puts the carriage beyond the platform along d (u . d < 0).
    for (int i = 0; i < 3; i++) {
        const Eigen::Vector3d w = p_m - origin_m_[i];
        const double s = direction_[i].dot(w);
        const double disc = s * s - w.squaredNorm() + leg_length_m_(i) * leg_length_m_(i);
        if (!(disc >= 0.0)) {
            r.status = KinStatus::unreachable;
            return r;
        }
        r.q_m(i) = s + std::sqrt(disc);
    }
    r.status = KinStatus::ok;
    return r;
}

Eigen::Vector3d Model::fk_start_m(const Eigen::Vector3d &q_m) const
{
    // Nominal spheres |p - q_i e_i| = L: p_i = a_i s + b_i with s = |p|^2, a_i = 1 / (2 q_i),
    // b_i = (q_i^2 - L^2) / (2 q_i); then s = sum (a_i s + b_i)^2 is a quadratic in s whose
    // smaller root is the origin-side branch (every p_i increases with s).
    const double l = leg_length_m_.mean();
    if (q_m.cwiseAbs().minCoeff() < 1e-6 * l) {
        return Eigen::Vector3d::Zero();
    }
    const Eigen::Vector3d a = (2.0 * q_m).cwiseInverse();
    const Eigen::Vector3d b = (q_m.array().square() - l * l).matrix().cwiseProduct(a);
    const double qa = a.squaredNorm();
    const double qb = 2.0 * a.dot(b) - 1.0;
    const double qc = b.squaredNorm();
    const double disc = qb * qb - 4.0 * qa * qc;
    if (!(disc >= 0.0)) {
        return Eigen::Vector3d::Zero();
    }
    const double den = -qb + std::sqrt(disc);
    const double s = den > 0.0 ? 2.0 * qc / den : (-qb - std::sqrt(disc)) / (2.0 * qa);
    return a * s + b;
}

namespace {

// U is singular when |det U| <= 1e-6 |u_1| |u_2| |u_3| (1 for orthogonal legs; inside the
// workspace cube it stays above 0.1), i.e. J would be amplified a million times.
bool negligible_det(double det, const Eigen::Matrix3d &u)
{
    const double scale2 = u.row(0).squaredNorm() * u.row(1).squaredNorm() * u.row(2).squaredNorm();
    return !(det * det > 1e-12 * scale2);
}

// Inverse and determinant of a 3x3 matrix by cofactors; false when det is 0 or not finite.
bool inverse3(const Eigen::Matrix3d &m, Eigen::Matrix3d &inv, double &det)
{
    const double c00 = m(1, 1) * m(2, 2) - m(1, 2) * m(2, 1);
    const double c01 = m(1, 2) * m(2, 0) - m(1, 0) * m(2, 2);
    const double c02 = m(1, 0) * m(2, 1) - m(1, 1) * m(2, 0);
    det = m(0, 0) * c00 + m(0, 1) * c01 + m(0, 2) * c02;
    if (!(det != 0.0) || !std::isfinite(det)) {
        return false;
    }
    const double r = 1.0 / det;
    inv(0, 0) = c00 * r;
    inv(1, 0) = c01 * r;
    inv(2, 0) = c02 * r;
    inv(0, 1) = (m(0, 2) * m(2, 1) - m(0, 1) * m(2, 2)) * r;
    inv(1, 1) = (m(0, 0) * m(2, 2) - m(0, 2) * m(2, 0)) * r;
    inv(2, 1) = (m(0, 1) * m(2, 0) - m(0, 0) * m(2, 1)) * r;
    inv(0, 2) = (m(0, 1) * m(1, 2) - m(0, 2) * m(1, 1)) * r;
    inv(1, 2) = (m(0, 2) * m(1, 0) - m(0, 0) * m(1, 2)) * r;
    inv(2, 2) = (m(0, 0) * m(1, 1) - m(0, 1) * m(1, 0)) * r;
    return true;
}

} // namespace

KinStatus Model::solve(const Eigen::Vector3d &q_m, const Eigen::Vector3d &p_start_m,
                       Kinematics &k) const
{
    if (!q_m.allFinite() || !p_start_m.allFinite()) {
        return KinStatus::invalid;
    }
    Eigen::Vector3d c[3];
    for (int i = 0; i < 3; i++) {
        c[i] = origin_m_[i] + q_m(i) * direction_[i];
    }
    const Eigen::Vector3d l2 = leg_length_m_.cwiseProduct(leg_length_m_);

    // Residuals f_i = |u_i|^2 - L_i^2 and U (rows u_i = p - c_i) at p.
    Eigen::Vector3d p = p_start_m;
    Eigen::Matrix3d u;
    Eigen::Vector3d f;
    auto residuals = [&]() {
        for (int i = 0; i < 3; i++) {
            u.row(i) = (p - c[i]).transpose();
            f(i) = u.row(i).squaredNorm() - l2(i);
        }
    };
    residuals();
    Eigen::Matrix3d u_inv;
    double det = 0.0;
    if (!inverse3(u, u_inv, det) || negligible_det(det, u)) {
        return KinStatus::singular;
    }

    // Newton on f(p) = 0, gradient 2 U. A step dp moves every row of U by dp^T (U + 1 dp^T),
    // so U^-1 follows by Sherman-Morrison. The constraints are quadratic with Hessian 2 I:
    // after the step the residual is |dp|^2 on every leg and the next step would be about
    // |U^-1|_inf |dp|^2 / 2; stop when that predicted error is below the tolerance.
    bool converged = false;
    int it = 0;
    while (it < kFkMaxIterations) {
        it++;
        const Eigen::Vector3d dp = -0.5 * (u_inv * f);
        const Eigen::Vector3d y = u_inv.rowwise().sum();
        const Eigen::RowVector3d z = dp.transpose() * u_inv;
        const double s = 1.0 + dp.dot(y);
        p += dp;
        if (!p.allFinite() || !(std::fabs(s) > 1e-12)) {
            return KinStatus::no_convergence;
        }
        u_inv -= (y * z) / s;
        det *= s;
        const double next_m = 0.5 * u_inv.cwiseAbs().rowwise().sum().maxCoeff() * dp.squaredNorm();
        if (next_m <= kFkToleranceM) {
            u.rowwise() += dp.transpose();
            converged = true;
            break;
        }
        residuals();
    }
    if (!converged) {
        return KinStatus::no_convergence;
    }
    if (negligible_det(det, u)) {
        return KinStatus::singular;
    }
    if (det > 0.0) {
        return KinStatus::wrong_branch;
    }

    // J = U^-1 diag(u_i . d_i) at the solution.
    for (int i = 0; i < 3; i++) {
        k.u_dot_d_m(i) = u.row(i).dot(direction_[i]);
    }
    k.q_m = q_m;
    k.p_m = p;
    k.u_m = u;
    k.u_inv = u_inv;
    k.j = u_inv * k.u_dot_d_m.asDiagonal();
    k.iterations = it;
    return KinStatus::ok;
}

FkResult Model::fk(const Eigen::Vector3d &q_m) const
{
    return fk(q_m, fk_start_m(q_m));
}

FkResult Model::fk(const Eigen::Vector3d &q_m, const Eigen::Vector3d &p_start_m) const
{
    FkResult r;
    Kinematics k;
    r.status = solve(q_m, p_start_m, k);
    if (r.status == KinStatus::ok) {
        r.p_m = k.p_m;
        r.iterations = k.iterations;
    }
    return r;
}

Eigen::Vector3d Model::pdd_bias_m_s2(const Kinematics &k, const Eigen::Vector3d &qd_m_s) const
{
    // u_i^T pdd = (u_i . d_i) qdd_i - |pd - qd_i d_i|^2; with qdd = 0: pdd = -U^-1 w.
    const Eigen::Vector3d pd = k.j * qd_m_s;
    Eigen::Vector3d w;
    for (int i = 0; i < 3; i++) {
        w(i) = (pd - qd_m_s(i) * direction_[i]).squaredNorm();
    }
    return -(k.u_inv * w);
}

void Model::dynamics(const Kinematics &k, const Eigen::Vector3d &qd_m_s, Eigen::Matrix3d &a_kg,
                     Eigen::Vector3d &coriolis_n, Eigen::Vector3d &gravity_n) const
{
    // With J_b = alpha d_i e_i^T + beta J:
    //   J_b^T J_b = alpha^2 e_i e_i^T + alpha beta (e_i r_i^T + r_i e_i^T) + beta^2 J^T J,
    //   r_i = J^T d_i, so the sums over the body points collapse to per-axis coefficients.
    const Eigen::Vector3d pdd_bias = pdd_bias_m_s2(k, qd_m_s);
    a_kg.noalias() = sum_m_bb_kg_ * (k.j.transpose() * k.j);
    coriolis_n.noalias() = sum_m_bb_kg_ * (k.j.transpose() * pdd_bias);
    gravity_n.noalias() = -sum_m_b_kg_ * (k.j.transpose() * g_);
    for (int i = 0; i < 3; i++) {
        const Eigen::Vector3d r = k.j.transpose() * direction_[i];
        a_kg(i, i) += sum_m_aa_kg_(i);
        a_kg.row(i) += sum_m_ab_kg_(i) * r.transpose();
        a_kg.col(i) += sum_m_ab_kg_(i) * r;
        coriolis_n(i) += sum_m_ab_kg_(i) * direction_[i].dot(pdd_bias);
        gravity_n(i) -= sum_m_a_kg_(i) * d_dot_g_(i);
    }
}

ModelTerms Model::terms(const Eigen::Vector3d &q_m, const Eigen::Vector3d &qd_m_s) const
{
    ModelTerms t;
    Kinematics k;
    t.status = solve(q_m, fk_start_m(q_m), k);
    if (t.status != KinStatus::ok) {
        return t;
    }
    t.p_m = k.p_m;
    t.j = k.j;
    t.pdd_bias_m_s2 = pdd_bias_m_s2(k, qd_m_s);
    dynamics(k, qd_m_s, t.inertia_kg, t.coriolis_n, t.gravity_n);
    return t;
}

ModelTerms Model::terms_from_bodies(const Eigen::Vector3d &q_m,
                                    const Eigen::Vector3d &qd_m_s) const
{
    ModelTerms t;
    Kinematics k;
    t.status = solve(q_m, fk_start_m(q_m), k);
    if (t.status == KinStatus::ok) {
        fill_from_bodies(k, qd_m_s, t);
    }
    return t;
}

void Model::fill_from_bodies(const Kinematics &k, const Eigen::Vector3d &qd_m_s,
                             ModelTerms &t) const
{
    t.p_m = k.p_m;
    t.j = k.j;
    t.pdd_bias_m_s2 = pdd_bias_m_s2(k, qd_m_s);
    t.inertia_kg.setZero();
    t.coriolis_n.setZero();
    t.gravity_n.setZero();
    // One body point at a time: its Jacobian, its velocity-product acceleration, its weight.
    for (const BodyPoint &b : bodies_) {
        Eigen::Matrix3d jb = b.platform_weight * k.j;
        if (b.axis >= 0) {
            jb.col(b.axis) += b.carriage_weight * direction_[b.axis];
        }
        const Eigen::Vector3d jb_dot_qd = b.platform_weight * t.pdd_bias_m_s2;
        t.inertia_kg += b.mass_kg * jb.transpose() * jb;
        t.coriolis_n += b.mass_kg * jb.transpose() * jb_dot_qd;
        t.gravity_n -= b.mass_kg * jb.transpose() * params_.gravity_m_s2;
    }
}

Kinematics Model::solved_or_throw(const Eigen::Vector3d &q_m) const
{
    Kinematics k;
    const KinStatus s = solve(q_m, fk_start_m(q_m), k);
    if (s != KinStatus::ok) {
        char buf[160];
        std::snprintf(buf, sizeof(buf),
                      "plant forward kinematics at q = (%.17g, %.17g, %.17g) m: %s", q_m(0),
                      q_m(1), q_m(2), to_string(s));
        throw KinematicsError(buf, s);
    }
    return k;
}

Eigen::Vector3d Model::fk_m(const Eigen::Vector3d &q_m) const
{
    return solved_or_throw(q_m).p_m;
}

Eigen::Matrix3d Model::jacobian(const Eigen::Vector3d &q_m) const
{
    return solved_or_throw(q_m).j;
}

Eigen::Matrix3d Model::inertia_kg(const Eigen::Vector3d &q_m) const
{
    ModelTerms t;
    fill_from_bodies(solved_or_throw(q_m), Eigen::Vector3d::Zero(), t);
    return t.inertia_kg;
}

Eigen::Vector3d Model::coriolis_n(const Eigen::Vector3d &q_m, const Eigen::Vector3d &qd_m_s) const
{
    ModelTerms t;
    fill_from_bodies(solved_or_throw(q_m), qd_m_s, t);
    return t.coriolis_n;
}

Eigen::Vector3d Model::gravity_n(const Eigen::Vector3d &q_m) const
{
    ModelTerms t;
    fill_from_bodies(solved_or_throw(q_m), Eigen::Vector3d::Zero(), t);
    return t.gravity_n;
}

double Model::kinetic_energy_j(const Kinematics &k, const Eigen::Vector3d &qd_m_s) const
{
    const Eigen::Vector3d pd = k.j * qd_m_s;
    double t = 0.0;
    for (const BodyPoint &b : bodies_) {
        Eigen::Vector3d v = b.platform_weight * pd;
        if (b.axis >= 0) {
            v += b.carriage_weight * qd_m_s(b.axis) * direction_[b.axis];
        }
        t += 0.5 * b.mass_kg * v.squaredNorm();
    }
    return t;
}

double Model::potential_energy_j(const Kinematics &k) const
{
    double v = 0.0;
    for (const BodyPoint &b : bodies_) {
        Eigen::Vector3d x = b.platform_weight * k.p_m;
        if (b.axis >= 0) {
            x += b.carriage_weight * carriage_m(b.axis, k.q_m(b.axis));
        }
        v -= b.mass_kg * params_.gravity_m_s2.dot(x);
    }
    return v;
}

} // namespace og::plant
