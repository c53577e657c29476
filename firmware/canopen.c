/* canopen.c - CiA 301 master logic: frame codecs, PDOs from mapping tables, SDO client and
 * configuration scripts, heartbeat and EMCY consumers, the master, the bus-load budget. */
#include "canopen.h"

#include <string.h>

/* ---- helpers ----------------------------------------------------------------------------- */

/* True when the wrapping time now has reached due (less than half the range past it). */
static bool time_reached(uint32_t now_us, uint32_t due_us)
{
    return (uint32_t)(now_us - due_us) < 0x80000000u;
}

static void put_u16(uint8_t *p, uint16_t v)
{
    p[0] = (uint8_t)(v & 0xFFu);
    p[1] = (uint8_t)(v >> 8);
}

static void put_u32(uint8_t *p, uint32_t v)
{
    for (int i = 0; i < 4; i++) {
        p[i] = (uint8_t)((v >> (8 * i)) & 0xFFu);
    }
}

static uint16_t get_u16(const uint8_t *p)
{
    return (uint16_t)(p[0] | (p[1] << 8));
}

static uint32_t get_u32(const uint8_t *p)
{
    return (uint32_t)p[0] | ((uint32_t)p[1] << 8) | ((uint32_t)p[2] << 16) | ((uint32_t)p[3] << 24);
}

static void frame_init(og_co_frame *f, uint32_t id, uint8_t len)
{
    memset(f, 0, sizeof(*f));
    f->id = id;
    f->len = len;
}

static bool node_ok(uint8_t node)
{
    return node >= 1 && node <= 127;
}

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

/* Mask of the low bits (1..32) of a 64-bit word. */
static uint64_t low_mask(unsigned bits)
{
    return (UINT64_C(1) << bits) - 1u;
}

int og_co_pdo_encode(const og_co_pdo_map *m, uint8_t node, const int64_t *values, og_co_frame *f)
{
    if (og_co_pdo_check(m) != OG_OK || !node_ok(node)) {
        return OG_EINVAL;
    }
    /* Range-check everything first so that *f is untouched on error. */
    for (unsigned i = 0; i < m->n_entries; i++) {
        const og_co_map_entry *e = &m->entry[i];
        int64_t lo = e->is_signed ? -((int64_t)1 << (e->bits - 1)) : 0;
        int64_t hi = e->is_signed ? ((int64_t)1 << (e->bits - 1)) - 1 : ((int64_t)1 << e->bits) - 1;
        if (values[i] < lo || values[i] > hi) {
            return OG_CO_EVALUE;
        }
    }
    uint64_t acc = 0;
    unsigned off = 0;
    for (unsigned i = 0; i < m->n_entries; i++) {
        const og_co_map_entry *e = &m->entry[i];
        acc |= ((uint64_t)values[i] & low_mask(e->bits)) << off;
        off += e->bits;
    }
    uint8_t len = og_co_pdo_len(m);
    frame_init(f, (uint32_t)m->cob_base + node, len);
    for (unsigned b = 0; b < len; b++) {
        f->data[b] = (uint8_t)((acc >> (8 * b)) & 0xFFu);
    }
    return OG_OK;
}

int og_co_pdo_decode(const og_co_pdo_map *m, uint8_t node, const og_co_frame *f, int64_t *values)
{
    if (og_co_pdo_check(m) != OG_OK || !node_ok(node)) {
        return OG_EINVAL;
    }
    if (f->id != (uint32_t)m->cob_base + node || (f->flags & (OG_CO_FLAG_RTR | OG_CO_FLAG_ERR))) {
        return OG_CO_ECOBID;
    }
    uint8_t len = og_co_pdo_len(m);
    if (f->len != len) {
        return OG_CO_ELEN;
    }
    uint64_t acc = 0;
    for (unsigned b = 0; b < len; b++) {
        acc |= (uint64_t)f->data[b] << (8 * b);
    }
    unsigned off = 0;
    for (unsigned i = 0; i < m->n_entries; i++) {
        const og_co_map_entry *e = &m->entry[i];
        uint64_t u = (acc >> off) & low_mask(e->bits);
        int64_t v = (int64_t)u;
        if (e->is_signed && (u >> (e->bits - 1)) != 0) {
            v -= (int64_t)1 << e->bits;
        }
        values[i] = v;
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

/* Append one write to out[*n] if there is room. */
static bool add_write(og_co_sdo_write *out, size_t cap, size_t *n, uint16_t index, uint8_t sub,
                      uint8_t size, uint32_t value)
{
    if (*n >= cap) {
        return false;
    }
    out[*n] = (og_co_sdo_write){index, sub, size, value};
    (*n)++;
    return true;
}

int og_co_pdo_config_writes(const og_co_pdo_map *m, uint8_t node, og_co_sdo_write *out, size_t cap,
                            size_t *n)
{
    if (og_co_pdo_check(m) != OG_OK || !node_ok(node)) {
        return OG_EINVAL;
    }
    size_t k = *n;
    uint16_t comm = og_co_pdo_comm_index(m);
    uint16_t map = og_co_pdo_map_index(m);
    uint32_t cob = (uint32_t)m->cob_base + node;
    bool ok = add_write(out, cap, &k, comm, 1, 4, cob | 0x80000000u);
    ok = ok && add_write(out, cap, &k, map, 0, 1, 0);
    for (unsigned i = 0; i < m->n_entries; i++) {
        ok = ok && add_write(out, cap, &k, map, (uint8_t)(i + 1), 4,
                             og_co_map_entry_value(&m->entry[i]));
    }
    ok = ok && add_write(out, cap, &k, map, 0, 1, m->n_entries);
    ok = ok && add_write(out, cap, &k, comm, 2, 1, m->trans_type);
    if (m->dir == OG_CO_TPDO) {
        ok = ok && add_write(out, cap, &k, comm, 3, 2, m->inhibit_100us);
    }
    ok = ok && add_write(out, cap, &k, comm, 1, 4, cob);
    if (!ok) {
        return OG_CO_ENOSPACE;
    }
    *n = k;
    return OG_OK;
}

/* ---- SDO client -------------------------------------------------------------------------- */

/* Command specifiers (byte 0, bits 7..5) and flags. */
#define SDO_CCS_DL_SEG 0x00u
#define SDO_CCS_DL_INIT 0x20u
#define SDO_CCS_UL_INIT 0x40u
#define SDO_CCS_UL_SEG 0x60u
#define SDO_CS_ABORT 0x80u
#define SDO_SCS_UL_SEG 0x00u
#define SDO_SCS_DL_SEG 0x20u
#define SDO_SCS_UL_INIT 0x40u
#define SDO_SCS_DL_INIT 0x60u
#define SDO_CS_MASK 0xE0u
#define SDO_TOGGLE 0x10u
#define SDO_EXPEDITED 0x02u
#define SDO_SIZE 0x01u
#define SDO_LAST 0x01u

enum { PH_NONE = 0, PH_DL_INIT, PH_DL_SEG, PH_UL_INIT, PH_UL_SEG };

static const struct {
    uint32_t code;
    const char *name;
} abort_names[] = {
    {0x05030000u, "toggle bit not alternated"},
    {0x05040000u, "SDO protocol timed out"},
    {0x05040001u, "command specifier not valid or unknown"},
    {0x05040002u, "invalid block size"},
    {0x05040003u, "invalid sequence number"},
    {0x05040004u, "CRC error"},
    {0x05040005u, "out of memory"},
    {0x06010000u, "unsupported access to an object"},
    {0x06010001u, "attempt to read a write-only object"},
    {0x06010002u, "attempt to write a read-only object"},
    {0x06020000u, "object does not exist"},
    {0x06040041u, "object cannot be mapped to the PDO"},
    {0x06040042u, "mapped objects would exceed the PDO length"},
    {0x06040043u, "general parameter incompatibility"},
    {0x06040047u, "general internal incompatibility in the device"},
    {0x06060000u, "access failed due to a hardware error"},
    {0x06070010u, "data type does not match, length does not match"},
    {0x06070012u, "data type does not match, length too high"},
    {0x06070013u, "data type does not match, length too low"},
    {0x06090011u, "subindex does not exist"},
    {0x06090030u, "invalid value for parameter"},
    {0x06090031u, "value of parameter written too high"},
    {0x06090032u, "value of parameter written too low"},
    {0x06090036u, "maximum value is less than minimum value"},
    {0x060A0023u, "resource not available: SDO connection"},
    {0x08000000u, "general error"},
    {0x08000020u, "data cannot be transferred or stored"},
    {0x08000021u, "data cannot be transferred or stored: local control"},
    {0x08000022u, "data cannot be transferred or stored: device state"},
    {0x08000023u, "no object dictionary"},
    {0x08000024u, "no data available"},
};

const char *og_co_abort_name(uint32_t code)
{
    for (size_t i = 0; i < sizeof(abort_names) / sizeof(abort_names[0]); i++) {
        if (abort_names[i].code == code) {
            return abort_names[i].name;
        }
    }
    return "unknown abort code";
}

void og_co_sdo_init(og_co_sdo *s, uint8_t node, uint32_t timeout_us)
{
    memset(s, 0, sizeof(*s));
    s->node = node;
    s->timeout_us = timeout_us != 0 ? timeout_us : OG_CO_SDO_TIMEOUT_US;
    s->status = OG_CO_SDO_IDLE;
}

bool og_co_sdo_busy(const og_co_sdo *s)
{
    return s->status == OG_CO_SDO_BUSY;
}

/* Send an 8-byte request (byte 0 cmd, then the multiplexer when mux, else seg[0..6]). */
static int sdo_send(og_co_sdo *s, const uint8_t d[8], uint32_t now_us, og_co_tx *tx)
{
    og_co_frame f;
    frame_init(&f, OG_CO_COB_SDO_RX + s->node, 8);
    memcpy(f.data, d, 8);
    s->t_req_us = now_us;
    return og_co_tx_push(tx, &f);
}

/* End the transfer with err; send an abort with code when send is true. Returns err. */
static int sdo_fail(og_co_sdo *s, int err, uint32_t code, bool send, og_co_tx *tx)
{
    if (send) {
        uint8_t d[8] = {SDO_CS_ABORT, 0, 0, 0, 0, 0, 0, 0};
        put_u16(&d[1], s->index);
        d[3] = s->sub;
        put_u32(&d[4], code);
        (void)sdo_send(s, d, s->t_req_us, tx);
    }
    s->status = OG_CO_SDO_FAILED;
    s->phase = PH_NONE;
    s->err = err;
    s->abort_code = code;
    return err;
}

static int sdo_done(og_co_sdo *s)
{
    s->status = OG_CO_SDO_DONE;
    s->phase = PH_NONE;
    s->err = OG_OK;
    return OG_OK;
}

/* Begin a transfer: record the multiplexer and clear the progress. */
static void sdo_begin(og_co_sdo *s, uint16_t index, uint8_t sub, bool upload)
{
    s->index = index;
    s->sub = sub;
    s->upload = upload;
    s->pos = 0;
    s->size = 0;
    s->size_known = false;
    s->toggle = 0;
    s->err = OG_OK;
    s->abort_code = 0;
    s->src = NULL;
    s->dst = NULL;
    s->cap = 0;
}

int og_co_sdo_download(og_co_sdo *s, uint16_t index, uint8_t sub, const uint8_t *data,
                       uint32_t len, uint32_t now_us, og_co_tx *tx)
{
    if (og_co_sdo_busy(s)) {
        return OG_CO_EBUSY;
    }
    if (len == 0 || data == NULL) {
        return OG_EINVAL;
    }
    uint8_t d[8] = {0};
    put_u16(&d[1], index);
    d[3] = sub;
    if (len <= 4) {
        d[0] = (uint8_t)(SDO_CCS_DL_INIT | ((4u - len) << 2) | SDO_EXPEDITED | SDO_SIZE);
        memcpy(&d[4], data, len);
    } else {
        d[0] = (uint8_t)(SDO_CCS_DL_INIT | SDO_SIZE);
        put_u32(&d[4], len);
    }
    int rc = sdo_send(s, d, now_us, tx);
    if (rc != OG_OK) {
        return rc;
    }
    sdo_begin(s, index, sub, false);
    s->src = data;
    s->size = len;
    s->size_known = true;
    s->pos = len <= 4 ? len : 0;
    s->status = OG_CO_SDO_BUSY;
    s->phase = PH_DL_INIT;
    return OG_OK;
}

int og_co_sdo_upload(og_co_sdo *s, uint16_t index, uint8_t sub, uint8_t *buf, uint32_t cap,
                     uint32_t now_us, og_co_tx *tx)
{
    if (og_co_sdo_busy(s)) {
        return OG_CO_EBUSY;
    }
    if (cap == 0 || buf == NULL) {
        return OG_EINVAL;
    }
    uint8_t d[8] = {SDO_CCS_UL_INIT, 0, 0, 0, 0, 0, 0, 0};
    put_u16(&d[1], index);
    d[3] = sub;
    int rc = sdo_send(s, d, now_us, tx);
    if (rc != OG_OK) {
        return rc;
    }
    sdo_begin(s, index, sub, true);
    s->dst = buf;
    s->cap = cap;
    s->status = OG_CO_SDO_BUSY;
    s->phase = PH_UL_INIT;
    return OG_OK;
}

/* Send the next download segment (up to 7 bytes, last one flagged). */
static int sdo_send_dl_segment(og_co_sdo *s, uint32_t now_us, og_co_tx *tx)
{
    uint32_t n = s->size - s->pos;
    if (n > 7) {
        n = 7;
    }
    bool last = s->pos + n == s->size;
    uint8_t d[8] = {0};
    d[0] = (uint8_t)(SDO_CCS_DL_SEG | s->toggle | ((7u - n) << 1) | (last ? SDO_LAST : 0u));
    memcpy(&d[1], s->src + s->pos, n);
    s->pos += n;
    s->phase = PH_DL_SEG;
    return sdo_send(s, d, now_us, tx);
}

static int sdo_send_ul_segment_request(og_co_sdo *s, uint32_t now_us, og_co_tx *tx)
{
    uint8_t d[8] = {(uint8_t)(SDO_CCS_UL_SEG | s->toggle), 0, 0, 0, 0, 0, 0, 0};
    s->phase = PH_UL_SEG;
    return sdo_send(s, d, now_us, tx);
}

/* True when the response's multiplexer is the transfer's index:sub. */
static bool sdo_mux_matches(const og_co_sdo *s, const uint8_t *d)
{
    return get_u16(&d[1]) == s->index && d[3] == s->sub;
}

static int sdo_rx_ul_init(og_co_sdo *s, const uint8_t *d, uint32_t now_us, og_co_tx *tx)
{
    if (d[0] & SDO_EXPEDITED) {
        uint32_t n = (d[0] & SDO_SIZE) ? 4u - ((d[0] >> 2) & 3u) : 4u;
        if (n > s->cap) {
            if (d[0] & SDO_SIZE) {
                return sdo_fail(s, OG_CO_ESDO_OVERFLOW, OG_CO_ABORT_NO_MEMORY, true, tx);
            }
            n = s->cap; /* size not indicated: keep what the buffer expects */
        }
        memcpy(s->dst, &d[4], n);
        s->size = n;
        s->pos = n;
        s->size_known = (d[0] & SDO_SIZE) != 0;
        return sdo_done(s);
    }
    if (d[0] & SDO_SIZE) {
        s->size = get_u32(&d[4]);
        s->size_known = true;
        if (s->size > s->cap) {
            return sdo_fail(s, OG_CO_ESDO_OVERFLOW, OG_CO_ABORT_NO_MEMORY, true, tx);
        }
    }
    s->toggle = 0;
    return sdo_send_ul_segment_request(s, now_us, tx);
}

static int sdo_rx_ul_segment(og_co_sdo *s, const uint8_t *d, uint32_t now_us, og_co_tx *tx)
{
    uint32_t n = 7u - ((d[0] >> 1) & 7u);
    if (s->pos + n > s->cap) {
        return sdo_fail(s, OG_CO_ESDO_OVERFLOW, OG_CO_ABORT_NO_MEMORY, true, tx);
    }
    if (s->size_known && s->pos + n > s->size) {
        return sdo_fail(s, OG_CO_ESDO_PROTOCOL, OG_CO_ABORT_LENGTH, true, tx);
    }
    memcpy(s->dst + s->pos, &d[1], n);
    s->pos += n;
    if (d[0] & SDO_LAST) {
        if (s->size_known && s->pos != s->size) {
            return sdo_fail(s, OG_CO_ESDO_PROTOCOL, OG_CO_ABORT_LENGTH, true, tx);
        }
        s->size = s->pos;
        return sdo_done(s);
    }
    s->toggle ^= SDO_TOGGLE;
    return sdo_send_ul_segment_request(s, now_us, tx);
}

int og_co_sdo_rx(og_co_sdo *s, const og_co_frame *f, uint32_t now_us, og_co_tx *tx)
{
    if (s->status != OG_CO_SDO_BUSY || f->id != OG_CO_COB_SDO_TX + s->node || f->len != 8 ||
        (f->flags & (OG_CO_FLAG_RTR | OG_CO_FLAG_ERR)) != 0) {
        return OG_OK;
    }
    const uint8_t *d = f->data;
    uint8_t cs = d[0] & SDO_CS_MASK;
    if (d[0] == SDO_CS_ABORT) {
        return sdo_fail(s, OG_CO_ESDO_ABORT, get_u32(&d[4]), false, tx);
    }
    switch (s->phase) {
    case PH_DL_INIT:
        if (cs != SDO_SCS_DL_INIT) {
            return sdo_fail(s, OG_CO_ESDO_PROTOCOL, OG_CO_ABORT_COMMAND, true, tx);
        }
        if (!sdo_mux_matches(s, d)) {
            return sdo_fail(s, OG_CO_ESDO_PROTOCOL, OG_CO_ABORT_PARAM_INCOMPAT, true, tx);
        }
        if (s->pos == s->size) {
            return sdo_done(s);
        }
        return sdo_send_dl_segment(s, now_us, tx);
    case PH_DL_SEG:
        if (cs != SDO_SCS_DL_SEG) {
            return sdo_fail(s, OG_CO_ESDO_PROTOCOL, OG_CO_ABORT_COMMAND, true, tx);
        }
        if ((d[0] & SDO_TOGGLE) != s->toggle) {
            return sdo_fail(s, OG_CO_ESDO_PROTOCOL, OG_CO_ABORT_TOGGLE, true, tx);
        }
        if (s->pos == s->size) {
            return sdo_done(s);
        }
        s->toggle ^= SDO_TOGGLE;
        return sdo_send_dl_segment(s, now_us, tx);
    case PH_UL_INIT:
        if (cs != SDO_SCS_UL_INIT) {
            return sdo_fail(s, OG_CO_ESDO_PROTOCOL, OG_CO_ABORT_COMMAND, true, tx);
        }
        if (!sdo_mux_matches(s, d)) {
            return sdo_fail(s, OG_CO_ESDO_PROTOCOL, OG_CO_ABORT_PARAM_INCOMPAT, true, tx);
        }
        return sdo_rx_ul_init(s, d, now_us, tx);
    case PH_UL_SEG:
        if (cs != SDO_SCS_UL_SEG) {
            return sdo_fail(s, OG_CO_ESDO_PROTOCOL, OG_CO_ABORT_COMMAND, true, tx);
        }
        if ((d[0] & SDO_TOGGLE) != s->toggle) {
            return sdo_fail(s, OG_CO_ESDO_PROTOCOL, OG_CO_ABORT_TOGGLE, true, tx);
        }
        return sdo_rx_ul_segment(s, d, now_us, tx);
    default:
        return OG_OK;
    }
}

int og_co_sdo_tick(og_co_sdo *s, uint32_t now_us, og_co_tx *tx)
{
    if (s->status != OG_CO_SDO_BUSY || (uint32_t)(now_us - s->t_req_us) < s->timeout_us) {
        return OG_OK;
    }
    s->t_req_us = now_us;
    return sdo_fail(s, OG_CO_ESDO_TIMEOUT, OG_CO_ABORT_TIMEOUT, true, tx);
}

int og_co_sdo_abort(og_co_sdo *s, uint32_t code, og_co_tx *tx)
{
    if (s->status != OG_CO_SDO_BUSY) {
        return OG_OK;
    }
    uint8_t before = tx->n;
    (void)sdo_fail(s, OG_CO_ESDO_ABORT, code, true, tx);
    return tx->n > before ? OG_OK : OG_CO_ETXFULL;
}

/* ---- configuration script ---------------------------------------------------------------- */

/* Start write r->w[r->pos] on sdo. */
static int script_send(og_co_script *r, og_co_sdo *sdo, uint32_t now_us, og_co_tx *tx)
{
    const og_co_sdo_write *w = &r->w[r->pos];
    put_u32(r->buf, w->value);
    return og_co_sdo_download(sdo, w->index, w->sub, r->buf, w->size, now_us, tx);
}

int og_co_script_start(og_co_script *r, og_co_sdo *sdo, const og_co_sdo_write *w, size_t n,
                       uint32_t now_us, og_co_tx *tx)
{
    for (size_t i = 0; i < n; i++) {
        if (w[i].size != 1 && w[i].size != 2 && w[i].size != 4) {
            return OG_EINVAL;
        }
    }
    if (og_co_sdo_busy(sdo)) {
        return OG_CO_EBUSY;
    }
    memset(r, 0, sizeof(*r));
    r->w = w;
    r->n = n;
    if (n == 0) {
        r->status = OG_CO_SCRIPT_DONE;
        return OG_OK;
    }
    int rc = script_send(r, sdo, now_us, tx);
    if (rc != OG_OK) {
        r->status = OG_CO_SCRIPT_IDLE;
        return rc;
    }
    r->status = OG_CO_SCRIPT_RUNNING;
    r->inflight = true;
    return OG_OK;
}

int og_co_script_step(og_co_script *r, og_co_sdo *sdo, uint32_t now_us, og_co_tx *tx)
{
    if (r->status != OG_CO_SCRIPT_RUNNING || og_co_sdo_busy(sdo)) {
        return OG_OK;
    }
    if (r->inflight) {
        if (sdo->status == OG_CO_SDO_FAILED) {
            r->status = OG_CO_SCRIPT_FAILED;
            r->inflight = false;
            r->err = sdo->err;
            r->failed_index = r->w[r->pos].index;
            r->failed_sub = r->w[r->pos].sub;
            r->abort_code = sdo->abort_code;
            return r->err;
        }
        r->inflight = false;
        r->pos++;
    }
    if (r->pos == r->n) {
        r->status = OG_CO_SCRIPT_DONE;
        return OG_OK;
    }
    /* A start refused for a full tx buffer is retried at the next step. */
    int rc = script_send(r, sdo, now_us, tx);
    r->inflight = rc == OG_OK;
    return rc;
}

/* Tiny formatter: append text to buf[*len] (keeping room for the NUL). */
static void put_text(char *buf, size_t size, size_t *len, const char *text)
{
    for (; *text != '\0'; text++) {
        if (*len + 1 < size) {
            buf[*len] = *text;
        }
        (*len)++;
    }
}

static void put_hex(char *buf, size_t size, size_t *len, uint32_t v, int digits)
{
    char t[11] = "0x";
    for (int i = 0; i < digits; i++) {
        t[2 + i] = "0123456789ABCDEF"[(v >> (4 * (digits - 1 - i))) & 0xFu];
    }
    t[2 + digits] = '\0';
    put_text(buf, size, len, t);
}

static void put_dec(char *buf, size_t size, size_t *len, size_t v)
{
    char t[24];
    int i = (int)sizeof(t) - 1;
    t[i] = '\0';
    do {
        t[--i] = (char)('0' + v % 10u);
        v /= 10u;
    } while (v != 0 && i > 0);
    put_text(buf, size, len, &t[i]);
}

size_t og_co_script_report(const og_co_script *r, char *buf, size_t size)
{
    size_t len = 0;
    switch (r->status) {
    case OG_CO_SCRIPT_IDLE:
        put_text(buf, size, &len, "idle");
        break;
    case OG_CO_SCRIPT_RUNNING:
        put_text(buf, size, &len, "running write ");
        put_dec(buf, size, &len, r->pos + 1);
        put_text(buf, size, &len, "/");
        put_dec(buf, size, &len, r->n);
        break;
    case OG_CO_SCRIPT_DONE:
        put_text(buf, size, &len, "done: ");
        put_dec(buf, size, &len, r->n);
        put_text(buf, size, &len, " writes");
        break;
    case OG_CO_SCRIPT_FAILED:
        put_text(buf, size, &len, "failed at write ");
        put_dec(buf, size, &len, r->pos + 1);
        put_text(buf, size, &len, "/");
        put_dec(buf, size, &len, r->n);
        put_text(buf, size, &len, " ");
        put_hex(buf, size, &len, r->failed_index, 4);
        put_text(buf, size, &len, ":");
        {
            char sub[3] = {"0123456789ABCDEF"[r->failed_sub >> 4],
                           "0123456789ABCDEF"[r->failed_sub & 0xFu], '\0'};
            put_text(buf, size, &len, sub);
        }
        put_text(buf, size, &len, ": ");
        if (r->abort_code != 0) {
            put_text(buf, size, &len, "abort ");
            put_hex(buf, size, &len, r->abort_code, 8);
            put_text(buf, size, &len, " ");
            put_text(buf, size, &len, og_co_abort_name(r->abort_code));
        } else {
            put_text(buf, size, &len, og_co_strerror(r->err));
        }
        break;
    }
    if (size > 0) {
        buf[len < size ? len : size - 1] = '\0';
    }
    return len < size ? len : (size > 0 ? size - 1 : 0);
}

/* ---- heartbeat and EMCY consumers -------------------------------------------------------- */

void og_co_hb_init(og_co_hb *h)
{
    memset(h, 0, sizeof(*h));
    h->state = OG_CO_STATE_UNKNOWN;
}

void og_co_hb_rx(og_co_hb *h, uint8_t state, uint32_t now_us)
{
    h->armed = true;
    h->state = state;
    h->last_us = now_us;
    h->count++;
    if (state == OG_CO_STATE_BOOTUP) {
        h->bootup_seen = true;
        h->bootups++;
    }
}

bool og_co_hb_check(og_co_hb *h, uint16_t consumer_ms, uint32_t now_us)
{
    if (h->armed && consumer_ms != 0 &&
        (uint32_t)(now_us - h->last_us) >= (uint32_t)consumer_ms * 1000u) {
        h->lost = true;
    }
    return h->lost;
}

void og_co_hb_clear(og_co_hb *h)
{
    h->lost = false;
    h->bootup_seen = false;
}

void og_co_emcy_rx_init(og_co_emcy_rx *e)
{
    memset(e, 0, sizeof(*e));
}

void og_co_emcy_rx_feed(og_co_emcy_rx *e, const og_co_emcy *msg)
{
    e->last = *msg;
    e->count++;
    if (msg->code != 0) {
        if (!e->fault) {
            e->fault_emcy = *msg;
        }
        e->fault = true;
    } else {
        e->fault = false;
    }
}

/* ---- the master -------------------------------------------------------------------------- */

void og_co_cfg_defaults(og_co_cfg *c)
{
    memset(c, 0, sizeof(*c));
    c->n_nodes = 3;
    c->node_id[0] = 1;
    c->node_id[1] = 2;
    c->node_id[2] = 3;
    c->master_id = 0x7F;
    c->bit_rate = 1000000;
    c->sync_period_us = 1000;
    c->sync_counter_max = 0;
    c->master_hb_ms = 100;
    c->drive_hb_ms = 100;
    c->hb_consumer_ms = 300;
    c->drive_hb_consumer_ms = 300;
    c->sdo_timeout_us = OG_CO_SDO_TIMEOUT_US;
    c->tpdo_miss_max = 3;
    c->abort_option = 3;
    c->op_mode = 10;
    c->max_torque_permille = 3000;
    c->n_pdos = 4;
    c->pdo[0] = &og_co_rpdo1_torque;
    c->pdo[1] = &og_co_rpdo2_controlword;
    c->pdo[2] = &og_co_tpdo1_pos_vel;
    c->pdo[3] = &og_co_tpdo2_status;
}

/* True when the master can produce object index:sub for an RPDO. */
static bool master_produces(uint16_t index, uint8_t sub)
{
    return sub == 0 && (index == 0x6071 || index == 0x6040);
}

/* Consumer time c watching producer time p (ms): off, or longer than a running producer. */
static bool consumer_ok(uint16_t c, uint16_t p)
{
    return c == 0 || (p != 0 && c > p);
}

int og_co_cfg_validate(const og_co_cfg *c)
{
    if (c->n_nodes < 1 || c->n_nodes > OG_CO_MAX_NODES || !node_ok(c->master_id) ||
        c->bit_rate == 0 || c->sync_period_us == 0 || c->sync_counter_max == 1 ||
        c->sync_counter_max > 240 || c->sdo_timeout_us == 0 || c->n_pdos > OG_CO_MAX_PDOS ||
        !consumer_ok(c->hb_consumer_ms, c->drive_hb_ms) ||
        !consumer_ok(c->drive_hb_consumer_ms, c->master_hb_ms)) {
        return OG_EINVAL;
    }
    for (int i = 0; i < c->n_nodes; i++) {
        if (!node_ok(c->node_id[i]) || c->node_id[i] == c->master_id) {
            return OG_EINVAL;
        }
        for (int j = 0; j < i; j++) {
            if (c->node_id[j] == c->node_id[i]) {
                return OG_EINVAL;
            }
        }
    }
    for (int i = 0; i < c->n_pdos; i++) {
        const og_co_pdo_map *p = c->pdo[i];
        if (og_co_pdo_check(p) != OG_OK) {
            return OG_EINVAL;
        }
        for (int j = 0; j < i; j++) {
            const og_co_pdo_map *q = c->pdo[j];
            if ((q->dir == p->dir && q->num == p->num) || q->cob_base == p->cob_base) {
                return OG_EINVAL;
            }
        }
        for (unsigned k = 0; p->dir == OG_CO_RPDO && k < p->n_entries; k++) {
            if (!master_produces(p->entry[k].index, p->entry[k].sub)) {
                return OG_EINVAL;
            }
        }
    }
    return OG_OK;
}

int og_co_node_index(const og_co_cfg *c, uint8_t node)
{
    for (int i = 0; i < c->n_nodes && i < OG_CO_MAX_NODES; i++) {
        if (c->node_id[i] == node) {
            return i;
        }
    }
    return OG_CO_ENODE;
}

void og_co_master_init(const og_co_cfg *cfg, og_co_master *m, uint32_t now_us)
{
    memset(m, 0, sizeof(*m));
    for (int i = 0; i < cfg->n_nodes && i < OG_CO_MAX_NODES; i++) {
        og_co_node *n = &m->node[i];
        og_co_hb_init(&n->hb);
        og_co_emcy_rx_init(&n->emcy);
        og_co_sdo_init(&n->sdo, cfg->node_id[i], cfg->sdo_timeout_us);
    }
    m->t_sync_us = now_us;
    m->t_hb_us = now_us;
}

/* Store the objects the master knows from a decoded TPDO. */
static void store_tpdo(og_co_node *n, const og_co_pdo_map *p, const int64_t *v)
{
    for (unsigned k = 0; k < p->n_entries; k++) {
        if (p->entry[k].sub != 0) {
            continue;
        }
        switch (p->entry[k].index) {
        case 0x6064:
            n->position_inc = (int32_t)v[k];
            break;
        case 0x606C:
            n->velocity_inc_s = (int32_t)v[k];
            break;
        case 0x6041:
            n->statusword = (uint16_t)v[k];
            n->status_seen = true;
            break;
        case 0x6061:
            n->mode_display = (int8_t)v[k];
            break;
        case 0x6077:
            n->torque_actual_permille = (int16_t)v[k];
            break;
        default:
            break;
        }
    }
}

/* Bits of cfg->pdo slots that are TPDOs sent at every SYNC (monitored). */
static uint8_t every_sync_tpdo_mask(const og_co_cfg *cfg)
{
    uint8_t mask = 0;
    for (int s = 0; s < cfg->n_pdos; s++) {
        if (cfg->pdo[s]->dir == OG_CO_TPDO && cfg->pdo[s]->trans_type == 1) {
            mask = (uint8_t)(mask | (1u << s));
        }
    }
    return mask;
}

static int rx_sdo(og_co_node *n, const og_co_frame *f, uint32_t now_us, og_co_tx *tx)
{
    if (f->len != 8) {
        n->rx_bad++;
        return OG_CO_ELEN;
    }
    int rc = og_co_sdo_rx(&n->sdo, f, now_us, tx);
    int rs = og_co_script_step(&n->script, &n->sdo, now_us, tx);
    if (n->script.status == OG_CO_SCRIPT_DONE && n->script.n > 0) {
        n->configured = true;
    }
    return rc != OG_OK ? rc : rs;
}

static int rx_tpdo(const og_co_cfg *cfg, og_co_node *n, uint8_t node_id, const og_co_frame *f,
                   bool *matched)
{
    for (int s = 0; s < cfg->n_pdos; s++) {
        const og_co_pdo_map *p = cfg->pdo[s];
        if (p->dir != OG_CO_TPDO || f->id != (uint32_t)p->cob_base + node_id) {
            continue;
        }
        *matched = true;
        int64_t v[OG_CO_MAX_ENTRIES];
        int rc = og_co_pdo_decode(p, node_id, f, v);
        if (rc != OG_OK) {
            n->rx_bad++;
            return rc;
        }
        store_tpdo(n, p, v);
        n->tpdo_count[s]++;
        if (p->trans_type == 1) {
            n->sync_rx_mask = (uint8_t)(n->sync_rx_mask | (1u << s));
            if (n->nmt_cmd == 0 || n->nmt_cmd == OG_CO_NMT_START) {
                n->tpdo_armed = true;
            }
        }
        return OG_OK;
    }
    return OG_OK;
}

int og_co_rx(const og_co_cfg *cfg, og_co_master *m, const og_co_frame *f, uint32_t now_us,
             og_co_tx *tx)
{
    if (f->flags & OG_CO_FLAG_ERR) {
        m->rx_error_frames++;
        return OG_OK;
    }
    if ((f->flags & OG_CO_FLAG_RTR) || f->id > OG_CO_ID_MAX) {
        m->rx_ignored++;
        return OG_OK;
    }
    uint8_t node_id = (uint8_t)(f->id & 0x7Fu);
    uint32_t fn = f->id & 0x780u;
    int idx = node_id == 0 ? OG_CO_ENODE : og_co_node_index(cfg, node_id);
    if (idx < 0) {
        m->rx_ignored++;
        return OG_OK;
    }
    og_co_node *n = &m->node[idx];
    int rc;
    if (fn == OG_CO_COB_HEARTBEAT) {
        uint8_t id, state;
        rc = og_co_heartbeat_decode(f, &id, &state);
        if (rc != OG_OK) {
            n->rx_bad++;
            return rc;
        }
        og_co_hb_rx(&n->hb, state, now_us);
        if (state == OG_CO_STATE_BOOTUP) {
            /* A reset drive has lost its PDO configuration and stops its PDOs. */
            n->tpdo_armed = false;
            n->tpdo_missed = 0;
            if (n->configured) {
                n->rebooted = true;
                n->configured = false;
            }
        }
        return OG_OK;
    }
    if (fn == OG_CO_COB_EMCY) {
        uint8_t id;
        og_co_emcy e;
        rc = og_co_emcy_decode(f, &id, &e);
        if (rc != OG_OK) {
            n->rx_bad++;
            return rc;
        }
        og_co_emcy_rx_feed(&n->emcy, &e);
        return OG_OK;
    }
    if (fn == OG_CO_COB_SDO_TX) {
        return rx_sdo(n, f, now_us, tx);
    }
    bool matched = false;
    rc = rx_tpdo(cfg, n, node_id, f, &matched);
    if (!matched) {
        m->rx_ignored++;
    }
    return rc;
}

/* Advance a due time on the period grid past now; returns how many grid points were skipped. */
static uint32_t advance_grid(uint32_t *due_us, uint32_t period_us, uint32_t now_us)
{
    uint32_t late = now_us - *due_us;
    uint32_t k = late / period_us;
    *due_us += (k + 1u) * period_us;
    return k;
}

static void check_tpdos_at_sync(const og_co_cfg *cfg, og_co_master *m)
{
    uint8_t mask = every_sync_tpdo_mask(cfg);
    for (int i = 0; i < cfg->n_nodes; i++) {
        og_co_node *n = &m->node[i];
        if (n->tpdo_armed && mask != 0) {
            if ((n->sync_rx_mask & mask) != mask) {
                if (n->tpdo_missed < UINT16_MAX) {
                    n->tpdo_missed++;
                }
                if (cfg->tpdo_miss_max != 0 && n->tpdo_missed >= cfg->tpdo_miss_max) {
                    n->tpdo_missing = true;
                }
            } else {
                n->tpdo_missed = 0;
            }
        }
        n->sync_rx_mask = 0;
    }
}

int og_co_tick(const og_co_cfg *cfg, og_co_master *m, uint32_t now_us, og_co_tx *tx)
{
    int first = OG_OK;
    og_co_frame f;

    /* SYNC on the grid, then the per-SYNC TPDO check of the period that just ended. */
    if (cfg->sync_period_us != 0 && time_reached(now_us, m->t_sync_us)) {
        m->sync_skipped += advance_grid(&m->t_sync_us, cfg->sync_period_us, now_us);
        check_tpdos_at_sync(cfg, m);
        uint8_t counter = 0;
        if (cfg->sync_counter_max != 0) {
            m->sync_counter = (uint8_t)(m->sync_counter % cfg->sync_counter_max + 1u);
            counter = m->sync_counter;
        }
        (void)og_co_sync_encode(counter, &f);
        int rc = og_co_tx_push(tx, &f);
        if (rc == OG_OK) {
            m->sync_count++;
        } else if (first == OG_OK) {
            first = rc;
        }
    }

    /* The master's own heartbeat (the drives consume it with 0x1016). */
    if (cfg->master_hb_ms != 0 && time_reached(now_us, m->t_hb_us)) {
        (void)advance_grid(&m->t_hb_us, (uint32_t)cfg->master_hb_ms * 1000u, now_us);
        (void)og_co_heartbeat_encode(cfg->master_id, OG_CO_STATE_OPERATIONAL, &f);
        int rc = og_co_tx_push(tx, &f);
        if (rc != OG_OK && first == OG_OK) {
            first = rc;
        }
    }

    /* Consumers, SDO timeouts and configuration scripts of every node. */
    for (int i = 0; i < cfg->n_nodes; i++) {
        og_co_node *n = &m->node[i];
        (void)og_co_hb_check(&n->hb, cfg->hb_consumer_ms, now_us);
        int rc = og_co_sdo_tick(&n->sdo, now_us, tx);
        int rs = og_co_script_step(&n->script, &n->sdo, now_us, tx);
        if (n->script.status == OG_CO_SCRIPT_DONE && n->script.n > 0) {
            n->configured = true;
        }
        if (first == OG_OK) {
            first = rc != OG_OK ? rc : rs;
        }
    }
    return first;
}

/* Value of the master-produced object index:sub for node i. */
static int64_t rpdo_value(uint16_t index, int i, const int16_t *torque, const uint16_t *cw)
{
    return index == 0x6071 ? (int64_t)torque[i] : (int64_t)cw[i];
}

int og_co_send_rpdos(const og_co_cfg *cfg, og_co_master *m, uint32_t now_us,
                     const int16_t *torque_permille, const uint16_t *controlword, og_co_tx *tx)
{
    int first = OG_OK;
    for (int s = 0; s < cfg->n_pdos; s++) {
        const og_co_pdo_map *p = cfg->pdo[s];
        if (p->dir != OG_CO_RPDO) {
            continue;
        }
        for (unsigned k = 0; k < p->n_entries; k++) {
            bool torque = p->entry[k].index == 0x6071;
            if ((torque && torque_permille == NULL) || (!torque && controlword == NULL)) {
                return OG_EINVAL;
            }
        }
        for (int i = 0; i < cfg->n_nodes; i++) {
            og_co_node *n = &m->node[i];
            int64_t v[OG_CO_MAX_ENTRIES];
            for (unsigned k = 0; k < p->n_entries; k++) {
                v[k] = rpdo_value(p->entry[k].index, i, torque_permille, controlword);
            }
            og_co_frame f;
            int rc = og_co_pdo_encode(p, cfg->node_id[i], v, &f);
            if (rc == OG_OK && !og_co_pdo_is_sync(p)) {
                bool changed = !n->rpdo_sent[s] || memcmp(f.data, n->rpdo_last[s], f.len) != 0;
                bool allowed = !n->rpdo_sent[s] ||
                               (uint32_t)(now_us - n->rpdo_t_us[s]) >= p->inhibit_100us * 100u;
                if (!changed || !allowed) {
                    continue;
                }
            }
            if (rc == OG_OK) {
                rc = og_co_tx_push(tx, &f);
            }
            if (rc == OG_OK) {
                memcpy(n->rpdo_last[s], f.data, 8);
                n->rpdo_sent[s] = true;
                n->rpdo_t_us[s] = now_us;
            } else if (first == OG_OK) {
                first = rc;
            }
        }
    }
    return first;
}

/* The master's view of node n after NMT command cmd. */
static void nmt_effect(og_co_node *n, uint8_t cmd)
{
    n->nmt_cmd = cmd;
    n->tpdo_armed = false;
    n->tpdo_missed = 0;
    n->sync_rx_mask = 0;
    if (cmd == OG_CO_NMT_RESET_NODE || cmd == OG_CO_NMT_RESET_COMM) {
        n->hb.armed = false;
    }
}

int og_co_nmt(const og_co_cfg *cfg, og_co_master *m, uint8_t cmd, uint8_t node, og_co_tx *tx)
{
    int idx = -1;
    if (node != 0) {
        idx = og_co_node_index(cfg, node);
        if (idx < 0) {
            return OG_CO_ENODE;
        }
    }
    og_co_frame f;
    int rc = og_co_nmt_encode(cmd, node, &f);
    if (rc != OG_OK) {
        return rc;
    }
    rc = og_co_tx_push(tx, &f);
    if (rc != OG_OK) {
        return rc;
    }
    for (int i = 0; i < cfg->n_nodes; i++) {
        if (idx < 0 || i == idx) {
            nmt_effect(&m->node[i], cmd);
        }
    }
    return OG_OK;
}

int og_co_drive_script(const og_co_cfg *cfg, uint8_t node, og_co_sdo_write *out, size_t cap,
                       size_t *n)
{
    if (!node_ok(node) || !node_ok(cfg->master_id)) {
        return OG_EINVAL;
    }
    size_t k = *n;
    bool ok = add_write(out, cap, &k, 0x1017, 0, 2, cfg->drive_hb_ms);
    ok = ok && add_write(out, cap, &k, 0x1016, 1, 4,
                         ((uint32_t)cfg->master_id << 16) | cfg->drive_hb_consumer_ms);
    for (int s = 0; ok && s < cfg->n_pdos; s++) {
        int rc = og_co_pdo_config_writes(cfg->pdo[s], node, out, cap, &k);
        if (rc == OG_EINVAL) {
            return rc;
        }
        ok = rc == OG_OK;
    }
    ok = ok && add_write(out, cap, &k, 0x6007, 0, 2, (uint16_t)cfg->abort_option);
    ok = ok && add_write(out, cap, &k, 0x6060, 0, 1, (uint8_t)cfg->op_mode);
    ok = ok && add_write(out, cap, &k, 0x6072, 0, 2, cfg->max_torque_permille);
    /* The cycle period: drives in cyclic synchronous modes time their SYNC watchdog with it
     * (and og-plant advances its physics by it per SYNC). */
    ok = ok && add_write(out, cap, &k, 0x1006, 0, 4, cfg->sync_period_us);
    if (!ok) {
        return OG_CO_ENOSPACE;
    }
    *n = k;
    return OG_OK;
}

int og_co_configure(const og_co_cfg *cfg, og_co_master *m, int idx, uint32_t now_us,
                    og_co_tx *tx)
{
    if (idx < 0 || idx >= cfg->n_nodes) {
        return OG_EINVAL;
    }
    og_co_node *n = &m->node[idx];
    if (og_co_sdo_busy(&n->sdo)) {
        return OG_CO_EBUSY;
    }
    size_t count = 0;
    int rc = og_co_drive_script(cfg, cfg->node_id[idx], n->script_w, OG_CO_SCRIPT_MAX, &count);
    if (rc != OG_OK) {
        return rc;
    }
    n->configured = false;
    return og_co_script_start(&n->script, &n->sdo, n->script_w, count, now_us, tx);
}

bool og_co_node_faulted(const og_co_master *m, int idx)
{
    const og_co_node *n = &m->node[idx];
    return n->hb.lost || n->rebooted || n->emcy.fault || n->tpdo_missing;
}

void og_co_node_clear(og_co_master *m, int idx)
{
    og_co_node *n = &m->node[idx];
    og_co_hb_clear(&n->hb);
    n->rebooted = false;
    n->tpdo_missing = false;
    n->tpdo_missed = 0;
}

/* ---- bus-load budget --------------------------------------------------------------------- */

uint32_t og_co_frame_bits(uint8_t n)
{
    uint32_t b = n > 8 ? 8u : n;
    return 44u + 8u * b + (34u + 8u * b - 1u) / 4u + 3u;
}

uint32_t og_co_frame_bits_nostuff(uint8_t n)
{
    uint32_t b = n > 8 ? 8u : n;
    return 47u + 8u * b;
}

int og_co_budget_compute(const og_co_cfg *cfg, og_co_budget *b)
{
    memset(b, 0, sizeof(*b));
    if (cfg->bit_rate == 0 || cfg->sync_period_us == 0 || cfg->n_pdos > OG_CO_MAX_PDOS ||
        cfg->n_nodes > OG_CO_MAX_NODES) {
        return OG_EINVAL;
    }
    uint8_t sync_len = cfg->sync_counter_max != 0 ? 1 : 0;
    uint64_t cyc = og_co_frame_bits(sync_len);
    uint64_t cyc_ns = og_co_frame_bits_nostuff(sync_len);
    uint64_t event_s = 0;
    for (int s = 0; s < cfg->n_pdos; s++) {
        const og_co_pdo_map *p = cfg->pdo[s];
        if (og_co_pdo_check(p) != OG_OK) {
            return OG_EINVAL;
        }
        uint8_t len = og_co_pdo_len(p);
        if (og_co_pdo_is_sync(p)) {
            cyc += (uint64_t)cfg->n_nodes * og_co_frame_bits(len);
            cyc_ns += (uint64_t)cfg->n_nodes * og_co_frame_bits_nostuff(len);
        } else {
            uint64_t interval_us = (uint64_t)p->inhibit_100us * 100u;
            if (interval_us < cfg->sync_period_us) {
                interval_us = cfg->sync_period_us;
            }
            event_s += (uint64_t)cfg->n_nodes * og_co_frame_bits(len) * 1000000u / interval_us;
        }
    }
    uint64_t hb_s = 0;
    if (cfg->drive_hb_ms != 0) {
        hb_s += (uint64_t)cfg->n_nodes * og_co_frame_bits(1) * 1000u / cfg->drive_hb_ms;
    }
    if (cfg->master_hb_ms != 0) {
        hb_s += (uint64_t)og_co_frame_bits(1) * 1000u / cfg->master_hb_ms;
    }

    /* Bits available in one period: period_us * bit_rate / 1e6, compared without division. */
    uint64_t capacity_x1e6 = (uint64_t)cfg->sync_period_us * cfg->bit_rate;
    og_real capacity = (og_real)cfg->sync_period_us * ((og_real)cfg->bit_rate / OG_R(1e6));
    og_real rate = (og_real)cfg->bit_rate;
    b->cyclic_bits = (uint32_t)cyc;
    b->cyclic_bits_nostuff = (uint32_t)cyc_ns;
    b->cyclic_load = (og_real)cyc / capacity;
    b->cyclic_load_nostuff = (og_real)cyc_ns / capacity;
    b->worst_cycle_bits = (uint32_t)cyc + og_co_frame_bits(8);
    b->event_bits_s = (uint32_t)event_s;
    b->event_load = (og_real)event_s / rate;
    b->heartbeat_bits_s = (uint32_t)hb_s;
    b->heartbeat_load = (og_real)hb_s / rate;
    b->total_load = b->cyclic_load + b->event_load + b->heartbeat_load;
    b->warn = cyc * 1000000u * 5u > capacity_x1e6 * 4u;
    return cyc * 1000000u > capacity_x1e6 ? OG_CO_EBUSLOAD : OG_OK;
}
