// co_slave.hpp - the CiA 301 slave parts shared by og-plant's nodes (the CiA 402 drives and the
// dial indicator, docs/drive-sim.md): the output frame buffer, the NMT states, and the SDO
// server (expedited and segmented transfers, toggle, timeout, abort codes) over an object
// dictionary table. Pure logic: frames in, frames out, time passed in; nothing allocated.
//
//   SdoServer sdo(node_id, timeout_us);
//   sdo.request(frame_0x600_plus_n, od, node, now_us, out); // node: the SdoObjects behind it
//   sdo.tick(now_us, out);                                   // the segmented-transfer timeout
#ifndef OG_CO_SLAVE_HPP
#define OG_CO_SLAVE_HPP

#include <array>
#include <cstddef>
#include <cstdint>

#include "firmware/co_frame.h"
#include "sim_plant/drive_od.hpp"

namespace og::drivesim {

constexpr uint32_t kCobNmt = 0x000;
constexpr uint32_t kCobSdoTx = 0x580;
constexpr uint32_t kCobSdoRx = 0x600;
constexpr uint32_t kCobHeartbeat = 0x700;

// Frames produced by one call, in order; the caller sends frame[0..n-1], then clears.
struct TxBuf {
    static constexpr std::size_t kCap = 64;
    std::array<og_co_frame, kCap> frame{};
    std::size_t n = 0;
    uint32_t dropped = 0; // frames refused because the buffer was full

    void push(const og_co_frame &f);
    void clear()
    {
        n = 0;
    }
};

// A data frame of len (0..8) bytes.
og_co_frame co_frame(uint32_t id, uint8_t len, const uint8_t *data);

// NMT states, as the heartbeat encodes them.
enum class NmtState : uint8_t {
    initialising = 0x00,
    stopped = 0x04,
    operational = 0x05,
    pre_operational = 0x7F,
};

// The node behind an SDO server: the value of an upload, the effects of a download.
class SdoObjects
{
  public:
    // Before slot is uploaded: bring its value in the dictionary up to date; 0 or an abort code
    // (the upload is then refused with it).
    virtual uint32_t sdo_refresh(int slot, uint64_t now_us) = 0;
    // A download that passed the dictionary's checks (access, length, limits): write it with its
    // side effects; 0 or an abort code.
    virtual uint32_t sdo_write(int slot, int64_t value, uint64_t now_us, TxBuf &out) = 0;

  protected:
    ~SdoObjects() = default;
};

// The SDO server of one node: one transfer at a time (a new initiate replaces it), a server
// timeout between segments. Holds no reference: the dictionary and the node are passed to each
// call, so a node holding one stays copyable.
// The heartbeat producer of a node (0x1017, ms): one frame each period while the node is not
// initialising; a tick that comes late sends one frame and restarts the period from then (no
// burst of catch-up frames).
class HeartbeatProducer
{
  public:
    // Start a period at now_us (power on, reset, a new 0x1017).
    void restart(uint64_t now_us, uint64_t period_ms)
    {
        next_us_ = now_us + period_ms * 1000u;
    }
    // Send node's heartbeat in state when due; period_ms 0 is off.
    void tick(uint8_t node, NmtState state, uint64_t period_ms, uint64_t now_us, TxBuf &out);
    // When the next frame is due (UINT64_MAX when off or initialising).
    uint64_t next_us(NmtState state, uint64_t period_ms) const;

  private:
    uint64_t next_us_ = 0;
};

class SdoServer
{
  public:
    static constexpr std::size_t kBuf = DriveOd::kMaxText;

    SdoServer(uint8_t node_id, uint32_t timeout_us) : id_(node_id), timeout_us_(timeout_us)
    {
    }

    // A request frame (COB-ID 0x600 + node id, 8 bytes; others are ignored): the response or
    // abort goes to out.
    void request(const og_co_frame &f, const DriveOd &od, SdoObjects &node, uint64_t now_us,
                 TxBuf &out);

    // A segmented transfer idle for the timeout is aborted (0x05040000).
    void tick(uint64_t now_us, TxBuf &out);

    // When tick has something to do (UINT64_MAX: no transfer in progress).
    uint64_t next_deadline_us() const;

    // Forget any transfer in progress (NMT reset).
    void reset();

    bool busy() const
    {
        return mode_ != Mode::idle;
    }

  private:
    enum class Mode : uint8_t { idle, download, upload };

    void send(const uint8_t d[8], TxBuf &out) const;
    void abort(uint16_t index, uint8_t sub, uint32_t code, TxBuf &out);
    uint32_t download(const DriveOd &od, SdoObjects &node, uint16_t index, uint8_t sub,
                      const uint8_t *data, std::size_t len, uint64_t now_us, TxBuf &out);

    uint8_t id_;
    uint32_t timeout_us_;
    Mode mode_ = Mode::idle;
    uint16_t index_ = 0;
    uint8_t sub_ = 0;
    bool toggle_ = false;
    bool size_known_ = false;
    std::size_t size_ = 0;
    std::size_t pos_ = 0;
    std::array<uint8_t, kBuf> buf_{};
    uint64_t t_us_ = 0;
};

// 0 when index:sub exists (*slot set), else 0x06020000 (no object) or 0x06090011 (no sub-index).
uint32_t sdo_check_access(const DriveOd &od, uint16_t index, uint8_t sub, int *slot);

} // namespace og::drivesim

#endif
