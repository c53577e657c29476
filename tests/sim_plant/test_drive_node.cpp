// test_drive_node.cpp - one simulated CiA 402 drive, frames in and frames out: NMT and boot-up,
// heartbeat producer, SDO server (expedited, segmented, every abort), PDO mapping rules, the
// CiA 402 state machine, modes, EMCY, persistence, and the EDS generated from the OD table.
#include <cstdint>
#include <cstdio>
#include <cstring>
#include <fstream>
#include <sstream>
#include <string>
#include <vector>

#include "sim_plant/drive_node.hpp"
#include "sim_plant/drive_od.hpp"

// cmocka's macros (fail, ...) clash with the C++ headers: include it last.
extern "C" {
#include "og_test.h"
}

namespace {

using namespace og::drivesim;

constexpr uint32_t kOk = 0;

og_co_frame frame(uint32_t id, std::vector<uint8_t> data)
{
    og_co_frame f{};
    f.id = id;
    f.len = (uint8_t)data.size();
    for (std::size_t i = 0; i < data.size(); i++) {
        f.data[i] = data[i];
    }
    return f;
}

uint32_t le32(const uint8_t *d)
{
    return (uint32_t)d[0] | ((uint32_t)d[1] << 8) | ((uint32_t)d[2] << 16) | ((uint32_t)d[3] << 24);
}

// One drive (node 1) and a scripted master: an SDO client, NMT, SYNC, RPDOs.
struct Rig {
    MemoryStorage store;
    DriveNode node;
    TxBuf out;
    uint64_t now = 0;
    std::vector<og_co_frame> frames; // everything the node sent, in order

    explicit Rig(uint8_t id = 1) : node(id, DriveParams{}, &store)
    {
        node.power_on(now, out);
        collect();
    }

    void collect()
    {
        for (std::size_t i = 0; i < out.n; i++) {
            frames.push_back(out.frame[i]);
        }
        out.clear();
    }

    // Frames with this id sent since the last call to take (removed from the log).
    std::vector<og_co_frame> take(uint32_t id)
    {
        std::vector<og_co_frame> got, rest;
        for (const og_co_frame &f : frames) {
            (f.id == id ? got : rest).push_back(f);
        }
        frames = rest;
        return got;
    }

    void send(const og_co_frame &f)
    {
        node.rx(f, now, out);
        collect();
    }

    void tick_to(uint64_t t_us)
    {
        now = t_us;
        node.tick(now, out);
        collect();
    }

    void nmt(uint8_t cmd, uint8_t target = 1)
    {
        send(frame(0x000, {cmd, target}));
    }

    void sync()
    {
        og_co_frame f = frame(0x080, {});
        assert_true(node.is_sync(f));
        (void)node.sync_commands(f, now, out);
        node.sync_transmit(now, out);
        collect();
    }

    // The single SDO response to a request (fails when there is not exactly one).
    og_co_frame sdo(const std::vector<uint8_t> &req)
    {
        std::vector<uint8_t> d = req;
        d.resize(8, 0);
        send(frame(0x600 + node.node_id(), d));
        std::vector<og_co_frame> r = take(0x580 + node.node_id());
        assert_int_equal(r.size(), 1);
        assert_int_equal(r[0].len, 8);
        return r[0];
    }

    // Expedited download of size bytes; 0 or the abort code.
    uint32_t write(uint16_t index, uint8_t sub, uint32_t value, int size)
    {
        const uint8_t cmd = (uint8_t)(0x23 | ((4 - size) << 2));
        og_co_frame r =
            sdo({cmd, (uint8_t)index, (uint8_t)(index >> 8), sub, (uint8_t)value,
                 (uint8_t)(value >> 8), (uint8_t)(value >> 16), (uint8_t)(value >> 24)});
        if (r.data[0] == 0x80) {
            return le32(r.data + 4);
        }
        assert_int_equal(r.data[0], 0x60);
        assert_int_equal(r.data[1] | (r.data[2] << 8), index);
        assert_int_equal(r.data[3], sub);
        return kOk;
    }

    // Upload (expedited or segmented) into bytes; 0 or the abort code.
    uint32_t read(uint16_t index, uint8_t sub, std::vector<uint8_t> &bytes)
    {
        bytes.clear();
        og_co_frame r = sdo({0x40, (uint8_t)index, (uint8_t)(index >> 8), sub});
        if (r.data[0] == 0x80) {
            return le32(r.data + 4);
        }
        if ((r.data[0] & 0x02) != 0) {
            assert_int_equal(r.data[0] & 0xF1, 0x41);
            const int n = 4 - ((r.data[0] >> 2) & 3);
            bytes.assign(r.data + 4, r.data + 4 + n);
            return kOk;
        }
        assert_int_equal(r.data[0], 0x41);
        const uint32_t size = le32(r.data + 4);
        bool toggle = false;
        for (;;) {
            og_co_frame s = sdo({(uint8_t)(0x60 | (toggle ? 0x10 : 0))});
            if (s.data[0] == 0x80) {
                return le32(s.data + 4);
            }
            assert_int_equal(s.data[0] & 0xE0, 0x00);
            assert_int_equal((s.data[0] & 0x10) != 0, toggle);
            const int n = 7 - ((s.data[0] >> 1) & 7);
            bytes.insert(bytes.end(), s.data + 1, s.data + 1 + n);
            toggle = !toggle;
            if ((s.data[0] & 1) != 0) {
                break;
            }
        }
        assert_int_equal(bytes.size(), size);
        return kOk;
    }

    int64_t read_value(uint16_t index, uint8_t sub, bool is_signed = false)
    {
        std::vector<uint8_t> b;
        assert_int_equal(read(index, sub, b), kOk);
        uint64_t u = 0;
        for (std::size_t i = 0; i < b.size(); i++) {
            u |= (uint64_t)b[i] << (8 * i);
        }
        if (is_signed && !b.empty()) {
            const unsigned shift = (unsigned)(64 - 8 * b.size());
            return (int64_t)(u << shift) >> shift;
        }
        return (int64_t)u;
    }

    // Segmented download of bytes (size indicated); 0 or the abort code.
    uint32_t write_segmented(uint16_t index, uint8_t sub, const std::vector<uint8_t> &bytes)
    {
        const uint32_t n = (uint32_t)bytes.size();
        og_co_frame r = sdo({0x21, (uint8_t)index, (uint8_t)(index >> 8), sub, (uint8_t)n,
                             (uint8_t)(n >> 8), (uint8_t)(n >> 16), (uint8_t)(n >> 24)});
        if (r.data[0] == 0x80) {
            return le32(r.data + 4);
        }
        assert_int_equal(r.data[0], 0x60);
        bool toggle = false;
        std::size_t pos = 0;
        do {
            const std::size_t k = std::min<std::size_t>(7, bytes.size() - pos);
            const bool last = pos + k == bytes.size();
            std::vector<uint8_t> seg(8, 0);
            seg[0] = (uint8_t)((toggle ? 0x10 : 0) | ((7 - k) << 1) | (last ? 1 : 0));
            std::memcpy(seg.data() + 1, bytes.data() + pos, k);
            og_co_frame s = sdo(seg);
            if (s.data[0] == 0x80) {
                return le32(s.data + 4);
            }
            assert_int_equal(s.data[0], 0x20 | (toggle ? 0x10 : 0));
            pos += k;
            toggle = !toggle;
        } while (pos < bytes.size());
        return kOk;
    }

    void cw(uint16_t value)
    {
        assert_int_equal(write(0x6040, 0, value, 2), kOk);
    }

    // Through Switch on disabled -> Ready to switch on -> Switched on -> Operation enabled.
    void enable()
    {
        assert_int_equal(write(0x6060, 0, 10, 1), kOk);
        cw(0x06);
        cw(0x07);
        cw(0x0F);
        assert_int_equal((int)node.state(), (int)DsState::operation_enabled);
    }
};

// ---- NMT ----------------------------------------------------------------------------------------

void test_power_on_sends_boot_up_and_enters_pre_operational(void **state)
{
    (void)state;
    Rig r;
    std::vector<og_co_frame> b = r.take(0x701);
    assert_int_equal(b.size(), 1);
    assert_int_equal(b[0].len, 1);
    assert_int_equal(b[0].data[0], 0x00);
    assert_true(r.frames.empty());
    assert_int_equal((int)r.node.nmt(), (int)NmtState::pre_operational);
    assert_int_equal((int)r.node.state(), (int)DsState::switch_on_disabled);
    // Switch on disabled, voltage enabled, remote, brake engaged.
    assert_int_equal(r.node.statusword(), 0x4250);
    assert_int_equal(r.read_value(0x1000, 0), 0x00020192);
}

void test_nmt_states_gate_sdo_and_pdo(void **state)
{
    (void)state;
    Rig r;
    r.take(0x701);
    // Pre-operational: SDO yes, PDO no.
    r.sync();
    assert_true(r.take(0x181).empty());
    r.nmt(0x01);
    assert_int_equal((int)r.node.nmt(), (int)NmtState::operational);
    // TPDO2 (event-driven) goes out at once with the statusword and the mode display.
    std::vector<og_co_frame> t2 = r.take(0x281);
    assert_int_equal(t2.size(), 1);
    assert_int_equal(t2[0].len, 3);
    assert_int_equal(t2[0].data[0] | (t2[0].data[1] << 8), r.node.statusword());
    r.sync();
    assert_int_equal(r.take(0x181).size(), 1);
    // Stopped: no SDO answer, no PDO.
    r.nmt(0x02);
    assert_int_equal((int)r.node.nmt(), (int)NmtState::stopped);
    r.send(frame(0x601, {0x40, 0x00, 0x10, 0, 0, 0, 0, 0}));
    assert_true(r.take(0x581).empty());
    r.sync();
    assert_true(r.take(0x181).empty());
    // Pre-operational again, by broadcast; another node's command is ignored.
    r.nmt(0x80, 0);
    assert_int_equal((int)r.node.nmt(), (int)NmtState::pre_operational);
    r.nmt(0x01, 2);
    assert_int_equal((int)r.node.nmt(), (int)NmtState::pre_operational);
}

void test_nmt_resets_send_boot_up_and_restore_their_areas(void **state)
{
    (void)state;
    Rig r;
    r.take(0x701);
    assert_int_equal(r.write(0x1017, 0, 50, 2), kOk);
    assert_int_equal(r.write(0x6072, 0, 1200, 2), kOk);
    r.nmt(0x01);
    // Reset communication: comm area back to defaults, application kept.
    r.nmt(0x82);
    assert_int_equal(r.take(0x701).size(), 1);
    assert_int_equal((int)r.node.nmt(), (int)NmtState::pre_operational);
    assert_int_equal(r.read_value(0x1017, 0), 0);
    assert_int_equal(r.read_value(0x6072, 0), 1200);
    // Reset node: everything back.
    r.nmt(0x81);
    assert_int_equal(r.take(0x701).size(), 1);
    assert_int_equal(r.read_value(0x6072, 0), 3000);
    assert_int_equal((int)r.node.state(), (int)DsState::switch_on_disabled);
}

void test_heartbeat_producer_sends_the_nmt_state_every_period(void **state)
{
    (void)state;
    Rig r;
    r.take(0x701);
    r.tick_to(500000);
    assert_true(r.frames.empty()); // 0x1017 = 0: no heartbeat
    assert_int_equal(r.write(0x1017, 0, 100, 2), kOk);
    assert_int_equal(r.node.next_deadline_us(), 600000);
    r.tick_to(599999);
    assert_true(r.take(0x701).empty());
    r.tick_to(600000);
    std::vector<og_co_frame> h = r.take(0x701);
    assert_int_equal(h.size(), 1);
    assert_int_equal(h[0].data[0], 0x7F);
    r.nmt(0x01);
    r.tick_to(700000);
    h = r.take(0x701);
    assert_int_equal(h.size(), 1);
    assert_int_equal(h[0].data[0], 0x05);
    r.nmt(0x02);
    r.tick_to(800000);
    h = r.take(0x701);
    assert_int_equal(h.size(), 1);
    assert_int_equal(h[0].data[0], 0x04);
    // A late tick sends one heartbeat and resynchronises.
    r.tick_to(1250000);
    assert_int_equal(r.take(0x701).size(), 1);
    assert_int_equal(r.node.next_deadline_us(), 1350000);
}

// ---- SDO
// ------------------------------------------------------------------------------------------

void test_sdo_expedited_read_and_write_of_every_type(void **state)
{
    (void)state;
    Rig r;
    // UINT8, INT8, INT16, UINT16, INT32, UINT32.
    assert_int_equal(r.write(0x1400, 2, 7, 1), kOk);
    assert_int_equal(r.read_value(0x1400, 2), 7);
    assert_int_equal(r.write(0x6060, 0, 10, 1), kOk);
    assert_int_equal(r.read_value(0x6060, 0, true), 10);
    assert_int_equal(r.read_value(0x6061, 0, true), 10);
    assert_int_equal(r.write(0x6071, 0, (uint16_t)-1234, 2), kOk);
    assert_int_equal(r.read_value(0x6071, 0, true), -1234);
    assert_int_equal(r.write(0x1017, 0, 65535, 2), kOk);
    assert_int_equal(r.read_value(0x1017, 0), 65535);
    assert_int_equal(r.write(0x607C, 0, (uint32_t)-96000, 4), kOk);
    assert_int_equal(r.read_value(0x607C, 0, true), -96000);
    assert_int_equal(r.write(0x1006, 0, 2000, 4), kOk);
    assert_int_equal(r.read_value(0x1006, 0), 2000);
    // Response sizes: 1 byte 0x4F, 2 bytes 0x4B, 4 bytes 0x43.
    assert_int_equal(r.sdo({0x40, 0x00, 0x18, 0x00}).data[0], 0x4F);
    assert_int_equal(r.sdo({0x40, 0x17, 0x10, 0x00}).data[0], 0x4B);
    assert_int_equal(r.sdo({0x40, 0x00, 0x10, 0x00}).data[0], 0x43);
    // Expedited without size indicated: the object's own size.
    og_co_frame w = r.sdo({0x22, 0x72, 0x60, 0x00, 0xE8, 0x03, 0, 0});
    assert_int_equal(w.data[0], 0x60);
    assert_int_equal(r.read_value(0x6072, 0), 1000);
    // Home offset is added to position actual.
    assert_int_equal(r.read_value(0x6064, 0, true), -96000);
}

void test_sdo_segmented_upload_of_the_device_name(void **state)
{
    (void)state;
    Rig r;
    std::vector<uint8_t> b;
    assert_int_equal(r.read(0x1008, 0, b), kOk);
    assert_string_equal(std::string(b.begin(), b.end()).c_str(),
                        "og-plant Orthoglide CiA 402 drive");
    assert_int_equal(r.read(0x100A, 0, b), kOk);
    assert_string_equal(std::string(b.begin(), b.end()).c_str(), "og-plant 1.0");
    assert_int_equal(r.read(0x1009, 0, b), kOk); // 3 bytes: expedited
    assert_string_equal(std::string(b.begin(), b.end()).c_str(), "sim");
}

void test_sdo_segmented_download(void **state)
{
    (void)state;
    Rig r;
    assert_int_equal(r.write_segmented(0x6085, 0, {0x40, 0x42, 0x0F, 0x00}), kOk);
    assert_int_equal(r.read_value(0x6085, 0), 1000000);
    assert_int_equal(r.write_segmented(0x6071, 0, {0x9C, 0xFF}), kOk);
    assert_int_equal(r.read_value(0x6071, 0, true), -100);
    // Size indicated but a different number of bytes sent.
    og_co_frame a = r.sdo({0x21, 0x85, 0x60, 0x00, 4, 0, 0, 0});
    assert_int_equal(a.data[0], 0x60);
    a = r.sdo({0x0B, 1, 2, 0, 0, 0, 0, 0}); // 2 bytes, last
    assert_int_equal(a.data[0], 0x80);
    assert_int_equal(le32(a.data + 4), kAbortLength);
    // Size not indicated: the length is what arrives.
    a = r.sdo({0x20, 0x06, 0x10, 0x00});
    assert_int_equal(a.data[0], 0x60);
    a = r.sdo({0x07, 0xD0, 0x07, 0x00, 0x00, 0, 0, 0}); // 4 bytes, last
    assert_int_equal(a.data[0], 0x20);
    assert_int_equal(r.read_value(0x1006, 0), 2000);
}

uint32_t abort_of(const og_co_frame &f)
{
    assert_int_equal(f.data[0], 0x80);
    return le32(f.data + 4);
}

void test_sdo_every_abort_code(void **state)
{
    (void)state;
    Rig r;
    std::vector<uint8_t> b;
    assert_int_equal(r.read(0x1234, 0, b), kAbortNoObject);
    assert_int_equal(r.write(0x1234, 0, 1, 4), kAbortNoObject);
    assert_int_equal(r.read(0x1018, 9, b), kAbortNoSub);
    assert_int_equal(r.read(0x1800, 4, b), kAbortNoSub); // reserved sub
    assert_int_equal(r.read(0x2000, 3, b), kAbortWriteOnly);
    assert_int_equal(r.write(0x1000, 0, 1, 4), kAbortReadOnly);
    assert_int_equal(r.write(0x1008, 0, 1, 4), kAbortReadOnly);
    assert_int_equal(r.write_segmented(0x1008, 0, std::vector<uint8_t>(10, 'a')), kAbortReadOnly);
    assert_int_equal(r.write(0x1017, 0, 100, 4), kAbortLength);
    assert_int_equal(r.write(0x6040, 0, 6, 1), kAbortLength);
    assert_int_equal(r.write_segmented(0x1006, 0, {1, 2, 3}), kAbortLength);
    assert_int_equal(r.write(0x6007, 0, 7, 2), kAbortValue);
    assert_int_equal(r.write(0x6060, 0, 1, 1), kAbortValue);
    assert_int_equal(r.write(0x6060, 0, 8, 1), kAbortValue);
    assert_int_equal(r.write(0x605A, 0, 3, 2), kAbortValue);
    assert_int_equal(r.write(0x6072, 0, 3001, 2), kAbortValue);
    assert_int_equal(r.write(0x1006, 0, 50, 4), kAbortValue);
    assert_int_equal(r.write(0x1600, 1, 0x60710010, 4), kAbortState); // RPDO1 valid
    assert_int_equal(r.write(0x1010, 1, 0x12345678, 4), kAbortStore);
    assert_int_equal(r.write(0x1011, 1, 0x12345678, 4), kAbortStore);
    // Unknown command specifiers: block upload/download, reserved 7, a segment out of the blue.
    assert_int_equal(abort_of(r.sdo({0xA0, 0x00, 0x10, 0x00})), kAbortCommand);
    assert_int_equal(abort_of(r.sdo({0xC0, 0x00, 0x10, 0x00})), kAbortCommand);
    assert_int_equal(abort_of(r.sdo({0xE0, 0x00, 0x10, 0x00})), kAbortCommand);
    assert_int_equal(abort_of(r.sdo({0x60})), kAbortCommand);
    assert_int_equal(abort_of(r.sdo({0x00})), kAbortCommand);
    // Toggle error in a segmented upload and a segmented download.
    assert_int_equal(r.sdo({0x40, 0x08, 0x10, 0x00}).data[0], 0x41);
    assert_int_equal(abort_of(r.sdo({0x70})), kAbortToggle);
    assert_int_equal(r.sdo({0x21, 0x06, 0x10, 0x00, 4, 0, 0, 0}).data[0], 0x60);
    assert_int_equal(abort_of(r.sdo({0x17, 1, 2, 3, 4})), kAbortToggle);
    // The server times out a transfer left half-way (and says so).
    assert_int_equal(r.sdo({0x40, 0x08, 0x10, 0x00}).data[0], 0x41);
    r.now = 100;
    assert_int_equal(r.sdo({0x60}).data[0] & 0xE0, 0x00);
    r.tick_to(100 + 999999);
    assert_true(r.take(0x581).empty());
    assert_int_equal(r.node.next_deadline_us(), 100 + 1000000);
    r.tick_to(100 + 1000000);
    std::vector<og_co_frame> t = r.take(0x581);
    assert_int_equal(t.size(), 1);
    assert_int_equal(abort_of(t[0]), kAbortTimeout);
    assert_int_equal(t[0].data[1] | (t[0].data[2] << 8), 0x1008);
    // A client abort ends the transfer without an answer.
    assert_int_equal(r.sdo({0x40, 0x08, 0x10, 0x00}).data[0], 0x41);
    r.send(frame(0x601, {0x80, 0x08, 0x10, 0x00, 0, 0, 0, 0}));
    assert_true(r.take(0x581).empty());
    assert_int_equal(abort_of(r.sdo({0x60})), kAbortCommand);
}

// ---- PDO mapping
// ----------------------------------------------------------------------------------

void test_pdo_mapping_is_writable_by_the_cia301_procedure(void **state)
{
    (void)state;
    Rig r;
    // While valid: the COB-ID's identifier, the mapping and the inhibit time are locked.
    assert_int_equal(r.write(0x1800, 1, 0x190, 4), kAbortValue);
    assert_int_equal(r.write(0x1A00, 0, 0, 1), kAbortState);
    assert_int_equal(r.write(0x1801, 3, 50, 2), kAbortState);
    assert_int_equal(r.write(0x1800, 2, 1, 1), kOk); // transmission type may change
    assert_int_equal(r.write(0x1800, 2, 250, 1), kAbortValue);
    // Disable, count 0, entries, count, enable: TPDO1 = statusword + position actual.
    assert_int_equal(r.write(0x1800, 1, 0x80000181, 4), kOk);
    assert_int_equal(r.write(0x1A00, 1, 0x60410010, 4), kAbortState); // count still 2
    assert_int_equal(r.write(0x1A00, 0, 0, 1), kOk);
    assert_int_equal(r.write(0x1A00, 1, 0x60410010, 4), kOk);
    assert_int_equal(r.write(0x1A00, 2, 0x60640020, 4), kOk);
    assert_int_equal(r.write(0x1A00, 3, 0x10000020, 4), kAbortNotMappable); // not mappable
    assert_int_equal(r.write(0x1A00, 3, 0x12340020, 4), kAbortNotMappable); // absent
    assert_int_equal(r.write(0x1A00, 3, 0x60640010, 4), kAbortNotMappable); // wrong length
    assert_int_equal(r.write(0x1A00, 3, 0x606C0020, 4), kOk);
    assert_int_equal(r.write(0x1A00, 0, 3, 1), kAbortPdoLength); // 80 bits
    assert_int_equal(r.write(0x1A00, 0, 9, 1), kAbortValue);
    assert_int_equal(r.write(0x1A00, 0, 2, 1), kOk);
    assert_int_equal(r.write(0x1800, 1, 0x181, 4), kOk);
    assert_int_equal(r.write(0x1800, 1, 0x80000000 | 0x7FF, 4), kOk); // invalid: anything
    assert_int_equal(r.write(0x1800, 1, 0x701, 4), kAbortValue);      // restricted id
    assert_int_equal(r.write(0x1800, 1, 0x20000181, 4), kAbortValue); // 29-bit
    assert_int_equal(r.write(0x1800, 1, 0x1A1, 4), kOk);
    // RPDO mapping: only writable objects; a TPDO only readable ones.
    assert_int_equal(r.write(0x1400, 1, 0x80000201, 4), kOk);
    assert_int_equal(r.write(0x1600, 0, 0, 1), kOk);
    assert_int_equal(r.write(0x1600, 1, 0x60410010, 4), kAbortNotMappable);
    assert_int_equal(r.write(0x1600, 1, 0x60710010, 4), kOk);
    assert_int_equal(r.write(0x1600, 2, 0x60400010, 4), kOk);
    assert_int_equal(r.write(0x1600, 0, 2, 1), kOk);
    assert_int_equal(r.write(0x1400, 1, 0x201, 4), kOk);
    // The live mapping encodes the TPDO at SYNC.
    r.enable();
    r.node.set_feedback(123456, -7);
    r.nmt(0x01);
    r.frames.clear();
    r.sync();
    std::vector<og_co_frame> t = r.take(0x1A1);
    assert_int_equal(t.size(), 1);
    assert_int_equal(t[0].len, 6);
    assert_int_equal(t[0].data[0] | (t[0].data[1] << 8), r.node.statusword());
    assert_int_equal((int32_t)le32(t[0].data + 2), 123456);
    // RPDO1 now carries torque and controlword: decoded from the live mapping at SYNC.
    r.send(frame(0x201, {0x64, 0x00, 0x07, 0x00}));
    assert_int_equal((int)r.node.state(), (int)DsState::operation_enabled);
    r.sync();
    assert_int_equal(r.node.applied_torque_permille(), 0); // disable operation: switched on
    assert_int_equal((int)r.node.state(), (int)DsState::switched_on);
    assert_int_equal(r.read_value(0x6071, 0, true), 100);
}

void test_rpdo_sync_takes_effect_at_sync_async_at_once_short_gives_emcy(void **state)
{
    (void)state;
    Rig r;
    r.enable();
    r.nmt(0x01);
    r.frames.clear();
    // RPDO1 (type 1) waits for SYNC; the newest one wins.
    r.send(frame(0x201, {0x10, 0x00}));
    r.send(frame(0x201, {0x20, 0x00}));
    assert_int_equal(r.node.applied_torque_permille(), 0);
    r.sync();
    assert_int_equal(r.node.applied_torque_permille(), 0x20);
    // No RPDO1 in a period: held and counted (from the first reception on).
    r.sync();
    assert_int_equal(r.node.applied_torque_permille(), 0x20);
    assert_int_equal(r.node.late_rpdo(), 1);
    assert_int_equal(r.read_value(0x2000, 1), 1);
    assert_int_equal(r.write(0x2000, 3, 1, 4), kOk);
    assert_int_equal(r.read_value(0x2000, 1), 0);
    // RPDO2 (type 255) acts on reception: quick stop.
    r.send(frame(0x301, {0x02, 0x00}));
    assert_int_equal((int)r.node.state(), (int)DsState::quick_stop_active);
    // Too short for its mapping: EMCY 0x8210, not processed.
    r.frames.clear();
    r.send(frame(0x301, {0x00}));
    std::vector<og_co_frame> e = r.take(0x081);
    assert_int_equal(e.size(), 1);
    assert_int_equal(e[0].data[0] | (e[0].data[1] << 8), 0x8210);
    assert_int_equal((int)r.node.state(), (int)DsState::quick_stop_active);
}

void test_tpdo2_is_sent_on_change_with_its_inhibit_time(void **state)
{
    (void)state;
    Rig r;
    assert_int_equal(r.write(0x6060, 0, 10, 1), kOk);
    r.nmt(0x01);
    assert_int_equal(r.take(0x281).size(), 1);
    r.now = 1000;
    r.cw(0x06); // Ready to switch on: sent at once (the last one is older than 10 ms? no)
    assert_true(r.take(0x281).empty());
    assert_int_equal(r.node.next_deadline_us(), 10000);
    r.tick_to(9999);
    assert_true(r.take(0x281).empty());
    r.tick_to(10000);
    std::vector<og_co_frame> t = r.take(0x281);
    assert_int_equal(t.size(), 1);
    assert_int_equal(t[0].data[0] | (t[0].data[1] << 8), 0x4231);
    assert_int_equal((int8_t)t[0].data[2], 10);
    // Nothing changed: nothing sent.
    r.tick_to(30000);
    assert_true(r.take(0x281).empty());
    r.cw(0x07);
    assert_int_equal(r.take(0x281).size(), 1);
}

// ---- CiA 402
// ----------------------------------------------------------------------------------------

void put_in(Rig &r, DsState s)
{
    r.nmt(0x81);
    assert_int_equal(r.write(0x6060, 0, 10, 1), kOk);
    switch (s) {
    case DsState::switch_on_disabled:
        break;
    case DsState::ready_to_switch_on:
        r.cw(0x06);
        break;
    case DsState::switched_on:
        r.cw(0x06);
        r.cw(0x07);
        break;
    case DsState::operation_enabled:
        r.enable();
        break;
    case DsState::quick_stop_active:
        r.enable();
        r.cw(0x02);
        break;
    case DsState::fault:
        r.node.plant_failed(1, r.out);
        r.collect();
        break;
    default:
        break;
    }
    assert_int_equal((int)r.node.state(), (int)s);
}

void test_cia402_transitions_follow_the_controlword_table(void **state)
{
    (void)state;
    using S = DsState;
    struct Row {
        S from;
        uint16_t cw;
        S to;
    };
    const Row rows[] = {
        {S::switch_on_disabled, 0x06, S::ready_to_switch_on}, // 2
        {S::switch_on_disabled, 0x07, S::switch_on_disabled},
        {S::switch_on_disabled, 0x0F, S::switch_on_disabled},
        {S::ready_to_switch_on, 0x07, S::switched_on},        // 3
        {S::ready_to_switch_on, 0x0F, S::operation_enabled},  // 3 + 4
        {S::ready_to_switch_on, 0x00, S::switch_on_disabled}, // 7
        {S::ready_to_switch_on, 0x02, S::switch_on_disabled}, // 7
        {S::switched_on, 0x0F, S::operation_enabled},         // 4
        {S::switched_on, 0x06, S::ready_to_switch_on},        // 6
        {S::switched_on, 0x00, S::switch_on_disabled},        // 10
        {S::switched_on, 0x02, S::switch_on_disabled},        // 10
        {S::operation_enabled, 0x07, S::switched_on},         // 5
        {S::operation_enabled, 0x06, S::ready_to_switch_on},  // 8
        {S::operation_enabled, 0x00, S::switch_on_disabled},  // 9
        {S::operation_enabled, 0x02, S::quick_stop_active},   // 11
        {S::quick_stop_active, 0x00, S::switch_on_disabled},  // 12
        {S::quick_stop_active, 0x0F, S::quick_stop_active},   // 16 not supported
        {S::quick_stop_active, 0x06, S::quick_stop_active},
        {S::fault, 0x06, S::fault},
        {S::fault, 0x80, S::switch_on_disabled}, // 15
    };
    Rig r;
    for (const Row &row : rows) {
        put_in(r, row.from);
        r.cw(row.cw);
        if ((int)r.node.state() != (int)row.to) {
            std::printf("from %s with 0x%04X: %s, expected %s\n", to_string(row.from), row.cw,
                        to_string(r.node.state()), to_string(row.to));
        }
        assert_int_equal((int)r.node.state(), (int)row.to);
    }
}

void test_fault_reset_acts_only_on_a_rising_edge_of_bit_7(void **state)
{
    (void)state;
    Rig r;
    r.nmt(0x01);
    r.cw(0x80);
    r.node.plant_failed(1, r.out);
    r.collect();
    assert_int_equal((int)r.node.state(), (int)DsState::fault);
    r.cw(0x80); // bit 7 was already set: no edge
    assert_int_equal((int)r.node.state(), (int)DsState::fault);
    r.cw(0x8F); // still no edge
    assert_int_equal((int)r.node.state(), (int)DsState::fault);
    r.cw(0x00);
    assert_int_equal((int)r.node.state(), (int)DsState::fault);
    r.frames.clear();
    r.cw(0x80);
    assert_int_equal((int)r.node.state(), (int)DsState::switch_on_disabled);
    // The error reset EMCY and a clean error register.
    std::vector<og_co_frame> e = r.take(0x081);
    assert_int_equal(e.size(), 1);
    assert_int_equal(e[0].data[0] | (e[0].data[1] << 8), 0x0000);
    assert_int_equal(r.node.error_register(), 0);
    assert_int_equal(r.read_value(0x603F, 0), 0);
}

void test_statusword_bits(void **state)
{
    (void)state;
    Rig r;
    put_in(r, DsState::ready_to_switch_on);
    assert_int_equal(r.node.statusword(), 0x4231);
    put_in(r, DsState::switched_on);
    assert_int_equal(r.node.statusword(), 0x4233);
    put_in(r, DsState::operation_enabled);
    assert_int_equal(r.node.statusword(), 0x1237); // follows the target torque, brake off
    // Clamped by 0x6072: internal limit active.
    assert_int_equal(r.write(0x6072, 0, 500, 2), kOk);
    assert_int_equal(r.write(0x6071, 0, (uint16_t)-900, 2), kOk);
    assert_int_equal(r.node.applied_torque_permille(), -500);
    assert_int_equal(r.node.statusword(), 0x1A37);
    put_in(r, DsState::quick_stop_active);
    assert_int_equal(r.node.statusword() & 0x6F, 0x07);
    put_in(r, DsState::fault);
    assert_int_equal(r.node.statusword() & 0x4F, 0x08);
    assert_true((r.node.statusword() & kSwWarning) != 0);
    assert_int_equal(r.read_value(0x603F, 0), 0x5000);
}

void test_mode_10_is_the_only_mode_and_enable_needs_it(void **state)
{
    (void)state;
    Rig r;
    assert_int_equal(r.read_value(0x6502, 0), 0x200);
    assert_int_equal(r.read_value(0x6061, 0, true), 0); // no mode until configured
    r.cw(0x06);
    r.cw(0x07);
    r.cw(0x0F);
    assert_int_equal((int)r.node.state(), (int)DsState::switched_on);
    for (int m = -128; m <= 127; m++) {
        if (m != 10) {
            assert_int_equal(r.write(0x6060, 0, (uint8_t)(int8_t)m, 1), kAbortValue);
        }
    }
    assert_int_equal(r.write(0x6060, 0, 10, 1), kOk);
    assert_int_equal(r.read_value(0x6061, 0, true), 10);
    r.cw(0x0F);
    assert_int_equal((int)r.node.state(), (int)DsState::operation_enabled);
}

void test_heartbeat_consumer_loss_runs_the_0x6007_reaction_with_emcy(void **state)
{
    (void)state;
    Rig r;
    assert_int_equal(r.write(0x1016, 1, (0x7F << 16) | 300, 4), kOk);
    r.enable();
    r.nmt(0x01);
    // Not armed before the first heartbeat.
    r.tick_to(1000000);
    assert_false(r.node.heartbeat_lost());
    r.send(frame(0x77F, {0x05}));
    r.tick_to(1000000 + 299999);
    assert_false(r.node.heartbeat_lost());
    r.frames.clear();
    r.tick_to(1000000 + 300000);
    assert_true(r.node.heartbeat_lost());
    std::vector<og_co_frame> e = r.take(0x081);
    assert_int_equal(e.size(), 1);
    assert_int_equal(e[0].data[0] | (e[0].data[1] << 8), 0x8130);
    assert_int_equal(e[0].data[2], 0x11); // generic + communication
    assert_int_equal(e[0].data[3], 0x7F);
    assert_int_equal((int)r.node.state(), (int)DsState::quick_stop_active);
    // Fault reset refused while the master is silent; accepted once it is back.
    r.cw(0x80);
    assert_true(r.node.error_register() != 0);
    r.cw(0x00);
    r.send(frame(0x77F, {0x05}));
    r.frames.clear();
    r.cw(0x80);
    assert_int_equal(r.node.error_register(), 0);
    assert_int_equal(r.take(0x081).size(), 1);
    // 0x6007 = 1: Fault; 2: Switch on disabled; 0: nothing.
    const struct {
        uint16_t option;
        DsState to;
    } cases[] = {
        {1, DsState::fault}, {2, DsState::switch_on_disabled}, {0, DsState::operation_enabled}};
    for (const auto &c : cases) {
        r.nmt(0x81);
        assert_int_equal(r.write(0x1016, 1, (0x7F << 16) | 300, 4), kOk);
        assert_int_equal(r.write(0x6007, 0, c.option, 2), kOk);
        r.enable();
        r.nmt(0x01);
        r.send(frame(0x77F, {0x05}));
        r.tick_to(r.now + 300000);
        // Fault: via Fault reaction active, over at once at standstill... or the next step.
        if (r.node.state() == DsState::fault_reaction_active) {
            (void)r.node.stop_law_force_n(0, 0, 1e-3);
        }
        assert_int_equal((int)r.node.state(), (int)c.to);
    }
}

void test_sync_watchdog_quick_stops_after_three_periods(void **state)
{
    (void)state;
    Rig r;
    r.enable();
    r.nmt(0x01);
    r.now = 50000;
    r.sync();
    r.tick_to(50000 + 2999);
    assert_int_equal((int)r.node.state(), (int)DsState::operation_enabled);
    assert_int_equal(r.node.next_deadline_us(), 53000);
    r.frames.clear();
    r.tick_to(53000);
    assert_int_equal((int)r.node.state(), (int)DsState::quick_stop_active);
    std::vector<og_co_frame> e = r.take(0x081);
    assert_int_equal(e.size(), 1);
    assert_int_equal(e[0].data[0] | (e[0].data[1] << 8), 0x8100);
    // TPDO2 tells the master.
    std::vector<og_co_frame> t = r.take(0x281);
    assert_int_equal(t.size(), 1);
    assert_int_equal((t[0].data[0] | (t[0].data[1] << 8)) & 0x6F, 0x07);
}

void test_nmt_stop_while_enabled_runs_the_reaction(void **state)
{
    (void)state;
    Rig r;
    r.enable();
    r.nmt(0x01);
    r.nmt(0x02);
    assert_int_equal((int)r.node.state(), (int)DsState::quick_stop_active);
}

// ---- persistence and the EDS
// --------------------------------------------------------------------------

void test_save_persists_and_restore_returns_to_defaults_after_reset(void **state)
{
    (void)state;
    Rig r;
    assert_int_equal(r.read_value(0x1010, 1), 1); // saves on command
    assert_int_equal(r.write(0x607C, 0, 4321, 4), kOk);
    assert_int_equal(r.write(0x1017, 0, 100, 2), kOk);
    assert_int_equal(r.write(0x1010, 1, 0x65766173, 4), kOk);
    assert_int_equal(r.write(0x607C, 0, 1, 4), kOk);
    r.nmt(0x81);
    assert_int_equal(r.read_value(0x607C, 0, true), 4321);
    assert_int_equal(r.read_value(0x1017, 0), 100);
    assert_int_equal(r.write(0x1011, 1, 0x64616F6C, 4), kOk);
    assert_int_equal(r.read_value(0x607C, 0, true), 4321); // until the next reset
    r.nmt(0x81);
    assert_int_equal(r.read_value(0x607C, 0, true), 0);
    assert_int_equal(r.read_value(0x1017, 0), 0);
    // Without a store, save aborts.
    TxBuf out;
    DriveNode bare(2, DriveParams{}, nullptr);
    bare.power_on(0, out);
    out.clear();
    og_co_frame f = frame(0x602, {0x23, 0x10, 0x10, 0x01, 0x73, 0x61, 0x76, 0x65});
    bare.rx(f, 0, out);
    assert_int_equal(out.n, 1);
    assert_int_equal(le32(out.frame[0].data + 4), kAbortStore);
}

void test_persistent_image_round_trip_and_errors(void **state)
{
    (void)state;
    DriveOd a(3);
    a.set(0x607C, 0, -77);
    a.set(0x1017, 0, 100);
    const std::string img = a.persistent_image();
    DriveOd b(3);
    b.load_image(img);
    assert_int_equal(b.get(0x607C, 0), -77);
    assert_int_equal(b.get(0x1017, 0), 100);
    assert_int_equal(b.get(0x1800, 1), 0x183);
    const char *bad[] = {"607C 00", "1000 00 1", "6072 00 4000", "9999 00 1", "1017 00 70000"};
    for (const char *t : bad) {
        bool threw = false;
        try {
            b.load_image(t);
        } catch (const StoreError &e) {
            threw = true;
        }
        assert_true(threw);
    }
    assert_int_equal(b.get(0x607C, 0), -77); // untouched by a refused image
}

void test_node_id_dependent_defaults(void **state)
{
    (void)state;
    Rig r(3);
    assert_int_equal(r.take(0x703).size(), 1);
    assert_int_equal(r.read_value(0x1800, 1), 0x183);
    assert_int_equal(r.read_value(0x1801, 1), 0x283);
    assert_int_equal(r.read_value(0x1400, 1), 0x203);
    assert_int_equal(r.read_value(0x1401, 1), 0x303);
    assert_int_equal(r.read_value(0x1014, 0), 0x83);
    assert_int_equal(r.read_value(0x1018, 4), 3);
    assert_int_equal(r.read_value(0x1801, 3), 100);
    assert_int_equal(r.read_value(0x1A01, 2), 0x60610008);
}

void test_od_table_is_sorted_and_consistent(void **state)
{
    (void)state;
    std::size_t n = 0, no = 0;
    const EntryInfo *e = od_entries(&n);
    const ObjectInfo *o = od_objects(&no);
    for (std::size_t i = 1; i < n; i++) {
        assert_true(((uint32_t)e[i - 1].index << 8 | e[i - 1].sub) <
                    ((uint32_t)e[i].index << 8 | e[i].sub));
    }
    DriveOd od(1);
    for (std::size_t i = 0; i < no; i++) {
        assert_true(od.has_index(o[i].index));
        if (o[i].code != ObjectCode::var) {
            assert_true(od.find(o[i].index, 0) >= 0); // highest sub-index
        }
    }
    for (std::size_t i = 0; i < n; i++) {
        bool listed = false;
        for (std::size_t k = 0; k < no; k++) {
            listed = listed || o[k].index == e[i].index;
        }
        assert_true(listed);
        if ((e[i].flags & kFlagLimits) != 0) {
            assert_true(e[i].def >= e[i].min && e[i].def <= e[i].max);
        }
    }
}

// The shipped EDS is the one og-plant generates from the table (run og-plant --write-eds
// config/drive.eds after changing the table).
void test_shipped_eds_equals_the_generated_one(void **state)
{
    (void)state;
    std::ifstream in("config/drive.eds");
    assert_true(in.good());
    std::stringstream ss;
    ss << in.rdbuf();
    const std::string shipped = ss.str(), generated = DriveOd::eds();
    if (shipped != generated) {
        std::printf("config/drive.eds differs from og-plant --write-eds\n");
    }
    assert_true(shipped == generated);
}

} // namespace

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_power_on_sends_boot_up_and_enters_pre_operational),
        cmocka_unit_test(test_nmt_states_gate_sdo_and_pdo),
        cmocka_unit_test(test_nmt_resets_send_boot_up_and_restore_their_areas),
        cmocka_unit_test(test_heartbeat_producer_sends_the_nmt_state_every_period),
        cmocka_unit_test(test_sdo_expedited_read_and_write_of_every_type),
        cmocka_unit_test(test_sdo_segmented_upload_of_the_device_name),
        cmocka_unit_test(test_sdo_segmented_download),
        cmocka_unit_test(test_sdo_every_abort_code),
        cmocka_unit_test(test_pdo_mapping_is_writable_by_the_cia301_procedure),
        cmocka_unit_test(test_rpdo_sync_takes_effect_at_sync_async_at_once_short_gives_emcy),
        cmocka_unit_test(test_tpdo2_is_sent_on_change_with_its_inhibit_time),
        cmocka_unit_test(test_cia402_transitions_follow_the_controlword_table),
        cmocka_unit_test(test_fault_reset_acts_only_on_a_rising_edge_of_bit_7),
        cmocka_unit_test(test_statusword_bits),
        cmocka_unit_test(test_mode_10_is_the_only_mode_and_enable_needs_it),
        cmocka_unit_test(test_heartbeat_consumer_loss_runs_the_0x6007_reaction_with_emcy),
        cmocka_unit_test(test_sync_watchdog_quick_stops_after_three_periods),
        cmocka_unit_test(test_nmt_stop_while_enabled_runs_the_reaction),
        cmocka_unit_test(test_save_persists_and_restore_returns_to_defaults_after_reset),
        cmocka_unit_test(test_persistent_image_round_trip_and_errors),
        cmocka_unit_test(test_node_id_dependent_defaults),
        cmocka_unit_test(test_od_table_is_sorted_and_consistent),
        cmocka_unit_test(test_shipped_eds_equals_the_generated_one),
    };
    return cmocka_run_group_tests(tests, nullptr, nullptr);
}
