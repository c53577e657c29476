// drive_bus.hpp - og-plant's bus: the three CiA 402 drives (nodes 1, 2, 3 = x, y, z), the plant
// behind them, advanced in lockstep with the controller's SYNC, and the calibration's dial
// indicator (node 0x20) reading the plant's legs (docs/drive-sim.md).
//
// Lockstep: at SYNC k the physics advance over [t_{k-1}, t_k) by one communication cycle period
// (the drives' 0x1006, not wall time) with the torque applied; then the torque received by RPDO1
// during that period takes effect; then the drives latch position and velocity and send TPDO1.
// A command computed after TPDO k thus acts over [t_{k+1}, t_{k+2}), as in og-sim. Without SYNC
// for 3 periods (and before the first SYNC) the physics run free on the caller's clock, one
// period per period of wall time, so a quick stop after the loss of the controller really
// happens. Pure logic: frames in, frames out, time passed in.
//
//   og::drivesim::DriveBus bus(params, &store);
//   bus.start(now_us, out);              // boot-up of the three nodes
//   bus.rx(frame, now_us, out);          // every frame received
//   bus.tick(now_us, out);               // at bus.next_deadline_us() at the latest
#ifndef OG_DRIVE_BUS_HPP
#define OG_DRIVE_BUS_HPP

#include <array>
#include <cstdint>
#include <optional>
#include <string>

#include <Eigen/Core>

#include "sim_plant/drive_node.hpp"
#include "sim_plant/drive_od.hpp"
#include "sim_plant/indicator_node.hpp"
#include "sim_plant/plant.hpp"

namespace og::drivesim {

// The saved images of the nodes in one text file ("NODE INDEX SUB VALUE" lines), rewritten
// whole (through a temporary file and a rename) at each 0x1010 save or 0x1011 restore. The one
// file-system adapter of og-plant, injected into the nodes.
class FileStorage : public MemoryStorage
{
  public:
    // Read path when it exists (a missing file is an empty store). Throws StoreError
    // "PATH:LINE: reason" on a malformed file.
    explicit FileStorage(std::string path);

    bool save(uint8_t node, const std::string &text) override;
    bool clear(uint8_t node) override;

  private:
    bool flush() const;
    std::string path_;
};

// Counters of the bus.
struct BusStats {
    uint64_t syncs = 0;           // SYNCs received
    uint64_t lockstep_steps = 0;  // physics periods advanced on SYNC
    uint64_t free_steps = 0;      // physics periods advanced on the wall clock
    uint64_t dropped_periods = 0; // free-run periods skipped (the host stalled too long)
    uint64_t plant_failures = 0;  // physics steps the plant refused
    uint64_t brake_snaps = 0;     // plant resets holding a braked joint
};

class DriveBus
{
  public:
    static constexpr int kAxes = 3;
    // Free-run periods computed at most in one call; beyond, they are skipped and counted.
    static constexpr uint64_t kMaxCatchUpPeriods = 200;

    // The plant from params at the isotropic pose, at rest; nodes 1, 2, 3 with the drive
    // scaling of params (rated force, encoder), and the dial indicator (params.indicator) when
    // enabled. store may be null (then 0x1010 aborts).
    DriveBus(const og::plant::PlantParams &params, Storage *store,
             const DriveParams &drive = DriveParams{});

    // Power on the three nodes and the indicator (boot-up frames); free-running physics from
    // now_us.
    void start(uint64_t now_us, TxBuf &out);

    // One received frame: SYNC runs the lockstep step, the rest goes to the nodes.
    void rx(const og_co_frame &f, uint64_t now_us, TxBuf &out);

    // Time: the SYNC watchdog of the physics, free-running periods, the nodes' timers.
    void tick(uint64_t now_us, TxBuf &out);

    // When tick must run next at the latest (UINT64_MAX: only frames matter).
    uint64_t next_deadline_us() const;

    DriveNode &node(int axis)
    {
        return nodes_[(std::size_t)axis];
    }
    const DriveNode &node(int axis) const
    {
        return nodes_[(std::size_t)axis];
    }
    // The dial indicator node, null when [indicator] enabled = 0.
    IndicatorNode *indicator()
    {
        return indicator_ ? &*indicator_ : nullptr;
    }
    const IndicatorNode *indicator() const
    {
        return indicator_ ? &*indicator_ : nullptr;
    }
    const og::plant::Plant &plant() const
    {
        return plant_;
    }
    // For tests: put the machine elsewhere (reset_joints/reset_pose), then call sync_feedback.
    og::plant::Plant &plant_mut()
    {
        return plant_;
    }
    // Latch the plant's encoders into the nodes (0x6064, 0x606C, 0x6077), its legs into the
    // indicator.
    void sync_feedback();

    bool lockstep() const
    {
        return lockstep_;
    }
    // The physics period: node 1's 0x1006 (the nodes should agree).
    uint32_t period_us() const
    {
        return nodes_[0].period_us();
    }
    const BusStats &stats() const
    {
        return stats_;
    }

  private:
    void physics_period(TxBuf &out);
    void free_run_to(uint64_t now_us, TxBuf &out);
    bool all_braked() const;
    void engage_brakes();
    bool enforce_brakes();
    Eigen::Vector3d brake_forces(const Eigen::Vector3d &force_n) const;
    void fail(og::plant::KinStatus ks, TxBuf &out);

    og::plant::Plant plant_;
    DriveParams drive_;
    std::array<DriveNode, kAxes> nodes_;
    std::optional<IndicatorNode> indicator_;
    std::array<Actuation, kAxes> act_{};
    std::array<bool, kAxes> braked_{};
    Eigen::Vector3d held_q_m_ = Eigen::Vector3d::Zero();
    bool lockstep_ = false;
    uint64_t last_sync_us_ = 0;
    uint64_t phys_us_ = 0; // free run: the wall time the plant state belongs to
    BusStats stats_;
};

} // namespace og::drivesim

#endif
