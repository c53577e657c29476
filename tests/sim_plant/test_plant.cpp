// test_plant.cpp - the plant in time (sim_plant/plant.cpp): energy, determinism, drives and
// encoders, stick-slip friction, substep accuracy, no allocation per step.
#include <array>
#include <atomic>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <new>
#include <optional>

#include "sim_plant/plant.hpp"

// cmocka last: its fail() macro must not meet the C++ headers.
extern "C" {
#include "og_test.h"
}

using og::plant::KinStatus;
using og::plant::Plant;
using og::plant::PlantParams;

// Count heap allocations while g_count_allocations is set (test of advance()).
static std::atomic<bool> g_count_allocations{false};
static std::atomic<long> g_allocations{0};

void *operator new(std::size_t n)
{
    if (g_count_allocations.load()) {
        g_allocations++;
    }
    void *p = std::malloc(n == 0 ? 1 : n);
    if (p == nullptr) {
        throw std::bad_alloc();
    }
    return p;
}

void operator delete(void *p) noexcept
{
    std::free(p);
}

void operator delete(void *p, std::size_t) noexcept
{
    std::free(p);
}

namespace {

constexpr double kL = 0.775;
const Eigen::Vector3d kCubeCentre(-0.0669, -0.0669, -0.0669);

// The nominal plant without any friction (and optionally without gravity).
PlantParams frictionless(bool gravity)
{
    PlantParams p;
    p.viscous_n_s_m.setZero();
    p.coulomb_n.setZero();
    p.static_n.setZero();
    if (!gravity) {
        p.gravity_m_s2.setZero();
    }
    return p;
}

// A plant with every kind of error.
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
    return p;
}

Eigen::Vector3d joints_at(const Plant &plant, const Eigen::Vector3d &p_m)
{
    const og::plant::IkResult r = plant.model().ik(p_m);
    assert_true(r.status == KinStatus::ok);
    return r.q_m;
}

void advance_ok(Plant &plant, double dt_s)
{
    const KinStatus s = plant.advance(dt_s);
    if (s != KinStatus::ok) {
        print_error("advance failed at t = %g s: %s\n", plant.time_s(), og::plant::to_string(s));
        fail();
    }
}

bool same_bits(const Eigen::Vector3d &a, const Eigen::Vector3d &b)
{
    return std::memcmp(a.data(), b.data(), 3 * sizeof(double)) == 0;
}

// A joint-space PD plus gravity feed-forward around a moving target, from the encoders only
// (what a controller sees), in permille.
std::array<int16_t, 3> pd_command(const Plant &plant, const Eigen::Vector3d &q0, double t)
{
    const Eigen::Vector3d wave(0.05 * std::sin(2 * M_PI * 0.7 * t),
                               0.04 * std::sin(2 * M_PI * 1.1 * t),
                               0.03 * std::sin(2 * M_PI * 0.9 * t + 1.0));
    const Eigen::Vector3d target = q0 + wave;
    const std::array<int32_t, 3> pos = plant.encoder_position_inc();
    const std::array<int32_t, 3> vel = plant.encoder_velocity_inc_s();
    std::array<int16_t, 3> cmd{};
    for (int i = 0; i < 3; i++) {
        const double inc = plant.params().encoder_inc_per_m;
        const double e = target(i) - pos[i] / inc;
        const double f = 40.0 * 900.0 * e - 40.0 * 60.0 * vel[i] / inc + (i == 2 ? 420.0 : 0.0);
        cmd[i] = static_cast<int16_t>(std::lround(std::fmax(-4000.0, std::fmin(4000.0, f / 1.5))));
    }
    return cmd;
}

} // namespace

// (b) No friction, no gravity, zero force: over 1 s (1000 periods of the default 4 RK4
// substeps) from a moving state the kinetic energy stays within 1e-9 of its initial value
// (measured: max over the periods of |T(t) - T(0)| / T(0)); also with every geometric error.
static void test_kinetic_energy_is_conserved_without_friction_gravity_or_force(void **state)
{
    (void)state;
    for (int with_errors = 0; with_errors < 2; with_errors++) {
        PlantParams p = frictionless(false);
        if (with_errors) {
            const PlantParams e = params_with_errors();
            p.leg_length_error_m = e.leg_length_error_m;
            p.axis_origin_error_m = e.axis_origin_error_m;
            p.axis_direction_error_rad = e.axis_direction_error_rad;
        }
        Plant plant(p);
        plant.reset_joints(joints_at(plant, kCubeCentre), Eigen::Vector3d(0.12, -0.08, 0.05));
        const double t0 = plant.kinetic_energy_j();
        double drift = 0.0;
        for (int k = 0; k < 1000; k++) {
            advance_ok(plant, 1e-3);
            drift = std::fmax(drift, std::fabs(plant.kinetic_energy_j() - t0) / t0);
        }
        std::printf("  kinetic energy %.4g J, relative drift over 1 s %.3g (errors %d)\n", t0,
                    drift, with_errors);
        assert_true(drift < 1e-9);
        assert_true((plant.q_m() - joints_at(plant, kCubeCentre)).norm() > 0.05);
    }
}

// (b) With gravity, no friction, zero force: T + V is conserved over 0.3 s of a throw upward
// (within 1e-9 of the largest kinetic energy reached), with and without errors.
static void test_total_energy_is_conserved_under_gravity(void **state)
{
    (void)state;
    for (int with_errors = 0; with_errors < 2; with_errors++) {
        PlantParams p = frictionless(true);
        if (with_errors) {
            const PlantParams e = params_with_errors();
            p.leg_length_error_m = e.leg_length_error_m;
            p.axis_origin_error_m = e.axis_origin_error_m;
            p.axis_direction_error_rad = e.axis_direction_error_rad;
        }
        Plant plant(p);
        plant.reset_joints(joints_at(plant, kCubeCentre), Eigen::Vector3d(0.1, -0.05, 1.2));
        const double e0 = plant.kinetic_energy_j() + plant.potential_energy_j();
        double t_max = plant.kinetic_energy_j();
        double worst = 0.0;
        for (int k = 0; k < 300; k++) {
            advance_ok(plant, 1e-3);
            const double e = plant.kinetic_energy_j() + plant.potential_energy_j();
            t_max = std::fmax(t_max, plant.kinetic_energy_j());
            worst = std::fmax(worst, std::fabs(e - e0));
        }
        std::printf("  T + V drift over 0.3 s %.3g J of T_max %.4g J (errors %d)\n", worst, t_max,
                    with_errors);
        assert_true(worst < 1e-9 * t_max);
    }
}

// The work of a constant drive force equals the energy gained (no friction, no gravity).
static void test_work_of_constant_force_equals_kinetic_energy_gain(void **state)
{
    (void)state;
    Plant plant(frictionless(false));
    plant.reset_joints(joints_at(plant, kCubeCentre));
    plant.set_force_permille({20, -13, 7});
    const Eigen::Vector3d q0 = plant.q_m();
    for (int k = 0; k < 200; k++) {
        advance_ok(plant, 1e-3);
    }
    const double work = plant.applied_force_n().dot(plant.q_m() - q0);
    assert_rel(plant.kinetic_energy_j(), work, 1e-10, 1e-9);
}

// (c) The same inputs give bit-identical states, period after period, and a copy of a plant
// taken mid-run continues exactly like the original (errors, friction, lag all on).
static void test_two_runs_of_the_same_inputs_are_bit_identical(void **state)
{
    (void)state;
    PlantParams p = params_with_errors();
    p.static_n.setConstant(40.0);
    p.current_lag_s = 0.4e-3;
    Plant a(p);
    Plant b(p);
    const Eigen::Vector3d q0 = joints_at(a, kCubeCentre);
    a.reset_joints(q0);
    b.reset_joints(q0);
    std::optional<Plant> copy;
    int stuck_periods = 0;
    for (int k = 0; k < 2000; k++) {
        const double t = k * 1e-3;
        a.set_force_permille(pd_command(a, q0, t));
        b.set_force_permille(pd_command(b, q0, t));
        advance_ok(a, 1e-3);
        advance_ok(b, 1e-3);
        if (k == 700) {
            copy.emplace(a);
        } else if (k > 700) {
            copy->set_force_permille(pd_command(*copy, q0, t));
            advance_ok(*copy, 1e-3);
            assert_true(same_bits(copy->q_m(), a.q_m()));
            assert_true(same_bits(copy->qd_m_s(), a.qd_m_s()));
        }
        assert_true(same_bits(a.q_m(), b.q_m()));
        assert_true(same_bits(a.qd_m_s(), b.qd_m_s()));
        assert_true(same_bits(a.p_m(), b.p_m()));
        assert_true(same_bits(a.applied_force_n(), b.applied_force_n()));
        assert_true(a.encoder_position_inc() == b.encoder_position_inc());
        stuck_periods += a.stuck()[0] || a.stuck()[1] || a.stuck()[2];
    }
    // The run exercised the friction model (reversals of the sine targets).
    assert_true(stuck_periods > 0);
    assert_near(a.time_s(), 2.0, 1e-12);
}

// advance() never allocates.
static void test_advance_does_not_allocate(void **state)
{
    (void)state;
    PlantParams p = params_with_errors();
    p.current_lag_s = 0.3e-3;
    Plant plant(p);
    const Eigen::Vector3d q0 = joints_at(plant, kCubeCentre);
    plant.reset_joints(q0);
    g_allocations = 0;
    g_count_allocations = true;
    for (int k = 0; k < 500; k++) {
        plant.set_force_permille(pd_command(plant, q0, k * 1e-3));
        if (plant.advance(1e-3) != KinStatus::ok) {
            break;
        }
    }
    g_count_allocations = false;
    assert_int_equal(g_allocations.load(), 0);
}

// (d) Encoder: position actual = round((q - offset) * 960000) (half away from zero), the
// offset subtracted (offset = true joint - believed joint), velocity actual = round(qd * inc).
static void test_encoder_counts_round_measured_joint_with_offset_subtracted(void **state)
{
    (void)state;
    PlantParams p;
    p.encoder_offset_m << 0.5e-3, -0.25e-3, 0.0; // 480 and -240 increments
    Plant plant(p);
    Plant nominal{PlantParams{}};
    assert_near(plant.params().encoder_inc_per_m, 960000.0, 0.0);

    plant.reset_joints(Eigen::Vector3d(kL, kL, kL));
    nominal.reset_joints(Eigen::Vector3d(kL, kL, kL));
    const std::array<int32_t, 3> iso = nominal.encoder_position_inc();
    assert_int_equal(iso[0], 744000);
    assert_int_equal(iso[1], 744000);
    const std::array<int32_t, 3> off = plant.encoder_position_inc();
    assert_int_equal(off[0], 744000 - 480);
    assert_int_equal(off[1], 744000 + 240);
    assert_int_equal(off[2], 744000);
    assert_true(plant.measured_q_m() == Eigen::Vector3d(kL, kL, kL) - p.encoder_offset_m);
    // The true machine does not move with the offset.
    assert_true(same_bits(plant.p_m(), nominal.p_m()));

    // Rounding to the nearest increment, both signs of the fraction.
    const double inc = 1.0 / 960000.0;
    nominal.reset_joints(Eigen::Vector3d(0.75 + 0.4 * inc, 0.75 + 0.6 * inc, 0.75 - 0.6 * inc),
                         Eigen::Vector3d(0.1, -0.05, -0.4 * inc));
    const std::array<int32_t, 3> pos = nominal.encoder_position_inc();
    assert_int_equal(pos[0], 720000);
    assert_int_equal(pos[1], 720001);
    assert_int_equal(pos[2], 719999);
    const std::array<int32_t, 3> vel = nominal.encoder_velocity_inc_s();
    assert_int_equal(vel[0], 96000);
    assert_int_equal(vel[1], -48000);
    assert_int_equal(vel[2], 0);
}

// (g) With an encoder offset the reported position shifts by exactly that offset along a whole
// motion, while the true motion is that of the nominal plant.
static void test_encoder_offset_shifts_reported_position_by_exactly_the_offset(void **state)
{
    (void)state;
    PlantParams p;
    p.encoder_offset_m << 1e-3, -2e-3, 0.5e-3; // 960, -1920, 480 increments
    Plant plant(p);
    Plant nominal{PlantParams{}};
    const Eigen::Vector3d q0 = joints_at(nominal, kCubeCentre);
    plant.reset_joints(q0);
    nominal.reset_joints(q0);
    for (int k = 0; k < 300; k++) {
        const std::array<int16_t, 3> cmd = pd_command(nominal, q0, k * 1e-3);
        plant.set_force_permille(cmd);
        nominal.set_force_permille(cmd);
        advance_ok(plant, 1e-3);
        advance_ok(nominal, 1e-3);
        assert_true(same_bits(plant.q_m(), nominal.q_m()));
        const std::array<int32_t, 3> a = plant.encoder_position_inc();
        const std::array<int32_t, 3> b = nominal.encoder_position_inc();
        assert_int_equal(a[0], b[0] - 960);
        assert_int_equal(a[1], b[1] + 1920);
        assert_int_equal(a[2], b[2] - 480);
    }
}

// (d) Force command: 1 permille = 1.5 N, rounding to the nearest permille, clamp at 3000.
static void test_force_command_quantum_is_1_5_n_and_clamps_at_3000_permille(void **state)
{
    (void)state;
    Plant plant{PlantParams{}};
    plant.set_force_n(Eigen::Vector3d(10.0, -10.0, 0.74));
    assert_true(plant.command_permille() == (std::array<int16_t, 3>{7, -7, 0}));
    assert_near(plant.command_force_n()(0), 10.5, 1e-12);
    assert_near(plant.command_force_n()(1), -10.5, 1e-12);
    assert_near(plant.command_force_n()(2), 0.0, 0.0);
    plant.set_force_n(Eigen::Vector3d(0.76, 1e5, -1e9));
    assert_true(plant.command_permille() == (std::array<int16_t, 3>{1, 3000, -3000}));
    assert_near(plant.command_force_n()(0), 1.5, 1e-12);
    assert_near(plant.command_force_n()(1), 4500.0, 1e-9);
    assert_near(plant.command_force_n()(2), -4500.0, 1e-9);
    plant.set_force_permille({3001, -32768, 32767});
    assert_true(plant.command_permille() == (std::array<int16_t, 3>{3000, -3000, 3000}));
    // The applied force follows at the next advance (no lag configured).
    assert_true(plant.applied_force_n().isZero());
    advance_ok(plant, 1e-3);
    assert_true(plant.applied_force_n() == plant.command_force_n());

    // A coarser drive: multiples of 5 permille, and of 7 below the 3000 clamp.
    PlantParams p5;
    p5.force_quantum_permille = 5;
    Plant coarse(p5);
    coarse.set_force_permille({7, 8, -8});
    assert_true(coarse.command_permille() == (std::array<int16_t, 3>{5, 10, -10}));
    PlantParams p7;
    p7.force_quantum_permille = 7;
    Plant seven(p7);
    seven.set_force_permille({3000, -2999, 3});
    assert_true(seven.command_permille() == (std::array<int16_t, 3>{2996, -2996, 0}));
}

// (d) The current loop: a step of 1000 permille through tau = 2 ms gives
// F(t) = 1500 N (1 - exp(-t / tau)) at every period; 63.2 % at t = tau.
static void test_current_loop_lag_step_response_has_the_time_constant(void **state)
{
    (void)state;
    PlantParams p;
    p.current_lag_s = 2e-3;
    p.gravity_m_s2.setZero();
    Plant plant(p);
    plant.set_force_permille({1000, -500, 0});
    for (int k = 1; k <= 20; k++) {
        advance_ok(plant, 0.5e-3);
        const double t = k * 0.5e-3;
        assert_rel(plant.applied_force_n()(0), 1500.0 * (1.0 - std::exp(-t / 2e-3)), 1e-12, 1.0);
        assert_rel(plant.applied_force_n()(1), -750.0 * (1.0 - std::exp(-t / 2e-3)), 1e-12, 1.0);
        if (k == 4) {
            assert_near(plant.applied_force_n()(0) / 1500.0, 1.0 - std::exp(-1.0), 1e-12);
        }
    }
    // The lagged drive moves the joint less than a drive without lag.
    PlantParams p0 = p;
    p0.current_lag_s = 0.0;
    Plant fast(p0);
    fast.set_force_permille({1000, -500, 0});
    advance_ok(fast, 10e-3);
    assert_true(plant.q_m()(0) - kL < fast.q_m()(0) - kL);
    assert_true(plant.q_m()(0) > kL);
}

// (e) At the isotropic pose without gravity, a joint pushed with less than (or exactly) the
// static force stays at rest: q bit-identical, qd exactly 0, holding force = push.
static void test_joint_pushed_below_static_force_stays_exactly_at_rest(void **state)
{
    (void)state;
    PlantParams p;
    p.gravity_m_s2.setZero();
    for (int16_t push : {int16_t(13), int16_t(20), int16_t(-20)}) { // 19.5 N, 30 N = static
        Plant plant(p);
        const Eigen::Vector3d q0 = plant.q_m();
        plant.set_force_permille({push, 0, 0});
        for (int k = 0; k < 200; k++) {
            advance_ok(plant, 1e-3);
        }
        assert_true(same_bits(plant.q_m(), q0));
        assert_true(plant.qd_m_s()(0) == 0.0 && plant.qd_m_s()(1) == 0.0 &&
                    plant.qd_m_s()(2) == 0.0);
        assert_true(plant.stuck()[0] && plant.stuck()[1] && plant.stuck()[2]);
        assert_near(plant.friction_n()(0), push * 1.5, 1e-9);
    }
}

// (e) Above the static force the joint breaks away in the push direction, the others held.
static void test_joint_pushed_above_static_force_breaks_away(void **state)
{
    (void)state;
    PlantParams p;
    p.gravity_m_s2.setZero();
    Plant plant(p);
    plant.set_force_permille({21, 0, 0}); // 31.5 N > 30 N
    advance_ok(plant, 1e-3);
    assert_true(plant.qd_m_s()(0) > 0.0);
    assert_false(plant.stuck()[0]);
    for (int k = 0; k < 100; k++) {
        advance_ok(plant, 1e-3);
    }
    assert_true(plant.qd_m_s()(0) > 1e-3);
    assert_true(plant.q_m()(0) > kL);

    Plant pull(p);
    pull.set_force_permille({0, -21, 0});
    advance_ok(pull, 1e-3);
    assert_true(pull.qd_m_s()(1) < 0.0);
}

// (e) With a breakaway force above the Coulomb force, the same 36 N holds a joint at rest but
// keeps a moving one sliding (stick-slip hysteresis).
static void test_breakaway_above_coulomb_gives_hysteresis(void **state)
{
    (void)state;
    PlantParams p;
    p.gravity_m_s2.setZero();
    p.static_n.setConstant(45.0);
    Plant plant(p);
    const Eigen::Vector3d q0 = plant.q_m();
    plant.set_force_permille({29, 0, 0}); // 43.5 N < 45 N
    for (int k = 0; k < 50; k++) {
        advance_ok(plant, 1e-3);
    }
    assert_true(same_bits(plant.q_m(), q0));
    plant.set_force_permille({31, 0, 0}); // 46.5 N: breaks away
    for (int k = 0; k < 50; k++) {
        advance_ok(plant, 1e-3);
    }
    assert_true(plant.qd_m_s()(0) > 0.0);
    plant.set_force_permille({24, 0, 0}); // 36 N: above Coulomb, keeps sliding
    for (int k = 0; k < 200; k++) {
        advance_ok(plant, 1e-3);
        assert_true(plant.qd_m_s()(0) > 0.0);
    }
    Plant rest(p);
    const Eigen::Vector3d r0 = rest.q_m();
    rest.set_force_permille({24, 0, 0}); // the same 36 N from rest: held
    for (int k = 0; k < 200; k++) {
        advance_ok(rest, 1e-3);
    }
    assert_true(same_bits(rest.q_m(), r0));
}

// (e) A sliding joint left without force decelerates under Coulomb + viscous friction, stops
// and then stays exactly at rest; pushed back beyond the static force it reverses.
static void test_sliding_joint_stops_and_sticks_or_reverses(void **state)
{
    (void)state;
    PlantParams p;
    p.gravity_m_s2.setZero();
    Plant plant(p);
    plant.reset_joints(Eigen::Vector3d(kL, kL, kL), Eigen::Vector3d(0.02, 0, 0));
    for (int k = 0; k < 100; k++) {
        advance_ok(plant, 1e-3);
    }
    assert_true(plant.qd_m_s()(0) == 0.0);
    assert_true(plant.stuck()[0]);
    const Eigen::Vector3d q_stop = plant.q_m();
    for (int k = 0; k < 100; k++) {
        advance_ok(plant, 1e-3);
    }
    assert_true(same_bits(plant.q_m(), q_stop));

    Plant back(p);
    back.reset_joints(Eigen::Vector3d(kL, kL, kL), Eigen::Vector3d(0.05, 0, 0));
    back.set_force_permille({-100, 0, 0}); // -150 N
    double v_min = 1.0;
    for (int k = 0; k < 100; k++) {
        advance_ok(back, 1e-3);
        v_min = std::fmin(v_min, back.qd_m_s()(0));
    }
    assert_true(v_min < -0.05);
    assert_true(back.qd_m_s()(0) < 0.0 && !back.stuck()[0]);
}

// (e) A constant force F on the free x axis at the isotropic pose without gravity reaches the
// speed v of F = Fv v + Fc (Fv raised to 2000 N s/m for a 20 ms time constant).
static void test_steady_speed_balances_viscous_and_coulomb_friction(void **state)
{
    (void)state;
    PlantParams p;
    p.gravity_m_s2.setZero();
    p.viscous_n_s_m.setConstant(2000.0);
    Plant plant(p);
    plant.set_force_permille({33, 0, 0}); // 49.5 N
    for (int k = 0; k < 300; k++) {
        advance_ok(plant, 1e-3);
    }
    const double v_expected = (49.5 - 30.0) / 2000.0;
    std::printf("  steady speed %.9g m/s, F = Fv v + Fc gives %.9g m/s\n", plant.qd_m_s()(0),
                v_expected);
    assert_rel(plant.qd_m_s()(0), v_expected, 1e-4, 0.0);
    assert_true(plant.stuck()[1] && plant.stuck()[2]);
}

// (e) Coupled holding: gravity compensated to within the static force holds the whole machine
// exactly, the dry forces then equal drive minus gravity; 60 N more on z lifts it.
static void test_gravity_compensated_within_static_force_holds_the_machine(void **state)
{
    (void)state;
    Plant plant{PlantParams{}};
    const Eigen::Vector3d q0 = joints_at(plant, Eigen::Vector3d(0.1, -0.2, 0.05));
    plant.reset_joints(q0);
    const Eigen::Vector3d g = plant.model().gravity_n(q0);
    plant.set_force_n(g + Eigen::Vector3d(15.0, -20.0, 10.0));
    for (int k = 0; k < 100; k++) {
        advance_ok(plant, 1e-3);
    }
    assert_true(same_bits(plant.q_m(), q0));
    const Eigen::Vector3d hold = plant.applied_force_n() - g;
    assert_true((plant.friction_n() - hold).cwiseAbs().maxCoeff() < 1e-9);
    plant.set_force_n(g + Eigen::Vector3d(0.0, 0.0, 60.0));
    for (int k = 0; k < 100; k++) {
        advance_ok(plant, 1e-3);
    }
    assert_true(plant.q_m()(2) > q0(2));
}

// The default substeps (4 per 1 ms) against 10 times finer on 2 s of the same command
// sequence (gravity, Coulomb and static friction with reversals): max joint difference below
// 1e-8 m and 1e-7 m/s.
static void test_default_substeps_agree_with_ten_times_finer(void **state)
{
    (void)state;
    PlantParams p;
    p.static_n.setConstant(36.0);
    assert_int_equal(p.substeps, 4);
    Plant coarse(p);
    p.substeps *= 10;
    Plant fine(p);
    const Eigen::Vector3d q0 = joints_at(coarse, kCubeCentre);
    coarse.reset_joints(q0);
    fine.reset_joints(q0);
    double dq = 0.0;
    double dqd = 0.0;
    int stuck = 0;
    for (int k = 0; k < 2000; k++) {
        const std::array<int16_t, 3> cmd = pd_command(fine, q0, k * 1e-3);
        coarse.set_force_permille(cmd);
        fine.set_force_permille(cmd);
        advance_ok(coarse, 1e-3);
        advance_ok(fine, 1e-3);
        dq = std::fmax(dq, (coarse.q_m() - fine.q_m()).cwiseAbs().maxCoeff());
        dqd = std::fmax(dqd, (coarse.qd_m_s() - fine.qd_m_s()).cwiseAbs().maxCoeff());
        stuck += fine.stuck()[0] + fine.stuck()[1] + fine.stuck()[2];
    }
    std::printf("  4 vs 40 substeps over 2 s: max |dq| %.3g m, max |dqd| %.3g m/s (%d stuck "
                "joint-periods)\n",
                dq, dqd, stuck);
    assert_true(stuck > 0);
    assert_true(dq < 1e-8);
    assert_true(dqd < 1e-7);
}

// Time is passed in: advance(dt) splits dt into ceil(dt / h) substeps and adds exactly dt.
static void test_advance_adds_exactly_the_time_passed_in(void **state)
{
    (void)state;
    Plant plant{PlantParams{}};
    advance_ok(plant, 1e-3);
    advance_ok(plant, 0.37e-3);
    advance_ok(plant, 0.0);
    assert_near(plant.time_s(), 1.37e-3, 1e-17);
    bool thrown = false;
    try {
        (void)plant.advance(-1e-3);
    } catch (const std::invalid_argument &) {
        thrown = true;
    }
    assert_true(thrown);
}

// Reset refuses joints that cannot be assembled and poses out of reach.
static void test_reset_refuses_unassemblable_joints_and_unreachable_poses(void **state)
{
    (void)state;
    Plant plant{PlantParams{}};
    bool thrown = false;
    try {
        plant.reset_joints(Eigen::Vector3d(2.0, 2.0, 2.0));
    } catch (const og::plant::KinematicsError &) {
        thrown = true;
    }
    assert_true(thrown);
    thrown = false;
    try {
        plant.reset_pose(Eigen::Vector3d(0.0, 0.9, 0.0));
    } catch (const og::plant::KinematicsError &e) {
        thrown = e.status() == KinStatus::unreachable;
    }
    assert_true(thrown);
    // The plant is unchanged: still at the isotropic pose.
    assert_true(plant.p_m().cwiseAbs().maxCoeff() < 1e-15);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_kinetic_energy_is_conserved_without_friction_gravity_or_force),
        cmocka_unit_test(test_total_energy_is_conserved_under_gravity),
        cmocka_unit_test(test_work_of_constant_force_equals_kinetic_energy_gain),
        cmocka_unit_test(test_two_runs_of_the_same_inputs_are_bit_identical),
        cmocka_unit_test(test_advance_does_not_allocate),
        cmocka_unit_test(test_encoder_counts_round_measured_joint_with_offset_subtracted),
        cmocka_unit_test(test_encoder_offset_shifts_reported_position_by_exactly_the_offset),
        cmocka_unit_test(test_force_command_quantum_is_1_5_n_and_clamps_at_3000_permille),
        cmocka_unit_test(test_current_loop_lag_step_response_has_the_time_constant),
        cmocka_unit_test(test_joint_pushed_below_static_force_stays_exactly_at_rest),
        cmocka_unit_test(test_joint_pushed_above_static_force_breaks_away),
        cmocka_unit_test(test_breakaway_above_coulomb_gives_hysteresis),
        cmocka_unit_test(test_sliding_joint_stops_and_sticks_or_reverses),
        cmocka_unit_test(test_steady_speed_balances_viscous_and_coulomb_friction),
        cmocka_unit_test(test_gravity_compensated_within_static_force_holds_the_machine),
        cmocka_unit_test(test_default_substeps_agree_with_ten_times_finer),
        cmocka_unit_test(test_advance_adds_exactly_the_time_passed_in),
        cmocka_unit_test(test_reset_refuses_unassemblable_joints_and_unreachable_poses),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
