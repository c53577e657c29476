// bus_clock.cpp - og-plant's wall or bus clock (bus_clock.hpp).
#include "sim_plant/bus_clock.hpp"

namespace og::drivesim {

void BusClock::check_timeout(uint64_t wall_us)
{
    if (locked_ && wall_us - last_sync_wall_us_ >= timeout_us_) {
        // Free again, from the last SYNC's time on the wall clock.
        locked_ = false;
        offset_us_ = (int64_t)last_sync_wall_us_ - (int64_t)t_us_;
        unlocks_++;
    }
}

uint64_t BusClock::frame(uint64_t wall_us, bool sync, uint32_t period_us)
{
    if (!bus()) {
        return wall_us;
    }
    if (sync && period_us > 0) {
        if (locked_) {
            t_us_ += period_us;
        } else {
            const int64_t t = (int64_t)wall_us - offset_us_;
            t_us_ = t > (int64_t)t_us_ ? (uint64_t)t : t_us_;
            locked_ = true;
        }
        last_sync_wall_us_ = wall_us;
        return t_us_;
    }
    return idle(wall_us);
}

uint64_t BusClock::idle(uint64_t wall_us)
{
    if (!bus()) {
        return wall_us;
    }
    check_timeout(wall_us);
    if (locked_) {
        return t_us_;
    }
    const int64_t t = (int64_t)wall_us - offset_us_;
    return t > 0 ? (uint64_t)t : 0;
}

uint64_t BusClock::wait_us(uint64_t deadline_us, uint64_t wall_us) const
{
    if (!bus() || !locked_) {
        const int64_t t = bus() ? (int64_t)wall_us - offset_us_ : (int64_t)wall_us;
        const uint64_t now = t > 0 ? (uint64_t)t : 0;
        return deadline_us <= now ? 0 : deadline_us - now;
    }
    if (deadline_us <= t_us_) {
        return 0;
    }
    const uint64_t bound = last_sync_wall_us_ + timeout_us_;
    return bound <= wall_us ? 0 : bound - wall_us;
}

} // namespace og::drivesim
