// og-plant - the hardware-in-the-loop drive simulator: the three CiA 402 servo drives (nodes 1, 2,
// 3 = x, y, z) and the Orthoglide behind them, on a (virtual) CAN bus, with the calibration's dial
// indicator as node 0x20 ([indicator] of the plant file; docs/drive-sim.md).
//
//   og-plant --can IFACE [--plant F] [--store FILE] [--log-frames] [--rt PRIO]
//            [--sync-loss-periods N] [--clock realtime|bus] [--bus-timeout-ms MS] [--quiet]
//   og-plant --write-eds FILE        (FILE "-": standard output)
//   og-plant --write-indicator-eds FILE
//
// The loop: wait for a frame until the bus logic's next deadline, hand it over with the time
// read when the wait ended (CLOCK_MONOTONIC), send what the logic returns in one batch, run the
// logic's timers. Drive state changes and EMCYs are reported on stderr (unless --quiet), frames
// on stdout with --log-frames.
// --clock bus (lockstep with og-firmware --clock bus): the drives' time advances one period per
// SYNC, frozen between SYNCs, so every timer of theirs counts in the controller's clock; after
// --bus-timeout-ms (3000) of wall time without SYNC it runs on the wall clock again, and the
// SYNC watchdog (--sync-loss-periods) stops the drives (sim_plant/bus_clock.hpp).
// SIGINT and SIGTERM end it cleanly. Exit status: 0 after a signal (or --write-*eds), 1 on an
// error, 2 on a usage error.
#include <algorithm>
#include <array>
#include <cerrno>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <exception>
#include <limits>
#include <memory>
#include <string>

#include "hal/linux/can_socket.h"
#include "hal/linux/periodic.h"
#include "sim_plant/bus_clock.hpp"
#include "sim_plant/drive_bus.hpp"
#include "sim_plant/drive_od.hpp"
#include "sim_plant/plant_config.hpp"

namespace {

using og::drivesim::BusClock;
using og::drivesim::DriveBus;
using og::drivesim::TxBuf;

const char kUsage[] =
    "usage: og-plant --can IFACE [--plant F] [--store FILE] [--log-frames] [--rt PRIO]\n"
    "                [--sync-loss-periods N] [--clock realtime|bus] [--bus-timeout-ms MS]\n"
    "                [--quiet]\n"
    "       og-plant --write-eds FILE\n"
    "       og-plant --write-indicator-eds FILE\n";

// Longest wait for a frame when no deadline is nearer (the stop flag is checked meanwhile).
constexpr int kMaxWaitUs = 100000;

struct Options {
    const char *can = nullptr;
    const char *plant = nullptr;
    const char *store = nullptr;
    const char *write_eds = nullptr;
    const char *write_indicator_eds = nullptr;
    bool log_frames = false;
    bool quiet = false;
    int rt_priority = 0;
    int sync_loss_periods = 3;
    bool bus_clock = false;
    int bus_timeout_ms = 3000;
};

int usage_error(const char *msg)
{
    std::fprintf(stderr, "og-plant: %s\n%s", msg, kUsage);
    return 2;
}

int error(const std::string &msg)
{
    std::fprintf(stderr, "og-plant: %s\n", msg.c_str());
    return 1;
}

uint64_t mono_us()
{
    return (uint64_t)(hal_periodic_now_ns() / 1000);
}

void log_frame(uint64_t t_us, const char *dir, const og_co_frame &f)
{
    char line[96];
    int n = std::snprintf(line, sizeof line, "%llu.%06llu %s %03X [%u]",
                          (unsigned long long)(t_us / 1000000),
                          (unsigned long long)(t_us % 1000000), dir, (unsigned)f.id, f.len);
    for (unsigned i = 0; i < f.len && i < 8 && n > 0 && n < (int)sizeof line - 4; i++) {
        n += std::snprintf(line + n, sizeof line - (std::size_t)n, " %02X", f.data[i]);
    }
    std::puts(line);
}

// Drive state changes since the last call, and the EMCYs in out, on stderr.
struct Reporter {
    std::array<og::drivesim::DsState, DriveBus::kAxes> state{};
    uint64_t t0_us = 0;

    void report(const DriveBus &bus, const TxBuf &out, uint64_t now_us)
    {
        const double t_s = (double)(now_us - t0_us) * 1e-6;
        for (int i = 0; i < DriveBus::kAxes; i++) {
            const og::drivesim::DsState s = bus.node(i).state();
            if (s != state[(std::size_t)i]) {
                std::fprintf(stderr, "og-plant: %.3f s: node %d: %s -> %s\n", t_s, i + 1,
                             og::drivesim::to_string(state[(std::size_t)i]),
                             og::drivesim::to_string(s));
                state[(std::size_t)i] = s;
            }
        }
        for (std::size_t k = 0; k < out.n; k++) {
            const og_co_frame &f = out.frame[k];
            if (f.id > 0x080 && f.id <= 0x0FF && f.len == 8) {
                std::fprintf(stderr, "og-plant: %.3f s: node %u: EMCY %04X register %02X [%02X]\n",
                             t_s, (unsigned)(f.id - 0x080), f.data[0] | (f.data[1] << 8), f.data[2],
                             f.data[3]);
            }
        }
    }
};

int write_eds(const char *path, const std::string &eds)
{
    if (std::strcmp(path, "-") == 0) {
        return std::fwrite(eds.data(), 1, eds.size(), stdout) == eds.size() ? 0 : 1;
    }
    std::FILE *f = std::fopen(path, "w");
    if (f == nullptr) {
        return error(std::string(path) + ": " + std::strerror(errno));
    }
    const bool ok = std::fwrite(eds.data(), 1, eds.size(), f) == eds.size();
    if (std::fclose(f) != 0 || !ok) {
        return error(std::string(path) + ": write failed");
    }
    return 0;
}

// Send what the logic produced, in one batch (sendmmsg); -errno on a failure other than a full
// queue (the frames that found it full are counted in dropped).
int flush(hal_can *can, TxBuf &out, bool log, uint64_t now_us, uint64_t *dropped)
{
    int rc = 0;
    if (out.n > 0) {
        const int r = hal_can_send_batch(can, out.frame.data(), out.n);
        if (r == -ENOBUFS) {
            *dropped += out.n;
        } else if (r < 0) {
            rc = r;
        } else if ((std::size_t)r < out.n) {
            *dropped += out.n - (std::size_t)r;
        }
    }
    if (log) {
        for (std::size_t i = 0; i < out.n; i++) {
            log_frame(now_us, "tx", out.frame[i]);
        }
    }
    out.clear();
    return rc;
}

int run(const Options &o)
{
    og::plant::PlantParams params;
    std::unique_ptr<og::drivesim::Storage> store;
    try {
        if (o.plant != nullptr) {
            params = og::plant::load_plant_config(o.plant);
        }
        if (o.store != nullptr) {
            store = std::make_unique<og::drivesim::FileStorage>(o.store);
        } else {
            store = std::make_unique<og::drivesim::MemoryStorage>();
        }
    } catch (const std::exception &e) {
        return error(e.what());
    }

    hal_can can;
    int rc = hal_can_open(&can, o.can);
    if (rc == -ENODEV) {
        return error(std::string(o.can) + ": no such device");
    }
    if (rc < 0) {
        return error(std::string(o.can) + ": " + std::strerror(-rc));
    }
    hal_periodic_catch_signals();
    hal_periodic_rt_info rt{};
    (void)hal_periodic_rt(o.rt_priority, o.rt_priority > 0, &rt);
    if (o.log_frames) {
        std::setvbuf(stdout, nullptr, _IOFBF, 1 << 16); // flushed when full and at exit
    }

    int exit_code = 0;
    uint64_t dropped = 0, error_frames = 0;
    try {
        og::drivesim::DriveParams drive;
        drive.sync_loss_periods = (uint32_t)o.sync_loss_periods;
        DriveBus bus(params, store.get(), drive);
        TxBuf out;
        uint64_t now = mono_us();
        Reporter rep;
        rep.t0_us = now;
        bus.start(now, out);
        for (int i = 0; i < DriveBus::kAxes; i++) {
            rep.state[(std::size_t)i] = bus.node(i).state();
        }
        std::string indicator = "no indicator";
        if (const og::drivesim::IndicatorNode *ind = bus.indicator()) {
            indicator = "indicator " + std::to_string(ind->node_id());
        }
        std::fprintf(stderr, "og-plant: %s: drives 1 2 3 (x y z) and %s up, plant %s, store %s\n",
                     o.can, indicator.c_str(), o.plant != nullptr ? o.plant : "(defaults)",
                     o.store != nullptr ? o.store : "(memory)");
        rc = flush(&can, out, o.log_frames, now, &dropped);
        // The clock is read once per wake-up (the fewer system calls, the better inside
        // User-Mode Linux). wall is the wall clock, now the drives' time (the wall clock, or the
        // bus clock of a lockstep run).
        BusClock clock(o.bus_clock ? (uint64_t)o.bus_timeout_ms * 1000u : 0u);
        uint64_t wall = now, clock_reads = 0;
        while (rc == 0 && !hal_periodic_stop_requested()) {
            const uint64_t wait =
                std::min<uint64_t>(clock.wait_us(bus.next_deadline_us(), wall), kMaxWaitUs);
            og_co_frame f;
            // Frames already in the HAL's ring come without a wait and keep the last reading
            // of the clock; a frame that ends a wait reads it once (the drives' timers need no
            // finer time than the wake-up, and a kernel timestamp costs three readings).
            const bool queued = hal_can_recv_pending(&can) > 0;
            const int r = hal_can_recv(&can, &f, (int)wait, nullptr);
            if (r == -EINTR) {
                continue;
            }
            if (r < 0) {
                rc = r;
                break;
            }
            if (r == 1) {
                if (!queued) {
                    wall = std::max(wall, mono_us());
                    clock_reads++;
                }
                if ((f.flags & OG_CO_FLAG_ERR) != 0) {
                    error_frames++;
                    now = std::max(now, clock.idle(wall));
                } else {
                    const bool sync = bus.node(0).is_sync(f) && f.len <= 1;
                    now = std::max(now, clock.frame(wall, sync, bus.period_us()));
                    if (o.log_frames) {
                        log_frame(wall, "rx", f);
                    }
                    bus.rx(f, now, out);
                }
            } else {
                wall = std::max(wall, mono_us());
                clock_reads++;
                now = std::max(now, clock.idle(wall));
            }
            bus.tick(now, out);
            if (!o.quiet) {
                rep.report(bus, out, now);
            }
            rc = flush(&can, out, o.log_frames, wall, &dropped);
        }
        const og::drivesim::BusStats &s = bus.stats();
        const double cpu_s = hal_periodic_cpu_s();
        std::fprintf(stderr,
                     "og-plant: %llu SYNC, %llu lockstep and %llu free-running periods, late "
                     "RPDO %u %u %u, %llu plant failures, %llu frames dropped, %llu error "
                     "frames, %.2f s CPU (%.0f us per SYNC), %.2f CAN system calls and %.2f clock "
                     "readings per SYNC, %s clock%s\n",
                     (unsigned long long)s.syncs, (unsigned long long)s.lockstep_steps,
                     (unsigned long long)s.free_steps, bus.node(0).late_rpdo(),
                     bus.node(1).late_rpdo(), bus.node(2).late_rpdo(),
                     (unsigned long long)s.plant_failures, (unsigned long long)dropped,
                     (unsigned long long)error_frames, cpu_s,
                     s.syncs ? cpu_s * 1e6 / (double)s.syncs : 0.0,
                     s.syncs ? (double)can.status.syscalls / (double)s.syncs : 0.0,
                     s.syncs ? (double)(can.status.clock_reads + clock_reads) / (double)s.syncs
                             : 0.0,
                     o.bus_clock ? "bus" : "wall",
                     o.bus_clock ? (", " + std::to_string(clock.unlocks()) +
                                    " fall-backs on the wall clock").c_str()
                                 : "");
    } catch (const std::exception &e) {
        exit_code = error(e.what());
    }
    if (rc < 0 && exit_code == 0) {
        exit_code = error(std::string(o.can) + ": " + std::strerror(-rc));
    }
    hal_can_close(&can);
    return exit_code;
}

} // namespace

int main(int argc, char **argv)
{
    Options o;
    for (int i = 1; i < argc; i++) {
        const std::string a = argv[i];
        const bool has_value = i + 1 < argc;
        if (a == "--can" && has_value) {
            o.can = argv[++i];
        } else if (a == "--plant" && has_value) {
            o.plant = argv[++i];
        } else if (a == "--store" && has_value) {
            o.store = argv[++i];
        } else if (a == "--write-eds" && has_value) {
            o.write_eds = argv[++i];
        } else if (a == "--write-indicator-eds" && has_value) {
            o.write_indicator_eds = argv[++i];
        } else if (a == "--rt" && has_value) {
            char *end = nullptr;
            const long p = std::strtol(argv[++i], &end, 10);
            if (*end != '\0' || p < 0 || p > 99) {
                return usage_error("--rt takes a priority 0..99");
            }
            o.rt_priority = (int)p;
        } else if (a == "--sync-loss-periods" && has_value) {
            char *end = nullptr;
            const long n = std::strtol(argv[++i], &end, 10);
            if (*end != '\0' || n < 1 || n > 1000) {
                return usage_error("--sync-loss-periods takes a count 1..1000");
            }
            o.sync_loss_periods = (int)n;
        } else if (a == "--clock" && has_value) {
            const std::string v = argv[++i];
            if (v != "bus" && v != "realtime") {
                return usage_error(("--clock '" + v + "' must be realtime or bus").c_str());
            }
            o.bus_clock = v == "bus";
        } else if (a == "--bus-timeout-ms" && has_value) {
            char *end = nullptr;
            const long n = std::strtol(argv[++i], &end, 10);
            if (*end != '\0' || n < 1 || n > 600000) {
                return usage_error("--bus-timeout-ms takes a count of ms 1..600000");
            }
            o.bus_timeout_ms = (int)n;
        } else if (a == "--log-frames") {
            o.log_frames = true;
        } else if (a == "--quiet") {
            o.quiet = true;
        } else if (a == "-h" || a == "--help") {
            std::fputs(kUsage, stdout);
            return 0;
        } else {
            return usage_error(("unknown or incomplete argument '" + a + "'").c_str());
        }
    }
    if (o.write_eds != nullptr || o.write_indicator_eds != nullptr) {
        int rc = 0;
        if (o.write_eds != nullptr) {
            rc = write_eds(o.write_eds, og::drivesim::DriveOd::eds());
        }
        if (rc == 0 && o.write_indicator_eds != nullptr) {
            rc = write_eds(o.write_indicator_eds, og::drivesim::IndicatorNode::eds());
        }
        return rc;
    }
    if (o.can == nullptr) {
        return usage_error("--can IFACE is required");
    }
    return run(o);
}
