/* co_sdo.c - one SDO client and what runs on it (no master state): transfers, abort names,
 * configuration scripts, the writes that configure a PDO (the data such a script carries). */
#include "co_sdo.h"

#include <string.h>

#include "co_internal.h"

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
