// co_slave.cpp - the SDO server state machine and the frame helpers of og-plant's nodes.
#include "sim_plant/co_slave.hpp"

#include <algorithm>
#include <cstring>
#include <limits>

namespace og::drivesim {

namespace {

uint64_t elapsed_us(uint64_t now_us, uint64_t since_us)
{
    return now_us > since_us ? now_us - since_us : 0;
}

} // namespace

void TxBuf::push(const og_co_frame &f)
{
    if (n >= kCap) {
        dropped++;
        return;
    }
    frame[n++] = f;
}

og_co_frame co_frame(uint32_t id, uint8_t len, const uint8_t *data)
{
    og_co_frame f{};
    f.id = id;
    f.len = len;
    if (len > 0) {
        std::memcpy(f.data, data, len);
    }
    return f;
}

void HeartbeatProducer::tick(uint8_t node, NmtState state, uint64_t period_ms, uint64_t now_us,
                             TxBuf &out)
{
    const uint64_t period_us = period_ms * 1000u;
    if (period_us == 0 || state == NmtState::initialising || now_us < next_us_) {
        return;
    }
    const uint8_t byte = (uint8_t)state;
    out.push(co_frame(kCobHeartbeat + node, 1, &byte));
    next_us_ += period_us;
    if (next_us_ <= now_us) {
        next_us_ = now_us + period_us;
    }
}

uint64_t HeartbeatProducer::next_us(NmtState state, uint64_t period_ms) const
{
    if (period_ms == 0 || state == NmtState::initialising) {
        return std::numeric_limits<uint64_t>::max();
    }
    return next_us_;
}

uint32_t sdo_check_access(const DriveOd &od, uint16_t index, uint8_t sub, int *slot)
{
    if (!od.has_index(index)) {
        return kAbortNoObject;
    }
    *slot = od.find(index, sub);
    return *slot < 0 ? kAbortNoSub : 0;
}

void SdoServer::send(const uint8_t d[8], TxBuf &out) const
{
    out.push(co_frame(kCobSdoTx + id_, 8, d));
}

void SdoServer::abort(uint16_t index, uint8_t sub, uint32_t code, TxBuf &out)
{
    const uint8_t d[8] = {
        0x80,          (uint8_t)index,       (uint8_t)(index >> 8), sub,
        (uint8_t)code, (uint8_t)(code >> 8), (uint8_t)(code >> 16), (uint8_t)(code >> 24)};
    send(d, out);
    mode_ = Mode::idle;
}

void SdoServer::reset()
{
    mode_ = Mode::idle;
    toggle_ = false;
    pos_ = size_ = 0;
}

uint32_t SdoServer::download(const DriveOd &od, SdoObjects &node, uint16_t index, uint8_t sub,
                             const uint8_t *data, std::size_t len, uint64_t now_us, TxBuf &out)
{
    int slot = -1;
    uint32_t abort_code = sdo_check_access(od, index, sub, &slot);
    int64_t value = 0;
    if (abort_code == 0) {
        abort_code = od.check_write(slot, data, len, &value);
    }
    if (abort_code == 0) {
        abort_code = node.sdo_write(slot, value, now_us, out);
    }
    return abort_code;
}

void SdoServer::request(const og_co_frame &f, const DriveOd &od, SdoObjects &node,
                        uint64_t now_us, TxBuf &out)
{
    if (f.id != kCobSdoRx + id_ || f.len != 8) {
        return;
    }
    const uint8_t *d = f.data;
    const uint8_t cs = (uint8_t)(d[0] >> 5);
    const uint16_t index = (uint16_t)(d[1] | (d[2] << 8));
    const uint8_t sub = d[3];
    uint8_t r[8] = {0};
    switch (cs) {
    case 1: { // initiate download
        mode_ = Mode::idle;
        int slot = -1;
        uint32_t abort_code = sdo_check_access(od, index, sub, &slot);
        const bool expedited = (d[0] & 0x02) != 0, sized = (d[0] & 0x01) != 0;
        if (abort_code == 0 && expedited) {
            const std::size_t len = sized ? 4u - ((d[0] >> 2) & 3u) : od.value_size(slot);
            abort_code = download(od, node, index, sub, d + 4, len, now_us, out);
        } else if (abort_code == 0) {
            const EntryInfo &e = od.info(slot);
            const uint32_t size = (uint32_t)d[4] | ((uint32_t)d[5] << 8) | ((uint32_t)d[6] << 16) |
                                  ((uint32_t)d[7] << 24);
            if (e.access == Access::ro || e.access == Access::constant) {
                abort_code = kAbortReadOnly;
            } else if (sized && size != type_size(e.type)) {
                abort_code = kAbortLength;
            } else {
                reset();
                mode_ = Mode::download;
                index_ = index;
                sub_ = sub;
                size_known_ = sized;
                size_ = size;
                t_us_ = now_us;
            }
        }
        if (abort_code != 0) {
            abort(index, sub, abort_code, out);
            return;
        }
        r[0] = 0x60;
        std::memcpy(r + 1, d + 1, 3);
        send(r, out);
        return;
    }
    case 0: { // download segment
        if (mode_ != Mode::download) {
            abort(index_, sub_, kAbortCommand, out);
            return;
        }
        const bool toggle = (d[0] & 0x10) != 0;
        if (toggle != toggle_) {
            abort(index_, sub_, kAbortToggle, out);
            return;
        }
        const std::size_t k = 7u - ((d[0] >> 1) & 7u);
        const bool last = (d[0] & 0x01) != 0;
        if (pos_ + k > buf_.size()) {
            abort(index_, sub_, kAbortLength, out);
            return;
        }
        std::memcpy(buf_.data() + pos_, d + 1, k);
        pos_ += k;
        if (last) {
            uint32_t abort_code = size_known_ && pos_ != size_ ? kAbortLength : 0;
            if (abort_code == 0) {
                abort_code = download(od, node, index_, sub_, buf_.data(), pos_, now_us, out);
            }
            if (abort_code != 0) {
                abort(index_, sub_, abort_code, out);
                return;
            }
            mode_ = Mode::idle;
        }
        r[0] = (uint8_t)(0x20 | (toggle ? 0x10 : 0));
        send(r, out);
        toggle_ = !toggle_;
        t_us_ = now_us;
        return;
    }
    case 2: { // initiate upload
        mode_ = Mode::idle;
        int slot = -1;
        uint32_t abort_code = sdo_check_access(od, index, sub, &slot);
        std::size_t len = 0;
        if (abort_code == 0) {
            abort_code = node.sdo_refresh(slot, now_us);
        }
        if (abort_code == 0) {
            abort_code = od.read(slot, buf_.data(), buf_.size(), &len);
        }
        if (abort_code != 0) {
            abort(index, sub, abort_code, out);
            return;
        }
        std::memcpy(r + 1, d + 1, 3);
        if (len >= 1 && len <= 4) {
            r[0] = (uint8_t)(0x43 | ((4 - len) << 2));
            std::memcpy(r + 4, buf_.data(), len);
        } else {
            r[0] = 0x41;
            r[4] = (uint8_t)len;
            r[5] = (uint8_t)(len >> 8);
            mode_ = Mode::upload;
            index_ = index;
            sub_ = sub;
            toggle_ = false;
            size_ = len;
            pos_ = 0;
            t_us_ = now_us;
        }
        send(r, out);
        return;
    }
    case 3: { // upload segment
        if (mode_ != Mode::upload) {
            abort(index_, sub_, kAbortCommand, out);
            return;
        }
        const bool toggle = (d[0] & 0x10) != 0;
        if (toggle != toggle_) {
            abort(index_, sub_, kAbortToggle, out);
            return;
        }
        const std::size_t k = std::min<std::size_t>(7, size_ - pos_);
        const bool last = pos_ + k == size_;
        r[0] = (uint8_t)((toggle ? 0x10 : 0) | ((7 - k) << 1) | (last ? 1 : 0));
        std::memcpy(r + 1, buf_.data() + pos_, k);
        pos_ += k;
        toggle_ = !toggle_;
        t_us_ = now_us;
        if (last) {
            mode_ = Mode::idle;
        }
        send(r, out);
        return;
    }
    case 4: // abort from the client: no answer
        mode_ = Mode::idle;
        return;
    default: // block transfers and reserved specifiers
        abort(index, sub, kAbortCommand, out);
        return;
    }
}

void SdoServer::tick(uint64_t now_us, TxBuf &out)
{
    if (mode_ != Mode::idle && elapsed_us(now_us, t_us_) >= timeout_us_) {
        abort(index_, sub_, kAbortTimeout, out);
    }
}

uint64_t SdoServer::next_deadline_us() const
{
    if (mode_ == Mode::idle) {
        return std::numeric_limits<uint64_t>::max();
    }
    return t_us_ + timeout_us_;
}

} // namespace og::drivesim
