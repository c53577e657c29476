// test_indicator_node.cpp - og-plant's dial indicator node (sim_plant/indicator_node.cpp): NMT and
// identity, placement and preset by SDO with their aborts, the measurement model against
// independent computations (first-order motion of the leg midpoint, finite differences of the
// reading against the chain rule through the plant's Jacobian, DESIGN §7's linear model with
// encoder offsets), quantisation, noise statistics, the travel limit, the [indicator] section of
// the plant file, the node on og-plant's bus, and the shipped EDS.
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <cstring>
#include <fstream>
#include <functional>
#include <sstream>
#include <string>
#include <unistd.h>
#include <vector>

#include <Eigen/Core>

#include "sim_plant/drive_bus.hpp"
#include "sim_plant/indicator_node.hpp"
#include "sim_plant/plant.hpp"
#include "sim_plant/plant_config.hpp"

// cmocka's macros (fail, ...) clash with the C++ headers: include it last.
extern "C" {
#include "og_test.h"
}

namespace {

using namespace og::drivesim;
using og::plant::IndicatorParams;
using og::plant::PlantParams;

constexpr uint32_t kOk = 0;
constexpr double kL = 0.775; // nominal leg length (DESIGN §3)

og_co_frame frame(uint32_t id, std::vector<uint8_t> data)
{
    og_co_frame f{};
    f.id = id;
    f.len = (uint8_t)data.size();
    for (std::size_t i = 0; i < data.size(); i++) {
        f.data[i] = data[i];
    }
    return f;
}

uint32_t le32(const uint8_t *d)
{
    return (uint32_t)d[0] | ((uint32_t)d[1] << 8) | ((uint32_t)d[2] << 16) | ((uint32_t)d[3] << 24);
}

// A scripted SDO client and NMT master of node id over whatever carries the frames (the node
// alone, or og-plant's bus): deliver(frame) returns every frame sent in answer.
struct Client {
    uint8_t id;
    std::function<std::vector<og_co_frame>(const og_co_frame &)> deliver;

    og_co_frame sdo(std::vector<uint8_t> req)
    {
        req.resize(8, 0);
        std::vector<og_co_frame> got;
        for (const og_co_frame &f : deliver(frame(0x600u + id, req))) {
            if (f.id == 0x580u + id) {
                got.push_back(f);
            }
        }
        assert_int_equal(got.size(), 1);
        assert_int_equal(got[0].len, 8);
        return got[0];
    }

    // Expedited download of size bytes: 0 or the abort code.
    uint32_t write(uint16_t index, uint8_t sub, uint32_t value, int size)
    {
        const uint8_t cmd = (uint8_t)(0x23 | ((4 - size) << 2));
        og_co_frame r =
            sdo({cmd, (uint8_t)index, (uint8_t)(index >> 8), sub, (uint8_t)value,
                 (uint8_t)(value >> 8), (uint8_t)(value >> 16), (uint8_t)(value >> 24)});
        if (r.data[0] == 0x80) {
            return le32(r.data + 4);
        }
        assert_int_equal(r.data[0], 0x60);
        return kOk;
    }

    // Upload, expedited or segmented: 0 (bytes set) or the abort code.
    uint32_t read(uint16_t index, uint8_t sub, std::vector<uint8_t> &bytes)
    {
        bytes.clear();
        og_co_frame r = sdo({0x40, (uint8_t)index, (uint8_t)(index >> 8), sub});
        if (r.data[0] == 0x80) {
            return le32(r.data + 4);
        }
        if ((r.data[0] & 0x02) != 0) {
            const int n = 4 - ((r.data[0] >> 2) & 3);
            bytes.assign(r.data + 4, r.data + 4 + n);
            return kOk;
        }
        assert_int_equal(r.data[0], 0x41);
        const uint32_t size = le32(r.data + 4);
        bool toggle = false;
        for (;;) {
            og_co_frame s = sdo({(uint8_t)(0x60 | (toggle ? 0x10 : 0))});
            if (s.data[0] == 0x80) {
                return le32(s.data + 4);
            }
            const int n = 7 - ((s.data[0] >> 1) & 7);
            bytes.insert(bytes.end(), s.data + 1, s.data + 1 + n);
            toggle = !toggle;
            if ((s.data[0] & 1) != 0) {
                break;
            }
        }
        assert_int_equal(bytes.size(), size);
        return kOk;
    }

    // A signed or unsigned value read expectedly without abort.
    int64_t value(uint16_t index, uint8_t sub, bool is_signed = false)
    {
        std::vector<uint8_t> b;
        assert_int_equal(read(index, sub, b), kOk);
        uint64_t u = 0;
        for (std::size_t i = 0; i < b.size(); i++) {
            u |= (uint64_t)b[i] << (8 * i);
        }
        if (is_signed && !b.empty()) {
            const unsigned shift = (unsigned)(64 - 8 * b.size());
            return (int64_t)(u << shift) >> shift;
        }
        return (int64_t)u;
    }

    // 0x6004 in um, or the abort code in *abort_code (then 0 is returned).
    int32_t position_um(uint32_t *abort_code = nullptr)
    {
        std::vector<uint8_t> b;
        const uint32_t a = read(0x6004, 0, b);
        if (abort_code != nullptr) {
            *abort_code = a;
        } else {
            assert_int_equal(a, kOk);
        }
        if (a != kOk) {
            return 0;
        }
        assert_int_equal(b.size(), 4);
        return (int32_t)le32(b.data());
    }

    uint32_t place(uint8_t code)
    {
        return write(0x2100, 1, code, 1);
    }

    uint32_t preset(int32_t um)
    {
        return write(0x6003, 0, (uint32_t)um, 4);
    }
};

// The indicator alone in front of a plant (not on a bus): the test moves the plant and hands the
// legs over, as og-plant's bus does after every physics step.
struct Rig {
    og::plant::Plant plant;
    IndicatorNode node;
    TxBuf out;
    uint64_t now = 0;
    std::vector<og_co_frame> boot;
    Client c;

    explicit Rig(const PlantParams &p = PlantParams{})
        : plant(p), node(p.indicator), c{(uint8_t)p.indicator.node_id, nullptr}
    {
        c.deliver = [this](const og_co_frame &f) {
            node.rx(f, now, out);
            std::vector<og_co_frame> v(out.frame.begin(), out.frame.begin() + (long)out.n);
            out.clear();
            return v;
        };
        node.power_on(now, out);
        boot.assign(out.frame.begin(), out.frame.begin() + (long)out.n);
        out.clear();
        node.set_legs(leg_joints(plant));
    }

    void joints(const Eigen::Vector3d &q)
    {
        plant.reset_joints(q);
        node.set_legs(leg_joints(plant));
    }

    // value (m) now, which must exist
    double value()
    {
        double v = 0;
        assert_true(node.value_m(&v));
        return v;
    }
};

uint8_t code(int axis, int lateral)
{
    return (uint8_t)(0x10 * axis + lateral);
}

// DESIGN §3: q_i = p_i + sqrt(L^2 - p_j^2 - p_k^2) on the nominal machine.
Eigen::Vector3d nominal_ik(const Eigen::Vector3d &p)
{
    Eigen::Vector3d q;
    for (int i = 0; i < 3; i++) {
        const int j = (i + 1) % 3, k = (i + 2) % 3;
        q(i) = p(i) + std::sqrt(kL * kL - p(j) * p(j) - p(k) * p(k));
    }
    return q;
}

const Eigen::Vector3d kIso = Eigen::Vector3d(kL, kL, kL);

// ---- NMT, identity, heartbeat ---------------------------------------------------------------

void test_boot_up_identity_and_nmt_states(void **state)
{
    (void)state;
    Rig r;
    assert_int_equal(r.boot.size(), 1);
    assert_int_equal(r.boot[0].id, 0x720);
    assert_int_equal(r.boot[0].len, 1);
    assert_int_equal(r.boot[0].data[0], 0);
    assert_int_equal(r.node.nmt(), NmtState::pre_operational);
    assert_int_equal(r.c.value(0x1000, 0), 0x00060196); // CiA 406, incremental linear encoder
    assert_int_equal(r.c.value(0x1018, 2), 0x4F470406);
    assert_int_equal(r.c.value(0x1018, 4), 0x20);
    assert_int_equal(r.c.value(0x6005, 1), 10000);      // 10 um step, in nm
    assert_int_equal(r.c.value(0x6002, 0), 20000);      // +-10 mm of travel, in um
    std::vector<uint8_t> name;
    assert_int_equal(r.c.read(0x1008, 0, name), kOk); // segmented: the shared SDO server
    assert_true(std::string(name.begin(), name.end()) == "og-plant dial indicator");
    std::vector<uint8_t> none;
    assert_int_equal(r.c.read(0x6071, 0, none), kAbortNoObject);
    assert_int_equal(r.c.read(0x2100, 7, none), kAbortNoSub);
    assert_int_equal(r.c.write(0x6004, 0, 0, 4), kAbortReadOnly);

    // Stopped: SDO silent; NMT addressed to another node ignored; start by broadcast.
    r.c.deliver(frame(0x000, {0x02, 0x20}));
    assert_int_equal(r.node.nmt(), NmtState::stopped);
    assert_int_equal(r.c.deliver(frame(0x620, {0x40, 0x00, 0x10, 0, 0, 0, 0, 0})).size(), 0);
    r.c.deliver(frame(0x000, {0x01, 0x05}));
    assert_int_equal(r.node.nmt(), NmtState::stopped);
    r.c.deliver(frame(0x000, {0x01, 0x00}));
    assert_int_equal(r.node.nmt(), NmtState::operational);
    // Reset communication: boot-up, pre-operational.
    std::vector<og_co_frame> b = r.c.deliver(frame(0x000, {0x82, 0x20}));
    assert_int_equal(b.size(), 1);
    assert_int_equal(b[0].id, 0x720);
    assert_int_equal(r.node.nmt(), NmtState::pre_operational);

    // Heartbeat producer: every 100 ms from the write.
    assert_int_equal(r.c.write(0x1017, 0, 100, 2), kOk);
    int beats = 0;
    for (uint64_t t = 0; t <= 1000000; t += 1000) {
        r.now = t;
        r.node.tick(t, r.out);
        for (std::size_t k = 0; k < r.out.n; k++) {
            assert_int_equal(r.out.frame[k].id, 0x720);
            assert_int_equal(r.out.frame[k].data[0], 0x7F);
            beats++;
        }
        r.out.clear();
    }
    assert_int_equal(beats, 10);
}

// ---- placement and preset -------------------------------------------------------------------

void test_unmounted_indicator_has_no_reading_and_refuses_a_preset(void **state)
{
    (void)state;
    Rig r;
    uint32_t abort_code = 0;
    r.c.position_um(&abort_code);
    assert_int_equal(abort_code, kAbortNoData);
    assert_int_equal(r.c.value(0x6503, 0), kAlarmPosition | kAlarmNotMounted);
    assert_int_equal(r.c.value(0x1001, 0), 0x21);
    assert_int_equal(r.c.preset(0), kAbortState);
    assert_int_equal(r.c.value(0x2100, 1), kPlacementNone);
}

void test_placement_is_validated_axis_equal_lateral_and_out_of_range_rejected(void **state)
{
    (void)state;
    Rig r;
    for (uint8_t bad : {0x00, 0x11, 0x22, 0x03, 0x30, 0x13, 0x0F, 0xF0, 0xFE}) {
        assert_int_equal(r.c.place(bad), kAbortValue);
        assert_false(r.node.mounted());
        assert_int_equal(r.c.value(0x2100, 1), kPlacementNone);
    }
    assert_int_equal(r.c.write(0x2100, 2, 0, 1), kAbortReadOnly);
    for (int i = 0; i < 3; i++) {
        for (int j = 0; j < 3; j++) {
            if (i == j) {
                continue;
            }
            assert_int_equal(r.c.place(code(i, j)), kOk);
            assert_int_equal(r.c.value(0x2100, 1), code(i, j));
            assert_int_equal(r.c.value(0x2100, 2), i);
            assert_int_equal(r.c.value(0x2100, 3), j);
            assert_int_equal(r.c.value(0x6503, 0), 0);
            assert_int_equal(r.c.value(0x1001, 0), 0);
            assert_int_equal(r.c.position_um(), 0); // mounting presets to 0x6003 (0)
        }
    }
    assert_int_equal(r.c.place(kPlacementNone), kOk);
    assert_false(r.node.mounted());
    assert_int_equal(r.c.value(0x2100, 2), kPlacementNone);

    // Before the node knows where the legs are, nothing can be mounted.
    IndicatorNode fresh{IndicatorParams{}};
    assert_int_equal(fresh.place(code(0, 1)), kAbortState);
}

void test_preset_sets_the_current_reading_and_mounting_uses_the_stored_preset(void **state)
{
    (void)state;
    PlantParams p;
    p.indicator.resolution_m = 1e-6;
    Rig r(p);
    assert_int_equal(r.c.place(code(0, 1)), kOk);
    r.joints(kIso + Eigen::Vector3d(0, 0.002, 0)); // the leg moves about +1 mm along y
    const int32_t moved = r.c.position_um();
    assert_true(moved > 900 && moved < 1100);
    assert_int_equal(r.c.preset(0), kOk); // zero here
    assert_int_equal(r.c.position_um(), 0);
    assert_int_equal(r.c.preset(-1234), kOk);
    assert_int_equal(r.c.position_um(), -1234);
    assert_int_equal(r.c.value(0x6003, 0, true), -1234);
    // 0x6509 offset = value - raw (um): raw here is the leg's y at the plane, about +1 mm.
    double raw = 0;
    assert_true(r.node.raw_m(&raw));
    assert_near((double)r.c.value(0x6509, 0, true), -1234.0 - raw * 1e6, 0.5);
    // Back at the mounting pose: the reading moved by the leg's displacement.
    r.joints(kIso);
    assert_int_equal(r.c.position_um(), -1234 - moved);
    // A new mounting takes the stored preset as its reading.
    assert_int_equal(r.c.place(code(2, 0)), kOk);
    assert_int_equal(r.c.position_um(), -1234);
    // With the 10 um resolution, a preset between steps reads as the nearest step.
    Rig coarse;
    assert_int_equal(coarse.c.place(code(1, 2)), kOk);
    assert_int_equal(coarse.c.preset(1234), kOk);
    assert_int_equal(coarse.c.position_um(), 1230);
    assert_int_equal(coarse.c.preset(1236), kOk);
    assert_int_equal(coarse.c.position_um(), 1240);
}

// ---- the measurement model ------------------------------------------------------------------

// Nominal machine at the isotropic pose (J = I): moving the lateral joint j by d moves the
// platform by d e_j, so leg i's midpoint (where the indicator probes) moves d/2 along e_j; moving
// joint i or the third joint moves the platform along e_i or e_k, which leaves the e_j coordinate
// of leg i unchanged to first order. Checked by central differences (h = 1 um: the truncation is
// O(h^2 / L) ~ 1e-12) within 1e-7, and for d = 1 mm against d/2 within 1.5 um (the second-order
// term is d^2 / (2 L) = 0.65 um at most).
void test_reading_moves_half_the_lateral_joint_at_the_isotropic_pose(void **state)
{
    (void)state;
    Rig r;
    for (int i = 0; i < 3; i++) {
        for (int j = 0; j < 3; j++) {
            if (i == j) {
                continue;
            }
            r.joints(kIso);
            assert_int_equal(r.node.place(code(i, j)), kOk);
            assert_near(r.value(), 0.0, 1e-15);
            for (int k = 0; k < 3; k++) {
                const double h = 1e-6;
                Eigen::Vector3d dq = Eigen::Vector3d::Zero();
                dq(k) = h;
                r.joints(kIso + dq);
                const double plus = r.value();
                r.joints(kIso - dq);
                const double minus = r.value();
                const double expected = k == j ? 0.5 : 0.0;
                assert_near((plus - minus) / (2 * h), expected, 1e-7);
            }
            Eigen::Vector3d big = Eigen::Vector3d::Zero();
            big(j) = 1e-3;
            r.joints(kIso + big);
            assert_near(r.value(), 0.5e-3, 1.5e-6);
        }
    }
}

// At poses away from the isotropic one, on a machine with every kind of geometric error, the
// derivative of the reading with respect to each joint (central differences, h = 0.1 um) equals
// the chain rule through the plant's own Jacobian J = dp/dq and the carriage motion dA_i/dq_i =
// d_i: raw = A_j + s (B_j - A_j), s = (M_i - A_i) / (B_i - A_i). Tolerance 1e-6 (the difference
// quotient's truncation and rounding are below 1e-8).
void test_reading_derivative_matches_the_chain_rule_through_the_jacobian(void **state)
{
    (void)state;
    PlantParams p;
    p.encoder_offset_m = Eigen::Vector3d(2e-3, -1e-3, 0.5e-3);
    p.leg_length_error_m = Eigen::Vector3d(0.3e-3, -0.2e-3, 0.1e-3);
    p.axis_origin_error_m.col(1) = Eigen::Vector3d(0.2e-3, 0, -0.1e-3);
    p.axis_direction_error_rad.col(2) << 1e-3, -2e-3;
    Rig r(p);
    const Eigen::Vector3d poses[] = {{0.05, -0.1, 0.12}, {-0.2, 0.1, -0.05}, {0.15, 0.0, -0.27}};
    for (const Eigen::Vector3d &pose : poses) {
        const og::plant::IkResult ik = r.plant.model().ik(pose);
        assert_int_equal(ik.status, og::plant::KinStatus::ok);
        for (int i = 0; i < 3; i++) {
            for (int j = 0; j < 3; j++) {
                if (i == j) {
                    continue;
                }
                r.joints(ik.q_m);
                assert_int_equal(r.node.place(code(i, j)), kOk);
                const Eigen::Vector3d a = r.plant.model().carriage_m(i, ik.q_m(i));
                const Eigen::Vector3d b = r.plant.p_m();
                const Eigen::Matrix3d jac = r.plant.jacobian();
                const double m_i = 0.5 * (a(i) + b(i));
                const double den = b(i) - a(i);
                const double s = (m_i - a(i)) / den;
                for (int k = 0; k < 3; k++) {
                    const Eigen::Vector3d da =
                        k == i ? r.plant.model().direction(i) : Eigen::Vector3d::Zero();
                    const Eigen::Vector3d db = jac.col(k);
                    const double ds = (-da(i) * den - (m_i - a(i)) * (db(i) - da(i))) / (den * den);
                    const double expected = da(j) + ds * (b(j) - a(j)) + s * (db(j) - da(j));
                    const double h = 1e-7;
                    Eigen::Vector3d dq = Eigen::Vector3d::Zero();
                    dq(k) = h;
                    r.joints(ik.q_m + dq);
                    const double plus = r.value();
                    r.joints(ik.q_m - dq);
                    const double minus = r.value();
                    assert_near((plus - minus) / (2 * h), expected, 1e-6);
                }
            }
        }
    }
}

// DESIGN §7 through og-plant's bus: the plant has encoder offsets Δρ (true joint - the joint the
// controller believes); an ideal controller commanding the nominal pose P holds the joints it
// believes (0x6064) at the nominal inverse model of P, so the true joints are that + Δρ. Mounted
// and zeroed at the isotropic pose, the indicator then reads at the max pose (+0.150 m along i)
// c1 Δρ_i + b1 Δρ_j and at the min pose (-0.270 m) c2 Δρ_i + b2 Δρ_j, with b1 = sin α1,
// c1 = (1/2 + sin α1) tan α1, b2 = -sin α2, c2 = -(1/2 - sin α2) tan α2, sin α1 = 0.150 / L,
// sin α2 = 0.270 / L: DESIGN's coefficients and signs hold in our frame (reading positive along
// +e_j). The remainder is second order: within 0.8 |Δρ|max^2 / L = 1.03 um for these offsets
// (|Δρ|max = 1 mm; measured 0.36 um, 0.28 |Δρ|max^2 / L), and it falls by 4 (within 10 %) when
// Δρ is halved. The reading over SDO (10 um steps) is the nearest step of the model's value.
void test_readings_follow_design_s7_linear_model_with_encoder_offsets(void **state)
{
    (void)state;
    const double s1 = 0.150 / kL, s2 = 0.270 / kL;
    const double t1 = s1 / std::sqrt(1 - s1 * s1), t2 = s2 / std::sqrt(1 - s2 * s2);
    const double b1 = s1, c1 = (0.5 + s1) * t1, b2 = -s2, c2 = -(0.5 - s2) * t2;
    const Eigen::Vector3d offsets(1.0e-3, -0.6e-3, 0.4e-3);
    double worst[2] = {0, 0};
    for (int pass = 0; pass < 2; pass++) {
        const Eigen::Vector3d dr = pass == 0 ? offsets : Eigen::Vector3d(offsets / 2);
        PlantParams p;
        p.encoder_offset_m = dr;
        MemoryStorage store;
        DriveBus bus(p, &store);
        TxBuf out;
        bus.start(0, out);
        out.clear();
        Client c{0x20, [&](const og_co_frame &f) {
                     bus.rx(f, 0, out);
                     std::vector<og_co_frame> v(out.frame.begin(),
                                                out.frame.begin() + (long)out.n);
                     out.clear();
                     return v;
                 }};
        // The controller's view: command the nominal pose, the believed joints reach it.
        auto command = [&](const Eigen::Vector3d &pose) {
            const Eigen::Vector3d q_cmd = nominal_ik(pose);
            bus.plant_mut().reset_joints(q_cmd + dr);
            bus.sync_feedback();
            for (int a = 0; a < 3; a++) {
                assert_near((double)bus.node(a).od().get(0x6064, 0), q_cmd(a) * 960000.0, 0.5);
            }
        };
        for (int i = 0; i < 3; i++) {
            for (int j = 0; j < 3; j++) {
                if (i == j) {
                    continue;
                }
                command(Eigen::Vector3d::Zero());
                assert_int_equal(c.place(code(i, j)), kOk);
                assert_int_equal(c.preset(0), kOk);
                assert_int_equal(c.position_um(), 0);
                for (int pose = 0; pose < 2; pose++) {
                    Eigen::Vector3d target = Eigen::Vector3d::Zero();
                    target(i) = pose == 0 ? 0.150 : -0.270;
                    command(target);
                    const double linear =
                        pose == 0 ? c1 * dr(i) + b1 * dr(j) : c2 * dr(i) + b2 * dr(j);
                    double value = 0;
                    assert_true(bus.indicator()->value_m(&value));
                    const double err = std::fabs(value - linear);
                    worst[pass] = std::fmax(worst[pass], err);
                    assert_near(value, linear, 0.8 * dr.cwiseAbs().maxCoeff() *
                                                   dr.cwiseAbs().maxCoeff() / kL);
                    const int32_t um = c.position_um();
                    assert_int_equal(um % 10, 0);
                    assert_near(um * 1e-6, value, 5e-6 + 1e-12);
                }
            }
        }
    }
    std::printf("DESIGN §7 linear model: largest second-order remainder %.3f um (|Δρ| <= 1 mm), "
                "%.3f um (halved), ratio %.2f\n",
                worst[0] * 1e6, worst[1] * 1e6, worst[0] / worst[1]);
    assert_near(worst[0] / worst[1], 4.0, 0.4);
}

// ---- quantisation, noise, travel ------------------------------------------------------------

// Without noise the reading is the model's value rounded to the nearest 10 um step (half away
// from zero); with noise sigma and a 1 um step, readings minus the value have mean 0 within
// 4 sigma / sqrt(n) and standard deviation sqrt(sigma^2 + step^2 / 12) within 5 % (n = 4000:
// the sample deviation's own relative error is 1.1 %). The same seed gives the same readings.
void test_quantisation_to_the_resolution_and_noise_statistics(void **state)
{
    (void)state;
    {
        Rig r;
        assert_int_equal(r.c.place(code(1, 2)), kOk);
        for (int k = 0; k <= 200; k++) {
            const double d = -2e-3 + 2e-5 * k + 3.3e-7; // off the step grid
            r.joints(kIso + Eigen::Vector3d(0, 0, d));
            const double v = r.value();
            const int32_t um = r.c.position_um();
            assert_int_equal(um, (int32_t)(std::round(v / 10e-6) * 10));
            assert_true(std::fabs(um * 1e-6 - v) <= 5e-6 + 1e-12);
        }
        assert_int_equal(r.node.readings(), 201);
    }
    PlantParams p;
    p.indicator.noise_m = 3e-6;
    p.indicator.resolution_m = 1e-6;
    p.indicator.seed = 42;
    auto sample = [&](uint64_t seed, std::vector<int32_t> &got, double *value) {
        p.indicator.seed = seed;
        Rig r(p);
        assert_int_equal(r.c.place(code(2, 0)), kOk);
        r.joints(kIso + Eigen::Vector3d(0.37e-3, 0, 0));
        *value = r.value();
        got.clear();
        for (int k = 0; k < 4000; k++) {
            got.push_back(r.c.position_um());
        }
    };
    std::vector<int32_t> a, b, other;
    double value = 0;
    sample(42, a, &value);
    sample(42, b, &value);
    sample(43, other, &value);
    assert_true(a == b);
    assert_false(a == other);
    double sum = 0, sum2 = 0;
    for (int32_t um : a) {
        const double e = um - value * 1e6;
        sum += e;
        sum2 += e * e;
    }
    const double n = (double)a.size(), mean = sum / n;
    const double sd = std::sqrt(sum2 / n - mean * mean);
    const double expected_sd = std::sqrt(3.0 * 3.0 + 1.0 / 12.0);
    std::printf("noise 3 um, step 1 um: mean %.3f um, sd %.3f um (expected %.3f)\n", mean, sd,
                expected_sd);
    assert_near(mean, 0.0, 4 * expected_sd / std::sqrt(n));
    assert_near(sd, expected_sd, 0.05 * expected_sd);
}

// Beyond the plunger's travel (1 mm here) each side of where it was mounted there is no
// reading: 0x6004 aborts 0x08000024, 0x6503 = position error + out of travel, 0x1001 = 0x21, a
// preset is refused (0x08000022); back inside, the reading returns with the same zero.
void test_out_of_travel_reports_no_data_and_an_alarm(void **state)
{
    (void)state;
    PlantParams p;
    p.indicator.travel_m = 1e-3;
    Rig r(p);
    assert_int_equal(r.c.place(code(0, 1)), kOk);
    r.joints(kIso + Eigen::Vector3d(0, 1.9e-3, 0)); // leg midpoint ~0.95 mm: inside
    const int32_t inside = r.c.position_um();
    assert_true(inside > 900 && inside < 1000);
    assert_true(r.node.in_travel());
    r.joints(kIso + Eigen::Vector3d(0, 2.2e-3, 0)); // ~1.1 mm: beyond
    assert_false(r.node.in_travel());
    uint32_t abort_code = 0;
    r.c.position_um(&abort_code);
    assert_int_equal(abort_code, kAbortNoData);
    assert_int_equal(r.c.value(0x6503, 0), kAlarmPosition | kAlarmTravel);
    assert_int_equal(r.c.value(0x1001, 0), 0x21);
    assert_int_equal(r.c.preset(0), kAbortState);
    r.joints(kIso + Eigen::Vector3d(0, -2.2e-3, 0)); // beyond on the other side
    r.c.position_um(&abort_code);
    assert_int_equal(abort_code, kAbortNoData);
    r.joints(kIso + Eigen::Vector3d(0, 1.9e-3, 0));
    assert_int_equal(r.c.position_um(), inside);
    assert_int_equal(r.c.value(0x6503, 0), 0);
    assert_int_equal(r.c.value(0x1001, 0), 0);
}

// NMT reset node: the indicator stays where it is clamped (the placement is mechanical), its
// electronics re-zero (0x6003 back to 0, the reading 0 where the leg is).
void test_reset_node_keeps_the_placement_and_rezeroes(void **state)
{
    (void)state;
    PlantParams p;
    p.indicator.resolution_m = 1e-6;
    Rig r(p);
    assert_int_equal(r.c.place(code(1, 0)), kOk);
    assert_int_equal(r.c.preset(500), kOk);
    r.joints(kIso + Eigen::Vector3d(0.8e-3, 0, 0));
    const int32_t before = r.c.position_um();
    assert_true(before > 500);
    std::vector<og_co_frame> b = r.c.deliver(frame(0x000, {0x81, 0x20}));
    assert_int_equal(b.size(), 1);
    assert_int_equal(b[0].id, 0x720);
    assert_true(r.node.mounted());
    assert_int_equal(r.c.value(0x2100, 1), code(1, 0));
    assert_int_equal(r.c.value(0x6003, 0, true), 0);
    assert_int_equal(r.c.position_um(), 0);
    r.joints(kIso);
    assert_int_equal(r.c.position_um(), 500 - before);
}

// ---- configuration and the bus ----------------------------------------------------------------

std::string write_temp(const std::string &text)
{
    char path[] = "/tmp/og-test-indicator-XXXXXX";
    const int fd = mkstemp(path);
    assert_true(fd >= 0);
    assert_true(write(fd, text.data(), text.size()) == (ssize_t)text.size());
    close(fd);
    return path;
}

std::string load_error(const std::string &text, std::string *path)
{
    *path = write_temp(text);
    std::string msg;
    try {
        (void)og::plant::load_plant_config(*path);
    } catch (const og::plant::ConfigError &e) {
        msg = e.what();
    }
    unlink(path->c_str());
    return msg;
}

void expect_refused(const std::string &text, int line, const char *piece)
{
    std::string path;
    const std::string msg = load_error(text, &path);
    const std::string where = path + ":" + std::to_string(line) + ": ";
    if (msg.rfind(where, 0) != 0 || msg.find(piece) == std::string::npos) {
        print_error("message '%s' lacks '%s' / '%s'\n", msg.c_str(), where.c_str(), piece);
        fail();
    }
}

void test_indicator_section_is_parsed_and_bad_values_named(void **state)
{
    (void)state;
    const std::string path = write_temp("[indicator]\nenabled = 0\nnode_id = 33\n"
                                        "resolution_m = 1e-6\nnoise_m = 2e-6\nseed = 7\n"
                                        "travel_m = 0.005\n");
    const PlantParams p = og::plant::load_plant_config(path);
    unlink(path.c_str());
    assert_false(p.indicator.enabled);
    assert_int_equal(p.indicator.node_id, 33);
    assert_near(p.indicator.resolution_m, 1e-6, 0);
    assert_near(p.indicator.noise_m, 2e-6, 0);
    assert_int_equal(p.indicator.seed, 7);
    assert_near(p.indicator.travel_m, 0.005, 0);
    const PlantParams shipped = og::plant::load_plant_config("config/plant.ini");
    assert_true(shipped.indicator.enabled);
    assert_int_equal(shipped.indicator.node_id, 0x20);

    expect_refused("[indicator]\nenabled = 1\nnode_id = 2\n", 3,
                   "[indicator] node_id = '2': is a drive's node id");
    expect_refused("[indicator]\nnode_id = 128\n", 2, "[indicator] node_id = '128': out of range");
    expect_refused("[indicator]\nnode_id = 32.5\n", 2, "expects an integer");
    expect_refused("[indicator]\nenabled = 2\n", 2, "[indicator] enabled = '2': out of range");
    expect_refused("[indicator]\n\nresolution_m = 1.5e-6\n", 3,
                   "[indicator] resolution_m = '1.5e-6': must be a whole number of micrometres");
    expect_refused("[indicator]\nnoise_m = -1e-6\n", 2, "[indicator] noise_m = '-1e-6'");
    expect_refused("[indicator]\ntravel_m = 1e-5\n", 2, "[indicator] travel_m = '1e-5'");
    expect_refused("[indicator]\nresolution_m = 1e-3\ntravel_m = 5e-4\n", 3,
                   "[indicator] travel_m");
    expect_refused("[indicator]\nplunger = 1\n", 2, "unknown key");
}

// On og-plant's bus: boot-up 0x720 after the drives', SDO answered by the indicator only (the
// drives ignore 0x620), legs updated by the bus; disabled in the plant file: no node 0x20.
void test_bus_boots_the_indicator_and_it_reads_the_plant(void **state)
{
    (void)state;
    MemoryStorage store;
    PlantParams p;
    DriveBus bus(p, &store);
    TxBuf out;
    bus.start(0, out);
    std::vector<uint32_t> ids;
    for (std::size_t k = 0; k < out.n; k++) {
        ids.push_back(out.frame[k].id);
    }
    out.clear();
    assert_true(ids == std::vector<uint32_t>({0x701, 0x702, 0x703, 0x720}));
    Client c{0x20, [&](const og_co_frame &f) {
                 bus.rx(f, 0, out);
                 std::vector<og_co_frame> v(out.frame.begin(), out.frame.begin() + (long)out.n);
                 out.clear();
                 return v;
             }};
    assert_int_equal(c.place(code(0, 2)), kOk);
    bus.plant_mut().reset_joints(kIso + Eigen::Vector3d(0, 0, 0.4e-3));
    bus.sync_feedback();
    assert_int_equal(c.position_um(), 200);

    p.indicator.enabled = false;
    DriveBus quiet(p, &store);
    quiet.start(0, out);
    assert_true(quiet.indicator() == nullptr);
    assert_int_equal(out.n, 3);
    out.clear();
    quiet.rx(frame(0x620, {0x40, 0x00, 0x10, 0, 0, 0, 0, 0}), 0, out);
    assert_int_equal(out.n, 0);
}

// The shipped EDS is the one og-plant generates (og-plant --write-indicator-eds
// config/indicator.eds after changing the table).
void test_shipped_indicator_eds_equals_the_generated_one(void **state)
{
    (void)state;
    std::ifstream in("config/indicator.eds");
    assert_true(in.good());
    std::stringstream ss;
    ss << in.rdbuf();
    if (ss.str() != IndicatorNode::eds()) {
        std::printf("config/indicator.eds differs from og-plant --write-indicator-eds\n");
        fail();
    }
    std::size_t n = IndicatorNode::table().n_entries;
    const EntryInfo *e = IndicatorNode::table().entries;
    for (std::size_t i = 1; i < n; i++) {
        assert_true(((uint32_t)e[i - 1].index << 8 | e[i - 1].sub) <
                    ((uint32_t)e[i].index << 8 | e[i].sub));
    }
}

} // namespace

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_boot_up_identity_and_nmt_states),
        cmocka_unit_test(test_unmounted_indicator_has_no_reading_and_refuses_a_preset),
        cmocka_unit_test(test_placement_is_validated_axis_equal_lateral_and_out_of_range_rejected),
        cmocka_unit_test(test_preset_sets_the_current_reading_and_mounting_uses_the_stored_preset),
        cmocka_unit_test(test_reading_moves_half_the_lateral_joint_at_the_isotropic_pose),
        cmocka_unit_test(test_reading_derivative_matches_the_chain_rule_through_the_jacobian),
        cmocka_unit_test(test_readings_follow_design_s7_linear_model_with_encoder_offsets),
        cmocka_unit_test(test_quantisation_to_the_resolution_and_noise_statistics),
        cmocka_unit_test(test_out_of_travel_reports_no_data_and_an_alarm),
        cmocka_unit_test(test_reset_node_keeps_the_placement_and_rezeroes),
        cmocka_unit_test(test_indicator_section_is_parsed_and_bad_values_named),
        cmocka_unit_test(test_bus_boots_the_indicator_and_it_reads_the_plant),
        cmocka_unit_test(test_shipped_indicator_eds_equals_the_generated_one),
    };
    return cmocka_run_group_tests(tests, nullptr, nullptr);
}
