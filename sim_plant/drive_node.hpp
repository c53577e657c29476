// drive_node.hpp - one simulated CiA 402 servo drive on CANopen (og-plant, docs/drive-sim.md).
//
// The slave side of CiA 301 (NMT slave with boot-up, heartbeat producer and consumer, SDO server
// expedited and segmented, PDOs from the live mapping, EMCY producer) and the CiA 402 drive state
// machine with cyclic synchronous torque (mode 10), the 0x6007 reaction to a lost controller and
// the drive's own quick-stop loop. Pure logic: frames in, frames out (appended to a TxBuf), time
// passed in as uint64 microseconds; nothing is allocated per frame. DriveBus couples three of
// these to the plant and runs the SYNC lockstep:
//
//   node.rx(frame, now_us, out);           // NMT, SDO, RPDO, heartbeats (not SYNC)
//   node.sync_commands(sync, now_us, out); // at SYNC, after the physics step: RPDOs take effect
//   node.set_feedback(pos_inc, vel_inc_s); // the drive latches its encoder
//   node.sync_transmit(now_us, out);       // synchronous TPDOs
//   node.tick(now_us, out);                // heartbeats, watchdogs, SDO timeout, event TPDOs
#ifndef OG_DRIVE_NODE_HPP
#define OG_DRIVE_NODE_HPP

#include <array>
#include <cstddef>
#include <cstdint>

#include "firmware/co_frame.h"
#include "sim_plant/co_slave.hpp"
#include "sim_plant/drive_od.hpp"

namespace og::drivesim {

// CiA 402 power drive system states.
enum class DsState : uint8_t {
    not_ready_to_switch_on,
    switch_on_disabled,
    ready_to_switch_on,
    switched_on,
    operation_enabled,
    quick_stop_active,
    fault_reaction_active,
    fault,
};

const char *to_string(DsState s);

// How the drive acts on its joint during the next physics step: the applied target torque
// (Operation enabled), its own stop loop (Quick stop active, Fault reaction active, a ramped
// disable operation), or the holding brake (every other state).
enum class Actuation : uint8_t { torque, stop_law, brake };

// EMCY error codes produced (docs/drive-sim.md).
constexpr uint16_t kEmcyErrorReset = 0x0000;
constexpr uint16_t kEmcyPlant = 0x5000;         // plant kinematic failure (byte 3: KinStatus)
constexpr uint16_t kEmcyCommunication = 0x8100; // SYNC timeout (byte 3 = 1), NMT reaction (2)
constexpr uint16_t kEmcyHeartbeat = 0x8130;     // consumer heartbeat of the master lost
constexpr uint16_t kEmcyPdoLength = 0x8210;     // RPDO shorter than its mapping: not processed
constexpr uint16_t kEmcySyncLength = 0x8240;    // SYNC with a length other than 0 or 1
constexpr uint16_t kEmcyRpdoTimeout = 0x8250;   // no synchronous RPDO for 3 SYNC periods

// Statusword bits beyond the state pattern (CiA 402 and manufacturer-specific).
constexpr uint16_t kSwWarning = 0x0080;
constexpr uint16_t kSwRemote = 0x0200;
constexpr uint16_t kSwTargetReached = 0x0400;
constexpr uint16_t kSwInternalLimit = 0x0800;
constexpr uint16_t kSwFollowsCommand = 0x1000; // CST: the drive follows the target torque
constexpr uint16_t kSwBrake = 0x4000;          // manufacturer bit 14: holding brake engaged

// The drive's scaling and the tuning of its internal stop loop.
struct DriveParams {
    double rated_force_n = 1500.0;       // 1000 permille (0x6076 = this in mN)
    double encoder_inc_per_m = 960000.0; // position actual unit
    double law_period_s = 250e-6;        // internal loop period (a SYNC period is cut in steps)
    double law_mass_kg = 40.0;           // load mass the loop is tuned for
    double law_bandwidth_rad_s = 200.0;  // velocity loop bandwidth
    double halt_velocity_m_s = 1e-3;     // standstill once the ramp is done
    double halt_timeout_s = 1.0;         // after the ramp: give up waiting for standstill
    uint32_t sdo_timeout_us = 1000000;   // segmented transfer: longest gap between segments
    uint32_t sync_loss_periods = 3;      // SYNC watchdog and RPDO timeout, in 0x1006 periods
};

class DriveNode : private SdoObjects
{
  public:
    static constexpr int kNumPdo = 4; // RPDO1, RPDO2, TPDO1, TPDO2

    // Node id 1..127. store (may be null: 0x1010/0x1011 then abort) keeps the saved image.
    DriveNode(uint8_t node_id, const DriveParams &params, Storage *store);

    // Power on: OD from the defaults and the saved image, CiA 402 to Switch on disabled,
    // boot-up, pre-operational. Throws StoreError when the saved image is unreadable.
    void power_on(uint64_t now_us, TxBuf &out);

    // A frame other than SYNC: NMT, SDO request, RPDO, heartbeats; anything else is ignored.
    void rx(const og_co_frame &f, uint64_t now_us, TxBuf &out);

    // True when f is a SYNC for this node (COB-ID 0x1005, not RTR).
    bool is_sync(const og_co_frame &f) const;

    // SYNC, first phase (after the physics step): the buffered synchronous RPDOs take effect,
    // missing ones are counted (late RPDO, the torque is held), the applied torque follows
    // 0x6071 clamped by 0x6072, the SYNC watchdog restarts. False (EMCY 0x8240, frame ignored)
    // when the SYNC has a length other than 0 or 1.
    bool sync_commands(const og_co_frame &f, uint64_t now_us, TxBuf &out);

    // SYNC, second phase (after set_feedback): the synchronous TPDOs, then the event ones.
    void sync_transmit(uint64_t now_us, TxBuf &out);

    // Time: heartbeat producer and consumer, SYNC watchdog, SDO timeout, event TPDOs.
    void tick(uint64_t now_us, TxBuf &out);

    // The earliest time tick has something to do (UINT64_MAX: nothing pending).
    uint64_t next_deadline_us() const;

    // ---- the plant side -----------------------------------------------------------------

    Actuation actuation() const;

    // Torque applied in Actuation::torque (permille of rated, clamped by 0x6072), else 0.
    int16_t applied_torque_permille() const
    {
        return applied_permille_;
    }

    // One step of the internal stop loop (Actuation::stop_law): the force (N) to apply for
    // dt_s given the joint position and velocity the encoder measures (m, m/s). May change the
    // state (standstill reached: Fault, Switch on disabled or Switched on); the statusword goes
    // out at the next tick.
    double stop_law_force_n(double q_m, double qd_m_s, double dt_s);

    // Latch the encoder after a physics step (0x6064 = position + home offset, 0x606C) and the
    // force the drive produced (0x6077: applied torque, stop-loop force or 0 on the brake).
    void set_feedback(int32_t position_inc, int32_t velocity_inc_s);

    // The plant's kinematics failed: Fault (no ramp possible), EMCY 0x5000.
    void plant_failed(uint8_t status, TxBuf &out);

    // ---- observers ------------------------------------------------------------------------

    uint8_t node_id() const
    {
        return id_;
    }
    NmtState nmt() const
    {
        return nmt_;
    }
    DsState state() const
    {
        return ds_;
    }
    uint16_t statusword() const
    {
        return (uint16_t)od_.get(slot_statusword_);
    }
    uint8_t error_register() const
    {
        return (uint8_t)od_.get(slot_error_register_);
    }
    uint16_t error_code() const
    {
        return (uint16_t)od_.get(slot_error_code_);
    }
    uint32_t late_rpdo() const
    {
        return late_rpdo_;
    }
    uint32_t sync_count() const
    {
        return sync_count_;
    }
    uint32_t period_us() const
    {
        return (uint32_t)od_.get(slot_period_);
    }
    bool sync_lost() const
    {
        return sync_lost_;
    }
    bool heartbeat_lost() const
    {
        return hb_lost_;
    }
    bool halted() const
    {
        return law_.halted;
    }
    const DriveOd &od() const
    {
        return od_;
    }
    const DriveParams &params() const
    {
        return params_;
    }

  private:
    // A PDO: the cached communication and mapping parameters, and its run-time state.
    struct Pdo {
        bool tpdo = false;
        uint16_t comm_index = 0;
        uint16_t map_index = 0;
        bool valid = false;
        uint16_t cob = 0;
        uint8_t type = 0;
        uint16_t inhibit_100us = 0;
        uint16_t event_ms = 0;
        uint8_t n = 0;
        std::array<int16_t, 8> slot{};
        std::array<uint8_t, 8> bytes{};
        uint8_t len = 0;
        // RPDO: data buffered until SYNC, missed SYNCs
        bool received = false;
        bool armed = false;
        uint32_t missed = 0;
        std::array<uint8_t, 8> data{};
        // TPDO: the last transmission
        bool sent = false;
        uint64_t sent_us = 0;
        uint32_t syncs = 0;
        bool event = false; // acyclic synchronous (type 0): data changed since the last SYNC
        std::array<uint8_t, 8> last{};
    };

    // The drive's stop loop: ramp at 0x6085 to standstill, then hold (PI velocity on a P
    // position loop, integrator started at the last force: the feel of the load).
    struct StopLaw {
        bool active = false;
        double v_ref_m_s = 0;
        double x_ref_m = 0;
        double integ_n = 0;
        double t_after_ramp_s = 0;
        bool ramp_done = false;
        bool halted = false;
        bool saturated = false;
    };

    // Power-on and NMT resets.
    void reset(bool communication, bool application, uint64_t now_us, TxBuf &out);
    void nmt_command(uint8_t cmd, uint64_t now_us, TxBuf &out);
    void set_nmt(NmtState s);

    // The SDO server's view of the drive (co_slave.hpp): uploads read the dictionary as it is,
    // downloads go through write().
    uint32_t sdo_refresh(int slot, uint64_t now_us) override;
    uint32_t sdo_write(int slot, int64_t value, uint64_t now_us, TxBuf &out) override;

    // Object writes with their side effects (from SDO or RPDO); 0 or an abort code.
    uint32_t write(int slot, int64_t value, uint64_t now_us, TxBuf &out);
    uint32_t check_pdo_write(int pdo, bool comm, uint8_t sub, int64_t value) const;
    uint32_t check_mapping(bool tpdo, uint32_t entry, uint8_t *bytes, int *slot) const;
    void refresh_pdo(int pdo);
    int pdo_of(uint16_t index, bool *comm) const;

    // PDO traffic.
    void rpdo_rx(int pdo, const og_co_frame &f, uint64_t now_us, TxBuf &out);
    void apply_rpdo(int pdo, const uint8_t *data, uint64_t now_us, TxBuf &out);
    uint8_t encode_tpdo(int pdo, uint8_t data[8]) const;
    void send_tpdo(int pdo, const uint8_t data[8], uint8_t len, uint64_t now_us, TxBuf &out);
    void service_tpdos(uint64_t now_us, TxBuf &out);

    // Heartbeat, watchdogs, errors.
    void heartbeat_rx(uint8_t node, uint64_t now_us);
    void raise_error(uint16_t code, uint8_t reg_bits, uint8_t detail, TxBuf &out);
    void clear_errors(TxBuf &out);
    void abort_connection();
    bool emcy_allowed() const;

    // CiA 402.
    void controlword(uint16_t cw, TxBuf &out);
    void enter(DsState s);
    void fault_reset(TxBuf &out);
    void start_law();
    void update_applied();
    void update_statusword();
    double decel_m_s2() const;
    double force_limit_n() const;

    uint8_t id_;
    DriveParams params_;
    Storage *store_;
    DriveOd od_;

    NmtState nmt_ = NmtState::initialising;
    DsState ds_ = DsState::not_ready_to_switch_on;
    uint16_t cw_prev_ = 0;
    bool stopping_ = false; // Operation enabled, ramping down after disable operation (0x605C 1)

    std::array<Pdo, kNumPdo> pdo_{};
    SdoServer sdo_;
    StopLaw law_{};

    int16_t applied_permille_ = 0;
    int32_t raw_position_inc_ = 0; // encoder, without the home offset
    bool clamped_ = false;
    double produced_force_n_ = 0; // what the drive produced over the last physics step
    double q_meas_m_ = 0;
    double qd_meas_m_s_ = 0;

    HeartbeatProducer hb_;
    bool hb_armed_ = false;
    bool hb_lost_ = false;
    uint64_t hb_last_us_ = 0;

    bool sync_armed_ = false;
    bool sync_lost_ = false;     // no SYNC for sync_loss_periods (cause present)
    bool sync_reported_ = false; // ... and its EMCY and reaction done
    uint64_t sync_last_us_ = 0;
    uint32_t sync_count_ = 0;
    uint32_t late_rpdo_ = 0;

    bool plant_error_ = false;
    uint8_t errors_ = 0; // error register bits raised since the last reset

    // Slots of the entries used on every cycle.
    int slot_statusword_;
    int slot_error_register_;
    int slot_error_code_;
    int slot_period_;
    int slot_target_torque_;
    int slot_max_torque_;
    int slot_torque_actual_;
    int slot_position_;
    int slot_velocity_;
    int slot_home_offset_;
    int slot_mode_display_;
    int slot_late_;
    int slot_syncs_;
};

} // namespace og::drivesim

#endif
