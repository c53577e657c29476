// test_plant_model.cpp - the plant's model (sim_plant/plant_model.cpp): against the firmware
// core at zero errors, against finite differences and Lagrange's equations with errors, and the
// effect of each geometric error.
#include <cmath>
#include <cstdio>

#include <Eigen/Dense>

#include "sim_plant/plant_model.hpp"

// cmocka last: its fail() macro must not meet the C++ headers.
extern "C" {
#include "firmware/dynamics.h"
#include "firmware/kinematics.h"
#include "firmware/machine.h"

#include "og_test.h"
}

using og::plant::FkResult;
using og::plant::KinStatus;
using og::plant::Model;
using og::plant::ModelTerms;
using og::plant::PlantParams;

namespace {

constexpr double kL = 0.775;

// max |a - b| over the entries.
template <typename A, typename B>
double max_diff(const Eigen::MatrixBase<A> &a, const Eigen::MatrixBase<B> &b)
{
    return (a - b).cwiseAbs().maxCoeff();
}

// Fail unless max |actual - expected| <= rel * max(max |expected|, floor).
template <typename A, typename B>
void check_rel(const Eigen::MatrixBase<A> &actual, const Eigen::MatrixBase<B> &expected,
               double rel, double floor, const char *what, int n, double *worst)
{
    const double scale = std::fmax(expected.cwiseAbs().maxCoeff(), floor);
    const double err = max_diff(actual, expected) / scale;
    if (err > *worst) {
        *worst = err;
    }
    if (!(err <= rel)) {
        print_error("%s at point %d: relative error %.3g > %.3g\n", what, n, err, rel);
        fail();
    }
}

Eigen::Vector3d vec(const og_real v[3])
{
    return Eigen::Vector3d((double)v[0], (double)v[1], (double)v[2]);
}

Eigen::Matrix3d mat(const og_real m[3][3])
{
    Eigen::Matrix3d r;
    for (int i = 0; i < 3; i++) {
        for (int j = 0; j < 3; j++) {
            r(i, j) = (double)m[i][j];
        }
    }
    return r;
}

// A plant with every kind of error, a few millimetres and milliradians.
PlantParams params_with_errors()
{
    PlantParams p;
    p.encoder_offset_m << 1.2e-3, -0.7e-3, 0.4e-3;
    p.leg_length_error_m << 2e-3, -1.5e-3, 0.8e-3;
    p.axis_origin_error_m << 1e-3, -2e-3, 0.5e-3, //
        0.3e-3, 1.5e-3, -1e-3,                    //
        -0.8e-3, 0.6e-3, 2e-3;
    p.axis_direction_error_rad << 2e-3, -1e-3, 3e-3, //
        -1.5e-3, 2.5e-3, 1e-3;
    p.leg_mass_kg << 4.0, 4.5, 3.5;
    p.carriage_mass_kg << 15.0, 16.0, 14.0;
    return p;
}

// Random joint positions of the nominal workspace cube (shrunk by 2 cm), through the plant IK.
Eigen::Vector3d random_joints(og_rng *rng, const Model &model)
{
    og_machine m;
    og_machine_defaults(&m);
    og_real p[3];
    og_test_random_pose(rng, &m, 0.02, p);
    const og::plant::IkResult r = model.ik(vec(p));
    assert_true(r.status == KinStatus::ok);
    return r.q_m;
}

Eigen::Vector3d random_velocity(og_rng *rng, double max_m_s)
{
    return Eigen::Vector3d(og_rng_uniform(rng, -max_m_s, max_m_s),
                           og_rng_uniform(rng, -max_m_s, max_m_s),
                           og_rng_uniform(rng, -max_m_s, max_m_s));
}

} // namespace

// (a) At zero errors the plant and the firmware core agree on MGI, MGD, J, A, Coriolis and
// gravity at 2000 random workspace points with random joint velocities (|qd| <= 1.2 m/s).
// Relative to the largest entry of each quantity (floor: L for positions, 1 N for forces).
static void test_plant_matches_core_at_zero_errors_at_random_points(void **state)
{
    (void)state;
    og_machine m;
    og_machine_defaults(&m);
    const Model model{PlantParams{}};
    const double rel = OG_TOL(1e-9, 1e-4);
    og_rng rng;
    og_rng_seed(&rng, 20240611);
    double w_q = 0, w_p = 0, w_j = 0, w_a = 0, w_c = 0, w_g = 0, w_h = 0;
    for (int n = 0; n < 2000; n++) {
        og_real p[3];
        og_test_random_pose(&rng, &m, 0.0, p);
        og_real q[3];
        assert_int_equal(og_kin_mgi(&m, p, q), OG_OK);
        og_real qd[3];
        for (int i = 0; i < 3; i++) {
            qd[i] = (og_real)og_rng_uniform(&rng, -1.2, 1.2);
        }
        // The plant works on exactly the core's (possibly float) inputs.
        const Eigen::Vector3d qv = vec(q);
        const Eigen::Vector3d qdv = vec(qd);

        const og::plant::IkResult ik = model.ik(vec(p));
        assert_true(ik.status == KinStatus::ok);
        check_rel(ik.q_m, qv, rel, kL, "MGI", n, &w_q);

        og_real p_core[3];
        assert_int_equal(og_kin_mgd(&m, q, p_core), OG_OK);
        const FkResult fk = model.fk(qv);
        assert_true(fk.status == KinStatus::ok);
        check_rel(fk.p_m, vec(p_core), rel, kL, "MGD", n, &w_p);

        og_real j_core[3][3];
        assert_int_equal(og_kin_jac(&m, p_core, q, j_core), OG_OK);
        check_rel(model.jacobian(qv), mat(j_core), rel, 0.0, "J", n, &w_j);

        og_dyn_terms t;
        assert_int_equal(og_dyn_terms_eval(&m, q, qd, &t), OG_OK);
        const ModelTerms pt = model.terms_from_bodies(qv, qdv);
        assert_true(pt.status == KinStatus::ok);
        check_rel(pt.inertia_kg, mat(t.a), rel, 0.0, "A", n, &w_a);
        check_rel(pt.coriolis_n, vec(t.coriolis_n), rel, 1.0, "Coriolis", n, &w_c);
        check_rel(pt.gravity_n, vec(t.gravity_n), rel, 1.0, "gravity", n, &w_g);
        check_rel(Eigen::Vector3d(pt.coriolis_n + pt.gravity_n),
                  Eigen::Vector3d(vec(t.coriolis_n) + vec(t.gravity_n)), rel, 1.0, "H", n, &w_h);
    }
    std::printf("  plant vs core (%s core), worst relative: MGI %.2g MGD %.2g J %.2g A %.2g "
                "Coriolis %.2g gravity %.2g H %.2g\n",
                OG_REAL_NAME, w_q, w_p, w_j, w_a, w_c, w_g, w_h);
}

// The integrator's collected sums equal the explicit body-point loop, with every error present.
static void test_integrator_terms_equal_body_point_terms_with_errors(void **state)
{
    (void)state;
    const Model model{params_with_errors()};
    og_rng rng;
    og_rng_seed(&rng, 7);
    for (int n = 0; n < 500; n++) {
        const Eigen::Vector3d q = random_joints(&rng, model);
        const Eigen::Vector3d qd = random_velocity(&rng, 1.2);
        const ModelTerms a = model.terms(q, qd);
        const ModelTerms b = model.terms_from_bodies(q, qd);
        assert_true(a.status == KinStatus::ok && b.status == KinStatus::ok);
        assert_true(max_diff(a.inertia_kg, b.inertia_kg) <= 1e-12 * b.inertia_kg.norm());
        assert_true(max_diff(a.coriolis_n, b.coriolis_n) <= 1e-12 * (1.0 + b.coriolis_n.norm()));
        assert_true(max_diff(a.gravity_n, b.gravity_n) <= 1e-12 * (1.0 + b.gravity_n.norm()));
    }
}

// A is symmetric positive definite and 1/2 qd^T A qd is the kinetic energy summed over the
// body points, with every error present.
static void test_inertia_is_spd_and_gives_the_body_kinetic_energy(void **state)
{
    (void)state;
    const Model model{params_with_errors()};
    og_rng rng;
    og_rng_seed(&rng, 11);
    for (int n = 0; n < 500; n++) {
        const Eigen::Vector3d q = random_joints(&rng, model);
        const Eigen::Vector3d qd = random_velocity(&rng, 1.2);
        const Eigen::Matrix3d a = model.inertia_kg(q);
        assert_true(max_diff(a, a.transpose()) <= 1e-12 * a.norm());
        const Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> eig(a);
        assert_true(eig.eigenvalues().minCoeff() > 10.0); // at least the carriage masses
        og::plant::Kinematics k;
        assert_true(model.solve(q, model.fk_start_m(q), k) == KinStatus::ok);
        const double t_bodies = model.kinetic_energy_j(k, qd);
        assert_rel(0.5 * qd.dot(a * qd), t_bodies, 1e-12, 1e-9);
    }
}

// J from the implicit-function theorem equals central differences of the forward model, and
// Jdot qd equals the second difference of p(q + qd t), with every error present.
static void test_jacobian_and_bias_equal_finite_differences_with_errors(void **state)
{
    (void)state;
    const Model model{params_with_errors()};
    og_rng rng;
    og_rng_seed(&rng, 13);
    for (int n = 0; n < 200; n++) {
        const Eigen::Vector3d q = random_joints(&rng, model);
        const Eigen::Matrix3d j = model.jacobian(q);
        const double h = 1e-6;
        Eigen::Matrix3d j_fd;
        for (int c = 0; c < 3; c++) {
            const Eigen::Vector3d dq = h * Eigen::Vector3d::Unit(c);
            j_fd.col(c) = (model.fk_m(q + dq) - model.fk_m(q - dq)) / (2 * h);
        }
        assert_true(max_diff(j, j_fd) <= 1e-8);

        const Eigen::Vector3d qd = random_velocity(&rng, 1.0);
        const double t = 1e-4;
        const Eigen::Vector3d pdd_fd =
            (model.fk_m(q + qd * t) - 2.0 * model.fk_m(q) + model.fk_m(q - qd * t)) / (t * t);
        const Eigen::Vector3d pdd = model.terms(q, qd).pdd_bias_m_s2;
        assert_true(max_diff(pdd, pdd_fd) <= 1e-5 * (1.0 + pdd.norm()));
    }
}

// Lagrange with errors: gravity = dV/dq, and coriolis = Adot qd - 1/2 d(qd^T A qd)/dq, both
// by central differences of the body-point energies and inertia.
static void test_gravity_and_coriolis_follow_lagrange_with_errors(void **state)
{
    (void)state;
    const Model model{params_with_errors()};
    og_rng rng;
    og_rng_seed(&rng, 17);
    auto potential = [&](const Eigen::Vector3d &q) {
        og::plant::Kinematics k;
        assert_true(model.solve(q, model.fk_start_m(q), k) == KinStatus::ok);
        return model.potential_energy_j(k);
    };
    for (int n = 0; n < 200; n++) {
        const Eigen::Vector3d q = random_joints(&rng, model);
        const Eigen::Vector3d qd = random_velocity(&rng, 1.2);
        const double h = 1e-6;
        Eigen::Vector3d g_fd;
        Eigen::Matrix3d a_dot = Eigen::Matrix3d::Zero();
        Eigen::Vector3d dt_dq;
        for (int c = 0; c < 3; c++) {
            const Eigen::Vector3d dq = h * Eigen::Vector3d::Unit(c);
            g_fd(c) = (potential(q + dq) - potential(q - dq)) / (2 * h);
            const Eigen::Matrix3d da =
                (model.inertia_kg(q + dq) - model.inertia_kg(q - dq)) / (2 * h);
            a_dot += da * qd(c);
            dt_dq(c) = 0.5 * qd.dot(da * qd);
        }
        const Eigen::Vector3d coriolis_lagrange = a_dot * qd - dt_dq;
        assert_true(max_diff(model.gravity_n(q), g_fd) <= 1e-6 * (1.0 + g_fd.norm()));
        const Eigen::Vector3d c = model.coriolis_n(q, qd);
        if (!(max_diff(c, coriolis_lagrange) <= 1e-6 * (1.0 + c.norm()))) {
            print_error("coriolis %g %g %g, Lagrange %g %g %g\n", c(0), c(1), c(2),
                        coriolis_lagrange(0), coriolis_lagrange(1), coriolis_lagrange(2));
            fail();
        }
    }
}

// The forward model satisfies every true leg constraint and inverts the inverse model to
// Newton's tolerance, with every error present.
static void test_fk_satisfies_the_true_constraints_and_inverts_ik_with_errors(void **state)
{
    (void)state;
    const Model model{params_with_errors()};
    og_machine m;
    og_machine_defaults(&m);
    og_rng rng;
    og_rng_seed(&rng, 19);
    for (int n = 0; n < 1000; n++) {
        og_real p[3];
        og_test_random_pose(&rng, &m, 0.0, p);
        const og::plant::IkResult ik = model.ik(vec(p));
        assert_true(ik.status == KinStatus::ok);
        const FkResult fk = model.fk(ik.q_m);
        assert_true(fk.status == KinStatus::ok);
        assert_true(max_diff(fk.p_m, vec(p)) <= 1e-13);
        for (int i = 0; i < 3; i++) {
            const double len = (fk.p_m - model.carriage_m(i, ik.q_m(i))).norm();
            assert_near(len, model.leg_length_m(i), 1e-14);
        }
        assert_true(fk.iterations <= 6);
    }
}

// (g) A longer x leg at the isotropic joints moves the platform by the error along -x (first
// order; y and z move by O(error^2 / L)).
static void test_longer_x_leg_moves_the_isotropic_platform_along_minus_x(void **state)
{
    (void)state;
    const double err = 1e-3;
    PlantParams p;
    p.leg_length_error_m << err, 0, 0;
    const Model model(p);
    const Eigen::Vector3d q(kL, kL, kL);
    const Eigen::Vector3d pose = model.fk_m(q);
    assert_near(pose(0), -err, 2 * err * err / kL);
    assert_near(pose(1), 0.0, 2 * err * err / kL);
    assert_near(pose(2), 0.0, 2 * err * err / kL);
    assert_true(std::fabs(pose(0) + err) < 1e-6);
    // Nominal for comparison: exactly the isotropic pose.
    assert_true(Model(PlantParams{}).fk_m(q).cwiseAbs().maxCoeff() <= 1e-15);
}

// (g) The same origin error on every axis translates the whole machine: p moves by it.
static void test_common_origin_error_translates_the_platform(void **state)
{
    (void)state;
    const Eigen::Vector3d shift(1e-3, -2e-3, 0.5e-3);
    PlantParams p;
    for (int i = 0; i < 3; i++) {
        p.axis_origin_error_m.col(i) = shift;
    }
    const Model shifted(p);
    const Model nominal{PlantParams{}};
    og_rng rng;
    og_rng_seed(&rng, 23);
    for (int n = 0; n < 100; n++) {
        const Eigen::Vector3d q = random_joints(&rng, nominal);
        assert_true(max_diff(shifted.fk_m(q), nominal.fk_m(q) + shift) <= 1e-15);
        assert_true(max_diff(shifted.jacobian(q), nominal.jacobian(q)) <= 1e-12);
    }
}

// (g) An origin error of axis x along x is the same as a joint offset: fk(q) = nominal
// fk(q + s e_x).
static void test_origin_error_along_its_axis_acts_as_a_joint_offset(void **state)
{
    (void)state;
    const double s = 1.5e-3;
    PlantParams p;
    p.axis_origin_error_m(0, 0) = s;
    const Model model(p);
    const Model nominal{PlantParams{}};
    og_rng rng;
    og_rng_seed(&rng, 29);
    for (int n = 0; n < 100; n++) {
        const Eigen::Vector3d q = random_joints(&rng, nominal);
        assert_true(max_diff(model.fk_m(q), nominal.fk_m(q + Eigen::Vector3d(s, 0, 0))) <= 1e-15);
    }
}

// (g) Tilting an axis keeps its carriage at distance q from the origin, so at the isotropic
// joints p stays 0; the Jacobian column of that axis turns with it.
static void test_axis_tilt_keeps_isotropic_point_and_turns_jacobian(void **state)
{
    (void)state;
    const double a = 2e-3;
    PlantParams p;
    p.axis_direction_error_rad(0, 0) = a; // x tilted toward y
    const Model model(p);
    const Eigen::Vector3d q(kL, kL, kL);
    assert_true(model.fk_m(q).cwiseAbs().maxCoeff() <= 1e-15);
    assert_near(model.direction(0).norm(), 1.0, 1e-15);
    assert_near(model.direction(0)(1), std::sin(a), 1e-15);
    // At p = 0 the legs are -L d_x, -L e_y, -L e_z, so J = M^-1 with rows d_x, e_y, e_z:
    // J = [[1/cos a, -tan a, 0], [0, 1, 0], [0, 0, 1]].
    const Eigen::Matrix3d j = model.jacobian(q);
    Eigen::Matrix3d expected = Eigen::Matrix3d::Identity();
    expected(0, 0) = 1.0 / std::cos(a);
    expected(0, 1) = -std::tan(a);
    assert_true(max_diff(j, expected) <= 1e-12);
}

// Failures are named: spheres that do not meet, the two branches merged, the mirror branch.
static void test_fk_reports_no_convergence_singular_and_wrong_branch(void **state)
{
    (void)state;
    const Model model{PlantParams{}};
    const FkResult far = model.fk(Eigen::Vector3d(2.0, 2.0, 2.0));
    assert_true(far.status != KinStatus::ok);
    // Carriages at a = 3 L / sqrt(6): the platform lies in their plane, both branches merge.
    const double a = 3.0 * kL / std::sqrt(6.0);
    const FkResult flat = model.fk(Eigen::Vector3d(a, a, a));
    assert_true(flat.status == KinStatus::singular || flat.status == KinStatus::no_convergence);
    // Started at the mirror of p = 0 across the carriage plane x + y + z = L.
    const Eigen::Vector3d mirror = Eigen::Vector3d::Constant(2.0 * kL / 3.0);
    const FkResult wrong = model.fk(Eigen::Vector3d(kL, kL, kL), mirror);
    assert_true(wrong.status == KinStatus::wrong_branch);
    bool thrown = false;
    try {
        (void)model.jacobian(Eigen::Vector3d(2.0, 2.0, 2.0));
    } catch (const og::plant::KinematicsError &e) {
        thrown = e.status() != KinStatus::ok;
    }
    assert_true(thrown);
    const FkResult nan = model.fk(Eigen::Vector3d(NAN, kL, kL));
    assert_true(nan.status == KinStatus::invalid);
    assert_true(model.ik(Eigen::Vector3d(0.0, 0.9, 0.0)).status == KinStatus::unreachable);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_plant_matches_core_at_zero_errors_at_random_points),
        cmocka_unit_test(test_integrator_terms_equal_body_point_terms_with_errors),
        cmocka_unit_test(test_inertia_is_spd_and_gives_the_body_kinetic_energy),
        cmocka_unit_test(test_jacobian_and_bias_equal_finite_differences_with_errors),
        cmocka_unit_test(test_gravity_and_coriolis_follow_lagrange_with_errors),
        cmocka_unit_test(test_fk_satisfies_the_true_constraints_and_inverts_ik_with_errors),
        cmocka_unit_test(test_longer_x_leg_moves_the_isotropic_platform_along_minus_x),
        cmocka_unit_test(test_common_origin_error_translates_the_platform),
        cmocka_unit_test(test_origin_error_along_its_axis_acts_as_a_joint_offset),
        cmocka_unit_test(test_axis_tilt_keeps_isotropic_point_and_turns_jacobian),
        cmocka_unit_test(test_fk_reports_no_convergence_singular_and_wrong_branch),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
