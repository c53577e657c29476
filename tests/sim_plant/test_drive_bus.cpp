// test_drive_bus.cpp - og-plant's bus logic against a scripted master, frames in and frames out:
// boot, configuration and enable of the three drives, the SYNC lockstep and its one period of
// actuation delay (og-sim's timing, by construction), late RPDOs, the loss of the controller
// (quick stop within 3 periods, z held), the heartbeat consumer, 0x6072, the holding brake,
// the file store, and the firmware's own CANopen master driving the bus in-process.
#include <array>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <fstream>
#include <new>
#include <string>
#include <unistd.h>
#include <vector>

#include "sim_plant/drive_bus.hpp"
#include "sim_plant/plant.hpp"

extern "C" {
#include "firmware/canopen.h"
#include "firmware/cia402.h"
}

// cmocka's macros (fail, ...) clash with the C++ headers: include it last.
extern "C" {
#include "og_test.h"
}

// Heap allocations, counted while g_count_allocs is set (the hot path must make none).
static bool g_count_allocs = false;
static long g_allocs = 0;

void *operator new(std::size_t n)
{
    if (g_count_allocs) {
        g_allocs++;
    }
    void *p = std::malloc(n != 0 ? n : 1);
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

using namespace og::drivesim;
using Torque = std::array<int16_t, 3>;

constexpr uint64_t kPeriodUs = 1000;

og_co_frame frame(uint32_t id, std::initializer_list<uint8_t> data)
{
    og_co_frame f{};
    f.id = id;
    f.len = (uint8_t)data.size();
    std::size_t i = 0;
    for (uint8_t b : data) {
        f.data[i++] = b;
    }
    return f;
}

int32_t le32s(const uint8_t *d)
{
    return (int32_t)((uint32_t)d[0] | ((uint32_t)d[1] << 8) | ((uint32_t)d[2] << 16) |
                     ((uint32_t)d[3] << 24));
}

// The force that holds the machine where it is, in permille (what a controller holding it at
// rest would be sending).
Torque hold_torque(const og::plant::Plant &p)
{
    const og::plant::ModelTerms t = p.model().terms(p.q_m(), Eigen::Vector3d::Zero());
    Torque c;
    for (int i = 0; i < 3; i++) {
        c[(std::size_t)i] = (int16_t)std::lround(t.gravity_n[i] / p.params().rated_force_n * 1000);
    }
    return c;
}

struct Feedback {
    std::array<int32_t, 3> pos{};
    std::array<int32_t, 3> vel{};
    int got = 0; // TPDO1 frames received
};

// The bus and a scripted master: SDO client, NMT, SYNC, RPDOs; TPDOs and EMCYs recorded.
struct Rig {
    MemoryStorage store;
    DriveBus bus;
    TxBuf out;
    uint64_t now = 0;
    std::vector<og_co_frame> frames;
    std::array<uint16_t, 3> status{}; // last TPDO2 statusword
    Feedback last;

    explicit Rig(const og::plant::PlantParams &p = og::plant::PlantParams{}) : bus(p, &store)
    {
        bus.start(now, out);
        collect();
    }

    void collect()
    {
        for (std::size_t i = 0; i < out.n; i++) {
            const og_co_frame &f = out.frame[i];
            if (f.id >= 0x281 && f.id <= 0x283) {
                status[f.id - 0x281] = (uint16_t)(f.data[0] | (f.data[1] << 8));
            }
            frames.push_back(f);
        }
        out.clear();
    }

    std::vector<og_co_frame> take(uint32_t id)
    {
        std::vector<og_co_frame> got, rest;
        for (const og_co_frame &f : frames) {
            (f.id == id ? got : rest).push_back(f);
        }
        frames = rest;
        return got;
    }

    void send(const og_co_frame &f)
    {
        bus.rx(f, now, out);
        collect();
    }

    void tick_to(uint64_t t_us)
    {
        now = t_us;
        bus.tick(now, out);
        collect();
    }

    // Expedited SDO download; the abort code or 0.
    uint32_t write(uint8_t node, uint16_t index, uint8_t sub, uint32_t v, int size)
    {
        send(frame(0x600u + node,
                   {(uint8_t)(0x23 | ((4 - size) << 2)), (uint8_t)index, (uint8_t)(index >> 8), sub,
                    (uint8_t)v, (uint8_t)(v >> 8), (uint8_t)(v >> 16), (uint8_t)(v >> 24)}));
        std::vector<og_co_frame> r = take(0x580u + node);
        assert_int_equal(r.size(), 1);
        return r[0].data[0] == 0x80 ? (uint32_t)le32s(r[0].data + 4) : 0;
    }

    // The configuration of DESIGN §5 (what og_co_drive_script writes), on every node.
    void configure(uint16_t abort_option = 3)
    {
        for (uint8_t n = 1; n <= 3; n++) {
            assert_int_equal(write(n, 0x1017, 0, 100, 2), 0);
            assert_int_equal(write(n, 0x1016, 1, (0x7Fu << 16) | 300, 4), 0);
            const struct {
                uint16_t comm, cob;
                uint8_t type;
                std::vector<uint32_t> map;
            } pdos[] = {{0x1400, 0x200, 1, {0x60710010}},
                        {0x1401, 0x300, 255, {0x60400010}},
                        {0x1800, 0x180, 1, {0x60640020, 0x606C0020}},
                        {0x1801, 0x280, 255, {0x60410010, 0x60610008}}};
            for (const auto &p : pdos) {
                const uint16_t map = (uint16_t)(p.comm + 0x200);
                assert_int_equal(write(n, p.comm, 1, 0x80000000u | (p.cob + n), 4), 0);
                assert_int_equal(write(n, map, 0, 0, 1), 0);
                for (std::size_t k = 0; k < p.map.size(); k++) {
                    assert_int_equal(write(n, map, (uint8_t)(k + 1), p.map[k], 4), 0);
                }
                assert_int_equal(write(n, map, 0, (uint32_t)p.map.size(), 1), 0);
                assert_int_equal(write(n, p.comm, 2, p.type, 1), 0);
                if (p.comm >= 0x1800) {
                    assert_int_equal(write(n, p.comm, 3, p.type == 1 ? 0 : 100, 2), 0);
                }
                assert_int_equal(write(n, p.comm, 1, p.cob + n, 4), 0);
            }
            assert_int_equal(write(n, 0x6007, 0, abort_option, 2), 0);
            assert_int_equal(write(n, 0x6060, 0, 10, 1), 0);
            assert_int_equal(write(n, 0x6072, 0, 3000, 2), 0);
        }
    }

    void nmt(uint8_t cmd)
    {
        send(frame(0x000, {cmd, 0}));
    }

    void torque(const Torque &t)
    {
        for (uint8_t n = 1; n <= 3; n++) {
            const uint16_t v = (uint16_t)t[(std::size_t)(n - 1)];
            send(frame(0x200u + n, {(uint8_t)v, (uint8_t)(v >> 8)}));
        }
    }

    void controlword(uint8_t n, uint16_t cw)
    {
        send(frame(0x300u + n, {(uint8_t)cw, (uint8_t)(cw >> 8)}));
    }

    // SYNC at the next period boundary: the TPDO1 of every drive.
    Feedback sync()
    {
        tick_to(now + kPeriodUs);
        send(frame(0x080, {}));
        Feedback fb;
        for (uint32_t n = 1; n <= 3; n++) {
            std::vector<og_co_frame> t = take(0x180 + n);
            if (!t.empty()) {
                assert_int_equal(t.size(), 1);
                assert_int_equal(t[0].len, 8);
                fb.pos[n - 1] = le32s(t[0].data);
                fb.vel[n - 1] = le32s(t[0].data + 4);
                fb.got++;
            }
        }
        last = fb;
        return fb;
    }

    bool all_in(DsState s) const
    {
        for (int i = 0; i < 3; i++) {
            if (bus.node(i).state() != s) {
                return false;
            }
        }
        return true;
    }

    // A master's enable sequence from the TPDO2 statuswords, one SYNC cycle at a time, the
    // hold torque in RPDO1 all along. Returns the cycles it took.
    int enable(const Torque &hold)
    {
        int cycles = 0;
        while (!all_in(DsState::operation_enabled)) {
            sync();
            torque(hold);
            for (uint8_t n = 1; n <= 3; n++) {
                const uint16_t sw = status[n - 1];
                if ((sw & 0x4F) == 0x40) {
                    controlword(n, 0x06);
                } else if ((sw & 0x6F) == 0x21) {
                    controlword(n, 0x07);
                } else if ((sw & 0x6F) == 0x23) {
                    controlword(n, 0x0F);
                }
            }
            assert_true(++cycles < 2000);
        }
        return cycles;
    }

    // Boot, configure, start, enable with the hold torque; returns the simulated time (us).
    uint64_t bring_up(uint16_t abort_option = 3)
    {
        configure(abort_option);
        nmt(0x01);
        const Torque hold = hold_torque(bus.plant());
        enable(hold);
        sync();
        torque(hold);
        return now;
    }
};

// ---- boot ---------------------------------------------------------------------------------------

void test_three_nodes_boot_configure_and_reach_operation_enabled_in_under_a_second(void **s)
{
    (void)s;
    Rig r;
    for (uint32_t n = 1; n <= 3; n++) {
        std::vector<og_co_frame> b = r.take(0x700 + n);
        assert_int_equal(b.size(), 1);
        assert_int_equal(b[0].data[0], 0);
    }
    r.configure();
    r.nmt(0x01);
    const uint64_t t0 = r.now;
    const int cycles = r.enable(hold_torque(r.bus.plant()));
    const double t_s = (double)(r.now - t0) * 1e-6;
    std::printf("NMT start to Operation enabled on three drives: %d cycles, %.3f s\n", cycles, t_s);
    assert_true(t_s < 1.0);
    const Torque hold = hold_torque(r.bus.plant());
    for (int k = 0; k < 10; k++) {
        r.sync(); // TPDO2's inhibit time: 10 ms
        r.torque(hold);
    }
    for (int i = 0; i < 3; i++) {
        assert_int_equal(r.bus.node(i).statusword() & 0x6F, 0x27);
        assert_int_equal(r.status[(std::size_t)i] & 0x6F, 0x27);
    }
    // The drives' heartbeats (100 ms) in operational.
    r.frames.clear();
    r.tick_to(r.now + 100000);
    for (uint32_t n = 1; n <= 3; n++) {
        std::vector<og_co_frame> h = r.take(0x700 + n);
        assert_int_equal(h.size(), 1);
        assert_int_equal(h[0].data[0], 0x05);
    }
}

// ---- lockstep
// -------------------------------------------------------------------------------------

void test_tpdo1_positions_follow_the_plant_under_torque(void **s)
{
    (void)s;
    Rig r;
    r.bring_up();
    Torque hold = hold_torque(r.bus.plant());
    Feedback f0 = r.sync();
    assert_int_equal(f0.got, 3);
    Torque push = hold;
    push[0] = (int16_t)(push[0] + 60); // 90 N on x
    for (int k = 0; k < 100; k++) {
        r.torque(push);
        Feedback f = r.sync();
        const std::array<int32_t, 3> enc = r.bus.plant().encoder_position_inc();
        for (int i = 0; i < 3; i++) {
            assert_int_equal(f.pos[(std::size_t)i], enc[(std::size_t)i]);
        }
    }
    const Feedback f1 = r.last;
    std::printf("x moved %d inc in 100 ms at %d inc/s\n", f1.pos[0] - f0.pos[0], f1.vel[0]);
    assert_true(f1.pos[0] - f0.pos[0] > 100);
    assert_true(f1.vel[0] > 0);
    assert_int_equal(r.bus.node(0).late_rpdo(), 0);
    assert_int_equal(r.bus.stats().plant_failures, 0);
}

// A deterministic servo on the TPDO values (PD toward a target 1 mm away, plus hold).
Torque servo(const Feedback &f, const std::array<int32_t, 3> &target, const Torque &hold)
{
    Torque c;
    for (std::size_t i = 0; i < 3; i++) {
        const double e = (double)(target[i] - f.pos[i]), v = (double)f.vel[i];
        c[i] = (int16_t)std::lround(hold[i] + 0.2 * e - 0.002 * v);
    }
    return c;
}

// og-sim's loop by construction on a copy of the plant: at period k latch, compute, then the
// previous command acts over the period. The bus must give the same encoder values exactly.
void test_lockstep_reproduces_og_sim_timing_exactly(void **s)
{
    (void)s;
    Rig r;
    r.bring_up();
    const Torque hold = hold_torque(r.bus.plant());
    Feedback f = r.sync();
    og::plant::Plant ref = r.bus.plant();
    Torque pending;
    for (int i = 0; i < 3; i++) {
        pending[(std::size_t)i] = r.bus.node(i).applied_torque_permille();
    }
    std::array<int32_t, 3> target = f.pos;
    target[0] += 960;
    target[2] -= 960;
    for (int k = 0; k < 400; k++) {
        const std::array<int32_t, 3> pos = ref.encoder_position_inc();
        const std::array<int32_t, 3> vel = ref.encoder_velocity_inc_s();
        for (std::size_t i = 0; i < 3; i++) {
            assert_int_equal(f.pos[i], pos[i]);
            assert_int_equal(f.vel[i], vel[i]);
        }
        const Torque cmd = servo(f, target, hold);
        ref.set_force_permille(pending);
        pending = cmd;
        assert_int_equal((int)ref.advance(1e-3), (int)og::plant::KinStatus::ok);
        r.torque(cmd);
        f = r.sync();
    }
    // Toward the target, short of it by the Coulomb friction over the P gain (0.1 mm).
    std::printf("servo after 0.4 s: x %d inc, z %d inc from the target\n", f.pos[0] - target[0],
                f.pos[2] - target[2]);
    assert_true(std::abs(f.pos[0] - target[0]) < 150);
    assert_true(std::abs(f.pos[2] - target[2]) < 150);
}

// A torque step sent after TPDO k shows first in TPDO k+2.
void test_torque_step_after_tpdo_k_shows_from_sync_k_plus_2(void **s)
{
    (void)s;
    std::vector<std::vector<int32_t>> runs;
    for (int step = 0; step < 2; step++) {
        Rig r;
        r.bring_up();
        const Torque hold = hold_torque(r.bus.plant());
        std::vector<int32_t> x;
        for (int k = 0; k < 10; k++) {
            Feedback f = r.sync(); // TPDO k
            x.push_back(f.pos[0]);
            Torque c = hold;
            if (step == 1 && k >= 5) {
                c[0] = (int16_t)(c[0] + 1000);
            }
            r.torque(c);
        }
        runs.push_back(x);
    }
    for (int k = 0; k <= 6; k++) {
        assert_int_equal(runs[0][(std::size_t)k], runs[1][(std::size_t)k]);
    }
    assert_true(runs[1][7] > runs[0][7]);
}

void test_late_rpdo_holds_the_torque_and_is_counted(void **s)
{
    (void)s;
    Rig r;
    r.bring_up();
    const Torque hold = hold_torque(r.bus.plant());
    Torque a = hold, b = hold;
    a[1] = (int16_t)(a[1] + 200);
    b[1] = (int16_t)(b[1] - 400);
    r.sync();
    r.torque(a);
    r.sync(); // a takes effect
    assert_int_equal(r.bus.node(1).applied_torque_permille(), a[1]);
    r.sync(); // no RPDO1 in the last period: a is held
    assert_int_equal(r.bus.node(1).applied_torque_permille(), a[1]);
    assert_int_equal(r.bus.plant().command_permille()[1], a[1]);
    for (int i = 0; i < 3; i++) {
        assert_int_equal(r.bus.node(i).late_rpdo(), 1);
    }
    r.sync(); // the physics of that period used a
    assert_int_equal(r.bus.plant().command_permille()[1], a[1]);
    assert_int_equal(r.bus.node(1).late_rpdo(), 2);
    r.torque(b);
    r.sync();
    assert_int_equal(r.bus.node(1).applied_torque_permille(), b[1]);
    assert_int_equal(r.bus.node(1).late_rpdo(), 2);
    // Still enabled: two missed periods are not a loss yet.
    assert_true(r.all_in(DsState::operation_enabled));
    // Three in a row are: EMCY 0x8250 and the quick stop.
    r.frames.clear();
    r.sync();
    r.sync();
    r.sync();
    assert_true(r.all_in(DsState::quick_stop_active));
    std::vector<og_co_frame> e = r.take(0x081);
    assert_int_equal(e.size(), 1);
    assert_int_equal(e[0].data[0] | (e[0].data[1] << 8), 0x8250);
}

void test_max_torque_0x6072_clamps_the_applied_torque(void **s)
{
    (void)s;
    Rig r;
    r.bring_up();
    Torque hold = hold_torque(r.bus.plant());
    assert_int_equal(r.write(1, 0x6072, 0, 500, 2), 0);
    Torque c = hold;
    c[0] = 2500;
    r.torque(c);
    r.sync();
    assert_int_equal(r.bus.node(0).applied_torque_permille(), 500);
    r.sync();
    assert_int_equal(r.bus.plant().command_permille()[0], 500);
    assert_true((r.bus.node(0).statusword() & kSwInternalLimit) != 0);
    c[0] = -2500;
    r.torque(c);
    r.sync();
    assert_int_equal(r.bus.node(0).applied_torque_permille(), -500);
    assert_int_equal(r.bus.node(0).od().get(0x6077, 0), -500);
}

// ---- loss of the controller
// -------------------------------------------------------------------------

struct StopFigures {
    double vx_m_s = 0, vz_m_s = 0; // at the last SYNC
    double t_quick_stop_us = -1;   // after the last SYNC
    double t_standstill_s = -1;    // after the reaction
    double x_after_m = 0;          // travel of x after the reaction
    double z_drop_m = 0;           // largest excursion of z from where it was at the last SYNC
};

// The master holds z and drives x at vx_m_s (and z at vz_m_s), then dies: no SYNC, no RPDO.
StopFigures kill_master(Rig &r, double vx_m_s, double vz_m_s)
{
    r.bring_up();
    const Torque hold = hold_torque(r.bus.plant());
    const double inc = r.bus.plant().params().encoder_inc_per_m;
    Feedback f = r.sync();
    for (int k = 0; k < 300; k++) {
        Torque c = hold;
        c[0] = (int16_t)std::lround(hold[0] + 0.002 * (vx_m_s * inc - f.vel[0]));
        c[2] = (int16_t)std::lround(hold[2] + 0.002 * (vz_m_s * inc - f.vel[2]));
        c[1] = (int16_t)std::lround(hold[1] - 0.002 * f.vel[1]);
        r.torque(c);
        f = r.sync();
    }
    const uint64_t t_last = r.now;
    const double x0 = r.bus.plant().q_m()[0], z0 = r.bus.plant().q_m()[2];
    StopFigures fig;
    fig.vx_m_s = r.bus.plant().qd_m_s()[0];
    fig.vz_m_s = r.bus.plant().qd_m_s()[2];
    double x_reaction = 0;
    for (uint64_t t = t_last + 100; t <= t_last + 2000000; t += 100) {
        r.tick_to(t);
        if (fig.t_quick_stop_us < 0 && r.all_in(DsState::quick_stop_active)) {
            fig.t_quick_stop_us = (double)(t - t_last);
            x_reaction = r.bus.plant().q_m()[0];
        }
        if (fig.t_quick_stop_us >= 0 && fig.t_standstill_s < 0 && r.bus.node(0).halted() &&
            r.bus.node(2).halted()) {
            fig.t_standstill_s = ((double)(t - t_last) - fig.t_quick_stop_us) * 1e-6;
        }
        fig.z_drop_m = std::fmax(fig.z_drop_m, std::fabs(r.bus.plant().q_m()[2] - z0));
    }
    fig.x_after_m = r.bus.plant().q_m()[0] - x_reaction;
    (void)x0;
    return fig;
}

void test_sync_loss_quick_stops_every_drive_within_3_periods_and_z_holds(void **s)
{
    (void)s;
    Rig r;
    const StopFigures fig = kill_master(r, 0.0, 0.0);
    std::printf("at rest: quick stop %.0f us after the last SYNC, z moved %.2f um in 2 s\n",
                fig.t_quick_stop_us, fig.z_drop_m * 1e6);
    assert_true(fig.t_quick_stop_us > 0 && fig.t_quick_stop_us <= 3.0 * kPeriodUs);
    assert_true(fig.z_drop_m < 1e-3);
    assert_true(r.all_in(DsState::quick_stop_active)); // option 6: stays, holding
    for (uint32_t n = 1; n <= 3; n++) {
        std::vector<og_co_frame> e = r.take(0x080 + n);
        assert_int_equal(e.size(), 1);
        assert_int_equal(e[0].data[0] | (e[0].data[1] << 8), 0x8100);
        assert_int_equal((r.status[n - 1] & 0x6F), 0x07); // TPDO2 told the master
    }
    assert_false(r.bus.lockstep());
    assert_true(r.bus.stats().free_steps >= 1999);
}

void test_sync_loss_while_moving_brakes_at_0x6085_and_holds(void **s)
{
    (void)s;
    Rig r;
    const StopFigures fig = kill_master(r, 0.2, -0.1);
    std::printf("x at %.3f m/s, z at %.3f m/s: quick stop %.0f us after the last SYNC, "
                "standstill %.1f ms later, x travelled %.2f mm, z excursion %.3f mm\n",
                fig.vx_m_s, fig.vz_m_s, fig.t_quick_stop_us, fig.t_standstill_s * 1e3,
                fig.x_after_m * 1e3, fig.z_drop_m * 1e3);
    assert_true(fig.vx_m_s > 0.15 && fig.vz_m_s < -0.07);
    assert_true(fig.t_quick_stop_us > 0 && fig.t_quick_stop_us <= 3.0 * kPeriodUs);
    // The ramp at 0x6085 = 10 m/s^2: v / a to standstill, v^2 / (2 a) of travel.
    const double a = 10.0, t_ramp = fig.vx_m_s / a, d_ramp = fig.vx_m_s * fig.vx_m_s / (2 * a);
    assert_true(fig.t_standstill_s > 0.9 * t_ramp && fig.t_standstill_s < t_ramp + 0.02);
    assert_true(fig.x_after_m > 0.8 * d_ramp && fig.x_after_m < 1.3 * d_ramp);
    // z: 3 periods at the last torque, its ramp (v^2 / 2a), then held.
    const double dz = std::fabs(fig.vz_m_s) * 3e-3 + fig.vz_m_s * fig.vz_m_s / (2 * a);
    assert_true(fig.z_drop_m < 1.3 * dz + 1e-4);
    assert_true(std::fabs(r.bus.plant().qd_m_s()[2]) < 1e-4);
    assert_true(std::fabs(r.bus.plant().qd_m_s()[0]) < 1e-4);
}

void test_sync_resumes_lockstep_after_free_running(void **s)
{
    (void)s;
    Rig r;
    r.bring_up();
    r.sync();
    r.tick_to(r.now + 10000);
    assert_false(r.bus.lockstep());
    const uint64_t free0 = r.bus.stats().free_steps;
    assert_true(free0 >= 9);
    Feedback f = r.sync();
    assert_true(r.bus.lockstep());
    assert_int_equal(f.got, 3);
    const uint64_t lock0 = r.bus.stats().lockstep_steps;
    r.sync();
    assert_int_equal(r.bus.stats().lockstep_steps, lock0 + 1);
}

void test_heartbeat_loss_runs_the_abort_connection_reaction(void **s)
{
    (void)s;
    for (uint16_t option : {3, 1}) {
        Rig r;
        r.bring_up(option);
        const Torque hold = hold_torque(r.bus.plant());
        // The master's heartbeat every 100 ms, then silence; SYNC and RPDO1 go on.
        uint64_t last_hb = 0;
        for (int k = 0; k < 1000; k++) {
            if (k < 300 && k % 100 == 0) {
                r.send(frame(0x77F, {0x05}));
                last_hb = r.now;
            }
            r.sync();
            r.torque(hold);
            if (r.bus.node(2).heartbeat_lost()) {
                break;
            }
        }
        assert_true(r.bus.node(2).heartbeat_lost());
        const double t_ms = (double)(r.now - last_hb) * 1e-3;
        std::printf("0x6007 = %u: heartbeat lost %.0f ms after the last one\n", option, t_ms);
        assert_true(t_ms >= 300 && t_ms <= 301);
        for (uint32_t n = 1; n <= 3; n++) {
            std::vector<og_co_frame> e = r.take(0x080 + n);
            assert_int_equal(e.size(), 1);
            assert_int_equal(e[0].data[0] | (e[0].data[1] << 8), 0x8130);
        }
        for (int k = 0; k < 100; k++) {
            r.sync();
        }
        if (option == 3) {
            assert_true(r.all_in(DsState::quick_stop_active));
        } else {
            assert_true(r.all_in(DsState::fault));
            assert_int_equal(r.bus.node(2).error_code(), 0x8130);
        }
        // z held either way: the stop loop, then (Fault) the brake.
        const double z0 = r.bus.plant().q_m()[2];
        for (int k = 0; k < 500; k++) {
            r.sync();
        }
        assert_true(std::fabs(r.bus.plant().q_m()[2] - z0) < 1e-4);
    }
}

// ---- the holding brake
// ------------------------------------------------------------------------------

void test_brake_holds_every_joint_when_not_enabled(void **s)
{
    (void)s;
    Rig r;
    const Eigen::Vector3d q0 = r.bus.plant().q_m();
    r.tick_to(2000000); // free-running, every drive in Switch on disabled
    assert_true(r.bus.plant().q_m() == q0);
    for (int i = 0; i < 3; i++) {
        assert_true((r.bus.node(i).statusword() & kSwBrake) != 0);
    }
    // x and y enabled and pushing, z left disabled: z stays put.
    r.configure();
    r.nmt(0x01);
    Torque hold = hold_torque(r.bus.plant());
    for (int k = 0; k < 50; k++) {
        r.sync();
        r.torque(hold);
        for (uint8_t n = 1; n <= 2; n++) {
            const uint16_t sw = r.status[n - 1];
            r.controlword(n, (sw & 0x4F) == 0x40 ? 0x06 : (sw & 0x6F) == 0x21 ? 0x07 : 0x0F);
        }
    }
    assert_int_equal((int)r.bus.node(0).state(), (int)DsState::operation_enabled);
    assert_int_equal((int)r.bus.node(2).state(), (int)DsState::switch_on_disabled);
    const double z0 = r.bus.plant().q_m()[2];
    Torque push = hold;
    push[0] = (int16_t)(push[0] + 100);
    push[1] = (int16_t)(push[1] - 100);
    for (int k = 0; k < 200; k++) {
        r.torque(push);
        r.sync();
    }
    std::printf("x, y pushed 200 ms: x %+.2f mm, y %+.2f mm, z %+.6f mm (braked)\n",
                (r.bus.plant().q_m()[0] - q0[0]) * 1e3, (r.bus.plant().q_m()[1] - q0[1]) * 1e3,
                (r.bus.plant().q_m()[2] - z0) * 1e3);
    assert_true(r.bus.plant().q_m()[0] - q0[0] > 1e-3);
    assert_true(r.bus.plant().q_m()[2] == z0);
    assert_true(r.bus.plant().qd_m_s()[2] == 0.0);
}

// No heap allocation per frame: a lockstep cycle (SYNC, TPDOs, RPDOs, ticks) and free-running
// quick-stop periods.
void test_hot_path_allocates_nothing(void **s)
{
    (void)s;
    Rig r;
    r.bring_up();
    const Torque hold = hold_torque(r.bus.plant());
    DriveBus &bus = r.bus;
    TxBuf out;
    og_co_frame rpdo[3];
    for (uint32_t n = 1; n <= 3; n++) {
        const uint16_t v = (uint16_t)hold[n - 1];
        rpdo[n - 1] = frame(0x200 + n, {(uint8_t)v, (uint8_t)(v >> 8)});
    }
    const og_co_frame sync = frame(0x080, {});
    const og_co_frame heartbeat = frame(0x77F, {0x05});
    uint64_t now = r.now;
    g_allocs = 0;
    g_count_allocs = true;
    for (int k = 0; k < 200; k++) {
        now += kPeriodUs;
        bus.tick(now, out);
        bus.rx(sync, now, out);
        for (const og_co_frame &f : rpdo) {
            bus.rx(f, now + 300, out);
        }
        if (k % 100 == 0) {
            bus.rx(heartbeat, now + 400, out);
        }
        out.clear();
    }
    for (int k = 0; k < 200; k++) { // no SYNC: quick stop, free running
        now += kPeriodUs;
        bus.tick(now, out);
        out.clear();
    }
    g_count_allocs = false;
    assert_true(r.all_in(DsState::quick_stop_active));
    assert_int_equal(g_allocs, 0);
}

// ---- store
// --------------------------------------------------------------------------------------------

void test_file_storage_persists_across_restarts(void **s)
{
    (void)s;
    char path[] = "/tmp/og-plant-store-XXXXXX";
    const int fd = mkstemp(path);
    assert_true(fd >= 0);
    close(fd);
    std::remove(path);
    {
        FileStorage store(path);
        DriveBus bus(og::plant::PlantParams{}, &store);
        TxBuf out;
        bus.start(0, out);
        out.clear();
        const og_co_frame w[] = {
            frame(0x603, {0x23, 0x7C, 0x60, 0x00, 0x10, 0x27, 0x00, 0x00}), // home offset 10000
            frame(0x603, {0x23, 0x10, 0x10, 0x01, 0x73, 0x61, 0x76, 0x65}), // save
        };
        for (const og_co_frame &f : w) {
            bus.rx(f, 0, out);
            assert_int_equal(out.frame[out.n - 1].data[0], 0x60);
        }
    }
    {
        FileStorage store(path);
        DriveBus bus(og::plant::PlantParams{}, &store);
        TxBuf out;
        bus.start(0, out);
        assert_int_equal(bus.node(2).od().get(0x607C, 0), 10000);
        assert_int_equal(bus.node(0).od().get(0x607C, 0), 0);
        assert_int_equal(bus.node(2).od().get(0x6064, 0),
                         bus.plant().encoder_position_inc()[2] + 10000);
    }
    {
        std::ofstream bad(path);
        bad << "3 607C 00 10000\n3 6041 00 1\n";
    }
    bool threw = false;
    try {
        FileStorage store(path);
    } catch (const StoreError &e) {
        threw = std::string(e.what()).find(std::string(path) + ":2:") == 0;
        std::printf("%s\n", e.what());
    }
    assert_true(threw);
    std::remove(path);
}

// ---- the firmware's master
// --------------------------------------------------------------------------

// The controller's own CANopen master (firmware/canopen.c, cia402.c) against the bus, in one
// process: reset communication, boot-ups, configuration scripts, NMT start, CiA 402 enable.
void test_firmware_master_configures_and_enables_the_drives(void **s)
{
    (void)s;
    MemoryStorage store;
    DriveBus bus(og::plant::PlantParams{}, &store);
    TxBuf out;
    og_co_cfg cfg;
    og_co_cfg_defaults(&cfg);
    assert_int_equal(og_co_cfg_validate(&cfg), OG_OK);
    static og_co_master m;
    static og_co_tx tx;
    uint64_t now = 0;
    bus.start(now, out);
    out.clear();
    og_co_master_init(&cfg, &m, (uint32_t)now);
    tx.n = 0;
    // Deliver master -> bus and bus -> master until both are quiet.
    auto exchange = [&]() {
        for (int round = 0; round < 50 && (tx.n > 0 || out.n > 0); round++) {
            og_co_tx sent = tx;
            og_co_tx_clear(&tx);
            for (uint8_t i = 0; i < sent.n; i++) {
                bus.rx(sent.frame[i], now, out);
            }
            TxBuf back = out;
            out.clear();
            for (std::size_t i = 0; i < back.n; i++) {
                int rc = og_co_rx(&cfg, &m, &back.frame[i], (uint32_t)now, &tx);
                assert_int_equal(rc, OG_OK);
            }
        }
    };
    assert_int_equal(og_co_nmt(&cfg, &m, OG_CO_NMT_RESET_COMM, 0, &tx), OG_OK);
    exchange();
    for (int i = 0; i < 3; i++) {
        assert_true(m.node[i].hb.bootup_seen);
        assert_int_equal(og_co_configure(&cfg, &m, i, (uint32_t)now, &tx), OG_OK);
    }
    for (int k = 0; k < 2000; k++) {
        exchange();
        bool done = true;
        for (int i = 0; i < 3; i++) {
            done = done && m.node[i].script.status == OG_CO_SCRIPT_DONE;
        }
        if (done) {
            break;
        }
        now += 100;
        bus.tick(now, out);
        assert_int_equal(og_co_tick(&cfg, &m, (uint32_t)now, &tx), OG_OK);
    }
    for (int i = 0; i < 3; i++) {
        char rep[160];
        og_co_script_report(&m.node[i].script, rep, sizeof rep);
        if (m.node[i].script.status != OG_CO_SCRIPT_DONE) {
            std::printf("node %d: %s\n", i + 1, rep);
        }
        assert_int_equal(m.node[i].script.status, OG_CO_SCRIPT_DONE);
    }
    assert_int_equal(og_co_nmt(&cfg, &m, OG_CO_NMT_START, 0, &tx), OG_OK);
    exchange();
    og_cia402_cfg c4cfg;
    og_cia402_cfg_defaults(&c4cfg);
    og_cia402 c4[3];
    for (auto &c : c4) {
        og_cia402_init(&c, (uint32_t)now);
    }
    const Torque hold = hold_torque(bus.plant());
    int cycles = 0;
    bool ready = false;
    for (; cycles < 1000 && !ready; cycles++) {
        now += cfg.sync_period_us;
        bus.tick(now, out);
        assert_int_equal(og_co_tick(&cfg, &m, (uint32_t)now, &tx), OG_OK);
        exchange();
        int16_t torque[3];
        uint16_t cw[3];
        ready = true;
        for (int i = 0; i < 3; i++) {
            og_cia402_out o;
            cw[i] = og_cia402_step(&c4cfg, &c4[i], m.node[i].statusword, m.node[i].mode_display,
                                   OG_CIA402_REQ_ENABLE, (uint32_t)now, &o);
            ready = ready && o.ready;
            torque[i] = hold[(std::size_t)i];
        }
        assert_int_equal(og_co_send_rpdos(&cfg, &m, (uint32_t)now, torque, cw, &tx), OG_OK);
        exchange();
    }
    std::printf("firmware master: enabled after %d cycles\n", cycles);
    assert_true(ready);
    assert_true(cycles < 200);
    for (int i = 0; i < 3; i++) {
        assert_false(og_co_node_faulted(&m, i));
        assert_int_equal(m.node[i].position_inc,
                         bus.plant().encoder_position_inc()[(std::size_t)i]);
        assert_int_equal((int)bus.node(i).state(), (int)DsState::operation_enabled);
    }
}

} // namespace

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(
            test_three_nodes_boot_configure_and_reach_operation_enabled_in_under_a_second),
        cmocka_unit_test(test_tpdo1_positions_follow_the_plant_under_torque),
        cmocka_unit_test(test_lockstep_reproduces_og_sim_timing_exactly),
        cmocka_unit_test(test_torque_step_after_tpdo_k_shows_from_sync_k_plus_2),
        cmocka_unit_test(test_late_rpdo_holds_the_torque_and_is_counted),
        cmocka_unit_test(test_max_torque_0x6072_clamps_the_applied_torque),
        cmocka_unit_test(test_sync_loss_quick_stops_every_drive_within_3_periods_and_z_holds),
        cmocka_unit_test(test_sync_loss_while_moving_brakes_at_0x6085_and_holds),
        cmocka_unit_test(test_sync_resumes_lockstep_after_free_running),
        cmocka_unit_test(test_heartbeat_loss_runs_the_abort_connection_reaction),
        cmocka_unit_test(test_brake_holds_every_joint_when_not_enabled),
        cmocka_unit_test(test_hot_path_allocates_nothing),
        cmocka_unit_test(test_file_storage_persists_across_restarts),
        cmocka_unit_test(test_firmware_master_configures_and_enables_the_drives),
    };
    return cmocka_run_group_tests(tests, nullptr, nullptr);
}
