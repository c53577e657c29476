// indicator_node.hpp - the dial indicator of the encoder-offset calibration as a CANopen node of
// og-plant (node 0x20 by default; CiA 406 style, docs/drive-sim.md "Dial indicator").
//
// Measurement model (DESIGN §7; tools/ogtool/calib implements the same for the solver). Leg i is
// the line through its joint centres A_i (on actuator axis i: the carriage joint, o_i + q_i d_i)
// and B_i (on the platform: the platform point p), from the plant's TRUE geometry. Mounting the
// indicator on (axis i, lateral j != i) fixes it in space at the midpoint M of leg i at the
// machine's current true pose, probing along e_j:
//   raw   = e_j coordinate of leg i's line at its point whose e_i coordinate is M_i
//   value = raw - zero,  zero = raw at the last preset - the preset value (0x6003)
//   0x6004 = round((value + noise) / resolution) * resolution, in um (INT32, ties away from 0)
// noise ~ N(0, noise_m^2), one draw per successful read of 0x6004 (none when noise_m = 0).
// Positive along +e_j. Outside the plunger's travel (|raw - raw at mounting| > travel_m) or
// before mounting there is no reading: 0x6004 aborts 0x08000024 and 0x6503 says why.
//
//   IndicatorNode ind(params.indicator);
//   ind.power_on(now_us, out);          // boot-up
//   ind.set_legs(leg_joints(plant));    // whenever the machine moved
//   ind.rx(frame, now_us, out);         // NMT and SDO requests
//   ind.tick(now_us, out);              // heartbeat, SDO timeout
#ifndef OG_INDICATOR_NODE_HPP
#define OG_INDICATOR_NODE_HPP

#include <array>
#include <cstdint>
#include <string>

#include <Eigen/Core>

#include "firmware/co_frame.h"
#include "sim_plant/co_slave.hpp"
#include "sim_plant/drive_od.hpp"
#include "sim_plant/plant.hpp"
#include "sim_plant/plant_params.hpp"

namespace og::drivesim {

// The joint centres of the three legs: a_m[i] on actuator axis i, b_m[i] on the platform.
struct LegJoints {
    std::array<Eigen::Vector3d, 3> a_m{};
    std::array<Eigen::Vector3d, 3> b_m{};
};

// The legs of the plant's true machine where it is now.
LegJoints leg_joints(const og::plant::Plant &plant);

// The e_lateral coordinate of the line through a and b at its point whose e_axis coordinate is
// plane_m; false (nothing written) when the line is parallel to that plane or an input is not
// finite.
bool line_coordinate_at(const Eigen::Vector3d &a, const Eigen::Vector3d &b, int axis, int lateral,
                        double plane_m, double *out_m);

// 0x6503 alarm bits (CiA 406 "alarms": bit 0 position error; bits 12-15 manufacturer-specific).
constexpr uint16_t kAlarmPosition = 0x0001;   // no valid position value (either reason below)
constexpr uint16_t kAlarmNotMounted = 0x1000; // no placement written yet (0x2100:1 = 0xFF)
constexpr uint16_t kAlarmTravel = 0x2000;     // the leg is beyond the plunger's travel
constexpr uint32_t kAbortNoData = 0x08000024u; // SDO abort: no data available

// 0x2100:1 placement code: 0x10 * axis + lateral (0 x, 1 y, 2 z), axis != lateral; 0xFF none.
constexpr uint8_t kPlacementNone = 0xFF;

class IndicatorNode : private SdoObjects
{
  public:
    // The node from [indicator] (node id 1..127). Throws ConfigError on bad parameters.
    explicit IndicatorNode(const og::plant::IndicatorParams &params,
                           uint32_t sdo_timeout_us = 1000000);

    // Power on: dictionary at its defaults (not mounted), boot-up, pre-operational.
    void power_on(uint64_t now_us, TxBuf &out);

    // NMT and SDO requests; every other frame is ignored.
    void rx(const og_co_frame &f, uint64_t now_us, TxBuf &out);

    // Heartbeat producer (0x1017), SDO timeout.
    void tick(uint64_t now_us, TxBuf &out);

    // The earliest time tick has something to do (UINT64_MAX: nothing pending).
    uint64_t next_deadline_us() const;

    // The machine moved: the leg joints now. Updates the alarms (0x6503, 0x1001).
    void set_legs(const LegJoints &legs);

    // ---- the same actions as by SDO (0 or the abort code the SDO write would give) --------

    // Mount (or, with kPlacementNone, remove) the indicator at the current legs; the reading
    // is then the value of 0x6003 (a preset with it).
    uint32_t place(uint8_t code);
    // Preset: the reading becomes preset_um now.
    uint32_t preset(int32_t preset_um);

    // ---- observers ------------------------------------------------------------------------

    bool mounted() const
    {
        return axis_ >= 0;
    }
    int axis() const
    {
        return axis_;
    }
    int lateral() const
    {
        return lateral_;
    }
    // raw (m): the leg's lateral coordinate at the mounting plane now; false when unmounted or
    // the leg is parallel to the plane.
    bool raw_m(double *out_m) const;
    // value (m): raw - zero, before noise and quantisation; false as raw_m.
    bool value_m(double *out_m) const;
    // Within the plunger's travel (false when unmounted).
    bool in_travel() const;
    uint16_t alarms() const
    {
        return (uint16_t)od_.get(slot_alarms_);
    }
    uint8_t node_id() const
    {
        return id_;
    }
    NmtState nmt() const
    {
        return nmt_;
    }
    const DriveOd &od() const
    {
        return od_;
    }
    const og::plant::IndicatorParams &params() const
    {
        return params_;
    }
    // Reads of 0x6004 answered (noise draws taken when noise_m > 0).
    uint64_t readings() const
    {
        return readings_;
    }

    // The dictionary table and the EDS (config/indicator.eds is the latter).
    static const OdTable &table();
    static std::string eds();

  private:
    uint32_t sdo_refresh(int slot, uint64_t now_us) override;
    uint32_t sdo_write(int slot, int64_t value, uint64_t now_us, TxBuf &out) override;

    void reset(bool communication, bool application, uint64_t now_us, TxBuf &out);
    void nmt_command(uint8_t cmd, uint64_t now_us, TxBuf &out);
    void update_alarms();
    uint32_t position_um(int32_t *out_um);
    double gaussian();

    og::plant::IndicatorParams params_;
    uint8_t id_;
    DriveOd od_;
    SdoServer sdo_;
    NmtState nmt_ = NmtState::initialising;

    LegJoints legs_{};
    bool legs_known_ = false;
    int axis_ = -1;
    int lateral_ = -1;
    double plane_m_ = 0;  // M_axis: the probing plane, fixed at mounting
    double centre_m_ = 0; // raw at mounting: the middle of the plunger's travel
    double zero_m_ = 0;   // raw - zero = value

    uint64_t rng_ = 0; // splitmix64 state
    uint64_t readings_ = 0;
    HeartbeatProducer hb_;

    int slot_error_register_;
    int slot_placement_;
    int slot_axis_;
    int slot_lateral_;
    int slot_preset_;
    int slot_position_;
    int slot_alarms_;
    int slot_offset_;
};

} // namespace og::drivesim

#endif
