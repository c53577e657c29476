// drive_bus.cpp - three drives, the plant, the SYNC lockstep and the free-running watchdog.
#include "sim_plant/drive_bus.hpp"

#include <cerrno>
#include <cmath>
#include <cstdio>
#include <fstream>
#include <limits>
#include <sstream>

#include <Eigen/LU>

namespace og::drivesim {

// ---- FileStorage ------------------------------------------------------------------------------

FileStorage::FileStorage(std::string path) : path_(std::move(path))
{
    std::ifstream in(path_);
    if (!in) {
        return;
    }
    std::string line;
    int lineno = 0;
    while (std::getline(in, line)) {
        lineno++;
        if (line.empty() || line[0] == '#') {
            continue;
        }
        unsigned node = 0;
        int used = 0;
        if (std::sscanf(line.c_str(), "%u %n", &node, &used) != 1 || node < 1 || node > 127) {
            throw StoreError(path_ + ":" + std::to_string(lineno) +
                             ": expected NODE INDEX SUB "
                             "VALUE, not '" +
                             line + "'");
        }
        const std::string rest = line.substr((std::size_t)used) + "\n";
        try {
            DriveOd(1).load_image(rest);
        } catch (const StoreError &e) {
            throw StoreError(path_ + ":" + std::to_string(lineno) + ": " +
                             std::string(e.what()).substr(std::string(e.what()).find(':') + 2));
        }
        image_[(uint8_t)node] += rest;
    }
}

bool FileStorage::flush() const
{
    const std::string tmp = path_ + ".tmp";
    std::FILE *f = std::fopen(tmp.c_str(), "w");
    if (f == nullptr) {
        return false;
    }
    bool ok =
        std::fputs("# og-plant drive parameters saved by 0x1010: NODE INDEX SUB VALUE\n", f) >= 0;
    for (const auto &[node, text] : image_) {
        std::istringstream in(text);
        std::string line;
        while (ok && std::getline(in, line)) {
            ok = std::fprintf(f, "%u %s\n", (unsigned)node, line.c_str()) > 0;
        }
    }
    ok = std::fclose(f) == 0 && ok;
    if (!ok || std::rename(tmp.c_str(), path_.c_str()) != 0) {
        std::remove(tmp.c_str());
        return false;
    }
    return true;
}

bool FileStorage::save(uint8_t node, const std::string &text)
{
    MemoryStorage::save(node, text);
    return flush();
}

bool FileStorage::clear(uint8_t node)
{
    MemoryStorage::clear(node);
    return flush();
}

// ---- DriveBus -----------------------------------------------------------------------------------

namespace {

DriveParams scaled(const DriveParams &d, const og::plant::PlantParams &p)
{
    DriveParams s = d;
    s.rated_force_n = p.rated_force_n;
    s.encoder_inc_per_m = p.encoder_inc_per_m;
    return s;
}

} // namespace

DriveBus::DriveBus(const og::plant::PlantParams &params, Storage *store, const DriveParams &drive)
    : plant_(params), drive_(scaled(drive, params)), nodes_{DriveNode(1, drive_, store),
                                                            DriveNode(2, drive_, store),
                                                            DriveNode(3, drive_, store)}
{
    if (params.indicator.enabled) {
        indicator_.emplace(params.indicator, drive_.sdo_timeout_us);
    }
    act_.fill(Actuation::brake);
    braked_.fill(true);
    held_q_m_ = plant_.q_m();
}

void DriveBus::start(uint64_t now_us, TxBuf &out)
{
    for (DriveNode &n : nodes_) {
        n.power_on(now_us, out);
    }
    if (indicator_) {
        indicator_->power_on(now_us, out);
    }
    lockstep_ = false;
    phys_us_ = now_us;
    engage_brakes();
    sync_feedback();
}

void DriveBus::sync_feedback()
{
    const std::array<int32_t, 3> pos = plant_.encoder_position_inc();
    const std::array<int32_t, 3> vel = plant_.encoder_velocity_inc_s();
    for (int i = 0; i < kAxes; i++) {
        nodes_[(std::size_t)i].set_feedback(pos[(std::size_t)i], vel[(std::size_t)i]);
    }
    if (indicator_) {
        indicator_->set_legs(leg_joints(plant_));
    }
}

void DriveBus::rx(const og_co_frame &f, uint64_t now_us, TxBuf &out)
{
    if (!nodes_[0].is_sync(f)) {
        for (DriveNode &n : nodes_) {
            n.rx(f, now_us, out);
        }
        if (indicator_) {
            indicator_->rx(f, now_us, out);
        }
        return;
    }
    if (f.len > 1) {
        for (DriveNode &n : nodes_) {
            (void)n.sync_commands(f, now_us, out); // refused: EMCY 0x8240
        }
        return;
    }
    stats_.syncs++;
    if (lockstep_) {
        physics_period(out);
        stats_.lockstep_steps++;
    } else {
        // Back in lockstep: the physics caught up with the wall clock; from the next SYNC on,
        // one period per SYNC.
        free_run_to(now_us, out);
        lockstep_ = true;
    }
    last_sync_us_ = now_us;
    for (DriveNode &n : nodes_) {
        (void)n.sync_commands(f, now_us, out);
    }
    sync_feedback();
    for (DriveNode &n : nodes_) {
        n.sync_transmit(now_us, out);
    }
}

void DriveBus::tick(uint64_t now_us, TxBuf &out)
{
    const uint64_t window_us = (uint64_t)period_us() * drive_.sync_loss_periods;
    if (lockstep_ && now_us >= last_sync_us_ + window_us) {
        // The controller is gone: the physics go on from the last SYNC on the wall clock, the
        // drives still applying what they had until their own watchdog (below) reacts.
        lockstep_ = false;
        phys_us_ = last_sync_us_;
    }
    if (!lockstep_) {
        free_run_to(now_us, out);
    }
    for (DriveNode &n : nodes_) {
        n.tick(now_us, out);
    }
    if (indicator_) {
        indicator_->tick(now_us, out);
    }
}

uint64_t DriveBus::next_deadline_us() const
{
    uint64_t t = std::numeric_limits<uint64_t>::max();
    for (const DriveNode &n : nodes_) {
        t = std::min(t, n.next_deadline_us());
    }
    if (indicator_) {
        t = std::min(t, indicator_->next_deadline_us());
    }
    if (lockstep_) {
        t = std::min(t, last_sync_us_ + (uint64_t)period_us() * drive_.sync_loss_periods);
    } else if (!all_braked()) {
        t = std::min(t, phys_us_ + period_us());
    }
    return t;
}

bool DriveBus::all_braked() const
{
    for (const DriveNode &n : nodes_) {
        if (n.actuation() != Actuation::brake) {
            return false;
        }
    }
    return true;
}

void DriveBus::free_run_to(uint64_t now_us, TxBuf &out)
{
    const uint64_t period = period_us();
    if (now_us < phys_us_ + period) {
        return;
    }
    uint64_t n = (now_us - phys_us_) / period;
    if (all_braked()) {
        // Nothing moves: keep the clock and the brakes, skip the arithmetic.
        engage_brakes();
        if (enforce_brakes()) {
            sync_feedback();
        }
        phys_us_ += n * period;
        return;
    }
    if (n > kMaxCatchUpPeriods) {
        stats_.dropped_periods += n - kMaxCatchUpPeriods;
        phys_us_ += (n - kMaxCatchUpPeriods) * period;
        n = kMaxCatchUpPeriods;
    }
    for (uint64_t k = 0; k < n; k++) {
        phys_us_ += period;
        physics_period(out);
        stats_.free_steps++;
    }
}

// A joint whose drive has just engaged its brake is held where it is.
void DriveBus::engage_brakes()
{
    for (int i = 0; i < kAxes; i++) {
        const std::size_t k = (std::size_t)i;
        act_[k] = nodes_[k].actuation();
        const bool brake = act_[k] == Actuation::brake;
        if (brake && !braked_[k]) {
            held_q_m_[i] = plant_.q_m()[i];
        }
        braked_[k] = brake;
    }
}

// The brake forces joint velocity 0 and holds the position: undo any motion of a braked joint
// (the holding force keeps it stuck in friction, so this rarely has to act). True when the
// plant was reset.
bool DriveBus::enforce_brakes()
{
    Eigen::Vector3d q = plant_.q_m(), qd = plant_.qd_m_s();
    bool moved = false;
    for (int i = 0; i < kAxes; i++) {
        if (braked_[(std::size_t)i] && (q[i] != held_q_m_[i] || qd[i] != 0.0)) {
            q[i] = held_q_m_[i];
            qd[i] = 0.0;
            moved = true;
        }
    }
    if (moved) {
        plant_.reset_joints(q, qd);
        stats_.brake_snaps++;
    }
    return moved;
}

// The holding force of the braked joints: the force that keeps their acceleration at zero
// given the forces of the others, from A(q) qdd + coriolis + gravity = force (friction aside:
// a stuck joint's static friction absorbs the rest).
Eigen::Vector3d DriveBus::brake_forces(const Eigen::Vector3d &force_n) const
{
    const og::plant::ModelTerms t = plant_.model().terms(plant_.q_m(), plant_.qd_m_s());
    Eigen::Vector3d f = force_n;
    if (t.status != og::plant::KinStatus::ok) {
        return f;
    }
    Eigen::Matrix3d m = Eigen::Matrix3d::Zero();
    Eigen::Vector3d b = -t.coriolis_n - t.gravity_n;
    for (int i = 0; i < kAxes; i++) {
        for (int j = 0; j < kAxes; j++) {
            if (braked_[(std::size_t)j]) {
                m(i, j) = i == j ? -1.0 : 0.0;
            } else {
                m(i, j) = t.inertia_kg(i, j);
            }
        }
        if (!braked_[(std::size_t)i]) {
            b[i] += force_n[i];
        }
    }
    const Eigen::Vector3d u = m.partialPivLu().solve(b);
    for (int i = 0; i < kAxes; i++) {
        if (braked_[(std::size_t)i]) {
            f[i] = u[i];
        }
    }
    return f;
}

void DriveBus::fail(og::plant::KinStatus ks, TxBuf &out)
{
    stats_.plant_failures++;
    for (DriveNode &n : nodes_) {
        n.plant_failed((uint8_t)ks, out);
    }
}

// One period of physics with what every drive does: the applied torque held over the period
// (exactly og-sim's step when all three apply torque), else the drives' own loops and brakes in
// steps of the drive loop period.
void DriveBus::physics_period(TxBuf &out)
{
    const double period_s = (double)period_us() * 1e-6;
    const double rated = drive_.rated_force_n;
    engage_brakes();
    bool all_torque = true;
    for (Actuation a : act_) {
        all_torque = all_torque && a == Actuation::torque;
    }
    og::plant::KinStatus ks = og::plant::KinStatus::ok;
    try {
        if (all_torque) {
            std::array<int16_t, 3> cmd;
            for (int i = 0; i < kAxes; i++) {
                cmd[(std::size_t)i] = nodes_[(std::size_t)i].applied_torque_permille();
            }
            plant_.set_force_permille(cmd);
            ks = plant_.advance(period_s);
        } else if (all_braked()) {
            enforce_brakes();
        } else {
            const int steps = std::max(1, (int)std::ceil(period_s / drive_.law_period_s - 1e-9));
            const double dt = period_s / steps;
            for (int s = 0; s < steps && ks == og::plant::KinStatus::ok; s++) {
                engage_brakes();
                const std::array<int32_t, 3> pos = plant_.encoder_position_inc();
                const std::array<int32_t, 3> vel = plant_.encoder_velocity_inc_s();
                Eigen::Vector3d f = Eigen::Vector3d::Zero();
                for (int i = 0; i < kAxes; i++) {
                    const std::size_t k = (std::size_t)i;
                    DriveNode &n = nodes_[k];
                    if (act_[k] == Actuation::torque) {
                        f[i] = n.applied_torque_permille() * rated / 1000.0;
                    } else if (act_[k] == Actuation::stop_law) {
                        f[i] = n.stop_law_force_n(pos[k] / drive_.encoder_inc_per_m,
                                                  vel[k] / drive_.encoder_inc_per_m, dt);
                    }
                }
                // A stop loop may just have reached standstill and engaged its brake.
                engage_brakes();
                f = brake_forces(f);
                const double lim = plant_.params().force_max_permille;
                std::array<int16_t, 3> cmd;
                for (int i = 0; i < kAxes; i++) {
                    const double pm = std::round(f[i] / rated * 1000.0);
                    cmd[(std::size_t)i] = (int16_t)std::fmax(-lim, std::fmin(lim, pm));
                }
                plant_.set_force_permille(cmd);
                ks = plant_.advance(dt);
                if (ks == og::plant::KinStatus::ok) {
                    enforce_brakes();
                }
            }
        }
    } catch (const og::plant::KinematicsError &e) {
        ks = e.status();
    }
    if (ks != og::plant::KinStatus::ok) {
        fail(ks, out);
    }
    sync_feedback();
}

} // namespace og::drivesim
