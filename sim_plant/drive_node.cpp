// drive_node.cpp - one simulated CiA 402 drive: CiA 301 slave, CiA 402 state machine, stop loop.
#include "sim_plant/drive_node.hpp"

#include <algorithm>
#include <cmath>
#include <cstring>
#include <limits>

namespace og::drivesim {

namespace {

constexpr uint32_t kCobInvalid = 0x80000000u;
constexpr uint32_t kCobExtended = 0x20000000u;
constexpr uint32_t kCobReservedBits = 0x1FFFF800u; // 29-bit part of an 11-bit identifier
constexpr uint32_t kCobSyncGenerate = 0x40000000u;

constexpr int64_t kSignatureSave = 0x65766173; // "save"
constexpr int64_t kSignatureLoad = 0x64616F6C; // "load"

constexpr uint8_t kRegGeneric = 0x01;
constexpr uint8_t kRegCommunication = 0x10;
constexpr uint8_t kRegManufacturer = 0x80;

constexpr int8_t kModeCst = 10;

// CiA 301 restricted CAN-IDs: a PDO may not use them.
bool restricted_cob(uint32_t id)
{
    return id <= 0x07F || (id >= 0x101 && id <= 0x180) || (id >= 0x581 && id <= 0x5FF) ||
           (id >= 0x601 && id <= 0x67F) || (id >= 0x6E0 && id <= 0x6FF) || id >= 0x701;
}

uint64_t elapsed_us(uint64_t now_us, uint64_t since_us)
{
    return now_us > since_us ? now_us - since_us : 0;
}

// Controlword commands (CiA 402 table, bit 7 handled apart).
enum class Command { disable_voltage, quick_stop, shutdown, switch_on, enable_operation };

Command decode(uint16_t cw)
{
    if ((cw & 0x02) == 0) {
        return Command::disable_voltage;
    }
    if ((cw & 0x04) == 0) {
        return Command::quick_stop;
    }
    if ((cw & 0x01) == 0) {
        return Command::shutdown;
    }
    return (cw & 0x08) == 0 ? Command::switch_on : Command::enable_operation;
}

int64_t clamp_i64(int64_t v, int64_t lo, int64_t hi)
{
    return v < lo ? lo : (v > hi ? hi : v);
}

} // namespace

const char *to_string(DsState s)
{
    switch (s) {
    case DsState::not_ready_to_switch_on:
        return "not ready to switch on";
    case DsState::switch_on_disabled:
        return "switch on disabled";
    case DsState::ready_to_switch_on:
        return "ready to switch on";
    case DsState::switched_on:
        return "switched on";
    case DsState::operation_enabled:
        return "operation enabled";
    case DsState::quick_stop_active:
        return "quick stop active";
    case DsState::fault_reaction_active:
        return "fault reaction active";
    case DsState::fault:
        return "fault";
    }
    return "?";
}

DriveNode::DriveNode(uint8_t node_id, const DriveParams &params, Storage *store)
    : id_(node_id), params_(params), store_(store), od_(node_id),
      sdo_(node_id, params.sdo_timeout_us)
{
    const uint16_t comm[kNumPdo] = {0x1400, 0x1401, 0x1800, 0x1801};
    for (int i = 0; i < kNumPdo; i++) {
        pdo_[(std::size_t)i].tpdo = i >= 2;
        pdo_[(std::size_t)i].comm_index = comm[i];
        pdo_[(std::size_t)i].map_index = (uint16_t)(comm[i] + 0x200);
    }
    slot_statusword_ = od_.find(0x6041, 0);
    slot_error_register_ = od_.find(0x1001, 0);
    slot_error_code_ = od_.find(0x603F, 0);
    slot_period_ = od_.find(0x1006, 0);
    slot_target_torque_ = od_.find(0x6071, 0);
    slot_max_torque_ = od_.find(0x6072, 0);
    slot_torque_actual_ = od_.find(0x6077, 0);
    slot_position_ = od_.find(0x6064, 0);
    slot_velocity_ = od_.find(0x606C, 0);
    slot_home_offset_ = od_.find(0x607C, 0);
    slot_mode_display_ = od_.find(0x6061, 0);
    slot_late_ = od_.find(0x2000, 1);
    slot_syncs_ = od_.find(0x2000, 2);
    for (std::size_t i = 0; i < kNumPdo; i++) {
        refresh_pdo((int)i);
    }
    update_statusword();
}

// ---- NMT ------------------------------------------------------------------------------------

void DriveNode::power_on(uint64_t now_us, TxBuf &out)
{
    reset(true, true, now_us, out);
}

// Reset node (application too) or reset communication: the areas back to the saved image or
// the defaults, boot-up, pre-operational.
void DriveNode::reset(bool communication, bool application, uint64_t now_us, TxBuf &out)
{
    od_.reset_defaults(communication, application);
    if (store_ != nullptr) {
        if (std::optional<std::string> image = store_->load(id_)) {
            od_.load_image(*image, communication, application);
        }
    }
    nmt_ = NmtState::initialising;
    sdo_.reset();
    for (int i = 0; i < kNumPdo; i++) {
        refresh_pdo(i);
    }
    hb_armed_ = hb_lost_ = false;
    hb_.restart(now_us, (uint64_t)od_.get(0x1017, 0));
    sync_armed_ = sync_lost_ = sync_reported_ = false;
    errors_ = 0;
    plant_error_ = false;
    od_.set(slot_error_register_, 0);
    od_.set(slot_error_code_, 0);
    if (application) {
        ds_ = DsState::not_ready_to_switch_on;
        stopping_ = false;
        law_ = StopLaw{};
        cw_prev_ = 0;
        od_.set(slot_mode_display_, od_.get(0x6060, 0));
        od_.set(0x6076, 0, std::llround(params_.rated_force_n * 1000.0));
        od_.set(slot_late_, late_rpdo_ = 0);
        od_.set(slot_syncs_, sync_count_ = 0);
        // Transition 1: self-test done, the drive waits in Switch on disabled.
        enter(DsState::switch_on_disabled);
    }
    set_feedback(raw_position_inc_, (int32_t)od_.get(slot_velocity_));
    const uint8_t bootup = 0;
    out.push(co_frame(kCobHeartbeat + id_, 1, &bootup));
    set_nmt(NmtState::pre_operational);
    update_statusword();
}

void DriveNode::set_nmt(NmtState s)
{
    if (s == nmt_) {
        return;
    }
    // PDO traffic restarts from scratch in and out of operational; the watchdog with it.
    for (int i = 0; i < kNumPdo; i++) {
        refresh_pdo(i);
    }
    sync_armed_ = false;
    sync_lost_ = sync_reported_ = false;
    nmt_ = s;
}

void DriveNode::nmt_command(uint8_t cmd, uint64_t now_us, TxBuf &out)
{
    const bool was_operational = nmt_ == NmtState::operational;
    switch (cmd) {
    case 0x01:
        set_nmt(NmtState::operational);
        break;
    case 0x02:
        set_nmt(NmtState::stopped);
        break;
    case 0x80:
        set_nmt(NmtState::pre_operational);
        break;
    case 0x81:
        reset(true, true, now_us, out);
        return;
    case 0x82:
        reset(true, false, now_us, out);
        break;
    default:
        return;
    }
    // CiA 402 0x6007: NMT stopped, reset communication, and leaving operational (the RPDOs
    // stop) while enabled run the abort connection reaction.
    if (cmd != 0x01 && (was_operational || cmd == 0x02 || cmd == 0x82) &&
        ds_ == DsState::operation_enabled) {
        if (od_.get(0x6007, 0) == 1) {
            raise_error(kEmcyCommunication, kRegCommunication, 2, out);
        }
        abort_connection();
    }
}

// ---- frames in ------------------------------------------------------------------------------

bool DriveNode::is_sync(const og_co_frame &f) const
{
    return (f.flags & (OG_CO_FLAG_RTR | OG_CO_FLAG_ERR)) == 0 &&
           f.id == ((uint32_t)od_.get(0x1005, 0) & 0x7FFu);
}

void DriveNode::rx(const og_co_frame &f, uint64_t now_us, TxBuf &out)
{
    if ((f.flags & (OG_CO_FLAG_RTR | OG_CO_FLAG_ERR)) != 0) {
        return;
    }
    const bool sdo_ok = nmt_ == NmtState::pre_operational || nmt_ == NmtState::operational;
    if (f.id == kCobNmt) {
        if (f.len == 2 && (f.data[1] == 0 || f.data[1] == id_)) {
            nmt_command(f.data[0], now_us, out);
        }
    } else if (f.id == kCobSdoRx + id_) {
        if (sdo_ok) {
            sdo_.request(f, od_, *this, now_us, out);
        }
    } else if (f.id > kCobHeartbeat && f.id <= kCobHeartbeat + 0x7F) {
        if (f.len == 1) {
            heartbeat_rx((uint8_t)(f.id - kCobHeartbeat), now_us);
        }
    } else if (nmt_ == NmtState::operational) {
        for (int i = 0; i < 2; i++) {
            if (pdo_[(std::size_t)i].valid && pdo_[(std::size_t)i].cob == f.id) {
                rpdo_rx(i, f, now_us, out);
            }
        }
    }
    service_tpdos(now_us, out);
}

// ---- SDO server (co_slave.cpp) -----------------------------------------------------------------

uint32_t DriveNode::sdo_refresh(int slot, uint64_t now_us)
{
    (void)slot;
    (void)now_us;
    return 0; // every value is kept up to date as it changes
}

uint32_t DriveNode::sdo_write(int slot, int64_t value, uint64_t now_us, TxBuf &out)
{
    return write(slot, value, now_us, out);
}

// ---- object writes ----------------------------------------------------------------------------

int DriveNode::pdo_of(uint16_t index, bool *comm) const
{
    for (int i = 0; i < kNumPdo; i++) {
        if (index == pdo_[(std::size_t)i].comm_index || index == pdo_[(std::size_t)i].map_index) {
            *comm = index == pdo_[(std::size_t)i].comm_index;
            return i;
        }
    }
    return -1;
}

uint32_t DriveNode::check_mapping(bool tpdo, uint32_t entry, uint8_t *bytes, int *slot) const
{
    const int s = od_.find((uint16_t)(entry >> 16), (uint8_t)(entry >> 8));
    if (s < 0) {
        return kAbortNotMappable;
    }
    const EntryInfo &e = od_.info(s);
    const bool readable = e.access != Access::wo;
    const bool writable = e.access == Access::rw || e.access == Access::wo;
    const std::size_t size = type_size(e.type);
    if ((e.flags & kFlagPdo) == 0 || (tpdo ? !readable : !writable) || size == 0 ||
        (entry & 0xFFu) != size * 8) {
        return kAbortNotMappable;
    }
    *bytes = (uint8_t)size;
    *slot = s;
    return 0;
}

// CiA 301 rules for PDO parameters: the COB-ID's identifier changes only while the PDO is
// invalid (bit 31), the mapping only while the PDO is invalid and its count is 0.
uint32_t DriveNode::check_pdo_write(int pdo, bool comm, uint8_t sub, int64_t value) const
{
    const Pdo &p = pdo_[(std::size_t)pdo];
    if (comm) {
        switch (sub) {
        case 1: {
            const uint32_t v = (uint32_t)value;
            const bool valid = (v & kCobInvalid) == 0;
            const uint32_t id = v & 0x7FFu;
            if ((v & (kCobExtended | kCobReservedBits)) != 0) {
                return kAbortValue;
            }
            if (valid && p.valid && id != p.cob) {
                return kAbortValue;
            }
            return valid && restricted_cob(id) ? kAbortValue : 0;
        }
        case 2:
            return value <= 240 || value == 254 || value == 255 ? 0 : kAbortValue;
        case 3:
            return p.valid ? kAbortState : 0;
        default:
            return 0;
        }
    }
    if (p.valid) {
        return kAbortState;
    }
    if (sub == 0) {
        unsigned bits = 0;
        for (int k = 1; k <= value; k++) {
            const uint32_t entry = (uint32_t)od_.get(p.map_index, (uint8_t)k);
            uint8_t bytes = 0;
            int slot = -1;
            if (uint32_t abort = check_mapping(p.tpdo, entry, &bytes, &slot)) {
                return abort;
            }
            bits += 8u * bytes;
        }
        return bits > 64 ? kAbortPdoLength : 0;
    }
    if (od_.get(p.map_index, 0) != 0) {
        return kAbortState;
    }
    uint8_t bytes = 0;
    int slot = -1;
    return value == 0 ? 0 : check_mapping(p.tpdo, (uint32_t)value, &bytes, &slot);
}

uint32_t DriveNode::write(int slot, int64_t value, uint64_t now_us, TxBuf &out)
{
    const EntryInfo &e = od_.info(slot);
    bool comm = false;
    const int pdo = pdo_of(e.index, &comm);
    if (pdo >= 0) {
        if (uint32_t abort = check_pdo_write(pdo, comm, e.sub, value)) {
            return abort;
        }
        od_.set(slot, value);
        refresh_pdo(pdo);
        return 0;
    }
    switch (e.index) {
    case 0x1005:
        if (((uint32_t)value & (kCobSyncGenerate | kCobExtended | kCobReservedBits)) != 0) {
            return kAbortValue;
        }
        break;
    case 0x1010:
        if (value != kSignatureSave || store_ == nullptr) {
            return kAbortStore;
        }
        return store_->save(id_, od_.persistent_image()) ? 0 : kAbortStore;
    case 0x1011:
        if (value != kSignatureLoad || store_ == nullptr) {
            return kAbortStore;
        }
        return store_->clear(id_) ? 0 : kAbortStore;
    case 0x2000:
        od_.set(slot_late_, late_rpdo_ = 0);
        od_.set(slot_syncs_, sync_count_ = 0);
        return 0;
    case 0x605A:
        if (value != 0 && value != 2 && value != 6) {
            return kAbortValue;
        }
        break;
    case 0x6060: {
        const uint32_t supported = (uint32_t)od_.get(0x6502, 0);
        if (value < 1 || value > 32 || ((supported >> (value - 1)) & 1u) == 0) {
            return kAbortValue;
        }
        break;
    }
    default:
        break;
    }
    od_.set(slot, value);
    switch (e.index) {
    case 0x1016:
        hb_armed_ = hb_lost_ = false;
        break;
    case 0x1017:
        hb_.restart(now_us, (uint64_t)value);
        break;
    case 0x6040:
        controlword((uint16_t)value, out);
        break;
    case 0x6060:
        od_.set(slot_mode_display_, value);
        update_statusword();
        break;
    case 0x6071:
    case 0x6072:
        update_applied();
        break;
    case 0x607C:
        set_feedback(raw_position_inc_, (int32_t)od_.get(slot_velocity_));
        break;
    default:
        break;
    }
    return 0;
}

// ---- PDOs -------------------------------------------------------------------------------------

void DriveNode::refresh_pdo(int pdo)
{
    Pdo &p = pdo_[(std::size_t)pdo];
    const uint32_t cob = (uint32_t)od_.get(p.comm_index, 1);
    p.valid = (cob & kCobInvalid) == 0;
    p.cob = (uint16_t)(cob & 0x7FFu);
    p.type = (uint8_t)od_.get(p.comm_index, 2);
    p.inhibit_100us = p.tpdo ? (uint16_t)od_.get(p.comm_index, 3) : 0;
    p.event_ms = p.tpdo ? (uint16_t)od_.get(p.comm_index, 5) : 0;
    p.n = 0;
    p.len = 0;
    const int count = (int)od_.get(p.map_index, 0);
    for (int k = 1; k <= count; k++) {
        uint8_t bytes = 0;
        int slot = -1;
        if (check_mapping(p.tpdo, (uint32_t)od_.get(p.map_index, (uint8_t)k), &bytes, &slot) != 0) {
            break;
        }
        p.slot[p.n] = (int16_t)slot;
        p.bytes[p.n] = bytes;
        p.n++;
        p.len = (uint8_t)(p.len + bytes);
    }
    p.received = p.armed = false;
    p.missed = 0;
    p.sent = p.event = false;
    p.syncs = 0;
}

void DriveNode::rpdo_rx(int pdo, const og_co_frame &f, uint64_t now_us, TxBuf &out)
{
    Pdo &p = pdo_[(std::size_t)pdo];
    if (f.len < p.len) {
        raise_error(kEmcyPdoLength, kRegCommunication, (uint8_t)(pdo + 1), out);
        return;
    }
    if (p.type <= 240) {
        std::memcpy(p.data.data(), f.data, p.len);
        p.received = true;
    } else {
        apply_rpdo(pdo, f.data, now_us, out);
    }
}

// Write the mapped objects; a value an object refuses is dropped.
void DriveNode::apply_rpdo(int pdo, const uint8_t *data, uint64_t now_us, TxBuf &out)
{
    const Pdo &p = pdo_[(std::size_t)pdo];
    std::size_t pos = 0;
    for (std::size_t k = 0; k < p.n; k++) {
        int64_t v = 0;
        if (od_.check_write(p.slot[k], data + pos, p.bytes[k], &v) == 0) {
            (void)write(p.slot[k], v, now_us, out);
        }
        pos += p.bytes[k];
    }
}

uint8_t DriveNode::encode_tpdo(int pdo, uint8_t data[8]) const
{
    const Pdo &p = pdo_[(std::size_t)pdo];
    std::size_t pos = 0;
    for (std::size_t k = 0; k < p.n; k++) {
        const uint64_t v = (uint64_t)od_.get(p.slot[k]);
        for (std::size_t b = 0; b < p.bytes[k]; b++) {
            data[pos++] = (uint8_t)(v >> (8 * b));
        }
    }
    return p.len;
}

void DriveNode::send_tpdo(int pdo, const uint8_t data[8], uint8_t len, uint64_t now_us, TxBuf &out)
{
    Pdo &p = pdo_[(std::size_t)pdo];
    out.push(co_frame(p.cob, len, data));
    std::memcpy(p.last.data(), data, len);
    p.sent = true;
    p.sent_us = now_us;
}

// Event-driven TPDOs (254, 255): on a change of the mapped data, or the event timer, once the
// inhibit time has passed since the last transmission.
void DriveNode::service_tpdos(uint64_t now_us, TxBuf &out)
{
    if (nmt_ != NmtState::operational) {
        return;
    }
    for (int i = 2; i < kNumPdo; i++) {
        Pdo &p = pdo_[(std::size_t)i];
        if (!p.valid || p.type < 254) {
            continue;
        }
        uint8_t data[8] = {0};
        const uint8_t len = encode_tpdo(i, data);
        const bool changed = !p.sent || std::memcmp(data, p.last.data(), len) != 0;
        const uint64_t since = elapsed_us(now_us, p.sent_us);
        const bool timer = p.event_ms != 0 && p.sent && since >= (uint64_t)p.event_ms * 1000u;
        const bool inhibited = p.sent && since < (uint64_t)p.inhibit_100us * 100u;
        if ((changed || timer) && !inhibited) {
            send_tpdo(i, data, len, now_us, out);
        }
    }
}

// ---- SYNC ---------------------------------------------------------------------------------------

bool DriveNode::sync_commands(const og_co_frame &f, uint64_t now_us, TxBuf &out)
{
    if (f.len > 1) {
        raise_error(kEmcySyncLength, kRegCommunication, f.len, out);
        return false;
    }
    od_.set(slot_syncs_, ++sync_count_);
    if (nmt_ == NmtState::operational) {
        sync_armed_ = true;
        sync_lost_ = sync_reported_ = false;
        sync_last_us_ = now_us;
        for (int i = 0; i < 2; i++) {
            Pdo &p = pdo_[(std::size_t)i];
            if (!p.valid || p.type > 240) {
                continue;
            }
            if (p.received) {
                apply_rpdo(i, p.data.data(), now_us, out);
                p.received = false;
                p.armed = true;
                p.missed = 0;
            } else if (p.armed && p.type >= 1) {
                od_.set(slot_late_, ++late_rpdo_);
                if (++p.missed == params_.sync_loss_periods && ds_ == DsState::operation_enabled) {
                    raise_error(kEmcyRpdoTimeout, kRegCommunication, (uint8_t)(i + 1), out);
                    abort_connection();
                }
            }
        }
    }
    update_applied();
    return true;
}

void DriveNode::sync_transmit(uint64_t now_us, TxBuf &out)
{
    if (nmt_ != NmtState::operational) {
        return;
    }
    for (int i = 2; i < kNumPdo; i++) {
        Pdo &p = pdo_[(std::size_t)i];
        if (!p.valid || p.type > 240) {
            continue;
        }
        uint8_t data[8] = {0};
        const uint8_t len = encode_tpdo(i, data);
        bool send = false;
        if (p.type == 0) {
            send = !p.sent || std::memcmp(data, p.last.data(), len) != 0;
        } else if (++p.syncs >= p.type) {
            p.syncs = 0;
            send = true;
        }
        if (send) {
            send_tpdo(i, data, len, now_us, out);
        }
    }
    service_tpdos(now_us, out);
}

// ---- time ---------------------------------------------------------------------------------------

void DriveNode::heartbeat_rx(uint8_t node, uint64_t now_us)
{
    const uint32_t entry = (uint32_t)od_.get(0x1016, 1);
    if ((entry & 0xFFFFu) != 0 && ((entry >> 16) & 0xFFu) == node) {
        hb_armed_ = true;
        hb_lost_ = false;
        hb_last_us_ = now_us;
    }
}

void DriveNode::tick(uint64_t now_us, TxBuf &out)
{
    hb_.tick((uint8_t)id_, nmt_, (uint64_t)od_.get(0x1017, 0), now_us, out);
    const uint32_t entry = (uint32_t)od_.get(0x1016, 1);
    const uint64_t consumer_us = (uint64_t)(entry & 0xFFFFu) * 1000u;
    if (consumer_us != 0 && hb_armed_ && !hb_lost_ &&
        elapsed_us(now_us, hb_last_us_) >= consumer_us) {
        hb_lost_ = true;
        raise_error(kEmcyHeartbeat, kRegCommunication, (uint8_t)(entry >> 16), out);
        abort_connection();
    }
    // SYNC watchdog: the loss is an error (EMCY, reaction) for an enabled drive only; a
    // disabled one just notes it (a master pausing between configuration and motion).
    const uint64_t sync_window_us = (uint64_t)period_us() * params_.sync_loss_periods;
    if (nmt_ == NmtState::operational && sync_armed_ &&
        elapsed_us(now_us, sync_last_us_) >= sync_window_us) {
        sync_lost_ = true;
    }
    if (sync_lost_ && !sync_reported_ && ds_ == DsState::operation_enabled) {
        sync_reported_ = true;
        raise_error(kEmcyCommunication, kRegCommunication, 1, out);
        abort_connection();
    }
    sdo_.tick(now_us, out);
    service_tpdos(now_us, out);
}

uint64_t DriveNode::next_deadline_us() const
{
    uint64_t t = std::numeric_limits<uint64_t>::max();
    t = std::min(t, hb_.next_us(nmt_, (uint64_t)od_.get(0x1017, 0)));
    const uint32_t entry = (uint32_t)od_.get(0x1016, 1);
    if ((entry & 0xFFFFu) != 0 && hb_armed_ && !hb_lost_) {
        t = std::min(t, hb_last_us_ + (uint64_t)(entry & 0xFFFFu) * 1000u);
    }
    if (nmt_ == NmtState::operational && sync_armed_ && !sync_lost_) {
        t = std::min(t, sync_last_us_ + (uint64_t)period_us() * params_.sync_loss_periods);
    }
    if (sync_lost_ && !sync_reported_ && ds_ == DsState::operation_enabled) {
        return 0;
    }
    t = std::min(t, sdo_.next_deadline_us());
    if (nmt_ == NmtState::operational) {
        for (int i = 2; i < kNumPdo; i++) {
            const Pdo &p = pdo_[(std::size_t)i];
            if (!p.valid || p.type < 254) {
                continue;
            }
            uint8_t data[8] = {0};
            const uint8_t len = encode_tpdo(i, data);
            if (!p.sent) {
                return 0;
            }
            if (std::memcmp(data, p.last.data(), len) != 0) {
                t = std::min(t, p.sent_us + (uint64_t)p.inhibit_100us * 100u);
            }
            if (p.event_ms != 0) {
                t = std::min(t, std::max(p.sent_us + (uint64_t)p.event_ms * 1000u,
                                         p.sent_us + (uint64_t)p.inhibit_100us * 100u));
            }
        }
    }
    return t;
}

// ---- errors and the abort connection reaction -------------------------------------------------

bool DriveNode::emcy_allowed() const
{
    return (nmt_ == NmtState::pre_operational || nmt_ == NmtState::operational) &&
           ((uint32_t)od_.get(0x1014, 0) & kCobInvalid) == 0;
}

void DriveNode::raise_error(uint16_t code, uint8_t reg_bits, uint8_t detail, TxBuf &out)
{
    errors_ = (uint8_t)(errors_ | reg_bits | kRegGeneric);
    od_.set(slot_error_register_, errors_);
    od_.set(slot_error_code_, code);
    if (emcy_allowed()) {
        const uint8_t d[8] = {(uint8_t)code, (uint8_t)(code >> 8), errors_, detail, 0, 0, 0, 0};
        out.push(co_frame((uint32_t)od_.get(0x1014, 0) & 0x7FFu, 8, d));
    }
    update_statusword();
}

void DriveNode::clear_errors(TxBuf &out)
{
    if (errors_ == 0) {
        return;
    }
    errors_ = 0;
    od_.set(slot_error_register_, 0);
    od_.set(slot_error_code_, 0);
    if (emcy_allowed()) {
        const uint8_t d[8] = {0};
        out.push(co_frame((uint32_t)od_.get(0x1014, 0) & 0x7FFu, 8, d));
    }
    update_statusword();
}

// 0x6007: 0 nothing, 1 fault, 2 disable voltage, 3 quick stop.
void DriveNode::abort_connection()
{
    switch (od_.get(0x6007, 0)) {
    case 1:
        if (ds_ != DsState::fault && ds_ != DsState::fault_reaction_active) {
            enter(DsState::fault_reaction_active);
        }
        break;
    case 2:
        if (ds_ == DsState::ready_to_switch_on || ds_ == DsState::switched_on ||
            ds_ == DsState::operation_enabled || ds_ == DsState::quick_stop_active) {
            enter(DsState::switch_on_disabled);
        }
        break;
    case 3:
        if (ds_ == DsState::operation_enabled) {
            enter(DsState::quick_stop_active);
        } else if (ds_ == DsState::ready_to_switch_on || ds_ == DsState::switched_on) {
            enter(DsState::switch_on_disabled);
        }
        break;
    default:
        break;
    }
}

void DriveNode::plant_failed(uint8_t status, TxBuf &out)
{
    plant_error_ = true;
    raise_error(kEmcyPlant, kRegManufacturer, status, out);
    if (ds_ != DsState::fault) {
        law_.active = false;
        enter(DsState::fault);
    }
}

// ---- CiA 402 ------------------------------------------------------------------------------------

void DriveNode::controlword(uint16_t cw, TxBuf &out)
{
    const bool reset_edge = (cw & 0x80) != 0 && (cw_prev_ & 0x80) == 0;
    cw_prev_ = cw;
    if (reset_edge) {
        fault_reset(out);
        return;
    }
    if ((cw & 0x80) != 0) {
        return;
    }
    const Command c = decode(cw);
    switch (ds_) {
    case DsState::switch_on_disabled:
        if (c == Command::shutdown) {
            enter(DsState::ready_to_switch_on);
        }
        break;
    case DsState::ready_to_switch_on:
        if (c == Command::switch_on) {
            enter(DsState::switched_on);
        } else if (c == Command::enable_operation) {
            enter(DsState::switched_on);
            if (od_.get(slot_mode_display_) == kModeCst) {
                enter(DsState::operation_enabled);
            }
        } else if (c == Command::disable_voltage || c == Command::quick_stop) {
            enter(DsState::switch_on_disabled);
        }
        break;
    case DsState::switched_on:
        if (c == Command::enable_operation) {
            // Transition 4 needs a supported mode: a drive without one would release the brake
            // and apply nothing.
            if (od_.get(slot_mode_display_) == kModeCst) {
                enter(DsState::operation_enabled);
            }
        } else if (c == Command::shutdown) {
            enter(DsState::ready_to_switch_on);
        } else if (c == Command::disable_voltage || c == Command::quick_stop) {
            enter(DsState::switch_on_disabled);
        }
        break;
    case DsState::operation_enabled:
        if (c == Command::enable_operation) {
            if (stopping_) {
                stopping_ = false;
                law_.active = false;
                update_applied();
            }
        } else if (c == Command::switch_on) {
            if (od_.get(0x605C, 0) == 1) {
                if (!stopping_) {
                    stopping_ = true;
                    start_law();
                    update_applied();
                }
            } else {
                enter(DsState::switched_on);
            }
        } else if (c == Command::shutdown) {
            enter(DsState::ready_to_switch_on);
        } else if (c == Command::disable_voltage) {
            enter(DsState::switch_on_disabled);
        } else {
            enter(DsState::quick_stop_active);
        }
        break;
    case DsState::quick_stop_active:
        if (c == Command::disable_voltage) {
            enter(DsState::switch_on_disabled);
        }
        break;
    default:
        break;
    }
}

void DriveNode::fault_reset(TxBuf &out)
{
    if (hb_lost_ || sync_lost_) {
        return; // the cause is still there
    }
    if (ds_ == DsState::fault) {
        plant_error_ = false;
        enter(DsState::switch_on_disabled);
    }
    clear_errors(out);
}

void DriveNode::enter(DsState s)
{
    const DsState prev = ds_;
    ds_ = s;
    switch (s) {
    case DsState::operation_enabled:
        stopping_ = false;
        law_.active = false;
        break;
    case DsState::quick_stop_active:
        if (od_.get(0x605A, 0) == 0) {
            law_.active = false;
            ds_ = DsState::switch_on_disabled; // option 0: disable the drive function at once
        } else if (!law_.active) {
            start_law();
        }
        stopping_ = false;
        break;
    case DsState::fault_reaction_active:
        if (prev == DsState::operation_enabled || prev == DsState::quick_stop_active) {
            if (!law_.active) {
                start_law();
            }
        } else {
            law_.active = false;
            ds_ = DsState::fault; // nothing moves: the reaction is over at once
        }
        stopping_ = false;
        break;
    default:
        law_.active = false;
        stopping_ = false;
        break;
    }
    update_applied();
}

// The stop loop starts where the joint is, at its velocity, with the force the drive was
// producing (bumpless: a held load stays held).
void DriveNode::start_law()
{
    law_ = StopLaw{};
    law_.active = true;
    law_.v_ref_m_s = qd_meas_m_s_;
    law_.x_ref_m = q_meas_m_;
    law_.integ_n = produced_force_n_;
}

double DriveNode::decel_m_s2() const
{
    return (double)od_.get(0x6085, 0) / params_.encoder_inc_per_m;
}

double DriveNode::force_limit_n() const
{
    return (double)od_.get(slot_max_torque_) * params_.rated_force_n / 1000.0;
}

Actuation DriveNode::actuation() const
{
    switch (ds_) {
    case DsState::operation_enabled:
        return stopping_ ? Actuation::stop_law : Actuation::torque;
    case DsState::quick_stop_active:
    case DsState::fault_reaction_active:
        return law_.active ? Actuation::stop_law : Actuation::brake;
    default:
        return Actuation::brake;
    }
}

double DriveNode::stop_law_force_n(double q_m, double qd_m_s, double dt_s)
{
    if (!law_.active || dt_s <= 0) {
        return 0;
    }
    q_meas_m_ = q_m;
    qd_meas_m_s_ = qd_m_s;
    StopLaw &l = law_;

    // Ramp the reference velocity to zero at the quick stop deceleration.
    const double a = decel_m_s2();
    const double v_old = l.v_ref_m_s;
    if (l.v_ref_m_s > 0) {
        l.v_ref_m_s = std::max(0.0, l.v_ref_m_s - a * dt_s);
    } else if (l.v_ref_m_s < 0) {
        l.v_ref_m_s = std::min(0.0, l.v_ref_m_s + a * dt_s);
    }
    l.x_ref_m += 0.5 * (v_old + l.v_ref_m_s) * dt_s;
    const double acc_ref = (l.v_ref_m_s - v_old) / dt_s;
    l.ramp_done = l.ramp_done || l.v_ref_m_s == 0;

    // P position loop around a PI velocity loop, acceleration feedforward, clamped at 0x6072
    // with conditional integration.
    const double m = params_.law_mass_kg, w = params_.law_bandwidth_rad_s;
    const double kv = m * w, ki = kv * w / 4, kx = w / 4;
    const double e_v = l.v_ref_m_s + kx * (l.x_ref_m - q_m) - qd_m_s;
    const double lim = force_limit_n();
    double f = l.integ_n + kv * e_v + m * acc_ref;
    l.saturated = std::fabs(f) > lim;
    if (l.saturated) {
        f = std::clamp(f, -lim, lim);
    } else {
        l.integ_n = std::clamp(l.integ_n + ki * e_v * dt_s, -lim, lim);
    }
    produced_force_n_ = f;

    // Standstill: the ramp is over and the joint has stopped (or the wait timed out).
    if (l.ramp_done && !l.halted) {
        l.t_after_ramp_s += dt_s;
        if (std::fabs(qd_m_s) < params_.halt_velocity_m_s ||
            l.t_after_ramp_s >= params_.halt_timeout_s) {
            l.halted = true;
            if (ds_ == DsState::fault_reaction_active) {
                enter(DsState::fault);
            } else if (ds_ == DsState::quick_stop_active && od_.get(0x605A, 0) == 2) {
                enter(DsState::switch_on_disabled);
            } else if (ds_ == DsState::operation_enabled && stopping_) {
                enter(DsState::switched_on);
            }
        }
    }
    update_statusword();
    return f;
}

void DriveNode::set_feedback(int32_t position_inc, int32_t velocity_inc_s)
{
    raw_position_inc_ = position_inc;
    const int64_t pos = (int64_t)position_inc + od_.get(slot_home_offset_);
    od_.set(slot_position_, clamp_i64(pos, INT32_MIN, INT32_MAX));
    od_.set(slot_velocity_, velocity_inc_s);
    if (actuation() != Actuation::stop_law) {
        q_meas_m_ = (double)position_inc / params_.encoder_inc_per_m;
        qd_meas_m_s_ = (double)velocity_inc_s / params_.encoder_inc_per_m;
    }
    switch (actuation()) {
    case Actuation::torque:
        produced_force_n_ = applied_permille_ * params_.rated_force_n / 1000.0;
        break;
    case Actuation::brake:
        produced_force_n_ = 0;
        break;
    case Actuation::stop_law:
        break;
    }
    const double permille = std::round(produced_force_n_ / params_.rated_force_n * 1000.0);
    od_.set(slot_torque_actual_, clamp_i64((int64_t)permille, INT16_MIN, INT16_MAX));
}

void DriveNode::update_applied()
{
    if (ds_ == DsState::operation_enabled && !stopping_) {
        const int64_t target = od_.get(slot_target_torque_);
        const int64_t limit = od_.get(slot_max_torque_);
        applied_permille_ = (int16_t)clamp_i64(target, -limit, limit);
        clamped_ = target > limit || target < -limit;
    } else {
        applied_permille_ = 0;
        clamped_ = false;
    }
    update_statusword();
}

void DriveNode::update_statusword()
{
    uint16_t sw = 0;
    switch (ds_) {
    case DsState::not_ready_to_switch_on:
        sw = 0x0000;
        break;
    case DsState::switch_on_disabled:
        sw = 0x0050;
        break;
    case DsState::ready_to_switch_on:
        sw = 0x0031;
        break;
    case DsState::switched_on:
        sw = 0x0033;
        break;
    case DsState::operation_enabled:
        sw = 0x0037;
        break;
    case DsState::quick_stop_active:
        sw = 0x0017;
        break;
    case DsState::fault_reaction_active:
        sw = 0x001F;
        break;
    case DsState::fault:
        sw = 0x0018;
        break;
    }
    sw |= kSwRemote;
    if (errors_ != 0) {
        sw |= kSwWarning;
    }
    const bool law = actuation() == Actuation::stop_law;
    if (law && law_.halted) {
        sw |= kSwTargetReached;
    }
    if (clamped_ || (law && law_.saturated)) {
        sw |= kSwInternalLimit;
    }
    if (ds_ == DsState::operation_enabled && !stopping_ &&
        od_.get(slot_mode_display_) == kModeCst) {
        sw |= kSwFollowsCommand;
    }
    if (actuation() == Actuation::brake) {
        sw |= kSwBrake;
    }
    od_.set(slot_statusword_, sw);
}

} // namespace og::drivesim
