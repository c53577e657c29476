// bus_clock.hpp - og-plant's clock: the wall clock (real time), or the bus clock of a lockstep
// run (og-plant --clock bus), where the drives' time advances one communication cycle period per
// SYNC whatever the wall clock, so their timers (heartbeat producer, heartbeat consumer of the
// master, SYNC watchdog, SDO timeouts) count in the controller's own clock (og-firmware --clock
// bus, docs/hil.md).
//
// Bus clock: before the first SYNC the time is the wall clock. From it on, the time is frozen
// between SYNCs and advances by the period at each one. When no SYNC has come for wall_timeout_us
// of wall time (the controller died or stalled), the clock runs on the wall clock again from the
// last SYNC's time, so the drives' watchdogs see the controller gone; the next SYNC locks it
// again. Pure: wall time is passed in.
#ifndef OG_BUS_CLOCK_HPP
#define OG_BUS_CLOCK_HPP

#include <cstdint>

namespace og::drivesim {

class BusClock
{
  public:
    // wall_timeout_us == 0: real time (the time is the wall clock, always).
    explicit BusClock(uint64_t wall_timeout_us = 0) : timeout_us_(wall_timeout_us) {}

    // The time of a frame received at wall_us; a SYNC (sync) with period_us > 0 advances the
    // locked clock by period_us (locks it when free).
    uint64_t frame(uint64_t wall_us, bool sync, uint32_t period_us);

    // The time at wall_us when no frame came (a wait ran out).
    uint64_t idle(uint64_t wall_us);

    // How long to wait for a frame from wall_us (wall microseconds) given the next deadline of
    // the drives in this clock: 0 when it is due, else until it or, locked, until the wall bound
    // on the next SYNC.
    uint64_t wait_us(uint64_t deadline_us, uint64_t wall_us) const;

    bool bus() const
    {
        return timeout_us_ != 0;
    }
    bool locked() const
    {
        return locked_;
    }
    // Times the clock fell back on the wall clock (no SYNC for wall_timeout_us).
    uint64_t unlocks() const
    {
        return unlocks_;
    }

  private:
    void check_timeout(uint64_t wall_us);

    uint64_t timeout_us_;
    bool locked_ = false;
    uint64_t t_us_ = 0;         // the time while locked
    uint64_t last_sync_wall_us_ = 0;
    int64_t offset_us_ = 0;     // wall - time while free
    uint64_t unlocks_ = 0;
};

} // namespace og::drivesim

#endif
