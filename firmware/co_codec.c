/* co_codec.c - bytes of frames and nothing else (no time, no node state): error names, the
 * output buffer, NMT, heartbeat, SYNC and EMCY codecs, the PDO tables and the PDO codec. Named
 * codec, not frame: co_frame.h is the bare frame struct the HAL and og-plant share. */
#include "co_codec.h"

#include <string.h>

#include "co_internal.h"

const char *og_co_strerror(int err)
{
    switch (err) {
    case OG_CO_ELEN:
        return "wrong frame length";
    case OG_CO_ECOBID:
        return "unexpected frame id";
    case OG_CO_EVALUE:
        return "value out of range or invalid code";
    case OG_CO_EBUSY:
        return "SDO transfer already running";
    case OG_CO_ESDO_ABORT:
        return "SDO transfer aborted";
    case OG_CO_ESDO_TIMEOUT:
        return "SDO timeout";
    case OG_CO_ESDO_PROTOCOL:
        return "SDO protocol error";
    case OG_CO_ESDO_OVERFLOW:
        return "SDO data larger than the buffer";
    case OG_CO_EBUSLOAD:
        return "bus load above 100 %";
    case OG_CO_ETXFULL:
        return "CAN output buffer full";
    case OG_CO_ENODE:
        return "node not configured";
    case OG_CO_ENOSPACE:
        return "output array too small";
    default:
        return og_strerror(err);
    }
}

/* ---- output buffer ----------------------------------------------------------------------- */

void og_co_tx_clear(og_co_tx *tx)
{
    tx->n = 0;
}

int og_co_tx_push(og_co_tx *tx, const og_co_frame *f)
{
    if (tx->n >= OG_CO_TX_MAX) {
        tx->dropped++;
        return OG_CO_ETXFULL;
    }
    tx->frame[tx->n++] = *f;
    return OG_OK;
}

/* ---- NMT, heartbeat, SYNC, EMCY ---------------------------------------------------------- */

int og_co_nmt_encode(uint8_t cmd, uint8_t node, og_co_frame *f)
{
    if (node > 127) {
        return OG_EINVAL;
    }
    switch (cmd) {
    case OG_CO_NMT_START:
    case OG_CO_NMT_STOP:
    case OG_CO_NMT_PREOP:
    case OG_CO_NMT_RESET_NODE:
    case OG_CO_NMT_RESET_COMM:
        break;
    default:
        return OG_EINVAL;
    }
    frame_init(f, OG_CO_COB_NMT, 2);
    f->data[0] = cmd;
    f->data[1] = node;
    return OG_OK;
}

static bool nmt_state_ok(uint8_t state)
{
    return state == OG_CO_STATE_BOOTUP || state == OG_CO_STATE_STOPPED ||
           state == OG_CO_STATE_OPERATIONAL || state == OG_CO_STATE_PREOP;
}

int og_co_heartbeat_encode(uint8_t node, uint8_t state, og_co_frame *f)
{
    if (!node_ok(node) || !nmt_state_ok(state)) {
        return OG_EINVAL;
    }
    frame_init(f, OG_CO_COB_HEARTBEAT + node, 1);
    f->data[0] = state;
    return OG_OK;
}

int og_co_heartbeat_decode(const og_co_frame *f, uint8_t *node, uint8_t *state)
{
    if ((f->flags & (OG_CO_FLAG_RTR | OG_CO_FLAG_ERR)) != 0 || f->id <= OG_CO_COB_HEARTBEAT ||
        f->id > OG_CO_COB_HEARTBEAT + 127u) {
        return OG_CO_ECOBID;
    }
    if (f->len != 1) {
        return OG_CO_ELEN;
    }
    if (!nmt_state_ok(f->data[0])) {
        return OG_CO_EVALUE;
    }
    *node = (uint8_t)(f->id - OG_CO_COB_HEARTBEAT);
    *state = f->data[0];
    return OG_OK;
}

int og_co_sync_encode(uint8_t counter, og_co_frame *f)
{
    if (counter > 240) {
        return OG_EINVAL;
    }
    frame_init(f, OG_CO_COB_SYNC, counter == 0 ? 0 : 1);
    f->data[0] = counter;
    return OG_OK;
}

int og_co_emcy_encode(uint8_t node, const og_co_emcy *e, og_co_frame *f)
{
    if (!node_ok(node)) {
        return OG_EINVAL;
    }
    frame_init(f, OG_CO_COB_EMCY + node, 8);
    put_u16(&f->data[0], e->code);
    f->data[2] = e->reg;
    memcpy(&f->data[3], e->mfr, 5);
    return OG_OK;
}

int og_co_emcy_decode(const og_co_frame *f, uint8_t *node, og_co_emcy *e)
{
    if ((f->flags & (OG_CO_FLAG_RTR | OG_CO_FLAG_ERR)) != 0 || f->id <= OG_CO_COB_EMCY ||
        f->id > OG_CO_COB_EMCY + 127u) {
        return OG_CO_ECOBID;
    }
    if (f->len != 8) {
        return OG_CO_ELEN;
    }
    *node = (uint8_t)(f->id - OG_CO_COB_EMCY);
    e->code = get_u16(&f->data[0]);
    e->reg = f->data[2];
    memcpy(e->mfr, &f->data[3], 5);
    return OG_OK;
}

/* ---- PDO --------------------------------------------------------------------------------- */

const og_co_pdo_map og_co_rpdo1_torque = {
    .name = "RPDO1",
    .dir = OG_CO_RPDO,
    .num = 1,
    .cob_base = 0x200,
    .trans_type = OG_CO_TT_SYNC,
    .inhibit_100us = 0,
    .n_entries = 1,
    .entry = {{0x6071, 0x00, 16, true}},
};

const og_co_pdo_map og_co_rpdo2_controlword = {
    .name = "RPDO2",
    .dir = OG_CO_RPDO,
    .num = 2,
    .cob_base = 0x300,
    .trans_type = OG_CO_TT_EVENT,
    .inhibit_100us = 0,
    .n_entries = 1,
    .entry = {{0x6040, 0x00, 16, false}},
};

const og_co_pdo_map og_co_tpdo1_pos_vel = {
    .name = "TPDO1",
    .dir = OG_CO_TPDO,
    .num = 1,
    .cob_base = 0x180,
    .trans_type = OG_CO_TT_SYNC,
    .inhibit_100us = 0,
    .n_entries = 2,
    .entry = {{0x6064, 0x00, 32, true}, {0x606C, 0x00, 32, true}},
};

const og_co_pdo_map og_co_tpdo2_status = {
    .name = "TPDO2",
    .dir = OG_CO_TPDO,
    .num = 2,
    .cob_base = 0x280,
    .trans_type = OG_CO_TT_EVENT,
    .inhibit_100us = 100,
    .n_entries = 2,
    .entry = {{0x6041, 0x00, 16, false}, {0x6061, 0x00, 8, true}},
};

static unsigned pdo_bits(const og_co_pdo_map *m)
{
    unsigned bits = 0;
    for (unsigned i = 0; i < m->n_entries && i < OG_CO_MAX_ENTRIES; i++) {
        bits += m->entry[i].bits;
    }
    return bits;
}

int og_co_pdo_check(const og_co_pdo_map *m)
{
    if (m == NULL || m->n_entries < 1 || m->n_entries > OG_CO_MAX_ENTRIES || m->num < 1 ||
        m->cob_base == 0 || m->cob_base + 127u > OG_CO_ID_MAX ||
        (m->dir != OG_CO_RPDO && m->dir != OG_CO_TPDO)) {
        return OG_EINVAL;
    }
    for (unsigned i = 0; i < m->n_entries; i++) {
        if (m->entry[i].bits < 1 || m->entry[i].bits > 32) {
            return OG_EINVAL;
        }
    }
    return pdo_bits(m) <= 64 ? OG_OK : OG_EINVAL;
}

uint8_t og_co_pdo_len(const og_co_pdo_map *m)
{
    return (uint8_t)((pdo_bits(m) + 7u) / 8u);
}

bool og_co_pdo_is_sync(const og_co_pdo_map *m)
{
    return m->trans_type <= 240;
}

uint16_t og_co_pdo_comm_index(const og_co_pdo_map *m)
{
    return (uint16_t)((m->dir == OG_CO_RPDO ? 0x1400u : 0x1800u) + m->num - 1u);
}

uint16_t og_co_pdo_map_index(const og_co_pdo_map *m)
{
    return (uint16_t)((m->dir == OG_CO_RPDO ? 0x1600u : 0x1A00u) + m->num - 1u);
}

uint32_t og_co_map_entry_value(const og_co_map_entry *e)
{
    return ((uint32_t)e->index << 16) | ((uint32_t)e->sub << 8) | e->bits;
}

/* The low bits (1..32) of a 32-bit word. */
static uint32_t low_bits32(uint32_t u, unsigned bits)
{
    return bits >= 32 ? u : u & ((UINT32_C(1) << bits) - 1u);
}

/* The data bytes as a 64-bit little-endian word in two halves: bits 0..31 in lo, 32..63 in hi
 * (32-bit shifts only: a 64-bit one is several instructions on a 32-bit core). */
typedef struct pdo_word {
    uint32_t lo, hi;
} pdo_word;

/* Bits [off, off + bits) of w, 1 <= bits <= 32, off + bits <= 64. */
static uint32_t word_get(const pdo_word *w, unsigned off, unsigned bits)
{
    uint32_t u;
    if (off >= 32) {
        u = w->hi >> (off - 32);
    } else if (off + bits > 32) {
        u = (w->lo >> off) | (w->hi << (32 - off)); /* off > 0: bits <= 32 */
    } else {
        u = w->lo >> off;
    }
    return low_bits32(u, bits);
}

/* Put u (its low bits, 1 <= bits <= 32, nothing above them) at [off, off + bits) of w. */
static void word_put(pdo_word *w, unsigned off, unsigned bits, uint32_t u)
{
    if (off >= 32) {
        w->hi |= u << (off - 32);
        return;
    }
    w->lo |= u << off;
    if (off + bits > 32) {
        w->hi |= u >> (32 - off);
    }
}

int og_co_pdo_encode(const og_co_pdo_map *m, uint8_t node, const int64_t *values, og_co_frame *f)
{
    if (og_co_pdo_check(m) != OG_OK || !node_ok(node)) {
        return OG_EINVAL;
    }
    return og_co_pdo_encode_checked(m, node, values, f);
}

int og_co_pdo_encode_checked(const og_co_pdo_map *m, uint8_t node, const int64_t *values,
                             og_co_frame *f)
{
    /* Range-check everything first so that *f is untouched on error. */
    for (unsigned i = 0; i < m->n_entries; i++) {
        const og_co_map_entry *e = &m->entry[i];
        const int64_t lo = e->is_signed ? -(int64_t)(UINT32_C(1) << (e->bits - 1)) : 0;
        const int64_t hi = e->is_signed ? (int64_t)((UINT32_C(1) << (e->bits - 1)) - 1u)
                                        : (int64_t)low_bits32(UINT32_MAX, e->bits);
        if (values[i] < lo || values[i] > hi) {
            return OG_CO_EVALUE;
        }
    }
    pdo_word w = {0, 0};
    unsigned off = 0;
    for (unsigned i = 0; i < m->n_entries; i++) {
        const og_co_map_entry *e = &m->entry[i];
        word_put(&w, off, e->bits, low_bits32((uint32_t)values[i], e->bits));
        off += e->bits;
    }
    const uint8_t len = og_co_pdo_len(m);
    frame_init(f, (uint32_t)m->cob_base + node, len);
    for (unsigned b = 0; b < len; b++) {
        f->data[b] = (uint8_t)((b < 4 ? w.lo >> (8 * b) : w.hi >> (8 * (b - 4))) & 0xFFu);
    }
    return OG_OK;
}

int og_co_pdo_decode(const og_co_pdo_map *m, uint8_t node, const og_co_frame *f, int64_t *values)
{
    if (og_co_pdo_check(m) != OG_OK || !node_ok(node)) {
        return OG_EINVAL;
    }
    return og_co_pdo_decode_checked(m, node, f, values);
}

int og_co_pdo_decode_checked(const og_co_pdo_map *m, uint8_t node, const og_co_frame *f,
                             int64_t *values)
{
    if (f->id != (uint32_t)m->cob_base + node || (f->flags & (OG_CO_FLAG_RTR | OG_CO_FLAG_ERR))) {
        return OG_CO_ECOBID;
    }
    const uint8_t len = og_co_pdo_len(m);
    if (f->len != len) {
        return OG_CO_ELEN;
    }
    /* The bytes in two words; those past len (not sent) are never read: the entries' bits all
     * lie below 8 len. */
    const pdo_word w = {get_u32(&f->data[0]), get_u32(&f->data[4])};
    unsigned off = 0;
    for (unsigned i = 0; i < m->n_entries; i++) {
        const og_co_map_entry *e = &m->entry[i];
        const uint32_t u = word_get(&w, off, e->bits);
        /* A signed entry sign-extended: its bits above the entry's set. */
        const bool negative = e->is_signed && (u >> (e->bits - 1)) != 0;
        values[i] = negative ? (int64_t)(int32_t)(u | ~low_bits32(UINT32_MAX, e->bits))
                             : (int64_t)u;
        off += e->bits;
    }
    return OG_OK;
}

int og_co_encode_target_torque(uint8_t node, int16_t torque_permille, og_co_frame *f)
{
    int64_t v = torque_permille;
    return og_co_pdo_encode(&og_co_rpdo1_torque, node, &v, f);
}

int og_co_encode_controlword(uint8_t node, uint16_t controlword, og_co_frame *f)
{
    int64_t v = controlword;
    return og_co_pdo_encode(&og_co_rpdo2_controlword, node, &v, f);
}

int og_co_decode_position_velocity(uint8_t node, const og_co_frame *f, int32_t *position_inc,
                                   int32_t *velocity_inc_s)
{
    int64_t v[2];
    int rc = og_co_pdo_decode(&og_co_tpdo1_pos_vel, node, f, v);
    if (rc == OG_OK) {
        *position_inc = (int32_t)v[0];
        *velocity_inc_s = (int32_t)v[1];
    }
    return rc;
}

int og_co_decode_status(uint8_t node, const og_co_frame *f, uint16_t *statusword,
                        int8_t *mode_display)
{
    int64_t v[2];
    int rc = og_co_pdo_decode(&og_co_tpdo2_status, node, f, v);
    if (rc == OG_OK) {
        *statusword = (uint16_t)v[0];
        *mode_display = (int8_t)v[1];
    }
    return rc;
}
