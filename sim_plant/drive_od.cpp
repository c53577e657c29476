// drive_od.cpp - the drive's object dictionary table, its SDO checks, persistence and EDS.
#include "sim_plant/drive_od.hpp"

#include <algorithm>
#include <cinttypes>
#include <cstdio>
#include <cstring>
#include <sstream>
#include <stdexcept>
#include <string>

namespace og::drivesim {

namespace {

using A = Access;
using T = DataType;

constexpr uint8_t P = kFlagPdo;
constexpr uint8_t S = kFlagPersist;
constexpr uint8_t N = kFlagNodeId;
constexpr uint8_t L = kFlagLimits;

constexpr int64_t kU32 = 0xFFFFFFFF;

const ObjectInfo kObjects[] = {
    {0x1000, ObjectCode::var, "Device type"},
    {0x1001, ObjectCode::var, "Error register"},
    {0x1005, ObjectCode::var, "COB-ID SYNC message"},
    {0x1006, ObjectCode::var, "Communication cycle period"},
    {0x1008, ObjectCode::var, "Manufacturer device name"},
    {0x1009, ObjectCode::var, "Manufacturer hardware version"},
    {0x100A, ObjectCode::var, "Manufacturer software version"},
    {0x1010, ObjectCode::array, "Store parameters"},
    {0x1011, ObjectCode::array, "Restore default parameters"},
    {0x1014, ObjectCode::var, "COB-ID EMCY"},
    {0x1016, ObjectCode::array, "Consumer heartbeat time"},
    {0x1017, ObjectCode::var, "Producer heartbeat time"},
    {0x1018, ObjectCode::record, "Identity object"},
    {0x1400, ObjectCode::record, "RPDO1 communication parameter"},
    {0x1401, ObjectCode::record, "RPDO2 communication parameter"},
    {0x1600, ObjectCode::record, "RPDO1 mapping parameter"},
    {0x1601, ObjectCode::record, "RPDO2 mapping parameter"},
    {0x1800, ObjectCode::record, "TPDO1 communication parameter"},
    {0x1801, ObjectCode::record, "TPDO2 communication parameter"},
    {0x1A00, ObjectCode::record, "TPDO1 mapping parameter"},
    {0x1A01, ObjectCode::record, "TPDO2 mapping parameter"},
    {0x2000, ObjectCode::record, "Simulator diagnostics"},
    {0x6007, ObjectCode::var, "Abort connection option code"},
    {0x603F, ObjectCode::var, "Error code"},
    {0x6040, ObjectCode::var, "Controlword"},
    {0x6041, ObjectCode::var, "Statusword"},
    {0x605A, ObjectCode::var, "Quick stop option code"},
    {0x605C, ObjectCode::var, "Disable operation option code"},
    {0x6060, ObjectCode::var, "Modes of operation"},
    {0x6061, ObjectCode::var, "Modes of operation display"},
    {0x6064, ObjectCode::var, "Position actual value"},
    {0x606C, ObjectCode::var, "Velocity actual value"},
    {0x6071, ObjectCode::var, "Target torque"},
    {0x6072, ObjectCode::var, "Max torque"},
    {0x6076, ObjectCode::var, "Motor rated torque"},
    {0x6077, ObjectCode::var, "Torque actual value"},
    {0x607C, ObjectCode::var, "Home offset"},
    {0x6085, ObjectCode::var, "Quick stop deceleration"},
    {0x6502, ObjectCode::var, "Supported drive modes"},
};

// Mapping entry value index << 16 | sub << 8 | bits.
constexpr int64_t map(uint16_t index, uint8_t sub, uint8_t bits)
{
    return ((int64_t)index << 16) | ((int64_t)sub << 8) | bits;
}

#define HIGHEST(idx, n)                                                                            \
    {                                                                                              \
        idx, 0, T::uint8, A::ro, 0, n, 0, 0, "Highest sub-index supported", nullptr                \
    }
#define MAP_ENTRY(idx, s, def)                                                                     \
    {                                                                                              \
        idx, s, T::uint32, A::rw, S, def, 0, kU32, "Mapped object " #s, nullptr                    \
    }

const EntryInfo kEntries[] = {
    {0x1000, 0, T::uint32, A::ro, 0, 0x00020192, 0, 0, "Device type", nullptr},
    {0x1001, 0, T::uint8, A::ro, P, 0, 0, 0, "Error register", nullptr},
    {0x1005, 0, T::uint32, A::rw, S, 0x80, 0, 0, "COB-ID SYNC message", nullptr},
    {0x1006, 0, T::uint32, A::rw, S | L, 1000, 100, 1000000, "Communication cycle period", nullptr},
    {0x1008, 0, T::visible_string, A::constant, 0, 0, 0, 0, "Manufacturer device name",
     "og-plant Orthoglide CiA 402 drive"},
    {0x1009, 0, T::visible_string, A::constant, 0, 0, 0, 0, "Manufacturer hardware version", "sim"},
    {0x100A, 0, T::visible_string, A::constant, 0, 0, 0, 0, "Manufacturer software version",
     "og-plant 1.0"},
    HIGHEST(0x1010, 1),
    {0x1010, 1, T::uint32, A::rw, 0, 1, 0, 0, "Save all parameters", nullptr},
    HIGHEST(0x1011, 1),
    {0x1011, 1, T::uint32, A::rw, 0, 1, 0, 0, "Restore all default parameters", nullptr},
    {0x1014, 0, T::uint32, A::ro, N, 0x80, 0, 0, "COB-ID EMCY", nullptr},
    HIGHEST(0x1016, 1),
    {0x1016, 1, T::uint32, A::rw, S | L, 0, 0, 0x00FFFFFF, "Consumer heartbeat time 1", nullptr},
    {0x1017, 0, T::uint16, A::rw, S, 0, 0, 0, "Producer heartbeat time", nullptr},
    HIGHEST(0x1018, 4),
    {0x1018, 1, T::uint32, A::ro, 0, 0, 0, 0, "Vendor-ID", nullptr},
    {0x1018, 2, T::uint32, A::ro, 0, 0x4F470402, 0, 0, "Product code", nullptr},
    {0x1018, 3, T::uint32, A::ro, 0, 0x00010000, 0, 0, "Revision number", nullptr},
    {0x1018, 4, T::uint32, A::ro, N, 0, 0, 0, "Serial number", nullptr},
    HIGHEST(0x1400, 2),
    {0x1400, 1, T::uint32, A::rw, S | N, 0x200, 0, 0, "COB-ID used by RPDO", nullptr},
    {0x1400, 2, T::uint8, A::rw, S, 1, 0, 0, "Transmission type", nullptr},
    HIGHEST(0x1401, 2),
    {0x1401, 1, T::uint32, A::rw, S | N, 0x300, 0, 0, "COB-ID used by RPDO", nullptr},
    {0x1401, 2, T::uint8, A::rw, S, 255, 0, 0, "Transmission type", nullptr},
    {0x1600, 0, T::uint8, A::rw, S | L, 1, 0, 8, "Number of mapped objects", nullptr},
    MAP_ENTRY(0x1600, 1, map(0x6071, 0, 16)),
    MAP_ENTRY(0x1600, 2, 0),
    MAP_ENTRY(0x1600, 3, 0),
    MAP_ENTRY(0x1600, 4, 0),
    MAP_ENTRY(0x1600, 5, 0),
    MAP_ENTRY(0x1600, 6, 0),
    MAP_ENTRY(0x1600, 7, 0),
    MAP_ENTRY(0x1600, 8, 0),
    {0x1601, 0, T::uint8, A::rw, S | L, 1, 0, 8, "Number of mapped objects", nullptr},
    MAP_ENTRY(0x1601, 1, map(0x6040, 0, 16)),
    MAP_ENTRY(0x1601, 2, 0),
    MAP_ENTRY(0x1601, 3, 0),
    MAP_ENTRY(0x1601, 4, 0),
    MAP_ENTRY(0x1601, 5, 0),
    MAP_ENTRY(0x1601, 6, 0),
    MAP_ENTRY(0x1601, 7, 0),
    MAP_ENTRY(0x1601, 8, 0),
    HIGHEST(0x1800, 5),
    {0x1800, 1, T::uint32, A::rw, S | N, 0x180, 0, 0, "COB-ID used by TPDO", nullptr},
    {0x1800, 2, T::uint8, A::rw, S, 1, 0, 0, "Transmission type", nullptr},
    {0x1800, 3, T::uint16, A::rw, S, 0, 0, 0, "Inhibit time", nullptr},
    {0x1800, 5, T::uint16, A::rw, S, 0, 0, 0, "Event timer", nullptr},
    HIGHEST(0x1801, 5),
    {0x1801, 1, T::uint32, A::rw, S | N, 0x280, 0, 0, "COB-ID used by TPDO", nullptr},
    {0x1801, 2, T::uint8, A::rw, S, 255, 0, 0, "Transmission type", nullptr},
    {0x1801, 3, T::uint16, A::rw, S, 100, 0, 0, "Inhibit time", nullptr},
    {0x1801, 5, T::uint16, A::rw, S, 0, 0, 0, "Event timer", nullptr},
    {0x1A00, 0, T::uint8, A::rw, S | L, 2, 0, 8, "Number of mapped objects", nullptr},
    MAP_ENTRY(0x1A00, 1, map(0x6064, 0, 32)),
    MAP_ENTRY(0x1A00, 2, map(0x606C, 0, 32)),
    MAP_ENTRY(0x1A00, 3, 0),
    MAP_ENTRY(0x1A00, 4, 0),
    MAP_ENTRY(0x1A00, 5, 0),
    MAP_ENTRY(0x1A00, 6, 0),
    MAP_ENTRY(0x1A00, 7, 0),
    MAP_ENTRY(0x1A00, 8, 0),
    {0x1A01, 0, T::uint8, A::rw, S | L, 2, 0, 8, "Number of mapped objects", nullptr},
    MAP_ENTRY(0x1A01, 1, map(0x6041, 0, 16)),
    MAP_ENTRY(0x1A01, 2, map(0x6061, 0, 8)),
    MAP_ENTRY(0x1A01, 3, 0),
    MAP_ENTRY(0x1A01, 4, 0),
    MAP_ENTRY(0x1A01, 5, 0),
    MAP_ENTRY(0x1A01, 6, 0),
    MAP_ENTRY(0x1A01, 7, 0),
    MAP_ENTRY(0x1A01, 8, 0),
    HIGHEST(0x2000, 3),
    {0x2000, 1, T::uint32, A::ro, P, 0, 0, 0, "Late RPDO count", nullptr},
    {0x2000, 2, T::uint32, A::ro, P, 0, 0, 0, "SYNC count", nullptr},
    {0x2000, 3, T::uint32, A::wo, 0, 0, 0, 0, "Clear counters", nullptr},
    {0x6007, 0, T::int16, A::rw, S | L, 3, 0, 3, "Abort connection option code", nullptr},
    {0x603F, 0, T::uint16, A::ro, P, 0, 0, 0, "Error code", nullptr},
    {0x6040, 0, T::uint16, A::rw, P, 0, 0, 0, "Controlword", nullptr},
    {0x6041, 0, T::uint16, A::ro, P, 0, 0, 0, "Statusword", nullptr},
    {0x605A, 0, T::int16, A::rw, S | L, 6, 0, 6, "Quick stop option code", nullptr},
    {0x605C, 0, T::int16, A::rw, S | L, 0, 0, 1, "Disable operation option code", nullptr},
    {0x6060, 0, T::int8, A::rw, P | S, 0, 0, 0, "Modes of operation", nullptr},
    {0x6061, 0, T::int8, A::ro, P, 0, 0, 0, "Modes of operation display", nullptr},
    {0x6064, 0, T::int32, A::ro, P, 0, 0, 0, "Position actual value", nullptr},
    {0x606C, 0, T::int32, A::ro, P, 0, 0, 0, "Velocity actual value", nullptr},
    {0x6071, 0, T::int16, A::rw, P, 0, 0, 0, "Target torque", nullptr},
    {0x6072, 0, T::uint16, A::rw, P | S | L, 3000, 0, 3000, "Max torque", nullptr},
    {0x6076, 0, T::uint32, A::ro, 0, 1500000, 0, 0, "Motor rated torque", nullptr},
    {0x6077, 0, T::int16, A::ro, P, 0, 0, 0, "Torque actual value", nullptr},
    {0x607C, 0, T::int32, A::rw, P | S, 0, 0, 0, "Home offset", nullptr},
    {0x6085, 0, T::uint32, A::rw, S | L, 9600000, 1, kU32, "Quick stop deceleration", nullptr},
    {0x6502, 0, T::uint32, A::ro, 0, 0x00000200, 0, 0, "Supported drive modes", nullptr},
};

#undef HIGHEST
#undef MAP_ENTRY

constexpr std::size_t kNumObjects = sizeof kObjects / sizeof kObjects[0];
constexpr std::size_t kNumEntries = sizeof kEntries / sizeof kEntries[0];
static_assert(kNumEntries <= DriveOd::kMaxEntries, "raise DriveOd::kMaxEntries");

bool entry_less(const EntryInfo &e, uint32_t key)
{
    return (((uint32_t)e.index << 8) | e.sub) < key;
}

// Natural range of a numeric type.
void type_range(DataType t, int64_t *lo, int64_t *hi)
{
    switch (t) {
    case T::int8:
        *lo = INT8_MIN, *hi = INT8_MAX;
        break;
    case T::int16:
        *lo = INT16_MIN, *hi = INT16_MAX;
        break;
    case T::int32:
        *lo = INT32_MIN, *hi = INT32_MAX;
        break;
    case T::uint8:
        *lo = 0, *hi = UINT8_MAX;
        break;
    case T::uint16:
        *lo = 0, *hi = UINT16_MAX;
        break;
    default:
        *lo = 0, *hi = UINT32_MAX;
        break;
    }
}

} // namespace

std::size_t type_size(DataType t)
{
    switch (t) {
    case T::int8:
    case T::uint8:
        return 1;
    case T::int16:
    case T::uint16:
        return 2;
    case T::int32:
    case T::uint32:
        return 4;
    case T::visible_string:
        return 0;
    }
    return 0;
}

bool type_signed(DataType t)
{
    return t == T::int8 || t == T::int16 || t == T::int32;
}

namespace {

const char *const kComments[] = {
    "og-plant simulated CiA 402 servo drive of one Orthoglide axis (node 1 x, 2 y, 3 z).",
    "Generated by og-plant --write-eds from sim_plant/drive_od.cpp: edit the table, not this.",
    "Units: torque 0x6071 0x6072 0x6077 permille of 0x6076 rated torque (mN, a linear axis).",
    "Position 0x6064 and home offset 0x607C in encoder increments (960 per mm).",
    "Velocity 0x606C in increments/s, quick stop deceleration 0x6085 in increments/s^2.",
    "Modes: cyclic synchronous torque (10) only. Docs: docs/drive-sim.md.",
};

const OdTable kDriveTable = {
    kObjects,
    kNumObjects,
    kEntries,
    kNumEntries,
    {"drive.eds", "og-plant simulated CiA 402 servo drive (cyclic synchronous torque)",
     "og-plant CiA 402 drive", 0x4F470402, 0x00010000, 2, 2, kComments,
     sizeof kComments / sizeof kComments[0]},
};

} // namespace

const OdTable &drive_od_table()
{
    return kDriveTable;
}

const ObjectInfo *od_objects(std::size_t *n)
{
    *n = kNumObjects;
    return kObjects;
}

const EntryInfo *od_entries(std::size_t *n)
{
    *n = kNumEntries;
    return kEntries;
}

bool MemoryStorage::save(uint8_t node, const std::string &text)
{
    image_[node] = text;
    return true;
}

std::optional<std::string> MemoryStorage::load(uint8_t node) const
{
    auto it = image_.find(node);
    if (it == image_.end()) {
        return std::nullopt;
    }
    return it->second;
}

bool MemoryStorage::clear(uint8_t node)
{
    image_.erase(node);
    return true;
}

DriveOd::DriveOd(uint8_t node_id, const OdTable &table)
    : node_id_(node_id), table_(table.entries), n_(table.n_entries)
{
    if (n_ > kMaxEntries) {
        throw std::invalid_argument("object dictionary of " + std::string(table.eds.file_name) +
                                    ": " + std::to_string(n_) + " entries, at most " +
                                    std::to_string(kMaxEntries));
    }
    reset_defaults(true, true);
}

void DriveOd::reset_defaults(bool communication, bool application)
{
    for (std::size_t i = 0; i < n_; i++) {
        const bool comm = table_[i].index < 0x2000;
        if ((comm && communication) || (!comm && application)) {
            value_[i] = default_value((int)i);
        }
    }
}

int64_t DriveOd::default_value(int slot) const
{
    const EntryInfo &e = info(slot);
    return e.def + ((e.flags & kFlagNodeId) != 0 ? node_id_ : 0);
}

int DriveOd::find(uint16_t index, uint8_t sub) const
{
    const uint32_t key = ((uint32_t)index << 8) | sub;
    const EntryInfo *end = table_ + n_;
    const EntryInfo *it = std::lower_bound(table_, end, key, entry_less);
    if (it == end || it->index != index || it->sub != sub) {
        return -1;
    }
    return (int)(it - table_);
}

bool DriveOd::has_index(uint16_t index) const
{
    const EntryInfo *end = table_ + n_;
    const EntryInfo *it = std::lower_bound(table_, end, (uint32_t)index << 8, entry_less);
    return it != end && it->index == index;
}

int64_t DriveOd::get(uint16_t index, uint8_t sub) const
{
    int s = find(index, sub);
    if (s < 0) {
        throw std::out_of_range("drive OD: no entry");
    }
    return get(s);
}

void DriveOd::set(uint16_t index, uint8_t sub, int64_t v)
{
    int s = find(index, sub);
    if (s < 0) {
        throw std::out_of_range("drive OD: no entry");
    }
    set(s, v);
}

std::size_t DriveOd::value_size(int slot) const
{
    const EntryInfo &e = info(slot);
    if (e.type == T::visible_string) {
        return std::strlen(e.text);
    }
    return type_size(e.type);
}

uint32_t DriveOd::read(int slot, uint8_t *out, std::size_t cap, std::size_t *len) const
{
    const EntryInfo &e = info(slot);
    if (e.access == A::wo) {
        return kAbortWriteOnly;
    }
    const std::size_t n = std::min(value_size(slot), cap);
    if (e.type == T::visible_string) {
        std::memcpy(out, e.text, n);
    } else {
        const uint64_t v = (uint64_t)get(slot);
        for (std::size_t i = 0; i < n; i++) {
            out[i] = (uint8_t)(v >> (8 * i));
        }
    }
    *len = n;
    return 0;
}

uint32_t DriveOd::check_write(int slot, const uint8_t *data, std::size_t len, int64_t *value) const
{
    const EntryInfo &e = info(slot);
    if (e.access == A::ro || e.access == A::constant) {
        return kAbortReadOnly;
    }
    const std::size_t size = type_size(e.type);
    if (size == 0 || len != size) {
        return kAbortLength;
    }
    uint64_t u = 0;
    for (std::size_t i = 0; i < size; i++) {
        u |= (uint64_t)data[i] << (8 * i);
    }
    int64_t v = (int64_t)u;
    if (type_signed(e.type)) {
        const unsigned shift = (unsigned)(64 - 8 * size);
        v = (int64_t)(u << shift) >> shift;
    }
    if ((e.flags & kFlagLimits) != 0 && (v < e.min || v > e.max)) {
        return kAbortValue;
    }
    *value = v;
    return 0;
}

std::string DriveOd::persistent_image() const
{
    std::string out;
    char line[64];
    for (std::size_t i = 0; i < n_; i++) {
        if ((table_[i].flags & kFlagPersist) != 0) {
            std::snprintf(line, sizeof line, "%04X %02X %" PRId64 "\n", table_[i].index,
                          table_[i].sub, value_[i]);
            out += line;
        }
    }
    return out;
}

void DriveOd::load_image(const std::string &text, bool communication, bool application)
{
    std::array<int64_t, kMaxEntries> v = value_;
    std::istringstream in(text);
    std::string line;
    int lineno = 0;
    while (std::getline(in, line)) {
        lineno++;
        if (line.empty() || line[0] == '#') {
            continue;
        }
        unsigned index = 0, sub = 0;
        long long value = 0;
        char extra = 0;
        const std::string where = "line " + std::to_string(lineno) + " '" + line + "': ";
        if (std::sscanf(line.c_str(), "%x %x %lld %c", &index, &sub, &value, &extra) != 3 ||
            index > 0xFFFF || sub > 0xFF) {
            throw StoreError(where + "expected INDEX SUB VALUE");
        }
        const int s = find((uint16_t)index, (uint8_t)sub);
        if (s < 0 || (table_[s].flags & kFlagPersist) == 0) {
            throw StoreError(where + "not a persistent entry");
        }
        int64_t lo, hi;
        type_range(table_[s].type, &lo, &hi);
        if ((table_[s].flags & kFlagLimits) != 0) {
            lo = table_[s].min, hi = table_[s].max;
        }
        if (value < lo || value > hi) {
            throw StoreError(where + "value out of range");
        }
        const bool comm = table_[s].index < 0x2000;
        if ((comm && communication) || (!comm && application)) {
            v[(std::size_t)s] = value;
        }
    }
    value_ = v;
}

namespace {

// The tables of t as ranges for range-for.
template <typename T> struct Span {
    const T *first;
    std::size_t n;
    const T *begin() const
    {
        return first;
    }
    const T *end() const
    {
        return first + n;
    }
};

Span<ObjectInfo> objects_of(const OdTable &t)
{
    return {t.objects, t.n_objects};
}

Span<EntryInfo> entries_of(const OdTable &t)
{
    return {t.entries, t.n_entries};
}

void put_value(std::ostringstream &o, const EntryInfo &e, int64_t v, bool node_relative)
{
    char buf[48];
    if (node_relative) {
        std::snprintf(buf, sizeof buf, "$NODEID+0x%" PRIX64, (uint64_t)v);
    } else if (type_signed(e.type)) {
        std::snprintf(buf, sizeof buf, "%" PRId64, v);
    } else {
        const int width = 2 * (int)type_size(e.type);
        std::snprintf(buf, sizeof buf, "0x%0*" PRIX64, width, (uint64_t)v);
    }
    o << buf;
}

const char *access_name(Access a)
{
    switch (a) {
    case A::ro:
        return "ro";
    case A::wo:
        return "wo";
    case A::rw:
        return "rw";
    case A::constant:
        return "const";
    }
    return "ro";
}

void put_entry(std::ostringstream &o, const EntryInfo &e, bool sub_section)
{
    char head[32];
    if (sub_section) {
        std::snprintf(head, sizeof head, "[%04Xsub%X]", e.index, e.sub);
    } else {
        std::snprintf(head, sizeof head, "[%04X]", e.index);
    }
    char type[16];
    std::snprintf(type, sizeof type, "0x%04X", (unsigned)e.type);
    o << head << "\nParameterName=" << e.name << "\nObjectType=0x7\nDataType=" << type
      << "\nAccessType=" << access_name(e.access) << "\nDefaultValue=";
    if (e.type == T::visible_string) {
        o << e.text;
    } else {
        put_value(o, e, e.def, (e.flags & kFlagNodeId) != 0);
    }
    if ((e.flags & kFlagLimits) != 0) {
        o << "\nLowLimit=";
        put_value(o, e, e.min, false);
        o << "\nHighLimit=";
        put_value(o, e, e.max, false);
    }
    o << "\nPDOMapping=" << ((e.flags & kFlagPdo) != 0 ? 1 : 0) << "\n\n";
}

void put_object(std::ostringstream &o, const OdTable &t, const ObjectInfo &obj)
{
    const EntryInfo *first = nullptr;
    int subs = 0;
    for (const EntryInfo &e : entries_of(t)) {
        if (e.index == obj.index) {
            first = first != nullptr ? first : &e;
            subs++;
        }
    }
    if (obj.code == ObjectCode::var) {
        put_entry(o, *first, false);
        return;
    }
    char head[16];
    std::snprintf(head, sizeof head, "[%04X]", obj.index);
    o << head << "\nParameterName=" << obj.name << "\nObjectType=0x" << (int)obj.code
      << "\nSubNumber=0x" << std::hex << std::uppercase << subs << std::dec << "\n\n";
    for (const EntryInfo &e : entries_of(t)) {
        if (e.index == obj.index) {
            put_entry(o, e, true);
        }
    }
}

// CiA 306 lists: mandatory (0x1000, 0x1001, 0x1018), manufacturer (0x2000-0x5FFF), optional.
enum class Group { mandatory, optional, manufacturer };

Group group_of(uint16_t index)
{
    if (index == 0x1000 || index == 0x1001 || index == 0x1018) {
        return Group::mandatory;
    }
    return index >= 0x2000 && index < 0x6000 ? Group::manufacturer : Group::optional;
}

void put_group(std::ostringstream &o, const OdTable &t, const char *section, Group g)
{
    int n = 0;
    for (const ObjectInfo &obj : objects_of(t)) {
        n += group_of(obj.index) == g ? 1 : 0;
    }
    o << "[" << section << "]\nSupportedObjects=" << n << "\n";
    int k = 0;
    char line[32];
    for (const ObjectInfo &obj : objects_of(t)) {
        if (group_of(obj.index) == g) {
            std::snprintf(line, sizeof line, "%d=0x%04X\n", ++k, obj.index);
            o << line;
        }
    }
    o << "\n";
    for (const ObjectInfo &obj : objects_of(t)) {
        if (group_of(obj.index) == g) {
            put_object(o, t, obj);
        }
    }
}

} // namespace

std::string DriveOd::eds(const OdTable &table)
{
    const EdsInfo &d = table.eds;
    char hex[64];
    std::ostringstream o;
    o << "[FileInfo]\nFileName=" << d.file_name
      << "\nFileVersion=1\nFileRevision=0\nEDSVersion=4.0\n"
         "Description="
      << d.description << "\nCreatedBy=og-plant --write-eds\n\n";
    std::snprintf(hex, sizeof hex, "ProductNumber=0x%08X\nRevisionNumber=0x%08X\n",
                  (unsigned)d.product_number, (unsigned)d.revision_number);
    o << "[DeviceInfo]\nVendorName=Open Orthoglide controller project\nVendorNumber=0x00000000\n"
         "ProductName="
      << d.product_name << "\n"
      << hex
      << "OrderCode=og-plant\n"
         "BaudRate_10=0\nBaudRate_20=0\nBaudRate_50=0\nBaudRate_125=0\nBaudRate_250=0\n"
         "BaudRate_500=0\nBaudRate_800=0\nBaudRate_1000=1\n"
         "SimpleBootUpMaster=0\nSimpleBootUpSlave=1\nGranularity=8\n"
         "DynamicChannelsSupported=0\nCompactPDO=0\nGroupMessaging=0\n"
         "NrOfRXPDO="
      << d.rx_pdos << "\nNrOfTXPDO=" << d.tx_pdos << "\nLSS_Supported=0\n\n";
    o << "[DummyUsage]\n";
    for (int i = 1; i <= 7; i++) {
        o << "Dummy000" << i << "=0\n";
    }
    o << "\n[Comments]\nLines=" << d.n_comments << "\n";
    for (std::size_t i = 0; i < d.n_comments; i++) {
        o << "Line" << i + 1 << "=" << d.comments[i] << "\n";
    }
    o << "\n";
    put_group(o, table, "MandatoryObjects", Group::mandatory);
    put_group(o, table, "OptionalObjects", Group::optional);
    put_group(o, table, "ManufacturerObjects", Group::manufacturer);
    std::string s = o.str();
    while (s.size() >= 2 && s[s.size() - 1] == '\n' && s[s.size() - 2] == '\n') {
        s.pop_back();
    }
    return s;
}

} // namespace og::drivesim
